//! Solver benchmarks on slippery grid worlds (slip 0.1, gamma 0.95, eps 1e-6).
//!
//! For 10x10, 32x32 and 64x64 grids with a seeded random state reward in [-1, 1], each in the
//! CSR layout (`10x10`), the chunked one (`10x10c`) and the padded one (`10x10p`):
//!
//! - `sweep/NxN`: one Bellman sweep (`ValueIteration::step`); the throughput is in transition
//!   nonzeros, so criterion's elements/s is nonzeros per second per sweep;
//! - `solve/cold/NxN`: a whole value iteration from `V = 0`;
//! - `solve/warm_spot/NxN`, `solve/warm_noise/NxN`: a whole value iteration started from the
//!   solution of the base reward, after `+0.01` on five random states (`spot`) or after
//!   scaling every state's reward by `1 + U(-0.01, 0.01)` (`noise`);
//! - `gradient/*/NxN`: one `TabularLikelihood::gradient` (tabular state reward, 20 random demonstration
//!   pairs, eta 5) at a solved point, the adjoint started from zero (`cold`), from the adjoint
//!   of the base reward (`warm_spot`, `warm_noise`), or from its own converged value
//!   (`repeat`).
//!
//! A solve that ends at `max_iterations` (an `f32` limit cycle above the precision floor can do
//! that) is timed once in the summary and skipped by criterion.
//!
//! Before criterion runs, a summary table is printed from a separate timing with
//! `std::time::Instant`: ns per sweep and per nonzero, sweep counts of the cold and warm
//! solves and adjoint iteration counts, so the derived figures need no arithmetic.
//!
//! The same sweeps and cold solves on random sparse MDPs in the CSR and the chunked layouts
//! (`solve/random.rs`), the two layouts' results checked bit for bit, follow in a second
//! table.
//!
//! The parallel solve (`active_irl::parallel`) on the largest grids at 1 and 2 threads, and a
//! STREAM-like triad over the bytes of one sweep (`solve/parallel.rs`), follow in a third and
//! a fourth table.
//!
//! Run with `cargo bench -p active-irl --bench solve` (a filter after `--` selects benchmarks;
//! `-- --summary-only` prints the tables and skips criterion; `-- --parallel-only` prints only
//! the parallel and the triad tables, `-- --random-only` only the random MDPs' table).

#[path = "solve/random.rs"]
mod random;
#[path = "common/random_rows.rs"]
mod random_rows;
#[path = "solve/parallel.rs"]
mod threads;

use active_irl_core::StateId;
use std::hint::black_box;
use std::time::{Duration, Instant};

use active_irl_core::mdp::PADDED_WIDTH;
use active_irl_core::solve::{ValueIteration, value_iteration};
use active_irl_core::worlds::{GridWorld, World};
use active_irl_core::{
    Demonstration, Mdp, Pair, Reward, RewardKind, SolveOptions, SolveReport, SolveStatus, Tabular,
    TabularLikelihood, Transitions, WorkspaceMut,
};
use criterion::{BenchmarkId, Criterion, Throughput};
use rand_core::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use random::{Chunks, Layout, bench_random_sweep, print_random_summary, random_mdps};
use random_rows::index;

const SIDES: [usize; 3] = [10, 32, 64];
const SLIP: f32 = 0.1;
const GAMMA: f32 = 0.95;
const OPTIONS: SolveOptions = SolveOptions {
    tolerance: 1e-6,
    max_iterations: 100_000,
};
const DEMO_PAIRS: usize = 20;
const ETA: f32 = 5.0;
/// How many states get `+PERTURBATION` for the warm starts.
const PERTURBED_STATES: usize = 5;
const PERTURBATION: f32 = 0.01;
/// The relative noise of the other warm start.
const NOISE: f32 = 0.01;

/// A benchmark variant: its label, the reward (or theta) and the warm start (`None`: zeros for
/// a solve, the previous result for a gradient).
type Variant<'a> = (&'static str, &'a [f32], Option<&'a [f32]>);

