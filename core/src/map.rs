//! The MAP reward by projected gradient ascent (paper eqs. 4-5) on a box prior.
//!
//! The prior is uniform on a box `[lo_i, hi_i]`, so the MAP maximises the log-likelihood
//! inside it: `theta <- P_box(theta + alpha grad)`, where the step `alpha` comes from a
//! backtracking line search (accept when the log-likelihood rises by at least
//! `armijo * grad . (theta' - theta)`, otherwise halve `alpha`). Each accepted step lets
//! `alpha` grow again. [`MapState::step`] runs one accepted step; [`MapState::run`] loops with
//! an observer. The state borrows everything, so a later call warm-starts from the last MAP.

use crate::error::{Error, Field, check_finite, check_iterations, check_len};
use crate::gradient::Problem;
use crate::model::RewardModel;
use crate::observe::Observer;
use crate::workspace::WorkspaceMut;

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
    pub fn check_params(&self, num_params: usize) -> Result<(), Error> {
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

    /// Clamps `theta` into the box.
    pub fn project(&self, theta: &mut [f32]) {
        for (i, t) in theta.iter_mut().enumerate() {
            let (lo, hi) = self.bounds(i);
            *t = t.clamp(lo, hi);
        }
    }

    /// Whether `theta` lies in the box.
    pub fn contains(&self, theta: &[f32]) -> bool {
        theta.iter().enumerate().all(|(i, &t)| {
            let (lo, hi) = self.bounds(i);
            lo <= t && t <= hi
        })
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

/// Settings of the gradient ascent.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct MapOptions {
    /// The largest number of accepted steps.
    pub max_iterations: u32,
    /// The first trial step moves the largest coordinate by this fraction of the widest box
    /// side.
    pub initial_step: f32,
    /// Sufficient-increase constant of the line search.
    pub armijo: f32,
    /// Halvings of the step before the line search gives up.
    pub max_backtracks: u32,
    /// Converged when a full projected step moves no coordinate by more than this fraction
    /// of its box side.
    pub step_tolerance: f32,
    /// Converged when an accepted step raises the log-likelihood by less than this
    /// (relative to `1 + |loglik|`).
    pub loglik_tolerance: f32,
}

impl MapOptions {
    /// 200 iterations, initial step 0.1, Armijo 1e-4, 30 backtracks, step tolerance 1e-5,
    /// log-likelihood tolerance 1e-4 (a step that gains less than `1e-4 (1 + |ll|)` ends the
    /// ascent: with few pairs on many free rewards the likelihood keeps creeping up as rewards
    /// move toward the box faces, and the active loop warm-starts the next MAP anyway).
    pub const DEFAULT: MapOptions = MapOptions {
        max_iterations: 200,
        initial_step: 0.1,
        armijo: 1e-4,
        max_backtracks: 30,
        step_tolerance: 1e-5,
        loglik_tolerance: 1e-4,
    };

    fn check(&self) -> Result<(), Error> {
        let positive = |v: f32, at| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(Error::OutOfRange {
                    field: Field::Option,
                    at,
                    value: v,
                })
            }
        };
        positive(self.initial_step, 0)?;
        positive(self.step_tolerance, 1)?;
        positive(self.loglik_tolerance, 2)?;
        if !(self.armijo.is_finite() && (0.0..1.0).contains(&self.armijo)) {
            return Err(Error::OutOfRange {
                field: Field::Option,
                at: 3,
                value: self.armijo,
            });
        }
        check_iterations(self.max_iterations)
    }
}

impl Default for MapOptions {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// Where the ascent stands.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum MapStatus {
    /// More steps may help.
    Running,
    /// A stop rule holds (small projected step or small increase).
    Converged,
    /// `max_iterations` steps were taken.
    IterationLimit,
    /// No step size gave a sufficient increase.
    LineSearchFailed,
}

impl MapStatus {
    /// `running`, `converged`, `iteration_limit` or `line_search_failed`.
    pub fn as_str(self) -> &'static str {
        match self {
            MapStatus::Running => "running",
            MapStatus::Converged => "converged",
            MapStatus::IterationLimit => "iteration_limit",
            MapStatus::LineSearchFailed => "line_search_failed",
        }
    }
}

