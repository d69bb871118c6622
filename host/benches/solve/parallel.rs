//! Value iteration on several threads (`active_irl::parallel`) on the largest grid worlds, in
//! the padded layout, at 1 and 2 threads: the time a sweep, in ns a nonzero, and the speedup;
//! a cold solve at each thread count; and a STREAM-like triad `a[i] = b[i] + s c[i]` over
//! arrays of the bytes one sweep reads (the transitions' next states and probabilities, and
//! the values), on one thread and on two, against which the sweep's effective bandwidth
//! (those bytes over its time) is given as a percentage.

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
use crate::{Buffers, Case, OPTIONS, time_ns};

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

/// The median ns of `SWEEPS` sweeps of the parallel solve on `threads` threads (the
/// threads' start included), per sweep.
fn parallel_sweep_ns(case: &Case, threads: usize) -> f64 {
    let mdp = case.mdp();
    let reward = Reward::state(&mdp, &case.reward).expect("reward");
    let options = SolveOptions {
        tolerance: 1e-30,
        max_iterations: SWEEPS,
    };
    let threads = NonZeroUsize::new(threads).expect("threads");
    let mut v = vec![0.0; case.num_states];
    let mut run = || {
        v.fill(0.0);
        let solved = parallel::value_iteration(&mdp, reward, &mut v, options, threads);
        let solved = solved.expect("parallel sweeps");
        assert_eq!(solved.report.status, SolveStatus::IterationLimit);
        black_box(solved)
    };
    run();
    time_ns(
        || {
            run();
        },
        BATCH,
    ) / f64::from(SWEEPS)
}

/// The median ns of one cold parallel solve on `threads` threads, and its sweeps.
fn parallel_solve_ns(case: &Case, threads: usize) -> (f64, u32, usize) {
    let mdp = case.mdp();
    let reward = Reward::state(&mdp, &case.reward).expect("reward");
    let threads = NonZeroUsize::new(threads).expect("threads");
    let mut v = vec![0.0; case.num_states];
    let mut run = || {
        v.fill(0.0);
        parallel::value_iteration(&mdp, reward, &mut v, OPTIONS, threads).expect("solve")
    };
    let solved = run();
    let ns = time_ns(
        || {
            black_box(run());
        },
        BATCH,
    );
    (ns, solved.report.iterations, solved.threads)
}

/// The median ns of one sweep of the core's `ValueIteration::step`.
fn core_sweep_ns(case: &Case) -> f64 {
    let mdp = case.mdp();
    let reward = Reward::state(&mdp, &case.reward).expect("reward");
    let mut b = Buffers::new(case);
    let mut vi = ValueIteration::new_checked(&mdp, reward, &mut b.values, &mut b.q, OPTIONS)
        .expect("value iteration");
    time_ns(
        || {
            black_box(vi.step());
        },
        BATCH,
    )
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
         included) and cold solves, threads {THREADS:?}; medians of 7 batches of >= {} ms",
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
        let nnz = case.num_states * GridWorld::NUM_ACTIONS * PADDED_WIDTH;
        let core = core_sweep_ns(case);
        let per_thread: Vec<f64> = THREADS
            .iter()
            .map(|&t| parallel_sweep_ns(case, t))
            .collect();
        let solves: Vec<(f64, u32, usize)> = THREADS
            .iter()
            .map(|&t| parallel_solve_ns(case, t))
            .collect();
        for (&(_, _, used), &asked) in solves.iter().zip(&THREADS) {
            assert_eq!(used, asked, "{}: threads", case.name());
        }
        println!(
            "{:>8} {:>7} {:>8} | {:>8.3} | {:>8.3} {:>8.3} {:>7.2} | {:>9.2} {:>6} {:>9.2} {:>6} {:>7.2}",
            case.name(),
            case.num_states,
            nnz,
            core / nnz as f64,
            per_thread[0] / nnz as f64,
            per_thread[1] / nnz as f64,
            per_thread[0] / per_thread[1],
            solves[0].0 / 1e6,
            solves[0].1,
            solves[1].0 / 1e6,
            solves[1].1,
            solves[0].0 / solves[1].0
        );
        sweeps.push((case.name(), sweep_bytes(case.num_states), per_thread));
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
