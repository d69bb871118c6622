//! The active-learning loop (Algorithms 1 and 2) through the core API: the paper's quadratic
//! problem, determinism, and the random baseline.

use active_irl::memory::LearnerMemory;
use active_irl::optimal::Optimal;
use active_irl_core::active::{
    ActiveLearner, ActiveSettings, DemoStore, Inference, Iteration, PolicyExpert, Strategy,
};
use active_irl_core::gridworld::Line;
use active_irl_core::sampler::{LocalOptions, LocalProposal, OffBox, WalkOptions};
use active_irl_core::{
    BoxPrior, MapOptions, Mdp, Pair, Quadratic, Reward, RewardModel, Transitions, solve,
};
use rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

struct LineProblem {
    run_end: Vec<u32>,
    next: Vec<u16>,
    prob: Vec<f32>,
    positions: Vec<f32>,
}

impl LineProblem {
    fn new() -> Self {
        let line = Line::paper();
        let n = line.num_states();
        let (mut run_end, mut next, mut prob) = (
            vec![0; n * 2],
            vec![0; line.max_nonzeros()],
            vec![0.0; line.max_nonzeros()],
        );
        let nnz = line.build(&mut run_end, &mut next, &mut prob).unwrap();
        next.truncate(nnz);
        prob.truncate(nnz);
        let mut positions = vec![0.0; n];
        line.positions(&mut positions).unwrap();
        LineProblem {
            run_end,
            next,
            prob,
            positions,
        }
    }

    fn mdp(&self) -> Mdp<'_> {
        let t = Transitions::new_checked(
            self.positions.len(),
            2,
            &self.run_end,
            &self.next,
            &self.prob,
        )
        .unwrap();
        Mdp::new_checked(t, 0.9).unwrap()
    }

    /// The expert's greedy policy of `r(x) = -(x - 0.15)^2`, and the target's `Q*`.
    fn target_policy(&self) -> (Vec<u8>, Vec<f32>) {
        let mdp = self.mdp();
        let model = Quadratic::new_checked(&self.positions).unwrap();
        let mut r = vec![0.0; self.positions.len()];
        model.reward(&[-1.0, 0.15], &mut r);
        let target = Optimal::solve(&mdp, Reward::state(&mdp, &r).unwrap()).unwrap();
        (target.policy, target.q)
    }
}

fn initial_demo() -> DemoStore<64> {
    let mut demo = DemoStore::<64>::new();
    for (state, action) in [(0, 1), (1, 1), (2, 1), (18, 0), (19, 0), (20, 0)] {
        demo.push(Pair { state, action }).unwrap();
    }
    demo
}

