//! The `active-irl` command line: `solve`, `loglik`, `map` and `gen`.
//!
//! Every command validates its input completely before it prints anything: on bad input it
//! writes one message naming the file, field and index to stderr and exits with code 2; on
//! success it writes one result (human-readable, or one JSON object with `--json`) to stdout.

use std::fmt;
use std::io::Write;
use std::path::PathBuf;

use active_irl_core::{
    BoxPrior, Demonstration, Linear, MapOptions, MapState, MapStatus, Pair, Problem, Quadratic,
    RewardKind, RewardModel, SolveOptions, Tabular, WorkspaceMut, gridworld,
};
use clap::{Parser, Subcommand, ValueEnum};
use rand_core::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use serde_json::{Value, json};

use crate::io::{self, Features, Grid, InputError, MdpFile, RewardData};

/// The exit code for bad input (files, flags, values).
pub const EXIT_BAD_INPUT: i32 = 2;
/// The exit code for a failure that is not the input's fault (I/O on stdout, ...).
pub const EXIT_FAILURE: i32 = 1;

/// A failed command: what to tell the user, and the exit code.
#[derive(Debug)]
pub struct CliError {
    /// The message (already naming file and field where there is one).
    pub message: String,
    /// The process exit code.
    pub code: i32,
}

impl CliError {
    /// Bad input: exit code 2.
    pub fn input(message: impl Into<String>) -> Self {
        CliError {
            message: message.into(),
            code: EXIT_BAD_INPUT,
        }
    }
}

impl fmt::Display for CliError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}

impl From<InputError> for CliError {
    fn from(e: InputError) -> Self {
        CliError::input(e.to_string())
    }
}

/// A core error about an input that passed the file checks (for example a feature matrix that
/// does not match `--theta`), with the context it arose in.
pub(crate) fn core_error(context: &str, e: active_irl_core::Error) -> CliError {
    CliError::input(format!("{context}: {e}"))
}

/// Active inverse reinforcement learning (Lopes, Melo, Montesano 2009).
#[derive(Parser, Debug)]
#[command(name = "active-irl", version, about)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Subcommand, Debug)]
pub enum Command {
    /// Solve an MDP: optimal values, Q*, greedy policy.
    Solve {
        /// The MDP file (`active-irl/mdp-v1`).
        mdp: PathBuf,
        /// Reward parameters for the MDP's features: `r = features . theta`.
        #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
        theta: Option<Vec<f32>>,
        /// Value-iteration tolerance `eps` (distance to V* in the max norm, times two).
        #[arg(long, default_value_t = 1e-5)]
        tolerance: f32,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
    },
    /// Log-likelihood of a demonstration and its gradient.
    Loglik {
        /// The MDP file.
        mdp: PathBuf,
        /// The demonstration file (JSON or CSV).
        demo: PathBuf,
        /// The expert's confidence `eta >= 0`.
        #[arg(long)]
        eta: f32,
        /// Reward parameters for the MDP's features.
        #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
        theta: Option<Vec<f32>>,
        /// Value-iteration tolerance.
        #[arg(long, default_value_t = 1e-5)]
        tolerance: f32,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
    },
    /// The MAP reward by projected gradient ascent on a box prior.
    Map {
        /// The MDP file.
        mdp: PathBuf,
        /// The demonstration file.
        demo: PathBuf,
        /// The expert's confidence `eta >= 0`.
        #[arg(long)]
        eta: f32,
        /// The box: `LO,HI` for every parameter, or `LO1,HI1,LO2,HI2,...` per parameter.
        #[arg(
            long,
            value_delimiter = ',',
            allow_hyphen_values = true,
            required = true
        )]
        bounds: Vec<f32>,
        /// The reward model.
        #[arg(long, value_enum, default_value_t = ModelChoice::Tabular)]
        model: ModelChoice,
        /// Seed of the start's jitter around the box centre.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// The largest number of accepted gradient steps.
        #[arg(long, default_value_t = 200)]
        max_iterations: u32,
        /// Value-iteration tolerance.
        #[arg(long, default_value_t = 1e-5)]
        tolerance: f32,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
    },
    /// The posterior of the reward (MCMC or the local sampler around the MAP): mean reward,
    /// mean policy and its variance, the entropy criterion and the query.
    Posterior {
        /// The MDP file.
        mdp: PathBuf,
        /// The demonstration file.
        demo: PathBuf,
        /// The sampler's settings.
        #[command(flatten)]
        args: crate::posterior::PosteriorArgs,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
    },
    /// The states to ask the expert next: the largest entropy criterion of the posterior.
    Query {
        /// The MDP file.
        mdp: PathBuf,
        /// The demonstration file.
        demo: PathBuf,
        /// How many distinct states to ask.
        #[arg(long, allow_hyphen_values = true)]
        count: i64,
        /// The sampler's settings.
        #[command(flatten)]
        args: crate::posterior::PosteriorArgs,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
    },
    /// The active-learning loop: estimate the posterior, ask the most uncertain states,
    /// repeat (Algorithms 1 and 2).
    Active(crate::active::ActiveArgs),
    /// Reproduce one of the paper's experiments: CSV, summary.json and an SVG figure in
    /// `--out`, and a summary beside the paper's numbers.
    Experiment(crate::experiments::ExperimentArgs),
    /// Write a generated MDP file to stdout.
    Gen {
        /// Which MDP.
        #[command(subcommand)]
        kind: GenKind,
    },
}

