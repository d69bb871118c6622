//! The groups of the learning layers: the MAP, both samplers and the posterior step over a
//! tabular problem, and the ask/tell learner (over the owned `LearnerStorage` or opaque
//! buffers) with each criterion and expert.

use active_irl_core::active::PolicyExpert;
use active_irl_core::active::{ActiveBuffers, ActiveLearner, BoltzmannExpert, DemoStore, Expert};
use active_irl_core::map::{MapBuffers, MapIterate};
use active_irl_core::posterior::{self, Inference, PosteriorBuffers, Sampling};
use active_irl_core::query::{Criterion, Entropy, Random, Strategy};
use active_irl_core::sampler::{LocalSampler, PolicyWalk, SampleSink};
use active_irl_core::sizing::LoopSizing;
use active_irl_core::summary::PosteriorSummary;
use active_irl_core::{
    BoxPrior, Demonstration, Error, Likelihood, LikelihoodGradient, LogPosterior, MapState, Pair,
    Prior, RewardModel, StateId, TabularLikelihood, WorkspaceMut,
};

use crate::groups::{
    A, BINS, N, P, PAIRS, S, SA, SUMMARY, WsMemory, keep, local_options, map_options, n, rng, sl,
    walk_options,
};

/// The posterior of a tabular problem under the box prior.
type Target<'a, M> = LogPosterior<'a, TabularLikelihood<'a, M>, BoxPrior<'a>>;

/// The plan of the learner's owned storage: the groups' MDP, a state-action reward, 4
/// queries, room for 32 pairs.
const PLAN: LoopSizing = LoopSizing {
    reward_len: SA,
    bins: BINS,
    queries: 4,
    ..LoopSizing::new(S, A, SA * 4, P, 32)
};

/// The MAP, both samplers and the posterior step over a tabular problem.
#[inline(never)]
pub(crate) fn inference<M: RewardModel>(
    problem: &TabularLikelihood<'_, M>,
    prior: &BoxPrior<'_>,
) -> Result<(), Error> {
    let mut pairs = [Pair::default(); 8];
    let demo = Demonstration::with_dims(n(S), n(A), sl(&mut pairs))?;
    let target = LogPosterior::new_checked(problem, prior, demo)?;
    keep((target.likelihood().eta(), target.prior().bounds(0)));
    keep(target.demonstration().len());
    let (mut m1, mut m2) = (WsMemory::new(), WsMemory::new());
    let (mut ws, mut spare) = (m1.view_with_rows()?, m2.view_with_rows()?);
    let (mut theta, mut grad, mut trial) = ([0f32; P], [0f32; P], [0f32; P]);
    keep(target.log_terms(sl(&mut theta), &ws));
    keep(map(
        target,
        &mut ws,
        &mut spare,
        [&mut theta, &mut grad, &mut trial],
    ));

    let mut summary_buf = [0f32; SUMMARY];
    let mut summary =
        PosteriorSummary::new_checked(n(S), n(A), n(BINS), n(SA), sl(&mut summary_buf))?;
    let (mut thetas, mut log_weights) = ([0f32; N * P], [0f32; N]);
    keep(samplers(
        target,
        &mut ws,
        &mut spare,
        &mut theta,
        SampleSink::new(&mut summary)
            .with_thetas(sl(&mut thetas))
            .with_log_weights(sl(&mut log_weights)),
    ));
    keep(walk_options().step.delta(prior, n(2)));

    // The posterior step, both algorithms.
    let mut map_pairs = [0f32; PAIRS];
    let mut proposal_theta = [0f32; P];
    let mut map_policy = [0u8; S];
    let mut buffers =
        PosteriorBuffers::new(ws, spare, sl(&mut theta), sl(&mut proposal_theta), summary)
            .with_map(sl(&mut grad), sl(&mut trial), sl(&mut map_pairs))
            .with_map_policy(sl(&mut map_policy))
            .with_thetas(sl(&mut thetas))
            .with_log_weights(sl(&mut log_weights));
    posterior_step(target, &mut buffers);
    Ok(())
}

/// The MAP's state machine, from `theta` (with `grad` and `trial`).
fn map<'w, M: RewardModel>(
    target: Target<'_, M>,
    ws: &mut WorkspaceMut<'w>,
    spare: &mut WorkspaceMut<'w>,
    [theta, grad, trial]: [&mut [f32; P]; 3],
) -> Result<(), Error> {
    let mut pairs_buf = [0f32; PAIRS];
    let mut map = MapState::new_checked(
        target,
        map_options(),
        MapBuffers {
            solution: ws,
            spare,
            theta: sl(theta),
            grad: sl(grad),
            trial: sl(trial),
            pairs: sl(&mut pairs_buf),
        },
    )?;
    keep(map.step());
    keep(map.run(&mut |it: &MapIterate| keep(it.log_posterior)));
    keep(map.iterate());
    keep((
        map.theta().len(),
        map.gradient().len(),
        map.log_likelihood(),
    ));
    keep((
        map.log_posterior(),
        map.is_swapped(),
        map.status(),
        map.solves(),
    ));
    keep((map.cost(), map.iterations(), map.scale()));
    keep(map.solution().num_states());
    keep(map.status().as_str());
    Ok(())
}

