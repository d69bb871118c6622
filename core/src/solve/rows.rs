//! The rows of a small padded MDP under one policy ([`PolicyRows`]), in blocks of four states
//! that policy evaluation updates side by side.

use core::cell::Cell;
use core::ops::Range;

use super::evaluation::{PaddedEvaluation, divide_unless_by_one, stay_divisor};
use super::gauss_seidel::write_state;
use crate::mdp::{PADDED_WIDTH, SmallValues, Values, padded_off_self};

/// The state count up to which policy evaluation copies each state's row under the policy
/// into a [`PolicyRows`] (lent, or 5.3 KiB of stack), once an evaluation.
pub const POLICY_ROWS_STATES: usize = 128;

/// The blocks of a [`PolicyRows`] that holds the rows of MDPs of up to
/// [`POLICY_ROWS_STATES`] states, its default.
pub const POLICY_BLOCKS: usize = POLICY_ROWS_STATES / BLOCK_LANES;

/// The blocks the rows of an MDP of `states` states take (each half of the even/odd order
/// in blocks of four states): the smallest `BLOCKS` of a [`PolicyRows<BLOCKS>`](PolicyRows)
/// that holds them, 0 past [`POLICY_ROWS_STATES`] (those MDPs' evaluations read the rows
/// where they are).
pub const fn policy_blocks(states: usize) -> usize {
    if states > POLICY_ROWS_STATES {
        return 0;
    }
    states.div_ceil(2).div_ceil(BLOCK_LANES) + (states / 2).div_ceil(BLOCK_LANES)
}

/// The states of one [`PolicyBlock`]: four states of one half of [`EVALUATION_ORDER`](super::gauss_seidel::EVALUATION_ORDER),
/// updated side by side.
pub(super) const BLOCK_LANES: usize = 4;

/// Opaque: the element of a [`PolicyRows`]' storage, the rows of four states under one policy.
///
/// Four consecutive states of one half of the evaluation's even/odd order (`first`,
/// `first + 2`, ...), their rows under the policy ready for the sweep that solves each state's
/// self-loop, pair by pair across the states: next states, probabilities with the self-loop
/// zeroed, rewards and the divisors of the self-loops, and the states' actions under the
/// policy. A block of fewer states fills its other lanes with a row that reads state 0 with
/// probability 0 and is never written.
#[derive(Clone, Copy)]
pub struct PolicyBlock {
    next: [[u16; BLOCK_LANES]; PADDED_WIDTH],
    off_self: [[f32; BLOCK_LANES]; PADDED_WIDTH],
    reward: [f32; BLOCK_LANES],
    divisor: [f32; BLOCK_LANES],
    /// The policy's action in each lane's state.
    actions: [u8; BLOCK_LANES],
    first: u16,
    pub(super) lanes: u8,
    /// A state of the block reads one updated before it in the block. Without one, the
    /// sequential Gauss-Seidel updates read only values from before the block, and computing
    /// the block's states at once gives their bits.
    pub(super) dependent: bool,
}

impl PolicyBlock {
    /// No states: all zero bytes, so that [`PolicyRows::new`] is a fill with zeros in place
    /// (a lane past `lanes` computes `0 / 0` and is never written).
    const EMPTY: PolicyBlock = PolicyBlock {
        next: [[0; BLOCK_LANES]; PADDED_WIDTH],
        off_self: [[0.0; BLOCK_LANES]; PADDED_WIDTH],
        reward: [0.0; BLOCK_LANES],
        divisor: [0.0; BLOCK_LANES],
        actions: [0; BLOCK_LANES],
        first: 0,
        lanes: 0,
        dependent: false,
    };

    /// Whether a state of the block reads one updated before it in the block (2, 4, ...
    /// states back in its half).
    fn reads_an_earlier_lane(&self) -> bool {
        let first = usize::from(self.first);
        let lanes = usize::from(self.lanes).min(BLOCK_LANES);
        (1..lanes).any(|lane| {
            self.next.iter().any(|next| {
                let back = (first + 2 * lane).wrapping_sub(usize::from(next[lane]));
                back % 2 == 0 && back >= 2 && back <= 2 * lane
            })
        })
    }

