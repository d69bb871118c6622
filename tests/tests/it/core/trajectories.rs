//! Trajectory queries in the core: the start states' scores against the forward
//! distribution of the states visited, the environment's draws against the transitions, and
//! the loop's trajectories (`horizon` pairs a query, each step a move of the MDP), by `step`
//! and by `step_async`.

use active_irl_core::query::{next_state, trajectory_scores};
use active_irl_tests::asynch::{Hesitant, block_on};
use active_irl_tests::strategies::{config, random_mdp};
use proptest::prelude::*;
use rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

/// `T_H(x) = sum_t (d_t . s)` with `d_0 = e_x`, `d_{t+1}(y) = sum_z d_t(z) sum_a pi(z, a)
/// P_a(z, y)`, in float64: the definition, one start state at a time.
fn forward_reference(
    t: &active_irl_core::Transitions<'_>,
    policy: &[f32],
    scores: &[f32],
    horizon: usize,
) -> Vec<f64> {
    let (s, a) = (t.num_states(), t.num_actions());
    (0..s)
        .map(|start| {
            let mut d = vec![0.0f64; s];
            d[start] = 1.0;
            let mut total = 0.0;
            for _ in 0..horizon {
                total += d
                    .iter()
                    .zip(scores)
                    .map(|(p, &v)| p * v as f64)
                    .sum::<f64>();
                let mut next = vec![0.0f64; s];
                for z in 0..s {
                    for u in 0..a {
                        let (ys, ps) = t.run(z, u).unwrap();
                        for (&y, &p) in ys.iter().zip(ps) {
                            next[y as usize] += d[z] * policy[z * a + u] as f64 * p as f64;
                        }
                    }
                }
                d = next;
            }
            total
        })
        .collect()
}

proptest! {
    #![proptest_config(config(128))]

    /// The backward recursion gives the expected sum of the scores over the `H` states the
    /// policy visits from each start, as the forward distribution computes it; `H = 1`
    /// leaves the scores as they are.
    #[test]
    fn trajectory_scores_are_the_expected_sums_over_the_visits(
        m in random_mdp(1),
        horizon in 1usize..=6,
        raw in proptest::collection::vec(0.0f32..1.0, 6 * 4 * 2),
    ) {
        let mdp = m.mdp();
        let t = *mdp.transitions();
        let (s, a) = (t.num_states(), t.num_actions());
        let scores: Vec<f32> = raw[..s].to_vec();
        let mut policy: Vec<f32> = raw[s..s + s * a].iter().map(|p| p + 0.05).collect();
        for row in policy.chunks_mut(a) {
            let total: f32 = row.iter().sum();
            row.iter_mut().for_each(|p| *p /= total);
        }
        let mut out = scores.clone();
        let mut work = vec![0.0f32; 2 * s];
        trajectory_scores(&t, &policy, horizon, &mut out, &mut work).unwrap();
        let want = forward_reference(&t, &policy, &scores, horizon);
        for x in 0..s {
            prop_assert!((out[x] as f64 - want[x]).abs() <= 1e-5 * (1.0 + want[x].abs()),
                "x {x}, H {horizon}: {} against {}", out[x], want[x]);
        }
        if horizon == 1 {
            prop_assert_eq!(&out, &scores);
        }
    }
}