/// A uniform `f32` in `[0, 1)` from the top 24 bits.
fn unit(rng: &mut Xoshiro256PlusPlus) -> f32 {
    (rng.next_u32() >> 8) as f32 * (1.0 / (1u32 << 24) as f32)
}

/// One grid world with its transitions, rewards and demonstration, all owned.
struct Case {
    side: usize,
    num_states: usize,
    nnz: usize,
    run_end: Vec<u32>,
    next: Vec<u16>,
    prob: Vec<f32>,
    /// The layout the solvers get: CSR, chunked (what the CLI hands the solvers for a file
    /// whose rows do not fit the padded layout) or padded (what it hands them for a grid
    /// world's file).
    layout: Layout,
    chunks: Chunks,
    padded_next: Vec<[u16; PADDED_WIDTH]>,
    padded_prob: Vec<[f32; PADDED_WIDTH]>,
    /// The base reward, uniform in [-1, 1].
    reward: Vec<f32>,
    /// `reward` with `+PERTURBATION` on `PERTURBED_STATES` random states.
    spot: Vec<f32>,
    /// `reward` with every entry scaled by `1 + U(-NOISE, NOISE)`.
    noise: Vec<f32>,
    demo: Vec<Pair>,
}

impl Case {
    fn new(side: usize, layout: Layout) -> Case {
        let grid = GridWorld::new_checked(side, side, SLIP).expect("grid");
        let num_states = grid.num_states();
        let mut run_end = vec![0u32; num_states * GridWorld::NUM_ACTIONS];
        let mut next = vec![0u16; grid.max_nonzeros()];
        let mut prob = vec![0f32; grid.max_nonzeros()];
        let nnz = grid
            .build(&mut run_end, &mut next, &mut prob)
            .expect("build");
        assert_eq!(nnz, grid.num_nonzeros());
        next.truncate(nnz);
        prob.truncate(nnz);
        let chunks = Chunks::of(&run_end, &next, &prob);
        let rows = num_states * GridWorld::NUM_ACTIONS;
        let mut padded_next = vec![[0u16; PADDED_WIDTH]; rows];
        let mut padded_prob = vec![[0f32; PADDED_WIDTH]; rows];
        grid.build_padded(&mut padded_next, &mut padded_prob)
            .expect("build padded");
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(0x5eed_0000 + side as u64);
        let reward: Vec<f32> = (0..num_states)
            .map(|_| 2.0 * unit(&mut rng) - 1.0)
            .collect();
        let mut spot = reward.clone();
        for _ in 0..PERTURBED_STATES {
            spot[index(&mut rng, num_states)] += PERTURBATION;
        }
        let noise = reward
            .iter()
            .map(|&r| r * (1.0 + NOISE * (2.0 * unit(&mut rng) - 1.0)))
            .collect();
        let demo = (0..DEMO_PAIRS)
            .map(|_| Pair {
                state: index(&mut rng, num_states) as StateId,
                action: index(&mut rng, GridWorld::NUM_ACTIONS) as u8,
            })
            .collect();
        Case {
            side,
            num_states,
            nnz,
            run_end,
            next,
            prob,
            layout,
            chunks,
            padded_next,
            padded_prob,
            reward,
            spot,
            noise,
            demo,
        }
    }

    fn name(&self) -> String {
        format!("{0}x{0}{1}", self.side, self.layout.suffix())
    }

    fn mdp(&self) -> Mdp<'_> {
        if self.layout == Layout::Chunked {
            let csr = (&self.run_end[..], &self.next[..], &self.prob[..]);
            let t = self
                .chunks
                .transitions(self.num_states, GridWorld::NUM_ACTIONS, csr);
            return Mdp::new_checked(t, GAMMA).expect("mdp");
        }
        if self.layout == Layout::Padded {
            let t = Transitions::padded_checked(
                self.num_states,
                GridWorld::NUM_ACTIONS,
                &self.padded_next,
                &self.padded_prob,
            )
            .expect("padded transitions");
            return Mdp::new_checked(t, GAMMA).expect("mdp");
        }
        let t = Transitions::new_checked(
            self.num_states,
            GridWorld::NUM_ACTIONS,
            &self.run_end,
            &self.next,
            &self.prob,
        )
        .expect("transitions");
        Mdp::new_checked(t, GAMMA).expect("mdp")
    }

    fn problem(&self) -> TabularLikelihood<'_, Tabular> {
        let mdp = self.mdp();
        let model = Tabular::new(RewardKind::State, self.num_states, GridWorld::NUM_ACTIONS);
        TabularLikelihood::new_checked(mdp, model, ETA)
            .and_then(|p| p.with_options(OPTIONS, OPTIONS))
            .expect("problem")
    }

    fn demonstration(&self) -> Demonstration<'_> {
        Demonstration::new_checked(&self.mdp(), &self.demo).expect("demo")
    }
}

