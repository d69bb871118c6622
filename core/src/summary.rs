//! The entropy query criterion (paper eqs. 10-11) and the posterior summaries of section 3.
//!
//! For each state-action, the sampled policies give a distribution of `pi(x, a)`. We bin
//! `[0, 1]` into `K` intervals (`I_0 = [0, 1/K]`, `I_k = (k/K, (k+1)/K]`), histogram the
//! (weighted) samples, and average the histograms' Shannon entropies over the actions:
//! `Hbar(x) = -(1/|A|) sum_a sum_k mu_xa(k) ln mu_xa(k)` (eq. 11). The query is
//! `argmax_x Hbar(x)` (ties to the lowest index).
//!
//! [`PosteriorSummary`] streams the samples one at a time into per-`(x, a, k)` weights, so no
//! more than one policy is ever in memory; it also accumulates the mean policy `pi_D`
//! (eq. 3), its per-state-action variance and the mean reward. Weights are given in log space
//! and rescaled on the fly (a running log-sum-exp), so importance weights that are far below
//! `f32`'s range still combine exactly.

use crate::error::{Error, Field, check_len};
use crate::likelihood::Likelihood;
use crate::math;

/// The bin of probability `p` among `bins` equal intervals: 0 if `p <= 1/K`, else
/// `ceil(p K) - 1` (so `p = 1` goes to bin `K - 1`), computed in `f64` so that the edges are
/// exact for `f32` inputs. Values outside `[0, 1]` are clamped.
pub fn bin_index(p: f64, bins: usize) -> usize {
    let k = bins.max(1);
    let scaled = p * k as f64;
    if scaled <= 1.0 || scaled.is_nan() {
        return 0;
    }
    let b = libm::ceil(scaled) as usize - 1;
    b.min(k - 1)
}

/// Streaming summary of a (weighted) posterior sample of policies and rewards.
#[derive(Debug)]
pub struct PosteriorSummary<'b> {
    num_states: usize,
    num_actions: usize,
    bins: usize,
    histogram: &'b mut [f32],
    policy_sum: &'b mut [f32],
    policy_square_sum: &'b mut [f32],
    reward_sum: &'b mut [f32],
    policy_scratch: &'b mut [f32],
    policy_entropy_sum: &'b mut [f32],
    weight_sum: f32,
    log_scale: f32,
    samples: u32,
}

impl<'b> PosteriorSummary<'b> {
    /// The buffer length for `S` states, `A` actions, `K` bins and a reward of
    /// `reward_len` numbers (0 for a model without a reward to average):
    /// `S A K + 3 S A + S + reward_len` (the histograms, the sums of `pi` and `pi^2`, room for
    /// one sample's policy, the sums of each state's policy entropy, and the mean reward's
    /// sum).
    pub const fn required_len(
        num_states: usize,
        num_actions: usize,
        bins: usize,
        reward_len: usize,
    ) -> usize {
        // Saturating: no buffer has the length of an overflow, so `new_checked` refuses it
        // (and the debug build has no overflow panic here).
        let sa = num_states.saturating_mul(num_actions);
        sa.saturating_mul(bins)
            .saturating_add(sa.saturating_mul(3))
            .saturating_add(num_states)
            .saturating_add(reward_len)
    }

