//! The states a sweep of a range of states reads ([`Transitions::reads_of`]): a range that a
//! caller holding its own copy of the values (the host's threads) brings up to date before
//! it sweeps those states.

use core::ops::Range;

use super::index::StateIndex;
use super::layout::LayoutRows;
use super::transitions::Transitions;

impl Transitions<'_> {
    /// The smallest range of states that holds `states` and every next state that the
    /// layout's arrays hold for the rows of `states` (the padded layouts' zero pairs and the
    /// chunked layout's padding included): every value a sweep of `states` reads. `states`
    /// is clipped to `0..S` first (an empty range gives itself, clipped).
    pub fn reads_of(&self, states: Range<usize>) -> Range<usize> {
        let end = states.end.min(self.num_states());
        let start = states.start.min(end);
        let a = self.num_actions();
        let rows = start * a..end * a;
        let span = start..end;
        match self.layout_rows() {
            LayoutRows::Csr(c) => span_of(span, slice_of(c.next, runs(c.run_end, rows))),
            LayoutRows::Chunked(c) => span_of(
                span,
                slice_of(c.next, runs(c.chunk_end, rows)).iter().flatten(),
            ),
            LayoutRows::Padded(p) => span_of(span, slice_of(p.next, rows).iter().flatten()),
            #[cfg(feature = "wide-states")]
            LayoutRows::WideCsr(c) => span_of(span, slice_of(c.next, runs(c.run_end, rows))),
            #[cfg(feature = "wide-states")]
            LayoutRows::WidePadded(p) => span_of(span, slice_of(p.next, rows).iter().flatten()),
            #[cfg(feature = "wide-states")]
            LayoutRows::WideShared(p) => {
                span_of(span.clone(), slice_of(p.next, span).iter().flatten())
            }
        }
    }
}

/// The entries of the rows `rows` of a layout whose row `r` ends at entry `ends[r]` (the
/// CSR run ends, the chunked layout's chunk ends); empty for no rows.
fn runs(ends: &[u32], rows: Range<usize>) -> Range<usize> {
    let at = |row: usize| ends.get(row).map_or(0, |&e| e as usize);
    let first = rows.start.checked_sub(1).map_or(0, at);
    let last = rows.end.checked_sub(1).map_or(0, at);
    first..last.max(first)
}

/// `items[range]`, empty when out of range.
fn slice_of<T>(items: &[T], range: Range<usize>) -> &[T] {
    items.get(range).unwrap_or(&[])
}

/// The smallest range that holds `span` and every state of `states` (the next states of
/// its rows: none when it is empty).
fn span_of<'i, I: StateIndex + 'i>(
    span: Range<usize>,
    states: impl IntoIterator<Item = &'i I>,
) -> Range<usize> {
    let (mut low, mut high) = (span.start, span.end);
    for y in states {
        let y = y.index();
        low = low.min(y);
        high = high.max(y.saturating_add(1));
    }
    low..high
}
