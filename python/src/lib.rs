//! The Python module `active_irl._native` (re-exported as `active_irl`): the host's
//! computations and its ask/tell learner over numpy arrays, built by maturin.
//!
//! The files: `mdp` (the `Mdp` class and its constructors), `transitions` (`P` and `R` from
//! arrays), `gym` (gymnasium's transition tables), `demo` (demonstrations from Python),
//! `compute` (the computations, the interpreter released while they run), `learner` (the
//! `Learner` class), `results` (the records they return), `settings` (keyword arguments as
//! the host's settings), `arrays` (numpy in and out), `errors` (the host's errors as
//! exceptions).

mod arrays;
mod compute;
mod demo;
mod errors;
mod gym;
mod learner;
mod mdp;
mod results;
mod settings;
mod transitions;

use pyo3::prelude::*;

/// The native module.
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<mdp::Mdp>()?;
    m.add_class::<learner::Learner>()?;
    m.add_class::<results::SolveResult>()?;
    m.add_class::<results::MapResult>()?;
    m.add_class::<results::PosteriorResult>()?;
    m.add_class::<results::QueryResult>()?;
    m.add_class::<results::Iteration>()?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
