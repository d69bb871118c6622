//! Tabular MDPs over borrowed slices: sparse transitions, a discount and a reward.
//!
//! The transitions of state-action row `i = x * A + a` come in one of two layouts:
//!
//! - **CSR** ([`Transitions::new_checked`]): the pairs `(next[k], prob[k])` for `k` in
//!   `run_end[i - 1]..run_end[i]` (with `run_end[-1] = 0`), any number per row;
//! - **padded** ([`Transitions::padded_checked`]): exactly [`PADDED_WIDTH`] pairs per row,
//!   `(next[i][k], prob[i][k])`, the unused ones with probability 0 at the end. Worlds with few
//!   successors per state-action (the grid world has at most four) use it: the solvers' inner
//!   loops then have a fixed length, no row boundaries to read and nothing to check, which
//!   more than halves the instructions per nonzero on a Cortex-M4F.
//!
//! Both give bit-identical solves for the same transitions (padding adds `0 * v = 0` after the
//! real terms). Everything is checked once by the constructor; after that the solvers' loops
//! cannot index out of bounds, and they have no panic path either (every access is proven in
//! range or falls back to an empty row).

use core::cell::Cell;

use crate::error::{Error, Field, check_finite, check_len};

/// The largest number of states (state indices are `u16`).
pub const MAX_STATES: usize = 65_535;
/// The largest number of actions (action indices are `u8`).
pub const MAX_ACTIONS: usize = 255;
/// How far the probabilities of one run may sum away from one (in `f32`).
pub const PROBABILITY_SUM_TOLERANCE: f32 = 1e-5;
/// The pairs per row of the padded layout.
pub const PADDED_WIDTH: usize = 4;

/// The padded layout's next states and probabilities, one row of [`PADDED_WIDTH`] pairs per
/// state-action.
pub type PaddedRowsRef<'a> = (&'a [[u16; PADDED_WIDTH]], &'a [[f32; PADDED_WIDTH]]);

/// The CSR layout's arrays.
#[derive(Clone, Copy, Debug)]
pub(crate) struct CsrRows<'a> {
    run_end: &'a [u32],
    next: &'a [u16],
    prob: &'a [f32],
}

/// The padded layout's arrays.
#[derive(Clone, Copy, Debug)]
pub(crate) struct PaddedRows<'a> {
    pub(crate) next: &'a [[u16; PADDED_WIDTH]],
    pub(crate) prob: &'a [[f32; PADDED_WIDTH]],
    /// Whether the rows of each state hold the same next states ([`rows_share_next`]),
    /// found by the constructor.
    pub(crate) shared_next: bool,
}

/// Whether each state's `num_actions` rows list the same next states, pair by pair (a
/// grid world's four actions reach the same four neighbours, each with its own
/// probabilities, zero where an action cannot get). Value iteration then reads a state's
/// next values once for all of its rows.
fn rows_share_next(next: &[[u16; PADDED_WIDTH]], num_actions: usize) -> bool {
    num_actions > 0
        && next.chunks_exact(num_actions.max(1)).all(|rows| {
            rows.split_first()
                .is_none_or(|(first, rest)| rest.iter().all(|n| n == first))
        })
}

/// The values of a padded row's next states, in pair order; `None` when one is out of
/// range, which validated rows never are (as [`padded_dot`]).
#[inline(always)]
pub(crate) fn padded_gather<V: Values + ?Sized>(
    next: &[u16; PADDED_WIDTH],
    v: &V,
) -> Option<[f32; PADDED_WIDTH]> {
    let mut values = [0.0f32; PADDED_WIDTH];
    for (value, &y) in values.iter_mut().zip(next) {
        *value = v.get_value(y)?;
    }
    Some(values)
}

/// `sum_k p_k values_k`, the products added in pair order from the first, as
/// [`padded_dot`] adds them: `padded_dot(next, prob, v)` is
/// `padded_dot_gathered(prob, padded_gather(next, v))`, bit for bit.
#[inline(always)]
pub(crate) fn padded_dot_gathered(prob: &[f32; PADDED_WIDTH], values: &[f32; PADDED_WIDTH]) -> f32 {
    let mut acc = prob[0] * values[0];
    for k in 1..PADDED_WIDTH {
        acc += prob[k] * values[k];
    }
    acc
}

