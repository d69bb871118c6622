//! The reader of the MDP file (`active-irl/mdp-v1`, JSON).

use std::collections::HashMap;
use std::path::Path;

use active_irl_core::mdp::{MAX_ACTIONS, MAX_WIDE_STATES};

use super::json::{JsonValue, array, describe, finite_f32, number, object, top_object};
use super::json_transitions::{MdpJson, Transitions, parse_mdp_json};
use super::limits::read_bytes;
use super::mdp_parts::{action_count_error, duplicate_action_error, state_names_count_error};
use super::mdp_transitions::parse_transitions;
use super::{
    ErrorContext, Features, Grid, InputError, MDP_FORMAT, MdpFile, MdpParts, RewardData, fmt_f64,
};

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
const GRID_FIELDS: &[&str] = &["width", "height"];

/// Reads and validates an MDP file from its bytes; `file` names it in error messages.
pub fn parse_mdp(file: &str, bytes: &[u8]) -> Result<MdpFile, InputError> {
    let context = ErrorContext { file };
    let MdpJson { root, transitions } = parse_mdp_json(context, bytes)?;
    let fields = top_object(context, &root, MDP_FORMAT, "an MDP", MDP_FIELDS)?;
    fields.require_all(context, MDP_REQUIRED)?;

    let gamma = parse_gamma(context, fields.get("gamma").unwrap_or(&JsonValue::Null))?;
    let actions = parse_actions(context, fields.get("actions").unwrap_or(&JsonValue::Null))?;
    let num_states = parse_num_states(
        context,
        fields.get("num_states").unwrap_or(&JsonValue::Null),
    )?;
    // `fields` holds a `null` for `transitions`, which was read beside them.
    let transitions = transitions.unwrap_or(Transitions::Json(JsonValue::Null));
    let (run_end, next, prob) =
        parse_transitions(context, &transitions, num_states, actions.len())?;
    drop(transitions);
    let reward = match fields.get("reward") {
        Some(value) => Some(parse_reward(context, value, num_states, actions.len())?),
        None => None,
    };
    let features = match fields.get("features") {
        Some(value) => Some(parse_features(context, value, num_states)?),
        None => None,
    };
    let grid = match fields.get("grid") {
        Some(value) => Some(parse_grid(context, value, num_states)?),
        None => None,
    };
    let state_names = match fields.get("state_names") {
        Some(value) => Some(parse_state_names(context, value, num_states)?),
        None => None,
    };
    // The JSON's own checks above name the exact field; the parts then pass the checks that
    // every MDP file passes, however it is built.
    MdpFile::from_parts(
        file,
        MdpParts {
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
        },
    )
}

/// Reads and validates an MDP file; errors name the file by `path` as given.
pub fn read_mdp(path: &Path) -> Result<MdpFile, InputError> {
    let file = path.display().to_string();
    let bytes = read_bytes(&file, path)?;
    parse_mdp(&file, &bytes)
}

fn parse_gamma(context: ErrorContext<'_>, value: &JsonValue) -> Result<f32, InputError> {
    let gamma = number(context, "gamma", value)?;
    if !gamma.is_finite() || !(0.0..1.0).contains(&gamma) {
        return Err(context.err(
            "gamma",
            format!("{} is outside 0 <= gamma < 1", fmt_f64(gamma)),
        ));
    }
    let gamma32 = gamma as f32;
    if gamma32 >= 1.0 {
        return Err(context.err(
            "gamma",
            format!(
                "{} rounds to 1 as a 32-bit float; gamma must be below 1",
                fmt_f64(gamma)
            ),
        ));
    }
    Ok(gamma32)
}

fn parse_actions(context: ErrorContext<'_>, value: &JsonValue) -> Result<Vec<String>, InputError> {
    let list = array(context, "actions", value, "a list of action names")?;
    if list.is_empty() || list.len() > MAX_ACTIONS {
        return Err(action_count_error(context, list.len()));
    }
    let mut seen: HashMap<&str, usize> = HashMap::with_capacity(list.len());
    let mut actions = Vec::with_capacity(list.len());
    for (i, item) in list.iter().enumerate() {
        let JsonValue::Str(name) = item else {
            return Err(context.err(
                format!("actions[{i}]"),
                format!(
                    "expected an action name (a string), found {}",
                    describe(item)
                ),
            ));
        };
        if let Some(first) = seen.insert(name, i) {
            return Err(duplicate_action_error(context, i, first, name));
        }
        actions.push(name.to_string());
    }
    Ok(actions)
}

fn parse_num_states(context: ErrorContext<'_>, value: &JsonValue) -> Result<usize, InputError> {
    match value {
        JsonValue::Int(n) if (1..=MAX_WIDE_STATES as u64).contains(n) => Ok(*n as usize),
        _ => Err(context.err(
            "num_states",
            format!(
                "expected an integer from 1 to {MAX_WIDE_STATES}, found {}",
                describe(value)
            ),
        )),
    }
}

