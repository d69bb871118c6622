//! The keyword arguments as the host's settings: names as the command line spells its values
//! (`"information-gain"`, `"truncated-gaussian"`), the algorithm as `1` or `2` (or
//! `"mcmc"`, `"local"`), and the command line's defaults.

use active_irl::estimation::{Method, PosteriorArgs};
use active_irl::flags::SolveThreads;
use active_irl::priors::{PriorArgs, PriorKind, PriorSpec};
use active_irl::sampling::ProposalArgs;
use clap::ValueEnum;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::errors::host_error;

/// `name` as one of `T`'s values; `what` names the argument in the error.
pub fn choice<T: ValueEnum>(what: &str, name: &str) -> PyResult<T> {
    T::from_str(name, false).map_err(|_| {
        let names: Vec<String> = T::value_variants()
            .iter()
            .filter_map(|v| v.to_possible_value())
            .map(|p| p.get_name().to_string())
            .collect();
        PyValueError::new_err(format!(
            "{what}: {name:?} is not one of {}",
            names.join(", ")
        ))
    })
}

/// The algorithm: `1` or `"mcmc"` for PolicyWalk, `2` or `"local"` for the MAP plus the local
/// sampler.
pub fn algorithm(value: &Bound<'_, PyAny>) -> PyResult<Method> {
    let text = match value.extract::<i64>() {
        Ok(n) => n.to_string(),
        Err(_) => value.extract::<String>().map_err(|_| {
            PyValueError::new_err("algorithm: expected 1, 2, \"mcmc\" or \"local\"")
        })?,
    };
    choice::<Method>("algorithm", &text).map_err(|_| {
        PyValueError::new_err(format!(
            "algorithm: {text:?} is not 1, 2, \"mcmc\" or \"local\""
        ))
    })
}

/// The prior: `"box"`, `"gmrf"` (with `strength`) or `"gaussian"` (with `prior_mean`,
/// `prior_std`), checked as the command line checks its flags.
pub fn prior(
    name: &str,
    strength: Option<f32>,
    prior_mean: Option<Vec<f32>>,
    prior_std: Option<Vec<f32>>,
) -> PyResult<PriorArgs> {
    let args = PriorArgs {
        prior: choice::<PriorKind>("prior", name)?,
        strength,
        prior_mean,
        prior_std,
    };
    args.spec().map_err(host_error)?;
    Ok(args)
}

/// The checked prior.
pub fn prior_spec(args: &PriorArgs) -> PyResult<PriorSpec> {
    args.spec().map_err(host_error)
}

/// The posterior's keyword arguments, as the `posterior` command's flags.
pub struct Sampler {
    pub algorithm: Method,
    pub eta: f32,
    pub bounds: Vec<f32>,
    pub samples: i64,
    pub seed: u64,
    pub delta: Option<f32>,
    pub burn_in: i64,
    pub thinning: i64,
    pub radius: Option<f32>,
    pub proposal: String,
    pub prior: PriorArgs,
    pub bins: i64,
    pub model: String,
    pub max_iterations: i64,
    pub tolerance: f32,
    pub threads: Option<i64>,
}

impl Sampler {
    /// The flags of the `posterior` command.
    pub fn args(&self) -> PyResult<PosteriorArgs> {
        Ok(PosteriorArgs {
            algorithm: self.algorithm,
            eta: self.eta,
            bounds: self.bounds.clone(),
            samples: self.samples,
            seed: self.seed,
            delta: self.delta,
            burn_in: self.burn_in,
            thinning: self.thinning,
            radius: self.radius,
            proposal: ProposalArgs {
                proposal: choice("proposal", &self.proposal)?,
            },
            prior: self.prior.clone(),
            bins: self.bins,
            model: choice("model", &self.model)?,
            max_iterations: self.max_iterations,
            tolerance: self.tolerance,
            threads: SolveThreads {
                threads: self.threads,
            },
        })
    }
}

/// A count argument in `lo..=hi` (a negative count is a `ValueError`, not an overflow).
pub fn count<T: TryFrom<i64>>(what: &str, value: i64, lo: i64, hi: i64) -> PyResult<T> {
    if (lo..=hi).contains(&value)
        && let Ok(v) = T::try_from(value)
    {
        return Ok(v);
    }
    Err(PyValueError::new_err(format!(
        "{what}: {value} is not in {lo}..={hi}"
    )))
}
