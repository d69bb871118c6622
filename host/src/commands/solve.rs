//! `solve`: the optimal values, `Q*` and the greedy policy of an MDP for its own reward or
//! for `features . theta`.

use std::path::PathBuf;
use std::time::Instant;

use serde_json::json;

use crate::errors::CliError;
use crate::evaluation::{RewardSource, solve_on_threads};
use crate::flags::{check_tolerance, threads_flag};
use crate::io::{self, MdpFile};
use crate::rendering::{grid_picture, json_line, rows, value_policy_table};

/// Flags of `solve`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The MDP file (`active-irl/mdp-v1`).
    pub mdp: PathBuf,
    /// Reward parameters for the MDP's features: `r = features . theta`.
    #[arg(value_parser = crate::flags::f32_flag, long, value_delimiter = ',', allow_hyphen_values = true)]
    pub theta: Option<Vec<f32>>,
    /// Value-iteration tolerance `eps` (distance to V* in the max norm, times two).
    #[arg(value_parser = crate::flags::f32_flag, long, default_value_t = 1e-5)]
    pub tolerance: f32,
    /// The threads of the solve, at least 1 (default: the number of cores). They sweep blocks
    /// of consecutive states; an MDP uses one thread for each 100,000 transition nonzeros at
    /// most, so a small one is solved on one thread. The values differ from one thread's
    /// within the tolerance, and are the same for every count from 2 to 16. The other commands
    /// solve on one thread.
    #[arg(long, allow_hyphen_values = true)]
    pub threads: Option<i64>,
    /// The input-size limit.
    #[command(flatten)]
    pub input: crate::flags::InputLimit,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
    /// Time the solve: RUNS cold solves after the file is read, and report the median
    /// (`solve_seconds` in the JSON, a line of text otherwise). For benchmarks against other
    /// solvers (`scripts/bench-peers`).
    #[arg(long, value_name = "RUNS", value_parser = clap::value_parser!(u32).range(1..=100_000))]
    pub time: Option<u32>,
}

/// Runs `solve` and returns what it prints on stdout.
pub fn run(args: &Args) -> Result<String, CliError> {
    let file = io::read_mdp(&args.mdp)?;
    run_on(&file, args)
}

/// Runs `solve` on `file` (read from `args.mdp`) and returns what it prints on stdout.
pub fn run_on(file: &MdpFile, args: &Args) -> Result<String, CliError> {
    let options = check_tolerance(args.tolerance)?;
    let threads = threads_flag(args.threads)?;
    let source = RewardSource::new(file, &args.mdp.display().to_string(), args.theta.as_deref())?;
    let solve = || solve_on_threads(file, &source, options, threads);
    let ((s, threads), seconds) = match args.time {
        None => (solve()?, None),
        Some(runs) => {
            let mut times = Vec::with_capacity(runs as usize);
            let mut last = None;
            for _ in 0..runs {
                let start = Instant::now();
                let solved = solve()?;
                times.push(start.elapsed().as_secs_f64());
                last = Some(solved);
            }
            let Some(solved) = last else {
                return Err(CliError::input("--time needs at least one run"));
            };
            (solved, Some(median(&mut times)))
        }
    };
    let a = file.num_actions();
    if args.json {
        let mut object = json!({
            "values": s.values,
            "q": rows(&s.q, a),
            "policy": s.policy,
            "iterations": s.iterations,
            "status": s.status,
            "error_bound": s.error_bound,
            "threads": threads,
        });
        if let (Some(seconds), Some(map)) = (seconds, object.as_object_mut()) {
            map.insert("solve_seconds".into(), json!(seconds));
        }
        return Ok(json_line(&object));
    }
    let mut out = format!(
        "solved in {} sweeps on {threads} thread{} ({}, |V - V*| <= {:.3e})\n",
        s.iterations,
        if threads == 1 { "" } else { "s" },
        s.status,
        s.error_bound
    );
    if let (Some(seconds), Some(runs)) = (seconds, args.time) {
        out.push_str(&format!(
            "median solve time {:.3} ms over {runs} runs (the file already read)\n",
            seconds * 1e3
        ));
    }
    if let Some(grid) = file.grid() {
        out.push_str(&grid_picture(file, grid, &s.policy, &s.values));
    }
    out.push_str(&value_policy_table(
        file,
        "state        V*  policy\n",
        &s.values,
        &s.policy,
    ));
    Ok(out)
}

/// The median of `times` (sorted in place; not empty).
fn median(times: &mut [f64]) -> f64 {
    times.sort_by(f64::total_cmp);
    let n = times.len();
    match n {
        0 => 0.0,
        _ if n % 2 == 1 => times[n / 2],
        _ => 0.5 * (times[n / 2 - 1] + times[n / 2]),
    }
}
