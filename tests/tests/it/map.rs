//! The MAP (projected L-BFGS, `core/src/map.rs`) on concave problems with a known maximiser:
//! it must get there, with a vanishing projected gradient, not merely ascend.
//!
//! Two problems: a strictly concave quadratic through the core's `LikelihoodGradient` trait
//! (an interior maximiser with a non-diagonal Hessian, and one outside the box whose
//! constrained maximiser is the clamp), and the IRL likelihood of a one-state MDP (a bandit:
//! the log-likelihood is a concave log-softmax of the reward) under a Gaussian prior, whose
//! maximiser the test finds by Newton's method in `f64` from the definitions.

use active_irl_core::map::{MapBuffers, pairs_len};
use active_irl_core::{
    BoxPrior, Cost, Demonstration, Error, GaussianPrior, Likelihood, LikelihoodGradient,
    MapOptions, MapState, MapStatus, Mdp, Pair, PerParameter, Posterior, Prior, Problem,
    RewardKind, Tabular, Transitions,
};
use active_irl_tests::WorkspaceBuffers;

/// `F(theta) = -1/2 (theta - m)^T H (theta - m)`, `P <= 4`.
struct ConcaveQuadratic {
    h: Vec<f64>,
    m: Vec<f64>,
}

/// The "solution" of [`ConcaveQuadratic`] at a point: its value.
#[derive(Default)]
struct Value {
    value: f32,
    policy: [u8; 1],
}

impl ConcaveQuadratic {
    fn p(&self) -> usize {
        self.m.len()
    }

    fn gradient_f64(&self, theta: &[f32]) -> Vec<f64> {
        let p = self.p();
        (0..p)
            .map(|i| {
                -(0..p)
                    .map(|j| self.h[i * p + j] * (f64::from(theta[j]) - self.m[j]))
                    .sum::<f64>()
            })
            .collect()
    }
}

impl Likelihood<Value> for ConcaveQuadratic {
    fn num_params(&self) -> usize {
        self.p()
    }
    fn num_states(&self) -> usize {
        1
    }
    fn num_actions(&self) -> usize {
        1
    }
    fn reward_len(&self) -> usize {
        0
    }
    fn check_solution(&self, _: &Value) -> Result<(), Error> {
        Ok(())
    }
    fn solve(&self, theta: &[f32], solution: &mut Value) -> Result<Cost, Error> {
        let g = self.gradient_f64(theta);
        let d: Vec<f64> = theta
            .iter()
            .zip(&self.m)
            .map(|(&t, m)| f64::from(t) - m)
            .collect();
        solution.value = (0.5 * g.iter().zip(&d).map(|(g, d)| g * d).sum::<f64>()) as f32;
        Ok(Cost::value_iteration(1))
    }
    fn log_likelihood(&self, solution: &Value, _: &Demonstration<'_>) -> Result<f32, Error> {
        Ok(solution.value)
    }
    fn write_policy(&self, _: &Value, out: &mut [f32]) -> Result<(), Error> {
        out.fill(1.0);
        Ok(())
    }
    fn reward<'s>(&self, _: &'s Value) -> &'s [f32] {
        &[]
    }
    fn greedy_policy<'s>(&self, solution: &'s Value) -> &'s [u8] {
        &solution.policy
    }
}

impl LikelihoodGradient<Value> for ConcaveQuadratic {
    fn gradient(
        &self,
        theta: &[f32],
        _: &mut Value,
        _: &Demonstration<'_>,
        grad: &mut [f32],
    ) -> Result<Cost, Error> {
        for (g, v) in grad.iter_mut().zip(self.gradient_f64(theta)) {
            *g = v as f32;
        }
        Ok(Cost::ZERO)
    }
}

/// The MAP settings of these tests: the default ones, without the policy-stable and stalled
/// stops (the greedy policy of these problems never changes, so those rules would end the
/// ascent on a slow gain rather than at the maximiser), and more steps than needed.
const OPTIONS: MapOptions = MapOptions {
    stable_steps: 0,
    max_iterations: 500,
    ..MapOptions::DEFAULT
};

/// `max_i |P_B(theta + g) - theta|_i / (hi_i - lo_i)`, the projected gradient relative to
/// the box, from a gradient computed by the test.
fn projected_gradient(prior: &impl Prior, theta: &[f32], g: &[f64]) -> f64 {
    theta
        .iter()
        .zip(g)
        .enumerate()
        .map(|(i, (&t, &g))| {
            let (lo, hi) = prior.bounds(i);
            let (lo, hi, t) = (f64::from(lo), f64::from(hi), f64::from(t));
            ((t + g).clamp(lo, hi) - t).abs() / (hi - lo)
        })
        .fold(0.0, f64::max)
}

