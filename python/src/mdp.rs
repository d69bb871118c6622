//! `active_irl.Mdp`: a checked MDP file (transitions, discount, action names, and a reward,
//! features, a grid and state names when it has them), built from numpy arrays, a gymnasium
//! environment, a generated grid world or a file, and the computations on it.

use std::path::PathBuf;

use active_irl::criteria::{MAX_HORIZON, PacSettings};
use active_irl::generators::{GenReward, GridShape, gridworld_parts};
use active_irl::io::{self, MdpFile, MdpParts, RewardData};
use active_irl::map_estimate::MapSettings;
use numpy::{AllowTypeChange, PyArrayLikeDyn};
use pyo3::exceptions::{PyFileNotFoundError, PyOSError, PyValueError};
use pyo3::prelude::*;

use crate::arrays::{matrix, vector};
use crate::compute::{self, Ask};
use crate::demo::read_pairs;
use crate::errors::{host_error, input_error};
use crate::gym::read_table;
use crate::results::{MapResult, PosteriorResult, QueryResult, SolveResult};
use crate::settings::{self, Sampler, choice};
use crate::transitions::{file_rows, read_kernel, read_reward};

/// A finite MDP: `S` states, `A` actions, the transition kernel, the discount `gamma`, and
/// optionally a reward, features, a grid layout and state names. Every constructor checks
/// every rule of the MDP file format; a bad input raises `ValueError`.
#[pyclass(module = "active_irl", frozen)]
pub struct Mdp {
    pub file: MdpFile,
}

/// `n` default action names: `"0"`, `"1"`, ...
fn numbered(n: usize) -> Vec<String> {
    (0..n).map(|a| a.to_string()).collect()
}

impl Mdp {
    fn from_parts(label: &str, parts: MdpParts) -> PyResult<Mdp> {
        MdpFile::from_parts(label, parts)
            .map(|file| Mdp { file })
            .map_err(input_error)
    }
}

#[pymethods]
impl Mdp {
    /// The MDP of the arrays `P` and `R` with discount `gamma`.
    ///
    /// `P`: the transition probabilities, an `(A, S, S)` array (`P[a, x, y]` the probability
    /// of `y` after action `a` in state `x`) or a list of `A` `(S, S)` matrices, each dense or
    /// scipy.sparse (pymdptoolbox's layout). Each row must sum to one within `1e-6`.
    ///
    /// `R`: `None` (no reward), `(S,)` a state reward, `(S, A)` a state-action reward, or a
    /// reward of the transition taken as its expected reward (the learner's reward is then a
    /// state-action one): an `(S, A, S)` array, `r(x, a) = sum_y P[a, x, y] R[x, a, y]`, or a
    /// list of `A` `(S, S)` matrices, dense or scipy.sparse (pymdptoolbox's layout),
    /// `r(x, a) = sum_y P[a, x, y] R[a][x, y]`.
    #[staticmethod]
    #[allow(non_snake_case)]
    #[pyo3(signature = (P, R, gamma, *, actions=None, state_names=None))]
    fn from_arrays(
        P: &Bound<'_, PyAny>,
        R: Option<&Bound<'_, PyAny>>,
        gamma: f32,
        actions: Option<Vec<String>>,
        state_names: Option<Vec<String>>,
    ) -> PyResult<Mdp> {
        let kernel = read_kernel(P)?;
        let (s, a) = (kernel.num_states, kernel.actions.len());
        if let Some(names) = &actions
            && names.len() != a
        {
            return Err(PyValueError::new_err(format!(
                "actions: {} names, but P has {a} actions",
                names.len()
            )));
        }
        let csr = file_rows(&kernel)?;
        let reward = match R {
            Some(r) if !r.is_none() => Some(read_reward(r, (s, a), (&csr.0, &csr.1, &csr.2))?),
            _ => None,
        };
        let mut parts = MdpParts::new(gamma, actions.unwrap_or_else(|| numbered(a)), s, csr);
        parts.reward = reward;
        parts.state_names = state_names;
        Mdp::from_parts("the arrays", parts)
    }

