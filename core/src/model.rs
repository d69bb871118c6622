//! Parameterised rewards `r = f(theta)` (paper section 3: "parameterised rewards").
//!
//! The gradient reaches `theta` through the vector-Jacobian product
//! `(df/dtheta)^T grad_r` of a [`RewardModel`].

use nalgebra::{DMatrixView, DVectorView, DVectorViewMut};

use crate::error::{Error, Field, check_finite, check_len};
use crate::math;
use crate::mdp::RewardKind;

/// A reward `r = f(theta)` with its vector-Jacobian product.
///
/// The callers in this crate check the slice lengths (`theta` of [`num_params`](Self::num_params),
/// rewards of [`reward_len`](Self::reward_len)) before calling `reward` or `vjp`. The core's
/// models never panic on other lengths: they then write at most what fits (`theta` of the
/// wrong length: nothing).
pub trait RewardModel {
    /// `P`, the number of parameters.
    fn num_params(&self) -> usize;
    /// Whether the model gives `r(x)` or `r(x, a)`.
    fn kind(&self) -> RewardKind;
    /// The length of the reward vector it writes.
    fn reward_len(&self) -> usize;
    /// Writes `f(theta)`.
    fn reward(&self, theta: &[f32], out: &mut [f32]);
    /// Writes `(df/dtheta)^T grad_reward` (length `P`).
    fn vjp(&self, theta: &[f32], grad_reward: &[f32], out: &mut [f32]);
}

/// The reward itself is the parameter: `theta = r` (state or state-action).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Tabular {
    kind: RewardKind,
    len: usize,
}

impl Tabular {
    /// A tabular reward of the given kind for an MDP of `num_states x num_actions`.
    pub fn new(kind: RewardKind, num_states: usize, num_actions: usize) -> Self {
        Tabular {
            kind,
            len: kind.len(num_states, num_actions),
        }
    }
}

impl RewardModel for Tabular {
    fn num_params(&self) -> usize {
        self.len
    }
    fn kind(&self) -> RewardKind {
        self.kind
    }
    fn reward_len(&self) -> usize {
        self.len
    }
    // Copies without `copy_from_slice`'s length assertion (a panic path).
    fn reward(&self, theta: &[f32], out: &mut [f32]) {
        crate::error::copy_checked(out, theta);
    }
    fn vjp(&self, _theta: &[f32], grad_reward: &[f32], out: &mut [f32]) {
        crate::error::copy_checked(out, grad_reward);
    }
}

/// Linear features: `r(x) = phi(x) . theta`, with `Phi` an `S x P` row-major matrix borrowed
/// from the caller and read through nalgebra views (no copy, no allocation).
#[derive(Clone, Copy, Debug)]
pub struct Linear<'a> {
    features: &'a [f32],
    num_states: usize,
    num_params: usize,
}

impl<'a> Linear<'a> {
    /// Checks `features.len() == num_states * num_params`, `num_params >= 1`, all finite.
    pub fn new_checked(
        features: &'a [f32],
        num_states: usize,
        num_params: usize,
    ) -> Result<Self, Error> {
        if num_params == 0 || num_states == 0 {
            return Err(Error::Count {
                field: Field::Features,
                min: 1,
                max: usize::MAX,
                got: 0,
            });
        }
        let expected = num_states.checked_mul(num_params).ok_or(Error::Count {
            field: Field::Features,
            min: 1,
            max: usize::MAX,
            got: num_params,
        })?;
        check_len(Field::Features, features, expected)?;
        check_finite(Field::Features, features)?;
        Ok(Linear {
            features,
            num_states,
            num_params,
        })
    }

    /// `Phi^T` as a contiguous column-major `P x S` view: the row-major `S x P` storage of
    /// `Phi` is exactly that, so no strided view (and no copy) is needed.
    fn transposed(&self) -> DMatrixView<'a, f32> {
        DMatrixView::from_slice(self.features, self.num_params, self.num_states)
    }

    /// Whether `params` has `P` numbers, `states` `S` and the features `S P` (checked by
    /// `new_checked`; restated where nalgebra asserts it).
    fn fits(&self, params: &[f32], states: &[f32]) -> bool {
        params.len() == self.num_params
            && states.len() == self.num_states
            && self.features.len() == self.num_params * self.num_states
    }
}

