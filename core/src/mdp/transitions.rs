//! The validated transitions [`Transitions`], in the CSR, the padded or the chunked layout
//! (and, with the feature `wide-states`, the CSR and the padded layouts with 32-bit next
//! states), and the limits their constructors check.

use super::chunked::{CHUNK_WIDTH, ChunkedRows, check_chunks, chunks_share_next};
use super::index::StateIndex;
#[cfg(feature = "wide-states")]
use super::layout::SharedRows;
use super::layout::{CsrRows, Layout, LayoutRows, PaddedRows, rows_share_next};
use super::padded::{PADDED_WIDTH, PaddedRowsRef};
use crate::error::{Error, Field, check_len};

/// The largest number of states of the 16-bit layouts (their state indices are `u16`).
pub const MAX_STATES: usize = 65_535;
/// The largest number of states of the wide layouts (`Transitions::wide_checked`,
/// `Transitions::wide_padded_checked`: 32-bit state indices, feature `wide-states`).
pub const MAX_WIDE_STATES: usize = u32::MAX as usize;
/// The largest number of actions (action indices are `u8`).
pub const MAX_ACTIONS: usize = 255;
/// How far the probabilities of one run may sum away from one (in `f32`).
pub const PROBABILITY_SUM_TOLERANCE: f32 = 1e-5;

/// Checks one row's pairs: next states in range, probabilities finite in `[0, 1]` summing to
/// one; `first` is the index of its first pair (for the error's position).
fn check_row<I: StateIndex>(
    num_states: usize,
    (state, action): (usize, usize),
    first: usize,
    next: &[I],
    prob: &[f32],
) -> Result<(), Error> {
    let mut sum = 0.0f32;
    for (k, (&y, &p)) in next.iter().zip(prob).enumerate() {
        let at = first + k;
        if y.index() >= num_states {
            return Err(Error::Index {
                field: Field::NextState,
                at,
                value: y.index(),
                limit: num_states,
            });
        }
        if !p.is_finite() {
            return Err(Error::NotFinite {
                field: Field::Probability,
                at,
            });
        }
        if !(0.0..=1.0).contains(&p) {
            return Err(Error::OutOfRange {
                field: Field::Probability,
                at,
                value: p,
            });
        }
        sum += p;
    }
    if (sum - 1.0).abs() > PROBABILITY_SUM_TOLERANCE {
        return Err(Error::ProbabilitySum { state, action, sum });
    }
    Ok(())
}

/// Checks the counts (`1..=max_states` states, `1..=MAX_ACTIONS` actions) and returns the
/// number of rows `S A` (an error when it overflows `usize`).
fn check_shape(num_states: usize, num_actions: usize, max_states: usize) -> Result<usize, Error> {
    check_count(Field::NumStates, num_states, max_states)?;
    check_count(Field::NumActions, num_actions, MAX_ACTIONS)?;
    num_states.checked_mul(num_actions).ok_or(Error::Count {
        field: Field::NumStates,
        min: 1,
        max: usize::MAX / num_actions.max(1),
        got: num_states,
    })
}

/// [`Transitions::new_checked`]'s checks of the CSR arrays, for next states of type `I`.
fn check_csr<'a, I: StateIndex>(
    (num_states, num_actions, max_states): (usize, usize, usize),
    run_end: &'a [u32],
    next: &'a [I],
    prob: &'a [f32],
) -> Result<CsrRows<'a, I>, Error> {
    let rows = check_shape(num_states, num_actions, max_states)?;
    check_len(Field::RunEnd, run_end, rows)?;
    let nnz = run_end.last().map_or(0, |&e| e as usize);
    check_len(Field::NextState, next, nnz)?;
    check_len(Field::Probability, prob, nnz)?;
    let mut start = 0usize;
    for (row, &end) in run_end.iter().enumerate() {
        let end = end as usize;
        let (state, action) = (row / num_actions, row % num_actions);
        if end > nnz {
            return Err(Error::Index {
                field: Field::RunEnd,
                at: row,
                value: end,
                limit: nnz + 1,
            });
        }
        if end <= start {
            if end < start {
                return Err(Error::Index {
                    field: Field::RunEnd,
                    at: row,
                    value: end,
                    limit: start,
                });
            }
            return Err(Error::EmptyRun { state, action });
        }
        check_row(
            num_states,
            (state, action),
            start,
            &next[start..end],
            &prob[start..end],
        )?;
        start = end;
    }
    Ok(CsrRows {
        run_end,
        next,
        prob,
    })
}

