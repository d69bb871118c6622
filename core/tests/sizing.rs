//! `sizing::LoopSizing` against `core::mem::size_of` of structs that hold every buffer of the
//! loop, declared from the plan's own counts, and of the core's `LearnerStorage` of the plan;
//! and a learner built over each, run for an iteration or two, so the plan's buffers are
//! known to be the ones the loop accepts.

use core::mem::size_of;

use active_irl_core::active::{ActiveBuffers, ActiveLearner, DemoStore, PolicyExpert};
use active_irl_core::posterior::{Inference, PosteriorBuffers};
use active_irl_core::query::Entropy;
use active_irl_core::sampler::{WalkOptions, WalkStep};
use active_irl_core::sizing::LoopSizing;
use active_irl_core::summary::PosteriorSummary;
use active_irl_core::worlds::{Chain, GridWorld, MAX_SUCCESSORS, World};
use active_irl_core::{
    BoxPrior, Mdp, Pair, Prior, RewardKind, SolveOptions, Tabular, TabularLikelihood,
    TransitionStorage, Workspace, solve,
};
use rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

/// Declares `$name`, a module with the plan `PLAN`, a struct `Memory` of every buffer of
/// the loop (declared from `PLAN`'s counts) and `Transitions`, and a test that checks each
/// byte count against `size_of`.
macro_rules! plan_test {
    ($name:ident, $plan:expr, states = $s:expr, actions = $a:expr, demo = $demo:expr, kept = $kept:expr) => {
        mod $name {
            use super::*;

            pub const PLAN: LoopSizing = $plan;
            pub const S: usize = $s;
            pub const A: usize = $a;
            pub const NNZ: usize = PLAN.nonzeros;
            pub const P: usize = PLAN.params;
            pub const Q: usize = PLAN.queries;
            pub const DEMO: usize = $demo;
            pub const KEPT: usize = $kept;
            const _: () = assert!(PLAN.states == S && PLAN.actions == A);
            const _: () = assert!(PLAN.demo_capacity == DEMO && PLAN.kept_samples == KEPT);

            pub type Transitions = TransitionStorage<S, A, NNZ>;

            /// Everything the learner borrows, in one struct (a plan's learner runs over it or
            /// over the core's `LearnerStorage`).
            #[allow(dead_code)]
            pub struct Memory {
                pub solution: Workspace<S, A>,
                pub proposal: Workspace<S, A>,
                pub theta: [f32; P],
                pub grad: [f32; P],
                pub trial: [f32; P],
                pub proposal_theta: [f32; P],
                pub map_pairs: [f32; PLAN.map_pairs_len()],
                pub map_policy: [u8; S],
                pub summary: [f32; PLAN.summary_len()],
                pub mean_policy: [f32; PLAN.state_actions()],
                pub entropy: [f32; S],
                pub scores: [f32; S],
                pub queries: [active_irl_core::StateId; Q],
                pub demonstration: DemoStore<DEMO>,
                pub thetas: [f32; KEPT * P],
                pub log_weights: [f32; KEPT],
                pub value_losses: [f32; PLAN.value_loss_samples * S],
            }

            #[allow(dead_code)]
            impl Memory {
                pub fn new() -> Box<Self> {
                    Box::new(Memory {
                        solution: Workspace::new(),
                        proposal: Workspace::new(),
                        theta: [0.0; P],
                        grad: [0.0; P],
                        trial: [0.0; P],
                        proposal_theta: [0.0; P],
                        map_pairs: [0.0; PLAN.map_pairs_len()],
                        map_policy: [0; S],
                        summary: [0.0; PLAN.summary_len()],
                        mean_policy: [0.0; PLAN.state_actions()],
                        entropy: [0.0; S],
                        scores: [0.0; S],
                        queries: [0; Q],
                        demonstration: DemoStore::new(),
                        thetas: [0.0; KEPT * P],
                        log_weights: [0.0; KEPT],
                        value_losses: [0.0; PLAN.value_loss_samples * S],
                    })
                }

                pub fn buffers(&mut self) -> ActiveBuffers<'_, active_irl_core::WorkspaceMut<'_>> {
                    let summary = PosteriorSummary::new_checked(
                        S,
                        A,
                        PLAN.bins,
                        PLAN.reward_len,
                        &mut self.summary,
                    )
                    .unwrap();
                    let posterior = PosteriorBuffers::new(
                        self.solution.view(),
                        self.proposal.view(),
                        &mut self.theta,
                        &mut self.proposal_theta,
                        summary,
                    )
                    .with_map(&mut self.grad, &mut self.trial, &mut self.map_pairs)
                    .with_map_policy(&mut self.map_policy)
                    .with_thetas(&mut self.thetas)
                    .with_log_weights(&mut self.log_weights)
                    .with_value_losses(&mut self.value_losses);
                    ActiveBuffers {
                        posterior,
                        mean_policy: &mut self.mean_policy,
                        entropy: &mut self.entropy,
                        scores: &mut self.scores,
                        queries: &mut self.queries,
                        demonstration: self.demonstration.as_mut_view(),
                    }
                }
            }

            #[test]
            fn bytes_are_size_of() {
                assert_eq!(PLAN.workspace_bytes(), size_of::<Workspace<S, A>>());
                assert_eq!(PLAN.param_vector_bytes(), size_of::<[f32; P]>());
                assert_eq!(PLAN.policy_bytes(), size_of::<[u8; S]>());
                assert_eq!(
                    PLAN.summary_len(),
                    PosteriorSummary::required_len(S, A, PLAN.bins, PLAN.reward_len)
                );
                assert_eq!(PLAN.summary_bytes(), size_of::<[f32; PLAN.summary_len()]>());
                assert_eq!(PLAN.mean_policy_bytes(), size_of::<[f32; S * A]>());
                assert_eq!(PLAN.state_vector_bytes(), size_of::<[f32; S]>());
                assert_eq!(
                    PLAN.queries_bytes(),
                    size_of::<[active_irl_core::StateId; Q]>()
                );
                assert_eq!(PLAN.demonstration_bytes(), size_of::<DemoStore<DEMO>>());
                assert_eq!(
                    PLAN.kept_samples_bytes(),
                    size_of::<[f32; KEPT * P]>() + size_of::<[f32; KEPT]>()
                );
                assert_eq!(PLAN.transitions_bytes(), size_of::<Transitions>());
                assert_eq!(
                    PLAN.padded_transitions_bytes(),
                    size_of::<active_irl_core::mdp::PaddedStorage<S, A>>()
                );
                assert_eq!(
                    PLAN.map_pairs_bytes(),
                    size_of::<[f32; PLAN.map_pairs_len()]>()
                );
                assert_eq!(
                    PLAN.value_losses_bytes(),
                    size_of::<[f32; PLAN.value_loss_samples * S]>()
                );
                assert_eq!(
                    PLAN.policy_rows_bytes(),
                    size_of::<active_irl_core::solve::PolicyRows<{ PLAN.policy_row_blocks() }>>()
                );
                assert_eq!(PLAN.learner_bytes(), size_of::<Memory>());
                if KEPT == 0 {
                    assert_eq!(
                        PLAN.learner_bytes(),
                        size_of::<active_irl_core::learner_storage!(PLAN)>(),
                        "the owned storage is the plan"
                    );
                }
                assert_eq!(
                    PLAN.total_bytes(),
                    size_of::<(Memory, Transitions)>(),
                    "the learner's memory and the transitions side by side"
                );
            }
        }
    };
}

