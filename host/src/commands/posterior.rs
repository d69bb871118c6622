//! `posterior`: the posterior of the reward (MCMC or the local sampler around the MAP) with
//! its mean reward, mean policy and variance, the entropy criterion and the query.

use std::path::PathBuf;

use serde_json::json;

use crate::errors::CliError;
use crate::estimation::PosteriorArgs;
use crate::io;
use crate::learner::estimate_posterior;
use crate::rendering::{json_line, mean_reward_json, posterior_header, posterior_table, rows};

/// Flags of `posterior`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The MDP file.
    pub mdp: PathBuf,
    /// The demonstration file.
    pub demo: PathBuf,
    /// The sampler's settings.
    #[command(flatten)]
    pub sampler: PosteriorArgs,
    /// The input-size limit.
    #[command(flatten)]
    pub input: crate::flags::InputLimit,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// Runs `posterior`: one JSON object with `--json`, else a summary and a table.
pub fn run(args: &Args) -> Result<String, CliError> {
    let file = io::read_mdp(&args.mdp)?;
    let pairs = io::read_demo(&args.demo, &file)?;
    let settings = args.sampler.settings()?;
    let result = estimate_posterior(&file, &pairs, &settings, args.sampler.seed)?;
    let a = result.num_actions;
    if args.json {
        let mut v = json!({
            "mean_reward": mean_reward_json(&result),
            "mean_policy": rows(&result.mean_policy, a),
            "policy_variance": rows(&result.policy_variance, a),
            "entropy": result.entropy,
            "query": result.query,
            "solves": result.solves,
        });
        if let Some(acc) = result.acceptance {
            v["acceptance"] = json!(acc);
        }
        if let Some(theta) = &result.map_theta {
            v["map_theta"] = json!(theta);
        }
        return Ok(json_line(&v));
    }
    let mut out = posterior_header(&result);
    out.push_str(&format!(
        "query: state {} (Hbar {:.4})\n",
        file.state_label(result.query),
        result.entropy[result.query]
    ));
    out.push_str(&posterior_table(&file, &result));
    Ok(out)
}
