//! Property tests of the core on random small MDPs: the adjoint gradient against central
//! finite differences, the value-iteration stop rule, the monotone MAP ascent inside its box
//! and the Boltzmann normalisation at extreme confidence.
//!
//! Every MDP has 2-6 states, 1-4 actions and 1-3 next states per state-action with positive
//! probabilities normalised in `f32` (checked to sum to one within 1e-5), `gamma` in
//! `[0.5, 0.95]`; rewards and features are in `[-1, 1]`, demonstrations have 1-8 pairs and
//! `eta` is in `[0.5, 5]` (the strategies of `active_irl_tests::strategies`).

use active_irl_core::map::MapIterate;
use active_irl_core::map::{MapBuffers, pairs_len};
use active_irl_core::solve::{self, SolveStatus};
use active_irl_core::{
    BoltzmannPolicy, BoxPrior, Demonstration, GaussianBumps, Likelihood, Linear, LogPosterior,
    MapOptions, MapState, MapStatus, Mdp, Pair, Prior, Quadratic, Reward, RewardKind, RewardModel,
    SolveOptions, Tabular, TabularLikelihood, Transitions,
};
use active_irl_tests::WorkspaceBuffers;
use active_irl_tests::strategies::{RandomCase, RandomMdp, config, jitter, q_entry, random_case};
use proptest::prelude::*;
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

fn max_abs(v: &[f32]) -> f32 {
    v.iter().fold(0.0f32, |m, x| m.max(x.abs()))
}

fn core_err(e: active_irl_core::Error) -> TestCaseError {
    TestCaseError::fail(format!("core error: {e}"))
}

/// The finite-difference step.
const H: f32 = 1e-3;
/// Skip cases where some state's best and second-best `Q*` are closer than this.
const GAP_MARGIN: f32 = 1e-2;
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

/// The value-iteration checks of property 2, for one reward.
fn check_solve(mdp: &Mdp<'_>, reward: Reward<'_>, eps: f32) -> Result<(), TestCaseError> {
    let (s, a) = (mdp.num_states(), mdp.num_actions());
    let options = SolveOptions {
        tolerance: eps,
        max_iterations: 100_000,
    };
    let (mut v, mut q) = (vec![0.0f32; s], vec![0.0f32; s * a]);
    let report = solve::value_iteration(mdp, reward, &mut v, &mut q, options).map_err(core_err)?;
    prop_assert!(report.status.is_converged(), "{report:?}");
    // With a threshold well above the f32 floor, the stop rule itself must be what ended it.
    let threshold = solve::stop_threshold(eps, mdp.gamma());
    if threshold > 1e3 * f32::EPSILON * max_abs(&v).max(1.0) {
        prop_assert_eq!(report.status, SolveStatus::Converged, "{:?}", report);
    }
    let floor = 1e-5 * max_abs(&v).max(1.0);
    let residual = solve::bellman_residual(mdp, reward, &v).map_err(core_err)?;
    prop_assert!(
        residual <= eps + floor,
        "bellman residual {residual} > eps {eps} + {floor} ({report:?})"
    );

    // Warm start from the solution: done within a couple of sweeps.
    let v_star = v.clone();
    let again = solve::value_iteration(mdp, reward, &mut v, &mut q, options).map_err(core_err)?;
    prop_assert!(again.status.is_converged(), "{again:?}");
    // Once the stop rule held, the first sweep's change is at most `gamma` times the last
    // one, so one sweep (two with rounding) suffices when the threshold is well above the
    // f32 noise of the values (`4 eps max|V|`, the core's precision floor). Near that noise
    // the iterate wanders by a few ulps and may need a few more sweeps.
    let noise = 4.0 * f32::EPSILON * max_abs(&v).max(1.0);
    let sweeps = if threshold >= 16.0 * noise { 2 } else { 20 };
    prop_assert!(
        again.iterations <= sweeps,
        "warm start took {again:?} after {report:?}"
    );
    for (x, (&w, &u)) in v.iter().zip(&v_star).enumerate() {
        prop_assert!((w - u).abs() <= eps + floor, "V[{x}] moved: {u} -> {w}");
    }

    // The greedy policy evaluated on its own gives the same values. `q` is the backup of
    // the second-to-last iterate, within `eps` of `Q*`, so when every gap exceeds `2 eps` the
    // greedy policy is optimal and `V^pi = V*`; otherwise it may lose up to
    // `2 gamma eps / (1 - gamma)` (the standard greedy-policy bound), never gain.
    let mut policy = vec![0u8; s];
    solve::greedy_policy(&q, a, &mut policy).map_err(core_err)?;
    prop_assert!(solve::is_greedy(&q, a, &policy));
    let mut v_pi = vec![0.0f32; s];
    let report =
        solve::evaluate_policy(mdp, reward, &policy, &mut v_pi, options).map_err(core_err)?;
    prop_assert!(report.status.is_converged(), "{report:?}");
    let gamma = mdp.gamma();
    let loss = if min_gap(&q, a) > 2.0 * eps {
        0.0
    } else {
        2.0 * gamma * eps / (1.0 - gamma)
    };
    for (x, (&p, &o)) in v_pi.iter().zip(&v_star).enumerate() {
        prop_assert!(
            p <= o + eps + floor && p >= o - loss - eps - floor,
            "V^pi[{x}] = {p} vs V*[{x}] = {o} (eps {eps}, loss bound {loss})"
        );
    }
    Ok(())
}

