//! `solve`: the optimal values, `Q*` and the greedy policy of an MDP for its own reward or
//! for `features . theta`.

use std::path::PathBuf;

use serde_json::json;

use crate::errors::CliError;
use crate::evaluation::{RewardSource, evaluate};
use crate::io::{self, MdpFile};
use crate::rendering::{grid_picture, json_line, rows, value_policy_table};
use crate::setup::check_tolerance;

/// Flags of `solve`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The MDP file (`active-irl/mdp-v1`).
    pub mdp: PathBuf,
    /// Reward parameters for the MDP's features: `r = features . theta`.
    #[arg(value_parser = crate::setup::f32_flag, long, value_delimiter = ',', allow_hyphen_values = true)]
    pub theta: Option<Vec<f32>>,
    /// Value-iteration tolerance `eps` (distance to V* in the max norm, times two).
    #[arg(value_parser = crate::setup::f32_flag, long, default_value_t = 1e-5)]
    pub tolerance: f32,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// Runs `solve` and returns what it prints on stdout.
pub fn run(args: &Args) -> Result<String, CliError> {
    let file = io::read_mdp(&args.mdp)?;
    run_on(&file, args)
}

/// Runs `solve` on `file` (read from `args.mdp`) and returns what it prints on stdout.
pub fn run_on(file: &MdpFile, args: &Args) -> Result<String, CliError> {
    let options = check_tolerance(args.tolerance)?;
    let source = RewardSource::new(file, &args.mdp.display().to_string(), args.theta.as_deref())?;
    let s = evaluate(file, &source, &[], 0.0, options, false)?;
    let a = file.num_actions();
    if args.json {
        return Ok(json_line(&json!({
            "values": s.values,
            "q": rows(&s.q, a),
            "policy": s.policy,
            "iterations": s.iterations,
            "status": s.status,
            "error_bound": s.error_bound,
        })));
    }
    let mut out = format!(
        "solved in {} sweeps ({}, |V - V*| <= {:.3e})\n",
        s.iterations, s.status, s.error_bound
    );
    if let Some(grid) = file.grid() {
        out.push_str(&grid_picture(file, grid, &s.policy, &s.values));
    }
    out.push_str(&value_policy_table(
        file,
        "state        V*  policy\n",
        &s.values,
        &s.policy,
    ));
    Ok(out)
}
