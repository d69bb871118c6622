//! The query criteria on the command line (`active --strategy`, `experiment compare
//! --criteria`): [`CriterionChoice`] names the core's criteria (`entropy`,
//! `information-gain`, `var`, `variance`, `random`, `fresh`), [`CriterionArgs`] holds their
//! parameter (`--alpha` of the value at risk), and [`CriterionScratch`] owns the memory a
//! criterion needs and builds the core's run-time [`Strategy`].

use active_irl_core::StateId;
use active_irl_core::query::{ActionGap, PacEig, Strategy, ValueAtRisk};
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
    /// ActiveVaR: the largest `alpha`-quantile over the posterior of the value the learner's
    /// policy loses from the state on (`V* - V^pi`, its expected value difference).
    Var,
    /// The largest `alpha`-quantile of the value lost by the learner's action at the state
    /// alone (`V*(x) - Q*(x, pi(x))`, the one-step form of `var`).
    ActionGap,
    /// PAC-EIG: the mutual information between the expert's answer and whether the
    /// learner's policy is `epsilon`-optimal (its regret from the start states at most
    /// `--epsilon`).
    PacEig,
    /// The largest posterior variance of the policy at `x`, summed over the actions.
    Variance,
    /// Uniformly random states (the baseline).
    Random,
    /// Uniformly random among the states not yet demonstrated.
    Fresh,
}

impl CriterionChoice {
    /// Every criterion, in the order of the tables.
    pub const ALL: [CriterionChoice; 8] = [
        CriterionChoice::Entropy,
        CriterionChoice::InformationGain,
        CriterionChoice::Var,
        CriterionChoice::ActionGap,
        CriterionChoice::PacEig,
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
            CriterionChoice::ActionGap => "action-gap",
            CriterionChoice::PacEig => "pac-eig",
            CriterionChoice::Variance => "variance",
            CriterionChoice::Random => "random",
            CriterionChoice::Fresh => "fresh",
        }
    }

    /// Whether the learner must keep each sample's log weight and value losses for it (the
    /// value at risk, the action gap, PAC-EIG).
    pub fn needs_losses(self) -> bool {
        matches!(
            self,
            CriterionChoice::Var | CriterionChoice::ActionGap | CriterionChoice::PacEig
        )
    }

    /// Whether the learner must keep each sample's Boltzmann policy for it (PAC-EIG).
    pub fn needs_policies(self) -> bool {
        self == CriterionChoice::PacEig
    }
}

/// The criteria's parameters.
#[derive(clap::Args, Debug, Clone)]
pub struct CriterionArgs {
    /// The value at risk's quantile `alpha` in `(0, 1]` (`--strategy var` and `action-gap`).
    #[arg(value_parser = crate::flags::f32_flag, long, default_value_t = DEFAULT_ALPHA, allow_hyphen_values = true)]
    pub alpha: f32,
    /// States never to ask (state indices, comma-separated), besides the states where no
    /// answer can inform (all actions alike), which are never asked.
    #[arg(long, value_name = "LIST", value_delimiter = ',')]
    pub exclude_states: Vec<usize>,
    /// PAC-EIG's regret threshold `epsilon >= 0`, in the units of the values
    /// (`--strategy pac-eig`).
    #[arg(value_parser = crate::flags::f32_flag, long, default_value_t = DEFAULT_EPSILON, allow_hyphen_values = true)]
    pub epsilon: f32,
    /// PAC-EIG's start states (indices, comma-separated): the regret is the mean over them
    /// of the value the learner's policy loses (default: every state).
    #[arg(long, value_name = "LIST", value_delimiter = ',')]
    pub start_states: Vec<usize>,
    /// What a query asks for: the action at one state, or a trajectory of `--horizon` pairs
    /// from a start state, the environment moving by the MDP's transitions.
    #[arg(long, value_enum, default_value_t = QueryShape::State)]
    pub query: QueryShape,
    /// The pairs of a trajectory query (`--query trajectory`; default 5).
    #[arg(long, allow_hyphen_values = true)]
    pub horizon: Option<i64>,
}

/// What a query asks for (`--query`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum QueryShape {
    /// The expert's action at one state.
    State,
    /// A trajectory: the expert acts `--horizon` times from a start state.
    Trajectory,
}

/// The longest trajectory a query asks for (`--horizon`).
pub const MAX_HORIZON: usize = 1000;

/// The horizon of `--query trajectory` when `--horizon` is not given.
pub const DEFAULT_HORIZON: usize = 5;

impl Default for CriterionArgs {
    fn default() -> Self {
        CriterionArgs {
            alpha: DEFAULT_ALPHA,
            exclude_states: Vec::new(),
            epsilon: DEFAULT_EPSILON,
            start_states: Vec::new(),
            query: QueryShape::State,
            horizon: None,
        }
    }
}

impl CriterionArgs {
    /// The pairs of each query: 1 for `--query state`, `--horizon` (default
    /// [`DEFAULT_HORIZON`]) for `--query trajectory`.
    pub fn horizon(&self) -> Result<usize, CliError> {
        match (self.query, self.horizon) {
            (QueryShape::State, None) => Ok(1),
            (QueryShape::State, Some(_)) => Err(CliError::input(
                "--horizon: only with --query trajectory; add --query trajectory, or drop --horizon",
            )),
            (QueryShape::Trajectory, None) => Ok(DEFAULT_HORIZON),
            (QueryShape::Trajectory, Some(h)) => {
                let max = MAX_HORIZON;
                usize::try_from(h)
                    .ok()
                    .filter(|h| (1..=max).contains(h))
                    .ok_or_else(|| CliError::input(format!("--horizon: {h} is outside 1 to {max}")))
            }
        }
    }

