//! Benchmarks of the posterior samplers and of one active-learning iteration.
//!
//! - PolicyWalk steps per second on a 10x10 grid-world (slip 0.1, gamma 0.95) with a tabular
//!   100-dimensional state reward in `[0, 1]` (grid step 0.05), a 20-pair demonstration and
//!   `eta = 5`; with the counts of policy evaluations and full solves.
//! - One Algorithm 2 iteration (MAP from the previous MAP, then the local sampler) on 10x10 with
//!   `N = 40` and 15x15 with `N = 15`, and the MDP solves it spent; against one Algorithm 1
//!   posterior estimate (PolicyWalk, 2,000 burn-in steps and 1,000 samples thinned by 10) on
//!   the same 10x10 problem.
//!
//! Run with `cargo bench -p active-irl --bench active`. Figures are the median of 5 runs.

use active_irl::memory::{LearnerMemory, StepMemory};
use active_irl::solving::OptimalSolution;
use std::time::Instant;

use active_irl_core::StateId;
use active_irl_core::active::{ActiveLearner, DemoStore, PolicyExpert};
use active_irl_core::mdp::PADDED_WIDTH;
use active_irl_core::posterior::{self, Inference};
use active_irl_core::query::Entropy;
use active_irl_core::sampler::{
    LocalOptions, LocalProposal, OffBox, PolicyWalk, WalkOptions, WalkStep,
};
use active_irl_core::solve::PolicyRows;
use active_irl_core::worlds::{GridWorld, World as _};
use active_irl_core::{
    BoxPrior, Demonstration, LogPosterior, MapOptions, Mdp, Pair, Reward, RewardKind, Tabular,
    TabularLikelihood, Transitions, WorkspaceMut, random,
};
use rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

/// A grid world in the padded layout (what the CLI hands the solvers for a grid world's
/// file); `BENCH_LAYOUT=csr` takes the general layout instead.
struct World {
    run_end: Vec<u32>,
    next: Vec<u16>,
    prob: Vec<f32>,
    padded_next: Vec<[u16; PADDED_WIDTH]>,
    padded_prob: Vec<[f32; PADDED_WIDTH]>,
    padded: bool,
    side: usize,
}

impl World {
    fn new(side: usize) -> Self {
        let g = GridWorld::new_checked(side, side, 0.1).unwrap();
        let (mut run_end, mut next, mut prob) = (
            vec![0; g.num_states() * 4],
            vec![0; g.max_nonzeros()],
            vec![0.0; g.max_nonzeros()],
        );
        let nnz = g.build(&mut run_end, &mut next, &mut prob).unwrap();
        next.truncate(nnz);
        prob.truncate(nnz);
        let rows = g.num_states() * 4;
        let mut padded_next = vec![[0u16; PADDED_WIDTH]; rows];
        let mut padded_prob = vec![[0f32; PADDED_WIDTH]; rows];
        g.build_padded(&mut padded_next, &mut padded_prob).unwrap();
        World {
            run_end,
            next,
            prob,
            padded_next,
            padded_prob,
            padded: std::env::var("BENCH_LAYOUT").as_deref() != Ok("csr"),
            side,
        }
    }
    fn mdp(&self) -> Mdp<'_> {
        if self.padded {
            let t = Transitions::padded_checked(
                self.side * self.side,
                4,
                &self.padded_next,
                &self.padded_prob,
            )
            .unwrap();
            return Mdp::new_checked(t, 0.95).unwrap();
        }
        let t = Transitions::new_checked(
            self.side * self.side,
            4,
            &self.run_end,
            &self.next,
            &self.prob,
        )
        .unwrap();
        Mdp::new_checked(t, 0.95).unwrap()
    }
}

/// A smooth random reward in [0, 1] and the target's greedy policy.
fn target(mdp: &Mdp<'_>, rng: &mut Xoshiro256PlusPlus) -> (Vec<f32>, Vec<u8>) {
    let s = mdp.num_states();
    let r: Vec<f32> = (0..s).map(|_| random::uniform01(rng)).collect();
    let policy = OptimalSolution::solve(mdp, Reward::state(mdp, &r).unwrap())
        .unwrap()
        .policy;
    (r, policy)
}

/// `n` pairs at random states, answered by `policy`.
fn demonstration(policy: &[u8], n: usize, rng: &mut Xoshiro256PlusPlus) -> Vec<Pair> {
    (0..n)
        .map(|_| {
            let state = random::below(rng, policy.len() as u32) as StateId;
            Pair {
                state,
                action: policy[state as usize],
            }
        })
        .collect()
}

/// Owned buffers of one workspace.
struct Buffers {
    floats: Vec<f32>,
    bytes: Vec<u8>,
    rows: Box<PolicyRows>,
    dims: (usize, usize),
}

impl Buffers {
    fn new(s: usize, a: usize) -> Self {
        Buffers {
            floats: vec![0.0; WorkspaceMut::f32_len(s, a)],
            bytes: vec![0; s],
            rows: Box::default(),
            dims: (s, a),
        }
    }

    fn view(&mut self) -> WorkspaceMut<'_> {
        WorkspaceMut::from_slices(self.dims.0, self.dims.1, &mut self.floats, &mut self.bytes)
            .unwrap()
            .with_policy_rows(&mut self.rows)
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    v[v.len() / 2]
}

