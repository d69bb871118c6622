//! The memory of an active-learning loop, computed before a line of firmware is written.
//!
//! [`LoopSizing`] holds the sizes that fix every buffer of [`crate::active::ActiveLearner`]
//! (states `S`, actions `A`, transition nonzeros, parameters `P`, the reward's length, the
//! entropy bins `K`, the queries per iteration `q`, the demonstration's capacity and how
//! many samples are kept), and its `const fn`s give
//!
//! - the element counts to declare the arrays with ([`summary_len`](LoopSizing::summary_len),
//!   [`workspace_f32_len`](LoopSizing::workspace_f32_len), ...), so a firmware's `static`
//!   is declared from the same numbers as it is checked against;
//! - the bytes of each buffer, as `core::mem::size_of` gives them for the owned types
//!   ([`Workspace`](crate::Workspace), [`TransitionStorage`](crate::TransitionStorage),
//!   [`DemoStore`](crate::active::DemoStore)) on the target it is compiled for;
//! - the totals: [`learner_bytes`](LoopSizing::learner_bytes) (everything the learner
//!   borrows) and [`total_bytes`](LoopSizing::total_bytes) (with the transitions, when they
//!   are built into RAM);
//! - the owned memory itself: [`learner_storage!`](crate::learner_storage) names the
//!   [`LearnerStorage`](crate::storage::LearnerStorage) of a plan, `learner_bytes` in size,
//!   which lends every buffer in one call.
//!
//! The formulas are the core's own: [`WorkspaceMut::f32_len`] and [`WorkspaceMut::u8_len`],
//! [`PosteriorSummary::required_len`], and the layouts of the owned types. The
//! integration test `core/tests/sizing.rs` checks every byte count against `size_of` of a
//! struct that holds the buffers, and builds a learner over it.
//!
//! What does not change the memory: the number of samples `N` and the algorithm. The
//! summary streams the samples (`S A K + 3 S A + S + reward_len` numbers however many), and both
//! algorithms need the same buffers (PolicyWalk solves its proposals into the proposal
//! workspace, the local sampler its samples). `N` costs memory only when each sample's `theta` and log
//! weight are kept ([`LoopSizing::kept_samples`]); it costs time in proportion (see the
//! crate docs' table). The stack is not counted here: the firmware example keeps it within
//! 4 KiB (`scripts/firmware-check` measures it on each board and fails past that on the
//! Cortex-M4F) by lending each workspace a `solve::PolicyRows` sized to the MDP
//! ([`policy_row_blocks`](LoopSizing::policy_row_blocks) blocks,
//! [`policy_rows_bytes`](LoopSizing::policy_rows_bytes) each, outside the plan).
//!
//! # Which grid fits which RAM
//!
//! A grid-world loop of the example firmware's kind ([`LoopSizing::grid`]: 4 actions, a
//! tabular state reward, Algorithm 2, 2 queries per iteration, room for 16 pairs), its padded
//! transitions built into RAM and a `solve::PolicyRows` of the MDP's size lent to each of its
//! two workspaces (the local sampler solves each sample into the proposal workspace),
//! with a stack reserve of 4 KiB. The figures are for 16-bit states ([`StateId`]
//! without `wide-states`, the firmware's).
//!
//! With the default features:
//!
//! | RAM | the largest grid, any `N` | its RAM without the stack | the largest `N` of kept samples on a 4 x 4 grid |
//! | --- | --- | --- | --- |
//! | 16 KiB | 3 x 3 | 8.1 KiB | - |
//! | 32 KiB | 6 x 6 | 25.2 KiB | 236 |
//! | 64 KiB | 9 x 9 | 53.5 KiB | 718 |
//! | 128 KiB | 14 x 14 | 113.0 KiB | 1682 |
//!
//! With the feature `small-ram`:
//!
//! | RAM | the largest grid, any `N` | its RAM without the stack | the largest `N` of kept samples on a 4 x 4 grid |
//! | --- | --- | --- | --- |
//! | 16 KiB | 4 x 4 | 10.5 KiB | 22 |
//! | 32 KiB | 6 x 6 | 23.4 KiB | 263 |
//! | 64 KiB | 9 x 9 | 51.8 KiB | 745 |
//! | 128 KiB | 14 x 14 | 110.9 KiB | 1708 |
//!
//! Each lent copy of the rows holds a copy of the values that the solvers sweep over (1 KiB
//! by default, 128 B with `small-ram`, which copies only MDPs of at most 32 states) and 136 B
//! a block of four states; past 128 states the rows hold no blocks (the evaluations read the
//! rows where they are), only the copy of the values, and with `small-ram` none is lent
//! there. Without lent rows the solvers keep their copies on the stack instead. `N` costs no memory unless each
//! sample's `theta` and log weight are kept ([`LoopSizing::kept_samples`], `4 (P + 1)` bytes a sample). The
//! integration test `core/tests/sizing.rs` recomputes both tables from the plans (on the
//! host: a 32-bit target's counts are a few bytes smaller), and the firmware check runs the
//! 4 x 4 learner with `small-ram` on a 16 KiB Cortex-M0 (QEMU's micro:bit): its stack and
//! statics are in `docs/EMBEDDED.md`.
//!
//! Every count saturates at `usize::MAX` instead of overflowing, so no call panics; in a
//! `const` an absurd size then fails the `static`'s declaration rather than wrapping.
//!
//! ```
//! use active_irl_core::sizing::LoopSizing;
//!
//! // The firmware example: an 8x8 grid world (4 actions, at most 4 successors a row), a
//! // tabular state reward, 10 bins, 2 queries per iteration, room for 16 pairs.
//! const PLAN: LoopSizing = LoopSizing {
//!     queries: 2,
//!     ..LoopSizing::new(64, 4, 64 * 4 * 4, 64, 16)
//! };
//! let mut summary = [0f32; PLAN.summary_len()];
//! assert_eq!(summary.len(), 64 * 4 * 10 + 3 * 64 * 4 + 64 + 64);
//! assert_eq!(PLAN.workspace_bytes(), 4 * (4 * 64 + 4 * 256) + 64);
//! // 30 KiB for the learner (4 KiB of it the MAP's L-BFGS pairs; to a few bytes: the
//! // demonstration store's length is a `usize`), 6 KiB more for the padded transitions
//! // when they are built into RAM (7 KiB in the general layout).
//! assert!((30_000..31_500).contains(&PLAN.learner_bytes()));
//! assert_eq!(PLAN.padded_transitions_bytes(), 64 * 4 * 4 * 6 + 8);
//! assert!((7_000..7_300).contains(&PLAN.transitions_bytes()));
//! // 3.2 KiB for rows lent to a workspace (16 blocks of four states, 2.2 KiB, and the copy
//! // of the values, 1 KiB, or 128 B with `small-ram`: it keeps the solvers' copies off the
//! // stack); none past 128 states, where policy evaluation does not copy the rows.
//! assert_eq!(PLAN.policy_row_blocks(), 16);
//! let copy = if cfg!(feature = "small-ram") { 128 } else { 1024 };
//! assert!((2_100 + copy..2_300 + copy).contains(&PLAN.policy_rows_bytes()));
//! # summary[0] = 1.0;
//! ```

