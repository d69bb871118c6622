//! The chunked layout: each CSR row's pairs again, in their order, as fixed-width chunks of
//! [`CHUNK_WIDTH`] pairs (the last one padded with probability 0), built from the CSR
//! arrays into the caller's slices ([`chunk_count`], [`fill_chunks`]) and checked against
//! them; its row access ([`ChunkedRows`]).
//!
//! The rows of any length then run the padded layout's fixed-width inner loop: no
//! per-pair loop exit, four independent loads a chunk. The sums start at `+0` and add the
//! products in the CSR order, the padding's `0 * v` last: a sum that starts at `+0` is never
//! `-0`, so adding a zero of either sign keeps its bits, and every solve has the CSR layout's
//! bits while the values are finite (a padding pair reads the row's last next state, whose
//! value the row reads anyway: the sums differ only where the CSR sum is already infinite).

use super::index::StateIndex;
#[cfg(feature = "chunked-kernels")]
use super::layout::PaddedRows;
use super::layout::{CsrRows, Rows};
use super::padded::padded_gather;
use super::values::Values;
use crate::error::{Error, Field, check_len};

/// The pairs per chunk of the chunked layout (the padded layout's width).
pub const CHUNK_WIDTH: usize = super::padded::PADDED_WIDTH;

/// The chunked layout's arrays, with the CSR arrays they were built from (which the
/// accessors, the checks of alike actions and the scatters of the adjoint read).
#[derive(Clone, Copy, Debug)]
pub(crate) struct ChunkedRows<'a> {
    pub(super) csr: CsrRows<'a>,
    /// The chunk after each row's last, as the CSR `run_end`.
    pub(super) chunk_end: &'a [u32],
    pub(super) next: &'a [[u16; CHUNK_WIDTH]],
    pub(super) prob: &'a [[f32; CHUNK_WIDTH]],
    /// Whether the rows of every state list the same next states, chunk for chunk, in at
    /// most [`SHARED_CHUNKS`] chunks each ([`chunks_share_next`]).
    pub(crate) shared_next: bool,
}

/// The most chunks a row may take for value iteration to read a state's next values once for
/// all of its rows when they share them ([`chunks_share_next`]): 32 values on the stack.
pub(crate) const SHARED_CHUNKS: usize = 8;

/// The chunks a run of `len` pairs takes.
const fn chunks_of(len: usize) -> usize {
    len.div_ceil(CHUNK_WIDTH)
}

/// The chunks the chunked layout of the CSR rows ending at `run_end` takes: the sum of
/// `ceil(len / CHUNK_WIDTH)` over the rows (the length of [`fill_chunks`]' `chunk_next` and
/// `chunk_prob`); run ends that go backwards count as empty runs.
pub fn chunk_count(run_end: &[u32]) -> usize {
    let mut start = 0usize;
    let mut chunks = 0usize;
    for &end in run_end {
        let end = end as usize;
        chunks = chunks.saturating_add(chunks_of(end.saturating_sub(start)));
        start = start.max(end);
    }
    chunks
}

