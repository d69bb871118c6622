//! The active-learning loop (Algorithms 1 and 2) through the core API: the paper's quadratic
//! problem, determinism, the random baseline, ask/tell and `step_async` against `step`, and
//! the expert's own errors.

use active_irl::memory::LearnerMemory;
use active_irl_core::StateId;
use active_irl_core::active::{
    ActiveLearner, DemoStore, Expert, Iteration, PolicyExpert, StepError,
};
use active_irl_core::posterior::Inference;
use active_irl_core::query::{Entropy, Strategy};
use active_irl_core::sampler::{LocalProposal, OffBox, WalkOptions, WalkStep};
use active_irl_core::worlds::{GridWorld, Line, World};
use active_irl_core::{
    BoxPrior, Error, Mdp, Observer, Pair, Prior, Quadratic, RewardKind, RewardModel, Tabular,
    TabularLikelihood, solve,
};
use active_irl_tests::asynch::{Hesitant, block_on};
use active_irl_tests::local_inference;
use active_irl_tests::strategies::OwnedMdp as Built;
use rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

struct LineProblem {
    built: Built,
    positions: Vec<f32>,
}

impl LineProblem {
    fn new() -> Self {
        let line = Line::paper();
        let mut positions = vec![0.0; line.num_states()];
        line.positions(&mut positions).unwrap();
        LineProblem {
            built: Built::of_world(&line, 0.9),
            positions,
        }
    }

    fn mdp(&self) -> Mdp<'_> {
        self.built.mdp()
    }

    /// The expert's greedy policy of `r(x) = -(x - 0.15)^2`, and the target's `Q*`.
    fn target_policy(&self) -> (Vec<u8>, Vec<f32>) {
        let model = Quadratic::new_checked(&self.positions).unwrap();
        let mut r = vec![0.0; self.positions.len()];
        model.reward(&[-1.0, 0.15], &mut r);
        self.built.optimal(&r)
    }
}

fn initial_demo() -> DemoStore<64> {
    let mut demo = DemoStore::<64>::new();
    for (state, action) in [(0, 1), (1, 1), (2, 1), (18, 0), (19, 0), (20, 0)] {
        demo.push(Pair { state, action }).unwrap();
    }
    demo
}

/// Runs Algorithm 1 on the quadratic problem; returns the queried states per iteration, the
/// final chain state and the learned policy.
fn quadratic_alg1(seed: u64, iterations: usize) -> (Vec<StateId>, Vec<f32>, Vec<u8>) {
    let lp = LineProblem::new();
    let mdp = lp.mdp();
    let model = Quadratic::new_checked(&lp.positions).unwrap();
    let (lo, hi) = ([-1.0f32, -1.0], [0.0f32, 1.0]);
    let prior = BoxPrior::per_parameter(&lo, &hi).unwrap();
    let (s, a, k) = (21, 2, 10);
    let inference = Inference::PolicyWalk {
        walk: WalkOptions {
            step: WalkStep::Uniform(0.05),
            burn_in: 500,
            thinning: 5,
        },
        samples: 400,
    };
    let problem = TabularLikelihood::new_checked(mdp, model, 500.0).unwrap();
    let mut memory = LearnerMemory::new(s, a, 2, k, s, 1);
    let mut demo = initial_demo();
    let buffers = memory.buffers(&[-0.5, 0.0], demo.as_mut_view()).unwrap();
    let mut learner =
        ActiveLearner::new_checked(problem, prior, Entropy, inference, buffers).unwrap();
    let (target, _) = lp.target_policy();
    let mut expert = PolicyExpert::new(&target);
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let mut queries = Vec::new();
    let mut solves = Vec::new();
    for _ in 0..iterations {
        learner
            .step(&mut expert, &mut rng, &mut |it: &Iteration<'_>| {
                queries.extend_from_slice(it.queries);
                solves.push(it.solves);
            })
            .unwrap();
    }
    assert!(
        solves.iter().all(|&n| n > 0),
        "every iteration solves MDPs: {solves:?}"
    );
    (
        queries,
        learner.theta().to_vec(),
        learner.learned_policy().to_vec(),
    )
}