/// Wrong lengths are refused, and the environment's draws follow the transitions: a
/// frequency per next state within four standard errors of its probability, never a state
/// of probability 0.
#[test]
fn next_states_follow_the_transitions() {
    let run_end = [2u32, 3, 6, 7];
    let next = [0u16, 1, 1, 0, 1, 1, 1];
    let prob = [0.25f32, 0.75, 1.0, 0.5, 0.0, 0.5, 1.0];
    let t = active_irl_core::Transitions::new_checked(2, 2, &run_end, &next, &prob).unwrap();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(9);
    let n = 20_000;
    let mut hits = [0usize; 2];
    for _ in 0..n {
        hits[next_state(&t, 0, 0, &mut rng).unwrap() as usize] += 1;
    }
    let se = (0.25f64 * 0.75 / n as f64).sqrt();
    assert!(
        (hits[0] as f64 / n as f64 - 0.25).abs() < 4.0 * se,
        "{hits:?}"
    );
    for _ in 0..1000 {
        assert_eq!(next_state(&t, 0, 1, &mut rng), Some(1));
        assert_ne!(next_state(&t, 1, 0, &mut rng), None);
    }
    assert_eq!(next_state(&t, 2, 0, &mut rng), None);
    assert_eq!(next_state(&t, 0, 2, &mut rng), None);
    let (mut scores, mut work) = (vec![1.0f32; 2], vec![0.0f32; 3]);
    let policy = [0.5f32; 4];
    assert!(trajectory_scores(&t, &policy, 3, &mut scores, &mut work).is_err());
    assert!(trajectory_scores(&t, &policy[..3], 3, &mut scores, &mut [0.0; 4]).is_err());
    trajectory_scores(&t, &policy, 3, &mut scores, &mut [0.0; 4]).unwrap();
    assert_eq!(scores, [3.0, 3.0]);
}

use active_irl::memory::LearnerMemory;
use active_irl_core::active::{ActiveLearner, DemoStore, Iteration, PolicyExpert};
use active_irl_core::query::Strategy;
use active_irl_core::sampler::{LocalProposal, OffBox};
use active_irl_core::worlds::GridWorld;
use active_irl_core::{BoxPrior, Error, Mdp, Pair, RewardKind, Tabular, TabularLikelihood};
use active_irl_tests::strategies::OwnedMdp;

/// A 4 x 4 grid with slip 0.2, its transitions owned.
struct Slippery {
    built: OwnedMdp,
    num_states: usize,
    num_actions: usize,
}

impl Slippery {
    fn new() -> Self {
        let built = OwnedMdp::of_world(&GridWorld::new_checked(4, 4, 0.2).unwrap(), 0.9);
        let (num_states, num_actions) = (built.num_states, built.num_actions);
        Slippery {
            built,
            num_states,
            num_actions,
        }
    }

    fn mdp(&self) -> Mdp<'_> {
        self.built.mdp()
    }

    /// The target's greedy policy: the reward grows with the state index.
    fn target(&self) -> Vec<u8> {
        let s = self.num_states;
        let reward: Vec<f32> = (0..s).map(|x| x as f32 / s as f32).collect();
        self.built.optimal(&reward).0
    }

    /// A learner of `q` queries a batch with information gain, from the one pair (0, N) in
    /// `demo`.
    fn learner<'b, const N: usize>(
        &'b self,
        memory: &'b mut LearnerMemory,
        store: &'b mut DemoStore<N>,
    ) -> ActiveLearner<
        'b,
        TabularLikelihood<'b, Tabular>,
        BoxPrior<'static>,
        Strategy<'static>,
        active_irl_core::WorkspaceMut<'b>,
    > {
        let (s, a) = (self.num_states, self.num_actions);
        let model = Tabular::new(RewardKind::State, s, a);
        let problem = TabularLikelihood::new_checked(self.mdp(), model, 5.0).unwrap();
        let prior = BoxPrior::uniform(0.0, 1.0).unwrap();
        let inference =
            active_irl_tests::local_inference(0.1, LocalProposal::UniformBall, OffBox::Clamp, 20);
        store
            .push(Pair {
                state: 0,
                action: 0,
            })
            .unwrap();
        let buffers = memory.buffers(&vec![0.5; s], store.as_mut_view()).unwrap();
        ActiveLearner::new_checked(
            problem,
            prior,
            Strategy::InformationGain,
            inference,
            buffers,
        )
        .unwrap()
    }
}

