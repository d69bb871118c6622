//! The checks of the flags the commands and the experiments share: every `f32` flag's parser,
//! `--eta`, `--tolerance`, counts, `--threads`, positive numbers and `--bounds`; and the
//! input-size flag of the commands that read files ([`InputLimit`]).

use std::num::NonZeroUsize;

use active_irl_core::{BoxPrior, SolveOptions};

use crate::errors::{CliError, Context};
use crate::io::DEFAULT_MAX_INPUT_BYTES;

/// The input-size flag of every command that reads a file.
#[derive(clap::Args, Debug, Clone, Copy, PartialEq, Eq)]
pub struct InputLimit {
    /// The largest input file read (MDP, demonstration, answer or shard file), in bytes, or
    /// with a suffix K, M or G (powers of 1024); a larger one is refused.
    #[arg(long, value_parser = parse_size, default_value_t = DEFAULT_MAX_INPUT_BYTES)]
    pub max_input_bytes: u64,
}

impl Default for InputLimit {
    fn default() -> Self {
        InputLimit {
            max_input_bytes: DEFAULT_MAX_INPUT_BYTES,
        }
    }
}

/// A byte count: digits, optionally followed by `K`, `M` or `G` (powers of 1024).
pub fn parse_size(text: &str) -> Result<u64, String> {
    let (digits, shift) = match text.char_indices().last() {
        Some((at, 'k' | 'K')) => (&text[..at], 10),
        Some((at, 'm' | 'M')) => (&text[..at], 20),
        Some((at, 'g' | 'G')) => (&text[..at], 30),
        _ => (text, 0),
    };
    let n: u64 = digits
        .parse()
        .map_err(|_| format!("{text:?} is not a byte count (digits, optionally K, M or G)"))?;
    n.checked_mul(1 << shift)
        .filter(|&n| n > 0)
        .ok_or_else(|| format!("{text} is not between 1 byte and 2^64 - 1 bytes"))
}

/// The value parser of every `f32` flag: a decimal number that is finite as a 32-bit float,
/// so that `1e39` is refused as what it is (it overflows `f32`) rather than as infinity.
pub fn f32_flag(text: &str) -> Result<f32, String> {
    let v: f64 = text
        .trim()
        .parse()
        .map_err(|_| format!("{text:?} is not a number"))?;
    if !v.is_finite() {
        return Err(format!("{text} is not a finite number; give a finite one"));
    }
    let v32 = v as f32;
    if !v32.is_finite() {
        return Err(format!(
            "{text} overflows a 32-bit float (its magnitude must be below {:e}); give a smaller number",
            f32::MAX
        ));
    }
    Ok(v32)
}

/// Checks `--eta`: finite and `>= 0`.
pub fn check_eta(eta: f32) -> Result<(), CliError> {
    check_eta_flag("--eta", eta)
}

/// Checks an `eta` flag (`--eta`, `--expert-eta`): finite and `>= 0`.
pub fn check_eta_flag(flag: &str, eta: f32) -> Result<(), CliError> {
    active_irl_core::boltzmann::check_eta(eta).map_err(|_| {
        CliError::input(format!(
            "{flag}: {eta} is not allowed; give a finite number >= 0 (0: a random expert, \
             larger: a more reliable one)"
        ))
    })
}

/// Checks `--tolerance` and returns the solve options with it.
pub fn check_tolerance(tolerance: f32) -> Result<SolveOptions, CliError> {
    let options = SolveOptions {
        tolerance,
        ..SolveOptions::DEFAULT
    };
    options.check().map_err(|_| {
        CliError::input(format!(
            "--tolerance: {tolerance} is not allowed; give a finite number > 0 (the default is {:e})",
            SolveOptions::DEFAULT.tolerance
        ))
    })?;
    Ok(options)
}

/// Checks a count flag given as a signed number: `value` in `min..=max`.
pub fn count_flag(flag: &str, value: i64, min: i64, max: i64) -> Result<u64, CliError> {
    if value < min || value > max {
        return Err(CliError::input(format!(
            "{flag}: {value} is not in {min}..={max}"
        )));
    }
    Ok(value as u64)
}

/// The `--threads` flag of the learning commands (`loglik`, `map`, `posterior`, `query`,
/// `active`).
#[derive(clap::Args, Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SolveThreads {
    /// The threads of the solves of an MDP past 65,535 states, at least 1 (default: the
    /// number of cores; as many as the MDP is worth, one per 100,000 nonzeros). Their values
    /// agree with one thread's to the tolerance, not bit for bit: `--threads 1` for the same
    /// numbers on every machine.
    #[arg(long, allow_hyphen_values = true)]
    pub threads: Option<i64>,
}

impl SolveThreads {
    /// The threads asked for, checked ([`threads_flag`]).
    pub fn get(self) -> Result<NonZeroUsize, CliError> {
        threads_flag(self.threads)
    }
}

/// The most threads `--threads` takes.
pub const MAX_THREADS: i64 = 1024;

/// The threads of a solve when none are asked for: the number of cores (1 when the system
/// does not say).
pub fn default_threads() -> NonZeroUsize {
    std::thread::available_parallelism().unwrap_or(NonZeroUsize::MIN)
}

/// Checks `--threads` (1 to [`MAX_THREADS`]); without it, the number of cores (1 when the
/// system does not say).
pub fn threads_flag(threads: Option<i64>) -> Result<NonZeroUsize, CliError> {
    let Some(threads) = threads else {
        return Ok(default_threads());
    };
    let checked = count_flag("--threads", threads, 1, MAX_THREADS)?;
    Ok(usize::try_from(checked)
        .ok()
        .and_then(NonZeroUsize::new)
        .unwrap_or(NonZeroUsize::MIN))
}

/// Checks a positive finite flag.
pub fn positive(flag: &str, value: f32) -> Result<f32, CliError> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(CliError::input(format!(
            "{flag}: {value} is not a positive number"
        )))
    }
}

/// Parses `--bounds` for `num_params` parameters: `LO,HI` for every parameter, or one
/// `LO,HI` pair per parameter; returns the lower and the upper corner of the box.
pub fn parse_bounds(bounds: &[f32], num_params: usize) -> Result<(Vec<f32>, Vec<f32>), CliError> {
    let (lo, hi): (Vec<f32>, Vec<f32>) = match bounds.len() {
        2 => (vec![bounds[0]; num_params], vec![bounds[1]; num_params]),
        n if n == 2 * num_params => bounds.chunks(2).map(|c| (c[0], c[1])).unzip(),
        n => {
            return Err(CliError::input(format!(
                "--bounds: {n} values; give LO,HI or one LO,HI pair per parameter ({num_params} pairs)"
            )));
        }
    };
    BoxPrior::per_parameter(&lo, &hi).context("--bounds")?;
    Ok((lo, hi))
}