    /// The MDP of a gymnasium toy-text environment with a transition table
    /// (`env.unwrapped.P`: FrozenLake, Taxi, CliffWalking): the expected reward of each
    /// state-action, and every state an episode ends in made absorbing (each action stays,
    /// with reward 0).
    #[staticmethod]
    #[pyo3(signature = (env, gamma, *, actions=None))]
    fn from_gymnasium(
        env: &Bound<'_, PyAny>,
        gamma: f32,
        actions: Option<Vec<String>>,
    ) -> PyResult<Mdp> {
        let table = read_table(env)?;
        let (s, a) = (table.num_states, table.num_actions);
        let (csr, reward) = table.into_parts()?;
        let mut parts = MdpParts::new(gamma, actions.unwrap_or_else(|| numbered(a)), s, csr);
        parts.reward = Some(reward);
        Mdp::from_parts("the environment", parts)
    }

    /// A grid world as `active-irl gen gridworld` makes it: moves N, S, E, W that slip with
    /// probability `slip`; `reward` is `"none"`, `"random"`, `"goal"` (1 at `goal`, a cell
    /// `(x, y)`, drawn from `seed` when `None`), `"smooth"` or `"typed"` (the typed grid of
    /// cell types, the type indicators as features).
    #[staticmethod]
    #[pyo3(signature = (width, height, *, reward="none", goal=None, slip=0.1, gamma=0.95, seed=0))]
    fn gridworld(
        width: usize,
        height: usize,
        reward: &str,
        goal: Option<(usize, usize)>,
        slip: f32,
        gamma: f32,
        seed: u64,
    ) -> PyResult<Mdp> {
        let flags = GridShape {
            width,
            height,
            slip,
            gamma,
        };
        let reward: GenReward = choice("reward", reward)?;
        let goal = goal.map(|(x, y)| [x, y]);
        let parts = gridworld_parts(flags, reward, goal.as_ref().map(|g| &g[..]), seed)
            .map_err(host_error)?;
        Mdp::from_parts("the grid world", parts)
    }

    /// Reads an MDP file (`active-irl/mdp-v1`).
    #[staticmethod]
    fn load(path: PathBuf) -> PyResult<Mdp> {
        if !path.exists() {
            return Err(PyFileNotFoundError::new_err(format!(
                "{}: no such file",
                path.display()
            )));
        }
        io::read_mdp(&path)
            .map(|file| Mdp { file })
            .map_err(input_error)
    }

    /// Writes the MDP file (`active-irl/mdp-v1`, one line of JSON).
    fn save(&self, path: PathBuf) -> PyResult<()> {
        std::fs::write(&path, self.file.to_json_line())
            .map_err(|e| PyOSError::new_err(format!("{}: {e}", path.display())))
    }

    /// `S`.
    #[getter]
    fn num_states(&self) -> usize {
        self.file.num_states()
    }

    /// `A`.
    #[getter]
    fn num_actions(&self) -> usize {
        self.file.num_actions()
    }

    /// The discount.
    #[getter]
    fn gamma(&self) -> f32 {
        self.file.gamma()
    }

    /// The action names.
    #[getter]
    fn actions(&self) -> Vec<String> {
        self.file.actions().to_vec()
    }

    /// The state names (`None` when the file has none).
    #[getter]
    fn state_names(&self) -> Option<Vec<String>> {
        self.file.state_names().map(|n| n.to_vec())
    }

    /// The grid's `(width, height)`, or `None`.
    #[getter]
    fn grid(&self) -> Option<(usize, usize)> {
        self.file.grid().map(|g| (g.width, g.height))
    }

