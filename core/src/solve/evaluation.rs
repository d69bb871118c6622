//! Policy evaluation: [`evaluate_policy`] and the [`PolicyEvaluator`] that keeps a small
//! MDP's rows under the policy, with the Gauss-Seidel sweeps that solve each state's
//! self-loop, per layout of the transitions.

use core::cell::Cell;
use core::ops::{ControlFlow, Range};
use core::slice::ChunksExact;

use super::gauss_seidel::{AllStates, BLOCKED_ORDER_PAST, SweepStates, write_state};
use super::greedy::check_actions;
use super::rows::{LentPolicyRows, PolicyBlock, PolicyRows, sweep};
use super::scan::{max_abs, max_abs_cells};
use super::stop::{
    SolveOptions, SolveReport, Stagnation, ValuesScale, certificate_factor, stop_status,
    stop_threshold,
};
use crate::error::{Error, Field, check_finite, check_len};
#[cfg(feature = "wide-states")]
use crate::mdp::SharedRows;
use crate::mdp::{
    LayoutRows, MAX_STATES, Mdp, PADDED_WIDTH, PaddedRows, Reward, RewardKind, Rows, SmallValues,
    StateIndex, Values, padded_dot_off_self,
};

// The 16-bit layouts hold at most `MAX_STATES` states, never past the blocked order's limit:
// their sweeps take the plain order (`AllStates`) without a choice, the wide layouts' that of
// `past_blocked_order` (`wide_csr_evaluation`, `wide_padded_evaluation`).
const _: () = assert!(MAX_STATES <= BLOCKED_ORDER_PAST);

/// Evaluates a fixed deterministic policy: `V(x) = r(x,pi(x)) + gamma sum_y P(x,y) V(y)`,
/// iterated in place from the given `values` by Gauss-Seidel: each state sees the values
/// already updated in this sweep (no second buffer, and about half the sweeps of Jacobi on
/// grid-worlds), the even states first, then the odd ones, so that no state waits on the one
/// written just before it, and each state's equation solved for its own value, the self-loop
/// `P(x, x)` included (`self_solved`: half the sweeps again where the policy runs into a
/// wall). The stop rule is value iteration's: this operator is a `gamma`-contraction in the
/// max norm too, with `V^pi` its fixed point.
///
/// One [`PolicyEvaluator::evaluate`]; a caller that evaluates the same policy again (a
/// loose evaluation, then a tight one) keeps a [`PolicyEvaluator`] instead, which copies the
/// policy's rows once.
// Not inlined: its rows stay in its own frame, not in a caller's for its whole life.
#[inline(never)]
pub fn evaluate_policy(
    mdp: &Mdp<'_>,
    reward: Reward<'_>,
    policy: &[u8],
    values: &mut [f32],
    options: SolveOptions,
) -> Result<SolveReport, Error> {
    // In place: one copy of the rows in the frame, not a second one moved out of a
    // constructor.
    let mut rows: PolicyRows = PolicyRows::new();
    PolicyEvaluator::new(mdp, reward, &mut rows).evaluate(policy, values, options)
}

/// Policy evaluation ([`evaluate_policy`]) of one MDP and reward, for one policy after
/// another, in the caller's [`PolicyRows`]: for a padded MDP of at most 128 states it copies
/// the rows under the policy there and evaluates the same policy again from that copy, so a
/// second evaluation of an unchanged policy (as [`crate::Likelihood::solve_near`] runs them:
/// a loose one, then a tight one) copies nothing, and one of a policy changed in a few states
/// (an improvement step) recopies only their rows. Each evaluation gives the bits of
/// [`evaluate_policy`].
#[derive(Debug)]
pub struct PolicyEvaluator<'m, 'r> {
    mdp: Mdp<'m>,
    reward: Reward<'m>,
    pub(super) rows: &'r mut LentPolicyRows,
}

