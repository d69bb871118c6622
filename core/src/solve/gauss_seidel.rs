//! What every Gauss-Seidel sweep shares, value iteration's and policy evaluation's: the order
//! of the states, the write of a state's new value, and which states a sweep updates (all of
//! them, or a block: value iteration's over a range).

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

/// Past this many states (the 16-bit layouts' limit: only the wide layouts of the feature
/// `wide-states` get there), the sweeps take [`EVALUATION_ORDER`] block by block
/// ([`ORDER_BLOCK`], [`Blocked`]); [`past_blocked_order`] tells a solve which, once.
pub(super) const BLOCKED_ORDER_PAST: usize = crate::mdp::MAX_STATES;

/// The states of one block of the blocked order: the evens, then the odds of each run of
/// this many states in turn. A run's rows (16 lines of a padded layout's probabilities with
/// four actions) are still in the first-level cache when its odd half reads them after its
/// even half, and every array of the sweep is read in order, a run after the other, as the
/// processor's prefetchers follow best. Over all states at once, the even half streams every
/// other state's rows from memory and the odd half streams them again (the processor fetches
/// the lines of the neighbouring state with each), which halves the speed of a sweep at a
/// million states, and runs of 2,048 states (which fit the second-level cache, not the first)
/// sweep the padded layouts slower than these (`docs/BENCHMARKS.md`, the `large` bench).
/// Sixteen states are a cache line of values, and the host's parallel blocks start at
/// multiples of 16 (`BLOCK_ALIGN`), so that a block's order is the whole sweep's restricted
/// to it. Smaller MDPs fit the caches whole and keep the plain order, so their solves keep
/// their bits.
pub(super) const ORDER_BLOCK: usize = 16;