use crate::mdp::{Pair, StateId};
use crate::summary::PosteriorSummary;
use crate::workspace::WorkspaceMut;
use core::mem::{align_of, size_of};

/// The largest MDP for which lent policy rows hold something: the rows of its policy (up to
/// `POLICY_ROWS_STATES` states) or the solvers' copy of its values (up to `SMALL_STATES`).
const LENT_ROWS_STATES: usize = {
    let (rows, values) = (crate::solve::POLICY_ROWS_STATES, crate::mdp::SMALL_STATES);
    if rows > values { rows } else { values }
};

/// The entropy criterion's bins `K` that [`LoopSizing::new`] assumes (the host's default).
pub const DEFAULT_BINS: usize = 10;

/// The sizes that fix the memory of an active-learning loop; see the [module](self) docs.
///
/// Build it with [`new`](Self::new) and change a field with the struct update syntax, in a
/// `const`:
///
/// ```
/// use active_irl_core::sizing::LoopSizing;
/// const PLAN: LoopSizing = LoopSizing { bins: 20, queries: 3, ..LoopSizing::new(100, 4, 1_600, 100, 40) };
/// assert_eq!(PLAN.summary_len(), 100 * 4 * 20 + 3 * 100 * 4 + 100 + 100);
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LoopSizing {
    /// The MDP's states `S`.
    pub states: usize,
    /// The MDP's actions `A`.
    pub actions: usize,
    /// The transitions' nonzeros (the `NNZ` of a [`TransitionStorage`](crate::TransitionStorage);
    /// for a built-in world at most `S A` times [`crate::worlds::MAX_SUCCESSORS`]).
    pub nonzeros: usize,
    /// The reward model's parameters `P` (`S` for a tabular state reward).
    pub params: usize,
    /// The length of the reward the summary averages (the likelihood's `reward_len`: `S`
    /// for a state reward, `S A` for a state-action reward; 0 for none).
    pub reward_len: usize,
    /// The entropy criterion's histogram bins `K`.
    pub bins: usize,
    /// The queries per iteration `q`.
    pub queries: usize,
    /// The capacity of the demonstration store: the initial pairs plus every answer.
    pub demo_capacity: usize,
    /// Samples whose `theta` and log weight are kept (`PosteriorBuffers::thetas` and
    /// `log_weights`): 0 (the default, not kept) or the inference's `N`.
    pub kept_samples: usize,
    /// Samples whose value losses are kept (`PosteriorBuffers::value_losses`, `S` each, for
    /// the value-at-risk criterion): 0 (the default) or the inference's `N`.
    pub value_loss_samples: usize,
    /// The MAP's L-BFGS memory `m` ([`MapOptions::memory`](crate::MapOptions::memory)); the
    /// pair buffer holds `2 m P` numbers.
    pub map_memory: usize,
}

