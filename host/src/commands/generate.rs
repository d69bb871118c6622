//! `gen`: writes a generated MDP file (a grid-world, the paper's quadratic line, a chain,
//! made by [`crate::generators`]) to stdout, or a demonstration of a target's expert (`gen
//! demo`, in [`demo`]).

pub mod demo;

use clap::Subcommand;

use crate::errors::CliError;
pub use crate::generators::GenReward;
use crate::generators::{GridShape, chain_parts, gridworld_parts, quadratic_parts};
use crate::io::{MdpFile, MdpParts};

/// Flags of `gen`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Which MDP, or `demo`.
    #[command(subcommand)]
    pub kind: GenKind,
}

/// The generated MDPs, and the demonstration.
#[derive(Subcommand, Debug)]
pub enum GenKind {
    /// A demonstration of the target's expert (its reward's optimal or Boltzmann policy),
    /// as CSV or JSON: pairs at drawn states, or trajectories through the transitions.
    Demo(demo::DemoArgs),
    /// A grid-world with N/S/E/W moves that slip.
    Gridworld {
        /// Columns.
        #[arg(long)]
        width: usize,
        /// Rows.
        #[arg(long)]
        height: usize,
        /// Slip probability: the intended move with `1 - slip`, else one of the others.
        #[arg(long, default_value_t = 0.1, value_parser = crate::flags::f32_flag)]
        slip: f32,
        /// Discount.
        #[arg(long, default_value_t = 0.95, value_parser = crate::flags::f32_flag)]
        gamma: f32,
        /// The reward to write.
        #[arg(long, value_enum, default_value_t = GenReward::None)]
        reward: GenReward,
        /// The goal cell `X,Y` (a random one when absent).
        #[arg(long, value_delimiter = ',')]
        goal: Option<Vec<usize>>,
        /// Seed of the random, smooth or goal reward, or of the typed grid's layout.
        #[arg(long, default_value_t = 0)]
        seed: u64,
    },
    /// The paper's section 4.1 line: 21 states in [-1, 1], features `[x^2, x, 1]`,
    /// reward `-(x - 0.15)^2`.
    Quadratic {
        /// Discount.
        #[arg(long, default_value_t = 0.9, value_parser = crate::flags::f32_flag)]
        gamma: f32,
    },
    /// A deterministic chain with moves L/R and reward 1 at its right end.
    Chain {
        /// Number of states.
        #[arg(long)]
        states: usize,
        /// Discount.
        #[arg(long, default_value_t = 0.9, value_parser = crate::flags::f32_flag)]
        gamma: f32,
    },
}

/// Runs `gen` and returns the MDP file (or the demonstration) it prints on stdout.
pub fn run(args: &Args) -> Result<String, CliError> {
    match &args.kind {
        GenKind::Demo(demo) => demo::run(demo),
        kind => generate(kind),
    }
}

fn generate(kind: &GenKind) -> Result<String, CliError> {
    let parts = match kind {
        GenKind::Gridworld {
            width,
            height,
            slip,
            gamma,
            reward,
            goal,
            seed,
        } => gridworld_parts(
            GridShape {
                width: *width,
                height: *height,
                slip: *slip,
                gamma: *gamma,
            },
            *reward,
            goal.as_deref(),
            *seed,
        )?,
        GenKind::Quadratic { gamma } => quadratic_parts(*gamma)?,
        GenKind::Chain { states, gamma } => chain_parts(*states, *gamma)?,
        GenKind::Demo(_) => return Err(CliError::failure("gen demo writes no MDP")),
    };
    checked_json(parts)
}

/// The generated file, checked like any MDP file, as a line of JSON.
fn checked_json(parts: MdpParts) -> Result<String, CliError> {
    let file = MdpFile::from_parts("the generated MDP", parts)?;
    Ok(file.to_json_line())
}
