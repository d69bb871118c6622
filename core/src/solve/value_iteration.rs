//! Value iteration: a steppable [`ValueIteration`] and its Gauss-Seidel Bellman sweeps, one
//! per layout of the transitions.

use core::cell::Cell;
use core::ops::{ControlFlow, Range};

use super::backup::backup_q_from;
use super::gauss_seidel::{AllStates, Blocked, SweepStates, past_blocked_order, write_state};
use super::scan::{at, max_abs, max_abs_cells};
use super::stop::{SolveOptions, SolveReport, SolveStatus, StopRule, Sweep};
use crate::error::{Error, Field, check_len};
#[cfg(feature = "wide-states")]
use crate::mdp::SharedRows;
use crate::mdp::{
    ChunkedRows, LayoutRows, Mdp, PADDED_WIDTH, PaddedRows, Reward, RewardKind, Rows, SmallValues,
    StateCells, StateIndex, Values, padded_dot, padded_dot_gathered, padded_gather,
};
use crate::observe::Observer;

/// Value iteration as a steppable state over borrowed buffers.
#[derive(Debug)]
pub struct ValueIteration<'m, 'b> {
    sweeps: Sweeps<'m, 'b>,
    /// The values of a small padded MDP during the sweeps ([`SmallValues`]), written back
    /// into `values` when the iteration ends (it holds `values` until then).
    small: Option<SmallValues>,
}

impl Drop for ValueIteration<'_, '_> {
    fn drop(&mut self) {
        if let Some(small) = &self.small {
            small.store(self.sweeps.values);
        }
    }
}

/// The state of value iteration but for the [`SmallValues`] copy of the values, which
/// [`ValueIteration`] owns and [`value_iteration`] keeps in its own frame.
#[derive(Debug)]
struct Sweeps<'m, 'b> {
    mdp: Mdp<'m>,
    reward: Reward<'m>,
    values: &'b mut [f32],
    q: &'b mut [f32],
    stop: StopRule,
}

impl<'m, 'b> Sweeps<'m, 'b> {
    /// [`ValueIteration::new_checked`]'s checks and start.
    fn new_checked(
        mdp: &Mdp<'m>,
        reward: Reward<'m>,
        values: &'b mut [f32],
        q: &'b mut [f32],
        options: SolveOptions,
    ) -> Result<Self, Error> {
        let stop = StopRule::new_checked(mdp, &reward, values, options)?;
        check_len(Field::Q, q, mdp.num_states() * mdp.num_actions())?;
        Ok(Sweeps {
            mdp: *mdp,
            reward,
            values,
            q,
            stop,
        })
    }

    /// Whether the sweeps read the values from a [`SmallValues`] copy (a padded MDP, or with
    /// the feature `chunked-kernels` a chunked one of one chunk a row).
    fn reads_small(&self) -> bool {
        match self.mdp.transitions().layout_rows() {
            LayoutRows::Padded(_) => true,
            #[cfg(feature = "chunked-kernels")]
            LayoutRows::Chunked(rows) => rows.one_chunk_rows().is_some(),
            _ => false,
        }
    }

    /// [`ValueIteration::step`], the values in `small` when it is given.
    #[inline(always)]
    fn step(&mut self, small: Option<&SmallValues>) -> f32 {
        let cells = Cell::from_mut(&mut *self.values).as_slice_of_cells();
        let residual = whole_sweep(&self.mdp, &self.reward, cells, small);
        let values = &*self.values;
        self.stop.record(residual, || match small {
            Some(small) => max_abs_cells(small.cells()),
            None => max_abs(values),
        });
        residual
    }

    /// [`ValueIteration::status`].
    fn status(&self) -> Option<SolveStatus> {
        self.stop.status()
    }