/// The reward models of `map`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum ModelChoice {
    /// `theta = r`: a state reward, or a state-action reward when the file's reward is one.
    Tabular,
    /// `r = features . theta` with the file's features.
    Linear,
    /// `r(x) = theta1 (x - theta2)^2`, with the positions `x` read from numeric state names.
    Quadratic,
}

/// The generated MDPs.
#[derive(Subcommand, Debug)]
pub enum GenKind {
    /// A grid-world with N/S/E/W moves that slip.
    Gridworld {
        /// Columns.
        #[arg(long)]
        width: usize,
        /// Rows.
        #[arg(long)]
        height: usize,
        /// Slip probability: the intended move with `1 - slip`, else one of the others.
        #[arg(long, default_value_t = 0.1)]
        slip: f32,
        /// Discount.
        #[arg(long, default_value_t = 0.95)]
        gamma: f32,
        /// The reward to write.
        #[arg(long, value_enum, default_value_t = GenReward::None)]
        reward: GenReward,
        /// The goal cell `X,Y` (a random one when absent).
        #[arg(long, value_delimiter = ',')]
        goal: Option<Vec<usize>>,
        /// Seed of the random reward or goal.
        #[arg(long, default_value_t = 0)]
        seed: u64,
    },
    /// The paper's section 4.1 line: 21 states in [-1, 1], features `[x^2, x, 1]`,
    /// reward `-(x - 0.15)^2`.
    Quadratic {
        /// Discount.
        #[arg(long, default_value_t = 0.9)]
        gamma: f32,
    },
    /// A deterministic chain with moves L/R and reward 1 at its right end.
    Chain {
        /// Number of states.
        #[arg(long)]
        states: usize,
        /// Discount.
        #[arg(long, default_value_t = 0.9)]
        gamma: f32,
    },
}

/// The rewards of `gen gridworld`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum GenReward {
    /// No reward field.
    None,
    /// Uniform in `[0, 1)` per state (the paper's general reward box).
    Random,
    /// 1 at the goal cell, 0 elsewhere.
    Goal,
}

