//! One solve of one reward, for `solve` and `loglik`: the reward they use (the file's own, or
//! `features . theta` with `--theta`) and what the solve, the log-likelihood and its gradient
//! produced; the solve alone on several threads, for `solve`.

use std::num::NonZeroUsize;

use active_irl_core::{
    Demonstration, Error, Field, Pair, Reward, RewardModel, SolveOptions, Tabular, solve,
};

use crate::errors::{CliError, Context, solve_error};
use crate::io::{MdpFile, RewardData};
use crate::memory::HostWorkspace;
use crate::model::{FileModel, linear_features, tabular_kind};
use crate::parallel;
use crate::solving::host_problem;

/// The reward a command uses: a model and its parameters.
pub struct RewardSource<'f> {
    /// Tabular (the file's reward) or linear (`--theta` over the file's features).
    pub model: FileModel<'f>,
    /// The file's reward, or `--theta`.
    pub theta: Vec<f32>,
    /// Where the reward comes from, for messages: `FILE: reward` or `--theta`.
    pub label: String,
}

impl<'f> RewardSource<'f> {
    /// The file's reward, or `features . theta` when `theta` is given; `name` names the file.
    pub fn new(file: &'f MdpFile, name: &str, theta: Option<&[f32]>) -> Result<Self, CliError> {
        match theta {
            Some(theta) => {
                let features = linear_features(file)?;
                if theta.len() != features.num_params() {
                    return Err(CliError::input(format!(
                        "--theta: {} values, but the features have {} columns",
                        theta.len(),
                        features.num_params()
                    )));
                }
                if let Some(at) = theta.iter().position(|t| !t.is_finite()) {
                    return Err(CliError::input(format!(
                        "--theta[{at}]: not a finite number"
                    )));
                }
                Ok(RewardSource {
                    model: FileModel::Linear(features),
                    theta: theta.to_vec(),
                    label: format!("--theta (over the features of {name})"),
                })
            }
            None => match file.reward() {
                Some(RewardData::State(r) | RewardData::StateAction(r)) => Ok(RewardSource {
                    model: FileModel::Tabular(Tabular::new(
                        tabular_kind(file),
                        file.num_states(),
                        file.num_actions(),
                    )),
                    theta: r.clone(),
                    label: format!("{name}: reward"),
                }),
                None => Err(CliError::input(format!(
                    "{name}: the MDP file has no reward: give --theta with its features"
                ))),
            },
        }
    }

    /// Whether the reward is `features . theta` (then there is a gradient in `theta`).
    pub fn is_linear(&self) -> bool {
        matches!(self.model, FileModel::Linear(_))
    }
}

/// What one solve of one reward produced.
pub struct Solved {
    /// `V*`.
    pub values: Vec<f32>,
    /// `Q*`, row-major by state.
    pub q: Vec<f32>,
    /// The greedy policy.
    pub policy: Vec<u8>,
    /// Value-iteration sweeps.
    pub iterations: u32,
    /// How the solve ended.
    pub status: &'static str,
    /// The certificate `gamma / (1 - gamma)` times the last change: a bound on `|V - V*|` in
    /// the max norm.
    pub error_bound: f32,
    /// The log-likelihood of the demonstration.
    pub loglik: f32,
    /// `dLogLik/dr(x, a)`, row-major by state (with `gradient`).
    pub grad_state_action: Vec<f32>,
    /// `dLogLik/dtheta` (with `gradient`).
    pub grad_theta: Vec<f32>,
}

/// Solves `file` for `source` and evaluates the log-likelihood of `pairs` with `eta` (and
/// its gradient when `gradient`); past 65,535 states the solve's value iteration on up to
/// `threads` threads ([`parallel::Threads`]; one gives the core's bits).
pub fn evaluate(
    file: &MdpFile,
    source: &RewardSource<'_>,
    (pairs, eta): (&[Pair], f32),
    options: SolveOptions,
    gradient: bool,
    threads: NonZeroUsize,
) -> Result<Solved, CliError> {
    let mdp = file.mdp().context("mdp")?;
    let demo = Demonstration::new_checked(&mdp, pairs).context("demo")?;
    let threads = parallel::Threads(threads);
    let problem = host_problem(mdp, source.model, eta, options)?.with_values_solver(&threads);
    let mut host = HostWorkspace::new(mdp.num_states(), mdp.num_actions());
    let mut ws = host.try_view().context("workspace")?;
    let theta = &source.theta;
    let mut grad_theta = vec![0.0; theta.len()];
    let eval = problem
        .evaluate(
            theta,
            &mut ws,
            &demo,
            gradient.then_some(&mut grad_theta[..]),
        )
        .map_err(|e| solve_error(e, "evaluate", &source.label, mdp.num_actions()))?;
    Ok(Solved {
        values: ws.values().to_vec(),
        q: ws.q().to_vec(),
        policy: ws.policy().to_vec(),
        iterations: eval.solve.iterations,
        status: eval.solve.status.as_str(),
        error_bound: eval.solve.error_bound,
        loglik: eval.log_likelihood,
        grad_state_action: ws.grad_state_action().to_vec(),
        grad_theta,
    })
}

/// Solves `file` for `source` on up to `threads` threads, and returns what the solve produced
/// (no demonstration: the log-likelihood of no pairs, 0, and no gradient) with the threads
/// that swept: [`parallel::value_iteration`] when the MDP is worth more than one thread
/// ([`parallel::useful_threads`]), otherwise [`evaluate`] (the same bits as one thread of
/// the parallel solve).
pub fn solve_on_threads(
    file: &MdpFile,
    source: &RewardSource<'_>,
    options: SolveOptions,
    threads: NonZeroUsize,
) -> Result<(Solved, usize), CliError> {
    let mdp = file.mdp().context("mdp")?;
    let threads = parallel::useful_threads(&mdp, threads);
    if threads.get() == 1 {
        return Ok((
            evaluate(file, source, (&[], 0.0), options, false, NonZeroUsize::MIN)?,
            1,
        ));
    }
    let (s, a) = (mdp.num_states(), mdp.num_actions());
    let fail = |e| solve_error(e, "solve", &source.label, a);
    let mut r = vec![0.0; source.model.reward_len()];
    source.model.reward(&source.theta, &mut r);
    let reward = Reward::new_checked(&mdp, source.model.kind(), &r).map_err(fail)?;
    let mut values = vec![0.0; s];
    let solved = parallel::value_iteration(&mdp, reward, &mut values, options, threads);
    let solved = solved.map_err(fail)?;
    let mut q = vec![0.0; s * a];
    solve::q_from_values(&mdp, reward, &values, &mut q).map_err(fail)?;
    if let Some(at) = q.iter().position(|v| !v.is_finite()) {
        return Err(fail(Error::NotFinite {
            field: Field::Q,
            at,
        }));
    }
    let mut policy = vec![0; s];
    solve::greedy_policy(&q, a, &mut policy).map_err(fail)?;
    let report = solved.report;
    let solved_file = Solved {
        values,
        q,
        policy,
        iterations: report.iterations,
        status: report.status.as_str(),
        error_bound: report.error_bound,
        loglik: 0.0,
        grad_state_action: Vec::new(),
        grad_theta: Vec::new(),
    };
    Ok((solved_file, solved.threads))
}
