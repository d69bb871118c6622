//! numpy in and out: the core's `f32` and `u8` buffers as numpy arrays, and the arrays a
//! caller gives as the core's buffers.

use numpy::ndarray::Array2;
use numpy::{AllowTypeChange, IntoPyArray, PyArray1, PyArray2, PyArrayLikeDyn};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

/// A vector as a 1-D numpy array (the vector is moved, not copied).
pub fn vector<'py, T: numpy::Element>(py: Python<'py>, v: Vec<T>) -> Bound<'py, PyArray1<T>> {
    v.into_pyarray(py)
}

/// A row-major vector of rows of `cols` numbers as a 2-D numpy array.
pub fn matrix<'py, T: numpy::Element + Clone>(
    py: Python<'py>,
    v: Vec<T>,
    cols: usize,
) -> PyResult<Bound<'py, PyArray2<T>>> {
    let rows = v.len().checked_div(cols).unwrap_or(0);
    let array = Array2::from_shape_vec((rows, cols), v)
        .map_err(|e| PyValueError::new_err(format!("internal shape: {e}")))?;
    Ok(array.into_pyarray(py))
}

/// An array-like of numbers as `f32`s with its shape, row-major: each value must be finite
/// and within `f32`'s range (`name` names it in the error).
pub fn f32_values(
    array: &PyArrayLikeDyn<'_, f64, AllowTypeChange>,
    name: &str,
) -> PyResult<(Vec<f32>, Vec<usize>)> {
    let view = array.as_array();
    let shape = view.shape().to_vec();
    let mut values = Vec::with_capacity(view.len());
    for (at, &v) in view.iter().enumerate() {
        let single = v as f32;
        if !single.is_finite() {
            return Err(PyValueError::new_err(format!(
                "{name}: value {at} ({v}) is not a finite float32"
            )));
        }
        values.push(single);
    }
    Ok((values, shape))
}

/// A shape as Python writes it: `(3, 4)`.
pub fn shape_text(shape: &[usize]) -> String {
    match shape {
        [one] => format!("({one},)"),
        _ => {
            let parts: Vec<String> = shape.iter().map(|d| d.to_string()).collect();
            format!("({})", parts.join(", "))
        }
    }
}