    /// The new values of all lanes from `reads`: each lane's products added in pair order
    /// from the first, as [`padded_dot_gathered`](crate::mdp::padded_dot_gathered), then [`self_solved`](super::evaluation::self_solved)'s division. Written a
    /// pair at a time across the lanes, so that the compiler takes the lanes as one vector on
    /// the host (the same operations per lane, so the same bits as [`PolicyBlock::lane`]).
    #[inline(always)]
    fn lanes_at_once<V: Values + ?Sized>(&self, reads: &V, gamma: f32) -> [f32; BLOCK_LANES] {
        let (prob, next) = (&self.off_self, &self.next);
        // The gathered values first, then the arithmetic on whole arrays: vectors on the host.
        let mut values = [[0.0f32; BLOCK_LANES]; PADDED_WIDTH];
        for k in 0..PADDED_WIDTH {
            for lane in 0..BLOCK_LANES {
                values[k][lane] = reads.at(next[k][lane]);
            }
        }
        let mut acc = [0.0f32; BLOCK_LANES];
        for lane in 0..BLOCK_LANES {
            acc[lane] = prob[0][lane] * values[0][lane];
        }
        for k in 1..PADDED_WIDTH {
            for lane in 0..BLOCK_LANES {
                acc[lane] += prob[k][lane] * values[k][lane];
            }
        }
        let mut new = [0.0f32; BLOCK_LANES];
        for lane in 0..BLOCK_LANES {
            let numerator = self.reward[lane] + gamma * acc[lane];
            new[lane] = divide_unless_by_one(numerator, self.divisor[lane]);
        }
        new
    }

    /// The new value of lane `lane` from `reads` (the same operations as
    /// [`PolicyBlock::lanes_at_once`]).
    #[inline(always)]
    fn lane<V: Values + ?Sized>(&self, lane: usize, reads: &V, gamma: f32) -> f32 {
        let pair = |k: usize| {
            let p = self.off_self[k].get(lane).copied().unwrap_or(0.0);
            let y = self.next[k].get(lane).copied().unwrap_or(0);
            p * reads.at(y)
        };
        let mut acc = pair(0);
        for k in 1..PADDED_WIDTH {
            acc += pair(k);
        }
        let r = self.reward.get(lane).copied().unwrap_or(0.0);
        let d = self.divisor.get(lane).copied().unwrap_or(0.0);
        divide_unless_by_one(r + gamma * acc, d)
    }
}

/// Storage for a [`PolicyEvaluator`](super::PolicyEvaluator): the rows of a padded MDP of at
/// most `4 * BLOCKS` states (and [`POLICY_ROWS_STATES`]) under one policy, and the copy of
/// the values that the sweeps read (`const fn new()`, so a `static` or a local filled in
/// place). The default holds 128 states in 5.3 KiB; [`policy_blocks`] sizes one for a given
/// MDP (1.6 KiB for 16 states: the 1 KiB copy of the values and 136 B a block of four
/// states). The solvers borrow any size as a [`LentPolicyRows`]; rows too small for an MDP
/// are left unused by its evaluations, which then read the rows where they are (the same
/// bits). The rows are copied when the policy changes, in blocks of four states of
/// one half of the even/odd order, pair by pair across the states. The sweeps over them pick
/// no row by the action, read no reward through the action, and find no self-loop; they
/// gather the values, add the products and divide by the divisor (about 8 sweeps an
/// evaluation on the PolicyWalk bench, two evaluations a proposal), four states at once where
/// none of them reads another one's new value (every block of a grid world at least eight
/// wide), in state order within the block otherwise: the same operations in the same order as
/// the sweep over the MDP's rows, so the same bits.
pub type PolicyRows<const BLOCKS: usize = POLICY_BLOCKS> = PolicyRowsOf<[PolicyBlock; BLOCKS]>;

/// Policy rows of any size, as the solvers borrow them: a `&mut PolicyRows<BLOCKS>` is one.
pub type LentPolicyRows = PolicyRowsOf<[PolicyBlock]>;

