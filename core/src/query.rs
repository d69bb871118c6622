//! Query criteria: which states to ask the expert about next.
//!
//! A [`Criterion`] scores every state from the posterior of one iteration (a
//! [`PosteriorView`]: the streamed [`PosteriorSummary`], `Hbar`, the mean policy, the
//! learner's policy, the demonstration and, when kept, each sample's weight and value losses)
//! and selects the `q` distinct states to ask. The criteria:
//!
//! - [`Entropy`], the paper's (eq. 11): the largest `Hbar(x)`;
//! - [`InformationGain`] (BALD; the action-query form of the expected information gain of
//!   Bayesian active IRL): the mutual information between the expert's answer at `x` and the
//!   reward, `H(mean_theta pi_theta(x, .)) - mean_theta H(pi_theta(x, .))`;
//! - [`ValueAtRisk`] (Brown, Cui and Niekum, CoRL 2018, ActiveVaR, in its action-query
//!   form): the largest `alpha`-quantile over the posterior samples of the value lost by
//!   following the learner's current action, `V_theta(x) - Q_theta(x, pi_L(x))`;
//! - [`Variance`]: the largest posterior variance of the policy at `x`, summed over the
//!   actions, `sum_a Var_theta[pi_theta(x, a)]`;
//! - [`Random`], the baseline, and [`Fresh`], uniformly among the states that have no pair in
//!   the demonstration yet (plain random once every state has one).
//!
//! [`trajectory_scores`] turns any criterion's state scores into those of trajectory
//! queries (a start state, then `H` steps of the expert): the expected sum of the scores
//! over the states the trajectory visits.
//!
//! [`Strategy`] chooses among them at run time. Each selects in batches (the top `q` distinct
//! states, ties at the cut drawn with the seeded generator) and allocates nothing.
//!
//! The selection helpers are public so that other loops reuse them: [`top_states`] (the `q`
//! largest scores, ties to the lowest index), [`select_top`] (the same, but the slots left
//! among the states tied at the cut are drawn uniformly with the seeded generator, so a
//! collapsed posterior with `Hbar = 0` everywhere asks random states rather than 0, 1, 2,
//! ...), [`fill_from_ties`] and [`random_distinct`]. Nothing allocates.
//!
//! Each has an `_among` form that selects only among the states a caller's predicate accepts
//! ([`Criterion::select_among`], [`select_top_among`], ...): the learner leaves out the states
//! where no answer can inform (every action alike:
//! [`Likelihood::uninformative_state`],
//! their scores set to 0 by [`zero_scores`]) and those the caller excludes, and asks fewer
//! when fewer are askable. With every state askable the draws are the plain forms', bit for
//! bit.

use rand_core::Rng;

use crate::error::{Error, Field, check_len};
use crate::likelihood::Likelihood;
use crate::mdp::{Pair, StateId};
use crate::random;
use crate::summary::{PosteriorSummary, shannon};

mod losses;
mod trajectory;

pub use losses::{ActionGap, PacEig, ValueAtRisk};
pub use trajectory::{next_state, trajectory_scores};

/// What a criterion sees of one iteration's posterior.
#[derive(Clone, Copy, Debug)]
pub struct PosteriorView<'a> {
    /// The streamed summary of the weighted samples.
    pub summary: &'a PosteriorSummary<'a>,
    /// `Hbar(x)` (eq. 11), `S` numbers.
    pub entropy: &'a [f32],
    /// The posterior mean policy `pi_D(x, a)` (eq. 3), `S A` numbers.
    pub mean_policy: &'a [f32],
    /// The learner's current policy (`S` actions).
    pub learned_policy: &'a [u8],
    /// The demonstration so far.
    pub demonstration: &'a [Pair],
    /// Each sample's unnormalised log weight (`N`; empty when not kept: equal weights).
    pub log_weights: &'a [f32],
    /// Each sample's value loss of the learner's policy at the time of sampling (`N x S`,
    /// sample-major; empty when not kept).
    pub value_losses: &'a [f32],
    /// Each sample's Boltzmann policy `pi_i(x, a)` (`N x S A`, sample-major; empty when not
    /// kept).
    pub sample_policies: &'a [f32],
}

/// A query criterion: scores the states, then selects the queries.
pub trait Criterion {
    /// Whether the criterion looks at the posterior samples at all. When it does not, the
    /// loop skips Algorithm 2's local sampler (the summary is the MAP alone).
    fn uses_posterior(&self) -> bool {
        true
    }

