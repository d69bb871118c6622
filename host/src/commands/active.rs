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

use std::fs::{File, OpenOptions};
use std::io::{BufRead, Write};
use std::path::{Path, PathBuf};
use std::sync::{Mutex, MutexGuard, Once, PoisonError};

use active_irl_core::active::{ActiveLearner, BoltzmannExpert, DemoStore, Expert};
use active_irl_core::posterior::Inference;
use active_irl_core::sampler::{WalkOptions, WalkStep};
use active_irl_core::{BoxPrior, MapOptions, Pair, RewardModel, TabularLikelihood, solve};
use clap::ValueEnum;
use fs4::{FileExt, TryLockError};
use rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;
use serde_json::{Value, json};

use crate::criteria::{CriterionArgs, CriterionChoice, CriterionScratch, check_alpha};
use crate::errors::{CliError, Context, EXIT_FAILURE};
use crate::flags::{check_eta, check_eta_flag, parse_bounds, positive};
use crate::io::{self, JournalEntry, MdpFile};
use crate::memory::{DEMO_CAPACITY, LearnerMemory};
use crate::metrics::TargetScore;
use crate::model::{ModelChoice, ModelInputs};
use crate::output;
use crate::priors::{PriorArgs, PriorSpec, PriorStorage};
use crate::rendering::{grid_picture, json_line, question_picture};
use crate::sampling::{ProposalArgs, local_options};
use crate::starting_points::{jittered_start, snap_to_grid};

/// Who answers the queries.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum ExpertKind {
    /// A person at the terminal.
    Human,
}

/// The query strategies: the criteria of [`crate::criteria`].
pub type StrategyChoice = CriterionChoice;

/// Flags of `active`.
#[derive(clap::Args, Debug, Clone)]
#[command(group(clap::ArgGroup::new("who").required(true).args(["target", "expert"])))]
pub struct Args {
    /// The MDP file.
    pub mdp: PathBuf,
    /// The initial demonstration (JSON or CSV); none when absent.
    #[arg(long)]
    pub demo: Option<PathBuf>,
    /// 1: PolicyWalk MCMC; 2: MAP by gradient ascent plus the local sampler.
    #[arg(long, value_parser = clap::value_parser!(u8).range(1..=2))]
    pub algorithm: u8,
    /// Iterations of the loop.
    #[arg(long, default_value_t = 5)]
    pub iterations: u32,
    /// Queries per iteration (distinct states).
    #[arg(long, default_value_t = 1)]
    pub queries_per_iter: usize,
    /// Seed of every random choice of the learner.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Simulate the expert with this MDP file's reward (same states and actions).
    #[arg(long)]
    pub target: Option<PathBuf>,
    /// Ask a person instead.
    #[arg(long, value_enum)]
    pub expert: Option<ExpertKind>,
    /// The simulated expert draws from its Boltzmann policy with this `eta` (greedy when
    /// absent).
    #[arg(value_parser = crate::flags::f32_flag, long, allow_hyphen_values = true)]
    pub expert_eta: Option<f32>,
    /// Where the answers go (CSV), appended one by one.
    #[arg(long)]
    pub out: PathBuf,
    /// Continue the session saved in `--out`.
    #[arg(long)]
    pub resume: bool,
    /// The learner's confidence in the expert.
    #[arg(value_parser = crate::flags::f32_flag, long, default_value_t = 5.0, allow_hyphen_values = true)]
    pub eta: f32,
    /// The box prior: `LO,HI`, or one pair per parameter.
    #[arg(
        value_parser = crate::flags::f32_flag,
        long,
        value_delimiter = ',',
        allow_hyphen_values = true,
        default_value = "0,1"
    )]
    pub bounds: Vec<f32>,
    /// The reward model.
    #[arg(long, value_enum, default_value_t = ModelChoice::Tabular)]
    pub model: ModelChoice,
    /// The prior.
    #[command(flatten)]
    pub prior: PriorArgs,
    /// The query criterion.
    #[arg(long, value_enum, default_value_t = StrategyChoice::Entropy)]
    pub strategy: StrategyChoice,
    /// The criterion's parameters.
    #[command(flatten)]
    pub criterion: CriterionArgs,
    /// Posterior samples `N` per iteration.
    #[arg(long, default_value_t = 100)]
    pub samples: u32,
    /// PolicyWalk's grid step (default: a twentieth of the first box side).
    #[arg(value_parser = crate::flags::f32_flag, long, allow_hyphen_values = true)]
    pub delta: Option<f32>,
    /// PolicyWalk's burn-in steps.
    #[arg(long, default_value_t = 500)]
    pub burn_in: u32,
    /// PolicyWalk's steps between kept samples.
    #[arg(long, default_value_t = 5)]
    pub thinning: u32,
    /// The local sampler's ball radius, or the Gaussian proposals' standard deviation per
    /// coordinate (default: a tenth of the widest box side per coordinate, the ball's radius
    /// times `sqrt(P)`).
    #[arg(value_parser = crate::flags::f32_flag, long, allow_hyphen_values = true)]
    pub radius: Option<f32>,
    /// The local sampler's proposal.
    #[command(flatten)]
    pub proposal: ProposalArgs,
    /// Histogram bins `K` of the entropy criterion.
    #[arg(long, default_value_t = 10)]
    pub bins: usize,
    /// Print one JSON object at the end instead of a line per iteration.
    #[arg(long)]
    pub json: bool,
}

