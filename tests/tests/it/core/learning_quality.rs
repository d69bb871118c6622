//! Learning quality, through the core's public API (`ActiveLearner`, `Strategy`, the worlds):
//! deterministic, seeded, not timed. Each test runs a few seeded trials of the paper's
//! experiments at sizes that keep the whole module to a few seconds in release mode, and
//! asserts the paper's claims over them: the quadratic's mean policy is optimal within five
//! iterations in most trials (section 4.1), entropy queries beat random ones on a goal grid
//! at the same demonstration size (section 4.3), and a noisy expert still teaches.
//!
//! Policy errors are measured against the target's exact `Q*` from the independent `f64`
//! reference (`active_irl_tests::reference`), with the FORMATS.md rule.

use active_irl::memory::LearnerMemory;
use active_irl_core::StateId;
use active_irl_core::active::{
    ActiveLearner, BoltzmannExpert, DemoStore, Expert, Iteration, PolicyExpert, StepError,
};
use active_irl_core::posterior::Inference;
use active_irl_core::query::{Entropy, Strategy};
use active_irl_core::sampler::{LocalProposal, OffBox, WalkOptions, WalkStep};
use active_irl_core::worlds::{GridWorld, Line, World};
use active_irl_core::{
    BoxPrior, Pair, Prior, Quadratic, RewardKind, RewardModel, Tabular, TabularLikelihood, random,
};
use active_irl_tests::local_inference;
use active_irl_tests::reference::{self, RefMdp};
use active_irl_tests::strategies::OwnedMdp as Built;
use rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

/// The exact `Q*` of a state reward on `built` (`f64` reference) and its greedy policy.
fn reference_target(built: &Built, reward: &[f32]) -> (Vec<f64>, Vec<u8>) {
    let r: Vec<f64> = reward.iter().map(|&v| f64::from(v)).collect();
    let a = built.num_actions;
    let q = RefMdp::from_core(&built.mdp()).q_star(&reference::broadcast(&r, a));
    let policy = reference::greedy(&q, a)
        .into_iter()
        .map(|b| b as u8)
        .collect();
    (q, policy)
}

fn learner_error<E>(e: StepError<E>) -> String
where
    E: std::fmt::Debug,
{
    format!("{e:?}")
}

/// Section 4.1: the paper's quadratic problem and Algorithm 1 at the paper's settings (21
/// states, `gamma = 0.9`, the initial demonstration of the paper, PolicyWalk with step 0.05,
/// 500 burn-in steps, `N = 400` samples 5 steps apart, `eta = 500`, `K = 10`, the optimal
/// expert). Returns, per iteration 1 to 5, whether the greedy actions of the mean policy are
/// optimal in every state.
fn quadratic_trial(seed: u64) -> Vec<bool> {
    let line = Line::paper();
    let built = Built::of_world(&line, 0.9);
    let mut positions = vec![0.0; line.num_states()];
    line.positions(&mut positions).unwrap();
    let model = Quadratic::new_checked(&positions).unwrap();
    let mut target_reward = vec![0.0; positions.len()];
    model.reward(&[-1.0, 0.15], &mut target_reward);
    let (q_target, target) = reference_target(&built, &target_reward);
    let (s, a, k) = (21, 2, 10);
    let (lo, hi) = ([-1.0f32, -1.0], [0.0f32, 1.0]);
    let prior = BoxPrior::per_parameter(&lo, &hi).unwrap();
    let inference = Inference::PolicyWalk {
        walk: WalkOptions {
            step: WalkStep::Uniform(0.05),
            burn_in: 500,
            thinning: 5,
        },
        samples: 400,
    };
    let problem = TabularLikelihood::new_checked(built.mdp(), model, 500.0).unwrap();
    let mut memory = LearnerMemory::new(s, a, 2, k, s, 1);
    let mut demo = DemoStore::<64>::new();
    for (state, action) in [(0, 1), (1, 1), (2, 1), (18, 0), (19, 0), (20, 0)] {
        demo.push(Pair { state, action }).unwrap();
    }
    // The box centre, on the walk's grid (as `experiment quadratic`).
    let buffers = memory.buffers(&[-0.5, 0.0], demo.as_mut_view()).unwrap();
    let mut learner =
        ActiveLearner::new_checked(problem, prior, Entropy, inference, buffers).unwrap();
    let mut expert = PolicyExpert::new(&target);
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let mut optimal = Vec::new();
    for _ in 0..5 {
        learner
            .step(&mut expert, &mut rng, &mut |it: &Iteration<'_>| {
                optimal.push(reference::policy_error(&q_target, a, it.learned_policy) == 0.0);
            })
            .map_err(learner_error)
            .unwrap();
    }
    optimal
}

