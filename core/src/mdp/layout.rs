//! The layouts' arrays ([`CsrRows`], [`PaddedRows`], [`SharedRows`]; the chunked layout's
//! are in `chunked`) and the row access the solvers' hot loops use ([`Rows`], [`with_rows`]).
//! The CSR and the padded layouts come with 16-bit next states and, with the feature
//! `wide-states`, with 32-bit ones (the wide layouts, for MDPs past
//! [`MAX_STATES`](super::MAX_STATES) states): the same code over another index type. The
//! shared layout (32-bit only) is the padded one with each state's next states stored once.

use super::chunked::ChunkedRows;
use super::index::StateIndex;
use super::padded::{PADDED_WIDTH, padded_dot_off_self};
use super::values::Values;

#[derive(Clone, Copy, Debug)]
pub(super) enum Layout<'a> {
    Csr(CsrRows<'a>),
    Padded(PaddedRows<'a>),
    Chunked(ChunkedRows<'a>),
    #[cfg(feature = "wide-states")]
    WideCsr(CsrRows<'a, u32>),
    #[cfg(feature = "wide-states")]
    WidePadded(PaddedRows<'a, u32>),
    #[cfg(feature = "wide-states")]
    WideShared(SharedRows<'a>),
}

/// The CSR layout's arrays, the next states of index type `I`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct CsrRows<'a, I = u16> {
    pub(super) run_end: &'a [u32],
    pub(super) next: &'a [I],
    pub(super) prob: &'a [f32],
}

/// The padded layout's arrays, the next states of index type `I`.
#[derive(Clone, Copy, Debug)]
pub(crate) struct PaddedRows<'a, I = u16> {
    pub(crate) next: &'a [[I; PADDED_WIDTH]],
    pub(crate) prob: &'a [[f32; PADDED_WIDTH]],
    /// Whether the rows of each state hold the same next states ([`rows_share_next`]),
    /// found by the constructor.
    pub(crate) shared_next: bool,
}

/// The shared layout's arrays: the padded layout's rows of a state that all list the same
/// next states, those stored once for the state (`next`, one entry a state) and the rows'
/// probabilities as the padded layout's (`prob`, one entry a state-action, `num_actions`
/// of them a state). The same sums as the padded layout of the same rows, from a quarter of
/// its next states' bytes with four actions.
#[cfg(feature = "wide-states")]
#[derive(Clone, Copy, Debug)]
pub(crate) struct SharedRows<'a> {
    pub(crate) next: &'a [[u32; PADDED_WIDTH]],
    pub(crate) prob: &'a [[f32; PADDED_WIDTH]],
    /// `|A|`, at least 1 (checked by the constructor).
    pub(crate) num_actions: usize,
}

#[cfg(feature = "wide-states")]
impl<'a> SharedRows<'a> {
    /// The next states and the probabilities of `row`, `None` out of range.
    #[inline(always)]
    pub(crate) fn row(
        self,
        row: usize,
    ) -> Option<(&'a [u32; PADDED_WIDTH], &'a [f32; PADDED_WIDTH])> {
        let state = row.checked_div(self.num_actions)?;
        Some((self.next.get(state)?, self.prob.get(row)?))
    }
}

/// Whether each state's `num_actions` rows list the same next states, pair by pair (a
/// grid world's four actions reach the same four neighbours, each with its own
/// probabilities, zero where an action cannot get). Value iteration then reads a state's
/// next values once for all of its rows.
pub(super) fn rows_share_next<I: StateIndex>(
    next: &[[I; PADDED_WIDTH]],
    num_actions: usize,
) -> bool {
    num_actions > 0
        && next.chunks_exact(num_actions.max(1)).all(|rows| {
            rows.split_first()
                .is_none_or(|(first, rest)| rest.iter().all(|n| n == first))
        })
}

/// Row access of one layout: what the solvers' hot loops need, with no panic path.
pub(crate) trait Rows: Copy {
    /// `sum_k p_k v[next_k]` over `row`; `v` is not empty.
    fn expectation<V: Values + ?Sized>(self, row: usize, v: &V) -> f32;
    /// [`Rows::expectation`] of state `x`'s `row` without its self-loop, and the self-loop's
    /// probability (as [`padded_dot_off_self`], the same sums in the same order).
    fn expectation_off_self<V: Values + ?Sized>(self, row: usize, x: usize, v: &V) -> (f32, f32);
    /// `out[next_k] += w p_k` over `row`; `out` is not empty.
    fn scatter(self, row: usize, w: f32, out: &mut [f32]);
}

impl<'a, I: StateIndex> CsrRows<'a, I> {
    #[inline(always)]
    pub(super) fn run(self, row: usize) -> (&'a [I], &'a [f32]) {
        let start = match row.checked_sub(1) {
            Some(prev) => self.run_end.get(prev).map_or(0, |&e| e as usize),
            None => 0,
        };
        let end = self.run_end.get(row).map_or(start, |&e| e as usize);
        match (self.next.get(start..end), self.prob.get(start..end)) {
            (Some(n), Some(p)) => (n, p),
            _ => (&[], &[]),
        }
    }
}

impl<I: StateIndex> Rows for CsrRows<'_, I> {
    #[inline(always)]
    fn expectation<V: Values + ?Sized>(self, row: usize, v: &V) -> f32 {
        let (next, prob) = self.run(row);
        let mut acc = 0.0f32;
        for (&y, &p) in next.iter().zip(prob) {
            acc += p * at(v, y);
        }
        acc
    }

    #[inline(always)]
    fn expectation_off_self<V: Values + ?Sized>(self, row: usize, x: usize, v: &V) -> (f32, f32) {
        let (next, prob) = self.run(row);
        let (mut acc, mut stay) = (0.0f32, 0.0f32);
        for (&y, &p) in next.iter().zip(prob) {
            if y.index() == x {
                stay += p;
            } else {
                acc += p * v.at(y);
            }
        }
        (acc, stay)
    }

    #[inline(always)]
    fn scatter(self, row: usize, w: f32, out: &mut [f32]) {
        let (next, prob) = self.run(row);
        let last = out.len().saturating_sub(1);
        for (&y, &p) in next.iter().zip(prob) {
            if let Some(o) = out.get_mut(y.index().min(last)) {
                *o += w * p;
            }
        }
    }
}

impl<I: StateIndex> Rows for PaddedRows<'_, I> {
    #[inline(always)]
    fn expectation<V: Values + ?Sized>(self, row: usize, v: &V) -> f32 {
        let (Some(next), Some(prob)) = (self.next.get(row), self.prob.get(row)) else {
            return 0.0;
        };
        padded_expectation(next, prob, v)
    }

    #[inline(always)]
    fn expectation_off_self<V: Values + ?Sized>(self, row: usize, x: usize, v: &V) -> (f32, f32) {
        let (Some(next), Some(prob)) = (self.next.get(row), self.prob.get(row)) else {
            return (0.0, 0.0);
        };
        padded_dot_off_self(next, prob, v, x).unwrap_or((0.0, 0.0))
    }

    #[inline(always)]
    fn scatter(self, row: usize, w: f32, out: &mut [f32]) {
        if let (Some(next), Some(prob)) = (self.next.get(row), self.prob.get(row)) {
            padded_scatter(next, prob, w, out);
        }
    }
}

