//! The stopping settings of the iterative solvers, their report, and the stop rule: the
//! threshold, the precision floor and the detection of an iteration that no longer contracts;
//! value iteration's rule kept over its sweeps as one value ([`StopRule`]).

use super::scan::max_abs;
use crate::error::{Error, Field, check_finite, check_iterations, check_len};
use crate::mdp::{Mdp, Reward};

/// Stopping settings of the iterative solvers.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct SolveOptions {
    /// `eps`: the allowed max-norm distance (times two) to the exact values.
    pub tolerance: f32,
    /// The number of sweeps after which the solver gives up with
    /// [`SolveStatus::IterationLimit`].
    pub max_iterations: u32,
}

impl SolveOptions {
    /// `tolerance = 1e-5`, `max_iterations = 100_000`.
    pub const DEFAULT: SolveOptions = SolveOptions {
        tolerance: 1e-5,
        max_iterations: 100_000,
    };

    /// Checks `tolerance > 0` (finite) and `max_iterations >= 1`.
    pub fn check(&self) -> Result<(), Error> {
        if !(self.tolerance.is_finite() && self.tolerance > 0.0) {
            return Err(Error::OutOfRange {
                field: Field::Option,
                at: 0,
                value: self.tolerance,
            });
        }
        check_iterations(self.max_iterations)
    }
}

impl Default for SolveOptions {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// How an iterative solve ended. Every status comes with the report's
/// [`error_bound`](SolveReport::error_bound), the certificate `gamma / (1 - gamma)` times the
/// last sweep's change.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum SolveStatus {
    /// The stop rule holds: the certified error bound is within the tolerance (for value
    /// iteration and policy evaluation, `||V - V*|| <= eps / 2` in the max norm).
    Converged,
    /// The stop rule cannot be met in `f32`: the last change is within
    /// [`FLOOR_ULPS`] units of `f32` rounding of the largest term of a sweep (reward plus
    /// discounted value) and no longer falls. The values are then as exact as single precision
    /// resolves; the error bound says how exact that is.
    PrecisionFloor,
    /// `max_iterations` sweeps ran without meeting the stop rule or reaching the floor: the
    /// values are still moving, and only the error bound (usually large) is certain.
    IterationLimit,
}

/// The precision floor: a change counts as `f32` rounding noise only when it is at most this
/// many units of `f32::EPSILON` times the largest term of a sweep. A slowly contracting
/// iteration (`gamma` near 1) whose changes are still far above that keeps going, however
/// flat its changes look.
pub const FLOOR_ULPS: f32 = 8.0;

impl SolveStatus {
    /// `converged`, `precision_floor` or `iteration_limit` (the CLI's JSON spelling).
    pub fn as_str(self) -> &'static str {
        match self {
            SolveStatus::Converged => "converged",
            SolveStatus::PrecisionFloor => "precision_floor",
            SolveStatus::IterationLimit => "iteration_limit",
        }
    }

    /// Whether the result is usable (anything but the iteration limit).
    pub fn is_converged(self) -> bool {
        !matches!(self, SolveStatus::IterationLimit)
    }
}

/// The outcome of a solve.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct SolveReport {
    /// How it ended.
    pub status: SolveStatus,
    /// The number of sweeps run.
    pub iterations: u32,
    /// The last sweep's change: `max_x |V_{k+1}(x) - V_k(x)|` for value iteration and policy
    /// evaluation, `|mu_{k+1} - mu_k|_1` for the adjoint.
    pub residual: f32,
    /// The certificate `gamma / (1 - gamma) * residual`: a bound on the distance of the result
    /// to the exact fixed point (`V*`, `V^pi`, or the adjoint `mu`) in the same norm, in exact
    /// arithmetic (0 for `gamma = 0`, where one sweep is exact).
    pub error_bound: f32,
}

/// `gamma / (1 - gamma)` (0 for `gamma = 0`), the factor of the certificate.
pub(crate) fn certificate_factor(gamma: f32) -> f32 {
    if gamma == 0.0 {
        0.0
    } else {
        gamma / (1.0 - gamma)
    }
}