/// Parses the arguments, runs the command and returns the process exit code.
pub fn main_with_args(args: impl IntoIterator<Item = std::ffi::OsString>) -> i32 {
    let cli = match Cli::try_parse_from(args) {
        Ok(cli) => cli,
        Err(e) => {
            let code = if e.use_stderr() { EXIT_BAD_INPUT } else { 0 };
            let _ = e.print();
            return code;
        }
    };
    match run(&cli.command) {
        Ok(out) => {
            let mut stdout = std::io::stdout().lock();
            match stdout
                .write_all(out.as_bytes())
                .and_then(|_| stdout.flush())
            {
                Ok(()) => 0,
                Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => 0,
                Err(e) => {
                    eprintln!("active-irl: writing the result: {e}");
                    EXIT_FAILURE
                }
            }
        }
        Err(e) => {
            eprintln!("active-irl: {e}");
            e.code
        }
    }
}

/// Runs one command and returns everything it prints on stdout.
pub fn run(command: &Command) -> Result<String, CliError> {
    match command {
        Command::Solve {
            mdp,
            theta,
            tolerance,
            json,
        } => {
            let file = io::read_mdp(mdp)?;
            solve_command(&file, theta.as_deref(), *tolerance, *json)
        }
        Command::Loglik {
            mdp,
            demo,
            eta,
            theta,
            tolerance,
            json,
        } => {
            let file = io::read_mdp(mdp)?;
            let pairs = io::read_demo(demo, &file)?;
            loglik_command(&file, &pairs, *eta, theta.as_deref(), *tolerance, *json)
        }
        Command::Map {
            mdp,
            demo,
            eta,
            bounds,
            model,
            seed,
            max_iterations,
            tolerance,
            json,
        } => {
            let file = io::read_mdp(mdp)?;
            let pairs = io::read_demo(demo, &file)?;
            let settings = MapSettings {
                eta: *eta,
                bounds,
                model: *model,
                seed: *seed,
                max_iterations: *max_iterations,
                tolerance: *tolerance,
            };
            map_command(&file, &pairs, &settings, *json)
        }
        Command::Posterior {
            mdp,
            demo,
            args,
            json,
        } => {
            let file = io::read_mdp(mdp)?;
            let pairs = io::read_demo(demo, &file)?;
            crate::posterior::posterior_command(&file, &pairs, args, *json)
        }
        Command::Query {
            mdp,
            demo,
            count,
            args,
            json,
        } => {
            let file = io::read_mdp(mdp)?;
            let pairs = io::read_demo(demo, &file)?;
            crate::posterior::query_command(&file, &pairs, *count, args, *json)
        }
        Command::Active(args) => crate::active::active_command(args),
        Command::Experiment(args) => crate::experiments::run(args),
        Command::Gen { kind } => gen_command(kind).map(|v| format!("{v}\n")),
    }
}

/// Owned workspace buffers sized for an MDP.
pub struct HostWorkspace {
    num_states: usize,
    num_actions: usize,
    floats: Vec<f32>,
    bytes: Vec<u8>,
}

impl HostWorkspace {
    /// Buffers for `S` states and `A` actions.
    pub fn new(num_states: usize, num_actions: usize) -> Self {
        HostWorkspace {
            num_states,
            num_actions,
            floats: vec![0.0; WorkspaceMut::f32_len(num_states, num_actions)],
            bytes: vec![0; WorkspaceMut::u8_len(num_states)],
        }
    }

    /// Borrows them (zeroed: a cold start).
    pub fn view(&mut self) -> WorkspaceMut<'_> {
        WorkspaceMut::from_slices(
            self.num_states,
            self.num_actions,
            &mut self.floats,
            &mut self.bytes,
        )
        .expect("sized by WorkspaceMut::f32_len and u8_len")
    }
}

pub(crate) fn check_tolerance(tolerance: f32) -> Result<SolveOptions, CliError> {
    let options = SolveOptions {
        tolerance,
        ..SolveOptions::DEFAULT
    };
    options
        .check()
        .map_err(|e| CliError::input(format!("--tolerance: {e}")))?;
    Ok(options)
}

pub(crate) fn check_eta(eta: f32) -> Result<(), CliError> {
    active_irl_core::likelihood::check_eta(eta).map_err(|e| CliError::input(format!("--eta: {e}")))
}

