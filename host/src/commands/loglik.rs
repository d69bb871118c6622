//! `loglik`: the log-likelihood of a demonstration and its gradient, for the MDP's own reward
//! or for `features . theta`.

use std::path::PathBuf;

use active_irl_core::Pair;

use serde_json::json;

use crate::errors::CliError;
use crate::evaluation::{RewardSource, evaluate};
use crate::flags::{check_eta, check_tolerance};
use crate::io::{self, MdpFile};
use crate::rendering::{json_line, rows};

/// Flags of `loglik`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The MDP file.
    pub mdp: PathBuf,
    /// The demonstration file (JSON or CSV).
    pub demo: PathBuf,
    /// The expert's confidence `eta >= 0`.
    #[arg(value_parser = crate::flags::f32_flag, long, default_value_t = 5.0)]
    pub eta: f32,
    /// Reward parameters for the MDP's features.
    #[arg(value_parser = crate::flags::f32_flag, long, value_delimiter = ',', allow_hyphen_values = true)]
    pub theta: Option<Vec<f32>>,
    /// Value-iteration tolerance.
    #[arg(value_parser = crate::flags::f32_flag, long, default_value_t = 1e-5)]
    pub tolerance: f32,
    /// The input-size limit.
    #[command(flatten)]
    pub input: crate::flags::InputLimit,
    /// The threads of the solve past 65,535 states.
    #[command(flatten)]
    pub threads: crate::flags::SolveThreads,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// Runs `loglik` and returns what it prints on stdout.
pub fn run(args: &Args) -> Result<String, CliError> {
    let file = io::read_mdp(&args.mdp)?;
    let pairs = io::read_demo(&args.demo, &file)?;
    run_on(&file, &pairs, args)
}

/// Runs `loglik` on `file` and `pairs` (read from `args.mdp` and `args.demo`) and returns
/// what it prints on stdout.
pub fn run_on(file: &MdpFile, pairs: &[Pair], args: &Args) -> Result<String, CliError> {
    let eta = args.eta;
    check_eta(eta)?;
    let options = check_tolerance(args.tolerance)?;
    let threads = args.threads.get()?;
    let source = RewardSource::new(file, &args.mdp.display().to_string(), args.theta.as_deref())?;
    let s = evaluate(file, &source, (pairs, eta), options, true, threads)?;
    let a = file.num_actions();
    let grad_state: Vec<f32> = s
        .grad_state_action
        .chunks(a)
        .map(|r| r.iter().sum())
        .collect();
    if args.json {
        let mut v = json!({
            "loglik": s.loglik,
            "grad_state": grad_state,
            "grad_state_action": rows(&s.grad_state_action, a),
        });
        if source.is_linear() {
            v["grad_theta"] = json!(s.grad_theta);
        }
        return Ok(json_line(&v));
    }
    let mut out = format!(
        "log-likelihood {:.6} of {} pairs (eta {eta})\n",
        s.loglik,
        pairs.len()
    );
    if source.is_linear() {
        out.push_str(&format!("dLogLik/dtheta {:?}\n", s.grad_theta));
    }
    out.push_str("state    dLogLik/dr(x)\n");
    for (x, g) in grad_state.iter().enumerate() {
        out.push_str(&format!("{:<8} {g:>12.6}\n", file.state_name(x)));
    }
    Ok(out)
}
