//! The writer of the MDP file: an [`MdpFile`] as `active-irl/mdp-v1` JSON, serialised field
//! by field from the file's arrays (no tree of JSON values: a million-state file's text is
//! the only copy written).

use serde::ser::{Serialize, SerializeMap, SerializeSeq, Serializer};
use serde_json::Value;

use super::{Grid, MDP_FORMAT, MdpFile, RewardData};

impl MdpFile {
    /// This MDP as an `active-irl/mdp-v1` JSON object (read back by [`parse_mdp`](super::parse_mdp)):
    /// the object that [`to_json_line`](Self::to_json_line) writes.
    ///
    /// Numbers are written in the shortest decimal form that reads back as the same `f32`.
    /// Never panics, even on inconsistent fields (which the checked constructors rule out).
    pub fn to_json_value(&self) -> Value {
        serde_json::to_value(FileJson(self)).unwrap_or(Value::Null)
    }

    /// This MDP as one line of `active-irl/mdp-v1` JSON: the text of
    /// [`to_json_value`](Self::to_json_value) (its keys in order) and a newline, written
    /// without building that value.
    pub fn to_json_line(&self) -> String {
        let mut line = serde_json::to_string(&FileJson(self)).unwrap_or_else(|_| "null".into());
        line.push('\n');
        line
    }
}

/// The file's object, its keys in the order of a `serde_json` object's (sorted).
struct FileJson<'a>(&'a MdpFile);

impl Serialize for FileJson<'_> {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let file = self.0;
        let num_actions = file.num_actions().max(1);
        let mut map = serializer.serialize_map(None)?;
        map.serialize_entry("actions", &file.actions)?;
        if let Some(features) = &file.features {
            let rows = Rows(&features.values, features.num_params.max(1));
            map.serialize_entry("features", &rows)?;
        }
        map.serialize_entry("format", MDP_FORMAT)?;
        map.serialize_entry("gamma", &F32(file.gamma))?;
        if let Some(grid) = file.grid {
            map.serialize_entry("grid", &GridJson(grid))?;
        }
        map.serialize_entry("num_states", &file.num_states)?;
        match &file.reward {
            Some(RewardData::State(values)) => map.serialize_entry("reward", &F32s(values))?,
            Some(RewardData::StateAction(values)) => {
                map.serialize_entry("reward", &Rows(values, num_actions))?;
            }
            None => {}
        }
        if let Some(names) = &file.state_names {
            map.serialize_entry("state_names", names)?;
        }
        map.serialize_entry("transitions", &TransitionsJson(file))?;
        map.end()
    }
}

/// `{"height": .., "width": ..}`.
struct GridJson(Grid);

impl Serialize for GridJson {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let mut map = serializer.serialize_map(Some(2))?;
        map.serialize_entry("height", &self.0.height)?;
        map.serialize_entry("width", &self.0.width)?;
        map.end()
    }
}

/// `transitions`: for each state, for each action, its `[next, p]` pairs.
struct TransitionsJson<'a>(&'a MdpFile);

impl Serialize for TransitionsJson<'_> {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let file = self.0;
        let num_actions = file.num_actions();
        let mut states = serializer.serialize_seq(Some(file.num_states))?;
        for x in 0..file.num_states {
            let first_row = x.saturating_mul(num_actions);
            let rows = first_row..first_row.saturating_add(num_actions);
            states.serialize_element(&StateJson { file, rows })?;
        }
        states.end()
    }
}

/// The action lists of one state: its rows.
struct StateJson<'a> {
    file: &'a MdpFile,
    rows: std::ops::Range<usize>,
}

impl StateJson<'_> {
    /// The pairs of `row`: `run_end[row - 1]..run_end[row]` (from 0 for the first row), none
    /// for a row past the arrays.
    fn pairs(&self, row: usize) -> PairsJson<'_> {
        let run_end = &self.file.run_end;
        let start = row
            .checked_sub(1)
            .and_then(|prev| run_end.get(prev))
            .map_or(0, |&e| e as usize);
        let end = run_end.get(row).map_or(start, |&e| e as usize);
        let next = self.file.next.get(start..end).unwrap_or(&[]);
        let prob = self.file.prob.get(start..end).unwrap_or(&[]);
        PairsJson(next, prob)
    }
}

impl Serialize for StateJson<'_> {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.collect_seq(self.rows.clone().map(|row| self.pairs(row)))
    }
}

/// One action list: `[[next, p], ...]`.
struct PairsJson<'a>(&'a [u32], &'a [f32]);

impl Serialize for PairsJson<'_> {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let mut pairs = serializer.serialize_seq(Some(self.0.len().min(self.1.len())))?;
        for (&y, &p) in self.0.iter().zip(self.1) {
            pairs.serialize_element(&(y, F32(p)))?;
        }
        pairs.end()
    }
}

/// Rows of `width` values each, as lists.
struct Rows<'a>(&'a [f32], usize);

impl Serialize for Rows<'_> {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.collect_seq(self.0.chunks(self.1).map(F32s))
    }
}

/// A list of `f32` values.
struct F32s<'a>(&'a [f32]);

impl Serialize for F32s<'_> {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.collect_seq(self.0.iter().map(|&v| F32(v)))
    }
}

/// An `f32` as a JSON number in the shortest decimal form that reads back as the same `f32`
/// (`null` when not finite).
struct F32(f32);

impl Serialize for F32 {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let v = self.0;
        let short: f64 = v.to_string().parse().unwrap_or(f64::from(v));
        let decimal = if short as f32 == v {
            short
        } else {
            f64::from(v)
        };
        if decimal.is_finite() {
            serializer.serialize_f64(decimal)
        } else {
            serializer.serialize_unit()
        }
    }
}
