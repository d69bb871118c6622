//! The MDP file's JSON read with its `transitions` in a compact form: each action list whose
//! pairs are all `[next, p]` with an integer next state (below 2^32) and a number `p` is held
//! as 16-byte pairs, not as a tree of JSON values (88 bytes a pair), so that the file of a
//! million-state MDP is read in a fraction of the memory. Anything else in the transitions is
//! kept as the JSON tree it is, and the reader of the transitions checks both forms with the
//! same messages. The rest of the file is the plain tree ([`JsonValue`]).

use std::fmt;
use std::marker::PhantomData;

use serde::de::{self, DeserializeSeed, Deserializer, MapAccess, SeqAccess, Visitor};

use super::json::{JsonValue, JsonValueVisitor, strip_bom};
use super::{ErrorContext, InputError};

/// One `[next, p]` pair of the compact form: the next state as given (an integer, not yet
/// checked against `num_states`) and the probability as a number.
#[derive(Clone, Copy, Debug)]
pub(super) struct NumberPair {
    pub(super) next: u32,
    pub(super) prob: f64,
}

/// One action list of `transitions[x]`: its pairs in the compact form, or any other JSON.
#[derive(Debug)]
pub(super) enum ActionList {
    Pairs(Box<[NumberPair]>),
    Json(JsonValue),
}

/// One entry `transitions[x]`: a list of action lists, or any other JSON.
#[derive(Debug)]
pub(super) enum StateEntry {
    Lists(Box<[ActionList]>),
    Json(JsonValue),
}

/// The `transitions` field: a list of state entries, or any other JSON.
#[derive(Debug)]
pub(super) enum Transitions {
    States(Box<[StateEntry]>),
    Json(JsonValue),
}

/// An MDP file's JSON: the tree, its `transitions` field a `null` in it, and the field's
/// value (the last one when the key repeats, which the reader reports) beside it.
pub(super) struct MdpJson {
    pub(super) root: JsonValue,
    pub(super) transitions: Option<Transitions>,
}

/// Parses an MDP file's JSON as [`parse_json`](super::json::parse_json) parses any other:
/// the same errors for the same bytes.
pub(super) fn parse_mdp_json(
    context: ErrorContext<'_>,
    bytes: &[u8],
) -> Result<MdpJson, InputError> {
    let bytes = strip_bom(bytes);
    if bytes.iter().all(|b| b.is_ascii_whitespace()) {
        return Err(context.err("", "empty file; expected a JSON object"));
    }
    let mut deserializer = serde_json::Deserializer::from_slice(bytes);
    Form::<MdpJson>::seed()
        .deserialize(&mut deserializer)
        .and_then(|json| deserializer.end().map(|()| json))
        .map_err(|e| context.err("", format!("invalid JSON: {e}")))
}

/// A value read as a JSON tree but for a list (`visit_seq`) or an object (`visit_map`),
/// which it may read its own way.
trait FromJson: Sized {
    fn from_json(value: JsonValue) -> Self;
    fn visit_seq<'de, A: SeqAccess<'de>>(seq: A) -> Result<Self, A::Error> {
        JsonValueVisitor.visit_seq(seq).map(Self::from_json)
    }
    fn visit_map<'de, A: MapAccess<'de>>(map: A) -> Result<Self, A::Error> {
        JsonValueVisitor.visit_map(map).map(Self::from_json)
    }
}

/// The seed and visitor of a [`FromJson`] value.
struct Form<T>(PhantomData<T>);

impl<T> Form<T> {
    fn seed() -> Self {
        Form(PhantomData)
    }
}

impl<'de, T: FromJson> DeserializeSeed<'de> for Form<T> {
    type Value = T;
    fn deserialize<D: Deserializer<'de>>(self, deserializer: D) -> Result<T, D::Error> {
        deserializer.deserialize_any(self)
    }
}

impl<'de, T: FromJson> Visitor<'de> for Form<T> {
    type Value = T;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("a JSON value")
    }
    fn visit_bool<E: de::Error>(self, v: bool) -> Result<T, E> {
        JsonValueVisitor.visit_bool(v).map(T::from_json)
    }
    fn visit_i64<E: de::Error>(self, v: i64) -> Result<T, E> {
        JsonValueVisitor.visit_i64(v).map(T::from_json)
    }
    fn visit_u64<E: de::Error>(self, v: u64) -> Result<T, E> {
        JsonValueVisitor.visit_u64(v).map(T::from_json)
    }
    fn visit_f64<E: de::Error>(self, v: f64) -> Result<T, E> {
        JsonValueVisitor.visit_f64(v).map(T::from_json)
    }
    fn visit_str<E: de::Error>(self, v: &str) -> Result<T, E> {
        JsonValueVisitor.visit_str(v).map(T::from_json)
    }
    fn visit_string<E: de::Error>(self, v: String) -> Result<T, E> {
        JsonValueVisitor.visit_string(v).map(T::from_json)
    }
    fn visit_unit<E: de::Error>(self) -> Result<T, E> {
        JsonValueVisitor.visit_unit().map(T::from_json)
    }
    fn visit_none<E: de::Error>(self) -> Result<T, E> {
        JsonValueVisitor.visit_none().map(T::from_json)
    }
    fn visit_seq<A: SeqAccess<'de>>(self, seq: A) -> Result<T, A::Error> {
        T::visit_seq(seq)
    }
    fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<T, A::Error> {
        T::visit_map(map)
    }
}

