//! The reward model of an MDP file: the `--model` flag ([`ModelChoice`]), the data a model
//! borrows ([`ModelInputs`]: the file and, for the quadratic model, the positions read from
//! its state names) and [`FileModel`], one enum over the core's models that implements the
//! core's [`RewardModel`] by delegating to the model it holds, so that a command builds its
//! model once and runs one code path whatever the choice.

use active_irl_core::{Linear, Quadratic, RewardKind, RewardModel, Tabular};
use clap::ValueEnum;

use crate::errors::{CliError, Context};
use crate::io::{Features, MdpFile, RewardData};

/// The reward models of `map`, `posterior`, `query` and `active`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum ModelChoice {
    /// `theta = r`: a state reward, or a state-action reward when the file's reward is one.
    Tabular,
    /// `r = features . theta` with the file's features.
    Linear,
    /// `r(x) = theta1 (x - theta2)^2`, with the positions `x` read from numeric state names.
    Quadratic,
}

impl ModelChoice {
    /// `P`, the number of parameters of this model over `file`, without reading the quadratic
    /// model's positions (it always has two parameters): for checking flags before the
    /// positions are read.
    pub fn num_params(self, file: &MdpFile) -> Result<usize, CliError> {
        Ok(match self {
            ModelChoice::Tabular => tabular_kind(file).len(file.num_states(), file.num_actions()),
            ModelChoice::Linear => linear_features(file)?.num_params(),
            ModelChoice::Quadratic => 2,
        })
    }
}

/// One of the core's reward models over an MDP file; every [`RewardModel`] method calls the
/// same method of the model it holds.
#[derive(Clone, Copy, Debug)]
pub enum FileModel<'f> {
    /// `theta = r`.
    Tabular(Tabular),
    /// `r = features . theta`.
    Linear(Linear<'f>),
    /// `r(x) = theta1 (x - theta2)^2`.
    Quadratic(Quadratic<'f>),
}

impl RewardModel for FileModel<'_> {
    fn num_params(&self) -> usize {
        match self {
            FileModel::Tabular(m) => m.num_params(),
            FileModel::Linear(m) => m.num_params(),
            FileModel::Quadratic(m) => m.num_params(),
        }
    }

    fn kind(&self) -> RewardKind {
        match self {
            FileModel::Tabular(m) => m.kind(),
            FileModel::Linear(m) => m.kind(),
            FileModel::Quadratic(m) => m.kind(),
        }
    }

    fn reward_len(&self) -> usize {
        match self {
            FileModel::Tabular(m) => m.reward_len(),
            FileModel::Linear(m) => m.reward_len(),
            FileModel::Quadratic(m) => m.reward_len(),
        }
    }

    fn reward(&self, theta: &[f32], out: &mut [f32]) {
        match self {
            FileModel::Tabular(m) => m.reward(theta, out),
            FileModel::Linear(m) => m.reward(theta, out),
            FileModel::Quadratic(m) => m.reward(theta, out),
        }
    }

    fn vjp(&self, theta: &[f32], grad_reward: &[f32], out: &mut [f32]) {
        match self {
            FileModel::Tabular(m) => m.vjp(theta, grad_reward, out),
            FileModel::Linear(m) => m.vjp(theta, grad_reward, out),
            FileModel::Quadratic(m) => m.vjp(theta, grad_reward, out),
        }
    }
}

/// What a [`FileModel`] borrows: the MDP file (its size, its features) and the positions
/// parsed from its state names (read only for the quadratic model).
#[derive(Clone, Debug)]
pub struct ModelInputs<'f> {
    file: &'f MdpFile,
    choice: ModelChoice,
    positions: Vec<f32>,
}

impl<'f> ModelInputs<'f> {
    /// Reads what `choice` needs from `file` (for the quadratic model, the positions).
    pub fn new(file: &'f MdpFile, choice: ModelChoice) -> Result<Self, CliError> {
        let positions = match choice {
            ModelChoice::Quadratic => positions(file)?,
            ModelChoice::Tabular | ModelChoice::Linear => Vec::new(),
        };
        Ok(ModelInputs {
            file,
            choice,
            positions,
        })
    }

    /// The model: tabular of the file's kind ([`tabular_kind`]), linear over the file's
    /// features, or quadratic over the positions.
    pub fn model(&self) -> Result<FileModel<'_>, CliError> {
        Ok(match self.choice {
            ModelChoice::Tabular => FileModel::Tabular(Tabular::new(
                tabular_kind(self.file),
                self.file.num_states(),
                self.file.num_actions(),
            )),
            ModelChoice::Linear => FileModel::Linear(linear_features(self.file)?),
            ModelChoice::Quadratic => {
                FileModel::Quadratic(Quadratic::new_checked(&self.positions).context("positions")?)
            }
        })
    }
}

/// The kind of the tabular model for `file`: a state-action reward when the file's reward is
/// one, a state reward otherwise.
pub fn tabular_kind(file: &MdpFile) -> RewardKind {
    match file.reward() {
        Some(RewardData::StateAction(_)) => RewardKind::StateAction,
        _ => RewardKind::State,
    }
}

/// The linear model over the file's features.
pub fn linear_features(file: &MdpFile) -> Result<Linear<'_>, CliError> {
    let Some(Features { num_params, values }) = file.features() else {
        return Err(CliError::input(
            "the MDP file has no features (needed by --theta and --model linear)",
        ));
    };
    Linear::new_checked(values, file.num_states(), *num_params).context("features")
}

/// Positions `x` of the quadratic model, from numeric state names.
pub fn positions(file: &MdpFile) -> Result<Vec<f32>, CliError> {
    let Some(names) = file.state_names() else {
        return Err(CliError::input(
            "--model quadratic: the MDP file has no state_names to read positions from",
        ));
    };
    names
        .iter()
        .enumerate()
        .map(|(i, n)| {
            n.trim()
                .parse::<f32>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| {
                    CliError::input(format!(
                        "--model quadratic: state_names[{i}] = {n:?} is not a number (a position)"
                    ))
                })
        })
        .collect()
}
