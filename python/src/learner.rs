//! `active_irl.Learner`: the host's ask/tell learner (the `active` command's loop) over an
//! [`Mdp`], with the command line's defaults; a Python callable can be the expert.

use active_irl::criteria::{MAX_HORIZON, PacSettings};
use active_irl::learner::{IterationReport, Learner as HostLearner, LearnerSettings};
use active_irl::priors::PriorArgs;
use active_irl_core::StateId;
use numpy::{PyArray1, PyArray2};
use std::sync::{Mutex, MutexGuard};

use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;

use crate::arrays::{matrix, vector};
use crate::demo::{read_action, read_pairs, read_state};
use crate::errors::{host_error, learner_error};
use crate::mdp::{Mdp, algorithm_or_default};
use crate::results::Iteration;
use crate::settings::{self, choice, count};

/// The active learner: each iteration `ask()` runs the posterior step on the demonstration
/// and returns the states to ask; `tell(state, action)` records the expert's answer to one of
/// them, and the answer that completes the batch adds the batch to the demonstration.
/// `finish()` is one more posterior step, over every answer told: the estimate to read at
/// the end of a session. The same settings and seed give the same questions and policies
/// as `active-irl active`.
#[pyclass(module = "active_irl")]
pub struct Learner {
    /// Behind a mutex so that the class is `Sync` as Python's threads need (the host
    /// learner's memory holds cells): `&mut self` methods reach it without locking, `&self`
    /// ones lock it, never contended (Python borrows the object for each call).
    inner: Mutex<HostLearner>,
    history: Vec<Iteration>,
}

impl Learner {
    /// The host learner, for a `&self` method.
    fn host(&self) -> PyResult<MutexGuard<'_, HostLearner>> {
        self.inner.lock().map_err(|_| poisoned())
    }

    /// The host learner, for a `&mut self` method.
    fn host_mut(&mut self) -> PyResult<&mut HostLearner> {
        self.inner.get_mut().map_err(|_| poisoned())
    }
}

/// The error of a learner whose lock an earlier panic poisoned.
fn poisoned() -> PyErr {
    PyRuntimeError::new_err("the learner stopped in an earlier call that failed")
}

/// The learner's error with the command line's `queries_per_iter` spelt as the keyword
/// `queries`.
fn rename(e: PyErr, py: Python<'_>) -> PyErr {
    let message = e.value(py).to_string();
    if !message.contains("queries_per_iter") {
        return e;
    }
    let renamed = message.replace("queries_per_iter", "queries");
    if e.is_instance_of::<pyo3::exceptions::PyValueError>(py) {
        PyValueError::new_err(renamed)
    } else {
        pyo3::exceptions::PyRuntimeError::new_err(renamed)
    }
}

impl From<IterationReport> for Iteration {
    fn from(r: IterationReport) -> Self {
        Iteration {
            iteration: r.iteration,
            queries: r.queries,
            answers: r.answers.into_iter().map(u32::from).collect(),
            demo_size: r.demo_size,
            solves: r.solves,
            max_entropy: r.max_entropy,
            acceptance: r.acceptance,
        }
    }
}

/// The settings of [`Learner::new`]'s keyword arguments, besides the prior.
struct Choices<'a> {
    criterion: &'a str,
    model: &'a str,
    proposal: &'a str,
}

impl Choices<'_> {
    fn apply(&self, settings: &mut LearnerSettings, prior: &PriorArgs) -> PyResult<()> {
        settings.criterion = choice("criterion", self.criterion)?;
        settings.model = choice("model", self.model)?;
        settings.proposal = choice("proposal", self.proposal)?;
        settings.prior = settings::prior_spec(prior)?;
        Ok(())
    }
}