/// Runs the MAP of the quadratic from `start`; returns its status and final theta.
fn quadratic_map(
    f: &ConcaveQuadratic,
    prior: &BoxPrior<'_>,
    start: &[f32],
) -> (MapStatus, Vec<f32>) {
    let p = f.p();
    let pairs = [Pair {
        state: 0,
        action: 0,
    }];
    let demo = Demonstration::with_dims(1, 1, &pairs).unwrap();
    let posterior = Posterior::new_checked(f, prior, demo).unwrap();
    let (mut solution, mut spare) = (Value::default(), Value::default());
    let (mut theta, mut grad, mut trial) = (start.to_vec(), vec![0.0; p], vec![0.0; p]);
    let mut pairs = vec![0.0; pairs_len(p, OPTIONS.memory as usize)];
    let buffers = MapBuffers {
        solution: &mut solution,
        spare: &mut spare,
        theta: &mut theta,
        grad: &mut grad,
        trial: &mut trial,
        pairs: &mut pairs,
    };
    let mut state = MapState::new_checked(posterior, OPTIONS, buffers).unwrap();
    let status = state.run(&mut ()).unwrap();
    (status, state.theta().to_vec())
}

#[test]
fn map_reaches_the_maximiser_of_a_concave_quadratic() {
    // A symmetric positive definite H (eigenvalues between about 0.6 and 5) with the
    // maximiser m inside the box [-2, 2]^4.
    let h = vec![
        4.0, 1.0, 0.5, 0.0, //
        1.0, 3.0, 0.0, 0.5, //
        0.5, 0.0, 2.0, 0.3, //
        0.0, 0.5, 0.3, 1.0,
    ];
    let inside = ConcaveQuadratic {
        h: h.clone(),
        m: vec![0.7, -1.2, 0.3, 1.5],
    };
    let prior = BoxPrior::uniform(-2.0, 2.0).unwrap();
    let starts: [[f32; 4]; 3] = [
        [0.0, 0.0, 0.0, 0.0],
        [-2.0, 2.0, -2.0, -2.0],
        [1.9, 1.9, 1.9, 1.9],
    ];
    for start in starts {
        let (status, theta) = quadratic_map(&inside, &prior, &start);
        assert_eq!(status, MapStatus::Converged, "from {start:?}: at {theta:?}");
        // Converged: |g| <= 1e-4 * 4 in every coordinate, so |theta - m| <= |H^-1| 4e-4
        // (|H^-1| < 2); 1e-3 leaves room for the f32 gradient.
        for (i, (&t, &m)) in theta.iter().zip(&inside.m).enumerate() {
            assert!(
                (f64::from(t) - m).abs() <= 1e-3,
                "from {start:?}: theta[{i}] = {t}, maximiser {m}"
            );
        }
        let pg = projected_gradient(&prior, &theta, &inside.gradient_f64(&theta));
        assert!(pg <= 1e-4, "from {start:?}: projected gradient {pg}");
    }

    // A diagonal H with the unconstrained maximiser outside the box in two coordinates: the
    // box's maximiser is the clamp of m, where the gradient points out of the box.
    let outside = ConcaveQuadratic {
        h: vec![
            2.0, 0.0, 0.0, //
            0.0, 1.0, 0.0, //
            0.0, 0.0, 0.5,
        ],
        m: vec![3.0, -0.5, -4.0],
    };
    let lo = [-1.0f32, -1.0, -2.0];
    let hi = [1.0f32, 1.0, 0.0];
    let prior = BoxPrior::per_parameter(&lo, &hi).unwrap();
    let want = [1.0f64, -0.5, -2.0];
    for start in [[0.0f32, 0.0, -1.0], [-1.0, 1.0, 0.0]] {
        let (status, theta) = quadratic_map(&outside, &prior, &start);
        assert_eq!(status, MapStatus::Converged, "from {start:?}: at {theta:?}");
        for (i, (&t, &w)) in theta.iter().zip(&want).enumerate() {
            assert!(
                (f64::from(t) - w).abs() <= 1e-3,
                "from {start:?}: theta[{i}] = {t}, constrained maximiser {w}"
            );
        }
        let pg = projected_gradient(&prior, &theta, &outside.gradient_f64(&theta));
        assert!(pg <= 1e-4, "from {start:?}: projected gradient {pg}");
    }
}

/// The maximiser of `sum_a n_a eta r_a - n logsumexp(eta r) - |r|^2 / (2 s^2)` by Newton's
/// method in `f64` (the objective is strictly concave; its Hessian is
/// `-n eta^2 (diag(pi) - pi pi^T) - I / s^2`).
fn bandit_maximiser(counts: &[f64], eta: f64, s: f64) -> Vec<f64> {
    let a = counts.len();
    let n: f64 = counts.iter().sum();
    let mut r = vec![0.0f64; a];
    for _ in 0..100 {
        let m = r.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let w: Vec<f64> = r.iter().map(|&v| (eta * (v - m)).exp()).collect();
        let total: f64 = w.iter().sum();
        let pi: Vec<f64> = w.iter().map(|v| v / total).collect();
        let g: Vec<f64> = (0..a)
            .map(|i| eta * (counts[i] - n * pi[i]) - r[i] / (s * s))
            .collect();
        // Solve H d = -g with H = -(n eta^2 (diag(pi) - pi pi^T) + I / s^2), by Gaussian
        // elimination on the positive definite -H.
        let mut m = vec![0.0f64; a * (a + 1)];
        for i in 0..a {
            for j in 0..a {
                let d = if i == j { pi[i] } else { 0.0 };
                m[i * (a + 1) + j] =
                    n * eta * eta * (d - pi[i] * pi[j]) + if i == j { 1.0 / (s * s) } else { 0.0 };
            }
            m[i * (a + 1) + a] = g[i];
        }
        for c in 0..a {
            for row in c + 1..a {
                let f = m[row * (a + 1) + c] / m[c * (a + 1) + c];
                for k in c..=a {
                    m[row * (a + 1) + k] -= f * m[c * (a + 1) + k];
                }
            }
        }
        let mut d = vec![0.0f64; a];
        for row in (0..a).rev() {
            let mut acc = m[row * (a + 1) + a];
            for k in row + 1..a {
                acc -= m[row * (a + 1) + k] * d[k];
            }
            d[row] = acc / m[row * (a + 1) + row];
        }
        for (ri, di) in r.iter_mut().zip(&d) {
            *ri += di;
        }
        if d.iter().all(|x| x.abs() < 1e-14) {
            break;
        }
    }
    r
}

