//! Owned storage for transitions, in the CSR ([`TransitionStorage`]) or the padded layout
//! ([`PaddedStorage`]), which a firmware `static` can hold.

use super::layout::{CsrRows, Layout, PaddedRows, rows_share_next};
use super::padded::PADDED_WIDTH;
use super::transitions::Transitions;
use crate::error::{Error, Field};

/// Owned storage for the transitions of an MDP with at most `S` states, `A` actions and
/// `NNZ` nonzeros; `const fn new()` so that firmware can keep it in a `static`.
///
/// The arrays are private: they are written only by [`fill`](Self::fill) (or a world's
/// `build_into`, which calls it), which validates what was written, so that
/// [`transitions`](Self::transitions) hands out the view without checking again.
#[derive(Clone, Debug)]
pub struct TransitionStorage<const S: usize, const A: usize, const NNZ: usize> {
    run_end: [[u32; A]; S],
    next: [u16; NNZ],
    prob: [f32; NNZ],
    num_states: usize,
    num_nonzeros: usize,
}

impl<const S: usize, const A: usize, const NNZ: usize> TransitionStorage<S, A, NNZ> {
    /// Empty storage (no states until filled); all zeros, so that a `static` of it lands in
    /// `.bss` and costs no flash.
    pub const fn new() -> Self {
        TransitionStorage {
            run_end: [[0; A]; S],
            next: [0; NNZ],
            prob: [0.0; NNZ],
            num_states: 0,
            num_nonzeros: 0,
        }
    }

    /// Fills the storage for `num_states` states: `build` receives the run ends of exactly
    /// `num_states * A` rows and the whole `next` and `prob` arrays, writes the CSR layout of
    /// [`Transitions`] and returns the number of nonzeros it used. What it wrote is then
    /// validated by [`Transitions::new_checked`].
    ///
    /// Errors: [`Error::Capacity`] ([`Field::NumStates`]) when `num_states > S`, before
    /// `build` runs; [`Error::Capacity`] ([`Field::NextState`]) when `build` reports more than
    /// `NNZ` nonzeros; `build`'s own error; or the validation's. After an error the storage
    /// holds no states.
    pub fn fill(
        &mut self,
        num_states: usize,
        build: impl FnOnce(&mut [u32], &mut [u16], &mut [f32]) -> Result<usize, Error>,
    ) -> Result<Transitions<'_>, Error> {
        if num_states > S {
            return Err(Error::Capacity {
                field: Field::NumStates,
                capacity: S,
            });
        }
        self.num_states = 0;
        self.num_nonzeros = 0;
        let rows = num_states * A;
        let written = build(
            &mut self.run_end.as_flattened_mut()[..rows],
            &mut self.next,
            &mut self.prob,
        )?;
        if written > NNZ {
            return Err(Error::Capacity {
                field: Field::NextState,
                capacity: NNZ,
            });
        }
        Transitions::new_checked(
            num_states,
            A,
            &self.run_end.as_flattened()[..rows],
            &self.next[..written],
            &self.prob[..written],
        )?;
        self.num_states = num_states;
        self.num_nonzeros = written;
        self.transitions()
    }

    /// The validated transitions; [`Error::Count`] ([`Field::NumStates`]) while the storage
    /// is empty. (Looks at every row once, for [`Transitions::num_alike_states`].)
    pub fn transitions(&self) -> Result<Transitions<'_>, Error> {
        if self.num_states == 0 {
            return Err(Error::Count {
                field: Field::NumStates,
                min: 1,
                max: S,
                got: 0,
            });
        }
        let rows = self.num_states * A;
        let run_end = self.run_end.as_flattened().get(..rows).unwrap_or(&[]);
        let next = self.next.get(..self.num_nonzeros).unwrap_or(&[]);
        let prob = self.prob.get(..self.num_nonzeros).unwrap_or(&[]);
        Ok(Transitions {
            num_states: self.num_states,
            num_actions: A,
            layout: Layout::Csr(CsrRows {
                run_end,
                next,
                prob,
            }),
            alike_states: 0,
        }
        .with_alike_count())
    }

    /// The number of states in use (0 until filled).
    pub fn num_states(&self) -> usize {
        self.num_states
    }

    /// The number of nonzeros in use.
    pub fn num_nonzeros(&self) -> usize {
        self.num_nonzeros
    }
}

/// Owned storage for padded transitions ([`Transitions::padded_checked`]) of an MDP with at
/// most `S` states and `A` actions; `const fn new()` for a `static` (all zeros: `.bss`).
#[derive(Clone, Debug)]
pub struct PaddedStorage<const S: usize, const A: usize> {
    next: [[[u16; PADDED_WIDTH]; A]; S],
    prob: [[[f32; PADDED_WIDTH]; A]; S],
    num_states: usize,
}

impl<const S: usize, const A: usize> PaddedStorage<S, A> {
    /// Empty storage (no states until filled).
    pub const fn new() -> Self {
        PaddedStorage {
            next: [[[0; PADDED_WIDTH]; A]; S],
            prob: [[[0.0; PADDED_WIDTH]; A]; S],
            num_states: 0,
        }
    }

    /// Fills the storage for `num_states` states: `build` receives exactly `num_states * A`
    /// rows of `next` and `prob`, writes them, and they are validated by
    /// [`Transitions::padded_checked`]. Errors as [`TransitionStorage::fill`]; after an error
    /// the storage holds no states.
    pub fn fill(
        &mut self,
        num_states: usize,
        build: impl FnOnce(&mut [[u16; PADDED_WIDTH]], &mut [[f32; PADDED_WIDTH]]) -> Result<(), Error>,
    ) -> Result<Transitions<'_>, Error> {
        if num_states > S {
            return Err(Error::Capacity {
                field: Field::NumStates,
                capacity: S,
            });
        }
        self.num_states = 0;
        let rows = num_states * A;
        let (Some(next), Some(prob)) = (
            self.next.as_flattened_mut().get_mut(..rows),
            self.prob.as_flattened_mut().get_mut(..rows),
        ) else {
            return Err(Error::Capacity {
                field: Field::NumStates,
                capacity: S,
            });
        };
        build(next, prob)?;
        Transitions::padded_checked(num_states, A, next, prob)?;
        self.num_states = num_states;
        self.transitions()
    }

    /// The validated transitions; [`Error::Count`] ([`Field::NumStates`]) while empty. (Looks
    /// at every row once, for [`Transitions::shares_next_states`] and
    /// [`Transitions::num_alike_states`].)
    pub fn transitions(&self) -> Result<Transitions<'_>, Error> {
        if self.num_states == 0 {
            return Err(Error::Count {
                field: Field::NumStates,
                min: 1,
                max: S,
                got: 0,
            });
        }
        let rows = self.num_states * A;
        let next = self.next.as_flattened().get(..rows).unwrap_or(&[]);
        let prob = self.prob.as_flattened().get(..rows).unwrap_or(&[]);
        Ok(Transitions {
            num_states: self.num_states,
            num_actions: A,
            layout: Layout::Padded(PaddedRows {
                next,
                prob,
                shared_next: rows_share_next(next, A),
            }),
            alike_states: 0,
        }
        .with_alike_count())
    }

    /// The number of states in use (0 until filled).
    pub fn num_states(&self) -> usize {
        self.num_states
    }
}

impl<const S: usize, const A: usize> Default for PaddedStorage<S, A> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const S: usize, const A: usize, const NNZ: usize> Default for TransitionStorage<S, A, NNZ> {
    fn default() -> Self {
        Self::new()
    }
}
