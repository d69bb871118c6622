//! The core's pipeline on arbitrary small valid MDPs (1 to 12 states, 1 to 4 actions) with a
//! demonstration, `eta`, a box, options and a seed: value iteration, policy evaluation, the
//! likelihood and its gradient, the MAP, PolicyWalk, the local sampler, the posterior step
//! and a few ask/tell rounds of the `ActiveLearner` with each criterion. The property: no
//! panic, a result or a typed error, and finite outputs whenever the inputs are finite and
//! small enough that the exact results are far inside `f32`'s range; plus what each step
//! promises (a MAP inside the box, entropies in `[0, ln K]`, a mean policy that sums to one,
//! distinct queries that are states).

#![no_main]

use active_irl_core::StateId;
use active_irl_core::active::{
    ActiveBuffers, ActiveLearner, BoltzmannExpert, Expert, PolicyExpert,
};
use active_irl_core::gradient::solve_adjoint;
use active_irl_core::map::{MapBuffers, pairs_len};
use active_irl_core::posterior::{self, Inference, PosteriorBuffers, Sampling};
use active_irl_core::query::{Criterion, Entropy, Random, Strategy};
use active_irl_core::sampler::{
    LocalOptions, LocalProposal, LocalSampler, OffBox, PolicyWalk, SampleSink, WalkOptions,
    WalkStep,
};
use active_irl_core::solve;
use active_irl_core::summary::PosteriorSummary;
use active_irl_core::{
    BoltzmannPolicy, BoxPrior, Demonstration, Error, GaussianBumps, Likelihood, Linear,
    LogPosterior, MapOptions, MapState, Mdp, Pair, Prior, Quadratic, Reward, RewardKind,
    RewardModel, SolveOptions, Tabular, TabularLikelihood, WorkspaceMut,
};
use active_irl_fuzz::{SmallMdp, Unit, all_finite, assert_finite, max_abs, ok};
use arbitrary::Arbitrary;
use libfuzzer_sys::fuzz_target;
use rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

#[derive(Arbitrary, Debug)]
enum ModelChoice {
    TabularState,
    TabularStateAction,
    Linear {
        params: u8,
        features: Vec<Unit>,
    },
    Quadratic {
        positions: Vec<Unit>,
    },
    Bumps {
        positions: Vec<(Unit, Unit)>,
        alpha: Unit,
    },
}

#[derive(Arbitrary, Debug, Clone, Copy)]
enum CriterionChoice {
    Entropy,
    Random,
    StrategyEntropy,
    StrategyRandom,
}

#[derive(Arbitrary, Debug)]
struct MapIn {
    max_iterations: u8,
    initial_step: Unit,
    armijo: Unit,
    max_backtracks: u8,
    step_tolerance: Unit,
    gradient_tolerance: Unit,
    loglik_tolerance: Unit,
    stable_steps: u8,
    memory: u8,
}

#[derive(Arbitrary, Debug)]
struct Input {
    mdp: SmallMdp,
    model: ModelChoice,
    demo: Vec<(u8, u8)>,
    eta: Unit,
    bounds: (Unit, Unit),
    per_parameter: bool,
    theta: Vec<Unit>,
    reward: Vec<Unit>,
    solve: (Unit, u8),
    adjoint: (Unit, u8),
    map: MapIn,
    radius: Unit,
    gaussian: bool,
    reject: bool,
    walk_step: Unit,
    box_fraction: bool,
    burn_in: u8,
    thinning: u8,
    samples: u8,
    bins: u8,
    queries: u8,
    rounds: u8,
    criterion: CriterionChoice,
    walk: bool,
    map_only: bool,
    seed: u64,
}

/// Everything of one input that the steps need, in owned buffers.
struct Setup {
    eta: f32,
    solve: SolveOptions,
    adjoint: SolveOptions,
    map: MapOptions,
    local: LocalOptions,
    walk: WalkOptions,
    samples: u32,
    bins: usize,
    queries: usize,
    rounds: usize,
    uniform: (f32, f32),
    per_parameter: bool,
}

fuzz_target!(|input: Input| run(input));