    /// [`ValueIteration::run`], the values in `small` when it is given (written back at the
    /// end).
    #[inline(always)]
    fn run(
        &mut self,
        small: Option<&SmallValues>,
        observer: &mut impl Observer<Sweep>,
    ) -> SolveReport {
        let status = loop {
            let residual = self.step(small);
            observer.observe(&Sweep {
                iteration: self.stop.iterations(),
                residual,
            });
            if let Some(status) = self.status() {
                break status;
            }
        };
        // The backup reads the final values from the copy that holds them (no second copy),
        // after writing them back.
        if let Some(small) = small {
            small.store(self.values);
        }
        backup_q_from(&self.mdp, &self.reward, self.values, small, self.q);
        self.stop.report(status)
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
        let sweeps = Sweeps::new_checked(mdp, reward, values, q, options)?;
        let small = if sweeps.reads_small() {
            SmallValues::load(sweeps.values)
        } else {
            None
        };
        Ok(ValueIteration { sweeps, small })
    }

    /// One Bellman sweep of the values; returns its residual. (`Q` is filled by
    /// [`run`](Self::run), from the final values.)
    pub fn step(&mut self) -> f32 {
        self.sweeps.step(self.small.as_ref())
    }

    /// The status the current iterate has.
    pub fn status(&self) -> Option<SolveStatus> {
        self.sweeps.status()
    }

    /// Sweeps until a status is reached, showing every sweep to `observer`; the values end up
    /// in the caller's `values` buffer and `Q` in `q`.
    pub fn run(mut self, observer: &mut impl Observer<Sweep>) -> SolveReport {
        let report = self.sweeps.run(self.small.as_ref(), observer);
        self.small = None;
        report
    }
}

/// Solves for `V*` and `Q*` by value iteration (Gauss-Seidel sweeps in place),
/// warm-started from `values`.
///
/// `values` (length `S`) holds the start on entry and `V*` on return, `q` (length `S * A`)
/// receives `Q*`.
// Not inlined: the copy of the values (1 KiB) stays in this frame, not in a caller's.
#[inline(never)]
pub fn value_iteration(
    mdp: &Mdp<'_>,
    reward: Reward<'_>,
    values: &mut [f32],
    q: &mut [f32],
    options: SolveOptions,
) -> Result<SolveReport, Error> {
    // The copy of a small MDP's values in this frame.
    let mut small = const { SmallValues::empty() };
    value_iteration_in(mdp, reward, values, q, options, &mut small)
}

/// [`value_iteration`], a small MDP's values copied into `small` (lent by the caller: not in
/// a stack frame) during the sweeps.
#[inline(never)]
pub(crate) fn value_iteration_in(
    mdp: &Mdp<'_>,
    reward: Reward<'_>,
    values: &mut [f32],
    q: &mut [f32],
    options: SolveOptions,
    small: &mut SmallValues,
) -> Result<SolveReport, Error> {
    let mut sweeps = Sweeps::new_checked(mdp, reward, values, q, options)?;
    let small = (sweeps.reads_small() && small.fill(sweeps.values)).then_some(&*small);
    Ok(sweeps.run(small, &mut ()))
}

/// [`bellman_sweep`] of every state.
fn whole_sweep(
    mdp: &Mdp<'_>,
    reward: &Reward<'_>,
    cells: &[Cell<f32>],
    small: Option<&SmallValues>,
) -> f32 {
    if past_blocked_order(cells.len()) {
        bellman_sweep(mdp, reward, cells, small, Blocked(AllStates))
    } else {
        bellman_sweep(mdp, reward, cells, small, AllStates)
    }
}

/// [`bellman_sweep`] of the states in `states` (within `0..S`), reading and writing `cells`.
pub(super) fn block_sweep(
    mdp: &Mdp<'_>,
    reward: &Reward<'_>,
    cells: &[Cell<f32>],
    states: Range<usize>,
) -> f32 {
    if past_blocked_order(mdp.num_states()) {
        bellman_sweep(mdp, reward, cells, None, Blocked(states))
    } else {
        bellman_sweep(mdp, reward, cells, None, states)
    }
}

