//! How good a solution is: the Bellman residual of values and the policy error of a policy
//! against a target.

use crate::error::{Error, Field, check_len};
use crate::mdp::{Mdp, Reward, Rows, with_rows};

/// `max_x |V(x) - max_a (r(x,a) + gamma sum_y P_a(x,y) V(y))|`, the Bellman residual of `values`.
pub fn bellman_residual(mdp: &Mdp<'_>, reward: Reward<'_>, values: &[f32]) -> Result<f32, Error> {
    let (s, a_n) = (mdp.num_states(), mdp.num_actions());
    check_len(Field::Reward, reward.values(), reward.kind().len(s, a_n))?;
    check_len(Field::Values, values, s)?;
    let gamma = mdp.gamma();
    let mut residual = 0.0f32;
    if values.is_empty() {
        return Ok(residual);
    }
    with_rows!(mdp.transitions(), |rows| {
        for (x, &v) in values.iter().enumerate() {
            let mut best = f32::NEG_INFINITY;
            for a in 0..a_n {
                let row = x * a_n + a;
                best = best.max(reward.at(x, row) + gamma * rows.expectation(row, values));
            }
            residual = residual.max((v - best).abs());
        }
    });
    Ok(residual)
}

/// The policy error of `policy` against a target (FORMATS.md): the fraction of states whose
/// action is not optimal for the target, `Q*_target(x, a) < V*_target(x) - 1e-6 (1 + |V*|)`
/// (ties in the target count as right). `q_target` is `S x A`, `V*` is its row maximum.
pub fn policy_error(q_target: &[f32], num_actions: usize, policy: &[u8]) -> Result<f32, Error> {
    if num_actions == 0 || num_actions > crate::mdp::MAX_ACTIONS {
        let got = num_actions;
        return Err(Error::Count {
            field: Field::NumActions,
            min: 1,
            max: crate::mdp::MAX_ACTIONS,
            got,
        });
    }
    check_len(Field::Q, q_target, policy.len() * num_actions)?;
    if policy.is_empty() {
        return Err(Error::Count {
            field: Field::Policy,
            min: 1,
            max: crate::mdp::MAX_STATES,
            got: 0,
        });
    }
    let mut wrong = 0usize;
    for (x, (q_x, &a)) in q_target.chunks_exact(num_actions).zip(policy).enumerate() {
        let Some(&q_a) = q_x.get(a as usize) else {
            return Err(Error::Index {
                field: Field::Policy,
                at: x,
                value: a as usize,
                limit: num_actions,
            });
        };
        let v = q_x.iter().copied().fold(f32::NEG_INFINITY, f32::max);
        if q_a < v - 1e-6 * (1.0 + v.abs()) {
            wrong += 1;
        }
    }
    Ok(wrong as f32 / policy.len() as f32)
}
