//! The values the rows read ([`Values`]: a slice, cells, or a [`SmallValues`] copy of a small
//! MDP's) and the cells a Gauss-Seidel sweep writes ([`StateCells`]).

use core::cell::Cell;

use super::index::StateIndex;

/// Values the rows read: a plain slice (Jacobi sweeps, the adjoint) or a slice of cells
/// (Gauss-Seidel sweeps, which write each state's new value while the next states read it).
pub(crate) trait Values {
    /// `v[y]`, clamped into range so that the compiler needs no bounds check (validated next
    /// states are always in range; `v` is not empty).
    fn at<I: StateIndex>(&self, y: I) -> f32;
    /// `v[y]`, `None` out of range (one compare and a branch never taken).
    fn get_value<I: StateIndex>(&self, y: I) -> Option<f32>;
}

impl Values for [f32] {
    #[inline(always)]
    fn at<I: StateIndex>(&self, y: I) -> f32 {
        let last = self.len().saturating_sub(1);
        self.get(y.index().min(last)).copied().unwrap_or(0.0)
    }

    #[inline(always)]
    fn get_value<I: StateIndex>(&self, y: I) -> Option<f32> {
        self.get(y.index()).copied()
    }
}

impl Values for [core::cell::Cell<f32>] {
    #[inline(always)]
    fn at<I: StateIndex>(&self, y: I) -> f32 {
        let last = self.len().saturating_sub(1);
        self.get(y.index().min(last))
            .map_or(0.0, core::cell::Cell::get)
    }

    #[inline(always)]
    fn get_value<I: StateIndex>(&self, y: I) -> Option<f32> {
        self.get(y.index()).map(core::cell::Cell::get)
    }
}

/// The state count up to which the padded sweeps read the values from a [`SmallValues`]:
/// 256 (a copy of 1 KiB), or 32 (128 B) with the feature `small-ram`, for parts of 16 KiB of
/// RAM, where each copy in a stack frame or in lent rows counts. A power of two.
pub(crate) const SMALL_STATES: usize = if cfg!(feature = "small-ram") { 32 } else { 256 };

/// The cell of state `y` in a [`SmallValues`]: its low bits, `y` itself for `y <
/// SMALL_STATES` and in range of the array for any `y`.
#[inline(always)]
fn slot(y: usize) -> usize {
    y & (SMALL_STATES - 1)
}

/// The values of an MDP of at most [`SMALL_STATES`] states, copied into a fixed array that a
/// next state's low bits index. A validated next state `y < S <= SMALL_STATES` is its own
/// low bits, and every such index is in range of the array, so the sweeps read without a
/// bounds check (a slice of runtime length needs one compare per pair: a quarter of the
/// pair's instructions on the Cortex-M4F).
pub(crate) struct SmallValues {
    cells: [Cell<f32>; SMALL_STATES],
    len: usize,
}

impl core::fmt::Debug for SmallValues {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("SmallValues")
            .field("len", &self.len)
            .finish_non_exhaustive()
    }
}

impl SmallValues {
    /// No values: all zeros. Taken as `const { SmallValues::empty() }`, a constant filled
    /// into its place, not an array built and moved.
    pub(crate) const fn empty() -> Self {
        SmallValues {
            cells: [const { Cell::new(0.0) }; SMALL_STATES],
            len: 0,
        }
    }

    /// Whether values of `len` states fit ([`SMALL_STATES`] at most).
    #[inline(always)]
    pub(crate) fn fits(len: usize) -> bool {
        len <= SMALL_STATES
    }

    /// A copy of `v`, or `None` when it has more than [`SMALL_STATES`] entries.
    #[inline(always)]
    pub(crate) fn load(v: &[f32]) -> Option<Self> {
        let mut values = const { Self::empty() };
        values.fill(v).then_some(values)
    }

    /// Takes a copy of `v` in place; false (and nothing taken) when it has more than
    /// [`SMALL_STATES`] entries. A local `const { SmallValues::empty() }` filled by this is one copy in
    /// the frame, where [`load`](Self::load)'s result moved into place can be two.
    #[inline(always)]
    pub(crate) fn fill(&mut self, v: &[f32]) -> bool {
        if !Self::fits(v.len()) {
            return false;
        }
        self.len = v.len();
        for (cell, &x) in self.cells.iter().zip(v) {
            cell.set(x);
        }
        true
    }

    /// The loaded values, one cell per state.
    #[inline(always)]
    pub(crate) fn cells(&self) -> &[Cell<f32>] {
        self.cells.get(..self.len).unwrap_or(&[])
    }

    /// Overwrites the loaded values with `v` (of the loaded length).
    #[inline(always)]
    pub(crate) fn reload(&self, v: &[f32]) {
        for (cell, &x) in self.cells().iter().zip(v) {
            cell.set(x);
        }
    }

    /// `v[y] += w` (the index's low bits, as [`Values::get_value`] reads).
    #[inline(always)]
    pub(crate) fn add<I: StateIndex>(&self, y: I, w: f32) {
        let cell = &self.cells[slot(y.index())];
        cell.set(cell.get() + w);
    }

    /// Copies the values back into `v`.
    #[inline(always)]
    pub(crate) fn store(&self, v: &mut [f32]) {
        for (x, cell) in v.iter_mut().zip(self.cells()) {
            *x = cell.get();
        }
    }
}

/// The cells a Gauss-Seidel sweep writes, state by state.
pub(crate) trait StateCells {
    /// State `x`'s cell (`None` out of range, which a sweep over validated rows never is).
    fn state_cell(&self, x: usize) -> Option<&Cell<f32>>;
}

impl StateCells for [Cell<f32>] {
    #[inline(always)]
    fn state_cell(&self, x: usize) -> Option<&Cell<f32>> {
        self.get(x)
    }
}

impl StateCells for SmallValues {
    /// The index's low bits, as [`Values::get_value`] reads: a sweep's states are below the
    /// loaded length, at most [`SMALL_STATES`], so this is state `x`'s cell without a bounds check (and
    /// through the same base register as the reads).
    #[inline(always)]
    fn state_cell(&self, x: usize) -> Option<&Cell<f32>> {
        Some(&self.cells[slot(x)])
    }
}

impl Values for SmallValues {
    #[inline(always)]
    fn at<I: StateIndex>(&self, y: I) -> f32 {
        self.cells[slot(y.index())].get()
    }

    #[inline(always)]
    fn get_value<I: StateIndex>(&self, y: I) -> Option<f32> {
        Some(self.cells[slot(y.index())].get())
    }
}
