//! Value iteration on several threads (`active_irl::parallel`) on the largest grid worlds
//! (255x255 padded with 16-bit next states, 1000x1000 in the shared layout, 32-bit next
//! states once a state, as the CLI and the Python module hold it), at 1 and 2
//! threads: the time a sweep, in ns a nonzero, and the speedup; a cold solve at each thread
//! count; and a STREAM-like triad `a[i] = b[i] + s c[i]` over arrays of the bytes one sweep
//! reads (the transitions' next states and probabilities, and the values), on one thread and
//! on two, against which the sweep's effective bandwidth (those bytes over its time) is given
//! as a percentage. The runs of one table are timed back to back, round by round, and each
//! speedup is the median of the rounds' ratios, so that the machine's drift between the runs
//! cancels.

use std::hint::black_box;
use std::num::NonZeroUsize;
use std::sync::Barrier;
use std::time::{Duration, Instant};

use active_irl::parallel;
use active_irl_core::mdp::PADDED_WIDTH;
use active_irl_core::solve::ValueIteration;
use active_irl_core::worlds::GridWorld;
use active_irl_core::worlds::World;
use active_irl_core::{Mdp, Reward, SolveOptions, SolveStatus, Transitions};
use rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

use crate::{GAMMA, OPTIONS, SLIP, unit};

/// The sides of the grids timed: the largest with 16-bit next states (65,025 states), and a
/// million states with 32-bit ones. Add a side here to time it.
const SIDES: &[usize] = &[255, 1000];
/// The thread counts timed; the speedup is the first's time over the others'.
const THREADS: [usize; 2] = [1, 2];
/// The sweeps of a timed run of sweeps (a solve stopped by its iteration limit, far from the
/// stop rule: from `V = 0` the change after this many sweeps is about `gamma^60`).
const SWEEPS: u32 = 60;
/// A timed batch lasts at least this.
const BATCH: Duration = Duration::from_millis(200);

/// A grid world of the bench (slip `SLIP`, `gamma` `GAMMA`, the state reward of the other
/// tables' grids, uniform in `[-1, 1]`) in the padded layout with 16-bit next states up to
/// 65,535 states, and past that in the shared layout (`wide`: 32-bit next states, one entry
/// a state).
struct Grid {
    side: usize,
    num_states: usize,
    narrow: Vec<[u16; PADDED_WIDTH]>,
    wide: Vec<[u32; PADDED_WIDTH]>,
    prob: Vec<[f32; PADDED_WIDTH]>,
    reward: Vec<f32>,
}

impl Grid {
    fn new(side: usize) -> Grid {
        let world = GridWorld::new_checked(side, side, SLIP).expect("grid");
        let num_states = world.num_states();
        let rows = num_states * GridWorld::NUM_ACTIONS;
        let mut prob = vec![[0.0; PADDED_WIDTH]; rows];
        let (mut narrow, mut wide) = (Vec::new(), Vec::new());
        if num_states <= usize::from(u16::MAX) {
            narrow = vec![[0; PADDED_WIDTH]; rows];
            world.build_padded(&mut narrow, &mut prob).expect("padded");
        } else {
            wide = vec![[0; PADDED_WIDTH]; num_states];
            world
                .build_wide_shared(&mut wide, &mut prob)
                .expect("shared");
        }
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(0x5eed_0000 + side as u64);
        let reward = (0..num_states)
            .map(|_| 2.0 * unit(&mut rng) - 1.0)
            .collect();
        Grid {
            side,
            num_states,
            narrow,
            wide,
            prob,
            reward,
        }
    }

    fn name(&self) -> String {
        let layout = if self.wide.is_empty() { "p" } else { "s" };
        format!("{0}x{0}{layout}", self.side)
    }

    fn mdp(&self) -> Mdp<'_> {
        let (s, a) = (self.num_states, GridWorld::NUM_ACTIONS);
        let t = if self.wide.is_empty() {
            Transitions::padded_checked(s, a, &self.narrow, &self.prob)
        } else {
            Transitions::wide_shared_checked(s, a, &self.wide, &self.prob)
        };
        Mdp::new_checked(t.expect("transitions"), GAMMA).expect("mdp")
    }

    fn nonzeros(&self) -> usize {
        self.prob.len() * PADDED_WIDTH
    }

    /// The bytes one sweep reads: the next states (2 bytes a pair, or the shared layout's 16
    /// bytes a state) and the probabilities, and the values (the reward, 4 bytes a state, is
    /// not counted).
    fn sweep_bytes(&self) -> usize {
        let next = if self.wide.is_empty() {
            self.nonzeros() * 2
        } else {
            self.num_states * PADDED_WIDTH * 4
        };
        next + self.nonzeros() * 4 + self.num_states * 4
    }
}

