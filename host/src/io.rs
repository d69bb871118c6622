//! Readers and writers of the file formats of `FORMATS.md`: the MDP file
//! (`active-irl/mdp-v1`, JSON) and the demonstration file (`active-irl/demo-v1`, JSON or CSV).
//!
//! Every reader validates every rule of the format and reports the first broken one as an
//! [`InputError`] that names the file, the field (with its index, e.g. `transitions[3][1][0]`)
//! and what is wrong. No input, however malformed, makes a reader panic, and no reader
//! allocates from a count it has not checked against the data actually present.
//!
//! The JSON is first read into a small tree of our own (not `serde_json::Value`) so that a
//! repeated key in an object is reported instead of silently overwritten.

use std::collections::HashMap;
use std::fmt;
use std::fs::File;
use std::io::Read;
use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};

use active_irl_core::mdp::{MAX_ACTIONS, MAX_STATES, PADDED_WIDTH};
use active_irl_core::{Mdp, Pair, RewardKind, Transitions};
use serde::de::{self, Deserialize, Deserializer, MapAccess, SeqAccess, Visitor};
use serde_json::{Map, Value};

/// The `format` string of an MDP file.
pub const MDP_FORMAT: &str = "active-irl/mdp-v1";
/// The `format` string of a demonstration file.
pub const DEMO_FORMAT: &str = "active-irl/demo-v1";
/// The header line of a CSV demonstration, with its newline.
pub const DEMO_CSV_HEADER: &str = "state,action\n";
/// How far the probabilities of one transition list may sum away from one (in `f64`).
pub const PROBABILITY_SUM_TOLERANCE: f64 = 1e-6;

const MDP_FIELDS: &[&str] = &[
    "format",
    "gamma",
    "actions",
    "num_states",
    "transitions",
    "reward",
    "features",
    "grid",
    "state_names",
];
const MDP_REQUIRED: &[&str] = &["format", "gamma", "actions", "num_states", "transitions"];
const DEMO_FIELDS: &[&str] = &["format", "pairs"];
const PAIR_FIELDS: &[&str] = &["state", "action"];
const GRID_FIELDS: &[&str] = &["width", "height"];

// ---------------------------------------------------------------------------------------------
// Errors

/// A file that breaks a rule of `FORMATS.md`, or cannot be read.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct InputError {
    /// The file, as the user named it.
    pub file: String,
    /// The field with its index, in the style of `FORMATS.md` (`transitions[3][1]`,
    /// `pairs[5].state`, `line 4`); empty when the error is about the file as a whole.
    pub field: String,
    /// What is wrong.
    pub message: String,
}

impl InputError {
    /// An error about `field` of `file`.
    pub fn new(
        file: impl Into<String>,
        field: impl Into<String>,
        message: impl Into<String>,
    ) -> Self {
        InputError {
            file: file.into(),
            field: field.into(),
            message: message.into(),
        }
    }
}

impl fmt::Display for InputError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.field.is_empty() {
            write!(f, "{}: {}", self.file, self.message)
        } else {
            write!(f, "{}: {}: {}", self.file, self.field, self.message)
        }
    }
}

impl std::error::Error for InputError {}

/// Builds errors that name one file.
#[derive(Clone, Copy)]
struct Ctx<'a> {
    file: &'a str,
}

impl Ctx<'_> {
    fn err(&self, field: impl Into<String>, message: impl Into<String>) -> InputError {
        InputError::new(self.file, field, message)
    }
}

// ---------------------------------------------------------------------------------------------
// The MDP file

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

/// The contents of an `active-irl/mdp-v1` file, validated: every way to build one checks every
/// rule of `FORMATS.md` ([`parse_mdp`], [`MdpFile::from_parts`]), and the fields are private,
/// so an `MdpFile` never holds unvalidated data.
///
/// The transitions are kept in the CSR layout of `active_irl_core::mdp` (what the file is
/// written back from): the run of row `i = x * A + a` is `run_end[i - 1]..run_end[i]` (with
/// `run_end[-1] = 0`). Repeated next states of one list are merged (first-appearance order)
/// and each list is renormalised to sum to one (in `f64`) before the cast to `f32`. When every
/// state-action has at most [`PADDED_WIDTH`] next states, the file also holds the core's
/// padded layout of the same transitions (the real pairs first, in the file's order, then
/// zero-probability pairs to the row's own state), which [`MdpFile::mdp`] hands out: it solves
/// bit-identically to the CSR layout, and faster.
#[derive(Clone, Debug, PartialEq)]
pub struct MdpFile {
    gamma: f32,
    actions: Vec<String>,
    num_states: usize,
    run_end: Vec<u32>,
    next: Vec<u16>,
    prob: Vec<f32>,
    padded: Option<Padded>,
    reward: Option<RewardData>,
    features: Option<Features>,
    grid: Option<Grid>,
    state_names: Option<Vec<String>>,
}

/// The padded layout's rows, derived from the CSR arrays.
#[derive(Clone, Debug, PartialEq)]
struct Padded {
    next: Vec<[u16; PADDED_WIDTH]>,
    prob: Vec<[f32; PADDED_WIDTH]>,
}

impl Padded {
    /// The padded rows of the CSR arrays, or `None` when a row has more than
    /// [`PADDED_WIDTH`] pairs (the arrays are consistent: checked by the caller).
    ///
    /// A state whose rows list their next states in ascending order and reach at most
    /// [`PADDED_WIDTH`] states in all gets them in every row, ascending, with zero
    /// probability where an action does not reach one (as the core's `World::build_padded`):
    /// when every state does, the rows share their next states
    /// (`Transitions::shares_next_states`) and value iteration reads them once a state.
    /// Otherwise the row's pairs come first, in the file's order. Either way the real pairs
    /// keep their order, so the sums are those of the CSR rows.
    fn of(num_actions: usize, run_end: &[u32], next: &[u16], prob: &[f32]) -> Option<Padded> {
        let mut rows = Padded {
            next: Vec::with_capacity(run_end.len()),
            prob: Vec::with_capacity(run_end.len()),
        };
        let mut start = 0usize;
        for (state, ends) in run_end.chunks(num_actions.max(1)).enumerate() {
            let runs: Vec<(&[u16], &[f32])> = ends
                .iter()
                .map(|&end| {
                    let run = (
                        next.get(start..end as usize)?,
                        prob.get(start..end as usize)?,
                    );
                    start = end as usize;
                    Some(run)
                })
                .collect::<Option<_>>()?;
            // Padding points to the row's own state with probability 0.
            let own = u16::try_from(state).ok()?;
            let shared = reachable(&runs);
            for (ys, ps) in runs {
                if ys.len() > PADDED_WIDTH {
                    return None;
                }
                let (mut n, mut p) = ([own; PADDED_WIDTH], [0.0f32; PADDED_WIDTH]);
                match &shared {
                    Some(states) => {
                        n[..states.len()].copy_from_slice(states);
                        for (y, &q) in ys.iter().zip(ps) {
                            let k = states.binary_search(y).ok()?;
                            p[k] = q;
                        }
                    }
                    None => {
                        n[..ys.len()].copy_from_slice(ys);
                        p[..ps.len()].copy_from_slice(ps);
                    }
                }
                rows.next.push(n);
                rows.prob.push(p);
            }
        }
        Some(rows)
    }
}

/// The next states that a state's runs reach, ascending, when each run lists its own in
/// ascending order and there are at most [`PADDED_WIDTH`] in all; else `None`.
fn reachable(runs: &[(&[u16], &[f32])]) -> Option<Vec<u16>> {
    if !runs.iter().all(|(ys, _)| ys.is_sorted_by(|a, b| a < b)) {
        return None;
    }
    let mut states: Vec<u16> = runs.iter().flat_map(|(ys, _)| ys.iter().copied()).collect();
    states.sort_unstable();
    states.dedup();
    (states.len() <= PADDED_WIDTH).then_some(states)
}

