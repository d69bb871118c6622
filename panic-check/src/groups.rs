//! The groups of the API the proof links. Every input is opaque (`black_box`), and so is
//! every result, so that nothing is folded away or dropped as unused.

use core::cell::Cell;
use core::hint::black_box;

use active_irl_core::active::{BoltzmannExpert, Expert, PolicyExpert};
use active_irl_core::boltzmann::check_eta;
use active_irl_core::gradient::{solve_adjoint, state_gradient};
use active_irl_core::hal::{PinExpert, PinExpertConfig};
use active_irl_core::map::{MAX_MEMORY, pairs_len};
use active_irl_core::mdp::{CHUNK_WIDTH, PADDED_WIDTH, PaddedStorage, chunk_count, fill_chunks};
use active_irl_core::query::{
    self, ActionGap, Criterion, Entropy, Fresh, InformationGain, PacEig, PosteriorView, Random,
    Strategy, ValueAtRisk, Variance, count_askable, fill_from_ties, fill_from_ties_among,
    random_distinct, random_distinct_among, select_top, select_top_among, top_states,
    top_states_among, zero_scores,
};
use active_irl_core::sampler::{LocalOptions, LocalProposal, OffBox, WalkOptions, WalkStep};
use active_irl_core::solve::{self, PolicyRows, ValueIteration};
use active_irl_core::summary::{PosteriorSummary, bin_index};
use active_irl_core::worlds::{Chain, GridWorld, Line, Successors, World};
use active_irl_core::{
    BoltzmannPolicy, BoxPrior, Demonstration, Error, GaussianBumps, GaussianPrior, GmrfPrior,
    Likelihood, LikelihoodGradient, Linear, MapOptions, Mdp, Neighbours, Pair, PerParameter, Prior,
    Quadratic, Reward, RewardKind, RewardModel, SolveOptions, StateId, Tabular, TabularLikelihood,
    TransitionStorage, Transitions, Workspace, WorkspaceMut, math, random,
};
use embedded_hal::delay::DelayNs;
use embedded_hal::digital::{ErrorType, InputPin, OutputPin};
use rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

/// The largest MDP the groups build: states, actions, nonzeros.
pub(crate) const S: usize = 16;
pub(crate) const A: usize = 4;
pub(crate) const SA: usize = S * A;
pub(crate) const NNZ: usize = SA * PADDED_WIDTH;
/// Parameters of a reward model (a state-action tabular reward has `S A`).
pub(crate) const P: usize = SA;
pub(crate) const BINS: usize = 8;
pub(crate) const N: usize = 8;
pub(crate) const SUMMARY: usize = PosteriorSummary::required_len(S, A, BINS, SA);
pub(crate) const PAIRS: usize = pairs_len(P, MAX_MEMORY);

/// An opaque number.
pub(crate) fn n<T>(v: T) -> T {
    black_box(v)
}

/// An opaque slice over `buf` (any length, any contents, as far as the optimiser knows).
pub(crate) fn sl<T>(buf: &mut [T]) -> &mut [T] {
    black_box(buf)
}

/// Keeps a result alive.
pub(crate) fn keep<T>(v: T) {
    black_box(v);
}

pub(crate) fn rng() -> Xoshiro256PlusPlus {
    Xoshiro256PlusPlus::seed_from_u64(n(7))
}

fn solve_options() -> SolveOptions {
    SolveOptions {
        tolerance: n(1e-5),
        max_iterations: n(100),
    }
}

pub(crate) fn map_options() -> MapOptions {
    MapOptions {
        max_iterations: n(20),
        initial_step: n(0.1),
        armijo: n(1e-4),
        max_backtracks: n(10),
        step_tolerance: n(1e-6),
        gradient_tolerance: n(1e-4),
        loglik_tolerance: n(1e-2),
        stable_steps: n(3),
        memory: n(4),
    }
}

pub(crate) fn local_options() -> LocalOptions {
    LocalOptions {
        radius: n(0.1),
        proposal: if n(true) {
            LocalProposal::UniformBall
        } else {
            LocalProposal::Gaussian
        },
        off_box: if n(true) {
            OffBox::Clamp
        } else {
            OffBox::Reject
        },
    }
}

pub(crate) fn walk_options() -> WalkOptions {
    WalkOptions {
        step: if n(true) {
            WalkStep::Uniform(n(0.05))
        } else {
            WalkStep::BoxFraction(n(0.05))
        },
        burn_in: n(10),
        thinning: n(2),
    }
}

fn kind() -> RewardKind {
    if n(true) {
        RewardKind::State
    } else {
        RewardKind::StateAction
    }
}