/// What an observer of [`MapState`] sees after each step.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct MapIterate {
    /// Accepted steps so far.
    pub iteration: u32,
    /// The log-likelihood at the current `theta`.
    pub log_likelihood: f32,
    /// The step size `alpha` of the last accepted step.
    pub step_size: f32,
    /// MDP solves so far.
    pub solves: u32,
    /// The status after this step.
    pub status: MapStatus,
}

/// Borrowed state of the gradient ascent.
#[derive(Debug)]
pub struct MapState<'p, 'a, 'b, M> {
    problem: &'p Problem<'a, M>,
    prior: BoxPrior<'p>,
    options: MapOptions,
    ws: WorkspaceMut<'b>,
    theta: &'b mut [f32],
    grad: &'b mut [f32],
    trial: &'b mut [f32],
    log_likelihood: f32,
    alpha: f32,
    scale: f32,
    iterations: u32,
    solves: u32,
    status: MapStatus,
}

impl<'p, 'a, 'b, M: RewardModel> MapState<'p, 'a, 'b, M> {
    /// Projects the start `theta` into the box, solves there and takes the gradient.
    /// `theta`, `grad` and `trial` each have length `P`. The workspace's values and adjoint
    /// are the warm starts.
    pub fn new_checked(
        problem: &'p Problem<'a, M>,
        prior: BoxPrior<'p>,
        options: MapOptions,
        mut ws: WorkspaceMut<'b>,
        theta: &'b mut [f32],
        grad: &'b mut [f32],
        trial: &'b mut [f32],
    ) -> Result<Self, Error> {
        options.check()?;
        let p = problem.model().num_params();
        prior.check_params(p)?;
        check_len(Field::Theta, theta, p)?;
        check_len(Field::Buffer, grad, p)?;
        check_len(Field::Buffer, trial, p)?;
        check_finite(Field::Theta, theta)?;
        prior.project(theta);
        let eval = problem.evaluate(theta, &mut ws, Some(grad))?;
        let scale = (0..p)
            .map(|i| prior.bounds(i))
            .fold(0.0f32, |m, (lo, hi)| m.max(hi - lo));
        let gmax = grad.iter().fold(0.0f32, |m, g| m.max(g.abs()));
        let alpha = if gmax > 0.0 && scale > 0.0 {
            options.initial_step * scale / gmax
        } else {
            0.0
        };
        Ok(MapState {
            problem,
            prior,
            options,
            ws,
            theta,
            grad,
            trial,
            log_likelihood: eval.log_likelihood,
            alpha,
            scale,
            iterations: 0,
            solves: 1,
            status: if alpha == 0.0 {
                MapStatus::Converged
            } else {
                MapStatus::Running
            },
        })
    }