/// What happened in one iteration, as printed and as JSON.
#[derive(Clone, Debug)]
pub struct IterationRecord {
    /// 1-based.
    pub iteration: u32,
    /// The queried states.
    pub queries: Vec<u16>,
    /// The answers.
    pub answers: Vec<u8>,
    /// The learner's policy error against the target after the answers' iteration, if known.
    pub policy_error: Option<f32>,
    /// The expected value difference of the learner's policy under the target's reward
    /// ([`crate::metrics`]), if known.
    pub evd: Option<f64>,
    /// MDP solves spent.
    pub solves: u32,
    /// The largest `Hbar`.
    pub max_entropy: f32,
    /// PolicyWalk's acceptance (0 for Algorithm 2).
    pub acceptance: f32,
}

/// The outcome of a loop.
#[derive(Clone, Debug)]
pub struct ActiveOutcome {
    /// Per iteration.
    pub iterations: Vec<IterationRecord>,
    /// The learner's final policy.
    pub policy: Vec<u8>,
    /// The final `theta`.
    pub theta: Vec<f32>,
    /// The final demonstration size.
    pub demo_size: usize,
    /// All MDP solves.
    pub solves: u64,
    /// The final policy's error against the target, if known.
    pub policy_error: Option<f32>,
    /// The final policy's expected value difference under the target's reward, if known.
    pub evd: Option<f64>,
    /// The final demonstration (the initial pairs, then the answers).
    pub demonstration: Vec<Pair>,
}

/// What the expert says to one question.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Reply {
    /// The action to take in the asked state.
    Answer(u8),
    /// Take back the last answer of this batch (its question is asked again).
    Retract,
}

/// One question of the loop, with what an expert may want to see.
pub struct Question<'q> {
    /// The state asked.
    pub state: u16,
    /// The question's number in this session (1-based; the questions of a resumed session go
    /// on from those answered before).
    pub number: usize,
    /// How many questions the session asks in all.
    pub total: usize,
    /// The answers given so far to this batch's questions (a retraction takes back the last).
    pub batch: &'q [Pair],
    /// The learner's current greedy policy.
    pub policy: &'q [u8],
    /// The demonstration the learner has (the initial pairs and the earlier batches').
    pub demonstration: &'q [Pair],
}

