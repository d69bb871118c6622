//! Value iteration past 65,535 states, in the core's wide layouts (32-bit next states): a
//! 1000 x 1000 grid world in the wide padded layout and in the shared one (its next states
//! once a state, as the CLI holds it) and random sparse MDPs of 100k and 1M states in the
//! wide CSR layout; the 255 x 255 grid in both padded layouts (what the wide indices cost
//! where both apply, and that both give the same bits); and a STREAM-like triad
//! `a[i] = b[i] + s c[i]` over as many bytes as each 1M-state grid's sweep reads, timed in
//! turn with that grid's sweeps, for the fraction of the memory bandwidth a sweep reaches.
//!
//! `cargo bench -p active-irl --bench large` prints one table (single-threaded); each figure
//! is the median of a few runs, so the whole takes about a minute. `cargo test --benches`
//! runs it on small sizes only, as a test.

#[path = "common/random_rows.rs"]
mod random_rows;

use std::hint::black_box;
use std::time::Instant;

use active_irl_core::mdp::PADDED_WIDTH;
use active_irl_core::solve::{ValueIteration, value_iteration};
use active_irl_core::worlds::{GridWorld, World};
use active_irl_core::{Mdp, Reward, SolveOptions, SolveReport, Transitions};
use rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;
use random_rows::{index, random_rows};

const GAMMA: f32 = 0.95;
const OPTIONS: SolveOptions = SolveOptions {
    tolerance: 1e-4,
    max_iterations: 10_000,
};
/// Sweeps timed for a sweep's median.
const SWEEPS: usize = 7;
/// Rounds of a sweep and a triad, in alternation, for the bandwidths' medians.
const ROUNDS: usize = 9;

/// A random MDP's states, actions and range of next states a row.
type RandomSize = (usize, usize, (usize, usize));

/// The transitions of one MDP in a wide layout, owned, with a state reward.
enum Wide {
    Padded {
        next: Vec<[u32; PADDED_WIDTH]>,
        prob: Vec<[f32; PADDED_WIDTH]>,
    },
    /// The shared layout: `next` one entry a state.
    Shared {
        next: Vec<[u32; PADDED_WIDTH]>,
        prob: Vec<[f32; PADDED_WIDTH]>,
    },
    Csr {
        run_end: Vec<u32>,
        next: Vec<u32>,
        prob: Vec<f32>,
    },
}

struct Case {
    name: String,
    states: usize,
    actions: usize,
    wide: Wide,
    reward: Vec<f32>,
    /// The bytes one sweep reads from memory: the layout's arrays, the values and the reward.
    bytes: usize,
}

impl Case {
    fn transitions(&self) -> Transitions<'_> {
        let (s, a) = (self.states, self.actions);
        match &self.wide {
            Wide::Padded { next, prob } => Transitions::wide_padded_checked(s, a, next, prob),
            Wide::Shared { next, prob } => Transitions::wide_shared_checked(s, a, next, prob),
            Wide::Csr {
                run_end,
                next,
                prob,
            } => Transitions::wide_checked(s, a, run_end, next, prob),
        }
        .expect("transitions")
    }
}

/// A `side x side` grid with slip 0.1 and a goal reward, in the wide padded layout or
/// (`shared`) the shared one.
fn grid(side: usize, shared: bool) -> Case {
    let world = GridWorld::new_checked(side, side, 0.1).expect("grid");
    let (s, rows) = (world.num_states(), world.num_states() * 4);
    let lists = if shared { s } else { rows };
    let (mut next, mut prob) = (vec![[0u32; 4]; lists], vec![[0.0f32; 4]; rows]);
    let built = if shared {
        world.build_wide_shared(&mut next, &mut prob)
    } else {
        world.build_wide_padded(&mut next, &mut prob)
    };
    built.expect("build");
    let mut reward = vec![0.0f32; s];
    reward[world.state(side * 9 / 10, side * 9 / 10).expect("goal")] = 1.0;
    let bytes = (lists + rows) * PADDED_WIDTH * 4 + s * 12;
    let (name, wide) = if shared {
        (format!("{side}x{side}s"), Wide::Shared { next, prob })
    } else {
        (format!("{side}x{side}"), Wide::Padded { next, prob })
    };
    Case {
        name,
        states: s,
        actions: 4,
        wide,
        reward,
        bytes,
    }
}

