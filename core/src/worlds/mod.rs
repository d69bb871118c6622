//! The standard test MDPs, built into caller buffers: a slippery [`GridWorld`], a
//! deterministic [`Chain`] and the paper's one-dimensional [`Line`] (section 4.1), one file
//! each. They share the [`World`] trait: a world gives the [`Successors`] of each
//! state-action, and the trait builds the CSR transitions from them, into slices
//! ([`World::build`]) or a [`TransitionStorage`] ([`World::build_into`]).
//!
//! Every builder writes the CSR layout of [`crate::mdp`]: the run of state-action row
//! `i = x * A + a` is `next[run_end[i - 1]..run_end[i]]` (with `run_end[-1] = 0`). Within a
//! run the next states are strictly ascending, no next state repeats and no probability is
//! zero, so a run always has between one and four entries. Nothing is allocated: the caller
//! owns the buffers (or a [`TransitionStorage`], e.g. in a `static`). Every builder checks
//! all sizes before it writes anything, so a failed call leaves the buffers untouched.
//!
//! ```
//! use active_irl_core::Transitions;
//! use active_irl_core::worlds::{GridWorld, World};
//!
//! let grid = GridWorld::new_checked(5, 5, 0.1)?;
//! let mut run_end = [0u32; 25 * 4];
//! let (mut next, mut prob) = ([0u16; 25 * 16], [0f32; 25 * 16]);
//! let nnz = grid.build(&mut run_end, &mut next, &mut prob)?;
//! let t = Transitions::new_checked(25, 4, &run_end, &next[..nnz], &prob[..nnz])?;
//! assert_eq!(t.num_nonzeros(), nnz);
//! # Ok::<(), active_irl_core::Error>(())
//! ```

mod chain;
mod grid;
mod line;
#[cfg(test)]
mod tests;

pub use chain::Chain;
pub use grid::GridWorld;
pub use line::Line;

use crate::error::{Error, Field, check_len};
use crate::mdp::{
    MAX_STATES, MAX_WIDE_STATES, PADDED_WIDTH, PaddedStorage, StateIndex, TransitionStorage,
    Transitions,
};

/// The largest world: [`MAX_WIDE_STATES`] states with the feature `wide-states` (built by
/// `World::build_wide` and `World::build_wide_padded`), else [`MAX_STATES`].
pub const MAX_WORLD_STATES: usize = if cfg!(feature = "wide-states") {
    MAX_WIDE_STATES
} else {
    MAX_STATES
};

/// The most `(next, p)` pairs of one state-action in a [`World`].
pub const MAX_SUCCESSORS: usize = PADDED_WIDTH;

/// A finite world whose transitions are built into the CSR layout of [`crate::mdp`]: the
/// required methods describe it, the provided ones build it (checking every size before they
/// write anything).
pub trait World {
    /// The number of states.
    fn num_states(&self) -> usize;