/// [`Transitions::padded_checked`]'s checks of the padded arrays, for next states of type
/// `I`.
fn check_padded<'a, I: StateIndex>(
    (num_states, num_actions, max_states): (usize, usize, usize),
    next: &'a [[I; PADDED_WIDTH]],
    prob: &'a [[f32; PADDED_WIDTH]],
) -> Result<PaddedRows<'a, I>, Error> {
    let rows = check_shape(num_states, num_actions, max_states)?;
    check_len(Field::NextState, next, rows)?;
    check_len(Field::Probability, prob, rows)?;
    for (row, (n, p)) in next.iter().zip(prob).enumerate() {
        let at = (row / num_actions, row % num_actions);
        check_row(num_states, at, row * PADDED_WIDTH, n, p)?;
    }
    Ok(PaddedRows {
        next,
        prob,
        shared_next: rows_share_next(next, num_actions),
    })
}

/// [`Transitions::wide_shared_checked`]'s checks of the shared arrays: each row's pairs
/// those of the state's next states and the row's probabilities, checked as a padded row.
#[cfg(feature = "wide-states")]
fn check_shared<'a>(
    (num_states, num_actions): (usize, usize),
    next: &'a [[u32; PADDED_WIDTH]],
    prob: &'a [[f32; PADDED_WIDTH]],
) -> Result<SharedRows<'a>, Error> {
    let rows = check_shape(num_states, num_actions, MAX_WIDE_STATES)?;
    check_len(Field::NextState, next, num_states)?;
    check_len(Field::Probability, prob, rows)?;
    let states = next.iter().zip(prob.chunks_exact(num_actions.max(1)));
    for (state, (n, probs)) in states.enumerate() {
        for (action, p) in probs.iter().enumerate() {
            let first = (state * num_actions + action) * PADDED_WIDTH;
            check_row(num_states, (state, action), first, n, p)?;
        }
    }
    Ok(SharedRows {
        next,
        prob,
        num_actions,
    })
}

/// Sparse transition probabilities `P_a(x, y)`, validated.
#[derive(Clone, Copy, Debug)]
pub struct Transitions<'a> {
    pub(super) num_states: usize,
    pub(super) num_actions: usize,
    pub(super) layout: Layout<'a>,
    /// How many states have all their actions alike ([`Transitions::actions_alike`]), found
    /// by the constructor.
    pub(super) alike_states: usize,
}

/// The next states of one row ([`Pairs`]), as the layout stores them.
#[derive(Clone, Copy, Debug)]
enum NextStates<'a> {
    Narrow(&'a [u16]),
    #[cfg(feature = "wide-states")]
    Wide(&'a [u32]),
}

/// The `(next, p)` pairs of one row ([`Transitions::pairs`]), the next states as `usize`
/// whatever the layout's index type.
#[derive(Clone, Debug)]
pub struct Pairs<'a> {
    next: NextStates<'a>,
    prob: &'a [f32],
    at: usize,
}

impl Iterator for Pairs<'_> {
    type Item = (usize, f32);

    fn next(&mut self) -> Option<(usize, f32)> {
        let p = *self.prob.get(self.at)?;
        let y = match self.next {
            NextStates::Narrow(next) => next.get(self.at)?.index(),
            #[cfg(feature = "wide-states")]
            NextStates::Wide(next) => next.get(self.at)?.index(),
        };
        self.at += 1;
        Some((y, p))
    }
}

/// Whether two rows list the same nonzero `(next, p)` pairs in the same order (zero pairs,
/// the padded layout's padding, are skipped), the probabilities compared exactly.
fn same_row(first: Pairs<'_>, other: Pairs<'_>) -> bool {
    nonzero_pairs(first).eq(nonzero_pairs(other))
}