/// Where the loop's answers come from: the saved answers first (replay), then the live
/// expert; every live answer (and retraction) is on disk before it is returned.
pub trait AnswerSource {
    /// The reply to `question`.
    fn next(&mut self, question: &Question<'_>) -> Result<Reply, CliError>;
}

/// A live expert, asked what the saved answers do not answer.
trait LiveExpert {
    fn ask(&mut self, question: &Question<'_>) -> Result<Reply, CliError>;
}

/// The answer source of the command: the journal's entries first, then the live expert.
struct Recorder<'f, E> {
    saved: Vec<(usize, JournalEntry)>,
    used: usize,
    live: E,
    log: AnswerLog<'f>,
}

impl<E: LiveExpert> AnswerSource for Recorder<'_, E> {
    fn next(&mut self, question: &Question<'_>) -> Result<Reply, CliError> {
        let name = &self.log.name;
        if let Some(&(line, entry)) = self.saved.get(self.used) {
            self.used += 1;
            let state = question.state;
            return match entry {
                JournalEntry::Answer(pair) if pair.state == state => Ok(Reply::Answer(pair.action)),
                JournalEntry::Answer(pair) => Err(CliError::input(format!(
                    "{name}: line {line}: the saved answer is for state {}, but the replayed session \
                     asks state {state} there: the MDP, the demonstration, the seed or the settings \
                     differ from the session that wrote the file; resume with the same ones, or \
                     give another --out",
                    pair.state
                ))),
                JournalEntry::Retract if question.batch.is_empty() => {
                    Err(CliError::input(format!(
                        "{name}: line {line}: `retract` takes back no answer: the answer before it is \
                     not of the same batch of questions"
                    )))
                }
                JournalEntry::Retract => Ok(Reply::Retract),
            };
        }
        if self.used > 0 && self.used == self.saved.len() {
            // Said once, when the replay ends and the live questions begin.
            self.used += 1;
            let _ = output::stderr(&format!(
                "resumed: the {} saved lines of {name} replayed\n",
                self.saved.len()
            ));
        }
        let reply = self.live.ask(question)?;
        match reply {
            Reply::Answer(action) => self.log.append_answer(Pair {
                state: question.state,
                action,
            })?,
            Reply::Retract => self.log.append_retract()?,
        }
        Ok(reply)
    }
}

impl<E> Recorder<'_, E> {
    /// The saved answers the session did not reach, and the line of the first.
    fn left_over(&self) -> Option<(usize, usize)> {
        let rest = self.saved.get(self.used..)?;
        let answers = rest
            .iter()
            .filter(|(_, e)| matches!(e, JournalEntry::Answer(_)))
            .count();
        rest.first().map(|&(line, _)| (answers, line))
    }
}

/// What the Ctrl-C handler needs to tell: the answer file and how many answers it holds.
struct SessionNote {
    name: String,
    answers: usize,
}

/// The running session, for the Ctrl-C handler; an append holds the lock while it writes, so
/// the handler (which exits while holding it) never cuts an answer in half.
static SESSION: Mutex<Option<SessionNote>> = Mutex::new(None);

fn session() -> MutexGuard<'static, Option<SessionNote>> {
    SESSION.lock().unwrap_or_else(PoisonError::into_inner)
}

/// Installs (once per process) the handler of Ctrl-C (and of SIGTERM and SIGHUP): it says
/// where the answers are and how to go on, and exits with code 1.
fn handle_interrupts() {
    static INSTALLED: Once = Once::new();
    INSTALLED.call_once(|| {
        // When the process already has a handler (a program embedding the library), that
        // one stays.
        let _ = ctrlc::set_handler(|| {
            let note = session();
            // A terminal flushes its output queue right after it turns Ctrl-C into SIGINT
            // (unless NOFLSH): a message written at once may be thrown away with it.
            std::thread::sleep(std::time::Duration::from_millis(50));
            let message = match &*note {
                Some(n) => format!(
                    "\nactive-irl: interrupted; the {} answers so far are in {}: run the same \
                     command with --resume to continue\n",
                    n.answers, n.name
                ),
                None => "\nactive-irl: interrupted\n".to_string(),
            };
            let _ = output::stderr(&message);
            std::process::exit(EXIT_FAILURE);
        });
    });
}

/// The answer file of a session: locked for the session's length, appended line by line
/// (each line written, flushed and synced before the next question).
struct AnswerLog<'f> {
    file: File,
    name: String,
    mdp: &'f MdpFile,
}

impl AnswerLog<'_> {
    fn append_answer(&mut self, pair: Pair) -> Result<(), CliError> {
        let line = io::demo_csv_line(pair, self.mdp);
        self.append(&line, 1)
    }

    fn append_retract(&mut self) -> Result<(), CliError> {
        self.append(io::RETRACT_LINE, -1)
    }

    fn append(&mut self, line: &str, change: isize) -> Result<(), CliError> {
        let mut note = session();
        let file = &mut self.file;
        file.write_all(line.as_bytes())
            .and_then(|()| file.flush())
            .and_then(|()| file.sync_data())
            .map_err(|e| CliError::failure(format!("{}: writing an answer: {e}", self.name)))?;
        if let Some(n) = note.as_mut() {
            n.answers = n.answers.saturating_add_signed(change);
        }
        Ok(())
    }
}

