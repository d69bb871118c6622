//! The prior of the reward parameters (`--prior box|gmrf|gaussian`): the flags that `map`,
//! `posterior`, `query`, `active` and the experiments share ([`PriorArgs`]), their checked
//! form ([`PriorSpec`]), the owned storage of a prior (the box, the GMRF's neighbour graph,
//! the Gaussian's means and deviations: [`PriorStorage`]) and the one prior type the host
//! hands to the core ([`HostPrior`], an enum over the core's priors that implements
//! [`Prior`] by forwarding).
//!
//! - `box`: uniform on the `--bounds` box (the paper's prior).
//! - `gmrf`: a Gaussian Markov random field, `ln P(r) = -lambda sum_edges (r_i - r_j)^2`
//!   inside the box, over the MDP's neighbour graph: the grid's 4-neighbours when the file
//!   has a `grid`, otherwise the states linked by any transition. One parameter per state
//!   (the tabular state reward).
//! - `gaussian`: independent Gaussians per parameter inside the box, mean `--prior-mean`
//!   (default the box centre) and deviation `--prior-std` (default a quarter of each side).

use active_irl_core::{
    BoxPrior, Error, GaussianPrior, GmrfPrior, Neighbours, PerParameter, Prior, Transitions,
};
use clap::ValueEnum;
use rand_core::Rng;
use serde::{Deserialize, Serialize};

use crate::errors::{CliError, Context};
use crate::io::MdpFile;

/// The GMRF's strength `lambda` when `--strength` is not given.
pub const DEFAULT_STRENGTH: f32 = 1.0;

/// The prior families.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PriorKind {
    /// Uniform on the box (the paper's).
    Box,
    /// A Gaussian Markov random field over the MDP's neighbour graph, inside the box.
    Gmrf,
    /// Independent Gaussians per parameter, inside the box.
    Gaussian,
}

impl PriorKind {
    /// `box`, `gmrf` or `gaussian`.
    pub fn as_str(self) -> &'static str {
        match self {
            PriorKind::Box => "box",
            PriorKind::Gmrf => "gmrf",
            PriorKind::Gaussian => "gaussian",
        }
    }
}

/// The prior flags.
#[derive(clap::Args, Debug, Clone)]
pub struct PriorArgs {
    /// The prior on the reward: `box` (uniform on `--bounds`, the paper's), `gmrf` (a
    /// Gaussian Markov random field over the MDP's neighbour graph, `ln P = -lambda
    /// sum_edges (r_i - r_j)^2`: the grid's 4-neighbours when the file has a grid, otherwise
    /// the states linked by any transition; the tabular state model only) or `gaussian`
    /// (independent per parameter), each inside the box.
    #[arg(long, value_enum, default_value_t = PriorKind::Box)]
    pub prior: PriorKind,
    /// The GMRF's strength `lambda >= 0` (default 1; only with `--prior gmrf`).
    #[arg(value_parser = crate::flags::f32_flag, long, allow_hyphen_values = true)]
    pub strength: Option<f32>,
    /// The Gaussian prior's mean: one value for every parameter or one per parameter
    /// (default: the box centre; only with `--prior gaussian`).
    #[arg(value_parser = crate::flags::f32_flag, long, value_delimiter = ',', allow_hyphen_values = true)]
    pub prior_mean: Option<Vec<f32>>,
    /// The Gaussian prior's standard deviation: one value or one per parameter (default: a
    /// quarter of each box side; only with `--prior gaussian`).
    #[arg(value_parser = crate::flags::f32_flag, long, value_delimiter = ',', allow_hyphen_values = true)]
    pub prior_std: Option<Vec<f32>>,
}

impl Default for PriorArgs {
    fn default() -> Self {
        PriorArgs {
            prior: PriorKind::Box,
            strength: None,
            prior_mean: None,
            prior_std: None,
        }
    }
}

/// A checked prior choice (the values that need the model, such as the number of means,
/// are checked by [`PriorStorage::new`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum PriorSpec {
    /// Uniform on the box.
    Box,
    /// The GMRF with its strength.
    Gmrf {
        /// `lambda`.
        strength: f32,
    },
    /// Independent Gaussians; empty for the defaults, one value for all or one per parameter.
    Gaussian {
        /// The means.
        mean: Vec<f32>,
        /// The standard deviations.
        std: Vec<f32>,
    },
}

impl PriorSpec {
    /// The family.
    pub fn kind(&self) -> PriorKind {
        match self {
            PriorSpec::Box => PriorKind::Box,
            PriorSpec::Gmrf { .. } => PriorKind::Gmrf,
            PriorSpec::Gaussian { .. } => PriorKind::Gaussian,
        }
    }

