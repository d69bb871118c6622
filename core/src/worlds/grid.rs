//! The slippery grid world.

use super::MAX_WORLD_STATES;
use super::{Successors, World};
use crate::error::{Error, Field, check_len};

/// A `width x height` grid world with four moves and slip.
///
/// State `x + y * width` is the cell `(x, y)`; `y` grows northwards, so `N` adds `width`
/// and `E` adds one. The intended move happens with probability `1 - slip`, each of the
/// other three with probability `slip / 3`; a move into the outer wall stays in place.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct GridWorld {
    width: usize,
    height: usize,
    slip: f32,
}

impl GridWorld {
    /// The action names; action `a` is `ACTIONS[a]` (north, south, east, west).
    pub const ACTIONS: [&'static str; 4] = ["N", "S", "E", "W"];
    /// The number of actions.
    pub const NUM_ACTIONS: usize = 4;

    /// Checks `width >= 1`, `height >= 1`, `width * height <= MAX_WORLD_STATES` (65535, or
    /// `u32::MAX` with the feature `wide-states`; without overflow) and `slip` finite in
    /// `[0, 1]`.
    ///
    /// Errors: [`Error::Count`] with [`Field::Grid`] for a zero (or too large) side,
    /// [`Field::NumStates`] for too many cells; [`Error::NotFinite`] or [`Error::OutOfRange`]
    /// with [`Field::Option`] for the slip.
    pub fn new_checked(width: usize, height: usize, slip: f32) -> Result<Self, Error> {
        for side in [width, height] {
            if !(1..=MAX_WORLD_STATES).contains(&side) {
                return Err(Error::Count {
                    field: Field::Grid,
                    min: 1,
                    max: MAX_WORLD_STATES,
                    got: side,
                });
            }
        }
        let cells = width.saturating_mul(height);
        if cells > MAX_WORLD_STATES {
            return Err(Error::Count {
                field: Field::NumStates,
                min: 1,
                max: MAX_WORLD_STATES,
                got: cells,
            });
        }
        if !slip.is_finite() {
            return Err(Error::NotFinite {
                field: Field::Option,
                at: 0,
            });
        }
        if !(0.0..=1.0).contains(&slip) {
            return Err(Error::OutOfRange {
                field: Field::Option,
                at: 0,
                value: slip,
            });
        }
        Ok(GridWorld {
            width,
            height,
            slip,
        })
    }

    /// The number of columns.
    pub fn width(&self) -> usize {
        self.width
    }

    /// The number of rows.
    pub fn height(&self) -> usize {
        self.height
    }

    /// The probability that the intended move is replaced by one of the other three.
    pub fn slip(&self) -> f32 {
        self.slip
    }

    /// The state of cell `(x, y)`, or `None` outside the grid.
    pub fn state(&self, x: usize, y: usize) -> Option<usize> {
        (x < self.width && y < self.height).then(|| x + y * self.width)
    }

    /// The cell `(x, y)` of state `s`, or `None` for `s >= num_states`.
    pub fn coords(&self, s: usize) -> Option<(usize, usize)> {
        // `width >= 1` (checked); `max(1)` lets the compiler drop the division panics.
        let w = self.width.max(1);
        (s < self.width * self.height).then(|| (s % w, s / w))
    }

    /// The Chebyshev (king-move) distance `max(|dx|, |dy|)` between the cells of states `a`
    /// and `b`, or `None` if either is not a state.
    pub fn chebyshev(&self, a: usize, b: usize) -> Option<usize> {
        let (ax, ay) = self.coords(a)?;
        let (bx, by) = self.coords(b)?;
        Some(ax.abs_diff(bx).max(ay.abs_diff(by)))
    }

    /// Writes the goal reward: 1 at state `goal`, 0 elsewhere.
    ///
    /// Errors: [`Error::Shape`] ([`Field::Reward`]) unless `out.len() == num_states`;
    /// [`Error::Index`] ([`Field::Reward`]) if `goal` is not a state.
    pub fn goal_reward(&self, goal: usize, out: &mut [f32]) -> Result<(), Error> {
        let n = self.num_states();
        check_len(Field::Reward, out, n)?;
        if goal >= n {
            return Err(Error::Index {
                field: Field::Reward,
                at: 0,
                value: goal,
                limit: n,
            });
        }
        for (s, r) in out.iter_mut().enumerate() {
            *r = if s == goal { 1.0 } else { 0.0 };
        }
        Ok(())
    }
}

impl World for GridWorld {
    /// `width * height`.
    fn num_states(&self) -> usize {
        self.width * self.height
    }

    fn action_names(&self) -> &'static [&'static str] {
        &Self::ACTIONS
    }

    /// The intended move with `1 - slip`, each other move with `slip / 3` (merged when two
    /// moves end in the same cell, at a wall).
    fn successors(&self, s: usize, a: usize) -> Successors {
        let mut run = Successors::EMPTY;
        if s >= self.num_states() || a >= Self::NUM_ACTIONS {
            return run;
        }
        let other = self.slip / 3.0;
        for b in 0..Self::NUM_ACTIONS {
            let p = if b == a { 1.0 - self.slip } else { other };
            run.push(self.step(s, b).unwrap_or(s), p);
        }
        run
    }

    /// `N` adds `width`, `S` subtracts it, `E` adds one, `W` subtracts one; a move into the
    /// outer wall stays.
    fn step(&self, s: usize, a: usize) -> Option<usize> {
        let (x, y) = self.coords(s)?;
        match a {
            0 if y + 1 < self.height => Some(s + self.width),
            1 if y > 0 => Some(s - self.width),
            2 if x + 1 < self.width => Some(s + 1),
            3 if x > 0 => Some(s - 1),
            0..=3 => Some(s),
            _ => None,
        }
    }
}