impl Drop for AnswerLog<'_> {
    fn drop(&mut self) {
        *session() = None;
    }
}

/// What a path is when it is not a regular file.
fn not_regular(meta: &std::fs::Metadata) -> Option<&'static str> {
    Some(io::file_kind(meta)).filter(|&kind| kind != "a regular file")
}

/// Opens the answer file (`--out`), locks it, reads it and repairs a torn last line: returns
/// the saved entries (replayed with `--resume`) and the log to append to. Refuses a file that
/// is not a regular file, one locked by another session, and a started session (any content,
/// a header alone included) without `--resume`.
fn open_log<'f>(
    path: &Path,
    resume: bool,
    mdp: &'f MdpFile,
) -> Result<(Vec<(usize, JournalEntry)>, AnswerLog<'f>), CliError> {
    let name = path.display().to_string();
    let refuse = |kind: &str| {
        CliError::input(format!(
            "{name}: --out is {kind}; the answers need a regular file (appended, locked and read \
             back by --resume)"
        ))
    };
    if let Some(kind) = std::fs::metadata(path).ok().as_ref().and_then(not_regular) {
        return Err(refuse(kind));
    }
    let mut file = OpenOptions::new()
        .read(true)
        .append(true)
        .create(true)
        .open(path)
        .map_err(|e| CliError::failure(format!("{name}: cannot open: {e}")))?;
    // Fully qualified: the standard library's newer inherent `File::try_lock` would win.
    match FileExt::try_lock(&file) {
        Ok(()) => {}
        Err(TryLockError::WouldBlock) => {
            return Err(CliError::failure(format!(
                "{name}: another active session is using this answer file (it holds the \
                 file's lock); let that session end, or give another --out"
            )));
        }
        Err(TryLockError::Error(e)) => {
            return Err(CliError::failure(format!("{name}: cannot lock: {e}")));
        }
    }
    let meta = file
        .metadata()
        .map_err(|e| CliError::failure(format!("{name}: cannot read: {e}")))?;
    if let Some(kind) = not_regular(&meta) {
        return Err(refuse(kind));
    }
    let bytes = io::read_limited(&name, &file)?;
    let journal = io::parse_journal(&name, &bytes, mdp)?;
    if !bytes.is_empty() && !resume {
        let answers = journal.answers().len();
        return Err(CliError::input(if answers == 0 {
            format!(
                "{name}: holds a started session (no answers yet); pass --resume to continue it, \
                 or give another --out"
            )
        } else {
            format!(
                "{name}: already holds {answers} answers; pass --resume to continue them, or give \
                 another --out"
            )
        }));
    }
    let fail = |e: std::io::Error| CliError::failure(format!("{name}: cannot repair: {e}"));
    let mut entries = journal.entries;
    let mut has_header = journal.has_header;
    if let Some(torn) = &journal.torn {
        match torn.parsed {
            Some(parsed) => {
                file.write_all(b"\n")
                    .and_then(|()| file.sync_data())
                    .map_err(fail)?;
                match parsed {
                    Some(entry) => entries.push((torn.line, entry)),
                    None => has_header = true,
                }
                let _ = output::stderr(&format!(
                    "note: {name}: line {} {:?} had no newline (the session stopped while writing \
                     it); completed it\n",
                    torn.line, torn.text
                ));
            }
            None => {
                file.set_len(torn.offset)
                    .and_then(|()| file.sync_data())
                    .map_err(fail)?;
                let _ = output::stderr(&format!(
                    "warning: {name}: line {} {:?} is cut short (the session stopped while \
                     writing it) and is not a whole line; cut it off\n",
                    torn.line, torn.text
                ));
            }
        }
    }
    if !has_header {
        file.write_all(io::DEMO_CSV_HEADER.as_bytes())
            .and_then(|()| file.sync_data())
            .map_err(|e| CliError::failure(format!("{name}: cannot write: {e}")))?;
    }
    let answers = io::Journal {
        has_header,
        entries: entries.clone(),
        torn: None,
    }
    .answers()
    .len();
    *session() = Some(SessionNote {
        name: name.clone(),
        answers,
    });
    Ok((entries, AnswerLog { file, name, mdp }))
}

/// The simulated expert's policy or Boltzmann draws.
enum Simulated<'q> {
    Greedy(Vec<u8>),
    Boltzmann(BoltzmannExpert<'q, Xoshiro256PlusPlus>),
}

