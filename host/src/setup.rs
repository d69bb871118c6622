//! What the commands and the experiments set up before they run: the checks of the shared
//! flags (`--eta`, `--tolerance`, counts, positive numbers, `--bounds`), the starting points
//! (the jittered box centre, the PolicyWalk grid, the local sampler's default radius), the
//! problem with the host's solve options, and a target MDP's `Q*`.

use active_irl_core::{
    BoxPrior, Mdp, Prior, Reward, RewardKind, RewardModel, SolveOptions, TabularLikelihood,
};
use rand_core::Rng;

use crate::errors::{CliError, Context, solve_error};
use crate::io::{MdpFile, RewardData};
use crate::optimal::Optimal;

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

/// A start `theta` of `num_params` parameters: the core's [`Prior::jittered_start`], the box
/// centre plus a seeded jitter of +-5% of each side.
pub fn jittered_start(prior: &impl Prior, num_params: usize, rng: &mut impl Rng) -> Vec<f32> {
    let mut theta = vec![0.0; num_params];
    prior.jittered_start(rng, &mut theta);
    theta
}

/// The local sampler's default radius: `0.1 * widest side * sqrt(P)`. A point uniform in a
/// ball of `P` dimensions lies near its sphere and moves each coordinate by about
/// `radius / sqrt(P)`, so this moves each parameter by about a tenth of the box side, whatever
/// the dimension (a radius of a tenth of the side would barely move 100 tabular rewards).
pub fn default_radius(lo: &[f32], hi: &[f32]) -> f32 {
    let widest = lo.iter().zip(hi).fold(0.0f32, |m, (l, h)| m.max(h - l));
    0.1 * widest * (lo.len().max(1) as f32).sqrt()
}

/// The grid point nearest to `theta` on the grid `lo_i + k delta` inside the box.
pub fn snap_to_grid(theta: &[f32], lo: &[f32], hi: &[f32], delta: f32) -> Vec<f32> {
    theta
        .iter()
        .zip(lo.iter().zip(hi))
        .map(|(&t, (&l, &h))| {
            let max_k = ((h - l) / delta).floor().max(0.0);
            let k = ((t.clamp(l, h) - l) / delta).round().clamp(0.0, max_k);
            let mut v = l + k * delta;
            // Rounding of `l + k delta` may overshoot `h` by an ulp.
            if v > h {
                v = (l + (k - 1.0).max(0.0) * delta).min(h);
            }
            v
        })
        .collect()
}

/// The tabular likelihood of `model` on `mdp` with the MDP solve's `options` and the host's
/// adjoint solve (tolerance `1e-6`, at most 100,000 sweeps).
pub fn host_problem<M: RewardModel>(
    mdp: Mdp<'_>,
    model: M,
    eta: f32,
    options: SolveOptions,
) -> Result<TabularLikelihood<'_, M>, CliError> {
    TabularLikelihood::new_checked(mdp, model, eta)
        .and_then(|p| {
            p.with_options(
                options,
                SolveOptions {
                    tolerance: 1e-6,
                    max_iterations: 100_000,
                },
            )
        })
        .context("problem")
}

/// The target's `Q*` (for the simulated expert and the policy error); `name` names the
/// target file in messages.
pub fn target_q(file: &MdpFile, target: &MdpFile, name: &str) -> Result<Vec<f32>, CliError> {
    target_optimal(file, target, name).map(|solved| solved.q)
}

/// The target's reward solved on the target's MDP (`V*`, `Q*`, the greedy policy), after the
/// checks of [`target_q`].
pub fn target_optimal(file: &MdpFile, target: &MdpFile, name: &str) -> Result<Optimal, CliError> {
    if target.num_states() != file.num_states() || target.num_actions() != file.num_actions() {
        return Err(CliError::input(format!(
            "{name}: {} states and {} actions, but the MDP has {} and {}",
            target.num_states(),
            target.num_actions(),
            file.num_states(),
            file.num_actions()
        )));
    }
    let mdp = target.mdp().context(name)?;
    let (kind, values) = match target.reward() {
        Some(RewardData::State(r)) => (RewardKind::State, r),
        Some(RewardData::StateAction(r)) => (RewardKind::StateAction, r),
        None => {
            return Err(CliError::input(format!(
                "{name}: reward: the target needs a reward"
            )));
        }
    };
    let reward = Reward::new_checked(&mdp, kind, values).context(name)?;
    Optimal::solve(&mdp, reward)
        .map_err(|e| solve_error(e, name, &format!("{name}: reward"), target.num_actions()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn snapping_lands_on_the_grid_inside_the_box() {
        let lo = [-1.0, 0.0, 0.0];
        let hi = [1.0, 0.3, 0.05];
        let got = snap_to_grid(&[0.0, 0.29, 0.04], &lo, &hi, 0.2);
        // 0.29 goes to the nearest grid point 0.2; a box narrower than delta has only its
        // lower corner.
        assert_eq!(got, vec![-1.0 + 5.0 * 0.2, 0.2, 0.0]);
        let got = snap_to_grid(&[5.0, -3.0, 0.0], &lo, &hi, 0.5);
        assert_eq!(got, vec![1.0, 0.0, 0.0]);
    }
}