/// PolicyWalk and the local sampler, each into `sink`.
fn samplers<'w, M: RewardModel>(
    target: Target<'_, M>,
    ws: &mut WorkspaceMut<'w>,
    spare: &mut WorkspaceMut<'w>,
    theta: &mut [f32; P],
    mut sink: SampleSink<'_, '_>,
) -> Result<(), Error> {
    keep(sink.check_room(n(N), n(P)));
    let mut proposal_theta = [0f32; P];
    {
        let mut walk = PolicyWalk::new_checked(
            target,
            walk_options().step,
            &mut *ws,
            &mut *spare,
            sl(theta),
            sl(&mut proposal_theta),
        )?;
        keep(walk.step(&mut rng()));
        keep(walk.record(&mut sink));
        keep(walk.sample(&mut rng(), walk_options(), n(N), &mut sink, &mut ()));
        keep((
            walk.theta().len(),
            walk.log_likelihood(),
            walk.log_posterior(),
        ));
        keep((walk.report().acceptance(), walk.current().num_states()));
    }
    let mut point = [0f32; P];
    let mut local = LocalSampler::new_checked(
        target,
        sl(theta),
        local_options(),
        ws,
        spare,
        sl(&mut point),
    )?;
    keep(local.step(&mut rng()));
    keep(local.run(&mut rng(), n(N), &mut sink));
    keep((
        local.point().len(),
        local.solution().num_states(),
        local.report(),
    ));
    keep((sink.recorded(), sink.summary().samples()));
    keep(sink.record(target.likelihood(), ws, sl(theta), n(-1.0)));
    Ok(())
}

/// The posterior step over `buffers`, with opaque or default settings.
fn posterior_step<M: RewardModel>(
    target: Target<'_, M>,
    buffers: &mut PosteriorBuffers<'_, WorkspaceMut<'_>>,
) {
    let sampling = if n(true) {
        Sampling::Full
    } else {
        Sampling::MapOnly
    };
    let inference = any_inference();
    keep(inference.samples());
    let e = posterior::estimate(target, &inference, sampling, buffers, &mut rng(), &mut ());
    keep(e.map(|e| e.acceptance()));
    keep(posterior::estimate_walk(
        target,
        walk_options(),
        n(N as u32),
        buffers,
        &mut rng(),
        &mut (),
    ));
}

/// Either algorithm, with opaque settings or the defaults.
fn any_inference() -> Inference {
    if n(true) {
        Inference::Local {
            map: map_options(),
            local: local_options(),
            samples: n(N as u32),
        }
    } else if n(true) {
        Inference::PolicyWalk {
            walk: walk_options(),
            samples: n(N as u32),
        }
    } else if n(true) {
        Inference::local(n(N as u32))
    } else {
        Inference::policy_walk(n(N as u32))
    }
}

/// The ask/tell learner with each criterion, and its step with each expert.
#[inline(never)]
pub(crate) fn learner<M: RewardModel>(
    problem: &TabularLikelihood<'_, M>,
    prior: &BoxPrior<'_>,
) -> Result<(), Error> {
    let mut policy = [0u8; S];
    let policy = sl(&mut policy);
    if n(true) {
        run_learner(problem, prior, Entropy, &mut PolicyExpert::new(policy))
    } else if n(true) {
        run_learner(problem, prior, Random, &mut PolicyExpert::new(policy))
    } else {
        let strategy = if n(true) {
            Strategy::Entropy
        } else {
            Strategy::Random
        };
        let mut q = [0f32; SA];
        let mut expert = BoltzmannExpert::new_checked(sl(&mut q), n(A), n(2.0), rng())?;
        run_learner(problem, prior, strategy, &mut expert)
    }
}

/// The memory of a learner over opaque buffers.
struct OpaqueMemory {
    ws: WsMemory,
    spare: WsMemory,
    theta: [f32; P],
    grad: [f32; P],
    trial: [f32; P],
    map_pairs: [f32; PAIRS],
    proposal_theta: [f32; P],
    map_policy: [u8; S],
    summary: [f32; SUMMARY],
    mean: [f32; SA],
    entropy: [f32; S],
    scores: [f32; S],
    queries: [StateId; 4],
    demo: DemoStore<32>,
}