/// The paper (section 4.1, Figure 3): the mean policy is optimal by iteration 5. Over 20
/// seeds (0 to 19), at least 14 reach an optimal mean policy at some iteration up to 5, and
/// at least half are optimal at iteration 5 itself. (Over 50 trials of `experiment
/// quadratic`, docs/RESULTS.md: 0.86 by iteration 5, 0.54 at it; the thresholds leave room
/// for the sampling noise of 20 trials, about 0.08 and 0.11 standard deviations, while a
/// learner that ignores the answers or queries the wrong states stays near the first
/// iteration's 0.06.)
///
/// Runtime: 20 trials of 5 iterations of 2,500 PolicyWalk steps on 21 states, about a
/// second in release mode.
#[test]
fn quadratic_mean_policy_is_optimal_by_iteration_5_in_most_seeds() {
    let runs: Vec<Vec<bool>> = (0..20).map(quadratic_trial).collect();
    let by_5 = runs.iter().filter(|r| r.iter().any(|&o| o)).count();
    let at_5 = runs.iter().filter(|r| r[4]).count();
    let first = runs.iter().filter(|r| r[0]).count();
    assert!(
        by_5 >= 14,
        "optimal by iteration 5 in {by_5} of 20 seeds (at 5: {at_5}, at 1: {first}): {runs:?}"
    );
    assert!(
        at_5 >= 10,
        "optimal at iteration 5 in {at_5} of 20 seeds (by 5: {by_5}): {runs:?}"
    );
    assert!(
        at_5 > first,
        "no progress: {first} optimal at iteration 1, {at_5} at 5"
    );
}

/// The 8 x 8 goal grid (slip 0.1, `gamma = 0.95`, `r = 1` at one goal cell): the settings
/// shared by both strategies.
struct GoalGrid {
    built: Built,
}

impl GoalGrid {
    fn new() -> Self {
        let grid = GridWorld::new_checked(8, 8, 0.1).unwrap();
        GoalGrid {
            built: Built::of_world(&grid, 0.95),
        }
    }

    /// One trial: a seeded goal and initial demonstration (4 distinct states), then
    /// `iterations` iterations of Algorithm 2 (the tabular state reward on `[0, 1]^64`, the
    /// MAP, `N = 20` points of a uniform ball of radius `0.1 sqrt(S) = 0.8` clamped into the
    /// box, `K = 10`), `queries` queries each, answered by `expert_eta`'s Boltzmann expert
    /// (`None`: the optimal expert); the learner's `eta` is `learner_eta`. Returns the policy
    /// error of the MAP's greedy policy before each iteration's queries and after the last.
    fn trial(
        &self,
        seed: u64,
        strategy: Strategy<'static>,
        expert_eta: Option<f32>,
        learner_eta: f32,
        iterations: usize,
        queries: usize,
    ) -> Vec<f64> {
        let (s, a) = (self.built.num_states, self.built.num_actions);
        let mut setup = Xoshiro256PlusPlus::seed_from_u64(seed);
        let goal = random::below(&mut setup, s as u32) as usize;
        let mut reward = vec![0.0f32; s];
        reward[goal] = 1.0;
        let (q_target, policy) = reference_target(&self.built, &reward);
        let q32: Vec<f32> = q_target.iter().map(|&q| q as f32).collect();
        let mut optimal = PolicyExpert::new(&policy);
        let mut noisy = expert_eta.map(|eta| {
            BoltzmannExpert::new_checked(
                &q32,
                a,
                eta,
                Xoshiro256PlusPlus::seed_from_u64(seed + 1000),
            )
            .unwrap()
        });
        let mut answer = |x: StateId| -> u8 {
            match noisy.as_mut() {
                Some(e) => e.answer(x).unwrap(),
                None => optimal.answer(x).unwrap(),
            }
        };
        let mut demo = DemoStore::<64>::new();
        let mut initial = [0; 4];
        active_irl_core::query::random_distinct(s, &mut initial, 0, &mut setup);
        for &x in &initial {
            demo.push(Pair {
                state: x,
                action: answer(x),
            })
            .unwrap();
        }
        let prior = BoxPrior::uniform(0.0, 1.0).unwrap();
        let mut start = vec![0.0f32; s];
        prior.jittered_start(&mut setup, &mut start);
        let inference = local_inference(0.8, LocalProposal::UniformBall, OffBox::Clamp, 20);
        let problem = TabularLikelihood::new_checked(
            self.built.mdp(),
            Tabular::new(RewardKind::State, s, a),
            learner_eta,
        )
        .unwrap();
        let mut memory = LearnerMemory::new(s, a, s, 10, s, queries);
        let buffers = memory.buffers(&start, demo.as_mut_view()).unwrap();
        let mut learner =
            ActiveLearner::new_checked(problem, prior, strategy, inference, buffers).unwrap();
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed + 2000);
        let mut errors = Vec::new();
        for _ in 0..iterations {
            let asked = learner.ask(&mut rng).unwrap().to_vec();
            errors.push(reference::policy_error(
                &q_target,
                a,
                learner.learned_policy(),
            ));
            for x in asked {
                let b = answer(x);
                learner.tell(x, b).unwrap();
            }
        }
        learner.estimate(&mut rng).unwrap();
        errors.push(reference::policy_error(
            &q_target,
            a,
            learner.learned_policy(),
        ));
        errors
    }
}

