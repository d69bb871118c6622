//! What the experiments share: trial seeds, the output folder and its files, the progress
//! bar and the clock, count checks, the two query strategies, an owned grid-world, the
//! mean with its standard error, and the clap flag groups of the trials and of a
//! grid-world's dynamics (`#[command(flatten)]`).

use active_irl_core::StateId;
use std::marker::PhantomData;
use std::path::{Path, PathBuf};
use std::time::Instant;

use active_irl_core::mdp::PADDED_WIDTH;
use active_irl_core::query::{random_distinct, random_distinct_among, select_top_among};
use active_irl_core::worlds::{GridWorld, World};
use active_irl_core::{Mdp, Transitions};
use clap::Args;
use plotters::coord::Shift;
use plotters::prelude::{DrawingArea, IntoDrawingArea, SVGBackend};
use rand_core::Rng;
use serde_json::Value;

use crate::errors::{CliError, Context};
use crate::io::{Grid, MdpFile, MdpParts};
use crate::memory::DEMO_CAPACITY;
use crate::output::write_atomic;
use crate::priors::{GraphSource, PriorSpec, PriorStorage};

/// The seed of trial `trial` (and of an independent `stream` within it) from the run's seed:
/// a SplitMix64 mix, so neighbouring seeds give unrelated generators.
pub fn trial_seed(seed: u64, trial: u64, stream: u64) -> u64 {
    let mut z = seed
        .wrapping_add(trial.wrapping_mul(0x9e37_79b9_7f4a_7c15))
        .wrapping_add(stream.wrapping_mul(0xd1b5_4a32_d192_ed03));
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// Creates the output folder.
pub fn create_out(dir: &Path) -> Result<(), CliError> {
    std::fs::create_dir_all(dir).map_err(|e| {
        CliError::failure(format!(
            "{}: cannot create the output folder: {e}",
            dir.display()
        ))
    })
}

/// Writes one output file, whole or not at all ([`write_atomic`]).
pub fn write_file(dir: &Path, name: &str, contents: &str) -> Result<PathBuf, CliError> {
    let path = dir.join(name);
    write_atomic(&path, contents.as_bytes())?;
    Ok(path)
}

/// Draws an SVG figure of `size` pixels with `draw` (given the whole drawing area) into
/// memory, then writes it to `path` whole or not at all ([`write_atomic`]).
pub fn write_svg(
    path: &Path,
    size: (u32, u32),
    draw: impl FnOnce(DrawingArea<SVGBackend<'_>, Shift>) -> Result<(), Box<dyn std::error::Error>>,
) -> Result<(), Box<dyn std::error::Error>> {
    let mut svg = String::new();
    draw(SVGBackend::with_string(&mut svg, size).into_drawing_area())?;
    write_atomic(path, svg.as_bytes())?;
    Ok(())
}

/// Writes `summary.json` (pretty-printed).
pub fn write_summary(dir: &Path, summary: &Value) -> Result<PathBuf, CliError> {
    let text = serde_json::to_string_pretty(summary).unwrap_or_default();
    write_file(dir, "summary.json", &format!("{text}\n"))
}

/// `dir/a, dir/b` for the summary line.
pub fn files_in(dir: &Path, names: &[&str]) -> String {
    names
        .iter()
        .map(|n| dir.join(n).display().to_string())
        .collect::<Vec<_>>()
        .join(", ")
}

/// A failure while drawing a figure.
pub fn plot_error(name: &str, e: impl std::fmt::Display) -> CliError {
    CliError::failure(format!("{name}: drawing the figure: {e}"))
}

/// A progress bar on stderr (hidden when stderr is not a terminal, as indicatif does).
pub fn progress(len: u64, what: &str) -> indicatif::ProgressBar {
    let bar = indicatif::ProgressBar::new(len);
    if let Ok(style) =
        indicatif::ProgressStyle::with_template("{msg} [{bar:30}] {pos}/{len} ({elapsed})")
    {
        bar.set_style(style.progress_chars("=> "));
    }
    bar.set_message(what.to_string());
    bar
}

/// Wall-clock seconds since `start`.
pub fn seconds(start: Instant) -> f64 {
    start.elapsed().as_secs_f64()
}

/// Checks a count flag.
pub fn at_least(flag: &str, value: usize, min: usize) -> Result<(), CliError> {
    if value < min {
        return Err(CliError::input(format!(
            "{flag}: {value} is below the smallest allowed value {min}"
        )));
    }
    Ok(())
}

/// Checks the demonstration's sizes against the `states`: at most `states` queries per
/// iteration and initial pairs, and a largest size from `initial` to the learner's capacity.
pub fn check_demo_sizes(
    states: usize,
    queries: usize,
    initial: usize,
    max_pairs: usize,
) -> Result<(), CliError> {
    if queries > states || initial > states {
        return Err(CliError::input(format!(
            "--queries-per-iter and --initial: at most the {states} states"
        )));
    }
    if max_pairs < initial || max_pairs > DEMO_CAPACITY {
        return Err(CliError::input(format!(
            "--max-pairs: give {initial} to {DEMO_CAPACITY}"
        )));
    }
    Ok(())
}

/// The entropy strategy's queries: the core's
/// [`select_top`](active_irl_core::query::select_top) (the `q` distinct states of
/// largest `Hbar`, the slots left at the cut drawn uniformly among the tied states with
/// `rng`), into a vector (at most `S` states).
pub fn entropy_queries<R: Rng + ?Sized>(entropy: &[f32], q: usize, rng: &mut R) -> Vec<StateId> {
    entropy_queries_among(entropy, q, &[], rng)
}

/// [`entropy_queries`] without the states `excluded` flags (empty: none): the core's
/// [`select_top_among`]; the same draws when none is excluded.
pub fn entropy_queries_among<R: Rng + ?Sized>(
    entropy: &[f32],
    q: usize,
    excluded: &[bool],
    rng: &mut R,
) -> Vec<StateId> {
    let mut out = vec![0; q.min(entropy.len())];
    let askable = |x: usize| excluded.get(x) != Some(&true);
    match select_top_among(entropy, askable, &mut out, rng) {
        Ok(n) => out.truncate(n),
        Err(_) => out.clear(),
    }
    out
}

/// `q` distinct states drawn uniformly (the random baseline): the core's
/// [`random_distinct`], into a vector (at most `S` states).
pub fn random_queries<R: Rng + ?Sized>(num_states: usize, q: usize, rng: &mut R) -> Vec<StateId> {
    let mut out = vec![0; q.min(num_states)];
    random_distinct(num_states, &mut out, 0, rng);
    out
}

/// [`random_queries`] without the states `excluded` flags (`S` flags, at least `q` of them
/// unset): the core's [`random_distinct_among`]; the same draws when none is excluded.
pub fn random_queries_among<R: Rng + ?Sized>(
    num_states: usize,
    q: usize,
    excluded: &[bool],
    rng: &mut R,
) -> Vec<StateId> {
    let mut out = vec![0; q.min(num_states)];
    let askable = |x: usize| excluded.get(x) != Some(&true);
    random_distinct_among(num_states, askable, &mut out, 0, rng);
    out
}

/// The transitions of a grid-world, owned, in the core's padded layout (four pairs per
/// state-action: the solvers' fastest).
pub struct GridMdp {
    /// The grid.
    pub grid: GridWorld,
    next: Vec<[u16; PADDED_WIDTH]>,
    prob: Vec<[f32; PADDED_WIDTH]>,
    gamma: f32,
}

impl GridMdp {
    /// Builds a `size x size` grid with the slip and the discount.
    pub fn new(size: usize, slip: f32, gamma: f32) -> Result<Self, CliError> {
        let grid = GridWorld::new_checked(size, size, slip).context("--size")?;
        let rows = grid.num_states() * grid.num_actions();
        let (mut next, mut prob) = (
            vec![[0; PADDED_WIDTH]; rows],
            vec![[0.0; PADDED_WIDTH]; rows],
        );
        grid.build_padded(&mut next, &mut prob).context("grid")?;
        let built = GridMdp {
            grid,
            next,
            prob,
            gamma,
        };
        built.mdp()?;
        Ok(built)
    }

    /// The MDP.
    pub fn mdp(&self) -> Result<Mdp<'_>, CliError> {
        let s = self.grid.num_states();
        let t = Transitions::padded_checked(s, 4, &self.next, &self.prob).context("grid")?;
        Mdp::new_checked(t, self.gamma).context("--gamma")
    }

    /// The grid as an MDP file (its transitions, its layout, no reward), what a
    /// [`Learner`](crate::learner::Learner) is built from: the file's padded rows are this
    /// grid's, pair for pair.
    pub fn file(&self) -> Result<MdpFile, CliError> {
        let grid = &self.grid;
        let (s, rows) = (grid.num_states(), grid.num_states() * grid.num_actions());
        let mut run_end = vec![0u32; rows];
        let (mut next, mut prob) = (
            vec![0u16; grid.num_nonzeros()],
            vec![0.0f32; grid.num_nonzeros()],
        );
        grid.build(&mut run_end, &mut next, &mut prob)
            .context("grid")?;
        let actions = GridWorld::ACTIONS.iter().map(|a| a.to_string()).collect();
        let mut parts = MdpParts::new(self.gamma, actions, s, (run_end, next, prob));
        parts.grid = Some(Grid {
            width: grid.width(),
            height: grid.height(),
        });
        Ok(MdpFile::from_parts("grid", parts)?)
    }
}

/// The storage of the prior `spec` on the box `[0, 1]^S` of a `size x size` grid (the grid
/// is the graph of a GMRF prior).
pub fn unit_box_grid_prior(spec: &PriorSpec, size: usize) -> Result<PriorStorage, CliError> {
    let s = size * size;
    PriorStorage::new(
        spec,
        &vec![0.0; s],
        &vec![1.0; s],
        GraphSource::Grid {
            width: size,
            height: size,
        },
    )
}

/// The mean and the standard error of the mean.
pub fn mean_and_stderr(values: &[f64]) -> (f64, f64) {
    let n = values.len() as f64;
    if values.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let mean = values.iter().sum::<f64>() / n;
    if values.len() < 2 {
        return (mean, 0.0);
    }
    let var = values.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / (n - 1.0);
    (mean, (var / n).sqrt())
}

/// An experiment's default count of trials, for [`TrialFlags`].
pub trait DefaultTrials: Clone + std::fmt::Debug + Send + Sync + 'static {
    /// The count, as clap shows it in the help.
    const TRIALS: &'static str;
}

