//! What the computations return: read-only records of numpy arrays and numbers.

use active_irl_core::StateId;
use numpy::{PyArray1, PyArray2};
use pyo3::prelude::*;

/// `V*`, `Q*` and the greedy policy of one reward, with how value iteration ended.
#[pyclass(module = "active_irl", frozen, get_all)]
pub struct SolveResult {
    /// `V*`, shape `(S,)`.
    pub values: Py<PyArray1<f32>>,
    /// `Q*`, shape `(S, A)`.
    pub q: Py<PyArray2<f32>>,
    /// The greedy policy, ties to the lowest action, shape `(S,)`.
    pub policy: Py<PyArray1<u8>>,
    /// `converged` (the error bound is below the tolerance), `precision_floor` or
    /// `iteration_limit`.
    pub status: String,
    /// A bound on `max |V - V*|`: `gamma / (1 - gamma)` times the last sweep's change.
    pub error_bound: f32,
    /// Value-iteration sweeps.
    pub iterations: u32,
}

/// The MAP reward by gradient ascent on the log-posterior.
#[pyclass(module = "active_irl", frozen, get_all)]
pub struct MapResult {
    /// The MAP parameters, shape `(P,)`.
    pub theta: Py<PyArray1<f32>>,
    /// The reward of the MAP, shape `(S,)` or `(S, A)`.
    pub reward: Py<PyAny>,
    /// The MAP reward's greedy policy, shape `(S,)`.
    pub policy: Py<PyArray1<u8>>,
    /// The log-likelihood of the demonstration at the MAP.
    pub log_likelihood: f32,
    /// Accepted ascent steps.
    pub iterations: u32,
    /// `converged`, `stalled` or `iteration_limit`.
    pub status: String,
    /// MDP solves.
    pub solves: u32,
}

/// The posterior of the reward given a demonstration, summarised.
#[pyclass(module = "active_irl", frozen, get_all)]
pub struct PosteriorResult {
    /// `1` (PolicyWalk) or `2` (the MAP plus the local sampler).
    pub algorithm: u8,
    /// The samples' parameters, shape `(N, P)`.
    pub samples: Py<PyArray2<f32>>,
    /// The samples' normalised weights, shape `(N,)` (equal for PolicyWalk).
    pub weights: Py<PyArray1<f32>>,
    /// The posterior mean reward, shape `(S,)` or `(S, A)`.
    pub mean_reward: Py<PyAny>,
    /// The posterior mean policy `pi_D(x, a)` (eq. 3), shape `(S, A)`.
    pub mean_policy: Py<PyArray2<f32>>,
    /// The posterior variance of `pi(x, a)`, shape `(S, A)`.
    pub policy_variance: Py<PyArray2<f32>>,
    /// The binned policy entropy `Hbar(x)` (eq. 11), shape `(S,)`.
    pub entropy: Py<PyArray1<f32>>,
    /// `argmax_x Hbar(x)`, ties to the lowest state.
    pub query: usize,
    /// The MAP parameters (Algorithm 2), else `None`.
    pub map_theta: Option<Py<PyArray1<f32>>>,
    /// PolicyWalk's acceptance rate (Algorithm 1), else `None`.
    pub acceptance: Option<f32>,
    /// MDP solves.
    pub solves: u32,
}

/// A criterion's scores on the posterior, and the states it asks.
#[pyclass(module = "active_irl", frozen, get_all)]
pub struct QueryResult {
    /// The criterion's score of each state (the larger, the more worth asking), shape
    /// `(S,)`; 0 for the states no answer can inform.
    pub scores: Py<PyArray1<f32>>,
    /// The states asked, distinct.
    pub states: Vec<usize>,
    /// The learner's policy the criterion saw, shape `(S,)`.
    pub learned_policy: Py<PyArray1<u8>>,
    /// States never asked: excluded by the caller.
    pub excluded: usize,
    /// States never asked: every action alike there, so no answer can inform the posterior.
    pub uninformative: usize,
    /// The posterior the criterion read.
    pub posterior: Py<PosteriorResult>,
}

/// One completed iteration of the active loop.
#[pyclass(module = "active_irl", frozen, get_all)]
#[derive(Clone)]
pub struct Iteration {
    /// 1-based.
    pub iteration: u32,
    /// The states asked.
    pub queries: Vec<StateId>,
    /// The answers, in the order told.
    pub answers: Vec<u32>,
    /// The pairs the iteration's posterior step saw (before its answers).
    pub demo_size: usize,
    /// MDP solves of the iteration's posterior step.
    pub solves: u32,
    /// The largest `Hbar` of the iteration's posterior.
    pub max_entropy: f32,
    /// PolicyWalk's acceptance (0 for Algorithm 2).
    pub acceptance: f32,
}

#[pymethods]
impl Iteration {
    fn __repr__(&self) -> String {
        format!(
            "Iteration(iteration={}, queries={:?}, answers={:?}, demo_size={}, solves={})",
            self.iteration, self.queries, self.answers, self.demo_size, self.solves
        )
    }
}

#[pymethods]
impl SolveResult {
    fn __repr__(&self) -> String {
        format!(
            "SolveResult(status={:?}, error_bound={}, iterations={})",
            self.status, self.error_bound, self.iterations
        )
    }
}