impl LiveExpert for Simulated<'_> {
    fn ask(&mut self, question: &Question<'_>) -> Result<Reply, CliError> {
        let state = question.state;
        match self {
            Simulated::Greedy(policy) => Ok(Reply::Answer(policy[state as usize])),
            Simulated::Boltzmann(expert) => {
                expert.answer(state).map(Reply::Answer).context("expert")
            }
        }
    }
}

/// A person at the terminal: the question on stderr (with the learner's current policy on the
/// map), the answer from stdin.
struct Human<'f, R> {
    mdp: &'f MdpFile,
    input: R,
    out: String,
}

impl<R: BufRead> Human<'_, R> {
    fn help(&self) -> String {
        let names: Vec<String> = (0..self.mdp.num_actions())
            .map(|a| format!("{a} or {}", self.mdp.action_name(a)))
            .collect();
        format!(
            "keys: an action by name (any case) or by index ({}); u (or undo) takes back your \
             last answer of this batch and asks it again; ? (or help) shows this; Ctrl-C or \
             Ctrl-D stops, and --resume continues later\n",
            names.join(", ")
        )
    }
}

impl<R: BufRead> LiveExpert for Human<'_, R> {
    fn ask(&mut self, q: &Question<'_>) -> Result<Reply, CliError> {
        let x = q.state as usize;
        let mdp = self.mdp;
        let guess = q
            .policy
            .get(x)
            .map(|&a| mdp.action_name(a as usize))
            .unwrap_or_default();
        let mut text = format!(
            "\nquestion {} of {}: what would you do in state {x} ({})? (the learner now \
             chooses {guess} there)\n",
            q.number,
            q.total,
            mdp.state_name(x)
        );
        let answered: Vec<Pair> = q.demonstration.iter().chain(q.batch).copied().collect();
        text.push_str(&question_picture(mdp, q.policy, &answered, Some(x)));
        output::stderr(&text)?;
        let names: Vec<String> = (0..mdp.num_actions())
            .map(|a| format!("{a}={}", mdp.action_name(a)))
            .collect();
        loop {
            output::stderr(&format!("actions {} (? for help): ", names.join(" ")))?;
            let mut line = String::new();
            let read = self
                .input
                .read_line(&mut line)
                .map_err(|e| CliError::failure(format!("reading the answer: {e}")))?;
            if read == 0 {
                return Err(CliError::failure(format!(
                    "no answer (end of input); the answers so far are in {}: run the same command \
                     with --resume to continue",
                    self.out
                )));
            }
            let given = line.trim();
            if let Some(a) = mdp.action_index(given) {
                return Ok(Reply::Answer(a));
            }
            match given {
                "?" | "help" => output::stderr(&self.help())?,
                "u" | "undo" => match q.batch.last() {
                    Some(last) => {
                        output::stderr(&format!(
                            "took back {} for state {}; asking it again\n",
                            mdp.action_name(last.action as usize),
                            last.state
                        ))?;
                        return Ok(Reply::Retract);
                    }
                    None => output::stderr(
                        "nothing to take back: the answers before this question are already \
                         learned (only answers of the current batch can be taken back)\n",
                    )?,
                },
                _ => match mdp.action_index_any_case(given) {
                    Some(a) => return Ok(Reply::Answer(a)),
                    None => output::stderr(&format!(
                        "{given:?} is not one of the actions; try again (? for help)\n"
                    ))?,
                },
            }
        }
    }
}

/// The loop's settings after validation.
pub struct LoopSettings {
    /// The posterior step.
    pub inference: Inference,
    /// The query criterion.
    pub strategy: StrategyChoice,
    /// The value at risk's quantile.
    pub alpha: f32,
    /// The prior.
    pub prior: PriorSpec,
    /// Histogram bins `K` of the entropy criterion.
    pub bins: usize,
    /// The learner's `eta`.
    pub eta: f32,
    /// Lower bounds per parameter.
    pub lo: Vec<f32>,
    /// Upper bounds per parameter.
    pub hi: Vec<f32>,
    /// Iterations.
    pub iterations: u32,
    /// Queries per iteration.
    pub queries: usize,
    /// The seed.
    pub seed: u64,
}