#[pymethods]
impl Learner {
    /// A learner of `mdp`'s reward from the demonstration `demo` (`(state, action)` pairs,
    /// states and actions by index or name; `None` for none). `algorithm` is 1 (PolicyWalk)
    /// or 2 (the MAP plus the local sampler, the default); `queries` states are asked each
    /// iteration, or with `horizon` above 1 as many trajectories of `horizon` pairs from
    /// start states (`next_question` then gives each state in turn, the environment moved
    /// by the MDP). The defaults are those of `active-irl active`.
    #[new]
    #[pyo3(signature = (mdp, demo=None, *, algorithm=None, criterion="entropy", alpha=0.95,
        queries=1, exclude_states=vec![], epsilon=0.1, start_states=vec![], horizon=1, eta=5.0, bounds=vec![0.0, 1.0], model="tabular",
        prior="box", strength=None, prior_mean=None, prior_std=None, samples=100, seed=0,
        delta=None, burn_in=500, thinning=5, radius=None, proposal="ball", bins=10,
        keep_samples=false, threads=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        mdp: PyRef<'_, Mdp>,
        demo: Option<&Bound<'_, PyAny>>,
        algorithm: Option<&Bound<'_, PyAny>>,
        criterion: &str,
        alpha: f32,
        queries: i64,
        exclude_states: Vec<usize>,
        epsilon: f32,
        start_states: Vec<usize>,
        horizon: i64,
        eta: f32,
        bounds: Vec<f32>,
        model: &str,
        prior: &str,
        strength: Option<f32>,
        prior_mean: Option<Vec<f32>>,
        prior_std: Option<Vec<f32>>,
        samples: i64,
        seed: u64,
        delta: Option<f32>,
        burn_in: i64,
        thinning: i64,
        radius: Option<f32>,
        proposal: &str,
        bins: i64,
        keep_samples: bool,
        threads: Option<i64>,
    ) -> PyResult<Learner> {
        let pairs = read_pairs(demo, &mdp.file)?;
        let prior = settings::prior(prior, strength, prior_mean, prior_std)?;
        let mut settings = LearnerSettings {
            algorithm: algorithm_or_default(algorithm)?,
            eta,
            bounds,
            alpha,
            samples: count("samples", samples, 1, u32::MAX.into())?,
            delta,
            burn_in: count("burn_in", burn_in, 0, u32::MAX.into())?,
            thinning: count("thinning", thinning, 1, u32::MAX.into())?,
            radius,
            bins: count("bins", bins, 1, 1 << 16)?,
            queries: count("queries", queries, 1, u16::MAX.into())?,
            horizon: count("horizon", horizon, 1, MAX_HORIZON as i64)?,
            seed,
            exclude_states,
            pac: PacSettings {
                epsilon,
                start_states,
            },
            threads: active_irl::flags::threads_flag(threads).map_err(host_error)?,
            ..LearnerSettings::default()
        };
        Choices {
            criterion,
            model,
            proposal,
        }
        .apply(&mut settings, &prior)?;
        let mut builder = HostLearner::builder(mdp.file.clone())
            .demo(pairs)
            .settings(settings);
        if keep_samples {
            builder = builder.keep_samples();
        }
        let inner = py
            .detach(|| builder.build())
            .map_err(|e| rename(learner_error(e), py))?;
        Ok(Learner {
            inner: Mutex::new(inner),
            history: Vec::new(),
        })
    }

    /// The next iteration's questions: the posterior step on the demonstration, then the
    /// criterion's distinct states. Raises `RuntimeError` while questions are unanswered.
    fn ask(&mut self, py: Python<'_>) -> PyResult<Vec<StateId>> {
        let inner = self.host_mut()?;
        py.detach(|| inner.ask().map(|q| q.to_vec()))
            .map_err(learner_error)
    }

    /// The first unanswered question of the open batch, or `None`.
    fn next_question(&self) -> PyResult<Option<StateId>> {
        Ok(self.host()?.next_question())
    }

    /// The expert takes `action` (index or name) in `state` (index or name), one of the open
    /// batch's questions; with no batch open, the pair joins the demonstration at once.
    /// Returns the completed iteration when this answer completes the batch, else `None`.
    fn tell(
        &mut self,
        state: &Bound<'_, PyAny>,
        action: &Bound<'_, PyAny>,
    ) -> PyResult<Option<Iteration>> {
        let inner = self.host_mut()?;
        let file = inner.file();
        let lookup = active_irl::io::StateLookup::new(file);
        let x = read_state(state, &lookup, file).map_err(PyValueError::new_err)?;
        let a = read_action(action, file).map_err(PyValueError::new_err)?;
        let report = inner.tell(x, a).map_err(learner_error)?;
        Ok(report.map(|r| {
            let it = Iteration::from(r);
            self.history.push(it.clone());
            it
        }))
    }

    /// Takes back the open batch's last answer (its question is asked again) and returns it
    /// as `(state, action)`.
    fn retract(&mut self) -> PyResult<(StateId, u8)> {
        let pair = self.host_mut()?.retract().map_err(learner_error)?;
        Ok((pair.state, pair.action))
    }

    /// One posterior step over the whole demonstration without asking; the policy and
    /// `theta` are then that step's.
    fn estimate(&mut self, py: Python<'_>) -> PyResult<()> {
        let inner = self.host_mut()?;
        py.detach(|| inner.estimate().map(|_| ()))
            .map_err(learner_error)
    }

    /// The final estimate of a session: one posterior step over every answer told.
    fn finish(&mut self, py: Python<'_>) -> PyResult<()> {
        let inner = self.host_mut()?;
        py.detach(|| inner.finish().map(|_| ()))
            .map_err(learner_error)
    }

    /// `iterations` iterations with `expert` answering: `expert(state)` returns the action
    /// (index or name) at each question; then the final estimate (`finish`). Returns the
    /// iterations' records.
    #[pyo3(signature = (expert, iterations=5))]
    fn run(
        &mut self,
        py: Python<'_>,
        expert: &Bound<'_, PyAny>,
        iterations: u32,
    ) -> PyResult<Vec<Iteration>> {
        let first = self.history.len();
        for _ in 0..iterations {
            self.ask(py)?;
            // Each question in turn: the states asked, or each trajectory's states.
            while let Some(x) = self.host_mut()?.next_question() {
                let action = expert.call1((x,))?;
                self.tell(&x.into_pyobject(py)?.into_any(), &action)?;
            }
        }
        self.finish(py)?;
        Ok(self.history[first..].to_vec())
    }

    /// The learner's policy after the last posterior step, shape `(S,)`.
    #[getter]
    fn policy<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<u8>>> {
        Ok(vector(py, self.host()?.policy().to_vec()))
    }

    /// `theta` after the last posterior step (the MAP, or the chain's state).
    #[getter]
    fn theta<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f32>>> {
        Ok(vector(py, self.host()?.theta().to_vec()))
    }

    /// The completed iterations.
    #[getter]
    fn history(&self) -> Vec<Iteration> {
        self.history.clone()
    }

    /// The demonstration: the initial pairs and the completed batches' answers.
    #[getter]
    fn demonstration(&self) -> PyResult<Vec<(StateId, u8)>> {
        let inner = self.host()?;
        Ok(inner
            .demonstration()
            .iter()
            .map(|p| (p.state, p.action))
            .collect())
    }

    /// The last `ask`'s questions.
    #[getter]
    fn queries(&self) -> PyResult<Vec<StateId>> {
        Ok(self.host()?.queries().to_vec())
    }

    /// Iterations asked so far.
    #[getter]
    fn iteration(&self) -> PyResult<u32> {
        Ok(self.host()?.iteration())
    }

    /// MDP solves of every posterior step so far.
    #[getter]
    fn solves(&self) -> PyResult<u64> {
        Ok(self.host()?.solves())
    }

    /// The last posterior step's mean policy `pi_D(x, a)`, shape `(S, A)`.
    #[getter]
    fn mean_policy<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let inner = self.host()?;
        let posterior = inner.posterior().map_err(learner_error)?;
        matrix(
            py,
            posterior.mean_policy.to_vec(),
            inner.file().num_actions(),
        )
    }

    /// The last posterior step's `Hbar(x)`, shape `(S,)`.
    #[getter]
    fn entropy<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f32>>> {
        let inner = self.host()?;
        let posterior = inner.posterior().map_err(learner_error)?;
        Ok(vector(py, posterior.entropy.to_vec()))
    }

    /// The criterion's scores of the last `ask`, shape `(S,)`.
    #[getter]
    fn scores<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f32>>> {
        let inner = self.host()?;
        let posterior = inner.posterior().map_err(learner_error)?;
        Ok(vector(py, posterior.scores.to_vec()))
    }

    /// The last posterior step's sample parameters, shape `(N, P)` (empty unless
    /// `keep_samples=True`).
    #[getter]
    fn sample_thetas<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let inner = self.host()?;
        let p = inner.theta().len().max(1);
        matrix(py, inner.sample_thetas().to_vec(), p)
    }

    fn __repr__(&self) -> PyResult<String> {
        let inner = self.host()?;
        Ok(format!(
            "Learner(iteration={}, demonstration={} pairs)",
            inner.iteration(),
            inner.demonstration().len()
        ))
    }
}