/// What an observer of [`ValueIteration`](super::ValueIteration) sees after each sweep.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sweep {
    /// Sweeps so far.
    pub iteration: u32,
    /// This sweep's max-norm change of `V`.
    pub residual: f32,
}

/// The stop threshold `eps (1 - gamma) / (2 gamma)` (infinite for `gamma = 0`).
pub fn stop_threshold(tolerance: f32, gamma: f32) -> f32 {
    if gamma == 0.0 {
        f32::INFINITY
    } else {
        tolerance * (1.0 - gamma) / (2.0 * gamma)
    }
}

/// Whether a residual is at the `f32` rounding floor of terms of magnitude `scale`: a few
/// ulps (the iteration is done), or no new low while within [`FLOOR_ULPS`] ulps (a limit
/// cycle of the rounding).
pub(crate) fn at_precision_floor(residual: f32, scale: f32, stalled: bool) -> bool {
    residual <= 4.0 * f32::EPSILON * scale
        || (stalled && residual <= FLOOR_ULPS * f32::EPSILON * scale)
}

/// The status of an iterative solve after a sweep: the stop rule first, then the precision
/// floor, then the iteration limit; `None` to go on.
pub(crate) fn stop_status(
    converged: bool,
    floor: bool,
    iterations: u32,
    max_iterations: u32,
) -> Option<SolveStatus> {
    if converged {
        Some(SolveStatus::Converged)
    } else if floor {
        Some(SolveStatus::PrecisionFloor)
    } else if iterations >= max_iterations {
        Some(SolveStatus::IterationLimit)
    } else {
        None
    }
}

/// Detects a fixed-point iteration that has stopped contracting.
///
/// In exact arithmetic the changes of value iteration (max norm), of policy evaluation (max
/// norm) and of the adjoint iteration (l1 norm) shrink by at least `gamma` every sweep. When
/// the change has not reached a new low for [`Stagnation::PATIENCE`] sweeps, and it is within
/// [`FLOOR_ULPS`] ulps of the sweep's terms, what is left is `f32` rounding noise (it can sit
/// above a few ulps when large terms cancel), and more sweeps cannot help. A flat but large
/// change (`gamma` near 1: the values still climb by a nearly constant amount each sweep) is
/// not noise.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Stagnation {
    best: f32,
    stalled: u32,
}

impl Stagnation {
    /// Sweeps without a new low before the iteration counts as stalled.
    pub(crate) const PATIENCE: u32 = 8;

    pub(crate) const fn new() -> Self {
        Stagnation {
            best: f32::INFINITY,
            stalled: 0,
        }
    }

    /// Records one sweep's change; true once the iteration has stalled.
    pub(crate) fn stalled(&mut self, change: f32) -> bool {
        if change < self.best {
            self.best = change;
            self.stalled = 0;
        } else {
            self.stalled += 1;
        }
        self.stalled >= Self::PATIENCE
    }
}

/// An upper bound on `max |V|` carried through the sweeps, for the precision-floor test.
///
/// That test needs `max |V|` only when the change is within a few ulps of it. A sweep moves
/// no entry by more than its change, so `max |V|` after it is at most the bound before plus
/// the change; the sweeps add that up, rounded up (the addition and each change's
/// subtraction round by at most half an ulp: a factor `1 + 4 eps` covers both), and take
/// `max |V|` itself (a pass over the values) only when the bound could pass the test. So the
/// decisions are those of taking `max |V|` every sweep.
#[derive(Clone, Copy, Debug)]
pub(crate) struct ValuesScale {
    pub(super) bound: f32,
}

impl ValuesScale {
    /// The bound of values whose `max |V|` is `exact`.
    pub(crate) const fn new(exact: f32) -> Self {
        ValuesScale { bound: exact }
    }

    /// Records a sweep whose largest change was `change`.
    #[inline(always)]
    pub(crate) fn add(&mut self, change: f32) {
        self.bound = (self.bound + change) * (1.0 + 4.0 * f32::EPSILON);
    }

