//! The answer journal of `active --out`: a CSV demonstration with `retract` lines, read back
//! after a crash.

use active_irl_core::Pair;

use super::csv_lines::{header_ok, parse_csv_lines, parse_entry};
use super::json::strip_bom;
use super::{ErrorContext, InputError, MdpFile};

/// One line of an answer journal after its header.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JournalEntry {
    /// An answer `state,action`.
    Answer(Pair),
    /// `retract`: the answer before it (of the same batch of questions) is taken back.
    Retract,
}

/// The line of an answer journal that takes back the answer before it.
pub const RETRACT_LINE: &str = "retract\n";

/// An answer journal (`active --out`), read: the CSV demonstration format plus `retract`
/// lines, and the torn last line a crash mid-write leaves (the bytes after the last newline).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Journal {
    /// Whether the file has its header line (complete).
    pub has_header: bool,
    /// The complete lines after the header: the 1-based line number and the entry.
    pub entries: Vec<(usize, JournalEntry)>,
    /// The bytes after the last newline, when there are any.
    pub torn: Option<TornLine>,
}

/// The last line of a journal when it has no newline.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TornLine {
    /// Its 1-based line number.
    pub line: usize,
    /// Its text (lossy UTF-8).
    pub text: String,
    /// Where the line starts: the length of the file without it.
    pub offset: u64,
    /// What it reads as, when it is a whole line: `Some(None)` for the header, `Some(Some(e))`
    /// for an entry; `None` when it does not parse (it is cut off).
    pub parsed: Option<Option<JournalEntry>>,
}

impl Journal {
    /// The answers that stand after the retractions, in order.
    pub fn answers(&self) -> Vec<Pair> {
        let mut out = Vec::new();
        for (_, entry) in &self.entries {
            match entry {
                JournalEntry::Answer(p) => out.push(*p),
                JournalEntry::Retract => {
                    out.pop();
                }
            }
        }
        out
    }
}

/// Reads an answer journal against `mdp`: the complete lines must be a CSV demonstration
/// whose lines may also be `retract`; the last line, when it has no newline, is returned
/// apart ([`Journal::torn`]) for the caller to complete or cut off. An empty file (or one of
/// whitespace only) is an empty journal without a header. `file` names it in errors.
pub fn parse_journal(file: &str, bytes: &[u8], mdp: &MdpFile) -> Result<Journal, InputError> {
    let context = ErrorContext { file };
    if strip_bom(bytes).iter().find(|b| !b.is_ascii_whitespace()) == Some(&b'{') {
        return Err(context.err(
            "",
            "holds JSON; an answer file is CSV (`state,action` lines): give another --out",
        ));
    }
    let complete = bytes
        .iter()
        .rposition(|&b| b == b'\n')
        .map_or(0, |at| at + 1);
    let (head, tail) = bytes.split_at(complete);
    let line = 1 + head.iter().filter(|&&b| b == b'\n').count();
    let has_header = head.iter().any(|b| !b.is_ascii_whitespace());
    let entries = if has_header {
        parse_csv_lines(context, head, mdp, true)?
    } else {
        Vec::new()
    };
    let torn = (!tail.is_empty()).then(|| {
        let text = String::from_utf8_lossy(tail).into_owned();
        let parsed = if has_header {
            parse_entry(text.trim(), mdp).ok().map(Some)
        } else {
            header_ok(text.trim()).then_some(None)
        };
        TornLine {
            line,
            text,
            offset: complete as u64,
            parsed,
        }
    });
    Ok(Journal {
        has_header,
        entries,
        torn,
    })
}
