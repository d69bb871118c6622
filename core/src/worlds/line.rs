//! The paper's one-dimensional line (section 4.1).

use super::{Chain, Successors, World};
use crate::error::{Error, Field, check_len};

/// The paper's section 4.1 problem, generalised: `n` evenly spaced positions
/// `x_i = lo + (hi - lo) * i / (n - 1)`, actions `l` and `r` moving one position left or
/// right, with walls at the ends (the dynamics of a [`Chain`] of `n` states).
/// [`Line::paper`] is the paper's case, 21 states in `[-1, 1]`.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Line {
    chain: Chain,
    lo: f32,
    hi: f32,
}

impl Line {
    /// The action names: `l` (index 0) and `r` (index 1).
    pub const ACTIONS: [&'static str; 2] = ["l", "r"];
    /// The number of actions.
    pub const NUM_ACTIONS: usize = 2;
    /// The number of quadratic features `[x^2, x, 1]`.
    pub const NUM_FEATURES: usize = 3;
    /// The largest allowed `|lo|` and `|hi|`, so that `x^2` stays finite in `f32`.
    pub const MAX_ABS_POSITION: f32 = 1e18;

    /// The paper's line: 21 states `x` in `{-1.0, -0.9, ..., 1.0}`.
    pub const fn paper() -> Self {
        Line {
            chain: Chain { num_states: 21 },
            lo: -1.0,
            hi: 1.0,
        }
    }

    /// Checks `2 <= num_states <= 65535` ([`Error::Count`], [`Field::NumStates`]), `lo` and
    /// `hi` finite ([`Error::NotFinite`], [`Field::Bounds`], `at` 0 for `lo`, 1 for `hi`)
    /// with magnitude at most [`Line::MAX_ABS_POSITION`] ([`Error::OutOfRange`]) and
    /// `lo < hi` ([`Error::Bounds`]).
    pub fn new_checked(num_states: usize, lo: f32, hi: f32) -> Result<Self, Error> {
        let chain = Chain::new_checked(num_states)?;
        for (at, value) in [lo, hi].into_iter().enumerate() {
            if !value.is_finite() {
                return Err(Error::NotFinite {
                    field: Field::Bounds,
                    at,
                });
            }
            if value.abs() > Self::MAX_ABS_POSITION {
                return Err(Error::OutOfRange {
                    field: Field::Bounds,
                    at,
                    value,
                });
            }
        }
        if lo >= hi {
            return Err(Error::Bounds { at: 0, lo, hi });
        }
        Ok(Line { chain, lo, hi })
    }

    /// The leftmost position (state 0).
    pub fn lo(&self) -> f32 {
        self.lo
    }

    /// The rightmost position (state `n - 1`).
    pub fn hi(&self) -> f32 {
        self.hi
    }

    /// The position of state `s` in `f64` (`s < n`): a convex combination of the end
    /// points, so that the ends are exact and a symmetric line has an exact 0.
    fn position_f64(&self, s: usize) -> f64 {
        let last = self.chain.num_states - 1;
        let (i, j) = (s as f64, (last - s.min(last)) as f64);
        (f64::from(self.lo) * j + f64::from(self.hi) * i) / last as f64
    }

    /// The position `x` of state `s`, or `None` for `s >= n`.
    pub fn position(&self, s: usize) -> Option<f32> {
        (s < self.num_states()).then(|| self.position_f64(s) as f32)
    }

    /// Writes the position `x` of every state; `out.len()` must be `n` ([`Error::Shape`],
    /// [`Field::Buffer`]).
    pub fn positions(&self, out: &mut [f32]) -> Result<(), Error> {
        check_len(Field::Buffer, out, self.num_states())?;
        for (s, x) in out.iter_mut().enumerate() {
            *x = self.position_f64(s) as f32;
        }
        Ok(())
    }

    /// Writes the row-major `n x 3` feature matrix with rows `[x^2, x, 1]`; `out.len()`
    /// must be `3 * n` ([`Error::Shape`], [`Field::Features`]). `x^2` is rounded once from
    /// the exact position, and the `x` column equals [`Line::positions`].
    pub fn quadratic_features(&self, out: &mut [f32]) -> Result<(), Error> {
        check_len(Field::Features, out, self.num_states() * Self::NUM_FEATURES)?;
        for (s, row) in out.chunks_exact_mut(Self::NUM_FEATURES).enumerate() {
            let x = self.position_f64(s);
            row.copy_from_slice(&[(x * x) as f32, x as f32, 1.0]);
        }
        Ok(())
    }
}

impl World for Line {
    fn num_states(&self) -> usize {
        self.chain.num_states
    }

    fn action_names(&self) -> &'static [&'static str] {
        &Self::ACTIONS
    }

    /// As the [`Chain`]'s.
    fn successors(&self, s: usize, a: usize) -> Successors {
        self.chain.successors(s, a)
    }

    /// As the [`Chain`]'s.
    fn step(&self, s: usize, a: usize) -> Option<usize> {
        self.chain.step(s, a)
    }

    /// `2 n`.
    fn max_nonzeros(&self) -> usize {
        self.chain.max_nonzeros()
    }
}