    /// Checks what can be checked from the dimensions alone (before any file is written):
    /// the GMRF needs one parameter per state, the Gaussian's lists one value or `P`.
    pub fn check_dims(&self, num_params: usize, num_states: usize) -> Result<(), CliError> {
        match self {
            PriorSpec::Box => Ok(()),
            PriorSpec::Gmrf { .. } if num_params != num_states => Err(CliError::input(format!(
                "--prior gmrf: one parameter per state ({num_states}), but the model has {num_params}; use the tabular state model"
            ))),
            PriorSpec::Gmrf { .. } => Ok(()),
            PriorSpec::Gaussian { mean, std } => {
                per_parameter("--prior-mean", mean, num_params, |_| 0.0)?;
                per_parameter("--prior-std", std, num_params, |_| 1.0)?;
                Ok(())
            }
        }
    }

    /// A short label: `box`, `gmrf-5`, `gaussian`.
    pub fn label(&self) -> String {
        match self {
            PriorSpec::Gmrf { strength } => format!("gmrf-{strength}"),
            other => other.kind().as_str().to_string(),
        }
    }
}

impl PriorArgs {
    /// Checks the flags: the strength finite and `>= 0`, the deviations positive, the means
    /// finite, and each flag only with its prior.
    pub fn spec(&self) -> Result<PriorSpec, CliError> {
        if self.prior != PriorKind::Gmrf && self.strength.is_some() {
            return Err(CliError::input("--strength: only with --prior gmrf"));
        }
        if self.prior != PriorKind::Gaussian
            && (self.prior_mean.is_some() || self.prior_std.is_some())
        {
            return Err(CliError::input(
                "--prior-mean and --prior-std: only with --prior gaussian",
            ));
        }
        Ok(match self.prior {
            PriorKind::Box => PriorSpec::Box,
            PriorKind::Gmrf => {
                let strength = self.strength.unwrap_or(DEFAULT_STRENGTH);
                if !(strength.is_finite() && strength >= 0.0) {
                    return Err(CliError::input(format!(
                        "--strength: {strength} is not a finite number >= 0"
                    )));
                }
                PriorSpec::Gmrf { strength }
            }
            PriorKind::Gaussian => {
                let mean = self.prior_mean.clone().unwrap_or_default();
                let std = self.prior_std.clone().unwrap_or_default();
                if let Some(m) = mean.iter().find(|m| !m.is_finite()) {
                    return Err(CliError::input(format!(
                        "--prior-mean: {m} is not a finite number"
                    )));
                }
                if let Some(s) = std.iter().find(|s| !(s.is_finite() && **s > 0.0)) {
                    return Err(CliError::input(format!(
                        "--prior-std: {s} is not a finite number > 0"
                    )));
                }
                PriorSpec::Gaussian { mean, std }
            }
        })
    }
}

/// Where a GMRF's neighbour graph comes from.
#[derive(Clone, Copy, Debug)]
pub enum GraphSource<'a> {
    /// The 4-neighbours of a `width x height` grid (state `x + y * width`).
    Grid {
        /// Columns.
        width: usize,
        /// Rows.
        height: usize,
    },
    /// The states linked by any transition (either way).
    Transitions(Transitions<'a>),
}

impl<'a> GraphSource<'a> {
    /// The file's grid when it has one, otherwise its transitions.
    pub fn of_file(file: &MdpFile, transitions: Transitions<'a>) -> Self {
        match file.grid() {
            Some(g) => GraphSource::Grid {
                width: g.width,
                height: g.height,
            },
            None => GraphSource::Transitions(transitions),
        }
    }
}

/// The owned memory of one prior: the box corners and what the family needs.
#[derive(Clone, Debug)]
pub struct PriorStorage {
    spec: PriorSpec,
    lo: Vec<f32>,
    hi: Vec<f32>,
    ends: Vec<u32>,
    neighbours: Vec<u16>,
    mean: Vec<f32>,
    std: Vec<f32>,
}

