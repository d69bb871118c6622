//! A discounted MDP without its reward ([`Mdp`]): transitions and `gamma`.

use super::transitions::Transitions;
use crate::error::{Error, Field};

/// A discounted MDP without its reward: transitions and `gamma`.
#[derive(Clone, Copy, Debug)]
pub struct Mdp<'a> {
    transitions: Transitions<'a>,
    gamma: f32,
}

impl<'a> Mdp<'a> {
    /// Checks `0 <= gamma < 1` (finite).
    pub fn new_checked(transitions: Transitions<'a>, gamma: f32) -> Result<Self, Error> {
        if !gamma.is_finite() {
            return Err(Error::NotFinite {
                field: Field::Gamma,
                at: 0,
            });
        }
        if !(0.0..1.0).contains(&gamma) {
            return Err(Error::OutOfRange {
                field: Field::Gamma,
                at: 0,
                value: gamma,
            });
        }
        Ok(Mdp { transitions, gamma })
    }

    /// The transitions.
    pub fn transitions(&self) -> &Transitions<'a> {
        &self.transitions
    }

    /// The discount factor.
    pub fn gamma(&self) -> f32 {
        self.gamma
    }

    /// `|X|`.
    pub fn num_states(&self) -> usize {
        self.transitions.num_states
    }

    /// `|A|`.
    pub fn num_actions(&self) -> usize {
        self.transitions.num_actions
    }
}
