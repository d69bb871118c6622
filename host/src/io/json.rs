//! A JSON tree that keeps repeated keys (so that they can be reported), and the checks of
//! its objects, lists and numbers that name the field in their errors.

use std::fmt;

use serde::de::{self, Deserialize, Deserializer, MapAccess, SeqAccess, Visitor};

use super::{ErrorContext, InputError, fmt_f64, quote};

/// A parsed JSON value. Objects keep their entries in file order, repeats included. Strings,
/// lists and objects are boxed slices, each exactly its length (a value takes 24 bytes, and a
/// list no spare capacity).
#[derive(Debug)]
pub(super) enum JsonValue {
    Null,
    Bool(bool),
    /// A non-negative integer.
    Int(u64),
    /// A negative integer.
    Neg(i64),
    /// Any other number (serde_json never produces a non-finite one).
    Float(f64),
    Str(Box<str>),
    Arr(Box<[JsonValue]>),
    Obj(Box<[(String, JsonValue)]>),
}

impl JsonValue {
    pub(super) fn as_f64(&self) -> Option<f64> {
        match *self {
            JsonValue::Int(v) => Some(v as f64),
            JsonValue::Neg(v) => Some(v as f64),
            JsonValue::Float(v) => Some(v),
            _ => None,
        }
    }
}

impl<'de> Deserialize<'de> for JsonValue {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        deserializer.deserialize_any(JsonValueVisitor)
    }
}

pub(super) struct JsonValueVisitor;

impl<'de> Visitor<'de> for JsonValueVisitor {
    type Value = JsonValue;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("a JSON value")
    }
    fn visit_bool<E: de::Error>(self, v: bool) -> Result<JsonValue, E> {
        Ok(JsonValue::Bool(v))
    }
    fn visit_i64<E: de::Error>(self, v: i64) -> Result<JsonValue, E> {
        Ok(if v >= 0 {
            JsonValue::Int(v as u64)
        } else {
            JsonValue::Neg(v)
        })
    }
    fn visit_u64<E: de::Error>(self, v: u64) -> Result<JsonValue, E> {
        Ok(JsonValue::Int(v))
    }
    fn visit_f64<E: de::Error>(self, v: f64) -> Result<JsonValue, E> {
        Ok(JsonValue::Float(v))
    }
    fn visit_str<E: de::Error>(self, v: &str) -> Result<JsonValue, E> {
        Ok(JsonValue::Str(v.into()))
    }
    fn visit_string<E: de::Error>(self, v: String) -> Result<JsonValue, E> {
        Ok(JsonValue::Str(v.into_boxed_str()))
    }
    fn visit_unit<E: de::Error>(self) -> Result<JsonValue, E> {
        Ok(JsonValue::Null)
    }
    fn visit_none<E: de::Error>(self) -> Result<JsonValue, E> {
        Ok(JsonValue::Null)
    }
    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<JsonValue, A::Error> {
        // No capacity from a size hint: grow only with the data actually present.
        let mut items = Vec::new();
        while let Some(item) = seq.next_element()? {
            items.push(item);
        }
        Ok(JsonValue::Arr(items.into_boxed_slice()))
    }
    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<JsonValue, A::Error> {
        let mut entries = Vec::new();
        while let Some((key, value)) = map.next_entry::<String, JsonValue>()? {
            entries.push((key, value));
        }
        Ok(JsonValue::Obj(entries.into_boxed_slice()))
    }
}

pub(super) fn strip_bom(bytes: &[u8]) -> &[u8] {
    bytes.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(bytes)
}

/// Parses JSON (serde_json's depth limit guards the stack); syntax errors keep their line
/// and column.
pub(super) fn parse_json(context: ErrorContext<'_>, bytes: &[u8]) -> Result<JsonValue, InputError> {
    let bytes = strip_bom(bytes);
    if bytes.iter().all(|b| b.is_ascii_whitespace()) {
        return Err(context.err("", "empty file; expected a JSON object"));
    }
    serde_json::from_slice::<JsonValue>(bytes)
        .map_err(|e| context.err("", format!("invalid JSON: {e}")))
}

/// The entries of an object whose keys were checked: no repeats, none unknown.
pub(super) struct ObjectFields<'a> {
    prefix: String,
    entries: &'a [(String, JsonValue)],
}

