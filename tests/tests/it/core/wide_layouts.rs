//! The wide layouts (32-bit next states, the core's feature `wide-states`) against the
//! 16-bit ones: the same bits from every solver on seeded random CSR MDPs and on grid worlds
//! in both the CSR and the padded layouts, the shared layout against the padded one (grid
//! worlds and random MDPs whose rows share their next states), the limits of each
//! constructor, a grid past 65,535 states solved in the wide layouts to its certificate, a
//! warm solve past 65,535 states (value iteration from the near values), and the blocked
//! order of the sweeps past 65,535 states (policy evaluation's and value iteration's) against
//! a state-by-state reference.

use active_irl_core::mdp::{MAX_STATES, MAX_WIDE_STATES, PADDED_WIDTH};
use active_irl_core::sampler::{PolicyWalk, WalkStep};
use active_irl_core::solve::{bellman_residual, evaluate_policy, greedy_policy, value_iteration};
use active_irl_core::worlds::{GridWorld, Successors, World};
use active_irl_core::{
    BoxPrior, Cost, Demonstration, Error, Field, Likelihood, LogPosterior, Mdp, Pair, Reward,
    RewardKind, SolveOptions, StateId, Tabular, TabularLikelihood, Transitions,
};
use active_irl_tests::WorkspaceBuffers;
use rand_core::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

use super::chunked_layout::{Case, solve_all, unit};

/// A grid world's five layouts: 16- and 32-bit, CSR and padded, and the shared one.
struct GridLayouts {
    states: usize,
    csr: (Vec<u32>, Vec<u16>, Vec<f32>),
    wide_csr: (Vec<u32>, Vec<u32>, Vec<f32>),
    padded: (Vec<[u16; PADDED_WIDTH]>, Vec<[f32; PADDED_WIDTH]>),
    wide_padded: (Vec<[u32; PADDED_WIDTH]>, Vec<[f32; PADDED_WIDTH]>),
    shared: (Vec<[u32; PADDED_WIDTH]>, Vec<[f32; PADDED_WIDTH]>),
}

impl GridLayouts {
    /// The layouts of `grid`; the 16-bit ones empty past their limit.
    fn new(grid: &GridWorld) -> GridLayouts {
        let (s, rows, nnz) = (
            grid.num_states(),
            grid.num_states() * 4,
            grid.num_nonzeros(),
        );
        let narrow = s <= MAX_STATES;
        let (rows16, nnz16) = if narrow { (rows, nnz) } else { (0, 0) };
        let mut csr = (vec![0; rows16], vec![0; nnz16], vec![0.0; nnz16]);
        let mut padded = (vec![[0; 4]; rows16], vec![[0.0; 4]; rows16]);
        if narrow {
            grid.build(&mut csr.0, &mut csr.1, &mut csr.2).unwrap();
            grid.build_padded(&mut padded.0, &mut padded.1).unwrap();
        }
        let mut wide_csr = (vec![0; rows], vec![0; nnz], vec![0.0; nnz]);
        grid.build_wide(&mut wide_csr.0, &mut wide_csr.1, &mut wide_csr.2)
            .unwrap();
        let mut wide_padded = (vec![[0; 4]; rows], vec![[0.0; 4]; rows]);
        grid.build_wide_padded(&mut wide_padded.0, &mut wide_padded.1)
            .unwrap();
        let mut shared = (vec![[0; 4]; s], vec![[0.0; 4]; rows]);
        grid.build_wide_shared(&mut shared.0, &mut shared.1)
            .unwrap();
        GridLayouts {
            states: s,
            csr,
            wide_csr,
            padded,
            wide_padded,
            shared,
        }
    }

