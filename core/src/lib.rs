//! # active-irl-core
#![no_std]
#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod error;
pub mod gridworld;
pub mod mdp;

pub use error::{Error, Field};
pub use mdp::{Demonstration, Mdp, Pair, Reward, RewardKind, TransitionStorage, Transitions};
