//! The reader of an MDP file's `transitions`: the CSR arrays of [`MdpFile`](super::MdpFile),
//! with the repeated next states of one list merged and each list renormalised.

use active_irl_core::mdp::{MAX_ACTIONS, MAX_WIDE_STATES};

use super::json::{JsonValue, array, describe};
use super::json_transitions::{ActionList, NumberPair, StateEntry, Transitions};
use super::{ErrorContext, InputError, PROBABILITY_SUM_TOLERANCE, fmt_f64};

/// The CSR arrays `(run_end, next, prob)` of the transitions.
pub type CsrArrays = (Vec<u32>, Vec<u32>, Vec<f32>);

/// Reads `transitions`: one entry per state, each a list of `num_actions` lists of
/// `[next, p]` pairs, in the compact form of the reader or as JSON, the same checks either way.
pub(super) fn parse_transitions(
    context: ErrorContext<'_>,
    value: &Transitions,
    num_states: usize,
    num_actions: usize,
) -> Result<CsrArrays, InputError> {
    let states = match value {
        Transitions::States(states) => states,
        Transitions::Json(value) => {
            return parse_json_transitions(context, value, num_states, num_actions);
        }
    };
    check_state_count(context, states.len(), num_states)?;
    let mut csr = CsrBuilder::new(num_states);
    for (x, entry) in states.iter().enumerate() {
        let lists = match entry {
            StateEntry::Lists(lists) => lists,
            StateEntry::Json(entry) => {
                let lists = action_lists(context, x, entry, num_actions)?;
                csr.push_json_lists(context, x, lists)?;
                continue;
            }
        };
        check_action_count(context, x, lists.len(), num_actions)?;
        for (a, list) in lists.iter().enumerate() {
            match list {
                ActionList::Pairs(pairs) => csr.push_pairs(context, (x, a), pairs)?,
                ActionList::Json(list) => csr.push_list(context, (x, a), list)?,
            }
        }
    }
    Ok((csr.run_end, csr.next, csr.prob))
}

/// [`parse_transitions`] of a `transitions` held as JSON.
fn parse_json_transitions(
    context: ErrorContext<'_>,
    value: &JsonValue,
    num_states: usize,
    num_actions: usize,
) -> Result<CsrArrays, InputError> {
    let states = array(
        context,
        "transitions",
        value,
        "a list with one entry per state",
    )?;
    check_state_count(context, states.len(), num_states)?;
    let mut csr = CsrBuilder::new(num_states);
    for (x, entry) in states.iter().enumerate() {
        let lists = action_lists(context, x, entry, num_actions)?;
        csr.push_json_lists(context, x, lists)?;
    }
    Ok((csr.run_end, csr.next, csr.prob))
}

/// `transitions` has `len` entries, one per state.
fn check_state_count(
    context: ErrorContext<'_>,
    len: usize,
    num_states: usize,
) -> Result<(), InputError> {
    if len != num_states {
        return Err(context.err(
            "transitions",
            format!("has {len} entries, expected num_states = {num_states}"),
        ));
    }
    Ok(())
}

/// `transitions[x]` has `len` action lists, one per action.
fn check_action_count(
    context: ErrorContext<'_>,
    x: usize,
    len: usize,
    num_actions: usize,
) -> Result<(), InputError> {
    if len != num_actions {
        return Err(context.err(
            format!("transitions[{x}]"),
            format!("has {len} action lists, expected {num_actions} (one per action)"),
        ));
    }
    Ok(())
}

/// The action lists of state `x`: `num_actions` of them.
fn action_lists<'a>(
    context: ErrorContext<'_>,
    x: usize,
    entry: &'a JsonValue,
    num_actions: usize,
) -> Result<&'a [JsonValue], InputError> {
    let lists = match entry {
        JsonValue::Arr(lists) => lists,
        other => {
            return Err(context.err(
                format!("transitions[{x}]"),
                format!(
                    "expected a list of {num_actions} action lists (one per action), found {}",
                    describe(other)
                ),
            ));
        }
    };
    check_action_count(context, x, lists.len(), num_actions)?;
    Ok(lists)
}

/// The CSR arrays as they grow, one list (row) at a time, and what merges the repeated next
/// states of the list being read.
struct CsrBuilder {
    num_states: usize,
    run_end: Vec<u32>,
    next: Vec<u32>,
    prob: Vec<f32>,
    /// The row tag (the row plus one) where state `y` was last seen in a list.
    seen_row: Vec<u32>,
    /// The slot of state `y` in `merged`, in the row where it was last seen.
    slot: Vec<u32>,
    /// The summed probability of each distinct next state of the current row.
    merged: Vec<f64>,
    /// The current row plus one.
    row_tag: u32,
    /// The sum of the current row's probabilities as given.
    sum: f64,
}

