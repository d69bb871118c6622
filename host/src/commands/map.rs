//! `map`: the MAP reward by projected gradient ascent on the prior (`--prior`, the uniform box
//! by default), for the tabular, linear or quadratic model.

use std::path::PathBuf;

use serde_json::json;

use crate::errors::CliError;
use crate::io;
use crate::map_estimate::{MapSettings, map_estimate};
use crate::model::ModelChoice;
use crate::priors::PriorArgs;
use crate::rendering::{grid_picture, json_line, rows, value_policy_table};

/// Flags of `map`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The MDP file.
    pub mdp: PathBuf,
    /// The demonstration file.
    pub demo: PathBuf,
    /// The expert's confidence `eta >= 0`.
    #[arg(value_parser = crate::flags::f32_flag, long, default_value_t = 5.0)]
    pub eta: f32,
    /// The box: `LO,HI` for every parameter, or `LO1,HI1,LO2,HI2,...` per parameter.
    #[arg(
        value_parser = crate::flags::f32_flag,
        long,
        value_delimiter = ',',
        allow_hyphen_values = true,
        default_value = "0,1"
    )]
    pub bounds: Vec<f32>,
    /// The reward model.
    #[arg(long, value_enum, default_value_t = ModelChoice::Tabular)]
    pub model: ModelChoice,
    /// The prior.
    #[command(flatten)]
    pub prior: PriorArgs,
    /// Seed of the start's jitter around the box centre.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// The largest number of accepted gradient steps.
    #[arg(long, default_value_t = 200)]
    pub max_iterations: u32,
    /// Value-iteration tolerance.
    #[arg(value_parser = crate::flags::f32_flag, long, default_value_t = 1e-5)]
    pub tolerance: f32,
    /// The threads of the solves past 65,535 states.
    #[command(flatten)]
    pub threads: crate::flags::SolveThreads,
    /// The input-size limit.
    #[command(flatten)]
    pub input: crate::flags::InputLimit,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// Runs `map` and returns what it prints on stdout.
pub fn run(args: &Args) -> Result<String, CliError> {
    let file = io::read_mdp(&args.mdp)?;
    let pairs = io::read_demo(&args.demo, &file)?;
    let (s, a) = (file.num_states(), file.num_actions());
    let settings = MapSettings {
        eta: args.eta,
        bounds: args.bounds.clone(),
        model: args.model,
        prior: args.prior.spec()?,
        seed: args.seed,
        max_iterations: args.max_iterations,
        tolerance: args.tolerance,
        threads: args.threads.get()?,
    };
    let result = map_estimate(&file, &pairs, &settings)?;
    let reward_json = if result.reward.len() == s {
        json!(result.reward)
    } else {
        json!(rows(&result.reward, a))
    };
    if args.json {
        return Ok(json_line(&json!({
            "reward": reward_json,
            "theta": result.theta,
            "loglik": result.log_likelihood,
            "iterations": result.iterations,
            "status": result.status,
        })));
    }
    let mut out = format!(
        "MAP after {} steps ({}), log-likelihood {:.6}, {} MDP solves\n",
        result.iterations, result.status, result.log_likelihood, result.solves
    );
    if result.theta.len() <= 8 {
        out.push_str(&format!("theta {:?}\n", result.theta));
    }
    if let Some(grid) = file.grid() {
        out.push_str(&grid_picture(&file, grid, &result.policy, &[]));
    }
    // The reward of each state (of its greedy action, for a state-action reward).
    let reward: Vec<f32> = (0..s)
        .map(|x| {
            if result.reward.len() == s {
                result.reward[x]
            } else {
                result.reward[x * a + result.policy[x] as usize]
            }
        })
        .collect();
    out.push_str(&value_policy_table(
        &file,
        "state      reward  policy\n",
        &reward,
        &result.policy,
    ));
    Ok(out)
}
