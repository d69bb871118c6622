//! Value iteration, `Q*`, the greedy policy and policy evaluation (the paper's section 2).
//!
//! Value iteration sweeps Gauss-Seidel-style, in place: `V(x) <- max_a r(x,a) + gamma sum_y
//! P_a(x,y) V(y)`, each state reading the values already updated in this sweep (about half
//! the sweeps of the Jacobi form on grid worlds; the operator is a `gamma`-contraction in the
//! max norm all the same). It stops when `max_x |V_{k+1}(x) - V_k(x)| <= eps (1 - gamma) /
//! (2 gamma)`, which bounds the distance to `V*` by `eps / 2` in the max norm; every report
//! carries that certificate. Every solve starts from the `values` the caller passes in, so
//! passing the previous solution warm-starts it. The hot loops are specialised per layout of
//! the transitions ([`crate::mdp`]) and have no panic path.

use crate::error::{Error, Field, check_finite, check_iterations, check_len};
use core::cell::Cell;
use core::ops::{ControlFlow, Range};

use crate::mdp::{
    CsrRows, LayoutRows, Mdp, PADDED_WIDTH, PaddedRows, Reward, RewardKind, Rows, SmallValues,
    StateCells, Values, padded_dot, padded_dot_gathered, padded_dot_off_self, padded_dots_gathered,
    padded_gather, padded_off_self, with_rows,
};
use crate::observe::Observer;

/// Stopping settings of the iterative solvers.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct SolveOptions {
    /// `eps`: the allowed max-norm distance (times two) to the exact values.
    pub tolerance: f32,
    /// The number of sweeps after which the solver gives up with
    /// [`SolveStatus::IterationLimit`].
    pub max_iterations: u32,
}

impl SolveOptions {
    /// `tolerance = 1e-5`, `max_iterations = 100_000`.
    pub const DEFAULT: SolveOptions = SolveOptions {
        tolerance: 1e-5,
        max_iterations: 100_000,
    };

    /// Checks `tolerance > 0` (finite) and `max_iterations >= 1`.
    pub fn check(&self) -> Result<(), Error> {
        if !(self.tolerance.is_finite() && self.tolerance > 0.0) {
            return Err(Error::OutOfRange {
                field: Field::Option,
                at: 0,
                value: self.tolerance,
            });
        }
        check_iterations(self.max_iterations)
    }
}

impl Default for SolveOptions {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// How an iterative solve ended. Every status comes with the report's
/// [`error_bound`](SolveReport::error_bound), the certificate `gamma / (1 - gamma)` times the
/// last sweep's change.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum SolveStatus {
    /// The stop rule holds: the certified error bound is within the tolerance (for value
    /// iteration and policy evaluation, `||V - V*|| <= eps / 2` in the max norm).
    Converged,
    /// The stop rule cannot be met in `f32`: the last change is within
    /// [`FLOOR_ULPS`] units of `f32` rounding of the largest term of a sweep (reward plus
    /// discounted value) and no longer falls. The values are then as exact as single precision
    /// resolves; the error bound says how exact that is.
    PrecisionFloor,
    /// `max_iterations` sweeps ran without meeting the stop rule or reaching the floor: the
    /// values are still moving, and only the error bound (usually large) is certain.
    IterationLimit,
}

/// The precision floor: a change counts as `f32` rounding noise only when it is at most this
/// many units of `f32::EPSILON` times the largest term of a sweep. A slowly contracting
/// iteration (`gamma` near 1) whose changes are still far above that keeps going, however
/// flat its changes look.
pub const FLOOR_ULPS: f32 = 8.0;

impl SolveStatus {
    /// `converged`, `precision_floor` or `iteration_limit` (the CLI's JSON spelling).
    pub fn as_str(self) -> &'static str {
        match self {
            SolveStatus::Converged => "converged",
            SolveStatus::PrecisionFloor => "precision_floor",
            SolveStatus::IterationLimit => "iteration_limit",
        }
    }

    /// Whether the result is usable (anything but the iteration limit).
    pub fn is_converged(self) -> bool {
        !matches!(self, SolveStatus::IterationLimit)
    }
}

/// The outcome of a solve.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct SolveReport {
    /// How it ended.
    pub status: SolveStatus,
    /// The number of sweeps run.
    pub iterations: u32,
    /// The last sweep's change: `max_x |V_{k+1}(x) - V_k(x)|` for value iteration and policy
    /// evaluation, `|mu_{k+1} - mu_k|_1` for the adjoint.
    pub residual: f32,
    /// The certificate `gamma / (1 - gamma) * residual`: a bound on the distance of the result
    /// to the exact fixed point (`V*`, `V^pi`, or the adjoint `mu`) in the same norm, in exact
    /// arithmetic (0 for `gamma = 0`, where one sweep is exact).
    pub error_bound: f32,
}

/// `gamma / (1 - gamma)` (0 for `gamma = 0`), the factor of the certificate.
pub(crate) fn certificate_factor(gamma: f32) -> f32 {
    if gamma == 0.0 {
        0.0
    } else {
        gamma / (1.0 - gamma)
    }
}

/// What an observer of [`ValueIteration`] sees after each sweep.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sweep {
    /// Sweeps so far.
    pub iteration: u32,
    /// This sweep's max-norm change of `V`.
    pub residual: f32,
}

/// The stop threshold `eps (1 - gamma) / (2 gamma)` (infinite for `gamma = 0`).
pub fn stop_threshold(tolerance: f32, gamma: f32) -> f32 {
    if gamma == 0.0 {
        f32::INFINITY
    } else {
        tolerance * (1.0 - gamma) / (2.0 * gamma)
    }
}

/// Whether a residual is at the `f32` rounding floor of terms of magnitude `scale`: a few
/// ulps (the iteration is done), or no new low while within [`FLOOR_ULPS`] ulps (a limit
/// cycle of the rounding).
pub(crate) fn at_precision_floor(residual: f32, scale: f32, stalled: bool) -> bool {
    residual <= 4.0 * f32::EPSILON * scale
        || (stalled && residual <= FLOOR_ULPS * f32::EPSILON * scale)
}

/// The status of an iterative solve after a sweep: the stop rule first, then the precision
/// floor, then the iteration limit; `None` to go on.
pub(crate) fn stop_status(
    converged: bool,
    floor: bool,
    iterations: u32,
    max_iterations: u32,
) -> Option<SolveStatus> {
    if converged {
        Some(SolveStatus::Converged)
    } else if floor {
        Some(SolveStatus::PrecisionFloor)
    } else if iterations >= max_iterations {
        Some(SolveStatus::IterationLimit)
    } else {
        None
    }
}

/// Detects a fixed-point iteration that has stopped contracting.
///
/// In exact arithmetic the changes of value iteration (max norm), of policy evaluation (max
/// norm) and of the adjoint iteration (l1 norm) shrink by at least `gamma` every sweep. When
/// the change has not reached a new low for [`Stagnation::PATIENCE`] sweeps, and it is within
/// [`FLOOR_ULPS`] ulps of the sweep's terms, what is left is `f32` rounding noise (it can sit
/// above a few ulps when large terms cancel), and more sweeps cannot help. A flat but large
/// change (`gamma` near 1: the values still climb by a nearly constant amount each sweep) is
/// not noise.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Stagnation {
    best: f32,
    stalled: u32,
}

impl Stagnation {
    /// Sweeps without a new low before the iteration counts as stalled.
    pub(crate) const PATIENCE: u32 = 8;

    pub(crate) const fn new() -> Self {
        Stagnation {
            best: f32::INFINITY,
            stalled: 0,
        }
    }

    /// Records one sweep's change; true once the iteration has stalled.
    pub(crate) fn stalled(&mut self, change: f32) -> bool {
        if change < self.best {
            self.best = change;
            self.stalled = 0;
        } else {
            self.stalled += 1;
        }
        self.stalled >= Self::PATIENCE
    }
}

/// An upper bound on `max |V|` carried through the sweeps, for the precision-floor test.
///
/// That test needs `max |V|` only when the change is within a few ulps of it. A sweep moves
/// no entry by more than its change, so `max |V|` after it is at most the bound before plus
/// the change; the sweeps add that up, rounded up (the addition and each change's
/// subtraction round by at most half an ulp: a factor `1 + 4 eps` covers both), and take
/// `max |V|` itself (a pass over the values) only when the bound could pass the test. So the
/// decisions are those of taking `max |V|` every sweep.
#[derive(Clone, Copy, Debug)]
pub(crate) struct ValuesScale {
    bound: f32,
}

impl ValuesScale {
    /// The bound of values whose `max |V|` is `exact`.
    pub(crate) const fn new(exact: f32) -> Self {
        ValuesScale { bound: exact }
    }

    /// Records a sweep whose largest change was `change`.
    #[inline(always)]
    pub(crate) fn add(&mut self, change: f32) {
        self.bound = (self.bound + change) * (1.0 + 4.0 * f32::EPSILON);
    }

    /// After a sweep of change `residual`: takes `max |V|` (from `exact`) when the bound could
    /// pass the precision-floor test with this residual, and returns whether the test passes
    /// with it.
    #[inline(always)]
    pub(crate) fn at_floor(
        &mut self,
        residual: f32,
        reward_scale: f32,
        stalled: bool,
        exact: impl FnOnce() -> f32,
    ) -> bool {
        if !at_precision_floor(residual, reward_scale + self.bound, stalled) {
            return false;
        }
        self.bound = exact();
        at_precision_floor(residual, reward_scale + self.bound, stalled)
    }
}

/// Value iteration as a steppable state over borrowed buffers.
#[derive(Debug)]
pub struct ValueIteration<'m, 'b> {
    mdp: Mdp<'m>,
    reward: Reward<'m>,
    values: &'b mut [f32],
    q: &'b mut [f32],
    options: SolveOptions,
    threshold: f32,
    iterations: u32,
    residual: f32,
    stagnation: Stagnation,
    stalled: bool,
    reward_scale: f32,
    /// `max |V|`, or a bound of it while the precision floor is out of reach.
    values_scale: ValuesScale,
    /// Whether the last sweep's residual is at the precision floor.
    floor: bool,
    /// The values of a small padded MDP during the sweeps ([`SmallValues`]), written back
    /// into `values` when the iteration ends (it holds `values` until then).
    small: Option<SmallValues>,
}

impl Drop for ValueIteration<'_, '_> {
    fn drop(&mut self) {
        if let Some(small) = &self.small {
            small.store(self.values);
        }
    }
}

