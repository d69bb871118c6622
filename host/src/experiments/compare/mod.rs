//! Beyond the paper: every query criterion on the same trials (`experiment compare`), and the
//! join of a sharded run (`experiment merge`).
//!
//! Each trial draws a target reward on a `--size` grid (`smooth`: 2-3 Gaussian bumps rescaled
//! to `[0, 1]`; `general`: uniform per state, the paper's; `goal`: one goal cell), an initial
//! demonstration of `--initial` distinct random states answered by the expert, a learner seed
//! and an expert seed. Every criterion runs on that trial from the same target, the same
//! initial demonstration, the same start `theta` and the same generator seeds; only the
//! queries differ. The learner is [`crate::learner::Learner`] over the grid's MDP file, with
//! the tabular state model on `[0, 1]^S`, the chosen prior (`--prior box|gmrf|gaussian`), the projected MAP (warm-started
//! across iterations) and `N` points of the local sampler (`--proposal`, `--spread` per
//! coordinate). The expert is the Boltzmann policy of the target's `Q*` at `--expert-eta`
//! (default `--eta`, 50) drawing from the trial's expert seed, or the target's greedy policy
//! with `--expert greedy`.
//!
//! With `--mdp FILE` the world is that MDP file and every trial has its one target
//! (`--target-reward`: another file's reward; `--target-theta`: `features . theta`); the
//! trials differ by their seeds. The GMRF prior links the file's grid neighbours, or the
//! states its transitions link.
//!
//! At every demonstration size the learner's policy (the MAP reward's greedy policy) is
//! scored by the policy error (FORMATS.md) and the expected value difference under the true
//! reward ([`crate::metrics`]). The outputs: `curve.csv`
//! (`criterion,demo_size,mean_error,std_error,mean_evd,trials`), `trials.csv` (every trial's
//! numbers), `summary.json` (the pairs each criterion needs to reach each `--thresholds`
//! error, against random with paired-bootstrap intervals), `compare.svg` (one curve per
//! criterion, error and EVD).
//!
//! `--shard K/N` runs the trials `t` with `t mod N = K` and writes only
//! `shard-K-of-N.json`; `experiment merge` joins the shards into exactly the files of one
//! run (the trials are independent and each has its own seeds, so where a trial runs does not

mod args;
mod report;
mod settings;
mod shards;
mod statistics;
mod trials;
mod world;

use std::time::Instant;

pub use args::{
    CompareArgs, CompareTrials, DEFAULT_SPREAD, ExpertChoice, MergeArgs, Shard, TargetReward,
    WorldChoice,
};
pub use shards::merge;

use super::common::{create_out, seconds};
use crate::errors::CliError;
use settings::Settings;

/// Runs `experiment compare`.
pub fn run(args: &CompareArgs) -> Result<String, CliError> {
    let start = Instant::now();
    let (st, world) = Settings::resolve(args)?;
    let out = args.out.clone().unwrap_or_else(|| st.default_out());
    let trials: Vec<u64> = (0..st.trials as u64)
        .filter(|t| {
            args.shard
                .is_none_or(|sh| *t as usize % sh.count == sh.index)
        })
        .collect();
    // Checks the world and the prior before any trial runs.
    world.mdp()?;
    world.prior_storage(&st.prior)?;
    create_out(&out)?;
    let records = trials::run_trials(&st, &world, &trials)?;
    let wall = seconds(start);
    match args.shard {
        Some(shard) => shards::write_shard(st, shard, records, wall, &out),
        None => {
            let mut text = report::finish(&st, &records, &out)?;
            text.push_str(&format!("wall time {wall:.2} s\n"));
            Ok(text)
        }
    }
}