impl<'m, 'r> PolicyEvaluator<'m, 'r> {
    /// An evaluator of policies of `mdp` under `reward` (checked at each evaluation), its
    /// copies of the rows in `rows` (whatever they held is dropped).
    pub fn new(mdp: &Mdp<'m>, reward: Reward<'m>, rows: &'r mut LentPolicyRows) -> Self {
        rows.held = false;
        PolicyEvaluator {
            mdp: *mdp,
            reward,
            rows,
        }
    }

    /// An evaluator over rows that hold a policy's rows of this same `mdp` under another
    /// reward, equal to `reward` outside the states `reward_changed` (what
    /// [`crate::Likelihood::solve_near_own`] knows of its `near`): the first copy recopies
    /// only the states whose action changed, or whose reward in `reward_changed` did. Rows of
    /// another MDP, or a range that misses a changed reward, would give wrong values, so this
    /// is not public.
    pub(crate) fn resume(
        mdp: &Mdp<'m>,
        reward: Reward<'m>,
        rows: &'r mut LentPolicyRows,
        reward_changed: Range<usize>,
    ) -> Self {
        rows.reward_changed = reward_changed;
        PolicyEvaluator {
            mdp: *mdp,
            reward,
            rows,
        }
    }

    /// The copy of a small MDP's values in the rows, for another solver to use while it
    /// evaluates nothing (scratch: whatever it holds is overwritten).
    pub(crate) fn values_scratch(&mut self) -> &mut SmallValues {
        &mut self.rows.values
    }

    /// Evaluates `policy` in place from `values` ([`evaluate_policy`]). Checks: the reward's
    /// length, `policy` and `values` of length `S`, the actions below `A`, `values` finite.
    pub fn evaluate(
        &mut self,
        policy: &[u8],
        values: &mut [f32],
        options: SolveOptions,
    ) -> Result<SolveReport, Error> {
        let (mdp, reward) = (&self.mdp, self.reward);
        options.check()?;
        let (s, a_n) = (mdp.num_states(), mdp.num_actions());
        check_len(Field::Reward, reward.values(), reward.kind().len(s, a_n))?;
        check_len(Field::Policy, policy, s)?;
        check_len(Field::Values, values, s)?;
        check_finite(Field::Values, values)?;
        check_actions(policy, a_n)?;
        let gamma = mdp.gamma();
        let threshold = stop_threshold(options.tolerance, gamma);
        let reward_scale = max_abs(reward.values());
        let r = reward.values();
        let limits = (gamma, threshold, reward_scale, options.max_iterations);
        let report = match (reward.kind(), mdp.transitions().layout_rows()) {
            (RewardKind::State, LayoutRows::Padded(rows)) => {
                let sweep = PaddedEvaluation {
                    rows,
                    a_n,
                    gamma,
                    policy,
                };
                let held = self.rows_for(sweep, r, 1, &|r, _| r.first()).is_some();
                let lent = self.lent(held, values);
                sweep.run(lent, values, r, 1, |r, _| r.first(), limits)
            }
            (RewardKind::StateAction, LayoutRows::Padded(rows)) => {
                let sweep = PaddedEvaluation {
                    rows,
                    a_n,
                    gamma,
                    policy,
                };
                let held = self.rows_for(sweep, r, a_n, &|r, a| r.get(a)).is_some();
                let lent = self.lent(held, values);
                sweep.run(lent, values, r, a_n, |r, a| r.get(a), limits)
            }
            (_, LayoutRows::Csr(rows)) => {
                rows_evaluation(rows, (&reward, a_n, policy), values, limits, AllStates)
            }
            (_, LayoutRows::Chunked(rows)) => {
                rows_evaluation(rows, (&reward, a_n, policy), values, limits, AllStates)
            }
            // The wide layouts' MDPs are past the held rows' size: the rows' sweep for the
            // CSR one, the padded kernel straight over the rows for the padded one.
            #[cfg(feature = "wide-states")]
            (_, LayoutRows::WideCsr(rows)) => {
                wide_csr_evaluation(rows, (&reward, a_n, policy), values, limits)
            }
            #[cfg(feature = "wide-states")]
            (kind, LayoutRows::WidePadded(rows)) => {
                let of_policy = (a_n, gamma, policy);
                wide_padded_evaluation(rows, of_policy, (kind, r), values, limits)
            }
            #[cfg(feature = "wide-states")]
            (kind, LayoutRows::WideShared(rows)) => {
                let of_policy = (a_n, gamma, policy);
                wide_padded_evaluation(rows, of_policy, (kind, r), values, limits)
            }
        };
        Ok(report)
    }