impl<'a> ObjectFields<'a> {
    pub(super) fn get(&self, key: &str) -> Option<&'a JsonValue> {
        self.entries.iter().find(|(k, _)| k == key).map(|(_, v)| v)
    }

    pub(super) fn require_all(
        &self,
        context: ErrorContext<'_>,
        required: &[&str],
    ) -> Result<(), InputError> {
        let missing: Vec<&str> = required
            .iter()
            .copied()
            .filter(|k| self.get(k).is_none())
            .collect();
        match missing.split_first() {
            None => Ok(()),
            Some((first, [])) => {
                Err(context.err(format!("{}{first}", self.prefix), "missing required field"))
            }
            Some((first, rest)) => Err(context.err(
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

/// Checks that `value` is an object whose keys are distinct and all in `allowed`. `field` names
/// the object (empty at the top level); the keys are reported as `field.key`.
pub(super) fn object<'a>(
    context: ErrorContext<'_>,
    field: &str,
    value: &'a JsonValue,
    expected: &str,
    allowed: &[&str],
) -> Result<ObjectFields<'a>, InputError> {
    let JsonValue::Obj(entries) = value else {
        return Err(context.err(
            field,
            format!("expected {expected}, found {}", describe(value)),
        ));
    };
    let prefix = if field.is_empty() {
        String::new()
    } else {
        format!("{field}.")
    };
    check_keys(context, &prefix, entries, allowed)?;
    Ok(ObjectFields { prefix, entries })
}

/// The top-level object of a file: checks it is an object, then its `format`, then its keys.
pub(super) fn top_object<'a>(
    context: ErrorContext<'_>,
    value: &'a JsonValue,
    format: &str,
    what: &str,
    allowed: &[&str],
) -> Result<ObjectFields<'a>, InputError> {
    let JsonValue::Obj(entries) = value else {
        return Err(context.err(
            "",
            format!(
                "expected {what} file (a JSON object with \"format\": \"{format}\"), found {}",
                describe(value)
            ),
        ));
    };
    match entries.iter().find(|(k, _)| k == "format") {
        None => {
            return Err(context.err(
                "format",
                format!("missing required field (expected \"{format}\")"),
            ));
        }
        Some((_, JsonValue::Str(s))) if **s == *format => {}
        Some((_, other)) => {
            return Err(context.err(
                "format",
                format!("expected \"{format}\", found {}", describe(other)),
            ));
        }
    }
    check_keys(context, "", entries, allowed)?;
    Ok(ObjectFields {
        prefix: String::new(),
        entries,
    })
}

pub(super) fn check_keys(
    context: ErrorContext<'_>,
    prefix: &str,
    entries: &[(String, JsonValue)],
    allowed: &[&str],
) -> Result<(), InputError> {
    for (i, (key, _)) in entries.iter().enumerate() {
        if !allowed.contains(&key.as_str()) {
            let hint = match allowed.iter().find(|a| similar(a, key)) {
                Some(a) => format!("did you mean \"{a}\"? "),
                None => String::new(),
            };
            return Err(context.err(
                format!("{prefix}{key}"),
                format!("unknown field ({hint}allowed: {})", allowed.join(", ")),
            ));
        }
        if entries[..i].iter().any(|(k, _)| k == key) {
            return Err(context.err(format!("{prefix}{key}"), "field given more than once"));
        }
    }
    Ok(())
}

/// Whether two names are within edit distance 2 (for "did you mean" hints).
pub(super) fn similar(a: &str, b: &str) -> bool {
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

pub(super) fn array<'a>(
    context: ErrorContext<'_>,
    field: &str,
    value: &'a JsonValue,
    expected: &str,
) -> Result<&'a [JsonValue], InputError> {
    match value {
        JsonValue::Arr(items) => Ok(items),
        other => Err(context.err(
            field,
            format!("expected {expected}, found {}", describe(other)),
        )),
    }
}

pub(super) fn number(
    context: ErrorContext<'_>,
    field: &str,
    value: &JsonValue,
) -> Result<f64, InputError> {
    value.as_f64().ok_or_else(|| {
        context.err(
            field,
            format!("expected a number, found {}", describe(value)),
        )
    })
}

/// A number that is finite as an `f32` too (so `1e300` is rejected).
pub(super) fn finite_f32(
    context: ErrorContext<'_>,
    field: impl Fn() -> String,
    value: &JsonValue,
) -> Result<f32, InputError> {
    let Some(v) = value.as_f64() else {
        return Err(context.err(
            field(),
            format!("expected a number, found {}", describe(value)),
        ));
    };
    let v32 = v as f32;
    if !v.is_finite() || !v32.is_finite() {
        return Err(context.err(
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

/// A short description of a JSON value for messages.
pub(super) fn describe(value: &JsonValue) -> String {
    match value {
        JsonValue::Null => "null".into(),
        JsonValue::Bool(b) => b.to_string(),
        JsonValue::Int(v) => v.to_string(),
        JsonValue::Neg(v) => v.to_string(),
        JsonValue::Float(v) => fmt_f64(*v),
        JsonValue::Str(s) => format!("the string {}", quote(s)),
        JsonValue::Arr(v) => format!("a list of {} items", v.len()),
        JsonValue::Obj(_) => "an object".into(),
    }
}

#[cfg(test)]
mod tests {
    use super::similar;

    #[test]
    fn similar_names() {
        assert!(similar("gamma", "gammma"));
        assert!(similar("reward", "rewrd"));
        assert!(!similar("gamma", "features"));
    }
}
