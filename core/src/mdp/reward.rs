//! A reward vector ([`Reward`]) of a state or a state-action kind ([`RewardKind`]).

use super::discounted::Mdp;
use crate::error::{Error, Field, check_finite, check_len};

/// Whether a reward depends on the state only or on the state-action pair.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum RewardKind {
    /// `r(x)`, the same for every action: `num_states` numbers.
    State,
    /// `r(x, a)`: `num_states * num_actions` numbers, row-major by state.
    StateAction,
}

impl RewardKind {
    /// The length of a reward vector of this kind.
    pub fn len(self, num_states: usize, num_actions: usize) -> usize {
        match self {
            RewardKind::State => num_states,
            RewardKind::StateAction => num_states.saturating_mul(num_actions),
        }
    }
}

/// A reward vector of a known kind, validated against an MDP's dimensions.
#[derive(Clone, Copy, Debug)]
pub struct Reward<'a> {
    kind: RewardKind,
    values: &'a [f32],
}

impl<'a> Reward<'a> {
    /// Checks the length and that every entry is finite.
    pub fn new_checked(mdp: &Mdp<'_>, kind: RewardKind, values: &'a [f32]) -> Result<Self, Error> {
        check_len(
            Field::Reward,
            values,
            kind.len(mdp.num_states(), mdp.num_actions()),
        )?;
        check_finite(Field::Reward, values)?;
        Ok(Reward { kind, values })
    }

    /// A state reward `r(x)`.
    pub fn state(mdp: &Mdp<'_>, values: &'a [f32]) -> Result<Self, Error> {
        Self::new_checked(mdp, RewardKind::State, values)
    }

    /// A state-action reward `r(x, a)`.
    pub fn state_action(mdp: &Mdp<'_>, values: &'a [f32]) -> Result<Self, Error> {
        Self::new_checked(mdp, RewardKind::StateAction, values)
    }

    /// The kind of this reward.
    pub fn kind(&self) -> RewardKind {
        self.kind
    }

    /// The values, as given.
    pub fn values(&self) -> &'a [f32] {
        self.values
    }

    /// Whether every action of state `x` has the same reward: always for a state reward;
    /// for a state-action reward, whether the entries of `x` are equal (bit for bit;
    /// `num_actions` is the MDP's `|A|`). `false` out of range.
    pub fn actions_alike(&self, x: usize, num_actions: usize) -> bool {
        match self.kind {
            RewardKind::State => x < self.values.len(),
            RewardKind::StateAction => {
                let start = x.saturating_mul(num_actions);
                match self.values.get(start..start.saturating_add(num_actions)) {
                    Some([first, rest @ ..]) => rest.iter().all(|r| r.to_bits() == first.to_bits()),
                    _ => false,
                }
            }
        }
    }

    /// `r(x, a)`, for row `x * A + a`.
    #[inline(always)]
    pub(crate) fn at(&self, x: usize, row: usize) -> f32 {
        let i = match self.kind {
            RewardKind::State => x,
            RewardKind::StateAction => row,
        };
        self.values.get(i).copied().unwrap_or(0.0)
    }
}