/// A row's pairs of nonzero probability, the probability as its bits.
fn nonzero_pairs(pairs: Pairs<'_>) -> impl Iterator<Item = (usize, u32)> + '_ {
    pairs
        .filter(|&(_, p)| p != 0.0)
        .map(|(y, p)| (y, p.to_bits()))
}

impl<'a> Transitions<'a> {
    /// The transitions of `layout`, with the count of alike states.
    fn of(num_states: usize, num_actions: usize, layout: Layout<'a>) -> Self {
        Transitions {
            num_states,
            num_actions,
            layout,
            alike_states: 0,
        }
        .with_alike_count()
    }

    /// Checks the CSR arrays and wraps them.
    ///
    /// Rules: `1 <= num_states <= 65535`, `1 <= num_actions <= 255`,
    /// `run_end.len() == num_states * num_actions`, run ends non-decreasing with every run
    /// non-empty, `next.len() == prob.len() == run_end.last()`, every `next < num_states`,
    /// every probability finite in `[0, 1]`, and each run summing to one within
    /// [`PROBABILITY_SUM_TOLERANCE`]. A repeated next state in one run is allowed (summed).
    pub fn new_checked(
        num_states: usize,
        num_actions: usize,
        run_end: &'a [u32],
        next: &'a [u16],
        prob: &'a [f32],
    ) -> Result<Self, Error> {
        let shape = (num_states, num_actions, MAX_STATES);
        let rows = check_csr(shape, run_end, next, prob)?;
        Ok(Self::of(num_states, num_actions, Layout::Csr(rows)))
    }

    /// Checks the CSR arrays with 32-bit next states (the wide CSR layout) and wraps them:
    /// the rules of [`new_checked`](Self::new_checked), with up to [`MAX_WIDE_STATES`]
    /// states. Every solver runs on it with the bits of the 16-bit layout of the same
    /// transitions; [`pairs`](Self::pairs) reads its rows ([`run`](Self::run) and
    /// [`csr`](Self::csr) are for the 16-bit layouts).
    #[cfg(feature = "wide-states")]
    pub fn wide_checked(
        num_states: usize,
        num_actions: usize,
        run_end: &'a [u32],
        next: &'a [u32],
        prob: &'a [f32],
    ) -> Result<Self, Error> {
        let shape = (num_states, num_actions, MAX_WIDE_STATES);
        let rows = check_csr(shape, run_end, next, prob)?;
        Ok(Self::of(num_states, num_actions, Layout::WideCsr(rows)))
    }

    /// Checks the CSR arrays and their chunked layout (each row's pairs in order, in
    /// `ceil(len / CHUNK_WIDTH)` chunks of [`CHUNK_WIDTH`], the chunk after row `i`'s last at
    /// `chunk_end[i]`), and wraps them: [`fill_chunks`](super::fill_chunks) writes the chunks
    /// of CSR arrays into slices of [`chunk_count`](super::chunk_count) chunks. The solvers
    /// then run a fixed-width inner loop over rows of any length, with the bits of the CSR
    /// layout (see the module `chunked`); the accessors ([`run`](Self::run),
    /// [`csr`](Self::csr)) give the CSR arrays.
    ///
    /// Rules: as [`new_checked`](Self::new_checked) for the CSR arrays; `chunk_end` as long
    /// as `run_end`, each row's chunks exactly `ceil(len / CHUNK_WIDTH)` after the previous
    /// row's, `chunk_next.len() == chunk_prob.len() == chunk_end.last()`, each chunk pair
    /// equal to the row's CSR pair (the probability to the bit), and the pairs after the
    /// row's last of probability `+0` with a next state below `num_states`.
    pub fn chunked_checked(
        num_states: usize,
        num_actions: usize,
        (run_end, next, prob): (&'a [u32], &'a [u16], &'a [f32]),
        chunk_end: &'a [u32],
        chunk_next: &'a [[u16; CHUNK_WIDTH]],
        chunk_prob: &'a [[f32; CHUNK_WIDTH]],
    ) -> Result<Self, Error> {
        let shape = (num_states, num_actions, MAX_STATES);
        let rows = check_csr(shape, run_end, next, prob)?;
        check_chunks(rows, num_states, chunk_end, chunk_next, chunk_prob)?;
        let chunked = ChunkedRows {
            csr: rows,
            chunk_end,
            next: chunk_next,
            prob: chunk_prob,
            shared_next: chunks_share_next(chunk_end, chunk_next, num_actions),
        };
        Ok(Self::of(num_states, num_actions, Layout::Chunked(chunked)))
    }

    /// Checks the padded arrays (one row of [`PADDED_WIDTH`] pairs per state-action,
    /// row-major by state) and wraps them.
    ///
    /// Rules: as [`new_checked`](Self::new_checked), with `next.len() == prob.len() ==
    /// num_states * num_actions`; a pair of probability 0 is padding (its next state must
    /// still be a state), and each row must sum to one.
    pub fn padded_checked(
        num_states: usize,
        num_actions: usize,
        next: &'a [[u16; PADDED_WIDTH]],
        prob: &'a [[f32; PADDED_WIDTH]],
    ) -> Result<Self, Error> {
        let shape = (num_states, num_actions, MAX_STATES);
        let rows = check_padded(shape, next, prob)?;
        Ok(Self::of(num_states, num_actions, Layout::Padded(rows)))
    }

    /// Checks the padded arrays with 32-bit next states (the wide padded layout) and wraps
    /// them: the rules of [`padded_checked`](Self::padded_checked), with up to
    /// [`MAX_WIDE_STATES`] states, and the bits of the 16-bit padded layout.
    #[cfg(feature = "wide-states")]
    pub fn wide_padded_checked(
        num_states: usize,
        num_actions: usize,
        next: &'a [[u32; PADDED_WIDTH]],
        prob: &'a [[f32; PADDED_WIDTH]],
    ) -> Result<Self, Error> {
        let shape = (num_states, num_actions, MAX_WIDE_STATES);
        let rows = check_padded(shape, next, prob)?;
        Ok(Self::of(num_states, num_actions, Layout::WidePadded(rows)))
    }

    /// Checks the arrays of the shared layout and wraps them: padded rows whose next states
    /// are those of their state, stored once for it (`next`, one entry a state, row-major
    /// `prob`, one entry a state-action); the rules of
    /// [`wide_padded_checked`](Self::wide_padded_checked) for the rows `(next[x], prob[x A +
    /// a])`, with `next.len() == num_states`. The solvers give the bits of the padded layout of
    /// the same rows ([`shares_next_states`](Self::shares_next_states) is `true`) and read a
    /// quarter of its next states' bytes with four actions: what a sweep streams from memory
    /// past the caches (`docs/BENCHMARKS.md`, the `large` bench). A world writes them with
    /// [`World::build_wide_shared`](crate::worlds::World::build_wide_shared).
    #[cfg(feature = "wide-states")]
    pub fn wide_shared_checked(
        num_states: usize,
        num_actions: usize,
        next: &'a [[u32; PADDED_WIDTH]],
        prob: &'a [[f32; PADDED_WIDTH]],
    ) -> Result<Self, Error> {
        let rows = check_shared((num_states, num_actions), next, prob)?;
        Ok(Self::of(num_states, num_actions, Layout::WideShared(rows)))
    }

    /// Counts the states whose actions are all alike.
    pub(super) fn with_alike_count(mut self) -> Self {
        self.alike_states = (0..self.num_states)
            .filter(|&x| self.actions_alike(x))
            .count();
        self
    }

    /// Whether every action of state `x` has the same transition row: the same nonzero
    /// `(next, p)` pairs in the same order, the probabilities equal bit for bit (as an
    /// absorbing state's rows are, every action staying put with probability 1). Rows that
    /// give the same distribution in another order, or through repeated next states, count
    /// as different: the check never calls a state alike that is not. `false` out of range;
    /// always `true` with one action.
    ///
    /// Under a state reward `r(x)` (or a model that gives a reward per state: tabular state,
    /// linear features, quadratic), such a state's `Q(x, a)` is the same for every action,
    /// whatever the reward, so its Boltzmann policy is uniform under every reward and no
    /// expert's answer there informs the posterior. A state-action reward can still tell
    /// its actions apart ([`Mdp::actions_alike`](super::Mdp::actions_alike) compares a
    /// given reward's entries too).
    pub fn actions_alike(&self, x: usize) -> bool {
        let Some(first) = self.pairs(x, 0) else {
            return false;
        };
        (1..self.num_actions).all(|a| {
            self.pairs(x, a)
                .is_some_and(|row| same_row(first.clone(), row))
        })
    }

    /// The number of states whose actions are all alike ([`actions_alike`](Self::actions_alike)),
    /// counted once by the constructor (0 for a grid world: there is nothing to skip).
    pub fn num_alike_states(&self) -> usize {
        self.alike_states
    }

    /// The number of states `|X|`.
    pub fn num_states(&self) -> usize {
        self.num_states
    }

    /// The number of actions `|A|`.
    pub fn num_actions(&self) -> usize {
        self.num_actions
    }

    /// The number of stored `(next, p)` pairs (with the padded layout's zero pairs; the
    /// chunked layout's CSR pairs, without its padding).
    pub fn num_nonzeros(&self) -> usize {
        match self.layout {
            Layout::Csr(c) | Layout::Chunked(ChunkedRows { csr: c, .. }) => c.next.len(),
            Layout::Padded(p) => p.next.len() * PADDED_WIDTH,
            #[cfg(feature = "wide-states")]
            Layout::WideCsr(c) => c.next.len(),
            #[cfg(feature = "wide-states")]
            Layout::WidePadded(p) => p.next.len() * PADDED_WIDTH,
            #[cfg(feature = "wide-states")]
            Layout::WideShared(p) => p.prob.len() * PADDED_WIDTH,
        }
    }

    /// Whether the layout is a padded one (16- or 32-bit next states, the shared layout's
    /// too).
    pub fn is_padded(&self) -> bool {
        match self.layout {
            Layout::Padded(_) => true,
            #[cfg(feature = "wide-states")]
            Layout::WidePadded(_) | Layout::WideShared(_) => true,
            _ => false,
        }
    }

    /// Whether the layout is the chunked one ([`chunked_checked`](Self::chunked_checked)).
    pub fn is_chunked(&self) -> bool {
        matches!(self.layout, Layout::Chunked(_))
    }

    /// Whether the next states are 32-bit (`wide_checked`, `wide_padded_checked`,
    /// `wide_shared_checked`: feature `wide-states`).
    pub fn is_wide(&self) -> bool {
        match self.layout {
            #[cfg(feature = "wide-states")]
            Layout::WideCsr(_) | Layout::WidePadded(_) | Layout::WideShared(_) => true,
            _ => false,
        }
    }

    /// Whether the layout is a padded or the chunked one with the rows of each state listing
    /// the same next states, pair by pair (as [`World::build_padded`](crate::worlds::World::build_padded)
    /// writes them when a state's actions reach at most [`PADDED_WIDTH`] states in all; the
    /// shared layout always; the chunked layout when they take at most 8 chunks, 32 pairs,
    /// a row). Value iteration then reads a state's next values once for all of its rows,
    /// with the same sums.
    pub fn shares_next_states(&self) -> bool {
        match self.layout {
            Layout::Padded(p) => p.shared_next,
            Layout::Chunked(c) => c.shared_next,
            #[cfg(feature = "wide-states")]
            Layout::WidePadded(p) => p.shared_next,
            #[cfg(feature = "wide-states")]
            Layout::WideShared(_) => true,
            _ => false,
        }
    }

    /// The `(next, p)` pairs of state `x` under action `a` in the 16-bit layouts (for the
    /// padded layout, the whole row, zero pairs included), or `None` when out of range or
    /// the layout is a wide one ([`pairs`](Self::pairs) reads every layout).
    pub fn run(&self, x: usize, a: usize) -> Option<(&'a [u16], &'a [f32])> {
        if x >= self.num_states || a >= self.num_actions {
            return None;
        }
        let row = x * self.num_actions + a;
        match self.layout {
            Layout::Csr(c) | Layout::Chunked(ChunkedRows { csr: c, .. }) => Some(c.run(row)),
            Layout::Padded(p) => padded_row(p, row),
            #[cfg(feature = "wide-states")]
            Layout::WideCsr(_) | Layout::WidePadded(_) | Layout::WideShared(_) => None,
        }
    }

    /// The `(next, p)` pairs of state `x` under action `a` in any layout, as [`run`](Self::run)
    /// lists them (the padded layouts' zero pairs included), the next states as `usize`;
    /// `None` when out of range.
    pub fn pairs(&self, x: usize, a: usize) -> Option<Pairs<'a>> {
        if x >= self.num_states || a >= self.num_actions {
            return None;
        }
        #[cfg(feature = "wide-states")]
        let row = x * self.num_actions + a;
        let (next, prob) = match self.layout {
            #[cfg(feature = "wide-states")]
            Layout::WideCsr(c) => {
                let (next, prob) = c.run(row);
                (NextStates::Wide(next), prob)
            }
            #[cfg(feature = "wide-states")]
            Layout::WidePadded(p) => {
                let (next, prob) = padded_row(p, row)?;
                (NextStates::Wide(next), prob)
            }
            #[cfg(feature = "wide-states")]
            Layout::WideShared(p) => {
                let (next, prob) = p.row(row)?;
                (NextStates::Wide(&next[..]), &prob[..])
            }
            _ => {
                let (next, prob) = self.run(x, a)?;
                (NextStates::Narrow(next), prob)
            }
        };
        Some(Pairs { next, prob, at: 0 })
    }

    /// The CSR arrays, as given (the chunked layout's too; `None` for the padded and the
    /// wide layouts).
    pub fn csr(&self) -> Option<(&'a [u32], &'a [u16], &'a [f32])> {
        match self.layout {
            Layout::Csr(c) | Layout::Chunked(ChunkedRows { csr: c, .. }) => {
                Some((c.run_end, c.next, c.prob))
            }
            _ => None,
        }
    }

    /// The padded arrays, as given (`None` for the other layouts, the wide padded one too).
    pub fn padded(&self) -> Option<PaddedRowsRef<'a>> {
        match self.layout {
            Layout::Padded(p) => Some((p.next, p.prob)),
            _ => None,
        }
    }

    /// The row access of the layout, for [`with_rows`](super::layout::with_rows).
    #[inline(always)]
    pub(crate) fn layout_rows(&self) -> LayoutRows<'a> {
        match self.layout {
            Layout::Csr(c) => LayoutRows::Csr(c),
            Layout::Padded(p) => LayoutRows::Padded(p),
            Layout::Chunked(c) => LayoutRows::Chunked(c),
            #[cfg(feature = "wide-states")]
            Layout::WideCsr(c) => LayoutRows::WideCsr(c),
            #[cfg(feature = "wide-states")]
            Layout::WidePadded(p) => LayoutRows::WidePadded(p),
            #[cfg(feature = "wide-states")]
            Layout::WideShared(p) => LayoutRows::WideShared(p),
        }
    }
}

