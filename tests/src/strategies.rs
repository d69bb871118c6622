//! The proptest strategies of the tests: valid random MDPs and IRL problems (for the
//! property tests of `core::random_mdps`), and arbitrary or near-valid inputs to the core's
//! checked entry points (for the no-panic tests of `core::no_panic`); seeded MDPs and rewards
//! drawn once (a grid world in two layouts, a random MDP, a reward).

use std::ops::RangeInclusive;

use active_irl_core::mdp::{MAX_ACTIONS, MAX_STATES, PADDED_WIDTH};
use active_irl_core::worlds::{GridWorld, World};
use active_irl_core::{MapOptions, Mdp, Pair, RewardKind, SolveOptions, StateId, Transitions};
use proptest::prelude::*;
use proptest::strategy::ValueTree;
use proptest::test_runner::TestRunner;
use rand_core::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

/// `cases` random cases, no failure files written (a failure prints its minimal input).
pub fn config(cases: u32) -> ProptestConfig {
    ProptestConfig {
        cases,
        max_global_rejects: 4096,
        failure_persistence: None,
        ..ProptestConfig::default()
    }
}

// ---- valid random MDPs and problems ------------------------------------------------------

/// The transitions of an MDP, owned (the core's types borrow them): a random one, or a
/// world's ([`OwnedMdp::of_world`]).
#[derive(Clone, Debug)]
pub struct OwnedMdp {
    pub num_states: usize,
    pub num_actions: usize,
    pub run_end: Vec<u32>,
    pub next: Vec<u16>,
    pub prob: Vec<f32>,
    pub gamma: f32,
}

impl OwnedMdp {
    /// The core's view (panics where `gamma` is out of range: see [`random_mdp_in`]).
    pub fn mdp(&self) -> Mdp<'_> {
        let t = Transitions::new_checked(
            self.num_states,
            self.num_actions,
            &self.run_end,
            &self.next,
            &self.prob,
        )
        .expect("random transitions are valid");
        Mdp::new_checked(t, self.gamma).expect("gamma is in range")
    }

    /// `world`'s transitions in the general layout, discounted by `gamma`.
    pub fn of_world(world: &impl active_irl_core::worlds::World, gamma: f32) -> Self {
        let (s, a, most) = (
            world.num_states(),
            world.num_actions(),
            world.max_nonzeros(),
        );
        let mut owned = OwnedMdp {
            num_states: s,
            num_actions: a,
            run_end: vec![0; s * a],
            next: vec![0; most],
            prob: vec![0.0; most],
            gamma,
        };
        let nnz = (world.build(&mut owned.run_end, &mut owned.next, &mut owned.prob)).unwrap();
        owned.next.truncate(nnz);
        owned.prob.truncate(nnz);
        owned
    }

    /// The greedy policy and `Q*` of a state reward.
    pub fn optimal(&self, reward: &[f32]) -> (Vec<u8>, Vec<f32>) {
        let mdp = self.mdp();
        let reward = active_irl_core::Reward::state(&mdp, reward).unwrap();
        let target = active_irl::solving::OptimalSolution::solve(&mdp, reward).unwrap();
        (target.policy, target.q)
    }

    /// The largest distance of a run's probability sum from one.
    pub fn worst_sum_error(&self) -> f32 {
        let mut start = 0;
        let mut worst = 0.0f32;
        for &end in &self.run_end {
            let sum: f32 = self.prob[start..end as usize].iter().sum();
            worst = worst.max((sum - 1.0).abs());
            start = end as usize;
        }
        worst
    }
}

/// A valid random MDP: `states` states, `actions` actions, 1-3 next states per state-action
/// with positive probabilities normalised in `f32` (to one within an ulp or so), and a
/// discount drawn from `gamma` (which may be out of range, for the no-panic tests).
pub fn random_mdp_in(
    states: RangeInclusive<usize>,
    actions: RangeInclusive<usize>,
    gamma: impl Strategy<Value = f32>,
) -> impl Strategy<Value = OwnedMdp> {
    (states, actions, gamma).prop_flat_map(|(s, a, gamma)| {
        let run = prop::collection::vec((0..s as u16, 0.05f32..=1.0), 1..=3);
        prop::collection::vec(run, s * a).prop_map(move |runs| {
            let mut run_end = Vec::with_capacity(s * a);
            let (mut next, mut prob) = (Vec::new(), Vec::new());
            for run in runs {
                let total: f32 = run.iter().map(|&(_, w)| w).sum();
                let mut rest = 1.0f32;
                for (k, &(y, w)) in run.iter().enumerate() {
                    // The last entry takes what is left, so that the f32 sum is one to an ulp.
                    let p = if k + 1 == run.len() { rest } else { w / total };
                    rest -= p;
                    next.push(y);
                    prob.push(p);
                }
                run_end.push(next.len() as u32);
            }
            OwnedMdp {
                num_states: s,
                num_actions: a,
                run_end,
                next,
                prob,
                gamma,
            }
        })
    })
}