/// The reward a command uses: the file's, or `features . theta`.
enum RewardSource<'f> {
    Tabular(RewardKind, Vec<f32>),
    Linear(Linear<'f>, Vec<f32>),
}

fn reward_source<'f>(
    file: &'f MdpFile,
    theta: Option<&[f32]>,
) -> Result<RewardSource<'f>, CliError> {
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
            Ok(RewardSource::Linear(features, theta.to_vec()))
        }
        None => match &file.reward {
            Some(RewardData::State(r)) => Ok(RewardSource::Tabular(RewardKind::State, r.clone())),
            Some(RewardData::StateAction(r)) => {
                Ok(RewardSource::Tabular(RewardKind::StateAction, r.clone()))
            }
            None => Err(CliError::input(
                "the MDP file has no reward: give --theta with its features",
            )),
        },
    }
}

pub(crate) fn linear_features(file: &MdpFile) -> Result<Linear<'_>, CliError> {
    let Some(Features { num_params, values }) = &file.features else {
        return Err(CliError::input(
            "the MDP file has no features (needed by --theta and --model linear)",
        ));
    };
    Linear::new_checked(values, file.num_states, *num_params).map_err(|e| core_error("features", e))
}

/// What one solve of one reward produced.
struct Solved {
    values: Vec<f32>,
    q: Vec<f32>,
    policy: Vec<u8>,
    iterations: u32,
    status: &'static str,
    loglik: f32,
    grad_state_action: Vec<f32>,
    grad_theta: Vec<f32>,
}

fn evaluate_with<M: RewardModel>(
    file: &MdpFile,
    model: M,
    theta: &[f32],
    pairs: &[Pair],
    eta: f32,
    options: SolveOptions,
    gradient: bool,
) -> Result<Solved, CliError> {
    let mdp = file.mdp().map_err(|e| core_error("mdp", e))?;
    let demo = Demonstration::new_checked(&mdp, pairs).map_err(|e| core_error("demo", e))?;
    let problem = Problem::new_checked(mdp, model, demo, eta)
        .and_then(|p| {
            p.with_options(
                options,
                SolveOptions {
                    tolerance: 1e-6,
                    max_iterations: 100_000,
                },
            )
        })
        .map_err(|e| core_error("problem", e))?;
    let mut host = HostWorkspace::new(mdp.num_states(), mdp.num_actions());
    let mut ws = host.view();
    let mut grad_theta = vec![0.0; theta.len()];
    let eval = problem
        .evaluate(theta, &mut ws, gradient.then_some(&mut grad_theta[..]))
        .map_err(|e| core_error("evaluate", e))?;
    Ok(Solved {
        values: ws.values.to_vec(),
        q: ws.q.to_vec(),
        policy: ws.policy.to_vec(),
        iterations: eval.solve.iterations,
        status: eval.solve.status.as_str(),
        loglik: eval.log_likelihood,
        grad_state_action: ws.grad_state_action.to_vec(),
        grad_theta,
    })
}

fn evaluate_source(
    file: &MdpFile,
    source: &RewardSource<'_>,
    pairs: &[Pair],
    eta: f32,
    options: SolveOptions,
    gradient: bool,
) -> Result<Solved, CliError> {
    match source {
        RewardSource::Tabular(kind, r) => {
            let model = Tabular::new(*kind, file.num_states, file.num_actions());
            evaluate_with(file, model, r, pairs, eta, options, gradient)
        }
        RewardSource::Linear(model, theta) => {
            evaluate_with(file, *model, theta, pairs, eta, options, gradient)
        }
    }
}

pub(crate) fn rows(v: &[f32], width: usize) -> Vec<Vec<f32>> {
    v.chunks(width.max(1)).map(<[f32]>::to_vec).collect()
}