    /// The reward: `(S,)` or `(S, A)`, or `None`.
    #[getter]
    fn reward<'py>(&self, py: Python<'py>) -> PyResult<Option<Py<PyAny>>> {
        Ok(match self.file.reward() {
            None => None,
            Some(RewardData::State(r)) => Some(vector(py, r.clone()).into_any().unbind()),
            Some(RewardData::StateAction(r)) => Some(
                matrix(py, r.clone(), self.file.num_actions())?
                    .into_any()
                    .unbind(),
            ),
        })
    }

    /// The transition probabilities as a dense `(A, S, S)` float32 array.
    fn transition_matrix<'py>(&self, py: Python<'py>) -> PyResult<Py<PyAny>> {
        let (s, a) = (self.file.num_states(), self.file.num_actions());
        let (run_end, next, prob) = self.file.csr();
        let mut dense = vec![0.0f32; a * s * s];
        let mut start = 0usize;
        for (row, &end) in run_end.iter().enumerate() {
            let (x, action) = (row / a, row % a);
            for k in start..end as usize {
                dense[(action * s + x) * s + next[k] as usize] += prob[k];
            }
            start = end as usize;
        }
        let array = numpy::ndarray::Array3::from_shape_vec((a, s, s), dense)
            .map_err(|e| PyValueError::new_err(e.to_string()))?;
        Ok(numpy::IntoPyArray::into_pyarray(array, py)
            .into_any()
            .unbind())
    }

    fn __repr__(&self) -> String {
        format!(
            "Mdp(num_states={}, num_actions={}, gamma={})",
            self.file.num_states(),
            self.file.num_actions(),
            self.file.gamma()
        )
    }

    /// `V*`, `Q*` and the greedy policy of a reward by value iteration: `reward` (`(S,)` or
    /// `(S, A)`), `theta` over the file's features, or the file's own reward (`None`).
    #[pyo3(signature = (reward=None, *, theta=None, tolerance=1e-5))]
    fn solve(
        &self,
        py: Python<'_>,
        reward: Option<PyArrayLikeDyn<'_, f64, AllowTypeChange>>,
        theta: Option<Vec<f32>>,
        tolerance: f32,
    ) -> PyResult<SolveResult> {
        let source = compute::reward_source(&self.file, reward, theta)?;
        let solved = compute::run_solve(py, &self.file, &source, (&[], 0.0), tolerance)?;
        compute::solve_result(py, solved, self.file.num_actions())
    }

    /// The log-likelihood of a demonstration (`(state, action)` pairs) under the Boltzmann
    /// expert of confidence `eta` for a reward (as [`Mdp.solve`]).
    #[pyo3(signature = (demo, reward=None, *, theta=None, eta=5.0, tolerance=1e-5))]
    fn log_likelihood(
        &self,
        py: Python<'_>,
        demo: &Bound<'_, PyAny>,
        reward: Option<PyArrayLikeDyn<'_, f64, AllowTypeChange>>,
        theta: Option<Vec<f32>>,
        eta: f32,
        tolerance: f32,
    ) -> PyResult<f32> {
        active_irl::flags::check_eta(eta).map_err(host_error)?;
        let pairs = read_pairs(Some(demo), &self.file)?;
        let source = compute::reward_source(&self.file, reward, theta)?;
        let solved = compute::run_solve(py, &self.file, &source, (&pairs, eta), tolerance)?;
        Ok(solved.loglik)
    }

    /// The MAP reward of a demonstration by gradient ascent on the log-posterior (as
    /// `active-irl map`).
    #[pyo3(signature = (demo, *, eta=5.0, bounds=vec![0.0, 1.0], model="tabular", prior="box",
        strength=None, prior_mean=None, prior_std=None, seed=0, max_iterations=200, tolerance=1e-5,
        threads=None))]
    #[allow(clippy::too_many_arguments)]
    fn map_estimate(
        &self,
        py: Python<'_>,
        demo: &Bound<'_, PyAny>,
        eta: f32,
        bounds: Vec<f32>,
        model: &str,
        prior: &str,
        strength: Option<f32>,
        prior_mean: Option<Vec<f32>>,
        prior_std: Option<Vec<f32>>,
        seed: u64,
        max_iterations: u32,
        tolerance: f32,
        threads: Option<i64>,
    ) -> PyResult<MapResult> {
        let pairs = read_pairs(Some(demo), &self.file)?;
        let prior = settings::prior(prior, strength, prior_mean, prior_std)?;
        let settings = MapSettings {
            eta,
            bounds,
            model: choice("model", model)?,
            prior: settings::prior_spec(&prior)?,
            seed,
            max_iterations,
            tolerance,
            threads: active_irl::flags::threads_flag(threads).map_err(host_error)?,
        };
        compute::run_map(py, &self.file, &pairs, &settings)
    }

    /// The posterior of the reward given a demonstration (as `active-irl posterior`):
    /// Algorithm 1 (PolicyWalk MCMC) or 2 (the MAP plus `samples` local samples).
    #[pyo3(signature = (demo, *, algorithm=None, eta=5.0, bounds=vec![0.0, 1.0], samples=100,
        seed=0, model="tabular", prior="box", strength=None, prior_mean=None, prior_std=None,
        delta=None, burn_in=500, thinning=5, radius=None, proposal="ball", bins=10,
        max_iterations=200, tolerance=1e-5,
        threads=None))]
    #[allow(clippy::too_many_arguments)]
    fn posterior(
        &self,
        py: Python<'_>,
        demo: &Bound<'_, PyAny>,
        algorithm: Option<&Bound<'_, PyAny>>,
        eta: f32,
        bounds: Vec<f32>,
        samples: i64,
        seed: u64,
        model: &str,
        prior: &str,
        strength: Option<f32>,
        prior_mean: Option<Vec<f32>>,
        prior_std: Option<Vec<f32>>,
        delta: Option<f32>,
        burn_in: i64,
        thinning: i64,
        radius: Option<f32>,
        proposal: &str,
        bins: i64,
        max_iterations: i64,
        tolerance: f32,
        threads: Option<i64>,
    ) -> PyResult<PosteriorResult> {
        let pairs = read_pairs(Some(demo), &self.file)?;
        let sampler = Sampler {
            algorithm: algorithm_or_default(algorithm)?,
            eta,
            bounds,
            samples,
            seed,
            delta,
            burn_in,
            thinning,
            radius,
            proposal: proposal.into(),
            prior: settings::prior(prior, strength, prior_mean, prior_std)?,
            bins,
            model: model.into(),
            max_iterations,
            tolerance,
            threads,
        };
        compute::run_posterior(py, &self.file, &pairs, &sampler)
    }

    /// The posterior, then a query criterion's score of every state and the `count` states
    /// it asks (as `active-irl query`): `criterion` is `"entropy"`, `"information-gain"`,
    /// `"var"` or `"action-gap"` (with `alpha`), `"pac-eig"` (with `epsilon` and
    /// `start_states`), `"variance"`, `"random"` or `"fresh"`; with `horizon` above 1 the
    /// states are start states of trajectories of `horizon` pairs, scored by the expected
    /// sum of the criterion over the states they visit (`--query trajectory`).
    #[pyo3(signature = (demo, *, criterion="entropy", alpha=0.95, count=1, exclude_states=vec![],
        epsilon=0.1, start_states=vec![], horizon=1,
        algorithm=None, eta=5.0, bounds=vec![0.0, 1.0], samples=100, seed=0, model="tabular",
        prior="box", strength=None, prior_mean=None, prior_std=None, delta=None, burn_in=500,
        thinning=5, radius=None, proposal="ball", bins=10, max_iterations=200, tolerance=1e-5,
        threads=None))]
    #[allow(clippy::too_many_arguments)]
    fn query_scores(
        &self,
        py: Python<'_>,
        demo: &Bound<'_, PyAny>,
        criterion: &str,
        alpha: f32,
        count: usize,
        exclude_states: Vec<usize>,
        epsilon: f32,
        start_states: Vec<usize>,
        horizon: i64,
        algorithm: Option<&Bound<'_, PyAny>>,
        eta: f32,
        bounds: Vec<f32>,
        samples: i64,
        seed: u64,
        model: &str,
        prior: &str,
        strength: Option<f32>,
        prior_mean: Option<Vec<f32>>,
        prior_std: Option<Vec<f32>>,
        delta: Option<f32>,
        burn_in: i64,
        thinning: i64,
        radius: Option<f32>,
        proposal: &str,
        bins: i64,
        max_iterations: i64,
        tolerance: f32,
        threads: Option<i64>,
    ) -> PyResult<QueryResult> {
        let pairs = read_pairs(Some(demo), &self.file)?;
        let sampler = Sampler {
            algorithm: algorithm_or_default(algorithm)?,
            eta,
            bounds,
            samples,
            seed,
            delta,
            burn_in,
            thinning,
            radius,
            proposal: proposal.into(),
            prior: settings::prior(prior, strength, prior_mean, prior_std)?,
            bins,
            model: model.into(),
            max_iterations,
            tolerance,
            threads,
        };
        let ask = Ask {
            criterion: choice("criterion", criterion)?,
            alpha,
            count,
            excluded: exclude_states,
            pac: PacSettings {
                epsilon,
                start_states,
            },
            horizon: settings::count("horizon", horizon, 1, MAX_HORIZON as i64)?,
        };
        compute::run_query(py, &self.file, &pairs, &sampler, &ask)
    }
}

/// The algorithm given, or Algorithm 2 (the command line's default).
pub fn algorithm_or_default(
    value: Option<&Bound<'_, PyAny>>,
) -> PyResult<active_irl::estimation::Method> {
    match value {
        Some(v) => settings::algorithm(v),
        None => Ok(active_irl::estimation::Method::Local),
    }
}
