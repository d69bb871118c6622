//! The one place where the core calls transcendental functions.
//!
//! By default `exp` and `ln` are `libm`'s `expf` and `logf` (correctly rounded to within an
//! ulp or so). With the `fast-math` feature, `exp` goes through `micromath` instead (relative
//! error up to 2.4e-3; on an x86-64 host it is about twice as slow as `libm`'s, and its speed
//! on the Cortex-M4F has not been measured in isolation: see the README); `ln` stays on
//! `libm` because `micromath`'s `ln` has absolute errors near 0.1.

/// `e^x`.
#[inline]
pub fn exp(x: f32) -> f32 {
    #[cfg(feature = "fast-math")]
    {
        // micromath's approximation misbehaves far below the f32 range; clamp to exact 0.
        if x < -87.0 {
            return 0.0;
        }
        micromath::F32Ext::exp(x)
    }
    #[cfg(not(feature = "fast-math"))]
    {
        libm::expf(x)
    }
}

/// The natural logarithm.
#[inline]
pub fn ln(x: f32) -> f32 {
    libm::logf(x)
}

/// The square root (used by the samplers).
#[inline]
pub fn sqrt(x: f32) -> f32 {
    libm::sqrtf(x)
}

/// The cosine (used by the samplers' normal draws).
#[inline]
pub fn cos(x: f32) -> f32 {
    libm::cosf(x)
}

/// `x` clamped into `[lo, hi]`: exactly `f32::clamp` (NaN stays NaN) without its assertion
/// `lo <= hi`, which is a panic path the compiler cannot remove when the bounds come from
/// checked data (for `lo > hi` the result is `hi` when `x > hi`, else `lo` when `x < lo`).
#[inline(always)]
pub fn clamp(x: f32, lo: f32, hi: f32) -> f32 {
    let mut x = x;
    if x < lo {
        x = lo;
    }
    if x > hi {
        x = hi;
    }
    x
}

/// `ln(sum_i exp(z_i))`, stable for any finite inputs; `-inf` for an empty slice.
pub fn log_sum_exp(z: &[f32]) -> f32 {
    let m = z.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    if !m.is_finite() {
        return m;
    }
    let s: f32 = z.iter().map(|&v| exp(v - m)).sum();
    m + ln(s)
}

/// A compensated sum in `f32` (Kahan-Babuska-Klein, the second-order Neumaier sum): the
/// running sum, the rounding error it has lost, and the error of that correction, so that the
/// sum of many terms (a million demonstration pairs, the states of a large MDP) stays within a
/// few ulps of the exact sum instead of drifting by up to `n` ulps.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Compensated {
    sum: f32,
    lost: f32,
    lost_of_lost: f32,
}

/// `a + b` and its exact rounding error (Neumaier's branch: the larger term first).
#[inline]
fn two_sum(a: f32, b: f32) -> (f32, f32) {
    let s = a + b;
    let e = if a.abs() >= b.abs() {
        (a - s) + b
    } else {
        (b - s) + a
    };
    (s, e)
}

impl Compensated {
    /// Zero.
    pub const fn new() -> Self {
        Compensated {
            sum: 0.0,
            lost: 0.0,
            lost_of_lost: 0.0,
        }
    }

    /// The sum with `x` added.
    #[inline]
    #[must_use]
    pub fn plus(self, x: f32) -> Self {
        let (sum, e) = two_sum(self.sum, x);
        let (lost, ee) = two_sum(self.lost, e);
        Compensated {
            sum,
            lost,
            lost_of_lost: self.lost_of_lost + ee,
        }
    }

    /// The compensated value.
    #[inline]
    pub fn value(self) -> f32 {
        self.sum + (self.lost + self.lost_of_lost)
    }
}

/// The compensated sum of `values`.
pub fn sum(values: impl IntoIterator<Item = f32>) -> f32 {
    values
        .into_iter()
        .fold(Compensated::new(), Compensated::plus)
        .value()
}

#[cfg(test)]
mod tests {
    use super::*;

    extern crate std;

