//! The core's chunked layout of a file's transitions, built from its CSR arrays when the rows
//! do not fit the padded layout.

use active_irl_core::mdp::{CHUNK_WIDTH, chunk_count, fill_chunks};

/// The chunked layout's arrays (`Transitions::chunked_checked`), built from the CSR arrays.
#[derive(Clone, Debug, PartialEq)]
pub(super) struct Chunked {
    pub(super) end: Vec<u32>,
    pub(super) next: Vec<[u16; CHUNK_WIDTH]>,
    pub(super) prob: Vec<[f32; CHUNK_WIDTH]>,
}

impl Chunked {
    /// The chunks of the CSR arrays (checked by the caller), or `None` when the core cannot
    /// build them (consistent arrays always can).
    pub(super) fn of(run_end: &[u32], next: &[u16], prob: &[f32]) -> Option<Chunked> {
        let chunks = chunk_count(run_end);
        let mut rows = Chunked {
            end: vec![0; run_end.len()],
            next: vec![[0; CHUNK_WIDTH]; chunks],
            prob: vec![[0.0; CHUNK_WIDTH]; chunks],
        };
        fill_chunks(
            (run_end, next, prob),
            &mut rows.end,
            &mut rows.next,
            &mut rows.prob,
        )
        .ok()?;
        Some(rows)
    }
}
