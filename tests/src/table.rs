//! Tables of error cases: one row a case (a name, an input, the expected error), run by one
//! loop that names every failing case.

use std::any::Any;
use std::panic::{AssertUnwindSafe, catch_unwind};

use serde_json::Value;

/// A row of a table, known by its name.
pub trait Named {
    /// The case's name, as failures report it.
    fn name(&self) -> &str;
}

/// Runs `check` on every case and fails once at the end, naming each case whose check
/// panicked, with its message (one failing case does not hide the others).
pub fn for_each_case<C: Named>(cases: &[C], check: impl Fn(&C)) {
    assert!(!cases.is_empty(), "an empty table checks nothing");
    let failed: Vec<String> = cases
        .iter()
        .filter_map(|case| {
            let outcome = catch_unwind(AssertUnwindSafe(|| check(case)));
            outcome
                .err()
                .map(|payload| format!("{}: {}", case.name(), panic_message(payload.as_ref())))
        })
        .collect();
    assert!(
        failed.is_empty(),
        "{} of {} cases failed:\n{}",
        failed.len(),
        cases.len(),
        failed.join("\n")
    );
}

fn panic_message(payload: &(dyn Any + Send)) -> &str {
    if let Some(s) = payload.downcast_ref::<String>() {
        s
    } else if let Some(s) = payload.downcast_ref::<&str>() {
        s
    } else {
        "(a panic without a message)"
    }
}

/// What a case feeds a reader.
#[derive(Clone, Copy)]
pub enum Input {
    /// The base document, edited.
    Edit(fn(&mut Value)),
    /// The base document's compact JSON text, rewritten (for numbers a `Value` cannot hold).
    Text(fn(String) -> String),
    /// These bytes, whatever the base.
    Raw(&'static [u8]),
}

impl Input {
    /// The bytes of this input over `base`.
    pub fn bytes(&self, base: &Value) -> Vec<u8> {
        match self {
            Input::Edit(edit) => {
                let mut v = base.clone();
                edit(&mut v);
                serde_json::to_vec(&v).expect("a Value serialises")
            }
            Input::Text(rewrite) => {
                rewrite(serde_json::to_string(base).expect("a Value serialises")).into_bytes()
            }
            Input::Raw(bytes) => bytes.to_vec(),
        }
    }
}

/// One rule of a file format: an input that breaks it and what the error must say.
#[derive(Clone, Copy)]
pub struct Rule {
    /// The case's name (a file-name-safe word: the CLI tests name their files by it).
    pub name: &'static str,
    /// The input.
    pub input: Input,
    /// The field the error names (`""`: none, the error is about the file as a whole, e.g. a
    /// JSON syntax error). The CLI tests look for it on stderr.
    pub field: &'static str,
    /// Fragments the message must hold as well.
    pub says: &'static [&'static str],
}

/// A rule whose error names `field`.
pub const fn rule(name: &'static str, input: Input, field: &'static str) -> Rule {
    Rule {
        name,
        input,
        field,
        says: &[],
    }
}

impl Named for Rule {
    fn name(&self) -> &str {
        self.name
    }
}

impl Rule {
    /// The same rule, whose message must also hold every one of `says`.
    pub const fn says(self, says: &'static [&'static str]) -> Rule {
        Rule { says, ..self }
    }
}