/// One sweep of the states in `states` (all of them, or a block within `0..S`):
/// `v_next(x) = max_a r(x,a) + gamma sum_y P_a(x,y) v(y)` written into `cells` (one cell per
/// state, all of them read), or into `small` when it is given (a [`SmallValues`] copy of the
/// cells, which a padded sweep then reads and writes instead); returns the largest
/// `|v_next - v|` of those states. `Q` is not stored here (that would double the memory
/// traffic of every sweep); [`ValueIteration::run`] backs it up once from the final values.
#[inline(always)]
fn bellman_sweep(
    mdp: &Mdp<'_>,
    reward: &Reward<'_>,
    cells: &[Cell<f32>],
    small: Option<&SmallValues>,
    states: impl SweepStates,
) -> f32 {
    let r = reward.values();
    let gamma = mdp.gamma();
    let a_n = mdp.num_actions();
    let kind = reward.kind();
    match mdp.transitions().layout_rows() {
        LayoutRows::Padded(rows) => match small {
            Some(small) => padded_bellman_sweep::<false, _, _, _>(
                rows,
                a_n,
                reward,
                gamma,
                (small, small),
                states,
            ),
            None => padded_bellman_sweep::<false, _, _, _>(
                rows,
                a_n,
                reward,
                gamma,
                (cells, cells),
                states,
            ),
        },
        // `max_a (r(x) + gamma E_a)` is `r(x) + gamma max_a E_a` exactly (rounding is
        // monotone), with one multiply-add per state instead of per row.
        LayoutRows::Csr(rows) => rows_bellman_sweep(rows, mdp, kind, r, cells, states),
        #[cfg(feature = "wide-states")]
        LayoutRows::WidePadded(rows) => {
            padded_bellman_sweep::<false, _, _, _>(rows, a_n, reward, gamma, (cells, cells), states)
        }
        #[cfg(feature = "wide-states")]
        LayoutRows::WideShared(rows) => {
            shared_bellman_sweep(rows, (a_n, reward, gamma), cells, states)
        }
        #[cfg(feature = "wide-states")]
        LayoutRows::WideCsr(rows) => rows_bellman_sweep(rows, mdp, kind, r, cells, states),
        LayoutRows::Chunked(rows) => {
            chunked_bellman_sweep(rows, (a_n, reward, gamma), cells, small, states)
        }
    }
}

