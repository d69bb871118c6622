//! The validated contents of an MDP file and what the commands read from it.

use active_irl_core::{Mdp, RewardKind, Transitions};

use super::chunked::Chunked;
use super::padded::PaddedLayout;

/// The reward of an MDP file.
#[derive(Clone, Debug, PartialEq)]
pub enum RewardData {
    /// `r(x)`: `num_states` numbers.
    State(Vec<f32>),
    /// `r(x, a)`: `num_states * num_actions` numbers, row-major by state.
    StateAction(Vec<f32>),
}

impl RewardData {
    /// The kind of this reward, as the core names it.
    pub fn kind(&self) -> RewardKind {
        match self {
            RewardData::State(_) => RewardKind::State,
            RewardData::StateAction(_) => RewardKind::StateAction,
        }
    }

    /// The values (row-major by state for a state-action reward).
    pub fn values(&self) -> &[f32] {
        match self {
            RewardData::State(v) | RewardData::StateAction(v) => v,
        }
    }
}

/// The feature matrix `Phi` of an MDP file (linear reward `r(x) = phi(x) . theta`).
#[derive(Clone, Debug, PartialEq)]
pub struct Features {
    /// The number of parameters `P` (the row length), at least 1.
    pub num_params: usize,
    /// The matrix, row-major `S x P`.
    pub values: Vec<f32>,
}

/// The grid layout of an MDP file: state index `x + y * width`, `y` grows northwards.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Grid {
    /// The number of columns.
    pub width: usize,
    /// The number of rows.
    pub height: usize,
}

/// The contents of an `active-irl/mdp-v1` file, validated: every way to build one
/// ([`parse_mdp`](super::parse_mdp) included) goes through [`MdpFile::from_parts`], which checks
/// every rule of `FORMATS.md`, and the fields are private to the `io` module, so an `MdpFile`
/// never holds unvalidated data.
///
/// The transitions are kept in the CSR layout of `active_irl_core::mdp` (what the file is
/// written back from): the run of row `i = x * A + a` is `run_end[i - 1]..run_end[i]` (with
/// `run_end[-1] = 0`). Repeated next states of one list are merged (first-appearance order)
/// and each list is renormalised to sum to one (in `f64`) before the cast to `f32`. When every
/// state-action has at most [`PADDED_WIDTH`] next states, the file also holds the core's
/// padded layout of the same transitions (the real pairs first, in the file's order, then
/// zero-probability pairs to the row's own state), which [`MdpFile::mdp`] hands out: it solves
/// bit-identically to the CSR layout, and faster. Otherwise it holds the core's chunked layout
/// (each row's pairs in fixed-width chunks, `Transitions::chunked_checked`), which
/// [`MdpFile::mdp`] hands out instead: the same bits again, and faster.
///
/// [`PADDED_WIDTH`]: active_irl_core::mdp::PADDED_WIDTH
#[derive(Clone, Debug, PartialEq)]
pub struct MdpFile {
    pub(super) gamma: f32,
    pub(super) actions: Vec<String>,
    pub(super) num_states: usize,
    pub(super) run_end: Vec<u32>,
    pub(super) next: Vec<u32>,
    /// `next` as 16-bit indices, for a file of at most 65,535 states (the layouts of the
    /// core's firmware-sized MDPs).
    pub(super) narrow: Option<Vec<u16>>,
    pub(super) prob: Vec<f32>,
    pub(super) padded: Option<PaddedLayout>,
    pub(super) chunked: Option<Chunked>,
    pub(super) reward: Option<RewardData>,
    pub(super) features: Option<Features>,
    pub(super) grid: Option<Grid>,
    pub(super) state_names: Option<Vec<String>>,
}

impl MdpFile {
    /// The same file without its padded or chunked layout: [`MdpFile::mdp`] then hands out
    /// the CSR layout (to compare them).
    pub fn without_padding(mut self) -> MdpFile {
        self.padded = None;
        self.chunked = None;
        self
    }

    /// The discount factor, `0 <= gamma < 1`.
    pub fn gamma(&self) -> f32 {
        self.gamma
    }

    /// The action names, 1 to 255, distinct.
    pub fn actions(&self) -> &[String] {
        &self.actions
    }

    /// The number of states, 1 to `MAX_WIDE_STATES` (`u32::MAX`).
    pub fn num_states(&self) -> usize {
        self.num_states
    }

    /// `|A|`.
    pub fn num_actions(&self) -> usize {
        self.actions.len()
    }

    /// The CSR arrays `(run_end, next, prob)` of the transitions (see [`MdpFile`]).
    pub fn csr(&self) -> (&[u32], &[u32], &[f32]) {
        (&self.run_end, &self.next, &self.prob)
    }

