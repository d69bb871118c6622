//! The demonstration file (`active-irl/demo-v1`): its readers (JSON or CSV) and writers.

use active_irl_core::StateId;
use std::path::Path;

use active_irl_core::Pair;
use serde_json::{Map, Value};

use super::csv_lines::parse_csv_lines;
use super::json::{JsonValue, array, describe, object, parse_json, strip_bom, top_object};
use super::limits::read_bytes;
use super::state_names::StateLookup;
use super::{DEMO_FORMAT, ErrorContext, InputError, JournalEntry, MdpFile, list_names, quote};

const DEMO_FIELDS: &[&str] = &["format", "pairs"];
const PAIR_FIELDS: &[&str] = &["state", "action"];

/// Reads and validates a demonstration against `mdp`: JSON (`active-irl/demo-v1`) when the
/// bytes start (after whitespace) with `{`, else CSV (`state,action` header, one pair per
/// line, action by name or index). `file` names the demonstration in error messages.
pub fn parse_demo(file: &str, bytes: &[u8], mdp: &MdpFile) -> Result<Vec<Pair>, InputError> {
    let context = ErrorContext { file };
    let bytes = strip_bom(bytes);
    match bytes.iter().find(|b| !b.is_ascii_whitespace()) {
        None => Err(context.err(
            "",
            "empty file; expected a JSON demonstration or a CSV header line `state,action`",
        )),
        Some(b'{') => parse_demo_json(context, bytes, mdp),
        Some(_) => parse_demo_csv(context, bytes, mdp),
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
            let mut object = Map::new();
            object.insert("state".into(), Value::from(p.state));
            object.insert("action".into(), action);
            Value::Object(object)
        })
        .collect();
    let mut object = Map::new();
    object.insert("format".into(), Value::from(DEMO_FORMAT));
    object.insert("pairs".into(), Value::Array(list));
    Value::Object(object)
}

/// One CSV demonstration line `state,action\n`, the action by name (by index when the name
/// would not read back unchanged, e.g. it holds a comma). For append-only logs that start
/// with [`DEMO_CSV_HEADER`](super::DEMO_CSV_HEADER).
pub fn demo_csv_line(pair: Pair, mdp: &MdpFile) -> String {
    format!("{},{}\n", pair.state, mdp.csv_action_token(pair.action))
}

fn parse_demo_json(
    context: ErrorContext<'_>,
    bytes: &[u8],
    mdp: &MdpFile,
) -> Result<Vec<Pair>, InputError> {
    let root = parse_json(context, bytes)?;
    let fields = top_object(context, &root, DEMO_FORMAT, "a demonstration", DEMO_FIELDS)?;
    fields.require_all(context, DEMO_FIELDS)?;
    let list = array(
        context,
        "pairs",
        fields.get("pairs").unwrap_or(&JsonValue::Null),
        "a list of {\"state\": x, \"action\": a} objects",
    )?;
    let states = StateLookup::new(mdp);
    let mut pairs = Vec::with_capacity(list.len());
    for (i, item) in list.iter().enumerate() {
        pairs.push(parse_demo_pair(context, i, item, mdp, &states)?);
    }
    Ok(pairs)
}

/// Pair `i` of a JSON demonstration: `{"state": x, "action": a}`, the state and the action
/// each by index or by name.
fn parse_demo_pair(
    context: ErrorContext<'_>,
    i: usize,
    item: &JsonValue,
    mdp: &MdpFile,
    states: &StateLookup<'_>,
) -> Result<Pair, InputError> {
    let prefix = format!("pairs[{i}]");
    let pair_fields = object(
        context,
        &prefix,
        item,
        "an object {\"state\": x, \"action\": a}",
        PAIR_FIELDS,
    )?;
    pair_fields.require_all(context, PAIR_FIELDS)?;
    let state = match pair_fields.get("state") {
        Some(JsonValue::Int(x)) if *x < mdp.num_states as u64 => StateId::try_from(*x)
            .map_err(|_| super::state_names::past_state_ids(&x.to_string(), *x as usize))
            .map_err(|m| context.err(format!("{prefix}.state"), m))?,
        Some(JsonValue::Str(text)) => states
            .find(text)
            .map_err(|m| context.err(format!("{prefix}.state"), m))?,
        other => {
            return Err(context.err(
                format!("{prefix}.state"),
                format!(
                    "expected a state index below num_states = {} or a state name, found {}",
                    mdp.num_states,
                    describe(other.unwrap_or(&JsonValue::Null))
                ),
            ));
        }
    };
    let action = match pair_fields.get("action") {
        Some(JsonValue::Str(name)) => match mdp
            .actions
            .iter()
            .position(|n| **n == **name)
            .and_then(|a| u8::try_from(a).ok())
        {
            Some(a) => a,
            None => {
                return Err(context.err(
                    format!("{prefix}.action"),
                    format!(
                        "unknown action name {} (actions: {})",
                        quote(name),
                        list_names(&mdp.actions)
                    ),
                ));
            }
        },
        Some(JsonValue::Int(a)) if *a < mdp.num_actions() as u64 && *a <= u64::from(u8::MAX) => {
            *a as u8
        }
        other => {
            return Err(context.err(
                format!("{prefix}.action"),
                format!(
                    "expected an action name or an index below {}, found {}",
                    mdp.num_actions(),
                    describe(other.unwrap_or(&JsonValue::Null))
                ),
            ));
        }
    };
    Ok(Pair { state, action })
}

fn parse_demo_csv(
    context: ErrorContext<'_>,
    bytes: &[u8],
    mdp: &MdpFile,
) -> Result<Vec<Pair>, InputError> {
    let lines = parse_csv_lines(context, bytes, mdp, false)?;
    Ok(lines
        .into_iter()
        .filter_map(|(_, entry)| match entry {
            JournalEntry::Answer(pair) => Some(pair),
            JournalEntry::Retract => None,
        })
        .collect())
}