impl CsrBuilder {
    /// Empty arrays; the merge scratch is `num_states` long, which is checked and small.
    fn new(num_states: usize) -> Self {
        CsrBuilder {
            num_states,
            run_end: Vec::new(),
            next: Vec::new(),
            prob: Vec::new(),
            seen_row: vec![0u32; num_states],
            slot: vec![0u32; num_states],
            merged: Vec::new(),
            row_tag: 0,
            sum: 0.0,
        }
    }

    /// Reads the list of state `x`, action `a` and appends its row.
    fn push_list(
        &mut self,
        context: ErrorContext<'_>,
        (x, a): (usize, usize),
        list: &JsonValue,
    ) -> Result<(), InputError> {
        let pairs = match list {
            JsonValue::Arr(pairs) => pairs,
            other => {
                return Err(context.err(
                    format!("transitions[{x}][{a}]"),
                    format!(
                        "expected a list of [next, p] pairs, found {}",
                        describe(other)
                    ),
                ));
            }
        };
        check_not_empty(context, (x, a), pairs.len())?;
        self.start_row();
        for (k, pair) in pairs.iter().enumerate() {
            let field = || format!("transitions[{x}][{a}][{k}]");
            let (y, p) = parse_pair(context, field, pair, self.num_states)?;
            self.add(y, p);
        }
        self.end_row(context, || format!("transitions[{x}][{a}]"))
    }

    /// Reads the action lists of state `x`, given as JSON, and appends their rows.
    fn push_json_lists(
        &mut self,
        context: ErrorContext<'_>,
        x: usize,
        lists: &[JsonValue],
    ) -> Result<(), InputError> {
        for (a, list) in lists.iter().enumerate() {
            self.push_list(context, (x, a), list)?;
        }
        Ok(())
    }

    /// [`push_list`](Self::push_list) of a list read in the compact form.
    fn push_pairs(
        &mut self,
        context: ErrorContext<'_>,
        (x, a): (usize, usize),
        pairs: &[NumberPair],
    ) -> Result<(), InputError> {
        check_not_empty(context, (x, a), pairs.len())?;
        self.start_row();
        for (k, pair) in pairs.iter().enumerate() {
            let field = || format!("transitions[{x}][{a}][{k}]");
            let next = JsonValue::Int(pair.next.into());
            let prob = JsonValue::Float(pair.prob);
            let (y, p) = check_pair(context, field, (&next, &prob), self.num_states)?;
            self.add(y, p);
        }
        self.end_row(context, || format!("transitions[{x}][{a}]"))
    }

    /// Starts a row: no next state yet.
    fn start_row(&mut self) {
        // Rows number at most 65535 * 255 < u32::MAX, so the tag never wraps.
        self.row_tag += 1;
        self.merged.clear();
        self.sum = 0.0;
    }

    /// Adds the pair `(y, p)`, checked, to the current row.
    fn add(&mut self, y: usize, p: f64) {
        self.sum += p;
        self.merge(y, p);
    }

    /// Ends the current row (`field` names it): its probabilities must sum to one; they are
    /// renormalised in `f64` and cast to `f32`.
    fn end_row(
        &mut self,
        context: ErrorContext<'_>,
        field: impl Fn() -> String,
    ) -> Result<(), InputError> {
        let sum = self.sum;
        if (sum - 1.0).abs() > PROBABILITY_SUM_TOLERANCE {
            return Err(context.err(
                field(),
                format!(
                    "probabilities sum to {}, expected 1 (within {PROBABILITY_SUM_TOLERANCE:e})",
                    fmt_f64(sum)
                ),
            ));
        }
        self.prob
            .extend(self.merged.iter().map(|&p| (p / sum) as f32));
        let end = u32::try_from(self.next.len())
            .map_err(|_| context.err(field(), "too many [next, p] pairs (more than 2^32 - 1)"))?;
        self.run_end.push(end);
        Ok(())
    }

    /// Adds `p` to next state `y` of the current row: to its slot when the row has it,
    /// else as a new pair.
    fn merge(&mut self, y: usize, p: f64) {
        if self.seen_row[y] == self.row_tag {
            self.merged[self.slot[y] as usize] += p;
        } else {
            self.seen_row[y] = self.row_tag;
            self.slot[y] = self.merged.len() as u32;
            self.merged.push(p);
            self.next.push(y as u32);
        }
    }
}