/// [`padded_dot_gathered`] of several rows over the same gathered values (a state's rows
/// when they share their next states), bit for bit: each row's products added in pair order
/// from the first. Written a pair at a time across the rows, so that the compiler can take
/// the rows as the lanes of one vector on the host (the same operations per row, so the same
/// bits as one row at a time).
#[inline(always)]
pub(crate) fn padded_dots_gathered<const R: usize>(
    prob: &[[f32; PADDED_WIDTH]; R],
    values: &[f32; PADDED_WIDTH],
) -> [f32; R] {
    let mut acc = [0.0f32; R];
    for (a, p) in acc.iter_mut().zip(prob) {
        *a = p[0] * values[0];
    }
    for k in 1..PADDED_WIDTH {
        for (a, p) in acc.iter_mut().zip(prob) {
            *a += p[k] * values[k];
        }
    }
    acc
}

/// `sum_k p_k v[next_k]` over one padded row, in pair order (the padding's zero
/// probabilities add nothing); the first product starts the sum. `None` when a next state
/// is out of range, which validated rows never are: a compare and a branch never taken per
/// pair, where clamping the index would cost three instructions on the Cortex-M4F.
#[inline(always)]
pub(crate) fn padded_dot<V: Values + ?Sized>(
    next: &[u16; PADDED_WIDTH],
    prob: &[f32; PADDED_WIDTH],
    v: &V,
) -> Option<f32> {
    let mut acc = prob[0] * v.get_value(next[0])?;
    for k in 1..PADDED_WIDTH {
        acc += prob[k] * v.get_value(next[k])?;
    }
    Some(acc)
}

/// One padded row of state `x` split at its self-loop: the probabilities with the pairs that
/// stay at `x` zeroed (in place, so that a sum over them keeps its pair order), and the
/// probability of staying, `sum_{k: next_k = x} p_k`.
#[inline(always)]
pub(crate) fn padded_off_self(
    next: &[u16; PADDED_WIDTH],
    prob: &[f32; PADDED_WIDTH],
    x: usize,
) -> ([f32; PADDED_WIDTH], f32) {
    let mut off_self = *prob;
    let mut stay = 0.0f32;
    // Selects, not branches; adding 0 to `stay >= 0` for the other pairs keeps its bits.
    for k in 0..PADDED_WIDTH {
        let stays = usize::from(next[k]) == x;
        stay += if stays { prob[k] } else { 0.0 };
        off_self[k] = if stays { 0.0 } else { prob[k] };
    }
    (off_self, stay)
}

/// [`padded_dot`] without the row's self-loop ([`padded_off_self`]): `(sum_{k: next_k != x}
/// p_k v[next_k], sum_{k: next_k = x} p_k)`, the expectation over the other states and the
/// probability of staying. `None` when a next state is out of range.
#[inline(always)]
pub(crate) fn padded_dot_off_self<V: Values + ?Sized>(
    next: &[u16; PADDED_WIDTH],
    prob: &[f32; PADDED_WIDTH],
    v: &V,
    x: usize,
) -> Option<(f32, f32)> {
    let (off_self, stay) = padded_off_self(next, prob, x);
    Some((padded_dot(next, &off_self, v)?, stay))
}