fn run(input: Input) {
    let owned = input.mdp.build();
    let mdp = ok!(owned.mdp());
    let (s, a) = (mdp.num_states(), mdp.num_actions());
    let pairs: Vec<Pair> = input
        .demo
        .iter()
        .take(32)
        .map(|&(x, b)| Pair {
            state: (x as usize % s) as StateId,
            action: b % a as u8,
        })
        .collect();
    let demo = Demonstration::new_checked(&mdp, &pairs).expect("pairs in range");

    // Value iteration and policy evaluation of a reward of the input.
    let kind = match input.model {
        ModelChoice::TabularStateAction => RewardKind::StateAction,
        _ => RewardKind::State,
    };
    let reward: Vec<f32> = (0..kind.len(s, a))
        .map(|i| input.reward.get(i).map_or(0.0, |u| u.within(-1.0, 1.0)))
        .collect();
    let setup = setup(&input);
    solvers(&mdp, kind, &reward, setup.solve, &pairs);

    // The models' likelihoods and the rest of the pipeline.
    let p_linear = match &input.model {
        ModelChoice::Linear { params, .. } => 1 + *params as usize % 4,
        _ => 1,
    };
    match &input.model {
        ModelChoice::TabularState | ModelChoice::TabularStateAction => {
            pipeline(mdp, Tabular::new(kind, s, a), &demo, &input, (&setup, 1.0));
        }
        ModelChoice::Linear { features, .. } => {
            let f: Vec<f32> = (0..s * p_linear)
                .map(|i| features.get(i).map_or(0.0, |u| u.within(-1.0, 1.0)))
                .collect();
            let model = ok!(Linear::new_checked(&f, s, p_linear));
            pipeline(mdp, model, &demo, &input, (&setup, max_abs(&f)));
        }
        ModelChoice::Quadratic { positions } => {
            let x: Vec<f32> = (0..s)
                .map(|i| positions.get(i).map_or(0.0, |u| u.within(-1.0, 1.0)))
                .collect();
            let model = ok!(Quadratic::new_checked(&x));
            pipeline(mdp, model, &demo, &input, (&setup, max_abs(&x)));
        }
        ModelChoice::Bumps { positions, alpha } => {
            let x: Vec<[f32; 2]> = (0..s)
                .map(|i| {
                    positions.get(i).map_or([0.0, 0.0], |(u, v)| {
                        [u.within(0.0, 1.0), v.within(0.0, 1.0)]
                    })
                })
                .collect();
            let model = ok!(GaussianBumps::new_checked(&x, alpha.within(0.01, 1.0)));
            let scale = x.iter().flatten().fold(0.0f32, |m, v| m.max(v.abs()));
            pipeline(mdp, model, &demo, &input, (&setup, scale));
        }
    }
}

fn setup(input: &Input) -> Setup {
    let m = &input.map;
    Setup {
        eta: input.eta.within(0.0, 20.0),
        solve: SolveOptions {
            tolerance: input.solve.0.within(1e-6, 1e-2),
            max_iterations: input.solve.1 as u32 * 4,
        },
        adjoint: SolveOptions {
            tolerance: input.adjoint.0.within(1e-7, 1e-2),
            max_iterations: input.adjoint.1 as u32 * 4,
        },
        map: MapOptions {
            max_iterations: m.max_iterations as u32 % 24,
            initial_step: m.initial_step.within(1e-3, 1.0),
            armijo: m.armijo.within(0.0, 0.5),
            max_backtracks: m.max_backtracks as u32 % 16,
            step_tolerance: m.step_tolerance.within(1e-7, 1e-3),
            gradient_tolerance: m.gradient_tolerance.within(1e-6, 1e-2),
            loglik_tolerance: m.loglik_tolerance.within(1e-4, 1e-1),
            stable_steps: m.stable_steps as u32 % 5,
            memory: m.memory as u32 % 10,
        },
        local: LocalOptions {
            radius: input.radius.within(1e-3, 0.5),
            proposal: if input.gaussian {
                LocalProposal::Gaussian
            } else {
                LocalProposal::UniformBall
            },
            off_box: if input.reject {
                OffBox::Reject
            } else {
                OffBox::Clamp
            },
        },
        walk: WalkOptions {
            step: if input.box_fraction {
                WalkStep::BoxFraction(input.walk_step.within(1e-3, 0.5))
            } else {
                WalkStep::Uniform(input.walk_step.within(1e-3, 0.5))
            },
            burn_in: input.burn_in as u32 % 16,
            thinning: input.thinning as u32 % 4,
        },
        samples: input.samples as u32 % 12,
        bins: input.bins as usize % 13,
        queries: input.queries as usize % 5,
        rounds: 1 + input.rounds as usize % 3,
        uniform: (
            input.bounds.0.within(-2.0, 0.0),
            input.bounds.1.within(0.0, 2.0),
        ),
        per_parameter: input.per_parameter,
    }
}