    /// The reward, if the file has one.
    pub fn reward(&self) -> Option<&RewardData> {
        self.reward.as_ref()
    }

    /// The features, if the file has them.
    pub fn features(&self) -> Option<&Features> {
        self.features.as_ref()
    }

    /// The grid layout, if the file has one.
    pub fn grid(&self) -> Option<Grid> {
        self.grid
    }

    /// The state names, if the file has them.
    pub fn state_names(&self) -> Option<&[String]> {
        self.state_names.as_deref()
    }

    /// The transitions as the core's checked view: the padded layout when every
    /// state-action has at most [`PADDED_WIDTH`] next states (past 65,535 states the shared
    /// one when each state's rows share their next states), else the chunked layout (the CSR
    /// layout for a file [`without_padding`](MdpFile::without_padding)).
    ///
    /// [`PADDED_WIDTH`]: active_irl_core::mdp::PADDED_WIDTH
    pub fn transitions(&self) -> Result<Transitions<'_>, active_irl_core::Error> {
        let (s, a) = (self.num_states, self.num_actions());
        match (&self.padded, &self.chunked, &self.narrow) {
            (Some(PaddedLayout::Narrow(p)), _, _) => {
                Transitions::padded_checked(s, a, &p.next, &p.prob)
            }
            (Some(PaddedLayout::Wide(p)), _, _) => {
                Transitions::wide_padded_checked(s, a, &p.next, &p.prob)
            }
            (Some(PaddedLayout::WideShared(p)), _, _) => {
                Transitions::wide_shared_checked(s, a, &p.next, &p.prob)
            }
            (None, Some(c), Some(next)) => Transitions::chunked_checked(
                s,
                a,
                (&self.run_end, next, &self.prob),
                &c.end,
                &c.next,
                &c.prob,
            ),
            (None, _, Some(next)) => {
                Transitions::new_checked(s, a, &self.run_end, next, &self.prob)
            }
            (None, _, None) => {
                Transitions::wide_checked(s, a, &self.run_end, &self.next, &self.prob)
            }
        }
    }

    /// The MDP (transitions and discount) as the core's checked view (see
    /// [`MdpFile::transitions`] for the layout).
    pub fn mdp(&self) -> Result<Mdp<'_>, active_irl_core::Error> {
        Mdp::new_checked(self.transitions()?, self.gamma)
    }

    /// The index of an action given by its name or, when no action has that name, by its
    /// decimal index (ASCII digits only, below `num_actions`). The text is taken as is (the
    /// caller trims it).
    pub fn action_index(&self, name_or_index: &str) -> Option<u8> {
        if let Some(i) = self.actions.iter().position(|n| n == name_or_index) {
            return u8::try_from(i).ok();
        }
        if name_or_index.is_empty() || !name_or_index.bytes().all(|b| b.is_ascii_digit()) {
            return None;
        }
        let i: usize = name_or_index.parse().ok()?;
        if i < self.num_actions() {
            u8::try_from(i).ok()
        } else {
            None
        }
    }

    /// As [`MdpFile::action_index`], and when that finds nothing, the one action whose name
    /// equals the text in any case (`n` for `N`; none when two names match that way).
    pub fn action_index_any_case(&self, text: &str) -> Option<u8> {
        if let Some(a) = self.action_index(text) {
            return Some(a);
        }
        let lower = text.to_lowercase();
        let mut matches = self
            .actions
            .iter()
            .enumerate()
            .filter(|(_, n)| n.to_lowercase() == lower);
        match (matches.next(), matches.next()) {
            (Some((a, _)), None) => u8::try_from(a).ok(),
            _ => None,
        }
    }

    /// The name of state `x`: its `state_names` entry, else its index.
    pub fn state_name(&self, x: usize) -> String {
        match self.state_names.as_ref().and_then(|names| names.get(x)) {
            Some(name) => name.clone(),
            None => x.to_string(),
        }
    }

    /// The name of action `a`, else its index.
    pub fn action_name(&self, a: usize) -> String {
        match self.actions.get(a) {
            Some(name) => name.clone(),
            None => a.to_string(),
        }
    }

    /// The CSV token that reads back as action `a`: its name when that is unambiguous and
    /// survives the CSV reader (no comma, newline or surrounding whitespace), else its index.
    pub(super) fn csv_action_token(&self, a: u8) -> String {
        if let Some(name) = self.actions.get(a as usize) {
            let safe = !name.is_empty()
                && name.trim() == name
                && !name.contains([',', '\n', '\r'])
                && self.action_index(name) == Some(a);
            if safe {
                return name.clone();
            }
        }
        a.to_string()
    }
}