/// One random MDP of [`random_mdp_in`], the same on every run (the first draw of proptest's
/// deterministic runner): `states` states, `actions` actions, `gamma` in `[0.85, 0.9]`.
pub fn seeded_random_mdp(states: usize, actions: usize) -> OwnedMdp {
    random_mdp_in(states..=states, actions..=actions, 0.85f32..=0.9)
        .new_tree(&mut TestRunner::deterministic())
        .expect("a random MDP")
        .current()
}

/// A reward of `kind` for `mdp` with entries in `[-1, 1)`, from a generator seeded by `seed`.
pub fn seeded_reward(mdp: &Mdp<'_>, kind: RewardKind, seed: u64) -> Vec<f32> {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let len = kind.len(mdp.num_states(), mdp.num_actions());
    (0..len)
        .map(|_| (rng.next_u32() >> 8) as f32 / (1 << 23) as f32 - 1.0)
        .collect()
}

/// A `side x side` grid world (slip 0.1) in the wide padded layout (32-bit next states):
/// its next states and probabilities, a row of each per state and action; and its next
/// states once a state (`shared_next`), for the shared layout of the same rows.
pub struct WidePaddedGrid {
    pub world: GridWorld,
    pub next: Vec<[u32; PADDED_WIDTH]>,
    pub prob: Vec<[f32; PADDED_WIDTH]>,
    pub shared_next: Vec<[u32; PADDED_WIDTH]>,
}

impl WidePaddedGrid {
    pub fn new(side: usize) -> Self {
        let world = GridWorld::new_checked(side, side, 0.1).expect("a grid");
        let rows = world.num_states() * world.num_actions();
        let (mut next, mut prob) = (
            vec![[0; PADDED_WIDTH]; rows],
            vec![[0.0; PADDED_WIDTH]; rows],
        );
        world
            .build_wide_padded(&mut next, &mut prob)
            .expect("wide padded rows");
        let shared_next = next.iter().step_by(world.num_actions()).copied().collect();
        WidePaddedGrid {
            world,
            next,
            prob,
            shared_next,
        }
    }

    /// The MDP in the shared layout, `gamma` 0.95.
    pub fn shared_mdp(&self) -> Mdp<'_> {
        let (s, a) = (self.world.num_states(), self.world.num_actions());
        let t = Transitions::wide_shared_checked(s, a, &self.shared_next, &self.prob);
        Mdp::new_checked(t.expect("shared"), 0.95).expect("mdp")
    }

    /// The MDP, `gamma` 0.95.
    pub fn mdp(&self) -> Mdp<'_> {
        let (s, a) = (self.world.num_states(), self.world.num_actions());
        let t = Transitions::wide_padded_checked(s, a, &self.next, &self.prob).expect("wide");
        Mdp::new_checked(t, 0.95).expect("mdp")
    }
}

/// A `side x side` grid world of slip 0.1 and `gamma` 0.95: its CSR arrays and its padded
/// rows (whose four actions share their next states).
pub struct PaddedGrid {
    pub csr: OwnedMdp,
    pub next: Vec<[u16; PADDED_WIDTH]>,
    pub prob: Vec<[f32; PADDED_WIDTH]>,
}

impl PaddedGrid {
    pub fn new(side: usize) -> Self {
        let g = GridWorld::new_checked(side, side, 0.1).expect("a grid");
        let rows = g.num_states() * g.num_actions();
        let (mut next, mut prob) = (
            vec![[0; PADDED_WIDTH]; rows],
            vec![[0.0; PADDED_WIDTH]; rows],
        );
        g.build_padded(&mut next, &mut prob).expect("padded rows");
        PaddedGrid {
            csr: OwnedMdp::of_world(&g, 0.95),
            next,
            prob,
        }
    }

