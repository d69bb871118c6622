//! The posterior step of both algorithms: one function, [`estimate`], that the active loop,
//! the host's `posterior` and `query` commands and every experiment call.
//!
//! - Algorithm 1 ([`Inference::PolicyWalk`]): the PolicyWalk chain from `theta` (the last
//!   iteration's state, or a start inside the box), `burn_in` steps then `N` samples
//!   `thinning` steps apart; the chain's final state is left in `theta`.
//! - Algorithm 2 ([`Inference::Local`]): the MAP by projected gradient ascent from `theta`
//!   (warm-started from the last iteration's MAP), left in `theta` (and its solution in
//!   `solution`), then `N` points of the local sampler around it, each solved near the MAP's
//!   solution (into `proposal`) and weighted by `prior x likelihood / proposal`.
//!
//! Every sample streams into the [`PosteriorSummary`] of the buffers (and, when given, its
//! parameters and log weight into the optional sample buffers). The result carries a
//! [`Cost`] record that counts solves, value iterations, policy evaluations, sweeps, gradients
//! and line-search trials apart.

use rand_core::Rng;

use crate::error::{Error, Field, check_finite, check_len};
use crate::likelihood::{Cost, Likelihood, LikelihoodGradient, LogPosterior, Prior};
use crate::map::{MapBuffers, MapIterate, MapOptions, MapState, MapStatus};
use crate::observe::Observer;
use crate::sampler::{
    LocalOptions, LocalReport, LocalSampler, PolicyWalk, SampleSink, WalkIterate, WalkOptions,
    WalkReport,
};
use crate::solve::LentPolicyRows;
use crate::summary::PosteriorSummary;
use crate::workspace::WorkspaceMut;

/// How the posterior is estimated.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Inference {
    /// Algorithm 1: PolicyWalk MCMC, `samples` kept samples; the chain carries over from one
    /// estimate to the next through `theta`.
    PolicyWalk {
        /// Grid step, burn-in and thinning.
        walk: WalkOptions,
        /// The number of kept samples `N`.
        samples: u32,
    },
    /// Algorithm 2: the MAP by gradient ascent (warm-started from `theta`), then `samples`
    /// points of the local sampler around it.
    Local {
        /// The gradient ascent's settings.
        map: MapOptions,
        /// The local sampler's settings.
        local: LocalOptions,
        /// The number of samples `N`.
        samples: u32,
    },
}

impl Inference {
    /// Algorithm 2 as the host's `--method local` and the firmware example run it:
    /// [`MapOptions::DEFAULT`], [`LocalOptions::DEFAULT`], `samples` samples.
    pub const fn local(samples: u32) -> Self {
        Inference::Local {
            map: MapOptions::DEFAULT,
            local: LocalOptions::DEFAULT,
            samples,
        }
    }

    /// Algorithm 1 as the host's `--method mcmc` runs it: [`WalkOptions::DEFAULT`], `samples`
    /// samples.
    pub const fn policy_walk(samples: u32) -> Self {
        Inference::PolicyWalk {
            walk: WalkOptions::DEFAULT,
            samples,
        }
    }

    /// The number of samples `N`.
    pub fn samples(&self) -> u32 {
        match *self {
            Inference::PolicyWalk { samples, .. } | Inference::Local { samples, .. } => samples,
        }
    }
}

/// Whether the step samples at all.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Sampling {
    /// Draw the `N` samples.
    Full,
    /// For Algorithm 2, the MAP alone: the summary gets the MAP's solution as its one sample
    /// (what a criterion that ignores the posterior needs, at no sampler cost). Algorithm 1
    /// always samples (its estimate of the policy is the posterior mean).
    MapOnly,
}