    /// Whether the criterion reads the view's `value_losses` as each sample's expected value
    /// differences of the learner's policy ([`Likelihood::value_differences`]) rather than
    /// its one-step losses; the loop turns the losses before it scores. The default: no.
    ///
    /// [`Likelihood::value_differences`]: crate::likelihood::Likelihood::value_differences
    fn reads_value_differences(&self) -> bool {
        false
    }

    /// Writes a score per state into `out` (length `S`): the larger, the more worth asking.
    fn scores(&mut self, view: &PosteriorView<'_>, out: &mut [f32]) -> Result<(), Error>;

    /// Writes `out.len()` distinct states chosen from `scores` into `out`:
    /// [`select_among`](Self::select_among) with every state askable.
    fn select<R: Rng + ?Sized>(
        &mut self,
        scores: &[f32],
        out: &mut [StateId],
        rng: &mut R,
    ) -> Result<(), Error> {
        self.select_among(scores, |_| true, out, rng).map(|_| ())
    }

    /// Writes distinct states chosen from `scores` among those `askable` accepts into the
    /// start of `out` and returns how many: `out.len()`, or fewer when fewer states are
    /// askable (0 when none is). The default takes the largest scores with the ties at the
    /// cut drawn uniformly ([`select_top_among`]). With every state askable the draws are
    /// those of [`select`](Self::select), bit for bit.
    ///
    /// Errors: [`Error::Count`] unless `1 <= out.len() <= scores.len()` and `scores.len()` is at
    /// most [`MAX_STATE_ID`](crate::MAX_STATE_ID).
    fn select_among<R: Rng + ?Sized, F: Fn(usize) -> bool>(
        &mut self,
        scores: &[f32],
        askable: F,
        out: &mut [StateId],
        rng: &mut R,
    ) -> Result<usize, Error> {
        select_top_among(scores, askable, out, rng)
    }
}

impl<C: Criterion + ?Sized> Criterion for &mut C {
    fn uses_posterior(&self) -> bool {
        (**self).uses_posterior()
    }
    fn reads_value_differences(&self) -> bool {
        (**self).reads_value_differences()
    }
    fn scores(&mut self, view: &PosteriorView<'_>, out: &mut [f32]) -> Result<(), Error> {
        (**self).scores(view, out)
    }
    fn select<R: Rng + ?Sized>(
        &mut self,
        scores: &[f32],
        out: &mut [StateId],
        rng: &mut R,
    ) -> Result<(), Error> {
        (**self).select(scores, out, rng)
    }
    fn select_among<R: Rng + ?Sized, F: Fn(usize) -> bool>(
        &mut self,
        scores: &[f32],
        askable: F,
        out: &mut [StateId],
        rng: &mut R,
    ) -> Result<usize, Error> {
        (**self).select_among(scores, askable, out, rng)
    }
}

/// The paper's criterion (eqs. 10-11): `Hbar(x) = (1/|A|) sum_a H(mu_xa)`, the mean over the
/// actions of the entropy of the binned posterior distribution of `pi(x, a)`; the states of
/// largest `Hbar` are asked.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Entropy;

impl Criterion for Entropy {
    fn scores(&mut self, view: &PosteriorView<'_>, out: &mut [f32]) -> Result<(), Error> {
        check_len(Field::Buffer, out, view.entropy.len())?;
        out.copy_from_slice(view.entropy);
        Ok(())
    }
}

/// The baseline: distinct states drawn uniformly, whatever the posterior.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Random;

impl Criterion for Random {
    fn uses_posterior(&self) -> bool {
        false
    }

    fn scores(&mut self, _view: &PosteriorView<'_>, out: &mut [f32]) -> Result<(), Error> {
        out.fill(0.0);
        Ok(())
    }

    fn select_among<R: Rng + ?Sized, F: Fn(usize) -> bool>(
        &mut self,
        scores: &[f32],
        askable: F,
        out: &mut [StateId],
        rng: &mut R,
    ) -> Result<usize, Error> {
        check_selection(scores.len(), out)?;
        let count = out.len().min(count_askable(scores.len(), &askable));
        let out = out.get_mut(..count).unwrap_or_default();
        random_distinct_among(scores.len(), askable, out, 0, rng);
        Ok(count)
    }
}

/// Information gain (BALD, also called the Reward-EIG: the expected information gain about
/// the reward from one answer): the mutual information between the answer at `x` and the
/// reward, `I(x) = H(mean_theta pi_theta(x, .)) - mean_theta H(pi_theta(x, .))` (the means
/// weighted by the samples' weights): large where the samples disagree with each other, not
/// where each is unsure.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct InformationGain;

impl Criterion for InformationGain {
    fn scores(&mut self, view: &PosteriorView<'_>, out: &mut [f32]) -> Result<(), Error> {
        view.summary.mean_policy_entropy(out)?;
        let a_n = view.summary.num_actions();
        check_len(
            Field::Buffer,
            view.mean_policy,
            out.len().saturating_mul(a_n),
        )?;
        for (o, mean) in out
            .iter_mut()
            .zip(view.mean_policy.chunks_exact(a_n.max(1)))
        {
            *o = (shannon(mean) - *o).max(0.0);
        }
        Ok(())
    }
}

/// The posterior variance of the policy at `x`, summed over the actions:
/// `sum_a Var_theta[pi_theta(x, a)]`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Variance;

impl Criterion for Variance {
    fn scores(&mut self, view: &PosteriorView<'_>, out: &mut [f32]) -> Result<(), Error> {
        view.summary.state_policy_variance(out)
    }
}

/// Uniformly random among the states without a pair in the demonstration (the stronger
/// baseline: it never asks what is already shown); plain random once every state has one.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Fresh;

impl Criterion for Fresh {
    fn uses_posterior(&self) -> bool {
        false
    }

