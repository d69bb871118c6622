//! The criteria that read each sample's value losses: the value at risk (ActiveVaR) over
//! the samples' expected value differences, its one-step form (the action gap), and PAC-EIG,
//! the information about whether the learner's policy is `epsilon`-optimal.

use super::{Criterion, PosteriorView};
use crate::error::{Error, Field, check_len};
use crate::mdp::StateId;

/// The number of samples `N` the view's `value_losses` hold for `S` states, at most
/// `capacity` (a criterion's scratch).
fn sample_count(view: &PosteriorView<'_>, s: usize, capacity: usize) -> Result<usize, Error> {
    let n = view.value_losses.len() / s.max(1);
    if n == 0 || n > capacity || view.value_losses.len() != n * s {
        return Err(Error::Shape {
            field: Field::Samples,
            expected: capacity.saturating_mul(s),
            got: view.value_losses.len(),
        });
    }
    if !view.log_weights.is_empty() {
        check_len(Field::Samples, view.log_weights, n)?;
    }
    Ok(n)
}

/// The weight of sample `k` relative to the heaviest (`top`, the largest log weight): 1 for
/// every sample when the view has no weights, 0 for a sample of zero weight.
fn relative_weight(log_weights: &[f32], k: usize, top: f32) -> f32 {
    match log_weights.get(k) {
        Some(&lw) if top.is_finite() => crate::math::exp(lw - top),
        Some(_) => 0.0,
        None => 1.0,
    }
}

/// The largest log weight (`-inf` for none).
fn top_log_weight(log_weights: &[f32]) -> f32 {
    log_weights
        .iter()
        .fold(f32::NEG_INFINITY, |m, &w| if w > m { w } else { m })
}

/// Value at risk (ActiveVaR, Brown, Cui and Niekum 2018): for each state `x`, the weighted
/// `alpha`-quantile over the posterior samples of the expected value difference of the
/// learner's policy from `x`,
/// `EVD_theta(x) = V*_theta(x) - V^{pi_L}_theta(x)` (the learner's whole policy evaluated
/// under each sample's reward, so the mistakes it makes after leaving `x` count); the states
/// of largest risk are asked. The quantile is the smallest `EVD` whose cumulative weight, the
/// samples in increasing order, reaches `alpha` of the total weight. Needs each sample's
/// losses in the view (the posterior buffers' `value_losses`, turned into value differences
/// by the loop: [`Criterion::reads_value_differences`]) and `N` pairs of scratch.
#[derive(Debug)]
pub struct ValueAtRisk<'a> {
    alpha: f32,
    scratch: &'a mut [(f32, f32)],
}

impl<'a> ValueAtRisk<'a> {
    /// The quantile `alpha` in `(0, 1]` (0.95 in the paper) and scratch for `N` samples.
    pub fn new_checked(alpha: f32, scratch: &'a mut [(f32, f32)]) -> Result<Self, Error> {
        if !(alpha > 0.0 && alpha <= 1.0) {
            return Err(Error::OutOfRange {
                field: Field::Option,
                at: 0,
                value: alpha,
            });
        }
        Ok(ValueAtRisk { alpha, scratch })
    }
}

impl Criterion for ValueAtRisk<'_> {
    fn reads_value_differences(&self) -> bool {
        true
    }

    fn scores(&mut self, view: &PosteriorView<'_>, out: &mut [f32]) -> Result<(), Error> {
        let s = out.len();
        let n = sample_count(view, s, self.scratch.len())?;
        let top = top_log_weight(view.log_weights);
        let scratch = &mut self.scratch[..n];
        for (x, o) in out.iter_mut().enumerate() {
            let mut total = 0.0f32;
            for (k, slot) in scratch.iter_mut().enumerate() {
                let loss = view.value_losses.get(k * s + x).copied().unwrap_or(0.0);
                let w = relative_weight(view.log_weights, k, top);
                *slot = (loss, w);
                total += w;
            }
            *o = weighted_quantile(scratch, self.alpha * total);
        }
        Ok(())
    }
}

/// The action gap: the weighted `alpha`-quantile over the posterior samples of the value lost
/// at `x` by the learner's action there alone, `V*_theta(x) - Q*_theta(x, pi_L(x))` (the
/// one-step form of [`ValueAtRisk`], which counts only the first step's mistake: a different
/// criterion, which can pick different states). The quantile is [`ValueAtRisk`]'s, over the
/// view's one-step `value_losses`.
#[derive(Debug)]
pub struct ActionGap<'a>(pub ValueAtRisk<'a>);

impl Criterion for ActionGap<'_> {
    fn scores(&mut self, view: &PosteriorView<'_>, out: &mut [f32]) -> Result<(), Error> {
        self.0.scores(view, out)
    }
}

/// PAC-EIG (Bajgar et al., 2025): the mutual information between the expert's answer at `x`
/// and whether the learner's policy is good enough, the event `g` that a sample's regret
/// `R_i = sum_s d0(s) EVD_i(s)` is at most `epsilon` (`EVD_i(s) = V*_i(s) - V^{pi_L}_i(s)`,
/// the learner's policy evaluated under the `i`-th sample's reward; `d0` uniform over the
/// start states, all states when none are given):
///
/// `I(x) = H(sum_i w_i pi_i(x, .)) - sum_g P(g) H(pi(x, . | g))`,
///
/// with `w_i` the samples' normalised weights, `P(g) = sum_{i in g} w_i` and
/// `pi(x, . | g) = sum_{i in g} w_i pi_i(x, .) / P(g)` (a term with `P(g) = 0` is 0). It asks
/// where an answer tells most about whether the learner's policy is `epsilon`-optimal, not
/// about the reward as a whole. Needs each sample's Boltzmann policy (`sample_policies`),
/// its value differences (`value_losses`, turned by the loop:
/// [`Criterion::reads_value_differences`]) and its weight (`log_weights`; equal when empty),
/// and `N` pairs of scratch.
#[derive(Debug)]
pub struct PacEig<'a> {
    epsilon: f32,
    start_states: &'a [StateId],
    scratch: &'a mut [(f32, f32)],
}