impl<'m, 'b> ValueIteration<'m, 'b> {
    /// Checks the buffers: `values` of length `S`, `q` of length `S * A`; `values` (the warm
    /// start) must be finite.
    pub fn new_checked(
        mdp: &Mdp<'m>,
        reward: Reward<'m>,
        values: &'b mut [f32],
        q: &'b mut [f32],
        options: SolveOptions,
    ) -> Result<Self, Error> {
        options.check()?;
        let (s, a) = (mdp.num_states(), mdp.num_actions());
        check_len(Field::Reward, reward.values(), reward.kind().len(s, a))?;
        check_len(Field::Values, values, s)?;
        check_len(Field::Q, q, s * a)?;
        check_finite(Field::Values, values)?;
        let values_scale = ValuesScale::new(max_abs(values));
        let small = match mdp.transitions().layout_rows() {
            LayoutRows::Padded(_) => SmallValues::load(values),
            LayoutRows::Csr(_) => None,
        };
        Ok(ValueIteration {
            mdp: *mdp,
            reward,
            values,
            q,
            options,
            threshold: stop_threshold(options.tolerance, mdp.gamma()),
            iterations: 0,
            residual: f32::INFINITY,
            stagnation: Stagnation::new(),
            stalled: false,
            reward_scale: max_abs(reward.values()),
            values_scale,
            floor: false,
            small,
        })
    }

    /// One Bellman sweep of the values; returns its residual. (`Q` is filled by
    /// [`run`](Self::run), from the final values.)
    pub fn step(&mut self) -> f32 {
        self.residual = bellman_sweep(&self.mdp, &self.reward, self.values, self.small.as_ref());
        self.iterations += 1;
        self.stalled = self.stagnation.stalled(self.residual);
        self.values_scale.add(self.residual);
        let small = self.small.as_ref();
        let values = &*self.values;
        self.floor =
            self.values_scale
                .at_floor(
                    self.residual,
                    self.reward_scale,
                    self.stalled,
                    || match small {
                        Some(small) => max_abs_cells(small.cells()),
                        None => max_abs(values),
                    },
                );
        self.residual
    }

    /// The status the current iterate has.
    pub fn status(&self) -> Option<SolveStatus> {
        stop_status(
            self.residual <= self.threshold,
            self.floor,
            self.iterations,
            self.options.max_iterations,
        )
    }

    /// Sweeps until a status is reached, showing every sweep to `observer`; the values end up
    /// in the caller's `values` buffer and `Q` in `q`.
    pub fn run(mut self, observer: &mut impl Observer<Sweep>) -> SolveReport {
        let status = loop {
            let residual = self.step();
            observer.observe(&Sweep {
                iteration: self.iterations,
                residual,
            });
            if let Some(status) = self.status() {
                break status;
            }
        };
        if let Some(small) = self.small.take() {
            small.store(self.values);
        }
        backup_q(&self.mdp, &self.reward, self.values, self.q);
        SolveReport {
            status,
            iterations: self.iterations,
            residual: self.residual,
            error_bound: certificate_factor(self.mdp.gamma()) * self.residual,
        }
    }
}

/// Solves for `V*` and `Q*` by value iteration (Gauss-Seidel sweeps in place),
/// warm-started from `values`.
///
/// `values` (length `S`) holds the start on entry and `V*` on return, `q` (length `S * A`)
/// receives `Q*`.
pub fn value_iteration(
    mdp: &Mdp<'_>,
    reward: Reward<'_>,
    values: &mut [f32],
    q: &mut [f32],
    options: SolveOptions,
) -> Result<SolveReport, Error> {
    Ok(ValueIteration::new_checked(mdp, reward, values, q, options)?.run(&mut ()))
}

/// One sweep: `v_next(x) = max_a r(x,a) + gamma sum_y P_a(x,y) v(y)`; returns
/// `max |v_next - v|`. `Q` is not stored here (that would double the memory traffic of every
/// sweep); [`ValueIteration::run`] backs it up once from the final values.
fn bellman_sweep(
    mdp: &Mdp<'_>,
    reward: &Reward<'_>,
    v: &mut [f32],
    small: Option<&SmallValues>,
) -> f32 {
    let r = reward.values();
    let gamma = mdp.gamma();
    let a_n = mdp.num_actions();
    let kind = reward.kind();
    match mdp.transitions().layout_rows() {
        LayoutRows::Padded(rows) => match small {
            Some(small) => padded_bellman_sweep(rows, a_n, kind, r, gamma, small, small),
            None => {
                let cells = Cell::from_mut(v).as_slice_of_cells();
                padded_bellman_sweep(rows, a_n, kind, r, gamma, cells, cells)
            }
        },
        // `max_a (r(x) + gamma E_a)` is `r(x) + gamma max_a E_a` exactly (rounding is
        // monotone), with one multiply-add per state instead of per row.
        LayoutRows::Csr(rows) => match kind {
            RewardKind::State => {
                sweep_with(rows, mdp, v, |_, e| e, |x, best| at(r, x) + gamma * best)
            }
            RewardKind::StateAction => sweep_with(
                rows,
                mdp,
                v,
                |row, e| at(r, row) + gamma * e,
                |_, best| best,
            ),
        },
    }
}

/// [`bellman_sweep`] for the padded layout: the rows taken state by state (`A` rows of
/// [`PADDED_WIDTH`] pairs each) together with the state's reward
/// entries, and the values cell by cell, so that the loop indexes nothing but the next
/// states (read from `reads`: the same cells, or a [`SmallValues`] holding them). Four
/// actions (the grid-worlds') take each state's rows and rewards as fixed-size arrays, so the
/// loop over them unrolls and reads each reward without a bounds check.
#[inline(always)]
fn padded_bellman_sweep<C, V>(
    rows: PaddedRows<'_>,
    a_n: usize,
    kind: RewardKind,
    r: &[f32],
    gamma: f32,
    cells: &C,
    reads: &V,
) -> f32
where
    C: StateCells + ?Sized,
    V: Values + ?Sized,
{
    if a_n == 0 {
        return 0.0;
    }
    // A state reward `r(x)`: `r(x) + gamma max_a E_a`, as in [`bellman_sweep`].
    let by_state = |r: &f32, best: f32| *r + gamma * best;
    let expectation = |_: &f32, _: usize, e: f32| e;
    if a_n == 4 {
        let states = rows.next.as_chunks::<4>().0.iter();
        let states = states.zip(rows.prob.as_chunks::<4>().0);
        let by_action = |r: &[f32; 4], a: usize, e| r.get(a).copied().unwrap_or(0.0) + gamma * e;
        let by_row = |_: &[f32; 4], best| best;
        match (kind, rows.shared_next) {
            (RewardKind::State, false) => padded_states_sweep::<false, _, _, _, _, _>(
                states.zip(r),
                cells,
                reads,
                expectation,
                by_state,
            ),
            (RewardKind::State, true) => padded_states_sweep::<true, _, _, _, _, _>(
                states.zip(r),
                cells,
                reads,
                expectation,
                by_state,
            ),
            (RewardKind::StateAction, false) => padded_states_sweep::<false, _, _, _, _, _>(
                states.zip(r.as_chunks::<4>().0),
                cells,
                reads,
                by_action,
                by_row,
            ),
            (RewardKind::StateAction, true) => padded_states_sweep::<true, _, _, _, _, _>(
                states.zip(r.as_chunks::<4>().0),
                cells,
                reads,
                by_action,
                by_row,
            ),
        }
    } else {
        // `a_n >= 1` here; `max(1)` lets the compiler drop the zero-size and division panics.
        let a_n = a_n.max(1);
        let states = rows.next.chunks_exact(a_n);
        let states = states.zip(rows.prob.chunks_exact(a_n));
        match kind {
            RewardKind::State => padded_states_sweep::<false, _, _, _, _, _>(
                states.zip(r),
                cells,
                reads,
                expectation,
                by_state,
            ),
            RewardKind::StateAction => padded_states_sweep::<false, _, _, _, _, _>(
                states.zip(r.chunks_exact(a_n)),
                cells,
                reads,
                |r: &[f32], a, e| r.get(a).copied().unwrap_or(0.0) + gamma * e,
                |_, best| best,
            ),
        }
    }
}

/// The sweep of [`padded_bellman_sweep`] over the states' rows and rewards (`N` and `P` a
/// state's next states and probabilities: a slice, or an array of the action count; `R` its
/// reward entries): `state_value(r_x, max_a row_value(r_x, a, E_a))` for each state, in
/// [`EVALUATION_ORDER`].
///
/// `SHARED`: the rows of each state list the same next states
/// ([`Transitions::shares_next_states`](crate::mdp::Transitions::shares_next_states)), so the
/// state's [`PADDED_WIDTH`] next values are read once, from its first row, and every row's
/// `E_a` is taken from them: a quarter of the reads and their range checks with four
/// actions, and the same products added in the same order, so the same bits.
#[inline(always)]
fn padded_states_sweep<'a, const SHARED: bool, C, V, N, P, R>(
    states: impl Iterator<Item = ((&'a N, &'a P), &'a R)> + Clone,
    cells: &C,
    reads: &V,
    row_value: impl Fn(&R, usize, f32) -> f32,
    state_value: impl Fn(&R, f32) -> f32,
) -> f32
where
    C: StateCells + ?Sized,
    V: Values + ?Sized,
    N: AsRef<[[u16; PADDED_WIDTH]]> + ?Sized + 'a,
    P: AsRef<[[f32; PADDED_WIDTH]]> + ?Sized + 'a,
    R: ?Sized + 'a,
{
    let mut residual = 0.0f32;
    in_evaluation_order(states.enumerate(), |(x, ((next, prob), r))| {
        let Some(cell) = cells.state_cell(x) else {
            return ControlFlow::Break(());
        };
        let mut best = f32::NEG_INFINITY;
        if SHARED {
            let Some(values) = next.as_ref().first().and_then(|n| padded_gather(n, reads)) else {
                return ControlFlow::Break(());
            };
            for (a, p) in prob.as_ref().iter().enumerate() {
                let q = row_value(r, a, padded_dot_gathered(p, &values));
                if q > best {
                    best = q;
                }
            }
        } else {
            for (a, (n, p)) in next.as_ref().iter().zip(prob.as_ref()).enumerate() {
                let Some(expected) = padded_dot(n, p, reads) else {
                    return ControlFlow::Break(());
                };
                let q = row_value(r, a, expected);
                // A comparison, not `f32::max`: on the Cortex-M4F that is a call.
                if q > best {
                    best = q;
                }
            }
        }
        let value = state_value(r, best);
        write_state(cell, value, &mut residual);
        ControlFlow::Continue(())
    });
    residual
}

/// A Gauss-Seidel write: `cell` takes `value`, and `residual` the largest `|change|` so far
/// (a comparison, not `f32::max`: on the Cortex-M4F that is a call).
#[inline(always)]
fn write_state(cell: &Cell<f32>, value: f32, residual: &mut f32) {
    let change = (value - cell.get()).abs();
    if change > *residual {
        *residual = change;
    }
    cell.set(value);
}