#[derive(Clone, Copy, Debug)]
enum Layout<'a> {
    Csr(CsrRows<'a>),
    Padded(PaddedRows<'a>),
}

/// Row access of one layout: what the solvers' hot loops need, with no panic path.
pub(crate) trait Rows: Copy {
    /// `sum_k p_k v[next_k]` over `row`; `v` is not empty.
    fn expectation<V: Values + ?Sized>(self, row: usize, v: &V) -> f32;
    /// `out[next_k] += w p_k` over `row`; `out` is not empty.
    fn scatter(self, row: usize, w: f32, out: &mut [f32]);
}

/// Values the rows read: a plain slice (Jacobi sweeps, the adjoint) or a slice of cells
/// (Gauss-Seidel sweeps, which write each state's new value while the next states read it).
pub(crate) trait Values {
    /// `v[y]`, clamped into range so that the compiler needs no bounds check (validated next
    /// states are always in range; `v` is not empty).
    fn at(&self, y: u16) -> f32;
    /// `v[y]`, `None` out of range (one compare and a branch never taken).
    fn get_value(&self, y: u16) -> Option<f32>;
}

impl Values for [f32] {
    #[inline(always)]
    fn at(&self, y: u16) -> f32 {
        let last = self.len().saturating_sub(1);
        self.get((y as usize).min(last)).copied().unwrap_or(0.0)
    }

    #[inline(always)]
    fn get_value(&self, y: u16) -> Option<f32> {
        self.get(y as usize).copied()
    }
}

impl Values for [core::cell::Cell<f32>] {
    #[inline(always)]
    fn at(&self, y: u16) -> f32 {
        let last = self.len().saturating_sub(1);
        self.get((y as usize).min(last))
            .map_or(0.0, core::cell::Cell::get)
    }

    #[inline(always)]
    fn get_value(&self, y: u16) -> Option<f32> {
        self.get(y as usize).map(core::cell::Cell::get)
    }
}

/// The state count up to which the padded sweeps read the values from a [`SmallValues`].
pub(crate) const SMALL_STATES: usize = 256;

/// The values of an MDP of at most [`SMALL_STATES`] states, copied into a fixed array that a
/// next state's low byte indexes. A validated next state `y < S <= 256` is its own low byte,
/// and every byte is in range of the array, so the sweeps read without a bounds check (a
/// slice of runtime length needs one compare per pair: a quarter of the pair's instructions
/// on the Cortex-M4F).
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
    /// A copy of `v`, or `None` when it has more than [`SMALL_STATES`] entries.
    #[inline(always)]
    pub(crate) fn load(v: &[f32]) -> Option<Self> {
        if v.len() > SMALL_STATES {
            return None;
        }
        let values = SmallValues {
            cells: [const { Cell::new(0.0) }; SMALL_STATES],
            len: v.len(),
        };
        for (cell, &x) in values.cells.iter().zip(v) {
            cell.set(x);
        }
        Some(values)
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

    /// `v[y] += w` (the index's low byte, as [`Values::get_value`] reads).
    #[inline(always)]
    pub(crate) fn add(&self, y: u16, w: f32) {
        let cell = &self.cells[usize::from(y as u8)];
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
    /// The index's low byte, as [`Values::get_value`] reads: a sweep's states are below the
    /// loaded length, at most 256, so this is state `x`'s cell without a bounds check (and
    /// through the same base register as the reads).
    #[inline(always)]
    fn state_cell(&self, x: usize) -> Option<&Cell<f32>> {
        Some(&self.cells[usize::from(x as u8)])
    }
}

impl Values for SmallValues {
    #[inline(always)]
    fn at(&self, y: u16) -> f32 {
        self.cells[usize::from(y as u8)].get()
    }

    #[inline(always)]
    fn get_value(&self, y: u16) -> Option<f32> {
        Some(self.cells[usize::from(y as u8)].get())
    }
}

#[inline(always)]
fn at<V: Values + ?Sized>(v: &V, y: u16) -> f32 {
    v.at(y)
}

impl<'a> CsrRows<'a> {
    #[inline(always)]
    fn run(self, row: usize) -> (&'a [u16], &'a [f32]) {
        let start = match row.checked_sub(1) {
            Some(prev) => self.run_end.get(prev).map_or(0, |&e| e as usize),
            None => 0,
        };
        let end = self.run_end.get(row).map_or(start, |&e| e as usize);
        match (self.next.get(start..end), self.prob.get(start..end)) {
            (Some(n), Some(p)) => (n, p),
            _ => (&[], &[]),
        }
    }

    /// [`Rows::expectation`] of state `x`'s `row` without its self-loop, and the self-loop's
    /// probability (as [`padded_dot_off_self`], the same sums in the same order).
    #[inline(always)]
    pub(crate) fn expectation_off_self<V: Values + ?Sized>(
        self,
        row: usize,
        x: usize,
        v: &V,
    ) -> (f32, f32) {
        let (next, prob) = self.run(row);
        let (mut acc, mut stay) = (0.0f32, 0.0f32);
        for (&y, &p) in next.iter().zip(prob) {
            if usize::from(y) == x {
                stay += p;
            } else {
                acc += p * v.at(y);
            }
        }
        (acc, stay)
    }
}

impl Rows for CsrRows<'_> {
    #[inline(always)]
    fn expectation<V: Values + ?Sized>(self, row: usize, v: &V) -> f32 {
        let (next, prob) = self.run(row);
        let mut acc = 0.0f32;
        for (&y, &p) in next.iter().zip(prob) {
            acc += p * at(v, y);
        }
        acc
    }

    #[inline(always)]
    fn scatter(self, row: usize, w: f32, out: &mut [f32]) {
        let (next, prob) = self.run(row);
        let last = out.len().saturating_sub(1);
        for (&y, &p) in next.iter().zip(prob) {
            if let Some(o) = out.get_mut((y as usize).min(last)) {
                *o += w * p;
            }
        }
    }
}

impl Rows for PaddedRows<'_> {
    #[inline(always)]
    fn expectation<V: Values + ?Sized>(self, row: usize, v: &V) -> f32 {
        let (Some(next), Some(prob)) = (self.next.get(row), self.prob.get(row)) else {
            return 0.0;
        };
        let mut acc = 0.0f32;
        for k in 0..PADDED_WIDTH {
            acc += prob[k] * at(v, next[k]);
        }
        acc
    }

    #[inline(always)]
    fn scatter(self, row: usize, w: f32, out: &mut [f32]) {
        let (Some(next), Some(prob)) = (self.next.get(row), self.prob.get(row)) else {
            return;
        };
        let last = out.len().saturating_sub(1);
        for k in 0..PADDED_WIDTH {
            if let Some(o) = out.get_mut((next[k] as usize).min(last)) {
                *o += w * prob[k];
            }
        }
    }
}