fn policy_walk_rate() {
    let world = World::new(10);
    let mdp = world.mdp();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
    let (_, policy) = target(&mdp, &mut rng);
    let pairs = demonstration(&policy, 20, &mut rng);
    let demo = Demonstration::new_checked(&mdp, &pairs).unwrap();
    let problem =
        TabularLikelihood::new_checked(mdp, Tabular::new(RewardKind::State, 100, 4), 5.0).unwrap();
    let prior = BoxPrior::uniform(0.0, 1.0).unwrap();
    let posterior = LogPosterior::new_checked(&problem, &prior, demo).unwrap();
    let steps = 20_000u32;
    let mut rates = Vec::new();
    let mut last = None;
    for run in 0..5 {
        let mut theta = vec![0.5f32; 100];
        let mut proposal = vec![0.0f32; 100];
        let (mut a, mut b) = (Buffers::new(100, 4), Buffers::new(100, 4));
        let (mut wa, mut wb) = (a.view(), b.view());
        let mut walk = PolicyWalk::new_checked(
            posterior,
            WalkStep::Uniform(0.05),
            &mut wa,
            &mut wb,
            &mut theta,
            &mut proposal,
        )
        .unwrap();
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(run);
        let t = Instant::now();
        for _ in 0..steps {
            walk.step(&mut rng).unwrap();
        }
        rates.push(steps as f64 / t.elapsed().as_secs_f64());
        last = Some(walk.report());
    }
    let r = last.unwrap();
    println!(
        "policy_walk/10x10/100-dim: {:.0} steps/s (median of 5 x {steps} steps); acceptance {:.2}, {} solves of which {} with a policy improvement; {:.1} evaluation sweeps per solve",
        median(rates),
        r.acceptance(),
        r.cost.solves,
        r.full_solves,
        r.cost.evaluation_sweeps as f64 / r.cost.solves as f64
    );
}

fn algorithm2_iteration(side: usize, samples: u32, queries: usize) {
    let world = World::new(side);
    let mdp = world.mdp();
    let s = side * side;
    let mut times = Vec::new();
    let mut solves = Vec::new();
    for run in 0..5u64 {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(100 + run);
        let (_, policy) = target(&mdp, &mut rng);
        let mut expert = PolicyExpert::new(&policy);
        let mut demo = DemoStore::<256>::new();
        for _ in 0..10 {
            let state = random::below(&mut rng, s as u32) as StateId;
            demo.push(Pair {
                state,
                action: policy[state as usize],
            })
            .unwrap();
        }
        let inference = Inference::Local {
            map: MapOptions::DEFAULT,
            local: LocalOptions {
                radius: 0.1,
                proposal: LocalProposal::UniformBall,
                off_box: OffBox::Clamp,
            },
            samples,
        };
        let mut memory = LearnerMemory::new(s, 4, s, 10, s, queries);
        let start: Vec<f32> = (0..s)
            .map(|_| 0.5 + 0.05 * (2.0 * random::uniform01(&mut rng) - 1.0))
            .collect();
        let buffers = memory.buffers(&start, demo.as_mut_view()).unwrap();
        let prior = BoxPrior::uniform(0.0, 1.0).unwrap();
        let problem =
            TabularLikelihood::new_checked(mdp, Tabular::new(RewardKind::State, s, 4), 5.0)
                .unwrap();
        let mut learner =
            ActiveLearner::new_checked(problem, prior, Entropy, inference, buffers).unwrap();
        // The first iteration warms the MAP up; time the second (warm-started, as in the loop).
        learner.step(&mut expert, &mut rng, &mut ()).unwrap();
        let before = learner.total_solves();
        let t = Instant::now();
        learner.step(&mut expert, &mut rng, &mut ()).unwrap();
        times.push(t.elapsed().as_secs_f64());
        solves.push((learner.total_solves() - before) as f64);
    }
    println!(
        "algorithm2/{side}x{side}/N={samples}: {:.2} ms per iteration, {:.0} MDP solves (medians of 5)",
        median(times) * 1e3,
        median(solves)
    );
}

fn algorithm1_estimate() {
    let world = World::new(10);
    let mdp = world.mdp();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(7);
    let (_, policy) = target(&mdp, &mut rng);
    let pairs = demonstration(&policy, 20, &mut rng);
    let demo = Demonstration::new_checked(&mdp, &pairs).unwrap();
    let problem =
        TabularLikelihood::new_checked(mdp, Tabular::new(RewardKind::State, 100, 4), 5.0).unwrap();
    let prior = BoxPrior::uniform(0.0, 1.0).unwrap();
    let posterior = LogPosterior::new_checked(&problem, &prior, demo).unwrap();
    let mut memory = StepMemory::new(100, 4, 100, 10, 100);
    let mut buffers = memory.buffers(&[0.5f32; 100]).unwrap();
    let t = Instant::now();
    let walk = WalkOptions {
        step: WalkStep::Uniform(0.05),
        burn_in: 2_000,
        thinning: 10,
    };
    let estimate =
        posterior::estimate_walk(posterior, walk, 1_000, &mut buffers, &mut rng, &mut ()).unwrap();
    let report = estimate.walk.unwrap();
    println!(
        "algorithm1/10x10/N=1000 (burn-in 2000, thinning 10): {:.2} ms per posterior estimate, {} MDP solves ({} full)",
        t.elapsed().as_secs_f64() * 1e3,
        report.cost.solves,
        report.full_solves
    );
}

fn main() {
    // `cargo bench` passes --bench; `cargo test --benches` passes nothing we need.
    if std::env::args().any(|a| a == "--list") {
        return;
    }
    policy_walk_rate();
    algorithm2_iteration(10, 40, 2);
    algorithm2_iteration(15, 15, 10);
    algorithm1_estimate();
}