impl LoopSizing {
    /// The workspaces the learner borrows: the posterior step's `solution` and `proposal`.
    pub const WORKSPACES: usize = 2;
    /// The `P`-vectors the learner borrows: `theta`, `grad`, `trial`, `proposal_theta`.
    pub const PARAM_VECTORS: usize = 4;

    /// The plan of a `side x side` grid world ([`crate::worlds::GridWorld`]: 4 actions, at
    /// most 4 successors a row) with a tabular state reward, `queries` queries per iteration
    /// and room for `demo_capacity` pairs: [`new`](Self::new) with `S = side^2`,
    /// `16 S` nonzeros and `P = S`.
    ///
    /// ```
    /// use active_irl_core::sizing::LoopSizing;
    /// let plan = LoopSizing::grid(8, 2, 16);
    /// assert_eq!(plan, LoopSizing { queries: 2, ..LoopSizing::new(64, 4, 1_024, 64, 16) });
    /// ```
    pub const fn grid(side: usize, queries: usize, demo_capacity: usize) -> Self {
        let s = side.saturating_mul(side);
        LoopSizing {
            queries,
            ..LoopSizing::new(s, 4, s.saturating_mul(16), s, demo_capacity)
        }
    }

    /// `S` states, `A` actions, `nonzeros` transition nonzeros, `P` parameters and room for
    /// `demo_capacity` demonstration pairs; a state reward (`reward_len = S`),
    /// [`DEFAULT_BINS`] bins, one query per iteration, no samples kept.
    pub const fn new(
        states: usize,
        actions: usize,
        nonzeros: usize,
        params: usize,
        demo_capacity: usize,
    ) -> Self {
        LoopSizing {
            states,
            actions,
            nonzeros,
            params,
            reward_len: states,
            bins: DEFAULT_BINS,
            queries: 1,
            demo_capacity,
            kept_samples: 0,
            value_loss_samples: 0,
            map_memory: crate::MapOptions::DEFAULT.memory as usize,
        }
    }

