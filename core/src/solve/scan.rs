//! Scans of value slices: the largest magnitude, in lanes, and a read that has no panic path.

use core::cell::Cell;

/// The largest `|v_i|` (0 for an empty slice; NaN entries are skipped).
pub fn max_abs(v: &[f32]) -> f32 {
    largest_magnitude(v, |&x| x)
}

/// The lanes of [`largest_magnitude`].
const MAGNITUDE_LANES: usize = 8;

/// The largest `|x|` of `values` read through `get` (0 for none; NaN entries are skipped),
/// kept in [`MAGNITUDE_LANES`] independent maxima, then the largest of those: the maximum of
/// a set does not depend on the order it is taken in (a NaN never compares greater, so it
/// is skipped in any order), so this is the state-by-state loop's result, as vector code on
/// the host. A comparison, not `f32::max` (a call on the Cortex-M4F).
#[inline(always)]
fn largest_magnitude<T>(values: &[T], get: impl Fn(&T) -> f32) -> f32 {
    let mut lanes = [0.0f32; MAGNITUDE_LANES];
    let (chunks, rest) = values.as_chunks::<MAGNITUDE_LANES>();
    for chunk in chunks {
        for (m, x) in lanes.iter_mut().zip(chunk) {
            let x = get(x).abs();
            if x > *m {
                *m = x;
            }
        }
    }
    let mut m = 0.0f32;
    let mut take = |x: f32| {
        if x > m {
            m = x;
        }
    };
    lanes.into_iter().for_each(&mut take);
    rest.iter().for_each(|x| take(get(x).abs()));
    m
}

/// The largest `|v_i|` of cells.
pub(super) fn max_abs_cells(v: &[Cell<f32>]) -> f32 {
    largest_magnitude(v, Cell::get)
}

/// `values[i]`, or 0 out of range (validated lengths never are: no panic path).
#[inline(always)]
pub(super) fn at(values: &[f32], i: usize) -> f32 {
    values.get(i).copied().unwrap_or(0.0)
}