/// Runs the MAP ascent and checks property 3.
fn check_map<M: RewardModel>(
    case: &RandomCase,
    model: M,
    prior: BoxPrior<'_>,
    start: &[f32],
) -> Result<(), TestCaseError> {
    let mdp = case.mdp.mdp();
    let (s, a) = (mdp.num_states(), mdp.num_actions());
    let demo = Demonstration::new_checked(&mdp, &case.demo).map_err(core_err)?;
    let problem = TabularLikelihood::new_checked(mdp, model, case.eta).map_err(core_err)?;
    let p = start.len();
    let (mut buffers, mut spare) = (WorkspaceBuffers::new(s, a), WorkspaceBuffers::new(s, a));
    let (mut ws, mut spare) = (buffers.view(s, a), spare.view(s, a));
    let (mut theta, mut grad, mut trial) = (start.to_vec(), vec![0.0f32; p], vec![0.0f32; p]);
    let options = MapOptions {
        max_iterations: 60,
        ..MapOptions::DEFAULT
    };
    let mut pairs = vec![0.0f32; pairs_len(p, options.memory as usize)];
    let posterior = LogPosterior::new_checked(&problem, &prior, demo).map_err(core_err)?;
    let buffers = MapBuffers {
        solution: &mut ws,
        spare: &mut spare,
        theta: &mut theta,
        grad: &mut grad,
        trial: &mut trial,
        pairs: &mut pairs,
    };
    let mut state = MapState::new_checked(posterior, options, buffers).map_err(core_err)?;
    let start_ll = state.log_likelihood();
    prop_assert!(start_ll.is_finite());
    prop_assert!(
        prior.contains(state.theta()),
        "start not projected: {:?}",
        state.theta()
    );
    // The projected gradient at the start, relative to each side: the first-order gain
    // that an ascent must collect unless the start is already stationary.
    let start_theta = state.theta().to_vec();
    let start_pg = projected_gradient(&prior, &start_theta, state.gradient());
    let start_gap = value_gap(&case.mdp, state.solution().q());
    let mut seen: Vec<(f32, MapStatus)> = Vec::new();
    let status = state
        .run(&mut |it: &MapIterate| seen.push((it.log_likelihood, it.status)))
        .map_err(core_err)?;
    prop_assert_ne!(status, MapStatus::Running);
    prop_assert_eq!(status, state.status());
    let mut last = start_ll;
    for (k, &(ll, _)) in seen.iter().enumerate() {
        prop_assert!(
            ll >= last,
            "iterate {k}: loglik fell {last} -> {ll} ({seen:?})"
        );
        last = ll;
    }
    let final_ll = state.log_likelihood();
    prop_assert!(final_ll >= start_ll, "{start_ll} -> {final_ll}");
    prop_assert_eq!(final_ll, last);
    // Ascending means moving: from a start that is clearly not stationary, the MAP must take
    // a step that gains (a MAP that never moves, or that steps down the gradient and so has
    // every trial rejected, passes the monotonicity checks above vacuously). Clearly: a
    // projected gradient of a hundred times the MAP's tolerance, so that the gain of a step
    // is above the `f32` resolution of the log-likelihood (just above the tolerance, a step's
    // gain can round to nothing: found by this property at 2.7e-4, every trial rejected).
    // The gradient holds the greedy policy fixed, so at a tie of two actions that lead to
    // different places (a box bound can make two states' rewards, and so their values, equal)
    // it is a one-sided gradient that a step across the kink need not follow: every trial can
    // lose (found by this property: all three state rewards at the upper bound, every trial
    // rejected). Such starts are skipped, as `GAP_MARGIN` does for the finite differences.
    if start_pg > 100.0 * f64::from(options.gradient_tolerance) && start_gap > GAP_MARGIN {
        prop_assert!(
            state.iterations() >= 1 && final_ll > start_ll,
            "the MAP did not move from a non-stationary start (projected gradient {start_pg}): \
             {status:?} after {} steps, loglik {start_ll} -> {final_ll}",
            state.iterations()
        );
    }
    // A `Converged` status is a certificate: the projected gradient of the MAP's own gradient
    // is within the tolerance, exactly.
    let converged = status == MapStatus::Converged;
    for (i, &t) in state.theta().iter().enumerate() {
        let (lo, hi) = prior.bounds(i);
        prop_assert!(lo <= t && t <= hi, "theta[{i}] = {t} outside [{lo}, {hi}]");
    }
    // The workspace matches the final theta, and so does re-evaluating it from a cold start,
    // up to f32 solver noise.
    let noise = 1e-4 * (1.0 + final_ll.abs()) * case.eta;
    let in_workspace = problem
        .log_likelihood(state.solution(), &demo)
        .map_err(core_err)?;
    prop_assert!(
        (in_workspace - final_ll).abs() <= noise,
        "MAP loglik {final_ll} vs its workspace's {in_workspace}"
    );
    let final_theta = state.theta().to_vec();
    let mut fresh = WorkspaceBuffers::new(s, a);
    let mut ws = fresh.view(s, a);
    let mut fresh_grad = vec![0.0f32; p];
    let again = problem
        .evaluate(&final_theta, &mut ws, &demo, Some(&mut fresh_grad))
        .map_err(core_err)?;
    prop_assert!(
        (again.log_likelihood - final_ll).abs() <= noise,
        "MAP loglik {final_ll} vs re-evaluated {}",
        again.log_likelihood
    );
    // The gradient holds the greedy policy fixed, so it is discontinuous where two actions
    // tie: a cold solve at the final theta can break a near-tie the other way than the MAP's
    // warm one did, and then its gradient is another one-sided gradient. The certificate is
    // checked where the two solves agree on the policy.
    let same_policy = state.solution().policy() == ws.policy();
    if converged {
        let own = projected_gradient(&prior, &final_theta, state.gradient());
        prop_assert!(
            own <= f64::from(options.gradient_tolerance),
            "Converged with its own projected gradient at {own} ({:?})",
            state.gradient()
        );
    }
    // And that gradient is the gradient: a fresh solve's, where the two solves agree on the
    // policy, up to what their accuracy allows. Two solves of the same reward differ in `Q`
    // by up to their error bounds (about 1e-5 of `|Q|` at the default tolerance, more where
    // `f32` stalls a slow contraction); the Boltzmann gradient `eta (n_a - n p_a)` moves by
    // at most `eta^2 n dQ / 2` per unit of `dQ` in the gaps, and the adjoint multiplies by up
    // to `1 / (1 - gamma)` (found by this property: a fresh solve 2e-5 away in `Q` gave 2.6e-4
    // where the MAP's own gradient certified 1e-4).
    if converged && same_policy {
        let gamma = f64::from(case.mdp.gamma);
        let eta = f64::from(case.eta);
        let q_gap = 2.0 * f64::from(again.solve.error_bound).max(1e-6);
        let noise = eta * eta * case.demo.len() as f64 * q_gap / (1.0 - gamma);
        let pg = projected_gradient(&prior, &final_theta, &fresh_grad);
        prop_assert!(
            pg <= 2.0 * f64::from(options.gradient_tolerance) + noise,
            "Converged with a projected gradient of {pg} (solver noise {noise}) at \
             {final_theta:?} ({fresh_grad:?})"
        );
    }
    Ok(())
}

