//! The solvers' stop rules on random small MDPs: value iteration meets its tolerance, both
//! solvers of an evaluation stop with the default options, and the `f32` limit cycles that
//! once kept them from stopping, each with its MDP.

use active_irl_core::solve::{self, SolveStatus};
use active_irl_core::{
    Demonstration, Mdp, Pair, Reward, RewardKind, SolveOptions, Tabular, TabularLikelihood,
    Transitions,
};
use active_irl_tests::WorkspaceBuffers;
use active_irl_tests::strategies::{config, random_case};
use proptest::prelude::*;
use proptest::test_runner::TestCaseError;

use super::{core_err, min_gap};

fn max_abs(v: &[f32]) -> f32 {
    v.iter().fold(0.0f32, |m, x| m.max(x.abs()))
}

/// The value-iteration checks of `value_iteration_meets_its_tolerance`, for one reward.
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

proptest! {
    #![proptest_config(config(96))]

    /// The value-iteration solution meets its tolerance, warm starts converge at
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

/// A case of `log_likelihood_gradient_matches_finite_differences` (its finite-difference
/// solves warm-started one another) that the stagnation-aware stop rule handles: value
/// iteration with `SolveOptions::DEFAULT`, warm-started 2e-3 away from the solution,
/// alternates between two `f32` vectors 9 ulps apart; the residual stays at 4.29e-6, above
/// both the stop threshold (4.6e-7) and the precision floor `4 eps max|V|` (2.8e-6), so
/// without that rule it would run all 100000 sweeps and report `IterationLimit`.
#[test]
fn warm_value_iteration_stops_on_a_period_two_limit_cycle() {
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

/// A case of `log_likelihood_gradient_matches_finite_differences` that the stagnation-aware
/// stop rule handles: the adjoint solve of `TabularLikelihood::gradient` with the default
/// options (tolerance 1e-6) on this 3-state, 4-action MDP (`gamma = 0.944556`, where `P_pi*`
/// is bipartite: state 0 <-> states 1, 2) alternates between
/// `mu = [-1.6350858, 0.33385786, 1.3012183]` and `[-1.6350887, 0.33385998, 1.301219]`; the
/// L1 change stays at 5.69e-6, above the stop rule (1.9e-7) and the precision floor
/// `8 eps |mu|_1` (3.1e-6), so without that rule it would run all 100000 iterations and
/// report `IterationLimit` (with a gradient accurate to a few ulps).
#[test]
fn the_adjoint_solve_stops_on_a_bipartite_limit_cycle() {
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

/// A case `solvers_stop_with_default_options` finds about once in 60,000, where the
/// demonstrated actions are so clearly optimal that `dLogLik/dQ` is subnormal: below `f32`'s
/// normal range the rounding is absolute, one subnormal step `2^-149`, so a relative floor
/// `eps |mu|_1` is less than one step and a tiny `d` would cycle between subnormal iterates
/// for all 100000 iterations (`IterationLimit`, residual 8e-45) without an absolute floor.
#[test]
fn the_adjoint_solve_stops_on_a_subnormal_cycle() {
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

/// A case `solvers_stop_with_default_options` finds about once in 4,000: on this 2-state MDP
/// of deterministic moves (`gamma = 0.9495531`; the greedy policy a two-state cycle, so `P_pi`
/// is a permutation), the adjoint solve's L1 change sits in a limit cycle at 1.67e-6, above
/// `8 eps (|mu|_1 + |d|_1)`. A cycle's change can reach `1 / (1 - gamma)` times the rounding
/// of one sweep, and the stalled floor allows that factor, so the solve stops instead of
/// running all 100000 iterations.
#[test]
fn the_adjoint_solve_stops_on_a_two_state_permutation_cycle() {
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