/// The parts of an MDP file, for [`MdpFile::from_parts`] (which checks them) and from
/// [`MdpFile::into_parts`]. The transitions are the CSR arrays of [`MdpFile`].
#[derive(Clone, Debug, PartialEq)]
pub struct MdpParts {
    /// The discount factor, `0 <= gamma < 1`.
    pub gamma: f32,
    /// The action names, 1 to 255, distinct.
    pub actions: Vec<String>,
    /// The number of states, 1 to 65535.
    pub num_states: usize,
    /// The CSR run ends, one per state-action.
    pub run_end: Vec<u32>,
    /// The next states.
    pub next: Vec<u16>,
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
    /// The transitions and discount, with no reward, features, grid or names.
    pub fn new(
        gamma: f32,
        actions: Vec<String>,
        num_states: usize,
        (run_end, next, prob): (Vec<u32>, Vec<u16>, Vec<f32>),
    ) -> Self {
        MdpParts {
            gamma,
            actions,
            num_states,
            run_end,
            next,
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
    /// checked constructor) and builds the file; errors name `file` and the field.
    pub fn from_parts(file: &str, parts: MdpParts) -> Result<MdpFile, InputError> {
        let ctx = Ctx { file };
        let MdpParts {
            gamma,
            actions,
            num_states,
            run_end,
            next,
            prob,
            reward,
            features,
            grid,
            state_names,
        } = parts;
        if !(gamma.is_finite() && (0.0..1.0).contains(&gamma)) {
            return Err(ctx.err("gamma", format!("{gamma} is outside 0 <= gamma < 1")));
        }
        if actions.is_empty() || actions.len() > MAX_ACTIONS {
            return Err(ctx.err(
                "actions",
                format!("has {} names, expected 1 to {MAX_ACTIONS}", actions.len()),
            ));
        }
        for (i, name) in actions.iter().enumerate() {
            if let Some(first) = actions[..i].iter().position(|n| n == name) {
                return Err(ctx.err(
                    format!("actions[{i}]"),
                    format!(
                        "duplicate action name {} (also actions[{first}])",
                        quote(name)
                    ),
                ));
            }
        }
        if !(1..=MAX_STATES).contains(&num_states) {
            return Err(ctx.err(
                "num_states",
                format!("{num_states} is outside 1 to {MAX_STATES}"),
            ));
        }
        let a = actions.len();
        Transitions::new_checked(num_states, a, &run_end, &next, &prob)
            .map_err(|e| ctx.err("transitions", e.to_string()))?;
        if let Some(r) = &reward {
            let (expected, shape) = match r {
                RewardData::State(_) => (num_states, "num_states"),
                RewardData::StateAction(_) => (num_states * a, "num_states x actions"),
            };
            check_values(ctx, "reward", r.values(), expected, shape)?;
        }
        if let Some(f) = &features {
            if f.num_params == 0 {
                return Err(ctx.err("features", "rows of 0 numbers; each row needs P >= 1"));
            }
            check_values(
                ctx,
                "features",
                &f.values,
                num_states.saturating_mul(f.num_params),
                "num_states x P",
            )?;
        }
        if let Some(g) = grid
            && g.width.checked_mul(g.height) != Some(num_states)
        {
            return Err(ctx.err(
                "grid",
                format!(
                    "width * height = {} * {}, expected num_states = {num_states}",
                    g.width, g.height
                ),
            ));
        }
        if let Some(names) = &state_names
            && names.len() != num_states
        {
            return Err(ctx.err(
                "state_names",
                format!(
                    "has {} names, expected num_states = {num_states}",
                    names.len()
                ),
            ));
        }
        Ok(MdpFile::assemble(MdpParts {
            gamma,
            actions,
            num_states,
            run_end,
            next,
            prob,
            reward,
            features,
            grid,
            state_names,
        }))
    }

    /// The file of parts already checked, with its padded layout when the rows fit.
    fn assemble(parts: MdpParts) -> MdpFile {
        let padded = Padded::of(
            parts.actions.len(),
            &parts.run_end,
            &parts.next,
            &parts.prob,
        );
        MdpFile {
            gamma: parts.gamma,
            actions: parts.actions,
            num_states: parts.num_states,
            run_end: parts.run_end,
            next: parts.next,
            prob: parts.prob,
            padded,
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

    /// The same file without its padded layout: [`MdpFile::mdp`] then hands out the CSR
    /// layout (to compare the two).
    pub fn without_padding(mut self) -> MdpFile {
        self.padded = None;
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

    /// The number of states, 1 to 65535.
    pub fn num_states(&self) -> usize {
        self.num_states
    }

    /// `|A|`.
    pub fn num_actions(&self) -> usize {
        self.actions.len()
    }

    /// The CSR arrays `(run_end, next, prob)` of the transitions (see [`MdpFile`]).
    pub fn csr(&self) -> (&[u32], &[u16], &[f32]) {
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
    /// state-action has at most [`PADDED_WIDTH`] next states, else the CSR layout.
    pub fn transitions(&self) -> Result<Transitions<'_>, active_irl_core::Error> {
        match &self.padded {
            Some(p) => {
                Transitions::padded_checked(self.num_states, self.num_actions(), &p.next, &p.prob)
            }
            None => Transitions::new_checked(
                self.num_states,
                self.num_actions(),
                &self.run_end,
                &self.next,
                &self.prob,
            ),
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

    /// This MDP as an `active-irl/mdp-v1` JSON object (read back by [`parse_mdp`]).
    ///
    /// Numbers are written in the shortest decimal form that reads back as the same `f32`.
    /// Never panics, even on inconsistent fields (which the checked constructors rule out).
    pub fn to_json_value(&self) -> Value {
        let a_count = self.num_actions();
        let mut transitions = Vec::with_capacity(self.num_states.min(self.run_end.len()));
        let mut start = 0usize;
        for x in 0..self.num_states {
            let mut lists = Vec::with_capacity(a_count);
            for a in 0..a_count {
                let row = x.saturating_mul(a_count).saturating_add(a);
                let end = self.run_end.get(row).map_or(start, |&e| e as usize);
                let next = self.next.get(start..end).unwrap_or(&[]);
                let prob = self.prob.get(start..end).unwrap_or(&[]);
                let list: Vec<Value> = next
                    .iter()
                    .zip(prob)
                    .map(|(&y, &p)| Value::Array(vec![Value::from(y), f32_value(p)]))
                    .collect();
                lists.push(Value::Array(list));
                start = end;
            }
            transitions.push(Value::Array(lists));
        }

        let mut m = Map::new();
        m.insert("format".into(), Value::from(MDP_FORMAT));
        m.insert("gamma".into(), f32_value(self.gamma));
        m.insert(
            "actions".into(),
            Value::Array(
                self.actions
                    .iter()
                    .map(|n| Value::from(n.as_str()))
                    .collect(),
            ),
        );
        m.insert("num_states".into(), Value::from(self.num_states));
        m.insert("transitions".into(), Value::Array(transitions));
        match &self.reward {
            Some(RewardData::State(r)) => {
                m.insert("reward".into(), f32_list(r));
            }
            Some(RewardData::StateAction(r)) => {
                let rows = r.chunks(a_count.max(1)).map(f32_list).collect();
                m.insert("reward".into(), Value::Array(rows));
            }
            None => {}
        }
        if let Some(f) = &self.features {
            let rows = f.values.chunks(f.num_params.max(1)).map(f32_list).collect();
            m.insert("features".into(), Value::Array(rows));
        }
        if let Some(g) = self.grid {
            let mut gm = Map::new();
            gm.insert("width".into(), Value::from(g.width));
            gm.insert("height".into(), Value::from(g.height));
            m.insert("grid".into(), Value::Object(gm));
        }
        if let Some(names) = &self.state_names {
            m.insert(
                "state_names".into(),
                Value::Array(names.iter().map(|n| Value::from(n.as_str())).collect()),
            );
        }
        Value::Object(m)
    }

    /// The CSV token that reads back as action `a`: its name when that is unambiguous and
    /// survives the CSV reader (no comma, newline or surrounding whitespace), else its index.
    fn csv_action_token(&self, a: u8) -> String {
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

/// `v` as a JSON number in the shortest decimal form that reads back as the same `f32`
/// (`null` when not finite).
fn f32_value(v: f32) -> Value {
    let short: f64 = v.to_string().parse().unwrap_or(f64::from(v));
    let d = if short as f32 == v {
        short
    } else {
        f64::from(v)
    };
    Value::from(d)
}

fn f32_list(values: &[f32]) -> Value {
    Value::Array(values.iter().map(|&v| f32_value(v)).collect())
}

/// Reads and validates an MDP file from its bytes; `file` names it in error messages.
pub fn parse_mdp(file: &str, bytes: &[u8]) -> Result<MdpFile, InputError> {
    let ctx = Ctx { file };
    let root = parse_json(ctx, bytes)?;
    let fields = top_object(ctx, &root, MDP_FORMAT, "an MDP", MDP_FIELDS)?;
    fields.require_all(ctx, MDP_REQUIRED)?;

    let gamma = parse_gamma(ctx, fields.get("gamma").unwrap_or(&J::Null))?;
    let actions = parse_actions(ctx, fields.get("actions").unwrap_or(&J::Null))?;
    let num_states = parse_num_states(ctx, fields.get("num_states").unwrap_or(&J::Null))?;
    let (run_end, next, prob) = parse_transitions(
        ctx,
        fields.get("transitions").unwrap_or(&J::Null),
        num_states,
        actions.len(),
    )?;
    let reward = match fields.get("reward") {
        Some(j) => Some(parse_reward(ctx, j, num_states, actions.len())?),
        None => None,
    };
    let features = match fields.get("features") {
        Some(j) => Some(parse_features(ctx, j, num_states)?),
        None => None,
    };
    let grid = match fields.get("grid") {
        Some(j) => Some(parse_grid(ctx, j, num_states)?),
        None => None,
    };
    let state_names = match fields.get("state_names") {
        Some(j) => Some(parse_state_names(ctx, j, num_states)?),
        None => None,
    };
    Ok(MdpFile::assemble(MdpParts {
        gamma,
        actions,
        num_states,
        run_end,
        next,
        prob,
        reward,
        features,
        grid,
        state_names,
    }))
}

/// Reads and validates an MDP file; errors name the file by `path` as given.
pub fn read_mdp(path: &Path) -> Result<MdpFile, InputError> {
    let file = path.display().to_string();
    let bytes = read_bytes(&file, path)?;
    parse_mdp(&file, &bytes)
}

// ---------------------------------------------------------------------------------------------
// Reading input files: regular files and pipes only, up to a size limit

/// The default of the largest input file read ([`max_input_bytes`]): 64 MiB, far above any
/// MDP the solvers handle in reasonable time (a 100 x 100 grid-world is about 2 MB).
pub const DEFAULT_MAX_INPUT_BYTES: u64 = 64 << 20;

static MAX_INPUT_BYTES: AtomicU64 = AtomicU64::new(DEFAULT_MAX_INPUT_BYTES);

/// Sets the largest input file the readers accept, in bytes (the CLI's `--max-input-bytes`).
pub fn set_max_input_bytes(limit: u64) {
    MAX_INPUT_BYTES.store(limit, Ordering::Relaxed);
}

/// The largest input file the readers accept, in bytes.
pub fn max_input_bytes() -> u64 {
    MAX_INPUT_BYTES.load(Ordering::Relaxed)
}

/// What a path is, for messages: `a regular file`, `a pipe`, `a socket`, `a character
/// device`, `a block device`, `a folder` or `a special file`.
pub fn file_kind(meta: &std::fs::Metadata) -> &'static str {
    let kind = meta.file_type();
    if kind.is_file() {
        return "a regular file";
    }
    if kind.is_dir() {
        return "a folder";
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if kind.is_fifo() {
            return "a pipe";
        }
        if kind.is_socket() {
            return "a socket";
        }
        if kind.is_char_device() {
            return "a character device";
        }
        if kind.is_block_device() {
            return "a block device";
        }
    }
    "a special file"
}

/// What an input path is, when it is not something to read (a regular file, a pipe or a
/// socket).
fn refused_kind(meta: &std::fs::Metadata) -> Option<&'static str> {
    match file_kind(meta) {
        "a regular file" | "a pipe" | "a socket" => None,
        other => Some(other),
    }
}

/// Opens `path` for reading: a regular file or a pipe, nothing else (a device such as
/// `/dev/zero` never ends).
pub fn open_input(file: &str, path: &Path) -> Result<File, InputError> {
    let opened = File::open(path)
        .map_err(|e| InputError::new(file, "", format!("cannot read the file: {e}")))?;
    let meta = opened
        .metadata()
        .map_err(|e| InputError::new(file, "", format!("cannot read the file: {e}")))?;
    if let Some(kind) = refused_kind(&meta) {
        return Err(InputError::new(
            file,
            "",
            format!("is {kind}; give a regular file or a pipe"),
        ));
    }
    Ok(opened)
}

/// Reads all of `reader`, at most [`max_input_bytes`]; `file` names it in errors.
pub fn read_limited(file: &str, reader: impl Read) -> Result<Vec<u8>, InputError> {
    let limit = max_input_bytes();
    let mut bytes = Vec::new();
    reader
        .take(limit.saturating_add(1))
        .read_to_end(&mut bytes)
        .map_err(|e| InputError::new(file, "", format!("cannot read the file: {e}")))?;
    if bytes.len() as u64 > limit {
        return Err(too_large(file, limit));
    }
    Ok(bytes)
}

fn too_large(file: &str, limit: u64) -> InputError {
    InputError::new(
        file,
        "",
        format!(
            "larger than the input limit of {limit} bytes; raise it with --max-input-bytes \
             if the file is meant to be this large"
        ),
    )
}

/// Reads a regular file or a pipe up to the size limit.
fn read_bytes(file: &str, path: &Path) -> Result<Vec<u8>, InputError> {
    let opened = open_input(file, path)?;
    let limit = max_input_bytes();
    if opened
        .metadata()
        .is_ok_and(|m| m.is_file() && m.len() > limit)
    {
        return Err(too_large(file, limit));
    }
    read_limited(file, opened)
}

fn parse_gamma(ctx: Ctx<'_>, j: &J) -> Result<f32, InputError> {
    let g = number(ctx, "gamma", j)?;
    if !g.is_finite() || !(0.0..1.0).contains(&g) {
        return Err(ctx.err("gamma", format!("{} is outside 0 <= gamma < 1", fmt_f64(g))));
    }
    let g32 = g as f32;
    if g32 >= 1.0 {
        return Err(ctx.err(
            "gamma",
            format!(
                "{} rounds to 1 as a 32-bit float; gamma must be below 1",
                fmt_f64(g)
            ),
        ));
    }
    Ok(g32)
}

fn parse_actions(ctx: Ctx<'_>, j: &J) -> Result<Vec<String>, InputError> {
    let list = array(ctx, "actions", j, "a list of action names")?;
    if list.is_empty() || list.len() > MAX_ACTIONS {
        return Err(ctx.err(
            "actions",
            format!("has {} names, expected 1 to {MAX_ACTIONS}", list.len()),
        ));
    }
    let mut seen: HashMap<&str, usize> = HashMap::with_capacity(list.len());
    let mut actions = Vec::with_capacity(list.len());
    for (i, item) in list.iter().enumerate() {
        let J::Str(name) = item else {
            return Err(ctx.err(
                format!("actions[{i}]"),
                format!(
                    "expected an action name (a string), found {}",
                    describe(item)
                ),
            ));
        };
        if let Some(first) = seen.insert(name.as_str(), i) {
            return Err(ctx.err(
                format!("actions[{i}]"),
                format!(
                    "duplicate action name {} (also actions[{first}])",
                    quote(name)
                ),
            ));
        }
        actions.push(name.clone());
    }
    Ok(actions)
}

fn parse_num_states(ctx: Ctx<'_>, j: &J) -> Result<usize, InputError> {
    match j {
        J::Int(n) if (1..=MAX_STATES as u64).contains(n) => Ok(*n as usize),
        _ => Err(ctx.err(
            "num_states",
            format!(
                "expected an integer from 1 to {MAX_STATES}, found {}",
                describe(j)
            ),
        )),
    }
}

type Csr = (Vec<u32>, Vec<u16>, Vec<f32>);

fn parse_transitions(
    ctx: Ctx<'_>,
    j: &J,
    num_states: usize,
    num_actions: usize,
) -> Result<Csr, InputError> {
    let states = array(ctx, "transitions", j, "a list with one entry per state")?;
    if states.len() != num_states {
        return Err(ctx.err(
            "transitions",
            format!(
                "has {} entries, expected num_states = {num_states}",
                states.len()
            ),
        ));
    }
    let mut run_end: Vec<u32> = Vec::new();
    let mut next: Vec<u16> = Vec::new();
    let mut prob: Vec<f32> = Vec::new();
    // For merging repeated next states: the row (plus one) where state y was last seen, and
    // its slot in `acc`. Both are `num_states` long, which is checked and small.
    let mut seen_row = vec![0u32; num_states];
    let mut slot = vec![0u32; num_states];
    let mut acc: Vec<f64> = Vec::new();
    let mut row_tag: u32 = 0;

    for (x, entry) in states.iter().enumerate() {
        let lists = match entry {
            J::Arr(lists) => lists,
            other => {
                return Err(ctx.err(
                    format!("transitions[{x}]"),
                    format!(
                        "expected a list of {num_actions} action lists (one per action), found {}",
                        describe(other)
                    ),
                ));
            }
        };
        if lists.len() != num_actions {
            return Err(ctx.err(
                format!("transitions[{x}]"),
                format!(
                    "has {} action lists, expected {num_actions} (one per action)",
                    lists.len()
                ),
            ));
        }
        for (a, list) in lists.iter().enumerate() {
            let pairs = match list {
                J::Arr(pairs) => pairs,
                other => {
                    return Err(ctx.err(
                        format!("transitions[{x}][{a}]"),
                        format!(
                            "expected a list of [next, p] pairs, found {}",
                            describe(other)
                        ),
                    ));
                }
            };
            if pairs.is_empty() {
                return Err(ctx.err(
                    format!("transitions[{x}][{a}]"),
                    "empty list; each action needs at least one [next, p] pair",
                ));
            }
            // Rows number at most 65535 * 255 < u32::MAX, so the tag never wraps.
            row_tag += 1;
            acc.clear();
            let mut sum = 0.0f64;
            for (k, pair) in pairs.iter().enumerate() {
                let field = || format!("transitions[{x}][{a}][{k}]");
                let (y, p) = match pair {
                    J::Arr(v) if v.len() == 2 => (&v[0], &v[1]),
                    other => {
                        return Err(ctx.err(
                            field(),
                            format!(
                                "expected a [next, p] pair (two numbers), found {}",
                                describe(other)
                            ),
                        ));
                    }
                };
                let y = match y {
                    J::Int(y) if *y < num_states as u64 => *y as usize,
                    other => {
                        return Err(ctx.err(
                            field(),
                            format!(
                                "next state must be an integer below num_states = {num_states}, found {}",
                                describe(other)
                            ),
                        ));
                    }
                };
                let p = match p.as_f64() {
                    Some(p) => p,
                    None => {
                        return Err(ctx.err(
                            field(),
                            format!("probability must be a number, found {}", describe(p)),
                        ));
                    }
                };
                if !p.is_finite() || !(0.0..=1.0).contains(&p) {
                    return Err(ctx.err(
                        field(),
                        format!("probability {} is outside [0, 1]", fmt_f64(p)),
                    ));
                }
                sum += p;
                if seen_row[y] == row_tag {
                    acc[slot[y] as usize] += p;
                } else {
                    seen_row[y] = row_tag;
                    slot[y] = acc.len() as u32;
                    acc.push(p);
                    next.push(y as u16);
                }
            }
            if (sum - 1.0).abs() > PROBABILITY_SUM_TOLERANCE {
                return Err(ctx.err(
                    format!("transitions[{x}][{a}]"),
                    format!(
                        "probabilities sum to {}, expected 1 (within {PROBABILITY_SUM_TOLERANCE:e})",
                        fmt_f64(sum)
                    ),
                ));
            }
            prob.extend(acc.iter().map(|&p| (p / sum) as f32));
            let end = u32::try_from(next.len()).map_err(|_| {
                ctx.err(
                    format!("transitions[{x}][{a}]"),
                    "too many [next, p] pairs in the file (more than 2^32 - 1)",
                )
            })?;
            run_end.push(end);
        }
    }
    Ok((run_end, next, prob))
}

fn parse_reward(
    ctx: Ctx<'_>,
    j: &J,
    num_states: usize,
    num_actions: usize,
) -> Result<RewardData, InputError> {
    let rows = array(
        ctx,
        "reward",
        j,
        "a list of num_states numbers or of num_states lists (one number per action)",
    )?;
    if rows.len() != num_states {
        return Err(ctx.err(
            "reward",
            format!(
                "has {} entries, expected num_states = {num_states}",
                rows.len()
            ),
        ));
    }
    let per_action = matches!(rows.first(), Some(J::Arr(_)));
    let mut values = Vec::new();
    for (x, row) in rows.iter().enumerate() {
        match (per_action, row) {
            (true, J::Arr(r)) => {
                if r.len() != num_actions {
                    return Err(ctx.err(
                        format!("reward[{x}]"),
                        format!(
                            "has {} numbers, expected {num_actions} (one per action)",
                            r.len()
                        ),
                    ));
                }
                for (a, v) in r.iter().enumerate() {
                    values.push(finite_f32(ctx, || format!("reward[{x}][{a}]"), v)?);
                }
            }
            (false, J::Arr(_)) => {
                return Err(ctx.err(
                    format!("reward[{x}]"),
                    "expected a number: reward[0] is a number, so this is a state reward",
                ));
            }
            (true, other) => {
                return Err(ctx.err(
                    format!("reward[{x}]"),
                    format!(
                        "expected a list of {num_actions} numbers (reward[0] is a list, so this is a state-action reward), found {}",
                        describe(other)
                    ),
                ));
            }
            (false, v) => values.push(finite_f32(ctx, || format!("reward[{x}]"), v)?),
        }
    }
    Ok(if per_action {
        RewardData::StateAction(values)
    } else {
        RewardData::State(values)
    })
}

fn parse_features(ctx: Ctx<'_>, j: &J, num_states: usize) -> Result<Features, InputError> {
    let rows = array(ctx, "features", j, "a list of num_states rows of numbers")?;
    if rows.len() != num_states {
        return Err(ctx.err(
            "features",
            format!(
                "has {} rows, expected num_states = {num_states}",
                rows.len()
            ),
        ));
    }
    let mut num_params = 0usize;
    let mut values = Vec::new();
    for (x, row) in rows.iter().enumerate() {
        let J::Arr(r) = row else {
            return Err(ctx.err(
                format!("features[{x}]"),
                format!(
                    "expected a row (a list of numbers), found {}",
                    describe(row)
                ),
            ));
        };
        if x == 0 {
            if r.is_empty() {
                return Err(ctx.err("features[0]", "empty row; each row needs P >= 1 numbers"));
            }
            num_params = r.len();
        } else if r.len() != num_params {
            return Err(ctx.err(
                format!("features[{x}]"),
                format!(
                    "has {} numbers, expected {num_params} (the length of features[0])",
                    r.len()
                ),
            ));
        }
        for (k, v) in r.iter().enumerate() {
            values.push(finite_f32(ctx, || format!("features[{x}][{k}]"), v)?);
        }
    }
    Ok(Features { num_params, values })
}

fn parse_grid(ctx: Ctx<'_>, j: &J, num_states: usize) -> Result<Grid, InputError> {
    let fields = object(
        ctx,
        "grid",
        j,
        "an object {\"width\": W, \"height\": H}",
        GRID_FIELDS,
    )?;
    fields.require_all(ctx, GRID_FIELDS)?;
    let side = |name: &str| -> Result<u64, InputError> {
        match fields.get(name) {
            Some(J::Int(n)) if *n >= 1 => Ok(*n),
            other => Err(ctx.err(
                format!("grid.{name}"),
                format!(
                    "expected an integer >= 1, found {}",
                    describe(other.unwrap_or(&J::Null))
                ),
            )),
        }
    };
    let (w, h) = (side("width")?, side("height")?);
    match w.checked_mul(h) {
        Some(n) if n == num_states as u64 => Ok(Grid {
            width: w as usize,
            height: h as usize,
        }),
        Some(n) => Err(ctx.err(
            "grid",
            format!("width * height = {w} * {h} = {n}, expected num_states = {num_states}"),
        )),
        None => Err(ctx.err(
            "grid",
            format!("width * height = {w} * {h} overflows, expected num_states = {num_states}"),
        )),
    }
}

fn parse_state_names(ctx: Ctx<'_>, j: &J, num_states: usize) -> Result<Vec<String>, InputError> {
    let list = array(ctx, "state_names", j, "a list of num_states strings")?;
    if list.len() != num_states {
        return Err(ctx.err(
            "state_names",
            format!(
                "has {} names, expected num_states = {num_states}",
                list.len()
            ),
        ));
    }
    list.iter()
        .enumerate()
        .map(|(x, item)| match item {
            J::Str(s) => Ok(s.clone()),
            other => Err(ctx.err(
                format!("state_names[{x}]"),
                format!("expected a string, found {}", describe(other)),
            )),
        })
        .collect()
}

// ---------------------------------------------------------------------------------------------
// The demonstration file

/// Reads and validates a demonstration against `mdp`: JSON (`active-irl/demo-v1`) when the
/// bytes start (after whitespace) with `{`, else CSV (`state,action` header, one pair per
/// line, action by name or index). `file` names the demonstration in error messages.
pub fn parse_demo(file: &str, bytes: &[u8], mdp: &MdpFile) -> Result<Vec<Pair>, InputError> {
    let ctx = Ctx { file };
    let bytes = strip_bom(bytes);
    match bytes.iter().find(|b| !b.is_ascii_whitespace()) {
        None => Err(ctx.err(
            "",
            "empty file; expected a JSON demonstration or a CSV header line `state,action`",
        )),
        Some(b'{') => parse_demo_json(ctx, bytes, mdp),
        Some(_) => parse_demo_csv(ctx, bytes, mdp),
    }
}

/// Reads and validates a demonstration file (see [`parse_demo`]); errors name the file by
/// `path` as given.
pub fn read_demo(path: &Path, mdp: &MdpFile) -> Result<Vec<Pair>, InputError> {
    let file = path.display().to_string();
    let bytes = read_bytes(&file, path)?;
    parse_demo(&file, &bytes, mdp)
}

/// A demonstration as an `active-irl/demo-v1` JSON object, actions by name (by index when a
/// pair's action is not one of `mdp`'s).
pub fn demo_to_json_value(pairs: &[Pair], mdp: &MdpFile) -> Value {
    let list = pairs
        .iter()
        .map(|p| {
            let action = match mdp.actions.get(p.action as usize) {
                Some(name) => Value::from(name.as_str()),
                None => Value::from(p.action),
            };
            let mut m = Map::new();
            m.insert("state".into(), Value::from(p.state));
            m.insert("action".into(), action);
            Value::Object(m)
        })
        .collect();
    let mut m = Map::new();
    m.insert("format".into(), Value::from(DEMO_FORMAT));
    m.insert("pairs".into(), Value::Array(list));
    Value::Object(m)
}

/// One CSV demonstration line `state,action\n`, the action by name (by index when the name
/// would not read back unchanged, e.g. it holds a comma). For append-only logs that start
/// with [`DEMO_CSV_HEADER`].
pub fn demo_csv_line(pair: Pair, mdp: &MdpFile) -> String {
    format!("{},{}\n", pair.state, mdp.csv_action_token(pair.action))
}

fn parse_demo_json(ctx: Ctx<'_>, bytes: &[u8], mdp: &MdpFile) -> Result<Vec<Pair>, InputError> {
    let root = parse_json(ctx, bytes)?;
    let fields = top_object(ctx, &root, DEMO_FORMAT, "a demonstration", DEMO_FIELDS)?;
    fields.require_all(ctx, DEMO_FIELDS)?;
    let list = array(
        ctx,
        "pairs",
        fields.get("pairs").unwrap_or(&J::Null),
        "a list of {\"state\": x, \"action\": a} objects",
    )?;
    let mut pairs = Vec::with_capacity(list.len());
    for (i, item) in list.iter().enumerate() {
        let prefix = format!("pairs[{i}]");
        let f = object(
            ctx,
            &prefix,
            item,
            "an object {\"state\": x, \"action\": a}",
            PAIR_FIELDS,
        )?;
        f.require_all(ctx, PAIR_FIELDS)?;
        let state = match f.get("state") {
            Some(J::Int(x)) if *x < mdp.num_states as u64 && *x <= u64::from(u16::MAX) => *x as u16,
            other => {
                return Err(ctx.err(
                    format!("{prefix}.state"),
                    format!(
                        "expected a state index below num_states = {}, found {}",
                        mdp.num_states,
                        describe(other.unwrap_or(&J::Null))
                    ),
                ));
            }
        };
        let action = match f.get("action") {
            Some(J::Str(name)) => match mdp
                .actions
                .iter()
                .position(|n| n == name)
                .and_then(|a| u8::try_from(a).ok())
            {
                Some(a) => a,
                None => {
                    return Err(ctx.err(
                        format!("{prefix}.action"),
                        format!(
                            "unknown action name {} (actions: {})",
                            quote(name),
                            list_names(&mdp.actions)
                        ),
                    ));
                }
            },
            Some(J::Int(a)) if *a < mdp.num_actions() as u64 && *a <= u64::from(u8::MAX) => {
                *a as u8
            }
            other => {
                return Err(ctx.err(
                    format!("{prefix}.action"),
                    format!(
                        "expected an action name or an index below {}, found {}",
                        mdp.num_actions(),
                        describe(other.unwrap_or(&J::Null))
                    ),
                ));
            }
        };
        pairs.push(Pair { state, action });
    }
    Ok(pairs)
}

fn parse_demo_csv(ctx: Ctx<'_>, bytes: &[u8], mdp: &MdpFile) -> Result<Vec<Pair>, InputError> {
    let lines = parse_csv_lines(ctx, bytes, mdp, false)?;
    Ok(lines
        .into_iter()
        .filter_map(|(_, entry)| match entry {
            JournalEntry::Answer(pair) => Some(pair),
            JournalEntry::Retract => None,
        })
        .collect())
}

/// One line of an answer journal after its header.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JournalEntry {
    /// An answer `state,action`.
    Answer(Pair),
    /// `retract`: the answer before it (of the same batch of questions) is taken back.
    Retract,
}

/// The line of an answer journal that takes back the answer before it.
pub const RETRACT_LINE: &str = "retract\n";

/// An answer journal (`active --out`), read: the CSV demonstration format plus `retract`
/// lines, and the torn last line a crash mid-write leaves (the bytes after the last newline).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Journal {
    /// Whether the file has its header line (complete).
    pub has_header: bool,
    /// The complete lines after the header: the 1-based line number and the entry.
    pub entries: Vec<(usize, JournalEntry)>,
    /// The bytes after the last newline, when there are any.
    pub torn: Option<TornLine>,
}

/// The last line of a journal when it has no newline.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TornLine {
    /// Its 1-based line number.
    pub line: usize,
    /// Its text (lossy UTF-8).
    pub text: String,
    /// Where the line starts: the length of the file without it.
    pub offset: u64,
    /// What it reads as, when it is a whole line: `Some(None)` for the header, `Some(Some(e))`
    /// for an entry; `None` when it does not parse (it is cut off).
    pub parsed: Option<Option<JournalEntry>>,
}

impl Journal {
    /// The answers that stand after the retractions, in order.
    pub fn answers(&self) -> Vec<Pair> {
        let mut out = Vec::new();
        for (_, entry) in &self.entries {
            match entry {
                JournalEntry::Answer(p) => out.push(*p),
                JournalEntry::Retract => {
                    out.pop();
                }
            }
        }
        out
    }
}

/// Reads an answer journal against `mdp`: the complete lines must be a CSV demonstration
/// whose lines may also be `retract`; the last line, when it has no newline, is returned
/// apart ([`Journal::torn`]) for the caller to complete or cut off. An empty file (or one of
/// whitespace only) is an empty journal without a header. `file` names it in errors.
pub fn parse_journal(file: &str, bytes: &[u8], mdp: &MdpFile) -> Result<Journal, InputError> {
    let ctx = Ctx { file };
    if strip_bom(bytes).iter().find(|b| !b.is_ascii_whitespace()) == Some(&b'{') {
        return Err(ctx.err(
            "",
            "holds JSON; an answer file is CSV (`state,action` lines): give another --out",
        ));
    }
    let complete = bytes
        .iter()
        .rposition(|&b| b == b'\n')
        .map_or(0, |at| at + 1);
    let (head, tail) = bytes.split_at(complete);
    let line = 1 + head.iter().filter(|&&b| b == b'\n').count();
    let has_header = head.iter().any(|b| !b.is_ascii_whitespace());
    let entries = if has_header {
        parse_csv_lines(ctx, head, mdp, true)?
    } else {
        Vec::new()
    };
    let torn = (!tail.is_empty()).then(|| {
        let text = String::from_utf8_lossy(tail).into_owned();
        let parsed = if has_header {
            parse_entry(text.trim(), mdp).ok().map(Some)
        } else {
            header_ok(text.trim()).then_some(None)
        };
        TornLine {
            line,
            text,
            offset: complete as u64,
            parsed,
        }
    });
    Ok(Journal {
        has_header,
        entries,
        torn,
    })
}

fn header_ok(line: &str) -> bool {
    let mut cols = line.split(',').map(str::trim);
    (cols.next(), cols.next(), cols.next()) == (Some("state"), Some("action"), None)
}

/// One line after the header, or what is wrong with it (without the file and line).
fn parse_entry(line: &str, mdp: &MdpFile) -> Result<JournalEntry, String> {
    if line == RETRACT_LINE.trim() {
        return Ok(JournalEntry::Retract);
    }
    let mut cols = line.split(',').map(str::trim);
    let (Some(state), Some(action), None) = (cols.next(), cols.next(), cols.next()) else {
        return Err(format!("expected `state,action`, found {}", quote(line)));
    };
    let state = parse_csv_state(state, mdp.num_states).ok_or_else(|| {
        format!(
            "state {} is not a state index below num_states = {}",
            quote(state),
            mdp.num_states
        )
    })?;
    let action = mdp.action_index(action).ok_or_else(|| {
        format!(
            "unknown action {} (actions: {}; or an index below {})",
            quote(action),
            list_names(&mdp.actions),
            mdp.num_actions()
        )
    })?;
    Ok(JournalEntry::Answer(Pair { state, action }))
}

/// The CSV lines: the header, then one entry per line (`retract` only when `journal`), blank
/// lines only at the end.
fn parse_csv_lines(
    ctx: Ctx<'_>,
    bytes: &[u8],
    mdp: &MdpFile,
    journal: bool,
) -> Result<Vec<(usize, JournalEntry)>, InputError> {
    let bytes = strip_bom(bytes);
    let text = std::str::from_utf8(bytes).map_err(|e| {
        let line = 1 + bytes[..e.valid_up_to()]
            .iter()
            .filter(|&&b| b == b'\n')
            .count();
        ctx.err(format!("line {line}"), "not valid UTF-8")
    })?;
    let mut lines = text.split('\n').enumerate().map(|(i, l)| (i + 1, l.trim()));

    // The header: the first line that is not blank.
    let mut header = None;
    for (n, line) in lines.by_ref() {
        if !line.is_empty() {
            header = Some((n, line));
            break;
        }
    }
    let Some((n, line)) = header else {
        return Err(ctx.err("", "empty file; expected a CSV header line `state,action`"));
    };
    if !header_ok(line) {
        return Err(ctx.err(
            format!("line {n}"),
            format!("expected the header `state,action`, found {}", quote(line)),
        ));
    }

    let mut entries = Vec::new();
    let mut blank: Option<usize> = None;
    for (n, line) in lines {
        if line.is_empty() {
            blank.get_or_insert(n);
            continue;
        }
        if let Some(b) = blank {
            return Err(ctx.err(
                format!("line {b}"),
                "blank line between pairs (only trailing blank lines are allowed)",
            ));
        }
        let entry = parse_entry(line, mdp).map_err(|m| ctx.err(format!("line {n}"), m))?;
        if entry == JournalEntry::Retract && !journal {
            return Err(ctx.err(
                format!("line {n}"),
                "`retract` belongs to answer files of `active --out`, not to demonstrations; \
                 drop the line and the answer before it",
            ));
        }
        entries.push((n, entry));
    }
    Ok(entries)
}

fn parse_csv_state(text: &str, num_states: usize) -> Option<u16> {
    if text.is_empty() || !text.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    let x: u64 = text.parse().ok()?;
    if x < num_states as u64 {
        u16::try_from(x).ok()
    } else {
        None
    }
}

// ---------------------------------------------------------------------------------------------
// A JSON tree that keeps repeated keys (so that they can be reported)

/// A parsed JSON value. Objects keep their entries in file order, repeats included.
#[derive(Debug)]
enum J {
    Null,
    Bool(bool),
    /// A non-negative integer.
    Int(u64),
    /// A negative integer.
    Neg(i64),
    /// Any other number (serde_json never produces a non-finite one).
    Float(f64),
    Str(String),
    Arr(Vec<J>),
    Obj(Vec<(String, J)>),
}

impl J {
    fn as_f64(&self) -> Option<f64> {
        match *self {
            J::Int(v) => Some(v as f64),
            J::Neg(v) => Some(v as f64),
            J::Float(v) => Some(v),
            _ => None,
        }
    }
}

impl<'de> Deserialize<'de> for J {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        deserializer.deserialize_any(JVisitor)
    }
}

struct JVisitor;

impl<'de> Visitor<'de> for JVisitor {
    type Value = J;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("a JSON value")
    }
    fn visit_bool<E: de::Error>(self, v: bool) -> Result<J, E> {
        Ok(J::Bool(v))
    }
    fn visit_i64<E: de::Error>(self, v: i64) -> Result<J, E> {
        Ok(if v >= 0 { J::Int(v as u64) } else { J::Neg(v) })
    }
    fn visit_u64<E: de::Error>(self, v: u64) -> Result<J, E> {
        Ok(J::Int(v))
    }
    fn visit_f64<E: de::Error>(self, v: f64) -> Result<J, E> {
        Ok(J::Float(v))
    }
    fn visit_str<E: de::Error>(self, v: &str) -> Result<J, E> {
        Ok(J::Str(v.to_owned()))
    }
    fn visit_string<E: de::Error>(self, v: String) -> Result<J, E> {
        Ok(J::Str(v))
    }
    fn visit_unit<E: de::Error>(self) -> Result<J, E> {
        Ok(J::Null)
    }
    fn visit_none<E: de::Error>(self) -> Result<J, E> {
        Ok(J::Null)
    }
    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<J, A::Error> {
        // No capacity from a size hint: grow only with the data actually present.
        let mut items = Vec::new();
        while let Some(item) = seq.next_element()? {
            items.push(item);
        }
        Ok(J::Arr(items))
    }
    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<J, A::Error> {
        let mut entries = Vec::new();
        while let Some((key, value)) = map.next_entry::<String, J>()? {
            entries.push((key, value));
        }
        Ok(J::Obj(entries))
    }
}

fn strip_bom(bytes: &[u8]) -> &[u8] {
    bytes.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(bytes)
}

/// Parses JSON (serde_json's depth limit guards the stack); syntax errors keep their line
/// and column.
fn parse_json(ctx: Ctx<'_>, bytes: &[u8]) -> Result<J, InputError> {
    let bytes = strip_bom(bytes);
    if bytes.iter().all(|b| b.is_ascii_whitespace()) {
        return Err(ctx.err("", "empty file; expected a JSON object"));
    }
    serde_json::from_slice::<J>(bytes).map_err(|e| ctx.err("", format!("invalid JSON: {e}")))
}

/// The entries of an object whose keys were checked: no repeats, none unknown.
struct Fields<'a> {
    prefix: String,
    entries: &'a [(String, J)],
}

impl<'a> Fields<'a> {
    fn get(&self, key: &str) -> Option<&'a J> {
        self.entries.iter().find(|(k, _)| k == key).map(|(_, v)| v)
    }