plan_test!(
    chain,
    LoopSizing {
        queries: 1,
        ..LoopSizing::new(5, 2, 5 * 2 * MAX_SUCCESSORS, 5, 7)
    },
    states = 5,
    actions = 2,
    demo = 7,
    kept = 0
);

plan_test!(
    grid_8x8,
    LoopSizing {
        queries: 2,
        ..LoopSizing::new(64, 4, 64 * 4 * MAX_SUCCESSORS, 64, 16)
    },
    states = 64,
    actions = 4,
    demo = 16,
    kept = 0
);

// Odd sizes (padding), another bin count, kept samples, a state-action reward.
plan_test!(
    grid_3x5_kept,
    LoopSizing {
        bins: 7,
        queries: 3,
        reward_len: 15 * 4,
        kept_samples: 9,
        value_loss_samples: 9,
        ..LoopSizing::new(15, 4, 15 * 4 * MAX_SUCCESSORS - 1, 15 * 4, 11)
    },
    states = 15,
    actions = 4,
    demo = 11,
    kept = 9
);

/// The greedy policy of the goal reward on `world`.
fn target_policy<W: World>(world: &W, mdp: &Mdp<'_>, goal: &[f32], policy: &mut [u8]) {
    let (s, a) = (world.num_states(), world.num_actions());
    let (mut v, mut q) = (vec![0.0; s], vec![0.0; s * a]);
    let reward = active_irl_core::Reward::state(mdp, goal).unwrap();
    solve::value_iteration(mdp, reward, &mut v, &mut q, SolveOptions::DEFAULT).unwrap();
    solve::greedy_policy(&q, a, policy).unwrap();
}