#[cfg(feature = "wide-states")]
impl Rows for SharedRows<'_> {
    #[inline(always)]
    fn expectation<V: Values + ?Sized>(self, row: usize, v: &V) -> f32 {
        self.row(row)
            .map_or(0.0, |(next, prob)| padded_expectation(next, prob, v))
    }

    #[inline(always)]
    fn expectation_off_self<V: Values + ?Sized>(self, row: usize, x: usize, v: &V) -> (f32, f32) {
        self.row(row).map_or((0.0, 0.0), |(next, prob)| {
            padded_dot_off_self(next, prob, v, x).unwrap_or((0.0, 0.0))
        })
    }

    #[inline(always)]
    fn scatter(self, row: usize, w: f32, out: &mut [f32]) {
        if let Some((next, prob)) = self.row(row) {
            padded_scatter(next, prob, w, out);
        }
    }
}

/// `sum_k p_k v[next_k]` over one padded row, from `+0` in pair order.
#[inline(always)]
fn padded_expectation<V: Values + ?Sized, I: StateIndex>(
    next: &[I; PADDED_WIDTH],
    prob: &[f32; PADDED_WIDTH],
    v: &V,
) -> f32 {
    let mut acc = 0.0f32;
    for k in 0..PADDED_WIDTH {
        acc += prob[k] * at(v, next[k]);
    }
    acc
}