/// The buffers of a value iteration: values and Q.
struct Buffers {
    values: Vec<f32>,
    q: Vec<f32>,
}

impl Buffers {
    fn new(case: &Case) -> Buffers {
        Buffers {
            values: vec![0.0; case.num_states],
            q: vec![0.0; case.num_states * GridWorld::NUM_ACTIONS],
        }
    }

    fn solve(&mut self, mdp: &Mdp<'_>, reward: &[f32]) -> SolveReport {
        let reward = Reward::state(mdp, reward).expect("reward");
        value_iteration(mdp, reward, &mut self.values, &mut self.q, OPTIONS).expect("solve")
    }
}

/// The solution of the base reward, the warm start of the perturbed solves.
fn base_values(case: &Case) -> Vec<f32> {
    let mut b = Buffers::new(case);
    let report = b.solve(&case.mdp(), &case.reward);
    assert!(report.status.is_converged(), "{}: {report:?}", case.name());
    b.values
}

/// Owned workspace storage.
struct WorkspaceData {
    floats: Vec<f32>,
    bytes: Vec<u8>,
}

impl WorkspaceData {
    fn new(case: &Case) -> WorkspaceData {
        let (s, a) = (case.num_states, GridWorld::NUM_ACTIONS);
        WorkspaceData {
            floats: vec![0.0; WorkspaceMut::f32_len(s, a)],
            bytes: vec![0; WorkspaceMut::u8_len(s)],
        }
    }

    fn view(&mut self, case: &Case) -> WorkspaceMut<'_> {
        WorkspaceMut::from_slices(
            case.num_states,
            GridWorld::NUM_ACTIONS,
            &mut self.floats,
            &mut self.bytes,
        )
        .expect("workspace")
    }
}

/// The adjoint at the base reward (the warm start of the perturbed gradients).
fn base_adjoint(case: &Case, problem: &TabularLikelihood<'_, Tabular>) -> Vec<f32> {
    let demo = case.demonstration();
    let mut data = WorkspaceData::new(case);
    let mut ws = data.view(case);
    let mut grad = vec![0.0; case.num_states];
    problem
        .solve_with_report(&case.reward, &mut ws)
        .expect("solve");
    let report = problem
        .gradient_with_report(&case.reward, &mut ws, &demo, &mut grad)
        .expect("gradient");
    assert!(report.status.is_converged(), "{}: {report:?}", case.name());
    ws.adjoint().to_vec()
}

/// The median of a few timings of `f`, each long enough to be above timer noise, in ns per
/// call.
fn time_ns(mut f: impl FnMut(), min_batch: Duration) -> f64 {
    // Find a batch size that takes at least `min_batch`.
    let mut n = 1u64;
    loop {
        let t = Instant::now();
        for _ in 0..n {
            f();
        }
        if t.elapsed() >= min_batch || n >= 1 << 30 {
            break;
        }
        n *= 2;
    }
    let mut samples: Vec<f64> = (0..7)
        .map(|_| {
            let t = Instant::now();
            for _ in 0..n {
                f();
            }
            t.elapsed().as_nanos() as f64 / n as f64
        })
        .collect();
    samples.sort_by(f64::total_cmp);
    samples[samples.len() / 2]
}