impl PriorStorage {
    /// The prior `spec` on the box `lo..hi` (one entry per parameter, `P = lo.len()`);
    /// `graph` is used only by the GMRF, which needs one parameter per node. Checks
    /// everything the core checks, so [`PriorStorage::prior`] cannot fail after.
    pub fn new(
        spec: &PriorSpec,
        lo: &[f32],
        hi: &[f32],
        graph: GraphSource<'_>,
    ) -> Result<Self, CliError> {
        let p = lo.len();
        let mut storage = PriorStorage {
            spec: spec.clone(),
            lo: lo.to_vec(),
            hi: hi.to_vec(),
            ends: Vec::new(),
            neighbours: Vec::new(),
            mean: Vec::new(),
            std: Vec::new(),
        };
        match spec {
            PriorSpec::Box => {}
            PriorSpec::Gmrf { .. } => {
                let (ends, neighbours) = neighbour_graph(graph)?;
                if ends.len() != p {
                    return Err(CliError::input(format!(
                        "--prior gmrf: the neighbour graph has {} nodes (one per state), but the model has {p} parameters; use the tabular state model",
                        ends.len()
                    )));
                }
                storage.ends = ends;
                storage.neighbours = neighbours;
            }
            PriorSpec::Gaussian { mean, std } => {
                storage.mean = per_parameter("--prior-mean", mean, p, |i| 0.5 * (lo[i] + hi[i]))?;
                storage.std = per_parameter("--prior-std", std, p, |i| 0.25 * (hi[i] - lo[i]))?;
                if let Some(at) = storage
                    .std
                    .iter()
                    .position(|s| !(s.is_finite() && *s > 0.0))
                {
                    return Err(CliError::input(format!(
                        "--prior-std: the default (a quarter of the box side) of parameter {at} is not positive; give --prior-std"
                    )));
                }
            }
        }
        storage.prior()?.check_params(p).context("--prior")?;
        Ok(storage)
    }

    /// The prior `spec` on the box `lo..hi` for an MDP file (the GMRF over its grid's
    /// 4-neighbours, or over the states its transitions link).
    pub fn for_file(
        spec: &PriorSpec,
        lo: &[f32],
        hi: &[f32],
        file: &MdpFile,
        mdp: &active_irl_core::Mdp<'_>,
    ) -> Result<Self, CliError> {
        PriorStorage::new(spec, lo, hi, GraphSource::of_file(file, *mdp.transitions()))
    }

    /// The checked choice.
    pub fn spec(&self) -> &PriorSpec {
        &self.spec
    }

    /// The lower corner of the box.
    pub fn lo(&self) -> &[f32] {
        &self.lo
    }

    /// The upper corner of the box.
    pub fn hi(&self) -> &[f32] {
        &self.hi
    }

    /// The number of undirected edges of the GMRF's graph (0 for the other priors).
    pub fn edges(&self) -> usize {
        self.neighbours.len() / 2
    }

    /// The prior, borrowing this storage.
    pub fn prior(&self) -> Result<HostPrior<'_>, CliError> {
        let bounds = BoxPrior::per_parameter(&self.lo, &self.hi).context("--bounds")?;
        Ok(match &self.spec {
            PriorSpec::Box => HostPrior::Box(bounds),
            PriorSpec::Gmrf { strength } => {
                let graph = Neighbours::new_checked(&self.ends, &self.neighbours)
                    .context("--prior gmrf")?;
                HostPrior::Gmrf(
                    GmrfPrior::new_checked(bounds, *strength, graph).context("--strength")?,
                )
            }
            PriorSpec::Gaussian { .. } => HostPrior::Gaussian(GaussianPrior::new(
                bounds,
                PerParameter::Each(&self.mean),
                PerParameter::Each(&self.std),
            )),
        })
    }
}

/// One value for every parameter, one per parameter, or the default of each.
fn per_parameter(
    flag: &str,
    given: &[f32],
    p: usize,
    default: impl Fn(usize) -> f32,
) -> Result<Vec<f32>, CliError> {
    match given.len() {
        0 => Ok((0..p).map(default).collect()),
        1 => Ok(vec![given[0]; p]),
        n if n == p => Ok(given.to_vec()),
        n => Err(CliError::input(format!(
            "{flag}: {n} values; give one, or one per parameter ({p})"
        ))),
    }
}

/// The CSR neighbour lists of a graph source.
fn neighbour_graph(graph: GraphSource<'_>) -> Result<(Vec<u32>, Vec<u16>), CliError> {
    match graph {
        GraphSource::Grid { width, height } => {
            let n = width * height;
            let (mut ends, mut neighbours) = (vec![0u32; n], vec![0u16; 4 * n]);
            let k = Neighbours::grid(width, height, &mut ends, &mut neighbours).context("grid")?;
            neighbours.truncate(k);
            Ok((ends, neighbours))
        }
        GraphSource::Transitions(t) => {
            // Every link is one transition seen from either end: at most twice the nonzeros.
            let s = t.num_states();
            let bound = (2 * t.num_nonzeros()).min(s.saturating_mul(s.saturating_sub(1)));
            let (mut ends, mut neighbours) = (vec![0u32; s], vec![0u16; bound.max(1)]);
            let k = Neighbours::from_transitions(&t, &mut ends, &mut neighbours)
                .context("transitions")?;
            neighbours.truncate(k);
            Ok((ends, neighbours))
        }
    }
}

