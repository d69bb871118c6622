//! The query criteria on the command line (`active --strategy`, `experiment compare
//! --criteria`): [`CriterionChoice`] names the core's criteria (`entropy`,
//! `information-gain`, `var`, `variance`, `random`, `fresh`), [`CriterionArgs`] holds their
//! parameter (`--alpha` of the value at risk), and [`CriterionScratch`] owns the memory a
//! criterion needs and builds the core's run-time [`Strategy`].

use active_irl_core::query::{Strategy, ValueAtRisk};
use clap::ValueEnum;
use serde::{Deserialize, Serialize};

use crate::errors::{CliError, Context};

/// The value at risk's quantile when `--alpha` is not given (ActiveVaR's).
pub const DEFAULT_ALPHA: f32 = 0.95;

/// A query criterion.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, ValueEnum, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CriterionChoice {
    /// The paper's: the largest binned policy entropy `Hbar(x)` (eq. 11).
    Entropy,
    /// BALD: the mutual information between the expert's answer at `x` and the reward.
    InformationGain,
    /// ActiveVaR: the largest `alpha`-quantile of the value lost by the learner's action.
    Var,
    /// The largest posterior variance of the policy at `x`, summed over the actions.
    Variance,
    /// Uniformly random states (the baseline).
    Random,
    /// Uniformly random among the states not yet demonstrated.
    Fresh,
}

impl CriterionChoice {
    /// Every criterion, in the order of the tables.
    pub const ALL: [CriterionChoice; 6] = [
        CriterionChoice::Entropy,
        CriterionChoice::InformationGain,
        CriterionChoice::Var,
        CriterionChoice::Variance,
        CriterionChoice::Random,
        CriterionChoice::Fresh,
    ];

    /// The name on the command line and in the output files.
    pub fn as_str(self) -> &'static str {
        match self {
            CriterionChoice::Entropy => "entropy",
            CriterionChoice::InformationGain => "information-gain",
            CriterionChoice::Var => "var",
            CriterionChoice::Variance => "variance",
            CriterionChoice::Random => "random",
            CriterionChoice::Fresh => "fresh",
        }
    }

    /// Whether the learner must keep each sample's log weight and value losses for it (the
    /// value at risk).
    pub fn needs_losses(self) -> bool {
        self == CriterionChoice::Var
    }
}

/// The criteria's parameters.
#[derive(clap::Args, Debug, Clone)]
pub struct CriterionArgs {
    /// The value at risk's quantile `alpha` in `(0, 1]` (`--strategy var`).
    #[arg(value_parser = crate::flags::f32_flag, long, default_value_t = DEFAULT_ALPHA, allow_hyphen_values = true)]
    pub alpha: f32,
}

impl Default for CriterionArgs {
    fn default() -> Self {
        CriterionArgs {
            alpha: DEFAULT_ALPHA,
        }
    }
}

/// Checks `alpha` in `(0, 1]`.
pub fn check_alpha(alpha: f32) -> Result<f32, CliError> {
    if alpha > 0.0 && alpha <= 1.0 {
        Ok(alpha)
    } else {
        Err(CliError::input(format!(
            "--alpha: {alpha} is not in (0, 1]"
        )))
    }
}

/// The memory of a criterion: the value at risk's `N` pairs of scratch.
#[derive(Clone, Debug, Default)]
pub struct CriterionScratch {
    pairs: Vec<(f32, f32)>,
}

impl CriterionScratch {
    /// Scratch for `choice` with `samples` posterior samples.
    pub fn new(choice: CriterionChoice, samples: usize) -> Self {
        CriterionScratch {
            pairs: if choice.needs_losses() {
                vec![(0.0, 0.0); samples]
            } else {
                Vec::new()
            },
        }
    }

    /// The core's strategy for `choice`, borrowing this scratch.
    pub fn strategy(
        &mut self,
        choice: CriterionChoice,
        alpha: f32,
    ) -> Result<Strategy<'_>, CliError> {
        Ok(match choice {
            CriterionChoice::Entropy => Strategy::Entropy,
            CriterionChoice::InformationGain => Strategy::InformationGain,
            CriterionChoice::Var => Strategy::ValueAtRisk(
                ValueAtRisk::new_checked(check_alpha(alpha)?, &mut self.pairs)
                    .context("--alpha")?,
            ),
            CriterionChoice::Variance => Strategy::Variance,
            CriterionChoice::Random => Strategy::Random,
            CriterionChoice::Fresh => Strategy::Fresh,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_match_the_core_and_clap() {
        for c in CriterionChoice::ALL {
            let mut scratch = CriterionScratch::new(c, 4);
            assert_eq!(scratch.strategy(c, 0.95).unwrap().as_str(), c.as_str());
            let parsed = CriterionChoice::from_str(c.as_str(), false).unwrap();
            assert_eq!(parsed, c);
        }
        assert!(check_alpha(0.0).is_err());
        assert!(check_alpha(1.0).is_ok());
    }
}
