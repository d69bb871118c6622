//! Readers and writers of the file formats of `FORMATS.md`: the MDP file
//! (`active-irl/mdp-v1`, JSON) and the demonstration file (`active-irl/demo-v1`, JSON or CSV).
//!
//! Every reader validates every rule of the format and reports the first broken one as an
//! [`InputError`] that names the file, the field (with its index, e.g. `transitions[3][1][0]`)
//! and what is wrong. No input, however malformed, makes a reader panic, and no reader
//! allocates from a count it has not checked against the data actually present.
//!
//! The JSON is first read into a small tree of our own (not `serde_json::Value`) so that a
//! repeated key in an object is reported instead of silently overwritten; an MDP file's
//! `transitions` beside it, their `[next, p]` pairs in 16 bytes each (`json_transitions`).
//!
//! The files of this module, each private behind the re-exports below:
//! - `error`: [`InputError`], the context that names one file in it, the message helpers;
//! - `limits`: which inputs are read (regular files and pipes) and up to what size;
//! - `mdp_file`: [`MdpFile`] and its reward, features and grid, with their accessors;
//! - `mdp_parts`: [`MdpParts`] and the one check that turns them into an [`MdpFile`];
//! - `padded`: the core's padded layout of a file's transitions;
//! - `mdp_reader`, `mdp_writer`: the MDP file's JSON, read and written, `mdp_transitions`:
//!   the reader of its transitions, and [`TransitionRows`], the same checks on rows that a
//!   program gives;
//! - `demo`, `csv_lines`: the demonstration file (JSON or CSV) and the CSV lines it shares
//!   with the answer journal;
//! - `state_names`: what a state is called, the lookup of a state by index or name, and the
//!   label the text outputs show (`7 (2,1)`);
//! - `journal`: the answer journal of `active --out`;
//! - `json`: the JSON tree that keeps repeated keys, and the checks of its values;
//!   `json_transitions`: the MDP file's JSON with its transitions' pairs held compactly.

mod chunked;
mod csv_lines;
mod demo;
mod error;
mod journal;
mod json;
mod json_transitions;
mod limits;
mod mdp_file;
mod mdp_parts;
mod mdp_reader;
mod mdp_transitions;
mod mdp_writer;
mod padded;
mod state_names;

pub use demo::{demo_csv_line, demo_to_json_value, parse_demo, read_demo};
pub use error::InputError;
pub use journal::{Journal, JournalEntry, RETRACT_LINE, TornLine, parse_journal};
pub use limits::{
    DEFAULT_MAX_INPUT_BYTES, file_kind, max_input_bytes, open_input, read_limited,
    set_max_input_bytes,
};
pub use mdp_file::{Features, Grid, MdpFile, RewardData};
pub use mdp_parts::MdpParts;
pub use mdp_reader::{parse_mdp, read_mdp};
pub use mdp_transitions::{CsrArrays, TransitionRows};
pub use state_names::StateLookup;

use error::{ErrorContext, fmt_f64, list_names, quote};

/// The `format` string of an MDP file.
pub const MDP_FORMAT: &str = "active-irl/mdp-v1";
/// The `format` string of a demonstration file.
pub const DEMO_FORMAT: &str = "active-irl/demo-v1";
/// The header line of a CSV demonstration, with its newline.
pub const DEMO_CSV_HEADER: &str = "state,action\n";
/// How far the probabilities of one transition list may sum away from one (in `f64`).
pub const PROBABILITY_SUM_TOLERANCE: f64 = 1e-6;

#[cfg(test)]
mod tests;
