//! Value iteration on several threads (`active_irl::parallel`) on the largest grid worlds, in
//! the padded layout, at 1 and 2 threads: the time a sweep, in ns a nonzero, and the speedup;
//! a cold solve at each thread count; and a STREAM-like triad `a[i] = b[i] + s c[i]` over
//! arrays of the bytes one sweep reads (the transitions' next states and probabilities, and
//! the values), on one thread and on two, against which the sweep's effective bandwidth
//! (those bytes over its time) is given as a percentage; and the triad over the bytes of a
//! 1000x1000 grid's sweep, past the last-level cache. The runs of one table are timed back to
//! back, round by round, and each speedup is the median of the rounds' ratios, so that the
//! machine's drift between the runs cancels.

use std::hint::black_box;
use std::num::NonZeroUsize;
use std::sync::Barrier;
use std::time::{Duration, Instant};

use active_irl::parallel;
use active_irl_core::mdp::PADDED_WIDTH;
use active_irl_core::solve::ValueIteration;
use active_irl_core::worlds::GridWorld;
use active_irl_core::{Reward, SolveOptions, SolveStatus};

use crate::random::Layout;
use crate::{Buffers, Case, OPTIONS};

/// The sides of the grids timed: the largest the 16-bit state indices allow (65,025
/// states). Add a side here to time it.
const SIDES: &[usize] = &[255];
/// The thread counts timed; the speedup is the first's time over the others'.
const THREADS: [usize; 2] = [1, 2];
/// The sweeps of a timed run of sweeps (a solve stopped by its iteration limit, far from the
/// stop rule: from `V = 0` the change after this many sweeps is about `gamma^60`).
const SWEEPS: u32 = 60;
/// A timed batch lasts at least this.
const BATCH: Duration = Duration::from_millis(200);

/// The bytes one sweep of a padded grid of `states` states reads: its next states (`u16`)
/// and probabilities (`f32`), `PADDED_WIDTH` of each a row, and the values (the reward, 4
/// bytes a state, is not counted).
fn sweep_bytes(states: usize) -> usize {
    let rows = states * GridWorld::NUM_ACTIONS;
    rows * PADDED_WIDTH * (2 + 4) + states * 4
}

/// A run of `SWEEPS` sweeps of the parallel solve on `threads` threads from `V = 0` (the
/// threads' start included).
fn parallel_sweeps<'a>(case: &'a Case, threads: usize) -> impl FnMut() + 'a {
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
fn parallel_solve(case: &Case, threads: usize) -> (impl FnMut() + '_, u32, usize) {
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

/// One sweep of the core's `ValueIteration::step` over `b`'s values.
fn core_sweep<'a>(case: &'a Case, b: &'a mut Buffers) -> impl FnMut() + 'a {
    let mdp = case.mdp();
    let reward = Reward::state(&mdp, &case.reward).expect("reward");
    let mut vi = ValueIteration::new_checked(&mdp, reward, &mut b.values, &mut b.q, OPTIONS)
        .expect("value iteration");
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
    let cases: Vec<Case> = SIDES
        .iter()
        .map(|&side| Case::new(side, Layout::Padded))
        .collect();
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
        let nnz = (case.num_states * GridWorld::NUM_ACTIONS * PADDED_WIDTH) as f64;
        let mut buffers = Buffers::new(case);
        let (mut core, mut one, mut two) = (
            core_sweep(case, &mut buffers),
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
        sweeps.push((
            case.name(),
            sweep_bytes(case.num_states),
            per_thread.to_vec(),
        ));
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
    // The bytes of a 1000x1000 grid's sweep, past the last-level cache: the memory's own
    // bandwidth, for comparison (no sweep: 16-bit state indices stop at 65,535 states).
    let memory = sweep_bytes(1_000_000);
    let triads: Vec<f64> = THREADS.iter().map(|&t| triad_gbs(memory, t)).collect();
    println!(
        "{:>8} {:>8.2} | {:>9.2} {:>9.2} | {:>9} {:>6} | {:>9} {:>6}",
        "1000x1000",
        memory as f64 / 1e6,
        triads[0],
        triads[1],
        "-",
        "-",
        "-",
        "-"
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