/// The loop with trajectory queries on a slippery grid: each iteration's `step` tells
/// `horizon` pairs a query, the first at the query, each next state one the MDP's row of
/// the pair before reaches; the start states are those of the largest trajectory scores;
/// `horizon` 0 and a wrong work length are refused.
#[test]
fn the_loop_asks_for_trajectories_through_the_transitions() {
    let world = Slippery::new();
    let (s, a) = (world.num_states, world.num_actions);
    let (q, horizon, iterations) = (2, 4, 3);
    let target = world.target();
    let mut memory = LearnerMemory::new(s, a, s, 10, s, q);
    let mut demo = DemoStore::<64>::new();
    let mut learner = world.learner(&mut memory, &mut demo);
    let mut work = vec![0.0f32; 2 * s];
    let mut short = [0.0f32; 3];
    assert!(matches!(
        learner.query_trajectories(0, &mut []),
        Err(Error::Count { .. })
    ));
    assert!(matches!(
        learner.query_trajectories(horizon, &mut short),
        Err(Error::Shape { .. })
    ));
    learner.query_trajectories(horizon, &mut work).unwrap();
    assert_eq!(learner.horizon(), horizon);
    let mut expert = PolicyExpert::new(&target);
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(5);
    let mut seen = Vec::new();
    for _ in 0..iterations {
        learner
            .step(&mut expert, &mut rng, &mut |it: &Iteration<'_>| {
                let mut best = it.scores.to_vec();
                best.sort_by(|x, y| y.total_cmp(x));
                for &x in it.queries {
                    assert!(it.scores[x as usize] >= best[q - 1], "{:?}", it.queries);
                }
                seen.push(it.queries.to_vec());
            })
            .unwrap();
    }
    let pairs = learner.demonstration().to_vec();
    assert_eq!(pairs.len(), 1 + iterations * q * horizon);
    let mdp = world.mdp();
    let t = mdp.transitions();
    for (i, starts) in seen.iter().enumerate() {
        let batch = &pairs[1 + i * q * horizon..1 + (i + 1) * q * horizon];
        for (k, walk) in batch.chunks(horizon).enumerate() {
            assert_eq!(walk[0].state, starts[k], "a trajectory starts at its query");
            for step in walk.windows(2) {
                assert_eq!(step[0].action, target[step[0].state as usize]);
                let (ys, ps) = t
                    .run(step[0].state as usize, step[0].action as usize)
                    .unwrap();
                let reached = ys
                    .iter()
                    .zip(ps)
                    .any(|(&y, &p)| usize::from(y) == step[1].state as usize && p > 0.0);
                assert!(reached, "{:?} cannot follow {:?}", step[1], step[0]);
            }
        }
    }
}

/// `step_async` walks the same trajectories as `step`: with the same seed and answers, the
/// same pairs (each move drawn from the same generator after the same answer) and the same
/// `theta` bits.
#[test]
fn step_async_walks_the_same_trajectories_as_step() {
    let world = Slippery::new();
    let (s, a) = (world.num_states, world.num_actions);
    let target = world.target();
    let (q, horizon, iterations) = (2, 3, 3);
    let run = |awaited: bool| -> (Vec<Pair>, Vec<u32>) {
        let mut memory = LearnerMemory::new(s, a, s, 10, s, q);
        let mut demo = DemoStore::<64>::new();
        let mut learner = world.learner(&mut memory, &mut demo);
        let mut work = vec![0.0f32; 2 * s];
        learner.query_trajectories(horizon, &mut work).unwrap();
        let mut expert = PolicyExpert::new(&target);
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(8);
        for _ in 0..iterations {
            if awaited {
                let mut hesitant = Hesitant::new(&mut expert);
                let (stepped, _) = block_on(learner.step_async(&mut hesitant, &mut rng, &mut ()));
                stepped.unwrap();
                assert_eq!(hesitant.answers, q * horizon);
            } else {
                learner.step(&mut expert, &mut rng, &mut ()).unwrap();
            }
        }
        let theta = learner.theta().iter().map(|t| t.to_bits()).collect();
        (learner.demonstration().to_vec(), theta)
    };
    let (stepped, awaited) = (run(false), run(true));
    assert_eq!(stepped.0.len(), 1 + iterations * q * horizon);
    assert_eq!(awaited, stepped);
}