    /// The action names; action `a` is `action_names()[a]`.
    fn action_names(&self) -> &'static [&'static str];

    /// The number of actions.
    fn num_actions(&self) -> usize {
        self.action_names().len()
    }

    /// The transitions of `state` under `action` ([`Successors::EMPTY`] out of range).
    fn successors(&self, state: usize, action: usize) -> Successors;

    /// The state that `action` leads to from `state` without noise (`state` itself at a
    /// wall), or `None` if either is out of range.
    fn step(&self, state: usize, action: usize) -> Option<usize>;

    /// An upper bound on the nonzeros, for sizing buffers: `S A` times
    /// [`MAX_SUCCESSORS`].
    fn max_nonzeros(&self) -> usize {
        self.num_states() * self.num_actions() * MAX_SUCCESSORS
    }

    /// The exact number of nonzeros that [`build`](Self::build) writes.
    fn num_nonzeros(&self) -> usize {
        let a = self.num_actions().max(1);
        count(self.num_states() * a, |row| {
            self.successors(row / a, row % a)
        })
    }

    /// Writes the transitions and returns the number of nonzeros used.
    ///
    /// `run_end` must have exactly `S A` entries, `next` and `prob` at least
    /// [`num_nonzeros`](Self::num_nonzeros) (at most [`max_nonzeros`](Self::max_nonzeros)),
    /// else [`Error::Shape`] (with [`Field::RunEnd`], [`Field::NextState`] or
    /// [`Field::Probability`]) and nothing is written. The valid transitions are then
    /// `(run_end, &next[..nnz], &prob[..nnz])`. A world of more than [`MAX_STATES`] states
    /// is [`Error::Count`] ([`Field::NumStates`]): its next states take
    /// `build_wide` (feature `wide-states`).
    fn build(
        &self,
        run_end: &mut [u32],
        next: &mut [u16],
        prob: &mut [f32],
    ) -> Result<usize, Error> {
        check_states(self.num_states(), MAX_STATES)?;
        build_csr(self, run_end, next, prob)
    }

    /// [`build`](Self::build) with 32-bit next states, for
    /// [`Transitions::wide_checked`]: worlds of up to [`MAX_WIDE_STATES`] states.
    #[cfg(feature = "wide-states")]
    fn build_wide(
        &self,
        run_end: &mut [u32],
        next: &mut [u32],
        prob: &mut [f32],
    ) -> Result<usize, Error> {
        build_csr(self, run_end, next, prob)
    }

    /// Writes the transitions in the padded layout ([`Transitions::padded_checked`]). When
    /// the actions of state `x` reach at most [`PADDED_WIDTH`] states in all (a grid world's
    /// four neighbours), each of its rows lists those states in ascending order, with the
    /// probability of `(x, a)` reaching each, 0 where it does not, and the spare pairs point at
    /// `x` with probability 0: the rows share their next states
    /// ([`Transitions::shares_next_states`]), which value iteration reads once a state.
    /// Otherwise row `x A + a` holds the successors of `(x, a)` in ascending order, then
    /// zero-probability pairs (next state `x`). Either way the real pairs come in the order of
    /// [`build`](Self::build)'s runs, so the sums are the same. `next` and `prob` must have
    /// exactly `S A` rows ([`Error::Shape`] otherwise, nothing written). A world of more
    /// than [`MAX_STATES`] states is [`Error::Count`] ([`Field::NumStates`]): its next
    /// states take `build_wide_padded` (feature `wide-states`).
    fn build_padded(
        &self,
        next: &mut [[u16; PADDED_WIDTH]],
        prob: &mut [[f32; PADDED_WIDTH]],
    ) -> Result<(), Error> {
        check_states(self.num_states(), MAX_STATES)?;
        build_padded_rows(self, next, prob)
    }

    /// [`build_padded`](Self::build_padded) with 32-bit next states, for
    /// [`Transitions::wide_padded_checked`]: worlds of up to [`MAX_WIDE_STATES`] states.
    #[cfg(feature = "wide-states")]
    fn build_wide_padded(
        &self,
        next: &mut [[u32; PADDED_WIDTH]],
        prob: &mut [[f32; PADDED_WIDTH]],
    ) -> Result<(), Error> {
        build_padded_rows(self, next, prob)
    }

    /// The shared layout's arrays ([`Transitions::wide_shared_checked`]): each state's next
    /// states once (`next`, `S` entries) as [`build_padded`](Self::build_padded) lists them in
    /// every row when they are shared, and the rows' probabilities (`prob`, `S A` rows).
    /// [`Error::Shape`] when a length is not those, [`Error::Capacity`]
    /// ([`Field::NextState`]) when a state's actions reach more than [`PADDED_WIDTH`] states
    /// in all (its rows cannot share them; take `build_wide_padded`).
    #[cfg(feature = "wide-states")]
    fn build_wide_shared(
        &self,
        next: &mut [[u32; PADDED_WIDTH]],
        prob: &mut [[f32; PADDED_WIDTH]],
    ) -> Result<(), Error> {
        build_shared_rows(self, next, prob)
    }

    /// Builds into a fixed-size padded storage (e.g. a `static`) and returns the validated
    /// transitions; errors as [`build_into`](Self::build_into).
    fn build_into_padded<'s, const S: usize, const A: usize>(
        &self,
        storage: &'s mut PaddedStorage<S, A>,
    ) -> Result<Transitions<'s>, Error> {
        if A != self.num_actions() {
            return Err(Error::Shape {
                field: Field::NumActions,
                expected: self.num_actions(),
                got: A,
            });
        }
        if self.num_states() > S {
            return Err(Error::Capacity {
                field: Field::NumStates,
                capacity: S,
            });
        }
        storage.fill(self.num_states(), |next, prob| {
            self.build_padded(next, prob)
        })
    }

    /// Builds into a fixed-size storage (e.g. a `static`) and returns the validated
    /// transitions. Errors with [`Error::Capacity`] ([`Field::NumStates`] or
    /// [`Field::NextState`]) when `S` or `NNZ` is too small, or [`Error::Shape`]
    /// ([`Field::NumActions`]) when `A` is not the world's number of actions, leaving the
    /// storage untouched.
    fn build_into<'s, const S: usize, const A: usize, const NNZ: usize>(
        &self,
        storage: &'s mut TransitionStorage<S, A, NNZ>,
    ) -> Result<Transitions<'s>, Error> {
        let n = self.num_states();
        if A != self.num_actions() {
            return Err(Error::Shape {
                field: Field::NumActions,
                expected: self.num_actions(),
                got: A,
            });
        }
        if n > S {
            return Err(Error::Capacity {
                field: Field::NumStates,
                capacity: S,
            });
        }
        if self.num_nonzeros() > NNZ {
            return Err(Error::Capacity {
                field: Field::NextState,
                capacity: NNZ,
            });
        }
        storage.fill(n, |run_end, next, prob| self.build(run_end, next, prob))
    }
}