/// The caller's memory of the posterior step. Lengths: `theta`, `grad`, `trial`,
/// `proposal_theta`: `P`; `map_policy`: empty, or `S`; `thetas`: empty, or `N P`;
/// `log_weights`: empty, or `N`; `value_losses`: empty, or `N S` (with `map_policy`).
///
/// An owned [`LearnerStorage`](crate::storage::LearnerStorage) lends all of it for the
/// tabular likelihood's workspaces. Over other memory (`Vec`s on a host, another
/// likelihood's solutions), build it with [`new`](Self::new), which takes what both
/// algorithms use, and add the rest with the `with_` methods:
///
/// ```
/// use active_irl_core::posterior::PosteriorBuffers;
/// use active_irl_core::summary::PosteriorSummary;
///
/// // A likelihood whose solution is its own type (here a stand-in), 3 parameters, 4 states.
/// #[derive(Default)]
/// struct Solution;
/// let (mut theta, mut proposal_theta) = ([0.5f32; 3], [0f32; 3]);
/// let mut summary = [0f32; PosteriorSummary::required_len(4, 2, 10, 0)];
/// let summary = PosteriorSummary::new_checked(4, 2, 10, 0, &mut summary)?;
/// // Enough for PolicyWalk (Algorithm 1); Algorithm 2 needs `with_map` too.
/// let (mut grad, mut trial) = ([0f32; 3], [0f32; 3]);
/// let mut pairs = [0f32; active_irl_core::map::pairs_len(3, 8)];
/// let buffers = PosteriorBuffers::new(Solution, Solution, &mut theta, &mut proposal_theta, summary)
///     .with_map(&mut grad, &mut trial, &mut pairs);
/// assert_eq!(buffers.theta, &[0.5; 3]);
/// # Ok::<(), active_irl_core::Error>(())
/// ```
#[derive(Debug)]
pub struct PosteriorBuffers<'b, W> {
    /// The main solution (the MAP's; the chain's first), and the warm start of every solve.
    pub solution: W,
    /// The second solution of PolicyWalk's proposals (unused by Algorithm 2).
    pub proposal: W,
    /// The current `theta`: the start on entry, the MAP (Algorithm 2) or the chain's last
    /// state (Algorithm 1) on return.
    pub theta: &'b mut [f32],
    /// The gradient (MAP).
    pub grad: &'b mut [f32],
    /// The line-search trial point (MAP) and the local sampler's point.
    pub trial: &'b mut [f32],
    /// The MAP's L-BFGS pairs ([`crate::map::pairs_len`] of `P` and the MAP options' memory;
    /// Algorithm 2 only).
    pub map_pairs: &'b mut [f32],
    /// The chain's proposal (Algorithm 1).
    pub proposal_theta: &'b mut [f32],
    /// The greedy policy of the MAP's solution (Algorithm 2), taken before the sampler reuses
    /// the solution (empty: not kept).
    pub map_policy: &'b mut [u8],
    /// The streaming summary of the samples.
    pub summary: PosteriorSummary<'b>,
    /// Each sample's parameters, row-major `N x P` (empty: not kept).
    pub thetas: &'b mut [f32],
    /// Each sample's unnormalised log weight (empty: not kept).
    pub log_weights: &'b mut [f32],
    /// Each sample's value loss of the MAP's greedy policy (`map_policy`, which must then be
    /// given): row-major `N x S`, see [`SampleSink::with_value_losses`] (empty: not kept).
    pub value_losses: &'b mut [f32],
    /// Each sample's Boltzmann policy, row-major `N x S A`, see
    /// [`SampleSink::with_policies`] (empty: not kept).
    pub sample_policies: &'b mut [f32],
}

impl<'b> PosteriorBuffers<'b, WorkspaceMut<'b>> {
    /// Lends each of the two workspaces a [`PolicyRows`](crate::solve::PolicyRows) (5.3 KiB each by default, for an MDP of at most
    /// [`POLICY_ROWS_STATES`](crate::solve::POLICY_ROWS_STATES) states) through
    /// [`WorkspaceMut::with_policy_rows`]: each solve near the other solution then starts from
    /// its rows (the same bits), and none copies the rows into its own stack frame.
    pub fn with_policy_rows(
        self,
        solution: &'b mut LentPolicyRows,
        proposal: &'b mut LentPolicyRows,
    ) -> Self {
        PosteriorBuffers {
            solution: self.solution.with_policy_rows(solution),
            proposal: self.proposal.with_policy_rows(proposal),
            ..self
        }
    }
}

