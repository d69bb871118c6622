//! The active-learning loop (Algorithms 1 and 2) through the core API: the paper's quadratic
//! problem, determinism, and the random baseline.

use active_irl::memory::LearnerMemory;
use active_irl::optimal::Optimal;
use active_irl_core::active::{ActiveLearner, DemoStore, Iteration, PolicyExpert, StepError};
use active_irl_core::posterior::Inference;
use active_irl_core::query::{Entropy, Strategy};
use active_irl_core::sampler::{LocalProposal, OffBox, WalkOptions, WalkStep};
use active_irl_core::worlds::{Line, World};
use active_irl_core::{
    BoxPrior, Error, Mdp, Pair, Problem, Quadratic, Reward, RewardModel, Transitions, solve,
};
use active_irl_tests::local_inference;
use rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

/// The transitions of a world, built once into owned buffers.
struct Built {
    num_states: usize,
    num_actions: usize,
    run_end: Vec<u32>,
    next: Vec<u16>,
    prob: Vec<f32>,
}

impl Built {
    fn new(world: &impl World) -> Self {
        let (s, a) = (world.num_states(), world.num_actions());
        let (mut run_end, mut next, mut prob) = (
            vec![0; s * a],
            vec![0; world.max_nonzeros()],
            vec![0.0; world.max_nonzeros()],
        );
        let nnz = world.build(&mut run_end, &mut next, &mut prob).unwrap();
        next.truncate(nnz);
        prob.truncate(nnz);
        Built {
            num_states: s,
            num_actions: a,
            run_end,
            next,
            prob,
        }
    }

    fn mdp(&self) -> Mdp<'_> {
        let t = Transitions::new_checked(
            self.num_states,
            self.num_actions,
            &self.run_end,
            &self.next,
            &self.prob,
        )
        .unwrap();
        Mdp::new_checked(t, 0.9).unwrap()
    }

    /// The greedy policy and `Q*` of a state reward.
    fn optimal(&self, reward: &[f32]) -> (Vec<u8>, Vec<f32>) {
        let mdp = self.mdp();
        let target = Optimal::solve(&mdp, Reward::state(&mdp, reward).unwrap()).unwrap();
        (target.policy, target.q)
    }
}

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
            built: Built::new(&line),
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
fn quadratic_alg1(seed: u64, iterations: usize) -> (Vec<u16>, Vec<f32>, Vec<u8>) {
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
    let problem = Problem::new_checked(mdp, model, 500.0).unwrap();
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
    let x = |s: u16| lp.positions[s as usize];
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
    let (target, q_target) = lp.target_policy();
    let mut all_queries = Vec::new();
    let mut all_solves = Vec::new();
    for strategy in [Strategy::Entropy, Strategy::Random] {
        let model = Quadratic::new_checked(&lp.positions).unwrap();
        let problem = Problem::new_checked(lp.mdp(), model, 50.0).unwrap();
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
        let error = solve::policy_error(&q_target, a, learner.learned_policy()).unwrap();
        assert!((0.0..=1.0).contains(&error));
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
    let problem = Problem::new_checked(lp.mdp(), model, 5.0).unwrap();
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
