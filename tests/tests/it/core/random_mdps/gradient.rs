//! The adjoint gradient of the log-likelihood against central finite differences of the
//! log-likelihood, on random small MDPs.

use active_irl_core::{
    Demonstration, Linear, RewardKind, RewardModel, SolveOptions, Tabular, TabularLikelihood,
};
use active_irl_tests::WorkspaceBuffers;
use active_irl_tests::strategies::{RandomCase, config, random_case};
use proptest::prelude::*;
use proptest::test_runner::TestCaseError;

use super::{GAP_MARGIN, core_err, min_gap};

/// The finite-difference step.
const H: f32 = 1e-3;
/// The tight solver settings of the finite-difference evaluations. At `tolerance = 1e-7`
/// the stop rule is below `f32` resolution, so these solves end at the precision floor; a
/// few hundred sweeps suffice for `gamma <= 0.95`, so a cap of 5000 keeps a regression of
/// the limit-cycle detection (see `solvers_stop_with_default_options`) cheap to report.
const TIGHT: SolveOptions = SolveOptions {
    tolerance: 1e-7,
    max_iterations: 5_000,
};
/// The adjoint settings of the gradient: the default tolerance, with the same lower cap.
const ADJOINT: SolveOptions = SolveOptions {
    tolerance: 1e-6,
    max_iterations: 5_000,
};

/// Compares `TabularLikelihood::gradient` with central differences of `TabularLikelihood::log_likelihood`;
/// returns whether the case was checked (`false` when a policy tie or a policy change within
/// the step makes the fixed-policy gradient inapplicable).
///
/// Tolerance: `2e-2 max|grad| + 1e-2 eta n`. The relative part absorbs the `O(h^2)`
/// truncation of the central difference (the log-likelihood is smooth in `Q`, and `Q*` is
/// linear in the reward while the greedy policy is fixed); the absolute part absorbs `f32`
/// noise: `ln L` has `eta n` terms, each moving by the rounding noise of `Q*` differences
/// (about 1e-6 to 1e-5), and that noise is divided by `2h = 2e-3`. Measured against an
/// `f64` reference over 6000 cases (13 000 model evaluations), the core gradient's error
/// stayed below 2e-3 times this tolerance (tabular models), the truncation error below 5e-3
/// times it, and the `f32` finite difference's error below 7.5e-2 times it (median 3e-3):
/// a correct gradient passes with a wide margin.
///
/// A wrong formula misses by far more. Dropping the adjoint term `mu(z) pi*(z, u)` loses the
/// long-run part of `dQ*/dr`, which is `gamma / (1 - gamma)` (1 to 19) times the immediate
/// part; solving the adjoint with `P_pi` instead of `P_pi^T` moves it to the wrong states
/// (the random `P_pi` is neither symmetric nor doubly stochastic); dropping `gamma` from
/// `d = gamma P^T g` scales it by `1 / gamma`; adding `mu(z)` to action 0 instead of
/// `pi*(z)` breaks the state-action gradient. Each of these four mutants of
/// `core/src/gradient.rs` was run against this property in a scratch copy of the workspace
/// and failed within its first few generated cases, by about 1.7 to 45 times the tolerance.
fn check_gradient<M: RewardModel>(
    case: &RandomCase,
    model: M,
    theta: &[f32],
) -> Result<bool, TestCaseError> {
    prop_assert!(case.mdp.worst_sum_error() <= 1e-5);
    let mdp = case.mdp.mdp();
    let (s, a) = (mdp.num_states(), mdp.num_actions());
    let demo = Demonstration::new_checked(&mdp, &case.demo).map_err(core_err)?;
    let problem = TabularLikelihood::new_checked(mdp, model, case.eta)
        .and_then(|p| p.with_options(TIGHT, ADJOINT))
        .map_err(core_err)?;
    let mut buffers = WorkspaceBuffers::new(s, a);
    let mut ws = buffers.view(s, a);
    let mut grad = vec![0.0f32; theta.len()];
    let eval = problem
        .evaluate(theta, &mut ws, &demo, Some(&mut grad))
        .map_err(core_err)?;
    prop_assert!(eval.solve.status.is_converged(), "{:?}", eval.solve);
    prop_assert!(
        eval.adjoint.is_some_and(|r| r.status.is_converged()),
        "{:?}",
        eval.adjoint
    );
    prop_assert!(
        eval.adjoint.is_some(),
        "gradient asked for but no adjoint report"
    );
    prop_assert!(grad.iter().all(|g| g.is_finite()), "{grad:?}");
    if min_gap(ws.q(), a) < GAP_MARGIN {
        return Ok(false);
    }
    let policy = ws.policy().to_vec();

    // Central differences, each from a cold start: solves that take the same path from zero
    // round alike, so their f32 noise largely cancels in the difference (warm starts from
    // one another leave about six times more noise).
    let mut point = theta.to_vec();
    let mut fd = vec![0.0f64; theta.len()];
    for (i, fd_i) in fd.iter_mut().enumerate() {
        let mut ends = [(0.0f64, 0.0f64); 2];
        for (end, sign) in ends.iter_mut().zip([1.0f32, -1.0]) {
            point[i] = theta[i] + sign * H;
            ws.reset();
            let e = problem
                .evaluate(&point, &mut ws, &demo, None)
                .map_err(core_err)?;
            prop_assert!(e.solve.status.is_converged(), "{:?}", e.solve);
            // The gradient holds pi* fixed: it is the derivative only where pi* does not
            // change over the whole step (the set of rewards with a given optimal policy is
            // convex, so equal policies at both ends suffice).
            if ws.policy() != policy.as_slice() {
                return Ok(false);
            }
            *end = (f64::from(point[i]), f64::from(e.log_likelihood));
        }
        point[i] = theta[i];
        *fd_i = (ends[0].1 - ends[1].1) / (ends[0].0 - ends[1].0);
    }
    let max_grad = grad.iter().fold(0.0f64, |m, &g| m.max(f64::from(g).abs()));
    let n = case.demo.len() as f64;
    let tol = 2e-2 * max_grad + 1e-2 * f64::from(case.eta) * n;
    for (i, (&g, &f)) in grad.iter().zip(&fd).enumerate() {
        prop_assert!(
            (f64::from(g) - f).abs() <= tol,
            "d/dtheta[{i}]: gradient {g} vs finite difference {f} (tol {tol})\n\
             gradient {grad:?}\nfinite differences {fd:?}"
        );
    }
    Ok(true)
}

proptest! {
    #![proptest_config(config(96))]

    /// `grad_theta` equals central differences of the log-likelihood for the
    /// state and state-action tabular rewards and a linear model with 2-3 features.
    #[test]
    fn log_likelihood_gradient_matches_finite_differences(case in random_case(2)) {
        let (s, a) = (case.mdp.num_states, case.mdp.num_actions);
        let tabular = Tabular::new(RewardKind::State, s, a);
        let state = check_gradient(&case, tabular, &case.reward_state)?;
        let state_action = check_gradient(
            &case,
            Tabular::new(RewardKind::StateAction, s, a),
            &case.reward_state_action,
        )?;
        let linear = Linear::new_checked(&case.features, s, case.num_features).map_err(core_err)?;
        let linear = check_gradient(&case, linear, &case.theta_linear)?;
        // Count only cases where at least one model was away from policy ties.
        prop_assume!(state || state_action || linear);
    }
}