    /// The shared layout.
    fn shared(&self) -> Transitions<'_> {
        Transitions::wide_shared_checked(self.states, 4, &self.shared.0, &self.shared.1).unwrap()
    }

    /// The four others, 16-bit CSR first.
    fn all(&self) -> [Transitions<'_>; 4] {
        let s = self.states;
        let (r, n, p) = &self.csr;
        let (wr, wn, wp) = &self.wide_csr;
        [
            Transitions::new_checked(s, 4, r, n, p).unwrap(),
            Transitions::wide_checked(s, 4, wr, wn, wp).unwrap(),
            Transitions::padded_checked(s, 4, &self.padded.0, &self.padded.1).unwrap(),
            Transitions::wide_padded_checked(s, 4, &self.wide_padded.0, &self.wide_padded.1)
                .unwrap(),
        ]
    }
}

/// The wide CSR layout of a random case's CSR arrays.
fn widened(case: &Case) -> Vec<u32> {
    case.csr.1.iter().map(|&y| u32::from(y)).collect()
}

#[test]
fn the_wide_csr_layout_solves_with_the_bits_of_the_16_bit_one() {
    for seed in 0..200u64 {
        let case = Case::new(seed);
        let (r, n, p) = &case.csr;
        let wide_next = widened(&case);
        let narrow = Transitions::new_checked(case.states, case.actions, r, n, p).unwrap();
        let wide = Transitions::wide_checked(case.states, case.actions, r, &wide_next, p).unwrap();
        assert!(wide.is_wide() && !narrow.is_wide() && wide.csr().is_none());
        assert_eq!(wide.num_alike_states(), narrow.num_alike_states());
        for x in 0..case.states {
            for a in 0..case.actions {
                let listed: Vec<(usize, f32)> = narrow.pairs(x, a).unwrap().collect();
                assert_eq!(wide.pairs(x, a).unwrap().collect::<Vec<_>>(), listed);
            }
        }
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed ^ 0x5eed);
        for kind in [RewardKind::State, RewardKind::StateAction] {
            let reward: Vec<f32> = (0..kind.len(case.states, case.actions))
                .map(|_| 2.0 * unit(&mut rng) - 1.0)
                .collect();
            let want = solve_all(&case, narrow, &reward, kind, seed);
            assert_eq!(
                solve_all(&case, wide, &reward, kind, seed),
                want,
                "seed {seed}"
            );
        }
    }
}

#[test]
fn the_wide_layouts_of_grid_worlds_solve_with_the_bits_of_the_16_bit_ones() {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(32);
    for (seed, (w, h)) in [(1, 1), (1, 5), (4, 3), (7, 7), (12, 9), (16, 16)]
        .into_iter()
        .enumerate()
    {
        let grid = GridWorld::new_checked(w, h, 0.05 + 0.3 * unit(&mut rng)).unwrap();
        let layouts = GridLayouts::new(&grid);
        let [csr, wide_csr, padded, wide_padded] = layouts.all();
        let shared = layouts.shared();
        assert!(wide_padded.is_padded() && wide_padded.is_wide());
        assert_eq!(
            wide_padded.shares_next_states(),
            padded.shares_next_states()
        );
        assert!(shared.is_padded() && shared.is_wide() && shared.shares_next_states());
        assert_eq!(shared.num_nonzeros(), padded.num_nonzeros());
        assert_eq!(shared.num_alike_states(), padded.num_alike_states());
        for x in 0..grid.num_states() {
            for a in 0..4 {
                let listed: Vec<(usize, f32)> = padded.pairs(x, a).unwrap().collect();
                assert_eq!(shared.pairs(x, a).unwrap().collect::<Vec<_>>(), listed);
            }
        }
        let case = Case {
            states: grid.num_states(),
            actions: 4,
            gamma: 0.9,
            csr: layouts.csr.clone(),
            ..Case::new(0)
        };
        for kind in [RewardKind::State, RewardKind::StateAction] {
            let reward: Vec<f32> = (0..kind.len(case.states, 4))
                .map(|_| 2.0 * unit(&mut rng) - 1.0)
                .collect();
            let seed = seed as u64;
            let want = solve_all(&case, csr, &reward, kind, seed);
            assert_eq!(solve_all(&case, wide_csr, &reward, kind, seed), want);
            let want = solve_all(&case, padded, &reward, kind, seed);
            assert_eq!(solve_all(&case, wide_padded, &reward, kind, seed), want);
            assert_eq!(solve_all(&case, shared, &reward, kind, seed), want);
        }
    }
}