    /// Splits `buffer` (exactly [`required_len`](Self::required_len) long) into the
    /// accumulators, zeroed. `bins >= 1`.
    pub fn new_checked(
        num_states: usize,
        num_actions: usize,
        bins: usize,
        reward_len: usize,
        buffer: &'b mut [f32],
    ) -> Result<Self, Error> {
        if bins == 0 || bins > 1 << 16 {
            return Err(Error::Count {
                field: Field::Bins,
                min: 1,
                max: 1 << 16,
                got: bins,
            });
        }
        if num_states == 0 || num_actions == 0 {
            return Err(Error::Count {
                field: Field::NumStates,
                min: 1,
                max: crate::mdp::MAX_STATES,
                got: 0,
            });
        }
        let sa = num_states.checked_mul(num_actions).ok_or(Error::Count {
            field: Field::NumStates,
            min: 1,
            max: crate::mdp::MAX_STATES,
            got: num_states,
        })?;
        let len = sa
            .checked_mul(bins)
            .and_then(|h| sa.checked_mul(3).and_then(|t| h.checked_add(t)))
            .and_then(|h| h.checked_add(num_states))
            .and_then(|n| n.checked_add(reward_len))
            .ok_or(Error::Count {
                field: Field::Bins,
                min: 1,
                max: 1 << 16,
                got: bins,
            })?;
        check_len(Field::Buffer, buffer, len)?;
        buffer.fill(0.0);
        // The parts add up to `len` (checked); the checked splits have no panic path.
        let short = Error::Shape {
            field: Field::Buffer,
            expected: len,
            got: buffer.len(),
        };
        let (histogram, rest) = buffer.split_at_mut_checked(sa * bins).ok_or(short)?;
        let (policy_sum, rest) = rest.split_at_mut_checked(sa).ok_or(short)?;
        let (policy_square_sum, rest) = rest.split_at_mut_checked(sa).ok_or(short)?;
        let (policy_scratch, rest) = rest.split_at_mut_checked(sa).ok_or(short)?;
        let (policy_entropy_sum, reward_sum) =
            rest.split_at_mut_checked(num_states).ok_or(short)?;
        Ok(PosteriorSummary {
            num_states,
            num_actions,
            bins,
            histogram,
            policy_sum,
            policy_square_sum,
            reward_sum,
            policy_scratch,
            policy_entropy_sum,
            weight_sum: 0.0,
            log_scale: f32::NEG_INFINITY,
            samples: 0,
        })
    }

    /// Forgets every sample.
    pub fn clear(&mut self) {
        self.histogram.fill(0.0);
        self.policy_sum.fill(0.0);
        self.policy_square_sum.fill(0.0);
        self.reward_sum.fill(0.0);
        self.policy_entropy_sum.fill(0.0);
        self.weight_sum = 0.0;
        self.log_scale = f32::NEG_INFINITY;
        self.samples = 0;
    }

    /// The number of samples added.
    pub fn samples(&self) -> u32 {
        self.samples
    }

    /// `K`.
    pub fn bins(&self) -> usize {
        self.bins
    }

    /// Adds one sample with weight 1 (MCMC samples).
    pub fn add(&mut self, policy: &[f32], reward: &[f32]) -> Result<(), Error> {
        self.add_log_weighted(policy, reward, 0.0)
    }

    /// Adds one sample: its Boltzmann policy (`S x A`), its reward (`reward_len`) and the log
    /// of its unnormalised weight. A weight of `-inf` (zero) is counted but adds nothing.
    pub fn add_log_weighted(
        &mut self,
        policy: &[f32],
        reward: &[f32],
        log_weight: f32,
    ) -> Result<(), Error> {
        check_len(Field::Policy, policy, self.policy_sum.len())?;
        crate::error::check_finite(Field::Policy, policy)?;
        // Equal lengths (the scratch is as long as `policy_sum`): a copy without a length
        // assertion.
        crate::error::copy_checked(self.policy_scratch, policy);
        self.add_scratch(reward, log_weight)
    }

    /// Adds the solution of a likelihood as one sample: its Boltzmann policy and reward, with
    /// the log of its unnormalised weight (`-inf` counts the sample but adds nothing, and
    /// the solution is not read).
    pub fn add_solution<L: Likelihood<W> + ?Sized, W: ?Sized>(
        &mut self,
        likelihood: &L,
        solution: &W,
        log_weight: f32,
    ) -> Result<(), Error> {
        check_log_weight(log_weight, self.samples)?;
        if log_weight == f32::NEG_INFINITY {
            self.samples += 1;
            return Ok(());
        }
        likelihood.write_policy(solution, self.policy_scratch)?;
        self.add_scratch(likelihood.reward(solution), log_weight)
    }

