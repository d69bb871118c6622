//! A person at the terminal (`--expert human`): the question on stderr with the learner's
//! current policy on the map, the answer from stdin (an action by name or index, `u` to take
//! back the batch's last answer, `?` for the keys).

use std::io::BufRead;

use active_irl_core::Pair;

use super::answers::{LiveExpert, Question, Reply};
use crate::errors::CliError;
use crate::io::MdpFile;
use crate::output;
use crate::rendering::question_picture;

/// A person at the terminal: the question on stderr (with the learner's current policy on the
/// map), the answer from stdin.
pub(super) struct Human<'f, R> {
    pub(super) mdp: &'f MdpFile,
    pub(super) input: R,
    /// The answer file's name, for the message at the end of input.
    pub(super) out: String,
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

    /// The question, with the map of the learner's policy and the answers so far.
    fn show(&self, q: &Question<'_>) -> Result<(), CliError> {
        let x = q.state as usize;
        let mdp = self.mdp;
        let guess = q
            .policy
            .get(x)
            .map(|&a| mdp.action_name(a as usize))
            .unwrap_or_default();
        let mut text = format!(
            "\nquestion {} of {}: what would you do in state {}? (the learner now chooses \
             {guess} there)\n",
            q.number,
            q.total,
            mdp.state_label(x)
        );
        let answered: Vec<Pair> = q.demonstration.iter().chain(q.batch).copied().collect();
        text.push_str(&question_picture(mdp, q.policy, &answered, Some(x)));
        output::stderr(&text)
    }

    /// One line of input, trimmed; an error at the end of input.
    fn read_key(&mut self) -> Result<String, CliError> {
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
        Ok(line.trim().to_string())
    }

    /// What the key `given` means: a reply, or `None` after saying why it asks again.
    fn interpret(&self, given: &str, q: &Question<'_>) -> Result<Option<Reply>, CliError> {
        let mdp = self.mdp;
        if let Some(a) = mdp.action_index(given) {
            return Ok(Some(Reply::Answer(a)));
        }
        match given {
            "?" | "help" => output::stderr(&self.help())?,
            "u" | "undo" => match q.batch.last() {
                Some(last) => {
                    output::stderr(&format!(
                        "took back {} for state {}; asking it again\n",
                        mdp.action_name(last.action as usize),
                        mdp.state_label(last.state as usize)
                    ))?;
                    return Ok(Some(Reply::Retract));
                }
                None => output::stderr(
                    "nothing to take back: the answers before this question are already \
                     learned (only answers of the current batch can be taken back)\n",
                )?,
            },
            _ => match mdp.action_index_any_case(given) {
                Some(a) => return Ok(Some(Reply::Answer(a))),
                None => output::stderr(&format!(
                    "{given:?} is not one of the actions; try again (? for help)\n"
                ))?,
            },
        }
        Ok(None)
    }
}

impl<R: BufRead> LiveExpert for Human<'_, R> {
    fn ask(&mut self, q: &Question<'_>) -> Result<Reply, CliError> {
        self.show(q)?;
        let mdp = self.mdp;
        let names: Vec<String> = (0..mdp.num_actions())
            .map(|a| format!("{a}={}", mdp.action_name(a)))
            .collect();
        loop {
            output::stderr(&format!("actions {} (? for help): ", names.join(" ")))?;
            let given = self.read_key()?;
            if let Some(reply) = self.interpret(&given, q)? {
                return Ok(reply);
            }
        }
    }
}