    /// The MDP in the padded layout.
    pub fn padded(&self) -> Mdp<'_> {
        let (s, a) = (self.csr.num_states, self.csr.num_actions);
        let t = Transitions::padded_checked(s, a, &self.next, &self.prob).expect("padded");
        Mdp::new_checked(t, self.csr.gamma).expect("gamma")
    }
}

/// The random MDP of the property tests: 2-6 states, `min_actions..=4` actions, `gamma` in
/// `[0.5, 0.95]`.
pub fn random_mdp(min_actions: usize) -> impl Strategy<Value = OwnedMdp> {
    random_mdp_in(2..=6, min_actions..=4, 0.5f32..=0.95)
}

/// A random IRL problem on a random MDP.
#[derive(Clone, Debug)]
pub struct RandomCase {
    pub mdp: OwnedMdp,
    /// A state reward in `[-1, 1]`.
    pub reward_state: Vec<f32>,
    /// A state-action reward in `[-1, 1]`, row-major.
    pub reward_state_action: Vec<f32>,
    /// The linear model's parameter count (2-3).
    pub num_features: usize,
    /// The linear model's `S x num_features` features in `[-1, 1]`, row-major.
    pub features: Vec<f32>,
    /// The linear model's parameters in `[-1, 1]`.
    pub theta_linear: Vec<f32>,
    /// 1-8 demonstrated pairs.
    pub demo: Vec<Pair>,
    /// In `[0.5, 5]`.
    pub eta: f32,
}

/// A random IRL problem on a [`random_mdp`]`(min_actions)`.
pub fn random_case(min_actions: usize) -> impl Strategy<Value = RandomCase> {
    random_mdp(min_actions).prop_flat_map(|m| {
        let (s, a) = (m.num_states, m.num_actions);
        let pair = (0..s as StateId, 0..a as u8).prop_map(|(state, action)| Pair { state, action });
        let linear = (2usize..=3).prop_flat_map(move |p| {
            (
                Just(p),
                prop::collection::vec(-1.0f32..=1.0, s * p),
                prop::collection::vec(-1.0f32..=1.0, p),
            )
        });
        (
            Just(m),
            prop::collection::vec(-1.0f32..=1.0, s),
            prop::collection::vec(-1.0f32..=1.0, s * a),
            linear,
            prop::collection::vec(pair, 1..=8),
            0.5f32..=5.0,
        )
            .prop_map(
                |(mdp, reward_state, reward_state_action, (p, features, theta), demo, eta)| {
                    RandomCase {
                        mdp,
                        reward_state,
                        reward_state_action,
                        num_features: p,
                        features,
                        theta_linear: theta,
                        demo,
                        eta,
                    }
                },
            )
    })
}

/// `len` starting parameters in `[-3, 3]` (often outside a box, to test the projection).
pub fn jitter(len: usize) -> impl Strategy<Value = Vec<f32>> {
    prop::collection::vec(-3.0f32..=3.0, len)
}

/// A `Q` entry: anywhere in `[-1000, 1000]`, or one of a few values that make exact ties and
/// near-ties at the extremes.
pub fn q_entry() -> impl Strategy<Value = f32> {
    prop_oneof![
        3 => -1000.0f32..=1000.0,
        1 => prop::sample::select(vec![1000.0f32, -1000.0, 999.999, -999.999, 0.0, 1e-3]),
    ]
}

// ---- arbitrary input ---------------------------------------------------------------------

/// Any `f32`, weighted towards the troublesome ones.
pub fn wild_f32() -> impl Strategy<Value = f32> {
    prop_oneof![
        4 => -2.0f32..=2.0,
        2 => any::<f32>(),
        1 => prop::sample::select(vec![
            f32::NAN,
            f32::INFINITY,
            f32::NEG_INFINITY,
            -0.0,
            0.0,
            1.0,
            -1.0,
            f32::MAX,
            f32::MIN,
            f32::MIN_POSITIVE,
            1e-45,
            0.7,
        ]),
    ]
}

/// A count: small, at a limit, just past it, or anything.
pub fn wild_count(limit: usize) -> impl Strategy<Value = usize> {
    prop_oneof![
        6 => 0usize..=7,
        1 => Just(limit),
        1 => Just(limit + 1),
        1 => any::<usize>(),
    ]
}

/// A pool of floats to fill buffers from: all finite and tame (so deeper code runs), or wild.
pub fn pool() -> impl Strategy<Value = Vec<f32>> {
    prop_oneof![
        prop::collection::vec(-2.0f32..=2.0, 1..12),
        prop::collection::vec(wild_f32(), 1..12),
    ]
}