fn solve_command(
    file: &MdpFile,
    theta: Option<&[f32]>,
    tolerance: f32,
    json: bool,
) -> Result<String, CliError> {
    let options = check_tolerance(tolerance)?;
    let source = reward_source(file, theta)?;
    let s = evaluate_source(file, &source, &[], 0.0, options, false)?;
    let a = file.num_actions();
    if json {
        let v = json!({
            "values": s.values,
            "q": rows(&s.q, a),
            "policy": s.policy,
            "iterations": s.iterations,
            "status": s.status,
        });
        return Ok(format!("{v}\n"));
    }
    let mut out = format!("solved in {} sweeps ({})\n", s.iterations, s.status);
    if let Some(grid) = file.grid {
        out.push_str(&grid_picture(file, grid, &s.policy, &s.values));
    }
    out.push_str("state        V*  policy\n");
    for (x, (&v, &pi)) in s.values.iter().zip(&s.policy).enumerate() {
        out.push_str(&format!(
            "{:<8} {v:>9.4}  {}\n",
            file.state_name(x),
            file.action_name(pi as usize)
        ));
    }
    Ok(out)
}

/// A map of the grid, north up, with the greedy action of each cell.
pub fn grid_picture(file: &MdpFile, grid: Grid, policy: &[u8], values: &[f32]) -> String {
    let _ = values;
    let mut out = String::new();
    for y in (0..grid.height).rev() {
        for x in 0..grid.width {
            let s = x + y * grid.width;
            let name = policy
                .get(s)
                .map(|&a| file.action_name(a as usize))
                .unwrap_or_default();
            let glyph = match name.as_str() {
                "N" => "^",
                "S" => "v",
                "E" => ">",
                "W" => "<",
                other => other,
            };
            out.push_str(&format!("{glyph:>2}"));
        }
        out.push('\n');
    }
    out
}

fn loglik_command(
    file: &MdpFile,
    pairs: &[Pair],
    eta: f32,
    theta: Option<&[f32]>,
    tolerance: f32,
    json: bool,
) -> Result<String, CliError> {
    check_eta(eta)?;
    let options = check_tolerance(tolerance)?;
    let source = reward_source(file, theta)?;
    let s = evaluate_source(file, &source, pairs, eta, options, true)?;
    let a = file.num_actions();
    let grad_state: Vec<f32> = s
        .grad_state_action
        .chunks(a)
        .map(|r| r.iter().sum())
        .collect();
    if json {
        let mut v = json!({
            "loglik": s.loglik,
            "grad_state": grad_state,
            "grad_state_action": rows(&s.grad_state_action, a),
        });
        if matches!(source, RewardSource::Linear(..)) {
            v["grad_theta"] = json!(s.grad_theta);
        }
        return Ok(format!("{v}\n"));
    }
    let mut out = format!(
        "log-likelihood {:.6} of {} pairs (eta {eta})\n",
        s.loglik,
        pairs.len()
    );
    if matches!(source, RewardSource::Linear(..)) {
        out.push_str(&format!("dLogLik/dtheta {:?}\n", s.grad_theta));
    }
    out.push_str("state    dLogLik/dr(x)\n");
    for (x, g) in grad_state.iter().enumerate() {
        out.push_str(&format!("{:<8} {g:>12.6}\n", file.state_name(x)));
    }
    Ok(out)
}

/// The settings of `map`, after parsing.
pub struct MapSettings<'a> {
    /// `eta`.
    pub eta: f32,
    /// `--bounds` as given.
    pub bounds: &'a [f32],
    /// The reward model.
    pub model: ModelChoice,
    /// The start's seed.
    pub seed: u64,
    /// The iteration limit.
    pub max_iterations: u32,
    /// The solve tolerance.
    pub tolerance: f32,
}

/// Positions `x` of the quadratic model, from numeric state names.
pub(crate) fn positions(file: &MdpFile) -> Result<Vec<f32>, CliError> {
    let Some(names) = &file.state_names else {
        return Err(CliError::input(
            "--model quadratic: the MDP file has no state_names to read positions from",
        ));
    };
    names
        .iter()
        .enumerate()
        .map(|(i, n)| {
            n.trim()
                .parse::<f32>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| {
                    CliError::input(format!(
                        "--model quadratic: state_names[{i}] = {n:?} is not a number (a position)"
                    ))
                })
        })
        .collect()
}