/// Random MDPs whose states' rows share four next states (a self-loop now and then, a zero
/// probability where an action does not reach one), of 1 to 5 actions: the shared layout
/// gives the bits of the wide padded layout of the same rows (each state's next states in
/// each of its rows).
#[test]
fn the_shared_layout_solves_with_the_bits_of_the_padded_one() {
    for seed in 0..150u64 {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed ^ 0x54a4ed);
        let mut below = |n: usize| (rng.next_u64() % n as u64) as usize;
        let (s, a_n) = (2 + below(30), 1 + below(5));
        let shared_next: Vec<[u32; PADDED_WIDTH]> = (0..s)
            .map(|x| {
                core::array::from_fn(|k| if k == 0 && below(3) == 0 { x } else { below(s) } as u32)
            })
            .collect();
        let prob: Vec<[f32; PADDED_WIDTH]> = (0..s * a_n)
            .map(|_| {
                let w: [f32; PADDED_WIDTH] = core::array::from_fn(|_| {
                    if below(4) == 0 {
                        0.0
                    } else {
                        1.0 + below(999) as f32
                    }
                });
                let total: f32 = w.iter().sum::<f32>().max(1.0);
                let mut p = w.map(|w| w / total);
                if p.iter().all(|&q| q == 0.0) {
                    p[below(PADDED_WIDTH)] = 1.0;
                }
                p
            })
            .collect();
        let next: Vec<[u32; PADDED_WIDTH]> =
            (0..s * a_n).map(|row| shared_next[row / a_n]).collect();
        let padded = Transitions::wide_padded_checked(s, a_n, &next, &prob).unwrap();
        let shared = Transitions::wide_shared_checked(s, a_n, &shared_next, &prob).unwrap();
        assert!(padded.shares_next_states() && shared.shares_next_states());
        assert_eq!(shared.num_alike_states(), padded.num_alike_states());
        let case = Case {
            states: s,
            actions: a_n,
            gamma: 0.5 + 0.45 * below(1000) as f32 / 1000.0,
            ..Case::new(0)
        };
        for kind in [RewardKind::State, RewardKind::StateAction] {
            let reward: Vec<f32> = (0..kind.len(s, a_n))
                .map(|_| below(2001) as f32 / 1000.0 - 1.0)
                .collect();
            let want = solve_all(&case, padded, &reward, kind, seed);
            assert_eq!(
                solve_all(&case, shared, &reward, kind, seed),
                want,
                "seed {seed}"
            );
        }
    }
}