/// Times one value iteration from `start` (zeros when `None`) for `reward`, returning the
/// report and the median ns.
fn time_solve(case: &Case, reward: &[f32], start: Option<&[f32]>) -> (SolveReport, f64) {
    let mdp = case.mdp();
    let mut b = Buffers::new(case);
    let run = |b: &mut Buffers| {
        match start {
            Some(v) => b.values.copy_from_slice(v),
            None => b.values.fill(0.0),
        }
        b.solve(&mdp, black_box(reward))
    };
    let t = Instant::now();
    let report = run(&mut b);
    if report.status == SolveStatus::IterationLimit {
        // `max_iterations` sweeps: seconds per solve, so that single run is the figure.
        return (report, t.elapsed().as_nanos() as f64);
    }
    let ns = time_ns(
        || {
            black_box(run(&mut b));
        },
        Duration::from_millis(100),
    );
    (report, ns)
}

/// Times one gradient at `theta` (solved beforehand, outside the timing) with the adjoint
/// started from `start` each time, or left as the previous call's result when `None`.
fn time_gradient(
    case: &Case,
    problem: &TabularLikelihood<'_, Tabular>,
    theta: &[f32],
    start: Option<&[f32]>,
) -> (SolveReport, f64) {
    let demo = case.demonstration();
    let mut data = WorkspaceData::new(case);
    let mut ws = data.view(case);
    let mut grad = vec![0.0; case.num_states];
    problem.solve_with_report(theta, &mut ws).expect("solve");
    if start.is_none() {
        // Converge the adjoint once, so that every timed call repeats a converged one.
        problem
            .gradient_with_report(theta, &mut ws, &demo, &mut grad)
            .expect("gradient");
    }
    let mut run = |ws: &mut WorkspaceMut<'_>| {
        if let Some(mu) = start {
            ws.set_adjoint(mu).expect("adjoint");
        }
        problem
            .gradient_with_report(black_box(theta), ws, &demo, &mut grad)
            .expect("gradient")
    };
    let report = run(&mut ws);
    let ns = time_ns(
        || {
            black_box(run(&mut ws));
        },
        Duration::from_millis(100),
    );
    (report, ns)
}

/// The nonzeros of the rows of the greedy policy of `reward` (what one adjoint iteration
/// reads).
fn policy_nonzeros(case: &Case, problem: &TabularLikelihood<'_, Tabular>, reward: &[f32]) -> usize {
    let mut data = WorkspaceData::new(case);
    let mut ws = data.view(case);
    problem.solve_with_report(reward, &mut ws).expect("solve");
    let t = *problem.mdp().transitions();
    ws.policy()
        .iter()
        .enumerate()
        .map(|(x, &a)| t.run(x, a as usize).expect("run").0.len())
        .sum()
}

/// Prints the solve and gradient tables, each followed by a blank line.
fn print_summary(cases: &[Case]) {
    print_solve_summary(cases);
    println!();
    print_gradient_summary(cases);
    println!();
}

/// The solve table: one sweep, and the cold and warm solves of each case.
fn print_solve_summary(cases: &[Case]) {
    println!(
        "solve summary: slip {SLIP}, gamma {GAMMA}, eps {}, stop rule max|dV| <= {:.3e}; \
         times are medians of 7 timed batches of >= 100 ms",
        OPTIONS.tolerance,
        active_irl_core::solve::stop_threshold(OPTIONS.tolerance, GAMMA)
    );
    println!(
        "warm starts: from V* of the base reward, after `spot` (+{PERTURBATION} on \
         {PERTURBED_STATES} random states) or `noise` (every r(x) times 1 + U(-{NOISE}, {NOISE}))"
    );
    println!(
        "{:>6} {:>6} {:>7} | {:>9} {:>7} | {:>9} {:>6} | {:>9} {:>6} | {:>9} {:>6} | status",
        "grid",
        "states",
        "nnz",
        "sweep ns",
        "ns/nnz",
        "cold us",
        "sweeps",
        "spot us",
        "sweeps",
        "noise us",
        "sweeps"
    );
    for case in cases {
        let mdp = case.mdp();
        let reward = Reward::state(&mdp, &case.reward).expect("reward");
        let mut b = Buffers::new(case);
        let mut vi = ValueIteration::new_checked(&mdp, reward, &mut b.values, &mut b.q, OPTIONS)
            .expect("value iteration");
        let sweep = time_ns(
            || {
                black_box(vi.step());
            },
            Duration::from_millis(100),
        );
        let base = base_values(case);
        let (cold, cold_ns) = time_solve(case, &case.reward, None);
        let (spot, spot_ns) = time_solve(case, &case.spot, Some(&base));
        let (noise, noise_ns) = time_solve(case, &case.noise, Some(&base));
        println!(
            "{:>6} {:>6} {:>7} | {:>9.0} {:>7.3} | {:>9.1} {:>6} | {:>9.1} {:>6} | {:>9.1} {:>6} | \
             {} {} {}",
            case.name(),
            case.num_states,
            case.nnz,
            sweep,
            sweep / case.nnz as f64,
            cold_ns / 1e3,
            cold.iterations,
            spot_ns / 1e3,
            spot.iterations,
            noise_ns / 1e3,
            noise.iterations,
            cold.status.as_str(),
            spot.status.as_str(),
            noise.status.as_str()
        );
    }
}