    /// One accepted step (or the end): returns the status after it.
    pub fn step(&mut self) -> Result<MapStatus, Error> {
        if self.status != MapStatus::Running {
            return Ok(self.status);
        }
        if self.iterations >= self.options.max_iterations {
            self.status = MapStatus::IterationLimit;
            return Ok(self.status);
        }
        let mut alpha = self.alpha;
        let mut tried_full = false;
        for _ in 0..=self.options.max_backtracks {
            let mut max_move = 0.0f32;
            let mut directional = 0.0f32;
            for (i, ((t, &x), &g)) in self
                .trial
                .iter_mut()
                .zip(self.theta.iter())
                .zip(self.grad.iter())
                .enumerate()
            {
                let (lo, hi) = self.prior.bounds(i);
                *t = (x + alpha * g).clamp(lo, hi);
                let width = (hi - lo).max(f32::MIN_POSITIVE);
                max_move = max_move.max((*t - x).abs() / width);
                directional += g * (*t - x);
            }
            if max_move <= self.options.step_tolerance {
                // Even this step moves nothing: the projected gradient is (numerically) zero
                // when the step is the full one, otherwise we backtracked too far.
                self.status = if tried_full {
                    MapStatus::LineSearchFailed
                } else {
                    MapStatus::Converged
                };
                self.restore()?;
                return Ok(self.status);
            }
            tried_full = true;
            let eval = self.problem.evaluate(self.trial, &mut self.ws, None)?;
            self.solves += 1;
            let ll = eval.log_likelihood;
            if ll >= self.log_likelihood + self.options.armijo * directional
                && ll >= self.log_likelihood
            {
                let gain = ll - self.log_likelihood;
                // Keep the step s = theta' - theta in `trial` for the next step size.
                let mut step_square = 0.0f32;
                for (s, t) in self.trial.iter_mut().zip(self.theta.iter_mut()) {
                    let step = *s - *t;
                    *t = *s;
                    *s = step;
                    step_square += step * step;
                }
                self.log_likelihood = ll;
                self.problem.gradient(self.theta, &mut self.ws, self.grad)?;
                self.iterations += 1;
                // Barzilai-Borwein: alpha = s.s / -(s.y) with y = g' - g, the secant estimate
                // of the inverse curvature along the step; where the likelihood is not
                // concave along it (s.y >= 0), keep growing the step instead.
                let s_dot_new: f32 = self
                    .trial
                    .iter()
                    .zip(self.grad.iter())
                    .map(|(s, g)| s * g)
                    .sum();
                let curvature = directional - s_dot_new;
                self.alpha = if curvature > 0.0 && step_square > 0.0 {
                    (step_square / curvature).clamp(alpha * 1e-3, alpha * 1e3)
                } else {
                    alpha * 2.0
                };
                self.status = if gain <= self.options.loglik_tolerance * (1.0 + ll.abs()) {
                    MapStatus::Converged
                } else if self.iterations >= self.options.max_iterations {
                    MapStatus::IterationLimit
                } else {
                    MapStatus::Running
                };
                return Ok(self.status);
            }
            alpha *= 0.5;
        }
        self.status = MapStatus::LineSearchFailed;
        self.restore()?;
        Ok(self.status)
    }

    /// Re-solves at the accepted `theta` so that the workspace matches it again.
    fn restore(&mut self) -> Result<(), Error> {
        if self.solves > 1 {
            self.problem.solve(self.theta, &mut self.ws)?;
            self.solves += 1;
        }
        Ok(())
    }

    /// Steps until the status is no longer [`MapStatus::Running`], showing each step to
    /// `observer`.
    pub fn run(&mut self, observer: &mut impl Observer<MapIterate>) -> Result<MapStatus, Error> {
        while self.status == MapStatus::Running {
            self.step()?;
            observer.observe(&self.iterate());
        }
        Ok(self.status)
    }

    /// The current iterate summary.
    pub fn iterate(&self) -> MapIterate {
        MapIterate {
            iteration: self.iterations,
            log_likelihood: self.log_likelihood,
            step_size: self.alpha * 0.5,
            solves: self.solves,
            status: self.status,
        }
    }

    /// The current `theta`.
    pub fn theta(&self) -> &[f32] {
        self.theta
    }

    /// The gradient at the current `theta`.
    pub fn gradient(&self) -> &[f32] {
        self.grad
    }

    /// The log-likelihood at the current `theta`.
    pub fn log_likelihood(&self) -> f32 {
        self.log_likelihood
    }

    /// The workspace (its `Q*`, policy and reward match the current `theta`).
    pub fn workspace(&self) -> &WorkspaceMut<'b> {
        &self.ws
    }

    /// Ends the ascent and returns the workspace for the next use.
    pub fn into_workspace(self) -> WorkspaceMut<'b> {
        self.ws
    }

    /// The status.
    pub fn status(&self) -> MapStatus {
        self.status
    }

    /// MDP solves so far.
    pub fn solves(&self) -> u32 {
        self.solves
    }

    /// Accepted steps so far.
    pub fn iterations(&self) -> u32 {
        self.iterations
    }

    /// The widest box side (the scale of the step tolerance).
    pub fn scale(&self) -> f32 {
        self.scale
    }
}
