//! Draws from a caller's seeded generator (`rand_core::Rng`; `rand_xoshiro` in the host and
//! the tests). Every random choice of the core goes through here, so the same seed gives the
//! same draws on the host and on the firmware.

use rand_core::Rng;

use crate::math;

/// Uniform in `[0, 1)`, from the top 24 bits of one `u32` (every value is an exact `f32`).
pub fn uniform01<R: Rng + ?Sized>(rng: &mut R) -> f32 {
    (rng.next_u32() >> 8) as f32 * (1.0 / 16_777_216.0)
}

/// Uniform in `0..n` without modulo bias (rejection sampling); 0 when `n == 0`.
pub fn below<R: Rng + ?Sized>(rng: &mut R, n: u32) -> u32 {
    if n <= 1 {
        return 0;
    }
    // Accept only draws below the largest multiple of n.
    let zone = u32::MAX - (u32::MAX % n);
    loop {
        let v = rng.next_u32();
        if v < zone {
            return v % n;
        }
    }
}

/// A standard normal draw (Box-Muller, one of the pair).
pub fn standard_normal<R: Rng + ?Sized>(rng: &mut R) -> f32 {
    // u1 in (0, 1] so that ln(u1) is finite.
    let u1 = 1.0 - uniform01(rng);
    let u2 = uniform01(rng);
    math::sqrt(-2.0 * math::ln(u1)) * math::cos(core::f32::consts::TAU * u2)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand_core::SeedableRng;
    use rand_xoshiro::Xoshiro256PlusPlus;

    #[test]
    fn uniform_and_below_stay_in_range_and_are_reproducible() {
        let mut a = Xoshiro256PlusPlus::seed_from_u64(7);
        let mut b = Xoshiro256PlusPlus::seed_from_u64(7);
        for _ in 0..1000 {
            let u = uniform01(&mut a);
            assert!((0.0..1.0).contains(&u));
            assert_eq!(u, uniform01(&mut b));
            let k = below(&mut a, 7);
            assert!(k < 7);
            assert_eq!(k, below(&mut b, 7));
        }
        assert_eq!(below(&mut a, 0), 0);
    }

    #[test]
    fn normal_draws_have_unit_variance() {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
        let n = 20_000;
        let (mut s, mut s2) = (0.0f64, 0.0f64);
        for _ in 0..n {
            let z = standard_normal(&mut rng) as f64;
            s += z;
            s2 += z * z;
        }
        let mean = s / n as f64;
        let var = s2 / n as f64 - mean * mean;
        assert!(mean.abs() < 0.03, "{mean}");
        assert!((var - 1.0).abs() < 0.05, "{var}");
    }
}