    /// 1 for a state without a pair, 0 for one with (the selection then draws among the
    /// tied top).
    fn scores(&mut self, view: &PosteriorView<'_>, out: &mut [f32]) -> Result<(), Error> {
        out.fill(1.0);
        for pair in view.demonstration {
            if let Some(o) = out.get_mut(pair.state as usize) {
                *o = 0.0;
            }
        }
        Ok(())
    }
}

/// The core's criteria, chosen at run time.
#[derive(Debug)]
pub enum Strategy<'a> {
    /// [`Entropy`], the paper's.
    Entropy,
    /// [`InformationGain`] (BALD).
    InformationGain,
    /// [`ValueAtRisk`] (ActiveVaR).
    ValueAtRisk(ValueAtRisk<'a>),
    /// [`ActionGap`], the one-step form of the value at risk.
    ActionGap(ActionGap<'a>),
    /// [`PacEig`], the information about whether the learner's policy is good enough.
    PacEig(PacEig<'a>),
    /// [`Variance`].
    Variance,
    /// [`Random`], the baseline. With Algorithm 2 the loop then skips the local sampler
    /// (`Hbar = 0`); with Algorithm 1 the chain still runs, since the learner's policy is
    /// the posterior mean's.
    Random,
    /// [`Fresh`], random among the states not yet demonstrated (no sampler either).
    Fresh,
}

impl Strategy<'_> {
    /// `entropy`, `information-gain`, `var`, `action-gap`, `pac-eig`, `variance`, `random`
    /// or `fresh`.
    pub fn as_str(&self) -> &'static str {
        match self {
            Strategy::Entropy => "entropy",
            Strategy::InformationGain => "information-gain",
            Strategy::ValueAtRisk(_) => "var",
            Strategy::ActionGap(_) => "action-gap",
            Strategy::PacEig(_) => "pac-eig",
            Strategy::Variance => "variance",
            Strategy::Random => "random",
            Strategy::Fresh => "fresh",
        }
    }
}

impl Criterion for Strategy<'_> {
    fn reads_value_differences(&self) -> bool {
        matches!(self, Strategy::ValueAtRisk(_) | Strategy::PacEig(_))
    }

    fn uses_posterior(&self) -> bool {
        match self {
            Strategy::Entropy => Entropy.uses_posterior(),
            Strategy::InformationGain => InformationGain.uses_posterior(),
            Strategy::ValueAtRisk(c) => c.uses_posterior(),
            Strategy::ActionGap(c) => c.uses_posterior(),
            Strategy::PacEig(c) => c.uses_posterior(),
            Strategy::Variance => Variance.uses_posterior(),
            Strategy::Random => Random.uses_posterior(),
            Strategy::Fresh => Fresh.uses_posterior(),
        }
    }

    fn scores(&mut self, view: &PosteriorView<'_>, out: &mut [f32]) -> Result<(), Error> {
        match self {
            Strategy::Entropy => Entropy.scores(view, out),
            Strategy::InformationGain => InformationGain.scores(view, out),
            Strategy::ValueAtRisk(c) => c.scores(view, out),
            Strategy::ActionGap(c) => c.scores(view, out),
            Strategy::PacEig(c) => c.scores(view, out),
            Strategy::Variance => Variance.scores(view, out),
            Strategy::Random => Random.scores(view, out),
            Strategy::Fresh => Fresh.scores(view, out),
        }
    }

    fn select_among<R: Rng + ?Sized, F: Fn(usize) -> bool>(
        &mut self,
        scores: &[f32],
        askable: F,
        out: &mut [StateId],
        rng: &mut R,
    ) -> Result<usize, Error> {
        match self {
            Strategy::Random => Random.select_among(scores, askable, out, rng),
            _ => select_top_among(scores, askable, out, rng),
        }
    }
}

