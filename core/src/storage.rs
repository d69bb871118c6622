//! Owned memory of one active learner: [`LearnerStorage`], every buffer that
//! [`ActiveBuffers`] borrows, declared from a [`LoopSizing`] and lent in one call.
//!
//! Its `const fn new()` zeroes it, so a firmware `static` holds it (in `.bss`); a host may
//! put it in a `Box`. [`lend`](LearnerStorage::lend) checks it against the plan and lends
//! the buffers of a learner over the tabular likelihood ([`crate::TabularLikelihood`], whose
//! solutions are [`WorkspaceMut`]s). The [`learner_storage!`](crate::learner_storage) macro
//! names the type of a plan, so the sizes are written once:
//!
//! ```
//! use active_irl_core::sizing::LoopSizing;
//! use active_irl_core::storage::LearnerStorage;
//!
//! const PLAN: LoopSizing = LoopSizing { queries: 2, ..LoopSizing::new(64, 4, 1_024, 64, 16) };
//! static MEMORY: active_irl_core::learner_storage!(PLAN) = LearnerStorage::new();
//! // The storage is the plan, byte for byte.
//! assert_eq!(core::mem::size_of_val(&MEMORY), PLAN.learner_bytes());
//! ```
//!
//! Memory that is not a fixed-size array (`Vec`s sized at run time), or the solutions of
//! another [`Likelihood`](crate::Likelihood) (the puddle world's fitted Q-iteration), go
//! through the lower-level [`PosteriorBuffers::new`] and its `with_` methods instead, and an
//! [`ActiveBuffers`] of those.
//!
//! The storage holds no kept samples (the plan's `kept_samples` and `value_loss_samples`):
//! a caller who keeps them lends its own buffers on top, through
//! [`PosteriorBuffers::with_thetas`] and the like on the lent `posterior`.

use crate::active::{ActiveBuffers, DemoStore};
use crate::error::{Error, Field};
use crate::mdp::StateId;
use crate::posterior::PosteriorBuffers;
use crate::sizing::LoopSizing;
use crate::summary::PosteriorSummary;
use crate::workspace::{Workspace, WorkspaceMut};

/// Every buffer of one active learner over an MDP of `S` states and `A` actions, a reward
/// model of `P` parameters, a summary of `F` numbers ([`LoopSizing::summary_len`]), the
/// MAP's `M` L-BFGS numbers ([`LoopSizing::map_pairs_len`]), `Q` queries per iteration and
/// room for `D` demonstration pairs. Name the type of a plan with
/// [`learner_storage!`](crate::learner_storage); see the [module](self) docs.
///
/// Its size is [`LoopSizing::learner_bytes`] of its plan (without kept samples).
#[derive(Clone, Debug)]
pub struct LearnerStorage<
    const S: usize,
    const A: usize,
    const P: usize,
    const F: usize,
    const M: usize,
    const Q: usize,
    const D: usize,
> {
    solution: Workspace<S, A>,
    proposal: Workspace<S, A>,
    theta: [f32; P],
    grad: [f32; P],
    trial: [f32; P],
    proposal_theta: [f32; P],
    map_pairs: [f32; M],
    map_policy: [u8; S],
    summary: [f32; F],
    mean_policy: [[f32; A]; S],
    entropy: [f32; S],
    scores: [f32; S],
    queries: [StateId; Q],
    demonstration: DemoStore<D>,
}

impl<
    const S: usize,
    const A: usize,
    const P: usize,
    const F: usize,
    const M: usize,
    const Q: usize,
    const D: usize,
> LearnerStorage<S, A, P, F, M, Q, D>
{
    /// Zeroed storage with an empty demonstration.
    pub const fn new() -> Self {
        LearnerStorage {
            solution: Workspace::new(),
            proposal: Workspace::new(),
            theta: [0.0; P],
            grad: [0.0; P],
            trial: [0.0; P],
            proposal_theta: [0.0; P],
            map_pairs: [0.0; M],
            map_policy: [0; S],
            summary: [0.0; F],
            mean_policy: [[0.0; A]; S],
            entropy: [0.0; S],
            scores: [0.0; S],
            queries: [0; Q],
            demonstration: DemoStore::new(),
        }
    }

    /// Lends every buffer of a learner planned by `plan`, for
    /// [`ActiveLearner::new_checked`](crate::active::ActiveLearner::new_checked): the
    /// workspaces with their warm starts forgotten ([`WorkspaceMut::reset`]), the
    /// demonstration emptied (push the initial pairs into `demonstration`), `theta` as it is
    /// (write the start into `posterior.theta`), the MAP policy kept (the learner's policy),
    /// no samples kept.
    ///
    /// Fails with [`Error::Shape`] when `plan` does not give the storage's sizes (the field
    /// says which: states, actions, parameters (`Theta`), the summary or the MAP's pairs
    /// (`Buffer`), the queries (`Option`), the demonstration's capacity (`Samples`)), or
    /// when the summary refuses the plan's bins.
    pub fn lend(
        &mut self,
        plan: &LoopSizing,
    ) -> Result<ActiveBuffers<'_, WorkspaceMut<'_>>, Error> {
        Self::check(plan)?;
        let summary =
            PosteriorSummary::new_checked(S, A, plan.bins, plan.reward_len, &mut self.summary)?;
        let (mut solution, mut proposal) = (self.solution.view(), self.proposal.view());
        solution.reset();
        proposal.reset();
        self.demonstration.clear();
        let posterior = PosteriorBuffers::new(
            solution,
            proposal,
            &mut self.theta,
            &mut self.proposal_theta,
            summary,
        )
        .with_map(&mut self.grad, &mut self.trial, &mut self.map_pairs)
        .with_map_policy(&mut self.map_policy);
        Ok(ActiveBuffers {
            posterior,
            mean_policy: self.mean_policy.as_flattened_mut(),
            entropy: &mut self.entropy,
            scores: &mut self.scores,
            queries: &mut self.queries,
            demonstration: self.demonstration.as_mut_view(),
        })
    }

    /// Checks that `plan` gives the storage's sizes.
    fn check(plan: &LoopSizing) -> Result<(), Error> {
        let sizes = [
            (Field::NumStates, plan.states, S),
            (Field::NumActions, plan.actions, A),
            (Field::Theta, plan.params, P),
            (Field::Buffer, plan.summary_len(), F),
            (Field::Buffer, plan.map_pairs_len(), M),
            (Field::Option, plan.queries, Q),
            (Field::Samples, plan.demo_capacity, D),
        ];
        for (field, expected, got) in sizes {
            if expected != got {
                return Err(Error::Shape {
                    field,
                    expected,
                    got,
                });
            }
        }
        Ok(())
    }
}

