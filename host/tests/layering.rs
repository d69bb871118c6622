//! The host's layering rule (`docs/ARCHITECTURE.md`), checked on the source: nothing imports
//! `cli`, no command imports another command (the `experiment` command hands over to
//! `experiments`), no experiment imports another experiment or a
//! command, and the leaf modules import no command, no experiment and not `cli`.
//!
//! A module is a file `name.rs` or a folder `name/` (its `mod.rs` and every file below it).
//! The leaves are the modules `lib.rs` declares other than `cli`, `commands`, `experiments`
//! and `learner`.

use std::path::{Path, PathBuf};

const LAYERS: &[&str] = &["cli", "commands", "experiments", "learner"];

fn src() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("src")
}

fn read(rel: &str) -> String {
    std::fs::read_to_string(src().join(rel)).unwrap()
}

/// The modules `lib.rs` declares that are not a layer of their own.
fn leaves() -> Vec<String> {
    read("lib.rs")
        .lines()
        .filter_map(|l| l.strip_prefix("pub mod "))
        .filter_map(|l| l.strip_suffix(';'))
        .filter(|m| !LAYERS.contains(m))
        .map(str::to_string)
        .collect()
}

/// The modules of a folder: its files other than `mod.rs`, and its subfolders.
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
    names.dedup();
    names
}

/// Every `.rs` file under `dir` (relative to `src/`), depth first.
fn files_under(dir: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut entries: Vec<_> = std::fs::read_dir(src().join(dir))
        .unwrap()
        .map(|e| e.unwrap())
        .collect();
    entries.sort_by_key(|e| e.file_name());
    for e in entries {
        let rel = format!("{dir}/{}", e.file_name().to_string_lossy());
        if e.path().is_dir() {
            out.extend(files_under(&rel));
        } else if rel.ends_with(".rs") {
            out.push(rel);
        }
    }
    out
}

/// The files of module `name` in folder `dir` ("" for `src/`): `name.rs` and/or `name/**`.
fn module_files(dir: &str, name: &str) -> Vec<String> {
    let base = if dir.is_empty() {
        name.to_string()
    } else {
        format!("{dir}/{name}")
    };
    let mut files = Vec::new();
    if src().join(format!("{base}.rs")).is_file() {
        files.push(format!("{base}.rs"));
    }
    if src().join(&base).is_dir() {
        files.extend(files_under(&base));
    }
    assert!(!files.is_empty(), "module {base}: no file");
    files
}

/// How deep a file sits inside its module's folder: 0 for `name.rs` and `name/mod.rs`, 1 for
/// `name/part.rs` or `name/part/mod.rs`, and so on.
fn depth_in_module(file: &str, module_root: &str) -> usize {
    let inner = file.strip_prefix(module_root).unwrap_or("");
    let inner = inner.trim_start_matches('/');
    let parts: Vec<&str> = inner.split('/').filter(|p| !p.is_empty()).collect();
    match parts.last() {
        None => 0,
        Some(&"mod.rs") => parts.len() - 1,
        Some(_) => parts.len(),
    }
}

/// The paths a file names that start with `crate::`, `super::` or `active_irl::` (imports,
/// calls and doc links alike), as their segments.
fn paths(text: &str) -> Vec<Vec<String>> {
    let mut out = Vec::new();
    for prefix in ["crate::", "super::", "active_irl::"] {
        let mut rest = text;
        while let Some(at) = rest.find(prefix) {
            let before = &rest[..at];
            let tail = &rest[at..];
            let end = tail
                .find(|c: char| !(c.is_alphanumeric() || c == '_' || c == ':'))
                .unwrap_or(tail.len());
            rest = &tail[end.max(prefix.len())..];
            if before.ends_with("::") || before.ends_with(|c: char| c.is_alphanumeric()) {
                continue; // the tail of a longer path, counted from its start
            }
            let segments = tail[..end]
                .split("::")
                .filter(|s| !s.is_empty())
                .map(str::to_string)
                .collect();
            out.push(segments);
        }
    }
    out
}

