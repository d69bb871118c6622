#![doc = include_str!("../README.md")]
//!
//! ## The pipeline, top-down
//!
//! 1. **An MDP** ([`mdp`]): [`Transitions::new_checked`] wraps sparse CSR-like slices (per
//!    state-action a run of `(next, p)`), checked once; [`Mdp`] adds `gamma`, [`Reward`] a
//!    state or state-action reward, [`Demonstration`] the expert's pairs. [`worlds`] builds
//!    the standard MDPs (grid world, chain, the paper's line) into caller buffers or a
//!    [`TransitionStorage`].
//! 2. **Its solution** ([`solve`]): Gauss-Seidel value iteration (the even states, then the
//!    odd ones) warm-started from the caller's values, stopped by a certified error bound
//!    (its status is true: converged, precision floor or iteration limit), `Q*`, the greedy
//!    policy (ties to the lowest action), policy evaluation (Gauss-Seidel in the same order,
//!    each state's self-loop solved within its update, without the division where there is
//!    none; a [`solve::PolicyEvaluator`] keeps a
//!    small MDP's rows under the policy in the caller's [`solve::PolicyRows`] from one
//!    evaluation to the next), the policy error.
//! 3. **The expert model** ([`boltzmann`], eq. 2): the [`BoltzmannPolicy`] of `Q*` with
//!    confidence `eta`, in log space, and the log-likelihood of a demonstration.
//! 4. **The extension points** ([`likelihood`], [`prior`]): a [`Likelihood`] with its
//!    [`LikelihoodGradient`], a [`Prior`], and the unnormalised [`LogPosterior`] (eq. 4) that
//!    ties them to a demonstration. The tabular MDP's likelihood is [`TabularLikelihood`] ([`tabular`]:
//!    an MDP, a reward model of [`model`] ([`Tabular`], [`Linear`], [`Quadratic`],
//!    [`GaussianBumps`]) and `eta`); its gradient (eqs. 6-8, [`gradient`]) solves the adjoint
//!    system `T^T mu = d` over the sparse transitions instead of forming `T^-1`. The priors
//!    are [`BoxPrior`] (the paper's), [`GmrfPrior`] (neighbouring rewards pulled together)
//!    and [`GaussianPrior`]. A host adds another model (the puddle world's fitted Q-iteration) with
//!    one `impl`.
//! 5. **The MAP reward** ([`map`], eqs. 4-5): projected L-BFGS ascent on the prior's box,
//!    one [`MapState::step`] at a time, with an [`Observer`].
//! 6. **The posterior** ([`sampler`], [`posterior`]): MCMC [`sampler::PolicyWalk`]
//!    (Algorithm 1; each proposal solved by [`Likelihood::solve_near_own`] from the chain's
//!    current state, an [`OwnSolution`], which for the tabular MDP reuses that state's `Q`
//!    and, in workspaces lent [`solve::PolicyRows`] by [`WorkspaceMut::with_policy_rows`],
//!    its copy of the policy's rows) or the fixed-size [`sampler::LocalSampler`] around the
//!    MAP (Algorithm 2), each a `step()` plus a loop; [`posterior::estimate`] is the one posterior step that
//!    every caller runs, with a [`Cost`] record of what it spent.
//! 7. **The query criterion** ([`summary`], [`query`], eqs. 10-11):
//!    [`summary::PosteriorSummary`] streams the samples into histograms of `pi(x, a)` and
//!    gives `Hbar(x)`, the mean policy (eq. 3) and its variance; a [`query::Criterion`]
//!    ([`query::Entropy`], the paper's; [`query::Random`], the baseline;
//!    [`query::InformationGain`] (BALD, the Reward-EIG), [`query::ValueAtRisk`] (ActiveVaR),
//!    [`query::ActionGap`], [`query::Variance`],
//!    [`query::Fresh`]) picks the queries.
//! 8. **The loop** ([`active`]): [`active::ActiveLearner::ask`] runs the posterior step and
//!    returns the query states, [`active::ActiveLearner::tell`] records an answer, and
//!    [`active::ActiveLearner::step`] asks an [`active::Expert`] in between. Under the
//!    `embedded-hal` feature, `hal::PinExpert` is an expert behind GPIO pins; under
//!    `embedded-hal-async`, `ActiveLearner::step_async` awaits an `active::AsyncExpert`, such
//!    as `hal::asynch::AsyncPinExpert`, from an async task.
//!
//! Memory is the caller's: a [`WorkspaceMut`] over slices (sized by
//! [`WorkspaceMut::f32_len`]) or an owned [`Workspace`] whose `const fn new()` fits a
//! `static`; for a whole learner, a [`LearnerStorage`] ([`storage`]) declared from a
//! [`sizing::LoopSizing`] lends every buffer in one call. Randomness is the caller's too ([`random`], any `rand_core::Rng`), so one seed
//! gives the same queries on every platform. Every `exp` and `ln` goes through [`math`]
//! (`libm`, or `micromath` under `fast-math`).
//!
//! ## Example: the gradient of a demonstration's log-likelihood
//!
//! ```
//! use active_irl_core::worlds::{Chain, World};
//! use active_irl_core::{Demonstration, Mdp, Pair, TabularLikelihood, RewardKind, Tabular, Transitions, WorkspaceMut};
//!
//! // A 3-state chain (moves L/R, walls at the ends), built into caller buffers.
//! let chain = Chain::new_checked(3)?;
//! let (mut run_end, mut next, mut prob) = ([0u32; 6], [0u16; 6], [0f32; 6]);
//! let nnz = chain.build(&mut run_end, &mut next, &mut prob)?;
//! let mdp = Mdp::new_checked(Transitions::new_checked(3, 2, &run_end, &next[..nnz], &prob[..nnz])?, 0.9)?;
//!
//! // The expert went right twice; the reward is tabular over the states.
//! let pairs = [Pair { state: 0, action: 1 }, Pair { state: 1, action: 1 }];
//! let demo = Demonstration::new_checked(&mdp, &pairs)?;
//! let problem = TabularLikelihood::new_checked(mdp, Tabular::new(RewardKind::State, 3, 2), 2.0)?;
//!
//! let mut floats = [0f32; WorkspaceMut::f32_len(3, 2)];
//! let mut bytes = [0u8; WorkspaceMut::u8_len(3)];
//! let mut ws = WorkspaceMut::from_slices(3, 2, &mut floats, &mut bytes)?;
//! let reward = [0.0, 0.0, 1.0];
//! let mut gradient = [0f32; 3];
//! let eval = problem.evaluate(&reward, &mut ws, &demo, Some(&mut gradient))?;
//! assert!(eval.log_likelihood < 0.0);
//! assert_eq!(ws.policy(), &[1, 1, 1]); // right, everywhere
//! assert!(gradient[2] > 0.0); // more reward at the right end explains "right" better
//! # Ok::<(), active_irl_core::Error>(())
//! ```
#![no_std]
#![forbid(unsafe_code)]
#![deny(missing_docs)]
#![cfg_attr(docsrs, feature(doc_cfg))]

