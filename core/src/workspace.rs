//! Working memory of the solver, the likelihood and the gradient, in one place.
//!
//! Firmware uses the owned [`Workspace`] (`const fn new()`, so it can live in a `static`);
//! host code sizes two `Vec`s with [`WorkspaceMut::f32_len`] and [`WorkspaceMut::u8_len`] and
//! borrows them through [`WorkspaceMut::from_slices`]. Both give the same [`WorkspaceMut`].

use crate::error::{Error, Field, check_len};
use crate::solve::LentPolicyRows;

/// Borrowed working buffers for an MDP with `S` states and `A` actions: one solution of the
/// tabular likelihood ([`crate::TabularLikelihood`]) and the warm starts of the next one.
///
/// The buffers are split once by [`from_slices`](Self::from_slices) and stay private, so
/// their lengths and the policy's actions are valid by construction: only the core writes
/// them (and [`set_values`](Self::set_values), which checks what it is given).
#[derive(Debug)]
pub struct WorkspaceMut<'b> {
    num_states: usize,
    num_actions: usize,
    /// `V` (length `S`); the warm start of the next solve.
    pub(crate) values: &'b mut [f32],
    pub(crate) values_scratch: &'b mut [f32],
    /// `Q*` (length `S * A`).
    pub(crate) q: &'b mut [f32],
    /// `dLogLik/dQ*`, then the state-action reward gradient (length `S * A`).
    pub(crate) grad_state_action: &'b mut [f32],
    /// The adjoint `mu = T^-T d` (length `S`); the warm start of the next adjoint solve.
    pub(crate) adjoint: &'b mut [f32],
    pub(crate) adjoint_scratch: &'b mut [f32],
    /// The current reward `f(theta)` (length `S * A`; a state reward uses the first `S`).
    pub(crate) reward: &'b mut [f32],
    /// The gradient with respect to the model's reward (length `S * A`, prefix used).
    pub(crate) grad_reward: &'b mut [f32],
    /// The greedy policy of `Q*` (length `S`).
    pub(crate) policy: &'b mut [u8],
    /// The rows of the last policy evaluated, when the caller lent some
    /// ([`with_policy_rows`](Self::with_policy_rows)).
    pub(crate) rows: Option<&'b mut LentPolicyRows>,
}

impl<'b> WorkspaceMut<'b> {
    /// The `f32` buffer length for `S` states and `A` actions: `4 S + 4 S A`.
    pub const fn f32_len(num_states: usize, num_actions: usize) -> usize {
        // Saturating: no buffer has the length of an overflow, so `from_slices` refuses it
        // (and the debug build has no overflow panic here).
        num_states
            .saturating_mul(num_actions)
            .saturating_add(num_states)
            .saturating_mul(4)
    }

    /// The `u8` buffer length: `S`.
    pub const fn u8_len(num_states: usize) -> usize {
        num_states
    }

    /// Splits two caller buffers into a workspace. `floats` must be exactly
    /// [`f32_len`](Self::f32_len) long and `bytes` [`u8_len`](Self::u8_len).
    /// The values and adjoint start at zero (a cold start).
    pub fn from_slices(
        num_states: usize,
        num_actions: usize,
        floats: &'b mut [f32],
        bytes: &'b mut [u8],
    ) -> Result<Self, Error> {
        let len = num_states
            .checked_mul(num_actions)
            .and_then(|sa| sa.checked_add(num_states))
            .and_then(|n| n.checked_mul(4))
            .ok_or(Error::Count {
                field: Field::NumStates,
                min: 1,
                max: crate::mdp::MAX_STATES,
                got: num_states,
            })?;
        check_len(Field::Buffer, floats, len)?;
        check_len(Field::Policy, bytes, num_states)?;
        floats.fill(0.0);
        bytes.fill(0);
        let sa = num_states * num_actions;
        // The parts add up to `len` (checked); the checked splits have no panic path.
        let short = Error::Shape {
            field: Field::Buffer,
            expected: len,
            got: floats.len(),
        };
        let (values, rest) = floats.split_at_mut_checked(num_states).ok_or(short)?;
        let (values_scratch, rest) = rest.split_at_mut_checked(num_states).ok_or(short)?;
        let (adjoint, rest) = rest.split_at_mut_checked(num_states).ok_or(short)?;
        let (adjoint_scratch, rest) = rest.split_at_mut_checked(num_states).ok_or(short)?;
        let (q, rest) = rest.split_at_mut_checked(sa).ok_or(short)?;
        let (grad_state_action, rest) = rest.split_at_mut_checked(sa).ok_or(short)?;
        let (reward, grad_reward) = rest.split_at_mut_checked(sa).ok_or(short)?;
        Ok(WorkspaceMut {
            num_states,
            num_actions,
            values,
            values_scratch,
            q,
            grad_state_action,
            adjoint,
            adjoint_scratch,
            reward,
            grad_reward,
            policy: bytes,
            rows: None,
        })
    }

    /// `S`.
    pub fn num_states(&self) -> usize {
        self.num_states
    }

    /// `A`.
    pub fn num_actions(&self) -> usize {
        self.num_actions
    }

    /// `V` of the last solve (length `S`): the warm start of the next one.
    pub fn values(&self) -> &[f32] {
        self.values
    }

    /// Replaces the warm start `V` (length `S`, finite).
    pub fn set_values(&mut self, values: &[f32]) -> Result<(), Error> {
        check_len(Field::Values, values, self.num_states)?;
        crate::error::check_finite(Field::Values, values)?;
        // Equal lengths (checked): a copy without a length assertion.
        crate::error::copy_checked(self.values, values);
        Ok(())
    }