/// Checks `1 <= out.len() <= num_states <= MAX_STATE_ID` (the largest [`StateId`]).
fn check_selection(num_states: usize, out: &[StateId]) -> Result<(), Error> {
    if num_states > crate::mdp::MAX_STATE_ID {
        return Err(Error::Count {
            field: Field::NumStates,
            min: 1,
            max: crate::mdp::MAX_STATE_ID,
            got: num_states,
        });
    }
    if out.is_empty() || out.len() > num_states {
        return Err(Error::Count {
            field: Field::Samples,
            min: 1,
            max: num_states,
            got: out.len(),
        });
    }
    Ok(())
}

/// How many of the states `0..num_states` `askable` accepts.
pub fn count_askable<F: Fn(usize) -> bool>(num_states: usize, askable: F) -> usize {
    (0..num_states).filter(|&x| askable(x)).count()
}

/// Sets the score of every state `uninformative` accepts to 0 (a state where no answer can
/// inform scores 0 under every criterion).
pub fn zero_scores<F: Fn(usize) -> bool>(scores: &mut [f32], uninformative: F) {
    for (x, score) in scores.iter_mut().enumerate() {
        if uninformative(x) {
            *score = 0.0;
        }
    }
}

/// The criterion's per-state `scores` as the loop asks by them, in place: the states where
/// no answer can inform (the likelihood's [`uninformative_state`](Likelihood::uninformative_state))
/// zeroed ([`zero_scores`]), then, for a `horizon` above 1 and a likelihood over an MDP's
/// [`transitions`](Likelihood::transitions), each start state's [`trajectory_scores`] of
/// `horizon` pairs under `mean_policy` (`S A`; `work` holds `2 S` numbers then, and may be
/// empty otherwise).
///
/// Errors: [`Error::Shape`] when a slice has the wrong length.
pub fn question_scores<W: ?Sized, L: Likelihood<W> + ?Sized>(
    likelihood: &L,
    mean_policy: &[f32],
    horizon: usize,
    scores: &mut [f32],
    work: &mut [f32],
) -> Result<(), Error> {
    if likelihood.num_uninformative_states() > 0 {
        zero_scores(scores, |x| likelihood.uninformative_state(x));
    }
    match likelihood.transitions() {
        Some(transitions) if horizon > 1 => {
            trajectory_scores(&transitions, mean_policy, horizon, scores, work)
        }
        _ => Ok(()),
    }
}

/// Writes the `out.len()` distinct states with the largest `scores` into `out`, in
/// decreasing order, ties to the lowest index; returns how many were written (at most
/// `scores.len()`). Runs in `O(S q)` without allocating; NaN never wins.
pub fn top_states(scores: &[f32], out: &mut [StateId]) -> usize {
    top_states_among(scores, |_| true, out)
}

/// [`top_states`] among the states `askable` accepts: returns how many were written (at
/// most the number of askable states).
pub fn top_states_among<F: Fn(usize) -> bool>(
    scores: &[f32],
    askable: F,
    out: &mut [StateId],
) -> usize {
    let count = out.len().min(scores.len());
    for i in 0..count {
        // The best score is kept with its state rather than read back as `scores[b]` (a
        // bounds check).
        let mut best: Option<(usize, f32)> = None;
        for (x, &h) in scores.iter().enumerate() {
            if !askable(x) || out[..i].iter().any(|&s| s as usize == x) {
                continue;
            }
            // `>` keeps the lowest index among ties; NaN never wins.
            if best.is_none_or(|(_, top)| h > top) {
                best = Some((x, h));
            }
        }
        let Some((x, _)) = best else {
            return i;
        };
        out[i] = x as StateId;
    }
    count
}

/// The `out.len()` states of largest score ([`top_states`]), except that the slots left at
/// the cut are drawn uniformly among all the states tied at the cut: the states strictly
/// above the cut are certain; the rest is a uniform draw (without replacement) from the tie.
///
/// Errors: [`Error::Count`] unless `1 <= out.len() <= scores.len()` and `scores.len()` is at
/// most [`MAX_STATE_ID`](crate::MAX_STATE_ID).
pub fn select_top<R: Rng + ?Sized>(
    scores: &[f32],
    out: &mut [StateId],
    rng: &mut R,
) -> Result<(), Error> {
    select_top_among(scores, |_| true, out, rng).map(|_| ())
}