impl<'b, W> PosteriorBuffers<'b, W> {
    /// The buffers that both algorithms use: the two solutions, `theta` (the start) and the
    /// chain's `proposal_theta` (`P` each), and the summary. Nothing else is kept: the MAP's
    /// buffers, the MAP policy and the sample buffers are empty until given.
    pub fn new(
        solution: W,
        proposal: W,
        theta: &'b mut [f32],
        proposal_theta: &'b mut [f32],
        summary: PosteriorSummary<'b>,
    ) -> Self {
        PosteriorBuffers {
            solution,
            proposal,
            theta,
            grad: &mut [],
            trial: &mut [],
            map_pairs: &mut [],
            proposal_theta,
            map_policy: &mut [],
            summary,
            thetas: &mut [],
            log_weights: &mut [],
            value_losses: &mut [],
            sample_policies: &mut [],
        }
    }

    /// The MAP's memory (Algorithm 2): the gradient and the trial point (`P` each) and the
    /// L-BFGS pairs ([`crate::map::pairs_len`]).
    pub fn with_map(
        mut self,
        grad: &'b mut [f32],
        trial: &'b mut [f32],
        map_pairs: &'b mut [f32],
    ) -> Self {
        self.grad = grad;
        self.trial = trial;
        self.map_pairs = map_pairs;
        self
    }

    /// Keeps the greedy policy of the MAP's solution (`S`): the learner's policy, and what
    /// the value losses are measured against.
    pub fn with_map_policy(mut self, map_policy: &'b mut [u8]) -> Self {
        self.map_policy = map_policy;
        self
    }

    /// Keeps each sample's parameters (`N P`, row-major).
    pub fn with_thetas(mut self, thetas: &'b mut [f32]) -> Self {
        self.thetas = thetas;
        self
    }

    /// Keeps each sample's unnormalised log weight (`N`).
    pub fn with_log_weights(mut self, log_weights: &'b mut [f32]) -> Self {
        self.log_weights = log_weights;
        self
    }

    /// Keeps each sample's Boltzmann policy (`N S A`, row-major).
    pub fn with_sample_policies(mut self, sample_policies: &'b mut [f32]) -> Self {
        self.sample_policies = sample_policies;
        self
    }

    /// Keeps each sample's value losses of the MAP policy (`N S`, row-major; needs
    /// [`with_map_policy`](Self::with_map_policy)).
    pub fn with_value_losses(mut self, value_losses: &'b mut [f32]) -> Self {
        self.value_losses = value_losses;
        self
    }
}

/// Sees the iterates of the posterior step: the MAP's steps, the chain's steps. Both hooks
/// default to nothing; `()` is the no-op observer.
pub trait StepObserver {
    /// Once, at the MAP's start (Algorithm 2): the solved start point.
    fn map_start(&mut self, iterate: &MapIterate) {
        let _ = iterate;
    }
    /// After each accepted MAP step (Algorithm 2).
    fn map_step(&mut self, iterate: &MapIterate) {
        let _ = iterate;
    }
    /// After each PolicyWalk step (Algorithm 1).
    fn walk_step(&mut self, iterate: &WalkIterate) {
        let _ = iterate;
    }
}

impl StepObserver for () {}

struct MapHook<'o, O: ?Sized>(&'o mut O);
impl<O: StepObserver + ?Sized> Observer<MapIterate> for MapHook<'_, O> {
    fn observe(&mut self, iterate: &MapIterate) {
        self.0.map_step(iterate);
    }
}

struct WalkHook<'o, O: ?Sized>(&'o mut O);
impl<O: StepObserver + ?Sized> Observer<WalkIterate> for WalkHook<'_, O> {
    fn observe(&mut self, iterate: &WalkIterate) {
        self.0.walk_step(iterate);
    }
}