/// The memory of one workspace.
pub(crate) struct WsMemory {
    floats: [f32; WorkspaceMut::f32_len(S, A)],
    bytes: [u8; WorkspaceMut::u8_len(S)],
    rows: PolicyRows,
}

impl WsMemory {
    pub(crate) fn new() -> Self {
        WsMemory {
            floats: [0.0; WorkspaceMut::f32_len(S, A)],
            bytes: [0; WorkspaceMut::u8_len(S)],
            rows: PolicyRows::new(),
        }
    }

    /// A workspace over opaque buffers with opaque dimensions.
    pub(crate) fn view(&mut self) -> Result<WorkspaceMut<'_>, Error> {
        WorkspaceMut::from_slices(n(S), n(A), sl(&mut self.floats), sl(&mut self.bytes))
    }

    /// [`view`](Self::view) with the policy rows lent (PolicyWalk's copies between steps).
    pub(crate) fn view_with_rows(&mut self) -> Result<WorkspaceMut<'_>, Error> {
        let ws = WorkspaceMut::from_slices(n(S), n(A), sl(&mut self.floats), sl(&mut self.bytes))?;
        Ok(ws.with_policy_rows(&mut self.rows))
    }
}

/// Runs every group that the build includes.
pub fn run_all() {
    keep(mdp_and_storage());
    keep(worlds());
    keep(solvers());
    keep(boltzmann());
    keep(adjoint());
    keep(models());
    keep(priors());
    keep(summary());
    keep(criteria());
    keep(experts());
    keep(pin_expert());
    keep(workspace());
    keep(draws());
    with_mdp(|mdp| {
        keep(model_groups(mdp, Tabular::new(kind(), n(S), n(A))));
        parameterised(mdp);
    });
    #[cfg(feature = "unproven")]
    unproven();
}

/// The API that is not proven (its panic paths survive): linked only into the report build
/// (`--features unproven`), listed in the README and covered by the fuzz targets.
#[cfg(feature = "unproven")]
#[inline(never)]
fn unproven() {
    keep(display());
    keep(crate::asynch::pins::async_pin_expert());
}

/// `Display` of the errors and statuses: `core::fmt`'s number formatting keeps its own
/// panic paths (assertions inside the float and integer formatting).
#[cfg(feature = "unproven")]
fn display() -> core::fmt::Result {
    use core::fmt::Write;
    struct Sink(usize);
    impl Write for Sink {
        fn write_str(&mut self, s: &str) -> core::fmt::Result {
            self.0 = self.0.wrapping_add(n(s).len());
            Ok(())
        }
    }
    let mut sink = Sink(0);
    let errors = [
        Error::OutOfRange {
            field: active_irl_core::Field::Eta,
            at: n(0),
            value: n(1.5),
        },
        Error::Index {
            field: active_irl_core::Field::DemoState,
            at: n(3),
            value: n(9),
            limit: n(4),
        },
    ];
    write!(sink, "{}", errors[n(0) % 2])?;
    let step: active_irl_core::active::StepError<Error> = errors[n(1) % 2].into();
    write!(sink, "{step}")?;
    keep(sink.0);
    Ok(())
}

/// The parameterised reward models' problems, samplers and learners.
#[inline(never)]
fn parameterised(mdp: Mdp<'_>) {
    let mut features = [0f32; S * 3];
    let mut positions = [0f32; S];
    let mut bumps = [[0f32; 2]; S];
    let features = sl(&mut features);
    let positions = sl(&mut positions);
    let bumps = sl(&mut bumps);
    if let Ok(m) = Linear::new_checked(features, n(S), n(3)) {
        keep(model_groups(mdp, m));
    }
    if let Ok(m) = Quadratic::new_checked(positions) {
        keep(model_groups(mdp, m));
    }
    if let Ok(m) = GaussianBumps::new_checked(bumps, n(0.5)) {
        keep(model_groups(mdp, m));
    }
}

