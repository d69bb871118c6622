//! Text and JSON output of the commands: grid pictures (greedy actions, entropy digits), the
//! per-state tables, the posterior summary lines and the JSON helpers (row-major matrices as
//! nested arrays, one JSON object per line).

use active_irl_core::{Pair, RewardKind};
use serde_json::{Value, json};

use crate::estimation::PosteriorResult;
use crate::io::{Grid, MdpFile};

/// `v` (row-major, rows of `width`) as a list of rows.
pub fn rows(v: &[f32], width: usize) -> Vec<Vec<f32>> {
    v.chunks(width.max(1)).map(<[f32]>::to_vec).collect()
}

/// One JSON object as a line of output.
pub fn json_line(v: &Value) -> String {
    format!("{v}\n")
}

/// How a map shows action `a`: an arrow for the grid's `N`, `S`, `E`, `W`, else its name.
fn glyph(file: &MdpFile, a: u8) -> String {
    let name = file.action_name(a as usize);
    match name.as_str() {
        "N" => "^".into(),
        "S" => "v".into(),
        "E" => ">".into(),
        "W" => "<".into(),
        _ => name,
    }
}

/// A map of the grid, north up, with the greedy action of each cell.
pub fn grid_picture(file: &MdpFile, grid: Grid, policy: &[u8], values: &[f32]) -> String {
    let _ = values;
    let mut out = String::new();
    for y in (0..grid.height).rev() {
        for x in 0..grid.width {
            let glyph = policy
                .get(x + y * grid.width)
                .map(|&a| glyph(file, a))
                .unwrap_or_default();
            out.push_str(&format!("{glyph:>2}"));
        }
        out.push('\n');
    }
    out
}

/// The most states a map of an MDP without a grid shows (as one row).
const MAX_ROW_STATES: usize = 40;

/// What a person answering questions sees: the learner's current greedy `policy` on the map
/// (the grid, north up, or one row of the states when the MDP has no grid and at most 40
/// states), the `answered` states marked `(a)` with their (last) answer, the `asked` state
/// marked `[@]`, and a one-line legend. Empty for a large MDP without a grid.
pub fn question_picture(
    file: &MdpFile,
    policy: &[u8],
    answered: &[Pair],
    asked: Option<usize>,
) -> String {
    let n = file.num_states();
    let grid = match file.grid() {
        Some(g) => g,
        None if n <= MAX_ROW_STATES => Grid {
            width: n,
            height: 1,
        },
        None => return String::new(),
    };
    let mut answer: Vec<Option<u8>> = vec![None; n];
    for p in answered {
        if let Some(slot) = answer.get_mut(p.state as usize) {
            *slot = Some(p.action);
        }
    }
    let mut out = String::new();
    for y in (0..grid.height).rev() {
        out.push(' ');
        for x in 0..grid.width {
            let s = x + y * grid.width;
            let cell = if Some(s) == asked {
                "[@]".to_string()
            } else if let Some(a) = answer.get(s).copied().flatten() {
                format!("({})", glyph(file, a))
            } else {
                let g = policy.get(s).map(|&a| glyph(file, a)).unwrap_or_default();
                format!(" {g} ")
            };
            out.push_str(&cell);
        }
        out.push('\n');
    }
    let layout = if file.grid().is_some() {
        "north up"
    } else {
        "states left to right"
    };
    let glyphs: Vec<String> = (0..file.num_actions())
        .map(|a| glyph(file, a as u8))
        .collect();
    out.push_str(&format!(
        " {layout}; {}: the learner's current choice, (x): answered x, {}\n",
        glyphs.join(" "),
        if asked.is_some() {
            "[@]: this question"
        } else {
            "the final policy"
        }
    ));
    out
}

/// A map of the grid, north up, with `Hbar` of each cell as a digit `0-9` (scaled by the
/// largest `Hbar`; all `0` when every entropy is 0).
pub fn entropy_picture(grid: Grid, entropy: &[f32]) -> String {
    let max = entropy.iter().fold(0.0f32, |m, &h| m.max(h));
    let mut out = String::new();
    for y in (0..grid.height).rev() {
        for x in 0..grid.width {
            let h = entropy.get(x + y * grid.width).copied().unwrap_or(0.0);
            let digit = if max > 0.0 {
                ((h / max) * 9.0).round().clamp(0.0, 9.0) as u32
            } else {
                0
            };
            out.push_str(&format!("{digit:>2}"));
        }
        out.push('\n');
    }
    out
}

/// A table of one number and the action of `policy` per state, under `header` (whose
/// columns the rows line up with: the state name in 8, the number in 9 with 4 decimals).
pub fn value_policy_table(file: &MdpFile, header: &str, values: &[f32], policy: &[u8]) -> String {
    let mut out = String::from(header);
    for (x, (&v, &pi)) in values.iter().zip(policy).enumerate() {
        out.push_str(&format!(
            "{:<8} {v:>9.4}  {}\n",
            file.state_name(x),
            file.action_name(pi as usize)
        ));
    }
    out
}

/// The first lines of `posterior` and `query`: the method, the samples, the solves, the
/// acceptance (MCMC) and the MAP `theta` (local, when short).
pub fn posterior_header(result: &PosteriorResult) -> String {
    let mut out = format!(
        "posterior by {}: {} samples, {} MDP solves",
        result.method.as_str(),
        result.samples,
        result.solves
    );
    if let Some(acc) = result.acceptance {
        out.push_str(&format!(", acceptance {acc:.3}"));
    }
    out.push('\n');
    if let Some(theta) = result.map_theta.as_ref().filter(|t| t.len() <= 8) {
        out.push_str(&format!("MAP theta {theta:?}\n"));
    }
    out
}

/// The entropy picture (on a grid) and the table of `Hbar` and the mean policy per state.
pub fn posterior_table(file: &MdpFile, result: &PosteriorResult) -> String {
    let a = result.num_actions;
    let mut out = String::new();
    if let Some(grid) = file.grid() {
        out.push_str("entropy (0-9 of the largest):\n");
        out.push_str(&entropy_picture(grid, &result.entropy));
    }
    out.push_str("state        Hbar  mean policy\n");
    for (x, h) in result.entropy.iter().enumerate() {
        let probs: Vec<String> = result.mean_policy[x * a..(x + 1) * a]
            .iter()
            .enumerate()
            .map(|(b, p)| format!("{} {p:.3}", file.action_name(b)))
            .collect();
        out.push_str(&format!(
            "{:<8} {h:>8.4}  {}\n",
            file.state_name(x),
            probs.join("  ")
        ));
    }
    out
}

/// The posterior mean reward as JSON: a list (state reward) or a list of rows (state-action).
pub fn mean_reward_json(result: &PosteriorResult) -> Value {
    match result.reward_kind {
        RewardKind::State => json!(result.mean_reward),
        RewardKind::StateAction => json!(rows(&result.mean_reward, result.num_actions)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_entropy_picture_is_north_up_and_scaled_to_the_largest() {
        let grid = Grid {
            width: 3,
            height: 2,
        };
        let pic = entropy_picture(grid, &[0.0, 0.5, 1.0, 0.25, 0.0, 0.0]);
        assert_eq!(pic, " 2 0 0\n 0 5 9\n");
        assert_eq!(entropy_picture(grid, &[0.0; 6]), " 0 0 0\n 0 0 0\n");
    }
}
