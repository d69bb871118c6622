//! Tabular MDPs over borrowed slices: sparse (CSR-like) transitions, a discount and a reward.
//!
//! The transitions of state-action row `i = x * A + a` are the pairs
//! `(next[k], prob[k])` for `k` in `run_end[i - 1]..run_end[i]` (with `run_end[-1] = 0`).
//! Everything is checked once by [`Transitions::new_checked`]; after that the solvers'
//! loops cannot index out of bounds.

use crate::error::{Error, Field, check_finite, check_len};

/// The largest number of states (state indices are `u16`).
pub const MAX_STATES: usize = 65_535;
/// The largest number of actions (action indices are `u8`).
pub const MAX_ACTIONS: usize = 255;
/// How far the probabilities of one run may sum away from one (in `f32`).
pub const PROBABILITY_SUM_TOLERANCE: f32 = 1e-5;

/// Sparse transition probabilities `P_a(x, y)`, validated.
#[derive(Clone, Copy, Debug)]
pub struct Transitions<'a> {
    num_states: usize,
    num_actions: usize,
    run_end: &'a [u32],
    next: &'a [u16],
    prob: &'a [f32],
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
            let mut sum = 0.0f32;
            for k in start..end {
                let y = next[k] as usize;
                if y >= num_states {
                    return Err(Error::Index {
                        field: Field::NextState,
                        at: k,
                        value: y,
                        limit: num_states,
                    });
                }
                let p = prob[k];
                if !p.is_finite() {
                    return Err(Error::NotFinite {
                        field: Field::Probability,
                        at: k,
                    });
                }
                if !(0.0..=1.0).contains(&p) {
                    return Err(Error::OutOfRange {
                        field: Field::Probability,
                        at: k,
                        value: p,
                    });
                }
                sum += p;
            }
            if (sum - 1.0).abs() > PROBABILITY_SUM_TOLERANCE {
                return Err(Error::ProbabilitySum { state, action, sum });
            }
            start = end;
        }
        Ok(Transitions {
            num_states,
            num_actions,
            run_end,
            next,
            prob,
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

    /// The number of stored `(next, p)` pairs.
    pub fn num_nonzeros(&self) -> usize {
        self.next.len()
    }

    /// The `(next, p)` pairs of state `x` under action `a`, or `None` when out of range.
    pub fn run(&self, x: usize, a: usize) -> Option<(&'a [u16], &'a [f32])> {
        if x >= self.num_states || a >= self.num_actions {
            return None;
        }
        let (s, e) = self.range(x * self.num_actions + a);
        Some((&self.next[s..e], &self.prob[s..e]))
    }

    /// The CSR arrays, as given.
    pub fn as_slices(&self) -> (&'a [u32], &'a [u16], &'a [f32]) {
        (self.run_end, self.next, self.prob)
    }

    #[inline(always)]
    pub(crate) fn range(&self, row: usize) -> (usize, usize) {
        let start = if row == 0 {
            0
        } else {
            self.run_end[row - 1] as usize
        };
        (start, self.run_end[row] as usize)
    }

    /// Calls `f(row, next, prob)` for every state-action row in order; the hot-loop primitive.
    #[inline(always)]
    pub(crate) fn for_each_row(&self, mut f: impl FnMut(usize, &[u16], &[f32])) {
        let mut start = 0usize;
        for (row, &end) in self.run_end.iter().enumerate() {
            let end = end as usize;
            f(row, &self.next[start..end], &self.prob[start..end]);
            start = end;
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
        match self.kind {
            RewardKind::State => self.values[x],
            RewardKind::StateAction => self.values[row],
        }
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
        Ok(Transitions {
            num_states: self.num_states,
            num_actions: A,
            run_end: &self.run_end.as_flattened()[..rows],
            next: &self.next[..self.num_nonzeros],
            prob: &self.prob[..self.num_nonzeros],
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