/// The rows a workspace may be lent are planned to the MDP's size up to
/// `POLICY_ROWS_STATES` states, then without blocks while the solvers copy the values, and
/// not at all past that.
#[test]
fn policy_rows_are_planned_up_to_the_states_they_hold() {
    use active_irl_core::solve::{POLICY_ROWS_STATES, PolicyRows};
    let plan = |s: usize| LoopSizing::new(s, 4, s * 4 * MAX_SUCCESSORS, s, 16);
    assert_eq!(plan(1).policy_rows_bytes(), size_of::<PolicyRows<1>>());
    assert_eq!(plan(16).policy_rows_bytes(), size_of::<PolicyRows<4>>());
    assert_eq!(plan(64).policy_rows_bytes(), size_of::<PolicyRows<16>>());
    let full = plan(POLICY_ROWS_STATES).policy_rows_bytes();
    assert_eq!(full, size_of::<PolicyRows>());
    // Past 128 states only the copy of the values (256 states at most; 32 with `small-ram`).
    let copied = if cfg!(feature = "small-ram") { 32 } else { 256 };
    for s in [POLICY_ROWS_STATES + 1, 256] {
        let want = if s <= copied {
            size_of::<PolicyRows<0>>()
        } else {
            0
        };
        assert_eq!(plan(s).policy_rows_bytes(), want, "{s}");
    }
    assert_eq!(plan(257).policy_rows_bytes(), 0);
}

#[test]
fn a_learner_runs_over_the_planned_8x8_memory() {
    use grid_8x8::*;
    let grid = GridWorld::new_checked(8, 8, 0.1).unwrap();
    let mut storage = Box::new(Transitions::new());
    let mdp = Mdp::new_checked(grid.build_into(&mut storage).unwrap(), 0.95).unwrap();
    let mut goal = [0.0; S];
    grid.goal_reward(grid.state(6, 5).unwrap(), &mut goal)
        .unwrap();
    let mut policy = [0u8; S];
    target_policy(&grid, &mdp, &goal, &mut policy);

    let mut memory = Box::new(<active_irl_core::learner_storage!(PLAN)>::new());
    let buffers = memory.lend(&PLAN).unwrap();
    for state in [0, 7, 56, 63] {
        let action = policy[state as usize];
        buffers.demonstration.push(Pair { state, action }).unwrap();
    }
    let prior = BoxPrior::uniform(0.0, 1.0).unwrap();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(7);
    prior.jittered_start(&mut rng, buffers.posterior.theta);
    let problem =
        TabularLikelihood::new_checked(mdp, Tabular::new(RewardKind::State, S, A), 5.0).unwrap();
    let mut learner =
        ActiveLearner::new_checked(problem, prior, Entropy, Inference::local(5), buffers).unwrap();
    let mut expert = PolicyExpert::new(&policy);
    for _ in 0..2 {
        learner.step(&mut expert, &mut rng, &mut ()).unwrap();
    }
    assert_eq!(learner.demonstration().len(), 4 + 2 * Q);
}

#[test]
fn a_walk_and_kept_samples_run_over_the_planned_memory() {
    use grid_3x5_kept::*;
    let grid = GridWorld::new_checked(3, 5, 0.1).unwrap();
    let mut storage = Box::new(Transitions::new());
    let mdp = Mdp::new_checked(grid.build_into(&mut storage).unwrap(), 0.9).unwrap();
    let mut goal = [0.0; S];
    grid.goal_reward(grid.state(2, 4).unwrap(), &mut goal)
        .unwrap();
    let mut policy = [0u8; S];
    target_policy(&grid, &mdp, &goal, &mut policy);

    let mut memory = Memory::new();
    memory
        .demonstration
        .push(Pair {
            state: 0,
            action: policy[0],
        })
        .unwrap();
    let prior = BoxPrior::uniform(0.0, 1.0).unwrap();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(3);
    prior.jittered_start(&mut rng, &mut memory.theta);
    let model = Tabular::new(RewardKind::StateAction, S, A);
    let problem = TabularLikelihood::new_checked(mdp, model, 5.0).unwrap();
    let walk = Inference::PolicyWalk {
        walk: WalkOptions {
            step: WalkStep::Uniform(0.25),
            burn_in: 10,
            thinning: 2,
        },
        samples: KEPT as u32,
    };
    let mut learner =
        ActiveLearner::new_checked(problem, prior, Entropy, walk, memory.buffers()).unwrap();
    let mut expert = PolicyExpert::new(&policy);
    learner.step(&mut expert, &mut rng, &mut ()).unwrap();
    assert_eq!(learner.sample_thetas().len(), KEPT * P);
}

#[test]
fn the_chain_plan_builds_a_learner() {
    use chain::*;
    let world = Chain::new_checked(S).unwrap();
    let mut storage = Box::new(Transitions::new());
    let mdp = Mdp::new_checked(world.build_into(&mut storage).unwrap(), 0.9).unwrap();
    let mut memory = Memory::new();
    memory
        .demonstration
        .push(Pair {
            state: 0,
            action: 1,
        })
        .unwrap();
    memory.theta.fill(0.5);
    let problem =
        TabularLikelihood::new_checked(mdp, Tabular::new(RewardKind::State, S, A), 2.0).unwrap();
    let prior = BoxPrior::uniform(0.0, 1.0).unwrap();
    let mut learner = ActiveLearner::new_checked(
        problem,
        prior,
        Entropy,
        Inference::local(4),
        memory.buffers(),
    )
    .unwrap();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
    assert_eq!(learner.ask(&mut rng).unwrap().len(), Q);
}

