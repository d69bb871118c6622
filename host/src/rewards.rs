//! Generated target rewards on a grid (`gen gridworld --reward`, the experiments):
//! uniform per state (the paper's general reward), one goal cell, or a smooth sum of
//! Gaussian bumps.

use active_irl_core::random;
use rand_core::Rng;

/// A smooth reward on a `width x height` grid (state `x + y * width`): a sum of 2 or 3
/// Gaussian bumps, each centred uniformly in the grid's rectangle `[0, width - 1] x [0,
/// height - 1]`, with a standard deviation uniform in `[1.5, 3]` cells and an amplitude
/// uniform in `[0.3, 1]` in magnitude (the first positive, each other of a random sign), then
/// rescaled to `[0, 1]` (min to 0, max to 1). Every draw comes from `rng`.
pub fn smooth_reward<R: Rng + ?Sized>(width: usize, height: usize, rng: &mut R) -> Vec<f32> {
    let bumps = 2 + random::below(rng, 2) as usize;
    let mut params = Vec::with_capacity(bumps);
    for k in 0..bumps {
        let cx = random::uniform01(rng) as f64 * width.saturating_sub(1) as f64;
        let cy = random::uniform01(rng) as f64 * height.saturating_sub(1) as f64;
        let sd = 1.5 + 1.5 * random::uniform01(rng) as f64;
        let magnitude = 0.3 + 0.7 * random::uniform01(rng) as f64;
        let sign = if k == 0 || random::uniform01(rng) < 0.5 {
            1.0
        } else {
            -1.0
        };
        params.push((cx, cy, sd, sign * magnitude));
    }
    let raw: Vec<f64> = (0..width * height)
        .map(|s| {
            let (x, y) = ((s % width) as f64, (s / width) as f64);
            params
                .iter()
                .map(|&(cx, cy, sd, amp)| {
                    let d2 = (x - cx) * (x - cx) + (y - cy) * (y - cy);
                    amp * (-d2 / (2.0 * sd * sd)).exp()
                })
                .sum()
        })
        .collect();
    let lo = raw.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = raw.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    raw.iter()
        .map(|&r| {
            if hi > lo {
                ((r - lo) / (hi - lo)) as f32
            } else {
                0.5
            }
        })
        .collect()
}

/// A reward uniform in `[0, 1)` per state (the paper's general reward).
pub fn uniform_reward<R: Rng + ?Sized>(num_states: usize, rng: &mut R) -> Vec<f32> {
    (0..num_states).map(|_| random::uniform01(rng)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand_core::SeedableRng;
    use rand_xoshiro::Xoshiro256PlusPlus;

    #[test]
    fn smooth_rewards_span_the_unit_interval_and_vary_slowly() {
        for seed in 0..20 {
            let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
            let r = smooth_reward(10, 10, &mut rng);
            assert_eq!(r.len(), 100);
            let lo = r.iter().copied().fold(f32::INFINITY, f32::min);
            let hi = r.iter().copied().fold(f32::NEG_INFINITY, f32::max);
            assert_eq!((lo, hi), (0.0, 1.0), "seed {seed}");
            // Neighbours differ by much less than the range: bumps of at least 1.5 cells.
            for s in 0..100 {
                if s % 10 < 9 {
                    assert!((r[s] - r[s + 1]).abs() < 0.5, "seed {seed} state {s}");
                }
            }
        }
        let mut a = Xoshiro256PlusPlus::seed_from_u64(3);
        let mut b = Xoshiro256PlusPlus::seed_from_u64(3);
        assert_eq!(smooth_reward(6, 4, &mut a), smooth_reward(6, 4, &mut b));
    }
}