/// [`Error::Count`] ([`Field::NumStates`]) when a world of `num_states` states does not fit
/// next states of at most `max` states.
fn check_states(num_states: usize, max: usize) -> Result<(), Error> {
    if num_states > max {
        return Err(Error::Count {
            field: Field::NumStates,
            min: 1,
            max,
            got: num_states,
        });
    }
    Ok(())
}

/// [`World::build`] for next states of type `I`.
fn build_csr<W: World + ?Sized, I: StateIndex>(
    world: &W,
    run_end: &mut [u32],
    next: &mut [I],
    prob: &mut [f32],
) -> Result<usize, Error> {
    let a = world.num_actions().max(1);
    let rows = world.num_states() * a;
    fill(rows, world.num_nonzeros(), run_end, next, prob, |row| {
        world.successors(row / a, row % a)
    })
}

/// [`World::build_padded`] for next states of type `I`.
fn build_padded_rows<W: World + ?Sized, I: StateIndex>(
    world: &W,
    next: &mut [[I; PADDED_WIDTH]],
    prob: &mut [[f32; PADDED_WIDTH]],
) -> Result<(), Error> {
    let a = world.num_actions().max(1);
    let rows = world.num_states() * a;
    check_len(Field::NextState, next, rows)?;
    check_len(Field::Probability, prob, rows)?;
    let states = next.chunks_exact_mut(a).zip(prob.chunks_exact_mut(a));
    for (x, (next, prob)) in states.enumerate() {
        // The padding points at the state itself, whose value is in the cache anyway.
        let own = index_of(x)?;
        let shared = reachable(world, x);
        for (action, (n, p)) in next.iter_mut().zip(prob.iter_mut()).enumerate() {
            let run = world.successors(x, action);
            match shared {
                Some(states) => {
                    *n = shared_next(x, states)?;
                    *p = shared_prob(run, states);
                }
                None => {
                    *n = [own; PADDED_WIDTH];
                    *p = [0.0; PADDED_WIDTH];
                    for ((slot_n, slot_p), (y, q)) in
                        n.iter_mut().zip(p.iter_mut()).zip(run.pairs())
                    {
                        *slot_n = index_of(y)?;
                        *slot_p = q;
                    }
                }
            }
        }
    }
    Ok(())
}