/// [`select_top`] among the states `askable` accepts, into the start of `out`: returns how
/// many were written, `out.len()` or the number of askable states if fewer. With every
/// state askable, the same states and draws as [`select_top`].
///
/// Errors: [`Error::Count`] unless `1 <= out.len() <= scores.len()` and `scores.len()` is at
/// most [`MAX_STATE_ID`](crate::MAX_STATE_ID).
pub fn select_top_among<R: Rng + ?Sized, F: Fn(usize) -> bool>(
    scores: &[f32],
    askable: F,
    out: &mut [StateId],
    rng: &mut R,
) -> Result<usize, Error> {
    check_selection(scores.len(), out)?;
    let count = top_states_among(scores, &askable, out);
    let out = out.get_mut(..count).unwrap_or_default();
    // `get` has no panic path.
    let Some(&cut) = out.last().and_then(|&x| scores.get(x as usize)) else {
        return Ok(count);
    };
    let sure = askable_scores(scores, &askable)
        .filter(|&h| h > cut)
        .count()
        .min(count);
    let tied = askable_scores(scores, &askable)
        .filter(|&h| h == cut)
        .count();
    if tied > count - sure {
        fill_from_ties_among(scores, &askable, cut, tied, out, sure, rng);
    }
    Ok(count)
}

/// The scores of the askable states.
fn askable_scores<'s, F: Fn(usize) -> bool>(
    scores: &'s [f32],
    askable: &'s F,
) -> impl Iterator<Item = f32> + 's {
    scores
        .iter()
        .enumerate()
        .filter(|&(x, _)| askable(x))
        .map(|(_, &h)| h)
}

/// Fills `out[from..]` with distinct states drawn uniformly among the `tied` states whose
/// score equals `cut` (`tied` must be their count, at least `out.len() - from`), avoiding
/// those already in `out[..from]`.
pub fn fill_from_ties<R: Rng + ?Sized>(
    scores: &[f32],
    cut: f32,
    tied: usize,
    out: &mut [StateId],
    from: usize,
    rng: &mut R,
) {
    fill_from_ties_among(scores, |_| true, cut, tied, out, from, rng);
}

/// [`fill_from_ties`] among the states `askable` accepts (`tied` counts only those).
pub fn fill_from_ties_among<R: Rng + ?Sized, F: Fn(usize) -> bool>(
    scores: &[f32],
    askable: F,
    cut: f32,
    tied: usize,
    out: &mut [StateId],
    from: usize,
    rng: &mut R,
) {
    let is_tied = |x: usize, h: f32| h == cut && askable(x);
    let tied = tied.min(
        scores
            .iter()
            .enumerate()
            .filter(|&(x, &h)| is_tied(x, h))
            .count(),
    );
    // Without enough tied states the draw below could not finish.
    let free = tied
        - out[..from.min(out.len())]
            .iter()
            .filter(|&&x| {
                scores
                    .get(x as usize)
                    .is_some_and(|&h| is_tied(x as usize, h))
            })
            .count()
            .min(tied);
    if free < out.len().saturating_sub(from) {
        return;
    }
    for i in from..out.len() {
        loop {
            let j = random::below(rng, tied as u32) as usize;
            let x = scores
                .iter()
                .enumerate()
                .filter(|&(x, &h)| is_tied(x, h))
                .nth(j)
                .map_or(0, |(x, _)| x) as StateId;
            if !out[..i].contains(&x) {
                out[i] = x;
                break;
            }
        }
    }
}

/// Writes distinct uniformly drawn states of `0..num_states` into `out[from..]`, avoiding
/// those already in `out[..from]`. Does nothing when there are not enough states left.
pub fn random_distinct<R: Rng + ?Sized>(
    num_states: usize,
    out: &mut [StateId],
    from: usize,
    rng: &mut R,
) {
    random_distinct_among(num_states, |_| true, out, from, rng);
}