/// A run of `SWEEPS` sweeps of the parallel solve on `threads` threads from `V = 0` (the
/// threads' start included).
fn parallel_sweeps<'a>(case: &'a Grid, threads: usize) -> impl FnMut() + 'a {
    let options = SolveOptions {
        tolerance: 1e-30,
        max_iterations: SWEEPS,
    };
    let threads = NonZeroUsize::new(threads).expect("threads");
    let mut v = vec![0.0; case.num_states];
    let mdp = case.mdp();
    let reward = Reward::state(&mdp, &case.reward).expect("reward");
    move || {
        v.fill(0.0);
        let solved = parallel::value_iteration(&mdp, reward, &mut v, options, threads);
        let solved = solved.expect("parallel sweeps");
        assert_eq!(solved.report.status, SolveStatus::IterationLimit);
        black_box(solved);
    }
}

/// A cold parallel solve on `threads` threads, and its sweeps and threads.
fn parallel_solve(case: &Grid, threads: usize) -> (impl FnMut() + '_, u32, usize) {
    let threads = NonZeroUsize::new(threads).expect("threads");
    let mut v = vec![0.0; case.num_states];
    let mdp = case.mdp();
    let reward = Reward::state(&mdp, &case.reward).expect("reward");
    let mut run = move || {
        v.fill(0.0);
        parallel::value_iteration(&mdp, reward, &mut v, OPTIONS, threads).expect("solve")
    };
    let solved = run();
    let run = move || {
        black_box(run());
    };
    (run, solved.report.iterations, solved.threads)
}

/// The median ns of a call of each of `runs`, timed back to back: 7 rounds of a batch of
/// each in turn (a batch at least `BATCH`), and the median over the rounds of the first's
/// time over each one's, in which the machine's drift between the runs cancels.
fn back_to_back(runs: &mut [&mut dyn FnMut()]) -> (Vec<f64>, Vec<f64>) {
    let calls: Vec<u64> = runs
        .iter_mut()
        .map(|run| {
            let t = Instant::now();
            run();
            (BATCH.as_secs_f64() / t.elapsed().as_secs_f64().max(1e-9)).ceil() as u64
        })
        .collect();
    let mut times = vec![Vec::new(); runs.len()];
    for _ in 0..7 {
        for ((run, &n), times) in runs.iter_mut().zip(&calls).zip(&mut times) {
            let t = Instant::now();
            for _ in 0..n.max(1) {
                run();
            }
            times.push(t.elapsed().as_nanos() as f64 / n.max(1) as f64);
        }
    }
    let median = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let ratios = times
        .iter()
        .map(|t| median(times[0].iter().zip(t).map(|(a, b)| a / b).collect()))
        .collect();
    (times.into_iter().map(median).collect(), ratios)
}

/// One sweep of the core's `ValueIteration::step` over `values` (and `q`, which `run` would
/// fill).
fn core_sweep<'a>(
    case: &'a Grid,
    (values, q): (&'a mut [f32], &'a mut [f32]),
) -> impl FnMut() + 'a {
    let mdp = case.mdp();
    let reward = Reward::state(&mdp, &case.reward).expect("reward");
    let mut vi =
        ValueIteration::new_checked(&mdp, reward, values, q, OPTIONS).expect("value iteration");
    move || {
        black_box(vi.step());
    }
}

/// `a[i] = b[i] + s c[i]` over `a`, `b` and `c`, with `s` opaque.
fn triad(a: &mut [f32], b: &[f32], c: &[f32], s: f32) {
    for ((a, b), c) in a.iter_mut().zip(b).zip(c) {
        *a = b + s * c;
    }
}

/// The triad's bandwidth in GB/s on `threads` threads, over three arrays of `bytes` in all
/// (each thread its share of each array): the bytes of the three arrays over the median time
/// of a pass, as STREAM counts them (the writes' cache-line reads are not counted).
fn triad_gbs(bytes: usize, threads: usize) -> f64 {
    let n = bytes / 12;
    let (mut a, b, c) = (vec![0.0f32; n], vec![1.0f32; n], vec![2.0f32; n]);
    let share = n.div_ceil(threads);
    // Passes a batch: enough for `BATCH` on one thread at the first pass's speed.
    let t = Instant::now();
    triad(&mut a, &b, &c, black_box(3.0));
    let passes = (BATCH.as_secs_f64() / t.elapsed().as_secs_f64().max(1e-9)).ceil() as u32;
    let passes = passes.clamp(1, 1 << 20);
    let barrier = Barrier::new(threads);
    let mut batches: Vec<f64> = std::thread::scope(|scope| {
        let parts = a
            .chunks_mut(share)
            .zip(b.chunks(share))
            .zip(c.chunks(share));
        let mut handles = Vec::new();
        for ((a, b), c) in parts {
            let barrier = &barrier;
            handles.push(scope.spawn(move || {
                let mut times = Vec::new();
                for _ in 0..7 {
                    barrier.wait();
                    let t = Instant::now();
                    for _ in 0..passes {
                        triad(black_box(&mut *a), b, c, black_box(3.0));
                    }
                    barrier.wait();
                    times.push(t.elapsed().as_secs_f64() / f64::from(passes));
                }
                times
            }));
        }
        let all: Vec<Vec<f64>> = handles
            .into_iter()
            .map(|h| h.join().expect("triad"))
            .collect();
        // A batch ends when its last thread ends: the largest of the threads' times.
        (0..7)
            .map(|i| all.iter().map(|t| t[i]).fold(0.0, f64::max))
            .collect()
    });
    batches.sort_by(f64::total_cmp);
    (3 * n * 4) as f64 / batches[batches.len() / 2] / 1e9
}