/// Whether results of this size stay far inside `f32` (so that they must be finite).
fn tame(reward: &[f32], gamma: f32, eta: f32) -> bool {
    all_finite(reward) && max_abs(reward) * eta.max(1.0) / (1.0 - gamma) < 1e20
}

fn solvers(mdp: &Mdp<'_>, kind: RewardKind, values: &[f32], options: SolveOptions, pairs: &[Pair]) {
    let (s, a) = (mdp.num_states(), mdp.num_actions());
    let reward = ok!(Reward::new_checked(mdp, kind, values));
    let must_be_finite = tame(values, mdp.gamma(), 1.0);
    let (mut v, mut q) = (vec![0.0; s], vec![0.0; s * a]);
    let report = ok!(solve::value_iteration(mdp, reward, &mut v, &mut q, options));
    if must_be_finite {
        assert_finite("V*", &v);
        assert_finite("Q*", &q);
        assert!(
            report.residual.is_finite() && report.error_bound.is_finite(),
            "{report:?}"
        );
    }
    let mut policy = vec![0u8; s];
    solve::greedy_policy(&q, a, &mut policy).expect("valid lengths");
    assert!(policy.iter().all(|&p| (p as usize) < a));
    assert!(solve::is_greedy(&q, a, &policy) || !all_finite(&q));
    let mut v_pi = vec![0.0; s];
    let eval = ok!(solve::evaluate_policy(
        mdp, reward, &policy, &mut v_pi, options
    ));
    if must_be_finite {
        assert_finite("V^pi", &v_pi);
        assert!(eval.residual.is_finite(), "{eval:?}");
    }
    let residual = ok!(solve::bellman_residual(mdp, reward, &v));
    let error = ok!(solve::policy_error(&q, a, &policy));
    assert!(
        (0.0..=1.0).contains(&error) || !must_be_finite,
        "policy error {error}"
    );
    if must_be_finite {
        assert!(residual.is_finite());
        // The greedy policy of Q* makes no error against Q* itself.
        assert_eq!(error, 0.0);
    }
    ok!(solve::q_from_values(mdp, reward, &v, &mut q));

    // The Boltzmann policy of Q* and the adjoint of its greedy policy.
    let Ok(pi) = BoltzmannPolicy::new_checked(&q, a, 2.0) else {
        assert!(!all_finite(&q));
        return;
    };
    let demo = Demonstration::new_checked(mdp, pairs).expect("pairs in range");
    let ll = pi.log_likelihood(&demo).expect("pairs in range");
    let mut g = vec![0.0; s * a];
    pi.dloglik_dq(&demo, &mut g).expect("the right length");
    if must_be_finite {
        assert!(ll.is_finite() && ll <= 0.0, "log-likelihood {ll}");
        assert_finite("dLogLik/dQ", &g);
    }
    let d: Vec<f32> = (0..s).map(|x| g[x * a]).collect();
    let (mut mu, mut scratch) = (vec![0.0; s], vec![0.0; s]);
    let adj = ok!(solve_adjoint(
        mdp,
        &policy,
        &d,
        &mut mu,
        &mut scratch,
        options
    ));
    if must_be_finite {
        assert_finite("mu", &mu);
        assert!(adj.residual.is_finite(), "{adj:?}");
    }
}

