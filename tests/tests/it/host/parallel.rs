//! Value iteration on several threads (`active_irl::parallel`) against the core's: one thread
//! gives `solve::value_iteration`'s values, `Q` and report bit for bit (grid worlds in the
//! padded and the CSR layouts, a random CSR MDP, both reward kinds, cold and warm starts, the
//! iteration limit, a 300x300 grid past 65,535 states in the wide padded layout); 2, 3 and 4 threads give values within the tolerance of the core's
//! (64x64 and 255x255 grids, a random CSR MDP), the bits of the blocks swept over the sweep
//! before on one thread, the same bits on every run and for every thread count up to the blocks, the residual of all the blocks, and the core's errors; the
//! blocks cover the states in aligned ranges; `parallel::Threads` lent to a likelihood past
//! 65,535 states solves its values (one thread the likelihood's own bits, two within the
//! tolerance, `Q` their backup).

use std::cell::Cell;
use std::num::NonZeroUsize;

use active_irl::parallel::{self, BLOCK_ALIGN, BLOCKS, NONZEROS_PER_THREAD};
use active_irl_core::solve::{self, BlockSweep, StopRule, q_from_values, value_iteration};
use active_irl_core::{
    Error, Field, Mdp, Reward, RewardKind, SolveOptions, SolveStatus, Tabular, TabularLikelihood,
};
use active_irl_tests::WorkspaceBuffers;
use active_irl_tests::strategies::{
    PaddedGrid as Grid, WidePaddedGrid, seeded_random_mdp, seeded_reward,
};

const OPTIONS: SolveOptions = SolveOptions {
    tolerance: 1e-4,
    max_iterations: 100_000,
};

fn threads(n: usize) -> NonZeroUsize {
    NonZeroUsize::new(n).unwrap()
}

fn bits(v: &[f32]) -> Vec<u32> {
    v.iter().map(|x| x.to_bits()).collect()
}

/// The parallel solve on `t` threads from `start`: the values and the report.
fn on_threads(
    mdp: &Mdp<'_>,
    reward: Reward<'_>,
    start: &[f32],
    options: SolveOptions,
    t: usize,
) -> (Vec<f32>, parallel::ParallelReport) {
    let mut v = start.to_vec();
    let report = parallel::value_iteration(mdp, reward, &mut v, options, threads(t)).unwrap();
    (v, report)
}

/// The core's solve from `start`: the values, `Q` and the report.
fn core_solve(
    mdp: &Mdp<'_>,
    reward: Reward<'_>,
    start: &[f32],
    options: SolveOptions,
) -> (Vec<f32>, Vec<f32>, solve::SolveReport) {
    let mut v = start.to_vec();
    let mut q = vec![0.0; mdp.num_states() * mdp.num_actions()];
    let report = value_iteration(mdp, reward, &mut v, &mut q, options).unwrap();
    (v, q, report)
}

#[test]
fn one_thread_gives_the_cores_value_iteration_bit_for_bit() {
    let (grid, small, random) = (Grid::new(64), Grid::new(10), seeded_random_mdp(700, 3));
    let mdps = [
        ("64x64 padded", grid.padded()),
        ("64x64 csr", grid.csr.mdp()),
        ("10x10 padded", small.padded()),
        ("random csr", random.mdp()),
    ];
    let capped = SolveOptions {
        max_iterations: 7,
        ..OPTIONS
    };
    let floor = SolveOptions {
        tolerance: 1e-9,
        ..OPTIONS
    };
    for (name, mdp) in &mdps {
        for kind in [RewardKind::State, RewardKind::StateAction] {
            let r = seeded_reward(mdp, kind, 1);
            let reward = Reward::new_checked(mdp, kind, &r).unwrap();
            let zeros = vec![0.0; mdp.num_states()];
            let warm = seeded_reward(mdp, RewardKind::State, 2);
            for (start, options) in [
                (&zeros, OPTIONS),
                (&warm, OPTIONS),
                (&zeros, capped),
                (&zeros, floor),
            ] {
                let what = format!("{name}, {kind:?}, {options:?}");
                let (v, q, report) = core_solve(mdp, reward, start, options);
                let (pv, parallel) = on_threads(mdp, reward, start, options, 1);
                assert_eq!(parallel.threads, 1, "{what}");
                assert_eq!(parallel.report, report, "{what}");
                assert_eq!(bits(&pv), bits(&v), "{what}");
                let mut pq = vec![0.0; q.len()];
                q_from_values(mdp, reward, &pv, &mut pq).unwrap();
                assert_eq!(bits(&pq), bits(&q), "{what}");
            }
        }
    }
}

