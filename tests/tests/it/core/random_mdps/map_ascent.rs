//! The MAP ascent on random small MDPs: monotone, inside its box (uniform or per parameter),
//! towards a first-order optimum.

use active_irl_core::map::MapIterate;
use active_irl_core::map::{MapBuffers, pairs_len};
use active_irl_core::{
    BoxPrior, Demonstration, Likelihood, Linear, LogPosterior, MapOptions, MapState, MapStatus,
    Prior, RewardKind, RewardModel, Tabular, TabularLikelihood,
};
use active_irl_tests::WorkspaceBuffers;
use active_irl_tests::strategies::{OwnedMdp, RandomCase, config, jitter, random_case};
use proptest::prelude::*;
use proptest::test_runner::TestCaseError;

use super::{GAP_MARGIN, core_err, solve_argmax};

/// Runs the MAP ascent from `start` and checks that it stops, never descends, stays inside the
/// box and, when it reports convergence, ends at a first-order optimum.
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
fn value_gap(mdp: &OwnedMdp, q: &[f32]) -> f32 {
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

    /// The MAP ascent with the uniform box and a state reward.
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

    /// The MAP ascent with per-parameter bounds, on a state-action reward and a linear model.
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