/// A start `theta`: the box centre plus a seeded jitter of +-5% of each side (never a
/// constant reward, where every action ties and the gradient has no uphill direction).
pub fn jittered_start(prior: &BoxPrior<'_>, num_params: usize, rng: &mut impl Rng) -> Vec<f32> {
    (0..num_params)
        .map(|i| {
            let (lo, hi) = prior.bounds(i);
            let u = active_irl_core::random::uniform01(rng) * 2.0 - 1.0;
            0.5 * (lo + hi) + 0.05 * (hi - lo) * u
        })
        .collect()
}

fn map_command(
    file: &MdpFile,
    pairs: &[Pair],
    settings: &MapSettings<'_>,
    json: bool,
) -> Result<String, CliError> {
    check_eta(settings.eta)?;
    let options = check_tolerance(settings.tolerance)?;
    let mdp = file.mdp().map_err(|e| core_error("mdp", e))?;
    let (s, a) = (mdp.num_states(), mdp.num_actions());
    let result = match settings.model {
        ModelChoice::Tabular => {
            let kind = match file.reward {
                Some(RewardData::StateAction(_)) => RewardKind::StateAction,
                _ => RewardKind::State,
            };
            run_map(file, Tabular::new(kind, s, a), pairs, settings, options)?
        }
        ModelChoice::Linear => run_map(file, linear_features(file)?, pairs, settings, options)?,
        ModelChoice::Quadratic => {
            let xs = positions(file)?;
            let model = Quadratic::new_checked(&xs).map_err(|e| core_error("positions", e))?;
            run_map(file, model, pairs, settings, options)?
        }
    };
    let reward_json = if result.reward.len() == s {
        json!(result.reward)
    } else {
        json!(rows(&result.reward, a))
    };
    if json {
        let v = json!({
            "reward": reward_json,
            "theta": result.theta,
            "loglik": result.loglik,
            "iterations": result.iterations,
            "status": result.status,
        });
        return Ok(format!("{v}\n"));
    }
    let mut out = format!(
        "MAP after {} steps ({}), log-likelihood {:.6}, {} MDP solves\n",
        result.iterations, result.status, result.loglik, result.solves
    );
    if result.theta.len() <= 8 {
        out.push_str(&format!("theta {:?}\n", result.theta));
    }
    if let Some(grid) = file.grid {
        out.push_str(&grid_picture(file, grid, &result.policy, &[]));
    }
    out.push_str("state      reward  policy\n");
    for x in 0..s {
        let r = if result.reward.len() == s {
            result.reward[x]
        } else {
            result.reward[x * a + result.policy[x] as usize]
        };
        out.push_str(&format!(
            "{:<8} {r:>9.4}  {}\n",
            file.state_name(x),
            file.action_name(result.policy[x] as usize)
        ));
    }
    Ok(out)
}

struct MapResult {
    reward: Vec<f32>,
    theta: Vec<f32>,
    policy: Vec<u8>,
    loglik: f32,
    iterations: u32,
    solves: u32,
    status: &'static str,
}

pub(crate) fn parse_bounds<'b>(
    bounds: &'b [f32],
    num_params: usize,
) -> Result<(Vec<f32>, Vec<f32>), CliError> {
    let _: &'b [f32] = bounds;
    let (lo, hi): (Vec<f32>, Vec<f32>) = match bounds.len() {
        2 => (vec![bounds[0]; num_params], vec![bounds[1]; num_params]),
        n if n == 2 * num_params => bounds.chunks(2).map(|c| (c[0], c[1])).unzip(),
        n => {
            return Err(CliError::input(format!(
                "--bounds: {n} values; give LO,HI or one LO,HI pair per parameter ({num_params} pairs)"
            )));
        }
    };
    BoxPrior::per_parameter(&lo, &hi).map_err(|e| CliError::input(format!("--bounds: {e}")))?;
    Ok((lo, hi))
}