    /// The rows (when `held`: they hold the policy's) and a copy of `values` in them (for an
    /// MDP of at most `SMALL_STATES` states, 256 by default), for
    /// [`PaddedEvaluation::run`].
    #[inline(always)]
    fn lent(
        &mut self,
        held: bool,
        values: &[f32],
    ) -> (Option<&[PolicyBlock]>, Option<&SmallValues>) {
        let small = self.rows.values.fill(values);
        let rows = &*self.rows;
        (held.then(|| rows.blocks()), small.then_some(&rows.values))
    }

    /// The rows of `evaluation`'s policy: those held when they are that policy's, else copied
    /// now; `None` for an MDP of more than [`POLICY_ROWS_STATES`](super::POLICY_ROWS_STATES) states, or more than the
    /// rows hold.
    #[inline(always)]
    fn rows_for<'v>(
        &mut self,
        evaluation: PaddedEvaluation<'_>,
        rewards: &'v [f32],
        width: usize,
        pick: &impl Fn(&'v [f32], usize) -> Option<&'v f32>,
    ) -> Option<&LentPolicyRows> {
        let rows = &mut *self.rows;
        let policy = evaluation.policy;
        if !rows.fits(policy.len()) {
            return None;
        }
        if !rows.reward_changed.is_empty() || !rows.holds(policy) {
            // A policy changed in a few states (an improvement step) copies only their rows.
            let held = rows.held;
            rows.held = false;
            let reward_changed = core::mem::replace(&mut rows.reward_changed, 0..0);
            if !rows.fill(evaluation, rewards, width, pick, held, reward_changed) {
                return None;
            }
            rows.held = true;
        }
        Some(rows)
    }
}

/// Policy-evaluation sweeps of `cells` until a status: `sweep` runs one and returns its
/// change (checked inputs).
///
/// The precision-floor test takes `max |V|` only when a [`ValuesScale`] bound could pass it.
#[inline(always)]
fn evaluation_sweeps(
    cells: &[Cell<f32>],
    (gamma, threshold, reward_scale, max_iterations): (f32, f32, f32, u32),
    mut sweep: impl FnMut() -> f32,
) -> SolveReport {
    let mut iterations = 0;
    let mut stagnation = Stagnation::new();
    let mut values_scale = ValuesScale::new(max_abs_cells(cells));
    loop {
        let residual = sweep();
        iterations += 1;
        let stalled = stagnation.stalled(residual);
        values_scale.add(residual);
        let floor = values_scale.at_floor(residual, reward_scale, stalled, || max_abs_cells(cells));
        if let Some(status) = stop_status(residual <= threshold, floor, iterations, max_iterations)
        {
            return SolveReport {
                error_bound: certificate_factor(gamma) * residual,
                status,
                iterations,
                residual,
            };
        }
    }
}

/// Policy evaluation over the padded layout's rows `R` (16-bit next states, or 32-bit ones),
/// or the shared layout's ([`EvaluationRows`]).
#[derive(Clone, Copy)]
pub(super) struct PaddedEvaluation<'a, R = PaddedRows<'a>> {
    pub(super) rows: R,
    pub(super) a_n: usize,
    pub(super) gamma: f32,
    pub(super) policy: &'a [u8],
}