/// The RAM a grid-world loop of the example's kind needs: the plan's learner, the padded
/// transitions built into RAM, the rows lent to its two workspaces and the stack reserve.
fn ram_of(plan: &LoopSizing, stack: usize) -> usize {
    plan.learner_bytes()
        + plan.padded_transitions_bytes()
        + LoopSizing::WORKSPACES * plan.policy_rows_bytes()
        + stack
}

/// The largest `side` (at most 255) whose grid plan fits `ram` with `stack`, if any.
fn largest_grid(ram: usize, stack: usize) -> Option<usize> {
    (2..=255)
        .take_while(|&side| ram_of(&LoopSizing::grid(side, 2, 16), stack) <= ram)
        .last()
}

/// The largest `N` whose kept samples (each `theta` and log weight) fit `ram` beside a
/// 4 x 4 grid's plan with `stack` ("-" when the grid does not fit).
fn largest_kept_samples(ram: usize, stack: usize) -> String {
    let base = LoopSizing::grid(4, 2, 16);
    (0..100_000)
        .take_while(|&n| {
            let plan = LoopSizing {
                kept_samples: n,
                ..base
            };
            ram_of(&plan, stack) <= ram
        })
        .last()
        .map_or("-".to_string(), |n| n.to_string())
}

/// The table of the sizing module's docs (`Which grid fits which RAM`) for the features this
/// test is built with (the default, or `small-ram`; the check runs both) is what the plans
/// give: for each RAM its largest grid (and that grid's bytes), and the largest `N` of kept
/// samples on a 4 x 4 grid, with the stack reserve the docs state. The table is the
/// firmware's, with 16-bit states: `wide-states` widens the pairs and the questions.
#[test]
#[cfg_attr(
    feature = "wide-states",
    ignore = "the table holds 16-bit states; `wide-states` widens them"
)]
fn the_ram_table_of_the_docs_is_true() {
    let docs = include_str!("../src/sizing.rs");
    let reserve: usize = docs
        .split("a stack reserve of ")
        .nth(1)
        .and_then(|rest| rest.split(" KiB").next())
        .and_then(|kib| kib.parse().ok())
        .expect("the docs state the stack reserve");
    let stack = reserve * 1024;
    let heading = if cfg!(feature = "small-ram") {
        "//! With the feature `small-ram`:"
    } else {
        "//! With the default features:"
    };
    let table = docs.split(heading).nth(1).expect("the docs' table heading");
    let rows: Vec<Vec<String>> = table
        .lines()
        .skip_while(|l| !l.starts_with("//! | RAM"))
        .take_while(|l| l.starts_with("//! |"))
        .filter_map(|l| l.strip_prefix("//! | "))
        .filter(|l| l.contains(" KiB | "))
        .map(|l| {
            l.split(" | ")
                .map(|c| c.trim_end_matches(" |").trim().to_string())
                .collect()
        })
        .collect();
    assert_eq!(rows.len(), 4, "{rows:?}");
    for (row, ram_kib) in rows.iter().zip([16usize, 32, 64, 128]) {
        assert_eq!(row[0], format!("{ram_kib} KiB"));
        let ram = ram_kib * 1024;
        let want = match largest_grid(ram, stack) {
            Some(side) => {
                let plan = LoopSizing::grid(side, 2, 16);
                [
                    format!("{side} x {side}"),
                    format!("{:.1} KiB", ram_of(&plan, 0) as f64 / 1024.0),
                ]
            }
            None => ["none".to_string(), "-".to_string()],
        };
        assert_eq!(row[1..3], want, "{ram_kib} KiB");
        assert_eq!(row[3], largest_kept_samples(ram, stack), "{ram_kib} KiB");
    }
}

#[test]
#[ignore = "prints the RAM table of the sizing docs: cargo test --test sizing -- --ignored --nocapture"]
fn print_the_ram_table() {
    for ram_kib in [16usize, 32, 64, 128] {
        let (ram, stack) = (ram_kib * 1024, 4096);
        let grid = largest_grid(ram, stack);
        let bytes = grid.map(|side| ram_of(&LoopSizing::grid(side, 2, 16), 0) as f64 / 1024.0);
        let kept = largest_kept_samples(ram, stack);
        println!("{ram_kib} KiB: {grid:?} {bytes:?} {kept}");
    }
}