#[test]
fn the_shared_layout_refuses_arrays_that_are_not_its_rows() {
    let next = [[0u32, 1, 1, 1], [1, 0, 0, 0]];
    let prob = [[0.5f32, 0.5, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]];
    // One next-state list a state: two, not one per row (2 actions, 1 state).
    assert!(matches!(
        Transitions::wide_shared_checked(1, 2, &next, &prob),
        Err(Error::Shape {
            field: Field::NextState,
            expected: 1,
            got: 2
        })
    ));
    // A state's next state past the states, in the position of the row's pair.
    assert_eq!(
        Transitions::wide_shared_checked(2, 1, &[[0, 1, 1, 1], [1, 2, 0, 0]], &prob).unwrap_err(),
        Error::Index {
            field: Field::NextState,
            at: 5,
            value: 2,
            limit: 2
        }
    );
    // A row that does not sum to one: state 1, action 0.
    let unsummed = [[0.5f32, 0.5, 0.0, 0.0], [0.5, 0.0, 0.0, 0.0]];
    assert!(matches!(
        Transitions::wide_shared_checked(2, 1, &next, &unsummed),
        Err(Error::ProbabilitySum {
            state: 1,
            action: 0,
            ..
        })
    ));
    assert!(Transitions::wide_shared_checked(2, 1, &next, &prob).is_ok());
    // A probability out of range in state 1's second row: its pair's position among all
    // the rows' pairs.
    let two_actions = [
        [0.5f32, 0.5, 0.0, 0.0],
        [1.0, 0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0, 0.0],
        [0.5, 0.0, 1.5, 0.0],
    ];
    assert_eq!(
        Transitions::wide_shared_checked(2, 2, &next, &two_actions).unwrap_err(),
        Error::OutOfRange {
            field: Field::Probability,
            at: 14,
            value: 1.5
        }
    );
    // A world whose state reaches more than four states cannot share them.
    let star = Star;
    let (mut n, mut p) = (vec![[0u32; 4]; 6], vec![[0.0f32; 4]; 30]);
    assert_eq!(
        star.build_wide_shared(&mut n, &mut p).unwrap_err(),
        Error::Capacity {
            field: Field::NextState,
            capacity: PADDED_WIDTH
        }
    );
}

#[test]
fn each_layout_refuses_what_its_indices_cannot_hold() {
    let count = |max, got| Error::Count {
        field: Field::NumStates,
        min: 1,
        max,
        got,
    };
    let too_many = MAX_STATES + 1;
    assert_eq!(
        Transitions::new_checked(too_many, 1, &[], &[], &[]).unwrap_err(),
        count(MAX_STATES, too_many)
    );
    assert_eq!(
        Transitions::padded_checked(too_many, 1, &[], &[]).unwrap_err(),
        count(MAX_STATES, too_many)
    );
    // The wide layouts take that count (the arrays are then too short) but not 2^32.
    assert!(matches!(
        Transitions::wide_checked(too_many, 1, &[], &[], &[]),
        Err(Error::Shape {
            field: Field::RunEnd,
            ..
        })
    ));
    assert_eq!(
        Transitions::wide_padded_checked(MAX_WIDE_STATES + 1, 1, &[], &[]).unwrap_err(),
        count(MAX_WIDE_STATES, MAX_WIDE_STATES + 1)
    );
    // A next state past the states, in a wide row.
    assert_eq!(
        Transitions::wide_checked(2, 1, &[1, 2], &[1, 70_000], &[1.0, 1.0]).unwrap_err(),
        Error::Index {
            field: Field::NextState,
            at: 1,
            value: 70_000,
            limit: 2
        }
    );
    // The 16-bit builders refuse a grid past their limit; the wide ones build it.
    let grid = GridWorld::new_checked(300, 300, 0.1).unwrap();
    assert_eq!(
        grid.build(&mut [], &mut [], &mut []).unwrap_err(),
        count(MAX_STATES, 90_000)
    );
    assert_eq!(
        grid.build_padded(&mut [], &mut []).unwrap_err(),
        count(MAX_STATES, 90_000)
    );
}