pub mod active;
pub mod boltzmann;
pub mod error;
pub mod gradient;
#[cfg(feature = "embedded-hal")]
#[cfg_attr(docsrs, doc(cfg(feature = "embedded-hal")))]
pub mod hal;
pub mod likelihood;
pub mod map;
pub mod math;
pub mod mdp;
pub mod model;
pub mod observe;
pub mod posterior;
pub mod prior;
pub mod query;
pub mod random;
pub mod sampler;
pub mod sizing;
pub mod solve;
pub mod storage;
pub mod summary;
pub mod tabular;
pub mod workspace;
pub mod worlds;

pub use boltzmann::BoltzmannPolicy;
pub use error::{Error, Field};
pub use likelihood::{Cost, Likelihood, LikelihoodGradient, LogPosterior, OwnSolution};
pub use map::{MapOptions, MapState, MapStatus};
pub use mdp::{
    Demonstration, MAX_STATE_ID, Mdp, Pair, Reward, RewardKind, StateId, TransitionStorage,
    Transitions,
};
pub use model::{GaussianBumps, Linear, Quadratic, RewardModel, Tabular};
pub use observe::Observer;
pub use prior::{BoxPrior, GaussianPrior, GmrfPrior, Neighbours, PerParameter, Prior};
pub use solve::{SolveOptions, SolveReport, SolveStatus};
pub use storage::LearnerStorage;
pub use tabular::{Evaluation, TabularLikelihood};
pub use workspace::{Workspace, WorkspaceMut};
