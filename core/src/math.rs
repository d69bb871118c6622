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

/// `ln(sum_i exp(z_i))`, stable for any finite inputs; `-inf` for an empty slice.
pub fn log_sum_exp(z: &[f32]) -> f32 {
    let m = z.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    if !m.is_finite() {
        return m;
    }
    let s: f32 = z.iter().map(|&v| exp(v - m)).sum();
    m + ln(s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exp_and_ln_agree_with_known_values() {
        assert!((exp(1.0) - core::f32::consts::E).abs() < 1e-2);
        assert!((ln(core::f32::consts::E) - 1.0).abs() < 1e-6);
        assert_eq!(exp(-1000.0), 0.0);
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
