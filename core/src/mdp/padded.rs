//! The padded layout's row width and its kernels: a row's values gathered, its dot products
//! and its split at the self-loop, in pair order.

use super::index::StateIndex;
use super::values::Values;

/// The pairs per row of the padded layout.
pub const PADDED_WIDTH: usize = 4;

/// The padded layout's next states and probabilities, one row of [`PADDED_WIDTH`] pairs per
/// state-action.
pub type PaddedRowsRef<'a> = (&'a [[u16; PADDED_WIDTH]], &'a [[f32; PADDED_WIDTH]]);

/// The values of a padded row's next states, in pair order; `None` when one is out of
/// range, which validated rows never are (as [`padded_dot`]).
#[inline(always)]
pub(crate) fn padded_gather<V: Values + ?Sized, I: StateIndex>(
    next: &[I; PADDED_WIDTH],
    v: &V,
) -> Option<[f32; PADDED_WIDTH]> {
    let mut values = [0.0f32; PADDED_WIDTH];
    for (value, &y) in values.iter_mut().zip(next) {
        *value = v.get_value(y)?;
    }
    Some(values)
}

/// `sum_k p_k values_k`, the products added in pair order from the first, as
/// [`padded_dot`] adds them: `padded_dot(next, prob, v)` is
/// `padded_dot_gathered(prob, padded_gather(next, v))`, bit for bit.
#[inline(always)]
pub(crate) fn padded_dot_gathered(prob: &[f32; PADDED_WIDTH], values: &[f32; PADDED_WIDTH]) -> f32 {
    let mut acc = prob[0] * values[0];
    for k in 1..PADDED_WIDTH {
        acc += prob[k] * values[k];
    }
    acc
}

/// [`padded_dot_gathered`] of several rows over the same gathered values (a state's rows
/// when they share their next states), bit for bit: each row's products added in pair order
/// from the first. Written a pair at a time across the rows, so that the compiler can take
/// the rows as the lanes of one vector on the host (the same operations per row, so the same
/// bits as one row at a time).
#[inline(always)]
pub(crate) fn padded_dots_gathered<const R: usize>(
    prob: &[[f32; PADDED_WIDTH]; R],
    values: &[f32; PADDED_WIDTH],
) -> [f32; R] {
    let mut acc = [0.0f32; R];
    for (a, p) in acc.iter_mut().zip(prob) {
        *a = p[0] * values[0];
    }
    for k in 1..PADDED_WIDTH {
        for (a, p) in acc.iter_mut().zip(prob) {
            *a += p[k] * values[k];
        }
    }
    acc
}

/// `sum_k p_k v[next_k]` over one padded row, in pair order (the padding's zero
/// probabilities add nothing); the first product starts the sum. `None` when a next state
/// is out of range, which validated rows never are: a compare and a branch never taken per
/// pair, where clamping the index would cost three instructions on the Cortex-M4F.
#[inline(always)]
pub(crate) fn padded_dot<V: Values + ?Sized, I: StateIndex>(
    next: &[I; PADDED_WIDTH],
    prob: &[f32; PADDED_WIDTH],
    v: &V,
) -> Option<f32> {
    let mut acc = prob[0] * v.get_value(next[0])?;
    for k in 1..PADDED_WIDTH {
        acc += prob[k] * v.get_value(next[k])?;
    }
    Some(acc)
}

/// One padded row of state `x` split at its self-loop: the probabilities with the pairs that
/// stay at `x` zeroed (in place, so that a sum over them keeps its pair order), and the
/// probability of staying, `sum_{k: next_k = x} p_k`.
#[inline(always)]
pub(crate) fn padded_off_self<I: StateIndex>(
    next: &[I; PADDED_WIDTH],
    prob: &[f32; PADDED_WIDTH],
    x: usize,
) -> ([f32; PADDED_WIDTH], f32) {
    let mut off_self = *prob;
    let mut stay = 0.0f32;
    // Selects, not branches; adding 0 to `stay >= 0` for the other pairs keeps its bits.
    for k in 0..PADDED_WIDTH {
        let stays = next[k].index() == x;
        stay += if stays { prob[k] } else { 0.0 };
        off_self[k] = if stays { 0.0 } else { prob[k] };
    }
    (off_self, stay)
}

/// [`padded_dot`] without the row's self-loop ([`padded_off_self`]): `(sum_{k: next_k != x}
/// p_k v[next_k], sum_{k: next_k = x} p_k)`, the expectation over the other states and the
/// probability of staying. `None` when a next state is out of range.
#[inline(always)]
pub(crate) fn padded_dot_off_self<V: Values + ?Sized, I: StateIndex>(
    next: &[I; PADDED_WIDTH],
    prob: &[f32; PADDED_WIDTH],
    v: &V,
    x: usize,
) -> Option<(f32, f32)> {
    let (off_self, stay) = padded_off_self(next, prob, x);
    Some((padded_dot(next, &off_self, v)?, stay))
}