/// Writes the chunked layout of the CSR rows `(run_end, next, prob)` into the caller's
/// slices: `chunk_end` of `run_end`'s length, `chunk_next` and `chunk_prob` of
/// [`chunk_count`]`(run_end)` chunks. Each row's pairs in order, the last chunk padded with
/// the row's last next state and probability 0. Fails on a length that does not fit, or run
/// ends out of order or past `next`/`prob` ([`Transitions::chunked_checked`](super::Transitions::chunked_checked)
/// checks the rest).
pub fn fill_chunks(
    (run_end, next, prob): (&[u32], &[u16], &[f32]),
    chunk_end: &mut [u32],
    chunk_next: &mut [[u16; CHUNK_WIDTH]],
    chunk_prob: &mut [[f32; CHUNK_WIDTH]],
) -> Result<(), Error> {
    check_len(Field::RunEnd, chunk_end, run_end.len())?;
    let chunks = chunk_count(run_end);
    check_len(Field::NextState, chunk_next, chunks)?;
    check_len(Field::Probability, chunk_prob, chunks)?;
    let (mut start, mut at) = (0usize, 0usize);
    for (row, (&end, out_end)) in run_end.iter().zip(chunk_end.iter_mut()).enumerate() {
        let end = end as usize;
        let (Some(row_next), Some(row_prob)) = (next.get(start..end), prob.get(start..end)) else {
            return Err(Error::Index {
                field: Field::RunEnd,
                at: row,
                value: end,
                limit: next.len().min(prob.len()) + 1,
            });
        };
        let last = row_next.last().copied().unwrap_or(0);
        let to = at + chunks_of(row_next.len());
        let (Some(out_next), Some(out_prob)) =
            (chunk_next.get_mut(at..to), chunk_prob.get_mut(at..to))
        else {
            return Err(Error::Shape {
                field: Field::NextState,
                expected: chunks,
                got: to,
            });
        };
        let pairs = row_next
            .chunks(CHUNK_WIDTH)
            .zip(row_prob.chunks(CHUNK_WIDTH));
        for ((n, p), (out_n, out_p)) in pairs.zip(out_next.iter_mut().zip(out_prob.iter_mut())) {
            *out_n = [last; CHUNK_WIDTH];
            *out_p = [0.0; CHUNK_WIDTH];
            for (o, &y) in out_n.iter_mut().zip(n) {
                *o = y;
            }
            for (o, &q) in out_p.iter_mut().zip(p) {
                *o = q;
            }
        }
        *out_end = u32::try_from(to).unwrap_or(u32::MAX);
        (start, at) = (end, to);
    }
    Ok(())
}

/// Checks that the chunks hold the CSR rows `csr` (checked already) pair for pair, the
/// probabilities to the bit, and that their padding has probability `+0` and a state below
/// `num_states` (the rules of [`Transitions::chunked_checked`](super::Transitions::chunked_checked)).
pub(super) fn check_chunks(
    csr: CsrRows<'_>,
    num_states: usize,
    chunk_end: &[u32],
    next: &[[u16; CHUNK_WIDTH]],
    prob: &[[f32; CHUNK_WIDTH]],
) -> Result<(), Error> {
    check_len(Field::RunEnd, chunk_end, csr.run_end.len())?;
    let chunks = chunk_count(csr.run_end);
    check_len(Field::NextState, next, chunks)?;
    check_len(Field::Probability, prob, chunks)?;
    let mut start = 0usize;
    for (row, &end) in chunk_end.iter().enumerate() {
        let (run_next, run_prob) = csr.run(row);
        let end = end as usize;
        let bad_end = Error::Index {
            field: Field::RunEnd,
            at: row,
            value: end,
            limit: start + chunks_of(run_next.len()) + 1,
        };
        if end != start + chunks_of(run_next.len()) {
            return Err(bad_end);
        }
        let (Some(n), Some(p)) = (next.get(start..end), prob.get(start..end)) else {
            return Err(bad_end);
        };
        let pairs = n.iter().flatten().zip(p.iter().flatten()).enumerate();
        for (k, (&y, &q)) in pairs {
            let at = start * CHUNK_WIDTH + k;
            let (want_y, want_q) = match (run_next.get(k), run_prob.get(k)) {
                (Some(&y), Some(&q)) => (y, q.to_bits()),
                // Padding: any state, probability +0.
                _ => (y, 0),
            };
            if y != want_y || usize::from(y) >= num_states {
                return Err(Error::Index {
                    field: Field::NextState,
                    at,
                    value: usize::from(y),
                    limit: num_states,
                });
            }
            if q.to_bits() != want_q {
                return Err(Error::OutOfRange {
                    field: Field::Probability,
                    at,
                    value: q,
                });
            }
        }
        start = end;
    }
    Ok(())
}