/// A buffer length relative to the expected one.
#[derive(Clone, Copy, Debug)]
pub enum Len {
    Exact,
    Short,
    Long,
    Empty,
    Any(usize),
}

impl Len {
    /// This length for a buffer that should hold `expected` entries.
    pub fn of(self, expected: usize) -> usize {
        match self {
            Len::Exact => expected,
            Len::Short => expected.saturating_sub(1),
            Len::Long => expected + 1,
            Len::Empty => 0,
            Len::Any(n) => n,
        }
    }
}

/// Mostly the exact length.
pub fn len() -> impl Strategy<Value = Len> {
    prop_oneof![
        8 => Just(Len::Exact),
        1 => Just(Len::Short),
        1 => Just(Len::Long),
        1 => Just(Len::Empty),
        1 => (0usize..48).prop_map(Len::Any),
    ]
}

/// `n` floats cycled from `pool`.
pub fn fill(pool: &[f32], n: usize) -> Vec<f32> {
    (0..n).map(|i| pool[i % pool.len()]).collect()
}

/// Everything arbitrary that the calls downstream of a valid MDP need.
#[derive(Clone, Debug)]
pub struct Junk {
    /// The floats that buffers are filled from ([`Junk::buf`]).
    pub pool: Vec<f32>,
    /// 16 buffer lengths, one per buffer slot.
    pub lens: Vec<Len>,
    /// Demonstrated pairs, some out of range.
    pub pairs: Vec<(StateId, u8)>,
    /// Policy bytes, some out of range.
    pub bytes: Vec<u8>,
    pub eta: f32,
    /// The solver options' tolerance.
    pub tolerance: f32,
    /// The solver options' iteration cap.
    pub max_iterations: u32,
    /// An action count for calls that take one, whatever the MDP.
    pub num_actions: usize,
    /// Two indices: anything, and a small one (`0..8`, `0` when tamed).
    pub index: (usize, usize),
    /// A state-action reward (else a state reward).
    pub kind: bool,
    /// Extra states and actions of mis-sized models (no extra states when tamed).
    pub dims: (usize, usize),
    /// A box `(lo, hi, which)`: uniform for an even `which`, else per parameter.
    pub bounds: (f32, f32, u8),
    pub map: MapOptions,
    /// The width of Gaussian bumps.
    pub alpha: f32,
}

/// Junk, half of the time tamed (exact lengths, finite numbers, valid options) so that the
/// deep paths (solves, gradients, MAP steps) run often.
pub fn junk() -> impl Strategy<Value = Junk> {
    (wild_junk(), any::<bool>()).prop_map(|(j, tame)| if tame { j.tamed() } else { j })
}

fn wild_junk() -> impl Strategy<Value = Junk> {
    let options = (
        prop_oneof![3 => 1e-6f32..=1e-2, 1 => wild_f32()],
        0u32..=120,
        prop_oneof![3 => 0.0f32..=5.0, 1 => wild_f32()],
    );
    let map = (
        (
            0u32..=4,
            prop_oneof![3 => 1e-3f32..=1.0, 1 => wild_f32()],
            prop_oneof![3 => 0.0f32..=0.5, 1 => wild_f32()],
            0u32..=12,
        ),
        (
            prop_oneof![3 => 1e-6f32..=1e-2, 1 => wild_f32()],
            prop_oneof![3 => 1e-8f32..=1e-3, 1 => wild_f32()],
            prop_oneof![3 => 1e-6f32..=1e-2, 1 => wild_f32()],
            0u32..=6,
            prop_oneof![4 => 0u32..=8, 1 => any::<u32>()],
        ),
    )
        .prop_map(
            |(
                (max_iterations, initial_step, armijo, max_backtracks),
                (step_tol, ll_tol, grad_tol, stable_steps, memory),
            )| MapOptions {
                max_iterations,
                initial_step,
                armijo,
                max_backtracks,
                step_tolerance: step_tol,
                gradient_tolerance: grad_tol,
                loglik_tolerance: ll_tol,
                stable_steps,
                memory,
            },
        );
    (
        (pool(), prop::collection::vec(len(), 16)),
        prop::collection::vec((0..8 as StateId, 0u8..6), 0..6),
        prop::collection::vec(prop_oneof![4 => 0u8..4, 1 => any::<u8>()], 0..10),
        options,
        (wild_count(MAX_ACTIONS), (any::<usize>(), 0usize..8)),
        any::<bool>(),
        (0u8..4, 0u8..4),
        (wild_f32(), wild_f32(), any::<u8>()),
        map,
        wild_f32(),
    )
        .prop_map(
            |(
                (pool, lens),
                pairs,
                bytes,
                (tolerance, max_iterations, eta),
                (num_actions, (i, j)),
                kind,
                dims,
                bounds,
                map,
                alpha,
            )| Junk {
                pool,
                lens,
                pairs,
                bytes,
                eta,
                tolerance,
                max_iterations,
                num_actions,
                index: (i, j),
                kind,
                dims: (dims.0 as usize, dims.1 as usize),
                bounds,
                map,
                alpha,
            },
        )
}

