//! Property tests of the core on random small MDPs: the adjoint gradient against central
//! finite differences ([`gradient`]), the solvers' stop rules ([`stop_rules`]), the monotone
//! MAP ascent inside its box ([`map_ascent`]), the Boltzmann normalisation at extreme
//! confidence ([`boltzmann`]) and every reward model's vector-Jacobian product
//! ([`reward_models`]).
//!
//! Every MDP has 2-6 states, 1-4 actions and 1-3 next states per state-action with positive
//! probabilities normalised in `f32` (checked to sum to one within 1e-5), `gamma` in
//! `[0.5, 0.95]`; rewards and features are in `[-1, 1]`, demonstrations have 1-8 pairs and
//! `eta` is in `[0.5, 5]` (the strategies of `active_irl_tests::strategies`).

mod boltzmann;
mod gradient;
mod map_ascent;
mod reward_models;
mod stop_rules;

use proptest::test_runner::TestCaseError;

/// The smallest gap `max_a Q(x, a) - (second largest Q(x, .))` over all states (infinite with
/// one action).
fn min_gap(q: &[f32], num_actions: usize) -> f32 {
    let mut gap = f32::INFINITY;
    for row in q.chunks_exact(num_actions) {
        let best = row.iter().copied().fold(f32::NEG_INFINITY, f32::max);
        let mut ties = 0;
        let mut second = f32::NEG_INFINITY;
        for &v in row {
            if v == best {
                ties += 1;
            } else {
                second = second.max(v);
            }
        }
        if ties > 1 {
            return 0.0;
        }
        gap = gap.min(best - second);
    }
    gap
}

fn core_err(e: active_irl_core::Error) -> TestCaseError {
    TestCaseError::fail(format!("core error: {e}"))
}

/// Skip cases where some state's best and second-best `Q*` are closer than this.
const GAP_MARGIN: f32 = 1e-2;

/// The first index of the largest entry.
fn solve_argmax(row: &[f32]) -> usize {
    let mut best = 0;
    for (i, &v) in row.iter().enumerate() {
        if v > row[best] {
            best = i;
        }
    }
    best
}