/// Runs `$body` with `$rows` bound to the row access of `$t`'s layout: the body is compiled
/// once per layout, so each hot loop is specialised (no per-row dispatch).
macro_rules! with_rows {
    ($t:expr, |$rows:ident| $body:expr) => {
        match $t.layout_rows() {
            $crate::mdp::LayoutRows::Csr($rows) => $body,
            $crate::mdp::LayoutRows::Padded($rows) => $body,
        }
    };
}
pub(crate) use with_rows;

/// The row access of a layout, for [`with_rows`].
pub(crate) enum LayoutRows<'a> {
    Csr(CsrRows<'a>),
    Padded(PaddedRows<'a>),
}

/// Checks one row's pairs: next states in range, probabilities finite in `[0, 1]` summing to
/// one; `first` is the index of its first pair (for the error's position).
fn check_row(
    num_states: usize,
    (state, action): (usize, usize),
    first: usize,
    next: &[u16],
    prob: &[f32],
) -> Result<(), Error> {
    let mut sum = 0.0f32;
    for (k, (&y, &p)) in next.iter().zip(prob).enumerate() {
        let at = first + k;
        if y as usize >= num_states {
            return Err(Error::Index {
                field: Field::NextState,
                at,
                value: y as usize,
                limit: num_states,
            });
        }
        if !p.is_finite() {
            return Err(Error::NotFinite {
                field: Field::Probability,
                at,
            });
        }
        if !(0.0..=1.0).contains(&p) {
            return Err(Error::OutOfRange {
                field: Field::Probability,
                at,
                value: p,
            });
        }
        sum += p;
    }
    if (sum - 1.0).abs() > PROBABILITY_SUM_TOLERANCE {
        return Err(Error::ProbabilitySum { state, action, sum });
    }
    Ok(())
}

/// Sparse transition probabilities `P_a(x, y)`, validated.
#[derive(Clone, Copy, Debug)]
pub struct Transitions<'a> {
    num_states: usize,
    num_actions: usize,
    layout: Layout<'a>,
}

