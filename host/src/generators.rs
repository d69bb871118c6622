//! The generated MDPs of `gen` (and of the Python module's `Mdp.gridworld`): a grid world
//! with its reward, the paper's quadratic line, a chain; each as the parts of an MDP file,
//! with the flags' checks and messages.

use active_irl_core::mdp::MAX_STATES;
use active_irl_core::worlds::MAX_WORLD_STATES;
use active_irl_core::worlds::{self, World};
use clap::ValueEnum;
use rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

use crate::errors::{CliError, Context};
use crate::io::{Features, Grid, MdpParts, RewardData};
use crate::rewards::{smooth_reward, uniform_reward};
use crate::typed_grid::{DEFAULT_TYPE_REWARDS, TypedGrid, cell_names};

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
    /// The typed grid of Bajgar et al.: cells of six types placed with the seed (floor,
    /// mud, water, lava, a terminal goal, an absorbing jail), the type indicators as
    /// features, and the type rewards 0, -0.2, -0.5, -1, 1, -1 in that order.
    Typed,
}

/// The shape and dynamics of a grid world (`gen gridworld`'s `--width`, `--height`,
/// `--slip`, `--gamma`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GridShape {
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// The probability that a move slips to one of the other moves.
    pub slip: f32,
    /// The discount.
    pub gamma: f32,
}

/// `gen gridworld`: the grid's transitions, its reward, its layout and its cell names.
pub fn gridworld_parts(
    flags: GridShape,
    reward: GenReward,
    goal: Option<&[usize]>,
    seed: u64,
) -> Result<MdpParts, CliError> {
    let GridShape {
        width,
        height,
        slip,
        gamma,
    } = flags;
    check_grid_flags(width, height, slip)?;
    if goal.is_some() && reward != GenReward::Goal {
        return Err(CliError::input(
            "--goal: only used with --reward goal; add --reward goal, or drop --goal",
        ));
    }
    if reward == GenReward::Typed {
        check_gamma(gamma)?;
        return TypedGrid::draw(width, height, (slip, gamma), seed)?.parts(&DEFAULT_TYPE_REWARDS);
    }
    let world =
        worlds::GridWorld::new_checked(width, height, slip).context("--width/--height/--slip")?;
    let num_states = world.num_states();
    let reward = grid_reward(&world, reward, goal, seed)?;
    let mut parts = build_parts(
        gamma,
        &worlds::GridWorld::ACTIONS,
        num_states,
        world.max_nonzeros(),
        |e, nx, p| world.build_wide(e, nx, p),
    )?;
    parts.reward = reward.map(RewardData::State);
    parts.grid = Some(Grid { width, height });
    parts.state_names = Some(cell_names(&world));
    Ok(parts)
}

/// The state reward `--reward` asks for on `world` (none for `none`), drawn from `seed`.
fn grid_reward(
    world: &worlds::GridWorld,
    reward: GenReward,
    goal: Option<&[usize]>,
    seed: u64,
) -> Result<Option<Vec<f32>>, CliError> {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let num_states = world.num_states();
    Ok(match reward {
        GenReward::None | GenReward::Typed => None,
        GenReward::Random => Some(uniform_reward(num_states, &mut rng)),
        GenReward::Smooth => Some(smooth_reward(world.width(), world.height(), &mut rng)),
        GenReward::Goal => {
            let cell = match goal {
                Some([x, y]) => world.state(*x, *y).ok_or_else(|| {
                    CliError::input(format!("--goal: ({x},{y}) is outside the grid"))
                })?,
                Some(_) => return Err(CliError::input("--goal: give X,Y")),
                None => active_irl_core::random::below(&mut rng, num_states as u32) as usize,
            };
            let mut values = vec![0.0; num_states];
            world.goal_reward(cell, &mut values).context("--goal")?;
            Some(values)
        }
    })
}

/// `gen quadratic`: the paper's line with its features, reward and positions as names.
pub fn quadratic_parts(gamma: f32) -> Result<MdpParts, CliError> {
    let line = worlds::Line::paper();
    let num_states = line.num_states();
    let mut parts = build_parts(
        gamma,
        &worlds::Line::ACTIONS,
        num_states,
        line.max_nonzeros(),
        |e, nx, p| line.build_wide(e, nx, p),
    )?;
    let mut xs = vec![0.0; num_states];
    line.positions(&mut xs).context("positions")?;
    let mut features = vec![0.0; num_states * 3];
    line.quadratic_features(&mut features).context("features")?;
    parts.reward = Some(RewardData::State(
        xs.iter().map(|x| -(x - 0.15) * (x - 0.15)).collect(),
    ));
    parts.features = Some(Features {
        num_params: 3,
        values: features,
    });
    parts.state_names = Some(xs.iter().map(|x| format!("{x:.1}")).collect());
    Ok(parts)
}

/// `gen chain`: `states` states in a row, reward 1 at the right end.
pub fn chain_parts(states: usize, gamma: f32) -> Result<MdpParts, CliError> {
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
        |e, nx, p| chain.build_wide(e, nx, p),
    )?;
    let mut reward = vec![0.0; states];
    reward[states - 1] = 1.0;
    parts.reward = Some(RewardData::State(reward));
    Ok(parts)
}

/// `--width`, `--height` and `--slip` of `gen gridworld`, each checked on its own.
fn check_grid_flags(width: usize, height: usize, slip: f32) -> Result<(), CliError> {
    for (flag, side) in [("--width", width), ("--height", height)] {
        if !(1..=MAX_WORLD_STATES).contains(&side) {
            return Err(CliError::input(format!(
                "{flag}: {side} is outside 1..={MAX_WORLD_STATES}"
            )));
        }
    }
    if width.saturating_mul(height) > MAX_WORLD_STATES {
        return Err(CliError::input(format!(
            "--width x --height: {width} x {height} = {} cells, more than the {MAX_WORLD_STATES} states an MDP may have; make the grid smaller",
            width.saturating_mul(height)
        )));
    }
    if !(0.0..=1.0).contains(&slip) {
        return Err(CliError::input(format!(
            "--slip: {slip} is not a probability; give a number from 0 to 1"
        )));
    }
    Ok(())
}

/// `--gamma`: a discount in `[0, 1)`.
fn check_gamma(gamma: f32) -> Result<(), CliError> {
    if gamma.is_finite() && (0.0..1.0).contains(&gamma) {
        Ok(())
    } else {
        Err(CliError::input(format!(
            "--gamma: {gamma} is not in [0, 1)"
        )))
    }
}

/// Runs a core builder into fresh buffers: the parts of an MDP file, without reward.
fn build_parts(
    gamma: f32,
    actions: &[&str],
    num_states: usize,
    max_nonzeros: usize,
    build: impl FnOnce(&mut [u32], &mut [u32], &mut [f32]) -> Result<usize, active_irl_core::Error>,
) -> Result<MdpParts, CliError> {
    check_gamma(gamma)?;
    let mut run_end = vec![0u32; num_states * actions.len()];
    let mut next = vec![0u32; max_nonzeros];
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