    // --- Element counts, to declare the arrays with. ---

    /// `S A`: the length of `Q*`, of the mean policy and of the transitions' run ends.
    pub const fn state_actions(&self) -> usize {
        self.states.saturating_mul(self.actions)
    }

    /// The `f32`s of one workspace: [`WorkspaceMut::f32_len`] (`4 S + 4 S A`).
    pub const fn workspace_f32_len(&self) -> usize {
        let limit = usize::MAX / 8;
        if self.states > limit || self.state_actions() > limit {
            return usize::MAX;
        }
        WorkspaceMut::f32_len(self.states, self.actions)
    }

    /// The bytes (`u8`) of one workspace: [`WorkspaceMut::u8_len`] (`S`).
    pub const fn workspace_u8_len(&self) -> usize {
        WorkspaceMut::u8_len(self.states)
    }

    /// The `f32`s of the posterior summary: [`PosteriorSummary::required_len`]
    /// (`S A K + 3 S A + S + reward_len`).
    pub const fn summary_len(&self) -> usize {
        let sa = self.state_actions();
        if sa.checked_mul(self.bins.saturating_add(3)).is_none() {
            return usize::MAX;
        }
        let len = PosteriorSummary::required_len(self.states, self.actions, self.bins, 0);
        len.saturating_add(self.reward_len)
    }

    /// The `f32`s of the MAP's L-BFGS pairs ([`crate::map::pairs_len`]: `2 m P`).
    pub const fn map_pairs_len(&self) -> usize {
        crate::map::pairs_len(self.params, self.map_memory)
    }

    // --- Bytes per buffer (on the target this is compiled for). ---

    /// One owned [`Workspace<S, A>`](crate::Workspace): its `f32`s and its policy bytes,
    /// padded to the `f32` alignment. The learner needs [`WORKSPACES`](Self::WORKSPACES).
    pub const fn workspace_bytes(&self) -> usize {
        let floats = self.workspace_f32_len().saturating_mul(size_of::<f32>());
        pad(
            floats.saturating_add(self.workspace_u8_len()),
            align_of::<f32>(),
        )
    }

    /// One `P`-vector of `f32`. The learner needs [`PARAM_VECTORS`](Self::PARAM_VECTORS).
    pub const fn param_vector_bytes(&self) -> usize {
        self.params.saturating_mul(size_of::<f32>())
    }

    /// The MAP's L-BFGS pairs: [`map_pairs_len`](Self::map_pairs_len) `f32`s.
    pub const fn map_pairs_bytes(&self) -> usize {
        self.map_pairs_len().saturating_mul(size_of::<f32>())
    }

    /// The learner's policy (`map_policy`): `S` bytes.
    pub const fn policy_bytes(&self) -> usize {
        self.states
    }

    /// The posterior summary's buffer: [`summary_len`](Self::summary_len) `f32`s.
    pub const fn summary_bytes(&self) -> usize {
        self.summary_len().saturating_mul(size_of::<f32>())
    }

    /// The mean policy `pi_D`: `S A` `f32`s.
    pub const fn mean_policy_bytes(&self) -> usize {
        self.state_actions().saturating_mul(size_of::<f32>())
    }

    /// One per-state vector of `f32` (the entropy `Hbar`, and again the criterion's scores).
    pub const fn state_vector_bytes(&self) -> usize {
        self.states.saturating_mul(size_of::<f32>())
    }

    /// The query states of one iteration: `q` [`StateId`]s.
    pub const fn queries_bytes(&self) -> usize {
        self.queries.saturating_mul(size_of::<StateId>())
    }