impl<'a> Transitions<'a> {
    /// Checks the CSR arrays and wraps them.
    ///
    /// Rules: `1 <= num_states <= 65535`, `1 <= num_actions <= 255`,
    /// `run_end.len() == num_states * num_actions`, run ends non-decreasing with every run
    /// non-empty, `next.len() == prob.len() == run_end.last()`, every `next < num_states`,
    /// every probability finite in `[0, 1]`, and each run summing to one within
    /// [`PROBABILITY_SUM_TOLERANCE`]. A repeated next state in one run is allowed (summed).
    pub fn new_checked(
        num_states: usize,
        num_actions: usize,
        run_end: &'a [u32],
        next: &'a [u16],
        prob: &'a [f32],
    ) -> Result<Self, Error> {
        check_count(Field::NumStates, num_states, MAX_STATES)?;
        check_count(Field::NumActions, num_actions, MAX_ACTIONS)?;
        check_len(Field::RunEnd, run_end, num_states * num_actions)?;
        let nnz = run_end.last().map_or(0, |&e| e as usize);
        check_len(Field::NextState, next, nnz)?;
        check_len(Field::Probability, prob, nnz)?;
        let mut start = 0usize;
        for (row, &end) in run_end.iter().enumerate() {
            let end = end as usize;
            let (state, action) = (row / num_actions, row % num_actions);
            if end > nnz {
                return Err(Error::Index {
                    field: Field::RunEnd,
                    at: row,
                    value: end,
                    limit: nnz + 1,
                });
            }
            if end <= start {
                if end < start {
                    return Err(Error::Index {
                        field: Field::RunEnd,
                        at: row,
                        value: end,
                        limit: start,
                    });
                }
                return Err(Error::EmptyRun { state, action });
            }
            check_row(
                num_states,
                (state, action),
                start,
                &next[start..end],
                &prob[start..end],
            )?;
            start = end;
        }
        Ok(Transitions {
            num_states,
            num_actions,
            layout: Layout::Csr(CsrRows {
                run_end,
                next,
                prob,
            }),
        })
    }

    /// Checks the padded arrays (one row of [`PADDED_WIDTH`] pairs per state-action,
    /// row-major by state) and wraps them.
    ///
    /// Rules: as [`new_checked`](Self::new_checked), with `next.len() == prob.len() ==
    /// num_states * num_actions`; a pair of probability 0 is padding (its next state must
    /// still be a state), and each row must sum to one.
    pub fn padded_checked(
        num_states: usize,
        num_actions: usize,
        next: &'a [[u16; PADDED_WIDTH]],
        prob: &'a [[f32; PADDED_WIDTH]],
    ) -> Result<Self, Error> {
        check_count(Field::NumStates, num_states, MAX_STATES)?;
        check_count(Field::NumActions, num_actions, MAX_ACTIONS)?;
        let rows = num_states * num_actions;
        check_len(Field::NextState, next, rows)?;
        check_len(Field::Probability, prob, rows)?;
        for (row, (n, p)) in next.iter().zip(prob).enumerate() {
            let at = (row / num_actions, row % num_actions);
            check_row(num_states, at, row * PADDED_WIDTH, n, p)?;
        }
        Ok(Transitions {
            num_states,
            num_actions,
            layout: Layout::Padded(PaddedRows {
                next,
                prob,
                shared_next: rows_share_next(next, num_actions),
            }),
        })
    }

    /// The number of states `|X|`.
    pub fn num_states(&self) -> usize {
        self.num_states
    }

    /// The number of actions `|A|`.
    pub fn num_actions(&self) -> usize {
        self.num_actions
    }

    /// The number of stored `(next, p)` pairs (with the padded layout's zero pairs).
    pub fn num_nonzeros(&self) -> usize {
        match self.layout {
            Layout::Csr(c) => c.next.len(),
            Layout::Padded(p) => p.next.len() * PADDED_WIDTH,
        }
    }

    /// Whether the layout is the padded one.
    pub fn is_padded(&self) -> bool {
        matches!(self.layout, Layout::Padded(_))
    }

    /// Whether the layout is the padded one with the rows of each state listing the same
    /// next states, pair by pair (as [`World::build_padded`](crate::worlds::World::build_padded)
    /// writes them when a state's actions reach at most [`PADDED_WIDTH`] states in all).
    /// Value iteration then reads a state's next values once for all of its rows, with the
    /// same sums.
    pub fn shares_next_states(&self) -> bool {
        matches!(self.layout, Layout::Padded(p) if p.shared_next)
    }

