//! The `active` command: the whole active-learning loop (Algorithm 1 or 2) against a
//! simulated expert (`--target`) or a person at the terminal (`--expert human`).
//!
//! The answers go to the answer file `--out`, a journal: the CSV demonstration format
//! (`state,action` header, one answer a line) plus `retract` lines, each of which takes back
//! the answer before it (a person's `u`). Every line is written, flushed and synced before the
//! next question, and the file is locked (an exclusive advisory lock) for the whole session,
//! so a second session on it is refused. `--resume` replays the journal: the loop runs again
//! from the start with the same seed, and each question that the file already answers takes
//! that answer instead of asking, so the session continues exactly where it stopped (a saved
//! answer whose state differs from the replayed question is an error naming the line: the
//! settings changed). A last line without its newline (a crash mid-write) is completed when it
//! is a whole line and cut off, with a warning, when not, before anything is appended. Ctrl-C
//! says where the answers are and exits with code 1.
//!
//! The loop runs a [`crate::learner::Learner`]. The folder: `args` (the flags and their
//! conversion into the learner's settings), `answers` (the answer sources: the journal's
//! replay, the simulated expert), `human` (the prompt: the map, the keys), `journal` (the
//! answer file: locking, repair, appends, Ctrl-C), `session` (the loop and its records).

mod answers;
mod args;
mod human;
mod journal;
mod session;

use std::path::Path;

use active_irl_core::Pair;
use active_irl_core::active::BoltzmannExpert;
use active_irl_core::solve;
use rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

pub use answers::{AnswerSource, Question, Reply};
pub use args::{Args, ExpertKind, StrategyChoice};
pub use session::{ActiveOutcome, IterationRecord, outcome_json, run_loop};

use answers::{Recorder, Simulated};
use args::check_out;
use human::Human;
use journal::{handle_interrupts, open_log};

use crate::errors::{CliError, Context};
use crate::flags::check_eta_flag;
use crate::io::{self, MdpFile};
use crate::learner::{Learner, LearnerSettings};
use crate::memory::DEMO_CAPACITY;
use crate::metrics::TargetScore;
use crate::output;
use crate::rendering::{grid_picture, json_line, question_picture};

/// Runs `active` and returns what it prints on stdout.
pub fn run(args: &Args) -> Result<String, CliError> {
    let file = io::read_mdp(&args.mdp)?;
    let initial = initial_demo(args, &file)?;
    let mut target = match &args.target {
        Some(path) => {
            let t = io::read_mdp(path)?;
            Some(TargetScore::new(&file, t, &path.display().to_string())?)
        }
        None => None,
    };
    // Every flag is checked before the answer file is touched.
    let settings = args.settings()?;
    settings.resolve(args.model.num_params(&file)?, file.num_states())?;
    if let Some(e) = args.expert_eta {
        check_eta_flag("--expert-eta", e)?;
    }
    handle_interrupts();
    let (saved, log) = open_log(&args.out, args.resume, &file)?;
    let out_name = log.name.clone();
    let progress = indicatif::ProgressBar::new(args.iterations as u64);
    if args.expert.is_some() || args.json {
        progress.set_draw_target(indicatif::ProgressDrawTarget::hidden());
    }
    let print = |r: &IterationRecord| {
        progress.inc(1);
        if args.json {
            return Ok(());
        }
        let line = iteration_line(&file, r);
        progress.suspend(|| output::stdout(&line))
    };
    let session = Session {
        file: &file,
        settings,
        initial: &initial,
        iterations: args.iterations,
    };
    let (outcome, left_over) = match target.as_mut() {
        Some(t) => {
            let q = t.q().to_vec();
            let simulated = simulated_expert(args, &file, &q)?;
            let mut recorder = Recorder::new(saved, simulated, log);
            let outcome = session.run(&mut recorder, Some(t), print)?;
            (outcome, recorder.left_over())
        }
        None => {
            let stdin = std::io::stdin();
            let human = Human {
                mdp: &file,
                input: stdin.lock(),
                out: out_name.clone(),
            };
            let mut recorder = Recorder::new(saved, human, log);
            let outcome = session.run(&mut recorder, None, print)?;
            (outcome, recorder.left_over())
        }
    };
    progress.finish_and_clear();
    report(args, &file, &outcome, &out_name, left_over)
}

/// The initial demonstration (`--demo`), with `--out` checked and the loop's capacity for
/// it and the answers.
fn initial_demo(args: &Args, file: &MdpFile) -> Result<Vec<Pair>, CliError> {
    let initial = match &args.demo {
        Some(path) => io::read_demo(path, file)?,
        None => Vec::new(),
    };
    check_out(&args.out)?;
    if initial.len() > DEMO_CAPACITY {
        return Err(CliError::input(format!(
            "--demo {}: {} pairs, more than the {DEMO_CAPACITY} the loop holds; give a shorter \
             demonstration",
            args.demo.as_deref().unwrap_or(Path::new("")).display(),
            initial.len()
        )));
    }
    let asked = args.iterations as usize * args.queries_per_iter;
    if initial.len() + asked > DEMO_CAPACITY {
        return Err(CliError::input(format!(
            "--iterations x --queries-per-iter: {} x {} = {asked} answers, with the {} pairs of \
             the initial demonstration more than the {DEMO_CAPACITY} the loop holds; ask at most \
             {} questions",
            args.iterations,
            args.queries_per_iter,
            initial.len(),
            DEMO_CAPACITY - initial.len()
        )));
    }
    Ok(initial)
}