    /// After a sweep of change `residual`: takes `max |V|` (from `exact`) when the bound could
    /// pass the precision-floor test with this residual, and returns whether the test passes
    /// with it.
    #[inline(always)]
    pub(crate) fn at_floor(
        &mut self,
        residual: f32,
        reward_scale: f32,
        stalled: bool,
        exact: impl FnOnce() -> f32,
    ) -> bool {
        if !at_precision_floor(residual, reward_scale + self.bound, stalled) {
            return false;
        }
        self.bound = exact();
        at_precision_floor(residual, reward_scale + self.bound, stalled)
    }
}

/// Value iteration's stop rule, kept over its sweeps: the certified threshold
/// ([`stop_threshold`]), the precision floor (a change within a few ulps of the largest term of
/// a sweep, or within [`FLOOR_ULPS`] and no longer falling) and the iteration limit, checked in
/// that order after each sweep.
///
/// [`value_iteration`](super::value_iteration) and [`ValueIteration`](super::ValueIteration)
/// keep one; a caller that sweeps the values its own way keeps one too and gets the same
/// statuses and report for the same residuals. The certificate holds for any sweep whose
/// operator is a `gamma`-contraction in the max norm with `V*` as its fixed point (a
/// Gauss-Seidel sweep in any order, or one that reads some states' values from the previous
/// sweep: the blocks of a parallel sweep), with `residual` its largest change over all states.
#[derive(Clone, Copy, Debug)]
pub struct StopRule {
    gamma: f32,
    threshold: f32,
    max_iterations: u32,
    iterations: u32,
    residual: f32,
    stagnation: Stagnation,
    reward_scale: f32,
    /// `max |V|`, or a bound of it while the precision floor is out of reach.
    values_scale: ValuesScale,
    /// Whether the last sweep's residual is at the precision floor.
    floor: bool,
}

impl StopRule {
    /// The rule of a value iteration of `mdp` and `reward` from `values` (the warm start, of
    /// length `S`, finite) with `options`; checks the options, the reward's and the values'
    /// lengths and the values' finiteness.
    pub fn new_checked(
        mdp: &Mdp<'_>,
        reward: &Reward<'_>,
        values: &[f32],
        options: SolveOptions,
    ) -> Result<Self, Error> {
        options.check()?;
        let (s, a) = (mdp.num_states(), mdp.num_actions());
        check_len(Field::Reward, reward.values(), reward.kind().len(s, a))?;
        check_len(Field::Values, values, s)?;
        check_finite(Field::Values, values)?;
        Ok(StopRule {
            gamma: mdp.gamma(),
            threshold: stop_threshold(options.tolerance, mdp.gamma()),
            max_iterations: options.max_iterations,
            iterations: 0,
            residual: f32::INFINITY,
            stagnation: Stagnation::new(),
            reward_scale: max_abs(reward.values()),
            values_scale: ValuesScale::new(max_abs(values)),
            floor: false,
        })
    }

    /// Records a sweep whose largest change over all states was `residual`; `max_abs_values`
    /// gives `max |V|` after it, called only when the residual is near the precision floor.
    #[inline(always)]
    pub fn record(&mut self, residual: f32, max_abs_values: impl FnOnce() -> f32) {
        self.residual = residual;
        self.iterations += 1;
        let stalled = self.stagnation.stalled(residual);
        self.values_scale.add(residual);
        self.floor =
            self.values_scale
                .at_floor(residual, self.reward_scale, stalled, max_abs_values);
    }

    /// How the iteration ends after the sweeps recorded so far, or `None` to go on.
    pub fn status(&self) -> Option<SolveStatus> {
        stop_status(
            self.residual <= self.threshold,
            self.floor,
            self.iterations,
            self.max_iterations,
        )
    }

    /// The sweeps recorded.
    pub fn iterations(&self) -> u32 {
        self.iterations
    }

    /// The report of an iteration that ended with `status` after the sweeps recorded.
    pub fn report(&self, status: SolveStatus) -> SolveReport {
        SolveReport {
            status,
            iterations: self.iterations,
            residual: self.residual,
            error_bound: certificate_factor(self.gamma) * self.residual,
        }
    }
}