/// A random sparse MDP: `lo..=hi` distinct next states a row, ascending, integer weights
/// (`random_rows`); a state reward uniform in `[-1, 1]`; seeded by its size.
fn random(states: usize, actions: usize, successors: (usize, usize)) -> Case {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(0x1a_26e + states as u64);
    let (run_end, next, prob) =
        random_rows::<u32>(&mut rng, (states, states * actions), successors, |rng| {
            index(rng, 1000) as f64
        });
    let reward = (0..states)
        .map(|_| index(&mut rng, 2001) as f32 / 1000.0 - 1.0)
        .collect();
    let bytes = next.len() * 8 + run_end.len() * 4 + states * 12;
    Case {
        name: format!("r{}k", states / 1000),
        states,
        actions,
        wide: Wide::Csr {
            run_end,
            next,
            prob,
        },
        reward,
        bytes,
    }
}

/// The median of `runs` timings of `f`, in nanoseconds.
fn median_ns(runs: usize, mut f: impl FnMut()) -> f64 {
    let mut times: Vec<f64> = (0..runs)
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed().as_nanos() as f64
        })
        .collect();
    times.sort_by(f64::total_cmp);
    times[times.len() / 2]
}

/// A sweep's median time from `V = 0` and one cold solve (its report and time).
fn time_case(mdp: &Mdp<'_>, reward: &[f32]) -> (f64, SolveReport, f64, Vec<f32>) {
    let (s, a) = (mdp.num_states(), mdp.num_actions());
    let reward = Reward::state(mdp, reward).expect("reward");
    let (mut v, mut q) = (vec![0.0f32; s], vec![0.0f32; s * a]);
    let mut vi = ValueIteration::new_checked(mdp, reward, &mut v, &mut q, OPTIONS).expect("vi");
    let sweep = median_ns(SWEEPS, || {
        black_box(vi.step());
    });
    drop(vi);
    let (mut v, mut q) = (vec![0.0f32; s], vec![0.0f32; s * a]);
    let t = Instant::now();
    let report = value_iteration(mdp, reward, &mut v, &mut q, OPTIONS).expect("solve");
    (sweep, report, t.elapsed().as_nanos() as f64, v)
}

/// The bandwidth of a sweep of `mdp` and of a triad over three arrays of `bytes` in all,
/// timed in alternation (a sweep, then a triad, [`ROUNDS`] times, so that the machine's
/// drift reaches both alike): the medians of the sweep's and the triad's GB/s and of the
/// rounds' ratios of the two.
fn bandwidths(mdp: &Mdp<'_>, reward: &[f32], bytes: usize) -> (f64, f64, f64) {
    let (s, a) = (mdp.num_states(), mdp.num_actions());
    let reward = Reward::state(mdp, reward).expect("reward");
    let (mut v, mut q) = (vec![0.0f32; s], vec![0.0f32; s * a]);
    let mut vi = ValueIteration::new_checked(mdp, reward, &mut v, &mut q, OPTIONS).expect("vi");
    let n = bytes / 12;
    let (mut x, y, z) = (vec![0.0f32; n], vec![1.0f32; n], vec![2.0f32; n]);
    let c = black_box(3.0f32);
    let mut rounds: Vec<(f64, f64)> = (0..ROUNDS)
        .map(|_| {
            let sweep = median_ns(1, || {
                black_box(vi.step());
            });
            let triad = median_ns(1, || {
                for ((x, &y), &z) in x.iter_mut().zip(&y).zip(&z) {
                    *x = y + c * z;
                }
                black_box(&mut x);
            });
            (bytes as f64 / sweep, (n * 12) as f64 / triad)
        })
        .collect();
    let median = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let ratio = median(rounds.iter().map(|&(s, t)| s / t).collect());
    let triad = median(rounds.iter().map(|&(_, t)| t).collect());
    rounds.sort_by(|l, r| l.0.total_cmp(&r.0));
    (rounds[rounds.len() / 2].0, triad, ratio)
}