/// The smallest margin, over the states, by which the best action's `Q` beats every action
/// whose transition row differs from the best one's (actions with the same row tie for every
/// reward, and their tie makes no kink).
fn value_gap(mdp: &RandomMdp, q: &[f32]) -> f32 {
    let a = mdp.num_actions;
    let row = |i: usize| {
        let start = if i == 0 {
            0
        } else {
            mdp.run_end[i - 1] as usize
        };
        let end = mdp.run_end[i] as usize;
        (&mdp.next[start..end], &mdp.prob[start..end])
    };
    (0..mdp.num_states)
        .map(|x| {
            let q_x = &q[x * a..(x + 1) * a];
            let best = solve_argmax(q_x);
            (0..a)
                .filter(|&b| row(x * a + b) != row(x * a + best))
                .map(|b| q_x[best] - q_x[b])
                .fold(f32::INFINITY, f32::min)
        })
        .fold(f32::INFINITY, f32::min)
}

/// `max_i |P_B(theta + g) - theta|_i / (hi_i - lo_i)`: the projected gradient relative to
/// each side of the box (0 at a first-order optimum).
fn projected_gradient(prior: &BoxPrior<'_>, theta: &[f32], g: &[f32]) -> f64 {
    theta
        .iter()
        .zip(g)
        .enumerate()
        .map(|(i, (&t, &g))| {
            let (lo, hi) = prior.bounds(i);
            let moved = f64::from((t + g).clamp(lo, hi) - t).abs();
            let side = f64::from(hi - lo);
            if side > 0.0 { moved / side } else { 0.0 }
        })
        .fold(0.0, f64::max)
}

