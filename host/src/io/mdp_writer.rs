//! The writer of the MDP file: an [`MdpFile`] as `active-irl/mdp-v1` JSON, serialised field
//! by field from the file's arrays (no tree of JSON values: a million-state file's text is
//! the only copy written).

use std::cell::Cell;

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
        let decimals = Decimals::new();
        for x in 0..file.num_states {
            let first_row = x.saturating_mul(num_actions);
            let rows = first_row..first_row.saturating_add(num_actions);
            states.serialize_element(&StateJson {
                file,
                rows,
                decimals: &decimals,
            })?;
        }
        states.end()
    }
}

/// The action lists of one state: its rows, their probabilities' decimals from `decimals`.
struct StateJson<'a> {
    file: &'a MdpFile,
    rows: std::ops::Range<usize>,
    decimals: &'a Decimals,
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
        PairsJson(next, prob, self.decimals)
    }
}

impl Serialize for StateJson<'_> {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.collect_seq(self.rows.clone().map(|row| self.pairs(row)))
    }
}

/// One action list: `[[next, p], ...]`.
struct PairsJson<'a>(&'a [u32], &'a [f32], &'a Decimals);

impl Serialize for PairsJson<'_> {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let mut pairs = serializer.serialize_seq(Some(self.0.len().min(self.1.len())))?;
        for (&y, &p) in self.0.iter().zip(self.1) {
            pairs.serialize_element(&(y, Decimal(self.2.of(p))))?;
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
        Decimal(shortest_decimal(self.0)).serialize(serializer)
    }
}

/// A [`shortest_decimal`] as a JSON number (`null` when not finite).
struct Decimal(f64);

impl Serialize for Decimal {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        if self.0.is_finite() {
            serializer.serialize_f64(self.0)
        } else {
            serializer.serialize_unit()
        }
    }
}

/// The `f64` of the shortest decimal that reads back as `v` (`f32`'s shortest text, read as
/// an `f64`), which a JSON writer then writes as that decimal; `v` itself when that text does
/// not read back (never, for a finite `v`).
fn shortest_decimal(v: f32) -> f64 {
    let short: f64 = v.to_string().parse().unwrap_or(f64::from(v));
    if short as f32 == v {
        short
    } else {
        f64::from(v)
    }
}

/// The slots of [`Decimals`], a power of two.
const DECIMAL_SLOTS: usize = 64;

/// The [`shortest_decimal`]s of the `f32`s written last, one a slot chosen by the value's
/// bits: a file's transition probabilities repeat a few values (a grid world's slip), whose
/// text is then formatted once rather than once a pair (the formatting is most of the
/// writer's time otherwise).
struct Decimals([Cell<Option<(u32, f64)>>; DECIMAL_SLOTS]);

impl Decimals {
    fn new() -> Self {
        Decimals(std::array::from_fn(|_| Cell::new(None)))
    }

    /// `shortest_decimal(v)`, from its slot when it holds `v`'s bits.
    fn of(&self, v: f32) -> f64 {
        let bits = v.to_bits();
        // A multiplicative hash's top bits: `DECIMAL_SLOTS` is 2^6.
        let slot = self.0.get((bits.wrapping_mul(0x9E37_79B9) >> 26) as usize);
        match slot.map(Cell::get) {
            Some(Some((held, decimal))) if held == bits => decimal,
            _ => {
                let decimal = shortest_decimal(v);
                if let Some(slot) = slot {
                    slot.set(Some((bits, decimal)));
                }
                decimal
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::{Decimals, shortest_decimal};

    /// A held decimal is the one of the value asked for, also when values share a slot, and
    /// every value's is its shortest decimal's, bit for bit.
    #[test]
    fn decimals_are_the_shortest_decimals_of_the_values_asked_for() {
        let decimals = Decimals::new();
        let values: Vec<f32> = (0..4_000u32)
            .map(|i| (i % 97) as f32 / 97.0 - (i % 5) as f32 * 1e-7)
            .chain([
                0.0,
                -0.0,
                1.0,
                0.9,
                0.1 / 3.0,
                f32::MIN_POSITIVE,
                f32::MAX,
                1e-45,
            ])
            .collect();
        for &v in values.iter().chain(values.iter().rev()) {
            let (held, fresh) = (decimals.of(v), shortest_decimal(v));
            assert_eq!(held.to_bits(), fresh.to_bits(), "{v:e}");
            assert_eq!(held as f32, v, "{v:e}");
        }
        assert_eq!(shortest_decimal(0.1).to_bits(), 0.1f64.to_bits());
    }
}