    /// PAC-EIG's settings, as given.
    pub fn pac(&self) -> PacSettings {
        PacSettings {
            epsilon: self.epsilon,
            start_states: self.start_states.clone(),
        }
    }
}

/// PAC-EIG's regret threshold when `--epsilon` is not given.
pub const DEFAULT_EPSILON: f32 = 0.1;

/// PAC-EIG's settings: the regret threshold and the start states (empty: every state).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PacSettings {
    /// `epsilon >= 0`.
    pub epsilon: f32,
    /// The start states of `d0`.
    pub start_states: Vec<usize>,
}

impl Default for PacSettings {
    fn default() -> Self {
        PacSettings {
            epsilon: DEFAULT_EPSILON,
            start_states: Vec::new(),
        }
    }
}

impl PacSettings {
    /// Checks `epsilon` (finite, `>= 0`) and the start states against `S`.
    pub fn check(&self, num_states: usize) -> Result<(), CliError> {
        if !(self.epsilon.is_finite() && self.epsilon >= 0.0) {
            return Err(CliError::input(format!(
                "--epsilon: {} is not a finite number >= 0",
                self.epsilon
            )));
        }
        if let Some(x) = self.start_states.iter().find(|&&x| x >= num_states) {
            return Err(CliError::input(format!(
                "--start-states: state {x} is not a state of the MDP (0..{num_states})"
            )));
        }
        Ok(())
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

/// The `--exclude-states` flags of an MDP of `num_states` states (empty when none is
/// excluded); a state out of range is refused.
pub fn exclusion_mask(states: &[usize], num_states: usize) -> Result<Vec<bool>, CliError> {
    if states.is_empty() {
        return Ok(Vec::new());
    }
    let mut mask = vec![false; num_states];
    for &x in states {
        let Some(flag) = mask.get_mut(x) else {
            return Err(CliError::input(format!(
                "--exclude-states: state {x} is not a state of the MDP (0..{num_states})"
            )));
        };
        *flag = true;
    }
    Ok(mask)
}

/// [`exclusion_mask`], checked to leave at least `queries` states to ask in a world without
/// uninformative states (the experiments' grid worlds): each iteration then asks `queries`.
pub fn experiment_mask(
    states: &[usize],
    num_states: usize,
    queries: usize,
) -> Result<Vec<bool>, CliError> {
    let mask = exclusion_mask(states, num_states)?;
    let left = num_states - mask.iter().filter(|&&e| e).count();
    if left < queries {
        return Err(CliError::input(format!(
            "--exclude-states: leaves {left} states to ask, fewer than --queries-per-iter {queries}"
        )));
    }
    Ok(mask)
}

/// How many states the criteria never ask, and why: `uninformative` states (every action
/// alike: no answer can inform) and `excluded` ones (`--exclude-states`, not counted again
/// when uninformative).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct LeftOut {
    /// States where every action has the same transition row and reward.
    pub uninformative: usize,
    /// States excluded by `--exclude-states` (and not uninformative).
    pub excluded: usize,
}

impl LeftOut {
    /// The core's count.
    pub fn of(core: active_irl_core::active::LeftOut) -> Self {
        LeftOut {
            uninformative: core.uninformative,
            excluded: core.excluded,
        }
    }

    /// The states left out of `excluded` (the [`exclusion_mask`]) under a likelihood.
    pub fn count<W, L>(likelihood: &L, excluded: &[bool]) -> Self
    where
        L: active_irl_core::likelihood::Likelihood<W>,
    {
        let s = likelihood.num_states();
        let uninformative =
            |x| likelihood.num_uninformative_states() > 0 && likelihood.uninformative_state(x);
        LeftOut {
            uninformative: (0..s).filter(|&x| uninformative(x)).count(),
            excluded: (0..s)
                .filter(|&x| excluded.get(x) == Some(&true) && !uninformative(x))
                .count(),
        }
    }

    /// The text line, `left out: 4 states (every action alike: 4; excluded: 0)`, or
    /// nothing when no state is left out.
    pub fn line(&self) -> String {
        if self.uninformative + self.excluded == 0 {
            return String::new();
        }
        format!(
            "left out: {} states (every action alike, no answer can inform: {}; excluded: {})\n",
            self.uninformative + self.excluded,
            self.uninformative,
            self.excluded
        )
    }
}

/// The memory of a criterion: the value at risk's (and PAC-EIG's) `N` pairs of scratch, and
/// PAC-EIG's settings.
#[derive(Clone, Debug, Default)]
pub struct CriterionScratch {
    pairs: Vec<(f32, f32)>,
    epsilon: f32,
    start_states: Vec<StateId>,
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
            epsilon: DEFAULT_EPSILON,
            start_states: Vec::new(),
        }
    }

    /// PAC-EIG's settings (checked against `S` by [`PacSettings::check`]).
    pub fn with_pac(mut self, pac: &PacSettings) -> Self {
        self.epsilon = pac.epsilon;
        self.start_states = pac.start_states.iter().map(|&x| x as StateId).collect();
        self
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
            CriterionChoice::ActionGap => Strategy::ActionGap(ActionGap(
                ValueAtRisk::new_checked(check_alpha(alpha)?, &mut self.pairs)
                    .context("--alpha")?,
            )),
            CriterionChoice::PacEig => Strategy::PacEig(
                PacEig::new_checked(self.epsilon, &self.start_states, &mut self.pairs)
                    .context("--epsilon")?,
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