/// Loose enough that every solve ends at its certificate (`1e-4` meets the `f32` floor on
/// the grids).
const CERTIFIED: SolveOptions = SolveOptions {
    tolerance: 1e-3,
    max_iterations: 100_000,
};

/// Past 65,535 states (the wide padded and the shared layouts, whose sweeps take the
/// even/odd order block by block): one thread gives the core's bits, two and three stay
/// within the tolerance.
#[test]
fn a_grid_past_65535_states_on_one_thread_and_more() {
    let grid = WidePaddedGrid::new(300);
    for mdp in [grid.mdp(), grid.shared_mdp()] {
        past_65535_states_on_threads(&mdp);
    }
}

fn past_65535_states_on_threads(mdp: &Mdp<'_>) {
    let (mdp, s) = (*mdp, mdp.num_states());
    let r = seeded_reward(&mdp, RewardKind::State, 12);
    let reward = Reward::state(&mdp, &r).unwrap();
    let zeros = vec![0.0; s];
    let (v, q, report) = core_solve(&mdp, reward, &zeros, CERTIFIED);
    let (pv, one) = on_threads(&mdp, reward, &zeros, CERTIFIED, 1);
    assert_eq!(one.report, report);
    assert_eq!(bits(&pv), bits(&v));
    let mut pq = vec![0.0; q.len()];
    q_from_values(&mdp, reward, &pv, &mut pq).unwrap();
    assert_eq!(bits(&pq), bits(&q));
    for t in [2, 3] {
        let (pv, many) = on_threads(&mdp, reward, &zeros, CERTIFIED, t);
        assert_eq!(many.report.status, SolveStatus::Converged, "{t} threads");
        let gap = v
            .iter()
            .zip(&pv)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f32::max);
        assert!(gap <= CERTIFIED.tolerance, "{t} threads: {gap}");
    }
}

#[test]
fn more_threads_stay_within_the_tolerance_of_one() {
    let (grid, large, random) = (Grid::new(64), Grid::new(255), seeded_random_mdp(3_000, 3));
    let mdps = [
        ("64x64 padded", grid.padded()),
        ("64x64 csr", grid.csr.mdp()),
        ("255x255 padded", large.padded()),
        ("random csr", random.mdp()),
    ];
    for (name, mdp) in &mdps {
        let r = seeded_reward(mdp, RewardKind::State, 4);
        let reward = Reward::state(mdp, &r).unwrap();
        let zeros = vec![0.0; mdp.num_states()];
        let (v, _, report) = core_solve(mdp, reward, &zeros, CERTIFIED);
        assert_eq!(report.status, SolveStatus::Converged, "{name}");
        for t in [2, 3, 4] {
            let what = format!("{name}, {t} threads");
            let (pv, parallel) = on_threads(mdp, reward, &zeros, CERTIFIED, t);
            assert_eq!(parallel.threads, t, "{what}");
            // Both converged: each within eps / 2 of V*, so within eps of each other.
            assert_eq!(parallel.report.status, SolveStatus::Converged, "{what}");
            assert!(
                parallel.report.error_bound <= CERTIFIED.tolerance / 2.0,
                "{what}"
            );
            let gap = v
                .iter()
                .zip(&pv)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f32::max);
            assert!(gap <= CERTIFIED.tolerance, "{what}: {gap}");
            // The sweeps read stale blocks: another iterate than one thread's.
            assert_ne!(bits(&pv), bits(&v), "{what}");
        }
    }
}