impl RewardModel for Linear<'_> {
    fn num_params(&self) -> usize {
        self.num_params
    }
    fn kind(&self) -> RewardKind {
        RewardKind::State
    }
    fn reward_len(&self) -> usize {
        self.num_states
    }
    fn reward(&self, theta: &[f32], out: &mut [f32]) {
        // nalgebra's views assert their lengths: nothing to do for other lengths (and the
        // compiler sees the asserted lengths hold).
        if !self.fits(theta, out) {
            return;
        }
        let theta = DVectorView::from_slice(theta, self.num_params);
        let mut r = DVectorViewMut::from_slice(out, self.num_states);
        r.fill(0.0);
        r.gemv_tr(1.0, &self.transposed(), &theta, 0.0);
    }
    fn vjp(&self, _theta: &[f32], grad_reward: &[f32], out: &mut [f32]) {
        // As in `reward`: nothing to do for other lengths.
        if !self.fits(out, grad_reward) {
            return;
        }
        let g = DVectorView::from_slice(grad_reward, self.num_states);
        let mut o = DVectorViewMut::from_slice(out, self.num_params);
        o.fill(0.0);
        o.gemv(1.0, &self.transposed(), &g, 0.0);
    }
}

/// The paper's section 4.1 reward `r(x) = theta_1 (x - theta_2)^2` over state positions `x`.
#[derive(Clone, Copy, Debug)]
pub struct Quadratic<'a> {
    positions: &'a [f32],
}

impl<'a> Quadratic<'a> {
    /// Checks that there is at least one position and all are finite.
    pub fn new_checked(positions: &'a [f32]) -> Result<Self, Error> {
        if positions.is_empty() {
            return Err(Error::Count {
                field: Field::NumStates,
                min: 1,
                max: usize::MAX,
                got: 0,
            });
        }
        check_finite(Field::Features, positions)?;
        Ok(Quadratic { positions })
    }
}

impl RewardModel for Quadratic<'_> {
    fn num_params(&self) -> usize {
        2
    }
    fn kind(&self) -> RewardKind {
        RewardKind::State
    }
    fn reward_len(&self) -> usize {
        self.positions.len()
    }
    fn reward(&self, theta: &[f32], out: &mut [f32]) {
        // Slice patterns, not `theta[1]`: no bounds check (nothing to do for another length).
        let &[t0, t1] = theta else {
            return;
        };
        for (r, &x) in out.iter_mut().zip(self.positions) {
            let d = x - t1;
            *r = t0 * d * d;
        }
    }
    fn vjp(&self, theta: &[f32], grad_reward: &[f32], out: &mut [f32]) {
        let (&[t0, t1], [o0, o1]) = (theta, out) else {
            return;
        };
        let (mut g1, mut g2) = (0.0f32, 0.0f32);
        for (&g, &x) in grad_reward.iter().zip(self.positions) {
            let d = x - t1;
            g1 += g * d * d;
            g2 -= g * 2.0 * t0 * d;
        }
        *o0 = g1;
        *o1 = g2;
    }
}

/// The puddle world's reward (paper section 4.2): two Gaussian bumps over 2-D positions,
/// `r(x) = r_goal exp(-|x - mu_goal|^2 / alpha) + r_puddle exp(-|x - mu_puddle|^2 / alpha)`.
///
/// `theta = [mu_goal.x, mu_goal.y, mu_puddle.x, mu_puddle.y, r_goal, r_puddle]`.
#[derive(Clone, Copy, Debug)]
pub struct GaussianBumps<'a> {
    positions: &'a [[f32; 2]],
    alpha: f32,
}

impl<'a> GaussianBumps<'a> {
    /// Checks positions (at least one, finite) and `alpha > 0` (finite).
    pub fn new_checked(positions: &'a [[f32; 2]], alpha: f32) -> Result<Self, Error> {
        if positions.is_empty() {
            return Err(Error::Count {
                field: Field::NumStates,
                min: 1,
                max: usize::MAX,
                got: 0,
            });
        }
        check_finite(Field::Features, positions.as_flattened())?;
        if !(alpha.is_finite() && alpha > 0.0) {
            return Err(Error::OutOfRange {
                field: Field::Option,
                at: 0,
                value: alpha,
            });
        }
        Ok(GaussianBumps { positions, alpha })
    }