/// The storage behind [`PolicyRows`] (`B` its blocks: an array, or a slice when lent).
pub struct PolicyRowsOf<B: ?Sized> {
    /// The blocks in use.
    pub(super) len: usize,
    /// Whether the blocks hold a policy's rows (its actions in the blocks); a
    /// [`PolicyEvaluator`](super::PolicyEvaluator) starts with `held` false.
    pub(super) held: bool,
    /// The states whose reward may differ from the one the rows hold (empty but for rows
    /// resumed by [`PolicyEvaluator::resume`](super::PolicyEvaluator::resume)): the next copy compares their rewards too.
    pub(super) reward_changed: Range<usize>,
    /// The values during an evaluation of a small MDP (each evaluation copies them in and
    /// back), and during a lent workspace's value iteration: not in a stack frame.
    pub(crate) values: SmallValues,
    pub(crate) blocks: B,
}

impl<B: ?Sized> core::fmt::Debug for PolicyRowsOf<B> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("PolicyRows")
            .field("blocks", &self.len)
            .field("held", &self.held)
            .finish()
    }
}

impl<const BLOCKS: usize> Default for PolicyRows<BLOCKS> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const BLOCKS: usize> PolicyRows<BLOCKS> {
    /// No rows (a `const fn`: a `static`, or a local filled in place).
    #[inline(always)]
    pub const fn new() -> Self {
        PolicyRowsOf {
            len: 0,
            held: false,
            reward_changed: 0..0,
            values: SmallValues::empty(),
            blocks: [PolicyBlock::EMPTY; BLOCKS],
        }
    }
}

/// Any size as the one the solvers borrow.
impl<const BLOCKS: usize> core::ops::Deref for PolicyRows<BLOCKS> {
    type Target = LentPolicyRows;
    fn deref(&self) -> &LentPolicyRows {
        self
    }
}

impl<const BLOCKS: usize> core::ops::DerefMut for PolicyRows<BLOCKS> {
    fn deref_mut(&mut self) -> &mut LentPolicyRows {
        self
    }
}

/// Block and lane of state `x` among `even_blocks` blocks of the even half.
#[inline(always)]
fn place(x: usize, even_blocks: usize) -> (usize, usize) {
    (
        (x % 2) * even_blocks + (x / 2) / BLOCK_LANES,
        (x / 2) % BLOCK_LANES,
    )
}

impl LentPolicyRows {
    /// Drops what the rows hold (they may be of another MDP now).
    pub(crate) fn forget(&mut self) {
        self.held = false;
    }

    /// Whether the rows hold a policy's rows.
    pub(crate) fn is_held(&self) -> bool {
        self.held
    }

    /// Takes `other`'s rows (field by field: a copy in place, not a clone moved in); holds
    /// nothing when they do not fit.
    pub(crate) fn copy_from(&mut self, other: &LentPolicyRows) {
        // The blocks in use only (25 of 32 at 100 states): the others are never read.
        let len = other.len;
        let (Some(to), Some(from)) = (self.blocks.get_mut(..len), other.blocks.get(..len)) else {
            self.held = false;
            return;
        };
        to.copy_from_slice(from);
        self.len = len;
        self.held = other.held;
        self.reward_changed = other.reward_changed.clone();
    }

    /// Whether the rows of an MDP of `states` states fit.
    pub(super) fn fits(&self, states: usize) -> bool {
        states <= POLICY_ROWS_STATES && policy_blocks(states) <= self.blocks.len()
    }

    /// Whether the rows hold `policy`'s (of the MDP they were copied from).
    pub(super) fn holds(&self, policy: &[u8]) -> bool {
        let even_blocks = policy.len().div_ceil(2).div_ceil(BLOCK_LANES);
        self.held
            && self.len == policy_blocks(policy.len())
            && policy.iter().enumerate().all(|(x, &action)| {
                let (b, lane) = place(x, even_blocks);
                self.blocks
                    .get(b)
                    .is_some_and(|block| block.actions.get(lane) == Some(&action))
            })
    }