    /// Adds the policy in the scratch buffer with `reward` and `log_weight`.
    fn add_scratch(&mut self, reward: &[f32], log_weight: f32) -> Result<(), Error> {
        check_len(Field::Reward, reward, self.reward_sum.len())?;
        crate::error::check_finite(Field::Reward, reward)?;
        check_log_weight(log_weight, self.samples)?;
        self.samples += 1;
        if log_weight == f32::NEG_INFINITY {
            return Ok(());
        }
        self.rescale_to(log_weight);
        let w = math::exp(log_weight - self.log_scale);
        self.weight_sum += w;
        let k = self.bins;
        // The histogram has `k >= 1` bins per entry of the policy (checked at construction);
        // zipped chunks and `get_mut` instead of indices leave no bounds check to survive.
        let entries = self
            .policy_scratch
            .iter()
            .zip(self.histogram.chunks_exact_mut(k.max(1)))
            .zip(self.policy_sum.iter_mut())
            .zip(self.policy_square_sum.iter_mut());
        for (((&p, bins), sum), square_sum) in entries {
            if let Some(bin) = bins.get_mut(bin_index(p as f64, k)) {
                *bin += w;
            }
            *sum += w * p;
            *square_sum += w * p * p;
        }
        for (s, &r) in self.reward_sum.iter_mut().zip(reward) {
            *s += w * r;
        }
        let a_n = self.num_actions;
        for (h, row) in self
            .policy_entropy_sum
            .iter_mut()
            // `a_n >= 1` (checked); `max(1)` lets the compiler drop the zero-size panic.
            .zip(self.policy_scratch.chunks_exact(a_n.max(1)))
        {
            *h += w * shannon(row);
        }
        Ok(())
    }

    /// Rescales what is accumulated so far to the reference weight `log_weight` when it is
    /// larger than the current one.
    fn rescale_to(&mut self, log_weight: f32) {
        if log_weight > self.log_scale {
            let factor = math::exp(self.log_scale - log_weight);
            let scale = |v: &mut [f32]| v.iter_mut().for_each(|x| *x *= factor);
            scale(self.histogram);
            scale(self.policy_sum);
            scale(self.policy_square_sum);
            scale(self.reward_sum);
            scale(self.policy_entropy_sum);
            self.weight_sum *= factor;
            self.log_scale = log_weight;
        }
    }

    /// Adds every sample of `other` (a summary of the same dimensions and bins, for example
    /// another chain's or another shard's): the result is the summary of both sets of samples
    /// (up to `f32` rounding of the sums).
    pub fn merge(&mut self, other: &PosteriorSummary<'_>) -> Result<(), Error> {
        for (field, expected, got) in [
            (Field::NumStates, self.num_states, other.num_states),
            (Field::NumActions, self.num_actions, other.num_actions),
            (Field::Bins, self.bins, other.bins),
            (Field::Reward, self.reward_sum.len(), other.reward_sum.len()),
        ] {
            if expected != got {
                return Err(Error::Shape {
                    field,
                    expected,
                    got,
                });
            }
        }
        self.samples = self.samples.saturating_add(other.samples);
        if other.weight_sum <= 0.0 {
            return Ok(());
        }
        self.rescale_to(other.log_scale);
        let w = math::exp(other.log_scale - self.log_scale);
        let add = |mine: &mut [f32], theirs: &[f32]| {
            for (m, &t) in mine.iter_mut().zip(theirs) {
                *m += w * t;
            }
        };
        add(self.histogram, other.histogram);
        add(self.policy_sum, other.policy_sum);
        add(self.policy_square_sum, other.policy_square_sum);
        add(self.reward_sum, other.reward_sum);
        add(self.policy_entropy_sum, other.policy_entropy_sum);
        self.weight_sum += w * other.weight_sum;
        Ok(())
    }

