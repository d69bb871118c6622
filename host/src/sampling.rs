//! The local sampler's proposal (Algorithm 2) on the command line: `--proposal
//! ball|gaussian|truncated-gaussian` ([`ProposalChoice`], [`ProposalArgs`]) and its spread,
//! with the defaults.
//!
//! The spread is given per coordinate ([`local_options`]): a Gaussian's standard deviation
//! per coordinate is the spread itself; a point uniform in a ball of `P` dimensions lies near
//! its sphere and moves each coordinate by about `radius / sqrt(P)`, so the ball's radius is
//! `spread * sqrt(P)`. Measured on smooth 10 x 10 targets (`docs/RESULTS.md`, "Beyond the
//! paper"), the spread decides whether an active criterion helps.

use active_irl_core::sampler::{LocalOptions, LocalProposal, OffBox};
use clap::ValueEnum;
use serde::{Deserialize, Serialize};

use crate::errors::CliError;

/// The proposal of the local sampler.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ProposalChoice {
    /// Uniform in a ball around the MAP, off-box points clamped into the box.
    Ball,
    /// Gaussian around the MAP, off-box points clamped into the box.
    Gaussian,
    /// Gaussian around the MAP truncated to the box (each coordinate redrawn until inside).
    TruncatedGaussian,
}

impl ProposalChoice {
    /// `ball`, `gaussian` or `truncated-gaussian`.
    pub fn as_str(self) -> &'static str {
        match self {
            ProposalChoice::Ball => "ball",
            ProposalChoice::Gaussian => "gaussian",
            ProposalChoice::TruncatedGaussian => "truncated-gaussian",
        }
    }

    /// The core's proposal.
    pub fn core(self) -> LocalProposal {
        match self {
            ProposalChoice::Ball => LocalProposal::UniformBall,
            ProposalChoice::Gaussian => LocalProposal::Gaussian,
            ProposalChoice::TruncatedGaussian => LocalProposal::TruncatedGaussian,
        }
    }
}

/// The proposal flag of the commands that sample (`posterior`, `query`, `active`).
#[derive(clap::Args, Debug, Clone)]
pub struct ProposalArgs {
    /// The local sampler's proposal (`--algorithm 2`): `ball` (uniform in
    /// a ball of `--radius`), `gaussian` (standard deviation `--radius` per coordinate) or
    /// `truncated-gaussian` (the same, truncated to the box); off-box points of the first two
    /// are clamped into the box.
    #[arg(long, value_enum, default_value_t = ProposalChoice::Ball)]
    pub proposal: ProposalChoice,
}

impl Default for ProposalArgs {
    fn default() -> Self {
        ProposalArgs {
            proposal: ProposalChoice::Ball,
        }
    }
}

/// The default spread per coordinate of the commands, as a fraction of the widest box side
/// (the ball's default radius, `0.1 * side * sqrt(P)`, moves each coordinate by about this).
pub const COMMAND_SPREAD: f32 = 0.1;

/// The core's `radius` of `proposal` for a spread `spread` per coordinate in `P`
/// dimensions: `spread * sqrt(P)` for the ball, `spread` for the Gaussians.
pub fn radius_of(proposal: ProposalChoice, spread: f32, num_params: usize) -> f32 {
    match proposal {
        ProposalChoice::Ball => spread * (num_params.max(1) as f32).sqrt(),
        ProposalChoice::Gaussian | ProposalChoice::TruncatedGaussian => spread,
    }
}

/// The local sampler's options: `proposal` with the core's `radius` (the ball's radius or the
/// Gaussian's standard deviation); without one, a spread of [`COMMAND_SPREAD`] of the widest
/// side of the box `lo..hi` per coordinate.
pub fn local_options(
    proposal: ProposalChoice,
    radius: Option<f32>,
    lo: &[f32],
    hi: &[f32],
) -> Result<LocalOptions, CliError> {
    let radius = match radius {
        Some(r) => r,
        None => {
            let widest = lo.iter().zip(hi).fold(0.0f32, |m, (l, h)| m.max(h - l));
            radius_of(proposal, COMMAND_SPREAD * widest, lo.len())
        }
    };
    if !(radius.is_finite() && radius > 0.0) {
        return Err(CliError::input(format!(
            "--radius: {radius} is not a positive number (the default of a flat box is 0; give --radius)"
        )));
    }
    Ok(LocalOptions {
        radius,
        proposal: proposal.core(),
        off_box: OffBox::Clamp,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_balls_default_is_the_old_default_radius() {
        let (lo, hi) = (vec![0.0; 100], vec![1.0; 100]);
        let o = local_options(ProposalChoice::Ball, None, &lo, &hi).unwrap();
        assert!((o.radius - crate::starting_points::default_radius(&lo, &hi)).abs() < 1e-6);
        let o = local_options(ProposalChoice::TruncatedGaussian, None, &lo, &hi).unwrap();
        assert!((o.radius - 0.1).abs() < 1e-7);
        assert!(local_options(ProposalChoice::Gaussian, Some(0.0), &lo, &hi).is_err());
    }
}