impl Junk {
    fn tamed(mut self) -> Junk {
        let valid = |v: f32, lo: f32, hi: f32, or: f32| {
            if v.is_finite() && lo <= v && v <= hi {
                v
            } else {
                or
            }
        };
        self.lens.iter_mut().for_each(|l| *l = Len::Exact);
        self.pool
            .iter_mut()
            .for_each(|v| *v = valid(*v, -2.0, 2.0, 0.25));
        self.tolerance = valid(self.tolerance, 1e-6, 1.0, 1e-4);
        self.max_iterations = self.max_iterations.max(1);
        self.eta = valid(self.eta, 0.0, 10.0, 1.0);
        self.index.1 = 0;
        self.dims.0 = 0;
        let (lo, hi, which) = self.bounds;
        self.bounds = if valid(lo, -4.0, 4.0, f32::NAN) <= valid(hi, -4.0, 4.0, f32::NAN) {
            (lo, hi, which)
        } else {
            (-1.0, 1.0, which)
        };
        let m = &mut self.map;
        m.max_iterations = m.max_iterations.max(1);
        m.initial_step = valid(m.initial_step, 1e-6, 10.0, 0.1);
        m.armijo = valid(m.armijo, 0.0, 0.99, 1e-4);
        m.step_tolerance = valid(m.step_tolerance, 1e-9, 1.0, 1e-5);
        m.loglik_tolerance = valid(m.loglik_tolerance, 1e-9, 1.0, 1e-7);
        self.alpha = valid(self.alpha, 1e-3, 10.0, 0.5);
        self
    }

    /// Buffer slot `which` for a buffer that should hold `expected` entries.
    pub fn buf(&self, which: usize, expected: usize) -> Vec<f32> {
        fill(&self.pool, self.lens[which % self.lens.len()].of(expected))
    }

    /// The solver options, as drawn (possibly invalid).
    pub fn options(&self) -> SolveOptions {
        SolveOptions {
            tolerance: self.tolerance,
            max_iterations: self.max_iterations,
        }
    }

    /// Solver settings that are valid and cheap, for calls whose options are not the point.
    pub fn bounded_options(&self) -> SolveOptions {
        let o = self.options();
        if o.check().is_ok() {
            o
        } else {
            SolveOptions {
                tolerance: 1e-4,
                max_iterations: 100,
            }
        }
    }

    /// The demonstrated pairs.
    pub fn pairs(&self) -> Vec<Pair> {
        self.pairs
            .iter()
            .map(|&(state, action)| Pair { state, action })
            .collect()
    }
}

/// Raw CSR input: arbitrary counts, run ends, next states and probabilities.
#[derive(Clone, Debug)]
pub struct RawTransitions {
    pub num_states: usize,
    pub num_actions: usize,
    pub run_end: Vec<u32>,
    pub next: Vec<u16>,
    pub prob: Vec<f32>,
    /// Resize `run_end` to `num_states * num_actions` (when small) to get past the shape check.
    pub fit_rows: bool,
    /// Sort `run_end` to get past the monotonicity check more often.
    pub sorted: bool,
    /// Resize `next` and `prob` to `run_end.last()` (when small).
    pub fit_nonzeros: bool,
    /// Replace `run_end` by strictly increasing partial sums (runs of one, a few of two).
    pub cumulative: bool,
    /// Set every probability to one (valid for runs of one) and wrap the next states into
    /// range.
    pub tidy: bool,
    pub gamma: f32,
}

/// A count for raw transitions: mostly small and valid.
fn raw_count(limit: usize) -> impl Strategy<Value = usize> {
    prop_oneof![
        12 => 1usize..=6,
        1 => Just(0usize),
        1 => Just(limit),
        1 => Just(limit + 1),
        1 => any::<usize>(),
    ]
}