/// The blocks do not depend on the thread count from 2 to `BLOCKS`, nor the result on which
/// thread sweeps which block: every count gives the same bits (and one thread the core's).
#[test]
fn every_thread_count_from_two_gives_the_same_bits() {
    let grid = Grid::new(64);
    let mdp = grid.padded();
    let r = seeded_reward(&mdp, RewardKind::State, 10);
    let reward = Reward::state(&mdp, &r).unwrap();
    let zeros = vec![0.0; mdp.num_states()];
    let (two, report) = on_threads(&mdp, reward, &zeros, OPTIONS, 2);
    for t in [3, 4, 7, BLOCKS] {
        let (again, again_report) = on_threads(&mdp, reward, &zeros, OPTIONS, t);
        assert_eq!(again_report.threads, t);
        assert_eq!(again_report.report, report.report, "{t} threads");
        assert_eq!(bits(&again), bits(&two), "{t} threads");
    }
    // More threads than the blocks: as many blocks as threads, another iterate.
    let (many, many_report) = on_threads(&mdp, reward, &zeros, OPTIONS, BLOCKS + 1);
    assert_eq!(many_report.threads, BLOCKS + 1);
    assert_ne!(bits(&many), bits(&two));
}

/// The scheme the threads run, on one thread: each sweep, every block of [`BLOCKS`] swept
/// by the core's [`BlockSweep`] over a copy of the values of the sweep before (its own
/// states in place), the swept blocks put together, the largest block residual recorded.
fn blocks_over_the_sweep_before(
    mdp: &Mdp<'_>,
    reward: Reward<'_>,
    start: &[f32],
    options: SolveOptions,
) -> (Vec<f32>, solve::SolveReport) {
    let mut stop = StopRule::new_checked(mdp, &reward, start, options).unwrap();
    let sweeps: Vec<BlockSweep<'_>> = parallel::blocks(mdp.num_states(), threads(BLOCKS))
        .into_iter()
        .map(|states| BlockSweep::new_checked(mdp, reward, states).unwrap())
        .collect();
    let mut v = start.to_vec();
    loop {
        let mut next = v.clone();
        let mut residual = 0.0f32;
        for sweep in &sweeps {
            let mut copy = v.clone();
            let r = sweep.sweep(Cell::from_mut(&mut copy[..]).as_slice_of_cells());
            residual = residual.max(r.unwrap());
            next[sweep.states()].copy_from_slice(&copy[sweep.states()]);
        }
        v = next;
        stop.record(residual, || solve::max_abs(&v));
        if let Some(status) = stop.status() {
            return (v, stop.report(status));
        }
    }
}

/// Whichever thread sweeps a block and whatever its copy of the values held before, the block
/// reads the values of the sweep before: 2 and 3 threads give the bits of the scheme run on
/// one thread (a grid whose blocks span several of the pieces a thread refreshes, past 65,535
/// states in the shared layout too, and a random MDP whose rows read every block).
#[test]
fn threads_give_the_bits_of_the_blocks_swept_over_the_sweep_before() {
    let (grid, wide, random) = (
        Grid::new(255),
        WidePaddedGrid::new(300),
        seeded_random_mdp(2_000, 3),
    );
    for (name, mdp) in [
        ("255x255", grid.padded()),
        ("300x300 shared", wide.shared_mdp()),
        ("random", random.mdp()),
    ] {
        let r = seeded_reward(&mdp, RewardKind::State, 8);
        let reward = Reward::state(&mdp, &r).unwrap();
        let zeros = vec![0.0; mdp.num_states()];
        let (v, report) = blocks_over_the_sweep_before(&mdp, reward, &zeros, OPTIONS);
        for t in [2, 3] {
            let (pv, parallel) = on_threads(&mdp, reward, &zeros, OPTIONS, t);
            assert_eq!(parallel.report, report, "{name}, {t} threads");
            assert_eq!(bits(&pv), bits(&v), "{name}, {t} threads");
        }
    }
}

