//! The one error type of the core: small, `Copy`, with the facts in its fields.

use core::fmt;

/// Which input an [`Error`] is about.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Field {
    /// The number of states.
    NumStates,
    /// The number of actions.
    NumActions,
    /// The CSR run ends, one per state-action.
    RunEnd,
    /// The next-state column of the transitions.
    NextState,
    /// The probability column of the transitions.
    Probability,
    /// The discount factor.
    Gamma,
    /// The reward vector.
    Reward,
    /// A value vector.
    Values,
    /// A Q table.
    Q,
    /// A policy vector.
    Policy,
    /// A scratch or output buffer.
    Buffer,
    /// A demonstration pair's state.
    DemoState,
    /// A demonstration pair's action.
    DemoAction,
    /// The Boltzmann confidence `eta`.
    Eta,
    /// A reward parameter vector.
    Theta,
    /// A feature matrix.
    Features,
    /// The lower or upper bounds of the box prior.
    Bounds,
    /// A numeric option (tolerance, step size, radius, ...).
    Option,
    /// A grid's width or height.
    Grid,
    /// A sample count or sample buffer.
    Samples,
    /// A histogram bin count.
    Bins,
    /// A range of states (the block of a sweep).
    States,
}

/// Everything that can go wrong in the core. Every public entry point validates its inputs
/// and returns one of these instead of panicking.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Error {
    /// A slice has the wrong length.
    Shape {
        /// Which input.
        field: Field,
        /// The length it must have.
        expected: usize,
        /// The length it has.
        got: usize,
    },
    /// A count is outside its allowed range.
    Count {
        /// Which input.
        field: Field,
        /// The smallest allowed value.
        min: usize,
        /// The largest allowed value.
        max: usize,
        /// The value given.
        got: usize,
    },
    /// An index (state, action, run end) points outside its range.
    Index {
        /// Which input.
        field: Field,
        /// Position of the offending entry.
        at: usize,
        /// The value found there.
        value: usize,
        /// The exclusive upper limit.
        limit: usize,
    },
    /// A number is NaN or infinite.
    NotFinite {
        /// Which input.
        field: Field,
        /// Position of the offending entry.
        at: usize,
    },
    /// A number is finite but outside its allowed range.
    OutOfRange {
        /// Which input.
        field: Field,
        /// Position of the offending entry (0 for scalars).
        at: usize,
        /// The value found.
        value: f32,
    },
    /// The probabilities of one state-action do not sum to one.
    ProbabilitySum {
        /// The state.
        state: usize,
        /// The action.
        action: usize,
        /// Their sum.
        sum: f32,
    },
    /// A state-action has no transitions at all.
    EmptyRun {
        /// The state.
        state: usize,
        /// The action.
        action: usize,
    },
    /// Lower bound above upper bound, or a parameter outside the box.
    Bounds {
        /// The parameter index.
        at: usize,
        /// The lower bound.
        lo: f32,
        /// The upper bound.
        hi: f32,
    },
    /// The reward model and the reward kind the caller expects disagree.
    RewardKind,
    /// Every sample has zero weight (the likelihood underflowed everywhere).
    ZeroWeight,
    /// A fixed-capacity store is full.
    Capacity {
        /// Which store.
        field: Field,
        /// Its capacity.
        capacity: usize,
    },
}

impl fmt::Display for Field {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let name = match self {
            Field::NumStates => "num_states",
            Field::NumActions => "num_actions",
            Field::RunEnd => "run_end",
            Field::NextState => "next_state",
            Field::Probability => "probability",
            Field::Gamma => "gamma",
            Field::Reward => "reward",
            Field::Values => "values",
            Field::Q => "q",
            Field::Policy => "policy",
            Field::Buffer => "buffer",
            Field::DemoState => "demo state",
            Field::DemoAction => "demo action",
            Field::Eta => "eta",
            Field::Theta => "theta",
            Field::Features => "features",
            Field::Bounds => "bounds",
            Field::Option => "option",
            Field::Grid => "grid",
            Field::Samples => "samples",
            Field::Bins => "bins",
            Field::States => "states",
        };
        f.write_str(name)
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Error::Shape {
                field,
                expected,
                got,
            } => {
                write!(f, "{field}: length {got}, expected {expected}")
            }
            Error::Count {
                field,
                min,
                max,
                got,
            } => {
                write!(f, "{field}: {got} is outside {min}..={max}")
            }
            Error::Index {
                field,
                at,
                value,
                limit,
            } => {
                write!(f, "{field}[{at}]: {value} is not below {limit}")
            }
            Error::NotFinite { field, at } => write!(f, "{field}[{at}]: not a finite number"),
            Error::OutOfRange { field, at, value } => {
                write!(f, "{field}[{at}]: {value} is out of range")
            }
            Error::ProbabilitySum { state, action, sum } => write!(
                f,
                "transitions[{state}][{action}]: probabilities sum to {sum}, expected 1"
            ),
            Error::EmptyRun { state, action } => {
                write!(f, "transitions[{state}][{action}]: no next state")
            }
            Error::Bounds { at, lo, hi } => write!(f, "bounds[{at}]: [{lo}, {hi}] is not a box"),
            Error::RewardKind => f.write_str("reward model does not match the reward kind"),
            Error::ZeroWeight => f.write_str("every sample has zero weight"),
            Error::Capacity { field, capacity } => {
                write!(f, "{field}: full at capacity {capacity}")
            }
        }
    }
}

impl core::error::Error for Error {}

/// Checks that a slice has the expected length.
pub(crate) fn check_len<T>(field: Field, slice: &[T], expected: usize) -> Result<(), Error> {
    if slice.len() == expected {
        Ok(())
    } else {
        Err(Error::Shape {
            field,
            expected,
            got: slice.len(),
        })
    }
}

/// `dst.copy_from_slice(src)` for two slices whose equal length was checked before, without
/// `copy_from_slice`'s length assertion: when the check was made elsewhere (a constructor),
/// the compiler cannot remove that panic path. Copies the common prefix.
#[inline]
pub(crate) fn copy_checked<T: Copy>(dst: &mut [T], src: &[T]) {
    for (d, &s) in dst.iter_mut().zip(src) {
        *d = s;
    }
}

/// Checks that every entry is finite.
pub(crate) fn check_finite(field: Field, slice: &[f32]) -> Result<(), Error> {
    // Whether all are finite without an exit at each entry (vector code on the host: the
    // solvers check their buffers at every call, a PolicyWalk step a few hundred entries);
    // the position only when one is not.
    if slice.iter().fold(true, |finite, v| finite & v.is_finite()) {
        return Ok(());
    }
    match slice.iter().position(|v| !v.is_finite()) {
        Some(at) => Err(Error::NotFinite { field, at }),
        None => Ok(()),
    }
}

/// Checks that an iteration limit allows at least one iteration.
pub(crate) fn check_iterations(max_iterations: u32) -> Result<(), Error> {
    if max_iterations == 0 {
        return Err(Error::Count {
            field: Field::Option,
            min: 1,
            max: u32::MAX as usize,
            got: 0,
        });
    }
    Ok(())
}
