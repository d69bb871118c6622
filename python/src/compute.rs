//! The computations on one MDP, each the same host function as its command (`solve`,
//! `loglik`, `map`, `posterior`, `query`), with the interpreter released while it runs and
//! numpy arrays out.

use active_irl::criteria::{CriterionChoice, PacSettings};
use active_irl::estimation::{PosteriorResult as HostPosterior, QueryRequest};
use active_irl::evaluation::{RewardSource, Solved, evaluate};
use active_irl::flags::check_tolerance;
use active_irl::io::MdpFile;
use active_irl::learner::{estimate_and_query, estimate_posterior};
use active_irl::map_estimate::{MapSettings, map_estimate};
use active_irl::model::FileModel;
use active_irl_core::{Pair, RewardKind, Tabular};
use numpy::{AllowTypeChange, PyArrayLikeDyn};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::arrays::{f32_values, matrix, shape_text, vector};
use crate::errors::{host_error, learner_error};
use crate::results::{MapResult, PosteriorResult, QueryResult, SolveResult};
use crate::settings::Sampler;

/// The reward to solve for: `reward` (shape `(S,)` or `(S, A)`), `theta` over the file's
/// features, or the file's own reward.
pub fn reward_source<'f>(
    file: &'f MdpFile,
    reward: Option<PyArrayLikeDyn<'_, f64, AllowTypeChange>>,
    theta: Option<Vec<f32>>,
) -> PyResult<RewardSource<'f>> {
    let Some(reward) = reward else {
        return RewardSource::new(file, "the MDP", theta.as_deref()).map_err(host_error);
    };
    if theta.is_some() {
        return Err(PyValueError::new_err("give reward or theta, not both"));
    }
    let (s, a) = (file.num_states(), file.num_actions());
    let (values, shape) = f32_values(&reward, "reward")?;
    let kind = match shape.as_slice() {
        [n] if *n == s => RewardKind::State,
        [n, m] if (*n, *m) == (s, a) => RewardKind::StateAction,
        other => {
            return Err(PyValueError::new_err(format!(
                "reward: shape {}, expected ({s},) or ({s}, {a})",
                shape_text(other)
            )));
        }
    };
    Ok(RewardSource {
        model: FileModel::Tabular(Tabular::new(kind, s, a)),
        theta: values,
        label: "reward".into(),
    })
}

/// Solves `file` for `source`, and evaluates the log-likelihood of `pairs` with `eta`.
pub fn run_solve(
    py: Python<'_>,
    file: &MdpFile,
    source: &RewardSource<'_>,
    (pairs, eta): (&[Pair], f32),
    tolerance: f32,
) -> PyResult<Solved> {
    let options = check_tolerance(tolerance).map_err(host_error)?;
    let one = std::num::NonZeroUsize::MIN;
    py.detach(|| evaluate(file, source, (pairs, eta), options, false, one))
        .map_err(host_error)
}

/// A solve as the Python record.
pub fn solve_result(py: Python<'_>, solved: Solved, num_actions: usize) -> PyResult<SolveResult> {
    Ok(SolveResult {
        values: vector(py, solved.values).unbind(),
        q: matrix(py, solved.q, num_actions)?.unbind(),
        policy: vector(py, solved.policy).unbind(),
        status: solved.status.to_string(),
        error_bound: solved.error_bound,
        iterations: solved.iterations,
    })
}

/// A reward of `S` or `S A` numbers as a `(S,)` or `(S, A)` array.
fn reward_array(py: Python<'_>, values: Vec<f32>, (s, a): (usize, usize)) -> PyResult<Py<PyAny>> {
    Ok(if values.len() == s {
        vector(py, values).into_any().unbind()
    } else {
        matrix(py, values, a)?.into_any().unbind()
    })
}

/// The MAP reward ([`map_estimate`]).
pub fn run_map(
    py: Python<'_>,
    file: &MdpFile,
    pairs: &[Pair],
    settings: &MapSettings,
) -> PyResult<MapResult> {
    let map = py
        .detach(|| map_estimate(file, pairs, settings))
        .map_err(host_error)?;
    let dims = (file.num_states(), file.num_actions());
    Ok(MapResult {
        theta: vector(py, map.theta).unbind(),
        reward: reward_array(py, map.reward, dims)?,
        policy: vector(py, map.policy).unbind(),
        log_likelihood: map.log_likelihood,
        iterations: map.iterations,
        status: map.status.to_string(),
        solves: map.solves,
    })
}

/// The posterior ([`estimate_posterior`]) with its samples and weights.
pub fn run_posterior(
    py: Python<'_>,
    file: &MdpFile,
    pairs: &[Pair],
    sampler: &Sampler,
) -> PyResult<PosteriorResult> {
    let mut settings = sampler.args()?.settings().map_err(host_error)?;
    settings.keep_samples = true;
    let result = py
        .detach(|| estimate_posterior(file, pairs, &settings, sampler.seed))
        .map_err(learner_error)?;
    posterior_result(py, result)
}

/// The host's posterior as the Python record.
fn posterior_result(py: Python<'_>, r: HostPosterior) -> PyResult<PosteriorResult> {
    let (s, a) = (r.num_states, r.num_actions);
    let p = r.sample_thetas.len().checked_div(r.samples).unwrap_or(0);
    Ok(PosteriorResult {
        algorithm: if r.method == active_irl::estimation::Method::Mcmc {
            1
        } else {
            2
        },
        samples: matrix(py, r.sample_thetas, p.max(1))?.unbind(),
        weights: vector(py, r.sample_weights).unbind(),
        mean_reward: reward_array(py, r.mean_reward, (s, a))?,
        mean_policy: matrix(py, r.mean_policy, a)?.unbind(),
        policy_variance: matrix(py, r.policy_variance, a)?.unbind(),
        entropy: vector(py, r.entropy).unbind(),
        query: r.query,
        map_theta: r.map_theta.map(|t| vector(py, t).unbind()),
        acceptance: r.acceptance,
        solves: r.solves,
    })
}

/// What a criterion is asked: which, its `alpha`, how many states, which never.
pub struct Ask {
    pub criterion: CriterionChoice,
    pub alpha: f32,
    pub count: usize,
    pub excluded: Vec<usize>,
    pub pac: PacSettings,
    /// The pairs of each query: 1, or the trajectories' horizon.
    pub horizon: usize,
}

/// The posterior, then the criterion's scores and states ([`estimate_and_query`]).
pub fn run_query(
    py: Python<'_>,
    file: &MdpFile,
    pairs: &[Pair],
    sampler: &Sampler,
    ask: &Ask,
) -> PyResult<QueryResult> {
    let mut settings = sampler.args()?.settings().map_err(host_error)?;
    settings.keep_samples = true;
    let request = QueryRequest {
        criterion: ask.criterion,
        alpha: ask.alpha,
        count: ask.count,
        excluded: &ask.excluded,
        pac: &ask.pac,
        horizon: ask.horizon,
    };
    let (posterior, query) = py
        .detach(|| estimate_and_query(file, pairs, &settings, sampler.seed, request))
        .map_err(learner_error)?;
    Ok(QueryResult {
        scores: vector(py, query.scores).unbind(),
        states: query.states,
        learned_policy: vector(py, query.learned_policy).unbind(),
        excluded: query.left_out.excluded,
        uninformative: query.left_out.uninformative,
        posterior: Py::new(py, posterior_result(py, posterior)?)?,
    })
}
