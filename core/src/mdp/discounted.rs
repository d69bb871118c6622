//! A discounted MDP without its reward ([`Mdp`]): transitions and `gamma`.

use super::reward::Reward;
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

    /// Whether state `x` can teach nothing under `reward`: every action has the same
    /// transition row ([`Transitions::actions_alike`]) and the same reward
    /// ([`Reward::actions_alike`]), so `Q(x, a)` is the same for every action and the
    /// Boltzmann policy at `x` is uniform. (Learning a reward of state kind, only the rows
    /// matter: [`Transitions::actions_alike`] alone.)
    pub fn actions_alike(&self, x: usize, reward: &Reward<'_>) -> bool {
        self.transitions.actions_alike(x) && reward.actions_alike(x, self.num_actions())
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