/// `values[i]`, or 0 out of range (validated lengths never are: no panic path).
#[inline(always)]
fn at(values: &[f32], i: usize) -> f32 {
    values.get(i).copied().unwrap_or(0.0)
}

/// One Gauss-Seidel sweep in place: for each state, in [`EVALUATION_ORDER`], the largest
/// `row_value(row, E_row[v])` over its rows, then `state_value(x, that)`, written at once so
/// that the next states' rows read it; returns the largest change. (The Gauss-Seidel operator is a `gamma`-contraction
/// in the max norm too, so the stop rule and its certificate hold; on grid worlds it takes
/// about half the sweeps of Jacobi's.)
#[inline(always)]
fn sweep_with<R: Rows>(
    rows: R,
    mdp: &Mdp<'_>,
    v: &mut [f32],
    row_value: impl Fn(usize, f32) -> f32,
    state_value: impl Fn(usize, f32) -> f32,
) -> f32 {
    let a_n = mdp.num_actions();
    let mut residual = 0.0f32;
    if v.is_empty() {
        return residual;
    }
    let v = Cell::from_mut(v).as_slice_of_cells();
    in_evaluation_order(v.iter().enumerate(), |(x, cell)| {
        let mut best = f32::NEG_INFINITY;
        for row in x * a_n..(x + 1) * a_n {
            let q = row_value(row, rows.expectation(row, v));
            // A comparison, not `f32::max`: on the Cortex-M4F that is a call.
            if q > best {
                best = q;
            }
        }
        let value = state_value(x, best);
        write_state(cell, value, &mut residual);
        ControlFlow::Continue(())
    });
    residual
}

/// `q = r + gamma P v` for every state-action (checked inputs).
fn backup_q(mdp: &Mdp<'_>, reward: &Reward<'_>, v: &[f32], q: &mut [f32]) {
    backup_q_of(mdp, reward, v, q, 0..v.len());
}

/// [`backup_q`] for the states in `states` (a range within `0..S`); the other states' `Q`
/// rows are left as they are. (One copy for both: the firmware's flash.)
#[inline(never)]
fn backup_q_of(mdp: &Mdp<'_>, reward: &Reward<'_>, v: &[f32], q: &mut [f32], states: Range<usize>) {
    let a_n = mdp.num_actions();
    let gamma = mdp.gamma();
    if v.is_empty() {
        return;
    }
    let r = reward.values();
    match (reward.kind(), mdp.transitions().layout_rows()) {
        (RewardKind::State, LayoutRows::Padded(rows)) => {
            padded_backup(rows, a_n, v, q, states, |x, _, e| at(r, x) + gamma * e)
        }
        (RewardKind::StateAction, LayoutRows::Padded(rows)) => {
            padded_backup(rows, a_n, v, q, states, |_, row, e| at(r, row) + gamma * e)
        }
        (_, LayoutRows::Csr(rows)) => {
            let first = states.start.saturating_mul(a_n);
            let rows_of_states = q.iter_mut().enumerate().skip(first);
            for (row, q_row) in rows_of_states.take(states.len().saturating_mul(a_n)) {
                // `a_n >= 1` (checked); `max(1)` lets the compiler drop the division panic.
                *q_row = reward.at(row / a_n.max(1), row) + gamma * rows.expectation(row, v);
            }
        }
    }
}

/// [`backup_q`] over the padded layout, state by state: `q(x, a) = value(x, row, E_row[v])`
/// (reading `v` from a [`SmallValues`] copy when the MDP is small enough).
#[inline(always)]
fn padded_backup(
    rows: PaddedRows<'_>,
    a_n: usize,
    v: &[f32],
    q: &mut [f32],
    states: Range<usize>,
    value: impl Fn(usize, usize, f32) -> f32,
) {
    match SmallValues::load(v) {
        Some(small) => padded_backup_in(rows, a_n, &small, q, states, &value),
        None => padded_backup_in(rows, a_n, v, q, states, &value),
    }
}

/// [`padded_backup`] reading from `reads`. Four actions (the grid-worlds') take each state's
/// rows and `Q` entries as fixed-size arrays, so the loop over them unrolls.
#[inline(always)]
fn padded_backup_in<V: Values + ?Sized>(
    rows: PaddedRows<'_>,
    a_n: usize,
    reads: &V,
    q: &mut [f32],
    states: Range<usize>,
    value: &impl Fn(usize, usize, f32) -> f32,
) {
    let first = states.start;
    if a_n == 4 {
        // Out of range (not the case: the callers' ranges lie in `0..S`): no state.
        let next = rows
            .next
            .as_chunks::<4>()
            .0
            .get(states.clone())
            .unwrap_or(&[]);
        let prob = rows
            .prob
            .as_chunks::<4>()
            .0
            .get(states.clone())
            .unwrap_or(&[]);
        let q = q.as_chunks_mut::<4>().0.get_mut(states).unwrap_or(&mut []);
        let states = next.iter().zip(prob).zip(q);
        if rows.shared_next {
            padded_states_backup::<true, _, _, _, _>(states, first, 4, reads, value);
        } else {
            padded_states_backup::<false, _, _, _, _>(states, first, 4, reads, value);
        }
    } else if a_n > 0 {
        // `max(1)` where the chunks are made: no zero-size or division panic path. The chunks
        // are taken in step by hand, not by `zip`, whose length (a division by the chunk
        // size in an outlined `Zip::new`) would keep one.
        let a_n = a_n.max(1);
        let rows_of = states.start.saturating_mul(a_n)..states.end.saturating_mul(a_n);
        let next = rows.next.get(rows_of.clone()).unwrap_or(&[]);
        let prob = rows.prob.get(rows_of.clone()).unwrap_or(&[]);
        let q = q.get_mut(rows_of).unwrap_or(&mut []);
        let mut next = next.chunks_exact(a_n);
        let mut prob = prob.chunks_exact(a_n);
        let mut q = q.chunks_exact_mut(a_n);
        let states = core::iter::from_fn(move || Some(((next.next()?, prob.next()?), q.next()?)));
        padded_states_backup::<false, _, _, _, _>(states, first, a_n, reads, value);
    }
}