/// `ask` needs room for every pair of its trajectories: with exactly `queries x horizon`
/// free it asks (and the batch fills the store), with one fewer it refuses before any work.
#[test]
fn a_batch_of_trajectories_needs_room_for_all_its_pairs() {
    let world = Slippery::new();
    let (s, a) = (world.num_states, world.num_actions);
    let target = world.target();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(2);
    let mut memory = LearnerMemory::new(s, a, s, 10, s, 2);
    let mut exact = DemoStore::<9>::new();
    let mut learner = world.learner(&mut memory, &mut exact);
    let mut work = vec![0.0f32; 2 * s];
    learner.query_trajectories(4, &mut work).unwrap();
    let mut expert = PolicyExpert::new(&target);
    learner.step(&mut expert, &mut rng, &mut ()).unwrap();
    assert_eq!(learner.demonstration().len(), 9);
    assert!(matches!(
        learner.ask(&mut rng),
        Err(Error::Capacity { capacity: 9, .. })
    ));
    let mut memory = LearnerMemory::new(s, a, s, 10, s, 2);
    let mut short = DemoStore::<8>::new();
    let mut learner = world.learner(&mut memory, &mut short);
    let mut work = vec![0.0f32; 2 * s];
    learner.query_trajectories(4, &mut work).unwrap();
    assert!(matches!(
        learner.ask(&mut rng),
        Err(Error::Capacity { capacity: 8, .. })
    ));
    assert_eq!(learner.total_solves(), 0);
}

/// The loop's trajectory scores are [`trajectory_scores`] of its state scores over the
/// iteration's mean policy: two learners with the same seed and demonstration, one asking
/// states and one trajectories of 4 pairs, see the same posterior in their first `ask`.
#[test]
fn the_loop_scores_start_states_by_their_trajectories() {
    let world = Slippery::new();
    let (s, a) = (world.num_states, world.num_actions);
    let ask = |horizon: usize| {
        let mut memory = LearnerMemory::new(s, a, s, 10, s, 2);
        let mut demo = DemoStore::<64>::new();
        let mut learner = world.learner(&mut memory, &mut demo);
        let mut work = vec![0.0f32; 2 * s];
        learner.query_trajectories(horizon, &mut work).unwrap();
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(8);
        let queries = learner.ask(&mut rng).unwrap().to_vec();
        let it = learner.last_iteration().unwrap();
        (queries, it.scores.to_vec(), it.mean_policy.to_vec())
    };
    let (_, states, mean_policy) = ask(1);
    let (starts, scores, same_policy) = ask(4);
    assert_eq!(mean_policy, same_policy);
    let mdp = world.mdp();
    let mut want = states.clone();
    let mut work = vec![0.0f32; 2 * s];
    trajectory_scores(mdp.transitions(), &mean_policy, 4, &mut want, &mut work).unwrap();
    assert_eq!(scores, want);
    assert_ne!(scores, states);
    let mut best = want.clone();
    best.sort_by(|x, y| y.total_cmp(x));
    assert!(
        starts.iter().all(|&x| want[x as usize] >= best[1]),
        "{starts:?}"
    );
}