    /// `S`.
    pub fn num_states(&self) -> usize {
        self.num_states
    }

    /// `A`.
    pub fn num_actions(&self) -> usize {
        self.num_actions
    }

    fn total(&self) -> Result<f32, Error> {
        if self.weight_sum > 0.0 {
            Ok(self.weight_sum)
        } else {
            Err(Error::ZeroWeight)
        }
    }

    /// `Hbar(x)` for every state (eq. 11), into `out` (length `S`).
    pub fn mean_entropy(&self, out: &mut [f32]) -> Result<(), Error> {
        check_len(Field::Buffer, out, self.num_states)?;
        let total = self.total()?;
        let (a_n, k) = (self.num_actions, self.bins);
        for (x, h) in out.iter_mut().enumerate() {
            let mut sum = 0.0f32;
            for a in 0..a_n {
                // In range by construction; `get` has no panic path.
                let row = self
                    .histogram
                    .get((x * a_n + a) * k..(x * a_n + a + 1) * k)
                    .unwrap_or(&[]);
                for &w in row {
                    if w > 0.0 {
                        let mu = w / total;
                        sum -= mu * math::ln(mu);
                    }
                }
            }
            *h = (sum / a_n as f32).max(0.0);
        }
        Ok(())
    }

    /// The mean policy `pi_D(x, a)` (eq. 3), into `out` (length `S A`).
    pub fn mean_policy(&self, out: &mut [f32]) -> Result<(), Error> {
        check_len(Field::Buffer, out, self.policy_sum.len())?;
        let total = self.total()?;
        for (o, &s) in out.iter_mut().zip(self.policy_sum.iter()) {
            *o = s / total;
        }
        Ok(())
    }

    /// The posterior variance of `pi(x, a)`, into `out` (length `S A`).
    pub fn policy_variance(&self, out: &mut [f32]) -> Result<(), Error> {
        check_len(Field::Buffer, out, self.policy_sum.len())?;
        let total = self.total()?;
        for ((o, &s), &s2) in out
            .iter_mut()
            .zip(self.policy_sum.iter())
            .zip(self.policy_square_sum.iter())
        {
            let mean = s / total;
            *o = (s2 / total - mean * mean).max(0.0);
        }
        Ok(())
    }

    /// The posterior mean of the entropy of each state's policy,
    /// `mean_theta H(pi_theta(x, .))`, into `out` (length `S`).
    pub fn mean_policy_entropy(&self, out: &mut [f32]) -> Result<(), Error> {
        check_len(Field::Buffer, out, self.num_states)?;
        let total = self.total()?;
        for (o, &h) in out.iter_mut().zip(self.policy_entropy_sum.iter()) {
            *o = h / total;
        }
        Ok(())
    }

    /// The posterior variance of `pi(x, .)` summed over the actions, into `out` (length
    /// `S`).
    pub fn state_policy_variance(&self, out: &mut [f32]) -> Result<(), Error> {
        check_len(Field::Buffer, out, self.num_states)?;
        let total = self.total()?;
        let a_n = self.num_actions;
        for (x, o) in out.iter_mut().enumerate() {
            let mut v = 0.0f32;
            for i in x * a_n..(x + 1) * a_n {
                let (Some(&s), Some(&s2)) = (self.policy_sum.get(i), self.policy_square_sum.get(i))
                else {
                    continue;
                };
                let mean = s / total;
                v += (s2 / total - mean * mean).max(0.0);
            }
            *o = v;
        }
        Ok(())
    }

    /// The posterior mean reward, into `out` (length `reward_len`).
    pub fn mean_reward(&self, out: &mut [f32]) -> Result<(), Error> {
        check_len(Field::Buffer, out, self.reward_sum.len())?;
        let total = self.total()?;
        for (o, &s) in out.iter_mut().zip(self.reward_sum.iter()) {
            *o = s / total;
        }
        Ok(())
    }