/// Prints the parallel sweep's table and the triad's, each followed by a blank line.
pub(crate) fn print_parallel_summary() {
    let cases: Vec<Grid> = SIDES.iter().map(|&side| Grid::new(side)).collect();
    println!(
        "parallel summary: the padded grids, {SWEEPS} sweeps from V = 0 (the threads' start \
         included) and cold solves, threads {THREADS:?}; medians of 7 rounds of batches of \
         >= {} ms timed back to back, the speedups medians of the rounds' ratios",
        BATCH.as_millis()
    );
    println!(
        "{:>8} {:>7} {:>8} | {:>8} | {:>8} {:>8} {:>7} | {:>9} {:>6} {:>9} {:>6} {:>7}",
        "grid",
        "states",
        "nnz",
        "core/nnz",
        "1t/nnz",
        "2t/nnz",
        "speedup",
        "1t ms",
        "sweeps",
        "2t ms",
        "sweeps",
        "speedup"
    );
    let mut sweeps = Vec::new();
    for case in &cases {
        let nnz = case.nonzeros() as f64;
        let mut values = vec![0.0; case.num_states];
        let mut q = vec![0.0; case.num_states * GridWorld::NUM_ACTIONS];
        let (mut core, mut one, mut two) = (
            core_sweep(case, (&mut values, &mut q)),
            parallel_sweeps(case, THREADS[0]),
            parallel_sweeps(case, THREADS[1]),
        );
        let (ns, sweep_ratio) = back_to_back(&mut [&mut core, &mut one, &mut two]);
        let per_thread = [ns[1] / f64::from(SWEEPS), ns[2] / f64::from(SWEEPS)];
        let (mut one, sweeps_one, used_one) = parallel_solve(case, THREADS[0]);
        let (mut two, sweeps_two, used_two) = parallel_solve(case, THREADS[1]);
        assert_eq!([used_one, used_two], THREADS, "{}: threads", case.name());
        let (solve_ns, solve_ratio) = back_to_back(&mut [&mut one, &mut two]);
        println!(
            "{:>8} {:>7} {:>8} | {:>8.3} | {:>8.3} {:>8.3} {:>7.2} | {:>9.2} {:>6} {:>9.2} {:>6} {:>7.2}",
            case.name(),
            case.num_states,
            nnz,
            ns[0] / nnz,
            per_thread[0] / nnz,
            per_thread[1] / nnz,
            sweep_ratio[2] / sweep_ratio[1],
            solve_ns[0] / 1e6,
            sweeps_one,
            solve_ns[1] / 1e6,
            sweeps_two,
            solve_ratio[1]
        );
        sweeps.push((case.name(), case.sweep_bytes(), per_thread.to_vec()));
    }
    println!();
    print_triad_summary(&sweeps);
    println!();
}

/// The triad over each grid's sweep bytes on 1 and 2 threads, and the sweep's effective
/// bandwidth (those bytes over its time) as a percentage of the triad's on as many threads.
fn print_triad_summary(sweeps: &[(String, usize, Vec<f64>)]) {
    println!(
        "bandwidth: a STREAM-like triad a[i] = b[i] + s c[i] over three f32 arrays of the bytes \
         one sweep reads (next states, probabilities, values), against the sweep's bytes over \
         its time"
    );
    println!(
        "{:>8} {:>8} | {:>9} {:>9} | {:>9} {:>6} | {:>9} {:>6}",
        "grid", "MB", "triad 1t", "triad 2t", "sweep 1t", "%", "sweep 2t", "%"
    );
    for (name, bytes, per_thread) in sweeps {
        let triads: Vec<f64> = THREADS.iter().map(|&t| triad_gbs(*bytes, t)).collect();
        let sweep: Vec<f64> = per_thread.iter().map(|ns| *bytes as f64 / ns).collect();
        println!(
            "{:>8} {:>8.2} | {:>9.2} {:>9.2} | {:>9.2} {:>6.1} | {:>9.2} {:>6.1}",
            name,
            *bytes as f64 / 1e6,
            triads[0],
            triads[1],
            sweep[0],
            100.0 * sweep[0] / triads[0],
            sweep[1],
            100.0 * sweep[1] / triads[1]
        );
    }
}