    /// `Q*` of the last solve (length `S A`, row-major by state).
    pub fn q(&self) -> &[f32] {
        self.q
    }

    /// The greedy policy of `Q*` (length `S`), ties to the lowest action.
    pub fn policy(&self) -> &[u8] {
        self.policy
    }

    /// The reward `f(theta)` of the last solve: the first `S` entries for a state reward,
    /// all `S A` for a state-action reward.
    pub fn reward(&self) -> &[f32] {
        self.reward
    }

    /// `dLogLik/dr(x, a)` of the last gradient (length `S A`).
    pub fn grad_state_action(&self) -> &[f32] {
        self.grad_state_action
    }

    /// The adjoint `mu` of the last gradient (length `S`): its warm start.
    pub fn adjoint(&self) -> &[f32] {
        self.adjoint
    }

    /// Replaces the adjoint's warm start `mu` (length `S`, finite).
    pub fn set_adjoint(&mut self, adjoint: &[f32]) -> Result<(), Error> {
        check_len(Field::Values, adjoint, self.num_states)?;
        crate::error::check_finite(Field::Values, adjoint)?;
        // Equal lengths (checked): a copy without a length assertion.
        crate::error::copy_checked(self.adjoint, adjoint);
        Ok(())
    }

    /// A workspace over the same buffers with a shorter borrow, so that an algorithm that
    /// takes a workspace by value (and keeps its warm starts in it) can be handed this one
    /// and the buffers used again afterwards.
    pub fn reborrow(&mut self) -> WorkspaceMut<'_> {
        WorkspaceMut {
            num_states: self.num_states,
            num_actions: self.num_actions,
            values: self.values,
            values_scratch: self.values_scratch,
            q: self.q,
            grad_state_action: self.grad_state_action,
            adjoint: self.adjoint,
            adjoint_scratch: self.adjoint_scratch,
            reward: self.reward,
            grad_reward: self.grad_reward,
            policy: self.policy,
            rows: self.rows.as_deref_mut(),
        }
    }

    /// Lends the workspace a [`PolicyRows`](crate::solve::PolicyRows) (5.3 KiB by default;
    /// [`policy_blocks`](crate::solve::policy_blocks) sizes one to an MDP) to keep the rows of the last policy it
    /// evaluated. PolicyWalk's next proposal then starts from its current solution's rows and
    /// recopies only the states whose action or reward changed, instead of all of them
    /// (MDPs of at most [`crate::solve::POLICY_ROWS_STATES`] states in the padded layout; the
    /// bits are the same either way), and the workspace's solves copy a small MDP's values
    /// into them instead of into their stack frames. Whatever `rows` held is dropped.
    pub fn with_policy_rows(mut self, rows: &'b mut LentPolicyRows) -> Self {
        rows.forget();
        self.rows = Some(rows);
        self
    }

    /// Forgets the warm starts (values and adjoint back to zero).
    pub fn reset(&mut self) {
        self.values.fill(0.0);
        self.adjoint.fill(0.0);
    }

    /// Checks in `O(1)` that the workspace was made for `S` states and `A` actions (its
    /// buffers were sized and its policy kept in range when it was made).
    pub(crate) fn check_dims(&self, num_states: usize, num_actions: usize) -> Result<(), Error> {
        if self.num_states != num_states {
            return Err(Error::Shape {
                field: Field::NumStates,
                expected: num_states,
                got: self.num_states,
            });
        }
        if self.num_actions != num_actions {
            return Err(Error::Shape {
                field: Field::NumActions,
                expected: num_actions,
                got: self.num_actions,
            });
        }
        Ok(())
    }
}

/// Owned workspace for exactly `S` states and `A` actions.
#[derive(Clone, Debug)]
pub struct Workspace<const S: usize, const A: usize> {
    values: [f32; S],
    values_scratch: [f32; S],
    adjoint: [f32; S],
    adjoint_scratch: [f32; S],
    q: [[f32; A]; S],
    grad_state_action: [[f32; A]; S],
    reward: [[f32; A]; S],
    grad_reward: [[f32; A]; S],
    policy: [u8; S],
}

impl<const S: usize, const A: usize> Workspace<S, A> {
    /// A zeroed workspace (a cold start).
    pub const fn new() -> Self {
        Workspace {
            values: [0.0; S],
            values_scratch: [0.0; S],
            adjoint: [0.0; S],
            adjoint_scratch: [0.0; S],
            q: [[0.0; A]; S],
            grad_state_action: [[0.0; A]; S],
            reward: [[0.0; A]; S],
            grad_reward: [[0.0; A]; S],
            policy: [0; S],
        }
    }

    /// Borrows it as a [`WorkspaceMut`], keeping the warm starts.
    pub fn view(&mut self) -> WorkspaceMut<'_> {
        WorkspaceMut {
            num_states: S,
            num_actions: A,
            values: &mut self.values,
            values_scratch: &mut self.values_scratch,
            q: self.q.as_flattened_mut(),
            grad_state_action: self.grad_state_action.as_flattened_mut(),
            adjoint: &mut self.adjoint,
            adjoint_scratch: &mut self.adjoint_scratch,
            reward: self.reward.as_flattened_mut(),
            grad_reward: self.grad_reward.as_flattened_mut(),
            policy: &mut self.policy,
            rows: None,
        }
    }
}

impl<const S: usize, const A: usize> Default for Workspace<S, A> {
    fn default() -> Self {
        Self::new()
    }
}