    /// The `(next, p)` pairs of state `x` under action `a` (for the padded layout, the whole
    /// row, zero pairs included), or `None` when out of range.
    pub fn run(&self, x: usize, a: usize) -> Option<(&'a [u16], &'a [f32])> {
        if x >= self.num_states || a >= self.num_actions {
            return None;
        }
        let row = x * self.num_actions + a;
        match self.layout {
            Layout::Csr(c) => Some(c.run(row)),
            Layout::Padded(p) => match (p.next.get(row), p.prob.get(row)) {
                (Some(n), Some(q)) => Some((&n[..], &q[..])),
                _ => None,
            },
        }
    }

    /// The CSR arrays, as given (`None` for the padded layout).
    pub fn csr(&self) -> Option<(&'a [u32], &'a [u16], &'a [f32])> {
        match self.layout {
            Layout::Csr(c) => Some((c.run_end, c.next, c.prob)),
            Layout::Padded(_) => None,
        }
    }

    /// The padded arrays, as given (`None` for the CSR layout).
    pub fn padded(&self) -> Option<PaddedRowsRef<'a>> {
        match self.layout {
            Layout::Csr(_) => None,
            Layout::Padded(p) => Some((p.next, p.prob)),
        }
    }

    /// The row access of the layout, for [`with_rows`].
    #[inline(always)]
    pub(crate) fn layout_rows(&self) -> LayoutRows<'a> {
        match self.layout {
            Layout::Csr(c) => LayoutRows::Csr(c),
            Layout::Padded(p) => LayoutRows::Padded(p),
        }
    }
}

fn check_count(field: Field, got: usize, max: usize) -> Result<(), Error> {
    if (1..=max).contains(&got) {
        Ok(())
    } else {
        Err(Error::Count {
            field,
            min: 1,
            max,
            got,
        })
    }
}

/// Whether a reward depends on the state only or on the state-action pair.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum RewardKind {
    /// `r(x)`, the same for every action: `num_states` numbers.
    State,
    /// `r(x, a)`: `num_states * num_actions` numbers, row-major by state.
    StateAction,
}

impl RewardKind {
    /// The length of a reward vector of this kind.
    pub fn len(self, num_states: usize, num_actions: usize) -> usize {
        match self {
            RewardKind::State => num_states,
            RewardKind::StateAction => num_states.saturating_mul(num_actions),
        }
    }
}

/// A reward vector of a known kind, validated against an MDP's dimensions.
#[derive(Clone, Copy, Debug)]
pub struct Reward<'a> {
    kind: RewardKind,
    values: &'a [f32],
}

impl<'a> Reward<'a> {
    /// Checks the length and that every entry is finite.
    pub fn new_checked(mdp: &Mdp<'_>, kind: RewardKind, values: &'a [f32]) -> Result<Self, Error> {
        check_len(
            Field::Reward,
            values,
            kind.len(mdp.num_states(), mdp.num_actions()),
        )?;
        check_finite(Field::Reward, values)?;
        Ok(Reward { kind, values })
    }

    /// A state reward `r(x)`.
    pub fn state(mdp: &Mdp<'_>, values: &'a [f32]) -> Result<Self, Error> {
        Self::new_checked(mdp, RewardKind::State, values)
    }

    /// A state-action reward `r(x, a)`.
    pub fn state_action(mdp: &Mdp<'_>, values: &'a [f32]) -> Result<Self, Error> {
        Self::new_checked(mdp, RewardKind::StateAction, values)
    }

    /// The kind of this reward.
    pub fn kind(&self) -> RewardKind {
        self.kind
    }

    /// The values, as given.
    pub fn values(&self) -> &'a [f32] {
        self.values
    }

    /// `r(x, a)`, for row `x * A + a`.
    #[inline(always)]
    pub(crate) fn at(&self, x: usize, row: usize) -> f32 {
        let i = match self.kind {
            RewardKind::State => x,
            RewardKind::StateAction => row,
        };
        self.values.get(i).copied().unwrap_or(0.0)
    }
}

