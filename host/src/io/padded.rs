//! The core's padded layout of a file's transitions, derived from its CSR arrays.

use active_irl_core::mdp::PADDED_WIDTH;

/// The padded layout's rows, derived from the CSR arrays.
#[derive(Clone, Debug, PartialEq)]
pub(super) struct Padded {
    pub(super) next: Vec<[u16; PADDED_WIDTH]>,
    pub(super) prob: Vec<[f32; PADDED_WIDTH]>,
}

impl Padded {
    /// The padded rows of the CSR arrays, or `None` when a row has more than
    /// [`PADDED_WIDTH`] pairs (the arrays are consistent: checked by the caller).
    ///
    /// A state whose rows list their next states in ascending order and reach at most
    /// [`PADDED_WIDTH`] states in all gets them in every row, ascending, with zero
    /// probability where an action does not reach one (as the core's `World::build_padded`):
    /// when every state does, the rows share their next states
    /// (`Transitions::shares_next_states`) and value iteration reads them once a state.
    /// Otherwise the row's pairs come first, in the file's order. Either way the real pairs
    /// keep their order, so the sums are those of the CSR rows.
    pub(super) fn of(
        num_actions: usize,
        run_end: &[u32],
        next: &[u16],
        prob: &[f32],
    ) -> Option<Padded> {
        let mut rows = Padded {
            next: Vec::with_capacity(run_end.len()),
            prob: Vec::with_capacity(run_end.len()),
        };
        let mut start = 0usize;
        for (state, ends) in run_end.chunks(num_actions.max(1)).enumerate() {
            let runs: Vec<(&[u16], &[f32])> = ends
                .iter()
                .map(|&end| {
                    let run = (
                        next.get(start..end as usize)?,
                        prob.get(start..end as usize)?,
                    );
                    start = end as usize;
                    Some(run)
                })
                .collect::<Option<_>>()?;
            // Padding points to the row's own state with probability 0.
            let own = u16::try_from(state).ok()?;
            let shared = reachable(&runs);
            for (run_next, run_prob) in runs {
                if run_next.len() > PADDED_WIDTH {
                    return None;
                }
                let (mut row_next, mut row_prob) = ([own; PADDED_WIDTH], [0.0f32; PADDED_WIDTH]);
                match &shared {
                    Some(states) => {
                        row_next[..states.len()].copy_from_slice(states);
                        for (y, &q) in run_next.iter().zip(run_prob) {
                            let k = states.binary_search(y).ok()?;
                            row_prob[k] = q;
                        }
                    }
                    None => {
                        row_next[..run_next.len()].copy_from_slice(run_next);
                        row_prob[..run_prob.len()].copy_from_slice(run_prob);
                    }
                }
                rows.next.push(row_next);
                rows.prob.push(row_prob);
            }
        }
        Some(rows)
    }
}

/// The next states that a state's runs reach, ascending, when each run lists its own in
/// ascending order and there are at most [`PADDED_WIDTH`] in all; else `None`.
fn reachable(runs: &[(&[u16], &[f32])]) -> Option<Vec<u16>> {
    if !runs.iter().all(|(ys, _)| ys.is_sorted_by(|a, b| a < b)) {
        return None;
    }
    let mut states: Vec<u16> = runs.iter().flat_map(|(ys, _)| ys.iter().copied()).collect();
    states.sort_unstable();
    states.dedup();
    (states.len() <= PADDED_WIDTH).then_some(states)
}
