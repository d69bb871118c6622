//! The expert's demonstration: its pairs ([`Pair`]) checked against the states and actions
//! ([`Demonstration`]), and the integer type that names a state in them ([`StateId`]).

use super::discounted::Mdp;
use crate::error::{Error, Field};

/// A state as the pairs, the questions and the expert's answers name it: `u16` (two bytes,
/// the firmware's), `u32` with the feature `wide-states` (for MDPs past
/// [`MAX_STATES`](super::MAX_STATES) states). Code that builds one from an index writes
/// `x as StateId` (or `StateId::try_from(x)`) and so compiles either way.
#[cfg(not(feature = "wide-states"))]
pub type StateId = u16;
/// A state as the pairs, the questions and the expert's answers name it: `u16` (two bytes,
/// the firmware's), `u32` with the feature `wide-states` (for MDPs past
/// [`MAX_STATES`](super::MAX_STATES) states). Code that builds one from an index writes
/// `x as StateId` (or `StateId::try_from(x)`) and so compiles either way.
#[cfg(feature = "wide-states")]
pub type StateId = u32;

/// The largest state index a [`StateId`] holds: the most states the pairs, the questions and
/// the learning loop can name (65,535, or 2^32 - 1 with `wide-states`).
pub const MAX_STATE_ID: usize = StateId::MAX as usize;

/// A demonstration pair `(x_i, a_i)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Pair {
    /// The state.
    pub state: StateId,
    /// The action the expert took there.
    pub action: u8,
}

/// A demonstration `D = {(x_i, a_i)}`, validated against the dimensions of the policy it
/// demonstrates (an MDP's states and actions, or any `S x A` table of candidate states).
#[derive(Clone, Copy, Debug)]
pub struct Demonstration<'a> {
    pairs: &'a [Pair],
    num_states: usize,
    num_actions: usize,
}

impl<'a> Demonstration<'a> {
    /// Checks every state and action index against the MDP. An empty demonstration is
    /// allowed.
    pub fn new_checked(mdp: &Mdp<'_>, pairs: &'a [Pair]) -> Result<Self, Error> {
        Self::with_dims(mdp.num_states(), mdp.num_actions(), pairs)
    }

    /// Checks every pair against `num_states` states and `num_actions` actions.
    pub fn with_dims(
        num_states: usize,
        num_actions: usize,
        pairs: &'a [Pair],
    ) -> Result<Self, Error> {
        for (at, p) in pairs.iter().enumerate() {
            if p.state as usize >= num_states {
                return Err(Error::Index {
                    field: Field::DemoState,
                    at,
                    value: p.state as usize,
                    limit: num_states,
                });
            }
            if p.action as usize >= num_actions {
                return Err(Error::Index {
                    field: Field::DemoAction,
                    at,
                    value: p.action as usize,
                    limit: num_actions,
                });
            }
        }
        Ok(Demonstration {
            pairs,
            num_states,
            num_actions,
        })
    }

    /// The pairs.
    pub fn pairs(&self) -> &'a [Pair] {
        self.pairs
    }

    /// The number of pairs.
    pub fn len(&self) -> usize {
        self.pairs.len()
    }

    /// Whether there are no pairs.
    pub fn is_empty(&self) -> bool {
        self.pairs.is_empty()
    }

    /// The states it was checked against.
    pub fn num_states(&self) -> usize {
        self.num_states
    }

    /// The actions it was checked against.
    pub fn num_actions(&self) -> usize {
        self.num_actions
    }

    /// Checks in `O(1)` that every pair indexes an `num_states x num_actions` table: the
    /// demonstration was checked against at most that many states and actions.
    pub fn check_fits(&self, num_states: usize, num_actions: usize) -> Result<(), Error> {
        if self.num_states > num_states {
            return Err(Error::Shape {
                field: Field::DemoState,
                expected: num_states,
                got: self.num_states,
            });
        }
        if self.num_actions > num_actions {
            return Err(Error::Shape {
                field: Field::DemoAction,
                expected: num_actions,
                got: self.num_actions,
            });
        }
        Ok(())
    }
}