/// The loop of [`padded_backup_in`] over the states' rows and `Q` entries (`N`, `P` and `Q` a
/// state's next states, probabilities and `Q` entries: slices, or arrays of the action count
/// `a_n`).
///
/// `SHARED`: every state's rows list the same next states (as in [`padded_states_sweep`]),
/// so the state's next values are read once, from its first row, for all of its rows: the
/// same products added in the same order, so the same bits.
#[inline(always)]
fn padded_states_backup<'a, 'q, const SHARED: bool, V, N, P, Q>(
    states: impl Iterator<Item = ((&'a N, &'a P), &'q mut Q)>,
    first: usize,
    a_n: usize,
    reads: &V,
    value: &impl Fn(usize, usize, f32) -> f32,
) where
    V: Values + ?Sized,
    N: AsRef<[[u16; PADDED_WIDTH]]> + ?Sized + 'a,
    P: AsRef<[[f32; PADDED_WIDTH]]> + ?Sized + 'a,
    Q: AsMut<[f32]> + ?Sized + 'q,
{
    for (i, ((next, prob), q_x)) in states.enumerate() {
        let x = first + i;
        if SHARED {
            let Some(values) = next.as_ref().first().and_then(|n| padded_gather(n, reads)) else {
                return;
            };
            // Four actions (the grid-worlds'): the four rows' sums side by side.
            if let Ok(prob) = <&[[f32; PADDED_WIDTH]; 4]>::try_from(prob.as_ref()) {
                let expected = padded_dots_gathered(prob, &values);
                for (a, (e, q_row)) in expected.into_iter().zip(q_x.as_mut()).enumerate() {
                    *q_row = value(x, x * a_n + a, e);
                }
                continue;
            }
            for (a, (p, q_row)) in prob.as_ref().iter().zip(q_x.as_mut()).enumerate() {
                *q_row = value(x, x * a_n + a, padded_dot_gathered(p, &values));
            }
        } else {
            let rows = next.as_ref().iter().zip(prob.as_ref());
            for (a, ((n, p), q_row)) in rows.zip(q_x.as_mut()).enumerate() {
                let Some(expected) = padded_dot(n, p, reads) else {
                    return;
                };
                *q_row = value(x, x * a_n + a, expected);
            }
        }
    }
}

/// The largest `|v_i|` (0 for an empty slice; NaN entries are skipped).
pub fn max_abs(v: &[f32]) -> f32 {
    largest_magnitude(v, |&x| x)
}

/// The lanes of [`largest_magnitude`].
const MAGNITUDE_LANES: usize = 8;

/// The largest `|x|` of `values` read through `get` (0 for none; NaN entries are skipped),
/// kept in [`MAGNITUDE_LANES`] independent maxima, then the largest of those: the maximum of
/// a set does not depend on the order it is taken in (a NaN never compares greater, so it
/// is skipped in any order), so this is the state-by-state loop's result, as vector code on
/// the host. A comparison, not `f32::max` (a call on the Cortex-M4F).
#[inline(always)]
fn largest_magnitude<T>(values: &[T], get: impl Fn(&T) -> f32) -> f32 {
    let mut lanes = [0.0f32; MAGNITUDE_LANES];
    let (chunks, rest) = values.as_chunks::<MAGNITUDE_LANES>();
    for chunk in chunks {
        for (m, x) in lanes.iter_mut().zip(chunk) {
            let x = get(x).abs();
            if x > *m {
                *m = x;
            }
        }
    }
    let mut m = 0.0f32;
    let mut take = |x: f32| {
        if x > m {
            m = x;
        }
    };
    lanes.into_iter().for_each(&mut take);
    rest.iter().for_each(|x| take(get(x).abs()));
    m
}

/// `Q(x,a) = r(x,a) + gamma sum_y P_a(x,y) V(y)` for given values (one backup, no max).
pub fn q_from_values(
    mdp: &Mdp<'_>,
    reward: Reward<'_>,
    values: &[f32],
    q: &mut [f32],
) -> Result<(), Error> {
    let (s, a_n) = (mdp.num_states(), mdp.num_actions());
    check_len(Field::Reward, reward.values(), reward.kind().len(s, a_n))?;
    check_len(Field::Values, values, s)?;
    check_len(Field::Q, q, s * a_n)?;
    backup_q(mdp, &reward, values, q);
    Ok(())
}

/// [`q_from_values`] for a reward near one whose backup of the same `values` is known:
/// `near_q` must be `q_from_values(mdp, near_reward, values)` (the same MDP, a reward of the
/// same kind). A state whose reward entries have the bits of `near_reward`'s takes its `Q`
/// rows from `near_q` (the same sums of the same numbers); the states from the first to the
/// last one whose reward changed are backed up. The result has the bits of
/// [`q_from_values`]. PolicyWalk's proposal changes one parameter: for a tabular state
/// reward, one state's rows. Returns the states backed up (empty when no reward changed):
/// outside them the reward is `near_reward`'s, to the bit.
pub fn q_from_values_near(
    mdp: &Mdp<'_>,
    reward: Reward<'_>,
    values: &[f32],
    q: &mut [f32],
    near_reward: &[f32],
    near_q: &[f32],
) -> Result<Range<usize>, Error> {
    let (s, a_n) = (mdp.num_states(), mdp.num_actions());
    let r = reward.values();
    check_len(Field::Reward, r, reward.kind().len(s, a_n))?;
    check_len(Field::Reward, near_reward, r.len())?;
    check_len(Field::Values, values, s)?;
    check_len(Field::Q, q, s * a_n)?;
    check_len(Field::Q, near_q, s * a_n)?;
    // Equal lengths (checked): a copy without a length assertion.
    crate::error::copy_checked(q, near_q);
    // Every state backed up in the range gets the bits it had, changed or not.
    let changed = changed_states(&reward, near_reward, a_n);
    if !changed.is_empty() {
        backup_q_of(mdp, &reward, values, q, changed.clone());
    }
    Ok(changed)
}

/// The states from the first to the last one with a reward entry that differs in its bits
/// between `reward` and `near_reward` (of the same length), empty when none does.
pub(crate) fn changed_states(reward: &Reward<'_>, near_reward: &[f32], a_n: usize) -> Range<usize> {
    let r = reward.values();
    let differs = |(now, then): (&f32, &f32)| now.to_bits() != then.to_bits();
    let Some(first) = r.iter().zip(near_reward).position(differs) else {
        return 0..0;
    };
    let last = r
        .iter()
        .zip(near_reward)
        .rposition(differs)
        .unwrap_or(first);
    // The entries of one state: 1, or `A` (at least 1: checked).
    let per_state = reward.kind().len(1, a_n).max(1);
    first / per_state..last / per_state + 1
}

/// The greedy policy `pi*(x) = argmax_a Q(x, a)`, ties to the lowest action index.
pub fn greedy_policy(q: &[f32], num_actions: usize, policy: &mut [u8]) -> Result<(), Error> {
    if num_actions == 0 || num_actions > crate::mdp::MAX_ACTIONS {
        return Err(Error::Count {
            field: Field::NumActions,
            min: 1,
            max: crate::mdp::MAX_ACTIONS,
            got: num_actions,
        });
    }
    check_len(Field::Q, q, policy.len() * num_actions)?;
    // Four actions (the grid-worlds'): fixed-size rows, so `argmax` unrolls.
    if num_actions == 4 {
        for (q_x, pi) in q.as_chunks::<4>().0.iter().zip(policy.iter_mut()) {
            *pi = argmax(q_x) as u8;
        }
    } else {
        for (q_x, pi) in q.chunks_exact(num_actions).zip(policy.iter_mut()) {
            *pi = argmax(q_x) as u8;
        }
    }
    Ok(())
}

/// The index of the largest entry, the first one among ties (NaN never wins).
#[inline(always)]
pub(crate) fn argmax(q: &[f32]) -> usize {
    // The best value is kept rather than read back as `q[best]` (a bounds check).
    let Some(&first) = q.first() else {
        return 0;
    };
    let (mut best, mut top) = (0, first);
    for (a, &v) in q.iter().enumerate().skip(1) {
        if v > top {
            (best, top) = (a, v);
        }
    }
    best
}

/// Whether `policy` is greedy for `q` (every chosen action attains the row maximum).
pub fn is_greedy(q: &[f32], num_actions: usize, policy: &[u8]) -> bool {
    if num_actions == 0 || q.len() != policy.len().saturating_mul(num_actions) {
        return false;
    }
    // Four actions (the grid-worlds'): fixed-size rows, so the inner loop unrolls.
    if num_actions == 4 {
        let rows = q.as_chunks::<4>().0.iter();
        rows.zip(policy).all(|(q_x, &pi)| row_is_greedy(q_x, pi))
    } else {
        let rows = q.chunks_exact(num_actions);
        rows.zip(policy).all(|(q_x, &pi)| row_is_greedy(q_x, pi))
    }
}

/// Whether action `pi` attains the maximum of `q_x` (false out of range).
#[inline(always)]
fn row_is_greedy(q_x: &[f32], pi: u8) -> bool {
    q_x.get(pi as usize)
        .is_some_and(|&v| q_x.iter().all(|&w| w <= v))
}

/// Checks that every action of `policy` is below `a_n`.
pub(crate) fn check_actions(policy: &[u8], a_n: usize) -> Result<(), Error> {
    // The largest action first, without an exit at each entry (vector code on the host), the
    // position only when one is out of range.
    let largest = policy.iter().fold(0u8, |m, &a| m.max(a));
    if (largest as usize) < a_n {
        return Ok(());
    }
    if let Some(at) = policy.iter().position(|&a| a as usize >= a_n) {
        return Err(Error::Index {
            field: Field::Policy,
            at,
            value: policy[at] as usize,
            limit: a_n,
        });
    }
    Ok(())
}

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
    let mut rows = PolicyRows::new();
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
    rows: &'r mut PolicyRows,
}

impl<'m, 'r> PolicyEvaluator<'m, 'r> {
    /// An evaluator of policies of `mdp` under `reward` (checked at each evaluation), its
    /// copies of the rows in `rows` (whatever they held is dropped).
    pub fn new(mdp: &Mdp<'m>, reward: Reward<'m>, rows: &'r mut PolicyRows) -> Self {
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
        rows: &'r mut PolicyRows,
        reward_changed: Range<usize>,
    ) -> Self {
        rows.reward_changed = reward_changed;
        PolicyEvaluator {
            mdp: *mdp,
            reward,
            rows,
        }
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
                let rows = self.rows_for(sweep, r, 1, &|r, _| r.first());
                sweep.run(rows, values, r, 1, |r, _| r.first(), limits)
            }
            (RewardKind::StateAction, LayoutRows::Padded(rows)) => {
                let sweep = PaddedEvaluation {
                    rows,
                    a_n,
                    gamma,
                    policy,
                };
                let rows = self.rows_for(sweep, r, a_n, &|r, a| r.get(a));
                sweep.run(rows, values, r, a_n, |r, a| r.get(a), limits)
            }
            (_, LayoutRows::Csr(rows)) => {
                let cells = Cell::from_mut(values).as_slice_of_cells();
                evaluation_sweeps(cells, limits, || {
                    csr_evaluation_sweep(rows, &reward, a_n, gamma, policy, cells)
                })
            }
        };
        Ok(report)
    }

    /// The rows of `evaluation`'s policy: those held when they are that policy's, else copied
    /// now; `None` for an MDP of more than [`POLICY_ROWS_STATES`] states.
    #[inline(always)]
    fn rows_for<'v>(
        &mut self,
        evaluation: PaddedEvaluation<'_>,
        rewards: &'v [f32],
        width: usize,
        pick: &impl Fn(&'v [f32], usize) -> Option<&'v f32>,
    ) -> Option<&PolicyRows> {
        let rows = &mut *self.rows;
        let policy = evaluation.policy;
        let len = policy.len();
        let held = rows.policy.get(..len)?;
        if !rows.held || !rows.reward_changed.is_empty() || held != policy {
            // A policy changed in a few states (an improvement step) copies only their rows.
            let mut before = [0u8; POLICY_ROWS_STATES];
            let before = if rows.held {
                before.get_mut(..len)?.copy_from_slice(held);
                before.get(..len)
            } else {
                None
            };
            rows.held = false;
            let reward_changed = core::mem::replace(&mut rows.reward_changed, 0..0);
            if !rows.fill(evaluation, rewards, width, pick, before, reward_changed) {
                return None;
            }
            rows.policy.get_mut(..len)?.copy_from_slice(policy);
            rows.held = true;
        }
        Some(rows)
    }
}

/// The largest `|v_i|` of cells.
fn max_abs_cells(v: &[Cell<f32>]) -> f32 {
    largest_magnitude(v, Cell::get)
}

/// The order of every Gauss-Seidel sweep, value iteration's and policy evaluation's: the even
/// states, then the odd ones (every other state from state `parity`).
///
/// In state order, each state's new value is read by the next state's row a few instructions
/// later (a grid world's west neighbour), so one chain of a load, a multiply, the adds, the
/// `gamma` multiply and the reward's add runs through every state of every sweep, and the
/// processor waits on it. In this order two states updated one after the other are not
/// neighbours on a grid wider than two (east and west are in the other half; north and south
/// are in the other half when the width is odd, half a row of the half away when it is
/// even), so their rows overlap in time.
///
/// It is still a Gauss-Seidel sweep: every state reads the values already written in this
/// sweep (the odd half all of the even half's), and the operator is a `gamma`-contraction in
/// the max norm in any order, so the stop rule and its certificate are unchanged. On the grid
/// worlds it takes about as many sweeps as the state order (32.5 a PolicyWalk proposal on the
/// 10x10 bench before policy evaluation solved its self-loops, 16.1 since; 212, 205 and 211
/// for a cold solve of the 10x10, 32x32 and 64x64 bench grids, against 211, 212 and 210); only
/// the last bits of the `f32` sums differ. Every layout uses
/// it, so they stay bit-identical. For value iteration it matters once a state's four rows
/// share their next states (`Transitions::shares_next_states`): what is left of the sweep's
/// cost is then that chain, and the order takes the host's sweep from 0.62-0.83 to 0.27-0.45
/// ns a nonzero (README, Benchmarks).
const EVALUATION_ORDER: [usize; 2] = [0, 1];