/// `inputs` is the largest magnitude among the model's inputs (its features or positions; 1
/// for the tabular model): the gradient in `theta` scales with it.
fn pipeline<M: RewardModel + Copy>(
    mdp: Mdp<'_>,
    model: M,
    demo: &Demonstration<'_>,
    input: &Input,
    (setup, inputs): (&Setup, f32),
) {
    let (s, a) = (mdp.num_states(), mdp.num_actions());
    let problem = ok!(ok!(TabularLikelihood::new_checked(mdp, model, setup.eta))
        .with_options(setup.solve, setup.adjoint));
    let p = problem.num_params();
    let (lo, hi) = setup.uniform;
    let (lo_v, hi_v) = (vec![lo; p], vec![hi; p]);
    let prior = if setup.per_parameter {
        ok!(BoxPrior::per_parameter(&lo_v, &hi_v))
    } else {
        ok!(BoxPrior::uniform(lo, hi))
    };
    let theta: Vec<f32> = (0..p)
        .map(|i| {
            input
                .theta
                .get(i)
                .map_or(0.5 * (lo + hi), |u| u.within(lo, hi))
        })
        .collect();

    // The likelihood and its gradient at the start.
    let mut ws_mem = WsMemory::new(s, a);
    let mut ws = ws_mem.view();
    let mut grad = vec![0.0; p];
    let eval = ok!(problem.evaluate(&theta, &mut ws, demo, Some(&mut grad)));
    // A tame reward of huge parameters can still have a gradient past `f32` (the quadratic
    // model's `d r / d theta1 = (x - theta2)^2` at `theta1 = 0`), so the parameters must be
    // moderate too.
    let moderate = all_finite(&theta) && max_abs(&theta) < 1e15;
    let must_be_finite = moderate && tame(ws.reward(), mdp.gamma(), setup.eta);
    // A tame reward of huge features (and tiny parameters) has a gradient in `theta` of the
    // features' size times `dLogLik/dr`'s, which can pass `f32`: the gradient and the MAP
    // are checked where that product is moderate.
    let gradient_scale = inputs * setup.eta.max(1.0) / (1.0 - mdp.gamma());
    let gradient_finite = must_be_finite && gradient_scale.is_finite() && gradient_scale < 1e25;
    if must_be_finite {
        assert!(eval.log_likelihood.is_finite(), "{eval:?}");
        assert!(eval.log_likelihood <= 1e-3, "{eval:?}");
        assert_finite("Q*", ws.q());
        assert_finite("dLogLik/dr", ws.grad_state_action());
    }
    if gradient_finite {
        assert_finite("gradient", &grad);
    }
    assert!(ws.policy().iter().all(|&x| (x as usize) < a));

    let posterior = ok!(LogPosterior::new_checked(&problem, &prior, *demo));
    map(posterior, &theta, setup, gradient_finite);
    samplers(posterior, &theta, setup, input.seed);
    estimate(posterior, &theta, setup, input);
    learner(&problem, &prior, &theta, setup, input, &pairs_of(demo));
}

fn pairs_of(demo: &Demonstration<'_>) -> Vec<Pair> {
    demo.pairs().to_vec()
}

/// Owned memory of one workspace.
struct WsMemory {
    s: usize,
    a: usize,
    floats: Vec<f32>,
    bytes: Vec<u8>,
}

impl WsMemory {
    fn new(s: usize, a: usize) -> Self {
        WsMemory {
            s,
            a,
            floats: vec![0.0; WorkspaceMut::f32_len(s, a)],
            bytes: vec![0; WorkspaceMut::u8_len(s)],
        }
    }

    fn view(&mut self) -> WorkspaceMut<'_> {
        WorkspaceMut::from_slices(self.s, self.a, &mut self.floats, &mut self.bytes)
            .expect("the right lengths")
    }
}

/// Owned memory of one posterior step (and of a learner's).
struct StepMemory {
    solution: WsMemory,
    proposal: WsMemory,
    summary: Vec<f32>,
    dims: (usize, usize, usize, usize),
    theta: Vec<f32>,
    grad: Vec<f32>,
    trial: Vec<f32>,
    proposal_theta: Vec<f32>,
    map_pairs: Vec<f32>,
    map_policy: Vec<u8>,
    thetas: Vec<f32>,
    weights: Vec<f32>,
}