/// A 300 x 300 grid (90,000 states): the three wide layouts give the same bits, the solve meets
/// its certificate, and the greedy policy walks every cell of the goal's row and column
/// towards the goal.
#[test]
fn a_grid_past_65535_states_solves_in_the_wide_layouts() {
    let grid = GridWorld::new_checked(300, 300, 0.1).unwrap();
    let layouts = GridLayouts::new(&grid);
    let (s, goal) = (grid.num_states(), grid.state(200, 120).unwrap());
    let (wr, wn, wp) = &layouts.wide_csr;
    let wide_csr = Transitions::wide_checked(s, 4, wr, wn, wp).unwrap();
    let (pn, pp) = &layouts.wide_padded;
    let wide_padded = Transitions::wide_padded_checked(s, 4, pn, pp).unwrap();
    assert!(wide_padded.shares_next_states());
    let shared = layouts.shared();
    let mut reward = vec![0.0f32; s];
    reward[goal] = 1.0;
    let options = SolveOptions {
        tolerance: 1e-4,
        max_iterations: 2_000,
    };
    let mut solved = Vec::new();
    for t in [wide_csr, wide_padded, shared] {
        let mdp = Mdp::new_checked(t, 0.95).unwrap();
        let r = Reward::new_checked(&mdp, RewardKind::State, &reward).unwrap();
        let (mut v, mut q) = (vec![0.0f32; s], vec![0.0f32; s * 4]);
        let report = value_iteration(&mdp, r, &mut v, &mut q, options).unwrap();
        assert!(report.status.is_converged(), "{report:?}");
        let residual = bellman_residual(&mdp, r, &v).unwrap();
        assert!(
            residual * 0.95 / 0.05 <= report.error_bound.max(1e-4) * 1.01,
            "{residual}"
        );
        let mut policy = vec![0u8; s];
        greedy_policy(&q, 4, &mut policy).unwrap();
        solved.push((v, q, policy, report));
    }
    let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    for other in &solved[1..] {
        assert_eq!(bits(&solved[0].0), bits(&other.0));
        assert_eq!(bits(&solved[0].1), bits(&other.1));
        assert_eq!(solved[0].3, other.3);
    }
    let policy = &solved[1].2;
    // Actions N, S, E, W: west of the goal go east, south of it go north.
    let (n, e) = (0u8, 2u8);
    for x in 0..200 {
        assert_eq!(policy[grid.state(x, 120).unwrap()], e, "({x}, 120)");
    }
    for y in 0..120 {
        assert_eq!(policy[grid.state(200, y).unwrap()], n, "(200, {y})");
    }
}

/// Past 65,535 states a warm solve (`solve_near`) is value iteration from `near`'s values:
/// it costs one value iteration and gives the values, `Q` and greedy policy of
/// `value_iteration` from those values, bit for bit, and capped, it counts the iteration limit.
/// At 65,535 states (a 255 x 257 grid) it is policy iteration from `near`'s policy, as in the
/// 16-bit layouts.
#[test]
fn past_65535_states_a_warm_solve_is_value_iteration_from_the_near_values() {
    let options = SolveOptions {
        tolerance: 1e-4,
        max_iterations: 2_000,
    };
    for (width, height, past) in [(256, 256, true), (255, 257, false)] {
        let grid = GridWorld::new_checked(width, height, 0.1).unwrap();
        let s = grid.num_states();
        assert_eq!(s > MAX_STATES, past);
        let (mut next, mut prob) = (vec![[0; 4]; s], vec![[0.0; 4]; s * 4]);
        grid.build_wide_shared(&mut next, &mut prob).unwrap();
        let t = Transitions::wide_shared_checked(s, 4, &next, &prob).unwrap();
        let mdp = Mdp::new_checked(t, 0.95).unwrap();
        let problem =
            TabularLikelihood::new_checked(mdp, Tabular::new(RewardKind::State, s, 4), 1.0)
                .unwrap()
                .with_options(options, options)
                .unwrap();
        let mut near_theta = vec![0.0f32; s];
        near_theta[grid.state(200, 120).unwrap()] = 1.0;
        let mut theta = near_theta.clone();
        theta[grid.state(30, 40).unwrap()] = 0.5;
        let (mut b1, mut b2) = (WorkspaceBuffers::new(s, 4), WorkspaceBuffers::new(s, 4));
        let (mut near, mut warm) = (b1.view(s, 4), b2.view(s, 4));
        problem.solve(&near_theta, &mut near).unwrap();
        let cost = problem.solve_near(&theta, &near, &mut warm).unwrap();
        if !past {
            assert!(cost.policy_evaluations > 0, "{width}x{height}: {cost:?}");
            continue;
        }
        let (mut v, mut q) = (near.values().to_vec(), vec![0.0f32; s * 4]);
        let r = Reward::new_checked(&mdp, RewardKind::State, &theta).unwrap();
        let report = value_iteration(&mdp, r, &mut v, &mut q, options).unwrap();
        assert!(report.status.is_converged(), "{report:?}");
        assert_eq!(cost, Cost::value_iteration(report.iterations), "{report:?}");
        let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(warm.values()), bits(&v));
        assert_eq!(bits(warm.q()), bits(&q));
        let mut policy = vec![0u8; s];
        greedy_policy(&q, 4, &mut policy).unwrap();
        assert_eq!(warm.policy(), &policy[..]);
        // The new reward's pull: east of the old goal's column, (31, 40) goes west to it.
        assert_eq!(policy[grid.state(31, 40).unwrap()], 3);
        // Capped at 3 sweeps: the cost counts the iteration limit.
        let capped = SolveOptions {
            max_iterations: 3,
            ..options
        };
        let problem = problem.with_options(capped, options).unwrap();
        let cost = problem.solve_near(&theta, &near, &mut warm).unwrap();
        let limited = Cost {
            iteration_limits: 1,
            ..Cost::value_iteration(3)
        };
        assert_eq!(cost, limited);
    }
}

