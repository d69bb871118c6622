//! Owned memory for the core's borrowed buffers: a solve workspace sized for an MDP
//! ([`HostWorkspace`]) and everything one active learner needs ([`LearnerMemory`]).

use active_irl_core::WorkspaceMut;
use active_irl_core::active::ActiveBuffers;
use active_irl_core::entropy::PosteriorSummary;

/// The largest demonstration the loop keeps (initial pairs plus answers).
pub const DEMO_CAPACITY: usize = 4096;

/// Owned workspace buffers sized for an MDP.
pub struct HostWorkspace {
    num_states: usize,
    num_actions: usize,
    floats: Vec<f32>,
    bytes: Vec<u8>,
}

impl HostWorkspace {
    /// Buffers for `S` states and `A` actions.
    pub fn new(num_states: usize, num_actions: usize) -> Self {
        HostWorkspace {
            num_states,
            num_actions,
            floats: vec![0.0; WorkspaceMut::f32_len(num_states, num_actions)],
            bytes: vec![0; WorkspaceMut::u8_len(num_states)],
        }
    }

    /// Borrows them (zeroed: a cold start).
    pub fn view(&mut self) -> WorkspaceMut<'_> {
        WorkspaceMut::from_slices(
            self.num_states,
            self.num_actions,
            &mut self.floats,
            &mut self.bytes,
        )
        .expect("sized by WorkspaceMut::f32_len and u8_len")
    }
}

/// Owned memory for one learner, sized for the MDP, the model and the settings.
pub struct LearnerMemory {
    ws: (Vec<f32>, Vec<u8>),
    proposal: (Vec<f32>, Vec<u8>),
    params: Vec<f32>,
    summary: Vec<f32>,
    probs: Vec<f32>,
    mean: Vec<f32>,
    entropy: Vec<f32>,
    policy: Vec<u8>,
    queries: Vec<u16>,
    dims: (usize, usize, usize, usize, usize),
}

impl LearnerMemory {
    /// Memory for `S` states, `A` actions, `P` parameters, `K` bins, a reward of
    /// `reward_len` numbers and `q` queries per iteration.
    pub fn new(s: usize, a: usize, p: usize, k: usize, reward_len: usize, q: usize) -> Self {
        let ws = || {
            (
                vec![0.0; WorkspaceMut::f32_len(s, a)],
                vec![0; WorkspaceMut::u8_len(s)],
            )
        };
        LearnerMemory {
            ws: ws(),
            proposal: ws(),
            params: vec![0.0; 4 * p],
            summary: vec![0.0; PosteriorSummary::required_len(s, a, k, reward_len)],
            probs: vec![0.0; s * a],
            mean: vec![0.0; s * a],
            entropy: vec![0.0; s],
            policy: vec![0; s],
            queries: vec![0; q],
            dims: (s, a, p, k, reward_len),
        }
    }

    /// The buffers, with `theta` set to `start`.
    pub fn buffers(&mut self, start: &[f32]) -> Result<ActiveBuffers<'_>, active_irl_core::Error> {
        let (s, a, p, k, reward_len) = self.dims;
        let (theta, rest) = self.params.split_at_mut(p);
        let (grad, rest) = rest.split_at_mut(p);
        let (trial, proposal_theta) = rest.split_at_mut(p);
        if start.len() != p {
            return Err(active_irl_core::Error::Shape {
                field: active_irl_core::Field::Theta,
                expected: p,
                got: start.len(),
            });
        }
        theta.copy_from_slice(start);
        Ok(ActiveBuffers {
            ws: WorkspaceMut::from_slices(s, a, &mut self.ws.0, &mut self.ws.1)?,
            proposal: WorkspaceMut::from_slices(s, a, &mut self.proposal.0, &mut self.proposal.1)?,
            theta,
            grad,
            trial,
            proposal_theta,
            summary: PosteriorSummary::new_checked(s, a, k, reward_len, &mut self.summary)?,
            policy_probs: &mut self.probs,
            mean_policy: &mut self.mean,
            entropy: &mut self.entropy,
            learned_policy: &mut self.policy,
            queries: &mut self.queries,
        })
    }
}