impl PaddedEvaluation<'_> {
    /// Sweeps `values` until a status (`rewards` holds each state's `width` reward entries,
    /// `pick` the policy's one), through `small`, a [`SmallValues`] copy of them (lent with the
    /// rows), when the MDP is small enough. Not inlined: the blocks come as an argument of no
    /// cells, which the compiler then knows the writes to the values do not alias.
    #[inline(never)]
    fn run<'r>(
        self,
        (rows, small): (Option<&[PolicyBlock]>, Option<&SmallValues>),
        values: &mut [f32],
        rewards: &'r [f32],
        width: usize,
        pick: impl Fn(&'r [f32], usize) -> Option<&'r f32>,
        limits: (f32, f32, f32, u32),
    ) -> SolveReport {
        if let Some(small) = small {
            let cells = small.cells();
            let report = match rows {
                Some(rows) => {
                    evaluation_sweeps(cells, limits, || sweep(rows, cells, small, self.gamma))
                }
                None => evaluation_sweeps(cells, limits, || {
                    self.sweep(cells, small, (rewards, width, &pick), AllStates)
                }),
            };
            small.store(values);
            report
        } else {
            let cells = Cell::from_mut(values).as_slice_of_cells();
            evaluation_sweeps(cells, limits, || {
                self.sweep(cells, cells, (rewards, width, &pick), AllStates)
            })
        }
    }
}

impl<R: EvaluationRows> PaddedEvaluation<'_, R> {
    /// One Gauss-Seidel sweep of `V(x) = r(x, pi(x)) + gamma E_{pi(x)}[V]` in
    /// [`EVALUATION_ORDER`](super::gauss_seidel::EVALUATION_ORDER), each state's self-loop solved ([`self_solved`]); returns the
    /// largest change. Four actions (the grid-worlds') take each state's rows as
    /// a fixed-size array and the action as `a & 3` (the policy's actions are below 4,
    /// checked), so that the row is picked without a bounds check and the arrays are walked
    /// at a constant stride.
    #[inline(always)]
    fn sweep<'r, V: Values + ?Sized>(
        self,
        cells: &[Cell<f32>],
        reads: &V,
        (rewards, width, pick): (
            &'r [f32],
            usize,
            &impl Fn(&'r [f32], usize) -> Option<&'r f32>,
        ),
        order: impl SweepStates,
    ) -> f32 {
        // `width >= 1` (checked); `max(1)` here, where the chunks are made, lets the compiler
        // drop the zero-size and division panics (also those of `zip`'s length).
        let rewards = rewards.chunks_exact(width.max(1));
        let sweep = PolicySweep {
            cells,
            reads,
            policy: self.policy,
            gamma: self.gamma,
        };
        self.rows
            .sweep_states(sweep, self.a_n, rewards, pick, order)
    }
}

/// The rows of a padded layout as policy evaluation's sweep takes them, state by state
/// ([`PolicySweep::over`]): each state's next states (its rows', or the one list they share)
/// with its rows' probabilities.
pub(super) trait EvaluationRows: Copy {
    /// The sweep of `sweep` over the states' rows, `a_n` a state, and their `rewards`.
    fn sweep_states<'r, V: Values + ?Sized>(
        self,
        sweep: PolicySweep<'_, V>,
        a_n: usize,
        rewards: ChunksExact<'r, f32>,
        pick: &impl Fn(&'r [f32], usize) -> Option<&'r f32>,
        order: impl SweepStates,
    ) -> f32;
}

impl<I: StateIndex> EvaluationRows for PaddedRows<'_, I> {
    #[inline(always)]
    fn sweep_states<'r, V: Values + ?Sized>(
        self,
        sweep: PolicySweep<'_, V>,
        a_n: usize,
        rewards: ChunksExact<'r, f32>,
        pick: &impl Fn(&'r [f32], usize) -> Option<&'r f32>,
        order: impl SweepStates,
    ) -> f32 {
        if a_n == 4 {
            let next = self.next.as_chunks::<4>().0.iter();
            sweep.over::<false, _, _>((next, self.prob, a_n), rewards, pick, order)
        } else {
            // `max(1)` where the chunks are made: no zero-size or division panic path.
            let next = self.next.chunks_exact(a_n.max(1));
            sweep.over::<false, _, _>((next, self.prob, a_n), rewards, pick, order)
        }
    }
}