/// Past 65,535 states each of PolicyWalk's proposals is solved by value iteration from the
/// current values, and the report counts it a full solve.
#[test]
fn past_65535_states_every_policy_walk_proposal_is_a_full_solve() {
    let grid = GridWorld::new_checked(256, 256, 0.1).unwrap();
    let s = grid.num_states();
    let (mut next, mut prob) = (vec![[0; 4]; s], vec![[0.0; 4]; s * 4]);
    grid.build_wide_shared(&mut next, &mut prob).unwrap();
    let t = Transitions::wide_shared_checked(s, 4, &next, &prob).unwrap();
    let mdp = Mdp::new_checked(t, 0.95).unwrap();
    let options = SolveOptions {
        tolerance: 1e-3,
        max_iterations: 2_000,
    };
    let problem = TabularLikelihood::new_checked(mdp, Tabular::new(RewardKind::State, s, 4), 1.0)
        .unwrap()
        .with_options(options, options)
        .unwrap();
    let pairs = [Pair {
        state: grid.state(10, 10).unwrap() as StateId,
        action: 2,
    }];
    let demo = Demonstration::new_checked(&mdp, &pairs).unwrap();
    let prior = BoxPrior::uniform(-1.0, 1.0).unwrap();
    let posterior = LogPosterior::new_checked(&problem, &prior, demo).unwrap();
    let (mut theta, mut proposal_theta) = (vec![0.0f32; s], vec![0.0f32; s]);
    let (mut b1, mut b2) = (WorkspaceBuffers::new(s, 4), WorkspaceBuffers::new(s, 4));
    let (mut current, mut proposal) = (b1.view(s, 4), b2.view(s, 4));
    let mut walk = PolicyWalk::new_checked(
        posterior,
        WalkStep::Uniform(0.25),
        &mut current,
        &mut proposal,
        &mut theta,
        &mut proposal_theta,
    )
    .unwrap();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(3);
    for _ in 0..4 {
        walk.step(&mut rng).unwrap();
    }
    let report = walk.report();
    let proposals = report.steps - report.off_box;
    assert!(proposals > 0, "{report:?}");
    assert_eq!(report.full_solves, 1 + proposals, "{report:?}");
    assert_eq!(report.cost.value_iterations, 1 + proposals, "{report:?}");
    assert_eq!(report.cost.policy_evaluations, 0, "{report:?}");
}

/// The states of the core's blocked order (`solve/gauss_seidel.rs`), taken by the sweeps of
/// an MDP past [`MAX_STATES`] states: each run of this many in turn, its evens, then its odds.
const ORDER_BLOCK: usize = 16;