    fn require_all(&self, ctx: Ctx<'_>, required: &[&str]) -> Result<(), InputError> {
        let missing: Vec<&str> = required
            .iter()
            .copied()
            .filter(|k| self.get(k).is_none())
            .collect();
        match missing.split_first() {
            None => Ok(()),
            Some((first, [])) => {
                Err(ctx.err(format!("{}{first}", self.prefix), "missing required field"))
            }
            Some((first, rest)) => Err(ctx.err(
                format!("{}{first}", self.prefix),
                format!(
                    "missing required field (also missing: {})",
                    rest.iter()
                        .map(|k| format!("{}{k}", self.prefix))
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            )),
        }
    }
}

/// Checks that `j` is an object whose keys are distinct and all in `allowed`. `field` names
/// the object (empty at the top level); the keys are reported as `field.key`.
fn object<'a>(
    ctx: Ctx<'_>,
    field: &str,
    j: &'a J,
    expected: &str,
    allowed: &[&str],
) -> Result<Fields<'a>, InputError> {
    let J::Obj(entries) = j else {
        return Err(ctx.err(field, format!("expected {expected}, found {}", describe(j))));
    };
    let prefix = if field.is_empty() {
        String::new()
    } else {
        format!("{field}.")
    };
    check_keys(ctx, &prefix, entries, allowed)?;
    Ok(Fields { prefix, entries })
}

