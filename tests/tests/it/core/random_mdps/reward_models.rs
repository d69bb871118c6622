//! Every reward model's vector-Jacobian product against finite differences.

use active_irl_core::{GaussianBumps, Linear, Quadratic, RewardKind, RewardModel, Tabular};
use active_irl_tests::strategies::config;
use proptest::prelude::*;
use proptest::test_runner::TestCaseError;

use super::core_err;

/// `v . f(theta)`, the reward contracted with the cotangent, summed in `f64`.
fn contracted<M: RewardModel>(model: &M, theta: &[f32], v: &[f32]) -> (f64, f64) {
    let mut r = vec![0.0f32; model.reward_len()];
    model.reward(theta, &mut r);
    let value = r
        .iter()
        .zip(v)
        .map(|(&r, &v)| f64::from(r) * f64::from(v))
        .sum();
    let magnitude = r.iter().zip(v).map(|(&r, &v)| f64::from(r * v).abs()).sum();
    (value, magnitude)
}

/// The step of the finite differences of [`check_vjp`].
const VJP_STEP: f32 = 1e-2;

/// Compares `model.vjp(theta, v)` with the fourth-order central difference
/// `(-F(t + 2h) + 8 F(t + h) - 8 F(t - h) + F(t - 2h)) / 12h` of `F(theta) = v . f(theta)`
/// in each coordinate (`h` the step as rounded in `f32`).
///
/// Tolerance `2e-3 max|vjp| + 1e-5 sum|v_j r_j| / h`: the models are smooth and the
/// truncation `h^4 F^(5) / 30` is below 1e-6 of the scale for these ranges (the bumps'
/// width `alpha >= 0.1` bounds their derivatives); the second term is the `f32` rounding of
/// the rewards (a relative 6e-8 per term, amplified by the difference's `18 / 12h`). A sign
/// flip or a dropped factor in a `vjp` misses by the size of the entry itself.
fn check_vjp<M: RewardModel>(
    name: &str,
    model: &M,
    theta: &[f32],
    v: &[f32],
) -> Result<(), TestCaseError> {
    let p = model.num_params();
    prop_assert_eq!(theta.len(), p);
    prop_assert_eq!(v.len(), model.reward_len());
    let mut vjp = vec![f32::NAN; p];
    model.vjp(theta, v, &mut vjp);
    prop_assert!(vjp.iter().all(|g| g.is_finite()), "{vjp:?}");
    let mut point = theta.to_vec();
    let mut fd = vec![0.0f64; p];
    let mut magnitude = 0.0f64;
    for (i, fd_i) in fd.iter_mut().enumerate() {
        let h = f64::from((theta[i] + VJP_STEP) - theta[i]);
        let mut at = |k: f64| {
            point[i] = theta[i] + (k * h) as f32;
            let (value, mag) = contracted(model, &point, v);
            magnitude = magnitude.max(mag);
            value
        };
        let (p2, p1, m1, m2) = (at(2.0), at(1.0), at(-1.0), at(-2.0));
        point[i] = theta[i];
        *fd_i = (-p2 + 8.0 * p1 - 8.0 * m1 + m2) / (12.0 * h);
    }
    let max = vjp.iter().fold(0.0f64, |m, &g| m.max(f64::from(g).abs()));
    let tol = 2e-3 * max + 1e-5 * magnitude / f64::from(VJP_STEP);
    for (i, (&g, &f)) in vjp.iter().zip(&fd).enumerate() {
        prop_assert!(
            (f64::from(g) - f).abs() <= tol,
            "{name}: d/dtheta[{i}]: vjp {g} vs finite difference {f} (tol {tol})\nvjp {vjp:?}\nfd {fd:?}"
        );
    }
    Ok(())
}

