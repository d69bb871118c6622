//! The Boltzmann expert model (paper eq. 2) and the likelihood of a demonstration.
//!
//! `L_r(x, a) = exp(eta Q*(x,a) - logsumexp_b eta Q*(x,b))`, computed in log space from the
//! differences `Q*(x,b) - max_c Q*(x,c)` so that it stays finite and exact for `eta = 500`
//! and `|Q| = 1000`.

use crate::error::{Error, Field, check_len};
use crate::math;
use crate::mdp::{Demonstration, MAX_ACTIONS};

/// The Boltzmann (softmax) policy of a `Q` table with confidence `eta`.
#[derive(Clone, Copy, Debug)]
pub struct BoltzmannPolicy<'a> {
    q: &'a [f32],
    num_actions: usize,
    eta: f32,
}

impl<'a> BoltzmannPolicy<'a> {
    /// Checks `q.len()` is a non-zero multiple of `num_actions`, `q` finite and `eta >= 0`
    /// finite.
    pub fn new_checked(q: &'a [f32], num_actions: usize, eta: f32) -> Result<Self, Error> {
        if num_actions == 0 || num_actions > MAX_ACTIONS {
            return Err(Error::Count {
                field: Field::NumActions,
                min: 1,
                max: MAX_ACTIONS,
                got: num_actions,
            });
        }
        if q.is_empty() || !q.len().is_multiple_of(num_actions) {
            let rows = (q.len() / num_actions).max(1);
            return Err(Error::Shape {
                field: Field::Q,
                expected: rows * num_actions,
                got: q.len(),
            });
        }
        crate::error::check_finite(Field::Q, q)?;
        check_eta(eta)?;
        Ok(BoltzmannPolicy {
            q,
            num_actions,
            eta,
        })
    }

    /// The number of states of the table.
    pub fn num_states(&self) -> usize {
        // `num_actions >= 1` (checked); `checked_div` lets the compiler drop the panic path.
        self.q.len().checked_div(self.num_actions).unwrap_or(0)
    }

    /// The number of actions.
    pub fn num_actions(&self) -> usize {
        self.num_actions
    }

    /// `eta`.
    pub fn eta(&self) -> f32 {
        self.eta
    }

