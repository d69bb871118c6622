//! The cost counters: what a solve, a gradient and a PolicyWalk report they spent, pinned
//! against the solvers' own reports. The paper's case for Algorithm 2 is its count of solves
//! (`experiment cost`), so every field of [`Cost`] is a result a user reads.

use active_irl_core::sampler::{PolicyWalk, WalkStep};
use active_irl_core::{
    BoxPrior, Cost, Demonstration, GaussianPrior, Likelihood, LikelihoodGradient, LogPosterior,
    PerParameter, Prior, RewardKind, SolveOptions, SolveStatus, Tabular, TabularLikelihood,
};
use active_irl_tests::{WorkspaceBuffers, load_vector};
use rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

/// A solve capped at `max_iterations` sweeps, and the default adjoint.
fn options(max_iterations: u32) -> SolveOptions {
    SolveOptions {
        tolerance: 1e-6,
        max_iterations,
    }
}

#[test]
fn one_value_iteration_is_one_solve_of_its_sweeps() {
    let cost = Cost::value_iteration(7);
    assert_eq!(
        cost,
        Cost {
            solves: 1,
            value_iterations: 1,
            value_sweeps: 7,
            ..Cost::ZERO
        }
    );
    assert_eq!(Cost::ZERO, Cost::default());
    assert_eq!(
        cost + cost,
        Cost {
            solves: 2,
            value_iterations: 2,
            value_sweeps: 14,
            ..Cost::ZERO
        }
    );
}

#[test]
fn a_solve_and_a_gradient_cost_what_their_reports_say() {
    let v = load_vector("posterior_tiny3");
    let mdp = v.mdp.mdp().unwrap();
    let (s, a) = (mdp.num_states(), mdp.num_actions());
    let demo = Demonstration::new_checked(&mdp, &v.demo).unwrap();
    let theta: Vec<f32> = (0..s).map(|i| 0.3 - 0.25 * i as f32).collect();
    for (max_iterations, capped) in [(100_000, false), (3, true)] {
        let problem =
            TabularLikelihood::new_checked(mdp, Tabular::new(RewardKind::State, s, a), v.eta)
                .unwrap()
                .with_options(options(max_iterations), options(max_iterations))
                .unwrap();
        // The same cold solve twice: once for its report, once for its cost.
        let (mut b1, mut b2) = (WorkspaceBuffers::new(s, a), WorkspaceBuffers::new(s, a));
        let (mut with_report, mut with_cost) = (b1.view(s, a), b2.view(s, a));
        let report = problem.solve_with_report(&theta, &mut with_report).unwrap();
        assert_eq!(
            report.status == SolveStatus::IterationLimit,
            capped,
            "{report:?}"
        );
        let cost = problem.solve(&theta, &mut with_cost).unwrap();
        assert_eq!(
            cost,
            Cost {
                solves: 1,
                value_iterations: 1,
                value_sweeps: u64::from(report.iterations),
                iteration_limits: u32::from(capped),
                ..Cost::ZERO
            },
            "capped at {max_iterations}"
        );
        let mut grad = vec![0.0; s];
        let adjoint = problem
            .gradient_with_report(&theta, &mut with_report, &demo, &mut grad)
            .unwrap();
        assert!(adjoint.iterations > 0, "{adjoint:?}");
        let adjoint_capped = adjoint.status == SolveStatus::IterationLimit;
        let cost = problem
            .gradient(&theta, &mut with_cost, &demo, &mut grad)
            .unwrap();
        assert_eq!(
            cost,
            Cost {
                gradients: 1,
                adjoint_iterations: u64::from(adjoint.iterations),
                iteration_limits: u32::from(adjoint_capped),
                ..Cost::ZERO
            },
            "capped at {max_iterations}"
        );
        if capped {
            assert!(
                adjoint_capped,
                "3 adjoint sweeps cannot certify 1e-6: {adjoint:?}"
            );
        }
    }
}

#[test]
fn a_policy_walk_starts_with_one_full_solve() {
    let v = load_vector("posterior_tiny3");
    let mdp = v.mdp.mdp().unwrap();
    let (s, a) = (mdp.num_states(), mdp.num_actions());
    let demo = Demonstration::new_checked(&mdp, &v.demo).unwrap();
    let problem =
        TabularLikelihood::new_checked(mdp, Tabular::new(RewardKind::State, s, a), v.eta).unwrap();
    let prior = BoxPrior::uniform(-1.0, 1.0).unwrap();
    let mut theta = vec![0.25; s];
    // The initial solve, cold in a workspace of its own, for its sweep count.
    let mut b0 = WorkspaceBuffers::new(s, a);
    let cold = problem.solve(&theta, &mut b0.view(s, a)).unwrap();
    let mut proposal_theta = vec![0.0; s];
    let (mut b1, mut b2) = (WorkspaceBuffers::new(s, a), WorkspaceBuffers::new(s, a));
    let (mut current, mut proposal) = (b1.view(s, a), b2.view(s, a));
    let posterior = LogPosterior::new_checked(&problem, &prior, demo).unwrap();
    let walk = PolicyWalk::new_checked(
        posterior,
        WalkStep::Uniform(0.1),
        &mut current,
        &mut proposal,
        &mut theta,
        &mut proposal_theta,
    )
    .unwrap();
    let report = walk.report();
    assert_eq!(report.steps, 0);
    assert_eq!(report.full_solves, 1, "{report:?}");
    assert_eq!(report.cost, cold, "the initial solve's cost");
    assert_eq!(report.cost.solves, 1);
    assert!(report.cost.value_sweeps > 0);
}