/// Raw CSR input (see [`RawTransitions`] for how the test shapes it).
pub fn raw_transitions() -> impl Strategy<Value = RawTransitions> {
    (
        (raw_count(MAX_STATES), raw_count(MAX_ACTIONS)),
        prop::collection::vec(prop_oneof![6 => 0u32..16, 1 => any::<u32>()], 0..20),
        prop::collection::vec(prop_oneof![6 => 0u16..8, 1 => any::<u16>()], 0..24),
        prop::collection::vec(
            prop_oneof![2 => Just(1.0f32), 2 => Just(0.5f32), 4 => wild_f32()],
            0..24,
        ),
        (
            any::<bool>(),
            any::<bool>(),
            any::<bool>(),
            any::<bool>(),
            any::<bool>(),
        ),
        wild_f32(),
    )
        .prop_map(
            |(
                (num_states, num_actions),
                run_end,
                next,
                prob,
                (fit_rows, sorted, fit, cumulative, tidy),
                gamma,
            )| {
                RawTransitions {
                    num_states,
                    num_actions,
                    run_end,
                    next,
                    prob,
                    fit_rows,
                    sorted,
                    fit_nonzeros: fit,
                    cumulative,
                    tidy,
                    gamma,
                }
            },
        )
}

/// One corruption of a valid MDP's CSR arrays (the indices are taken modulo the lengths).
#[derive(Clone, Debug)]
pub enum Corruption {
    None,
    Prob(usize, f32),
    Next(usize, u16),
    DropRunEnd,
    SwapRunEnds(usize, usize),
    EmptyRun(usize),
    ExtraNonzero,
}

/// A valid random MDP (1-5 states, 1-3 actions, `gamma` mostly in `[0, 0.99)`, sometimes
/// wild), then one corruption.
#[derive(Clone, Debug)]
pub struct NearValid {
    pub mdp: OwnedMdp,
    pub corruption: Corruption,
}

/// A [`NearValid`] case.
pub fn near_valid() -> impl Strategy<Value = NearValid> {
    let corruption = prop_oneof![
        4 => Just(Corruption::None),
        3 => (any::<usize>(), wild_f32()).prop_map(|(k, p)| Corruption::Prob(k, p)),
        1 => (any::<usize>(), any::<u16>()).prop_map(|(k, y)| Corruption::Next(k, y)),
        1 => Just(Corruption::DropRunEnd),
        1 => (any::<usize>(), any::<usize>()).prop_map(|(i, k)| Corruption::SwapRunEnds(i, k)),
        1 => any::<usize>().prop_map(Corruption::EmptyRun),
        1 => Just(Corruption::ExtraNonzero),
    ];
    let gamma = prop_oneof![4 => 0.0f32..0.99, 1 => wild_f32()];
    (random_mdp_in(1..=5, 1..=3, gamma), corruption)
        .prop_map(|(mdp, corruption)| NearValid { mdp, corruption })
}

/// Grid, chain and line inputs.
#[derive(Clone, Debug)]
pub struct Builders {
    pub width: usize,
    pub height: usize,
    pub slip: f32,
    /// The chain's and the line's state count.
    pub n: usize,
    /// The line's ends.
    pub lo: f32,
    pub hi: f32,
    /// The lengths of the builders' three buffers.
    pub lens: [Len; 3],
    pub index: (usize, usize),
    /// Counts handed to `TransitionStorage::fill` (the states, and the nonzeros its build
    /// reports).
    pub storage_states: usize,
    pub storage_nonzeros: usize,
}

/// A [`Builders`] case.
pub fn builders() -> impl Strategy<Value = Builders> {
    let side = || {
        prop_oneof![
            8 => 0usize..=7,
            1 => Just(MAX_STATES),
            1 => Just(MAX_STATES + 1),
            1 => any::<usize>(),
        ]
    };
    (
        (side(), side(), wild_f32()),
        (side(), wild_f32(), wild_f32()),
        (len(), len(), len()),
        (any::<usize>(), any::<usize>()),
        (wild_count(64), wild_count(1024)),
    )
        .prop_map(
            |(
                (width, height, slip),
                (n, lo, hi),
                (l0, l1, l2),
                index,
                (storage_states, storage_nonzeros),
            )| Builders {
                width,
                height,
                slip,
                n,
                lo,
                hi,
                lens: [l0, l1, l2],
                index,
                storage_states,
                storage_nonzeros,
            },
        )
}
