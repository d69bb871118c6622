//! The paper's experiments, one command each (`active-irl experiment NAME`): each runs at the
//! paper's settings by default, writes its CSV files, `summary.json` and an SVG figure into
//! `--out`, and prints a short summary that puts our numbers beside the paper's.
//!
//! Every random choice comes from a seeded generator; trials that run in parallel each have
//! their own seed ([`common::trial_seed`]), so the results do not depend on the number of threads.

pub mod common;
pub mod compare;
pub mod cost;
pub mod gridworld;
pub mod puddle;
pub mod quadratic;

use clap::{Args, Subcommand};

use crate::errors::CliError;

/// Flags of `experiment`.
#[derive(Args, Debug, Clone)]
pub struct ExperimentArgs {
    /// Which experiment.
    #[command(subcommand)]
    pub kind: ExperimentKind,
}

/// The experiments.
#[derive(Subcommand, Debug, Clone)]
pub enum ExperimentKind {
    /// Section 4.1: the 1-D quadratic reward, Algorithm 1 with an optimal expert (Figure 3).
    Quadratic(quadratic::QuadraticArgs),
    /// Section 4.3: random grid-worlds, Algorithm 2 against random queries (Figure 6).
    Gridworld(gridworld::GridworldArgs),
    /// Section 4.3: the cost of one Algorithm 1 posterior against one Algorithm 2 iteration.
    Cost(cost::CostArgs),
    /// Section 4.2: the puddle world, fitted Q-iteration and Algorithm 1 (Figure 5).
    Puddle(puddle::PuddleArgs),
    /// Beyond the paper: every query criterion on the same trials (same target, initial
    /// demonstration and learner per trial), with a choice of prior; `--shard K/N` runs a
    /// part of the trials.
    Compare(compare::CompareArgs),
    /// Joins the shards of `experiment compare --shard K/N` into the output of one run.
    Merge(compare::MergeArgs),
}

/// Runs one experiment and returns what it prints on stdout.
pub fn run(args: &ExperimentArgs) -> Result<String, CliError> {
    match &args.kind {
        ExperimentKind::Quadratic(a) => quadratic::run(a),
        ExperimentKind::Gridworld(a) => gridworld::run(a),
        ExperimentKind::Cost(a) => cost::run(a),
        ExperimentKind::Puddle(a) => puddle::run(a),
        ExperimentKind::Compare(a) => compare::run(a),
        ExperimentKind::Merge(a) => compare::merge(a),
    }
}