    /// Row `x` of `Q` (empty out of range: callers pass checked states, and `get` has no
    /// panic path).
    fn row(&self, x: usize) -> &'a [f32] {
        let n = self.num_actions;
        self.q.get(x * n..(x + 1) * n).unwrap_or(&[])
    }

    /// `eta (q - m)` for a difference `q - m <= 0`; 0 for `eta = 0` even when the difference
    /// overflowed to `-inf` (a row of finite `Q` spread wider than `f32`'s range, found by
    /// fuzzing), where the product would be NaN: the `eta = 0` policy is uniform.
    #[inline(always)]
    fn scaled(&self, difference: f32) -> f32 {
        if self.eta == 0.0 && difference == f32::NEG_INFINITY {
            0.0
        } else {
            self.eta * difference
        }
    }

    /// `ln sum_b exp(eta (Q(x,b) - max_c Q(x,c)))`, and that max.
    fn log_normaliser(&self, x: usize) -> (f32, f32) {
        let q_x = self.row(x);
        let m = q_x.iter().copied().fold(f32::NEG_INFINITY, f32::max);
        let s: f32 = q_x.iter().map(|&q| math::exp(self.scaled(q - m))).sum();
        (m, math::ln(s))
    }

    /// `ln L(x, a)`; `None` when out of range.
    pub fn log_prob(&self, x: usize, a: usize) -> Option<f32> {
        if x >= self.num_states() || a >= self.num_actions {
            return None;
        }
        let (m, lse) = self.log_normaliser(x);
        let q = self.row(x).get(a).copied().unwrap_or(f32::NEG_INFINITY);
        Some(self.scaled(q - m) - lse)
    }

    /// Writes `ln L(x, a)` for every state-action (length `S * A`).
    pub fn write_log_probs(&self, out: &mut [f32]) -> Result<(), Error> {
        check_len(Field::Buffer, out, self.q.len())?;
        // `num_actions >= 1` (checked); `max(1)` lets the compiler drop the zero-chunk panic.
        for (x, out_x) in out.chunks_exact_mut(self.num_actions.max(1)).enumerate() {
            let (m, lse) = self.log_normaliser(x);
            for (o, &q) in out_x.iter_mut().zip(self.row(x)) {
                *o = self.scaled(q - m) - lse;
            }
        }
        Ok(())
    }

    /// Writes `L(x, a)` for every state-action (length `S * A`).
    pub fn write_probs(&self, out: &mut [f32]) -> Result<(), Error> {
        self.write_log_probs(out)?;
        out.iter_mut().for_each(|v| *v = math::exp(*v));
        Ok(())
    }

    /// Writes the probabilities of one state into `out` (length `A`).
    pub fn write_state_probs(&self, x: usize, out: &mut [f32]) -> Result<(), Error> {
        check_len(Field::Buffer, out, self.num_actions)?;
        if x >= self.num_states() {
            return Err(Error::Index {
                field: Field::DemoState,
                at: 0,
                value: x,
                limit: self.num_states(),
            });
        }
        let (m, lse) = self.log_normaliser(x);
        for (o, &q) in out.iter_mut().zip(self.row(x)) {
            *o = math::exp(self.scaled(q - m) - lse);
        }
        Ok(())
    }

    fn check_demo(&self, demo: &Demonstration<'_>) -> Result<(), Error> {
        for (at, p) in demo.pairs().iter().enumerate() {
            if p.state as usize >= self.num_states() {
                let (value, limit) = (p.state as usize, self.num_states());
                return Err(Error::Index {
                    field: Field::DemoState,
                    at,
                    value,
                    limit,
                });
            }
            if p.action as usize >= self.num_actions {
                let (value, limit) = (p.action as usize, self.num_actions);
                return Err(Error::Index {
                    field: Field::DemoAction,
                    at,
                    value,
                    limit,
                });
            }
        }
        Ok(())
    }

    /// The log-likelihood of a demonstration, `sum_i ln L(x_i, a_i)`.
    pub fn log_likelihood(&self, demo: &Demonstration<'_>) -> Result<f32, Error> {
        self.check_demo(demo)?;
        Ok(self.log_likelihood_unchecked(demo))
    }

    /// The sum over the pairs, compensated ([`math::sum`]): a million pairs stay within a few
    /// ulps of the exact sum.
    pub(crate) fn log_likelihood_unchecked(&self, demo: &Demonstration<'_>) -> f32 {
        math::sum(demo.pairs().iter().map(|p| {
            let (x, a) = (p.state as usize, p.action as usize);
            let (m, lse) = self.log_normaliser(x);
            // Checked pairs are in range; `get` has no panic path.
            let q = self.row(x).get(a).copied().unwrap_or(f32::NEG_INFINITY);
            self.scaled(q - m) - lse
        }))
    }

    /// `dLogLik/dQ*(y, b) = eta sum_i ([y = x_i][b = a_i] - L(x_i, b) [y = x_i])` into `out`
    /// (length `S * A`).
    pub fn dloglik_dq(&self, demo: &Demonstration<'_>, out: &mut [f32]) -> Result<(), Error> {
        self.check_demo(demo)?;
        check_len(Field::Buffer, out, self.q.len())?;
        self.dloglik_dq_unchecked(demo, out);
        Ok(())
    }

    /// Counts the pairs per state-action first (exact in `f32` up to 2^24 pairs per cell), so
    /// that `g(x, b) = eta (n(x, b) - n(x) L(x, b))` is rounded once per entry, whatever the
    /// number of pairs.
    pub(crate) fn dloglik_dq_unchecked(&self, demo: &Demonstration<'_>, out: &mut [f32]) {
        out.fill(0.0);
        // `num_actions >= 1` (checked); `max(1)` lets the compiler drop the zero-chunk panic.
        let a_n = self.num_actions.max(1);
        for p in demo.pairs() {
            // Checked pairs are in range; `get_mut` has no panic path.
            if let Some(c) = out.get_mut(p.state as usize * a_n + p.action as usize) {
                *c += 1.0;
            }
        }
        for (x, counts) in out.chunks_exact_mut(a_n).enumerate() {
            let n: f32 = counts.iter().sum();
            if n == 0.0 {
                continue;
            }
            let (m, lse) = self.log_normaliser(x);
            for (o, &q) in counts.iter_mut().zip(self.row(x)) {
                *o = self.eta * (*o - n * math::exp(self.scaled(q - m) - lse));
            }
        }
    }
}

/// Checks that `eta` is finite and non-negative.
pub fn check_eta(eta: f32) -> Result<(), Error> {
    if !eta.is_finite() {
        return Err(Error::NotFinite {
            field: Field::Eta,
            at: 0,
        });
    }
    if eta < 0.0 {
        return Err(Error::OutOfRange {
            field: Field::Eta,
            at: 0,
            value: eta,
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A table that is not whole rows names the length of the whole rows it holds.
    #[test]
    fn a_ragged_table_names_the_length_it_needs() {
        let q = [0.0f32; 7];
        assert_eq!(
            BoltzmannPolicy::new_checked(&q, 3, 1.0).map(|_| ()),
            Err(Error::Shape {
                field: Field::Q,
                expected: 6,
                got: 7
            })
        );
        assert_eq!(
            BoltzmannPolicy::new_checked(&q[..2], 3, 1.0).map(|_| ()),
            Err(Error::Shape {
                field: Field::Q,
                expected: 3,
                got: 2
            })
        );
    }

    #[test]
    fn eta_zero_is_uniform_even_when_a_row_of_q_spans_more_than_f32() {
        // Found by fuzzing: Q(x, b) - max Q(x, .) overflowed to -inf and 0 * -inf was NaN.
        let q = [-1.7095956e38f32, 3.3839237e38, 0.0, 1.0];
        let pi = BoltzmannPolicy::new_checked(&q, 4, 0.0).unwrap();
        let mut p = [0.0f32; 4];
        pi.write_probs(&mut p).unwrap();
        assert_eq!(p, [0.25; 4]);
        // With eta > 0 the far action's probability underflows to 0, as it should.
        let pi = BoltzmannPolicy::new_checked(&q, 4, 1.0).unwrap();
        pi.write_probs(&mut p).unwrap();
        assert_eq!(p, [0.0, 1.0, 0.0, 0.0]);
    }
}