/// Under a Gaussian prior the chain starts at the log-posterior, log-likelihood plus
/// log-prior (the first acceptance tests compare against it), and a full solve is counted for
/// the initial solve and for each proposal whose solve needed a policy improvement.
#[test]
fn a_policy_walk_counts_its_log_posterior_and_full_solves() {
    let v = load_vector("posterior_tiny3");
    let mdp = v.mdp.mdp().unwrap();
    let (s, a) = (mdp.num_states(), mdp.num_actions());
    let demo = Demonstration::new_checked(&mdp, &v.demo).unwrap();
    let problem =
        TabularLikelihood::new_checked(mdp, Tabular::new(RewardKind::State, s, a), v.eta).unwrap();
    let prior = GaussianPrior::new(
        BoxPrior::uniform(-1.0, 1.0).unwrap(),
        PerParameter::Uniform(0.0),
        PerParameter::Uniform(0.5),
    );
    let mut theta = vec![0.5; s];
    let log_prior = prior.log_density(&theta);
    assert!(
        log_prior.abs() > 0.1,
        "the prior must matter here: {log_prior}"
    );
    let mut proposal_theta = vec![0.0; s];
    let (mut b1, mut b2) = (WorkspaceBuffers::new(s, a), WorkspaceBuffers::new(s, a));
    let (mut current, mut proposal) = (b1.view(s, a), b2.view(s, a));
    let posterior = LogPosterior::new_checked(&problem, &prior, demo).unwrap();
    let mut walk = PolicyWalk::new_checked(
        posterior,
        WalkStep::Uniform(0.25),
        &mut current,
        &mut proposal,
        &mut theta,
        &mut proposal_theta,
    )
    .unwrap();
    assert_eq!(walk.log_posterior(), walk.log_likelihood() + log_prior);
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(11);
    for _ in 0..400 {
        walk.step(&mut rng).unwrap();
    }
    let report = walk.report();
    assert_eq!(report.steps, 400);
    assert!(report.cost.policy_improvements > 0, "{report:?}");
    assert_eq!(
        report.full_solves,
        1 + report.cost.policy_improvements,
        "{report:?}"
    );
}

/// A warm solve far from its start: on a 30-state chain, from the solution for a reward at
/// the left end to a reward at the right end, policy iteration turns one or two states a
/// round, so its 8 rounds end before the policy is greedy and value iteration finishes the
/// solve; the cost says so, and the answer is the cold solve's.
#[test]
fn a_warm_solve_far_from_its_start_finishes_by_value_iteration() {
    use active_irl_core::worlds::{Chain, World};
    use active_irl_core::{Mdp, TransitionStorage};
    const S: usize = 30;
    let chain = Chain::new_checked(S).unwrap();
    let mut storage = TransitionStorage::<S, 2, { 2 * S }>::new();
    let t = chain.build_into(&mut storage).unwrap();
    let mdp = Mdp::new_checked(t, 0.9).unwrap();
    let problem =
        TabularLikelihood::new_checked(mdp, Tabular::new(RewardKind::State, S, 2), 1.0).unwrap();
    let (mut left, mut right) = (vec![0.0f32; S], vec![0.0f32; S]);
    left[0] = 1.0;
    right[S - 1] = 1.0;
    let mut buffers = [(); 3].map(|_| WorkspaceBuffers::new(S, 2));
    let [b1, b2, b3] = &mut buffers;
    let (mut near, mut warm, mut cold) = (b1.view(S, 2), b2.view(S, 2), b3.view(S, 2));
    problem.solve(&left, &mut near).unwrap();
    assert!(
        near.policy().iter().all(|&a| a == 0),
        "all left: {:?}",
        near.policy()
    );
    let cost = problem.solve_near(&right, &near, &mut warm).unwrap();
    assert_eq!(cost.solves, 1, "{cost:?}");
    assert_eq!(cost.policy_improvements, 1, "{cost:?}");
    assert_eq!(cost.policy_evaluations, 8, "{cost:?}");
    assert_eq!(cost.value_iterations, 1, "{cost:?}");
    assert!(
        cost.value_sweeps > 0 && cost.evaluation_sweeps > 0,
        "{cost:?}"
    );
    assert_eq!(cost.iteration_limits, 0, "{cost:?}");
    problem.solve(&right, &mut cold).unwrap();
    assert_eq!(warm.policy(), cold.policy());
    assert!(
        warm.policy().iter().all(|&a| a == 1),
        "all right: {:?}",
        warm.policy()
    );
}