fn mean(v: impl Iterator<Item = f64>) -> f64 {
    let (sum, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    sum / n as f64
}

/// The paper (section 4.3, Figure 6, goal reward): entropy queries need fewer demonstrations
/// than random ones for the same policy error. Over 20 seeds of the 8 x 8 goal grid, with
/// the optimal expert, the mean policy error after 4 initial pairs and 5 iterations of 2
/// queries (14 pairs) is lower with `Strategy::Entropy` than with `Strategy::Random`, the same
/// learner, goal and initial demonstration in each pair of trials.
///
/// Runtime: 20 x 2 trials of 5 Algorithm 2 iterations on 64 states, a few seconds in
/// release mode (the random baseline skips the sampler).
#[test]
fn entropy_queries_beat_random_on_a_goal_grid() {
    let grid = GoalGrid::new();
    let (iterations, queries) = (5, 2);
    let mut active = Vec::new();
    let mut passive = Vec::new();
    for seed in 0..20 {
        active.push(grid.trial(seed, Strategy::Entropy, None, 5.0, iterations, queries));
        passive.push(grid.trial(seed, Strategy::Random, None, 5.0, iterations, queries));
    }
    let at = |runs: &[Vec<f64>], i: usize| mean(runs.iter().map(|r| r[i]));
    let curve = |runs: &[Vec<f64>]| (0..=iterations).map(|i| at(runs, i)).collect::<Vec<_>>();
    let (ca, cr) = (curve(&active), curve(&passive));
    assert_eq!(ca[0], cr[0], "both start from the same demonstration");
    assert!(
        ca[iterations] < cr[iterations],
        "mean policy error at {} pairs: entropy {} vs random {} (curves {ca:?} vs {cr:?})",
        4 + iterations * queries,
        ca[iterations],
        cr[iterations]
    );
}

/// A noisy expert (Boltzmann with `eta = 5`, which the learner assumes too) still teaches:
/// over 20 seeds of the 8 x 8 goal grid with entropy queries, the mean policy error after 8
/// iterations of 2 queries is below that of the 4 initial pairs.
#[test]
fn a_noisy_expert_still_improves_the_policy() {
    let grid = GoalGrid::new();
    let iterations = 8;
    let runs: Vec<Vec<f64>> = (0..20)
        .map(|seed| grid.trial(seed, Strategy::Entropy, Some(5.0), 5.0, iterations, 2))
        .collect();
    let first = mean(runs.iter().map(|r| r[0]));
    let last = mean(runs.iter().map(|r| r[iterations]));
    assert!(
        last < first,
        "mean policy error {first} with 4 pairs, {last} with {} pairs",
        4 + 2 * iterations
    );
}
