//! Where the loop's answers come from: the saved answers of the journal first (replay), then
//! the live expert (the simulated expert of `--target`, or a person: [`super::human`]), each
//! live answer written to the journal before it is returned.

use active_irl_core::Pair;
use active_irl_core::StateId;
use active_irl_core::active::{BoltzmannExpert, Expert};
use rand_xoshiro::Xoshiro256PlusPlus;

use super::journal::{AnswerLog, SavedEntries};
use crate::errors::{CliError, Context};
use crate::io::JournalEntry;
use crate::output;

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
    pub state: StateId,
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
pub(super) trait LiveExpert {
    fn ask(&mut self, question: &Question<'_>) -> Result<Reply, CliError>;
}

/// The answer source of the command: the journal's entries first, then the live expert.
pub(super) struct Recorder<'f, E> {
    saved: SavedEntries,
    used: usize,
    live: E,
    log: AnswerLog<'f>,
}

impl<'f, E> Recorder<'f, E> {
    /// Replays `saved`, then asks `live` and appends its replies to `log`.
    pub(super) fn new(saved: SavedEntries, live: E, log: AnswerLog<'f>) -> Self {
        Recorder {
            saved,
            used: 0,
            live,
            log,
        }
    }

    /// The saved answers the session did not reach, and the line of the first.
    pub(super) fn left_over(&self) -> Option<(usize, usize)> {
        let rest = self.saved.get(self.used..)?;
        let answers = rest
            .iter()
            .filter(|(_, e)| matches!(e, JournalEntry::Answer(_)))
            .count();
        rest.first().map(|&(line, _)| (answers, line))
    }

    /// The reply of the saved entry at `line` to `question`.
    fn replay(
        &self,
        line: usize,
        entry: JournalEntry,
        question: &Question<'_>,
    ) -> Result<Reply, CliError> {
        let name = &self.log.name;
        let state = question.state;
        match entry {
            JournalEntry::Answer(pair) if pair.state == state => Ok(Reply::Answer(pair.action)),
            JournalEntry::Answer(pair) => Err(CliError::input(format!(
                "{name}: line {line}: the saved answer is for state {}, but the replayed session \
                 asks state {state} there: the MDP, the demonstration, the seed or the settings \
                 differ from the session that wrote the file; resume with the same ones, or \
                 give another --out",
                pair.state
            ))),
            JournalEntry::Retract if question.batch.is_empty() => Err(CliError::input(format!(
                "{name}: line {line}: `retract` takes back no answer: the answer before it is \
                 not of the same batch of questions"
            ))),
            JournalEntry::Retract => Ok(Reply::Retract),
        }
    }
}

impl<E: LiveExpert> AnswerSource for Recorder<'_, E> {
    fn next(&mut self, question: &Question<'_>) -> Result<Reply, CliError> {
        if let Some(&(line, entry)) = self.saved.get(self.used) {
            self.used += 1;
            return self.replay(line, entry, question);
        }
        if self.used > 0 && self.used == self.saved.len() {
            // Said once, when the replay ends and the live questions begin.
            self.used += 1;
            let _ = output::stderr(&format!(
                "resumed: the {} saved lines of {} replayed\n",
                self.saved.len(),
                self.log.name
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

/// The simulated expert's policy or Boltzmann draws.
pub(super) enum Simulated<'q> {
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