proptest! {
    #![proptest_config(config(96))]

    /// Property 1: `grad_theta` equals central differences of the log-likelihood for the
    /// state and state-action tabular rewards and a linear model with 2-3 features.
    #[test]
    fn gradient_matches_finite_differences(case in random_case(2)) {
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

    /// Property 2: the value-iteration solution meets its tolerance, warm starts converge at
    /// once and the greedy policy's own values agree.
    #[test]
    fn value_iteration_meets_its_tolerance(
        case in random_case(1),
        log_eps in -5.0f32..=-2.0,
    ) {
        prop_assert!(case.mdp.worst_sum_error() <= 1e-5);
        let eps = 10f32.powf(log_eps);
        let mdp = case.mdp.mdp();
        check_solve(&mdp, Reward::state(&mdp, &case.reward_state).map_err(core_err)?, eps)?;
        check_solve(
            &mdp,
            Reward::state_action(&mdp, &case.reward_state_action).map_err(core_err)?,
            eps,
        )?;
    }

    /// Property 3 with the uniform box and a state reward.
    #[test]
    fn map_ascends_inside_a_uniform_box(
        case in random_case(1),
        lo in -2.0f32..=-0.25,
        hi in 0.25f32..=2.0,
        start in jitter(6),
    ) {
        let (s, a) = (case.mdp.num_states, case.mdp.num_actions);
        let prior = BoxPrior::uniform(lo, hi).map_err(core_err)?;
        check_map(&case, Tabular::new(RewardKind::State, s, a), prior, &start[..s])?;
    }

    /// Property 3 with per-parameter bounds, on a state-action reward and a linear model.
    #[test]
    fn map_ascends_inside_a_per_parameter_box(
        case in random_case(1),
        bounds in prop::collection::vec((-2.0f32..=0.0, 0.0f32..=2.0), 24),
        start in jitter(24),
    ) {
        let (s, a) = (case.mdp.num_states, case.mdp.num_actions);
        let (lo, hi): (Vec<f32>, Vec<f32>) = bounds.iter().copied().unzip();
        let p = s * a;
        let prior = BoxPrior::per_parameter(&lo[..p], &hi[..p]).map_err(core_err)?;
        check_map(&case, Tabular::new(RewardKind::StateAction, s, a), prior, &start[..p])?;
        let k = case.num_features;
        let prior = BoxPrior::per_parameter(&lo[..k], &hi[..k]).map_err(core_err)?;
        let linear = Linear::new_checked(&case.features, s, k).map_err(core_err)?;
        check_map(&case, linear, prior, &start[..k])?;
    }
}

proptest! {
    #![proptest_config(config(128))]

    /// Property 4: Boltzmann probabilities sum to one per state and stay finite for
    /// `eta = 500` (and random `eta` up to 500) with `|Q| <= 1000`.
    #[test]
    fn boltzmann_rows_sum_to_one_at_extreme_confidence(
        (s, a, q) in (1usize..=6, 1usize..=6)
            .prop_flat_map(|(s, a)| (Just(s), Just(a), prop::collection::vec(q_entry(), s * a))),
        other_eta in 0.0f32..=500.0,
        demo in prop::collection::vec((any::<u16>(), any::<u8>()), 0..=8),
    ) {
        for eta in [500.0f32, other_eta] {
            let pi = BoltzmannPolicy::new_checked(&q, a, eta).map_err(core_err)?;
            prop_assert_eq!(pi.num_states(), s);
            let mut probs = vec![0.0f32; s * a];
            let mut logs = vec![0.0f32; s * a];
            pi.write_probs(&mut probs).map_err(core_err)?;
            pi.write_log_probs(&mut logs).map_err(core_err)?;
            let mut row = vec![0.0f32; a];
            for x in 0..s {
                let p_x = &probs[x * a..(x + 1) * a];
                let sum: f32 = p_x.iter().sum();
                prop_assert!((sum - 1.0).abs() <= 1e-5, "eta {eta}, state {x}: sum {sum}, {p_x:?}");
                prop_assert!(p_x.iter().all(|p| p.is_finite() && (0.0..=1.0 + 1e-6).contains(p)));
                // The best action is at least as likely as the uniform share.
                let best = solve_argmax(&q[x * a..(x + 1) * a]);
                prop_assert!(p_x[best] >= 1.0 / a as f32 - 1e-6);
                pi.write_state_probs(x, &mut row).map_err(core_err)?;
                prop_assert_eq!(row.as_slice(), p_x);
                for b in 0..a {
                    let l = pi.log_prob(x, b).expect("in range");
                    prop_assert!(l.is_finite() && l <= 1e-6, "log L({x},{b}) = {l}");
                    prop_assert_eq!(l, logs[x * a + b]);
                }
            }
            prop_assert!(logs.iter().all(|l| l.is_finite()));
            // The likelihood of a demonstration and its Q gradient are finite, and each
            // demonstrated state's gradient row sums to zero (softmax).
            let pairs: Vec<Pair> = demo
                .iter()
                .map(|&(x, b)| Pair { state: x % s as u16, action: b % a as u8 })
                .collect();
            let run_end: Vec<u32> = (1..=(s * a) as u32).collect();
            let next = vec![0u16; s * a];
            let prob = vec![1.0f32; s * a];
            let t = Transitions::new_checked(s, a, &run_end, &next, &prob).map_err(core_err)?;
            let mdp = Mdp::new_checked(t, 0.5).map_err(core_err)?;
            let demo = Demonstration::new_checked(&mdp, &pairs).map_err(core_err)?;
            let ll = pi.log_likelihood(&demo).map_err(core_err)?;
            prop_assert!(ll.is_finite() && ll <= 1e-5 * pairs.len() as f32, "loglik {ll}");
            let mut g = vec![0.0f32; s * a];
            pi.dloglik_dq(&demo, &mut g).map_err(core_err)?;
            prop_assert!(g.iter().all(|v| v.is_finite()));
            for x in 0..s {
                let sum: f32 = g[x * a..(x + 1) * a].iter().sum();
                let count = pairs.iter().filter(|p| p.state as usize == x).count() as f32;
                prop_assert!(sum.abs() <= 1e-5 * eta.max(1.0) * count.max(1.0) * a as f32,
                    "state {x}: dL/dQ row sums to {sum}");
            }
        }
    }
}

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

/// A 5-state, 4-action MDP (`gamma = 0.9157869`) on which warm-started value iteration fell
/// into a period-2 `f32` limit cycle (before the stagnation-aware stop rule).
const CYCLE_RUN_END: [u32; 20] = [
    1, 4, 6, 7, 10, 12, 14, 17, 18, 19, 20, 22, 24, 26, 27, 28, 29, 32, 33, 36,
];
const CYCLE_NEXT: [u16; 36] = [
    2, 3, 3, 0, 3, 0, 3, 4, 2, 4, 2, 3, 4, 3, 1, 4, 0, 4, 3, 0, 4, 3, 1, 3, 0, 2, 0, 3, 1, 3, 0, 4,
    2, 3, 0, 3,
];
const CYCLE_PROB: [f32; 36] = [
    1.0,
    0.21678233,
    0.513307,
    0.2699107,
    0.41000098,
    0.589999,
    1.0,
    0.36284703,
    0.11328124,
    0.5238717,
    0.34262165,
    0.6573783,
    0.87534547,
    0.12465453,
    0.51737064,
    0.44181597,
    0.040813386,
    1.0,
    1.0,
    1.0,
    0.5064179,
    0.49358213,
    0.5788108,
    0.4211892,
    0.6028314,
    0.39716858,
    1.0,
    1.0,
    1.0,
    0.22073682,
    0.39281335,
    0.38644984,
    1.0,
    0.14315951,
    0.70480055,
    0.15203995,
];

/// Regression of a core bug found by `gradient_matches_finite_differences` (when its FD
/// solves warm-started one another), fixed by the stagnation-aware stop rule: value
/// iteration with `SolveOptions::DEFAULT`, warm-started 2e-3 away from the solution,
/// alternated between two `f32` vectors 9 ulps apart; the residual stayed at 4.29e-6, above
/// both the stop threshold (4.6e-7) and the precision floor `4 eps max|V|` (2.8e-6), so it
/// ran all 100000 sweeps and reported `IterationLimit`.
#[test]
fn value_iteration_regression_limit_cycle() {
    let t = Transitions::new_checked(5, 4, &CYCLE_RUN_END, &CYCLE_NEXT, &CYCLE_PROB).unwrap();
    let mdp = Mdp::new_checked(t, 0.9157869).unwrap();
    let r = [
        0.60434866f32,
        -0.30283612,
        0.37269786,
        -0.66334724,
        -0.44981018,
    ];
    let reward = Reward::state(&mdp, &r).unwrap();
    let mut v = vec![5.8603334f32, 4.3315034, 5.741199, 4.7054377, 4.8073435];
    let mut q = vec![0.0f32; 20];
    let report =
        solve::value_iteration(&mdp, reward, &mut v, &mut q, SolveOptions::DEFAULT).unwrap();
    assert!(report.status.is_converged(), "{report:?}, V = {v:?}");
    assert!(report.iterations < 1000, "{report:?}");
}

/// Regression of a core bug found by `gradient_matches_finite_differences`, fixed by the
/// stagnation-aware stop rule: the adjoint solve of
/// `TabularLikelihood::gradient` with the default options (tolerance 1e-6) on this 3-state, 4-action
/// MDP (`gamma = 0.944556`, where `P_pi*` is bipartite: state 0 <-> states 1, 2) alternated
/// between `mu = [-1.6350858, 0.33385786, 1.3012183]` and `[-1.6350887, 0.33385998,
/// 1.301219]`; the L1 change stayed at 5.69e-6, above the stop rule (1.9e-7) and the precision
/// floor `8 eps |mu|_1` (3.1e-6), so it ran all 100000 iterations and reported
/// `IterationLimit` (with a gradient accurate to a few ulps).
#[test]
fn adjoint_regression_limit_cycle() {
    let run_end = [1u32, 2, 3, 6, 9, 10, 13, 16, 19, 21, 22, 23];
    let next = [
        0u16, 0, 0, 1, 1, 2, 0, 1, 2, 0, 2, 1, 0, 0, 1, 2, 0, 0, 0, 1, 1, 0, 0,
    ];
    let prob = [
        1.0f32, 1.0, 1.0, 0.5567137, 0.21350859, 0.22977771, 0.6129646, 0.10783197, 0.27920347,
        1.0, 0.37016878, 0.3395662, 0.290265, 0.72349113, 0.17447795, 0.10203092, 0.39732382,
        0.22310743, 0.37956873, 0.4571454, 0.5428546, 1.0, 1.0,
    ];
    let t = Transitions::new_checked(3, 4, &run_end, &next, &prob).unwrap();
    let mdp = Mdp::new_checked(t, 0.944556).unwrap();
    let pairs = [Pair {
        state: 1,
        action: 2,
    }];
    let demo = Demonstration::new_checked(&mdp, &pairs).unwrap();
    let model = Tabular::new(RewardKind::StateAction, 3, 4);
    let problem = TabularLikelihood::new_checked(mdp, model, 4.868861).unwrap();
    let theta = [
        -0.94553816f32,
        0.0,
        0.0,
        0.9598675,
        0.0,
        0.8548399,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
        0.8744954,
    ];
    let mut buffers = WorkspaceBuffers::new(3, 4);
    let mut ws = buffers.view(3, 4);
    let mut grad = [0.0f32; 12];
    let eval = problem
        .evaluate(&theta, &mut ws, &demo, Some(&mut grad))
        .unwrap();
    let adjoint = eval.adjoint.unwrap();
    assert!(
        adjoint.status.is_converged(),
        "{adjoint:?}, mu = {:?}",
        ws.adjoint()
    );
    assert!(adjoint.iterations < 1000, "{adjoint:?}");
}

/// Regression of a core bug found by `solvers_stop_with_default_options` (about one case in
/// 60,000, where the demonstrated actions are so clearly optimal that `dLogLik/dQ` is
/// subnormal): below `f32`'s normal range the rounding is absolute, one subnormal step
/// `2^-149`, so a relative floor `eps |mu|_1` is less than one step and a tiny `d` cycled
/// between subnormal iterates for all 100000 iterations (`IterationLimit`, residual 8e-45).
#[test]
fn adjoint_regression_subnormal_cycle() {
    let t = Transitions::new_checked(2, 2, &[1, 2, 3, 4], &[1, 0, 0, 0], &[1.0; 4]).unwrap();
    let mdp = Mdp::new_checked(t, 0.9).unwrap();
    let options = SolveOptions {
        tolerance: 1e-6,
        max_iterations: 100_000,
    };
    // Each of these cycled; the policy (0 -> 1 -> 0) makes `P_pi` a permutation.
    for d in [
        [-5.6e-44f32, 5e-44],
        [-5.6e-44, 5.2e-44],
        [-5.5e-44, 4.9e-44],
    ] {
        let (mut mu, mut scratch) = ([0.0f32; 2], [0.0f32; 2]);
        let report = active_irl_core::gradient::solve_adjoint(
            &mdp,
            &[0, 0],
            &d,
            &mut mu,
            &mut scratch,
            options,
        )
        .unwrap();
        assert!(
            report.status.is_converged(),
            "d = {d:?}: {report:?}, mu = {mu:?}"
        );
        assert!(report.iterations < 1000, "d = {d:?}: {report:?}");
        // The answer is still the fixed point to a few subnormal steps.
        for x in 0..2 {
            let fixed = d[x] + 0.9 * mu[1 - x];
            assert!(
                (mu[x] - fixed).abs() <= 8e-45 * 8.0,
                "d = {d:?}: mu = {mu:?}"
            );
        }
    }
}

/// Regression of a core bug found by `solvers_stop_with_default_options` (about one case in
/// 4,000): on this 2-state MDP of deterministic moves (`gamma = 0.9495531`; the greedy policy
/// a two-state cycle, so `P_pi` is a permutation), the adjoint solve's L1 change sat in a
/// limit cycle at 1.67e-6, above `8 eps (|mu|_1 + |d|_1)`, so it ran all 100000 iterations
/// and reported `IterationLimit`. A cycle's change can reach `1 / (1 - gamma)` times the
/// rounding of one sweep; the stalled floor now allows that factor.
#[test]
fn adjoint_regression_two_state_cycle() {
    let t = Transitions::new_checked(2, 2, &[1, 2, 3, 4], &[1, 0, 0, 0], &[1.0; 4]).unwrap();
    let mdp = Mdp::new_checked(t, 0.9495531).unwrap();
    let pairs = [(0, 0), (1, 0), (0, 0)].map(|(state, action)| Pair { state, action });
    let demo = Demonstration::new_checked(&mdp, &pairs).unwrap();
    let model = Tabular::new(RewardKind::StateAction, 2, 2);
    let problem = TabularLikelihood::new_checked(mdp, model, 4.140669).unwrap();
    let start = [-0.212831f32, -0.53585964, 0.0, 0.4684306];
    let step = [0.0033078385f32, 0.0036985043, -0.009032719, 0.0041588345];
    let mut buffers = WorkspaceBuffers::new(2, 2);
    let mut ws = buffers.view(2, 2);
    let mut grad = [0.0f32; 4];
    // As the property ran it: a cold evaluation, then a warm one a step away.
    let mut theta = start;
    for round in 0..2 {
        let eval = problem
            .evaluate(&theta, &mut ws, &demo, Some(&mut grad))
            .unwrap();
        let adjoint = eval.adjoint.unwrap();
        assert!(
            adjoint.status.is_converged(),
            "round {round}: {adjoint:?}, mu = {:?}",
            ws.adjoint()
        );
        assert!(adjoint.iterations < 1000, "round {round}: {adjoint:?}");
        for (t, d) in theta.iter_mut().zip(step) {
            *t += d;
        }
    }
}

proptest! {
    #![proptest_config(config(256))]

    /// Both solvers of an evaluation end at their stop rule or the `f32` precision floor with
    /// the default options, from a cold start and from the warm start of a nearby reward
    /// (as in MAP). Failed, before the stagnation-aware stop rule, on `f32` limit cycles such
    /// as the two regressions above.
    #[test]
    fn solvers_stop_with_default_options(
        case in random_case(2),
        step in prop::collection::vec(-1e-2f32..=1e-2, 24),
    ) {
        let mdp = case.mdp.mdp();
        let (s, a) = (mdp.num_states(), mdp.num_actions());
        let demo = Demonstration::new_checked(&mdp, &case.demo).map_err(core_err)?;
        let model = Tabular::new(RewardKind::StateAction, s, a);
        let problem = TabularLikelihood::new_checked(mdp, model, case.eta).map_err(core_err)?;
        let mut buffers = WorkspaceBuffers::new(s, a);
        let mut ws = buffers.view(s, a);
        let mut theta = case.reward_state_action.clone();
        let mut grad = vec![0.0f32; s * a];
        for round in 0..2 {
            let eval = problem.evaluate(&theta, &mut ws, &demo, Some(&mut grad)).map_err(core_err)?;
            let adjoint = eval.adjoint.expect("gradient was asked for");
            prop_assert!(eval.solve.status.is_converged(), "round {round}: solve {:?}", eval.solve);
            prop_assert!(adjoint.status.is_converged(), "round {round}: adjoint {adjoint:?}");
            for (t, d) in theta.iter_mut().zip(&step) {
                *t += d;
            }
        }
    }
}

/// `v . f(theta)`, the reward contracted with the cotangent, summed in `f64`.
fn contracted<M: RewardModel>(model: &M, theta: &[f32], v: &[f32]) -> (f64, f64) {
    let mut r = vec![0.0f32; model.reward_len()];
    model.reward(theta, &mut r);
    let value = r
        .iter()
        .zip(v)
        .map(|(&r, &v)| f64::from(r) * f64::from(v))
        .sum();
    let magnitude = r.iter().zip(v).map(|(&r, &v)| f64::from(r * v).abs()).sum();
    (value, magnitude)
}

/// The step of the finite differences of [`check_vjp`].
const VJP_STEP: f32 = 1e-2;

/// Compares `model.vjp(theta, v)` with the fourth-order central difference
/// `(-F(t + 2h) + 8 F(t + h) - 8 F(t - h) + F(t - 2h)) / 12h` of `F(theta) = v . f(theta)`
/// in each coordinate (`h` the step as rounded in `f32`).
///
/// Tolerance `2e-3 max|vjp| + 1e-5 sum|v_j r_j| / h`: the models are smooth and the
/// truncation `h^4 F^(5) / 30` is below 1e-6 of the scale for these ranges (the bumps'
/// width `alpha >= 0.1` bounds their derivatives); the second term is the `f32` rounding of
/// the rewards (a relative 6e-8 per term, amplified by the difference's `18 / 12h`). A sign
/// flip or a dropped factor in a `vjp` misses by the size of the entry itself.
fn check_vjp<M: RewardModel>(
    name: &str,
    model: &M,
    theta: &[f32],
    v: &[f32],
) -> Result<(), TestCaseError> {
    let p = model.num_params();
    prop_assert_eq!(theta.len(), p);
    prop_assert_eq!(v.len(), model.reward_len());
    let mut vjp = vec![f32::NAN; p];
    model.vjp(theta, v, &mut vjp);
    prop_assert!(vjp.iter().all(|g| g.is_finite()), "{vjp:?}");
    let mut point = theta.to_vec();
    let mut fd = vec![0.0f64; p];
    let mut magnitude = 0.0f64;
    for (i, fd_i) in fd.iter_mut().enumerate() {
        let h = f64::from((theta[i] + VJP_STEP) - theta[i]);
        let mut at = |k: f64| {
            point[i] = theta[i] + (k * h) as f32;
            let (value, mag) = contracted(model, &point, v);
            magnitude = magnitude.max(mag);
            value
        };
        let (p2, p1, m1, m2) = (at(2.0), at(1.0), at(-1.0), at(-2.0));
        point[i] = theta[i];
        *fd_i = (-p2 + 8.0 * p1 - 8.0 * m1 + m2) / (12.0 * h);
    }
    let max = vjp.iter().fold(0.0f64, |m, &g| m.max(f64::from(g).abs()));
    let tol = 2e-3 * max + 1e-5 * magnitude / f64::from(VJP_STEP);
    for (i, (&g, &f)) in vjp.iter().zip(&fd).enumerate() {
        prop_assert!(
            (f64::from(g) - f).abs() <= tol,
            "{name}: d/dtheta[{i}]: vjp {g} vs finite difference {f} (tol {tol})\nvjp {vjp:?}\nfd {fd:?}"
        );
    }
    Ok(())
}

/// A model's inputs: `S` states (1-8), `A` actions (1-4), a cotangent `v` of each reward
/// length in `[-1, 1]`, tabular parameters in `[-1, 1]`, `P` (1-4) linear features and
/// parameters in `[-1, 1]`, line positions in `[-1, 1]` with `theta` in `[-2, 2] x [-1, 1]`,
/// 2-D positions in `[0, 1]^2` with bump centres there too, heights in `[-2, 2]` and a
/// width `alpha` in `[0.1, 1]`.
#[derive(Clone, Debug)]
struct ModelCase {
    s: usize,
    a: usize,
    v_state: Vec<f32>,
    v_state_action: Vec<f32>,
    tabular_state: Vec<f32>,
    tabular_state_action: Vec<f32>,
    p: usize,
    features: Vec<f32>,
    theta_linear: Vec<f32>,
    positions: Vec<f32>,
    theta_quadratic: [f32; 2],
    positions_2d: Vec<[f32; 2]>,
    theta_bumps: [f32; 6],
    alpha: f32,
}

fn model_case() -> impl Strategy<Value = ModelCase> {
    (1usize..=8, 1usize..=4, 1usize..=4).prop_flat_map(|(s, a, p)| {
        let unit = || -1.0f32..=1.0;
        (
            (
                prop::collection::vec(unit(), s),
                prop::collection::vec(unit(), s * a),
                prop::collection::vec(unit(), s),
                prop::collection::vec(unit(), s * a),
            ),
            (
                prop::collection::vec(unit(), s * p),
                prop::collection::vec(unit(), p),
            ),
            (
                prop::collection::vec(unit(), s),
                (-2.0f32..=2.0, unit()),
                prop::collection::vec((0.0f32..=1.0, 0.0f32..=1.0), s),
                (
                    (0.0f32..=1.0, 0.0f32..=1.0, 0.0f32..=1.0, 0.0f32..=1.0),
                    (-2.0f32..=2.0, -2.0f32..=2.0),
                ),
                0.1f32..=1.0,
            ),
        )
            .prop_map(
                move |(
                    (v_state, v_state_action, tabular_state, tabular_state_action),
                    (features, theta_linear),
                    (positions, (t1, t2), xy, ((gx, gy, px, py), (rg, rp)), alpha),
                )| ModelCase {
                    s,
                    a,
                    v_state,
                    v_state_action,
                    tabular_state,
                    tabular_state_action,
                    p,
                    features,
                    theta_linear,
                    positions,
                    theta_quadratic: [t1, t2],
                    positions_2d: xy.into_iter().map(|(x, y)| [x, y]).collect(),
                    theta_bumps: [gx, gy, px, py, rg, rp],
                    alpha,
                },
            )
    })
}

proptest! {
    #![proptest_config(config(256))]

    /// Every `RewardModel`'s vector-Jacobian product against central finite differences of
    /// `v . f(theta)`: tabular (state and state-action), linear, the paper's quadratic and
    /// the puddle world's Gaussian bumps. Catches a sign flip in `Quadratic::vjp`'s
    /// `theta_2` entry, which no gradient test of the MDP caught.
    #[test]
    fn every_reward_models_vjp_matches_finite_differences(c in model_case()) {
        check_vjp("tabular state", &Tabular::new(RewardKind::State, c.s, c.a), &c.tabular_state, &c.v_state)?;
        check_vjp(
            "tabular state-action",
            &Tabular::new(RewardKind::StateAction, c.s, c.a),
            &c.tabular_state_action,
            &c.v_state_action,
        )?;
        let linear = Linear::new_checked(&c.features, c.s, c.p).map_err(core_err)?;
        check_vjp("linear", &linear, &c.theta_linear, &c.v_state)?;
        let quadratic = Quadratic::new_checked(&c.positions).map_err(core_err)?;
        check_vjp("quadratic", &quadratic, &c.theta_quadratic, &c.v_state)?;
        let bumps = GaussianBumps::new_checked(&c.positions_2d, c.alpha).map_err(core_err)?;
        check_vjp("gaussian bumps", &bumps, &c.theta_bumps, &c.v_state)?;
    }
}