#[test]
fn quadratic_queries_bisect_toward_the_optimum() {
    let (queries, _, policy) = quadratic_alg1(1, 5);
    let lp = LineProblem::new();
    let x = |s: StateId| lp.positions[s as usize];
    // The first query lies strictly between the demonstrated regions.
    assert!(
        x(queries[0]) > -0.8 && x(queries[0]) < 0.8,
        "first query x = {}",
        x(queries[0])
    );
    // Later queries close in on x = 0.15, where the optimal action changes.
    let last = x(*queries.last().unwrap());
    assert!(
        (last - 0.15).abs() <= 0.25,
        "queries {:?}",
        queries.iter().map(|&s| x(s)).collect::<Vec<_>>()
    );
    let (target, q_target) = lp.target_policy();
    let error = solve::policy_error(&q_target, 2, &policy).unwrap();
    assert!(
        error <= 0.1,
        "policy error after 5 iterations {error}, policy {policy:?} vs {target:?}"
    );
}

#[test]
fn same_seed_same_queries_other_seed_other_chain() {
    let (q1, t1, _) = quadratic_alg1(5, 3);
    let (q2, t2, _) = quadratic_alg1(5, 3);
    assert_eq!(q1, q2);
    assert_eq!(t1, t2);
    let (_, t3, _) = quadratic_alg1(6, 3);
    assert_ne!(t1, t3, "another seed moves the chain elsewhere");
}

#[test]
fn algorithm2_and_random_baseline_run_with_the_same_learner() {
    let lp = LineProblem::new();
    let (s, a, k, q) = (21, 2, 10, 2);
    let (lo, hi) = ([-1.0f32, -1.0], [0.0f32, 1.0]);
    let prior = BoxPrior::per_parameter(&lo, &hi).unwrap();
    let (target, _) = lp.target_policy();
    let mut all_queries = Vec::new();
    let mut all_solves = Vec::new();
    for strategy in [Strategy::Entropy, Strategy::Random] {
        let model = Quadratic::new_checked(&lp.positions).unwrap();
        let problem = TabularLikelihood::new_checked(lp.mdp(), model, 50.0).unwrap();
        let inference = local_inference(0.1, LocalProposal::UniformBall, OffBox::Clamp, 20);
        let mut memory = LearnerMemory::new(s, a, 2, k, s, q);
        let mut demo = initial_demo();
        let buffers = memory.buffers(&[-0.45, 0.05], demo.as_mut_view()).unwrap();
        let mut learner =
            ActiveLearner::new_checked(problem, prior, strategy, inference, buffers).unwrap();
        let mut expert = PolicyExpert::new(&target);
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(3);
        let mut queries = Vec::new();
        for _ in 0..4 {
            learner
                .step(&mut expert, &mut rng, &mut |it: &Iteration<'_>| {
                    assert_eq!(it.queries.len(), q);
                    assert_ne!(it.queries[0], it.queries[1], "distinct queries");
                    queries.extend_from_slice(it.queries);
                })
                .unwrap();
        }
        assert_eq!(learner.demonstration().len(), 6 + 4 * q);
        all_solves.push(learner.total_solves());
        assert_eq!(
            demo.len(),
            6 + 4 * q,
            "the answers are in the caller's store"
        );
        all_queries.push(queries);
    }
    assert_ne!(
        all_queries[0], all_queries[1],
        "the strategies query differently"
    );
    // The entropy strategy spends N = 20 sampler solves per iteration on top of the MAP; the
    // random baseline needs no posterior and spends only the MAP's.
    assert!(all_solves[0] >= 4 * 20 + 4, "{all_solves:?}");
    assert!(
        all_solves[1] >= 4,
        "the MAP solves at least once per iteration: {all_solves:?}"
    );
}