impl StepMemory {
    /// For `problem`, starting at `start`; with room for every sample's parameters and
    /// weight when `keep_samples`.
    fn new<M: RewardModel>(
        problem: &TabularLikelihood<'_, M>,
        setup: &Setup,
        start: &[f32],
        keep_samples: bool,
    ) -> Self {
        let (s, a, p) = (
            problem.num_states(),
            problem.num_actions(),
            problem.num_params(),
        );
        let (r, k) = (problem.reward_len(), setup.bins);
        let n = if keep_samples {
            setup.samples as usize
        } else {
            0
        };
        StepMemory {
            solution: WsMemory::new(s, a),
            proposal: WsMemory::new(s, a),
            summary: vec![0.0; PosteriorSummary::required_len(s, a, k, r)],
            dims: (s, a, k, r),
            theta: start.to_vec(),
            grad: vec![0.0; p],
            trial: vec![0.0; p],
            proposal_theta: vec![0.0; p],
            map_pairs: vec![0.0; pairs_len(p, setup.map.memory as usize)],
            map_policy: vec![0; s],
            thetas: vec![0.0; n * p],
            weights: vec![0.0; n],
        }
    }

    fn buffers(&mut self) -> Result<PosteriorBuffers<'_, WorkspaceMut<'_>>, Error> {
        let (s, a, k, r) = self.dims;
        let (solution, proposal) = (self.solution.view(), self.proposal.view());
        let summary = PosteriorSummary::new_checked(s, a, k, r, &mut self.summary)?;
        Ok(PosteriorBuffers::new(
            solution,
            proposal,
            &mut self.theta,
            &mut self.proposal_theta,
            summary,
        )
        .with_map(&mut self.grad, &mut self.trial, &mut self.map_pairs)
        .with_map_policy(&mut self.map_policy)
        .with_thetas(&mut self.thetas)
        .with_log_weights(&mut self.weights))
    }
}

type Target<'p, M> = LogPosterior<'p, TabularLikelihood<'p, M>, BoxPrior<'p>>;

fn map<M: RewardModel + Copy>(
    posterior: Target<'_, M>,
    start: &[f32],
    setup: &Setup,
    finite: bool,
) {
    let problem = posterior.likelihood();
    let (s, a, p) = (
        problem.num_states(),
        problem.num_actions(),
        problem.num_params(),
    );
    let (mut m1, mut m2) = (WsMemory::new(s, a), WsMemory::new(s, a));
    let (mut solution, mut spare) = (m1.view(), m2.view());
    let mut theta = start.to_vec();
    let (mut grad, mut trial) = (vec![0.0; p], vec![0.0; p]);
    let mut pairs = vec![0.0; pairs_len(p, setup.map.memory as usize)];
    let mut state = ok!(MapState::new_checked(
        posterior,
        setup.map,
        MapBuffers {
            solution: &mut solution,
            spare: &mut spare,
            theta: &mut theta,
            grad: &mut grad,
            trial: &mut trial,
            pairs: &mut pairs,
        },
    ));
    let before = state.log_posterior();
    let status = ok!(state.run(&mut ()));
    let prior = posterior.prior();
    assert!(
        prior.contains(state.theta()),
        "MAP {:?} left the box ({status:?})",
        state.theta()
    );
    if finite {
        assert!(state.log_likelihood().is_finite(), "{:?}", state.iterate());
        assert_finite("MAP gradient", state.gradient());
        // An ascent never goes down.
        assert!(
            state.log_posterior() >= before,
            "{before} -> {:?}",
            state.iterate()
        );
    }
}

fn samplers<M: RewardModel + Copy>(
    posterior: Target<'_, M>,
    start: &[f32],
    setup: &Setup,
    seed: u64,
) {
    let problem = posterior.likelihood();
    let (s, a, p) = (
        problem.num_states(),
        problem.num_actions(),
        problem.num_params(),
    );
    let n = setup.samples as usize;
    let bins = setup.bins;
    let mut summary_mem =
        vec![0.0; PosteriorSummary::required_len(s, a, bins, problem.reward_len())];
    let mut summary = ok!(PosteriorSummary::new_checked(
        s,
        a,
        bins,
        problem.reward_len(),
        &mut summary_mem
    ));
    let (mut thetas, mut weights) = (vec![0.0; 2 * n * p], vec![0.0; 2 * n]);
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let (mut m1, mut m2) = (WsMemory::new(s, a), WsMemory::new(s, a));
    let (mut current, mut proposal) = (m1.view(), m2.view());
    let mut sink = SampleSink::new(&mut summary)
        .with_thetas(&mut thetas)
        .with_log_weights(&mut weights);
    let (mut theta, mut proposal_theta) = (start.to_vec(), vec![0.0; p]);
    {
        let mut walk = ok!(PolicyWalk::new_checked(
            posterior,
            setup.walk.step,
            &mut current,
            &mut proposal,
            &mut theta,
            &mut proposal_theta,
        ));
        let report = ok!(walk.sample(&mut rng, setup.walk, n, &mut sink, &mut ()));
        assert!(report.accepted <= report.steps && report.off_box <= report.steps);
        assert!(
            posterior.prior().contains(walk.theta()),
            "the chain left the box"
        );
        assert!((0.0..=1.0).contains(&report.acceptance()));
    }
    let mut point = vec![0.0; p];
    let mut local = ok!(LocalSampler::new_checked(
        posterior,
        start,
        setup.local,
        &current,
        &mut proposal,
        &mut point,
    ));
    let report = ok!(local.run(&mut rng, n, &mut sink));
    assert!(report.off_box <= report.samples);
    if setup.local.off_box == OffBox::Clamp {
        assert!(posterior.prior().contains(local.point()) || n == 0);
    }
    assert_eq!(sink.recorded(), 2 * n);
    summary_checks(sink.summary(), bins);
}

