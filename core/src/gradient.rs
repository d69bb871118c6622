//! The gradient of the log-likelihood with respect to the reward (paper eqs. 6-8).
//!
//! With the greedy policy `pi*` held fixed and `T = I - gamma P_pi*`,
//! `dQ*(x,a)/dr(z,u) = [x=z][a=u] + gamma sum_y P_a(x,y) T^-1(y,z) pi*(z,u)` (eq. 8).
//! Contracting with `g = dLogLik/dQ*` (eq. 7) gives
//! `dLogLik/dr(z,u) = g(z,u) + mu(z) pi*(z,u)`, where `mu = T^-T d` and
//! `d(y) = gamma sum_{x,a} g(x,a) P_a(x,y)`. We never form `T^-1`: the adjoint `mu` solves
//! `mu = d + gamma P_pi*^T mu` by fixed-point iteration over the sparse transitions,
//! warm-started from the previous `mu`; memory O(S A), time O(nonzeros x iterations).
//! A state reward sums over `u`; a parameterised reward applies the model's
//! vector-Jacobian product.

use crate::error::{Error, Field, check_finite, check_len};
use crate::mdp::{LayoutRows, Mdp, PaddedRows, Rows, SmallValues, with_rows};
use crate::solve::{self, SolveOptions, SolveReport};
use crate::workspace::WorkspaceMut;

/// Solves the adjoint system `mu = d + gamma P_pi^T mu` by fixed-point iteration.
///
/// `mu` holds the warm start on entry and the solution on return; `scratch` has length `S`.
/// Stops when the remaining relative error bound `gamma / (1 - gamma) |mu_k+1 - mu_k|_1 /
/// |mu_k+1|_1` falls below `options.tolerance`.
pub fn solve_adjoint(
    mdp: &Mdp<'_>,
    policy: &[u8],
    d: &[f32],
    mu: &mut [f32],
    scratch: &mut [f32],
    options: SolveOptions,
) -> Result<SolveReport, Error> {
    options.check()?;
    let (s, a_n) = (mdp.num_states(), mdp.num_actions());
    check_len(Field::Policy, policy, s)?;
    check_len(Field::Buffer, d, s)?;
    check_len(Field::Values, mu, s)?;
    check_len(Field::Buffer, scratch, s)?;
    check_finite(Field::Buffer, d)?;
    check_finite(Field::Values, mu)?;
    solve::check_actions(policy, a_n)?;
    Ok(adjoint_iterations(mdp, policy, d, mu, scratch, options))
}

fn adjoint_iterations(
    mdp: &Mdp<'_>,
    policy: &[u8],
    d: &[f32],
    mu: &mut [f32],
    scratch: &mut [f32],
    options: SolveOptions,
) -> SolveReport {
    let gamma = mdp.gamma();
    let t = mdp.transitions();
    let a_n = t.num_actions();
    let ratio = solve::certificate_factor(gamma);
    // The l1 size of the constant term, part of the scale of the rounding floor.
    let d_size: f32 = d.iter().map(|v| v.abs()).sum();
    let subnormal_steps = mu.len() as f32 * f32::MIN_POSITIVE;
    let mut iterations = 0;
    let mut stagnation = solve::Stagnation::new();
    // The padded layout of a small MDP scatters into a fixed array that a next state's low
    // byte indexes ([`SmallValues`]: no bounds check per pair).
    // (Held in place, not moved into a tuple: one copy in the frame.)
    let mut small_values = const { SmallValues::empty() };
    let small = match t.layout_rows() {
        LayoutRows::Padded(_) => small_values.fill(d).then_some(&small_values),
        _ => None,
    };
    loop {
        let (mut change, mut size) = (0.0f32, 0.0f32);
        if let (Some(next_mu), LayoutRows::Padded(rows)) = (small, t.layout_rows()) {
            next_mu.reload(d);
            padded_scatter(rows, a_n, policy, mu, gamma, next_mu);
            for (old, new) in mu.iter_mut().zip(next_mu.cells()) {
                let new = new.get();
                change += (new - *old).abs();
                size += new.abs();
                *old = new;
            }
        } else {
            // Equal lengths (checked): a copy without a length assertion.
            crate::error::copy_checked(scratch, d);
            with_rows!(t, |rows| {
                for (x, (&pi, &mu_x)) in policy.iter().zip(mu.iter()).enumerate() {
                    rows.scatter(x * a_n + pi as usize, gamma * mu_x, scratch);
                }
            });
            for (old, &new) in mu.iter_mut().zip(scratch.iter()) {
                change += (new - *old).abs();
                size += new.abs();
                *old = new;
            }
        }
        iterations += 1;
        let stalled = stagnation.stalled(change);
        // The rounding of a sweep is a few ulps of its terms (`|mu|_1 + |d|_1`), and at least
        // one subnormal step, `eps * f32::MIN_POSITIVE`, per entry (below the normal range the
        // rounding is absolute: a tiny `d` cycles in subnormal steps).
        let scale = size + d_size + subnormal_steps;
        // A stalled iteration sits in an `f32` limit cycle: with a rounding `r_k` per sweep,
        // consecutive iterates differ by `delta_{k+1} = gamma P_pi^T delta_k + r_k - r_{k-1}`,
        // so the change of a cycle can reach `2 |r| / (1 - gamma)`, not only `2 |r|` (a
        // permutation `P_pi`, such as a two-state cycle, keeps it there): the stalled floor
        // allows that factor.
        let floor = change <= 8.0 * f32::EPSILON * size
            || solve::at_precision_floor(change, scale, false)
            || (stalled && change <= solve::FLOOR_ULPS * f32::EPSILON * (1.0 + ratio) * scale);
        let status = solve::stop_status(
            ratio * change <= options.tolerance * size,
            floor,
            iterations,
            options.max_iterations,
        );
        if let Some(status) = status {
            return SolveReport {
                status,
                iterations,
                residual: change,
                error_bound: ratio * change,
            };
        }
    }
}

