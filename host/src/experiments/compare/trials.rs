//! The trials of `experiment compare`: each trial's target and initial demonstration, its
//! expert, and one run of the core's active learner per criterion.

use active_irl_core::active::{
    ActiveLearner, BoltzmannExpert, DemoStore, Expert, Iteration, PolicyExpert, StepError,
};
use active_irl_core::posterior::Inference;
use active_irl_core::sampler::{LocalOptions, OffBox};
use active_irl_core::{
    MapOptions, Mdp, Pair, Prior, Reward, RewardKind, Tabular, TabularLikelihood, random,
};
use rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::args::{ExpertChoice, TargetReward};
use super::settings::Settings;
use crate::criteria::{CriterionChoice, CriterionScratch};
use crate::errors::{CliError, Context};
use crate::experiments::common::{progress, random_queries, trial_seed};
use crate::memory::{DEMO_CAPACITY, LearnerMemory};
use crate::metrics::ValueDifference;
use crate::priors::HostPrior;
use crate::rewards::{smooth_reward, uniform_reward};
use crate::sampling::radius_of;
use crate::solving::OptimalSolution;
use crate::starting_points::jittered_start;

/// One criterion's run on one trial: the policy error and the EVD at each size, the solves.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub(super) struct CriterionRun {
    pub(super) errors: Vec<f64>,
    pub(super) evd: Vec<f64>,
    pub(super) solves: u64,
}

/// One trial: a run per criterion, in the settings' order.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub(super) struct TrialRecord {
    pub(super) trial: u64,
    pub(super) runs: Vec<CriterionRun>,
}

/// The trial's target reward and initial states.
fn target(st: &Settings, trial: u64) -> (Vec<f32>, Vec<u16>) {
    let s = st.states;
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(trial_seed(st.seed, trial, 0));
    let reward = match st.reward {
        TargetReward::Smooth => smooth_reward(st.size, st.size, &mut rng),
        TargetReward::General => uniform_reward(s, &mut rng),
        TargetReward::Goal => {
            let goal = random::below(&mut rng, s as u32) as usize;
            (0..s).map(|x| if x == goal { 1.0 } else { 0.0 }).collect()
        }
    };
    let states = random_queries(s, st.initial, &mut rng);
    (reward, states)
}

/// The simulated expert of a trial.
enum TrialExpert<'q> {
    Boltzmann(BoltzmannExpert<'q, Xoshiro256PlusPlus>),
    Greedy(PolicyExpert<'q>),
}

impl Expert for TrialExpert<'_> {
    type Error = active_irl_core::Error;
    fn answer(&mut self, state: u16) -> Result<u8, Self::Error> {
        match self {
            TrialExpert::Boltzmann(e) => e.answer(state),
            TrialExpert::Greedy(e) => e.answer(state),
        }
    }
}

impl<'q> TrialExpert<'q> {
    /// The expert of the settings for the target's solution, drawing from the trial's expert
    /// seed.
    fn new(
        st: &Settings,
        optimal: &'q OptimalSolution,
        trial: u64,
    ) -> Result<Self, active_irl_core::Error> {
        Ok(match st.expert {
            ExpertChoice::Boltzmann => TrialExpert::Boltzmann(BoltzmannExpert::new_checked(
                &optimal.q,
                4,
                st.expert_eta,
                Xoshiro256PlusPlus::seed_from_u64(trial_seed(st.seed, trial, 2)),
            )?),
            ExpertChoice::Greedy => TrialExpert::Greedy(PolicyExpert::new(&optimal.policy)),
        })
    }
}

/// The learner's inference: the projected MAP and the local sampler of the settings.
fn inference(st: &Settings) -> Inference {
    Inference::Local {
        map: MapOptions::DEFAULT,
        local: LocalOptions {
            radius: radius_of(st.proposal, st.spread, st.states),
            proposal: st.proposal.core(),
            off_box: OffBox::Clamp,
        },
        samples: st.samples as u32,
    }
}

/// One criterion's learner on one trial: the world, the prior, the criterion and the name
/// its errors carry.
struct Learning<'a, 'p> {
    st: &'a Settings,
    mdp: Mdp<'a>,
    prior: HostPrior<'p>,
    criterion: CriterionChoice,
    what: &'a str,
}