/// [`random_distinct`] among the states `askable` accepts: each draw is uniform over them.
/// Does nothing when there are not enough of them left. With every state askable, the same
/// draws as [`random_distinct`].
pub fn random_distinct_among<R: Rng + ?Sized, F: Fn(usize) -> bool>(
    num_states: usize,
    askable: F,
    out: &mut [StateId],
    from: usize,
    rng: &mut R,
) {
    let num_states = num_states.min(crate::mdp::MAX_STATE_ID);
    let n = count_askable(num_states, &askable);
    let chosen = out[..from.min(out.len())]
        .iter()
        .filter(|&&x| (x as usize) < num_states && askable(x as usize))
        .count();
    if from > out.len() || out.len() - from > n - chosen.min(n) {
        return;
    }
    for i in from..out.len() {
        loop {
            let j = random::below(rng, n as u32) as usize;
            // Every state askable: the `j`-th is `j` (no scan).
            let x = if n == num_states {
                j
            } else {
                (0..num_states).filter(|&x| askable(x)).nth(j).unwrap_or(0)
            } as StateId;
            if !out[..i].contains(&x) {
                out[i] = x;
                break;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    extern crate std;

    use super::losses::weighted_quantile;
    use super::*;

    /// The names the CLI and the experiments' JSON use for the strategies, and whether each
    /// looks at the posterior, asked directly and through `&mut` (how the loop holds a
    /// caller's criterion).
    #[test]
    fn strategies_say_their_names_and_whether_they_use_the_posterior() {
        let mut scratch = [(0.0f32, 0.0f32); 4];
        let var = ValueAtRisk::new_checked(0.95, &mut scratch).unwrap();
        let mut strategies = [
            (Strategy::Entropy, "entropy", true),
            (Strategy::InformationGain, "information-gain", true),
            (Strategy::ValueAtRisk(var), "var", true),
            (Strategy::Variance, "variance", true),
            (Strategy::Random, "random", false),
            (Strategy::Fresh, "fresh", false),
        ];
        for (strategy, name, uses) in strategies.iter_mut() {
            assert_eq!(strategy.as_str(), *name);
            assert_eq!(strategy.uses_posterior(), *uses, "{name}");
            let by_ref: &mut Strategy<'_> = strategy;
            assert_eq!(
                Criterion::uses_posterior(&by_ref),
                *uses,
                "{name} through &mut"
            );
        }
        assert!(Criterion::uses_posterior(&&mut Entropy));
        assert!(!Criterion::uses_posterior(&&mut Random));
    }

    #[test]
    fn weighted_quantile_is_the_sorted_scan() {
        // Losses 3, 1, 2, 1 with weights 1, 2, 0, 1 (total 4): sorted by loss the cumulative
        // weights are 2 (1), 3 (1), 3 (2, weight 0), 4 (3).
        let samples = [(3.0, 1.0), (1.0, 2.0), (2.0, 0.0), (1.0, 1.0)];
        assert_eq!(weighted_quantile(&samples, 0.5 * 4.0), 1.0);
        assert_eq!(weighted_quantile(&samples, 0.75 * 4.0), 1.0);
        assert_eq!(weighted_quantile(&samples, 0.95 * 4.0), 3.0);
        // A zero-weight sample is never the quantile; none reaching the target: the largest.
        assert_eq!(weighted_quantile(&[(5.0, 0.0), (4.0, 1.0)], 1.0), 4.0);
        assert_eq!(weighted_quantile(&[(5.0, 1.0), (4.0, 1.0)], 9.0), 5.0);
        assert_eq!(weighted_quantile(&[], 1.0), 0.0);
    }
    use rand_core::SeedableRng;
    use rand_xoshiro::Xoshiro256PlusPlus;

    #[test]
    fn top_states_takes_distinct_largest_lowest_first() {
        let h = [0.1, 0.5, 0.5, 0.2, 0.5];
        let mut out = [0; 3];
        assert_eq!(top_states(&h, &mut out), 3);
        assert_eq!(out, [1, 2, 4]);
        let mut out = [0; 9];
        assert_eq!(top_states(&h, &mut out), 5);
        assert_eq!(&out[..5], &[1, 2, 4, 3, 0]);
    }

    #[test]
    fn select_top_draws_the_tie_and_keeps_the_sure_states() {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(3);
        let h = [0.9, 0.5, 0.5, 0.5, 0.1];
        let mut seen = [false; 5];
        for _ in 0..200 {
            let mut out = [0; 2];
            select_top(&h, &mut out, &mut rng).unwrap();
            assert_eq!(out[0], 0);
            assert!((1..=3).contains(&out[1]));
            seen[out[1] as usize] = true;
        }
        assert_eq!(seen, [false, true, true, true, false]);
        let mut out = [0; 6];
        assert!(select_top(&h, &mut out, &mut rng).is_err());
    }

    /// Pearson's statistic of `observed` counts against a uniform expectation.
    fn chi_square_uniform(observed: &[u32]) -> f64 {
        let n: u32 = observed.iter().sum();
        let e = n as f64 / observed.len() as f64;
        observed
            .iter()
            .map(|&o| (o as f64 - e) * (o as f64 - e) / e)
            .sum()
    }

    /// The chi-square distribution's upper 1e-6 quantile for `df` degrees of freedom
    /// (Wilson-Hilferty, within a few per cent): a uniform draw exceeds it about once in a
    /// million seeds.
    fn chi_square_critical(df: usize) -> f64 {
        let (k, z) = (df as f64, 4.753_424_3);
        let c = 2.0 / (9.0 * k);
        k * libm::pow(1.0 - c + z * libm::sqrt(c), 3.0)
    }

    /// `select_top` keeps the states above the cut and draws the remaining slots uniformly,
    /// without replacement, from the states tied at the cut: over 30,000 seeded selections
    /// of 3 among one sure state and 6 tied ones (not contiguous, so that index order and a
    /// uniform draw differ), every ordered pair of tied states in the two open slots comes
    /// up `n / 30` times within the chi-square test's 1e-6 quantile (29 degrees of freedom),
    /// and so does every state of a fully tied (collapsed) score vector with one query.
    /// Catches ties taken in index order, a draw that never reaches the last tied state,
    /// and a draw that ignores the states already chosen.
    #[test]
    fn ties_at_the_cut_are_drawn_uniformly() {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(2009);
        let h = [0.5f32, 0.1, 0.5, 0.9, 0.5, 0.5, 0.2, 0.5, 0.5];
        let tied = [0usize, 2, 4, 5, 7, 8];
        let n = 30_000;
        let mut ordered = [0u32; 36];
        let mut each = [0u32; 9];
        for _ in 0..n {
            let mut out = [0; 3];
            select_top(&h, &mut out, &mut rng).unwrap();
            assert_eq!(out[0], 3, "the sure state first: {out:?}");
            let (i, j) = (out[1] as usize, out[2] as usize);
            assert_ne!(i, j, "distinct: {out:?}");
            let (pi, pj) = (
                tied.iter().position(|&t| t == i).expect("a tied state"),
                tied.iter().position(|&t| t == j).expect("a tied state"),
            );
            ordered[pi * 6 + pj] += 1;
            each[i] += 1;
            each[j] += 1;
        }
        // The 30 ordered pairs of distinct tied states (the diagonal stays empty).
        let pairs: std::vec::Vec<u32> = (0..36)
            .filter(|k| k / 6 != k % 6)
            .map(|k| ordered[k])
            .collect();
        let stat = chi_square_uniform(&pairs);
        assert!(
            stat <= chi_square_critical(29),
            "ordered pairs: chi-square {stat} > {} ({pairs:?})",
            chi_square_critical(29)
        );
        let marginal: std::vec::Vec<u32> = tied.iter().map(|&t| each[t]).collect();
        let stat = chi_square_uniform(&marginal);
        assert!(
            stat <= chi_square_critical(5),
            "tied states: chi-square {stat} ({marginal:?})"
        );
        assert_eq!(each[1] + each[6], 0, "states below the cut never come up");

        // A collapsed posterior: every score equal, one query.
        let flat = [0.0f32; 10];
        let mut counts = [0u32; 10];
        for _ in 0..n {
            let mut out = [0; 1];
            select_top(&flat, &mut out, &mut rng).unwrap();
            counts[out[0] as usize] += 1;
        }
        let stat = chi_square_uniform(&counts);
        assert!(
            stat <= chi_square_critical(9),
            "flat scores: chi-square {stat} ({counts:?})"
        );
        // The paper's criterion selects the same way.
        let mut counts = [0u32; 10];
        for _ in 0..n {
            let mut out = [0; 1];
            Strategy::Entropy.select(&flat, &mut out, &mut rng).unwrap();
            counts[out[0] as usize] += 1;
        }
        let stat = chi_square_uniform(&counts);
        assert!(
            stat <= chi_square_critical(9),
            "Strategy::Entropy: chi-square {stat} ({counts:?})"
        );
    }

    #[test]
    fn helpers_never_loop_forever_on_impossible_requests() {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
        let mut out = [7; 3];
        random_distinct(2, &mut out, 0, &mut rng);
        assert_eq!(out, [7, 7, 7]);
        fill_from_ties(&[0.0, 1.0], 1.0, 1, &mut out, 0, &mut rng);
        assert_eq!(out, [7, 7, 7]);
    }
}

#[cfg(test)]
mod criteria {
    use super::*;
    use rand_core::SeedableRng;
    use rand_xoshiro::Xoshiro256PlusPlus;

    /// Two states, two actions; two samples with weights 3 : 1: state 0's policies
    /// `(0.9, 0.1)` and `(0.1, 0.9)` disagree, state 1's `(0.5, 0.5)` agree.
    fn two_samples(buf: &mut [f32]) -> PosteriorSummary<'_> {
        let mut s = PosteriorSummary::new_checked(2, 2, 10, 0, buf).unwrap();
        s.add_log_weighted(&[0.9, 0.1, 0.5, 0.5], &[], libm::logf(3.0))
            .unwrap();
        s.add_log_weighted(&[0.1, 0.9, 0.5, 0.5], &[], 0.0).unwrap();
        s
    }

    fn view<'a>(
        summary: &'a PosteriorSummary<'a>,
        mean: &'a [f32],
        demo: &'a [Pair],
        log_weights: &'a [f32],
        losses: &'a [f32],
    ) -> PosteriorView<'a> {
        PosteriorView {
            summary,
            entropy: &[0.0, 0.0],
            mean_policy: mean,
            learned_policy: &[0, 0],
            demonstration: demo,
            log_weights,
            value_losses: losses,
            sample_policies: &[],
        }
    }

    #[test]
    fn information_gain_and_variance_by_hand() {
        let mut buf = [0.0f32; PosteriorSummary::required_len(2, 2, 10, 0)];
        let summary = two_samples(&mut buf);
        let mut mean = [0.0f32; 4];
        summary.mean_policy(&mut mean).unwrap();
        // Mean policy at state 0: 0.75 * (0.9, 0.1) + 0.25 * (0.1, 0.9) = (0.7, 0.3).
        assert!((mean[0] - 0.7).abs() < 1e-6 && (mean[1] - 0.3).abs() < 1e-6);
        let v = view(&summary, &mean, &[], &[], &[]);
        let mut out = [0.0f32; 2];
        InformationGain.scores(&v, &mut out).unwrap();
        let h = |p: f64| -(p * p.ln() + (1.0 - p) * (1.0 - p).ln());
        let want = h(0.7) - h(0.9);
        assert!((out[0] as f64 - want).abs() < 1e-5, "{out:?} vs {want}");
        assert!(out[1].abs() < 1e-6);
        Variance.scores(&v, &mut out).unwrap();
        // Var of pi(0, a) = 0.75 0.81 + 0.25 0.01 - 0.49 = 0.12 for each action.
        assert!((out[0] - 0.24).abs() < 1e-5, "{out:?}");
        assert!(out[1].abs() < 1e-6);
    }

    #[test]
    fn value_at_risk_takes_the_weighted_quantile() {
        let mut buf = [0.0f32; PosteriorSummary::required_len(2, 2, 10, 0)];
        let summary = two_samples(&mut buf);
        let mean = [0.5f32; 4];
        // Three samples with weights 1 : 1 : 2 (log weights); losses per state.
        let log_weights = [0.0, 0.0, libm::logf(2.0)];
        let losses = [0.0, 3.0, 1.0, 2.0, 5.0, 1.0];
        let v = view(&summary, &mean, &[], &log_weights, &losses);
        let mut scratch = [(0.0f32, 0.0f32); 3];
        let mut var = ValueAtRisk::new_checked(0.5, &mut scratch).unwrap();
        let mut out = [0.0f32; 2];
        var.scores(&v, &mut out).unwrap();
        // State 0: losses 0 (w 1), 1 (w 1), 5 (w 2): half the weight (2) is reached at 1.
        // State 1: 1 (w 2), 2 (w 1), 3 (w 1): reached at 1.
        assert_eq!(out, [1.0, 1.0]);
        let mut scratch = [(0.0f32, 0.0f32); 3];
        let mut var = ValueAtRisk::new_checked(0.95, &mut scratch).unwrap();
        var.scores(&v, &mut out).unwrap();
        assert_eq!(out, [5.0, 3.0]);
        assert!(ValueAtRisk::new_checked(0.0, &mut []).is_err());
    }

    #[test]
    fn fresh_asks_undemonstrated_states_then_any() {
        let mut buf = [0.0f32; PosteriorSummary::required_len(2, 2, 10, 0)];
        let summary = two_samples(&mut buf);
        let mean = [0.5f32; 4];
        let demo = [Pair {
            state: 0,
            action: 1,
        }];
        let v = view(&summary, &mean, &demo, &[], &[]);
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(5);
        let (mut scores, mut out) = ([0.0f32; 2], [0; 1]);
        for _ in 0..20 {
            Fresh.scores(&v, &mut scores).unwrap();
            Fresh.select(&scores, &mut out, &mut rng).unwrap();
            assert_eq!(out, [1]);
        }
        let both = [
            Pair {
                state: 0,
                action: 1,
            },
            Pair {
                state: 1,
                action: 0,
            },
        ];
        let v = view(&summary, &mean, &both, &[], &[]);
        let mut seen = [false; 2];
        for _ in 0..50 {
            Fresh.scores(&v, &mut scores).unwrap();
            Fresh.select(&scores, &mut out, &mut rng).unwrap();
            seen[out[0] as usize] = true;
        }
        assert_eq!(seen, [true, true]);
    }
}