/// Row `row` of a padded layout, `None` out of range.
fn padded_row<I>(rows: PaddedRows<'_, I>, row: usize) -> Option<(&[I], &[f32])> {
    match (rows.next.get(row), rows.prob.get(row)) {
        (Some(n), Some(q)) => Some((&n[..], &q[..])),
        _ => None,
    }
}

fn check_count(field: Field, got: usize, max: usize) -> Result<(), Error> {
    if (1..=max).contains(&got) {
        Ok(())
    } else {
        Err(Error::Count {
            field,
            min: 1,
            max,
            got,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::likelihood::Likelihood;
    use crate::mdp::{Mdp, PaddedStorage, Reward, RewardKind, TransitionStorage};
    use crate::model::Tabular;
    use crate::tabular::TabularLikelihood;
    use crate::workspace::WorkspaceMut;

    /// Four states, two actions (CSR): 0 absorbing (both actions stay); 1 whose actions go
    /// to different states; 2 whose actions give the same distribution pair by pair; 3
    /// whose actions give the same distribution in another order (counted as different:
    /// the check never calls a state alike that is not).
    const RUN_END: [u32; 8] = [1, 2, 3, 4, 6, 8, 10, 12];
    const NEXT: [u16; 12] = [0, 0, 1, 2, 0, 1, 0, 1, 0, 3, 3, 0];
    const PROB: [f32; 12] = [
        1.0, 1.0, 1.0, 1.0, 0.5, 0.5, 0.5, 0.5, 0.25, 0.75, 0.75, 0.25,
    ];

    #[test]
    fn states_whose_rows_are_all_alike_are_found_once() {
        let t = Transitions::new_checked(4, 2, &RUN_END, &NEXT, &PROB).unwrap();
        let alike: [bool; 4] = core::array::from_fn(|x| t.actions_alike(x));
        assert_eq!(alike, [true, false, true, false]);
        assert_eq!(t.num_alike_states(), 2);
        assert!(!t.actions_alike(4), "out of range");
        // One action: every state is alike.
        let one = Transitions::new_checked(2, 1, &[1, 2], &[1, 0], &[1.0, 1.0]).unwrap();
        assert_eq!(one.num_alike_states(), 2);

        // The same count through the storage, and the padded layout (its zero padding
        // ignored, wherever it points).
        let mut storage = TransitionStorage::<4, 2, 12>::new();
        let filled = storage
            .fill(4, |run_end, next, prob| {
                run_end.copy_from_slice(&RUN_END);
                next.copy_from_slice(&NEXT);
                prob.copy_from_slice(&PROB);
                Ok(12)
            })
            .unwrap();
        assert_eq!(filled.num_alike_states(), 2);
        assert_eq!(storage.transitions().unwrap().num_alike_states(), 2);
        let mut padded = PaddedStorage::<2, 2>::new();
        let t = padded
            .fill(2, |next, prob| {
                // State 0 stays under both actions (action 1's padding points elsewhere);
                // state 1 moves to 0 or stays.
                next.copy_from_slice(&[[0, 0, 0, 0], [0, 1, 1, 1], [0, 0, 0, 0], [1, 0, 0, 0]]);
                prob.copy_from_slice(&[
                    [1.0, 0.0, 0.0, 0.0],
                    [1.0, 0.0, 0.0, 0.0],
                    [1.0, 0.0, 0.0, 0.0],
                    [1.0, 0.0, 0.0, 0.0],
                ]);
                Ok(())
            })
            .unwrap();
        assert!(t.actions_alike(0) && !t.actions_alike(1));
        assert_eq!(padded.transitions().unwrap().num_alike_states(), 1);
    }

    /// Rows alike but the rewards of the actions differ: informative; rows differ:
    /// informative whatever the reward; rows alike and the rewards equal: uninformative.
    #[test]
    fn a_state_is_uninformative_only_when_rows_and_rewards_are_alike() {
        let t = Transitions::new_checked(4, 2, &RUN_END, &NEXT, &PROB).unwrap();
        let mdp = Mdp::new_checked(t, 0.9).unwrap();
        let state = Reward::state(&mdp, &[1.0, 2.0, 3.0, 4.0]).unwrap();
        let alike: [bool; 4] = core::array::from_fn(|x| mdp.actions_alike(x, &state));
        assert_eq!(alike, [true, false, true, false]);
        let values = [0.0, 0.0, 1.0, 1.0, 2.0, 2.5, 3.0, 3.0];
        let sa = Reward::state_action(&mdp, &values).unwrap();
        let alike: [bool; 4] = core::array::from_fn(|x| mdp.actions_alike(x, &sa));
        assert_eq!(
            alike,
            [true, false, false, false],
            "state 2's rewards differ"
        );

        // Learning a state reward, only the rows matter; a state-action model can tell the
        // actions apart everywhere.
        let state_model = Tabular::new(RewardKind::State, 4, 2);
        let l = TabularLikelihood::new_checked(mdp, state_model, 5.0).unwrap();
        let un: [bool; 4] =
            core::array::from_fn(|x| Likelihood::<WorkspaceMut<'_>>::uninformative_state(&l, x));
        assert_eq!(un, [true, false, true, false]);
        assert_eq!(
            Likelihood::<WorkspaceMut<'_>>::num_uninformative_states(&l),
            2
        );
        let sa_model = Tabular::new(RewardKind::StateAction, 4, 2);
        let l = TabularLikelihood::new_checked(mdp, sa_model, 5.0).unwrap();
        assert_eq!(
            Likelihood::<WorkspaceMut<'_>>::num_uninformative_states(&l),
            0
        );
        assert!(!Likelihood::<WorkspaceMut<'_>>::uninformative_state(&l, 0));
    }
}
