//! The host's layering rule (`docs/ARCHITECTURE.md`), checked on the source: nothing imports
//! `cli`, no command imports another command, no experiment imports another experiment or a
//! command, the learner imports only the leaves, and the leaf modules import no command, no
//! experiment, not the learner and not `cli`. A module is a file `x.rs` or a folder `x/`
//! (whose files name their siblings through `super::`).

use std::path::{Path, PathBuf};

const LEAVES: &[&str] = &[
    "errors",
    "flags",
    "starting_points",
    "model",
    "memory",
    "evaluation",
    "estimation",
    "rendering",
    "solving",
    "priors",
    "criteria",
    "sampling",
    "rewards",
    "metrics",
    "output",
    "io",
];

/// The layer between the commands and the leaves.
const LEARNER: &str = "learner";

fn src() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("src")
}

fn read(rel: &str) -> String {
    std::fs::read_to_string(src().join(rel)).unwrap()
}

/// The modules of `dir`: its `x.rs` files and its `x/` folders.
fn modules_in(dir: &str) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(src().join(dir))
        .unwrap()
        .map(|e| e.unwrap())
        .filter_map(|e| {
            let name = e.file_name().to_string_lossy().into_owned();
            if e.path().is_dir() {
                Some(name)
            } else {
                name.strip_suffix(".rs").map(str::to_string)
            }
        })
        .filter(|n| n != "mod")
        .collect();
    names.sort();
    names
}

/// The files of the module at `rel` (`x` for `x.rs`, or every file of the folder `x/`),
/// relative to `src/`; the folder's inner files after its `mod.rs`.
fn module_files(rel: &str) -> Vec<String> {
    let file = format!("{rel}.rs");
    if src().join(&file).is_file() {
        return vec![file];
    }
    let mut files = vec![format!("{rel}/mod.rs")];
    for inner in modules_in(rel) {
        files.extend(module_files(&format!("{rel}/{inner}")));
    }
    files
}

/// Whether a file is inside a module folder (where `super::` names a sibling).
fn is_inner(file: &str, module: &str) -> bool {
    file != format!("{module}.rs") && file != format!("{module}/mod.rs")
}

/// The `crate::` and `super::` paths a file names (imports, calls and doc links alike).
fn paths(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    for prefix in ["crate::", "super::", "active_irl::"] {
        let mut rest = text;
        while let Some(at) = rest.find(prefix) {
            let tail = &rest[at + prefix.len()..];
            let end = tail
                .find(|c: char| !(c.is_alphanumeric() || c == '_' || c == '#'))
                .unwrap_or(tail.len());
            out.push(format!("{prefix}{}", &tail[..end]));
            rest = &tail[end..];
        }
    }
    out
}

#[test]
fn the_leaf_and_command_modules_exist() {
    for leaf in LEAVES.iter().chain([&LEARNER]) {
        let (file, folder) = (src().join(format!("{leaf}.rs")), src().join(leaf));
        assert!(file.is_file() || folder.join("mod.rs").is_file(), "{leaf}");
    }
    assert_eq!(
        modules_in("commands"),
        [
            "active",
            "experiment",
            "generate",
            "loglik",
            "map",
            "posterior",
            "query",
            "solve"
        ]
    );
}

/// The files of the leaves, the learner, the commands and the experiments.
fn layered_sources() -> Vec<String> {
    let mut files: Vec<String> = LEAVES.iter().flat_map(|l| module_files(l)).collect();
    files.extend(module_files(LEARNER));
    for dir in ["commands", "experiments"] {
        files.push(format!("{dir}/mod.rs"));
        for m in modules_in(dir) {
            files.extend(module_files(&format!("{dir}/{m}")));
        }
    }
    files
}

#[test]
fn only_main_names_the_command_line() {
    let mut files = vec!["cli.rs".to_string()];
    files.extend(layered_sources());
    for f in files {
        let text = read(&f);
        let named: Vec<String> = paths(&text)
            .into_iter()
            .filter(|p| p.ends_with("::cli"))
            .collect();
        assert!(named.is_empty(), "{f} names {named:?}");
    }
}

#[test]
fn commands_do_not_import_each_other() {
    for c in modules_in("commands") {
        let module = format!("commands/{c}");
        for f in module_files(&module) {
            for p in paths(&read(&f)) {
                let sibling = p.starts_with("super::") && is_inner(&f, &module);
                assert!(
                    (sibling || !p.starts_with("super::")) && p != "crate::commands",
                    "{f} names {p}"
                );
            }
        }
    }
}

#[test]
fn experiments_use_only_common_the_learner_and_the_leaves() {
    for e in modules_in("experiments") {
        let module = format!("experiments/{e}");
        for f in module_files(&module) {
            for p in paths(&read(&f)) {
                let allowed = match p.split_once("::") {
                    Some(("super", m)) => is_inner(&f, &module) || (e != "common" && m == "common"),
                    Some(("crate", m)) => LEAVES.contains(&m) || m == LEARNER,
                    _ => false,
                };
                assert!(allowed, "{f} names {p}");
            }
        }
    }
}

#[test]
fn the_learner_uses_only_the_leaves() {
    for f in module_files(LEARNER) {
        for p in paths(&read(&f)) {
            let allowed = match p.split_once("::") {
                Some(("crate", m)) => LEAVES.contains(&m),
                Some(("super", _)) => is_inner(&f, LEARNER),
                _ => p.starts_with("active_irl::learner"),
            };
            assert!(allowed, "{f} names {p}");
        }
    }
}

#[test]
fn leaves_import_no_command_experiment_or_cli() {
    for leaf in LEAVES {
        for f in module_files(leaf) {
            for p in paths(&read(&f)) {
                let allowed = match p.split_once("::") {
                    Some(("crate", m)) => LEAVES.contains(&m),
                    Some(("super", _)) => true,
                    _ => false,
                };
                assert!(allowed, "{f} names {p}");
            }
        }
    }
}

/// Every `.rs` file under `src/` that belongs to a module, relative to it.
fn all_sources() -> Vec<String> {
    let mut files = vec!["cli.rs".to_string(), "lib.rs".into(), "main.rs".into()];
    files.extend(layered_sources());
    files
}

#[test]
fn every_write_is_fallible_no_print_macros() {
    let macros = ["println!", "print!", "eprintln!", "eprint!", "dbg!"];
    let files = all_sources();
    assert!(files.len() > 20, "{files:?}");
    for f in files {
        for (n, line) in read(&f).lines().enumerate() {
            let code = line.split("//").next().unwrap_or("");
            for m in macros {
                // `print!` is also the tail of `eprint!` and `println!`; match whole names.
                let found = code.match_indices(m).any(|(at, _)| {
                    !code[..at].ends_with(|c: char| c.is_alphanumeric() || c == '_')
                });
                assert!(!found, "{f}:{}: {m} (write through output.rs)", n + 1);
            }
        }
    }
}
