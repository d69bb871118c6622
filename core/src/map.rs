//! The MAP reward by projected gradient ascent (paper eqs. 4-5) on a prior's box.
//!
//! The MAP maximises the log-posterior `ln L_theta(D) + ln P(theta)` inside the prior's
//! support box: `theta <- P_box(theta + alpha grad)`, where the step `alpha` comes from a
//! backtracking line search (accept when the log-posterior rises by at least
//! `armijo * grad . (theta' - theta)`, otherwise halve `alpha`). Each accepted step lets
//! `alpha` grow again (Barzilai-Borwein). With the paper's uniform box prior the log-posterior
//! is the log-likelihood. [`MapState::step`] runs one accepted step; [`MapState::run`] loops
//! with an observer. The state borrows everything, so a later call warm-starts from the last
//! MAP. Generic over the [`LikelihoodGradient`] and the [`Prior`].

use crate::error::{Error, Field, check_finite, check_iterations, check_len};
use crate::observe::Observer;
use crate::problem::{Cost, LikelihoodGradient, Posterior, Prior};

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
    /// The log-posterior (log-likelihood plus log-prior) at the current `theta`.
    pub log_posterior: f32,
    /// The step size `alpha` of the last accepted step.
    pub step_size: f32,
    /// MDP solves so far.
    pub solves: u32,
    /// The status after this step.
    pub status: MapStatus,
}

/// Borrowed state of the gradient ascent.
#[derive(Debug)]
pub struct MapState<'p, 'w, L, P, W: ?Sized> {
    posterior: Posterior<'p, L, P>,
    options: MapOptions,
    solution: &'w mut W,
    theta: &'w mut [f32],
    grad: &'w mut [f32],
    trial: &'w mut [f32],
    log_likelihood: f32,
    log_posterior: f32,
    alpha: f32,
    scale: f32,
    iterations: u32,
    cost: Cost,
    status: MapStatus,
}

impl<'p, 'w, L, P, W> MapState<'p, 'w, L, P, W>
where
    L: LikelihoodGradient<W>,
    P: Prior,
    W: ?Sized,
{
    /// Projects the start `theta` into the prior's box, solves there and takes the gradient.
    /// `theta`, `grad` and `trial` each have length `P`. `solution`'s warm starts are used.
    pub fn new_checked(
        posterior: Posterior<'p, L, P>,
        options: MapOptions,
        solution: &'w mut W,
        theta: &'w mut [f32],
        grad: &'w mut [f32],
        trial: &'w mut [f32],
    ) -> Result<Self, Error> {
        options.check()?;
        let likelihood = posterior.likelihood();
        let prior = posterior.prior();
        likelihood.check_solution(solution)?;
        let p = likelihood.num_params();
        check_len(Field::Theta, theta, p)?;
        check_len(Field::Buffer, grad, p)?;
        check_len(Field::Buffer, trial, p)?;
        check_finite(Field::Theta, theta)?;
        prior.project(theta);
        let mut cost = likelihood.solve(theta, solution)?;
        let (log_likelihood, log_prior) = posterior.log_terms(theta, solution)?;
        cost += likelihood.gradient(theta, solution, posterior.demonstration(), grad)?;
        prior.add_gradient(theta, grad);
        let scale = prior.widest_side(p);
        let gmax = grad.iter().fold(0.0f32, |m, g| m.max(g.abs()));
        let alpha = if gmax > 0.0 && scale > 0.0 {
            options.initial_step * scale / gmax
        } else {
            0.0
        };
        Ok(MapState {
            posterior,
            options,
            solution,
            theta,
            grad,
            trial,
            log_likelihood,
            log_posterior: log_likelihood + log_prior,
            alpha,
            scale,
            iterations: 0,
            cost,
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
        let likelihood = self.posterior.likelihood();
        let prior = self.posterior.prior();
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
                let (lo, hi) = prior.bounds(i);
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
            self.cost += likelihood.solve(self.trial, self.solution)?;
            self.cost.line_search_trials += 1;
            let (ll, lp) = self.posterior.log_terms(self.trial, self.solution)?;
            let objective = ll + lp;
            if objective >= self.log_posterior + self.options.armijo * directional
                && objective >= self.log_posterior
            {
                let gain = objective - self.log_posterior;
                // Keep the step s = theta' - theta in `trial` for the next step size.
                let mut step_square = 0.0f32;
                for (s, t) in self.trial.iter_mut().zip(self.theta.iter_mut()) {
                    let step = *s - *t;
                    *t = *s;
                    *s = step;
                    step_square += step * step;
                }
                self.log_likelihood = ll;
                self.log_posterior = objective;
                self.cost += likelihood.gradient(
                    self.theta,
                    self.solution,
                    self.posterior.demonstration(),
                    self.grad,
                )?;
                prior.add_gradient(self.theta, self.grad);
                self.iterations += 1;
                // Barzilai-Borwein: alpha = s.s / -(s.y) with y = g' - g, the secant estimate
                // of the inverse curvature along the step; where the objective is not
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
                self.status = if gain <= self.options.loglik_tolerance * (1.0 + objective.abs()) {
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

    /// Re-solves at the accepted `theta` so that the solution matches it again (after a
    /// rejected trial overwrote it).
    fn restore(&mut self) -> Result<(), Error> {
        if self.cost.line_search_trials > 0 {
            self.cost += self
                .posterior
                .likelihood()
                .solve(self.theta, self.solution)?;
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
            log_posterior: self.log_posterior,
            step_size: self.alpha * 0.5,
            solves: self.cost.solves,
            status: self.status,
        }
    }

    /// The current `theta`.
    pub fn theta(&self) -> &[f32] {
        self.theta
    }

    /// The gradient of the log-posterior at the current `theta`.
    pub fn gradient(&self) -> &[f32] {
        self.grad
    }

    /// The log-likelihood at the current `theta`.
    pub fn log_likelihood(&self) -> f32 {
        self.log_likelihood
    }

    /// The log-posterior at the current `theta` (the log-likelihood for a flat prior).
    pub fn log_posterior(&self) -> f32 {
        self.log_posterior
    }

    /// The solution at the current `theta` (its `Q*`, policy and reward).
    pub fn solution(&self) -> &W {
        self.solution
    }

    /// The status.
    pub fn status(&self) -> MapStatus {
        self.status
    }

    /// MDP solves so far.
    pub fn solves(&self) -> u32 {
        self.cost.solves
    }

    /// Everything spent so far, by kind.
    pub fn cost(&self) -> Cost {
        self.cost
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