/// The host's prior: one of the core's, chosen at run time.
#[derive(Clone, Copy, Debug)]
pub enum HostPrior<'a> {
    /// Uniform on the box.
    Box(BoxPrior<'a>),
    /// The GMRF.
    Gmrf(GmrfPrior<'a>),
    /// Independent Gaussians.
    Gaussian(GaussianPrior<'a>),
}

macro_rules! each {
    ($self:expr, $p:ident => $e:expr) => {
        match $self {
            HostPrior::Box($p) => $e,
            HostPrior::Gmrf($p) => $e,
            HostPrior::Gaussian($p) => $e,
        }
    };
}

impl Prior for HostPrior<'_> {
    fn check_params(&self, num_params: usize) -> Result<(), Error> {
        each!(self, p => p.check_params(num_params))
    }
    fn bounds(&self, i: usize) -> (f32, f32) {
        each!(self, p => Prior::bounds(p, i))
    }
    fn log_density(&self, theta: &[f32]) -> f32 {
        each!(self, p => p.log_density(theta))
    }
    fn add_gradient(&self, theta: &[f32], grad: &mut [f32]) {
        each!(self, p => p.add_gradient(theta, grad))
    }
    fn contains(&self, theta: &[f32]) -> bool {
        each!(self, p => p.contains(theta))
    }
    fn project(&self, theta: &mut [f32]) {
        each!(self, p => p.project(theta))
    }
    fn jittered_start<R: Rng + ?Sized>(&self, rng: &mut R, out: &mut [f32]) {
        each!(self, p => p.jittered_start(rng, out))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn args(prior: PriorKind) -> PriorArgs {
        PriorArgs {
            prior,
            ..PriorArgs::default()
        }
    }

    #[test]
    fn flags_belong_to_their_prior() {
        let mut a = args(PriorKind::Box);
        a.strength = Some(2.0);
        assert!(a.spec().is_err());
        let mut a = args(PriorKind::Gmrf);
        assert_eq!(
            a.spec().unwrap(),
            PriorSpec::Gmrf {
                strength: DEFAULT_STRENGTH
            }
        );
        a.strength = Some(-1.0);
        assert!(a.spec().is_err());
        let mut a = args(PriorKind::Gaussian);
        a.prior_std = Some(vec![0.0]);
        assert!(a.spec().is_err());
    }

    #[test]
    fn grid_gmrf_has_the_grids_edges_and_density() {
        let spec = PriorSpec::Gmrf { strength: 2.0 };
        let (lo, hi) = (vec![0.0; 6], vec![1.0; 6]);
        let st = PriorStorage::new(
            &spec,
            &lo,
            &hi,
            GraphSource::Grid {
                width: 3,
                height: 2,
            },
        )
        .unwrap();
        // A 3 x 2 grid: 2 x 2 horizontal and 3 vertical edges.
        assert_eq!(st.edges(), 7);
        let prior = st.prior().unwrap();
        let theta = [0.0, 1.0, 0.0, 0.0, 0.0, 0.0];
        // State 1 differs from its three neighbours by 1: -2 * 3.
        assert!((prior.log_density(&theta) + 6.0).abs() < 1e-6);
        assert!(
            PriorStorage::new(
                &spec,
                &lo[..5],
                &hi[..5],
                GraphSource::Grid {
                    width: 3,
                    height: 2
                }
            )
            .is_err()
        );
    }

    #[test]
    fn gaussian_defaults_to_the_box_centre_and_a_quarter_side() {
        let spec = PriorSpec::Gaussian {
            mean: vec![],
            std: vec![],
        };
        let st = PriorStorage::new(
            &spec,
            &[0.0, -2.0],
            &[1.0, 2.0],
            GraphSource::Grid {
                width: 1,
                height: 2,
            },
        )
        .unwrap();
        let prior = st.prior().unwrap();
        assert!(prior.log_density(&[0.5, 0.0]).abs() < 1e-7);
        // One deviation (0.25) off in the first parameter: -1/2.
        assert!((prior.log_density(&[0.75, 0.0]) + 0.5).abs() < 1e-6);
    }
}
