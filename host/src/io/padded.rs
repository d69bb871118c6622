//! The core's padded layout of a file's transitions, derived from its CSR arrays: with
//! 16-bit next states for a file of at most 65,535 states, 32-bit ones past that (the shared
//! layout when the states' rows share their next states).

use active_irl_core::mdp::PADDED_WIDTH;

/// The padded layout of a file, in the index type its size takes.
#[derive(Clone, Debug, PartialEq)]
pub(super) enum PaddedLayout {
    /// `Transitions::padded_checked`'s rows.
    Narrow(Padded<u16>),
    /// `Transitions::wide_padded_checked`'s rows.
    Wide(Padded<u32>),
    /// `Transitions::wide_shared_checked`'s arrays: the wide padded rows of a file whose
    /// states' rows share their next states, those once a state (`next` of `S` entries).
    WideShared(Padded<u32>),
}

impl PaddedLayout {
    /// The layout of wide padded rows of `num_actions` actions a state: the shared one when
    /// every state's rows list the same next states, which a sweep then reads once a state
    /// from a quarter of the bytes (four actions).
    pub(super) fn wide(rows: Padded<u32>, num_actions: usize) -> PaddedLayout {
        let a = num_actions.max(1);
        let states = rows.next.chunks_exact(a);
        if !states.clone().all(|r| r.iter().all(|n| *n == r[0])) {
            return PaddedLayout::Wide(rows);
        }
        let next = states.map(|r| r[0]).collect();
        PaddedLayout::WideShared(Padded {
            next,
            prob: rows.prob,
        })
    }
}

/// The padded layout's rows, derived from the CSR arrays, the next states of type `I`.
#[derive(Clone, Debug, PartialEq)]
pub(super) struct Padded<I> {
    pub(super) next: Vec<[I; PADDED_WIDTH]>,
    pub(super) prob: Vec<[f32; PADDED_WIDTH]>,
}

impl<I: Copy + TryFrom<u32>> Padded<I> {
    /// The padded rows of the CSR arrays `(run_end, next, prob)`, or `None` when a row has
    /// more than [`PADDED_WIDTH`] pairs or a state does not fit `I` (the arrays are
    /// consistent: checked by the caller).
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
        (run_end, next, prob): (&[u32], &[u32], &[f32]),
    ) -> Option<Padded<I>> {
        let mut rows = Padded {
            next: Vec::with_capacity(run_end.len()),
            prob: Vec::with_capacity(run_end.len()),
        };
        let index = |y: u32| I::try_from(y).ok();
        let mut start = 0usize;
        for (state, ends) in run_end.chunks(num_actions.max(1)).enumerate() {
            let runs: Vec<(&[u32], &[f32])> = ends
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
            let own = index(u32::try_from(state).ok()?)?;
            let shared = reachable(&runs);
            for (run_next, run_prob) in runs {
                if run_next.len() > PADDED_WIDTH {
                    return None;
                }
                let (mut row_next, mut row_prob) = ([own; PADDED_WIDTH], [0.0f32; PADDED_WIDTH]);
                let listed = shared.as_deref().unwrap_or(run_next);
                for (slot, &y) in row_next.iter_mut().zip(listed) {
                    *slot = index(y)?;
                }
                match &shared {
                    Some(states) => {
                        for (y, &q) in run_next.iter().zip(run_prob) {
                            row_prob[states.binary_search(y).ok()?] = q;
                        }
                    }
                    None => row_prob[..run_prob.len()].copy_from_slice(run_prob),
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
fn reachable(runs: &[(&[u32], &[f32])]) -> Option<Vec<u32>> {
    if !runs.iter().all(|(ys, _)| ys.is_sorted_by(|a, b| a < b)) {
        return None;
    }
    let mut states: Vec<u32> = runs.iter().flat_map(|(ys, _)| ys.iter().copied()).collect();
    states.sort_unstable();
    states.dedup();
    (states.len() <= PADDED_WIDTH).then_some(states)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two states of two actions: their rows share their next states (the shared layout, one
    /// list a state), until one row lists another.
    #[test]
    fn wide_rows_that_share_their_next_states_take_the_shared_layout() {
        let next = vec![[0, 1, 0, 0], [0, 1, 0, 0], [1, 0, 1, 1], [1, 0, 1, 1]];
        let prob = vec![
            [1.0, 0.0, 0.0, 0.0],
            [0.5, 0.5, 0.0, 0.0],
            [1.0, 0.0, 0.0, 0.0],
            [0.0, 1.0, 0.0, 0.0],
        ];
        let rows = Padded {
            next: next.clone(),
            prob: prob.clone(),
        };
        let shared = Padded {
            next: vec![[0, 1, 0, 0], [1, 0, 1, 1]],
            prob: prob.clone(),
        };
        assert_eq!(
            PaddedLayout::wide(rows, 2),
            PaddedLayout::WideShared(shared)
        );
        let mut apart = next.clone();
        apart[3] = [1, 0, 0, 1];
        let rows = Padded { next: apart, prob };
        assert_eq!(
            PaddedLayout::wide(rows.clone(), 2),
            PaddedLayout::Wide(rows)
        );
    }
}