/// What a summary with weight promises: entropies in `[0, ln K]`, a mean policy whose rows
/// sum to one, variances in `[0, 1/4]`.
fn summary_checks(summary: &PosteriorSummary<'_>, bins: usize) {
    let (s, a) = (summary.num_states(), summary.num_actions());
    let mut h = vec![0.0; s];
    if summary.mean_entropy(&mut h).is_err() {
        return;
    }
    let cap = (bins as f32).ln() + 1e-4;
    assert!(
        h.iter().all(|&v| (0.0..=cap).contains(&v)),
        "entropy {h:?} outside [0, ln {bins}]"
    );
    let mut mean = vec![0.0; s * a];
    summary.mean_policy(&mut mean).expect("weight");
    for row in mean.chunks(a) {
        let sum: f32 = row.iter().sum();
        assert!((sum - 1.0).abs() < 1e-3, "mean policy row {row:?}");
    }
    let mut var = vec![0.0; s * a];
    summary.policy_variance(&mut var).expect("weight");
    assert!(
        var.iter().all(|&v| (0.0..=0.2501).contains(&v)),
        "variance {var:?}"
    );
}

fn estimate<M: RewardModel + Copy>(
    posterior: Target<'_, M>,
    start: &[f32],
    setup: &Setup,
    input: &Input,
) {
    let a = posterior.likelihood().num_actions();
    let mut memory = StepMemory::new(posterior.likelihood(), setup, start, true);
    let mut buffers = ok!(memory.buffers());
    let inference = inference(setup, input.walk);
    let sampling = if input.map_only {
        Sampling::MapOnly
    } else {
        Sampling::Full
    };
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(input.seed);
    let e = ok!(posterior::estimate(
        posterior,
        &inference,
        sampling,
        &mut buffers,
        &mut rng,
        &mut ()
    ));
    assert!(
        posterior.prior().contains(buffers.theta),
        "estimate left the box"
    );
    assert!((0.0..=1.0).contains(&e.acceptance()));
    summary_checks(&buffers.summary, setup.bins);
    if !input.walk {
        assert!(buffers.map_policy.iter().all(|&x| (x as usize) < a));
    }
}

fn inference(setup: &Setup, walk: bool) -> Inference {
    if walk {
        Inference::PolicyWalk {
            walk: setup.walk,
            samples: setup.samples,
        }
    } else {
        Inference::Local {
            map: setup.map,
            local: setup.local,
            samples: setup.samples,
        }
    }
}

fn learner<M: RewardModel + Copy>(
    problem: &TabularLikelihood<'_, M>,
    prior: &BoxPrior<'_>,
    start: &[f32],
    setup: &Setup,
    input: &Input,
    pairs: &[Pair],
) {
    match input.criterion {
        CriterionChoice::Entropy => ask_tell(problem, prior, Entropy, start, setup, input, pairs),
        CriterionChoice::Random => ask_tell(problem, prior, Random, start, setup, input, pairs),
        CriterionChoice::StrategyEntropy => ask_tell(
            problem,
            prior,
            Strategy::Entropy,
            start,
            setup,
            input,
            pairs,
        ),
        CriterionChoice::StrategyRandom => {
            ask_tell(problem, prior, Strategy::Random, start, setup, input, pairs)
        }
    }
}