/// The module a path reaches from a file `depth` levels inside module `own` of the folder
/// `parent` (`super` climbs one level each): `Some((folder level, module))`, where folder
/// level 0 is the file's own module, 1 the folder holding `own` (`parent`), 2 the crate root
/// when `parent` is a layer.
fn reached(path: &[String], depth: usize) -> (usize, Option<String>) {
    match path.first().map(String::as_str) {
        Some("crate") | Some("active_irl") => (usize::MAX, path.get(1).cloned()),
        Some("super") => {
            let ups = path.iter().take_while(|s| *s == "super").count();
            let next = path.get(ups).cloned();
            if ups <= depth {
                (0, next)
            } else {
                (ups - depth, next)
            }
        }
        _ => (0, None),
    }
}

#[test]
fn the_layers_and_the_commands_exist() {
    let leaves = leaves();
    for leaf in ["errors", "io", "output", "flags", "solving"] {
        assert!(leaves.iter().any(|l| l == leaf), "{leaf} in {leaves:?}");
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

#[test]
fn only_main_names_the_command_line() {
    for f in all_sources() {
        if f == "main.rs" || f == "lib.rs" {
            continue;
        }
        for p in paths(&read(&f)) {
            assert!(
                p.get(1).map(String::as_str) != Some("cli"),
                "{f} names {p:?}"
            );
        }
    }
}

#[test]
fn commands_do_not_import_each_other() {
    for c in modules_in("commands") {
        for f in module_files("commands", &c) {
            let depth = depth_in_module(&f, &format!("commands/{c}"));
            for p in paths(&read(&f)) {
                let (level, module) = reached(&p, depth);
                let allowed = match level {
                    0 => true,
                    usize::MAX => module.is_some_and(|m| m != "commands" && m != "cli"),
                    _ => false,
                };
                assert!(allowed, "{f} names {p:?}");
            }
        }
    }
}

#[test]
fn experiments_use_only_common_the_learner_and_the_leaves() {
    let leaves = leaves();
    for e in modules_in("experiments") {
        for f in module_files("experiments", &e) {
            let depth = depth_in_module(&f, &format!("experiments/{e}"));
            for p in paths(&read(&f)) {
                let (level, module) = reached(&p, depth);
                let allowed = match level {
                    0 => true,
                    1 => e != "common" && module.as_deref() == Some("common"),
                    usize::MAX if module.as_deref() == Some("experiments") => {
                        e != "common" && p.get(2).map(String::as_str) == Some("common")
                    }
                    usize::MAX => module.is_some_and(|m| m == "learner" || leaves.contains(&m)),
                    _ => false,
                };
                assert!(allowed, "{f} names {p:?}");
            }
        }
    }
}

#[test]
fn the_learner_uses_only_the_leaves() {
    let leaves = leaves();
    for f in module_files("", "learner") {
        let depth = depth_in_module(&f, "learner");
        for p in paths(&read(&f)) {
            let (level, module) = reached(&p, depth);
            let allowed =
                level == 0 || module.is_some_and(|m| m == "learner" || leaves.contains(&m));
            assert!(allowed, "{f} names {p:?}");
        }
    }
}

#[test]
fn leaves_import_no_command_experiment_or_cli() {
    let leaves = leaves();
    for leaf in &leaves {
        for f in module_files("", leaf) {
            let depth = depth_in_module(&f, leaf);
            for p in paths(&read(&f)) {
                let (level, module) = reached(&p, depth);
                let allowed = match level {
                    0 => true,
                    _ => module.is_some_and(|m| leaves.contains(&m)),
                };
                assert!(allowed, "{f} names {p:?}");
            }
        }
    }
}

/// Every `.rs` file under `src/`, relative to it.
fn all_sources() -> Vec<String> {
    let mut files = vec!["cli.rs".to_string(), "lib.rs".into(), "main.rs".into()];
    files.extend(module_files("", "learner"));
    for leaf in leaves() {
        files.extend(module_files("", &leaf));
    }
    for dir in ["commands", "experiments"] {
        files.extend(files_under(dir));
    }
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