fn run_map<M: RewardModel>(
    file: &MdpFile,
    model: M,
    pairs: &[Pair],
    settings: &MapSettings<'_>,
    options: SolveOptions,
) -> Result<MapResult, CliError> {
    let mdp = file.mdp().map_err(|e| core_error("mdp", e))?;
    let demo = Demonstration::new_checked(&mdp, pairs).map_err(|e| core_error("demo", e))?;
    let p = model.num_params();
    let (lo, hi) = parse_bounds(settings.bounds, p)?;
    let prior =
        BoxPrior::per_parameter(&lo, &hi).map_err(|e| CliError::input(format!("--bounds: {e}")))?;
    let problem = Problem::new_checked(mdp, model, demo, settings.eta)
        .and_then(|pr| {
            pr.with_options(
                options,
                SolveOptions {
                    tolerance: 1e-6,
                    max_iterations: 100_000,
                },
            )
        })
        .map_err(|e| core_error("problem", e))?;
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(settings.seed);
    let mut theta = jittered_start(&prior, p, &mut rng);
    let mut host = HostWorkspace::new(mdp.num_states(), mdp.num_actions());
    let mut ws = host.view();
    let ascent = ascend(
        &problem,
        prior,
        settings.max_iterations,
        &mut ws,
        &mut theta,
    )?;
    let len = problem.model().reward_len();
    Ok(MapResult {
        reward: ws.reward[..len].to_vec(),
        theta,
        policy: ws.policy.to_vec(),
        loglik: ascent.log_likelihood,
        iterations: ascent.iterations,
        solves: ascent.solves,
        status: ascent.status.as_str(),
    })
}

/// How a MAP ascent ended.
pub(crate) struct Ascent {
    pub(crate) status: MapStatus,
    pub(crate) log_likelihood: f32,
    pub(crate) iterations: u32,
    pub(crate) solves: u32,
}

/// The MAP by gradient ascent from `theta` (updated in place) with the default options and
/// `max_iterations` steps; `ws` keeps the MAP's solution (and so the next warm start).
pub(crate) fn ascend<M: RewardModel>(
    problem: &Problem<'_, M>,
    prior: BoxPrior<'_>,
    max_iterations: u32,
    ws: &mut WorkspaceMut<'_>,
    theta: &mut [f32],
) -> Result<Ascent, CliError> {
    let p = theta.len();
    let (mut grad, mut trial) = (vec![0.0; p], vec![0.0; p]);
    let options = MapOptions {
        max_iterations: max_iterations.max(1),
        ..MapOptions::DEFAULT
    };
    let mut state = MapState::new_checked(
        problem,
        prior,
        options,
        ws.reborrow(),
        theta,
        &mut grad,
        &mut trial,
    )
    .map_err(|e| core_error("map", e))?;
    let status = state.run(&mut ()).map_err(|e| core_error("map", e))?;
    Ok(Ascent {
        status,
        log_likelihood: state.log_likelihood(),
        iterations: state.iterations(),
        solves: state.solves(),
    })
}