/// `out[next_k] += w p_k` over one padded row (the padding's zero probabilities add `+0`).
#[inline(always)]
fn padded_scatter<I: StateIndex>(
    next: &[I; PADDED_WIDTH],
    prob: &[f32; PADDED_WIDTH],
    w: f32,
    out: &mut [f32],
) {
    let last = out.len().saturating_sub(1);
    for k in 0..PADDED_WIDTH {
        if let Some(o) = out.get_mut(next[k].index().min(last)) {
            *o += w * prob[k];
        }
    }
}

#[inline(always)]
fn at<V: Values + ?Sized, I: StateIndex>(v: &V, y: I) -> f32 {
    v.at(y)
}

/// Runs `$body` with `$rows` bound to the row access of `$t`'s layout: the body is compiled
/// once per layout, so each hot loop is specialised (no per-row dispatch).
macro_rules! with_rows {
    ($t:expr, |$rows:ident| $body:expr) => {
        match $t.layout_rows() {
            $crate::mdp::LayoutRows::Csr($rows) => $body,
            $crate::mdp::LayoutRows::Padded($rows) => $body,
            $crate::mdp::LayoutRows::Chunked($rows) => $body,
            #[cfg(feature = "wide-states")]
            $crate::mdp::LayoutRows::WideCsr($rows) => $body,
            #[cfg(feature = "wide-states")]
            $crate::mdp::LayoutRows::WidePadded($rows) => $body,
            #[cfg(feature = "wide-states")]
            $crate::mdp::LayoutRows::WideShared($rows) => $body,
        }
    };
}
pub(crate) use with_rows;

/// The row access of a layout, for [`with_rows`].
pub(crate) enum LayoutRows<'a> {
    Csr(CsrRows<'a>),
    Padded(PaddedRows<'a>),
    Chunked(ChunkedRows<'a>),
    #[cfg(feature = "wide-states")]
    WideCsr(CsrRows<'a, u32>),
    #[cfg(feature = "wide-states")]
    WidePadded(PaddedRows<'a, u32>),
    #[cfg(feature = "wide-states")]
    WideShared(SharedRows<'a>),
}

#[cfg(all(test, feature = "wide-states"))]
mod tests {
    use super::*;

    /// The shared layout's row access gives the padded layout's sums, row by row, for the
    /// rows of two states of three actions that share each state's next states (a self-loop
    /// in the first): the expectations, those without the self-loop, and the scatters.
    #[test]
    fn shared_rows_read_as_the_padded_rows_of_the_same_states() {
        let next = [[0u32, 1, 2, 0], [2, 1, 0, 1]];
        let prob = [
            [0.5, 0.25, 0.25, 0.0],
            [0.0, 1.0, 0.0, 0.0],
            [0.125, 0.0, 0.75, 0.125],
            [0.25, 0.5, 0.125, 0.125],
            [1.0, 0.0, 0.0, 0.0],
            [0.0, 0.0, 0.5, 0.5],
        ];
        let rows_next: [[u32; PADDED_WIDTH]; 6] = core::array::from_fn(|row| next[row / 3]);
        let padded = PaddedRows {
            next: &rows_next,
            prob: &prob,
            shared_next: true,
        };
        let shared = SharedRows {
            next: &next,
            prob: &prob,
            num_actions: 3,
        };
        let v = [1.5f32, -2.0, 0.75];
        for row in 0..6 {
            let x = row / 3;
            assert_eq!(
                shared.expectation(row, &v[..]),
                padded.expectation(row, &v[..])
            );
            let off = shared.expectation_off_self(row, x, &v[..]);
            assert_eq!(
                off,
                padded.expectation_off_self(row, x, &v[..]),
                "row {row}"
            );
            let (mut a, mut b) = ([0.0f32; 3], [0.0f32; 3]);
            shared.scatter(row, 0.5, &mut a);
            padded.scatter(row, 0.5, &mut b);
            assert_eq!(a, b, "row {row}");
        }
        // A self-loop's share: state 0's first row stays with 0.5 (a pair of next state 0 at
        // probability 0.5, and the padding's 0).
        assert_eq!(shared.expectation_off_self(0, 0, &v[..]), (-0.3125, 0.5));
        assert_eq!(shared.row(6), None);
    }
}