/// Whether the chunked rows ending at `chunk_end` (checked: in order, within `next`) of
/// every state of `num_actions` actions list the same next states, chunk for chunk (so the
/// same count of chunks), in at most [`SHARED_CHUNKS`] chunks a row: value iteration then
/// reads a state's next values once for all of its rows, with the same sums
/// ([`StateChunks::shared_expectations`]). `false` without actions.
pub(super) fn chunks_share_next(
    chunk_end: &[u32],
    next: &[[u16; CHUNK_WIDTH]],
    num_actions: usize,
) -> bool {
    let mut start = 0usize;
    num_actions > 0
        && chunk_end.chunks_exact(num_actions.max(1)).all(|ends| {
            let first_end = ends.first().map_or(start, |&e| e as usize);
            let first = next.get(start..first_end);
            first_end.wrapping_sub(start) <= SHARED_CHUNKS
                && ends.iter().all(|&end| {
                    let row = next.get(start..end as usize);
                    start = end as usize;
                    row.is_some() && row == first
                })
        })
}

impl<'a> ChunkedRows<'a> {
    /// The chunks of `row` (empty out of range, which a checked row never is).
    #[inline(always)]
    fn chunks(self, row: usize) -> (&'a [[u16; CHUNK_WIDTH]], &'a [[f32; CHUNK_WIDTH]]) {
        let start = match row.checked_sub(1) {
            Some(prev) => self.chunk_end.get(prev).map_or(0, |&e| e as usize),
            None => 0,
        };
        let end = self.chunk_end.get(row).map_or(start, |&e| e as usize);
        match (self.next.get(start..end), self.prob.get(start..end)) {
            (Some(n), Some(p)) => (n, p),
            _ => (&[], &[]),
        }
    }
}

impl Rows for ChunkedRows<'_> {
    /// [`CsrRows`]' sum, chunk by chunk: from `+0`, the products in pair order.
    #[inline(always)]
    fn expectation<V: Values + ?Sized>(self, row: usize, v: &V) -> f32 {
        let (next, prob) = self.chunks(row);
        let mut acc = 0.0f32;
        for (n, p) in next.iter().zip(prob) {
            for k in 0..CHUNK_WIDTH {
                acc += p[k] * v.at(n[k]);
            }
        }
        acc
    }

    /// [`CsrRows`]' sums, chunk by chunk: a pair that stays at `x` adds `+0` to the
    /// expectation (a select, not its product: the value of `x` is not read into it) and its
    /// probability to the stay, any other pair `+0` to the stay.
    #[inline(always)]
    fn expectation_off_self<V: Values + ?Sized>(self, row: usize, x: usize, v: &V) -> (f32, f32) {
        let (next, prob) = self.chunks(row);
        let (mut acc, mut stay) = (0.0f32, 0.0f32);
        for (n, p) in next.iter().zip(prob) {
            for k in 0..CHUNK_WIDTH {
                let stays = n[k].index() == x;
                let product = p[k] * v.at(n[k]);
                stay += if stays { p[k] } else { 0.0 };
                acc += if stays { 0.0 } else { product };
            }
        }
        (acc, stay)
    }

    /// The CSR rows' scatter, pair for pair (the padding would add a zero to `out`, whose
    /// entries may be `-0`).
    #[inline(always)]
    fn scatter(self, row: usize, w: f32, out: &mut [f32]) {
        self.csr.scatter(row, w, out);
    }
}

