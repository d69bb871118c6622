//! States by name: the one place that says what a state is called (its `state_names` entry,
//! else its `(x,y)` cell on a grid), finds a state a demonstration gives by index or by name,
//! and labels a state in the text outputs (`7 (2,1)`).

use active_irl_core::StateId;
use std::collections::HashMap;

use super::{MdpFile, quote};

/// How many known names an unknown-name message lists before it stops.
const NAMES_SHOWN: usize = 4;

/// Finds states by index or by name in one MDP file (built once per file read: the names in
/// a table).
pub struct StateLookup<'f> {
    file: &'f MdpFile,
    /// Each `state_names` entry with the first two states that have it.
    names: HashMap<&'f str, (usize, Option<usize>)>,
    /// Whether some state's name holds a comma.
    commas: bool,
}

impl<'f> StateLookup<'f> {
    /// The lookup of `file`'s states.
    pub fn new(file: &'f MdpFile) -> Self {
        let mut names: HashMap<&str, (usize, Option<usize>)> = HashMap::new();
        for (x, name) in file.state_names.iter().flatten().enumerate() {
            names
                .entry(name.as_str())
                .and_modify(|e| {
                    e.1.get_or_insert(x);
                })
                .or_insert((x, None));
        }
        let commas = match &file.state_names {
            Some(_) => names.keys().any(|n| n.contains(',')),
            None => file.grid.is_some(),
        };
        StateLookup {
            file,
            names,
            commas,
        }
    }

    /// Whether some state's name holds a comma (a CSV line's state may then too).
    pub fn names_hold_commas(&self) -> bool {
        self.commas
    }

    /// The states named `text`: by `state_names`, else by the grid's `(x,y)` cells; the
    /// first two.
    fn named(&self, text: &str) -> (Option<usize>, Option<usize>) {
        if self.file.state_names.is_some() {
            return match self.names.get(text) {
                Some(&(first, second)) => (Some(first), second),
                None => (None, None),
            };
        }
        let cell = self.file.grid.and_then(|grid| {
            let (x, y) = text.strip_prefix('(')?.strip_suffix(')')?.split_once(',')?;
            let (x, y) = (parse_number(x)?, parse_number(y)?);
            (x < grid.width && y < grid.height).then(|| x + y * grid.width)
        });
        (cell, None)
    }

    /// The state `text` gives (the caller trims it): a decimal index below `num_states`
    /// (digits only) or a name of [`MdpFile::state_display_name`], compared exactly. An index
    /// that is also another state's name, and a name two states share, are ambiguous: the
    /// error says so (and an unknown text gets one listing a few names), without the file.
    pub fn find(&self, text: &str) -> Result<StateId, String> {
        let by_index = parse_number(text).filter(|&x| x < self.file.num_states);
        let (first, second) = self.named(text);
        let mut others = [first, second]
            .into_iter()
            .flatten()
            .filter(|&x| Some(x) != by_index);
        let found = match (by_index, others.next(), others.next()) {
            (Some(i), None, _) | (None, Some(i), None) => i,
            (Some(i), Some(j), _) => {
                return Err(format!(
                    "state {} is ambiguous: state index {i}, and the name of state {j}; \
                     rename the states so that no name is another state's index",
                    quote(text)
                ));
            }
            (None, Some(i), Some(j)) => {
                return Err(format!(
                    "state {} is ambiguous: the name of states {i} and {j}; give the state \
                     by its index",
                    quote(text)
                ));
            }
            (None, None, _) => return Err(self.file.unknown_state(text)),
        };
        StateId::try_from(found).map_err(|_| past_state_ids(text, found))
    }
}

impl MdpFile {
    /// The name of state `x` apart from its index: its `state_names` entry, else its cell
    /// `(x,y)` when the file has a grid, else none.
    pub fn state_display_name(&self, x: usize) -> Option<String> {
        if let Some(names) = &self.state_names {
            return names.get(x).cloned();
        }
        let grid = self.grid?;
        (x < self.num_states).then(|| format!("({},{})", x % grid.width, x / grid.width))
    }

    /// How the text outputs show state `x`: its index, then its name when it has one other
    /// than the index, in parentheses unless the name is already in them (`7 (2,1)`,
    /// `3 (-0.7)`, `4 (home)`; `7` alone when it has no name).
    pub fn state_label(&self, x: usize) -> String {
        match self.state_display_name(x) {
            Some(name) if name == x.to_string() => name,
            Some(name) if name.starts_with('(') && name.ends_with(')') => format!("{x} {name}"),
            Some(name) => format!("{x} ({name})"),
            None => x.to_string(),
        }
    }

    /// The state `text` gives, as [`StateLookup::find`] (for one text; build a
    /// [`StateLookup`] once to look up many).
    pub fn state_index(&self, text: &str) -> Result<StateId, String> {
        StateLookup::new(self).find(text)
    }

    /// The message for a state text that is neither an index nor a name.
    fn unknown_state(&self, text: &str) -> String {
        let names: Vec<String> = (0..self.num_states.min(NAMES_SHOWN + 1))
            .filter_map(|x| self.state_display_name(x))
            .collect();
        let below = format!("a state index below num_states = {}", self.num_states);
        if names.is_empty() {
            return format!("state {} is not {below}", quote(text));
        }
        let mut shown: Vec<String> = names.iter().take(NAMES_SHOWN).map(|n| quote(n)).collect();
        if self.num_states > NAMES_SHOWN {
            shown.push("...".into());
        }
        format!(
            "unknown state {} (names: {}; or {below})",
            quote(text),
            shown.join(", ")
        )
    }
}

/// The message for state `x` (given as `text`) that a [`StateId`] cannot hold (past
/// [`MAX_STATE_ID`](active_irl_core::MAX_STATE_ID), the largest state a demonstration, an
/// answer or a question can name).
pub(super) fn past_state_ids(text: &str, x: usize) -> String {
    format!(
        "state {} is state {x}: demonstrations, questions and answers hold states 0 to {}",
        quote(text),
        active_irl_core::MAX_STATE_ID
    )
}

/// `text` as a decimal number: ASCII digits only.
fn parse_number(text: &str) -> Option<usize> {
    if text.is_empty() || !text.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    text.parse().ok()
}