    /// The total weight, relative to the heaviest sample seen (1 when one sample dominates,
    /// the sample count when all weigh the same): a cheap effective-sample-size indicator.
    pub fn relative_weight(&self) -> f32 {
        self.weight_sum
    }
}

/// The Shannon entropy `-sum_a p_a ln p_a` of a distribution (terms with `p = 0` are 0).
pub fn shannon(p: &[f32]) -> f32 {
    let mut h = 0.0f32;
    for &q in p {
        if q > 0.0 {
            h -= q * math::ln(q);
        }
    }
    h.max(0.0)
}

/// Checks that a log weight is a number below `+inf` (`-inf` is a zero weight).
fn check_log_weight(log_weight: f32, at: u32) -> Result<(), Error> {
    if log_weight.is_nan() || log_weight == f32::INFINITY {
        return Err(Error::NotFinite {
            field: Field::Samples,
            at: at as usize,
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bins_follow_formats() {
        let k = 10;
        let cases = [
            (0.0, 0),
            (1e-300, 0),
            (0.05, 0),
            (0.1, 0),
            (0.100000001, 1),
            (0.15, 1),
            (0.55, 5),
            (0.999, 9),
            (1.0, 9),
        ];
        for (p, b) in cases {
            assert_eq!(bin_index(p, k), b, "p = {p}");
        }
    }

    /// FORMATS.md: `p` is in bin 0 if `p <= 1/K`, else in bin `ceil(pK) - 1`, so every
    /// interior edge `k/K` belongs to the lower bin `k - 1`, and the values just above it to
    /// bin `k`. Checked for every `k` of every `K` up to 64 on `f32` probabilities (what the
    /// core bins): the `f32` nearest to `k/K`, whose bin follows from whether it lies on, above
    /// or below the edge (decided exactly: an `f32` times `K <= 64` is exact in `f64`), and
    /// its two `f32` neighbours; and on the `f64` values `k/K` that are exact edges
    /// (`(k/K) K == k`). Catches `floor(pK)` for `ceil(pK) - 1`.
    #[test]
    fn interior_bin_edges_go_to_the_lower_bin() {
        let mut exact_edges = 0;
        for bins in 1..=64usize {
            for k in 1..=bins {
                // Where an f32 lies against the edge k/K decides its bin by the definition.
                let expected = |p: f32| {
                    let scaled = p as f64 * bins as f64;
                    let edge = k as f64;
                    if scaled == edge || (scaled < edge && scaled > edge - 1.0) {
                        k - 1
                    } else if scaled > edge && scaled < edge + 1.0 {
                        k
                    } else {
                        unreachable!("{p} is not next to {k}/{bins}")
                    }
                };
                let p = k as f32 / bins as f32;
                if p as f64 * bins as f64 == k as f64 {
                    exact_edges += 1;
                }
                assert_eq!(bin_index(p as f64, bins), expected(p), "f32 {k}/{bins}");
                let below = f32::from_bits(p.to_bits() - 1);
                assert_eq!(
                    bin_index(below as f64, bins),
                    expected(below),
                    "below {k}/{bins}"
                );
                if k < bins {
                    let above = f32::from_bits(p.to_bits() + 1);
                    assert_eq!(
                        bin_index(above as f64, bins),
                        expected(above),
                        "above {k}/{bins}"
                    );
                }
                let p = k as f64 / bins as f64;
                if p * bins as f64 == k as f64 {
                    assert_eq!(bin_index(p, bins), k - 1, "f64 edge {k}/{bins}");
                }
            }
        }
        // The powers of two and the other exact f32 edges: enough to make the edge rule bite.
        assert!(exact_edges >= 250, "{exact_edges} exact f32 edges");
    }

    /// Two tied best actions give `p = 0.5` exactly: with `K = 2` the edge `1/K` (bin 0), with
    /// `K = 4` the interior edge `2/4` (bin 1), in both cases the bin of `0.45`. A summary of a
    /// tied sample `(0.5, 0.5, 0)` and an untied one `(0.45, 0.45, 0.1)` then puts every
    /// action's two values in one bin, so `Hbar = 0`; with an edge in the upper bin, both
    /// tied actions split their two samples between two bins, and `Hbar = 2 ln 2 / 3`.
    #[test]
    fn a_tie_gives_one_half_in_the_lower_bin() {
        // The tie through the Boltzmann policy: Q = (1, 1, -1) at eta 100, so the third
        // action's weight exp(-200) is 0 in f32 and the tied pair gets 1/2 each, exactly.
        let q = [1.0f32, 1.0, -1.0];
        let tied = crate::BoltzmannPolicy::new_checked(&q, 3, 100.0).unwrap();
        let mut p = [0.0f32; 3];
        tied.write_probs(&mut p).unwrap();
        assert_eq!(p, [0.5, 0.5, 0.0]);
        let mut buf = [0.0f32; PosteriorSummary::required_len(1, 3, 2, 0)];
        let mut s = PosteriorSummary::new_checked(1, 3, 2, 0, &mut buf).unwrap();
        s.add(&p, &[]).unwrap();
        s.add(&[0.45, 0.45, 0.1], &[]).unwrap();
        let mut h = [1.0f32];
        s.mean_entropy(&mut h).unwrap();
        assert_eq!(h[0], 0.0, "0.5 and 0.45 share bin 0 of K = 2");
        // The same two samples with K = 4: 0.5 is the edge 2/4 (bin 1) and 0.45 is in bin 1
        // too; 0 and 0.1 are both in bin 0.
        let mut buf = [0.0f32; PosteriorSummary::required_len(1, 3, 4, 0)];
        let mut s = PosteriorSummary::new_checked(1, 3, 4, 0, &mut buf).unwrap();
        s.add(&p, &[]).unwrap();
        s.add(&[0.45, 0.45, 0.1], &[]).unwrap();
        s.mean_entropy(&mut h).unwrap();
        assert_eq!(h[0], 0.0, "0.5 and 0.45 share bin 1 of K = 4");
        // Control: 0.55 is past the edge (bin 2), so a sample (0.55, 0.45, 0) beside the
        // tie splits action 0's histogram evenly and leaves the others in one bin:
        // Hbar = ln 2 / 3.
        s.clear();
        s.add(&p, &[]).unwrap();
        s.add(&[0.55, 0.45, 0.0], &[]).unwrap();
        s.mean_entropy(&mut h).unwrap();
        let want = core::f32::consts::LN_2 / 3.0;
        assert!((h[0] - want).abs() < 1e-6, "{} vs {want}", h[0]);
    }

    #[test]
    fn identical_samples_have_zero_entropy_and_weights_rescale() {
        let mut buf = [0.0f32; PosteriorSummary::required_len(1, 2, 4, 1)];
        let mut s = PosteriorSummary::new_checked(1, 2, 4, 1, &mut buf).unwrap();
        s.add_log_weighted(&[0.3, 0.7], &[1.0], -200.0).unwrap();
        s.add_log_weighted(&[0.3, 0.7], &[3.0], -200.0).unwrap();
        let mut h = [1.0f32];
        s.mean_entropy(&mut h).unwrap();
        assert_eq!(h[0], 0.0);
        let mut r = [0.0f32];
        s.mean_reward(&mut r).unwrap();
        assert!((r[0] - 2.0).abs() < 1e-6);
        // A sample a hundred nats heavier dominates completely.
        s.add_log_weighted(&[0.9, 0.1], &[10.0], -100.0).unwrap();
        s.mean_reward(&mut r).unwrap();
        assert!((r[0] - 10.0).abs() < 1e-4, "{r:?}");
    }
}