/// What one posterior step did.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Estimate {
    /// The log-likelihood at the final `theta` (the MAP's, or the chain's last state's).
    pub log_likelihood: f32,
    /// How the MAP ended (Algorithm 2).
    pub map_status: Option<MapStatus>,
    /// Accepted MAP steps (Algorithm 2).
    pub map_iterations: u32,
    /// The chain's counts (Algorithm 1).
    pub walk: Option<WalkReport>,
    /// The local sampler's counts (Algorithm 2 with [`Sampling::Full`]).
    pub local: Option<LocalReport>,
    /// Everything spent, the MAP's and the sampler's.
    pub cost: Cost,
}

impl Estimate {
    /// PolicyWalk's acceptance rate (0 for Algorithm 2).
    pub fn acceptance(&self) -> f32 {
        self.walk.map_or(0.0, |w| w.acceptance())
    }
}

/// Checks the buffers of one algorithm against the likelihood (`theta` and, for the MAP,
/// `grad` and `trial`, or for the chain `proposal_theta`), and clears the summary.
fn prepare<L: Likelihood<W>, W>(
    likelihood: &L,
    buffers: &mut PosteriorBuffers<'_, W>,
    map: bool,
) -> Result<(), Error> {
    let p = likelihood.num_params();
    let b = &*buffers;
    let others = if map {
        [&*b.grad, &*b.trial]
    } else {
        [&*b.proposal_theta, &*b.proposal_theta]
    };
    for buffer in [&*b.theta].into_iter().chain(others) {
        check_len(Field::Theta, buffer, p)?;
    }
    check_finite(Field::Theta, buffers.theta)?;
    let (s, a) = (likelihood.num_states(), likelihood.num_actions());
    if !buffers.map_policy.is_empty() {
        check_len(Field::Policy, buffers.map_policy, s)?;
    }
    if buffers.summary.num_states() != s || buffers.summary.num_actions() != a {
        return Err(Error::Shape {
            field: Field::NumStates,
            expected: s,
            got: buffers.summary.num_states(),
        });
    }
    buffers.summary.clear();
    Ok(())
}

/// One posterior step: clears the summary, then runs Algorithm 1's chain
/// ([`estimate_walk`]) or Algorithm 2's MAP and local sampler (see the module docs),
/// streaming every sample into the summary.
pub fn estimate<L, P, W, R, O>(
    posterior: LogPosterior<'_, L, P>,
    inference: &Inference,
    sampling: Sampling,
    buffers: &mut PosteriorBuffers<'_, W>,
    rng: &mut R,
    observer: &mut O,
) -> Result<Estimate, Error>
where
    L: LikelihoodGradient<W>,
    P: Prior,
    R: Rng + ?Sized,
    O: StepObserver + ?Sized,
{
    let (map, local, samples) = match *inference {
        Inference::PolicyWalk { walk, samples } => {
            return estimate_walk(posterior, walk, samples, buffers, rng, observer);
        }
        Inference::Local {
            map,
            local,
            samples,
        } => (map, local, samples as usize),
    };
    let likelihood = posterior.likelihood();
    let b = buffers;
    let mut estimate = estimate_map(posterior, map, b, observer)?;
    let mut sink = SampleSink::new(&mut b.summary)
        .with_thetas(b.thetas)
        .with_log_weights(b.log_weights)
        .with_value_losses(b.value_losses, b.map_policy)
        .with_policies(b.sample_policies);
    match sampling {
        Sampling::MapOnly => {
            sink.record(likelihood, &b.solution, b.theta, 0.0)?;
        }
        Sampling::Full => {
            let mut sampler = LocalSampler::new_checked(
                posterior,
                b.theta,
                local,
                &b.solution,
                &mut b.proposal,
                b.trial,
            )?;
            let report = sampler.run(rng, samples, &mut sink)?;
            estimate.cost += report.cost;
            estimate.local = Some(report);
        }
    }
    Ok(estimate)
}

