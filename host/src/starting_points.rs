//! Where the inference starts: the jittered box centre, the PolicyWalk grid point nearest a
//! warm start, and the local sampler's default radius.

use active_irl_core::Prior;
use rand_core::Rng;

/// A start `theta` of `num_params` parameters: the core's [`Prior::jittered_start`], the box
/// centre plus a seeded jitter of +-5% of each side.
pub fn jittered_start(prior: &impl Prior, num_params: usize, rng: &mut impl Rng) -> Vec<f32> {
    let mut theta = vec![0.0; num_params];
    prior.jittered_start(rng, &mut theta);
    theta
}

/// The local sampler's default radius: `0.1 * widest side * sqrt(P)`. A point uniform in a
/// ball of `P` dimensions lies near its sphere and moves each coordinate by about
/// `radius / sqrt(P)`, so this moves each parameter by about a tenth of the box side, whatever
/// the dimension (a radius of a tenth of the side would barely move 100 tabular rewards).
pub fn default_radius(lo: &[f32], hi: &[f32]) -> f32 {
    let widest = lo.iter().zip(hi).fold(0.0f32, |m, (l, h)| m.max(h - l));
    0.1 * widest * (lo.len().max(1) as f32).sqrt()
}

/// The grid point nearest to `theta` on the grid `lo_i + k delta` inside the box.
pub fn snap_to_grid(theta: &[f32], lo: &[f32], hi: &[f32], delta: f32) -> Vec<f32> {
    theta
        .iter()
        .zip(lo.iter().zip(hi))
        .map(|(&t, (&l, &h))| {
            let max_k = ((h - l) / delta).floor().max(0.0);
            let k = ((t.clamp(l, h) - l) / delta).round().clamp(0.0, max_k);
            let mut v = l + k * delta;
            // Rounding of `l + k delta` may overshoot `h` by an ulp.
            if v > h {
                v = (l + (k - 1.0).max(0.0) * delta).min(h);
            }
            v
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn snapping_lands_on_the_grid_inside_the_box() {
        let lo = [-1.0, 0.0, 0.0];
        let hi = [1.0, 0.3, 0.05];
        let got = snap_to_grid(&[0.0, 0.29, 0.04], &lo, &hi, 0.2);
        // 0.29 goes to the nearest grid point 0.2; a box narrower than delta has only its
        // lower corner.
        assert_eq!(got, vec![-1.0 + 5.0 * 0.2, 0.2, 0.0]);
        let got = snap_to_grid(&[5.0, -3.0, 0.0], &lo, &hi, 0.5);
        assert_eq!(got, vec![1.0, 0.0, 0.0]);
    }
}