/// `out += gamma P_pi^T mu` over the padded layout, state by state, in the same order as the
/// CSR scatter (so both layouts give the same sums).
#[inline(always)]
fn padded_scatter(
    rows: PaddedRows<'_>,
    a_n: usize,
    policy: &[u8],
    mu: &[f32],
    gamma: f32,
    out: &SmallValues,
) {
    if a_n == 0 {
        return;
    }
    let states = rows.next.chunks_exact(a_n).zip(rows.prob.chunks_exact(a_n));
    for (((next, prob), &pi), &mu_x) in states.zip(policy).zip(mu) {
        let (Some(n), Some(p)) = (next.get(pi as usize), prob.get(pi as usize)) else {
            return;
        };
        let w = gamma * mu_x;
        for (&y, &p) in n.iter().zip(p) {
            out.add(y, w * p);
        }
    }
}

/// The reward gradient of eq. 8 at the workspace's solution, given `g = dLogLik/dQ*` in
/// `ws.grad_state_action`: solves the adjoint `mu = T^-T d`, `d = gamma P^T g` (warm-started
/// from `ws.adjoint`), and leaves `dLogLik/dr(z,u) = g(z,u) + mu(z) [u = pi*(z)]` in
/// `ws.grad_state_action`. The inputs were checked by the caller.
pub(crate) fn reward_gradient(
    mdp: &Mdp<'_>,
    ws: &mut WorkspaceMut<'_>,
    options: SolveOptions,
) -> SolveReport {
    let a_n = mdp.num_actions();
    let gamma = mdp.gamma();
    // d = gamma P^T g, into the values scratch (free between solves).
    let d = &mut *ws.values_scratch;
    d.fill(0.0);
    let g = &*ws.grad_state_action;
    with_rows!(mdp.transitions(), |rows| {
        for (row, &g_row) in g.iter().enumerate() {
            let w = gamma * g_row;
            if w != 0.0 {
                rows.scatter(row, w, d);
            }
        }
    });
    // mu = T^-T d, warm-started.
    let report = adjoint_iterations(mdp, ws.policy, d, ws.adjoint, ws.adjoint_scratch, options);
    // eq. 8: dLogLik/dr(z,u) = g(z,u) + mu(z) [u = pi*(z)].
    for (z, (&mu_z, &pi)) in ws.adjoint.iter().zip(ws.policy.iter()).enumerate() {
        // In range (a checked policy); `get_mut` has no panic path.
        if let Some(g) = ws.grad_state_action.get_mut(z * a_n + pi as usize) {
            *g += mu_z;
        }
    }
    report
}

/// `sum_u grad_state_action(z, u)`: the gradient with respect to a state reward.
pub fn state_gradient(
    grad_state_action: &[f32],
    num_actions: usize,
    out: &mut [f32],
) -> Result<(), Error> {
    if num_actions == 0 {
        return Err(Error::Count {
            field: Field::NumActions,
            min: 1,
            max: crate::mdp::MAX_ACTIONS,
            got: 0,
        });
    }
    check_len(
        Field::Buffer,
        grad_state_action,
        out.len().saturating_mul(num_actions),
    )?;
    for (o, row) in out
        .iter_mut()
        .zip(grad_state_action.chunks_exact(num_actions))
    {
        *o = row.iter().sum();
    }
    Ok(())
}