/// The top-level object of a file: checks it is an object, then its `format`, then its keys.
fn top_object<'a>(
    ctx: Ctx<'_>,
    j: &'a J,
    format: &str,
    what: &str,
    allowed: &[&str],
) -> Result<Fields<'a>, InputError> {
    let J::Obj(entries) = j else {
        return Err(ctx.err(
            "",
            format!(
                "expected {what} file (a JSON object with \"format\": \"{format}\"), found {}",
                describe(j)
            ),
        ));
    };
    match entries.iter().find(|(k, _)| k == "format") {
        None => {
            return Err(ctx.err(
                "format",
                format!("missing required field (expected \"{format}\")"),
            ));
        }
        Some((_, J::Str(s))) if s == format => {}
        Some((_, other)) => {
            return Err(ctx.err(
                "format",
                format!("expected \"{format}\", found {}", describe(other)),
            ));
        }
    }
    check_keys(ctx, "", entries, allowed)?;
    Ok(Fields {
        prefix: String::new(),
        entries,
    })
}

fn check_keys(
    ctx: Ctx<'_>,
    prefix: &str,
    entries: &[(String, J)],
    allowed: &[&str],
) -> Result<(), InputError> {
    for (i, (key, _)) in entries.iter().enumerate() {
        if !allowed.contains(&key.as_str()) {
            let hint = match allowed.iter().find(|a| similar(a, key)) {
                Some(a) => format!("did you mean \"{a}\"? "),
                None => String::new(),
            };
            return Err(ctx.err(
                format!("{prefix}{key}"),
                format!("unknown field ({hint}allowed: {})", allowed.join(", ")),
            ));
        }
        if entries[..i].iter().any(|(k, _)| k == key) {
            return Err(ctx.err(format!("{prefix}{key}"), "field given more than once"));
        }
    }
    Ok(())
}

