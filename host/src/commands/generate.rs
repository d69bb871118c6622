//! `gen`: writes a generated MDP file (a grid-world, the paper's quadratic line, a chain) to
//! stdout.

use active_irl_core::mdp::MAX_STATES;
use active_irl_core::worlds::{self, World};
use clap::{Subcommand, ValueEnum};
use rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;
use serde_json::Value;

use crate::errors::{CliError, Context};
use crate::io::{Features, Grid, MdpFile, MdpParts, RewardData};
use crate::rendering::json_line;
use crate::rewards::{smooth_reward, uniform_reward};

/// Flags of `gen`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Which MDP.
    #[command(subcommand)]
    pub kind: GenKind,
}

/// The generated MDPs.
#[derive(Subcommand, Debug)]
pub enum GenKind {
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
        /// Seed of the random, smooth or goal reward.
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

/// The rewards of `gen gridworld`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum GenReward {
    /// No reward field.
    None,
    /// Uniform in `[0, 1)` per state (the paper's general reward box).
    Random,
    /// 1 at the goal cell, 0 elsewhere.
    Goal,
    /// A sum of 2 to 3 Gaussian bumps (standard deviation 1.5 to 3 cells, amplitudes
    /// uniform in +-[0.3, 1], the first positive), rescaled to `[0, 1]`.
    Smooth,
}

/// Runs `gen` and returns the MDP file it prints on stdout.
pub fn run(args: &Args) -> Result<String, CliError> {
    generate(&args.kind).map(|v| json_line(&v))
}

fn generate(kind: &GenKind) -> Result<Value, CliError> {
    match kind {
        GenKind::Gridworld {
            width,
            height,
            slip,
            gamma,
            reward,
            goal,
            seed,
        } => gridworld(
            *width,
            *height,
            *slip,
            *gamma,
            *reward,
            goal.as_deref(),
            *seed,
        ),
        GenKind::Quadratic { gamma } => quadratic(*gamma),
        GenKind::Chain { states, gamma } => chain(*states, *gamma),
    }
}

/// `gen gridworld`.
fn gridworld(
    width: usize,
    height: usize,
    slip: f32,
    gamma: f32,
    reward: GenReward,
    goal: Option<&[usize]>,
    seed: u64,
) -> Result<Value, CliError> {
    check_grid_flags(width, height, slip)?;
    if goal.is_some() && reward != GenReward::Goal {
        return Err(CliError::input(
            "--goal: only used with --reward goal; add --reward goal, or drop --goal",
        ));
    }
    let world =
        worlds::GridWorld::new_checked(width, height, slip).context("--width/--height/--slip")?;
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let n = world.num_states();
    let reward = grid_reward(&world, (width, height), reward, goal, &mut rng)?;
    let mut parts = build_parts(
        gamma,
        &worlds::GridWorld::ACTIONS,
        n,
        world.max_nonzeros(),
        |e, nx, p| world.build(e, nx, p),
    )?;
    parts.reward = reward.map(RewardData::State);
    parts.grid = Some(Grid { width, height });
    parts.state_names = Some(
        (0..n)
            .map(|s| {
                let (x, y) = world.coords(s).unwrap_or((0, 0));
                format!("({x},{y})")
            })
            .collect(),
    );
    checked_json(parts)
}

/// The reward of `gen gridworld --reward`.
fn grid_reward(
    world: &worlds::GridWorld,
    (width, height): (usize, usize),
    reward: GenReward,
    goal: Option<&[usize]>,
    rng: &mut Xoshiro256PlusPlus,
) -> Result<Option<Vec<f32>>, CliError> {
    let n = world.num_states();
    Ok(match reward {
        GenReward::None => None,
        GenReward::Random => Some(uniform_reward(n, rng)),
        GenReward::Smooth => Some(smooth_reward(width, height, rng)),
        GenReward::Goal => {
            let cell = match goal {
                Some([x, y]) => world.state(*x, *y).ok_or_else(|| {
                    CliError::input(format!("--goal: ({x},{y}) is outside the grid"))
                })?,
                Some(_) => return Err(CliError::input("--goal: give X,Y")),
                None => active_irl_core::random::below(rng, n as u32) as usize,
            };
            let mut r = vec![0.0; n];
            world.goal_reward(cell, &mut r).context("--goal")?;
            Some(r)
        }
    })
}

