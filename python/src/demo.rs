//! A demonstration from Python: a list of `(state, action)` pairs or an `(n, 2)` array, each
//! state an index or a name (`"(2,1)"` on a grid), each action an index or a name (`"N"`).

use active_irl::io::{MdpFile, StateLookup};
use active_irl_core::{Pair, StateId};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyString;

/// The pairs of `demo` on `file` (`None`: no pairs).
pub fn read_pairs(demo: Option<&Bound<'_, PyAny>>, file: &MdpFile) -> PyResult<Vec<Pair>> {
    let Some(demo) = demo else {
        return Ok(Vec::new());
    };
    let demo = if demo.hasattr("tolist")? {
        demo.call_method0("tolist")?
    } else {
        demo.clone()
    };
    let lookup = StateLookup::new(file);
    let mut pairs = Vec::new();
    for (k, item) in demo.try_iter()?.enumerate() {
        let item = item?;
        if item.len().ok() != Some(2) {
            return Err(PyValueError::new_err(format!(
                "demo[{k}]: expected a (state, action) pair"
            )));
        }
        let state = read_state(&item.get_item(0)?, &lookup, file)
            .map_err(|m| PyValueError::new_err(format!("demo[{k}]: {m}")))?;
        let action = read_action(&item.get_item(1)?, file)
            .map_err(|m| PyValueError::new_err(format!("demo[{k}]: {m}")))?;
        pairs.push(Pair { state, action });
    }
    Ok(pairs)
}

/// A state by index or by name.
pub fn read_state(
    value: &Bound<'_, PyAny>,
    lookup: &StateLookup<'_>,
    file: &MdpFile,
) -> Result<StateId, String> {
    if value.is_instance_of::<PyString>() {
        let text: String = value.extract().map_err(|e: PyErr| e.to_string())?;
        return lookup.find(&text);
    }
    let index: i64 = value
        .extract()
        .map_err(|_| "state: must be an index or a name".to_string())?;
    match StateId::try_from(index) {
        Ok(x) if (x as usize) < file.num_states() => Ok(x),
        _ => Err(format!("state {index} is not in 0..{}", file.num_states())),
    }
}

/// An action by index or by name.
pub fn read_action(value: &Bound<'_, PyAny>, file: &MdpFile) -> Result<u8, String> {
    if value.is_instance_of::<PyString>() {
        let text: String = value.extract().map_err(|e: PyErr| e.to_string())?;
        return file
            .action_index(&text)
            .ok_or_else(|| format!("action {text:?} is not one of {:?}", file.actions()));
    }
    let index: i64 = value
        .extract()
        .map_err(|_| "action: must be an index or a name".to_string())?;
    match u8::try_from(index) {
        Ok(a) if (a as usize) < file.num_actions() => Ok(a),
        _ => Err(format!(
            "action {index} is not in 0..{}",
            file.num_actions()
        )),
    }
}
