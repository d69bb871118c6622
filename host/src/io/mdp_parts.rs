//! The parts of an MDP file, and the one function that checks them against the rules of
//! `FORMATS.md` and builds the file.

use active_irl_core::Transitions;
use active_irl_core::mdp::{MAX_ACTIONS, MAX_STATES, MAX_WIDE_STATES};

use super::chunked::Chunked;
use super::padded::{Padded, PaddedLayout};
use super::{ErrorContext, Features, Grid, InputError, MdpFile, RewardData, quote};

/// The parts of an MDP file, for [`MdpFile::from_parts`] (which checks them) and from
/// [`MdpFile::into_parts`]. The transitions are the CSR arrays of [`MdpFile`].
#[derive(Clone, Debug, PartialEq)]
pub struct MdpParts {
    /// The discount factor, `0 <= gamma < 1`.
    pub gamma: f32,
    /// The action names, 1 to 255, distinct.
    pub actions: Vec<String>,
    /// The number of states, 1 to `MAX_WIDE_STATES` (`u32::MAX`).
    pub num_states: usize,
    /// The CSR run ends, one per state-action.
    pub run_end: Vec<u32>,
    /// The next states.
    pub next: Vec<u32>,
    /// The probabilities (each run summing to one).
    pub prob: Vec<f32>,
    /// The reward, if any.
    pub reward: Option<RewardData>,
    /// The features, if any.
    pub features: Option<Features>,
    /// The grid layout, if any.
    pub grid: Option<Grid>,
    /// The state names, if any.
    pub state_names: Option<Vec<String>>,
}

impl MdpParts {
    /// The transitions and discount, with no reward, features, grid or names; the next
    /// states of any unsigned type up to `u32` (a 16-bit builder's are widened).
    pub fn new<I: Into<u32>>(
        gamma: f32,
        actions: Vec<String>,
        num_states: usize,
        (run_end, next, prob): (Vec<u32>, Vec<I>, Vec<f32>),
    ) -> Self {
        MdpParts {
            gamma,
            actions,
            num_states,
            run_end,
            next: next.into_iter().map(Into::into).collect(),
            prob,
            reward: None,
            features: None,
            grid: None,
            state_names: None,
        }
    }
}

impl MdpFile {
    /// Checks `parts` against every rule of `FORMATS.md` (the transitions by the core's
    /// checked constructor) and builds the file; errors name `file` and the field. Every
    /// [`MdpFile`] is built here, the reader's included.
    pub fn from_parts(file: &str, parts: MdpParts) -> Result<MdpFile, InputError> {
        parts.check(ErrorContext { file })?;
        Ok(MdpFile::assemble(parts))
    }

    /// The file of parts already checked, with its padded layout when the rows fit, else its
    /// chunked layout (16-bit next states only: a wide file's rows that do not fit the
    /// padded layout stay CSR), and its 16-bit next states when it has at most
    /// [`MAX_STATES`] states.
    fn assemble(parts: MdpParts) -> MdpFile {
        let narrow: Option<Vec<u16>> = (parts.num_states <= MAX_STATES)
            .then(|| parts.next.iter().map(|&y| u16::try_from(y).ok()).collect())
            .flatten();
        let csr = (&parts.run_end[..], &parts.next[..], &parts.prob[..]);
        let padded = match narrow {
            Some(_) => Padded::of(parts.actions.len(), csr).map(PaddedLayout::Narrow),
            None => Padded::of(parts.actions.len(), csr)
                .map(|rows| PaddedLayout::wide(rows, parts.actions.len())),
        };
        let chunked = match (&padded, &narrow) {
            (None, Some(next)) => Chunked::of(&parts.run_end, next, &parts.prob),
            _ => None,
        };
        MdpFile {
            gamma: parts.gamma,
            actions: parts.actions,
            num_states: parts.num_states,
            run_end: parts.run_end,
            next: parts.next,
            narrow,
            prob: parts.prob,
            padded,
            chunked,
            reward: parts.reward,
            features: parts.features,
            grid: parts.grid,
            state_names: parts.state_names,
        }
    }

    /// The parts of this file (to edit and check again with [`MdpFile::from_parts`]).
    pub fn into_parts(self) -> MdpParts {
        MdpParts {
            gamma: self.gamma,
            actions: self.actions,
            num_states: self.num_states,
            run_end: self.run_end,
            next: self.next,
            prob: self.prob,
            reward: self.reward,
            features: self.features,
            grid: self.grid,
            state_names: self.state_names,
        }
    }
}