    /// Takes the rows of `evaluation`'s policy (`rewards` holds each state's `width` reward
    /// entries, `pick` the policy's one): every state's unless `held`, else only those
    /// of the states whose action differs from the one held (the rows hold a policy of the
    /// same MDP) or, among the states `reward_changed` (those whose reward may differ from
    /// the one the rows hold), whose reward differs in its bits from the one held. False when
    /// the rows do not [`fit`](Self::fits), or when a row or reward is missing (validated
    /// inputs never are).
    #[inline(never)]
    pub(super) fn fill<'r>(
        &mut self,
        evaluation: PaddedEvaluation<'_>,
        rewards: &'r [f32],
        width: usize,
        pick: &impl Fn(&'r [f32], usize) -> Option<&'r f32>,
        held: bool,
        reward_changed: Range<usize>,
    ) -> bool {
        let states = evaluation.policy.len();
        if !self.fits(states) {
            return false;
        }
        let a_n = evaluation.a_n.max(1);
        // The even half's blocks come first ([`EVALUATION_ORDER`]).
        let even_blocks = states.div_ceil(2).div_ceil(BLOCK_LANES);
        let lanes = evaluation
            .policy
            .iter()
            .zip(rewards.chunks_exact(width.max(1)));
        // The blocks written, to look for reads within them afterwards.
        let mut touched = [false; POLICY_BLOCKS];
        for (x, (&action, r)) in lanes.enumerate() {
            let (b, lane) = place(x, even_blocks);
            let Some(block) = self.blocks.get_mut(b) else {
                return false;
            };
            // The held action, and a reward that cannot have changed: the held row (the
            // common case).
            let kept_action = held && block.actions.get(lane) == Some(&action);
            if kept_action && !reward_changed.contains(&x) {
                continue;
            }
            let a = action as usize;
            let Some(&reward) = pick(r, a) else {
                return false;
            };
            let held_reward = block.reward.get(lane).map(|r| r.to_bits());
            if kept_action && held_reward == Some(reward.to_bits()) {
                continue;
            }
            let at = x * a_n + a;
            let (Some(written), Some(next), Some(prob)) = (
                touched.get_mut(b),
                evaluation.rows.next.get(at),
                evaluation.rows.prob.get(at),
            ) else {
                return false;
            };
            *written = true;
            let (off_self, stay) = padded_off_self(next, prob, x);
            for k in 0..PADDED_WIDTH {
                block.next[k][lane] = next[k];
                block.off_self[k][lane] = off_self[k];
            }
            block.reward[lane] = reward;
            block.divisor[lane] = stay_divisor(evaluation.gamma, stay);
            block.actions[lane] = action;
            // A block's first state comes first (state order).
            if lane == 0 {
                block.first = x as u16;
            }
            if !held {
                block.lanes = lane as u8 + 1;
            }
        }
        self.len = even_blocks + (states / 2).div_ceil(BLOCK_LANES);
        for (block, _) in self.blocks.iter_mut().zip(touched).filter(|(_, t)| *t) {
            block.dependent = block.reads_an_earlier_lane();
        }
        true
    }

    /// The blocks in use, for [`sweep`]: a slice of no cells, which the sweep's writes to the
    /// values (cells of the same struct) cannot alias.
    pub(super) fn blocks(&self) -> &[PolicyBlock] {
        self.blocks.get(..self.len).unwrap_or(&[])
    }
}

/// One sweep in [`EVALUATION_ORDER`](super::gauss_seidel::EVALUATION_ORDER) of `cells` over
/// the [`PolicyRows::blocks`], reading `reads`; returns the largest change.
#[inline(always)]
pub(super) fn sweep<V: Values + ?Sized>(
    blocks: &[PolicyBlock],
    cells: &[Cell<f32>],
    reads: &V,
    gamma: f32,
) -> f32 {
    let mut residual = 0.0f32;
    for block in blocks {
        let first = usize::from(block.first);
        let lanes = usize::from(block.lanes);
        let Some(cells) = cells.get(first..) else {
            break;
        };
        if !block.dependent {
            let new = block.lanes_at_once(reads, gamma);
            // A whole block: its four cells at once, without a check each.
            if let (BLOCK_LANES, Some(cells)) = (lanes, cells.first_chunk::<7>()) {
                for (lane, value) in new.into_iter().enumerate() {
                    write_state(&cells[2 * lane], value, &mut residual);
                }
                continue;
            }
            for (lane, &value) in new.iter().enumerate().take(lanes) {
                if let Some(cell) = cells.get(2 * lane) {
                    write_state(cell, value, &mut residual);
                }
            }
        } else {
            for lane in 0..lanes {
                let value = block.lane(lane, reads, gamma);
                if let Some(cell) = cells.get(2 * lane) {
                    write_state(cell, value, &mut residual);
                }
            }
        }
    }
    residual
}
