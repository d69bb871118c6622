//! The greedy policy of a `Q`, the test of one, and the check of a policy's actions.

use crate::error::{Error, Field, check_len};

/// The greedy policy `pi*(x) = argmax_a Q(x, a)`, ties to the lowest action index.
pub fn greedy_policy(q: &[f32], num_actions: usize, policy: &mut [u8]) -> Result<(), Error> {
    if num_actions == 0 || num_actions > crate::mdp::MAX_ACTIONS {
        return Err(Error::Count {
            field: Field::NumActions,
            min: 1,
            max: crate::mdp::MAX_ACTIONS,
            got: num_actions,
        });
    }
    check_len(Field::Q, q, policy.len() * num_actions)?;
    // Four actions (the grid-worlds'): fixed-size rows, so `argmax` unrolls.
    if num_actions == 4 {
        for (q_x, pi) in q.as_chunks::<4>().0.iter().zip(policy.iter_mut()) {
            *pi = argmax(q_x) as u8;
        }
    } else {
        for (q_x, pi) in q.chunks_exact(num_actions).zip(policy.iter_mut()) {
            *pi = argmax(q_x) as u8;
        }
    }
    Ok(())
}

/// The index of the largest entry, the first one among ties (NaN never wins).
#[inline(always)]
pub(crate) fn argmax(q: &[f32]) -> usize {
    // The best value is kept rather than read back as `q[best]` (a bounds check).
    let Some(&first) = q.first() else {
        return 0;
    };
    let (mut best, mut top) = (0, first);
    for (a, &v) in q.iter().enumerate().skip(1) {
        if v > top {
            (best, top) = (a, v);
        }
    }
    best
}

/// Whether `policy` is greedy for `q` (every chosen action attains the row maximum).
pub fn is_greedy(q: &[f32], num_actions: usize, policy: &[u8]) -> bool {
    if num_actions == 0 || q.len() != policy.len().saturating_mul(num_actions) {
        return false;
    }
    // Four actions (the grid-worlds'): fixed-size rows, so the inner loop unrolls.
    if num_actions == 4 {
        let rows = q.as_chunks::<4>().0.iter();
        rows.zip(policy).all(|(q_x, &pi)| row_is_greedy(q_x, pi))
    } else {
        let rows = q.chunks_exact(num_actions);
        rows.zip(policy).all(|(q_x, &pi)| row_is_greedy(q_x, pi))
    }
}

/// Whether action `pi` attains the maximum of `q_x` (false out of range).
#[inline(always)]
fn row_is_greedy(q_x: &[f32], pi: u8) -> bool {
    q_x.get(pi as usize)
        .is_some_and(|&v| q_x.iter().all(|&w| w <= v))
}

/// Checks that every action of `policy` is below `a_n`.
pub(crate) fn check_actions(policy: &[u8], a_n: usize) -> Result<(), Error> {
    // The largest action first, without an exit at each entry (vector code on the host), the
    // position only when one is out of range.
    let largest = policy.iter().fold(0u8, |m, &a| m.max(a));
    if (largest as usize) < a_n {
        return Ok(());
    }
    if let Some(at) = policy.iter().position(|&a| a as usize >= a_n) {
        return Err(Error::Index {
            field: Field::Policy,
            at,
            value: policy[at] as usize,
            limit: a_n,
        });
    }
    Ok(())
}
