//! The resolved settings of `experiment compare`: every flag check and default, and what the
//! trials derive from them (the sizes, the world, the prior).

use std::collections::BTreeSet;
use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use super::args::{CompareArgs, DEFAULT_SPREAD, ExpertChoice, TargetReward, WorldChoice};
use crate::criteria::{CriterionChoice, check_alpha};
use crate::errors::CliError;
use crate::experiments::common::check_gamma;
use crate::experiments::common::{GridMdp, at_least, check_demo_sizes, unit_box_grid_prior};
use crate::flags::check_eta;
use crate::priors::{PriorSpec, PriorStorage};
use crate::sampling::ProposalChoice;

/// The resolved settings: everything the numbers depend on (written into every shard and
/// into `summary.json`; a merge checks that its shards agree on them).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub(super) struct Settings {
    pub(super) world: WorldChoice,
    pub(super) size: usize,
    pub(super) states: usize,
    pub(super) reward: TargetReward,
    pub(super) prior: PriorSpec,
    pub(super) criteria: Vec<CriterionChoice>,
    pub(super) alpha: f32,
    pub(super) trials: usize,
    pub(super) seed: u64,
    pub(super) slip: f32,
    pub(super) gamma: f32,
    pub(super) eta: f32,
    pub(super) expert: ExpertChoice,
    pub(super) expert_eta: f32,
    pub(super) initial: usize,
    pub(super) queries_per_iter: usize,
    pub(super) samples: usize,
    pub(super) max_pairs: usize,
    pub(super) bins: usize,
    pub(super) proposal: ProposalChoice,
    pub(super) spread: f32,
    pub(super) thresholds: Vec<f64>,
    pub(super) bootstrap: usize,
    /// `--exclude-states` (written only when given).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub(super) exclude_states: Vec<usize>,
}

impl Settings {
    /// Every flag check and default resolution of `experiment compare`.
    pub(super) fn resolve(a: &CompareArgs) -> Result<Self, CliError> {
        let s = a.size * a.size;
        let st = Settings {
            world: a.world,
            size: a.size,
            states: s,
            reward: a.reward,
            prior: a.prior.spec()?,
            criteria: a.criteria.clone(),
            alpha: check_alpha(a.criterion.alpha)?,
            trials: a.run.trials,
            seed: a.run.seed,
            slip: a.grid.slip,
            gamma: a.grid.gamma,
            eta: a.eta,
            expert: a.expert,
            expert_eta: a.expert_eta.unwrap_or(a.eta),
            initial: a.initial,
            queries_per_iter: a.queries_per_iter,
            samples: a.samples,
            max_pairs: a.max_pairs,
            bins: a.bins,
            proposal: a.proposal,
            spread: a.spread.unwrap_or(DEFAULT_SPREAD),
            thresholds: a.thresholds.clone(),
            bootstrap: a.bootstrap,
            exclude_states: a.criterion.exclude_states.clone(),
        };
        st.check()?;
        Ok(st)
    }

    /// The checks of the resolved flags, in the order their errors are reported.
    fn check(&self) -> Result<(), CliError> {
        let (st, s) = (self, self.states);
        at_least("--size", st.size, 2)?;
        at_least("--trials", st.trials, 1)?;
        at_least("--samples", st.samples, 1)?;
        at_least("--queries-per-iter", st.queries_per_iter, 1)?;
        at_least("--initial", st.initial, 1)?;
        at_least("--bins", st.bins, 1)?;
        if s > u16::MAX as usize {
            return Err(CliError::input("--size: at most 255"));
        }
        check_demo_sizes(s, st.queries_per_iter, st.initial, st.max_pairs)?;
        crate::criteria::experiment_mask(&st.exclude_states, s, st.queries_per_iter)?;
        let mut seen = BTreeSet::new();
        if let Some(c) = st.criteria.iter().find(|c| !seen.insert(c.as_str())) {
            return Err(CliError::input(format!(
                "--criteria: {} is named twice",
                c.as_str()
            )));
        }
        if let Some(t) = st.thresholds.iter().find(|t| !t.is_finite()) {
            return Err(CliError::input(format!(
                "--thresholds: {t} is not a number"
            )));
        }
        check_eta(st.eta)?;
        check_eta(st.expert_eta)
            .map_err(|_| CliError::input("--expert-eta: not a finite number >= 0"))?;
        if !(st.spread.is_finite() && st.spread > 0.0) {
            return Err(CliError::input(format!(
                "--spread: {} is not a positive number",
                st.spread
            )));
        }
        check_gamma(st.gamma)
    }

    /// The demonstration sizes at which the error is measured.
    pub(super) fn sizes(&self) -> Vec<usize> {
        let mut sizes = vec![self.initial];
        while sizes[sizes.len() - 1] + self.queries_per_iter <= self.max_pairs {
            sizes.push(sizes[sizes.len() - 1] + self.queries_per_iter);
        }
        sizes
    }

    /// The output folder when `--out` is not given.
    pub(super) fn default_out(&self) -> PathBuf {
        PathBuf::from(format!(
            "results/compare-{}-{}",
            self.reward.as_str(),
            self.prior.label()
        ))
    }

    /// The grid-world of every trial.
    pub(super) fn mdp(&self) -> Result<GridMdp, CliError> {
        GridMdp::new(self.size, self.slip, self.gamma)
    }

    /// The learner's prior on `[0, 1]^S`.
    pub(super) fn prior_storage(&self) -> Result<PriorStorage, CliError> {
        unit_box_grid_prior(&self.prior, self.size)
    }
}
