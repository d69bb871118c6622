//! `active --expert human` on a pseudo-terminal, as a person uses it: answers (in any case,
//! sometimes a wrong one taken back with `u`), and SIGKILL or Ctrl-C at seeded random points
//! (at a question, or right after an answer while the learner computes), then `--resume`,
//! until the session ends. Every round must end with each answer in the file exactly once
//! (after its retractions) and the same result as the uninterrupted session.
//!
//! `PTY_ROUNDS` sets the number of rounds (50 by default).

use std::fs::File;
use std::io::{Read, Write};
use std::path::Path;
use std::process::Command;
use std::sync::mpsc::{Receiver, channel};
use std::time::Duration;

use active_irl_tests::{cli_binary, run_ok, temp_dir};
use rand_core::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use rexpect::process::PtyProcess;
use rexpect::process::signal::Signal;
use rexpect::process::wait::WaitStatus;
use serde_json::Value;

/// A program on a pseudo-terminal (`rexpect`'s: echo off, its own session, so Ctrl-C reaches
/// it as SIGINT), its output read by a thread and waited for without polling.
struct Terminal {
    process: PtyProcess,
    input: File,
    output: Receiver<Vec<u8>>,
    seen: String,
}

impl Terminal {
    fn spawn(command: Command) -> Terminal {
        let process = PtyProcess::new(command).expect("a pseudo-terminal");
        let input = process.get_file_handle().expect("its input");
        let mut reader = process.get_file_handle().expect("its output");
        let (send, output) = channel();
        std::thread::spawn(move || {
            let mut buf = [0u8; 4096];
            // Ends when the program's side closes (EIO on Linux).
            while let Ok(n @ 1..) = reader.read(&mut buf) {
                if send.send(buf[..n].to_vec()).is_err() {
                    break;
                }
            }
        });
        Terminal {
            process,
            input,
            output,
            seen: String::new(),
        }
    }

    /// Waits (20 s at most) until `find` finds something in the output, and returns it; the
    /// output up to its end is consumed.
    fn expect(&mut self, what: &str, find: impl Fn(&str) -> Option<(usize, usize)>) -> String {
        loop {
            if let Some((start, end)) = find(&self.seen) {
                let found = self.seen[start..end].to_string();
                self.seen.drain(..end);
                return found;
            }
            match self.output.recv_timeout(Duration::from_secs(20)) {
                Ok(bytes) => self.seen.push_str(&String::from_utf8_lossy(&bytes)),
                Err(e) => {
                    let status = self.process.status();
                    panic!(
                        "{what}: not shown ({e}, {status:?}); the terminal shows {:?}",
                        self.seen
                    )
                }
            }
        }
    }

    fn expect_text(&mut self, text: &str) -> String {
        self.expect(text, |seen| seen.find(text).map(|at| (0, at + text.len())))
    }

    fn send(&mut self, text: &str) {
        self.input
            .write_all(text.as_bytes())
            .and_then(|()| self.input.flush())
            .expect("typing");
    }

    fn signal(&mut self, signal: Signal) {
        self.process.signal(signal).expect("a signal");
    }

    fn wait(&mut self) -> WaitStatus {
        self.process.wait().expect("wait")
    }
}

/// The chain's questions: 3 iterations of 2 queries.
const QUESTIONS: usize = 6;

/// The person's answer in a state of the 5-state chain (the reward is at the right end).
fn teacher(state: u16) -> &'static str {
    if state.is_multiple_of(2) { "R" } else { "r" }
}

fn command(mdp: &str, out: &Path, resume: bool) -> Command {
    let mut c = Command::new(cli_binary());
    c.args([
        "active",
        mdp,
        "--algorithm",
        "2",
        "--samples",
        "4",
        "--iterations",
        "3",
        "--queries-per-iter",
        "2",
        "--seed",
        "7",
        "--expert",
        "human",
        "--json",
        "--out",
    ]);
    c.arg(out);
    if resume {
        c.arg("--resume");
    }
    c
}

/// What the session shows next: a question (its state, whether its batch has an answer to
/// take back, whether it is the last), or its end with its stdout's JSON line.
enum Next {
    Question {
        state: u16,
        second: bool,
        last: bool,
    },
    End(Value),
}

/// Where the next question (through its prompt) or the result line is in `seen`.
fn find_next(seen: &str) -> Option<(usize, usize)> {
    const PROMPT: &str = "(? for help): ";
    let question = seen.find("question ").and_then(|at| {
        let prompt = seen[at..].find(PROMPT)?;
        Some((at, at + prompt + PROMPT.len()))
    });
    let result = seen.find("\n{").and_then(|at| {
        let end = seen[at..].find("}\r\n")?;
        Some((at + 1, at + end + 1))
    });
    match (question, result) {
        (Some(q), Some(r)) => Some(if q.0 < r.0 { q } else { r }),
        (q, r) => q.or(r),
    }
}