    fn bumps(&self, theta: &[f32; 6], p: [f32; 2]) -> (f32, f32, [f32; 2], [f32; 2]) {
        let dg = [p[0] - theta[0], p[1] - theta[1]];
        let dp = [p[0] - theta[2], p[1] - theta[3]];
        let eg = math::exp(-(dg[0] * dg[0] + dg[1] * dg[1]) / self.alpha);
        let ep = math::exp(-(dp[0] * dp[0] + dp[1] * dp[1]) / self.alpha);
        (eg, ep, dg, dp)
    }
}

impl RewardModel for GaussianBumps<'_> {
    fn num_params(&self) -> usize {
        6
    }
    fn kind(&self) -> RewardKind {
        RewardKind::State
    }
    fn reward_len(&self) -> usize {
        self.positions.len()
    }
    fn reward(&self, theta: &[f32], out: &mut [f32]) {
        // Arrays, not slices: constant indices without bounds checks (nothing to do for
        // another length).
        let Ok(theta) = <&[f32; 6]>::try_from(theta) else {
            return;
        };
        for (r, &p) in out.iter_mut().zip(self.positions) {
            let (eg, ep, _, _) = self.bumps(theta, p);
            *r = theta[4] * eg + theta[5] * ep;
        }
    }
    fn vjp(&self, theta: &[f32], grad_reward: &[f32], out: &mut [f32]) {
        let (Ok(theta), Ok(out)) = (<&[f32; 6]>::try_from(theta), <&mut [f32; 6]>::try_from(out))
        else {
            return;
        };
        out.fill(0.0);
        let k = 2.0 / self.alpha;
        for (&g, &p) in grad_reward.iter().zip(self.positions) {
            let (eg, ep, dg, dp) = self.bumps(theta, p);
            // A bump that underflowed to 0 contributes 0, also when `g theta` overflows
            // (0 * inf would be NaN; found by fuzzing with |theta| near f32's limit).
            let sg = if eg == 0.0 {
                0.0
            } else {
                g * theta[4] * eg * k
            };
            let sp = if ep == 0.0 {
                0.0
            } else {
                g * theta[5] * ep * k
            };
            out[0] += sg * dg[0];
            out[1] += sg * dg[1];
            out[2] += sp * dp[0];
            out[3] += sp * dp[1];
            out[4] += g * eg;
            out[5] += g * ep;
        }
    }
}

impl<M: RewardModel + ?Sized> RewardModel for &M {
    fn num_params(&self) -> usize {
        (**self).num_params()
    }
    fn kind(&self) -> RewardKind {
        (**self).kind()
    }
    fn reward_len(&self) -> usize {
        (**self).reward_len()
    }
    fn reward(&self, theta: &[f32], out: &mut [f32]) {
        (**self).reward(theta, out)
    }
    fn vjp(&self, theta: &[f32], grad_reward: &[f32], out: &mut [f32]) {
        (**self).vjp(theta, grad_reward, out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn models_never_panic_on_slices_of_the_wrong_length() {
        let positions = [0.0f32, 0.5, 1.0];
        let bumps = [[0.0f32, 0.0], [1.0, 1.0]];
        let features = [1.0f32, 0.0, 0.0, 1.0, 1.0, 1.0];
        let linear = Linear::new_checked(&features, 3, 2).unwrap();
        let quadratic = Quadratic::new_checked(&positions).unwrap();
        let gaussian = GaussianBumps::new_checked(&bumps, 0.5).unwrap();
        let tabular = Tabular::new(RewardKind::State, 3, 2);
        let models: [&dyn RewardModel; 4] = [&linear, &quadratic, &gaussian, &tabular];
        for model in models {
            for (t, o) in [(0, 0), (1, 7), (9, 2), (6, 6)] {
                let (theta, mut out) = ([0.5f32; 9], [7.0f32; 9]);
                model.reward(&theta[..t], &mut out[..o]);
                model.vjp(&theta[..t], &theta[..o], &mut out[..t]);
            }
        }
    }

    #[test]
    fn an_underflowed_bump_adds_no_nan_to_the_gradient() {
        // Found by fuzzing: theta near f32's limit, exp underflowed to 0 and g theta to inf.
        let bumps = [[1.0f32, 0.5]];
        let model = GaussianBumps::new_checked(&bumps, 0.86).unwrap();
        let theta = [-1.17e38f32; 6];
        let mut grad = [0.0f32; 6];
        model.vjp(&theta, &[5.0], &mut grad);
        assert!(grad.iter().all(|g| g.is_finite()), "{grad:?}");
    }
}