fn print_row(case: &Case, sweep: f64, report: &SolveReport, cold: f64) {
    let nnz = case.transitions().num_nonzeros();
    println!(
        "{:>9} {:>9} {:>7} {:>10} | {:>9.2} {:>7.3} {:>6.1} | {:>8.2} {:>6} | {}",
        case.name,
        case.states,
        case.actions,
        nnz,
        sweep / 1e6,
        sweep / nnz as f64,
        case.bytes as f64 / sweep,
        cold / 1e9,
        report.iterations,
        report.status.as_str()
    );
}

fn main() {
    let quick = !std::env::args().any(|a| a == "--bench");
    let (side, randoms): (usize, &[RandomSize]) = if quick {
        (300, &[(70_000, 2, (5, 20))])
    } else {
        (1000, &[(100_000, 6, (5, 20)), (1_000_000, 2, (4, 6))])
    };
    println!(
        "value iteration in the wide layouts (32-bit next states), one thread: a sweep is the \
         median of {SWEEPS} from V = 0, a cold solve one run (eps {}, gamma {GAMMA}); GB/s = \
         the bytes a sweep reads (layout arrays, values, reward) / its time",
        OPTIONS.tolerance
    );
    println!(
        "{:>9} {:>9} {:>7} {:>10} | {:>9} {:>7} {:>6} | {:>8} {:>6} | status",
        "mdp", "states", "actions", "nnz", "sweep ms", "ns/nnz", "GB/s", "cold s", "sweeps"
    );
    let mut triads = Vec::new();
    for shared in [false, true] {
        let big = grid(side, shared);
        let mdp = Mdp::new_checked(big.transitions(), GAMMA).expect("mdp");
        let (sweep, report, cold, _) = time_case(&mdp, &big.reward);
        print_row(&big, sweep, &report, cold);
        let (sweep_gbps, triad, ratio) = bandwidths(&mdp, &big.reward, big.bytes);
        triads.push((big.name.clone(), big.bytes, sweep_gbps, triad, ratio));
    }
    for &(states, actions, range) in randoms {
        let case = random(states, actions, range);
        let mdp = Mdp::new_checked(case.transitions(), GAMMA).expect("mdp");
        let (sweep, report, cold, _) = time_case(&mdp, &case.reward);
        print_row(&case, sweep, &report, cold);
    }
    compare_widths(if quick { 64 } else { 255 });
    for (name, bytes, sweep_gbps, triad, ratio) in triads {
        println!(
            "{name}, {ROUNDS} rounds of a sweep and a triad a = b + s c over its {:.0} MB in \
             turn: the sweep reads {sweep_gbps:.1} GB/s, the triad {triad:.1} GB/s; the \
             rounds' ratio {:.0} %",
            bytes as f64 / 1e6,
            100.0 * ratio
        );
    }
}

/// The `side x side` grid in the 16-bit and the wide padded layouts: a sweep's ns a nonzero
/// in each, and the same bits from a cold solve.
fn compare_widths(side: usize) {
    let wide = grid(side, false);
    let world = GridWorld::new_checked(side, side, 0.1).expect("grid");
    let rows = world.num_states() * 4;
    let (mut next, mut prob) = (vec![[0u16; 4]; rows], vec![[0.0f32; 4]; rows]);
    world.build_padded(&mut next, &mut prob).expect("build");
    let narrow = Transitions::padded_checked(world.num_states(), 4, &next, &prob).expect("t");
    let mut solved = Vec::new();
    for (label, t) in [("u16", narrow), ("u32", wide.transitions())] {
        let mdp = Mdp::new_checked(t, GAMMA).expect("mdp");
        let (sweep, report, _, v) = time_case(&mdp, &wide.reward);
        let nnz = t.num_nonzeros() as f64;
        println!(
            "{} padded, {label} next states: {:.3} ns/nnz a sweep, {} sweeps cold",
            wide.name,
            sweep / nnz,
            report.iterations
        );
        solved.push((report, v.iter().map(|x| x.to_bits()).collect::<Vec<_>>()));
    }
    assert_eq!(solved[0], solved[1], "the two widths differ");
}
