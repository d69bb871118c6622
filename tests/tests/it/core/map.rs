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
    LogPosterior, MapOptions, MapState, MapStatus, Mdp, Pair, PerParameter, Prior, RewardKind,
    Tabular, TabularLikelihood, Transitions,
};
use active_irl_tests::WorkspaceBuffers;

/// A smooth objective of the test's own, in `f64`, for the MAP through the core's traits
/// ([`Curve`]).
trait Objective {
    fn p(&self) -> usize;
    fn value_f64(&self, theta: &[f32]) -> f64;
    fn gradient_f64(&self, theta: &[f32]) -> Vec<f64>;
    /// The "greedy policy" at `theta` (what the MAP's policy-stable rule watches): the same
    /// everywhere unless an objective says otherwise.
    fn policy(&self, _theta: &[f32]) -> u8 {
        0
    }
}

/// `F(theta) = -1/2 (theta - m)^T H (theta - m)`, `P <= 4`.
struct ConcaveQuadratic {
    h: Vec<f64>,
    m: Vec<f64>,
}

impl Objective for ConcaveQuadratic {
    fn p(&self) -> usize {
        self.m.len()
    }

    fn value_f64(&self, theta: &[f32]) -> f64 {
        let g = self.gradient_f64(theta);
        let d = theta.iter().zip(&self.m).map(|(&t, m)| f64::from(t) - m);
        0.5 * g.iter().zip(d).map(|(g, d)| g * d).sum::<f64>()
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

/// `F(theta) = -cos(theta)`, one parameter: convex on `[-pi/2, pi/2]`, concave around its
/// maximiser `pi`, so a step through the convex part has negative curvature (`s.y < 0`).
struct NegCosine;

impl Objective for NegCosine {
    fn p(&self) -> usize {
        1
    }

    fn value_f64(&self, theta: &[f32]) -> f64 {
        -f64::from(theta[0]).cos()
    }

    fn gradient_f64(&self, theta: &[f32]) -> Vec<f64> {
        vec![f64::from(theta[0]).sin()]
    }
}

/// `F(x, y, z) = -cos(x) - (y^2 + 10 z^2) / 2`: [`NegCosine`] beside a bowl, so that a step
/// from the convex stretch of the cosine has negative curvature in `x` while the bowl's
/// curvature is worth remembering.
struct CosineAndBowl;

impl Objective for CosineAndBowl {
    fn p(&self) -> usize {
        3
    }

    fn value_f64(&self, theta: &[f32]) -> f64 {
        let [x, y, z] = [0, 1, 2].map(|i| f64::from(theta[i]));
        -x.cos() - 0.5 * (y * y + 10.0 * z * z)
    }

    fn gradient_f64(&self, theta: &[f32]) -> Vec<f64> {
        let [x, y, z] = [0, 1, 2].map(|i| f64::from(theta[i]));
        vec![x.sin(), -y, -10.0 * z]
    }
}

/// Rosenbrock's valley `F(x, y) = -(1 - x)^2 - 100 (y - x^2)^2` (maximum 0 at `(1, 1)`),
/// whose ascent creeps along a curved valley, with a "policy" that changes at every point (the
/// low bits of `x`): the policy-stable rule never ends it, so only the stalled rule and the
/// certificate can.
struct RestlessValley;

impl Objective for RestlessValley {
    fn p(&self) -> usize {
        2
    }

    fn value_f64(&self, theta: &[f32]) -> f64 {
        let (x, y) = (f64::from(theta[0]), f64::from(theta[1]));
        -(1.0 - x).powi(2) - 100.0 * (y - x * x).powi(2)
    }

    fn gradient_f64(&self, theta: &[f32]) -> Vec<f64> {
        let (x, y) = (f64::from(theta[0]), f64::from(theta[1]));
        vec![
            2.0 * (1.0 - x) + 400.0 * x * (y - x * x),
            -200.0 * (y - x * x),
        ]
    }

    fn policy(&self, theta: &[f32]) -> u8 {
        theta[0].to_bits() as u8
    }
}

/// The "solution" of an [`Objective`] at a point: its value.
#[derive(Default)]
struct Value {
    value: f32,
    policy: [u8; 1],
}

/// An [`Objective`] as the core's likelihood (the log-likelihood is the objective).
struct Curve<'a, T>(&'a T);

impl<T: Objective> Likelihood<Value> for Curve<'_, T> {
    fn num_params(&self) -> usize {
        self.0.p()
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
        solution.value = self.0.value_f64(theta) as f32;
        solution.policy = [self.0.policy(theta)];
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

impl<T: Objective> LikelihoodGradient<Value> for Curve<'_, T> {
    fn gradient(
        &self,
        theta: &[f32],
        _: &mut Value,
        _: &Demonstration<'_>,
        grad: &mut [f32],
    ) -> Result<Cost, Error> {
        for (g, v) in grad.iter_mut().zip(self.0.gradient_f64(theta)) {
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
    let run = objective_map(f, prior, start, OPTIONS);
    (run.status, run.theta)
}

/// How a MAP run ended.
struct MapRun {
    status: MapStatus,
    theta: Vec<f32>,
    cost: Cost,
}

/// The MAP of `f` over `prior`'s box from `start` with `options`.
fn objective_map(
    f: &impl Objective,
    prior: &BoxPrior<'_>,
    start: &[f32],
    options: MapOptions,
) -> MapRun {
    let f = Curve(f);
    let pairs = [Pair {
        state: 0,
        action: 0,
    }];
    let demo = Demonstration::with_dims(1, 1, &pairs).unwrap();
    let posterior = LogPosterior::new_checked(&f, prior, demo).unwrap();
    let (mut solution, mut spare) = (Value::default(), Value::default());
    run_map(posterior, options, &mut solution, &mut spare, start)
}

/// Runs the MAP of `posterior` from `start` with `options`, in the two solutions given.
fn run_map<L: LikelihoodGradient<W>, P: Prior, W>(
    posterior: LogPosterior<'_, L, P>,
    options: MapOptions,
    solution: &mut W,
    spare: &mut W,
    start: &[f32],
) -> MapRun {
    let p = start.len();
    let (mut theta, mut grad, mut trial) = (start.to_vec(), vec![0.0; p], vec![0.0; p]);
    let mut pairs = vec![0.0; pairs_len(p, options.memory as usize)];
    let buffers = MapBuffers {
        solution,
        spare,
        theta: &mut theta,
        grad: &mut grad,
        trial: &mut trial,
        pairs: &mut pairs,
    };
    let mut state = MapState::new_checked(posterior, options, buffers).unwrap();
    let status = state.run(&mut ()).unwrap();
    MapRun {
        status,
        theta: state.theta().to_vec(),
        cost: state.cost(),
    }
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

/// A first trial that overshoots by far (the first step moves a tenth of the box side, 200
/// here, where the maximiser is 0.5 away) is brought back by the safeguarded quadratic
/// interpolation, by at most a tenth per trial (200, 20, 2, then the parabola's exact
/// maximiser along the line): four trials, where halving the step would take nine.
#[test]
fn the_line_search_interpolates_back_from_an_overshoot() {
    let f = ConcaveQuadratic {
        h: vec![1.0],
        m: vec![0.5],
    };
    let prior = BoxPrior::uniform(-1000.0, 1000.0).unwrap();
    let run = objective_map(&f, &prior, &[0.0], OPTIONS);
    assert_eq!(run.status, MapStatus::Converged, "at {:?}", run.theta);
    assert!((run.theta[0] - 0.5).abs() <= 1e-3, "at {:?}", run.theta);
    assert!(
        run.cost.line_search_trials <= 5,
        "{} line-search trials",
        run.cost.line_search_trials
    );
}

/// A step through a convex stretch has negative curvature (`s.y < 0`) and must stay out of
/// the L-BFGS memory (its inverse-Hessian estimate would be negative, the direction one of
/// descent): on `-cos` over `[0.3, 4]` from 0.4 the first step has `s.y < 0`, and the MAP
/// still reaches the maximiser `pi`.
#[test]
fn a_step_of_negative_curvature_stays_out_of_the_memory() {
    let prior = BoxPrior::uniform(0.3, 4.0).unwrap();
    for start in [0.4f32, 0.31] {
        let run = objective_map(&NegCosine, &prior, &[start], OPTIONS);
        assert_eq!(
            run.status,
            MapStatus::Converged,
            "from {start}: at {:?}",
            run.theta
        );
        assert!(
            (f64::from(run.theta[0]) - std::f64::consts::PI).abs() <= 1e-3,
            "from {start}: at {:?}",
            run.theta
        );
    }
}

/// The step tolerance is a fraction of each box side: on a box 1e-3 wide, a step of 0.6 of
/// the side is far above it, and the MAP goes from 9e-4 to the maximiser 3e-4.
#[test]
fn steps_are_measured_against_the_box_side() {
    let f = ConcaveQuadratic {
        h: vec![1e4],
        m: vec![3e-4],
    };
    let prior = BoxPrior::uniform(0.0, 1e-3).unwrap();
    let run = objective_map(&f, &prior, &[9e-4], OPTIONS);
    assert!(
        (f64::from(run.theta[0]) - 3e-4).abs() <= 1e-6,
        "{:?} at {:?}",
        run.status,
        run.theta
    );
}

/// The default stop rules (the greedy policy unchanged for 3 steps that gained less than
/// `1e-2 (1 + |F|)` in all, or a stalled window) end the ascent near the top: on the
/// quadratic (maximum 0) the final objective, in `f64` from the definitions, is within 2e-3
/// of it (the runs end 1e-4 or less below; a stop on three steps' gain alone, without its
/// tolerance, ends the spectral run 2e-2 below), and on the one-state problem (`F*` from
/// Newton's method) within `2e-2 (1 + |F*|)`.
#[test]
fn the_default_stop_rules_end_near_the_maximum() {
    let want = bandit_maximiser(
        &BANDIT_COUNTS.map(|c| c as f64),
        f64::from(BANDIT_ETA),
        f64::from(BANDIT_STD),
    );
    let best = bandit_objective(&want);
    // The quadratic's greedy policy never changes: only the gain decides there.
    let f = ConcaveQuadratic {
        h: vec![
            4.0, 1.0, 0.5, 0.0, //
            1.0, 3.0, 0.0, 0.5, //
            0.5, 0.0, 2.0, 0.3, //
            0.0, 0.5, 0.3, 1.0,
        ],
        m: vec![0.7, -1.2, 0.3, 1.5],
    };
    let prior = BoxPrior::uniform(-2.0, 2.0).unwrap();
    // With the L-BFGS memory and without it (spectral projected gradient: more steps, where
    // the stop rules have to wait for the gain to fall).
    let spectral = MapOptions {
        memory: 0,
        ..MapOptions::DEFAULT
    };
    let runs = [[-2.0f32, 2.0, -2.0, -2.0], [1.9, 1.9, 1.9, 1.9]]
        .into_iter()
        .flat_map(|start| [(start, MapOptions::DEFAULT), (start, spectral)]);
    for (start, options) in runs {
        let run = objective_map(&f, &prior, &start, options);
        let gap = -f.value_f64(&run.theta);
        assert!(
            (0.0..=2e-3).contains(&gap),
            "from {start:?}, memory {}: {:?} at {:?}, {gap} below the maximum 0",
            options.memory,
            run.status,
            run.theta
        );
    }
    for start in [[0.5f32, -4.0, -4.0], [5.0, -5.0, 0.5], [4.0, 3.9, 3.8]] {
        let (status, theta) = bandit_map(start, MapOptions::DEFAULT);
        let r: Vec<f64> = theta.iter().map(|&t| f64::from(t)).collect();
        let gap = best - bandit_objective(&r);
        assert!(
            (0.0..=2e-2 * (1.0 + best.abs())).contains(&gap),
            "from {start:?}: {status:?} at {theta:?}, {gap} below the maximum {best} at {want:?}"
        );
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

/// The one-state problem of the tests below: one state, three actions that all stay there,
/// so `Q(0, a) = r(0, a) + gamma V(0)` and the demonstration's log-likelihood is that of a
/// softmax of `eta r`; a Gaussian prior of standard deviation `BANDIT_STD` inside [-5, 5].
const BANDIT_COUNTS: [usize; 3] = [5, 2, 1];
const BANDIT_ETA: f32 = 2.0;
const BANDIT_STD: f32 = 0.8;

/// The MAP of the one-state problem from `start` with `options`.
fn bandit_map(start: [f32; 3], options: MapOptions) -> (MapStatus, Vec<f32>) {
    let (run_end, next, prob) = ([1u32, 2, 3], [0u16; 3], [1.0f32; 3]);
    let t = Transitions::new_checked(1, 3, &run_end, &next, &prob).unwrap();
    let mdp = Mdp::new_checked(t, 0.9).unwrap();
    let pairs: Vec<Pair> = BANDIT_COUNTS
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
    let problem = TabularLikelihood::new_checked(
        mdp,
        Tabular::new(RewardKind::StateAction, 1, 3),
        BANDIT_ETA,
    )
    .unwrap();
    let prior = GaussianPrior::new(
        BoxPrior::uniform(-5.0, 5.0).unwrap(),
        PerParameter::Uniform(0.0),
        PerParameter::Uniform(BANDIT_STD),
    );
    let posterior = LogPosterior::new_checked(&problem, &prior, demo).unwrap();
    let (mut b1, mut b2) = (WorkspaceBuffers::new(1, 3), WorkspaceBuffers::new(1, 3));
    let (mut solution, mut spare) = (b1.view(1, 3), b2.view(1, 3));
    let run = run_map(posterior, options, &mut solution, &mut spare, &start);
    (run.status, run.theta)
}

/// The one-state problem's log-posterior in `f64`, from the definitions (up to a constant):
/// `sum_a n_a eta r_a - n logsumexp(eta r) - |r|^2 / (2 s^2)`.
fn bandit_objective(r: &[f64]) -> f64 {
    let (eta, s) = (f64::from(BANDIT_ETA), f64::from(BANDIT_STD));
    let n: f64 = BANDIT_COUNTS.iter().sum::<usize>() as f64;
    let m = r.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let lse = eta * m + r.iter().map(|&x| (eta * (x - m)).exp()).sum::<f64>().ln();
    let linear: f64 = BANDIT_COUNTS
        .iter()
        .zip(r)
        .map(|(&c, &x)| c as f64 * eta * x)
        .sum();
    linear - n * lse - r.iter().map(|x| x * x).sum::<f64>() / (2.0 * s * s)
}

#[test]
fn map_reaches_the_maximiser_of_a_one_state_irl_problem() {
    let counts = BANDIT_COUNTS;
    let (eta, std) = (BANDIT_ETA, BANDIT_STD);
    let prior = BoxPrior::uniform(-5.0, 5.0).unwrap();
    let want = bandit_maximiser(&counts.map(|c| c as f64), f64::from(eta), f64::from(std));
    for start in [[0.0f32, 0.0, 0.0], [-4.0, 4.0, 3.0], [5.0, -5.0, 0.5]] {
        let (status, theta) = bandit_map(start, OPTIONS);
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

/// The stalled rule ends an ascent only when a window of `2 stable_steps` steps gained less
/// than a tenth of the log-likelihood tolerance: on Rosenbrock's valley, whose policy never
/// settles, the default rules (with the L-BFGS memory and without it) end within 1e-2 of the
/// maximum 0 (in `f64`, from the definition), having climbed from -24.2 (they end 3e-12 and
/// 4e-6 below); a stalled rule that took a window's gain of 0.1 for small (`0.1 + tol (1 +
/// |F|)` for `0.1 tol (1 + |F|)`) ends the spectral run in the valley, 0.52 below.
#[test]
fn the_stalled_rule_waits_for_the_gain_to_stop() {
    let prior = BoxPrior::uniform(-2.0, 2.0).unwrap();
    let spectral = MapOptions {
        memory: 0,
        max_iterations: 2000,
        ..MapOptions::DEFAULT
    };
    let lbfgs = MapOptions {
        max_iterations: 2000,
        ..MapOptions::DEFAULT
    };
    for options in [lbfgs, spectral] {
        let start = [-1.2f32, 1.0];
        assert!((RestlessValley.value_f64(&start) + 24.2).abs() < 1e-4);
        let run = objective_map(&RestlessValley, &prior, &start, options);
        let gap = -RestlessValley.value_f64(&run.theta);
        assert_ne!(
            run.status,
            MapStatus::PolicyStable,
            "the policy never settles"
        );
        assert_ne!(run.status, MapStatus::IterationLimit);
        assert!(
            (0.0..=1e-2).contains(&gap),
            "memory {}: {:?} at {:?}, {gap} below the maximum 0",
            options.memory,
            run.status,
            run.theta
        );
    }
}

/// Steps of negative curvature stay out of the L-BFGS memory, and the pairs of the bowl stay
/// in it: from `x = 0.1` (the cosine's convex stretch) the MAP of [`CosineAndBowl`] converges
/// to `(pi, 0, 0)` in 14, 12 and 12 solves from three starts; letting those steps into the
/// memory (the guard `memory > 0 && s.y > 1e-8 s.s` as `||`) makes the direction's safeguard
/// forget every pair, and the same runs take 34, 22 and 18. A cost bound, deterministic (a
/// count of solves, not a time), with two solves of slack.
#[test]
fn the_memory_keeps_its_curvature_through_a_convex_stretch() {
    let prior = BoxPrior::uniform(-4.0, 4.0).unwrap();
    for y0 in [0.5f32, 1.0, 2.0] {
        let start = [0.1, y0, 1.3 * y0];
        let run = objective_map(&CosineAndBowl, &prior, &start, OPTIONS);
        assert_eq!(
            run.status,
            MapStatus::Converged,
            "from {start:?}: {:?}",
            run.theta
        );
        let pi = std::f64::consts::PI;
        let off = [pi, 0.0, 0.0]
            .iter()
            .zip(&run.theta)
            .map(|(w, &t)| (w - f64::from(t)).abs())
            .fold(0.0, f64::max);
        assert!(off <= 1e-3, "from {start:?}: at {:?}", run.theta);
        assert!(
            run.cost.solves <= 16,
            "from {start:?}: {} solves (14 or fewer with the memory kept)",
            run.cost.solves
        );
    }
}
