//! The `active-irl` command line: the clap parser over the subcommands of [`crate::commands`],
//! the dispatch to each command's `run`, and the process exit code.
//!
//! Every command validates its input completely before it prints anything: on bad input it
//! writes one message naming the file, field and index to stderr and exits with code 2; on
//! success it writes one result (human-readable, or one JSON object with `--json`) to stdout.

use clap::{CommandFactory, FromArgMatches, Parser, Subcommand};

use crate::commands::{active, experiment, generate, loglik, map, posterior, query, solve};
use crate::errors::{CliError, EXIT_BAD_INPUT};
use crate::flags::InputLimit;
use crate::io::set_max_input_bytes;
use crate::output;

/// Active inverse reinforcement learning (Lopes, Melo, Montesano 2009).
#[derive(Parser, Debug)]
#[command(name = "active-irl", version, about)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The parser of [`Cli`], with every flag's value allowed to be a negative number
/// (`--gamma -0.5`), so that such a value reaches the command's own range check.
pub fn command() -> clap::Command {
    negative_numbers(Cli::command())
}

fn negative_numbers(command: clap::Command) -> clap::Command {
    command
        .mut_args(|arg| {
            if arg.get_action().takes_values() {
                arg.allow_negative_numbers(true)
            } else {
                arg
            }
        })
        .mut_subcommands(negative_numbers)
}

/// The subcommands.
#[derive(Subcommand, Debug)]
pub enum Command {
    /// Solve an MDP: optimal values, Q*, greedy policy.
    Solve(solve::Args),
    /// Log-likelihood of a demonstration and its gradient.
    Loglik(loglik::Args),
    /// The MAP reward by projected gradient ascent on the prior (`--prior`).
    Map(map::Args),
    /// The posterior of the reward (`--algorithm 1`: PolicyWalk MCMC; `2`: the local sampler
    /// around the MAP): mean reward, mean policy and its variance, the entropy criterion and
    /// the query.
    Posterior(posterior::Args),
    /// The states to ask the expert next: the largest scores of a query criterion
    /// (`--strategy`) of the posterior.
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
    let parsed = command()
        .try_get_matches_from(args)
        .and_then(|matches| Cli::from_arg_matches(&matches));
    let cli = match parsed {
        Ok(cli) => cli,
        Err(e) => {
            let code = if e.use_stderr() { EXIT_BAD_INPUT } else { 0 };
            // clap's own help and errors; a closed pipe or a full disk is not worth a panic.
            let _ = e.print();
            return code;
        }
    };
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

/// The input-size limit of a command that reads files (the default for one that reads none).
fn input_limit(command: &Command) -> InputLimit {
    use crate::experiments::ExperimentKind;
    match command {
        Command::Solve(args) => args.input,
        Command::Loglik(args) => args.input,
        Command::Map(args) => args.input,
        Command::Posterior(args) => args.input,
        Command::Query(args) => args.input,
        Command::Active(args) => args.input,
        Command::Experiment(args) => match &args.kind {
            ExperimentKind::Merge(merge) => merge.input,
            ExperimentKind::Compare(compare) => compare.input,
            _ => InputLimit::default(),
        },
        Command::Gen(args) => match &args.kind {
            generate::GenKind::Demo(demo) => demo.input,
            _ => InputLimit::default(),
        },
    }
}

/// Runs one command (its input-size limit set first) and returns everything it prints on
/// stdout.
pub fn run(command: &Command) -> Result<String, CliError> {
    set_max_input_bytes(input_limit(command).max_input_bytes);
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