fn gen_command(kind: &GenKind) -> Result<Value, CliError> {
    match kind {
        GenKind::Gridworld {
            width,
            height,
            slip,
            gamma,
            reward,
            goal,
            seed,
        } => {
            let world = gridworld::GridWorld::new_checked(*width, *height, *slip)
                .map_err(|e| CliError::input(format!("--width/--height/--slip: {e}")))?;
            let mut rng = Xoshiro256PlusPlus::seed_from_u64(*seed);
            let n = world.num_states();
            let reward = match reward {
                GenReward::None => None,
                GenReward::Random => Some(
                    (0..n)
                        .map(|_| active_irl_core::random::uniform01(&mut rng))
                        .collect::<Vec<f32>>(),
                ),
                GenReward::Goal => {
                    let cell = match goal.as_deref() {
                        Some([x, y]) => world.state(*x, *y).ok_or_else(|| {
                            CliError::input(format!("--goal: ({x},{y}) is outside the grid"))
                        })?,
                        Some(_) => return Err(CliError::input("--goal: give X,Y")),
                        None => active_irl_core::random::below(&mut rng, n as u32) as usize,
                    };
                    let mut r = vec![0.0; n];
                    world
                        .goal_reward(cell, &mut r)
                        .map_err(|e| core_error("--goal", e))?;
                    Some(r)
                }
            };
            let mut file = build_file(
                *gamma,
                &gridworld::GridWorld::ACTIONS,
                n,
                world.max_nonzeros(),
                |e, nx, p| world.build(e, nx, p),
            )?;
            file.reward = reward.map(RewardData::State);
            file.grid = Some(Grid {
                width: *width,
                height: *height,
            });
            file.state_names = Some(
                (0..n)
                    .map(|s| {
                        let (x, y) = world.coords(s).unwrap_or((0, 0));
                        format!("({x},{y})")
                    })
                    .collect(),
            );
            Ok(file.to_json_value())
        }
        GenKind::Quadratic { gamma } => {
            let line = gridworld::Line::paper();
            let n = line.num_states();
            let mut file = build_file(
                *gamma,
                &gridworld::Line::ACTIONS,
                n,
                line.max_nonzeros(),
                |e, nx, p| line.build(e, nx, p),
            )?;
            let mut xs = vec![0.0; n];
            line.positions(&mut xs)
                .map_err(|e| core_error("positions", e))?;
            let mut features = vec![0.0; n * 3];
            line.quadratic_features(&mut features)
                .map_err(|e| core_error("features", e))?;
            file.reward = Some(RewardData::State(
                xs.iter().map(|x| -(x - 0.15) * (x - 0.15)).collect(),
            ));
            file.features = Some(Features {
                num_params: 3,
                values: features,
            });
            file.state_names = Some(xs.iter().map(|x| format!("{x:.1}")).collect());
            Ok(file.to_json_value())
        }
        GenKind::Chain { states, gamma } => {
            let chain = gridworld::Chain::new_checked(*states)
                .map_err(|e| CliError::input(format!("--states: {e}")))?;
            let mut file = build_file(
                *gamma,
                &gridworld::Chain::ACTIONS,
                *states,
                chain.max_nonzeros(),
                |e, nx, p| chain.build(e, nx, p),
            )?;
            let mut r = vec![0.0; *states];
            r[*states - 1] = 1.0;
            file.reward = Some(RewardData::State(r));
            Ok(file.to_json_value())
        }
    }
}

/// Runs a core builder into fresh buffers and wraps the result as an MDP file.
fn build_file(
    gamma: f32,
    actions: &[&str],
    num_states: usize,
    max_nonzeros: usize,
    build: impl FnOnce(&mut [u32], &mut [u16], &mut [f32]) -> Result<usize, active_irl_core::Error>,
) -> Result<MdpFile, CliError> {
    if !(gamma.is_finite() && (0.0..1.0).contains(&gamma)) {
        return Err(CliError::input(format!(
            "--gamma: {gamma} is not in [0, 1)"
        )));
    }
    let mut run_end = vec![0u32; num_states * actions.len()];
    let mut next = vec![0u16; max_nonzeros];
    let mut prob = vec![0.0f32; max_nonzeros];
    let nnz = build(&mut run_end, &mut next, &mut prob).map_err(|e| core_error("build", e))?;
    next.truncate(nnz);
    prob.truncate(nnz);
    Ok(MdpFile {
        gamma,
        actions: actions.iter().map(|a| a.to_string()).collect(),
        num_states,
        run_end,
        next,
        prob,
        reward: None,
        features: None,
        grid: None,
        state_names: None,
    })
}
