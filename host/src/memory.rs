//! Owned memory for the core's borrowed buffers: a solve workspace sized for an MDP
//! ([`HostWorkspace`]) and everything one active learner needs ([`LearnerMemory`]).

use active_irl_core::StateId;
use active_irl_core::active::ActiveBuffers;
use active_irl_core::posterior::PosteriorBuffers;
use active_irl_core::solve::PolicyRows;
use active_irl_core::summary::PosteriorSummary;
use active_irl_core::{MapOptions, Pair, WorkspaceMut};
use heapless::vec::VecView;

/// The largest demonstration the loop keeps (initial pairs plus answers).
pub const DEMO_CAPACITY: usize = 4096;

/// Owned workspace buffers sized for an MDP, with the policy rows lent to the workspace
/// ([`WorkspaceMut::with_policy_rows`]).
pub struct HostWorkspace {
    num_states: usize,
    num_actions: usize,
    floats: Vec<f32>,
    bytes: Vec<u8>,
    rows: Box<PolicyRows>,
}

impl HostWorkspace {
    /// Buffers for `S` states and `A` actions.
    pub fn new(num_states: usize, num_actions: usize) -> Self {
        HostWorkspace {
            num_states,
            num_actions,
            floats: vec![0.0; WorkspaceMut::f32_len(num_states, num_actions)],
            bytes: vec![0; WorkspaceMut::u8_len(num_states)],
            rows: Box::default(),
        }
    }

    /// Borrows them (zeroed: a cold start).
    pub fn try_view(&mut self) -> Result<WorkspaceMut<'_>, active_irl_core::Error> {
        let ws = WorkspaceMut::from_slices(
            self.num_states,
            self.num_actions,
            &mut self.floats,
            &mut self.bytes,
        )?;
        Ok(ws.with_policy_rows(&mut *self.rows))
    }
}

/// Owned memory for one posterior step ([`PosteriorBuffers`]): two workspaces, the four
/// parameter vectors, the MAP's L-BFGS pairs (for the default MAP memory) and the summary,
/// sized for `S` states, `A` actions, `P` parameters, `K`
/// bins and a reward of `reward_len` numbers.
pub struct StepMemory {
    ws: HostWorkspace,
    proposal: HostWorkspace,
    params: Vec<f32>,
    pairs: Vec<f32>,
    summary: Vec<f32>,
    dims: (usize, usize, usize, usize, usize),
}

impl StepMemory {
    /// Memory for `S` states, `A` actions, `P` parameters, `K` bins and a reward of
    /// `reward_len` numbers.
    pub fn new(s: usize, a: usize, p: usize, k: usize, reward_len: usize) -> Self {
        StepMemory {
            ws: HostWorkspace::new(s, a),
            proposal: HostWorkspace::new(s, a),
            params: vec![0.0; 4 * p],
            pairs: vec![0.0; 2 * MapOptions::DEFAULT.memory as usize * p],
            summary: vec![0.0; PosteriorSummary::required_len(s, a, k, reward_len)],
            dims: (s, a, p, k, reward_len),
        }
    }

    /// The buffers (workspaces cold), with `theta` set to `start`; no MAP policy and no
    /// sample buffers.
    pub fn buffers(
        &mut self,
        start: &[f32],
    ) -> Result<PosteriorBuffers<'_, WorkspaceMut<'_>>, active_irl_core::Error> {
        self.buffers_with(start, &mut [], &mut [])
    }

    /// The buffers with a MAP policy buffer (`S`, or empty) and a sample buffer (`N P`, or
    /// empty).
    pub fn buffers_with<'m>(
        &'m mut self,
        start: &[f32],
        map_policy: &'m mut [u8],
        thetas: &'m mut [f32],
    ) -> Result<PosteriorBuffers<'m, WorkspaceMut<'m>>, active_irl_core::Error> {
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
        let (solution, proposal) = (self.ws.try_view()?, self.proposal.try_view()?);
        let summary = PosteriorSummary::new_checked(s, a, k, reward_len, &mut self.summary)?;
        Ok(
            PosteriorBuffers::new(solution, proposal, theta, proposal_theta, summary)
                .with_map(grad, trial, &mut self.pairs)
                .with_map_policy(map_policy)
                .with_thetas(thetas),
        )
    }
}

/// Owned memory for one learner, sized for the MDP, the model and the settings.
pub struct LearnerMemory {
    step: StepMemory,
    mean: Vec<f32>,
    entropy: Vec<f32>,
    scores: Vec<f32>,
    policy: Vec<u8>,
    queries: Vec<StateId>,
    thetas: Vec<f32>,
    log_weights: Vec<f32>,
    value_losses: Vec<f32>,
    sample_policies: Vec<f32>,
    num_params: usize,
}

impl LearnerMemory {
    /// Memory for `S` states, `A` actions, `P` parameters, `K` bins, a reward of
    /// `reward_len` numbers and `q` queries per iteration.
    pub fn new(s: usize, a: usize, p: usize, k: usize, reward_len: usize, q: usize) -> Self {
        LearnerMemory {
            step: StepMemory::new(s, a, p, k, reward_len),
            mean: vec![0.0; s * a],
            entropy: vec![0.0; s],
            scores: vec![0.0; s],
            policy: vec![0; s],
            queries: vec![0; q],
            thetas: Vec::new(),
            log_weights: Vec::new(),
            value_losses: Vec::new(),
            sample_policies: Vec::new(),
            num_params: p,
        }
    }

    /// Also keeps the parameters of each of the `samples` posterior samples of an iteration.
    pub fn keep_samples(mut self, samples: usize) -> Self {
        self.thetas = vec![0.0; samples * self.num_params];
        self
    }

    /// Also keeps each of the `samples` posterior samples' log weight and value losses (`N`
    /// and `N S` numbers): what the value-at-risk criterion reads.
    pub fn keep_losses(mut self, samples: usize) -> Self {
        let s = self.policy.len();
        self.log_weights = vec![0.0; samples];
        self.value_losses = vec![0.0; samples * s];
        self
    }

    /// Also keeps each of the `samples` posterior samples' Boltzmann policy (`N S A`
    /// numbers): what PAC-EIG reads.
    pub fn keep_policies(mut self, samples: usize) -> Self {
        self.sample_policies = vec![0.0; samples * self.mean.len()];
        self
    }

    /// The buffers, with `theta` set to `start` and the demonstration `demo`.
    pub fn buffers<'m>(
        &'m mut self,
        start: &[f32],
        demo: &'m mut VecView<Pair>,
    ) -> Result<ActiveBuffers<'m, WorkspaceMut<'m>>, active_irl_core::Error> {
        let posterior = self
            .step
            .buffers_with(start, &mut self.policy, &mut self.thetas)?
            .with_log_weights(&mut self.log_weights)
            .with_value_losses(&mut self.value_losses)
            .with_sample_policies(&mut self.sample_policies);
        Ok(ActiveBuffers {
            posterior,
            mean_policy: &mut self.mean,
            entropy: &mut self.entropy,
            scores: &mut self.scores,
            queries: &mut self.queries,
            demonstration: demo,
        })
    }
}