/// The states `0..n` in the sweeps' order: the evens, then the odds, of each run of `block`.
fn sweep_order(n: usize, block: usize) -> Vec<usize> {
    let starts = (0..n).step_by(block);
    let halves = |first: usize| {
        let end = (first + block).min(n);
        (first..end).step_by(2).chain((first + 1..end).step_by(2))
    };
    starts.flat_map(halves).collect()
}

/// One Gauss-Seidel sweep of `v` state by state in `order`, in `f32` as the core's sums:
/// `update(x, v)` is state `x`'s new value from the values so far.
fn reference_sweep(order: &[usize], v: &mut [f32], update: impl Fn(usize, &[f32]) -> f32) {
    for &x in order {
        v[x] = update(x, v);
    }
}

/// Policy evaluation's update of state `x` under action `a` (row `pairs`): the other
/// states' expectation in the row's order and the self-loop solved, without the division
/// when it is by 1.
fn evaluation_update(pairs: &[(usize, f32)], x: usize, r: f32, gamma: f32, v: &[f32]) -> f32 {
    let (mut off_self, mut stay) = (0.0f32, 0.0f32);
    for &(y, p) in pairs {
        if y == x {
            stay += p;
        } else {
            off_self += p * v[y];
        }
    }
    let divisor = 1.0 - gamma * stay.min(1.0);
    let numerator = r + gamma * off_self;
    if divisor == 1.0 {
        numerator
    } else {
        numerator / divisor
    }
}

/// Value iteration's update of state `x` (its rows `rows`, a reward `r(a)` of each action):
/// the largest `r(a) + gamma E_a`, each expectation in its row's order.
fn bellman_update(
    rows: &[Vec<(usize, f32)>],
    r: impl Fn(usize) -> f32,
    gamma: f32,
    v: &[f32],
) -> f32 {
    let mut best = f32::NEG_INFINITY;
    for (a, pairs) in rows.iter().enumerate() {
        let e = pairs.iter().fold(0.0f32, |acc, &(y, p)| acc + p * v[y]);
        let q = r(a) + gamma * e;
        if q > best {
            best = q;
        }
    }
    best
}