fn build_settings(
    args: &Args,
    num_params: usize,
    num_states: usize,
) -> Result<LoopSettings, CliError> {
    check_eta(args.eta)?;
    let (lo, hi) = parse_bounds(&args.bounds, num_params)?;
    if args.queries_per_iter == 0 || args.queries_per_iter > num_states {
        return Err(CliError::input(format!(
            "--queries-per-iter: give 1 to {num_states}"
        )));
    }
    if args.samples == 0 {
        return Err(CliError::input("--samples: give at least 1"));
    }
    if args.bins == 0 || args.bins > 1 << 16 {
        return Err(CliError::input("--bins: give 1 to 65536"));
    }
    let inference = if args.algorithm == 1 {
        let delta = positive("--delta", args.delta.unwrap_or((hi[0] - lo[0]) / 20.0))?;
        Inference::PolicyWalk {
            walk: WalkOptions {
                step: WalkStep::Uniform(delta),
                burn_in: args.burn_in,
                thinning: args.thinning.max(1),
            },
            samples: args.samples,
        }
    } else {
        Inference::Local {
            map: MapOptions::DEFAULT,
            local: local_options(args.proposal.proposal, args.radius, &lo, &hi)?,
            samples: args.samples,
        }
    };
    let strategy = args.strategy;
    if let Some(e) = args.expert_eta {
        check_eta_flag("--expert-eta", e)?;
    }
    Ok(LoopSettings {
        inference,
        strategy,
        alpha: check_alpha(args.criterion.alpha)?,
        prior: {
            let prior = args.prior.spec()?;
            prior.check_dims(num_params, num_states)?;
            prior
        },
        bins: args.bins,
        eta: args.eta,
        lo,
        hi,
        iterations: args.iterations,
        queries: args.queries_per_iter,
        seed: args.seed,
    })
}

/// The start of the loop's `theta`: a seeded jitter around the box centre (Algorithm 2), or
/// the box centre snapped to PolicyWalk's grid (Algorithm 1).
pub fn loop_start(
    settings: &LoopSettings,
    rng: &mut Xoshiro256PlusPlus,
) -> Result<Vec<f32>, CliError> {
    let prior = BoxPrior::per_parameter(&settings.lo, &settings.hi).context("--bounds")?;
    let centre = jittered_start(&prior, settings.lo.len(), rng);
    Ok(match settings.inference {
        Inference::PolicyWalk { walk, .. } => {
            let delta = walk.step.delta(&prior, 0);
            snap_to_grid(&centre, &settings.lo, &settings.hi, delta)
        }
        Inference::Local { .. } => centre,
    })
}

