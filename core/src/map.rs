//! The MAP reward by projected gradient ascent (paper eqs. 4-5) on a prior's box: projected
//! L-BFGS with a fixed small memory in caller storage.
//!
//! The MAP maximises the log-posterior `F(theta) = ln L_theta(D) + ln P(theta)` inside the
//! prior's support box `B` (with the paper's uniform box prior, `F` is the log-likelihood).
//! With the greedy policy fixed, the tabular likelihood is concave in the reward (a sum of
//! log-softmaxes of `Q = M r`), so a quasi-Newton direction fits it well between the policy
//! changes. Each step:
//!
//! 1. the *binding* coordinates (at a bound, with the gradient pushing outwards) are held;
//! 2. the direction `d` is the L-BFGS two-loop product `H g` over the last
//!    [`MapOptions::memory`] steps `s` and gradient changes `y` (kept only when `s.y < 0`,
//!    the curvature of an ascent), restricted to the free coordinates; without a usable pair,
//!    or when `g.d <= 0`, the spectral (Barzilai-Borwein) step `alpha g` instead;
//! 3. a backtracking (Armijo) search along the projected arc `P_B(theta + lambda d)`,
//!    `lambda = 1, 1/2, ...`, so that the quasi-Newton step is taken as it is when it
//!    ascends.
//!
//! Each trial point is solved near the current solution ([`crate::Likelihood::solve_near`]:
//! for the tabular MDP, warm policy iteration from the current greedy policy, value iteration
//! from its values past 65,535 states) into a second solution buffer, which becomes the
//! current one when the trial is accepted: a rejected trial costs no re-solve.
//!
//! Stop rules, each status true as stated:
//! - [`MapStatus::Converged`]: a certificate of first-order optimality, the projected gradient
//!   `|P_B(theta + g) - theta|` below [`MapOptions::gradient_tolerance`] times the box side in
//!   every coordinate;
//! - [`MapStatus::PolicyStable`]: what the active loop uses is settled: the greedy policy has
//!   not changed for [`MapOptions::stable_steps`] accepted steps and they gained less than
//!   [`MapOptions::loglik_tolerance`] `(1 + |F|)` in all (the likelihood of a consistent
//!   demonstration keeps creeping up as rewards move toward the box faces, without changing
//!   any greedy action);
//! - [`MapStatus::Stalled`]: twice as many steps gained less than a tenth of that, while
//!   the greedy policy still changed somewhere (states no pair constrains can flip on
//!   near-ties);
//! - [`MapStatus::IterationLimit`] and [`MapStatus::LineSearchFailed`] otherwise.
//!
//! [`MapState::step`] runs one accepted step; [`MapState::run`] loops with an observer. The
//! state borrows everything, so a later call warm-starts from the last MAP. Generic over the
//! [`LikelihoodGradient`] and the [`Prior`].

use crate::error::{Error, Field, check_finite, check_iterations, check_len};
use crate::likelihood::{Cost, LikelihoodGradient, LogPosterior, Prior};
use crate::observe::Observer;

/// The largest L-BFGS memory.
pub const MAX_MEMORY: usize = 8;

/// Settings of the gradient ascent.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct MapOptions {
    /// The largest number of accepted steps.
    pub max_iterations: u32,
    /// The first (gradient) step moves the largest coordinate by this fraction of the widest
    /// box side.
    pub initial_step: f32,
    /// Sufficient-increase constant of the line search.
    pub armijo: f32,
    /// Shrinkings of the step before the line search gives up.
    pub max_backtracks: u32,
    /// The line search fails when a step moves no coordinate by more than this fraction of
    /// its box side.
    pub step_tolerance: f32,
    /// [`MapStatus::Converged`] when the projected gradient `|P(theta + g) - theta|` is at
    /// most this fraction of the box side in every coordinate.
    pub gradient_tolerance: f32,
    /// [`MapStatus::PolicyStable`] needs the last `stable_steps` steps to gain less than
    /// this, relative to `1 + |F|`, in all.
    pub loglik_tolerance: f32,
    /// The accepted steps without a change of the greedy policy that
    /// [`MapStatus::PolicyStable`] needs (0: never stop on that rule).
    pub stable_steps: u32,
    /// The L-BFGS memory: the steps whose curvature the direction uses (0: projected
    /// gradient with spectral steps; at most [`MAX_MEMORY`]). The caller's pair buffer holds
    /// [`pairs_len`] numbers.
    pub memory: u32,
}

