//! The typed grid world of Bajgar et al. (2025): every cell has one of six types, each type
//! one unknown reward, so the reward is linear over the type indicators,
//! `r(x) = phi(x) . theta` with `theta` one value per type ([`CELL_TYPES`]).
//!
//! - `floor`, `mud`, `water` and `lava` are terrains: moves behave as on the plain grid
//!   (N/S/E/W, slipping to one of the other moves with probability `slip`);
//! - `jail` is absorbing: every action stays there, and its reward is paid every step;
//! - `goal` is terminal: its reward is paid once. The file has no extra end state (a grid
//!   file has `width * height` states), so the goal is absorbing with the indicator
//!   `1 - gamma` in its feature row: staying there forever is worth
//!   `(1 - gamma) theta_goal / (1 - gamma) = theta_goal`, the terminal state's value, and
//!   every other state's `Q*` and Boltzmann policy are those of the terminal goal.
//!
//! The layout is drawn from a seed: the goal and the jail at two distinct cells, every other
//! cell `floor` with probability 1/2 and `mud`, `water`, `lava` with 1/6 each.

use active_irl_core::random;
use active_irl_core::worlds::{GridWorld, World};
use rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

use crate::errors::{CliError, Context};
use crate::io::{Features, Grid, MdpParts, RewardData};

/// The cell types, in the order of the feature columns and of `theta`.
pub const CELL_TYPES: [&str; 6] = ["floor", "mud", "water", "lava", "goal", "jail"];

/// The type rewards of `gen gridworld --reward typed`, in the order of [`CELL_TYPES`].
pub const DEFAULT_TYPE_REWARDS: [f32; 6] = [0.0, -0.2, -0.5, -1.0, 1.0, -1.0];

/// The index of `goal` in [`CELL_TYPES`].
pub const GOAL: u8 = 4;
/// The index of `jail` in [`CELL_TYPES`].
pub const JAIL: u8 = 5;

/// A typed grid: its moves, its discount and the type of every cell.
#[derive(Clone, Debug)]
pub struct TypedGrid {
    world: GridWorld,
    gamma: f32,
    types: Vec<u8>,
}

impl TypedGrid {
    /// A `width x height` grid (at least two cells) with `slip` and `gamma`, its layout drawn
    /// from `seed`.
    pub fn draw(
        width: usize,
        height: usize,
        (slip, gamma): (f32, f32),
        seed: u64,
    ) -> Result<Self, CliError> {
        let world =
            GridWorld::new_checked(width, height, slip).context("--width/--height/--slip")?;
        let s = world.num_states();
        if s < 2 {
            return Err(CliError::input(
                "--width x --height: a typed grid needs at least 2 cells (a goal and a jail)",
            ));
        }
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
        let goal = random::below(&mut rng, s as u32) as usize;
        let mut jail = random::below(&mut rng, s as u32 - 1) as usize;
        if jail >= goal {
            jail += 1;
        }
        let types = (0..s)
            .map(|x| match x {
                _ if x == goal => GOAL,
                _ if x == jail => JAIL,
                _ => terrain(random::below(&mut rng, 6)),
            })
            .collect();
        Ok(TypedGrid {
            world,
            gamma,
            types,
        })
    }

    /// Columns.
    pub fn width(&self) -> usize {
        self.world.width()
    }

    /// Rows.
    pub fn height(&self) -> usize {
        self.world.height()
    }

    /// The type of every cell (indices into [`CELL_TYPES`]).
    pub fn types(&self) -> &[u8] {
        &self.types
    }

    /// The type-indicator features, `S x 6`: in the cell's type column 1 (`1 - gamma` for the
    /// goal), 0 elsewhere.
    pub fn features(&self) -> Features {
        let p = CELL_TYPES.len();
        let mut values = vec![0.0; self.types.len() * p];
        for (row, &t) in values.chunks_mut(p).zip(&self.types) {
            row[t as usize] = self.indicator(t);
        }
        Features {
            num_params: p,
            values,
        }
    }