/// Runs the loop with any reward model, as ask and tell: each iteration asks the learner
/// for its queries, gets each reply from `source` (the saved answers, then the live expert;
/// a retraction takes back the batch's last answer and asks its question again), then tells
/// the learner the batch's answers. With no iterations, the learner's estimate of the initial
/// demonstration gives the policy and `theta`.
pub fn run_loop<M: RewardModel>(
    file: &MdpFile,
    model: M,
    settings: &LoopSettings,
    demo: &mut DemoStore<DEMO_CAPACITY>,
    source: &mut impl AnswerSource,
    mut target: Option<&mut TargetScore>,
    mut on_iteration: impl FnMut(&IterationRecord) -> Result<(), CliError>,
) -> Result<ActiveOutcome, CliError> {
    let mdp = file.mdp().context("mdp")?;
    let (s, a, p) = (mdp.num_states(), mdp.num_actions(), model.num_params());
    let storage = PriorStorage::for_file(&settings.prior, &settings.lo, &settings.hi, file, &mdp)?;
    let prior = storage.prior()?;
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(settings.seed);
    let start = loop_start(settings, &mut rng)?;
    let reward_len = model.reward_len();
    let samples = settings.inference.samples() as usize;
    let mut memory = LearnerMemory::new(s, a, p, settings.bins, reward_len, settings.queries);
    if settings.strategy.needs_losses() {
        memory = memory.keep_losses(samples);
    }
    let mut scratch = CriterionScratch::new(settings.strategy, samples);
    let strategy = scratch.strategy(settings.strategy, settings.alpha)?;
    let buffers = memory
        .buffers(&start, demo.as_mut_view())
        .context("buffers")?;
    let problem = TabularLikelihood::new_checked(mdp, model, settings.eta).context("learner")?;
    let mut learner =
        ActiveLearner::new_checked(problem, prior, strategy, settings.inference, buffers)
            .context("learner")?;
    let mut records = Vec::new();
    let total = settings.iterations as usize * settings.queries;
    let mut answered = 0usize;
    let mut extra_solves = 0u64;
    for _ in 0..settings.iterations {
        let before = learner.demonstration().len();
        let queries = learner.ask(&mut rng).context("active loop")?.to_vec();
        let mut batch: Vec<Pair> = Vec::with_capacity(queries.len());
        while let Some(&state) = queries.get(batch.len()) {
            let question = Question {
                state,
                number: answered + batch.len() + 1,
                total,
                batch: &batch,
                policy: learner.learned_policy(),
                demonstration: learner.demonstration(),
            };
            match source.next(&question)? {
                Reply::Answer(action) => batch.push(Pair { state, action }),
                Reply::Retract => {
                    batch.pop();
                }
            }
        }
        for pair in &batch {
            learner
                .tell(pair.state, pair.action)
                .context("active loop")?;
        }
        answered += batch.len();
        if let Some(it) = learner.last_iteration() {
            let record = IterationRecord {
                iteration: it.iteration,
                queries: it.queries.to_vec(),
                answers: it.demonstration[before..]
                    .iter()
                    .map(|p| p.action)
                    .collect(),
                policy_error: target
                    .as_deref()
                    .and_then(|t| t.policy_error(it.learned_policy).ok()),
                evd: match target.as_deref_mut() {
                    Some(t) => Some(t.evd(it.learned_policy)?),
                    None => None,
                },
                solves: it.solves,
                max_entropy: it.entropy.iter().copied().fold(0.0, f32::max),
                acceptance: it.acceptance,
            };
            on_iteration(&record)?;
            records.push(record);
        }
    }
    if settings.iterations == 0 {
        let estimate = learner.estimate(&mut rng).context("active loop")?;
        extra_solves = u64::from(estimate.cost.solves);
    }
    let policy = learner.learned_policy().to_vec();
    let (policy_error, evd) = match (records.last(), target) {
        (Some(r), _) => (r.policy_error, r.evd),
        (None, Some(t)) => (t.policy_error(&policy).ok(), Some(t.evd(&policy)?)),
        (None, None) => (None, None),
    };
    Ok(ActiveOutcome {
        iterations: records,
        policy,
        theta: learner.theta().to_vec(),
        demo_size: learner.demonstration().len(),
        solves: learner.total_solves() + extra_solves,
        policy_error,
        evd,
        demonstration: learner.demonstration().to_vec(),
    })
}

/// Builds the reward model (once) and runs the loop with it.
fn run_with_model(
    file: &MdpFile,
    args: &Args,
    demo: &mut DemoStore<DEMO_CAPACITY>,
    source: &mut impl AnswerSource,
    target: Option<&mut TargetScore>,
    on_iteration: impl FnMut(&IterationRecord) -> Result<(), CliError>,
) -> Result<ActiveOutcome, CliError> {
    let inputs = ModelInputs::new(file, args.model)?;
    let model = inputs.model()?;
    let settings = build_settings(args, model.num_params(), file.num_states())?;
    run_loop(file, model, &settings, demo, source, target, on_iteration)
}

/// Checks `--out`: the answers are CSV, so a JSON name is refused.
fn check_out(path: &Path) -> Result<(), CliError> {
    let json = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("json"));
    if json {
        return Err(CliError::input(format!(
            "--out {}: the answer file is CSV (`state,action` lines), not JSON; give a name \
             ending in .csv",
            path.display()
        )));
    }
    Ok(())
}

