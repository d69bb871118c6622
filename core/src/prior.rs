//! Priors over the reward parameters (paper eq. 4: `P(r | D) ∝ L_r(D) P(r)`).
//!
//! Every prior lives on a box of support `lo_i <= theta_i <= hi_i` (the MAP projects onto it,
//! PolicyWalk rejects proposals that leave it, the local sampler clamps or rejects) and has a
//! log-density there, up to an additive constant, with its gradient: what the MAP adds to the
//! likelihood's, PolicyWalk to its acceptance ratio and the local sampler to its weights
//! (`prior x likelihood / proposal`). The uniform [`BoxPrior`] is the paper's and the first
//! implementation.

use rand_core::Rng;

use crate::error::{Error, Field, check_len};

/// A prior `P(theta)` on a box.
pub trait Prior {
    /// Checks that the prior is defined for `num_params` parameters (and is well formed:
    /// finite bounds with `lo <= hi`, ...). Every algorithm calls it once before it starts.
    fn check_params(&self, num_params: usize) -> Result<(), Error>;

    /// The support of parameter `i`: `lo_i <= theta_i <= hi_i`.
    fn bounds(&self, i: usize) -> (f32, f32);

    /// `ln P(theta)` up to an additive constant; `-inf` outside the support.
    fn log_density(&self, theta: &[f32]) -> f32;

    /// Adds `d ln P / d theta` at `theta` (inside the support) to `grad`.
    fn add_gradient(&self, theta: &[f32], grad: &mut [f32]);

    /// Whether `theta` lies in the support.
    fn contains(&self, theta: &[f32]) -> bool {
        theta.iter().enumerate().all(|(i, &t)| {
            let (lo, hi) = self.bounds(i);
            lo <= t && t <= hi
        })
    }

    /// Clamps `theta` into the support.
    fn project(&self, theta: &mut [f32]) {
        for (i, t) in theta.iter_mut().enumerate() {
            let (lo, hi) = self.bounds(i);
            // Not `f32::clamp`: its `lo <= hi` assertion is a panic path.
            *t = crate::math::clamp(*t, lo, hi);
        }
    }

    /// A start for the MAP: the centre of the support plus a seeded jitter of +-5 % of each
    /// side, written into `out` (never a constant reward, where every action ties and the
    /// gradient has no uphill direction).
    fn jittered_start<R: Rng + ?Sized>(&self, rng: &mut R, out: &mut [f32]) {
        for (i, t) in out.iter_mut().enumerate() {
            let (lo, hi) = self.bounds(i);
            let u = crate::random::uniform01(rng) * 2.0 - 1.0;
            *t = 0.5 * (lo + hi) + 0.05 * (hi - lo) * u;
            if !t.is_finite() {
                // A finite box wider than f32's range (`lo + hi` or `hi - lo` overflows,
                // found by fuzzing): the same point, computed without the overflow.
                *t = 0.5 * lo + 0.5 * hi + (0.05 * hi - 0.05 * lo) * u;
            }
        }
    }

    /// The widest side of the support over `num_params` parameters (the MAP's step scale).
    fn widest_side(&self, num_params: usize) -> f32 {
        (0..num_params)
            .map(|i| self.bounds(i))
            .fold(0.0f32, |m, (lo, hi)| m.max(hi - lo))
    }
}

impl<P: Prior + ?Sized> Prior for &P {
    fn check_params(&self, num_params: usize) -> Result<(), Error> {
        (**self).check_params(num_params)
    }
    fn bounds(&self, i: usize) -> (f32, f32) {
        (**self).bounds(i)
    }
    fn log_density(&self, theta: &[f32]) -> f32 {
        (**self).log_density(theta)
    }
    fn add_gradient(&self, theta: &[f32], grad: &mut [f32]) {
        (**self).add_gradient(theta, grad)
    }
    fn contains(&self, theta: &[f32]) -> bool {
        (**self).contains(theta)
    }
    fn project(&self, theta: &mut [f32]) {
        (**self).project(theta)
    }
}