impl MapOptions {
    /// 200 iterations, initial step 0.1, Armijo 1e-4, 20 backtracks, step tolerance 1e-6,
    /// gradient tolerance 1e-4, and the policy-stable stop after 3 steps that gain less than
    /// `1e-2 (1 + |F|)` in all (chosen on `experiment cost`: the greedy policy is settled by
    /// then, and the log-likelihood is above the old ascent's final value); L-BFGS memory 8.
    pub const DEFAULT: MapOptions = MapOptions {
        max_iterations: 200,
        initial_step: 0.1,
        armijo: 1e-4,
        max_backtracks: 20,
        step_tolerance: 1e-6,
        gradient_tolerance: 1e-4,
        loglik_tolerance: 1e-2,
        stable_steps: 3,
        memory: 8,
    };

    pub(crate) fn check(&self) -> Result<(), Error> {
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
        positive(self.gradient_tolerance, 4)?;
        if self.memory as usize > MAX_MEMORY {
            return Err(Error::Count {
                field: Field::Option,
                min: 0,
                max: MAX_MEMORY,
                got: self.memory as usize,
            });
        }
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
    /// The projected gradient is below the tolerance: a first-order optimum (the
    /// certificate).
    Converged,
    /// The greedy policy has been the same for the last steps and they gained almost nothing:
    /// what the active loop uses is settled (not a certificate of optimality).
    PolicyStable,
    /// The last steps gained almost nothing (a tenth of the policy-stable tolerance over twice
    /// its steps) while the greedy policy still changed somewhere: more steps are unlikely to
    /// help (not a certificate of optimality).
    Stalled,
    /// `max_iterations` steps were taken.
    IterationLimit,
    /// No step size along the projected direction gave a sufficient increase.
    LineSearchFailed,
}

impl MapStatus {
    /// `running`, `converged`, `policy_stable`, `stalled`, `iteration_limit` or
    /// `line_search_failed`.
    pub fn as_str(self) -> &'static str {
        match self {
            MapStatus::Running => "running",
            MapStatus::Converged => "converged",
            MapStatus::PolicyStable => "policy_stable",
            MapStatus::Stalled => "stalled",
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

/// The length of the L-BFGS pair buffer ([`MapBuffers::pairs`]) for `num_params` parameters
/// and a memory of `memory`: `2 memory P` (the steps `s` and the gradient changes `y`).
/// Saturates at `usize::MAX` instead of overflowing.
pub const fn pairs_len(num_params: usize, memory: usize) -> usize {
    // Saturating: no buffer has the length of an overflow, so the MAP refuses it (and the
    // debug build has no overflow panic here).
    memory.saturating_mul(num_params).saturating_mul(2)
}

/// `a . b`.
fn dot(a: &[f32], b: &[f32]) -> f32 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// An FNV-1a hash of a policy: its changes are tracked without storing the policy.
fn policy_hash(policy: &[u8]) -> u64 {
    policy.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &a| {
        (h ^ a as u64).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

/// The caller's memory of a MAP ascent: the two solutions (the current one and the trial
/// points'), `theta` (the start on entry, the MAP after), and three working buffers.
#[derive(Debug)]
pub struct MapBuffers<'w, W: ?Sized> {
    /// The solution at `theta` (warm start on entry).
    pub solution: &'w mut W,
    /// A second solution of the same likelihood, for the trial points.
    pub spare: &'w mut W,
    /// `theta` (length `P`).
    pub theta: &'w mut [f32],
    /// The gradient (length `P`).
    pub grad: &'w mut [f32],
    /// The trial point and the direction (length `P`).
    pub trial: &'w mut [f32],
    /// The L-BFGS pairs ([`pairs_len`] numbers).
    pub pairs: &'w mut [f32],
}

/// Borrowed state of the gradient ascent.
#[derive(Debug)]
pub struct MapState<'p, 'w, L, P, W: ?Sized> {
    posterior: LogPosterior<'p, L, P>,
    options: MapOptions,
    current: &'w mut W,
    spare: &'w mut W,
    swapped: bool,
    theta: &'w mut [f32],
    grad: &'w mut [f32],
    trial: &'w mut [f32],
    pairs: &'w mut [f32],
    rho: [f32; MAX_MEMORY],
    stored: usize,
    newest: usize,
    log_likelihood: f32,
    log_posterior: f32,
    alpha: f32,
    alpha_range: (f32, f32),
    scale: f32,
    iterations: u32,
    policy: u64,
    stable: u32,
    stable_start: f32,
    window: u32,
    window_start: f32,
    cost: Cost,
    status: MapStatus,
}

impl<'p, 'w, L, P, W> MapState<'p, 'w, L, P, W>
where
    L: LikelihoodGradient<W>,
    P: Prior,
    W: ?Sized,
{
    /// Projects the start `theta` into the prior's box, solves there (into
    /// `buffers.solution`, warm-started from what it holds) and takes the gradient.
    pub fn new_checked(
        posterior: LogPosterior<'p, L, P>,
        options: MapOptions,
        buffers: MapBuffers<'w, W>,
    ) -> Result<Self, Error> {
        options.check()?;
        let MapBuffers {
            solution,
            spare,
            theta,
            grad,
            trial,
            pairs,
        } = buffers;
        let likelihood = posterior.likelihood();
        let prior = posterior.prior();
        likelihood.check_solution(solution)?;
        likelihood.check_solution(spare)?;
        let p = likelihood.num_params();
        check_len(Field::Theta, theta, p)?;
        check_len(Field::Buffer, grad, p)?;
        check_len(Field::Buffer, trial, p)?;
        check_len(Field::Buffer, pairs, pairs_len(p, options.memory as usize))?;
        check_finite(Field::Theta, theta)?;
        prior.project(theta);
        let mut cost = likelihood.solve(theta, solution)?;
        let (log_likelihood, log_prior) = posterior.log_terms(theta, solution)?;
        cost += likelihood.gradient(theta, solution, posterior.demonstration(), grad)?;
        prior.add_gradient(theta, grad);
        let scale = prior.widest_side(p);
        let gmax = grad
            .iter()
            .fold(0.0f32, |m, g| if g.abs() > m { g.abs() } else { m });
        let alpha = if gmax > 0.0 && scale > 0.0 {
            options.initial_step * scale / gmax
        } else {
            0.0
        };
        let log_posterior = log_likelihood + log_prior;
        let mut state = MapState {
            posterior,
            options,
            policy: policy_hash(likelihood.greedy_policy(solution)),
            current: solution,
            spare,
            swapped: false,
            theta,
            grad,
            trial,
            pairs,
            rho: [0.0; MAX_MEMORY],
            stored: 0,
            newest: 0,
            log_likelihood,
            log_posterior,
            alpha,
            alpha_range: (alpha * 1e-6, alpha * 1e6),
            scale,
            iterations: 0,
            stable: 0,
            stable_start: log_posterior,
            window: 0,
            window_start: log_posterior,
            cost,
            status: MapStatus::Running,
        };
        if alpha == 0.0 || state.stationary() {
            state.status = MapStatus::Converged;
        }
        Ok(state)
    }

    /// Whether the projected gradient `P(theta + g) - theta` is within the tolerance of the
    /// box side in every coordinate (the first-order certificate).
    fn stationary(&self) -> bool {
        let prior = self.posterior.prior();
        self.theta
            .iter()
            .zip(self.grad.iter())
            .enumerate()
            .all(|(i, (&x, &g))| {
                let (lo, hi) = prior.bounds(i);
                // Not `f32::clamp`: its `lo <= hi` assertion is a panic path.
                let moved = (crate::math::clamp(x + g, lo, hi) - x).abs();
                moved <= self.options.gradient_tolerance * (hi - lo)
            })
    }

    /// Whether coordinate `i` is held: at a bound with the gradient pushing outwards.
    fn binding(prior: &P, i: usize, x: f32, g: f32) -> bool {
        let (lo, hi) = prior.bounds(i);
        (x <= lo && g < 0.0) || (x >= hi && g > 0.0)
    }

    /// The `j`-th stored pair (0 the newest): `(s, y)` with `y` the decrease of the gradient
    /// (`g_old - g_new`), so that `s.y > 0` for an ascent with curvature.
    fn pair(pairs: &[f32], p: usize, memory: usize, slot: usize) -> (&[f32], &[f32]) {
        let s = pairs.get(slot * p..(slot + 1) * p).unwrap_or(&[]);
        let y = pairs
            .get((memory + slot) * p..(memory + slot + 1) * p)
            .unwrap_or(&[]);
        (s, y)
    }

    /// Writes the ascent direction into `trial` (see the module docs); returns `g.d`.
    fn direction(&mut self) -> f32 {
        let prior = self.posterior.prior();
        let p = self.theta.len();
        let memory = self.options.memory as usize;
        // q = g on the free coordinates.
        for (i, ((d, &x), &g)) in self
            .trial
            .iter_mut()
            .zip(self.theta.iter())
            .zip(self.grad.iter())
            .enumerate()
        {
            *d = if Self::binding(prior, i, x, g) {
                0.0
            } else {
                g
            };
        }
        if self.stored > 0 {
            let mut a = [0.0f32; MAX_MEMORY];
            // The two-loop recursion, newest pair first.
            for (k, ak_out) in a.iter_mut().enumerate().take(self.stored) {
                // `stored > 0` implies `memory >= 1`, and `memory <= MAX_MEMORY` (checked);
                // `max(1)` and `get` keep the compiler from a division and a bounds panic.
                let slot = (self.newest + memory - k) % memory.max(1);
                let (s, y) = Self::pair(self.pairs, p, memory, slot);
                let ak = self.rho.get(slot).copied().unwrap_or(0.0) * dot(s, self.trial);
                *ak_out = ak;
                for (d, &yi) in self.trial.iter_mut().zip(y) {
                    *d -= ak * yi;
                }
            }
            let (s, y) = Self::pair(self.pairs, p, memory, self.newest);
            let h0 = dot(s, y) / dot(y, y);
            for d in self.trial.iter_mut() {
                *d *= h0;
            }
            for k in (0..self.stored).rev() {
                let slot = (self.newest + memory - k) % memory.max(1);
                let (s, y) = Self::pair(self.pairs, p, memory, slot);
                let b = self.rho.get(slot).copied().unwrap_or(0.0) * dot(y, self.trial);
                // `k < stored <= MAX_MEMORY`; `get` has no panic path.
                let ak = a.get(k).copied().unwrap_or(0.0);
                for (d, &si) in self.trial.iter_mut().zip(s) {
                    *d += (ak - b) * si;
                }
            }
        }
        let mut slope = 0.0f32;
        for (i, ((d, &x), &g)) in self
            .trial
            .iter_mut()
            .zip(self.theta.iter())
            .zip(self.grad.iter())
            .enumerate()
        {
            if Self::binding(prior, i, x, g) || !d.is_finite() {
                *d = 0.0;
            }
            if self.stored == 0 {
                *d *= self.alpha;
            }
            slope += g * *d;
        }
        if self.stored > 0 && (slope <= 0.0 || slope.is_nan()) {
            // Not an ascent direction: forget the pairs, take the spectral gradient step.
            self.stored = 0;
            return self.direction();
        }
        slope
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
        self.direction();
        let mut lambda = 1.0f32;
        for _ in 0..=self.options.max_backtracks {
            // The trial point P(theta + lambda d); `trial` keeps the direction, so the point
            // goes into the gradient's place for the solve and is rebuilt after.
            let mut gain_bound = 0.0f32;
            let mut max_move = 0.0f32;
            for (i, (d, &x)) in self.trial.iter_mut().zip(self.theta.iter()).enumerate() {
                let (lo, hi) = prior.bounds(i);
                // Not `f32::clamp`: its `lo <= hi` assertion is a panic path.
                let t = crate::math::clamp(x + lambda * *d, lo, hi);
                let width = (hi - lo).max(f32::MIN_POSITIVE);
                if (t - x).abs() / width > max_move {
                    max_move = (t - x).abs() / width;
                }
                // Store the point; the direction is recovered from the point when rejected.
                *d = t;
            }
            for ((t, &x), &g) in self
                .trial
                .iter()
                .zip(self.theta.iter())
                .zip(self.grad.iter())
            {
                gain_bound += g * (*t - x);
            }
            if max_move <= self.options.step_tolerance {
                break;
            }
            self.cost += likelihood.solve_near(self.trial, self.current, self.spare)?;
            self.cost.line_search_trials += 1;
            let (ll, lp) = self.posterior.log_terms(self.trial, self.spare)?;
            let objective = ll + lp;
            if objective.is_finite()
                && objective >= self.log_posterior + self.options.armijo * gain_bound
                && objective >= self.log_posterior
            {
                return self.accept(ll, objective);
            }
            self.direction();
            // Safeguarded quadratic interpolation: the maximiser of the parabola through
            // F(theta), its slope g.(theta' - theta) / lambda and F(theta'), in
            // [0.1, 0.5] lambda.
            let curvature = objective - self.log_posterior - gain_bound;
            let next = if curvature < 0.0 && curvature.is_finite() && gain_bound > 0.0 {
                -0.5 * gain_bound * lambda / curvature
            } else {
                0.5 * lambda
            };
            // As `clamp`, without its panic path (`lambda > 0` here).
            lambda = next.max(0.1 * lambda).min(0.5 * lambda);
        }
        self.status = if self.stationary() {
            MapStatus::Converged
        } else {
            MapStatus::LineSearchFailed
        };
        Ok(self.status)
    }

    /// Moves to the trial point in `trial`, whose solution is in `spare`.
    fn accept(&mut self, ll: f32, objective: f32) -> Result<MapStatus, Error> {
        let likelihood = self.posterior.likelihood();
        let prior = self.posterior.prior();
        core::mem::swap(&mut self.current, &mut self.spare);
        self.swapped = !self.swapped;
        // s = theta' - theta (kept in `trial`), theta = theta'.
        for (t, x) in self.trial.iter_mut().zip(self.theta.iter_mut()) {
            let s = *t - *x;
            *x = *t;
            *t = s;
        }
        let slot = self.start_pair();
        let s_dot_old = dot(self.trial, self.grad);
        self.cost += likelihood.gradient(
            self.theta,
            self.current,
            self.posterior.demonstration(),
            self.grad,
        )?;
        prior.add_gradient(self.theta, self.grad);
        self.iterations += 1;
        let gain = objective - self.log_posterior;
        self.log_likelihood = ll;
        self.log_posterior = objective;
        let s_dot_s = dot(self.trial, self.trial);
        // s.y with y = g_old - g_new: positive where F curves down along the step.
        let s_dot_y = s_dot_old - dot(self.trial, self.grad);
        self.finish_pair(slot, s_dot_s, s_dot_y);
        // The spectral step for the next gradient direction.
        let (lo, hi) = self.alpha_range;
        self.alpha = if s_dot_y > 0.0 && s_dot_s > 0.0 {
            // Not `f32::clamp`: its `lo <= hi` assertion is a panic path.
            crate::math::clamp(s_dot_s / s_dot_y, lo, hi)
        } else {
            hi
        };
        self.status = self.status_after_step(gain, objective);
        Ok(self.status)
    }

    /// Starts the L-BFGS pair of an accepted step in the slot after the newest and returns
    /// that slot: its `y = g_old - g_new` begins as `g_old`, the gradient before the step.
    fn start_pair(&mut self) -> usize {
        let p = self.theta.len();
        let memory = self.options.memory as usize;
        let slot = if memory > 0 {
            (self.newest + 1) % memory
        } else {
            0
        };
        if let Some(y) = self
            .pairs
            .get_mut((memory + slot) * p..(memory + slot + 1) * p)
        {
            // Both of length `P`: a copy without a length assertion.
            crate::error::copy_checked(y, self.grad);
        }
        slot
    }

    /// Completes the pair of `slot` once the gradient at the new point is known: `y = g_old -
    /// g_new`, and, when the step's curvature `s.y > 1e-8 s.s` keeps the pair, `s` (in
    /// `trial`) with `rho = 1 / s.y`.
    fn finish_pair(&mut self, slot: usize, s_dot_s: f32, s_dot_y: f32) {
        let p = self.theta.len();
        let memory = self.options.memory as usize;
        if let Some(y) = self
            .pairs
            .get_mut((memory + slot) * p..(memory + slot + 1) * p)
        {
            for (yi, &g) in y.iter_mut().zip(self.grad.iter()) {
                *yi -= g;
            }
        }
        if memory > 0 && s_dot_y > 1e-8 * s_dot_s {
            if let Some(s) = self.pairs.get_mut(slot * p..(slot + 1) * p) {
                // Both of length `P`: a copy without a length assertion.
                crate::error::copy_checked(s, self.trial);
            }
            // `slot < memory <= MAX_MEMORY` (checked); `get_mut` has no panic path.
            if let Some(rho) = self.rho.get_mut(slot) {
                *rho = 1.0 / s_dot_y;
            }
            self.newest = slot;
            self.stored = (self.stored + 1).min(memory);
        } else if memory > 0 && self.stored == memory {
            // The step's `y` went into the oldest pair's slot before its curvature was known
            // (that slot held `g_old` while the gradient was computed): the oldest pair no
            // longer has its own `y`, so it is forgotten.
            self.stored = memory - 1;
        }
    }

    /// The status after an accepted step that gained `gain` and reached `objective`, by the
    /// stop rules (stationary, policy stable, stalled, iteration limit); moves the windows of
    /// the policy-stable and the stalled rules on.
    fn status_after_step(&mut self, gain: f32, objective: f32) -> MapStatus {
        // The policy-stable rule.
        let likelihood = self.posterior.likelihood();
        let policy = policy_hash(likelihood.greedy_policy(self.current));
        if policy == self.policy && gain.is_finite() {
            self.stable += 1;
        } else {
            self.policy = policy;
            self.stable = 0;
            self.stable_start = objective;
        }
        let settled = self.options.stable_steps > 0
            && self.stable >= self.options.stable_steps
            && objective - self.stable_start
                <= self.options.loglik_tolerance * (1.0 + objective.abs());
        // The stalled rule: a window of `2 stable_steps` steps, whatever the policy did, that
        // gained less than a tenth of the tolerance.
        self.window += 1;
        let stalled = self.options.stable_steps > 0
            && self.window >= 2 * self.options.stable_steps
            && objective - self.window_start
                <= 0.1 * self.options.loglik_tolerance * (1.0 + objective.abs());
        let status = if self.stationary() {
            MapStatus::Converged
        } else if settled {
            MapStatus::PolicyStable
        } else if stalled {
            MapStatus::Stalled
        } else if self.iterations >= self.options.max_iterations {
            MapStatus::IterationLimit
        } else {
            MapStatus::Running
        };
        if self.stable >= self.options.stable_steps {
            // Measure the next window's gain from here.
            self.stable_start = objective;
            self.stable = 0;
        }
        if self.window >= 2 * self.options.stable_steps {
            self.window_start = objective;
            self.window = 0;
        }
        status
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
            step_size: self.alpha,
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
        self.current
    }

    /// Whether the current solution is in the `spare` buffer given to
    /// [`new_checked`](Self::new_checked) (after an odd number of accepted steps).
    pub fn is_swapped(&self) -> bool {
        self.swapped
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

#[cfg(test)]
mod tests {
    use super::*;

    /// The policy hash tells apart policies that differ in one state, in the order of two
    /// states, or only in their length.
    #[test]
    fn the_policy_hash_tells_policies_apart() {
        let policies: [&[u8]; 6] = [&[0, 1], &[1, 0], &[0, 0], &[1, 1], &[0, 1, 0], &[3, 2, 1]];
        for (i, a) in policies.iter().enumerate() {
            // Equal contents at another address hash equal (the hash reads the actions only).
            let mut copy = [0u8; 3];
            copy[..a.len()].copy_from_slice(a);
            assert_eq!(policy_hash(a), policy_hash(&copy[..a.len()]));
            for b in &policies[i + 1..] {
                assert_ne!(policy_hash(a), policy_hash(b), "{a:?} and {b:?}");
            }
        }
    }

    /// `F(x, y, z) = -cos(x) - (y^2 + 10 z^2) / 2` as a likelihood: a bowl whose pairs have
    /// positive curvature beside the cosine, whose convex stretch (`|x| < pi/2`) gives steps
    /// of negative curvature once the bowl has settled.
    struct CosineAndBowl;

    /// Its "solution": the value at the point.
    #[derive(Default)]
    struct Value(f32);

    impl crate::likelihood::Likelihood<Value> for CosineAndBowl {
        fn num_params(&self) -> usize {
            3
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
        fn solve(&self, t: &[f32], solution: &mut Value) -> Result<Cost, Error> {
            let [x, y, z] = [t[0], t[1], t[2]];
            solution.0 = -libm::cosf(x) - 0.5 * (y * y + 10.0 * z * z);
            Ok(Cost::value_iteration(1))
        }
        fn log_likelihood(
            &self,
            solution: &Value,
            _: &crate::mdp::Demonstration<'_>,
        ) -> Result<f32, Error> {
            Ok(solution.0)
        }
        fn write_policy(&self, _: &Value, out: &mut [f32]) -> Result<(), Error> {
            out.fill(1.0);
            Ok(())
        }
        fn reward<'s>(&self, _: &'s Value) -> &'s [f32] {
            &[]
        }
        fn greedy_policy<'s>(&self, _: &'s Value) -> &'s [u8] {
            &[0]
        }
    }

    impl LikelihoodGradient<Value> for CosineAndBowl {
        fn gradient(
            &self,
            t: &[f32],
            _: &mut Value,
            _: &crate::mdp::Demonstration<'_>,
            grad: &mut [f32],
        ) -> Result<Cost, Error> {
            grad.copy_from_slice(&[libm::sinf(t[0]), -t[1], -10.0 * t[2]]);
            Ok(Cost::ZERO)
        }
    }

    /// After every step, each pair the L-BFGS memory uses is a step's own `(s, y)` with its
    /// own `rho = 1 / s.y > 0`. With memories of 1 to 3 pairs the ascent fills the memory
    /// in the bowl and then takes steps of negative curvature in the cosine's convex
    /// stretch, which are refused: their `y` was already written into the oldest pair's slot,
    /// so that pair must be forgotten, not kept with another step's `y` (the check counts
    /// those refusals, so that it cannot pass without meeting the case).
    #[test]
    fn the_memory_holds_only_pairs_of_their_own_steps() {
        let prior = crate::prior::BoxPrior::uniform(-4.0, 4.0).unwrap();
        let pairs = [crate::mdp::Pair {
            state: 0,
            action: 0,
        }];
        let demo = crate::mdp::Demonstration::with_dims(1, 1, &pairs).unwrap();
        let mut refused_when_full = 0;
        for memory in 1..=3u32 {
            for start in [[0.02f32, 1.0, 0.5], [0.05, 2.0, 1.0], [0.1, 3.5, 1.75]] {
                let posterior = LogPosterior::new_checked(&CosineAndBowl, &prior, demo).unwrap();
                let options = MapOptions {
                    memory,
                    stable_steps: 0,
                    max_iterations: 200,
                    ..MapOptions::DEFAULT
                };
                let (mut solution, mut spare) = (Value::default(), Value::default());
                let (mut theta, mut grad, mut trial) = (start, [0.0f32; 3], [0.0f32; 3]);
                let mut memory_pairs = [0.0f32; 2 * 3 * 3];
                let buffers = MapBuffers {
                    solution: &mut solution,
                    spare: &mut spare,
                    theta: &mut theta,
                    grad: &mut grad,
                    trial: &mut trial,
                    pairs: &mut memory_pairs[..pairs_len(3, memory as usize)],
                };
                let mut state = MapState::new_checked(posterior, options, buffers).unwrap();
                let m = memory as usize;
                loop {
                    let (newest, stored, steps) = (state.newest, state.stored, state.iterations);
                    if state.step().unwrap() != MapStatus::Running {
                        break;
                    }
                    // The step just accepted: `trial` holds its `s`, and its `y` went into the
                    // slot after the newest pair's, whether its curvature was kept or not.
                    let (_, y) = MapState::<CosineAndBowl, crate::prior::BoxPrior, Value>::pair(
                        state.pairs,
                        3,
                        m,
                        (newest + 1) % m,
                    );
                    let s: &[f32] = state.trial;
                    if state.iterations > steps && stored == m && dot(s, y) <= 1e-8 * dot(s, s) {
                        refused_when_full += 1;
                    }
                    for k in 0..state.stored {
                        let slot = (state.newest + m - k) % m;
                        let (s, y) = MapState::<CosineAndBowl, crate::prior::BoxPrior, Value>::pair(
                            state.pairs,
                            3,
                            m,
                            slot,
                        );
                        let rho = state.rho[slot];
                        let s_dot_y = dot(s, y);
                        assert!(
                            rho > 0.0 && (rho * s_dot_y - 1.0).abs() <= 1e-2,
                            "memory {m}, from {start:?}, step {}: pair {k} (slot {slot}) has \
                             rho {rho} but s.y = {s_dot_y}",
                            state.iterations
                        );
                    }
                }
            }
        }
        assert!(
            refused_when_full > 0,
            "no refusal with a full memory was met"
        );
    }
}