/// Whether two names are within edit distance 2 (for "did you mean" hints).
fn similar(a: &str, b: &str) -> bool {
    let (a, b): (Vec<char>, Vec<char>) = (a.chars().collect(), b.chars().collect());
    if a.len().abs_diff(b.len()) > 2 || b.len() > 64 {
        return false;
    }
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.iter().enumerate() {
        let mut cur = vec![i + 1; b.len() + 1];
        for (k, cb) in b.iter().enumerate() {
            let cost = usize::from(ca != cb);
            cur[k + 1] = (prev[k] + cost).min(prev[k + 1] + 1).min(cur[k] + 1);
        }
        prev = cur;
    }
    prev[b.len()] <= 2
}

fn array<'a>(ctx: Ctx<'_>, field: &str, j: &'a J, expected: &str) -> Result<&'a [J], InputError> {
    match j {
        J::Arr(items) => Ok(items),
        other => Err(ctx.err(
            field,
            format!("expected {expected}, found {}", describe(other)),
        )),
    }
}

fn number(ctx: Ctx<'_>, field: &str, j: &J) -> Result<f64, InputError> {
    j.as_f64()
        .ok_or_else(|| ctx.err(field, format!("expected a number, found {}", describe(j))))
}

/// Checks that `values` has `expected` entries (`shape` names the count in the message) and
/// that every one is finite.
fn check_values(
    ctx: Ctx<'_>,
    field: &str,
    values: &[f32],
    expected: usize,
    shape: &str,
) -> Result<(), InputError> {
    if values.len() != expected {
        return Err(ctx.err(
            field,
            format!(
                "has {} numbers, expected {shape} = {expected}",
                values.len()
            ),
        ));
    }
    match values.iter().position(|v| !v.is_finite()) {
        Some(at) => Err(ctx.err(format!("{field}[{at}]"), "not a finite number")),
        None => Ok(()),
    }
}