/// [`bellman_sweep`] for the chunked layout: with the feature `chunked-kernels`, rows of one
/// chunk each with the padded sweep's loops, each row's sum from `+0` (the values in `small`
/// when it is given), and rows that share each state's next states read once a state; else,
/// or for other rows, [`chunked_sweep`]. The same bits every way.
#[inline(always)]
fn chunked_bellman_sweep(
    rows: ChunkedRows<'_>,
    (a_n, reward, gamma): (usize, &Reward<'_>, f32),
    cells: &[Cell<f32>],
    small: Option<&SmallValues>,
    states: impl SweepStates,
) -> f32 {
    let of_mdp = (a_n, reward.kind(), reward.values(), gamma);
    #[cfg(feature = "chunked-kernels")]
    match (rows.one_chunk_rows(), small) {
        (Some(padded), Some(small)) => {
            let values = (small, small);
            return padded_bellman_sweep::<true, _, _, _>(
                padded, a_n, reward, gamma, values, states,
            );
        }
        (Some(padded), None) => {
            let values = (cells, cells);
            return padded_bellman_sweep::<true, _, _, _>(
                padded, a_n, reward, gamma, values, states,
            );
        }
        (None, _) if rows.shared_next => {
            return chunked_rows_sweep::<true>(rows, of_mdp, cells, states);
        }
        (None, _) => {}
    }
    // Without the feature no sweep is given a copy of a chunked MDP's values.
    #[cfg(not(feature = "chunked-kernels"))]
    let _ = small;
    chunked_rows_sweep::<false>(rows, of_mdp, cells, states)
}

/// [`chunked_bellman_sweep`] over the chunks of each state's rows ([`chunked_sweep`]).
#[inline(always)]
fn chunked_rows_sweep<const SHARED: bool>(
    rows: ChunkedRows<'_>,
    (a_n, kind, r, gamma): (usize, RewardKind, &[f32], f32),
    cells: &[Cell<f32>],
    states: impl SweepStates,
) -> f32 {
    match kind {
        RewardKind::State => chunked_sweep::<SHARED>(
            rows,
            a_n,
            (cells, states),
            |_, e| e,
            |x, best| at(r, x) + gamma * best,
        ),
        RewardKind::StateAction => chunked_sweep::<SHARED>(
            rows,
            a_n,
            (cells, states),
            |row, e| at(r, row) + gamma * e,
            |_, best| best,
        ),
    }
}

/// [`bellman_sweep`] over a layout's [`Rows`] (the CSR and the chunked layouts).
#[inline(always)]
fn rows_bellman_sweep<R: Rows>(
    rows: R,
    mdp: &Mdp<'_>,
    kind: RewardKind,
    r: &[f32],
    v: &[Cell<f32>],
    states: impl SweepStates,
) -> f32 {
    let gamma = mdp.gamma();
    let block = (v, states);
    match kind {
        RewardKind::State => sweep_with(
            rows,
            mdp,
            block,
            |_, e| e,
            |x, best| at(r, x) + gamma * best,
        ),
        RewardKind::StateAction => sweep_with(
            rows,
            mdp,
            block,
            |row, e| at(r, row) + gamma * e,
            |_, best| best,
        ),
    }
}

/// [`bellman_sweep`] for the padded layout: the rows taken state by state (`A` rows of
/// [`PADDED_WIDTH`] pairs each) together with the state's reward
/// entries, and the values cell by cell, so that the loop indexes nothing but the next
/// states (writing `cells` and reading `reads`: the same cells, or a [`SmallValues`] holding
/// them). Four actions (the grid-worlds') take each state's rows and rewards as fixed-size
/// arrays, so the loop over them unrolls and reads each reward without a bounds check.
#[inline(always)]
fn padded_bellman_sweep<const FROM_ZERO: bool, C, V, I>(
    rows: PaddedRows<'_, I>,
    a_n: usize,
    reward: &Reward<'_>,
    gamma: f32,
    values: (&C, &V),
    states: impl SweepStates,
) -> f32
where
    C: StateCells + ?Sized,
    V: Values + ?Sized,
    I: StateIndex,
{
    let of_mdp = (a_n, reward, gamma);
    if a_n == 4 {
        let next = states.of(rows.next.as_chunks::<4>().0, 1).iter();
        if rows.shared_next {
            states_bellman_sweep::<true, FROM_ZERO, _, _, _, _>(
                (next, rows.prob),
                of_mdp,
                values,
                states,
            )
        } else {
            states_bellman_sweep::<false, FROM_ZERO, _, _, _, _>(
                (next, rows.prob),
                of_mdp,
                values,
                states,
            )
        }
    } else {
        // `max(1)` lets the compiler drop the zero-size and division panics. The chunks are
        // taken in step by hand, not by `zip`, whose length (a division by the chunk size in
        // an outlined `Zip::new`) would keep one.
        let mut next = states.of(rows.next, a_n.max(1)).chunks_exact(a_n.max(1));
        let next = core::iter::from_fn(move || next.next());
        states_bellman_sweep::<false, FROM_ZERO, _, _, _, _>(
            (next, rows.prob),
            of_mdp,
            values,
            states,
        )
    }
}

/// [`bellman_sweep`] for the shared layout: [`padded_bellman_sweep`]'s loops over each
/// state's next states, stored once for it, and its rows' probabilities.
#[cfg(feature = "wide-states")]
#[inline(always)]
fn shared_bellman_sweep(
    rows: SharedRows<'_>,
    (a_n, reward, gamma): (usize, &Reward<'_>, f32),
    cells: &[Cell<f32>],
    states: impl SweepStates,
) -> f32 {
    let next = states.of(rows.next.as_chunks::<1>().0, 1).iter();
    let of_mdp = (a_n, reward, gamma);
    states_bellman_sweep::<true, false, _, _, _, _>(
        (next, rows.prob),
        of_mdp,
        (cells, cells),
        states,
    )
}

/// The sweep of the padded layouts over each state's next states (`next`: its rows', or
/// the one list its rows share) and the rows' probabilities (`prob`, all of them): each
/// state's probabilities and reward entries taken with its next states, as fixed-size arrays
/// with four actions, as slices of `a_n` otherwise ([`padded_states_sweep`]).
#[inline(always)]
fn states_bellman_sweep<'a, const SHARED: bool, const FROM_ZERO: bool, C, V, N, I>(
    (next, prob): (
        impl Iterator<Item = &'a N> + Clone,
        &'a [[f32; PADDED_WIDTH]],
    ),
    (a_n, reward, gamma): (usize, &Reward<'a>, f32),
    values: (&C, &V),
    states: impl SweepStates,
) -> f32
where
    C: StateCells + ?Sized,
    V: Values + ?Sized,
    N: AsRef<[[I; PADDED_WIDTH]]> + ?Sized + 'a,
    I: StateIndex + 'a,
{
    let (kind, r) = (reward.kind(), reward.values());
    // `FROM_ZERO`: each row's sum as the CSR layout's, from `+0` (the chunked layout's rows):
    // `+0 + e` of the padded sum `e`. With a state reward, `+0 + max_a E_a` (the same bits
    // as the largest of the `+0 + E_a`: `+0 + e` only turns `-0` into `+0`, equal in order).
    let start = |e: f32| if FROM_ZERO { 0.0 + e } else { e };
    // A state reward `r(x)`: `r(x) + gamma max_a E_a`, as in [`bellman_sweep`].
    let by_state = |r: &f32, best: f32| *r + gamma * start(best);
    let expectation = |_: &f32, _: usize, e: f32| e;
    let r_states = states.of(r, 1);
    if a_n == 4 {
        let rows_of = next.zip(states.of(prob.as_chunks::<4>().0, 1));
        let of_state = (&states, states.indexed(rows_of.clone().zip(r_states)));
        let r_rows = states.of(r.as_chunks::<4>().0, 1);
        let of_rows = (&states, states.indexed(rows_of.zip(r_rows)));
        let by_action =
            |r: &[f32; 4], a: usize, e| r.get(a).copied().unwrap_or(0.0) + gamma * start(e);
        match kind {
            RewardKind::State => padded_states_sweep::<SHARED, _, _, _, _, _, _>(
                of_state,
                values,
                expectation,
                by_state,
            ),
            RewardKind::StateAction => padded_states_sweep::<SHARED, _, _, _, _, _, _>(
                of_rows,
                values,
                by_action,
                |_, b| b,
            ),
        }
    } else if a_n > 0 {
        // `a_n >= 1` here; `max(1)`, and the chunks in step by hand: no panic path (above).
        let a_n = a_n.max(1);
        let mut prob = states.of(prob, a_n).chunks_exact(a_n);
        let mut next = next;
        let rows_of = core::iter::from_fn(move || Some((next.next()?, prob.next()?)));
        match kind {
            RewardKind::State => padded_states_sweep::<SHARED, _, _, _, _, _, _>(
                (&states, states.indexed(rows_of.zip(r_states))),
                values,
                expectation,
                by_state,
            ),
            RewardKind::StateAction => padded_states_sweep::<SHARED, _, _, _, _, _, _>(
                (
                    &states,
                    states.indexed(rows_of.zip(states.of(r, a_n).chunks_exact(a_n))),
                ),
                values,
                |r: &[f32], a, e| r.get(a).copied().unwrap_or(0.0) + gamma * start(e),
                |_, best| best,
            ),
        }
    } else {
        0.0
    }
}

/// The sweep of [`padded_bellman_sweep`] over the states' rows and rewards (`N` and `P` a
/// state's next states and probabilities: a slice, or an array of the action count; `R` its
/// reward entries, each after its state `x`; written into `cells`, the values read from
/// `reads`): `state_value(r_x, max_a row_value(r_x, a, E_a))` for each state, in
/// [`EVALUATION_ORDER`](super::gauss_seidel::EVALUATION_ORDER) of their offsets from the
/// first.
///
/// `SHARED`: the rows of each state list the same next states
/// ([`Transitions::shares_next_states`](crate::mdp::Transitions::shares_next_states)), so the
/// state's [`PADDED_WIDTH`] next values are read once, from its first row, and every row's
/// `E_a` is taken from them: a quarter of the reads and their range checks with four
/// actions, and the same products added in the same order, so the same bits.
#[inline(always)]
pub(super) fn padded_states_sweep<'a, const SHARED: bool, C, V, N, P, R, I>(
    (order, states): (
        &impl SweepStates,
        impl Iterator<Item = (usize, ((&'a N, &'a P), &'a R))> + Clone,
    ),
    (cells, reads): (&C, &V),
    row_value: impl Fn(&R, usize, f32) -> f32,
    state_value: impl Fn(&R, f32) -> f32,
) -> f32
where
    C: StateCells + ?Sized,
    V: Values + ?Sized,
    N: AsRef<[[I; PADDED_WIDTH]]> + ?Sized + 'a,
    P: AsRef<[[f32; PADDED_WIDTH]]> + ?Sized + 'a,
    R: ?Sized + 'a,
    I: StateIndex,
{
    let mut residual = 0.0f32;
    order.in_order(states, |(x, ((next, prob), r))| {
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

/// One Gauss-Seidel sweep in place of the states `states` of `v` (one cell per state of the
/// MDP): for each of them, in [`EVALUATION_ORDER`](super::gauss_seidel::EVALUATION_ORDER) of
/// their offsets from the first, the largest `row_value(row, E_row[v])` over its rows, then
/// `state_value(x, that)`, written at once so that the next states' rows read it; returns the
/// largest change. (The Gauss-Seidel operator is a `gamma`-contraction in the max norm too,
/// so the stop rule and its certificate hold; on grid worlds it takes about half the sweeps
/// of Jacobi's.)
#[inline(always)]
fn sweep_with<R: Rows>(
    rows: R,
    mdp: &Mdp<'_>,
    (v, states): (&[Cell<f32>], impl SweepStates),
    row_value: impl Fn(usize, f32) -> f32,
    state_value: impl Fn(usize, f32) -> f32,
) -> f32 {
    let a_n = mdp.num_actions();
    let mut residual = 0.0f32;
    if v.is_empty() {
        return residual;
    }
    let block = states.of(v, 1);
    states.in_order(states.indexed(block.iter()), |(x, cell)| {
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

/// [`sweep_with`] over the chunked layout, state by state: each state's rows' chunks taken
/// at once ([`ChunkedRows::state`]), the same sums in the same order; `SHARED`, the rows of
/// each state list the same next states, read once for all of them.
#[inline(always)]
fn chunked_sweep<const SHARED: bool>(
    rows: ChunkedRows<'_>,
    a_n: usize,
    (v, states): (&[Cell<f32>], impl SweepStates),
    row_value: impl Fn(usize, f32) -> f32,
    state_value: impl Fn(usize, f32) -> f32,
) -> f32 {
    let mut residual = 0.0f32;
    let block = states.of(v, 1);
    states.in_order(states.indexed(block.iter()), |(x, cell)| {
        let mut best = f32::NEG_INFINITY;
        let first_row = x * a_n;
        let state = rows.state(x, a_n);
        let of_row = |a, e| {
            let q = row_value(first_row + a, e);
            if q > best {
                best = q;
            }
        };
        let done = if SHARED {
            state.shared_expectations(v, of_row)
        } else {
            state.expectations(v, of_row)
        };
        if done.is_none() {
            return ControlFlow::Break(());
        }
        let value = state_value(x, best);
        write_state(cell, value, &mut residual);
        ControlFlow::Continue(())
    });
    residual
}
