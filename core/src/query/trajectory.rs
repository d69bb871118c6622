//! Trajectory queries: the learner chooses a start state and the expert acts for `H` steps
//! from it, every step a pair, the environment moving by the MDP's transitions.
//!
//! A start state `x` scores the expected sum of a per-state criterion's scores `s` over the
//! `H` states the expert would visit, the trajectory predicted by a policy `pi` (the
//! posterior's mean policy `pi_D`):
//!
//! `T_H(x) = E[ sum_{t=0}^{H-1} s(x_t) | x_0 = x ]`, with
//! `x_{t+1} ~ sum_a pi(x_t, a) P_a(x_t, .)`.
//!
//! [`trajectory_scores`] computes it exactly, with no rollouts, by the backward recursion
//! `u_1 = s`, `u_{k+1}(x) = s(x) + sum_a pi(x, a) sum_y P_a(x, y) u_k(y)`, `T_H = u_H`: `H - 1`
//! passes over the transitions' nonzeros. With `H = 1` it is the state query's score.
//!
//! [`next_state`] draws the environment's move of a rollout.
//!
//! The sum counts each visit on its own: a trajectory that returns to a state counts the
//! state's score again, where the information of a second answer there is smaller. It is
//! the expected score of the pairs the trajectory gives, not their joint information.

use rand_core::Rng;

use crate::error::{Error, Field, check_len};
use crate::mdp::{StateId, Transitions};
use crate::random::uniform01;

/// A next state of `(x, a)` drawn from `P_a(x, .)`: one uniform draw of `rng` against the
/// running sum of the row's probabilities (the row's last state of positive probability
/// when rounding leaves the draw above the sum); `None` when `x` or `a` is out of range.
pub fn next_state<R: Rng + ?Sized>(
    transitions: &Transitions<'_>,
    x: usize,
    a: usize,
    rng: &mut R,
) -> Option<StateId> {
    let pairs = transitions.pairs(x, a)?;
    let u = uniform01(rng);
    let (mut total, mut last) = (0.0f32, None);
    for (y, p) in pairs {
        if p > 0.0 {
            // Every next state of a checked MDP fits its layout's index type, which a
            // `StateId` holds.
            last = Some(y as StateId);
            total += p;
            if u < total {
                return last;
            }
        }
    }
    last
}

/// Turns the per-state `scores` (`S`) into the trajectory scores `T_H` of every start
/// state (in place), the states moving by `policy` (`S A` probabilities, row-major)
/// through `transitions`; `work` holds `2 S` numbers. `horizon` 0 or 1 leaves `scores` as
/// they are.
///
/// Errors: [`Error::Shape`] when a slice has the wrong length.
pub fn trajectory_scores(
    transitions: &Transitions<'_>,
    policy: &[f32],
    horizon: usize,
    scores: &mut [f32],
    work: &mut [f32],
) -> Result<(), Error> {
    let (s, a) = (transitions.num_states(), transitions.num_actions());
    check_len(Field::Policy, policy, s.saturating_mul(a))?;
    check_len(Field::Buffer, scores, s)?;
    check_len(Field::Buffer, work, s.saturating_mul(2))?;
    if horizon <= 1 {
        return Ok(());
    }
    let Some((base, previous)) = work.split_at_mut_checked(s) else {
        return Ok(());
    };
    copy(scores, base);
    for _ in 1..horizon {
        copy(scores, previous);
        for (x, (out, (&own, pi))) in scores
            .iter_mut()
            .zip(base.iter().zip(policy.chunks_exact(a.max(1))))
            .enumerate()
        {
            *out = own + expected_next(transitions, x, pi, previous);
        }
    }
    Ok(())
}

/// `to = from`, element by element (the lengths are equal by the checks).
fn copy(from: &[f32], to: &mut [f32]) {
    for (t, &f) in to.iter_mut().zip(from) {
        *t = f;
    }
}

/// `sum_a pi(a) sum_y P_a(x, y) u(y)`.
fn expected_next(transitions: &Transitions<'_>, x: usize, pi: &[f32], u: &[f32]) -> f32 {
    let mut total = 0.0f32;
    for (action, &weight) in pi.iter().enumerate() {
        if weight == 0.0 {
            continue;
        }
        let Some(pairs) = transitions.pairs(x, action) else {
            continue;
        };
        let row: f32 = pairs
            .map(|(y, p)| p * u.get(y).copied().unwrap_or(0.0))
            .sum();
        total += weight * row;
    }
    total
}