/// The trials of a run and its seed; `D` gives the experiment's default count. (A type
/// parameter, not a const one: clap keeps a `default_value_t` in one static shared by every
/// instance of a generic struct, so a const parameter would show one experiment's default
/// in the other's help.)
#[derive(Args, Debug, Clone, Copy)]
pub struct TrialFlags<D: DefaultTrials> {
    /// Independent trials (one seed each, run in parallel).
    #[arg(long, default_value = D::TRIALS)]
    pub trials: usize,
    /// The run's seed; trial seeds are derived from it.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    #[arg(skip)]
    default: PhantomData<D>,
}

/// A grid-world's dynamics: the slip and the discount.
#[derive(Args, Debug, Clone, Copy)]
pub struct GridFlags {
    /// The probability that a move slips to one of the other three.
    #[arg(value_parser = crate::flags::f32_flag, long, default_value_t = 0.1)]
    pub slip: f32,
    /// The discount.
    #[arg(value_parser = crate::flags::f32_flag, long, default_value_t = 0.95)]
    pub gamma: f32,
}

/// Refuses a discount outside `[0, 1)`.
pub fn check_gamma(gamma: f32) -> Result<(), CliError> {
    if !(0.0..1.0).contains(&gamma) {
        return Err(CliError::input("--gamma: give a number in [0, 1)"));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_grids_file_solves_on_the_grids_own_rows() {
        for (size, slip) in [(2, 0.0), (3, 0.1), (5, 0.3)] {
            let grid = GridMdp::new(size, slip, 0.9).expect("grid");
            let file = grid.file().expect("file");
            let (ours, theirs) = (grid.mdp().expect("mdp"), file.mdp().expect("mdp"));
            let (ours, theirs) = (ours.transitions(), theirs.transitions());
            assert!(theirs.shares_next_states());
            assert_eq!(ours.padded(), theirs.padded());
            assert_eq!(
                file.grid(),
                Some(Grid {
                    width: size,
                    height: size
                })
            );
        }
    }
}
