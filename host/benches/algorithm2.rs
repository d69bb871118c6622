//! One Algorithm 2 iteration at scale: a `side x side` grid world (slip 0.1, `gamma` 0.95) with
//! a linear reward over 16 features (the indicators of a 4 x 4 partition of the grid into
//! blocks), 20 demonstrated pairs (distinct seeded states, the target's greedy actions), the
//! local sampler with `N` = 20 samples and one query: the wall time of the learner's `ask`
//! (the MAP by gradient ascent, the `N` samples' solves, the posterior summary and the
//! criterion), its MDP solves, the time a solve per million nonzeros, the sweeps over the
//! transitions it took (value-iteration sweeps, policy-evaluation sweeps of the solves'
//! modified policy iteration, the gradients' adjoint sweeps), the time per nonzero of a sweep
//! (level where the time is linear in nonzeros x sweeps) and the peak resident memory of the
//! size (the process's high-water mark, reset before each size).
//!
//! `cargo bench -p active-irl --bench algorithm2` runs 100 x 100, 316 x 316 (99,856 states)
//! and 1000 x 1000 (a million states; some minutes), `-- --sides 100,316` the sides listed,
//! on one thread; `-- --threads N` on `N` (the solves past 65,535 states, as `active
//! --threads`); `cargo test --benches` runs a 30 x 30 grid only, as a test.

use std::num::NonZeroUsize;
use std::time::Instant;

use active_irl::generators::{GenReward, GridShape, gridworld_parts};
use active_irl::io::{Features, MdpFile};
use active_irl::learner::{Algorithm, Learner};
use active_irl::model::ModelChoice;
use active_irl_core::solve::value_iteration;
use active_irl_core::{Pair, Reward, RewardKind, SolveOptions, StateId};
use rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

/// The blocks a side: `BLOCKS^2` = 16 features.
const BLOCKS: usize = 4;
const PAIRS: usize = 20;
const SAMPLES: u32 = 20;
/// The target's block rewards, row by row: one good block, one bad one.
const TARGET: [f32; BLOCKS * BLOCKS] = [
    0.0, 0.1, 0.0, 0.0, //
    0.1, 0.0, -0.5, 0.0, //
    0.0, 0.0, 0.0, 0.1, //
    0.0, 0.2, 0.0, 1.0,
];

/// The `side x side` grid with the block indicators as its features.
fn grid_file(side: usize) -> MdpFile {
    let shape = GridShape {
        width: side,
        height: side,
        slip: 0.1,
        gamma: 0.95,
    };
    let mut parts = gridworld_parts(shape, GenReward::None, None, 0).expect("grid");
    let p = BLOCKS * BLOCKS;
    let mut values = vec![0.0f32; side * side * p];
    for (x, row) in values.chunks_exact_mut(p).enumerate() {
        let (i, j) = ((x % side) * BLOCKS / side, (x / side) * BLOCKS / side);
        row[i + BLOCKS * j] = 1.0;
    }
    parts.features = Some(Features {
        num_params: p,
        values,
    });
    MdpFile::from_parts("grid", parts).expect("file")
}

/// `PAIRS` distinct seeded states with the target reward's greedy actions.
fn target_pairs(file: &MdpFile) -> Vec<Pair> {
    let (s, a) = (file.num_states(), file.num_actions());
    let features = file.features().expect("features");
    let reward: Vec<f32> = features
        .values
        .chunks_exact(features.num_params)
        .map(|phi| phi.iter().zip(TARGET).map(|(f, t)| f * t).sum())
        .collect();
    let mdp = file.mdp().expect("mdp");
    let r = Reward::new_checked(&mdp, RewardKind::State, &reward).expect("reward");
    let (mut v, mut q) = (vec![0.0f32; s], vec![0.0f32; s * a]);
    value_iteration(&mdp, r, &mut v, &mut q, SolveOptions::DEFAULT).expect("solve");
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(7);
    let mut states = vec![0; PAIRS];
    active_irl_core::query::random_distinct(s, &mut states, 0, &mut rng);
    states
        .into_iter()
        .map(|x: StateId| {
            let row = &q[x as usize * a..(x as usize + 1) * a];
            let best = (0..a).fold(0, |b, k| if row[k] > row[b] { k } else { b });
            Pair {
                state: x,
                action: best as u8,
            }
        })
        .collect()
}