#[test]
fn a_thread_count_gives_the_same_bits_on_every_run() {
    let grid = Grid::new(64);
    let random = seeded_random_mdp(2_000, 3);
    for mdp in [grid.padded(), random.mdp()] {
        let r = seeded_reward(&mdp, RewardKind::StateAction, 6);
        let reward = Reward::state_action(&mdp, &r).unwrap();
        let zeros = vec![0.0; mdp.num_states()];
        for t in [2, 3] {
            let (first, report) = on_threads(&mdp, reward, &zeros, OPTIONS, t);
            for _ in 0..4 {
                let (again, again_report) = on_threads(&mdp, reward, &zeros, OPTIONS, t);
                assert_eq!(again_report, report);
                assert_eq!(bits(&again), bits(&first));
            }
        }
    }
}

/// The report's residual is the largest change of any block's state in the last sweep, its
/// bound the certificate of that, and the iteration limit stops after that many sweeps.
#[test]
fn the_residual_is_all_the_blocks_and_the_limit_is_kept() {
    let grid = Grid::new(64);
    let mdp = grid.padded();
    let r = seeded_reward(&mdp, RewardKind::State, 8);
    let reward = Reward::state(&mdp, &r).unwrap();
    let zeros = vec![0.0; mdp.num_states()];
    for t in [2, 4] {
        for k in [1, 5, 30] {
            let limit = |k| SolveOptions {
                max_iterations: k,
                ..OPTIONS
            };
            let (before, _) = on_threads(&mdp, reward, &zeros, limit(k), t);
            let (after, done) = on_threads(&mdp, reward, &zeros, limit(k + 1), t);
            assert_eq!(done.report.status, SolveStatus::IterationLimit);
            assert_eq!(done.report.iterations, k + 1);
            let change = before
                .iter()
                .zip(&after)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f32::max);
            assert_eq!(done.report.residual.to_bits(), change.to_bits(), "{t} {k}");
            let gamma = mdp.gamma();
            let bound = gamma / (1.0 - gamma) * change;
            assert_eq!(
                done.report.error_bound.to_bits(),
                bound.to_bits(),
                "{t} {k}"
            );
        }
    }
}

#[test]
fn the_parallel_solve_refuses_what_the_core_refuses() {
    let grid = Grid::new(20);
    let mdp = grid.padded();
    let r = seeded_reward(&mdp, RewardKind::State, 8);
    let reward = Reward::state(&mdp, &r).unwrap();
    let mut short = vec![0.0; 399];
    let e = parallel::value_iteration(&mdp, reward, &mut short, OPTIONS, threads(2));
    assert!(
        matches!(
            e,
            Err(Error::Shape {
                field: Field::Values,
                ..
            })
        ),
        "{e:?}"
    );
    let mut v = vec![0.0; 400];
    v[7] = f32::INFINITY;
    let e = parallel::value_iteration(&mdp, reward, &mut v, OPTIONS, threads(2));
    assert_eq!(
        e,
        Err(Error::NotFinite {
            field: Field::Values,
            at: 7
        })
    );
    let bad = SolveOptions {
        tolerance: 0.0,
        ..OPTIONS
    };
    let mut v = vec![0.0; 400];
    assert!(parallel::value_iteration(&mdp, reward, &mut v, bad, threads(2)).is_err());
}

#[test]
fn the_blocks_cover_the_states_in_aligned_ranges() {
    for s in [1, 2, 15, 16, 17, 100, 4_096, 65_025, 65_535] {
        for t in [1, 2, 3, 4, 7, 64, 5_000] {
            let blocks = parallel::blocks(s, threads(t));
            assert!(
                !blocks.is_empty() && blocks.len() <= t,
                "{s} {t}: {blocks:?}"
            );
            assert_eq!(blocks.first().map(|b| b.start), Some(0), "{s} {t}");
            assert_eq!(blocks.last().map(|b| b.end), Some(s), "{s} {t}");
            for pair in blocks.windows(2) {
                assert_eq!(pair[0].end, pair[1].start, "{s} {t}");
            }
            for b in &blocks {
                assert!(
                    !b.is_empty() && b.start % BLOCK_ALIGN == 0,
                    "{s} {t}: {b:?}"
                );
            }
            // As many blocks as asked for, unless there are fewer groups of aligned states;
            // groups shared out evenly.
            let groups = s.div_ceil(BLOCK_ALIGN);
            assert_eq!(blocks.len(), t.min(groups), "{s} {t}");
            let lengths: Vec<usize> = blocks
                .iter()
                .map(|b| b.len().div_ceil(BLOCK_ALIGN))
                .collect();
            let (short, long) = (lengths.iter().min().unwrap(), lengths.iter().max().unwrap());
            assert!(long - short <= 1, "{s} {t}: {lengths:?}");
        }
    }
}