/// A discounted MDP without its reward: transitions and `gamma`.
#[derive(Clone, Copy, Debug)]
pub struct Mdp<'a> {
    transitions: Transitions<'a>,
    gamma: f32,
}

impl<'a> Mdp<'a> {
    /// Checks `0 <= gamma < 1` (finite).
    pub fn new_checked(transitions: Transitions<'a>, gamma: f32) -> Result<Self, Error> {
        if !gamma.is_finite() {
            return Err(Error::NotFinite {
                field: Field::Gamma,
                at: 0,
            });
        }
        if !(0.0..1.0).contains(&gamma) {
            return Err(Error::OutOfRange {
                field: Field::Gamma,
                at: 0,
                value: gamma,
            });
        }
        Ok(Mdp { transitions, gamma })
    }

    /// The transitions.
    pub fn transitions(&self) -> &Transitions<'a> {
        &self.transitions
    }

    /// The discount factor.
    pub fn gamma(&self) -> f32 {
        self.gamma
    }

    /// `|X|`.
    pub fn num_states(&self) -> usize {
        self.transitions.num_states
    }

    /// `|A|`.
    pub fn num_actions(&self) -> usize {
        self.transitions.num_actions
    }
}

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
    /// is empty.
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
        })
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
    /// at every row once, for [`Transitions::shares_next_states`].)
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
        })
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

/// A demonstration pair `(x_i, a_i)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Pair {
    /// The state.
    pub state: u16,
    /// The action the expert took there.
    pub action: u8,
}

/// A demonstration `D = {(x_i, a_i)}`, validated against the dimensions of the policy it
/// demonstrates (an MDP's states and actions, or any `S x A` table of candidate states).
#[derive(Clone, Copy, Debug)]
pub struct Demonstration<'a> {
    pairs: &'a [Pair],
    num_states: usize,
    num_actions: usize,
}

impl<'a> Demonstration<'a> {
    /// Checks every state and action index against the MDP. An empty demonstration is
    /// allowed.
    pub fn new_checked(mdp: &Mdp<'_>, pairs: &'a [Pair]) -> Result<Self, Error> {
        Self::with_dims(mdp.num_states(), mdp.num_actions(), pairs)
    }

    /// Checks every pair against `num_states` states and `num_actions` actions.
    pub fn with_dims(
        num_states: usize,
        num_actions: usize,
        pairs: &'a [Pair],
    ) -> Result<Self, Error> {
        for (at, p) in pairs.iter().enumerate() {
            if p.state as usize >= num_states {
                return Err(Error::Index {
                    field: Field::DemoState,
                    at,
                    value: p.state as usize,
                    limit: num_states,
                });
            }
            if p.action as usize >= num_actions {
                return Err(Error::Index {
                    field: Field::DemoAction,
                    at,
                    value: p.action as usize,
                    limit: num_actions,
                });
            }
        }
        Ok(Demonstration {
            pairs,
            num_states,
            num_actions,
        })
    }

    /// The pairs.
    pub fn pairs(&self) -> &'a [Pair] {
        self.pairs
    }

    /// The number of pairs.
    pub fn len(&self) -> usize {
        self.pairs.len()
    }

    /// Whether there are no pairs.
    pub fn is_empty(&self) -> bool {
        self.pairs.is_empty()
    }

    /// The states it was checked against.
    pub fn num_states(&self) -> usize {
        self.num_states
    }

    /// The actions it was checked against.
    pub fn num_actions(&self) -> usize {
        self.num_actions
    }

    /// Checks in `O(1)` that every pair indexes an `num_states x num_actions` table: the
    /// demonstration was checked against at most that many states and actions.
    pub fn check_fits(&self, num_states: usize, num_actions: usize) -> Result<(), Error> {
        if self.num_states > num_states {
            return Err(Error::Shape {
                field: Field::DemoState,
                expected: num_states,
                got: self.num_states,
            });
        }
        if self.num_actions > num_actions {
            return Err(Error::Shape {
                field: Field::DemoAction,
                expected: num_actions,
                got: self.num_actions,
            });
        }
        Ok(())
    }
}