/// [`World::build_wide_shared`].
#[cfg(feature = "wide-states")]
fn build_shared_rows<W: World + ?Sized>(
    world: &W,
    next: &mut [[u32; PADDED_WIDTH]],
    prob: &mut [[f32; PADDED_WIDTH]],
) -> Result<(), Error> {
    let a = world.num_actions().max(1);
    check_len(Field::NextState, next, world.num_states())?;
    check_len(Field::Probability, prob, world.num_states() * a)?;
    for (x, (n, p)) in next.iter_mut().zip(prob.chunks_exact_mut(a)).enumerate() {
        let Some((states, len)) = reachable(world, x) else {
            return Err(Error::Capacity {
                field: Field::NextState,
                capacity: PADDED_WIDTH,
            });
        };
        *n = shared_next(x, (states, len))?;
        for (action, row) in p.iter_mut().enumerate() {
            *row = shared_prob(world.successors(x, action), (states, len));
        }
    }
    Ok(())
}

/// The padded row of next states that the rows of state `x` share: the `states` it reaches
/// ([`reachable`]), then padding at `x` itself (whose value is in the cache anyway).
fn shared_next<I: StateIndex>(
    x: usize,
    (states, len): ([usize; PADDED_WIDTH], usize),
) -> Result<[I; PADDED_WIDTH], Error> {
    let mut next = [index_of(x)?; PADDED_WIDTH];
    for (slot, &y) in next.iter_mut().zip(states.iter().take(len)) {
        *slot = index_of(y)?;
    }
    Ok(next)
}

/// The probabilities of `run` over the shared next states `states` ([`shared_next`]): each
/// pair's at its next state's place, 0 where the run does not reach one.
fn shared_prob(
    run: Successors,
    (states, len): ([usize; PADDED_WIDTH], usize),
) -> [f32; PADDED_WIDTH] {
    let mut prob = [0.0; PADDED_WIDTH];
    for (y, q) in run.pairs() {
        let k = states.iter().take(len).position(|&s| s == y);
        if let Some(slot) = k.and_then(|k| prob.get_mut(k)) {
            *slot = q;
        }
    }
    prob
}

/// State `x` as a next state of type `I`; [`Error::Count`] when it does not fit (the
/// builders check the world's size first, so it always does).
fn index_of<I: StateIndex>(x: usize) -> Result<I, Error> {
    I::from_index(x).ok_or(Error::Count {
        field: Field::NumStates,
        min: 1,
        max: MAX_STATES,
        got: x,
    })
}

/// The states that any action of `state` reaches in `world`, ascending, and their number;
/// `None` when there are more than [`PADDED_WIDTH`].
fn reachable<W: World + ?Sized>(world: &W, state: usize) -> Option<([usize; PADDED_WIDTH], usize)> {
    let (mut states, mut len) = ([0usize; PADDED_WIDTH], 0);
    for action in 0..world.num_actions() {
        for (y, _) in world.successors(state, action).pairs() {
            if states.iter().take(len).any(|&s| s == y) {
                continue;
            }
            if len == PADDED_WIDTH {
                return None;
            }
            // Insertion in ascending order, by `get`: no index to check.
            let mut at = len;
            while let Some(&before) = at.checked_sub(1).and_then(|b| states.get(b)) {
                if before < y {
                    break;
                }
                if let Some(slot) = states.get_mut(at) {
                    *slot = before;
                }
                at -= 1;
            }
            if let Some(slot) = states.get_mut(at) {
                *slot = y;
            }
            len += 1;
        }
    }
    Some((states, len))
}