fn ask_tell<M: RewardModel + Copy, C: Criterion>(
    problem: &TabularLikelihood<'_, M>,
    prior: &BoxPrior<'_>,
    criterion: C,
    start: &[f32],
    setup: &Setup,
    input: &Input,
    pairs: &[Pair],
) {
    let (s, a) = (problem.num_states(), problem.num_actions());
    // The expert: greedy (or Boltzmann) in the reward at the start.
    let mut target_mem = WsMemory::new(s, a);
    let mut target = target_mem.view();
    ok!(problem.solve(start, &mut target));
    let expert_policy = target.policy().to_vec();
    let expert_q = target.q().to_vec();

    let mut memory = StepMemory::new(problem, setup, start, false);
    let (mut mean, mut entropy, mut scores) = (vec![0.0; s * a], vec![0.0; s], vec![0.0; s]);
    let mut queries = vec![0; setup.queries.min(s + 1)];
    let mut store = heapless::Vec::<Pair, 64>::new();
    for &pair in pairs {
        let _ = store.push(pair);
    }
    let buffers = ActiveBuffers {
        posterior: ok!(memory.buffers()),
        mean_policy: &mut mean,
        entropy: &mut entropy,
        scores: &mut scores,
        queries: &mut queries,
        demonstration: store.as_mut_view(),
    };
    let mut learner = ok!(ActiveLearner::new_checked(
        problem,
        prior,
        criterion,
        inference(setup, input.walk),
        buffers,
    ));
    let mut noisy = ok!(BoltzmannExpert::new_checked(
        &expert_q,
        a,
        setup.eta,
        Xoshiro256PlusPlus::seed_from_u64(input.seed ^ 1)
    ));
    rounds(
        &mut learner,
        &mut PolicyExpert::new(&expert_policy),
        &mut noisy,
        setup,
        input.seed,
    );
    // Out-of-range answers are typed errors.
    assert!(learner.tell(s as StateId, 0).is_err());
    assert!(learner.tell(0, a as u8).is_err());
}

/// The learner's rounds: ask and tell (the first with `expert`'s answers, then `noisy`'s),
/// or a whole step, in turn; each iteration's queries, policy, `theta` and entropies kept
/// in range.
fn rounds<L, C>(
    learner: &mut ActiveLearner<'_, L, &BoxPrior<'_>, C, WorkspaceMut<'_>>,
    expert: &mut PolicyExpert<'_>,
    noisy: &mut impl Expert<Error = Error>,
    setup: &Setup,
    seed: u64,
) where
    L: for<'w> active_irl_core::LikelihoodGradient<WorkspaceMut<'w>>,
    C: Criterion,
{
    let (s, a) = (
        learner.likelihood().num_states(),
        learner.likelihood().num_actions(),
    );
    let prior = *learner.prior();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    for round in 0..setup.rounds {
        if round % 2 == 0 {
            let asked = ok!(learner.ask(&mut rng)).to_vec();
            check_queries(&asked, s);
            for &x in &asked {
                let b = if round == 0 {
                    expert.answer(x).expect("a state")
                } else {
                    noisy.answer(x).expect("a state")
                };
                assert!((b as usize) < a);
                ok!(learner.tell(x, b));
            }
        } else {
            ok!(learner
                .step(&mut *expert, &mut rng, &mut ())
                .map_err(|e| match e {
                    active_irl_core::active::StepError::Learner(e) => e,
                    active_irl_core::active::StepError::Expert(e) => e,
                }));
            check_queries(learner.queries(), s);
        }
        let it = learner.last_iteration().expect("an iteration");
        assert!(it.learned_policy.iter().all(|&x| (x as usize) < a));
        assert!(prior.contains(it.theta), "the learner's theta left the box");
        let cap = (setup.bins as f32).ln() + 1e-4;
        assert!(
            it.entropy.iter().all(|&h| (0.0..=cap).contains(&h)),
            "{:?}",
            it.entropy
        );
    }
}

fn check_queries(queries: &[StateId], s: usize) {
    for (i, &x) in queries.iter().enumerate() {
        assert!((x as usize) < s, "query {x} is not a state");
        assert!(
            !queries[..i].contains(&x),
            "query {x} asked twice: {queries:?}"
        );
    }
}
