//! # active-irl-core
#![no_std]
#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod active;
pub mod entropy;
pub mod error;
pub mod gradient;
pub mod gridworld;
#[cfg(feature = "embedded-hal")]
pub mod hal;
pub mod likelihood;
pub mod map;
pub mod math;
pub mod mdp;
pub mod model;
pub mod observe;
pub mod random;
pub mod sampler;
pub mod solve;
pub mod workspace;

pub use error::{Error, Field};
pub use gradient::{Evaluation, Problem};
pub use likelihood::BoltzmannPolicy;
pub use map::{BoxPrior, MapOptions, MapState, MapStatus};
pub use mdp::{Demonstration, Mdp, Pair, Reward, RewardKind, TransitionStorage, Transitions};
pub use model::{GaussianBumps, Linear, Quadratic, RewardModel, Tabular};
pub use observe::Observer;
pub use solve::{SolveOptions, SolveReport, SolveStatus};
pub use workspace::{Workspace, WorkspaceMut};