impl<'a> ChunkedRows<'a> {
    /// The chunks as padded rows when every row takes one chunk (at most [`CHUNK_WIDTH`]
    /// pairs: a row has one at least, so the chunks are one a row then): the padded layout's
    /// sums over them are the CSR sums but for the start from `+0` (`+0 + e` of the padded
    /// sum `e` is the CSR sum, bit for bit: the two differ only when every product is `-0`).
    #[cfg(feature = "chunked-kernels")]
    #[inline(always)]
    pub(crate) fn one_chunk_rows(self) -> Option<PaddedRows<'a>> {
        (self.chunk_end.len() == self.next.len()).then_some(PaddedRows {
            next: self.next,
            prob: self.prob,
            shared_next: self.shared_next,
        })
    }

    /// The chunks of the rows of state `x` of `a_n` actions, and each row's end among them
    /// (from the state's first chunk); empty out of range.
    #[inline(always)]
    pub(crate) fn state(self, x: usize, a_n: usize) -> StateChunks<'a> {
        let first = x * a_n;
        let start = match first.checked_sub(1) {
            Some(prev) => self.chunk_end.get(prev).map_or(0, |&e| e as usize),
            None => 0,
        };
        let ends = self.chunk_end.get(first..first + a_n).unwrap_or(&[]);
        let end = ends.last().map_or(start, |&e| e as usize);
        match (self.next.get(start..end), self.prob.get(start..end)) {
            (Some(next), Some(prob)) => StateChunks {
                start,
                ends,
                next,
                prob,
            },
            _ => StateChunks {
                start,
                ends: &[],
                next: &[],
                prob: &[],
            },
        }
    }
}

/// The chunks of one state's rows ([`ChunkedRows::state`]).
pub(crate) struct StateChunks<'a> {
    start: usize,
    ends: &'a [u32],
    next: &'a [[u16; CHUNK_WIDTH]],
    prob: &'a [[f32; CHUNK_WIDTH]],
}

impl StateChunks<'_> {
    /// [`expectations`](Self::expectations) of rows that share their next states
    /// ([`chunks_share_next`]): the next values of the first row's chunks read once for all
    /// of them, each row's products added in pair order from `+0` as there, so the same bits;
    /// `None` when a next state is out of range or a row longer than [`SHARED_CHUNKS`]
    /// chunks (neither in checked rows that share their next states).
    #[inline(always)]
    pub(crate) fn shared_expectations<V: Values + ?Sized>(
        &self,
        v: &V,
        mut row: impl FnMut(usize, f32),
    ) -> Option<()> {
        let len = (*self.ends.first()? as usize).wrapping_sub(self.start);
        let mut gathered = [[0.0f32; CHUNK_WIDTH]; SHARED_CHUNKS];
        let values = gathered.get_mut(..len)?;
        for (out, n) in values.iter_mut().zip(self.next) {
            *out = padded_gather(n, v)?;
        }
        // The rows split off by hand: `chunks_exact` would divide by `len`.
        let mut prob = self.prob;
        for a in 0..self.ends.len() {
            let (p, rest) = prob.split_at_checked(len)?;
            prob = rest;
            let mut acc = 0.0f32;
            for (p, value) in p.iter().zip(&*values) {
                for k in 0..CHUNK_WIDTH {
                    acc += p[k] * value[k];
                }
            }
            row(a, acc);
        }
        Some(())
    }

    /// Calls `row(a, E_a)` for each row `a` of the state in order, `E_a` its
    /// [`Rows::expectation`] with the same bits; `None` when a next state is out of range
    /// (checked rows never are).
    #[inline(always)]
    pub(crate) fn expectations<V: Values + ?Sized>(
        &self,
        v: &V,
        mut row: impl FnMut(usize, f32),
    ) -> Option<()> {
        let (mut next, mut prob) = (self.next, self.prob);
        let mut start = self.start;
        for (a, &end) in self.ends.iter().enumerate() {
            let len = (end as usize).wrapping_sub(start);
            start = end as usize;
            let (n, rest_n) = next.split_at_checked(len)?;
            let (p, rest_p) = prob.split_at_checked(len)?;
            (next, prob) = (rest_n, rest_p);
            let mut acc = 0.0f32;
            for (n, p) in n.iter().zip(p) {
                for k in 0..CHUNK_WIDTH {
                    acc += p[k] * v.get_value(n[k])?;
                }
            }
            row(a, acc);
        }
        Some(())
    }
}