/// A box `lo_i <= theta_i <= hi_i`: the support of the uniform prior.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum BoxPrior<'a> {
    /// The same bounds for every parameter.
    Uniform {
        /// Lower bound.
        lo: f32,
        /// Upper bound.
        hi: f32,
    },
    /// Bounds per parameter.
    PerParameter {
        /// Lower bounds.
        lo: &'a [f32],
        /// Upper bounds.
        hi: &'a [f32],
    },
}

impl<'a> BoxPrior<'a> {
    /// Checks finite bounds with `lo <= hi`.
    pub fn uniform(lo: f32, hi: f32) -> Result<Self, Error> {
        check_bounds(0, lo, hi)?;
        Ok(BoxPrior::Uniform { lo, hi })
    }

    /// Checks per-parameter bounds (equal lengths, finite, `lo_i <= hi_i`).
    pub fn per_parameter(lo: &'a [f32], hi: &'a [f32]) -> Result<Self, Error> {
        check_len(Field::Bounds, hi, lo.len())?;
        for (i, (&l, &h)) in lo.iter().zip(hi).enumerate() {
            check_bounds(i, l, h)?;
        }
        Ok(BoxPrior::PerParameter { lo, hi })
    }

    /// The bounds of parameter `i` (the uniform box for any `i`).
    pub fn bounds(&self, i: usize) -> (f32, f32) {
        match *self {
            BoxPrior::Uniform { lo, hi } => (lo, hi),
            BoxPrior::PerParameter { lo, hi } => (
                lo.get(i).copied().unwrap_or(0.0),
                hi.get(i).copied().unwrap_or(0.0),
            ),
        }
    }

    /// Checks that the box has `num_params` dimensions and is a box (finite bounds,
    /// `lo <= hi`): every algorithm calls this first, so a prior built directly from the
    /// public variants is checked too.
    fn check_box(&self, num_params: usize) -> Result<(), Error> {
        match *self {
            BoxPrior::Uniform { lo, hi } => check_bounds(0, lo, hi),
            BoxPrior::PerParameter { lo, hi } => {
                check_len(Field::Bounds, lo, num_params)?;
                check_len(Field::Bounds, hi, num_params)?;
                lo.iter()
                    .zip(hi)
                    .enumerate()
                    .try_for_each(|(i, (&l, &h))| check_bounds(i, l, h))
            }
        }
    }

    /// `ln` of the box's volume, `-inf` for a flat box; the uniform prior's density is its
    /// negative inside the box.
    pub fn log_volume(&self, num_params: usize) -> f32 {
        (0..num_params)
            .map(|i| {
                let (lo, hi) = self.bounds(i);
                crate::math::ln(hi - lo)
            })
            .sum()
    }
}

fn check_bounds(at: usize, lo: f32, hi: f32) -> Result<(), Error> {
    if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
        return Err(Error::Bounds { at, lo, hi });
    }
    Ok(())
}

impl Prior for BoxPrior<'_> {
    fn check_params(&self, num_params: usize) -> Result<(), Error> {
        self.check_box(num_params)
    }

    fn bounds(&self, i: usize) -> (f32, f32) {
        BoxPrior::bounds(self, i)
    }

    /// 0 inside the box (the uniform density is constant there), `-inf` outside.
    fn log_density(&self, theta: &[f32]) -> f32 {
        if self.contains(theta) {
            0.0
        } else {
            f32::NEG_INFINITY
        }
    }

    /// Nothing: the density is flat on the box.
    fn add_gradient(&self, _theta: &[f32], _grad: &mut [f32]) {}
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand_core::SeedableRng;
    use rand_xoshiro::Xoshiro256PlusPlus;

    #[test]
    fn the_jittered_start_of_a_box_wider_than_f32_is_inside_it() {
        // Found by fuzzing: lo + hi overflowed to -inf.
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
        for (lo, hi) in [(-1.7412378e38, -1.7033409e38), (-3e38, 3e38), (0.0, 1.0)] {
            let prior = BoxPrior::uniform(lo, hi).unwrap();
            let mut start = [0.0f32; 4];
            prior.jittered_start(&mut rng, &mut start);
            assert!(prior.contains(&start), "{start:?} outside [{lo}, {hi}]");
        }
    }
}