/// Calls `body` on the items of `states` in [`EVALUATION_ORDER`] (the even ones, then the
/// odd ones) until it breaks.
///
/// Stepped by hand, the loop's `next` and then a skip at its end: `step_by` and `skip` cost
/// half again the instructions of a policy-evaluation sweep.
#[inline(always)]
fn in_evaluation_order<I: Iterator + Clone>(
    states: I,
    mut body: impl FnMut(I::Item) -> ControlFlow<()>,
) {
    for parity in EVALUATION_ORDER {
        let mut half = states.clone();
        if parity == 1 {
            half.next();
        }
        while let Some(state) = half.next() {
            if body(state).is_break() {
                return;
            }
            half.next();
        }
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

/// Policy evaluation over the padded layout.
#[derive(Clone, Copy)]
struct PaddedEvaluation<'a> {
    rows: PaddedRows<'a>,
    a_n: usize,
    gamma: f32,
    policy: &'a [u8],
}

impl PaddedEvaluation<'_> {
    /// Sweeps `values` until a status (`rewards` holds each state's `width` reward entries,
    /// `pick` the policy's one), through a [`SmallValues`] copy when the MDP is small enough.
    #[inline(always)]
    fn run<'r>(
        self,
        rows: Option<&PolicyRows>,
        values: &mut [f32],
        rewards: &'r [f32],
        width: usize,
        pick: impl Fn(&'r [f32], usize) -> Option<&'r f32>,
        limits: (f32, f32, f32, u32),
    ) -> SolveReport {
        if let Some(rows) = rows
            && let Some(small) = SmallValues::load(values)
        {
            let cells = small.cells();
            let report = evaluation_sweeps(cells, limits, || rows.sweep(cells, &small, self.gamma));
            small.store(values);
            return report;
        }
        if let Some(small) = SmallValues::load(values) {
            let cells = small.cells();
            let report = evaluation_sweeps(cells, limits, || {
                self.sweep(cells, &small, rewards, width, &pick)
            });
            small.store(values);
            report
        } else {
            let cells = Cell::from_mut(values).as_slice_of_cells();
            evaluation_sweeps(cells, limits, || {
                self.sweep(cells, cells, rewards, width, &pick)
            })
        }
    }

    /// One Gauss-Seidel sweep of `V(x) = r(x, pi(x)) + gamma E_{pi(x)}[V]` in
    /// [`EVALUATION_ORDER`], each state's self-loop solved ([`self_solved`]); returns the
    /// largest change. Four actions (the grid-worlds') take each state's rows as
    /// a fixed-size array and the action as `a & 3` (the policy's actions are below 4,
    /// checked), so that the row is picked without a bounds check and the arrays are walked
    /// at a constant stride.
    #[inline(always)]
    fn sweep<'r, V: Values + ?Sized>(
        self,
        cells: &[Cell<f32>],
        reads: &V,
        rewards: &'r [f32],
        width: usize,
        pick: &impl Fn(&'r [f32], usize) -> Option<&'r f32>,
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
        if self.a_n == 4 {
            let states = self.rows.next.as_chunks::<4>().0.iter();
            let states = states.zip(self.rows.prob.as_chunks::<4>().0).zip(rewards);
            sweep.run(states, |a| a & 3, pick)
        } else if self.a_n > 0 {
            // `max(1)` where the chunks are made: no zero-size or division panic path.
            let a_n = self.a_n.max(1);
            let states = self.rows.next.chunks_exact(a_n);
            let states = states.zip(self.rows.prob.chunks_exact(a_n)).zip(rewards);
            sweep.run(states, |a| a, pick)
        } else {
            0.0
        }
    }
}

/// The state count up to which policy evaluation copies each state's row under the policy
/// into a [`PolicyRows`] (4 KiB of stack), once an evaluation.
pub const POLICY_ROWS_STATES: usize = 128;

/// The states of one [`PolicyBlock`]: four states of one half of [`EVALUATION_ORDER`],
/// updated side by side.
const BLOCK_LANES: usize = 4;

/// The blocks of [`PolicyRows`]: each half of at most `POLICY_ROWS_STATES / 2` states in
/// blocks of [`BLOCK_LANES`].
const POLICY_BLOCKS: usize = POLICY_ROWS_STATES / BLOCK_LANES;

/// Four consecutive states of one half of [`EVALUATION_ORDER`] (`first`, `first + 2`, ...),
/// their rows under the policy ready for [`self_solved`], pair by pair across the states:
/// next states, probabilities with the self-loop zeroed ([`padded_off_self`]), rewards and
/// [`stay_divisor`]s. A block of fewer states fills its other lanes with a row that reads
/// state 0 with probability 0 and is never written.
#[derive(Clone, Copy)]
struct PolicyBlock {
    next: [[u16; BLOCK_LANES]; PADDED_WIDTH],
    off_self: [[f32; BLOCK_LANES]; PADDED_WIDTH],
    reward: [f32; BLOCK_LANES],
    divisor: [f32; BLOCK_LANES],
    first: u16,
    lanes: u8,
    /// A state of the block reads one updated before it in the block. Without one, the
    /// sequential Gauss-Seidel updates read only values from before the block, and computing
    /// the block's states at once gives their bits.
    dependent: bool,
}

impl PolicyBlock {
    /// No states: all zero bytes, so that [`PolicyRows::new`] is a fill with zeros in place
    /// (a lane past `lanes` computes `0 / 0` and is never written).
    const EMPTY: PolicyBlock = PolicyBlock {
        next: [[0; BLOCK_LANES]; PADDED_WIDTH],
        off_self: [[0.0; BLOCK_LANES]; PADDED_WIDTH],
        reward: [0.0; BLOCK_LANES],
        divisor: [0.0; BLOCK_LANES],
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
    /// from the first, as [`padded_dot_gathered`], then [`self_solved`]'s division. Written a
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

/// Storage for a [`PolicyEvaluator`]: the rows of a padded MDP of at most
/// [`POLICY_ROWS_STATES`] states under one policy (4.2 KiB; `const fn new()`, so a `static`
/// or a local filled in place), copied when the policy changes, in blocks of four states of
/// one half of the even/odd order, pair by pair across the states. The sweeps over them pick
/// no row by the action, read no reward through the action, and find no self-loop; they
/// gather the values, add the products and divide by the divisor (about 8 sweeps an
/// evaluation on the PolicyWalk bench, two evaluations a proposal), four states at once where
/// none of them reads another one's new value (every block of a grid world at least eight
/// wide), in state order within the block otherwise: the same operations in the same order as
/// the sweep over the MDP's rows, so the same bits.
pub struct PolicyRows {
    blocks: [PolicyBlock; POLICY_BLOCKS],
    len: usize,
    /// The policy the blocks hold (its first `S` entries, the evaluator's MDP's states) when
    /// `held`; a [`PolicyEvaluator`] starts with `held` false.
    policy: [u8; POLICY_ROWS_STATES],
    held: bool,
    /// The states whose reward may differ from the one the rows hold (empty but for rows
    /// resumed by [`PolicyEvaluator::resume`]): the next copy compares their rewards too.
    reward_changed: Range<usize>,
}

impl core::fmt::Debug for PolicyRows {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("PolicyRows")
            .field("blocks", &self.len)
            .field("held", &self.held)
            .finish()
    }
}

impl Default for PolicyRows {
    fn default() -> Self {
        Self::new()
    }
}

impl PolicyRows {
    /// No rows (a `const fn`: a `static`, or a local filled in place).
    #[inline(always)]
    pub const fn new() -> Self {
        PolicyRows {
            blocks: [PolicyBlock::EMPTY; POLICY_BLOCKS],
            len: 0,
            policy: [0; POLICY_ROWS_STATES],
            held: false,
            reward_changed: 0..0,
        }
    }

    /// Drops what the rows hold (they may be of another MDP now).
    pub(crate) fn forget(&mut self) {
        self.held = false;
    }

    /// Whether the rows hold a policy's rows.
    pub(crate) fn is_held(&self) -> bool {
        self.held
    }

    /// Takes `other`'s rows (field by field: a copy in place, not a clone moved in).
    pub(crate) fn copy_from(&mut self, other: &PolicyRows) {
        // The blocks in use only (25 of 32 at 100 states): the others are never read.
        let len = other.len.min(POLICY_BLOCKS);
        if let (Some(to), Some(from)) = (self.blocks.get_mut(..len), other.blocks.get(..len)) {
            to.copy_from_slice(from);
        }
        self.len = other.len;
        self.policy = other.policy;
        self.held = other.held;
        self.reward_changed = other.reward_changed.clone();
    }

