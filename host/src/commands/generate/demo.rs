//! `gen demo`: a demonstration of the target's expert (greedy on the target's `Q*`, or
//! Boltzmann with `--expert-eta`), at states drawn uniformly or from a list, or along
//! trajectories through the MDP's transitions; written as CSV or JSON.

use active_irl_core::StateId;
use std::path::{Path, PathBuf};

use active_irl_core::Pair;
use active_irl_core::active::{BoltzmannExpert, Expert};
use active_irl_core::query::next_state;
use active_irl_core::random::below;
use clap::ValueEnum;
use rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

use crate::errors::{CliError, Context};
use crate::flags::{check_eta_flag, count_flag};
use crate::io::{self, DEMO_CSV_HEADER, MdpFile, StateLookup};
use crate::output;
use crate::rendering::json_line;
use crate::solving::target_optimal;

/// The most pairs `gen demo` writes (`--pairs`, or `--trajectories` x `--horizon`).
pub const MAX_DEMO_PAIRS: i64 = 1_000_000;

/// Flags of `gen demo`.
#[derive(clap::Args, Debug)]
pub struct DemoArgs {
    /// The MDP file with the reward the expert follows (its `reward` field).
    pub target: PathBuf,
    /// Write this many pairs, each at a state drawn uniformly (or from `--states`).
    #[arg(long, allow_hyphen_values = true, required_unless_present = "trajectories",
          conflicts_with_all = ["trajectories", "horizon", "start"])]
    pub pairs: Option<i64>,
    /// The states `--pairs` draws from, uniformly: indices or names, comma separated (a
    /// name in parentheses may hold commas: `(0,0),(4,4)`); repeat a state to weight it.
    #[arg(long, requires = "pairs")]
    pub states: Option<String>,
    /// Write this many trajectories, each rolled out through the MDP's transitions.
    #[arg(long, allow_hyphen_values = true, requires = "horizon")]
    pub trajectories: Option<i64>,
    /// The pairs of each trajectory.
    #[arg(long, allow_hyphen_values = true, requires = "trajectories")]
    pub horizon: Option<i64>,
    /// The state every trajectory starts in (an index or a name; drawn uniformly for each
    /// trajectory when absent).
    #[arg(long, requires = "trajectories")]
    pub start: Option<String>,
    /// The expert draws each action from its Boltzmann policy with this `eta` (greedy when
    /// absent: an optimal action, ties to the lowest).
    #[arg(long, value_parser = crate::flags::f32_flag, allow_hyphen_values = true)]
    pub expert_eta: Option<f32>,
    /// Seed of the states, the next states and the expert's draws.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Write the demonstration to this file (CSV or JSON by its extension, `.csv` or
    /// `.json`), whole or not at all; stdout when absent.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// The output format (by default that of `--out`'s extension, else CSV).
    #[arg(long, value_enum)]
    pub format: Option<DemoFormat>,
    /// The input-size limit.
    #[command(flatten)]
    pub input: crate::flags::InputLimit,
}

/// The formats of a written demonstration.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum DemoFormat {
    /// A `state,action` header, then one pair a line.
    Csv,
    /// One `active-irl/demo-v1` object.
    Json,
}

/// Where the states of the pairs come from.
enum Draws {
    /// `count` pairs at states drawn uniformly from `states` (every state when empty).
    States { count: usize, states: Vec<StateId> },
    /// `count` trajectories of `horizon` pairs from `start` (drawn uniformly when absent).
    Trajectories {
        count: usize,
        horizon: usize,
        start: Option<StateId>,
    },
}

/// The expert's answers: the greedy policy or Boltzmann draws.
enum DemoExpert<'q> {
    Greedy(Vec<u8>),
    Boltzmann(BoltzmannExpert<'q, Xoshiro256PlusPlus>),
}

impl DemoExpert<'_> {
    fn answer(&mut self, state: StateId) -> Result<u8, CliError> {
        match self {
            DemoExpert::Greedy(policy) => policy
                .get(state as usize)
                .copied()
                .ok_or_else(|| CliError::failure(format!("state {state} has no action"))),
            DemoExpert::Boltzmann(expert) => expert.answer(state).context("--expert-eta"),
        }
    }
}

/// Runs `gen demo`: the demonstration on stdout, or nothing there when `--out` is given.
pub fn run(args: &DemoArgs) -> Result<String, CliError> {
    let name = args.target.display().to_string();
    let file = io::read_mdp(&args.target)?;
    let draws = draws(args, &file)?;
    let format = output_format(args)?;
    if let Some(e) = args.expert_eta {
        check_eta_flag("--expert-eta", e)?;
    }
    let solved = target_optimal(&file, &file, &name)?;
    let mut expert = match args.expert_eta {
        Some(eta) => {
            let rng = Xoshiro256PlusPlus::seed_from_u64(args.seed ^ 0x9e37_79b9_7f4a_7c15);
            DemoExpert::Boltzmann(
                BoltzmannExpert::new_checked(&solved.q, file.num_actions(), eta, rng)
                    .context("--expert-eta")?,
            )
        }
        None => DemoExpert::Greedy(solved.policy.clone()),
    };
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(args.seed);
    let pairs = demonstrate(&file, &draws, &mut expert, &mut rng)?;
    let text = match format {
        DemoFormat::Csv => {
            let mut text = String::from(DEMO_CSV_HEADER);
            for &pair in &pairs {
                text.push_str(&io::demo_csv_line(pair, &file));
            }
            text
        }
        DemoFormat::Json => json_line(&io::demo_to_json_value(&pairs, &file)),
    };
    match &args.out {
        Some(path) => {
            output::write_atomic(path, text.as_bytes())?;
            Ok(String::new())
        }
        None => Ok(text),
    }
}