fn parse_reward(
    context: ErrorContext<'_>,
    value: &JsonValue,
    num_states: usize,
    num_actions: usize,
) -> Result<RewardData, InputError> {
    let rows = array(
        context,
        "reward",
        value,
        "a list of num_states numbers or of num_states lists (one number per action)",
    )?;
    if rows.len() != num_states {
        return Err(context.err(
            "reward",
            format!(
                "has {} entries, expected num_states = {num_states}",
                rows.len()
            ),
        ));
    }
    let per_action = matches!(rows.first(), Some(JsonValue::Arr(_)));
    let mut values = Vec::new();
    for (x, row) in rows.iter().enumerate() {
        match (per_action, row) {
            (true, JsonValue::Arr(action_values)) => {
                if action_values.len() != num_actions {
                    return Err(context.err(
                        format!("reward[{x}]"),
                        format!(
                            "has {} numbers, expected {num_actions} (one per action)",
                            action_values.len()
                        ),
                    ));
                }
                for (a, v) in action_values.iter().enumerate() {
                    values.push(finite_f32(context, || format!("reward[{x}][{a}]"), v)?);
                }
            }
            (false, JsonValue::Arr(_)) => {
                return Err(context.err(
                    format!("reward[{x}]"),
                    "expected a number: reward[0] is a number, so this is a state reward",
                ));
            }
            (true, other) => {
                return Err(context.err(
                    format!("reward[{x}]"),
                    format!(
                        "expected a list of {num_actions} numbers (reward[0] is a list, so this is a state-action reward), found {}",
                        describe(other)
                    ),
                ));
            }
            (false, v) => values.push(finite_f32(context, || format!("reward[{x}]"), v)?),
        }
    }
    Ok(if per_action {
        RewardData::StateAction(values)
    } else {
        RewardData::State(values)
    })
}

fn parse_features(
    context: ErrorContext<'_>,
    value: &JsonValue,
    num_states: usize,
) -> Result<Features, InputError> {
    let rows = array(
        context,
        "features",
        value,
        "a list of num_states rows of numbers",
    )?;
    if rows.len() != num_states {
        return Err(context.err(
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
        let JsonValue::Arr(row_values) = row else {
            return Err(context.err(
                format!("features[{x}]"),
                format!(
                    "expected a row (a list of numbers), found {}",
                    describe(row)
                ),
            ));
        };
        if x == 0 {
            if row_values.is_empty() {
                return Err(context.err("features[0]", "empty row; each row needs P >= 1 numbers"));
            }
            num_params = row_values.len();
        } else if row_values.len() != num_params {
            return Err(context.err(
                format!("features[{x}]"),
                format!(
                    "has {} numbers, expected {num_params} (the length of features[0])",
                    row_values.len()
                ),
            ));
        }
        for (k, v) in row_values.iter().enumerate() {
            values.push(finite_f32(context, || format!("features[{x}][{k}]"), v)?);
        }
    }
    Ok(Features { num_params, values })
}

fn parse_grid(
    context: ErrorContext<'_>,
    value: &JsonValue,
    num_states: usize,
) -> Result<Grid, InputError> {
    let fields = object(
        context,
        "grid",
        value,
        "an object {\"width\": W, \"height\": H}",
        GRID_FIELDS,
    )?;
    fields.require_all(context, GRID_FIELDS)?;
    let side = |name: &str| -> Result<u64, InputError> {
        match fields.get(name) {
            Some(JsonValue::Int(n)) if *n >= 1 => Ok(*n),
            other => Err(context.err(
                format!("grid.{name}"),
                format!(
                    "expected an integer >= 1, found {}",
                    describe(other.unwrap_or(&JsonValue::Null))
                ),
            )),
        }
    };
    let (width, height) = (side("width")?, side("height")?);
    match width.checked_mul(height) {
        Some(n) if n == num_states as u64 => Ok(Grid {
            width: width as usize,
            height: height as usize,
        }),
        Some(n) => Err(context.err(
            "grid",
            format!(
                "width * height = {width} * {height} = {n}, expected num_states = {num_states}"
            ),
        )),
        None => Err(context.err(
            "grid",
            format!(
                "width * height = {width} * {height} overflows, expected num_states = {num_states}"
            ),
        )),
    }
}

fn parse_state_names(
    context: ErrorContext<'_>,
    value: &JsonValue,
    num_states: usize,
) -> Result<Vec<String>, InputError> {
    let list = array(
        context,
        "state_names",
        value,
        "a list of num_states strings",
    )?;
    if list.len() != num_states {
        return Err(state_names_count_error(context, list.len(), num_states));
    }
    list.iter()
        .enumerate()
        .map(|(x, item)| match item {
            JsonValue::Str(s) => Ok(s.to_string()),
            other => Err(context.err(
                format!("state_names[{x}]"),
                format!("expected a string, found {}", describe(other)),
            )),
        })
        .collect()
}