/// The shared layout: each state's one list of next states, for all of its rows.
#[cfg(feature = "wide-states")]
impl EvaluationRows for SharedRows<'_> {
    #[inline(always)]
    fn sweep_states<'r, V: Values + ?Sized>(
        self,
        sweep: PolicySweep<'_, V>,
        a_n: usize,
        rewards: ChunksExact<'r, f32>,
        pick: &impl Fn(&'r [f32], usize) -> Option<&'r f32>,
        order: impl SweepStates,
    ) -> f32 {
        let next = self.next.as_chunks::<1>().0.iter();
        sweep.over::<true, _, _>((next, self.prob, a_n), rewards, pick, order)
    }
}

/// The loop of [`PaddedEvaluation::sweep`]: the cells it writes, the values its rows read,
/// the policy.
pub(super) struct PolicySweep<'a, V: ?Sized> {
    cells: &'a [Cell<f32>],
    reads: &'a V,
    policy: &'a [u8],
    gamma: f32,
}

impl<V: Values + ?Sized> PolicySweep<'_, V> {
    /// [`PolicySweep::run`] over each state's next states (`next`: its `a_n` rows', or with
    /// `SHARED` the one list they share), the rows' probabilities (`prob`, all of them) and
    /// the states' reward entries: a state's four rows as a fixed-size array, the action as
    /// `a & 3`, with four actions; slices of `a_n` otherwise.
    #[inline(always)]
    fn over<'a, 'r, const SHARED: bool, N, I: StateIndex + 'a>(
        self,
        (next, prob, a_n): (
            impl Iterator<Item = &'a N> + Clone,
            &'a [[f32; PADDED_WIDTH]],
            usize,
        ),
        rewards: ChunksExact<'r, f32>,
        pick: &impl Fn(&'r [f32], usize) -> Option<&'r f32>,
        order: impl SweepStates,
    ) -> f32
    where
        N: AsRef<[[I; PADDED_WIDTH]]> + ?Sized + 'a,
    {
        if a_n == 4 {
            let states = next.zip(prob.as_chunks::<4>().0).zip(rewards);
            self.run::<SHARED, _, _, _>(states, |a| a & 3, pick, order)
        } else if a_n > 0 {
            // `max(1)` where the chunks are made: no zero-size or division panic path.
            let states = next.zip(prob.chunks_exact(a_n.max(1))).zip(rewards);
            self.run::<SHARED, _, _, _>(states, |a| a, pick, order)
        } else {
            0.0
        }
    }

    /// Sweeps the states' rows and rewards (`N` and `P` a state's next states and
    /// probabilities, a slice or an array of the action count; `action` maps a policy entry to
    /// its row) in `order`'s order (the plain one, [`AllStates`], for a 16-bit layout, which
    /// is never past the blocked order's limit); returns the largest change.
    ///
    /// `SHARED`: a state's rows share its next states, `N` the one list of them (the shared
    /// layout's).
    #[inline(always)]
    fn run<'a, 'r, const SHARED: bool, N, P, I: StateIndex + 'a>(
        self,
        states: impl Iterator<Item = ((&'a N, &'a P), &'r [f32])> + Clone,
        action: impl Fn(usize) -> usize,
        pick: &impl Fn(&'r [f32], usize) -> Option<&'r f32>,
        order: impl SweepStates,
    ) -> f32
    where
        N: AsRef<[[I; PADDED_WIDTH]]> + ?Sized + 'a,
        P: AsRef<[[f32; PADDED_WIDTH]]> + ?Sized + 'a,
    {
        let mut residual = 0.0f32;
        let states = order.indexed(states.zip(self.cells.iter().zip(self.policy)));
        order.in_order(states, |(x, (((next, prob), r), (cell, &a)))| {
            let a = action(a as usize);
            let n = if SHARED {
                next.as_ref().first()
            } else {
                next.as_ref().get(a)
            };
            let (Some(n), Some(p), Some(&r)) = (n, prob.as_ref().get(a), pick(r, a)) else {
                return ControlFlow::Break(());
            };
            let Some((off_self, stay)) = padded_dot_off_self(n, p, self.reads, x) else {
                return ControlFlow::Break(());
            };
            write_state(
                cell,
                self_solved(r, self.gamma, off_self, stay),
                &mut residual,
            );
            ControlFlow::Continue(())
        });
        residual
    }
}