/// Builds an MDP from opaque CSR, chunked or padded arrays (with `wide-states`, also their
/// 32-bit CSR or padded ones, or the shared layout's) and hands it to `f`.
#[inline(never)]
fn with_mdp(f: impl FnOnce(Mdp<'_>)) {
    let (mut run_end, mut next, mut prob) = ([0u32; SA], [0u16; NNZ], [0f32; NNZ]);
    let (mut pnext, mut pprob) = ([[0u16; PADDED_WIDTH]; SA], [[0f32; PADDED_WIDTH]; SA]);
    #[cfg(feature = "wide-states")]
    let (mut wnext, mut wpnext) = ([0u32; NNZ], [[0u32; PADDED_WIDTH]; SA]);
    #[cfg(feature = "wide-states")]
    let mut shared = [[0u32; PADDED_WIDTH]; S];
    let (mut cend, mut cnext, mut cprob) = (
        [0u32; SA],
        [[0u16; CHUNK_WIDTH]; NNZ],
        [[0f32; CHUNK_WIDTH]; NNZ],
    );
    let (s, a) = (n(S), n(A));
    let t = if n(true) {
        Transitions::new_checked(s, a, sl(&mut run_end), sl(&mut next), sl(&mut prob))
    } else if n(true) {
        let csr = (&*sl(&mut run_end), &*sl(&mut next), &*sl(&mut prob));
        let (ce, cn, cp) = (sl(&mut cend), sl(&mut cnext), sl(&mut cprob));
        keep(chunk_count(csr.0));
        keep(fill_chunks(csr, ce, cn, cp));
        Transitions::chunked_checked(s, a, csr, ce, cn, cp)
    } else {
        Transitions::padded_checked(s, a, sl(&mut pnext), sl(&mut pprob))
    };
    #[cfg(feature = "wide-states")]
    let t = if n(true) {
        t
    } else if n(true) {
        Transitions::wide_checked(s, a, sl(&mut run_end), sl(&mut wnext), sl(&mut prob))
    } else if n(true) {
        Transitions::wide_padded_checked(s, a, sl(&mut wpnext), sl(&mut pprob))
    } else {
        Transitions::wide_shared_checked(s, a, sl(&mut shared), sl(&mut pprob))
    };
    if let Ok(mdp) = t.and_then(|t| Mdp::new_checked(t, n(0.9))) {
        f(mdp);
    }
}

/// The environment's draws and the trajectory scores over either layout.
#[inline(never)]
fn trajectories(t: Transitions<'_>) {
    keep(query::next_state(&t, n(3), n(1), &mut rng()));
    let (mut policy, mut scores, mut work) = ([0f32; SA], [0f32; S], [0f32; 2 * S]);
    keep(query::trajectory_scores(
        &t,
        sl(&mut policy),
        n(5),
        sl(&mut scores),
        sl(&mut work),
    ));
}

#[inline(never)]
fn mdp_and_storage() -> Result<(), Error> {
    let (mut run_end, mut next, mut prob) = ([0u32; SA], [0u16; NNZ], [0f32; NNZ]);
    let t = Transitions::new_checked(n(S), n(A), sl(&mut run_end), sl(&mut next), sl(&mut prob))?;
    keep((
        t.num_states(),
        t.num_actions(),
        t.num_nonzeros(),
        t.is_padded(),
        t.is_chunked(),
    ));
    keep(t.run(n(3), n(1)));
    keep(t.reads_of(n(2)..n(9)));
    keep((t.actions_alike(n(2)), t.num_alike_states()));
    keep(t.csr());
    keep(t.padded());
    let (mut pnext, mut pprob) = ([[0u16; PADDED_WIDTH]; SA], [[0f32; PADDED_WIDTH]; SA]);
    let tp = Transitions::padded_checked(n(S), n(A), sl(&mut pnext), sl(&mut pprob))?;
    keep(tp.run(n(2), n(0)));
    keep(tp.num_nonzeros());
    trajectories(if n(true) { t } else { tp });
    let mdp = Mdp::new_checked(if n(true) { t } else { tp }, n(0.9))?;
    keep((
        mdp.gamma(),
        mdp.num_states(),
        mdp.num_actions(),
        mdp.transitions(),
    ));
    let mut values = [0f32; SA];
    let values = sl(&mut values);
    let r = Reward::new_checked(&mdp, kind(), values)?;
    keep((r.kind(), r.values()));
    keep((r.actions_alike(n(1), n(A)), mdp.actions_alike(n(2), &r)));
    keep(Reward::state(&mdp, values));
    keep(Reward::state_action(&mdp, values));
    keep(RewardKind::StateAction.len(n(S), n(A)));
    let mut pairs = [Pair::default(); 8];
    let pairs = sl(&mut pairs);
    let d = Demonstration::new_checked(&mdp, pairs)?;
    keep((
        d.pairs(),
        d.len(),
        d.is_empty(),
        d.num_states(),
        d.num_actions(),
    ));
    keep(d.check_fits(n(S), n(A)));
    keep(Demonstration::with_dims(n(S), n(A), pairs));

    // Storage: a builder that writes opaque contents and an opaque count.
    let mut storage = TransitionStorage::<S, A, NNZ>::new();
    keep(
        storage
            .fill(n(S), |run_end, next, prob| {
                keep((run_end, next, prob));
                Ok(n(NNZ))
            })
            .map(|t| t.num_nonzeros()),
    );
    keep(storage.transitions().map(|t| t.num_states()));
    keep((storage.num_states(), storage.num_nonzeros()));
    let mut padded = PaddedStorage::<S, A>::new();
    keep(
        padded
            .fill(n(S), |next, prob| {
                keep((next, prob));
                Ok(())
            })
            .map(|t| t.num_nonzeros()),
    );
    keep(padded.transitions().map(|t| t.num_states()));
    keep(padded.num_states());
    Ok(())
}

fn exercise_world(w: &impl World) -> Result<(), Error> {
    keep((w.num_states(), w.num_actions(), w.action_names()));
    keep((w.max_nonzeros(), w.num_nonzeros()));
    keep(w.successors(n(3), n(1)).pairs().count());
    keep(w.step(n(3), n(2)));
    let (mut run_end, mut next, mut prob) = ([0u32; SA], [0u16; NNZ], [0f32; NNZ]);
    keep(w.build(sl(&mut run_end), sl(&mut next), sl(&mut prob)));
    let (mut pnext, mut pprob) = ([[0u16; PADDED_WIDTH]; SA], [[0f32; PADDED_WIDTH]; SA]);
    keep(w.build_padded(sl(&mut pnext), sl(&mut pprob)));
    #[cfg(feature = "wide-states")]
    {
        let mut wide = [[0u32; PADDED_WIDTH]; SA];
        keep(w.build_wide_padded(sl(&mut wide), sl(&mut pprob)));
        keep(w.build_wide_shared(sl(&mut wide), sl(&mut pprob)));
    }
    let mut storage = TransitionStorage::<S, A, NNZ>::new();
    keep(w.build_into(&mut storage).map(|t| t.num_nonzeros()));
    let mut storage2 = TransitionStorage::<S, 2, NNZ>::new();
    keep(w.build_into(&mut storage2).map(|t| t.num_nonzeros()));
    let mut padded = PaddedStorage::<S, A>::new();
    keep(w.build_into_padded(&mut padded).map(|t| t.num_nonzeros()));
    let mut padded2 = PaddedStorage::<S, 2>::new();
    keep(w.build_into_padded(&mut padded2).map(|t| t.num_nonzeros()));
    Ok(())
}

#[inline(never)]
fn worlds() -> Result<(), Error> {
    let grid = GridWorld::new_checked(n(4), n(4), n(0.1))?;
    keep((grid.width(), grid.height(), grid.slip()));
    keep((
        grid.state(n(1), n(2)),
        grid.coords(n(5)),
        grid.chebyshev(n(1), n(9)),
    ));
    let mut goal = [0f32; S];
    keep(grid.goal_reward(n(5), sl(&mut goal)));
    exercise_world(&grid)?;
    let chain = Chain::new_checked(n(S))?;
    exercise_world(&chain)?;
    let line = Line::new_checked(n(S), n(-1.0), n(1.0))?;
    keep((line.lo(), line.hi(), line.position(n(3))));
    let mut positions = [0f32; S];
    keep(line.positions(sl(&mut positions)));
    let mut features = [0f32; S * Line::NUM_FEATURES];
    keep(line.quadratic_features(sl(&mut features)));
    exercise_world(&line)?;
    exercise_world(&Line::paper())?;
    let mut run = Successors::single(n(3));
    run.push(n(5), n(0.25));
    run.push(n(3), n(0.5));
    keep((run.len(), run.is_empty(), run.pairs().count()));
    keep(Successors::EMPTY);
    Ok(())
}

#[inline(never)]
fn solvers() -> Result<(), Error> {
    with_mdp(|mdp| {
        let mut r = [0f32; SA];
        let Ok(reward) = Reward::new_checked(&mdp, kind(), sl(&mut r)) else {
            return;
        };
        let (mut v, mut q) = ([0f32; S], [0f32; SA]);
        keep(solve::value_iteration(
            &mdp,
            reward,
            sl(&mut v),
            sl(&mut q),
            solve_options(),
        ));
        if let Ok(mut vi) =
            ValueIteration::new_checked(&mdp, reward, sl(&mut v), sl(&mut q), solve_options())
        {
            keep(vi.step());
            keep(vi.status());
            keep(vi.run(&mut |sweep: &solve::Sweep| keep(sweep.residual)));
        }
        if let Ok(block) = solve::BlockSweep::new_checked(&mdp, reward, n(3)..n(11)) {
            keep(block.sweep(Cell::from_mut(sl(&mut v)).as_slice_of_cells()));
            keep(block.states());
            keep(mdp.transitions().reads_of(n(3)..n(11)));
        }
        if let Ok(mut stop) =
            solve::StopRule::new_checked(&mdp, &reward, sl(&mut v), solve_options())
        {
            stop.record(n(0.5), || solve::max_abs(sl(&mut v)));
            keep(stop.status());
            keep(stop.iterations());
            keep(stop.report(n(solve::SolveStatus::Converged)));
        }
        keep(solve::q_from_values(&mdp, reward, sl(&mut v), sl(&mut q)));
        let (mut near_reward, mut near_q) = ([0f32; SA], [0f32; SA]);
        keep(solve::q_from_values_near(
            &mdp,
            reward,
            sl(&mut v),
            sl(&mut q),
            sl(&mut near_reward),
            sl(&mut near_q),
        ));
        let mut policy = [0u8; S];
        keep(solve::greedy_policy(sl(&mut q), n(A), sl(&mut policy)));
        keep(solve::is_greedy(sl(&mut q), n(A), sl(&mut policy)));
        keep(solve::evaluate_policy(
            &mdp,
            reward,
            sl(&mut policy),
            sl(&mut v),
            solve_options(),
        ));
        // Rows of one block (too small for most MDPs), evaluated twice: the held rows' path.
        let mut small_rows = PolicyRows::<1>::new();
        let mut evaluator = solve::PolicyEvaluator::new(&mdp, reward, &mut small_rows);
        keep(evaluator.evaluate(sl(&mut policy), sl(&mut v), solve_options()));
        keep(evaluator.evaluate(sl(&mut policy), sl(&mut v), solve_options()));
        keep(solve::policy_blocks(n(S)));
        keep(solve::bellman_residual(&mdp, reward, sl(&mut v)));
        keep(solve::policy_error(sl(&mut q), n(A), sl(&mut policy)));
        keep(solve::max_abs(sl(&mut v)));
        keep(solve::stop_threshold(n(1e-5), n(0.9)));
        keep(solve_options().check());
        keep(solve::SolveStatus::Converged.as_str());
    });
    Ok(())
}

#[inline(never)]
fn boltzmann() -> Result<(), Error> {
    let mut q = [0f32; SA];
    let pi = BoltzmannPolicy::new_checked(sl(&mut q), n(A), n(2.0))?;
    keep((pi.num_states(), pi.num_actions(), pi.eta()));
    keep(pi.log_prob(n(3), n(1)));
    let mut out = [0f32; SA];
    keep(pi.write_log_probs(sl(&mut out)));
    keep(pi.write_probs(sl(&mut out)));
    keep(pi.write_state_probs(n(2), sl(&mut out)));
    let mut pairs = [Pair::default(); 8];
    let demo = Demonstration::with_dims(n(S), n(A), sl(&mut pairs))?;
    keep(pi.log_likelihood(&demo));
    keep(pi.dloglik_dq(&demo, sl(&mut out)));
    keep(check_eta(n(1.0)));
    let mut z = [0f32; 8];
    keep(math::log_sum_exp(sl(&mut z)));
    keep(math::sum(sl(&mut z).iter().copied()));
    keep(math::Compensated::new().plus(n(1.0)).value());
    keep((
        math::exp(n(1.0)),
        math::ln(n(2.0)),
        math::sqrt(n(2.0)),
        math::cos(n(1.0)),
    ));
    Ok(())
}

#[inline(never)]
fn adjoint() -> Result<(), Error> {
    with_mdp(|mdp| {
        let mut policy = [0u8; S];
        let (mut d, mut mu, mut scratch) = ([0f32; S], [0f32; S], [0f32; S]);
        keep(solve_adjoint(
            &mdp,
            sl(&mut policy),
            sl(&mut d),
            sl(&mut mu),
            sl(&mut scratch),
            solve_options(),
        ));
    });
    let mut g = [0f32; SA];
    let mut out = [0f32; S];
    keep(state_gradient(sl(&mut g), n(A), sl(&mut out)));
    Ok(())
}

/// The models' own methods, called directly with opaque slices (the trait's methods have no
/// error return: they must not panic on any lengths).
fn exercise_model(m: &impl RewardModel) {
    let (mut theta, mut out, mut g) = ([0f32; P], [0f32; SA], [0f32; SA]);
    keep((m.num_params(), m.kind(), m.reward_len()));
    m.reward(sl(&mut theta), sl(&mut out));
    m.vjp(sl(&mut theta), sl(&mut g), sl(&mut out));
    keep(out);
}

#[inline(never)]
fn models() -> Result<(), Error> {
    exercise_model(&Tabular::new(kind(), n(S), n(A)));
    let mut features = [0f32; S * 3];
    let mut positions = [0f32; S];
    let mut bumps = [[0f32; 2]; S];
    exercise_model(&Linear::new_checked(sl(&mut features), n(S), n(3))?);
    exercise_model(&Quadratic::new_checked(sl(&mut positions))?);
    exercise_model(&GaussianBumps::new_checked(sl(&mut bumps), n(0.5))?);
    Ok(())
}

/// The seeded draws.
#[inline(never)]
fn draws() -> Result<(), Error> {
    let mut rng = rng();
    keep(random::uniform01(&mut rng));
    keep(random::below(&mut rng, n(7)));
    keep(random::standard_normal(&mut rng));
    Ok(())
}

fn exercise_prior(prior: &impl Prior) {
    let mut theta = [0f32; P];
    let mut grad = [0f32; P];
    keep(prior.check_params(n(P)));
    keep(prior.bounds(n(3)));
    keep(prior.log_density(sl(&mut theta)));
    prior.add_gradient(sl(&mut theta), sl(&mut grad));
    keep(prior.contains(sl(&mut theta)));
    prior.project(sl(&mut theta));
    prior.jittered_start(&mut rng(), sl(&mut theta));
    keep(prior.widest_side(n(P)));
    keep((theta, grad));
}

#[inline(never)]
fn priors() -> Result<(), Error> {
    let (mut lo, mut hi) = ([0f32; P], [0f32; P]);
    let boxed = BoxPrior::per_parameter(sl(&mut lo), sl(&mut hi))?;
    exercise_prior(&boxed);
    exercise_prior(&&boxed);
    keep(boxed.log_volume(n(P)));
    let uniform = BoxPrior::uniform(n(0.0), n(1.0))?;
    exercise_prior(&uniform);
    // A box built from the public variants, unchecked.
    let raw = BoxPrior::PerParameter {
        lo: sl(&mut lo),
        hi: sl(&mut hi),
    };
    exercise_prior(&raw);
    keep(raw.bounds(n(2)));
    // The structured priors: a GMRF over a grid's 4-neighbours and over an MDP's links, and
    // a Gaussian per parameter.
    let (mut ends, mut neighbours) = ([0u32; P], [0u16; 4 * P]);
    keep(Neighbours::grid(
        n(4),
        n(P / 4),
        sl(&mut ends),
        sl(&mut neighbours),
    ));
    let graph = Neighbours::new_checked(sl(&mut ends), sl(&mut neighbours))?;
    keep(graph.of(n(3)));
    let gmrf = GmrfPrior::new_checked(uniform, n(0.5), graph)?;
    exercise_prior(&gmrf);
    let (mut mean, mut std) = ([0f32; P], [1f32; P]);
    let gaussian = GaussianPrior::new(
        uniform,
        PerParameter::Each(sl(&mut mean)),
        PerParameter::Each(sl(&mut std)),
    );
    exercise_prior(&gaussian);
    exercise_prior(&GaussianPrior::new(
        uniform,
        PerParameter::Uniform(n(0.5)),
        PerParameter::Uniform(n(0.2)),
    ));
    Ok(())
}

#[inline(never)]
fn summary() -> Result<(), Error> {
    let mut buf = [0f32; SUMMARY];
    let mut other_buf = [0f32; SUMMARY];
    let mut s = PosteriorSummary::new_checked(n(S), n(A), n(BINS), n(SA), sl(&mut buf))?;
    let mut o = PosteriorSummary::new_checked(n(S), n(A), n(BINS), n(SA), sl(&mut other_buf))?;
    let (mut policy, mut reward) = ([0f32; SA], [0f32; SA]);
    keep(s.add(sl(&mut policy), sl(&mut reward)));
    keep(s.add_log_weighted(sl(&mut policy), sl(&mut reward), n(-3.0)));
    keep(o.add_log_weighted(sl(&mut policy), sl(&mut reward), n(-1.0)));
    keep(s.merge(&o));
    let mut out = [0f32; SA];
    keep(s.mean_entropy(sl(&mut out)));
    keep(s.mean_policy(sl(&mut out)));
    keep(s.policy_variance(sl(&mut out)));
    keep(s.mean_reward(sl(&mut out)));
    keep((
        s.samples(),
        s.bins(),
        s.relative_weight(),
        s.num_states(),
        s.num_actions(),
    ));
    s.clear();
    keep(bin_index(n(0.5), n(BINS)));
    keep(PosteriorSummary::required_len(n(S), n(A), n(BINS), n(SA)));
    Ok(())
}

fn exercise_criterion(c: &mut impl Criterion, view: &PosteriorView<'_>) {
    let mut scores = [0f32; S];
    let mut out: [StateId; 4] = [0; 4];
    keep((c.uses_posterior(), c.reads_value_differences()));
    keep(c.scores(view, sl(&mut scores)));
    keep(c.select(sl(&mut scores), sl(&mut out), &mut rng()));
    let skip = n(2usize);
    keep(c.select_among(sl(&mut scores), |x| x != skip, sl(&mut out), &mut rng()));
}

#[inline(never)]
fn criteria() -> Result<(), Error> {
    let mut buf = [0f32; SUMMARY];
    let summary = PosteriorSummary::new_checked(n(S), n(A), n(BINS), n(SA), sl(&mut buf))?;
    let (mut entropy, mut mean, mut learned) = ([0f32; S], [0f32; SA], [0u8; S]);
    let view = PosteriorView {
        summary: &summary,
        entropy: sl(&mut entropy),
        mean_policy: sl(&mut mean),
        learned_policy: sl(&mut learned),
        demonstration: &[],
        log_weights: &[],
        value_losses: &[],
        sample_policies: &[],
    };
    exercise_criterion(&mut Entropy, &view);
    exercise_criterion(&mut Random, &view);
    exercise_criterion(&mut Strategy::Entropy, &view);
    exercise_criterion(&mut Strategy::Random, &view);
    exercise_criterion(&mut InformationGain, &view);
    exercise_criterion(&mut Variance, &view);
    exercise_criterion(&mut Fresh, &view);
    let mut var_scratch = [(0f32, 0f32); 8];
    exercise_criterion(
        &mut ValueAtRisk::new_checked(n(0.95), sl(&mut var_scratch))?,
        &view,
    );
    let mut gap_scratch = [(0f32, 0f32); 8];
    exercise_criterion(
        &mut ActionGap(ValueAtRisk::new_checked(n(0.95), sl(&mut gap_scratch))?),
        &view,
    );
    let mut pac_scratch = [(0f32, 0f32); 8];
    let starts: [StateId; 2] = [0, 1];
    exercise_criterion(
        &mut PacEig::new_checked(n(0.1), &starts, sl(&mut pac_scratch))?,
        &view,
    );
    exercise_criterion(&mut &mut Entropy, &view);
    let mut scores = [0f32; S];
    let mut out: [StateId; 4] = [0; 4];
    keep(top_states(sl(&mut scores), sl(&mut out)));
    keep(select_top(sl(&mut scores), sl(&mut out), &mut rng()));
    fill_from_ties(
        sl(&mut scores),
        n(0.5),
        n(3),
        sl(&mut out),
        n(1),
        &mut rng(),
    );
    random_distinct(n(S), sl(&mut out), n(1), &mut rng());
    let skip = n(3usize);
    let askable = |x: usize| x != skip;
    keep(top_states_among(sl(&mut scores), askable, sl(&mut out)));
    keep(select_top_among(
        sl(&mut scores),
        askable,
        sl(&mut out),
        &mut rng(),
    ));
    fill_from_ties_among(
        sl(&mut scores),
        askable,
        n(0.5),
        n(3),
        sl(&mut out),
        n(1),
        &mut rng(),
    );
    random_distinct_among(n(S), askable, sl(&mut out), n(1), &mut rng());
    zero_scores(sl(&mut scores), askable);
    keep(count_askable(n(S), askable));
    keep(out);
    keep(query::Strategy::Random);
    Ok(())
}

#[inline(never)]
fn experts() -> Result<(), Error> {
    let mut policy = [0u8; S];
    let mut e = PolicyExpert::new(sl(&mut policy));
    keep(e.answer(n(3)));
    let mut q = [0f32; SA];
    let mut b = BoltzmannExpert::new_checked(sl(&mut q), n(A), n(2.0), rng())?;
    keep(b.answer(n(3)));
    keep(answer_through(&mut b, n(4)));
    Ok(())
}

/// An answer through the `Expert` impl for `&mut E`.
fn answer_through<E: Expert>(mut expert: E, state: StateId) -> Result<u8, E::Error> {
    expert.answer(state)
}

/// A pin whose every read is opaque.
pub(crate) struct OpaquePin;

impl ErrorType for OpaquePin {
    type Error = core::convert::Infallible;
}

impl OutputPin for OpaquePin {
    fn set_low(&mut self) -> Result<(), Self::Error> {
        Ok(())
    }
    fn set_high(&mut self) -> Result<(), Self::Error> {
        Ok(())
    }
}

impl InputPin for OpaquePin {
    fn is_high(&mut self) -> Result<bool, Self::Error> {
        Ok(n(true))
    }
    fn is_low(&mut self) -> Result<bool, Self::Error> {
        Ok(n(false))
    }
}

impl DelayNs for OpaquePin {
    fn delay_ns(&mut self, ns: u32) {
        keep(ns);
    }
}

#[inline(never)]
fn pin_expert() -> Result<(), Error> {
    let config = PinExpertConfig {
        poll_interval_us: n(1000),
        debounce_polls: n(5),
        timeout_polls: n(1000),
        active_high: n(true),
    };
    let mut e = PinExpert::new(
        OpaquePin,
        [OpaquePin, OpaquePin, OpaquePin, OpaquePin],
        OpaquePin,
        (),
        config,
    );
    keep(e.ask(n(3)));
    keep(e.answer(n(2)));
    keep((e.last_status(), e.config()));
    let _ = e.release();
    let mut none = PinExpert::<_, OpaquePin, _, _, 0>::new(OpaquePin, [], OpaquePin, (), config);
    keep(none.ask(n(1)));
    Ok(())
}

#[inline(never)]
fn workspace() -> Result<(), Error> {
    let mut memory = WsMemory::new();
    let mut ws = memory.view()?;
    let mut v = [0f32; S];
    keep(ws.set_values(sl(&mut v)));
    keep(ws.set_adjoint(sl(&mut v)));
    keep((
        ws.num_states(),
        ws.num_actions(),
        ws.values().len(),
        ws.q().len(),
    ));
    keep((
        ws.policy().len(),
        ws.reward().len(),
        ws.grad_state_action().len(),
    ));
    keep(ws.adjoint().len());
    {
        let mut again = ws.reborrow();
        again.reset();
    }
    let mut owned = Workspace::<S, A>::new();
    let view = owned.view();
    keep(view.num_states());
    Ok(())
}

/// The groups of one reward model: its problem, the inference over it, the learner.
fn model_groups<M: RewardModel + Copy>(mdp: Mdp<'_>, model: M) -> Result<(), Error> {
    let problem = TabularLikelihood::new_checked(mdp, model, n(2.0))?
        .with_options(solve_options(), solve_options())?;
    let (mut lo, mut hi) = ([0f32; P], [0f32; P]);
    let prior = BoxPrior::per_parameter(sl(&mut lo), sl(&mut hi))?;
    keep(problem_group(&problem));
    keep(crate::learning::inference(&problem, &prior));
    keep(crate::learning::learner(&problem, &prior));
    Ok(())
}

/// A tabular problem over a workspace, through its own methods and the traits.
#[inline(never)]
fn problem_group<M: RewardModel>(problem: &TabularLikelihood<'_, M>) -> Result<(), Error> {
    keep((problem.mdp().num_states(), problem.eta()));
    keep((problem.solve_options(), problem.adjoint_options()));
    keep(problem.model().num_params());
    let (mut m1, mut m2) = (WsMemory::new(), WsMemory::new());
    let (mut ws, mut near) = (m1.view()?, m2.view()?);
    let (mut theta, mut grad) = ([0f32; P], [0f32; P]);
    let mut pairs = [Pair::default(); 8];
    let demo = Demonstration::with_dims(n(S), n(A), sl(&mut pairs))?;
    keep(problem.solve_with_report(sl(&mut theta), &mut ws));
    keep(problem.gradient_with_report(sl(&mut theta), &mut ws, &demo, sl(&mut grad)));
    keep(problem.evaluate(sl(&mut theta), &mut ws, &demo, Some(sl(&mut grad))));
    keep(problem.evaluate(sl(&mut theta), &mut ws, &demo, None));
    keep(problem.boltzmann(&ws).map(|b| b.num_states()));
    // The traits.
    let l: &dyn Likelihood<WorkspaceMut<'_>> = &problem;
    keep((
        l.num_params(),
        l.num_states(),
        l.num_actions(),
        l.reward_len(),
    ));
    keep(l.check_solution(&ws));
    keep(problem.solve(sl(&mut theta), &mut near));
    keep(problem.solve_near(sl(&mut theta), &near, &mut ws));
    keep(problem.log_likelihood(&ws, &demo));
    let mut out = [0f32; SA];
    keep(problem.write_policy(&ws, sl(&mut out)));
    keep(problem.reward(&ws).len());
    keep(problem.greedy_policy(&ws).len());
    keep(problem.gradient(sl(&mut theta), &mut ws, &demo, sl(&mut grad)));
    let (mut policy, mut losses, mut values) = ([0u8; S], [0f32; 2 * S], [0f32; S]);
    keep(problem.value_differences(sl(&mut policy), sl(&mut losses), sl(&mut values)));
    keep(l.value_differences(sl(&mut policy), sl(&mut losses), sl(&mut values)));
    Ok(())
}