/// The gradient table: the adjoint's cold, warm and repeated solves of each case.
fn print_gradient_summary(cases: &[Case]) {
    println!(
        "gradient summary: tabular state reward, {DEMO_PAIRS} random pairs, eta {ETA}, adjoint \
         tolerance {}; the MDP solve is outside the timing",
        OPTIONS.tolerance
    );
    println!(
        "adjoint from zero (cold), from the base reward's adjoint after `spot` or `noise` \
         (warm), or from its own converged value (repeat)"
    );
    println!(
        "{:>6} {:>7} | {:>9} {:>6} | {:>9} {:>6} | {:>9} {:>6} | {:>9} {:>6} | {:>8} {:>8} | status",
        "grid",
        "pi nnz",
        "cold us",
        "iters",
        "spot us",
        "iters",
        "noise us",
        "iters",
        "repeat us",
        "iters",
        "ns/iter",
        "ns/pinnz"
    );
    for case in cases {
        let problem = case.problem();
        let mu0 = base_adjoint(case, &problem);
        let zeros = vec![0.0; case.num_states];
        let (cold, cold_ns) = time_gradient(case, &problem, &case.spot, Some(&zeros));
        let (spot, spot_ns) = time_gradient(case, &problem, &case.spot, Some(&mu0));
        let (noise, noise_ns) = time_gradient(case, &problem, &case.noise, Some(&mu0));
        let (repeat, repeat_ns) = time_gradient(case, &problem, &case.spot, None);
        // The cost of one adjoint iteration: cold minus repeat, over the extra iterations.
        let per_iter = (cold_ns - repeat_ns) / (cold.iterations - repeat.iterations).max(1) as f64;
        let pi_nnz = policy_nonzeros(case, &problem, &case.spot);
        println!(
            "{:>6} {:>7} | {:>9.1} {:>6} | {:>9.1} {:>6} | {:>9.1} {:>6} | {:>9.1} {:>6} | \
             {:>8.0} {:>8.3} | {} {} {} {}",
            case.name(),
            pi_nnz,
            cold_ns / 1e3,
            cold.iterations,
            spot_ns / 1e3,
            spot.iterations,
            noise_ns / 1e3,
            noise.iterations,
            repeat_ns / 1e3,
            repeat.iterations,
            per_iter,
            per_iter / pi_nnz as f64,
            cold.status.as_str(),
            spot.status.as_str(),
            noise.status.as_str(),
            repeat.status.as_str()
        );
    }
}

fn bench_sweep(c: &mut Criterion, cases: &[Case]) {
    let mut group = c.benchmark_group("sweep");
    group
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2));
    for case in cases {
        let mdp = case.mdp();
        let reward = Reward::state(&mdp, &case.reward).expect("reward");
        let mut b = Buffers::new(case);
        let mut vi = ValueIteration::new_checked(&mdp, reward, &mut b.values, &mut b.q, OPTIONS)
            .expect("value iteration");
        group.throughput(Throughput::Elements(case.nnz as u64));
        group.bench_function(BenchmarkId::from_parameter(case.name()), |bench| {
            bench.iter(|| vi.step())
        });
    }
    group.finish();
}