/// Policy evaluation's update of one state `x`, its self-loop solved:
/// `V(x) = (r(x, pi(x)) + gamma sum_{y != x} P(x, y) V(y)) / (1 - gamma P(x, x))`, from the
/// expectation over the other states (`off_self`) and the probability of staying (`stay`).
///
/// This is the Gauss-Seidel iteration of the linear system `(I - gamma P_pi) V = r_pi` of
/// policy evaluation proper: each equation solved for its own unknown, the diagonal
/// `1 - gamma P(x, x)` included, where value iteration's form
/// `V(x) = r + gamma sum_y P(x, y) V(y)` keeps the state's own old value on its right side.
/// A state that mostly stays (the policy's action runs into a wall, as at the top of a
/// reward: 0.925 of staying on a grid world with slip 0.1) then moves to its value at once
/// instead of by `gamma P(x, x)` = 0.88 of its error a sweep, which decided the sweeps left
/// once the rest had converged: a PolicyWalk proposal on the 10x10 bench takes 16.1 sweeps
/// instead of 32.5. The operator is still a `gamma`-contraction in the max norm (the
/// state's map has Lipschitz constant `gamma (1 - P(x, x)) / (1 - gamma P(x, x)) <= gamma`)
/// with the same fixed point `V^pi`, so the stop rule and its certificate hold unchanged. A
/// state without a self-loop divides by exactly 1: its update is value iteration's to the bit.
/// `stay` is capped at 1 (a row may sum to 1 + [`crate::mdp::PROBABILITY_SUM_TOLERANCE`]), so
/// the divisor is at least `1 - gamma > 0`.
#[inline(always)]
pub(super) fn self_solved(r: f32, gamma: f32, off_self: f32, stay: f32) -> f32 {
    divide_unless_by_one(r + gamma * off_self, stay_divisor(gamma, stay))
}

/// `numerator / divisor`, without the division when `divisor` is exactly 1 (the
/// [`stay_divisor`] of a state without a self-loop: a grid world's interior). IEEE division by
/// 1 is exact, so the result is the division's to the bit; what the branch saves is the
/// divider's latency (about 10 cycles on the host, 14 on the Cortex-M4F) on the chain of
/// Gauss-Seidel reads, where each state waits on its north neighbour's new value: the
/// PolicyWalk bench runs about 1.05x as fast with it (README, Benchmarks).
#[inline(always)]
pub(super) fn divide_unless_by_one(numerator: f32, divisor: f32) -> f32 {
    if divisor == 1.0 {
        numerator
    } else {
        numerator / divisor
    }
}

/// `1 - gamma min(stay, 1)`, the divisor of [`self_solved`]: exactly 1 without a self-loop,
/// at least `1 - gamma > 0`; computed once a policy evaluation for each state of a small MDP
/// ([`PolicyRows`]), the same way at each update otherwise. A division, not a multiply by a
/// stored reciprocal: that rounds twice, and its extra half ulp cost the PolicyWalk bench 5 %
/// more sweeps (16.9 a proposal against 16.1).
#[inline(always)]
pub(super) fn stay_divisor(gamma: f32, stay: f32) -> f32 {
    let stay = if stay > 1.0 { 1.0 } else { stay };
    1.0 - gamma * stay
}