    /// The demonstration store, a [`DemoStore<N>`](crate::active::DemoStore) of
    /// `demo_capacity` pairs: its length (`usize`) and the pairs, padded to `usize`.
    pub const fn demonstration_bytes(&self) -> usize {
        let pairs = self.demo_capacity.saturating_mul(size_of::<Pair>());
        pad(
            pairs.saturating_add(size_of::<usize>()),
            align_of::<usize>(),
        )
    }

    /// The kept samples: `kept_samples` rows of `P` `f32`s (`thetas`) and `kept_samples`
    /// `f32` log weights; 0 when none are kept.
    pub const fn kept_samples_bytes(&self) -> usize {
        let rows = self
            .kept_samples
            .saturating_mul(self.params.saturating_add(1));
        rows.saturating_mul(size_of::<f32>())
    }

    /// The kept value losses: `value_loss_samples` rows of `S` `f32`s; 0 when none are kept.
    pub const fn value_losses_bytes(&self) -> usize {
        self.value_loss_samples
            .saturating_mul(self.states)
            .saturating_mul(size_of::<f32>())
    }

    /// A [`PaddedStorage<S, A>`](crate::mdp::PaddedStorage), the layout of MDPs whose rows
    /// have at most [`PADDED_WIDTH`](crate::mdp::PADDED_WIDTH) successors (the built-in
    /// worlds): `S A` rows of that many next states (`u16`) and probabilities (`f32`), and
    /// a `usize` count, padded to `usize`.
    pub const fn padded_transitions_bytes(&self) -> usize {
        let per_slot = size_of::<u16>() + size_of::<f32>();
        let arrays = self
            .state_actions()
            .saturating_mul(crate::mdp::PADDED_WIDTH)
            .saturating_mul(per_slot);
        pad(
            arrays.saturating_add(size_of::<usize>()),
            align_of::<usize>(),
        )
    }

    /// A [`TransitionStorage<S, A, NNZ>`](crate::TransitionStorage): the run ends
    /// (`S A` `u32`s), the next states (`NNZ` `u16`s), the probabilities (`NNZ` `f32`s) and
    /// two `usize` counts, padded to `usize`. In RAM when the MDP is built at run time; an
    /// MDP in `static` arrays (flash) needs the same bytes there instead, less the counts.
    pub const fn transitions_bytes(&self) -> usize {
        let run_end = self.state_actions().saturating_mul(size_of::<u32>());
        let per_nonzero = size_of::<u16>() + size_of::<f32>();
        let arrays = run_end.saturating_add(self.nonzeros.saturating_mul(per_nonzero));
        pad(
            arrays.saturating_add(2 * size_of::<usize>()),
            align_of::<usize>(),
        )
    }

    /// The blocks of a [`PolicyRows`](crate::solve::PolicyRows) that holds the rows of this
    /// plan's MDP under one policy ([`crate::solve::policy_blocks`]): declare lent rows as
    /// `PolicyRows<{ PLAN.policy_row_blocks() }>`. 0 past
    /// [`POLICY_ROWS_STATES`](crate::solve::POLICY_ROWS_STATES) states.
    pub const fn policy_row_blocks(&self) -> usize {
        crate::solve::policy_blocks(self.states)
    }

