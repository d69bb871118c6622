//! The trials of `experiment compare`: each trial's target and initial demonstration, its
//! expert, and one run of the learner ([`crate::learner::Learner`]) per criterion.

use active_irl_core::StateId;
use active_irl_core::active::{BoltzmannExpert, Expert, PolicyExpert};
use active_irl_core::{Mdp, Pair, Prior, Reward, RewardKind, random};
use rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::args::{ExpertChoice, TargetReward};
use super::settings::Settings;
use super::world::World;
use crate::criteria::CriterionChoice;
use crate::errors::{CliError, Context};
use crate::experiments::common::{progress, random_queries, trial_seed};
use crate::io::MdpFile;
use crate::learner::{Algorithm, Learner, LearnerError, LearnerSettings};
use crate::metrics::ValueDifference;
use crate::rewards::{smooth_reward, uniform_reward};
use crate::sampling::radius_of;
use crate::solving::OptimalSolution;

/// One criterion's run on one trial: the policy error and the EVD at each size, the solves.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub(super) struct CriterionRun {
    pub(super) errors: Vec<f64>,
    pub(super) evd: Vec<f64>,
    pub(super) solves: u64,
    /// The learned policy at the largest size (its EVD is the last of `evd`).
    #[serde(default)]
    pub(super) policy: Vec<u8>,
}

/// One trial: a run per criterion, in the settings' order.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub(super) struct TrialRecord {
    pub(super) trial: u64,
    pub(super) runs: Vec<CriterionRun>,
}

/// The trial's target reward (its kind and values) and initial states: on a grid, a reward
/// drawn from the trial's seed; on an MDP file, the one target of every trial.
fn target(st: &Settings, world: &World, trial: u64) -> (RewardKind, Vec<f32>, Vec<StateId>) {
    let s = st.states;
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(trial_seed(st.seed, trial, 0));
    let (kind, reward) = match (world, st.reward, st.size) {
        (World::File(f), _, _) => (f.kind, f.reward.clone()),
        (World::Typed(t), _, _) => (RewardKind::State, t.target(&mut rng)),
        (World::Grid(_), Some(TargetReward::Smooth), Some(n)) => {
            (RewardKind::State, smooth_reward(n, n, &mut rng))
        }
        (World::Grid(_), Some(TargetReward::Goal), _) => {
            let goal = random::below(&mut rng, s as u32) as usize;
            let r = (0..s).map(|x| if x == goal { 1.0 } else { 0.0 }).collect();
            (RewardKind::State, r)
        }
        (World::Grid(_), _, _) => (RewardKind::State, uniform_reward(s, &mut rng)),
    };
    let states = random_queries(s, st.initial, &mut rng);
    (kind, reward, states)
}

/// The simulated expert of a trial.
enum TrialExpert<'q> {
    Boltzmann(BoltzmannExpert<'q, Xoshiro256PlusPlus>),
    Greedy(PolicyExpert<'q>),
}

impl Expert for TrialExpert<'_> {
    type Error = active_irl_core::Error;
    fn answer(&mut self, state: StateId) -> Result<u8, Self::Error> {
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
        actions: usize,
        trial: u64,
    ) -> Result<Self, active_irl_core::Error> {
        Ok(match st.expert {
            ExpertChoice::Boltzmann => TrialExpert::Boltzmann(BoltzmannExpert::new_checked(
                &optimal.q,
                actions,
                st.expert_eta,
                Xoshiro256PlusPlus::seed_from_u64(trial_seed(st.seed, trial, 2)),
            )?),
            ExpertChoice::Greedy => TrialExpert::Greedy(PolicyExpert::new(&optimal.policy)),
        })
    }
}

/// One criterion's learner on one trial: the world, the criterion and the name its errors
/// carry.
struct Learning<'a> {
    st: &'a Settings,
    file: &'a MdpFile,
    criterion: CriterionChoice,
    what: &'a str,
}