    /// The feature of a cell of type `t` in its own column: 1, or `1 - gamma` for the goal.
    fn indicator(&self, t: u8) -> f32 {
        if t == GOAL { 1.0 - self.gamma } else { 1.0 }
    }

    /// `features . theta`, one value per cell: its type's indicator times its type's reward.
    pub fn reward(&self, theta: &[f32; 6]) -> Vec<f32> {
        let type_reward = |t: u8| theta.get(t as usize).map_or(0.0, |r| self.indicator(t) * r);
        self.types.iter().map(|&t| type_reward(t)).collect()
    }

    /// The MDP file's parts: the grid's moves with the goal and the jail absorbing, the
    /// features, the reward of `theta`, the layout and the cell names `(x,y)`.
    pub fn parts(&self, theta: &[f32; 6]) -> Result<MdpParts, CliError> {
        let world = &self.world;
        let (s, a) = (world.num_states(), world.num_actions());
        let mut run_end = vec![0u32; s * a];
        let (mut next, mut prob) = (
            vec![0u32; world.num_nonzeros()],
            vec![0.0f32; world.num_nonzeros()],
        );
        world
            .build_wide(&mut run_end, &mut next, &mut prob)
            .context("grid")?;
        let rows = self.absorbing_rows((&run_end, &next, &prob));
        let actions = GridWorld::ACTIONS.iter().map(|a| a.to_string()).collect();
        let mut parts = MdpParts::new(self.gamma, actions, s, rows);
        parts.reward = Some(RewardData::State(self.reward(theta)));
        parts.features = Some(self.features());
        parts.grid = Some(Grid {
            width: world.width(),
            height: world.height(),
        });
        parts.state_names = Some(cell_names(world));
        Ok(parts)
    }

    /// The CSR rows of the plain grid with every action of the goal and the jail a self-loop.
    fn absorbing_rows(
        &self,
        (run_end, next, prob): (&[u32], &[u32], &[f32]),
    ) -> (Vec<u32>, Vec<u32>, Vec<f32>) {
        let a = self.world.num_actions();
        let (mut ends, mut nx, mut pr) = (Vec::new(), Vec::new(), Vec::new());
        let mut start = 0usize;
        for (row, &end) in run_end.iter().enumerate() {
            let state = row / a;
            if matches!(self.types[state], GOAL | JAIL) {
                nx.push(state as u32);
                pr.push(1.0);
            } else {
                let run = start..end as usize;
                nx.extend_from_slice(next.get(run.clone()).unwrap_or_default());
                pr.extend_from_slice(prob.get(run).unwrap_or_default());
            }
            ends.push(nx.len() as u32);
            start = end as usize;
        }
        (ends, nx, pr)
    }
}

/// The names `(x,y)` of a grid's cells, in state order.
pub fn cell_names(world: &GridWorld) -> Vec<String> {
    (0..world.num_states())
        .map(|s| {
            let (x, y) = world.coords(s).unwrap_or((0, 0));
            format!("({x},{y})")
        })
        .collect()
}

/// A terrain from a draw in `0..6`: floor for half the draws, mud, water, lava a sixth each.
fn terrain(draw: u32) -> u8 {
    match draw {
        0..=2 => 0,
        d => (d - 2) as u8,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The reward of `theta` is the features times `theta`, cell by cell: the type's reward,
    /// scaled by `1 - gamma` at the goal.
    #[test]
    fn the_reward_is_the_features_times_theta() {
        let grid = TypedGrid::draw(5, 4, (0.1, 0.9), 11).unwrap();
        let theta = [0.5, -0.25, -0.75, -1.0, 2.0, -3.0];
        let features = grid.features();
        let want: Vec<f32> = features
            .values
            .chunks(features.num_params)
            .map(|row| row.iter().zip(&theta).map(|(f, t)| f * t).sum())
            .collect();
        assert_eq!(grid.reward(&theta), want);
        let goal = grid.types().iter().position(|&t| t == GOAL).unwrap();
        assert_eq!(grid.reward(&theta)[goal], (1.0 - 0.9f32) * 2.0);
    }
}