impl MdpParts {
    /// The first rule of `FORMATS.md` these parts break, in the order of the file's fields.
    fn check(&self, context: ErrorContext<'_>) -> Result<(), InputError> {
        let (gamma, num_states) = (self.gamma, self.num_states);
        if !(gamma.is_finite() && (0.0..1.0).contains(&gamma)) {
            return Err(context.err("gamma", format!("{gamma} is outside 0 <= gamma < 1")));
        }
        check_action_names(context, &self.actions)?;
        if !(1..=MAX_WIDE_STATES).contains(&num_states) {
            return Err(context.err(
                "num_states",
                format!("{num_states} is outside 1 to {MAX_WIDE_STATES}"),
            ));
        }
        let num_actions = self.actions.len();
        Transitions::wide_checked(
            num_states,
            num_actions,
            &self.run_end,
            &self.next,
            &self.prob,
        )
        .map_err(|e| context.err("transitions", e.to_string()))?;
        if let Some(reward) = &self.reward {
            let (expected, shape) = match reward {
                RewardData::State(_) => (num_states, "num_states"),
                RewardData::StateAction(_) => (num_states * num_actions, "num_states x actions"),
            };
            check_values(context, "reward", reward.values(), expected, shape)?;
        }
        self.check_layout(context)
    }

    /// The rules of the features, the grid and the state names.
    fn check_layout(&self, context: ErrorContext<'_>) -> Result<(), InputError> {
        let num_states = self.num_states;
        if let Some(features) = &self.features {
            if features.num_params == 0 {
                return Err(context.err("features", "rows of 0 numbers; each row needs P >= 1"));
            }
            check_values(
                context,
                "features",
                &features.values,
                num_states.saturating_mul(features.num_params),
                "num_states x P",
            )?;
        }
        if let Some(grid) = self.grid
            && grid.width.checked_mul(grid.height) != Some(num_states)
        {
            return Err(context.err(
                "grid",
                format!(
                    "width * height = {} * {}, expected num_states = {num_states}",
                    grid.width, grid.height
                ),
            ));
        }
        if let Some(names) = &self.state_names
            && names.len() != num_states
        {
            return Err(state_names_count_error(context, names.len(), num_states));
        }
        Ok(())
    }
}

/// The rules of the action names: 1 to [`MAX_ACTIONS`], distinct.
fn check_action_names(context: ErrorContext<'_>, actions: &[String]) -> Result<(), InputError> {
    if actions.is_empty() || actions.len() > MAX_ACTIONS {
        return Err(action_count_error(context, actions.len()));
    }
    for (i, name) in actions.iter().enumerate() {
        if let Some(first) = actions[..i].iter().position(|n| n == name) {
            return Err(duplicate_action_error(context, i, first, name));
        }
    }
    Ok(())
}

/// The error of a list of `count` action names, outside 1 to [`MAX_ACTIONS`].
pub(super) fn action_count_error(context: ErrorContext<'_>, count: usize) -> InputError {
    context.err(
        "actions",
        format!("has {count} names, expected 1 to {MAX_ACTIONS}"),
    )
}

/// The error of action name `index` repeating action name `first`.
pub(super) fn duplicate_action_error(
    context: ErrorContext<'_>,
    index: usize,
    first: usize,
    name: &str,
) -> InputError {
    context.err(
        format!("actions[{index}]"),
        format!(
            "duplicate action name {} (also actions[{first}])",
            quote(name)
        ),
    )
}

/// The error of `count` state names for `num_states` states.
pub(super) fn state_names_count_error(
    context: ErrorContext<'_>,
    count: usize,
    num_states: usize,
) -> InputError {
    context.err(
        "state_names",
        format!("has {count} names, expected num_states = {num_states}"),
    )
}

/// Checks that `values` has `expected` entries (`shape` names the count in the message) and
/// that every one is finite.
fn check_values(
    context: ErrorContext<'_>,
    field: &str,
    values: &[f32],
    expected: usize,
    shape: &str,
) -> Result<(), InputError> {
    if values.len() != expected {
        return Err(context.err(
            field,
            format!(
                "has {} numbers, expected {shape} = {expected}",
                values.len()
            ),
        ));
    }
    match values.iter().position(|v| !v.is_finite()) {
        Some(at) => Err(context.err(format!("{field}[{at}]"), "not a finite number")),
        None => Ok(()),
    }
}