impl Learning<'_> {
    /// The learner's settings: Algorithm 2 (the projected MAP and the local sampler) with
    /// the criterion on the settings' model and box, every random draw seeded with `seed`.
    fn settings(&self, seed: u64) -> LearnerSettings {
        let st = self.st;
        let (model, bounds) = st.model();
        LearnerSettings {
            algorithm: Algorithm::Local,
            eta: st.eta,
            bounds,
            model,
            prior: st.prior.clone(),
            criterion: self.criterion,
            alpha: st.alpha,
            samples: st.samples as u32,
            radius: Some(radius_of(st.proposal, st.spread, st.num_params())),
            proposal: st.proposal,
            bins: st.bins,
            queries: st.queries_per_iter,
            horizon: st.horizon,
            seed,
            exclude_states: st.exclude_states.clone(),
            pac: st.pac.clone(),
            ..LearnerSettings::default()
        }
    }

    /// Runs the learner from the demonstration of `states` answered by `expert`, asked
    /// until the largest size, every random draw of the learner seeded with `seed`; `score`
    /// sees the learned policy at every size. Returns the MDP solves.
    fn learn(
        &self,
        states: &[StateId],
        expert: &mut TrialExpert<'_>,
        seed: u64,
        score: &mut dyn FnMut(&[u8]) -> Result<(), CliError>,
    ) -> Result<u64, CliError> {
        let (st, what) = (self.st, self.what);
        let within = |e: LearnerError| e.within(what);
        let demo = states
            .iter()
            .map(|&state| {
                Ok(Pair {
                    state,
                    action: expert.answer(state)?,
                })
            })
            .collect::<Result<Vec<Pair>, active_irl_core::Error>>()
            .context(what)?;
        let mut learner = Learner::builder(self.file.clone())
            .demo(demo)
            .settings(self.settings(seed))
            .build()
            .map_err(within)?;
        while learner.demonstration().len() + st.pairs_per_iter() <= st.max_pairs {
            learner.ask().map_err(within)?;
            // Each question in turn: the states asked, or each trajectory's states as the
            // environment moves.
            while let Some(state) = learner.next_question() {
                let action = expert.answer(state).context(what)?;
                learner.tell(state, action).map_err(within)?;
            }
            score(learner.policy())?;
        }
        // The policy at the final size.
        learner.estimate().map_err(within)?;
        score(learner.policy())?;
        Ok(learner.solves())
    }
}

/// One criterion on one trial.
fn criterion_run(
    st: &Settings,
    world: &World,
    (mdp, file): (Mdp<'_>, &MdpFile),
    trial: u64,
    criterion: CriterionChoice,
) -> Result<CriterionRun, CliError> {
    let what = format!("trial {trial}, {}", criterion.as_str());
    let (kind, reward, states) = target(st, world, trial);
    let true_reward = Reward::new_checked(&mdp, kind, &reward).context(&what)?;
    let optimal = OptimalSolution::solve(&mdp, true_reward).context(&what)?;
    let mut metric = ValueDifference::new(&mdp, true_reward, &optimal).context(&what)?;
    let mut expert = TrialExpert::new(st, &optimal, mdp.num_actions(), trial).context(&what)?;
    let learning = Learning {
        st,
        file,
        criterion,
        what: &what,
    };
    let (mut errors, mut evd, mut last) = (Vec::new(), Vec::new(), Vec::new());
    let mut score = |policy: &[u8]| -> Result<(), CliError> {
        last.clear();
        last.extend_from_slice(policy);
        errors.push(optimal.policy_error(policy).context(&what)? as f64);
        evd.push(metric.evd(&mdp, true_reward, policy).context(&what)?);
        Ok(())
    };
    let seed = trial_seed(st.seed, trial, 1);
    let solves = learning.learn(&states, &mut expert, seed, &mut score)?;
    Ok(CriterionRun {
        errors,
        evd,
        solves,
        policy: last,
    })
}

/// Runs the trials of `trials` (every criterion on each), in parallel.
pub(super) fn run_trials(
    st: &Settings,
    world: &World,
    trials: &[u64],
) -> Result<Vec<TrialRecord>, CliError> {
    let (mdp, file) = (world.mdp()?, world.file()?);
    let storage = world.prior_storage(&st.prior)?;
    let prior = storage.prior()?;
    prior.check_params(st.num_params()).context("--prior")?;
    let jobs: Vec<(u64, usize)> = trials
        .iter()
        .flat_map(|&t| (0..st.criteria.len()).map(move |c| (t, c)))
        .collect();
    let bar = progress(jobs.len() as u64, "compare trials");
    let runs: Vec<Result<CriterionRun, CliError>> = jobs
        .par_iter()
        .map(|&(t, c)| {
            let r = criterion_run(st, world, (mdp, &file), t, st.criteria[c]);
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