/// The loop's own buffers are checked against `S` and `A`: the mean policy (`S A`), `Hbar`
/// and the scores (`S`), and the queries (`1..=S`); a borrowed likelihood (`&L`) gives the
/// loop its transitions as the likelihood itself does.
#[test]
fn the_loops_buffers_are_checked_and_a_borrowed_likelihood_has_transitions() {
    let world = Slippery::new();
    let (s, a) = (world.num_states, world.num_actions);
    let mdp = world.mdp();
    let problem =
        TabularLikelihood::new_checked(mdp, Tabular::new(RewardKind::State, s, a), 5.0).unwrap();
    let prior = BoxPrior::uniform(0.0, 1.0).unwrap();
    let inference =
        active_irl_tests::local_inference(0.1, LocalProposal::UniformBall, OffBox::Clamp, 20);
    let start = vec![0.5f32; s];
    for case in 0..7 {
        let mut memory = LearnerMemory::new(s, a, s, 10, s, 2);
        let mut demo = DemoStore::<64>::new();
        let mut buffers = memory.buffers(&start, demo.as_mut_view()).unwrap();
        let (mut short, mut none, mut many) = (vec![0.0f32; s - 1], [0; 0], vec![0; s + 1]);
        let mut every = vec![0; s];
        let mut short_policy = vec![0.0f32; s * a - 1];
        let what = match case {
            0 => {
                buffers.mean_policy = &mut short_policy;
                "mean policy"
            }
            1 => {
                buffers.entropy = &mut short;
                "entropy"
            }
            2 => {
                buffers.scores = &mut short;
                "scores"
            }
            3 => {
                buffers.queries = &mut none;
                "no queries"
            }
            4 => {
                buffers.queries = &mut many;
                "more queries than states"
            }
            5 => {
                buffers.queries = &mut every;
                "a query per state"
            }
            _ => "none",
        };
        let built = ActiveLearner::new_checked(
            &problem,
            &prior,
            Strategy::InformationGain,
            inference,
            buffers,
        );
        match (case, built) {
            (5 | 6, Ok(mut learner)) => {
                let mut work = vec![0.0f32; 2 * s];
                learner.query_trajectories(3, &mut work).unwrap();
                assert_eq!(learner.horizon(), 3);
            }
            (5 | 6, Err(e)) => panic!("{what}: valid buffers refused: {e:?}"),
            (_, Ok(_)) => panic!("{what}: a wrong buffer accepted"),
            (_, Err(e)) => assert!(
                matches!(e, Error::Shape { .. } | Error::Count { .. }),
                "{what}: {e:?}"
            ),
        }
    }
}

/// A generator whose every `u32` is the same: a chosen uniform draw.
struct Fixed(u32);

impl rand_core::TryRng for Fixed {
    type Error = core::convert::Infallible;
    fn try_next_u32(&mut self) -> Result<u32, Self::Error> {
        Ok(self.0)
    }
    fn try_next_u64(&mut self) -> Result<u64, Self::Error> {
        Ok(u64::from(self.0))
    }
    fn try_fill_bytes(&mut self, dst: &mut [u8]) -> Result<(), Self::Error> {
        dst.fill(0);
        Ok(())
    }
}

/// The draw against the running sum: a draw equal to the first probability goes to the
/// second state (`u < sum`, not `<=`), and a draw above a row that sums just below one goes
/// to the row's last state of positive probability, never to a trailing zero.
#[test]
fn next_state_draws_against_the_running_sum() {
    let run_end = [3u32, 4, 5];
    let next = [0u16, 1, 2, 1, 2];
    let prob = [0.25f32, 0.749_999_5, 0.0, 1.0, 1.0];
    let t = active_irl_core::Transitions::new_checked(3, 1, &run_end, &next, &prob).unwrap();
    // `uniform01` is `(u32 >> 8) / 2^24`: `1 << 30` is exactly 0.25, `u32::MAX` just below 1.
    assert_eq!(next_state(&t, 0, 0, &mut Fixed(1 << 30)), Some(1));
    assert_eq!(next_state(&t, 0, 0, &mut Fixed((1 << 30) - 256)), Some(0));
    assert_eq!(next_state(&t, 0, 0, &mut Fixed(u32::MAX)), Some(1));
}