/// A model's inputs: `S` states (1-8), `A` actions (1-4), a cotangent `v` of each reward
/// length in `[-1, 1]`, tabular parameters in `[-1, 1]`, `P` (1-4) linear features and
/// parameters in `[-1, 1]`, line positions in `[-1, 1]` with `theta` in `[-2, 2] x [-1, 1]`,
/// 2-D positions in `[0, 1]^2` with bump centres there too, heights in `[-2, 2]` and a
/// width `alpha` in `[0.1, 1]`.
#[derive(Clone, Debug)]
struct ModelCase {
    s: usize,
    a: usize,
    v_state: Vec<f32>,
    v_state_action: Vec<f32>,
    tabular_state: Vec<f32>,
    tabular_state_action: Vec<f32>,
    p: usize,
    features: Vec<f32>,
    theta_linear: Vec<f32>,
    positions: Vec<f32>,
    theta_quadratic: [f32; 2],
    positions_2d: Vec<[f32; 2]>,
    theta_bumps: [f32; 6],
    alpha: f32,
}

fn model_case() -> impl Strategy<Value = ModelCase> {
    (1usize..=8, 1usize..=4, 1usize..=4).prop_flat_map(|(s, a, p)| {
        let unit = || -1.0f32..=1.0;
        (
            (
                prop::collection::vec(unit(), s),
                prop::collection::vec(unit(), s * a),
                prop::collection::vec(unit(), s),
                prop::collection::vec(unit(), s * a),
            ),
            (
                prop::collection::vec(unit(), s * p),
                prop::collection::vec(unit(), p),
            ),
            (
                prop::collection::vec(unit(), s),
                (-2.0f32..=2.0, unit()),
                prop::collection::vec((0.0f32..=1.0, 0.0f32..=1.0), s),
                (
                    (0.0f32..=1.0, 0.0f32..=1.0, 0.0f32..=1.0, 0.0f32..=1.0),
                    (-2.0f32..=2.0, -2.0f32..=2.0),
                ),
                0.1f32..=1.0,
            ),
        )
            .prop_map(
                move |(
                    (v_state, v_state_action, tabular_state, tabular_state_action),
                    (features, theta_linear),
                    (positions, (t1, t2), xy, ((gx, gy, px, py), (rg, rp)), alpha),
                )| ModelCase {
                    s,
                    a,
                    v_state,
                    v_state_action,
                    tabular_state,
                    tabular_state_action,
                    p,
                    features,
                    theta_linear,
                    positions,
                    theta_quadratic: [t1, t2],
                    positions_2d: xy.into_iter().map(|(x, y)| [x, y]).collect(),
                    theta_bumps: [gx, gy, px, py, rg, rp],
                    alpha,
                },
            )
    })
}

proptest! {
    #![proptest_config(config(256))]

    /// Every `RewardModel`'s vector-Jacobian product against central finite differences of
    /// `v . f(theta)`: tabular (state and state-action), linear, the paper's quadratic and
    /// the puddle world's Gaussian bumps. Catches a sign flip in `Quadratic::vjp`'s
    /// `theta_2` entry, which no gradient test of the MDP caught.
    #[test]
    fn every_reward_models_vjp_matches_finite_differences(c in model_case()) {
        check_vjp("tabular state", &Tabular::new(RewardKind::State, c.s, c.a), &c.tabular_state, &c.v_state)?;
        check_vjp(
            "tabular state-action",
            &Tabular::new(RewardKind::StateAction, c.s, c.a),
            &c.tabular_state_action,
            &c.v_state_action,
        )?;
        let linear = Linear::new_checked(&c.features, c.s, c.p).map_err(core_err)?;
        check_vjp("linear", &linear, &c.theta_linear, &c.v_state)?;
        let quadratic = Quadratic::new_checked(&c.positions).map_err(core_err)?;
        check_vjp("quadratic", &quadratic, &c.theta_quadratic, &c.v_state)?;
        let bumps = GaussianBumps::new_checked(&c.positions_2d, c.alpha).map_err(core_err)?;
        check_vjp("gaussian bumps", &bumps, &c.theta_bumps, &c.v_state)?;
    }
}