/// The transitions of one state-action: at most [`MAX_SUCCESSORS`] `(next, p)` pairs, next
/// ascending, no next state repeated, no zero probability.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Successors {
    next: [u32; 4],
    prob: [f32; 4],
    len: usize,
}

impl Successors {
    /// No transitions.
    pub const EMPTY: Successors = Successors {
        next: [0; 4],
        prob: [0.0; 4],
        len: 0,
    };

    /// A deterministic run: `y` with probability one.
    pub fn single(y: usize) -> Successors {
        let mut run = Successors::EMPTY;
        run.push(y, 1.0);
        run
    }

    /// Adds probability `p` of moving to `y`: merged into an existing entry for `y`, else
    /// inserted in ascending order; zero (or negative) probabilities are dropped.
    /// (A state above [`MAX_WIDE_STATES`] or a fifth distinct state is dropped.)
    pub fn push(&mut self, y: usize, p: f32) {
        // Positive probabilities only, and only states that fit a `u32`.
        let Some(y) = u32::from_index(y) else {
            return;
        };
        if p <= 0.0 || self.len >= self.next.len() {
            return;
        }
        let mut at = 0;
        while at < self.len && self.next[at] < y {
            at += 1;
        }
        if at < self.len && self.next[at] == y {
            // A merged probability can round past one in f32 (a 1x1 grid sums all four).
            self.prob[at] = (self.prob[at] + p).min(1.0);
            return;
        }
        let mut j = self.len;
        while j > at {
            self.next[j] = self.next[j - 1];
            self.prob[j] = self.prob[j - 1];
            j -= 1;
        }
        self.next[at] = y;
        self.prob[at] = p;
        self.len += 1;
    }

    /// The `(next, p)` pairs, next ascending.
    pub fn pairs(&self) -> impl Iterator<Item = (usize, f32)> + '_ {
        self.next
            .iter()
            .map(|&y| y.index())
            .zip(self.prob.iter().copied())
            .take(self.len)
    }

    /// The number of pairs.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
}

/// Checks the three CSR buffers against `rows` run ends and `nnz` nonzeros, then writes the
/// runs `run(row)` for `row` in `0..rows`; returns the number of nonzeros written.
fn fill<I: StateIndex>(
    rows: usize,
    nnz: usize,
    run_end: &mut [u32],
    next: &mut [I],
    prob: &mut [f32],
    run: impl Fn(usize) -> Successors,
) -> Result<usize, Error> {
    check_len(Field::RunEnd, run_end, rows)?;
    check_at_least(Field::NextState, next.len(), nnz)?;
    check_at_least(Field::Probability, prob.len(), nnz)?;
    let mut slots = next.iter_mut().zip(prob.iter_mut());
    let mut written = 0usize;
    for (row, end) in run_end.iter_mut().enumerate() {
        for (y, p) in run(row).pairs() {
            // `nnz` was counted with the same `run`, so a slot is always there.
            let Some((n_slot, p_slot)) = slots.next() else {
                return Err(Error::Shape {
                    field: Field::NextState,
                    expected: written + 1,
                    got: written,
                });
            };
            *n_slot = index_of(y)?;
            *p_slot = p;
            written += 1;
        }
        *end = written as u32;
    }
    Ok(written)
}

/// Counts the nonzeros of the runs `run(row)` for `row` in `0..rows`.
fn count(rows: usize, run: impl Fn(usize) -> Successors) -> usize {
    (0..rows).map(|row| run(row).len).sum()
}

fn check_at_least(field: Field, got: usize, expected: usize) -> Result<(), Error> {
    if got >= expected {
        Ok(())
    } else {
        Err(Error::Shape {
            field,
            expected,
            got,
        })
    }
}