    /// The distance in units in the last place between two finite `f32` of the same sign.
    fn ulps(a: f32, b: f32) -> u32 {
        assert_eq!(a.is_sign_negative(), b.is_sign_negative(), "{a} vs {b}");
        a.to_bits().abs_diff(b.to_bits())
    }

    /// `exp` at the error its documentation states, against `std`'s `f64` `exp` (the
    /// platform's libm, not the `libm` crate) on 200,001 points of `[-87, 0]` (the range the
    /// core uses: differences from a maximum) and of `[0, 88]`: by default "correctly
    /// rounded to within an ulp" (at most 1 ulp from the correctly rounded result); under
    /// `fast-math` a relative error of at most 2.4e-3 on `[-87, 0]` and exactly 0 below
    /// -87.
    #[test]
    fn exp_meets_its_documented_error() {
        let n = 100_000;
        let mut worst = (0u32, 0.0f64, 0.0f32);
        for i in 0..=2 * n {
            let x = if i <= n {
                -87.0 * (i as f32 / n as f32)
            } else {
                88.0 * ((i - n) as f32 / n as f32)
            };
            let want = std::primitive::f64::exp(x as f64);
            let got = exp(x);
            #[cfg(not(feature = "fast-math"))]
            {
                let u = ulps(got, want as f32);
                if u > worst.0 {
                    worst = (u, want, x);
                }
            }
            #[cfg(feature = "fast-math")]
            if x <= 0.0 {
                let rel = ((got as f64 - want) / want).abs();
                assert!(
                    rel <= 2.4e-3,
                    "exp({x}) = {got}, want {want}: relative {rel}"
                );
                worst.1 = worst.1.max(rel);
            }
        }
        #[cfg(not(feature = "fast-math"))]
        assert!(
            worst.0 <= 1,
            "exp: {} ulps at x = {} (want {})",
            worst.0,
            worst.2,
            worst.1
        );
        assert_eq!(exp(-1000.0), 0.0);
        assert_eq!(exp(0.0), 1.0);
    }

    /// `ln` (always `libm`'s `logf`) within 1 ulp of the correctly rounded result, against
    /// `std`'s `f64` `ln`, on 200,001 log-spaced points of `[1e-30, 1e30]`; `ln(1) = 0`
    /// exactly and `ln(0) = -inf`.
    #[test]
    fn ln_meets_its_documented_error() {
        let n = 200_000;
        for i in 0..=n {
            let x = std::primitive::f64::powf(10.0, -30.0 + 60.0 * (i as f64 / n as f64)) as f32;
            let want = std::primitive::f64::ln(x as f64) as f32;
            let got = ln(x);
            if want == 0.0 {
                assert_eq!(got, 0.0, "ln({x})");
                continue;
            }
            assert!(ulps(got, want) <= 1, "ln({x}) = {got}, want {want}");
        }
        assert_eq!(ln(1.0), 0.0);
        assert_eq!(ln(0.0), f32::NEG_INFINITY);
    }

    #[test]
    fn compensated_sums_keep_what_plain_f32_sums_lose() {
        // 1 + a million times 1e-8: plain f32 never moves off 1 (each term is below half an
        // ulp of 1); the compensated sum finds the 0.01.
        let plain = (0..1_000_000).fold(1.0f32, |s, _| s + 1e-8);
        assert_eq!(plain, 1.0);
        let terms = core::iter::once(1.0f32).chain((0..1_000_000).map(|_| 1e-8));
        let total = sum(terms);
        assert!((total - 1.01).abs() < 1e-6, "{total}");
        // Cancellation: (1e8 + 1 - 1e8) is 1, not 0.
        assert_eq!(sum([1e8f32, 1.0, -1e8]), 1.0);
    }

    #[test]
    fn log_sum_exp_is_stable() {
        let z = [1000.0f32, 1000.0];
        assert!((log_sum_exp(&z) - (1000.0 + core::f32::consts::LN_2)).abs() < 1e-3);
        let z = [-1000.0f32, -1e6];
        assert!((log_sum_exp(&z) + 1000.0).abs() < 1e-3);
        assert_eq!(log_sum_exp(&[]), f32::NEG_INFINITY);
    }
}