impl<'a> PacEig<'a> {
    /// The regret threshold `epsilon >= 0` (finite), the start states of `d0` (empty: every
    /// state) and scratch for `N` samples.
    pub fn new_checked(
        epsilon: f32,
        start_states: &'a [StateId],
        scratch: &'a mut [(f32, f32)],
    ) -> Result<Self, Error> {
        if !(epsilon.is_finite() && epsilon >= 0.0) {
            return Err(Error::OutOfRange {
                field: Field::Option,
                at: 0,
                value: epsilon,
            });
        }
        Ok(PacEig {
            epsilon,
            start_states,
            scratch,
        })
    }

    /// Each sample's regret and normalised weight into the scratch (`N` samples, `S`
    /// states); the total weight of the good samples.
    fn regrets(&mut self, view: &PosteriorView<'_>, n: usize, s: usize) -> f32 {
        let top = top_log_weight(view.log_weights);
        let mut total = 0.0f32;
        for (k, slot) in self.scratch.iter_mut().take(n).enumerate() {
            let row = view
                .value_losses
                .get(k * s..(k + 1) * s)
                .unwrap_or_default();
            let regret = if self.start_states.is_empty() {
                row.iter().sum::<f32>() / s.max(1) as f32
            } else {
                let mut sum = 0.0f32;
                for &x in self.start_states {
                    sum += row.get(x as usize).copied().unwrap_or(0.0);
                }
                sum / self.start_states.len() as f32
            };
            let w = relative_weight(view.log_weights, k, top);
            *slot = (regret, w);
            total += w;
        }
        let mut good = 0.0f32;
        for slot in self.scratch.iter_mut().take(n) {
            slot.1 = if total > 0.0 { slot.1 / total } else { 0.0 };
            if slot.0 <= self.epsilon {
                good += slot.1;
            }
        }
        good
    }
}

/// `-p ln p`, 0 at `p <= 0`.
fn plogp(p: f32) -> f32 {
    if p > 0.0 {
        -p * crate::math::ln(p)
    } else {
        0.0
    }
}

impl Criterion for PacEig<'_> {
    fn reads_value_differences(&self) -> bool {
        true
    }

    fn scores(&mut self, view: &PosteriorView<'_>, out: &mut [f32]) -> Result<(), Error> {
        let s = out.len();
        let a = view.summary.num_actions();
        let n = sample_count(view, s, self.scratch.len())?;
        check_len(
            Field::Samples,
            view.sample_policies,
            n.saturating_mul(s * a),
        )?;
        if let Some(&x) = self.start_states.iter().find(|&&x| x as usize >= s) {
            return Err(Error::OutOfRange {
                field: Field::Option,
                at: x as usize,
                value: x as f32,
            });
        }
        let good = self.regrets(view, n, s);
        let bad = (1.0 - good).max(0.0);
        let scratch = &self.scratch[..n];
        for (x, o) in out.iter_mut().enumerate() {
            let (mut h, mut h_good, mut h_bad) = (0.0f32, 0.0f32, 0.0f32);
            for b in 0..a {
                let (mut m, mut m_good) = (0.0f32, 0.0f32);
                for (k, &(regret, w)) in scratch.iter().enumerate() {
                    let p = view
                        .sample_policies
                        .get(k * s * a + x * a + b)
                        .copied()
                        .unwrap_or(0.0);
                    m += w * p;
                    if regret <= self.epsilon {
                        m_good += w * p;
                    }
                }
                h += plogp(m);
                if good > 0.0 {
                    h_good += plogp(m_good / good);
                }
                if bad > 0.0 {
                    h_bad += plogp((m - m_good) / bad);
                }
            }
            *o = (h - good * h_good - bad * h_bad).max(0.0);
        }
        Ok(())
    }
}

/// The smallest loss whose cumulative weight, over the samples in the order of `(loss,
/// index)`, reaches `target`, among the samples of positive weight; the largest loss when
/// none does. `O(N^2)` without sorting: a sort's panic paths (`core`'s quicksort divides
/// by a length it cannot prove nonzero) would be the only ones left in the core.
pub(super) fn weighted_quantile(samples: &[(f32, f32)], target: f32) -> f32 {
    let mut quantile: Option<f32> = None;
    let mut largest = f32::NEG_INFINITY;
    for (k, &(loss, weight)) in samples.iter().enumerate() {
        if loss.total_cmp(&largest).is_gt() {
            largest = loss;
        }
        let positive = weight > 0.0;
        if !positive || quantile.is_some_and(|q| q.total_cmp(&loss).is_le()) {
            continue;
        }
        // The weight of the samples up to this one, this one included.
        let mut reached = 0.0f32;
        for (j, &(other, w)) in samples.iter().enumerate() {
            if other.total_cmp(&loss).then(j.cmp(&k)).is_le() {
                reached += w;
            }
        }
        if reached >= target {
            quantile = Some(loss);
        }
    }
    quantile.unwrap_or(if samples.is_empty() { 0.0 } else { largest })
}