#[test]
fn map_reaches_the_maximiser_of_a_one_state_irl_problem() {
    // One state, three actions that all stay there: Q(0, a) = r(0, a) + gamma V(0), so the
    // demonstration's log-likelihood is that of a softmax of eta r.
    let (run_end, next, prob) = ([1u32, 2, 3], [0u16; 3], [1.0f32; 3]);
    let t = Transitions::new_checked(1, 3, &run_end, &next, &prob).unwrap();
    let mdp = Mdp::new_checked(t, 0.9).unwrap();
    let counts = [5usize, 2, 1];
    let pairs: Vec<Pair> = counts
        .iter()
        .enumerate()
        .flat_map(|(a, &c)| {
            std::iter::repeat_n(
                Pair {
                    state: 0,
                    action: a as u8,
                },
                c,
            )
        })
        .collect();
    let demo = Demonstration::new_checked(&mdp, &pairs).unwrap();
    let eta = 2.0f32;
    let problem =
        Problem::new_checked(mdp, Tabular::new(RewardKind::StateAction, 1, 3), eta).unwrap();
    let std = 0.8f32;
    let prior = GaussianPrior::new(
        BoxPrior::uniform(-5.0, 5.0).unwrap(),
        PerParameter::Uniform(0.0),
        PerParameter::Uniform(std),
    );
    let want = bandit_maximiser(&counts.map(|c| c as f64), f64::from(eta), f64::from(std));
    let posterior = Posterior::new_checked(&problem, &prior, demo).unwrap();
    for start in [[0.0f32, 0.0, 0.0], [-4.0, 4.0, 3.0], [5.0, -5.0, 0.5]] {
        let (mut b1, mut b2) = (WorkspaceBuffers::new(1, 3), WorkspaceBuffers::new(1, 3));
        let (mut solution, mut spare) = (b1.view(1, 3), b2.view(1, 3));
        let (mut theta, mut grad, mut trial) = (start.to_vec(), vec![0.0; 3], vec![0.0; 3]);
        let mut map_pairs = vec![0.0; pairs_len(3, OPTIONS.memory as usize)];
        let buffers = MapBuffers {
            solution: &mut solution,
            spare: &mut spare,
            theta: &mut theta,
            grad: &mut grad,
            trial: &mut trial,
            pairs: &mut map_pairs,
        };
        let mut state = MapState::new_checked(posterior, OPTIONS, buffers).unwrap();
        let status = state.run(&mut ()).unwrap();
        let theta = state.theta().to_vec();
        assert_eq!(status, MapStatus::Converged, "from {start:?}: at {theta:?}");
        // Converged: every projected gradient entry is at most 1e-4 of the side (1e-3); the
        // Hessian's smallest eigenvalue is 1 / s^2 = 1.6, so |theta - r*| <= 1e-3 / 1.6 per
        // unit of gradient, and 2e-3 leaves room for f32 rounding of the gradient.
        for (i, (&t, &w)) in theta.iter().zip(&want).enumerate() {
            assert!(
                (f64::from(t) - w).abs() <= 2e-3,
                "from {start:?}: theta[{i}] = {t}, maximiser {w} ({want:?})"
            );
        }
        // The projected gradient there, from the definitions in f64.
        let n: f64 = counts.iter().sum::<usize>() as f64;
        let e = f64::from(eta);
        let m = theta.iter().fold(f32::NEG_INFINITY, |m, &v| m.max(v));
        let w: Vec<f64> = theta
            .iter()
            .map(|&v| (e * f64::from(v - m)).exp())
            .collect();
        let total: f64 = w.iter().sum();
        let g: Vec<f64> = (0..3)
            .map(|i| {
                e * (counts[i] as f64 - n * w[i] / total)
                    - f64::from(theta[i]) / f64::from(std * std)
            })
            .collect();
        let pg = projected_gradient(&prior, &theta, &g);
        assert!(
            pg <= 2e-4,
            "from {start:?}: projected gradient {pg} ({g:?})"
        );
    }
}
