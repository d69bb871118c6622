//! The transition kernel and the reward of [`Mdp.from_arrays`](crate::mdp::Mdp): `P` as a
//! dense `(A, S, S)` array or a list of `A` matrices (dense or scipy.sparse, pymdptoolbox's
//! layout), `R` as `(S,)`, `(S, A)` or `(S, A, S)`, into the parts of an MDP file, checked by
//! the host's rules of the file format (each row's probabilities in `[0, 1]` summing to one
//! within `1e-6`, merged and renormalised in `f64` as the reader does).

use active_irl::io::{CsrArrays, InputError, RewardData, TransitionRows};
use numpy::ndarray::{ArrayView2, Axis};
use numpy::{AllowTypeChange, PyArrayLike1, PyArrayLike2, PyArrayLike3, PyArrayLikeDyn};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyList, PyTuple};

use crate::arrays::{f32_values, shape_text};
use crate::errors::input_error;

/// The CSR arrays of one action's `S x S` matrix: row `x` is
/// `indices[indptr[x]..indptr[x + 1]]` with `data` alike.
pub struct ActionRows {
    indptr: Vec<i64>,
    indices: Vec<i64>,
    data: Vec<f64>,
}

impl ActionRows {
    /// The nonzero entries of a dense matrix, by row.
    fn of_dense(m: ArrayView2<'_, f64>) -> Self {
        let mut rows = ActionRows {
            indptr: vec![0],
            indices: Vec::new(),
            data: Vec::new(),
        };
        for row in m.rows() {
            for (y, &p) in row.iter().enumerate() {
                if p != 0.0 {
                    rows.indices.push(y as i64);
                    rows.data.push(p);
                }
            }
            rows.indptr.push(rows.indices.len() as i64);
        }
        rows
    }

    /// The `(next, p)` pairs of row `x` (`field` names the row in errors).
    fn row(&self, x: usize, field: &str) -> Result<Vec<(i64, f64)>, InputError> {
        let bad = || InputError::new("P", field, "the sparse matrix's indptr is corrupt");
        let (start, end) = match (self.indptr.get(x), self.indptr.get(x + 1)) {
            (Some(&s), Some(&e)) if 0 <= s && s <= e => (s as usize, e as usize),
            _ => return Err(bad()),
        };
        let (Some(ys), Some(ps)) = (self.indices.get(start..end), self.data.get(start..end)) else {
            return Err(bad());
        };
        Ok(ys.iter().copied().zip(ps.iter().copied()).collect())
    }
}

/// `P`: its `S` and each action's rows.
pub struct Kernel {
    pub num_states: usize,
    pub actions: Vec<ActionRows>,
}

/// Reads `P`: a list or tuple of `A` matrices (scipy.sparse or dense), or an `(A, S, S)`
/// array.
pub fn read_kernel(p: &Bound<'_, PyAny>) -> PyResult<Kernel> {
    if p.is_instance_of::<PyList>() || p.is_instance_of::<PyTuple>() {
        let mut actions = Vec::new();
        let mut num_states = None;
        for (a, item) in p.try_iter()?.enumerate() {
            let (rows, shape) = read_matrix(&item?)?;
            let s = *num_states.get_or_insert(shape.0);
            if shape != (s, s) {
                return Err(PyValueError::new_err(format!(
                    "P[{a}]: shape {}, expected ({s}, {s}) (the shape of P[0], square)",
                    shape_text(&[shape.0, shape.1])
                )));
            }
            actions.push(rows);
        }
        let Some(num_states) = num_states else {
            return Err(PyValueError::new_err(
                "P: an empty list; give one matrix per action",
            ));
        };
        return Ok(Kernel {
            num_states,
            actions,
        });
    }
    let dense: PyArrayLike3<'_, f64, AllowTypeChange> = p.extract().map_err(|_| {
        PyValueError::new_err(
            "P: expected an (A, S, S) array or a list of A (S, S) matrices (numpy or scipy.sparse)",
        )
    })?;
    let view = dense.as_array();
    let (_, s, s2) = view.dim();
    if s != s2 || s == 0 {
        return Err(PyValueError::new_err(format!(
            "P: shape {}, expected (A, S, S) with S >= 1",
            shape_text(view.shape())
        )));
    }
    let actions = view.axis_iter(Axis(0)).map(ActionRows::of_dense).collect();
    Ok(Kernel {
        num_states: s,
        actions,
    })
}

/// One action's matrix: scipy.sparse (anything with `tocsr`) or a dense 2-D array.
fn read_matrix(item: &Bound<'_, PyAny>) -> PyResult<(ActionRows, (usize, usize))> {
    if item.hasattr("tocsr")? {
        let csr = item.call_method0("tocsr")?;
        let shape: (usize, usize) = csr.getattr("shape")?.extract()?;
        let indptr: PyArrayLike1<'_, i64, AllowTypeChange> = csr.getattr("indptr")?.extract()?;
        let indices: PyArrayLike1<'_, i64, AllowTypeChange> = csr.getattr("indices")?.extract()?;
        let data: PyArrayLike1<'_, f64, AllowTypeChange> = csr.getattr("data")?.extract()?;
        let rows = ActionRows {
            indptr: indptr.as_array().to_vec(),
            indices: indices.as_array().to_vec(),
            data: data.as_array().to_vec(),
        };
        return Ok((rows, shape));
    }
    let dense: PyArrayLike2<'_, f64, AllowTypeChange> = item.extract().map_err(|_| {
        PyValueError::new_err("P: each matrix must be a 2-D array or a scipy.sparse matrix")
    })?;
    let view = dense.as_array();
    let shape = view.dim();
    Ok((ActionRows::of_dense(view), shape))
}