impl OpaqueMemory {
    fn new() -> Self {
        OpaqueMemory {
            ws: WsMemory::new(),
            spare: WsMemory::new(),
            theta: [0.0; P],
            grad: [0.0; P],
            trial: [0.0; P],
            map_pairs: [0.0; PAIRS],
            proposal_theta: [0.0; P],
            map_policy: [0; S],
            summary: [0.0; SUMMARY],
            mean: [0.0; SA],
            entropy: [0.0; S],
            scores: [0.0; S],
            queries: [0; 4],
            demo: DemoStore::new(),
        }
    }

    /// Lends every buffer, each opaque, with the demonstration's pairs pushed.
    fn buffers(&mut self) -> Result<ActiveBuffers<'_, WorkspaceMut<'_>>, Error> {
        for _ in 0..n(4) {
            let _ = self.demo.push(Pair {
                state: n(1),
                action: n(0),
            });
        }
        let (ws, spare) = (self.ws.view()?, self.spare.view()?);
        let summary =
            PosteriorSummary::new_checked(n(S), n(A), n(BINS), n(SA), sl(&mut self.summary))?;
        let posterior = PosteriorBuffers::new(
            ws,
            spare,
            sl(&mut self.theta),
            sl(&mut self.proposal_theta),
            summary,
        )
        .with_map(
            sl(&mut self.grad),
            sl(&mut self.trial),
            sl(&mut self.map_pairs),
        )
        .with_map_policy(sl(&mut self.map_policy));
        Ok(ActiveBuffers {
            posterior,
            mean_policy: sl(&mut self.mean),
            entropy: sl(&mut self.entropy),
            scores: sl(&mut self.scores),
            queries: sl(&mut self.queries),
            demonstration: self.demo.as_mut_view(),
        })
    }
}

/// A learner over the owned storage (lent against an opaque plan) or over opaque buffers,
/// asked, told and stepped.
fn run_learner<L, C, E>(
    likelihood: &L,
    prior: &BoxPrior<'_>,
    criterion: C,
    expert: &mut E,
) -> Result<(), Error>
where
    L: for<'w> LikelihoodGradient<WorkspaceMut<'w>>,
    C: Criterion,
    E: Expert,
{
    let mut excluded = [n(false); S];
    let mut storage = <active_irl_core::learner_storage!(PLAN)>::new();
    let mut opaque = OpaqueMemory::new();
    let buffers = if n(true) {
        let buffers = storage.lend(&n(PLAN))?;
        keep(buffers.demonstration.push(Pair {
            state: n(1),
            action: n(0),
        }));
        prior.jittered_start(&mut rng(), buffers.posterior.theta);
        buffers
    } else {
        opaque.buffers()?
    };
    let mut learner =
        ActiveLearner::new_checked(likelihood, prior, criterion, any_inference(), buffers)?;
    keep(learner.exclude(sl(&mut excluded)));
    let mut work = [n(0f32); 2 * S];
    keep(learner.query_trajectories(n(3), sl(&mut work)));
    keep(learner.horizon());
    exercise_learner(learner, expert);
    Ok(())
}

/// Every method of a learner.
fn exercise_learner<L, C, E>(
    mut learner: ActiveLearner<'_, &L, &BoxPrior<'_>, C, WorkspaceMut<'_>>,
    expert: &mut E,
) where
    L: for<'w> LikelihoodGradient<WorkspaceMut<'w>>,
    C: Criterion,
    E: Expert,
{
    let mut rng = rng();
    keep((learner.is_askable(n(1)), learner.left_out()));
    keep(learner.estimate(&mut rng));
    let asked = learner.ask(&mut rng).map(|q| q.first().copied());
    keep(asked);
    keep(learner.tell(n(3), n(1)));
    keep(learner.step(expert, &mut rng, &mut ()));
    keep(crate::asynch::step_async(&mut learner, expert, &mut rng));
    if let Some(it) = learner.last_iteration() {
        keep((it.iteration, it.entropy.len(), it.log_likelihood, it.solves));
    }
    keep((
        learner.iteration(),
        learner.total_solves(),
        learner.total_cost(),
    ));
    keep((learner.theta().len(), learner.learned_policy().len()));
    keep((learner.entropy().len(), learner.mean_policy().len()));
    keep((learner.queries().len(), learner.demonstration().len()));
    keep((learner.summary().samples(), learner.sample_thetas().len()));
    keep((learner.likelihood().num_params(), learner.prior().bounds(0)));
    keep(learner.solution().num_states());
}