    /// One [`PolicyRows`](crate::solve::PolicyRows) of [`policy_row_blocks`](Self::policy_row_blocks)
    /// blocks, the rows a workspace may be lent ([`WorkspaceMut::with_policy_rows`]) so that
    /// PolicyWalk's proposals recopy only the rows of the states whose action or reward
    /// changed and the solvers keep their copy of the values off the stack:
    /// `size_of::<PolicyRows<{ PLAN.policy_row_blocks() }>>()` up to
    /// [`POLICY_ROWS_STATES`](crate::solve::POLICY_ROWS_STATES) states, and past that, while
    /// the solvers copy the MDP's values (up to 256 states; 32 with the feature `small-ram`),
    /// the rows without blocks (policy evaluation reads the rows where they are), for that
    /// copy; 0 past both (lent rows would stay unused). Not in [`learner_bytes`](Self::learner_bytes): lending is optional,
    /// and a loop that lends its two workspaces rows needs twice this on top.
    pub const fn policy_rows_bytes(&self) -> usize {
        use crate::solve::{PolicyBlock, PolicyRows};
        if self.states > LENT_ROWS_STATES {
            return 0;
        }
        let blocks = self
            .policy_row_blocks()
            .saturating_mul(size_of::<PolicyBlock>());
        pad(
            core::mem::offset_of!(PolicyRows<0>, blocks).saturating_add(blocks),
            align_of::<PolicyRows<0>>(),
        )
    }

    // --- Totals. ---

    /// Everything [`ActiveBuffers`](crate::active::ActiveBuffers) borrows, as one struct of
    /// the buffers above (two workspaces, four `P`-vectors, the MAP's pairs, the policy, the summary, the mean
    /// policy, the entropy, the scores, the queries, the demonstration store and the kept
    /// samples) is laid out: their sum padded to `usize`.
    pub const fn learner_bytes(&self) -> usize {
        let parts = [
            self.workspace_bytes().saturating_mul(Self::WORKSPACES),
            self.param_vector_bytes()
                .saturating_mul(Self::PARAM_VECTORS),
            self.map_pairs_bytes(),
            self.policy_bytes(),
            self.summary_bytes(),
            self.mean_policy_bytes(),
            self.state_vector_bytes().saturating_mul(2),
            self.queries_bytes(),
            self.demonstration_bytes(),
            self.kept_samples_bytes(),
            self.value_losses_bytes(),
        ];
        pad(sum(&parts), align_of::<usize>())
    }

    /// [`learner_bytes`](Self::learner_bytes) plus the
    /// [`transitions_bytes`](Self::transitions_bytes): the RAM of a loop whose MDP is built
    /// at run time (one struct of all the buffers, or the two apart: both are multiples of
    /// the `usize` alignment). The stack comes on top.
    pub const fn total_bytes(&self) -> usize {
        self.learner_bytes()
            .saturating_add(self.transitions_bytes())
    }
}

/// `n` rounded up to a multiple of `align` (a power of two), saturating.
const fn pad(n: usize, align: usize) -> usize {
    match n.checked_add(align - 1) {
        Some(m) => m & !(align - 1),
        None => usize::MAX,
    }
}

/// The saturating sum of `parts`.
const fn sum(parts: &[usize]) -> usize {
    let mut total = 0usize;
    let mut i = 0;
    while i < parts.len() {
        total = total.saturating_add(parts[i]);
        i += 1;
    }
    total
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn absurd_sizes_saturate() {
        let huge = LoopSizing::new(usize::MAX / 2, 255, usize::MAX, usize::MAX, usize::MAX);
        assert_eq!(huge.workspace_f32_len(), usize::MAX);
        assert_eq!(huge.summary_len(), usize::MAX);
        assert_eq!(huge.learner_bytes(), usize::MAX);
        assert_eq!(huge.total_bytes(), usize::MAX);
        assert_eq!(pad(usize::MAX - 1, 4), usize::MAX);
        // `S A` beyond the limit with few states: `4 (S A + S)` alone would not saturate.
        let wide = LoopSizing {
            states: 1,
            actions: usize::MAX / 8 + 1,
            ..LoopSizing::new(1, 4, 4, 1, 1)
        };
        assert_eq!(wide.workspace_f32_len(), usize::MAX);
    }

    #[test]
    fn the_sample_count_costs_memory_only_when_samples_are_kept() {
        let plan = LoopSizing::new(64, 4, 1_024, 64, 16);
        let kept = LoopSizing {
            kept_samples: 20,
            ..plan
        };
        assert_eq!(kept.learner_bytes() - plan.learner_bytes(), 20 * 65 * 4);
    }
}