/// The CSR arrays of the MDP file (rows `x * A + a`), each row checked and merged.
pub fn file_rows(kernel: &Kernel) -> PyResult<CsrArrays> {
    let a = kernel.actions.len();
    let mut rows = TransitionRows::new("P", kernel.num_states, a).map_err(input_error)?;
    for x in 0..kernel.num_states {
        for (action, matrix) in kernel.actions.iter().enumerate() {
            let field = format!("P[{action}][{x}]");
            let pairs = matrix.row(x, &field).map_err(input_error)?;
            rows.push_row(&field, &pairs).map_err(input_error)?;
        }
    }
    Ok(rows.finish())
}

/// `R` as the file's reward: `(S,)` a state reward, `(S, A)` a state-action reward, an
/// `(S, A, S)` array or a list of `A` `(S, S)` matrices the expected reward of the
/// transitions (over the merged, renormalised probabilities).
pub fn read_reward(
    r: &Bound<'_, PyAny>,
    (s, a): (usize, usize),
    csr: (&[u32], &[u32], &[f32]),
) -> PyResult<RewardData> {
    if r.is_instance_of::<PyList>() || r.is_instance_of::<PyTuple>() {
        return per_action_reward(r, (s, a), csr);
    }
    let r: PyArrayLikeDyn<'_, f64, AllowTypeChange> = r
        .extract()
        .map_err(|_| PyValueError::new_err("R: expected an array of numbers"))?;
    let (values, shape) = f32_values(&r, "R")?;
    match shape.as_slice() {
        [n] if *n == s => Ok(RewardData::State(values)),
        [n, m] if (*n, *m) == (s, a) => Ok(RewardData::StateAction(values)),
        [n, m, k] if (*n, *m, *k) == (s, a, s) => {
            Ok(RewardData::StateAction(expected_reward(csr, |row, y| {
                Ok(f64::from(values[row * s + y]))
            })?))
        }
        other => Err(PyValueError::new_err(format!(
            "R: shape {}, expected ({s},), ({s}, {a}), ({s}, {a}, {s}) or a list of {a} ({s}, {s}) matrices",
            shape_text(other)
        ))),
    }
}

/// `R` as a list of `A` `(S, S)` matrices: the expected reward of each state-action.
fn per_action_reward(
    r: &Bound<'_, PyAny>,
    (s, a): (usize, usize),
    csr: (&[u32], &[u32], &[f32]),
) -> PyResult<RewardData> {
    let mut matrices = Vec::with_capacity(a);
    for (action, item) in r.try_iter()?.enumerate() {
        let (rows, shape) = read_matrix(&item?)?;
        if shape != (s, s) {
            return Err(PyValueError::new_err(format!(
                "R[{action}]: shape {}, expected ({s}, {s})",
                shape_text(&[shape.0, shape.1])
            )));
        }
        matrices.push(rows);
    }
    if matrices.len() != a {
        return Err(PyValueError::new_err(format!(
            "R: {} matrices, expected one per action ({a})",
            matrices.len()
        )));
    }
    let reward = expected_reward(csr, |row, y| {
        let (x, action) = (row / a, row % a);
        let field = format!("R[{action}][{x}]");
        let pairs = matrices[action].row(x, &field).map_err(input_error)?;
        Ok(pairs
            .iter()
            .filter(|&&(z, _)| z == y as i64)
            .map(|&(_, v)| v)
            .sum())
    })?;
    if let Some(at) = reward.iter().position(|v| !v.is_finite()) {
        return Err(PyValueError::new_err(format!(
            "R: the expected reward of state {}, action {} is not a finite float32",
            at / a,
            at % a
        )));
    }
    Ok(RewardData::StateAction(reward))
}

/// `r(x, a) = sum_y P(y | x, a) R(row, y)` for each row `x * A + a` of the CSR arrays.
fn expected_reward(
    (run_end, next, prob): (&[u32], &[u32], &[f32]),
    reward: impl Fn(usize, usize) -> PyResult<f64>,
) -> PyResult<Vec<f32>> {
    let mut expected = vec![0.0f32; run_end.len()];
    let mut start = 0usize;
    for (row, &end) in run_end.iter().enumerate() {
        let end = end as usize;
        let mut sum = 0.0f64;
        for (&y, &p) in next[start..end].iter().zip(&prob[start..end]) {
            sum += f64::from(p) * reward(row, y as usize)?;
        }
        expected[row] = sum as f32;
        start = end;
    }
    Ok(expected)
}