impl Learning<'_, '_> {
    /// Runs the core's active learner from the demonstration of `states` answered by
    /// `expert`, stepped until the largest size; `score` sees the learned policy at every
    /// size. Returns the MDP solves.
    fn learn(
        &self,
        states: &[u16],
        expert: &mut TrialExpert<'_>,
        rng: &mut Xoshiro256PlusPlus,
        score: &mut dyn FnMut(&[u8]) -> Result<(), CliError>,
    ) -> Result<u64, CliError> {
        let (st, s, what) = (self.st, self.st.states, self.what);
        let mut demo = DemoStore::<DEMO_CAPACITY>::new();
        for &x in states {
            let action = expert.answer(x).context(what)?;
            let _ = demo.push(Pair { state: x, action });
        }
        let start = jittered_start(&self.prior, s, rng);
        let mut memory = LearnerMemory::new(s, 4, s, st.bins, s, st.queries_per_iter);
        if self.criterion.needs_losses() {
            memory = memory.keep_losses(st.samples);
        }
        let mut scratch = CriterionScratch::new(self.criterion, st.samples);
        let excluded = crate::criteria::exclusion_mask(&st.exclude_states, s)?;
        let strategy = scratch.strategy(self.criterion, st.alpha)?;
        let buffers = memory.buffers(&start, demo.as_mut_view()).context(what)?;
        let model = Tabular::new(RewardKind::State, s, 4);
        let problem = TabularLikelihood::new_checked(self.mdp, model, st.eta).context(what)?;
        let mut learner =
            ActiveLearner::new_checked(problem, self.prior, strategy, inference(st), buffers)
                .context(what)?;
        learner.exclude(&excluded).context(what)?;
        let mut policy = vec![0u8; s];
        while learner.demonstration().len() + st.queries_per_iter <= st.max_pairs {
            learner
                .step(expert, rng, &mut |it: &Iteration<'_>| {
                    policy.copy_from_slice(it.learned_policy);
                })
                .map_err(|e| match e {
                    StepError::Learner(e) | StepError::Expert(e) => e,
                })
                .context(what)?;
            score(&policy)?;
        }
        // The policy at the final size.
        let last = learner.estimate(rng).context(what)?;
        score(learner.learned_policy())?;
        Ok(learner.total_solves() + last.cost.solves as u64)
    }
}

/// One criterion on one trial.
fn criterion_run(
    st: &Settings,
    mdp: Mdp<'_>,
    prior: HostPrior<'_>,
    trial: u64,
    criterion: CriterionChoice,
) -> Result<CriterionRun, CliError> {
    let what = format!("trial {trial}, {}", criterion.as_str());
    let (reward, states) = target(st, trial);
    let true_reward = Reward::state(&mdp, &reward).context(&what)?;
    let optimal = OptimalSolution::solve(&mdp, true_reward).context(&what)?;
    let mut metric = ValueDifference::new(&mdp, true_reward, &optimal).context(&what)?;
    let mut expert = TrialExpert::new(st, &optimal, trial).context(&what)?;
    let learning = Learning {
        st,
        mdp,
        prior,
        criterion,
        what: &what,
    };
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(trial_seed(st.seed, trial, 1));
    let (mut errors, mut evd) = (Vec::new(), Vec::new());
    let mut score = |policy: &[u8]| -> Result<(), CliError> {
        errors.push(optimal.policy_error(policy).context(&what)? as f64);
        evd.push(metric.evd(&mdp, true_reward, policy).context(&what)?);
        Ok(())
    };
    let solves = learning.learn(&states, &mut expert, &mut rng, &mut score)?;
    Ok(CriterionRun {
        errors,
        evd,
        solves,
    })
}

/// Runs the trials of `trials` (every criterion on each), in parallel.
pub(super) fn run_trials(st: &Settings, trials: &[u64]) -> Result<Vec<TrialRecord>, CliError> {
    let grid = st.mdp()?;
    let mdp = grid.mdp()?;
    let storage = st.prior_storage()?;
    let prior = storage.prior()?;
    prior.check_params(st.states).context("--prior")?;
    let jobs: Vec<(u64, usize)> = trials
        .iter()
        .flat_map(|&t| (0..st.criteria.len()).map(move |c| (t, c)))
        .collect();
    let bar = progress(jobs.len() as u64, "compare trials");
    let runs: Vec<Result<CriterionRun, CliError>> = jobs
        .par_iter()
        .map(|&(t, c)| {
            let r = criterion_run(st, mdp, prior, t, st.criteria[c]);
            bar.inc(1);
            r
        })
        .collect();
    bar.finish_and_clear();
    let mut records: Vec<TrialRecord> = trials
        .iter()
        .map(|&trial| TrialRecord {
            trial,
            runs: Vec::new(),
        })
        .collect();
    for ((t, _), run) in jobs.iter().zip(runs) {
        let run = run?;
        if let Some(r) = records.iter_mut().find(|r| r.trial == *t) {
            r.runs.push(run);
        }
    }
    Ok(records)
}