impl<
    const S: usize,
    const A: usize,
    const P: usize,
    const F: usize,
    const M: usize,
    const Q: usize,
    const D: usize,
> Default for LearnerStorage<S, A, P, F, M, Q, D>
{
    fn default() -> Self {
        Self::new()
    }
}

/// The [`LearnerStorage`](crate::storage::LearnerStorage) type of a plan (a `const`
/// [`LoopSizing`](crate::sizing::LoopSizing)): its states, actions, parameters, summary
/// length, MAP pairs, queries and demonstration capacity, in that order.
///
/// ```
/// use active_irl_core::sizing::LoopSizing;
///
/// const PLAN: LoopSizing = LoopSizing::new(5, 2, 10, 5, 8);
/// type Memory = active_irl_core::learner_storage!(PLAN);
/// let mut memory = Memory::new();
/// let buffers = memory.lend(&PLAN)?;
/// assert_eq!(buffers.queries.len(), 1);
/// # Ok::<(), active_irl_core::Error>(())
/// ```
#[macro_export]
macro_rules! learner_storage {
    ($plan:expr) => {
        $crate::storage::LearnerStorage<
            { $plan.states },
            { $plan.actions },
            { $plan.params },
            { $plan.summary_len() },
            { $plan.map_pairs_len() },
            { $plan.queries },
            { $plan.demo_capacity },
        >
    };
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mdp::Pair;

    const PLAN: LoopSizing = LoopSizing {
        queries: 2,
        ..LoopSizing::new(6, 3, 18, 6, 4)
    };
    type Memory = crate::learner_storage!(PLAN);

    #[test]
    fn lends_buffers_of_the_plan() {
        let mut memory = Memory::new();
        let buffers = memory.lend(&PLAN).unwrap();
        let p = &buffers.posterior;
        for buffer in [&*p.theta, &*p.grad, &*p.trial, &*p.proposal_theta] {
            assert_eq!(buffer.len(), 6);
        }
        assert_eq!(p.map_pairs.len(), PLAN.map_pairs_len());
        assert_eq!(p.map_policy.len(), 6);
        assert!(p.thetas.is_empty() && p.log_weights.is_empty() && p.value_losses.is_empty());
        assert_eq!((p.summary.num_states(), p.summary.num_actions()), (6, 3));
        assert_eq!(buffers.mean_policy.len(), 18);
        assert_eq!((buffers.entropy.len(), buffers.scores.len()), (6, 6));
        assert_eq!(buffers.queries.len(), 2);
        assert_eq!(buffers.demonstration.capacity(), 4);
        assert_eq!(core::mem::size_of::<Memory>(), PLAN.learner_bytes());
    }

    #[test]
    fn refuses_another_plan_with_the_field_that_differs() {
        let mut memory = Memory::new();
        let field = |plan: LoopSizing, memory: &mut Memory| match memory.lend(&plan) {
            Err(Error::Shape { field, .. }) => Some(field),
            _ => None,
        };
        let cases = [
            (LoopSizing { states: 5, ..PLAN }, Field::NumStates),
            (LoopSizing { actions: 4, ..PLAN }, Field::NumActions),
            (LoopSizing { params: 7, ..PLAN }, Field::Theta),
            (LoopSizing { bins: 9, ..PLAN }, Field::Buffer),
            (
                LoopSizing {
                    map_memory: 2,
                    ..PLAN
                },
                Field::Buffer,
            ),
            (LoopSizing { queries: 1, ..PLAN }, Field::Option),
            (
                LoopSizing {
                    demo_capacity: 5,
                    ..PLAN
                },
                Field::Samples,
            ),
        ];
        for (plan, expected) in cases {
            assert_eq!(field(plan, &mut memory), Some(expected), "{plan:?}");
        }
    }

    #[test]
    fn every_lend_starts_a_new_learner() {
        let mut memory = Memory::new();
        let buffers = memory.lend(&PLAN).unwrap();
        buffers
            .demonstration
            .push(Pair {
                state: 1,
                action: 2,
            })
            .unwrap();
        let mut solution = buffers.posterior.solution;
        solution.set_values(&[1.0; 6]).unwrap();
        let buffers = memory.lend(&PLAN).unwrap();
        assert!(buffers.demonstration.is_empty());
        assert_eq!(buffers.posterior.solution.values(), &[0.0; 6]);
    }
}