/// The process's peak resident set in MB (`VmHWM`), 0 where `/proc` has none.
fn peak_mb() -> f64 {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmHWM:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<f64>().ok())
        .map_or(0.0, |kb| kb / 1024.0)
}

/// Resets the peak resident set to the current one (Linux's `clear_refs` 5); ignored elsewhere.
fn reset_peak() {
    let _ = std::fs::write("/proc/self/clear_refs", "5");
}

/// The sides to run and the threads of the solves past 65,535 states, from the arguments.
fn sides_and_threads() -> (Vec<usize>, NonZeroUsize) {
    let args: Vec<String> = std::env::args().collect();
    let quick = !args.iter().any(|a| a == "--bench");
    let value_of = |flag: &str| {
        let at = args.iter().position(|a| a == flag)?;
        args.get(at + 1)
    };
    // `-- --sides 100,316` runs those sides only.
    let chosen: Option<Vec<usize>> =
        value_of("--sides").map(|list| list.split(',').filter_map(|n| n.parse().ok()).collect());
    // `-- --threads 2` lends the learner's solves past 65,535 states two threads.
    let threads = value_of("--threads")
        .and_then(|n| n.parse().ok())
        .unwrap_or(NonZeroUsize::MIN);
    let sides = match (chosen, quick) {
        (Some(list), _) => list,
        (None, true) => vec![30],
        (None, false) => vec![100, 316, 1000],
    };
    (sides, threads)
}

fn main() {
    let (sides, threads) = sides_and_threads();
    println!(
        "one Algorithm 2 iteration (the learner's ask): grid, slip 0.1, gamma 0.95, a linear \
         reward of {} block indicators, {PAIRS} pairs, N = {SAMPLES}, 1 query, {threads} \
         thread(s) past 65,535 states",
        BLOCKS * BLOCKS
    );
    println!(
        "{:>9} {:>9} {:>10} | {:>8} {:>6} {:>13} | {:>6} {:>6} {:>6} {:>8} | {:>7} | MAP status",
        "grid",
        "states",
        "nnz",
        "ask s",
        "solves",
        "ms/solve/Mnnz",
        "value",
        "eval",
        "adj",
        "ns/nnz",
        "peak MB"
    );
    for side in sides {
        reset_peak();
        let file = grid_file(side);
        let nnz = file.csr().1.len();
        let pairs = target_pairs(&file);
        let mut learner = Learner::builder(file)
            .demo(pairs)
            .algorithm(Algorithm::Local)
            .model(ModelChoice::Linear)
            .samples(SAMPLES)
            .queries(1)
            .seed(1)
            .threads(threads)
            .build()
            .expect("learner");
        let start = Instant::now();
        let asked = learner.ask().expect("ask").len();
        let seconds = start.elapsed().as_secs_f64();
        assert_eq!(asked, 1);
        let posterior = learner.posterior().expect("posterior");
        let solves = posterior.solves;
        let per = 1e3 * seconds / f64::from(solves.max(1)) / (nnz as f64 / 1e6);
        let cost = posterior.estimate.cost;
        let (value, eval, adjoint) = (
            cost.value_sweeps,
            cost.evaluation_sweeps,
            cost.adjoint_iterations,
        );
        let sweeps = (value + eval + adjoint).max(1) as f64;
        let ns_per_nnz = 1e9 * seconds / sweeps / nnz as f64;
        println!(
            "{:>9} {:>9} {:>10} | {seconds:>8.2} {solves:>6} {per:>13.2} | {value:>6} {eval:>6} \
             {adjoint:>6} {ns_per_nnz:>8.3} | {:>7.0} | {:?} ({} steps)",
            format!("{side}x{side}"),
            side * side,
            nnz,
            peak_mb(),
            posterior.estimate.map_status,
            posterior.estimate.map_iterations,
        );
    }
}