fn bench_solves(c: &mut Criterion, cases: &[Case]) {
    let mut group = c.benchmark_group("solve");
    group
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(3))
        .sample_size(20);
    for case in cases {
        let mdp = case.mdp();
        let base = base_values(case);
        let mut b = Buffers::new(case);
        let variants: [Variant<'_>; 3] = [
            ("cold", &case.reward, None),
            ("warm_spot", &case.spot, Some(&base)),
            ("warm_noise", &case.noise, Some(&base)),
        ];
        for (label, reward, start) in variants {
            if let Some(v) = start {
                b.values.copy_from_slice(v);
            } else {
                b.values.fill(0.0);
            }
            let report = b.solve(&mdp, reward);
            if report.status == SolveStatus::IterationLimit {
                // Each call would run all `max_iterations` sweeps (seconds): the summary
                // table has its single timing.
                println!(
                    "solve/{label}/{}: skipped, the solve ends at the iteration limit \
                     ({report:?})",
                    case.name()
                );
                continue;
            }
            group.bench_function(BenchmarkId::new(label, case.name()), |bench| {
                bench.iter(|| {
                    match start {
                        Some(v) => b.values.copy_from_slice(v),
                        None => b.values.fill(0.0),
                    }
                    b.solve(&mdp, black_box(reward))
                })
            });
        }
    }
    group.finish();
}

fn bench_gradient(c: &mut Criterion, cases: &[Case]) {
    let mut group = c.benchmark_group("gradient");
    group
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2));
    for case in cases {
        let problem = case.problem();
        let demo = case.demonstration();
        let mu0 = base_adjoint(case, &problem);
        let zeros = vec![0.0; case.num_states];
        let variants: [Variant<'_>; 4] = [
            ("cold", &case.spot, Some(&zeros)),
            ("warm_spot", &case.spot, Some(&mu0)),
            ("warm_noise", &case.noise, Some(&mu0)),
            ("repeat", &case.spot, None),
        ];
        for (label, theta, start) in variants {
            let mut data = WorkspaceData::new(case);
            let mut ws = data.view(case);
            let mut grad = vec![0.0; case.num_states];
            problem.solve_with_report(theta, &mut ws).expect("solve");
            problem
                .gradient_with_report(theta, &mut ws, &demo, &mut grad)
                .expect("gradient");
            group.bench_function(BenchmarkId::new(label, case.name()), |bench| {
                bench.iter(|| {
                    if let Some(mu) = start {
                        ws.set_adjoint(mu).expect("adjoint");
                    }
                    problem.gradient_with_report(black_box(theta), &mut ws, &demo, &mut grad)
                })
            });
        }
    }
    group.finish();
}

fn main() {
    // Each grid in the CSR layout, the chunked one (`10x10c`) and the padded one (`10x10p`).
    let cases: Vec<Case> = [Layout::Csr, Layout::Chunked, Layout::Padded]
        .into_iter()
        .flat_map(|layout| SIDES.iter().map(move |&side| Case::new(side, layout)))
        .collect();
    // `cargo bench` passes `--bench`; without it (`cargo test --benches`) criterion runs each
    // benchmark once as a test, and the timed summary is skipped.
    let args: Vec<String> = std::env::args().collect();
    if args.iter().any(|a| a == "--parallel-only") {
        threads::print_parallel_summary();
        return;
    }
    let randoms = random_mdps();
    if args.iter().any(|a| a == "--random-only") {
        print_random_summary(&randoms);
        return;
    }
    if args.iter().any(|a| a == "--summary-only") {
        print_summary(&cases);
        print_random_summary(&randoms);
        threads::print_parallel_summary();
        return;
    }
    if args.iter().any(|a| a == "--bench") {
        print_summary(&cases);
        print_random_summary(&randoms);
        threads::print_parallel_summary();
    }
    let mut c = Criterion::default().configure_from_args();
    bench_sweep(&mut c, &cases);
    bench_random_sweep(&mut c, &randoms);
    bench_solves(&mut c, &cases);
    bench_gradient(&mut c, &cases);
    c.final_summary();
}
