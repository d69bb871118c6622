//! The error of every reader, the context that names one file in it, and the helpers that
//! format values for its messages.

use std::fmt;

/// A file that breaks a rule of `FORMATS.md`, or cannot be read.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct InputError {
    /// The file, as the user named it.
    pub file: String,
    /// The field with its index, in the style of `FORMATS.md` (`transitions[3][1]`,
    /// `pairs[5].state`, `line 4`); empty when the error is about the file as a whole.
    pub field: String,
    /// What is wrong.
    pub message: String,
}

impl InputError {
    /// An error about `field` of `file`.
    pub fn new(
        file: impl Into<String>,
        field: impl Into<String>,
        message: impl Into<String>,
    ) -> Self {
        InputError {
            file: file.into(),
            field: field.into(),
            message: message.into(),
        }
    }
}

impl fmt::Display for InputError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.field.is_empty() {
            write!(f, "{}: {}", self.file, self.message)
        } else {
            write!(f, "{}: {}: {}", self.file, self.field, self.message)
        }
    }
}

impl std::error::Error for InputError {}

/// Builds errors that name one file.
#[derive(Clone, Copy)]
pub(super) struct ErrorContext<'a> {
    pub(super) file: &'a str,
}

impl ErrorContext<'_> {
    pub(super) fn err(&self, field: impl Into<String>, message: impl Into<String>) -> InputError {
        InputError::new(self.file, field, message)
    }
}

pub(super) fn fmt_f64(v: f64) -> String {
    if v != 0.0 && (v.abs() >= 1e16 || v.abs() < 1e-6) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// `s` in double quotes, escaped, cut to a readable length.
pub(super) fn quote(s: &str) -> String {
    const MAX: usize = 40;
    let mut cut: String = s.chars().take(MAX).collect();
    if cut.len() < s.len() {
        cut.push_str("...");
    }
    format!("{cut:?}")
}

pub(super) fn list_names(names: &[String]) -> String {
    const MAX: usize = 12;
    let mut out: Vec<String> = names.iter().take(MAX).map(|n| quote(n)).collect();
    if names.len() > MAX {
        out.push(format!("... ({} in all)", names.len()));
    }
    out.join(", ")
}