/// The pairs: each state drawn (or stepped to), then the expert's action there.
fn demonstrate(
    file: &MdpFile,
    draws: &Draws,
    expert: &mut DemoExpert<'_>,
    rng: &mut Xoshiro256PlusPlus,
) -> Result<Vec<Pair>, CliError> {
    let num_states = file.num_states() as u32;
    let mut pairs = Vec::new();
    match draws {
        Draws::States { count, states } => {
            pairs.reserve(*count);
            for _ in 0..*count {
                let state = if states.is_empty() {
                    below(rng, num_states) as StateId
                } else {
                    states[below(rng, states.len() as u32) as usize]
                };
                let action = expert.answer(state)?;
                pairs.push(Pair { state, action });
            }
        }
        Draws::Trajectories {
            count,
            horizon,
            start,
        } => {
            pairs.reserve(count * horizon);
            let mdp = file.mdp().context("the MDP")?;
            for _ in 0..*count {
                let mut state = start.unwrap_or_else(|| below(rng, num_states) as StateId);
                for step in 0..*horizon {
                    let action = expert.answer(state)?;
                    pairs.push(Pair { state, action });
                    if step + 1 < *horizon {
                        state = next_state(mdp.transitions(), state as usize, action as usize, rng)
                            .unwrap_or(state);
                    }
                }
            }
        }
    }
    Ok(pairs)
}

/// The checked `--pairs`/`--states` or `--trajectories`/`--horizon`/`--start`.
fn draws(args: &DemoArgs, file: &MdpFile) -> Result<Draws, CliError> {
    let lookup = StateLookup::new(file);
    if let Some(pairs) = args.pairs {
        let count = count_flag("--pairs", pairs, 1, MAX_DEMO_PAIRS)? as usize;
        let states = match &args.states {
            Some(list) => state_list(list, &lookup)?,
            None => Vec::new(),
        };
        return Ok(Draws::States { count, states });
    }
    let (Some(trajectories), Some(horizon)) = (args.trajectories, args.horizon) else {
        return Err(CliError::input(
            "gen demo: give --pairs N, or --trajectories K --horizon H",
        ));
    };
    let count = count_flag("--trajectories", trajectories, 1, MAX_DEMO_PAIRS)? as usize;
    let horizon = count_flag("--horizon", horizon, 1, MAX_DEMO_PAIRS)? as usize;
    if (count * horizon) as i64 > MAX_DEMO_PAIRS {
        return Err(CliError::input(format!(
            "--trajectories x --horizon: {count} x {horizon} = {} pairs, more than the \
             {MAX_DEMO_PAIRS} gen demo writes",
            count * horizon
        )));
    }
    let start = match &args.start {
        Some(text) => Some(
            lookup
                .find(text.trim())
                .map_err(|m| CliError::input(format!("--start: {m}")))?,
        ),
        None => None,
    };
    Ok(Draws::Trajectories {
        count,
        horizon,
        start,
    })
}

/// `--states`: the states of a comma-separated list, each by index or by name.
fn state_list(list: &str, lookup: &StateLookup<'_>) -> Result<Vec<StateId>, CliError> {
    let items = split_list(list);
    if items.iter().all(|t| t.is_empty()) {
        return Err(CliError::input(
            "--states: no state; give indices or names, comma separated",
        ));
    }
    items
        .iter()
        .enumerate()
        .map(|(i, text)| {
            lookup
                .find(text)
                .map_err(|m| CliError::input(format!("--states: item {}: {m}", i + 1)))
        })
        .collect()
}

/// `list` split at its commas outside parentheses, each item trimmed.
fn split_list(list: &str) -> Vec<&str> {
    let mut items = Vec::new();
    let (mut depth, mut begin) = (0usize, 0usize);
    for (i, c) in list.char_indices() {
        match c {
            '(' => depth += 1,
            ')' => depth = depth.saturating_sub(1),
            ',' if depth == 0 => {
                items.push(list[begin..i].trim());
                begin = i + 1;
            }
            _ => {}
        }
    }
    items.push(list[begin..].trim());
    items
}

/// `--format`, else `--out`'s extension, else CSV.
fn output_format(args: &DemoArgs) -> Result<DemoFormat, CliError> {
    if let Some(format) = args.format {
        return Ok(format);
    }
    let Some(path) = &args.out else {
        return Ok(DemoFormat::Csv);
    };
    match extension(path).as_deref() {
        Some("csv") => Ok(DemoFormat::Csv),
        Some("json") => Ok(DemoFormat::Json),
        _ => Err(CliError::input(format!(
            "--out {}: give a name ending in .csv or .json, or --format csv|json",
            path.display()
        ))),
    }
}

/// The extension of `path`, in lower case.
fn extension(path: &Path) -> Option<String> {
    path.extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
}

#[cfg(test)]
mod tests {
    use super::split_list;

    #[test]
    fn a_list_splits_at_commas_outside_parentheses() {
        assert_eq!(split_list("3, (0,0) ,7"), vec!["3", "(0,0)", "7"]);
        assert_eq!(split_list("(1,2),(3,4)"), vec!["(1,2)", "(3,4)"]);
        assert_eq!(split_list(""), vec![""]);
    }
}