/// The elements of a list, each read as a `T`.
fn elements<'de, T: FromJson, A: SeqAccess<'de>>(mut seq: A) -> Result<Box<[T]>, A::Error> {
    // No capacity from a size hint: grow only with the data actually present.
    let mut items = Vec::new();
    while let Some(item) = seq.next_element_seed(Form::<T>::seed())? {
        items.push(item);
    }
    Ok(items.into_boxed_slice())
}

impl FromJson for MdpJson {
    fn from_json(root: JsonValue) -> Self {
        MdpJson {
            root,
            transitions: None,
        }
    }
    fn visit_map<'de, A: MapAccess<'de>>(mut map: A) -> Result<Self, A::Error> {
        let (mut entries, mut transitions) = (Vec::new(), None);
        while let Some(key) = map.next_key::<String>()? {
            let value = if key == "transitions" {
                transitions = Some(map.next_value_seed(Form::<Transitions>::seed())?);
                JsonValue::Null
            } else {
                map.next_value::<JsonValue>()?
            };
            entries.push((key, value));
        }
        Ok(MdpJson {
            root: JsonValue::Obj(entries.into_boxed_slice()),
            transitions,
        })
    }
}

impl FromJson for Transitions {
    fn from_json(value: JsonValue) -> Self {
        Transitions::Json(value)
    }
    fn visit_seq<'de, A: SeqAccess<'de>>(seq: A) -> Result<Self, A::Error> {
        elements(seq).map(Transitions::States)
    }
}

impl FromJson for StateEntry {
    fn from_json(value: JsonValue) -> Self {
        StateEntry::Json(value)
    }
    fn visit_seq<'de, A: SeqAccess<'de>>(seq: A) -> Result<Self, A::Error> {
        elements(seq).map(StateEntry::Lists)
    }
}

/// One item of an action list: a compact pair, or any other JSON (the item as read).
enum PairItem {
    Pair(NumberPair),
    Json(JsonValue),
}

impl FromJson for PairItem {
    fn from_json(value: JsonValue) -> Self {
        PairItem::Json(value)
    }
    /// A list of two items that make a [`NumberPair`] is one without a list allocated for
    /// it; any other list is read whole, as JSON.
    fn visit_seq<'de, A: SeqAccess<'de>>(mut seq: A) -> Result<Self, A::Error> {
        let mut head: [Option<JsonValue>; 3] = [None, None, None];
        for slot in &mut head {
            *slot = seq.next_element::<JsonValue>()?;
            if slot.is_none() {
                break;
            }
        }
        if let [Some(next), Some(prob), None] = &head
            && let Some(pair) = NumberPair::of(next, prob)
        {
            return Ok(PairItem::Pair(pair));
        }
        let more = head[2].is_some();
        let mut items: Vec<JsonValue> = head.into_iter().flatten().collect();
        while more && let Some(item) = seq.next_element::<JsonValue>()? {
            items.push(item);
        }
        Ok(PairItem::Json(JsonValue::Arr(items.into_boxed_slice())))
    }
}

impl NumberPair {
    /// The pair of the items `[next, prob]`, when `next` is an integer below 2^32 and `prob`
    /// a number.
    fn of(next: &JsonValue, prob: &JsonValue) -> Option<NumberPair> {
        match (next, prob.as_f64()) {
            (JsonValue::Int(next), Some(prob)) => Some(NumberPair {
                next: u32::try_from(*next).ok()?,
                prob,
            }),
            _ => None,
        }
    }

    /// The pair as the JSON list it was read from (the probability as a float: only its
    /// value is ever read).
    fn into_json(self) -> JsonValue {
        JsonValue::Arr(Box::new([
            JsonValue::Int(self.next.into()),
            JsonValue::Float(self.prob),
        ]))
    }
}

impl FromJson for ActionList {
    fn from_json(value: JsonValue) -> Self {
        ActionList::Json(value)
    }
    fn visit_seq<'de, A: SeqAccess<'de>>(mut seq: A) -> Result<Self, A::Error> {
        let mut pairs = Vec::new();
        while let Some(item) = seq.next_element_seed(Form::<PairItem>::seed())? {
            match item {
                PairItem::Pair(pair) => pairs.push(pair),
                PairItem::Json(other) => {
                    // Not every item a pair: the whole list as JSON, the pairs so far back
                    // as the lists they were.
                    let mut items: Vec<JsonValue> =
                        pairs.into_iter().map(NumberPair::into_json).collect();
                    items.push(other);
                    while let Some(item) = seq.next_element::<JsonValue>()? {
                        items.push(item);
                    }
                    return Ok(ActionList::Json(JsonValue::Arr(items.into_boxed_slice())));
                }
            }
        }
        Ok(ActionList::Pairs(pairs.into_boxed_slice()))
    }
}
