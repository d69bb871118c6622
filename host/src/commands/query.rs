//! `query`: the states to ask the expert next, those of largest entropy criterion under the
//! posterior.

use std::path::PathBuf;

use rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;
use serde_json::json;

use crate::errors::CliError;
use crate::io;
use crate::posterior_step::{PosteriorArgs, estimate_posterior};
use crate::rendering::{json_line, posterior_header, posterior_table};
use crate::setup::count_flag;

/// Flags of `query`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The MDP file.
    pub mdp: PathBuf,
    /// The demonstration file.
    pub demo: PathBuf,
    /// How many distinct states to ask.
    #[arg(long, allow_hyphen_values = true)]
    pub count: i64,
    /// The sampler's settings.
    #[command(flatten)]
    pub sampler: PosteriorArgs,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// Runs `query`: the `--count` distinct states with the largest `Hbar`.
pub fn run(args: &Args) -> Result<String, CliError> {
    let file = io::read_mdp(&args.mdp)?;
    let pairs = io::read_demo(&args.demo, &file)?;
    let count = count_flag("--count", args.count, 1, file.num_states() as i64)? as usize;
    let settings = args.sampler.settings()?;
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(args.sampler.seed);
    let result = estimate_posterior(&file, &pairs, &settings, &mut rng, None)?;
    let states = result.top_states(count);
    if args.json {
        return Ok(json_line(&json!({
            "states": states,
            "entropy": result.entropy,
        })));
    }
    let mut out = posterior_header(&result);
    let names: Vec<String> = states.iter().map(|&x| file.state_name(x)).collect();
    out.push_str(&format!("queries: {}\n", names.join(", ")));
    out.push_str(&posterior_table(&file, &result));
    Ok(out)
}