#[test]
fn a_full_store_is_an_error_before_asking() {
    let lp = LineProblem::new();
    let model = Quadratic::new_checked(&lp.positions).unwrap();
    let problem = TabularLikelihood::new_checked(lp.mdp(), model, 5.0).unwrap();
    let prior = BoxPrior::uniform(-1.0, 1.0).unwrap();
    let inference = local_inference(0.1, LocalProposal::Gaussian, OffBox::Reject, 5);
    let mut memory = LearnerMemory::new(21, 2, 2, 10, 21, 1);
    let mut demo = DemoStore::<6>::new();
    for pair in initial_demo() {
        demo.push(pair).unwrap();
    }
    let buffers = memory.buffers(&[-0.5, 0.1], demo.as_mut_view()).unwrap();
    let mut learner =
        ActiveLearner::new_checked(problem, prior, Entropy, inference, buffers).unwrap();
    let (target, _) = lp.target_policy();
    let mut expert = PolicyExpert::new(&target);
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(0);
    let err = learner.step(&mut expert, &mut rng, &mut ()).unwrap_err();
    assert!(
        matches!(err, StepError::Learner(Error::Capacity { capacity: 6, .. })),
        "{err:?}"
    );
    let err = learner.ask(&mut rng).unwrap_err();
    assert!(
        matches!(err, Error::Capacity { capacity: 6, .. }),
        "{err:?}"
    );
    assert_eq!(learner.total_solves(), 0, "nothing was solved");
    assert!(learner.last_iteration().is_none());
    assert!(learner.tell(3, 0).is_err(), "no room for an answer either");
    assert_eq!(learner.demonstration().len(), 6);
}

// ---- ask/tell by hand against step --------------------------------------------------------

/// A 3x3 slippery grid whose expert heads for the far corner (state 8), with a
/// state-tabular reward on the box `[0, 1]`.
struct GridCase {
    built: Built,
    target: Vec<u8>,
}

impl GridCase {
    fn new() -> Self {
        let grid = GridWorld::new_checked(3, 3, 0.1).unwrap();
        let built = Built::of_world(&grid, 0.9);
        let mut goal = vec![0.0; grid.num_states()];
        grid.goal_reward(8, &mut goal).unwrap();
        let (target, _) = built.optimal(&goal);
        GridCase { built, target }
    }
}

/// What the learner did, iteration by iteration.
#[derive(Debug, PartialEq)]
struct Trace {
    /// The iteration number after each iteration.
    iterations: Vec<u32>,
    /// The queries of each iteration.
    queries: Vec<Vec<StateId>>,
    /// `theta` after each iteration.
    thetas: Vec<Vec<f32>>,
    /// The learned policy after each iteration.
    policies: Vec<Vec<u8>>,
    /// `Hbar` of each iteration.
    entropies: Vec<Vec<f32>>,
    /// The MDP solves of each iteration.
    solves: Vec<u32>,
    /// The demonstration at the end.
    demonstration: Vec<Pair>,
    /// All MDP solves.
    total_solves: u64,
}

impl Trace {
    fn record(&mut self, it: &Iteration<'_>) {
        self.iterations.push(it.iteration);
        self.queries.push(it.queries.to_vec());
        self.thetas.push(it.theta.to_vec());
        self.policies.push(it.learned_policy.to_vec());
        self.entropies.push(it.entropy.to_vec());
        self.solves.push(it.solves);
    }
}

/// How the loop is driven.
#[derive(Clone, Copy, Debug)]
enum Drive {
    /// `step` with the expert; the observer records each iteration.
    Step,
    /// `ask`, the expert's answers, `tell`, recorded from the learner's accessors.
    ByHand,
    /// `step_async` with the expert behind [`Hesitant`], under [`block_on`].
    Async,
}

const INITIAL_GRID_STATES: [StateId; 2] = [0, 4];

