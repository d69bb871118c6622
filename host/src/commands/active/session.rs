//! The loop of a session over a [`Learner`]: each iteration asks, gets each reply from an
//! [`AnswerSource`] and tells it; what happened, per iteration and at the end, as printed and
//! as JSON.

use active_irl_core::Pair;
use active_irl_core::StateId;
use serde_json::{Value, json};

use super::answers::{AnswerSource, Question, Reply};
use crate::criteria::LeftOut;
use crate::errors::CliError;
use crate::learner::{IterationReport, Learner};
use crate::metrics::TargetScore;

/// What happened in one iteration, as printed and as JSON.
#[derive(Clone, Debug)]
pub struct IterationRecord {
    /// 1-based.
    pub iteration: u32,
    /// The queried states.
    pub queries: Vec<StateId>,
    /// The answers.
    pub answers: Vec<u8>,
    /// The pairs of the demonstration the iteration's estimate saw (before its answers).
    pub demo_size: usize,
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
    /// The learner's final policy: that of the final estimate, over the whole demonstration.
    pub policy: Vec<u8>,
    /// The final estimate's `theta`.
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
    /// How many states were never asked, and why.
    pub left_out: LeftOut,
}

/// Runs `iterations` iterations of `learner`, as ask and tell: each iteration asks the
/// learner for its queries, gets each reply from `source` (the saved answers, then the live
/// expert; a retraction takes back the batch's last answer and asks its question again),
/// and the answer that completes the batch tells the learner. Then the learner's final
/// estimate ([`Learner::finish`]), over the whole demonstration with every answer, gives the
/// policy, `theta`, the policy error and the EVD.
pub fn run_loop(
    learner: &mut Learner,
    iterations: u32,
    source: &mut impl AnswerSource,
    mut target: Option<&mut TargetScore>,
    mut on_iteration: impl FnMut(&IterationRecord) -> Result<(), CliError>,
) -> Result<ActiveOutcome, CliError> {
    let total = iterations as usize * learner.settings().queries * learner.horizon();
    let mut records = Vec::new();
    let mut answered = 0usize;
    for _ in 0..iterations {
        learner.ask()?;
        let report = answer_batch(learner, source, answered, total)?;
        answered += report.answers.len();
        let record = score(report, learner.policy(), target.as_deref_mut())?;
        on_iteration(&record)?;
        records.push(record);
    }
    learner.finish()?;
    let policy = learner.policy().to_vec();
    let (policy_error, evd) = match target {
        Some(t) => (t.policy_error(&policy).ok(), Some(t.evd(&policy)?)),
        None => (None, None),
    };
    Ok(ActiveOutcome {
        iterations: records,
        policy,
        theta: learner.theta().to_vec(),
        demo_size: learner.demonstration().len(),
        solves: learner.solves(),
        policy_error,
        evd,
        demonstration: learner.demonstration().to_vec(),
        left_out: learner.left_out(),
    })
}

/// Asks `source` each question of the open batch until the batch is complete.
fn answer_batch(
    learner: &mut Learner,
    source: &mut impl AnswerSource,
    answered: usize,
    total: usize,
) -> Result<IterationReport, CliError> {
    while let Some(state) = learner.next_question() {
        let question = Question {
            state,
            number: answered + learner.batch().len() + 1,
            total,
            batch: learner.batch(),
            policy: learner.policy(),
            demonstration: learner.demonstration(),
        };
        match source.next(&question)? {
            Reply::Answer(action) => {
                if let Some(report) = learner.tell(state, action)? {
                    return Ok(report);
                }
            }
            Reply::Retract => {
                // A source retracts only within a batch; nothing to take back is no change.
                let _ = learner.retract();
            }
        }
    }
    Err(CliError::failure("active loop: the batch has no question"))
}

/// An iteration's record: its report and the learner's policy scored against the target.
fn score(
    report: IterationReport,
    policy: &[u8],
    target: Option<&mut TargetScore>,
) -> Result<IterationRecord, CliError> {
    let (policy_error, evd) = match target {
        Some(t) => (t.policy_error(policy).ok(), Some(t.evd(policy)?)),
        None => (None, None),
    };
    Ok(IterationRecord {
        iteration: report.iteration,
        queries: report.queries,
        answers: report.answers,
        demo_size: report.demo_size,
        policy_error,
        evd,
        solves: report.solves,
        max_entropy: report.max_entropy,
        acceptance: report.acceptance,
    })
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
                "demo_size": r.demo_size,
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
        "left_out": outcome.left_out,
    })
}
