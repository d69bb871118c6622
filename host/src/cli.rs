//! The `active-irl` command line: the clap parser over the subcommands of [`crate::commands`],
//! the dispatch to each command's `run`, and the process exit code.
//!
//! Every command validates its input completely before it prints anything: on bad input it
//! writes one message naming the file, field and index to stderr and exits with code 2; on
//! success it writes one result (human-readable, or one JSON object with `--json`) to stdout.

use clap::{Parser, Subcommand};

use crate::commands::{active, experiment, generate, loglik, map, posterior, query, solve};
use crate::errors::{CliError, EXIT_BAD_INPUT};
use crate::io::{DEFAULT_MAX_INPUT_BYTES, set_max_input_bytes};
use crate::output;

/// Active inverse reinforcement learning (Lopes, Melo, Montesano 2009).
#[derive(Parser, Debug)]
#[command(name = "active-irl", version, about)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
    /// The largest input file read (MDP, demonstration, answer file), in bytes, or with a
    /// suffix K, M or G (powers of 1024); a larger one is refused.
    #[arg(long, global = true, value_parser = parse_size, default_value_t = DEFAULT_MAX_INPUT_BYTES)]
    pub max_input_bytes: u64,
}

/// A byte count: digits, optionally followed by `K`, `M` or `G` (powers of 1024).
fn parse_size(text: &str) -> Result<u64, String> {
    let (digits, shift) = match text.char_indices().last() {
        Some((at, 'k' | 'K')) => (&text[..at], 10),
        Some((at, 'm' | 'M')) => (&text[..at], 20),
        Some((at, 'g' | 'G')) => (&text[..at], 30),
        _ => (text, 0),
    };
    let n: u64 = digits
        .parse()
        .map_err(|_| format!("{text:?} is not a byte count (digits, optionally K, M or G)"))?;
    n.checked_mul(1 << shift)
        .filter(|&n| n > 0)
        .ok_or_else(|| format!("{text} is not between 1 byte and 2^64 - 1 bytes"))
}

/// The subcommands.
#[derive(Subcommand, Debug)]
pub enum Command {
    /// Solve an MDP: optimal values, Q*, greedy policy.
    Solve(solve::Args),
    /// Log-likelihood of a demonstration and its gradient.
    Loglik(loglik::Args),
    /// The MAP reward by projected gradient ascent on a box prior.
    Map(map::Args),
    /// The posterior of the reward (MCMC or the local sampler around the MAP): mean reward,
    /// mean policy and its variance, the entropy criterion and the query.
    Posterior(posterior::Args),
    /// The states to ask the expert next: the largest entropy criterion of the posterior.
    Query(query::Args),
    /// The active-learning loop: estimate the posterior, ask the most uncertain states,
    /// repeat (Algorithms 1 and 2).
    Active(active::Args),
    /// Reproduce one of the paper's experiments: CSV, summary.json and an SVG figure in
    /// `--out`, and a summary beside the paper's numbers.
    Experiment(experiment::Args),
    /// Write a generated MDP file to stdout, or a demonstration of a target's expert
    /// (`gen demo`).
    Gen(generate::Args),
}

/// Parses the arguments, runs the command and returns the process exit code.
pub fn main_with_args(args: impl IntoIterator<Item = std::ffi::OsString>) -> i32 {
    let cli = match Cli::try_parse_from(args) {
        Ok(cli) => cli,
        Err(e) => {
            let code = if e.use_stderr() { EXIT_BAD_INPUT } else { 0 };
            // clap's own help and errors; a closed pipe or a full disk is not worth a panic.
            let _ = e.print();
            return code;
        }
    };
    set_max_input_bytes(cli.max_input_bytes);
    match run(&cli.command).and_then(|out| output::stdout(&out)) {
        Ok(()) => 0,
        Err(e) if e.is_quiet() => e.code,
        Err(e) => {
            // Nowhere is left to report a failure of stderr itself.
            let _ = output::stderr(&format!("active-irl: {e}\n"));
            e.code
        }
    }
}

/// Runs one command and returns everything it prints on stdout.
pub fn run(command: &Command) -> Result<String, CliError> {
    match command {
        Command::Solve(args) => solve::run(args),
        Command::Loglik(args) => loglik::run(args),
        Command::Map(args) => map::run(args),
        Command::Posterior(args) => posterior::run(args),
        Command::Query(args) => query::run(args),
        Command::Active(args) => active::run(args),
        Command::Experiment(args) => experiment::run(args),
        Command::Gen(args) => generate::run(args),
    }
}