/// Past [`MAX_STATES`] states, two sweeps of policy evaluation and of value iteration in
/// the wide layouts (CSR, padded, shared) have the bits of the state-by-state reference in the blocked order
/// (each run of [`ORDER_BLOCK`] states in turn, its evens before its odds; the last run
/// short), not those of the plain order (all the evens, then all the odds), on a random MDP
/// whose states' rows share four distinct next states (a self-loop in about a quarter of the
/// states), each row its own probabilities, a random
/// start, policy and reward of either kind.
#[test]
fn past_65535_states_the_sweeps_take_the_blocked_order() {
    let (s, a_n, gamma) = (MAX_STATES + 3001, 2, 0.9f32);
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(65_536);
    let mut below = |n: usize| (rng.next_u64() % n as u64) as usize;
    let mut rows: Vec<Vec<(usize, f32)>> = Vec::with_capacity(s * a_n);
    for x in 0..s {
        // The state's next states, which its rows share.
        let mut next = if below(4) == 0 { vec![x] } else { vec![] };
        while next.len() < PADDED_WIDTH {
            let y = below(s);
            if !next.contains(&y) {
                next.push(y);
            }
        }
        for _ in 0..a_n {
            let weights: Vec<f32> = (0..PADDED_WIDTH)
                .map(|_| 1.0 + below(1000) as f32)
                .collect();
            let total: f32 = weights.iter().sum();
            let row = next.iter().copied();
            rows.push(row.zip(weights.iter().map(|w| w / total)).collect());
        }
    }
    let policy: Vec<u8> = (0..s).map(|_| below(a_n) as u8).collect();
    let start: Vec<f32> = (0..s).map(|_| below(2001) as f32 / 1000.0 - 1.0).collect();
    let reward: Vec<f32> = (0..s * a_n)
        .map(|_| below(2001) as f32 / 1000.0 - 1.0)
        .collect();
    let run_end: Vec<u32> = (1..=rows.len())
        .map(|k| (k * PADDED_WIDTH) as u32)
        .collect();
    let next: Vec<u32> = rows.iter().flatten().map(|&(y, _)| y as u32).collect();
    let prob: Vec<f32> = rows.iter().flatten().map(|&(_, p)| p).collect();
    let padded_next: Vec<[u32; PADDED_WIDTH]> = next.as_chunks().0.to_vec();
    let padded_prob: Vec<[f32; PADDED_WIDTH]> = prob.as_chunks().0.to_vec();
    let shared_next: Vec<[u32; PADDED_WIDTH]> = padded_next.iter().step_by(a_n).copied().collect();
    let layouts = [
        Transitions::wide_checked(s, a_n, &run_end, &next, &prob).unwrap(),
        Transitions::wide_padded_checked(s, a_n, &padded_next, &padded_prob).unwrap(),
        Transitions::wide_shared_checked(s, a_n, &shared_next, &padded_prob).unwrap(),
    ];
    let twice = SolveOptions {
        tolerance: 1e-6,
        max_iterations: 2,
    };
    let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    let (blocked, plain) = (sweep_order(s, ORDER_BLOCK), sweep_order(s, s));
    for kind in [RewardKind::State, RewardKind::StateAction] {
        let r = &reward[..kind.len(s, a_n)];
        let r_of = |x: usize, a: usize| match kind {
            RewardKind::State => r[x],
            RewardKind::StateAction => r[x * a_n + a],
        };
        let evaluation = |x: usize, v: &[f32]| {
            let a = usize::from(policy[x]);
            evaluation_update(&rows[x * a_n + a], x, r_of(x, a), gamma, v)
        };
        let bellman = |x: usize, v: &[f32]| {
            bellman_update(&rows[x * a_n..(x + 1) * a_n], |a| r_of(x, a), gamma, v)
        };
        let twice_in = |order: &[usize], update: &dyn Fn(usize, &[f32]) -> f32| {
            let mut v = start.clone();
            reference_sweep(order, &mut v, update);
            reference_sweep(order, &mut v, update);
            bits(&v)
        };
        let want_evaluation = twice_in(&blocked, &evaluation);
        let want_bellman = twice_in(&blocked, &bellman);
        assert_ne!(want_evaluation, twice_in(&plain, &evaluation), "{kind:?}");
        assert_ne!(want_bellman, twice_in(&plain, &bellman), "{kind:?}");
        for t in layouts {
            let mdp = Mdp::new_checked(t, gamma).unwrap();
            let reward = Reward::new_checked(&mdp, kind, r).unwrap();
            let mut v = start.clone();
            evaluate_policy(&mdp, reward, &policy, &mut v, twice).unwrap();
            let layout = (t.is_padded(), t.shares_next_states());
            assert!(
                bits(&v) == want_evaluation,
                "evaluation, {kind:?}, padded and shared {layout:?}"
            );
            let (mut v, mut q) = (start.clone(), vec![0.0f32; s * a_n]);
            value_iteration(&mdp, reward, &mut v, &mut q, twice).unwrap();
            assert!(
                bits(&v) == want_bellman,
                "value iteration, {kind:?}, padded and shared {layout:?}"
            );
        }
    }
}

/// Six states and five actions: action `a` moves state 0 to state `a + 1`, every other
/// state stays; state 0 reaches five states.
struct Star;

impl World for Star {
    fn num_states(&self) -> usize {
        6
    }

    fn action_names(&self) -> &'static [&'static str] {
        &["a", "b", "c", "d", "e"]
    }

    fn successors(&self, state: usize, action: usize) -> Successors {
        match self.step(state, action) {
            Some(y) => Successors::single(y),
            None => Successors::EMPTY,
        }
    }

    fn step(&self, state: usize, action: usize) -> Option<usize> {
        match (state, action) {
            (0, a) if a < 5 => Some(a + 1),
            (x, a) if x < 6 && a < 5 => Some(x),
            _ => None,
        }
    }
}