/// Runs `iterations` iterations of the loop with `q` queries each on the grid, from the same
/// seeded start whatever the drive.
fn grid_trace(case: &GridCase, inference: Inference, drive: Drive, iterations: usize) -> Trace {
    let (s, a, q) = (case.built.num_states, case.built.num_actions, 2);
    let prior = BoxPrior::uniform(0.0, 1.0).unwrap();
    let mut start = vec![0.0; s];
    prior.jittered_start(&mut Xoshiro256PlusPlus::seed_from_u64(11), &mut start);
    let problem = TabularLikelihood::new_checked(
        case.built.mdp(),
        Tabular::new(RewardKind::State, s, a),
        5.0,
    )
    .unwrap();
    let mut demo = DemoStore::<64>::new();
    for state in INITIAL_GRID_STATES {
        let action = case.target[state as usize];
        demo.push(Pair { state, action }).unwrap();
    }
    let mut memory = LearnerMemory::new(s, a, s, 10, s, q);
    let buffers = memory.buffers(&start, demo.as_mut_view()).unwrap();
    let mut learner =
        ActiveLearner::new_checked(problem, prior, Entropy, inference, buffers).unwrap();
    let mut expert = PolicyExpert::new(&case.target);
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(2009);
    let mut trace = Trace {
        iterations: Vec::new(),
        queries: Vec::new(),
        thetas: Vec::new(),
        policies: Vec::new(),
        entropies: Vec::new(),
        solves: Vec::new(),
        demonstration: Vec::new(),
        total_solves: 0,
    };
    for _ in 0..iterations {
        match drive {
            Drive::Step => learner
                .step(&mut expert, &mut rng, &mut |it: &Iteration<'_>| {
                    trace.record(it)
                })
                .unwrap(),
            Drive::Async => {
                let mut hesitant = Hesitant::new(&mut expert);
                let (stepped, polls) = block_on(learner.step_async(
                    &mut hesitant,
                    &mut rng,
                    &mut |it: &Iteration<'_>| trace.record(it),
                ));
                stepped.unwrap();
                assert_eq!(hesitant.answers, q, "every query answered");
                assert_eq!(polls, q + 1, "one wait a query, then done");
            }
            Drive::ByHand => {
                let queries = learner.ask(&mut rng).unwrap().to_vec();
                assert_eq!(learner.queries(), queries.as_slice());
                for &state in &queries {
                    let action = expert.answer(state).unwrap();
                    learner.tell(state, action).unwrap();
                }
                let estimate = learner.last_iteration().expect("asked").estimate;
                trace.iterations.push(learner.iteration());
                trace.queries.push(queries);
                trace.thetas.push(learner.theta().to_vec());
                trace.policies.push(learner.learned_policy().to_vec());
                trace.entropies.push(learner.entropy().to_vec());
                trace.solves.push(estimate.cost.solves);
            }
        }
    }
    trace.demonstration = learner.demonstration().to_vec();
    trace.total_solves = learner.total_solves();
    trace
}

/// `ask`/`tell` by hand, `step` and `step_async` with the same expert give the same run (the
/// same queries, answers, solves and `theta` bits), and the run is a real one: distinct
/// queries each iteration, answered by the expert's policy.
fn by_hand_matches_step(inference: Inference) {
    let case = GridCase::new();
    let iterations = 3;
    let stepped = grid_trace(&case, inference, Drive::Step, iterations);
    let by_hand = grid_trace(&case, inference, Drive::ByHand, iterations);
    assert_eq!(by_hand, stepped);
    let awaited = grid_trace(&case, inference, Drive::Async, iterations);
    assert_eq!(awaited, stepped);
    let bits = |t: &Trace| -> Vec<Vec<u32>> {
        t.thetas
            .iter()
            .map(|th| th.iter().map(|x| x.to_bits()).collect())
            .collect()
    };
    assert_eq!(bits(&awaited), bits(&stepped), "theta bit for bit");
    assert_eq!(stepped.iterations, [1, 2, 3]);
    let initial = INITIAL_GRID_STATES.len();
    assert_eq!(stepped.demonstration.len(), initial + 2 * iterations);
    for (i, queries) in stepped.queries.iter().enumerate() {
        assert_ne!(queries[0], queries[1], "distinct queries: {queries:?}");
        let told = &stepped.demonstration[initial + 2 * i..initial + 2 * (i + 1)];
        for (pair, &state) in told.iter().zip(queries) {
            assert_eq!(
                *pair,
                Pair {
                    state,
                    action: case.target[state as usize]
                }
            );
        }
    }
    assert!(
        stepped.solves.iter().all(|&n| n > 0),
        "{:?}",
        stepped.solves
    );
    assert_eq!(
        stepped.total_solves,
        stepped.solves.iter().map(|&n| n as u64).sum::<u64>()
    );
    assert_ne!(
        stepped.thetas[0],
        stepped.thetas[iterations - 1],
        "the answers move theta"
    );
}

#[test]
fn ask_and_tell_by_hand_match_step_algorithm2() {
    by_hand_matches_step(local_inference(
        0.2,
        LocalProposal::UniformBall,
        OffBox::Clamp,
        15,
    ));
}

#[test]
fn ask_and_tell_by_hand_match_step_algorithm1() {
    by_hand_matches_step(Inference::PolicyWalk {
        walk: WalkOptions {
            step: WalkStep::Uniform(0.1),
            burn_in: 40,
            thinning: 2,
        },
        samples: 30,
    });
}