fn next(t: &mut Terminal) -> Next {
    let found = t.expect("a question or the result", find_next);
    if found.starts_with('{') {
        return Next::End(serde_json::from_str(&found).expect("the result is JSON"));
    }
    // "question N of T: what would you do in state X?" (or "state X (NAME)?")
    let words: Vec<&str> = found.split_whitespace().collect();
    let number: usize = words[1].parse().expect("the number");
    let total: usize = words[3].trim_end_matches(':').parse().expect("the total");
    let state: u16 = words[10].trim_end_matches('?').parse().expect("the state");
    Next::Question {
        state,
        second: number.is_multiple_of(2),
        last: number == total,
    }
}

fn killed(t: &mut Terminal) {
    t.signal(Signal::SIGKILL);
    let status = t.wait();
    assert!(
        matches!(status, WaitStatus::Signaled(_, Signal::SIGKILL, _)),
        "{status:?}"
    );
}

fn interrupted(t: &mut Terminal, out: &Path) {
    t.send("\x03");
    let said = t.expect_text("--resume to continue");
    assert!(said.contains("interrupted"), "{said}");
    assert!(said.contains(&out.display().to_string()), "{said}");
    let status = t.wait();
    assert!(matches!(status, WaitStatus::Exited(_, 1)), "{status:?}");
}

/// Runs one session to its end; `rng` (when given) chooses the interruptions and the
/// retractions.
fn session(mdp: &str, out: &Path, mut rng: Option<&mut Xoshiro256PlusPlus>) -> Value {
    let mut interruptions = 0;
    loop {
        let resume = std::fs::metadata(out).is_ok_and(|m| m.len() > 0);
        let mut t = Terminal::spawn(command(mdp, out, resume));
        let mut roll = |n: u64| rng.as_mut().map_or(u64::MAX, |r| r.next_u64() % n);
        loop {
            let (state, second, last) = match next(&mut t) {
                Next::End(v) => {
                    let status = t.wait();
                    assert!(matches!(status, WaitStatus::Exited(_, 0)), "{status:?}");
                    return v;
                }
                Next::Question {
                    state,
                    second,
                    last,
                } => (state, second, last),
            };
            let may_stop = interruptions < 4;
            // After the last answer the session may end before a signal arrives.
            let may_stop_after = may_stop && !last;
            let answer = format!("{}\n", teacher(state));
            match roll(12) {
                0 if may_stop => {
                    killed(&mut t);
                    break;
                }
                1 if may_stop => {
                    interrupted(&mut t, out);
                    break;
                }
                2 if may_stop_after => {
                    // Killed while it computes (or writes) after an answer.
                    t.send(&answer);
                    std::thread::sleep(Duration::from_millis(roll(5)));
                    killed(&mut t);
                    break;
                }
                3 if may_stop_after => {
                    // Ctrl-C right after an answer.
                    t.send(&answer);
                    interrupted(&mut t, out);
                    break;
                }
                4 | 5 if second => {
                    // The batch's first answer taken back: its question comes again.
                    t.send("u\n");
                    t.expect_text("took back");
                }
                _ => t.send(&answer),
            }
        }
        interruptions += 1;
    }
}

/// The answers that stand in a journal, after its retractions, and a check of its lines.
fn journal_answers(out: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(out).unwrap();
    assert!(text.ends_with('\n'), "no torn line left: {text:?}");
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("state,action"), "{text}");
    let mut answers: Vec<String> = Vec::new();
    for line in lines {
        if line == "retract" {
            assert!(answers.pop().is_some(), "a retraction of nothing: {text}");
        } else {
            answers.push(line.to_string());
        }
    }
    answers
}

#[test]
fn interrupted_sessions_on_a_terminal_resume_to_the_uninterrupted_result() {
    let rounds: u64 = std::env::var("PTY_ROUNDS")
        .ok()
        .and_then(|r| r.parse().ok())
        .unwrap_or(50);
    let dir = temp_dir("pty-session");
    let chain = run_ok(&["gen", "chain", "--states", "5"]);
    let mdp = dir.join("chain.mdp.json");
    std::fs::write(&mdp, &chain.stdout).unwrap();
    let mdp = mdp.display().to_string();

    let reference_out = dir.join("reference.csv");
    let want = session(&mdp, &reference_out, None);
    let want_answers = journal_answers(&reference_out);
    assert_eq!(want_answers.len(), QUESTIONS);
    // The person's answers, as the file spells them.
    assert!(
        want_answers.iter().all(|a| a.ends_with(",R")),
        "{want_answers:?}"
    );

    for round in 0..rounds {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(round);
        let out = dir.join(format!("round{round}.csv"));
        let got = session(&mdp, &out, Some(&mut rng));
        assert_eq!(got, want, "round {round}: the result");
        assert_eq!(
            journal_answers(&out),
            want_answers,
            "round {round}: the answers"
        );
    }
}