/// [`evaluation_sweeps`] of [`rows_evaluation_sweep`] over the cells of `values`, the
/// states in `order`'s order.
fn rows_evaluation<R: Rows>(
    rows: R,
    (reward, a_n, policy): (&Reward<'_>, usize, &[u8]),
    values: &mut [f32],
    limits: (f32, f32, f32, u32),
    order: impl SweepStates,
) -> SolveReport {
    let cells = Cell::from_mut(values).as_slice_of_cells();
    let of_policy = (reward, a_n, limits.0, policy);
    evaluation_sweeps(cells, limits, || {
        rows_evaluation_sweep(rows, of_policy, cells, order.clone())
    })
}

/// [`rows_evaluation`] of the wide CSR layout: in the blocked order past [`BLOCKED_ORDER_PAST`]
/// states ([`past_blocked_order`](super::gauss_seidel::past_blocked_order), asked once for all
/// the sweeps), else in the plain one.
#[cfg(feature = "wide-states")]
fn wide_csr_evaluation<R: Rows>(
    rows: R,
    of_policy: (&Reward<'_>, usize, &[u8]),
    values: &mut [f32],
    limits: (f32, f32, f32, u32),
) -> SolveReport {
    use super::gauss_seidel::{Blocked, past_blocked_order};
    if past_blocked_order(values.len()) {
        rows_evaluation(rows, of_policy, values, limits, Blocked(AllStates))
    } else {
        rows_evaluation(rows, of_policy, values, limits, AllStates)
    }
}

/// [`evaluation_sweeps`] of the padded kernel ([`PaddedEvaluation::sweep`]) over the wide
/// padded or the shared layout's `rows` (policy `policy` of an MDP of `a_n` actions and
/// discount `gamma`), in the blocked order past [`BLOCKED_ORDER_PAST`] states
/// (asked once for all the sweeps), else in the plain one; `rewards` of the reward's `kind`.
/// The same updates in the same order as the rows' sweep ([`rows_evaluation_sweep`]), with
/// the padded layout's fixed-width rows.
#[cfg(feature = "wide-states")]
fn wide_padded_evaluation(
    rows: impl EvaluationRows,
    (a_n, gamma, policy): (usize, f32, &[u8]),
    rewards: (RewardKind, &[f32]),
    values: &mut [f32],
    limits: (f32, f32, f32, u32),
) -> SolveReport {
    use super::gauss_seidel::{Blocked, past_blocked_order};
    let evaluation = PaddedEvaluation {
        rows,
        a_n,
        gamma,
        policy,
    };
    if past_blocked_order(values.len()) {
        padded_evaluation_in(evaluation, rewards, values, limits, Blocked(AllStates))
    } else {
        padded_evaluation_in(evaluation, rewards, values, limits, AllStates)
    }
}

/// [`wide_padded_evaluation`] in `order`.
#[cfg(feature = "wide-states")]
fn padded_evaluation_in(
    evaluation: PaddedEvaluation<'_, impl EvaluationRows>,
    (kind, rewards): (RewardKind, &[f32]),
    values: &mut [f32],
    limits: (f32, f32, f32, u32),
    order: impl SweepStates,
) -> SolveReport {
    let cells = Cell::from_mut(values).as_slice_of_cells();
    match kind {
        RewardKind::State => {
            let pick = |r, _| <[f32]>::first(r);
            evaluation_sweeps(cells, limits, || {
                evaluation.sweep(cells, cells, (rewards, 1, &pick), order.clone())
            })
        }
        RewardKind::StateAction => {
            let pick = |r, a| <[f32]>::get(r, a);
            let width = evaluation.a_n;
            evaluation_sweeps(cells, limits, || {
                evaluation.sweep(cells, cells, (rewards, width, &pick), order.clone())
            })
        }
    }
}

/// [`PaddedEvaluation::sweep`] over a layout's [`Rows`] (the CSR, the chunked and the wide
/// layouts), the states in `order`'s order (all of them: [`AllStates`], or
/// [`Blocked`](super::gauss_seidel::Blocked)`(AllStates)`).
fn rows_evaluation_sweep<R: Rows>(
    rows: R,
    (reward, a_n, gamma, policy): (&Reward<'_>, usize, f32, &[u8]),
    values: &[Cell<f32>],
    order: impl SweepStates,
) -> f32 {
    let mut residual = 0.0f32;
    if values.is_empty() {
        return residual;
    }
    let states = order.indexed(policy.iter().zip(values));
    order.in_order(states, |(x, (&a, cell))| {
        let row = x * a_n + a as usize;
        let (off_self, stay) = rows.expectation_off_self(row, x, values);
        write_state(
            cell,
            self_solved(reward.at(x, row), gamma, off_self, stay),
            &mut residual,
        );
        ControlFlow::Continue(())
    });
    residual
}