/// The items of `states` in [`EVALUATION_ORDER`] until `body` breaks (and then the break).
///
/// Stepped by hand, the loop's `next` and then a skip at its end: `step_by` and `skip` cost
/// half again the instructions of a policy-evaluation sweep.
#[inline(always)]
fn in_halves<I: Iterator + Clone>(
    states: I,
    body: &mut impl FnMut(I::Item) -> ControlFlow<()>,
) -> ControlFlow<()> {
    for parity in EVALUATION_ORDER {
        let mut half = states.clone();
        if parity == 1 {
            half.next();
        }
        while let Some(state) = half.next() {
            body(state)?;
            half.next();
        }
    }
    ControlFlow::Continue(())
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

/// Whether the sweeps of an MDP of `num_states` states take the blocked order ([`Blocked`]),
/// or [`EVALUATION_ORDER`] over all of them: never without the wide layouts, so that no
/// second copy of a sweep is compiled.
#[inline(always)]
pub(super) fn past_blocked_order(num_states: usize) -> bool {
    cfg!(feature = "wide-states") && num_states > BLOCKED_ORDER_PAST
}

/// The states a sweep updates, and their order: all of them ([`AllStates`]: value
/// iteration's and policy evaluation's) or a block of them (a `Range` within `0..S`: value
/// iteration's over a block), in [`EVALUATION_ORDER`] over all of them or, [`Blocked`],
/// within each run of [`ORDER_BLOCK`] of them in turn. Each is its own copy of the sweep's
/// loops, with one call of a state's work, which the compiler then inlines (from two calls it
/// keeps it a function of its own, a quarter more instructions a padded sweep); a solve picks
/// one with [`past_blocked_order`] before its sweeps. The whole sweep takes the arrays as they
/// are and counts its states from 0 (as `enumerate`), a block takes the block's part of them
/// and counts from its first state.
pub(super) trait SweepStates: Clone {
    /// The items of a sweep's states, each after its state.
    type Indexed<I: Iterator + Clone>: Iterator<Item = (usize, I::Item)> + Clone;
    /// The part of `items` (`per` a state, from state 0 on) that holds the states' items (none
    /// when it is too short, which validated arrays never are).
    fn of<'a, T>(&self, items: &'a [T], per: usize) -> &'a [T];
    /// `items` (one a state, from the first state on), each after its state.
    fn indexed<I: Iterator + Clone>(&self, items: I) -> Self::Indexed<I>;
    /// Calls `body` on `items` (the states' items) in the sweep's order until it breaks.
    #[inline(always)]
    fn in_order<I: Iterator + Clone>(
        &self,
        items: I,
        mut body: impl FnMut(I::Item) -> ControlFlow<()>,
    ) {
        let _ = in_halves(items, &mut body);
    }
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

/// The states of `S` in the blocked order: [`EVALUATION_ORDER`] within each run of
/// [`ORDER_BLOCK`] of them in turn, from the first (what the sweeps of an MDP past
/// [`BLOCKED_ORDER_PAST`] states take).
#[derive(Clone, Copy, Debug)]
pub(super) struct Blocked<S>(pub(super) S);

impl<S: SweepStates> SweepStates for Blocked<S> {
    type Indexed<I: Iterator + Clone> = S::Indexed<I>;

    #[inline(always)]
    fn of<'a, T>(&self, items: &'a [T], per: usize) -> &'a [T] {
        self.0.of(items, per)
    }

    #[inline(always)]
    fn indexed<I: Iterator + Clone>(&self, items: I) -> S::Indexed<I> {
        self.0.indexed(items)
    }

    #[inline(always)]
    fn in_order<I: Iterator + Clone>(
        &self,
        items: I,
        mut body: impl FnMut(I::Item) -> ControlFlow<()>,
    ) {
        let mut rest = items;
        loop {
            if in_halves(rest.clone().take(ORDER_BLOCK), &mut body).is_break() {
                return;
            }
            if rest.nth(ORDER_BLOCK - 1).is_none() {
                return;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The evens then the odds of the `len` states from `first`.
    fn halves(first: usize, len: usize) -> impl Iterator<Item = usize> {
        let evens = (0..len.div_ceil(2)).map(move |i| first + 2 * i);
        evens.chain((0..len / 2).map(move |i| first + 1 + 2 * i))
    }

    /// Walks `order`'s order of `n` states against `want`, breaking after `stop`; the count
    /// seen.
    fn check(
        order: impl SweepStates,
        n: usize,
        stop: usize,
        mut want: impl Iterator<Item = usize>,
    ) -> usize {
        let mut seen = 0;
        order.in_order(0..n, |x| {
            if seen == stop {
                return ControlFlow::Break(());
            }
            assert_eq!(Some(x), want.next(), "item {seen}");
            seen += 1;
            ControlFlow::Continue(())
        });
        seen
    }

    #[test]
    fn small_mdps_take_the_evens_then_the_odds() {
        let want = [0, 2, 4, 6, 1, 3, 5].into_iter();
        assert_eq!(check(AllStates, 7, usize::MAX, want), 7);
        assert_eq!(
            check(AllStates, 7, 3, halves(0, 7)),
            3,
            "a break ends the sweep"
        );
        let n = BLOCKED_ORDER_PAST;
        assert!(!past_blocked_order(n));
        assert_eq!(check(AllStates, n, usize::MAX, halves(0, n)), n);
    }

    /// Past the limit (the wide layouts), every state once, block by block, each block's
    /// evens before its odds, the last block short.
    #[cfg(feature = "wide-states")]
    #[test]
    fn large_mdps_take_each_block_in_halves() {
        let n = BLOCKED_ORDER_PAST + 1001;
        assert!(past_blocked_order(n));
        let blocks = || {
            (0..n.div_ceil(ORDER_BLOCK)).flat_map(move |k| {
                let first = k * ORDER_BLOCK;
                halves(first, ORDER_BLOCK.min(n - first))
            })
        };
        assert_eq!(check(Blocked(AllStates), n, usize::MAX, blocks()), n);
        let stop = ORDER_BLOCK + 5;
        let seen = check(Blocked(AllStates), n, stop, blocks());
        assert_eq!(seen, stop, "a break ends the sweep");
    }

    /// Without the wide layouts no MDP takes the blocked order.
    #[cfg(not(feature = "wide-states"))]
    #[test]
    fn without_the_wide_layouts_no_mdp_takes_the_blocked_order() {
        assert!(!past_blocked_order(usize::MAX));
    }
}