    /// Takes the rows of `evaluation`'s policy (`rewards` holds each state's `width` reward
    /// entries, `pick` the policy's one): every state's when `held` is `None`, else only those
    /// of the states whose action differs from `held` (the policy these rows hold, of the
    /// same MDP) or, among the states `reward_changed` (those whose reward may differ from
    /// the one the rows hold), whose reward differs in its bits from the one held. False for
    /// more than [`POLICY_ROWS_STATES`] states, or when a row or reward is missing (validated
    /// inputs never are).
    #[inline(never)]
    fn fill<'r>(
        &mut self,
        evaluation: PaddedEvaluation<'_>,
        rewards: &'r [f32],
        width: usize,
        pick: &impl Fn(&'r [f32], usize) -> Option<&'r f32>,
        held: Option<&[u8]>,
        reward_changed: Range<usize>,
    ) -> bool {
        let states = evaluation.policy.len();
        if states > POLICY_ROWS_STATES {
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
            // The held action, and a reward that cannot have changed: the held row (the
            // common case, told without the block's place).
            let kept_action = held.is_some_and(|held| held.get(x) == Some(&action));
            if kept_action && !reward_changed.contains(&x) {
                continue;
            }
            let (b, lane) = (
                (x % 2) * even_blocks + (x / 2) / BLOCK_LANES,
                (x / 2) % BLOCK_LANES,
            );
            let a = action as usize;
            let (Some(block), Some(&reward)) = (self.blocks.get_mut(b), pick(r, a)) else {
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
            // A block's first state comes first (state order).
            if lane == 0 {
                block.first = x as u16;
            }
            if held.is_none() {
                block.lanes = lane as u8 + 1;
            }
        }
        self.len = even_blocks + (states / 2).div_ceil(BLOCK_LANES);
        for (block, _) in self.blocks.iter_mut().zip(touched).filter(|(_, t)| *t) {
            block.dependent = block.reads_an_earlier_lane();
        }
        true
    }

    /// One sweep in [`EVALUATION_ORDER`] of `cells`, reading `reads`; returns the largest
    /// change.
    #[inline(always)]
    fn sweep<V: Values + ?Sized>(&self, cells: &[Cell<f32>], reads: &V, gamma: f32) -> f32 {
        let mut residual = 0.0f32;
        for block in self.blocks.get(..self.len).unwrap_or(&[]) {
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
}

/// The loop of [`PaddedEvaluation::sweep`]: the cells it writes, the values its rows read,
/// the policy.
struct PolicySweep<'a, V: ?Sized> {
    cells: &'a [Cell<f32>],
    reads: &'a V,
    policy: &'a [u8],
    gamma: f32,
}

impl<V: Values + ?Sized> PolicySweep<'_, V> {
    /// Sweeps the states' rows and rewards (`N` and `P` a state's next states and
    /// probabilities, a slice or an array of the action count; `action` maps a policy entry to
    /// its row); returns the largest change.
    #[inline(always)]
    fn run<'a, 'r, N, P>(
        self,
        states: impl Iterator<Item = ((&'a N, &'a P), &'r [f32])> + Clone,
        action: impl Fn(usize) -> usize,
        pick: &impl Fn(&'r [f32], usize) -> Option<&'r f32>,
    ) -> f32
    where
        N: AsRef<[[u16; PADDED_WIDTH]]> + ?Sized + 'a,
        P: AsRef<[[f32; PADDED_WIDTH]]> + ?Sized + 'a,
    {
        let mut residual = 0.0f32;
        let states = states.zip(self.cells.iter().zip(self.policy)).zip(0usize..);
        in_evaluation_order(states, |((((next, prob), r), (cell, &a)), x)| {
            let a = action(a as usize);
            let (Some(n), Some(p), Some(&r)) =
                (next.as_ref().get(a), prob.as_ref().get(a), pick(r, a))
            else {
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
fn self_solved(r: f32, gamma: f32, off_self: f32, stay: f32) -> f32 {
    divide_unless_by_one(r + gamma * off_self, stay_divisor(gamma, stay))
}

/// `numerator / divisor`, without the division when `divisor` is exactly 1 (the
/// [`stay_divisor`] of a state without a self-loop: a grid world's interior). IEEE division by
/// 1 is exact, so the result is the division's to the bit; what the branch saves is the
/// divider's latency (about 10 cycles on the host, 14 on the Cortex-M4F) on the chain of
/// Gauss-Seidel reads, where each state waits on its north neighbour's new value: the
/// PolicyWalk bench runs about 1.05x as fast with it (README, Benchmarks).
#[inline(always)]
fn divide_unless_by_one(numerator: f32, divisor: f32) -> f32 {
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
fn stay_divisor(gamma: f32, stay: f32) -> f32 {
    let stay = if stay > 1.0 { 1.0 } else { stay };
    1.0 - gamma * stay
}

/// [`PaddedEvaluation::sweep`] over the CSR layout.
fn csr_evaluation_sweep(
    rows: CsrRows<'_>,
    reward: &Reward<'_>,
    a_n: usize,
    gamma: f32,
    policy: &[u8],
    values: &[Cell<f32>],
) -> f32 {
    let mut residual = 0.0f32;
    if values.is_empty() {
        return residual;
    }
    let states = policy.iter().zip(values).enumerate();
    in_evaluation_order(states, |(x, (&a, cell))| {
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

/// `max_x |V(x) - max_a (r(x,a) + gamma sum_y P_a(x,y) V(y))|`, the Bellman residual of `values`.
pub fn bellman_residual(mdp: &Mdp<'_>, reward: Reward<'_>, values: &[f32]) -> Result<f32, Error> {
    let (s, a_n) = (mdp.num_states(), mdp.num_actions());
    check_len(Field::Reward, reward.values(), reward.kind().len(s, a_n))?;
    check_len(Field::Values, values, s)?;
    let gamma = mdp.gamma();
    let mut residual = 0.0f32;
    if values.is_empty() {
        return Ok(residual);
    }
    with_rows!(mdp.transitions(), |rows| {
        for (x, &v) in values.iter().enumerate() {
            let mut best = f32::NEG_INFINITY;
            for a in 0..a_n {
                let row = x * a_n + a;
                best = best.max(reward.at(x, row) + gamma * rows.expectation(row, values));
            }
            residual = residual.max((v - best).abs());
        }
    });
    Ok(residual)
}

/// The policy error of `policy` against a target (FORMATS.md): the fraction of states whose
/// action is not optimal for the target, `Q*_target(x, a) < V*_target(x) - 1e-6 (1 + |V*|)`
/// (ties in the target count as right). `q_target` is `S x A`, `V*` is its row maximum.
pub fn policy_error(q_target: &[f32], num_actions: usize, policy: &[u8]) -> Result<f32, Error> {
    if num_actions == 0 || num_actions > crate::mdp::MAX_ACTIONS {
        let got = num_actions;
        return Err(Error::Count {
            field: Field::NumActions,
            min: 1,
            max: crate::mdp::MAX_ACTIONS,
            got,
        });
    }
    check_len(Field::Q, q_target, policy.len() * num_actions)?;
    if policy.is_empty() {
        return Err(Error::Count {
            field: Field::Policy,
            min: 1,
            max: crate::mdp::MAX_STATES,
            got: 0,
        });
    }
    let mut wrong = 0usize;
    for (x, (q_x, &a)) in q_target.chunks_exact(num_actions).zip(policy).enumerate() {
        let Some(&q_a) = q_x.get(a as usize) else {
            return Err(Error::Index {
                field: Field::Policy,
                at: x,
                value: a as usize,
                limit: num_actions,
            });
        };
        let v = q_x.iter().copied().fold(f32::NEG_INFINITY, f32::max);
        if q_a < v - 1e-6 * (1.0 + v.abs()) {
            wrong += 1;
        }
    }
    Ok(wrong as f32 / policy.len() as f32)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand_core::{Rng, SeedableRng};
    use rand_xoshiro::Xoshiro256PlusPlus;

    /// A float of either sign spread over many binades: `m * 2^e`, `m` in `[1, 2)`.
    fn spread(rng: &mut Xoshiro256PlusPlus) -> f32 {
        let bits = rng.next_u32();
        let mantissa = 1.0 + (bits >> 9) as f32 / (1u32 << 23) as f32;
        let exponent = ((bits >> 1) & 0x1f) as i32 - 16;
        let sign = if bits & 1 == 0 { 1.0 } else { -1.0 };
        sign * mantissa * libm::exp2f(exponent as f32)
    }

    /// The largest magnitude taken in lanes is the state-by-state loop's, and the checks of
    /// values and actions taken without an exit at each entry name the first entry at fault:
    /// random lengths (every remainder of the lanes), NaN, infinities and signed zeros at
    /// random places.
    #[test]
    fn the_scans_in_lanes_give_the_loops_results() {
        fn sequential(v: &[f32]) -> f32 {
            let mut m = 0.0f32;
            for x in v {
                if x.abs() > m {
                    m = x.abs();
                }
            }
            m
        }
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(5);
        let odd = [
            f32::NAN,
            f32::INFINITY,
            f32::NEG_INFINITY,
            -0.0,
            0.0,
            f32::MAX,
        ];
        for _ in 0..3_000 {
            let len = (rng.next_u32() % 40) as usize;
            let mut v = [0.0f32; 40];
            let mut policy = [0u8; 40];
            for (x, a) in v.iter_mut().zip(&mut policy) {
                *x = spread(&mut rng);
                *a = (rng.next_u32() % 4) as u8;
            }
            for _ in 0..rng.next_u32() % 3 {
                let at = (rng.next_u32() % 40) as usize;
                v[at] = odd[(rng.next_u32() % 6) as usize];
                policy[at] = 4 + (rng.next_u32() % 3) as u8;
            }
            let (v, policy) = (&v[..len], &policy[..len]);
            assert_eq!(max_abs(v).to_bits(), sequential(v).to_bits(), "{v:?}");
            let cells: [Cell<f32>; 40] =
                core::array::from_fn(|i| Cell::new(*v.get(i).unwrap_or(&0.0)));
            assert_eq!(
                max_abs_cells(&cells[..len]).to_bits(),
                sequential(v).to_bits()
            );
            let first_bad = v.iter().position(|x| !x.is_finite());
            match crate::error::check_finite(Field::Values, v) {
                Ok(()) => assert_eq!(first_bad, None),
                Err(Error::NotFinite { at, .. }) => assert_eq!(Some(at), first_bad),
                Err(e) => panic!("{e:?}"),
            }
            let first_out = policy.iter().position(|&a| a >= 4);
            match check_actions(policy, 4) {
                Ok(()) => assert_eq!(first_out, None),
                Err(Error::Index { at, value, .. }) => {
                    assert_eq!((Some(at), value), (first_out, policy[at] as usize))
                }
                Err(e) => panic!("{e:?}"),
            }
        }
    }

    /// Skipping a division by exactly 1 gives the division's bits: every finite or infinite
    /// numerator (random bit patterns, zeros of both signs, subnormals, the extremes) over 1
    /// and over the divisors of states with a self-loop, which are divided.
    #[test]
    fn a_division_by_one_is_skipped_with_the_bits_of_the_division() {
        let special = [
            0.0,
            -0.0,
            f32::MIN_POSITIVE,
            -f32::MIN_POSITIVE / 8.0,
            f32::MAX,
            f32::MIN,
            f32::INFINITY,
            f32::NEG_INFINITY,
            1.0,
            -1.0,
        ];
        for divisor in [1.0, 1.0 - 0.95 * 0.925, 1.0 - 0.95 * 0.05, 0.05, 2.0] {
            let mut rng = Xoshiro256PlusPlus::seed_from_u64(31);
            let random = core::iter::repeat_with(|| f32::from_bits(rng.next_u32())).take(20_000);
            for n in special.into_iter().chain(random.filter(|n| !n.is_nan())) {
                let got = divide_unless_by_one(n, divisor);
                assert_eq!(got.to_bits(), (n / divisor).to_bits(), "{n:e} / {divisor}");
            }
        }
    }

    /// [`ValuesScale`] stays above `max |V|` through sweeps that move the values in any
    /// direction and by any amount (sign flips, growth, cancellation), each change rounded as
    /// a sweep rounds it; taking `max |V|` resets it to the exact value.
    #[test]
    fn the_values_scale_bounds_max_abs_through_any_sweep() {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(12);
        for _ in 0..2_000 {
            let mut v = [0.0f32; 5];
            for x in &mut v {
                *x = spread(&mut rng);
            }
            let mut scale = ValuesScale::new(max_abs(&v));
            for sweep in 0..200 {
                let mut change = 0.0f32;
                for x in &mut v {
                    // A small step most of the time (a contraction near its end), a large
                    // one now and then.
                    let step = if rng.next_u32() % 4 == 0 {
                        spread(&mut rng)
                    } else {
                        *x * spread(&mut rng) * 1e-3
                    };
                    let new = *x + step;
                    change = change.max((new - *x).abs());
                    *x = new;
                }
                scale.add(change);
                assert!(
                    scale.bound >= max_abs(&v),
                    "sweep {sweep}: {} < {v:?}",
                    scale.bound
                );
                if sweep % 50 == 49 {
                    // A zero residual is at any floor: the test takes the exact maximum.
                    assert!(scale.at_floor(0.0, 0.0, true, || max_abs(&v)));
                    assert_eq!(scale.bound, max_abs(&v));
                }
            }
        }
    }

    /// The floor test takes `max |V|` only when the bound could pass, and then decides with
    /// the exact value: a bound far above `max |V|` that passes is replaced, one that cannot
    /// pass is not.
    #[test]
    fn the_values_scale_decides_with_the_exact_maximum() {
        let mut scale = ValuesScale::new(1.0);
        // Within 4 ulps of a bound of 1: the exact maximum (1e-3) is taken, and fails.
        let mut taken = false;
        assert!(!scale.at_floor(2.0 * f32::EPSILON, 0.0, false, || {
            taken = true;
            1e-3
        }));
        assert!(taken);
        assert_eq!(scale.bound, 1e-3);
        // A residual no bound of 1e-3 could pass: nothing taken.
        assert!(!scale.at_floor(1e-4, 0.0, true, || unreachable!()));
        // The reward's scale counts: 4 ulps of 1 + 1e-3.
        assert!(scale.at_floor(3.0 * f32::EPSILON, 1.0, false, || 1e-3));
    }

    /// One sweep of value iteration and of policy evaluation, on every layout and branch
    /// (CSR, padded with one action, padded with four actions whose rows share their next
    /// states), updates the even states, then the odd ones: on the chain `x -> x + 1` (the
    /// last state absorbing), `gamma = 1/2`, `r = 1`, from `V = 0`, state 1 reads state 2's
    /// new value (1) and states 0 and 2 read the old zeros, so `V = [1, 1.5, 1, 1]`, where the
    /// state order would give `[1, 1, 1, 1]` (policy evaluation's last entry is 2, its
    /// self-loop solved: [`self_solved`]).
    #[test]
    fn one_sweep_updates_the_even_states_then_the_odd_ones() {
        use crate::mdp::{Mdp, Reward, Transitions};
        const S: usize = 4;
        let succ = |x: usize| (x + 1).min(S - 1) as u16;
        let run_end: [u32; S] = [1, 2, 3, 4];
        let next: [u16; S] = core::array::from_fn(succ);
        let prob = [1.0f32; S];
        let one: [[u16; PADDED_WIDTH]; S] = core::array::from_fn(|x| [succ(x); PADDED_WIDTH]);
        let one_p = [[1.0f32, 0.0, 0.0, 0.0]; S];
        let four: [[u16; PADDED_WIDTH]; 4 * S] =
            core::array::from_fn(|row| [succ(row / 4); PADDED_WIDTH]);
        let four_p = [[1.0f32, 0.0, 0.0, 0.0]; 4 * S];
        let layouts = [
            Transitions::new_checked(S, 1, &run_end, &next, &prob).unwrap(),
            Transitions::padded_checked(S, 1, &one, &one_p).unwrap(),
            Transitions::padded_checked(S, 4, &four, &four_p).unwrap(),
        ];
        assert!(layouts[2].shares_next_states());
        let once = SolveOptions {
            tolerance: 1e-6,
            max_iterations: 1,
        };
        for transitions in layouts {
            let a_n = transitions.num_actions();
            let mdp = Mdp::new_checked(transitions, 0.5).unwrap();
            let r = [1.0f32; S];
            let reward = Reward::state(&mdp, &r).unwrap();
            let mut v = [0.0f32; S];
            let mut q = [0.0f32; 4 * S];
            let report = value_iteration(&mdp, reward, &mut v, &mut q[..S * a_n], once).unwrap();
            assert_eq!(report.status, SolveStatus::IterationLimit);
            assert_eq!(v, [1.0, 1.5, 1.0, 1.0], "value iteration, {a_n} action(s)");
            let mut v = [0.0f32; S];
            let report = evaluate_policy(&mdp, reward, &[0; S], &mut v, once).unwrap();
            assert_eq!(report.status, SolveStatus::IterationLimit);
            // Policy evaluation solves the absorbing state's self-loop: 1 / (1 - 1/2).
            assert_eq!(
                v,
                [1.0, 1.5, 1.0, 2.0],
                "policy evaluation, {a_n} action(s)"
            );
        }
    }

    /// Policy evaluation solves each state's self-loop within the sweep: one state that stays
    /// with probability 1 reaches `r / (1 - gamma)` in its first sweep (value iteration's form
    /// would move it by `gamma` of its error a sweep), on both layouts; and a self-loop whose
    /// repeated pairs sum past 1 (within the row tolerance) still divides by a positive
    /// `1 - gamma`, where `1 - gamma * stay` would turn the value's sign.
    #[test]
    fn policy_evaluation_solves_each_states_self_loop() {
        use crate::mdp::{Mdp, Reward, Transitions};
        let one_p = [[1.0f32, 0.0, 0.0, 0.0]];
        let layouts = [
            Transitions::new_checked(1, 1, &[1], &[0], &[1.0]).unwrap(),
            Transitions::padded_checked(1, 1, &[[0; PADDED_WIDTH]], &one_p).unwrap(),
        ];
        for transitions in layouts {
            let mdp = Mdp::new_checked(transitions, 0.9).unwrap();
            let reward = Reward::state(&mdp, &[1.0]).unwrap();
            let mut v = [0.0f32];
            let report =
                evaluate_policy(&mdp, reward, &[0], &mut v, SolveOptions::DEFAULT).unwrap();
            assert_eq!(v, [1.0 / (1.0 - 0.9f32)], "{report:?}");
            // The second sweep changes nothing: converged with a zero bound.
            assert_eq!(report.iterations, 2, "{report:?}");
            assert_eq!(report.error_bound, 0.0, "{report:?}");
        }
        let gamma = 1.0 - f32::EPSILON / 2.0;
        let over_p = [[0.6f32, 0.400_005, 0.0, 0.0]];
        let over = [
            Transitions::new_checked(1, 1, &[2], &[0, 0], &[0.6, 0.400_005]).unwrap(),
            Transitions::padded_checked(1, 1, &[[0; PADDED_WIDTH]], &over_p).unwrap(),
        ];
        for transitions in over {
            let mdp = Mdp::new_checked(transitions, gamma).unwrap();
            let reward = Reward::state(&mdp, &[1.0]).unwrap();
            let mut v = [0.0f32];
            let once = SolveOptions {
                max_iterations: 1,
                ..SolveOptions::DEFAULT
            };
            evaluate_policy(&mdp, reward, &[0], &mut v, once).unwrap();
            assert_eq!(
                v,
                [1.0 / (1.0 - gamma)],
                "padded {}",
                transitions.is_padded()
            );
        }
    }

    /// The blocks of a grid world at least eight wide are all independent (no state reads
    /// one updated before it in its block), so they are updated four at once; on a 6-wide
    /// grid a state's north neighbour is three states back in its half, and the blocks that
    /// hold both are updated in state order. The layouts test compares both grids' policy
    /// evaluations with the CSR layout's bit for bit.
    #[test]
    fn policy_blocks_are_independent_unless_a_state_reads_an_earlier_one_of_its_block() {
        use crate::mdp::{Mdp, PaddedStorage, Reward};
        use crate::worlds::{GridWorld, World};
        for (w, h, dependent) in [(10usize, 10usize, 0usize), (8, 8, 0), (6, 4, 6)] {
            let n = w * h;
            let g = GridWorld::new_checked(w, h, 0.1).unwrap();
            let mut storage = PaddedStorage::<100, 4>::new();
            let mdp = Mdp::new_checked(g.build_into_padded(&mut storage).unwrap(), 0.95).unwrap();
            let reward = [0.5f32; 100];
            let reward = Reward::state(&mdp, &reward[..n]).unwrap();
            let policy = [1u8; 100];
            let LayoutRows::Padded(rows) = mdp.transitions().layout_rows() else {
                panic!("padded");
            };
            let evaluation = PaddedEvaluation {
                rows,
                a_n: 4,
                gamma: 0.95,
                policy: &policy[..n],
            };
            let mut blocks = PolicyRows::new();
            assert!(blocks.fill(
                evaluation,
                reward.values(),
                1,
                &|r, _| r.first(),
                None,
                0..0
            ));
            let filled = &blocks.blocks[..blocks.len];
            assert_eq!(filled.len(), 2 * (n / 2).div_ceil(BLOCK_LANES), "{w}x{h}");
            let states: usize = filled.iter().map(|b| usize::from(b.lanes)).sum();
            assert_eq!(states, n, "{w}x{h}");
            let found = filled.iter().filter(|b| b.dependent).count();
            assert_eq!(found, dependent, "{w}x{h}");
        }
    }

    /// A policy that changes in one state copies that state's row again and looks again for
    /// reads within its block: in a 16-state MDP whose action 0 stays and whose action 1 takes
    /// state 14 halfway to state 8, updated before it in its block (8, 10, 12, 14), state 14
    /// going with action 1 makes that block one to update in state order (the first block
    /// untouched); the kept evaluator gives the bits of a fresh one for each policy.
    #[test]
    fn a_changed_state_of_a_block_is_looked_at_again() {
        use crate::mdp::{Mdp, Reward, Transitions};
        let mut next = [[0u16; PADDED_WIDTH]; 32];
        let mut prob = [[0.0f32; PADDED_WIDTH]; 32];
        for x in 0..16 {
            for a in 0..2 {
                next[2 * x + a] = [x as u16; PADDED_WIDTH];
                prob[2 * x + a] = [1.0, 0.0, 0.0, 0.0];
            }
        }
        next[2 * 14 + 1] = [8, 14, 14, 14];
        prob[2 * 14 + 1] = [0.5, 0.5, 0.0, 0.0];
        let transitions = Transitions::padded_checked(16, 2, &next, &prob).unwrap();
        let mdp = Mdp::new_checked(transitions, 0.9).unwrap();
        let reward: [f32; 16] = core::array::from_fn(|x| (x % 5) as f32 + 1.0);
        let reward = Reward::state(&mdp, &reward).unwrap();
        let stay = [0u8; 16];
        let mut toward_8 = stay;
        toward_8[14] = 1;
        let mut rows = PolicyRows::new();
        let mut evaluator = PolicyEvaluator::new(&mdp, reward, &mut rows);
        for policy in [&stay, &toward_8, &stay] {
            let (mut kept, mut fresh) = ([0.0f32; 16], [0.0f32; 16]);
            let a = evaluator
                .evaluate(policy, &mut kept, SolveOptions::DEFAULT)
                .unwrap();
            let b = evaluate_policy(&mdp, reward, policy, &mut fresh, SolveOptions::DEFAULT);
            assert_eq!(a, b.unwrap());
            assert_eq!(kept.map(f32::to_bits), fresh.map(f32::to_bits));
            let blocks = &evaluator.rows.blocks[..evaluator.rows.len];
            let dependent: [bool; 4] = core::array::from_fn(|b| blocks[b].dependent);
            assert_eq!(dependent, [false, policy[14] == 1, false, false]);
        }
    }

    /// The rows a policy evaluation keeps (on the stack of `solve_near`, and of
    /// `evaluate_policy`) are the 4.2 KiB the README and `docs/EMBEDDED.md` count: 32 blocks
    /// of four states and the policy they hold.
    #[test]
    fn policy_rows_take_the_stack_the_docs_count() {
        assert_eq!(POLICY_BLOCKS * BLOCK_LANES, POLICY_ROWS_STATES);
        let size = core::mem::size_of::<PolicyRows>();
        assert!((4096..=4400).contains(&size), "{size} B");
        extern crate std;
        let shown = std::format!("{:?}", PolicyRows::new());
        assert!(shown.starts_with("PolicyRows"), "{shown}");
    }

    /// A [`PolicyEvaluator`] kept across policies copies the rows again for each new one:
    /// every evaluation has the bits of a fresh [`evaluate_policy`] from the same values,
    /// also when an earlier policy comes back and when the policy changes in one state (only
    /// its row recopied), and a new evaluator over the same rows under another reward copies
    /// them afresh.
    #[test]
    fn a_policy_evaluator_gives_each_policy_the_bits_of_a_fresh_evaluation() {
        use crate::mdp::{Mdp, PaddedStorage, Reward};
        use crate::worlds::{GridWorld, World};
        let g = GridWorld::new_checked(10, 10, 0.1).unwrap();
        let mut storage = PaddedStorage::<100, 4>::new();
        let mdp = Mdp::new_checked(g.build_into_padded(&mut storage).unwrap(), 0.95).unwrap();
        let mut reward = [0.0f32; 100];
        for (x, r) in reward.iter_mut().enumerate() {
            *r = ((x * 37) % 11) as f32 / 10.0;
        }
        let reward = Reward::state(&mdp, &reward).unwrap();
        let first: [u8; 100] = core::array::from_fn(|x| ((x * 7 + x / 3) % 4) as u8);
        let mut one_changed = first;
        one_changed[42] = (one_changed[42] + 1) % 4;
        let other = [2u8; 100];
        let loose = SolveOptions {
            tolerance: 1e-2,
            ..SolveOptions::DEFAULT
        };
        let mut rows = PolicyRows::new();
        let mut evaluator = PolicyEvaluator::new(&mdp, reward, &mut rows);
        let mut kept = [0.0f32; 100];
        let mut fresh = [0.0f32; 100];
        for (policy, options) in [
            (&first, loose),
            (&first, SolveOptions::DEFAULT),
            (&one_changed, SolveOptions::DEFAULT),
            (&other, loose),
            (&first, SolveOptions::DEFAULT),
        ] {
            let a = evaluator.evaluate(policy, &mut kept, options).unwrap();
            let b = evaluate_policy(&mdp, reward, policy, &mut fresh, options).unwrap();
            assert_eq!(a, b);
            assert_eq!(kept.map(f32::to_bits), fresh.map(f32::to_bits));
        }
        // The same rows under another reward: a new evaluator copies them afresh, even for
        // the policy they hold.
        let mut other_reward = [0.0f32; 100];
        for (x, r) in other_reward.iter_mut().enumerate() {
            *r = ((x * 13) % 7) as f32 / 3.0;
        }
        let other_reward = Reward::state(&mdp, &other_reward).unwrap();
        let mut evaluator = PolicyEvaluator::new(&mdp, other_reward, &mut rows);
        let (mut kept, mut fresh) = ([0.0f32; 100], [0.0f32; 100]);
        let a = evaluator
            .evaluate(&first, &mut kept, SolveOptions::DEFAULT)
            .unwrap();
        let b = evaluate_policy(
            &mdp,
            other_reward,
            &first,
            &mut fresh,
            SolveOptions::DEFAULT,
        );
        assert_eq!(a, b.unwrap());
        assert_eq!(kept.map(f32::to_bits), fresh.map(f32::to_bits));
    }

    /// `r` as a state-action reward of `mdp`, or as a state reward.
    fn reward_of<'a>(mdp: &Mdp<'_>, r: &'a [f32], state_action: bool) -> Reward<'a> {
        if state_action {
            Reward::state_action(mdp, r).unwrap()
        } else {
            Reward::state(mdp, r).unwrap()
        }
    }

    /// `q_from_values_near` gives the bits of a full backup whatever states changed (none,
    /// the first, the last, two far apart, all), for a state and a state-action reward, on
    /// the padded grid (rows sharing their next states), the same grid in CSR, and a padded
    /// MDP of two actions; the states it leaves to `near_q` are those whose reward kept its
    /// bits.
    #[test]
    fn a_backup_near_a_known_one_gives_the_bits_of_a_full_backup() {
        use crate::mdp::{Mdp, PaddedStorage, TransitionStorage, Transitions};
        use crate::worlds::{GridWorld, World};
        let g = GridWorld::new_checked(10, 10, 0.1).unwrap();
        let mut padded = PaddedStorage::<100, 4>::new();
        let mut csr = TransitionStorage::<100, 4, 1600>::new();
        let mut next = [[0u16; PADDED_WIDTH]; 200];
        let mut prob = [[0.0f32; PADDED_WIDTH]; 200];
        for x in 0..100 {
            next[2 * x] = [x as u16; PADDED_WIDTH];
            prob[2 * x] = [1.0, 0.0, 0.0, 0.0];
            next[2 * x + 1] = [((x + 1) % 100) as u16, ((x + 37) % 100) as u16, 0, 0];
            prob[2 * x + 1] = [0.75, 0.25, 0.0, 0.0];
        }
        let mdps = [
            Mdp::new_checked(g.build_into_padded(&mut padded).unwrap(), 0.95).unwrap(),
            Mdp::new_checked(g.build_into(&mut csr).unwrap(), 0.95).unwrap(),
            Mdp::new_checked(
                Transitions::padded_checked(100, 2, &next, &prob).unwrap(),
                0.9,
            )
            .unwrap(),
        ];
        let values: [f32; 100] = core::array::from_fn(|x| ((x * 29) % 13) as f32 / 7.0 - 0.5);
        for mdp in &mdps {
            let a_n = mdp.num_actions();
            for state_action in [false, true] {
                let len = if state_action { 100 * a_n } else { 100 };
                let near: [f32; 400] = core::array::from_fn(|i| ((i * 37) % 11) as f32 / 10.0);
                let near = &near[..len];
                let mut near_q = [0.0f32; 400];
                q_from_values(
                    mdp,
                    reward_of(mdp, near, state_action),
                    &values,
                    &mut near_q[..100 * a_n],
                )
                .unwrap();
                let per_state = len / 100;
                for changed in [&[][..], &[0], &[99], &[3, 57], &[0, 42, 99]] {
                    let mut now = [0.0f32; 400];
                    now[..len].copy_from_slice(near);
                    for &x in changed {
                        now[x * per_state + per_state - 1] += 0.25;
                    }
                    let (mut full, mut known) = ([0.0f32; 400], [0.0f32; 400]);
                    let reward = reward_of(mdp, &now[..len], state_action);
                    q_from_values(mdp, reward, &values, &mut full[..100 * a_n]).unwrap();
                    let (q, near_q) = (&mut known[..100 * a_n], &near_q[..100 * a_n]);
                    let backed_up = q_from_values_near(mdp, reward, &values, q, near, near_q);
                    let what = (a_n, state_action, changed);
                    // The states from the first to the last changed one.
                    let expected = match changed {
                        [] => 0..0,
                        [first, .., last] => *first..last + 1,
                        [only] => *only..only + 1,
                    };
                    assert_eq!(backed_up, Ok(expected), "{what:?}");
                    assert_eq!(full.map(f32::to_bits), known.map(f32::to_bits), "{what:?}");
                    // The changed states' rows did change: the test sees a stale copy.
                    for &x in changed {
                        let rows = x * a_n..(x + 1) * a_n;
                        assert_ne!(full[rows.clone()], near_q[rows], "{what:?} {x}");
                    }
                }
                // Every state changed; and a near reward of another length is refused.
                let all: [f32; 400] =
                    core::array::from_fn(|i| near.get(i).map_or(0.0, |r| r * 2.0));
                let (mut full, mut known) = ([0.0f32; 400], [0.0f32; 400]);
                let reward = reward_of(mdp, &all[..len], state_action);
                q_from_values(mdp, reward, &values, &mut full[..100 * a_n]).unwrap();
                let (q, near_q) = (&mut known[..100 * a_n], &near_q[..100 * a_n]);
                let short = &near[..len - 1];
                assert!(q_from_values_near(mdp, reward, &values, q, short, near_q).is_err());
                let backed_up = q_from_values_near(mdp, reward, &values, q, near, near_q);
                // The states from the first to the last one with a nonzero entry (doubled):
                // a state reward is 0 at states 0 and 99.
                let expected = if state_action { 0..100 } else { 1..99 };
                assert_eq!(backed_up, Ok(expected), "{len}");
                assert_eq!(full.map(f32::to_bits), known.map(f32::to_bits));
            }
        }
    }

    /// Rows resumed under another reward recopy the states whose reward or action changed
    /// (and only those, so a stale row would show): each evaluation gives the bits of a fresh
    /// one, for a state and a state-action reward.
    #[test]
    fn resumed_rows_recopy_the_states_whose_reward_or_action_changed() {
        use crate::mdp::{Mdp, PaddedStorage};
        use crate::worlds::{GridWorld, World};
        let g = GridWorld::new_checked(10, 10, 0.1).unwrap();
        let mut storage = PaddedStorage::<100, 4>::new();
        let mdp = Mdp::new_checked(g.build_into_padded(&mut storage).unwrap(), 0.95).unwrap();
        let first: [u8; 100] = core::array::from_fn(|x| ((x * 7 + x / 3) % 4) as u8);
        let mut second = first;
        second[7] = (second[7] + 1) % 4;
        for state_action in [false, true] {
            let len = if state_action { 400 } else { 100 };
            let before: [f32; 400] = core::array::from_fn(|i| ((i * 37) % 11) as f32 / 10.0);
            let mut after = before;
            // State 42's reward under its action in `first` and `second`, and states 0
            // and 99 (all entries for a state-action reward).
            for x in [0usize, 42, 99] {
                let entries = if state_action {
                    4 * x..4 * x + 4
                } else {
                    x..x + 1
                };
                for r in &mut after[entries] {
                    *r += 0.5;
                }
            }
            let mut filled = PolicyRows::new();
            let mut values = [0.0f32; 100];
            let reward = reward_of(&mdp, &before[..len], state_action);
            PolicyEvaluator::new(&mdp, reward, &mut filled)
                .evaluate(&first, &mut values, SolveOptions::DEFAULT)
                .unwrap();
            // A copy holds what the rows held (the policy and its rows).
            let mut rows = PolicyRows::new();
            rows.copy_from(&filled);
            assert!(rows.is_held() && rows.policy == filled.policy && rows.len == filled.len);
            let mut held = &before;
            for (now, policy) in [(&after, &first), (&after, &second), (&before, &second)] {
                let reward = reward_of(&mdp, &now[..len], state_action);
                let changed = changed_states(&reward, &held[..len], 4);
                held = now;
                let (mut kept, mut fresh) = (values, values);
                let a = PolicyEvaluator::resume(&mdp, reward, &mut rows, changed)
                    .evaluate(policy, &mut kept, SolveOptions::DEFAULT)
                    .unwrap();
                let b = evaluate_policy(&mdp, reward, policy, &mut fresh, SolveOptions::DEFAULT);
                assert_eq!(a, b.unwrap(), "{state_action}");
                assert_eq!(
                    kept.map(f32::to_bits),
                    fresh.map(f32::to_bits),
                    "{state_action}"
                );
                values = kept;
            }
        }
    }
}
