//! A [`ValuesSolver`] lent to the tabular likelihood: past 65,535 states its values are the
//! solves' (cold and warm), `Q` their backup and the report its own; at 65,535 states and
//! below it is never called, and the solves keep their bits.

use std::sync::atomic::{AtomicUsize, Ordering};

use active_irl_core::solve::{ValuesSolver, q_from_values, value_iteration};
use active_irl_core::worlds::{GridWorld, World};
use active_irl_core::{
    Cost, Error, Field, Likelihood, Mdp, Reward, RewardKind, SolveOptions, SolveReport,
    SolveStatus, Tabular, TabularLikelihood, Transitions,
};
use active_irl_tests::WorkspaceBuffers;

const OPTIONS: SolveOptions = SolveOptions {
    tolerance: 1e-4,
    max_iterations: 2_000,
};

/// The core's value iteration, counted.
#[derive(Debug, Default)]
struct Counted(AtomicUsize);

impl ValuesSolver for Counted {
    fn solve_values(
        &self,
        mdp: &Mdp<'_>,
        reward: Reward<'_>,
        values: &mut [f32],
        options: SolveOptions,
    ) -> Result<SolveReport, Error> {
        self.0.fetch_add(1, Ordering::Relaxed);
        let mut q = vec![0.0f32; values.len() * mdp.num_actions()];
        value_iteration(mdp, reward, values, &mut q, options)
    }
}

/// Values of its own (each state's number), and a report that says so.
#[derive(Debug)]
struct Numbered;

const NUMBERED: SolveReport = SolveReport {
    status: SolveStatus::IterationLimit,
    iterations: 7,
    residual: 1.0,
    error_bound: f32::INFINITY,
};

impl ValuesSolver for Numbered {
    fn solve_values(
        &self,
        _: &Mdp<'_>,
        _: Reward<'_>,
        values: &mut [f32],
        _: SolveOptions,
    ) -> Result<SolveReport, Error> {
        for (x, v) in values.iter_mut().enumerate() {
            *v = x as f32;
        }
        Ok(NUMBERED)
    }
}

/// A solver that fails.
#[derive(Debug)]
struct Failing;

impl ValuesSolver for Failing {
    fn solve_values(
        &self,
        _: &Mdp<'_>,
        _: Reward<'_>,
        _: &mut [f32],
        _: SolveOptions,
    ) -> Result<SolveReport, Error> {
        Err(Error::NotFinite {
            field: Field::Values,
            at: 3,
        })
    }
}

/// A `width x height` grid world (slip 0.1) in the shared layout, with its arrays.
fn grid(width: usize, height: usize) -> (GridWorld, Vec<[u32; 4]>, Vec<[f32; 4]>) {
    let grid = GridWorld::new_checked(width, height, 0.1).unwrap();
    let s = grid.num_states();
    let (mut next, mut prob) = (vec![[0; 4]; s], vec![[0.0; 4]; s * 4]);
    grid.build_wide_shared(&mut next, &mut prob).unwrap();
    (grid, next, prob)
}

fn bits(v: &[f32]) -> Vec<u32> {
    v.iter().map(|x| x.to_bits()).collect()
}

/// A cold solve and a warm one of two goal rewards, with `solver` lent or not: the values,
/// `Q`, policies and costs of both.
fn solve_both(
    mdp: Mdp<'_>,
    goals: (usize, usize),
    solver: Option<&dyn ValuesSolver>,
) -> (Vec<Vec<u32>>, Vec<u8>, [Cost; 2]) {
    let s = mdp.num_states();
    let mut problem =
        TabularLikelihood::new_checked(mdp, Tabular::new(RewardKind::State, s, 4), 1.0)
            .unwrap()
            .with_options(OPTIONS, OPTIONS)
            .unwrap();
    if let Some(solver) = solver {
        problem = problem.with_values_solver(solver);
    }
    let (mut near_theta, mut theta) = (vec![0.0f32; s], vec![0.0f32; s]);
    near_theta[goals.0] = 1.0;
    theta[goals.0] = 1.0;
    theta[goals.1] = 0.5;
    let (mut b1, mut b2) = (WorkspaceBuffers::new(s, 4), WorkspaceBuffers::new(s, 4));
    let (mut near, mut warm) = (b1.view(s, 4), b2.view(s, 4));
    let cold = problem.solve(&near_theta, &mut near).unwrap();
    let warm_cost = problem.solve_near(&theta, &near, &mut warm).unwrap();
    let solutions = vec![
        bits(near.values()),
        bits(near.q()),
        bits(warm.values()),
        bits(warm.q()),
    ];
    let mut policies = near.policy().to_vec();
    policies.extend_from_slice(warm.policy());
    (solutions, policies, [cold, warm_cost])
}

/// Past 65,535 states (a 256 x 256 grid) the lent solver solves the cold and the warm solve:
/// with the core's value iteration in it, the same bits and costs as without it. At 65,535
/// (255 x 257) it is never called.
#[test]
fn a_lent_solver_solves_the_values_past_65535_states_only() {
    for (width, height, calls) in [(256, 256, 2), (255, 257, 0)] {
        let (g, next, prob) = grid(width, height);
        let s = g.num_states();
        let t = Transitions::wide_shared_checked(s, 4, &next, &prob).unwrap();
        let mdp = Mdp::new_checked(t, 0.95).unwrap();
        let goals = (g.state(200, 120).unwrap(), g.state(30, 40).unwrap());
        let counted = Counted::default();
        let lent = solve_both(mdp, goals, Some(&counted));
        assert_eq!(counted.0.load(Ordering::Relaxed), calls, "{width}x{height}");
        assert_eq!(lent, solve_both(mdp, goals, None), "{width}x{height}");
    }
}

/// The solve's values are the solver's, its `Q` their backup under the reward and its report
/// the solver's; a solver's error is the solve's.
#[test]
fn the_solve_is_the_lent_solvers_values_and_their_backup() {
    let (g, next, prob) = grid(256, 256);
    let s = g.num_states();
    let t = Transitions::wide_shared_checked(s, 4, &next, &prob).unwrap();
    let mdp = Mdp::new_checked(t, 0.95).unwrap();
    let problem =
        TabularLikelihood::new_checked(mdp, Tabular::new(RewardKind::State, s, 4), 1.0).unwrap();
    let mut theta = vec![0.0f32; s];
    theta[g.state(9, 9).unwrap()] = 1.0;
    let mut buffers = WorkspaceBuffers::new(s, 4);
    let mut ws = buffers.view(s, 4);
    let report = problem
        .with_values_solver(&Numbered)
        .solve_with_report(&theta, &mut ws)
        .unwrap();
    assert_eq!(report, NUMBERED);
    let numbered: Vec<f32> = (0..s).map(|x| x as f32).collect();
    assert_eq!(bits(ws.values()), bits(&numbered));
    let mut q = vec![0.0f32; s * 4];
    let r = Reward::new_checked(&mdp, RewardKind::State, &theta).unwrap();
    q_from_values(&mdp, r, &numbered, &mut q).unwrap();
    assert_eq!(bits(ws.q()), bits(&q));
    let failed = problem.with_values_solver(&Failing).solve(&theta, &mut ws);
    assert_eq!(
        failed,
        Err(Error::NotFinite {
            field: Field::Values,
            at: 3
        })
    );
}