/// `gen quadratic`: the paper's line.
fn quadratic(gamma: f32) -> Result<Value, CliError> {
    let line = worlds::Line::paper();
    let n = line.num_states();
    let mut parts = build_parts(
        gamma,
        &worlds::Line::ACTIONS,
        n,
        line.max_nonzeros(),
        |e, nx, p| line.build(e, nx, p),
    )?;
    let mut xs = vec![0.0; n];
    line.positions(&mut xs).context("positions")?;
    let mut features = vec![0.0; n * 3];
    line.quadratic_features(&mut features).context("features")?;
    parts.reward = Some(RewardData::State(
        xs.iter().map(|x| -(x - 0.15) * (x - 0.15)).collect(),
    ));
    parts.features = Some(Features {
        num_params: 3,
        values: features,
    });
    parts.state_names = Some(xs.iter().map(|x| format!("{x:.1}")).collect());
    checked_json(parts)
}

/// `gen chain`.
fn chain(states: usize, gamma: f32) -> Result<Value, CliError> {
    let chain = worlds::Chain::new_checked(states).map_err(|_| {
        CliError::input(format!(
            "--states: {states} is outside 2..={MAX_STATES}; give a chain of 2 to {MAX_STATES} states"
        ))
    })?;
    let mut parts = build_parts(
        gamma,
        &worlds::Chain::ACTIONS,
        states,
        chain.max_nonzeros(),
        |e, nx, p| chain.build(e, nx, p),
    )?;
    let mut r = vec![0.0; states];
    r[states - 1] = 1.0;
    parts.reward = Some(RewardData::State(r));
    checked_json(parts)
}

/// `--width`, `--height` and `--slip` of `gen gridworld`, each checked on its own.
fn check_grid_flags(width: usize, height: usize, slip: f32) -> Result<(), CliError> {
    for (flag, side) in [("--width", width), ("--height", height)] {
        if !(1..=MAX_STATES).contains(&side) {
            return Err(CliError::input(format!(
                "{flag}: {side} is outside 1..={MAX_STATES}"
            )));
        }
    }
    if width * height > MAX_STATES {
        return Err(CliError::input(format!(
            "--width x --height: {width} x {height} = {} cells, more than the {MAX_STATES} states an MDP may have; make the grid smaller",
            width * height
        )));
    }
    if !(0.0..=1.0).contains(&slip) {
        return Err(CliError::input(format!(
            "--slip: {slip} is not a probability; give a number from 0 to 1"
        )));
    }
    Ok(())
}

/// The generated file, checked like any MDP file, as JSON.
fn checked_json(parts: MdpParts) -> Result<Value, CliError> {
    let file = MdpFile::from_parts("the generated MDP", parts)?;
    Ok(file.to_json_value())
}

/// Runs a core builder into fresh buffers: the parts of an MDP file, without reward.
fn build_parts(
    gamma: f32,
    actions: &[&str],
    num_states: usize,
    max_nonzeros: usize,
    build: impl FnOnce(&mut [u32], &mut [u16], &mut [f32]) -> Result<usize, active_irl_core::Error>,
) -> Result<MdpParts, CliError> {
    if !(gamma.is_finite() && (0.0..1.0).contains(&gamma)) {
        return Err(CliError::input(format!(
            "--gamma: {gamma} is not in [0, 1)"
        )));
    }
    let mut run_end = vec![0u32; num_states * actions.len()];
    let mut next = vec![0u16; max_nonzeros];
    let mut prob = vec![0.0f32; max_nonzeros];
    let nnz = build(&mut run_end, &mut next, &mut prob).context("build")?;
    next.truncate(nnz);
    prob.truncate(nnz);
    Ok(MdpParts::new(
        gamma,
        actions.iter().map(|a| a.to_string()).collect(),
        num_states,
        (run_end, next, prob),
    ))
}
