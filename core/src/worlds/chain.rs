//! The deterministic chain.

use super::{Successors, World};
use crate::error::{Error, Field};
use crate::mdp::MAX_STATES;

/// A deterministic chain of states `0..n`: `L` moves to `s - 1`, `R` to `s + 1`, and a
/// move off either end stays in place.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Chain {
    pub(super) num_states: usize,
}

impl Chain {
    /// The action names: `L` (index 0) and `R` (index 1).
    pub const ACTIONS: [&'static str; 2] = ["L", "R"];
    /// The number of actions.
    pub const NUM_ACTIONS: usize = 2;

    /// Checks `2 <= n <= 65535` ([`Error::Count`] with [`Field::NumStates`] otherwise).
    pub fn new_checked(n: usize) -> Result<Self, Error> {
        if !(2..=MAX_STATES).contains(&n) {
            return Err(Error::Count {
                field: Field::NumStates,
                min: 2,
                max: MAX_STATES,
                got: n,
            });
        }
        Ok(Chain { num_states: n })
    }
}

impl World for Chain {
    fn num_states(&self) -> usize {
        self.num_states
    }

    fn action_names(&self) -> &'static [&'static str] {
        &Self::ACTIONS
    }

    fn successors(&self, s: usize, a: usize) -> Successors {
        match self.step(s, a) {
            Some(y) => Successors::single(y),
            None => Successors::EMPTY,
        }
    }

    /// `L` moves to `s - 1`, `R` to `s + 1`, staying at the ends.
    fn step(&self, s: usize, a: usize) -> Option<usize> {
        if s >= self.num_states {
            return None;
        }
        match a {
            0 => Some(s.saturating_sub(1)),
            1 => Some((s + 1).min(self.num_states - 1)),
            _ => None,
        }
    }

    /// `2 n`: every run is a single entry.
    fn max_nonzeros(&self) -> usize {
        self.num_states * Self::NUM_ACTIONS
    }
}
