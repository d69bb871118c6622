//! The lines of a CSV demonstration or answer journal: the `state,action` header, then one
//! pair (or, in a journal, `retract`) per line.

use active_irl_core::Pair;

use super::json::strip_bom;
use super::state_names::StateLookup;
use super::{ErrorContext, InputError, JournalEntry, MdpFile, RETRACT_LINE, list_names, quote};

pub(super) fn header_ok(line: &str) -> bool {
    let mut cols = line.split(',').map(str::trim);
    (cols.next(), cols.next(), cols.next()) == (Some("state"), Some("action"), None)
}

/// One line after the header, or what is wrong with it (without the file and line).
pub(super) fn parse_entry(line: &str, mdp: &MdpFile) -> Result<JournalEntry, String> {
    parse_entry_with(line, mdp, &StateLookup::new(mdp))
}

/// [`parse_entry`] with the file's state lookup built once. The state is the text before the
/// line's last comma (a state name may hold commas, `(2,1),E`), by index or by name.
fn parse_entry_with(
    line: &str,
    mdp: &MdpFile,
    states: &StateLookup<'_>,
) -> Result<JournalEntry, String> {
    if line == RETRACT_LINE.trim() {
        return Ok(JournalEntry::Retract);
    }
    let (state, action) = match line.rsplit_once(',') {
        Some((state, _)) if state.contains(',') && !states.names_hold_commas() => None,
        split => split,
    }
    .ok_or_else(|| format!("expected `state,action`, found {}", quote(line)))?;
    let (state, action) = (state.trim(), action.trim());
    let state = states.find(state)?;
    let action = mdp.action_index(action).ok_or_else(|| {
        format!(
            "unknown action {} (actions: {}; or an index below {})",
            quote(action),
            list_names(&mdp.actions),
            mdp.num_actions()
        )
    })?;
    Ok(JournalEntry::Answer(Pair { state, action }))
}

/// The CSV lines: the header, then one entry per line (`retract` only when `journal`), blank
/// lines only at the end.
pub(super) fn parse_csv_lines(
    context: ErrorContext<'_>,
    bytes: &[u8],
    mdp: &MdpFile,
    journal: bool,
) -> Result<Vec<(usize, JournalEntry)>, InputError> {
    let bytes = strip_bom(bytes);
    let text = std::str::from_utf8(bytes).map_err(|e| {
        let line = 1 + bytes[..e.valid_up_to()]
            .iter()
            .filter(|&&b| b == b'\n')
            .count();
        context.err(format!("line {line}"), "not valid UTF-8")
    })?;
    let mut lines = text.split('\n').enumerate().map(|(i, l)| (i + 1, l.trim()));

    // The header: the first line that is not blank.
    let mut header = None;
    for (n, line) in lines.by_ref() {
        if !line.is_empty() {
            header = Some((n, line));
            break;
        }
    }
    let Some((n, line)) = header else {
        return Err(context.err("", "empty file; expected a CSV header line `state,action`"));
    };
    if !header_ok(line) {
        return Err(context.err(
            format!("line {n}"),
            format!("expected the header `state,action`, found {}", quote(line)),
        ));
    }

    let states = StateLookup::new(mdp);
    let mut entries = Vec::new();
    let mut blank: Option<usize> = None;
    for (n, line) in lines {
        if line.is_empty() {
            blank.get_or_insert(n);
            continue;
        }
        if let Some(b) = blank {
            return Err(context.err(
                format!("line {b}"),
                "blank line between pairs (only trailing blank lines are allowed)",
            ));
        }
        let entry = parse_entry_with(line, mdp, &states)
            .map_err(|m| context.err(format!("line {n}"), m))?;
        if entry == JournalEntry::Retract && !journal {
            return Err(context.err(
                format!("line {n}"),
                "`retract` belongs to answer files of `active --out`, not to demonstrations; \
                 drop the line and the answer before it",
            ));
        }
        entries.push((n, entry));
    }
    Ok(entries)
}