/// A number that is finite as an `f32` too (so `1e300` is rejected).
fn finite_f32(ctx: Ctx<'_>, field: impl Fn() -> String, j: &J) -> Result<f32, InputError> {
    let Some(v) = j.as_f64() else {
        return Err(ctx.err(field(), format!("expected a number, found {}", describe(j))));
    };
    let v32 = v as f32;
    if !v.is_finite() || !v32.is_finite() {
        return Err(ctx.err(
            field(),
            format!(
                "{} is not a finite 32-bit float (its magnitude must be below {:e})",
                fmt_f64(v),
                f32::MAX
            ),
        ));
    }
    Ok(v32)
}

fn fmt_f64(v: f64) -> String {
    if v != 0.0 && (v.abs() >= 1e16 || v.abs() < 1e-6) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// A short description of a JSON value for messages.
fn describe(j: &J) -> String {
    match j {
        J::Null => "null".into(),
        J::Bool(b) => b.to_string(),
        J::Int(v) => v.to_string(),
        J::Neg(v) => v.to_string(),
        J::Float(v) => fmt_f64(*v),
        J::Str(s) => format!("the string {}", quote(s)),
        J::Arr(v) => format!("a list of {} items", v.len()),
        J::Obj(_) => "an object".into(),
    }
}

/// `s` in double quotes, escaped, cut to a readable length.
fn quote(s: &str) -> String {
    const MAX: usize = 40;
    let mut cut: String = s.chars().take(MAX).collect();
    if cut.len() < s.len() {
        cut.push_str("...");
    }
    format!("{cut:?}")
}

fn list_names(names: &[String]) -> String {
    const MAX: usize = 12;
    let mut out: Vec<String> = names.iter().take(MAX).map(|n| quote(n)).collect();
    if names.len() > MAX {
        out.push(format!("... ({} in all)", names.len()));
    }
    out.join(", ")
}

// ---------------------------------------------------------------------------------------------

#[cfg(test)]
mod tests {
    use super::*;

    const SMALL: &str = r#"{
        "format": "active-irl/mdp-v1",
        "gamma": 0.9,
        "actions": ["N", "S"],
        "num_states": 2,
        "transitions": [
            [[[1, 0.6], [0, 0.4]], [[0, 1]]],
            [[[1, 0.5], [0, 0.25], [1, 0.25]], [[0, 0.9999999]]]
        ],
        "reward": [[0, 1], [2, 3]],
        "features": [[1, 0], [0, 1]],
        "grid": {"width": 1, "height": 2},
        "state_names": ["a", "b"]
    }"#;

    fn small() -> MdpFile {
        parse_mdp("small.json", SMALL.as_bytes()).expect("valid")
    }

    fn small_with(key: &str, value: &str) -> String {
        let mut v: serde_json::Value = serde_json::from_str(SMALL).unwrap();
        v[key] = serde_json::from_str(value).unwrap();
        v.to_string()
    }

    fn err_of(text: &str) -> InputError {
        parse_mdp("m.json", text.as_bytes()).expect_err("must be rejected")
    }

    #[test]
    fn csr_layout_merge_and_renormalise() {
        let m = small();
        assert_eq!(m.num_actions(), 2);
        assert_eq!(m.run_end, vec![2, 3, 5, 6]);
        assert_eq!(m.next, vec![1, 0, 0, 1, 0, 0]);
        assert_eq!(m.prob[..3], [0.6, 0.4, 1.0]);
        // [1, 0.5] and [1, 0.25] merged, first appearance first.
        assert_eq!(m.prob[3..5], [0.75, 0.25]);
        assert_eq!(m.prob[5], 1.0);
        assert_eq!(
            m.reward,
            Some(RewardData::StateAction(vec![0.0, 1.0, 2.0, 3.0]))
        );
        assert_eq!(
            m.reward.as_ref().map(RewardData::kind),
            Some(RewardKind::StateAction)
        );
        assert_eq!(
            m.features,
            Some(Features {
                num_params: 2,
                values: vec![1.0, 0.0, 0.0, 1.0]
            })
        );
        assert_eq!(
            m.grid,
            Some(Grid {
                width: 1,
                height: 2
            })
        );
        let mdp = m.mdp().expect("core accepts it");
        assert_eq!(mdp.num_states(), 2);
        assert!((mdp.gamma() - 0.9).abs() < 1e-7);
    }

    #[test]
    fn names_and_indices() {
        let m = small();
        assert_eq!(m.action_index("N"), Some(0));
        assert_eq!(m.action_index("S"), Some(1));
        assert_eq!(m.action_index("1"), Some(1));
        assert_eq!(m.action_index("2"), None);
        assert_eq!(m.action_index("+1"), None);
        assert_eq!(m.action_index(""), None);
        assert_eq!(m.action_index("99999999999999999999999"), None);
        assert_eq!(m.state_name(1), "b");
        assert_eq!(m.state_name(7), "7");
        let mut no_names = m.clone();
        no_names.state_names = None;
        assert_eq!(no_names.state_name(1), "1");
    }

    #[test]
    fn a_name_that_looks_like_an_index_wins() {
        let text = small_with("actions", r#"["1", "0"]"#);
        let m = parse_mdp("m.json", text.as_bytes()).unwrap();
        assert_eq!(m.action_index("1"), Some(0));
        assert_eq!(m.action_index("0"), Some(1));
        let line = demo_csv_line(
            Pair {
                state: 1,
                action: 0,
            },
            &m,
        );
        assert_eq!(line, "1,1\n");
        let demo = format!("{DEMO_CSV_HEADER}{line}");
        assert_eq!(
            parse_demo("d.csv", demo.as_bytes(), &m).unwrap(),
            vec![Pair {
                state: 1,
                action: 0
            }]
        );
    }

    #[test]
    fn csv_line_falls_back_to_index_for_unsafe_names() {
        let text = small_with("actions", r#"["a,b", " c"]"#);
        let m = parse_mdp("m.json", text.as_bytes()).unwrap();
        assert_eq!(
            demo_csv_line(
                Pair {
                    state: 0,
                    action: 0
                },
                &m
            ),
            "0,0\n"
        );
        assert_eq!(
            demo_csv_line(
                Pair {
                    state: 1,
                    action: 1
                },
                &m
            ),
            "1,1\n"
        );
    }

    #[test]
    fn display_with_and_without_field() {
        let e = InputError::new("f.json", "gamma", "bad");
        assert_eq!(e.to_string(), "f.json: gamma: bad");
        let e = InputError::new("f.json", "", "bad");
        assert_eq!(e.to_string(), "f.json: bad");
    }

    #[test]
    fn syntax_errors_keep_the_position() {
        let e = err_of("{\n  \"format\": \"active-irl/mdp-v1\",\n  \"gamma\": 0.9,,\n}");
        assert_eq!(e.field, "");
        assert!(e.message.contains("line 3"), "{e}");
        assert!(e.to_string().starts_with("m.json: "), "{e}");
    }

    #[test]
    fn empty_and_non_object_files() {
        assert!(err_of("").message.contains("empty"));
        assert!(err_of(" \n\t").message.contains("empty"));
        assert!(err_of("[1, 2]").message.contains("a list of 2 items"));
        assert!(err_of("null").message.contains("null"));
    }

    #[test]
    fn repeated_key_is_rejected() {
        let text = SMALL.replacen("\"gamma\": 0.9,", "\"gamma\": 0.9, \"gamma\": 0.5,", 1);
        let e = err_of(&text);
        assert_eq!(e.field, "gamma");
        assert!(e.message.contains("more than once"), "{e}");
        let text = small_with("grid", r#"{"width": 1, "height": 2}"#).replacen(
            "\"height\":2",
            "\"height\":2,\"height\":2",
            1,
        );
        assert_eq!(err_of(&text).field, "grid.height");
    }

    #[test]
    fn unknown_field_suggests_a_name() {
        let text = SMALL.replacen("\"gamma\"", "\"gammma\"", 1);
        let e = err_of(&text);
        assert_eq!(e.field, "gammma");
        assert!(e.message.contains("did you mean \"gamma\""), "{e}");
    }

    #[test]
    fn missing_fields_are_all_named() {
        let e = err_of(r#"{"format": "active-irl/mdp-v1", "gamma": 0.5}"#);
        assert_eq!(e.field, "actions");
        assert!(e.message.contains("num_states"), "{e}");
        assert!(e.message.contains("transitions"), "{e}");
        let e = err_of(r#"{"gamma": 0.5}"#);
        assert_eq!(e.field, "format");
    }

    #[test]
    fn gamma_that_rounds_to_one_in_f32() {
        let e = err_of(&small_with("gamma", "0.99999999999"));
        assert_eq!(e.field, "gamma");
        assert!(e.message.contains("32-bit"), "{e}");
        assert_eq!(err_of(&small_with("gamma", "-0.1")).field, "gamma");
        assert_eq!(err_of(&small_with("gamma", "\"0.5\"")).field, "gamma");
    }

    #[test]
    fn pair_shape_and_types() {
        let set = |t: &str| small_with("transitions", t);
        let e = err_of(&set(r#"[[[[1, 0.5, 3]], [[0, 1]]], [[[0, 1]], [[0, 1]]]]"#));
        assert_eq!(e.field, "transitions[0][0][0]");
        let e = err_of(&set(r#"[[[[1.0, 1]], [[0, 1]]], [[[0, 1]], [[0, 1]]]]"#));
        assert_eq!(e.field, "transitions[0][0][0]");
        let e = err_of(&set(r#"[[[[-1, 1]], [[0, 1]]], [[[0, 1]], [[0, 1]]]]"#));
        assert_eq!(e.field, "transitions[0][0][0]");
        let e = err_of(&set(r#"[[[[0, 1]], [[0, "1"]]], [[[0, 1]], [[0, 1]]]]"#));
        assert_eq!(e.field, "transitions[0][1][0]");
        let e = err_of(&set(r#"[[[[0, 1]], 5], [[[0, 1]], [[0, 1]]]]"#));
        assert_eq!(e.field, "transitions[0][1]");
        let e = err_of(&set(r#"[[[[0, 1]], [[0, 1]]], {}]"#));
        assert_eq!(e.field, "transitions[1]");
    }

    #[test]
    fn reward_kinds_mixed() {
        assert_eq!(
            err_of(&small_with("reward", "[1, [1, 2]]")).field,
            "reward[1]"
        );
        assert_eq!(
            err_of(&small_with("reward", "[[1, 2], 1]")).field,
            "reward[1]"
        );
        assert_eq!(
            err_of(&small_with("reward", "[1, null]")).field,
            "reward[1]"
        );
        let m = parse_mdp("m.json", small_with("reward", "[1, -2.5]").as_bytes()).unwrap();
        assert_eq!(m.reward, Some(RewardData::State(vec![1.0, -2.5])));
    }

    #[test]
    fn grid_sides_and_overflow() {
        let e = err_of(&small_with("grid", r#"{"width": 0, "height": 2}"#));
        assert_eq!(e.field, "grid.width");
        let e = err_of(&small_with(
            "grid",
            r#"{"width": 18446744073709551615, "height": 2}"#,
        ));
        assert_eq!(e.field, "grid");
        assert!(e.message.contains("overflows"), "{e}");
        let e = err_of(&small_with("grid", r#"{"width": 1}"#));
        assert_eq!(e.field, "grid.height");
        let e = err_of(&small_with(
            "grid",
            r#"{"width": 1, "height": 2, "depth": 1}"#,
        ));
        assert_eq!(e.field, "grid.depth");
    }

    #[test]
    fn to_json_value_round_trips() {
        let m = small();
        let bytes = serde_json::to_vec(&m.to_json_value()).unwrap();
        let back = parse_mdp("back.json", &bytes).unwrap();
        assert_eq!(back, m);
        // Short decimals, not the f64 expansion of the f32.
        assert!(String::from_utf8(bytes).unwrap().contains("0.6"));
    }

    #[test]
    fn to_json_value_never_panics_on_inconsistent_fields() {
        let mut m = small();
        m.run_end = vec![100, 1];
        m.num_states = 3;
        m.reward = Some(RewardData::StateAction(vec![f32::NAN]));
        let v = m.to_json_value();
        assert!(v.is_object());
        assert!(parse_mdp("x.json", v.to_string().as_bytes()).is_err());
    }

    #[test]
    fn demo_json_and_csv() {
        let m = small();
        let json = br#"{"format": "active-irl/demo-v1", "pairs": [{"state": 1, "action": "S"}, {"action": 0, "state": 0}]}"#;
        let expect = vec![
            Pair {
                state: 1,
                action: 1,
            },
            Pair {
                state: 0,
                action: 0,
            },
        ];
        assert_eq!(parse_demo("d.json", json, &m).unwrap(), expect);
        let csv = b"\xEF\xBB\xBF state , action \r\n1,S\r\n 0 , 0 \r\n\r\n\n";
        assert_eq!(parse_demo("d.csv", csv, &m).unwrap(), expect);
        let back = demo_to_json_value(&expect, &m).to_string();
        assert_eq!(parse_demo("d.json", back.as_bytes(), &m).unwrap(), expect);
        let lines: String = expect.iter().map(|&p| demo_csv_line(p, &m)).collect();
        assert_eq!(lines, "1,S\n0,N\n");
        assert!(parse_demo("d.csv", b"state,action", &m).unwrap().is_empty());
        let empty = br#"{"format": "active-irl/demo-v1", "pairs": []}"#;
        assert!(parse_demo("d.json", empty, &m).unwrap().is_empty());
    }

    #[test]
    fn demo_errors() {
        let m = small();
        let e = |bytes: &[u8]| parse_demo("d", bytes, &m).expect_err("must be rejected");
        assert_eq!(e(b"").field, "");
        assert_eq!(e(b"state,action\n0,N\n\n1,S\n").field, "line 3");
        assert_eq!(e(b"state,action\n0\n").field, "line 2");
        assert_eq!(e(b"state,action\n0,N,1\n").field, "line 2");
        assert_eq!(e(b"state,action\n-1,N\n").field, "line 2");
        assert_eq!(e(b"state,action\n0,\xFF\n").field, "line 2");
        assert_eq!(e(b"action,state\n").field, "line 1");
        let j = |s: &str| e(s.as_bytes()).field;
        assert_eq!(j(r#"{"pairs": []}"#), "format");
        assert_eq!(j(r#"{"format": "active-irl/demo-v1"}"#), "pairs");
        assert_eq!(
            j(r#"{"format": "active-irl/demo-v1", "pairs": [{"state": 0}]}"#),
            "pairs[0].action"
        );
        assert_eq!(
            j(
                r#"{"format": "active-irl/demo-v1", "pairs": [{"state": 0, "action": "N", "x": 1}]}"#
            ),
            "pairs[0].x"
        );
        assert_eq!(
            j(r#"{"format": "active-irl/demo-v1", "pairs": [{"state": 0, "action": "1"}]}"#),
            "pairs[0].action"
        );
        assert_eq!(
            j(r#"{"format": "active-irl/demo-v1", "pairs": [{"state": 0.0, "action": 1}]}"#),
            "pairs[0].state"
        );
        assert_eq!(
            j(r#"{"format": "active-irl/demo-v1", "pairs": [7]}"#),
            "pairs[0]"
        );
    }

    #[test]
    fn similar_names() {
        assert!(similar("gamma", "gammma"));
        assert!(similar("reward", "rewrd"));
        assert!(!similar("gamma", "features"));
    }
}