// ---- the expert's own errors ----------------------------------------------------------------

/// The error of [`FlakyExpert`]: its own type, not the core's.
#[derive(Debug, PartialEq)]
struct LinkDown {
    answered: usize,
}

/// Answers from a policy until `left` answers are used up, then fails.
struct FlakyExpert<'a> {
    policy: &'a [u8],
    left: usize,
    answered: usize,
}

impl Expert for FlakyExpert<'_> {
    type Error = LinkDown;
    fn answer(&mut self, state: StateId) -> Result<u8, LinkDown> {
        if self.left == 0 {
            return Err(LinkDown {
                answered: self.answered,
            });
        }
        self.left -= 1;
        self.answered += 1;
        Ok(self.policy[state as usize])
    }
}

/// Keeps the number of each iteration it sees.
struct Seen(Vec<u32>);

impl Observer<Iteration<'_>> for Seen {
    fn observe(&mut self, it: &Iteration<'_>) {
        self.0.push(it.iteration);
    }
}

#[test]
fn the_experts_error_comes_back_unchanged_and_the_answers_before_it_stay() {
    let case = GridCase::new();
    let (s, a, q) = (case.built.num_states, case.built.num_actions, 2);
    let prior = BoxPrior::uniform(0.0, 1.0).unwrap();
    let problem = TabularLikelihood::new_checked(
        case.built.mdp(),
        Tabular::new(RewardKind::State, s, a),
        5.0,
    )
    .unwrap();
    let inference = local_inference(0.2, LocalProposal::UniformBall, OffBox::Clamp, 10);
    let mut memory = LearnerMemory::new(s, a, s, 10, s, q);
    let mut demo = DemoStore::<64>::new();
    demo.push(Pair {
        state: 0,
        action: case.target[0],
    })
    .unwrap();
    let start = vec![0.45; s];
    let buffers = memory.buffers(&start, demo.as_mut_view()).unwrap();
    let mut learner =
        ActiveLearner::new_checked(problem, prior, Entropy, inference, buffers).unwrap();
    // Three answers: the first iteration's two, then one of the second's.
    let mut expert = FlakyExpert {
        policy: &case.target,
        left: 3,
        answered: 0,
    };
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(4);
    let mut seen = Seen(Vec::new());
    learner.step(&mut expert, &mut rng, &mut seen).unwrap();
    let err: StepError<LinkDown> = learner.step(&mut expert, &mut rng, &mut seen).unwrap_err();
    assert_eq!(err, StepError::Expert(LinkDown { answered: 3 }));
    assert_eq!(seen.0, [1], "the failed iteration is not observed");
    assert_eq!(learner.iteration(), 2, "the second iteration asked");
    let queries = learner.queries().to_vec();
    let demonstration = learner.demonstration();
    assert_eq!(
        demonstration.len(),
        1 + 2 + 1,
        "the answers before the error stay"
    );
    assert_eq!(
        demonstration[3],
        Pair {
            state: queries[0],
            action: case.target[queries[0] as usize]
        }
    );
    // The caller may answer the rest by hand and go on.
    learner
        .tell(queries[1], case.target[queries[1] as usize])
        .unwrap();
    let mut expert = PolicyExpert::new(&case.target);
    learner.step(&mut expert, &mut rng, &mut seen).unwrap();
    assert_eq!(seen.0, [1, 3]);
    assert_eq!(learner.demonstration().len(), 1 + 3 * q);
}

/// The policy error takes any action count the MDP format allows, up to `MAX_ACTIONS`, and
/// refuses more.
#[test]
fn the_policy_error_takes_up_to_the_most_actions() {
    use active_irl_core::mdp::MAX_ACTIONS;
    // Two states: the best action is the last one in state 0 and the first in state 1.
    let a = MAX_ACTIONS;
    let mut q = vec![0.0f32; 2 * a];
    q[a - 1] = 1.0;
    q[a] = 1.0;
    let policy = [(a - 1) as u8, 3];
    assert_eq!(solve::policy_error(&q, a, &policy), Ok(0.5));
    let q = vec![0.0f32; 2 * (a + 1)];
    assert!(matches!(
        solve::policy_error(&q, a + 1, &[0, 0]),
        Err(active_irl_core::Error::Count { got, .. }) if got == a + 1
    ));
}
