//! Value iteration on several threads (`active_irl::parallel`) on the largest grid worlds
//! (255x255 padded with 16-bit next states, 1000x1000 in the shared layout, 32-bit next
//! states once a state, as the CLI and the Python module hold it), at 1 and 2
//! threads: the time a sweep, in ns a nonzero, and the speedup; a cold solve at each thread
//! count; and a STREAM-like triad `a[i] = b[i] + s c[i]` over arrays of the bytes one sweep
//! reads (the transitions' next states and probabilities, and the values), on one thread and
//! on two, against which the sweep's effective bandwidth (those bytes over its time) is given
//! as a percentage. The runs of one table are timed back to back, round by round (the triads
//! in the rounds of the sweeps), and each speedup and percentage is the median of the rounds'
//! ratios, so that the machine's drift between the runs cancels.

use std::hint::black_box;
use std::num::NonZeroUsize;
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

/// What [`back_to_back`] measured: each run's ns a call in each round, their medians, and
/// the medians over the rounds of the first run's time over each one's.
struct Rounds {
    times: Vec<Vec<f64>>,
    medians: Vec<f64>,
    ratios: Vec<f64>,
}

impl Rounds {
    /// The median over the rounds of run `i`'s time (scaled by `per_i`) over run `j`'s
    /// (scaled by `per_j`).
    fn ratio(&self, (i, per_i): (usize, f64), (j, per_j): (usize, f64)) -> f64 {
        median(
            self.times[i]
                .iter()
                .zip(&self.times[j])
                .map(|(a, b)| (a * per_i) / (b * per_j))
                .collect(),
        )
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// The ns of a call of each of `runs`, timed back to back: 7 rounds of a batch of each in
/// turn (a batch at least `BATCH`), so that the machine's drift between the runs cancels in
/// the rounds' ratios.
fn back_to_back(runs: &mut [&mut dyn FnMut()]) -> Rounds {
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
    let ratios = times
        .iter()
        .map(|t| median(times[0].iter().zip(t).map(|(a, b)| a / b).collect()))
        .collect();
    let medians = times.iter().cloned().map(median).collect();
    Rounds {
        times,
        medians,
        ratios,
    }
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

/// Passes of the triad on `threads` threads over three arrays of `bytes` in all (each
/// thread its share of each array), as a run of [`back_to_back`], and the passes a call
/// makes: enough for 20 ms on one thread at the first pass's speed, so that starting the
/// threads costs little of a call.
fn triad_passes(bytes: usize, threads: usize) -> (impl FnMut(), u32) {
    let n = bytes / 12;
    let (mut a, b, c) = (vec![0.0f32; n], vec![1.0f32; n], vec![2.0f32; n]);
    let share = n.div_ceil(threads);
    let t = Instant::now();
    triad(&mut a, &b, &c, black_box(3.0));
    let passes = (0.02 / t.elapsed().as_secs_f64().max(1e-9)).ceil() as u32;
    let passes = passes.clamp(1, 1 << 20);
    let run = move || {
        std::thread::scope(|scope| {
            let parts = a
                .chunks_mut(share)
                .zip(b.chunks(share))
                .zip(c.chunks(share));
            for ((a, b), c) in parts {
                scope.spawn(move || {
                    for _ in 0..passes {
                        triad(black_box(&mut *a), b, c, black_box(3.0));
                    }
                });
            }
        });
    };
    (run, passes)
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
        let (mut triad_one, passes_one) = triad_passes(case.sweep_bytes(), THREADS[0]);
        let (mut triad_two, passes_two) = triad_passes(case.sweep_bytes(), THREADS[1]);
        let runs = back_to_back(&mut [
            &mut core,
            &mut one,
            &mut two,
            &mut triad_one,
            &mut triad_two,
        ]);
        let (ns, sweep_ratio) = (&runs.medians, &runs.ratios);
        let per_thread = [ns[1] / f64::from(SWEEPS), ns[2] / f64::from(SWEEPS)];
        sweeps.push(Bandwidth::of(case, &runs, [passes_one, passes_two]));
        let (mut one, sweeps_one, used_one) = parallel_solve(case, THREADS[0]);
        let (mut two, sweeps_two, used_two) = parallel_solve(case, THREADS[1]);
        assert_eq!([used_one, used_two], THREADS, "{}: threads", case.name());
        let solve = back_to_back(&mut [&mut one, &mut two]);
        let (solve_ns, solve_ratio) = (&solve.medians, &solve.ratios);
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
    }
    println!();
    print_triad_summary(&sweeps);
    println!();
}

/// A grid's sweep against the triad over its bytes, on each thread count of [`THREADS`]:
/// the medians of their GB/s and of the rounds' ratios of the two (timed in turn, in the
/// rounds of [`back_to_back`]: runs 1 and 2 the sweeps, 3 and 4 the triads).
struct Bandwidth {
    name: String,
    bytes: usize,
    sweep: [f64; 2],
    triad: [f64; 2],
    ratio: [f64; 2],
}

impl Bandwidth {
    fn of(case: &Grid, runs: &Rounds, passes: [u32; 2]) -> Bandwidth {
        let bytes = case.sweep_bytes();
        // The triad's own bytes (three whole arrays of `f32`), as STREAM counts them (the
        // writes' cache-line reads are not counted).
        let triad_bytes = (bytes / 12 * 12) as f64;
        let per_sweep = 1.0 / f64::from(SWEEPS);
        let at = |k: usize| {
            let per_pass = 1.0 / f64::from(passes[k]);
            let sweep = bytes as f64 / (runs.medians[1 + k] * per_sweep);
            let triad = triad_bytes / (runs.medians[3 + k] * per_pass);
            let ratio =
                runs.ratio((3 + k, per_pass), (1 + k, per_sweep)) * bytes as f64 / triad_bytes;
            (sweep, triad, ratio)
        };
        let (one, two) = (at(0), at(1));
        Bandwidth {
            name: case.name(),
            bytes,
            sweep: [one.0, two.0],
            triad: [one.1, two.1],
            ratio: [one.2, two.2],
        }
    }
}

/// The triad over each grid's sweep bytes on 1 and 2 threads, and the sweep's effective
/// bandwidth (those bytes over its time) as a percentage of the triad's on as many threads.
fn print_triad_summary(sweeps: &[Bandwidth]) {
    println!(
        "bandwidth: a STREAM-like triad a[i] = b[i] + s c[i] over three f32 arrays of the bytes \
         one sweep reads (next states, probabilities, values), timed in turn with the sweeps, \
         against the sweep's bytes over its time (GB/s: medians; %: the median of the rounds' \
         ratios)"
    );
    println!(
        "{:>8} {:>8} | {:>9} {:>9} | {:>9} {:>6} | {:>9} {:>6}",
        "grid", "MB", "triad 1t", "triad 2t", "sweep 1t", "%", "sweep 2t", "%"
    );
    for b in sweeps {
        println!(
            "{:>8} {:>8.2} | {:>9.2} {:>9.2} | {:>9.2} {:>6.1} | {:>9.2} {:>6.1}",
            b.name,
            b.bytes as f64 / 1e6,
            b.triad[0],
            b.triad[1],
            b.sweep[0],
            100.0 * b.ratio[0],
            b.sweep[1],
            100.0 * b.ratio[1]
        );
    }
}