#[test]
fn a_small_mdp_is_worth_one_thread() {
    let (small, large) = (Grid::new(64), Grid::new(255));
    let (small, large) = (small.padded(), large.padded());
    assert!(small.transitions().num_nonzeros() < 2 * NONZEROS_PER_THREAD);
    assert_eq!(parallel::useful_threads(&small, threads(8)).get(), 1);
    let worth = large.transitions().num_nonzeros() / NONZEROS_PER_THREAD;
    assert!(worth >= 2);
    assert_eq!(parallel::useful_threads(&large, threads(2)).get(), 2);
    assert_eq!(parallel::useful_threads(&large, threads(64)).get(), worth);
}

/// A likelihood's cold solve with `solver` lent (or none): the values, `Q` and the report.
fn likelihood_solve(
    mdp: Mdp<'_>,
    theta: &[f32],
    solver: Option<&parallel::Threads>,
) -> (Vec<f32>, Vec<f32>, solve::SolveReport) {
    let s = mdp.num_states();
    let model = Tabular::new(RewardKind::State, s, mdp.num_actions());
    let mut problem = TabularLikelihood::new_checked(mdp, model, 1.0)
        .unwrap()
        .with_options(OPTIONS, OPTIONS)
        .unwrap();
    if let Some(solver) = solver {
        problem = problem.with_values_solver(solver);
    }
    let mut buffers = WorkspaceBuffers::new(s, mdp.num_actions());
    let mut ws = buffers.view(s, mdp.num_actions());
    let report = problem.solve_with_report(theta, &mut ws).unwrap();
    (ws.values().to_vec(), ws.q().to_vec(), report)
}

/// `parallel::Threads` lent to a likelihood past 65,535 states (a 300x300 grid in the wide
/// padded layout): one thread gives the likelihood's own solve bit for bit; two give other
/// bits, within the two solves' certificates of each other, a converged report, and `Q` the
/// backup of their values.
#[test]
fn threads_lent_to_a_likelihood_solve_its_values() {
    let grid = WidePaddedGrid::new(300);
    let mdp = grid.mdp();
    let theta = seeded_reward(&mdp, RewardKind::State, 21);
    let own = likelihood_solve(mdp, &theta, None);
    let one = likelihood_solve(mdp, &theta, Some(&parallel::Threads(threads(1))));
    assert_eq!(
        (bits(&one.0), bits(&one.1), one.2),
        (bits(&own.0), bits(&own.1), own.2)
    );
    let (values, q, report) = likelihood_solve(mdp, &theta, Some(&parallel::Threads(threads(2))));
    assert!(report.status.is_converged(), "{report:?}");
    assert_ne!(
        bits(&values),
        bits(&own.0),
        "two threads sweep in another order"
    );
    // Both within their certificates of `V*`.
    let apart = values
        .iter()
        .zip(&own.0)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0f32, f32::max);
    let bound = report.error_bound + own.2.error_bound;
    assert!(apart > 0.0 && apart <= bound, "{apart} > {bound}");
    let r = Reward::new_checked(&mdp, RewardKind::State, &theta).unwrap();
    let mut backup = vec![0.0f32; q.len()];
    q_from_values(&mdp, r, &values, &mut backup).unwrap();
    assert_eq!(bits(&q), bits(&backup));
}