/// One `[next, p]` pair: a next state below `num_states` and a probability in `[0, 1]`.
fn parse_pair(
    context: ErrorContext<'_>,
    field: impl Fn() -> String,
    pair: &JsonValue,
    num_states: usize,
) -> Result<(usize, f64), InputError> {
    match pair {
        JsonValue::Arr(v) if v.len() == 2 => check_pair(context, field, (&v[0], &v[1]), num_states),
        other => Err(context.err(
            field(),
            format!(
                "expected a [next, p] pair (two numbers), found {}",
                describe(other)
            ),
        )),
    }
}

/// The two items of a `[next, p]` pair: a next state below `num_states` and a probability
/// in `[0, 1]`.
fn check_pair(
    context: ErrorContext<'_>,
    field: impl Fn() -> String,
    (y, p): (&JsonValue, &JsonValue),
    num_states: usize,
) -> Result<(usize, f64), InputError> {
    let y = match y {
        JsonValue::Int(y) if *y < num_states as u64 => *y as usize,
        other => {
            return Err(context.err(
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
            return Err(context.err(
                field(),
                format!("probability must be a number, found {}", describe(p)),
            ));
        }
    };
    if !p.is_finite() || !(0.0..=1.0).contains(&p) {
        return Err(context.err(
            field(),
            format!("probability {} is outside [0, 1]", fmt_f64(p)),
        ));
    }
    Ok((y, p))
}

/// An action list has at least one pair.
fn check_not_empty(
    context: ErrorContext<'_>,
    (x, a): (usize, usize),
    len: usize,
) -> Result<(), InputError> {
    if len == 0 {
        return Err(context.err(
            format!("transitions[{x}][{a}]"),
            "empty list; each action needs at least one [next, p] pair",
        ));
    }
    Ok(())
}

/// Transitions given row by row, each row as `(next, p)` pairs in `f64` (the arrays of a
/// program rather than a file's JSON), checked and merged as the reader checks and merges a
/// file's lists: each next state below `num_states`, each probability in `[0, 1]`, each row
/// summing to one within [`PROBABILITY_SUM_TOLERANCE`], repeated next states merged and the
/// row renormalised in `f64`. The rows come in the file's order, `x * A + a`; errors name
/// `file` and the row's field as the caller names it.
pub struct TransitionRows {
    csr: CsrBuilder,
    file: String,
}

impl TransitionRows {
    /// No rows yet, for `num_states` states and `num_actions` actions (each checked against
    /// the format's limits).
    pub fn new(file: &str, num_states: usize, num_actions: usize) -> Result<Self, InputError> {
        let context = ErrorContext { file };
        if !(1..=MAX_WIDE_STATES).contains(&num_states) {
            return Err(context.err(
                "num_states",
                format!("{num_states} is outside 1 to {MAX_WIDE_STATES}"),
            ));
        }
        if !(1..=MAX_ACTIONS).contains(&num_actions) {
            return Err(context.err(
                "actions",
                format!("{num_actions} actions, expected 1 to {MAX_ACTIONS}"),
            ));
        }
        Ok(TransitionRows {
            csr: CsrBuilder::new(num_states),
            file: file.to_string(),
        })
    }

    /// Appends the next row, its pairs `(next, p)`; `field` names it in errors.
    pub fn push_row(&mut self, field: &str, pairs: &[(i64, f64)]) -> Result<(), InputError> {
        let context = ErrorContext { file: &self.file };
        let num_states = self.csr.num_states;
        if pairs.is_empty() {
            return Err(context.err(
                field,
                "no next state; each row needs probabilities summing to 1",
            ));
        }
        self.csr.start_row();
        for &(y, p) in pairs {
            let y = usize::try_from(y)
                .ok()
                .filter(|&y| y < num_states)
                .ok_or_else(|| {
                    context.err(field, format!("next state {y} is not in 0..{num_states}"))
                })?;
            if !p.is_finite() || !(0.0..=1.0).contains(&p) {
                return Err(context.err(
                    field,
                    format!(
                        "probability {} (to state {y}) is outside [0, 1]",
                        fmt_f64(p)
                    ),
                ));
            }
            self.csr.add(y, p);
        }
        self.csr.end_row(context, || field.to_string())
    }

    /// The CSR arrays `(run_end, next, prob)` of the rows pushed.
    pub fn finish(self) -> CsrArrays {
        (self.csr.run_end, self.csr.next, self.csr.prob)
    }
}