/// Runs Algorithm 1 on the quadratic problem; returns the queried states per iteration and
/// the final mean reward parameters.
fn quadratic_alg1(seed: u64, iterations: usize) -> (Vec<u16>, Vec<f32>, Vec<u8>) {
    let lp = LineProblem::new();
    let mdp = lp.mdp();
    let model = Quadratic::new_checked(&lp.positions).unwrap();
    let (lo, hi) = ([-1.0f32, -1.0], [0.0f32, 1.0]);
    let prior = BoxPrior::per_parameter(&lo, &hi).unwrap();
    let (s, a, k) = (21, 2, 10);
    let settings = ActiveSettings {
        inference: Inference::PolicyWalk {
            walk: WalkOptions {
                delta: 0.05,
                burn_in: 500,
                thinning: 5,
            },
            samples: 400,
        },
        strategy: Strategy::Entropy,
        bins: k,
    };
    let mut memory = LearnerMemory::new(s, a, 2, k, s, 1);
    let buffers = memory.buffers(&[-0.5, 0.0]).unwrap();
    let mut learner =
        ActiveLearner::new_checked(mdp, model, prior, 500.0, settings, buffers).unwrap();
    let (target, _) = lp.target_policy();
    let mut expert = PolicyExpert::new(&target);
    let mut demo = initial_demo();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let mut queries = Vec::new();
    let mut solves = Vec::new();
    for _ in 0..iterations {
        learner
            .step(
                demo.as_mut_view(),
                &mut expert,
                &mut rng,
                &mut |it: &Iteration<'_>| {
                    queries.extend_from_slice(it.queries);
                    solves.push(it.solves);
                },
            )
            .unwrap();
    }
    assert!(
        solves.iter().all(|&n| n > 0),
        "every iteration solves MDPs: {solves:?}"
    );
    (
        queries,
        learner.buffers().theta.to_vec(),
        learner.buffers().learned_policy.to_vec(),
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
    let mdp = lp.mdp();
    let (s, a, k, q) = (21, 2, 10, 2);
    let (lo, hi) = ([-1.0f32, -1.0], [0.0f32, 1.0]);
    let prior = BoxPrior::per_parameter(&lo, &hi).unwrap();
    let (target, q_target) = lp.target_policy();
    let mut all_queries = Vec::new();
    let mut all_solves = Vec::new();
    for strategy in [Strategy::Entropy, Strategy::Random] {
        let model = Quadratic::new_checked(&lp.positions).unwrap();
        let settings = ActiveSettings {
            inference: Inference::Local {
                map: MapOptions::DEFAULT,
                local: LocalOptions {
                    radius: 0.1,
                    proposal: LocalProposal::UniformBall,
                    off_box: OffBox::Clamp,
                },
                samples: 20,
            },
            strategy,
            bins: k,
        };
        let mut memory = LearnerMemory::new(s, a, 2, k, s, q);
        let buffers = memory.buffers(&[-0.45, 0.05]).unwrap();
        let mut learner =
            ActiveLearner::new_checked(mdp, model, prior, 50.0, settings, buffers).unwrap();
        let mut expert = PolicyExpert::new(&target);
        let mut demo = initial_demo();
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(3);
        let mut queries = Vec::new();
        for _ in 0..4 {
            learner
                .step(
                    demo.as_mut_view(),
                    &mut expert,
                    &mut rng,
                    &mut |it: &Iteration<'_>| {
                        assert_eq!(it.queries.len(), q);
                        assert_ne!(it.queries[0], it.queries[1], "distinct queries");
                        queries.extend_from_slice(it.queries);
                    },
                )
                .unwrap();
        }
        assert_eq!(demo.len(), 6 + 4 * q);
        all_solves.push(learner.total_solves());
        let error = solve::policy_error(&q_target, a, learner.buffers().learned_policy).unwrap();
        assert!((0.0..=1.0).contains(&error));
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
    let mdp = lp.mdp();
    let model = Quadratic::new_checked(&lp.positions).unwrap();
    let prior = BoxPrior::uniform(-1.0, 1.0).unwrap();
    let settings = ActiveSettings {
        inference: Inference::Local {
            map: MapOptions::DEFAULT,
            local: LocalOptions {
                radius: 0.1,
                proposal: LocalProposal::Gaussian,
                off_box: OffBox::Reject,
            },
            samples: 5,
        },
        strategy: Strategy::Entropy,
        bins: 10,
    };
    let mut memory = LearnerMemory::new(21, 2, 2, 10, 21, 1);
    let buffers = memory.buffers(&[-0.5, 0.1]).unwrap();
    let mut learner =
        ActiveLearner::new_checked(mdp, model, prior, 5.0, settings, buffers).unwrap();
    let mut demo = DemoStore::<6>::new();
    for pair in initial_demo() {
        demo.push(pair).unwrap();
    }
    let (target, _) = lp.target_policy();
    let mut expert = PolicyExpert::new(&target);
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(0);
    let err = learner
        .step(demo.as_mut_view(), &mut expert, &mut rng, &mut ())
        .unwrap_err();
    assert!(
        matches!(err, active_irl_core::Error::Capacity { capacity: 6, .. }),
        "{err:?}"
    );
}
