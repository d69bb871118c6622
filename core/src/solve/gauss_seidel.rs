//! What every Gauss-Seidel sweep shares, value iteration's and policy evaluation's: the order
//! of the states, the write of a state's new value, and which states a value-iteration sweep
//! updates (all of them, or a block).

use core::cell::Cell;
use core::iter::{Enumerate, Zip};
use core::ops::{ControlFlow, Range};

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
pub(super) const EVALUATION_ORDER: [usize; 2] = [0, 1];

/// Calls `body` on the items of `states` in [`EVALUATION_ORDER`] (the even ones, then the
/// odd ones) until it breaks.
///
/// Stepped by hand, the loop's `next` and then a skip at its end: `step_by` and `skip` cost
/// half again the instructions of a policy-evaluation sweep.
#[inline(always)]
pub(super) fn in_evaluation_order<I: Iterator + Clone>(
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

/// A Gauss-Seidel write: `cell` takes `value`, and `residual` the largest `|change|` so far
/// (a comparison, not `f32::max`: on the Cortex-M4F that is a call).
#[inline(always)]
pub(super) fn write_state(cell: &Cell<f32>, value: f32, residual: &mut f32) {
    let change = (value - cell.get()).abs();
    if change > *residual {
        *residual = change;
    }
    cell.set(value);
}

/// The states a value-iteration sweep updates: all of them ([`AllStates`]) or a block of them
/// (a `Range` within `0..S`), each with its own copy of the sweep's loops: the whole sweep's
/// takes the arrays as they are and counts its states from 0 (as `enumerate`), a block's
/// takes the block's part of them and counts from its first state.
pub(super) trait SweepStates: Clone {
    /// The items of a sweep's states, each after its state.
    type Indexed<I: Iterator + Clone>: Iterator<Item = (usize, I::Item)> + Clone;
    /// The part of `items` (`per` a state, from state 0 on) that holds the states' items (none
    /// when it is too short, which validated arrays never are).
    fn of<'a, T>(&self, items: &'a [T], per: usize) -> &'a [T];
    /// `items` (one a state, from the first state on), each after its state.
    fn indexed<I: Iterator + Clone>(&self, items: I) -> Self::Indexed<I>;
}

/// Every state.
#[derive(Clone, Copy, Debug)]
pub(super) struct AllStates;

impl SweepStates for AllStates {
    type Indexed<I: Iterator + Clone> = Enumerate<I>;

    #[inline(always)]
    fn of<'a, T>(&self, items: &'a [T], _: usize) -> &'a [T] {
        items
    }

    #[inline(always)]
    fn indexed<I: Iterator + Clone>(&self, items: I) -> Enumerate<I> {
        items.enumerate()
    }
}

impl SweepStates for Range<usize> {
    type Indexed<I: Iterator + Clone> = Zip<Range<usize>, I>;

    #[inline(always)]
    fn of<'a, T>(&self, items: &'a [T], per: usize) -> &'a [T] {
        let entries = self.start.saturating_mul(per)..self.end.saturating_mul(per);
        items.get(entries).unwrap_or(&[])
    }

    #[inline(always)]
    fn indexed<I: Iterator + Clone>(&self, items: I) -> Zip<Range<usize>, I> {
        self.clone().zip(items)
    }
}