/// Algorithm 2's MAP: checks the buffers and clears the summary, runs the gradient ascent
/// from `theta` (left at the MAP, its solution in `solution`), keeps the MAP's greedy policy
/// when `map_policy` is given, and returns the estimate so far (no sampler counts).
fn estimate_map<L, P, W, O>(
    posterior: LogPosterior<'_, L, P>,
    map: MapOptions,
    b: &mut PosteriorBuffers<'_, W>,
    observer: &mut O,
) -> Result<Estimate, Error>
where
    L: LikelihoodGradient<W>,
    P: Prior,
    O: StepObserver + ?Sized,
{
    let likelihood = posterior.likelihood();
    prepare(likelihood, b, true)?;
    let (log_likelihood, map_status, map_iterations, map_cost, swapped) = {
        let mut state = MapState::new_checked(
            posterior,
            map,
            MapBuffers {
                solution: &mut b.solution,
                spare: &mut b.proposal,
                theta: b.theta,
                grad: b.grad,
                trial: b.trial,
                pairs: b.map_pairs,
            },
        )?;
        observer.map_start(&state.iterate());
        let status = state.run(&mut MapHook(&mut *observer))?;
        (
            state.log_likelihood(),
            status,
            state.iterations(),
            state.cost(),
            state.is_swapped(),
        )
    };
    // Keep the MAP's solution in `solution` (the next MAP's warm start); `proposal` is then
    // free for the sampler's points.
    if swapped {
        core::mem::swap(&mut b.solution, &mut b.proposal);
    }
    if !b.map_policy.is_empty() {
        let greedy = likelihood.greedy_policy(&b.solution);
        check_len(Field::Policy, greedy, likelihood.num_states())?;
        // Both of length `S` (checked here and in `prepare`): a copy without a length
        // assertion.
        crate::error::copy_checked(b.map_policy, greedy);
    }
    Ok(Estimate {
        log_likelihood,
        map_status: Some(map_status),
        map_iterations,
        walk: None,
        local: None,
        cost: map_cost,
    })
}

/// Algorithm 1's posterior step, which needs no gradient: clears the summary, runs the
/// PolicyWalk chain from `buffers.theta` (inside the prior's box) for `walk.burn_in` steps
/// and then `samples` samples `walk.thinning` steps apart, and leaves the chain's last state
/// in `buffers.theta`. Uses `solution`, `proposal`, `theta`, `proposal_theta`, the summary
/// and the optional sample buffers (`grad`, `trial` and `map_policy` are not touched).
pub fn estimate_walk<L, P, W, R, O>(
    posterior: LogPosterior<'_, L, P>,
    walk: WalkOptions,
    samples: u32,
    buffers: &mut PosteriorBuffers<'_, W>,
    rng: &mut R,
    observer: &mut O,
) -> Result<Estimate, Error>
where
    L: Likelihood<W>,
    P: Prior,
    R: Rng + ?Sized,
    O: StepObserver + ?Sized,
{
    let b = buffers;
    prepare(posterior.likelihood(), b, false)?;
    let mut sink = SampleSink::new(&mut b.summary)
        .with_thetas(b.thetas)
        .with_log_weights(b.log_weights)
        .with_value_losses(b.value_losses, b.map_policy)
        .with_policies(b.sample_policies);
    let (report, log_likelihood) = {
        let mut chain = PolicyWalk::new_checked(
            posterior,
            walk.step,
            &mut b.solution,
            &mut b.proposal,
            b.theta,
            b.proposal_theta,
        )?;
        let report = chain.sample(
            rng,
            walk,
            samples as usize,
            &mut sink,
            &mut WalkHook(&mut *observer),
        )?;
        (report, chain.log_likelihood())
    };
    // The chain's state is in `theta` or, after an odd number of accepted proposals, in
    // `proposal_theta`.
    if report.accepted % 2 == 1 {
        // Both of length `P` (checked in `prepare`): a copy without a length assertion.
        crate::error::copy_checked(b.theta, b.proposal_theta);
    }
    Ok(Estimate {
        log_likelihood,
        map_status: None,
        map_iterations: 0,
        walk: Some(report),
        local: None,
        cost: report.cost,
    })
}