/// Runs `active` and returns what it prints on stdout.
pub fn run(args: &Args) -> Result<String, CliError> {
    let file = io::read_mdp(&args.mdp)?;
    let initial = match &args.demo {
        Some(path) => io::read_demo(path, &file)?,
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
    let mut demo = DemoStore::<DEMO_CAPACITY>::new();
    for pair in &initial {
        let _ = demo.push(*pair);
    }
    let mut target = match &args.target {
        Some(path) => {
            let t = io::read_mdp(path)?;
            Some(TargetScore::new(&file, t, &path.display().to_string())?)
        }
        None => None,
    };
    // Every flag is checked before the answer file is touched.
    build_settings(args, args.model.num_params(&file)?, file.num_states())?;
    handle_interrupts();
    let (saved, log) = open_log(&args.out, args.resume, &file)?;
    let out_name = log.name.clone();
    let json = args.json;
    let names = |qs: &[u16]| {
        qs.iter()
            .map(|&x| file.state_name(x as usize))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let progress = indicatif::ProgressBar::new(args.iterations as u64);
    if args.expert.is_some() || json {
        progress.set_draw_target(indicatif::ProgressDrawTarget::hidden());
    }
    let print = |r: &IterationRecord| {
        progress.inc(1);
        if json {
            return Ok(());
        }
        let mut error = r
            .policy_error
            .map(|e| format!(", policy error {e:.3}"))
            .unwrap_or_default();
        if let Some(evd) = r.evd {
            error.push_str(&format!(", EVD {evd:.4}"));
        }
        let line = format!(
            "iteration {}: queried {} ({} solves{error})\n",
            r.iteration,
            names(&r.queries),
            r.solves
        );
        progress.suspend(|| output::stdout(&line))
    };
    let (outcome, left_over) = match target.as_mut() {
        Some(t) => {
            let q = &t.q().to_vec();
            let a = file.num_actions();
            let simulated = match args.expert_eta {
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
            };
            let mut recorder = recorder(saved, simulated, log);
            let outcome = run_with_model(&file, args, &mut demo, &mut recorder, Some(t), print)?;
            (outcome, recorder.left_over())
        }
        None => {
            let stdin = std::io::stdin();
            let human = Human {
                mdp: &file,
                input: stdin.lock(),
                out: out_name.clone(),
            };
            let mut recorder = recorder(saved, human, log);
            let outcome = run_with_model(&file, args, &mut demo, &mut recorder, None, print)?;
            (outcome, recorder.left_over())
        }
    };
    progress.finish_and_clear();
    if let Some((count, line)) = left_over {
        let _ = output::stderr(&format!(
            "warning: {out_name}: the session ended before the saved lines from line {line} on \
             ({count} answers): they stay in the file, not learned; resume with more \
             --iterations to use them\n"
        ));
    }
    if args.expert.is_some() {
        let mut end = format!(
            "\nthe learner's final policy ({} answers in the demonstration):\n",
            outcome.demo_size
        );
        end.push_str(&question_picture(
            &file,
            &outcome.policy,
            &outcome.demonstration,
            None,
        ));
        end.push_str(&format!("your answers are in {out_name}\n"));
        let _ = output::stderr(&end);
    }
    if json {
        return Ok(json_line(&outcome_json(&outcome)));
    }
    let mut lines = format!(
        "{} iterations, {} pairs in the demonstration, {} MDP solves\n",
        outcome.iterations.len(),
        outcome.demo_size,
        outcome.solves
    );
    if let Some(e) = outcome.policy_error {
        lines.push_str(&format!("final policy error {e:.4}\n"));
    }
    if let Some(evd) = outcome.evd {
        lines.push_str(&format!(
            "final expected value difference {evd:.6} (V* - V of the learner's policy under the target's reward, mean over the states)\n"
        ));
    }
    if let Some(grid) = file.grid() {
        lines.push_str(&grid_picture(&file, grid, &outcome.policy, &[]));
    }
    Ok(lines)
}

fn recorder<'f, E>(
    saved: Vec<(usize, JournalEntry)>,
    live: E,
    log: AnswerLog<'f>,
) -> Recorder<'f, E> {
    Recorder {
        saved,
        used: 0,
        live,
        log,
    }
}

/// The JSON of an outcome.
pub fn outcome_json(outcome: &ActiveOutcome) -> Value {
    let iterations: Vec<Value> = outcome
        .iterations
        .iter()
        .map(|r| {
            json!({
                "iteration": r.iteration,
                "queries": r.queries,
                "answers": r.answers,
                "policy_error": r.policy_error,
                "evd": r.evd,
                "solves": r.solves,
                "max_entropy": r.max_entropy,
                "acceptance": r.acceptance,
            })
        })
        .collect();
    json!({
        "iterations": iterations,
        "policy": outcome.policy,
        "theta": outcome.theta,
        "demo_size": outcome.demo_size,
        "solves": outcome.solves,
        "policy_error": outcome.policy_error,
        "evd": outcome.evd,
    })
}
