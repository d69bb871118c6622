//! The answer file of a session (`--out`): locked for the session's length, read back and
//! repaired on `--resume`, appended line by line; and the Ctrl-C handler that says where the
//! answers are.

use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::Path;
use std::sync::{Mutex, MutexGuard, Once, PoisonError};

use active_irl_core::Pair;
use fs4::{FileExt, TryLockError};

use crate::errors::{CliError, EXIT_FAILURE};
use crate::io::{self, Journal, JournalEntry, MdpFile};
use crate::output;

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
pub(super) fn handle_interrupts() {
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
pub(super) struct AnswerLog<'f> {
    file: File,
    pub(super) name: String,
    mdp: &'f MdpFile,
}

impl AnswerLog<'_> {
    pub(super) fn append_answer(&mut self, pair: Pair) -> Result<(), CliError> {
        let line = io::demo_csv_line(pair, self.mdp);
        self.append(&line, 1)
    }

    pub(super) fn append_retract(&mut self) -> Result<(), CliError> {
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

/// The saved entries of an answer file, each with its line.
pub(super) type SavedEntries = Vec<(usize, JournalEntry)>;

/// Opens the answer file (`--out`), locks it, reads it and repairs a torn last line: returns
/// the saved entries (replayed with `--resume`) and the log to append to. Refuses a file that
/// is not a regular file, one locked by another session, and a started session (any content,
/// a header alone included) without `--resume`.
pub(super) fn open_log<'f>(
    path: &Path,
    resume: bool,
    mdp: &'f MdpFile,
) -> Result<(SavedEntries, AnswerLog<'f>), CliError> {
    let name = path.display().to_string();
    let mut file = open_locked(path, &name)?;
    let bytes = io::read_limited(&name, &file)?;
    let journal = io::parse_journal(&name, &bytes, mdp)?;
    if !bytes.is_empty() && !resume {
        return Err(started_session(&name, &journal));
    }
    let (entries, has_header) = repair_torn(&mut file, &name, journal)?;
    if !has_header {
        file.write_all(io::DEMO_CSV_HEADER.as_bytes())
            .and_then(|()| file.sync_data())
            .map_err(|e| CliError::failure(format!("{name}: cannot write: {e}")))?;
    }
    let answers = Journal {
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

/// Opens `path` for reading and appending (created when absent) and takes its exclusive
/// lock; refuses what is not a regular file and a file another session holds.
fn open_locked(path: &Path, name: &str) -> Result<File, CliError> {
    let refuse = |kind: &str| {
        CliError::input(format!(
            "{name}: --out is {kind}; the answers need a regular file (appended, locked and read \
             back by --resume)"
        ))
    };
    if let Some(kind) = std::fs::metadata(path).ok().as_ref().and_then(not_regular) {
        return Err(refuse(kind));
    }
    let file = OpenOptions::new()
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
    Ok(file)
}

/// The refusal of a started answer file without `--resume`.
fn started_session(name: &str, journal: &Journal) -> CliError {
    let answers = journal.answers().len();
    CliError::input(if answers == 0 {
        format!(
            "{name}: holds a started session (no answers yet); pass --resume to continue it, \
             or give another --out"
        )
    } else {
        format!(
            "{name}: already holds {answers} answers; pass --resume to continue them, or give \
             another --out"
        )
    })
}

/// Completes a torn last line that is a whole line, or cuts it off: returns the entries and
/// whether the file has its header.
fn repair_torn(
    file: &mut File,
    name: &str,
    journal: Journal,
) -> Result<(SavedEntries, bool), CliError> {
    let fail = |e: std::io::Error| CliError::failure(format!("{name}: cannot repair: {e}"));
    let mut entries = journal.entries;
    let mut has_header = journal.has_header;
    let Some(torn) = &journal.torn else {
        return Ok((entries, has_header));
    };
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
    Ok((entries, has_header))
}