/// The simulated expert of `--target` (of its `Q*`, `q`): its greedy policy, or Boltzmann draws with
/// `--expert-eta` (seeded from `--seed`).
fn simulated_expert<'t>(
    args: &Args,
    file: &MdpFile,
    q: &'t [f32],
) -> Result<Simulated<'t>, CliError> {
    let a = file.num_actions();
    Ok(match args.expert_eta {
        Some(eta) => {
            let rng = Xoshiro256PlusPlus::seed_from_u64(args.seed ^ 0x9e37_79b9_7f4a_7c15);
            Simulated::Boltzmann(
                BoltzmannExpert::new_checked(q, a, eta, rng).context("--expert-eta")?,
            )
        }
        None => {
            let mut policy = vec![0; file.num_states()];
            solve::greedy_policy(q, a, &mut policy).context("target")?;
            Simulated::Greedy(policy)
        }
    })
}

/// What a session's learner is built from.
struct Session<'s> {
    file: &'s MdpFile,
    settings: LearnerSettings,
    initial: &'s [Pair],
    iterations: u32,
}

impl Session<'_> {
    /// Builds the learner and runs the loop with it.
    fn run(
        &self,
        source: &mut impl AnswerSource,
        target: Option<&mut TargetScore>,
        on_iteration: impl FnMut(&IterationRecord) -> Result<(), CliError>,
    ) -> Result<ActiveOutcome, CliError> {
        let mut learner = Learner::builder(self.file.clone())
            .demo(self.initial)
            .settings(self.settings.clone())
            .build()?;
        run_loop(&mut learner, self.iterations, source, target, on_iteration)
    }
}

/// The line printed after each iteration.
fn iteration_line(file: &MdpFile, r: &IterationRecord) -> String {
    let names = r
        .queries
        .iter()
        .map(|&x| file.state_label(x as usize))
        .collect::<Vec<_>>()
        .join(", ");
    let mut error = r
        .policy_error
        .map(|e| format!(", policy error {e:.3}"))
        .unwrap_or_default();
    if let Some(evd) = r.evd {
        error.push_str(&format!(", EVD {evd:.4}"));
    }
    format!(
        "iteration {}: queried {names} (estimate on {} pairs, {} solves{error})\n",
        r.iteration, r.demo_size, r.solves
    )
}

/// The warnings and the person's summary on stderr, and what `active` prints on stdout.
fn report(
    args: &Args,
    file: &MdpFile,
    outcome: &ActiveOutcome,
    out_name: &str,
    left_over: Option<(usize, usize)>,
) -> Result<String, CliError> {
    if let Some((count, line)) = left_over {
        let _ = output::stderr(&format!(
            "warning: {out_name}: the session ended before the saved lines from line {line} on \
             ({count} answers): they stay in the file, not learned; resume with more \
             --iterations to use them\n"
        ));
    }
    // The final map once: on stdout with the result, or, when stdout has none (JSON, or an
    // MDP without a grid), on stderr with the person's summary.
    let map_on_stdout = !args.json && file.grid().is_some();
    if args.expert.is_some() {
        let mut end = format!(
            "\nthe learner's final policy, learned from all {} pairs of the demonstration",
            outcome.demo_size
        );
        if map_on_stdout {
            end.push_str(" (below)\n");
        } else {
            end.push_str(":\n");
            end.push_str(&question_picture(
                file,
                &outcome.policy,
                &outcome.demonstration,
                None,
            ));
        }
        end.push_str(&format!("your answers are in {out_name}\n"));
        let _ = output::stderr(&end);
    }
    if args.json {
        return Ok(json_line(&outcome_json(outcome)));
    }
    let count = outcome.iterations.len();
    let mut lines = format!(
        "{count} {}, {} pairs in the demonstration (the final estimate learned from all of \
         them), {} MDP solves\n",
        if count == 1 {
            "iteration"
        } else {
            "iterations"
        },
        outcome.demo_size,
        outcome.solves
    );
    lines.push_str(&outcome.left_out.line());
    if let Some(e) = outcome.policy_error {
        lines.push_str(&format!("final policy error {e:.4}\n"));
    }
    if let Some(evd) = outcome.evd {
        lines.push_str(&format!(
            "final expected value difference {evd:.6} (V* - V of the learner's policy under the target's reward, mean over the states)\n"
        ));
    }
    if let Some(grid) = file.grid().filter(|_| map_on_stdout) {
        lines.push_str(&grid_picture(file, grid, &outcome.policy, &[]));
    }
    Ok(lines)
}
