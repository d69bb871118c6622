//! The host's layering rule (`docs/ARCHITECTURE.md`), checked on the source: nothing imports
//! `cli`, no command imports another command, no experiment imports another experiment or a
//! command, and the leaf modules import no command, no experiment and not `cli`.

use std::path::{Path, PathBuf};

const LEAVES: &[&str] = &[
    "errors",
    "setup",
    "model",
    "memory",
    "evaluation",
    "posterior_step",
    "rendering",
    "optimal",
    "priors",
    "criteria",
    "sampling",
    "rewards",
    "metrics",
    "output",
    "io",
];

fn src() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("src")
}

fn read(rel: &str) -> String {
    std::fs::read_to_string(src().join(rel)).unwrap()
}

fn modules_in(dir: &str) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(src().join(dir))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter_map(|n| n.strip_suffix(".rs").map(str::to_string))
        .filter(|n| n != "mod")
        .collect();
    names.sort();
    names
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
    for leaf in LEAVES {
        assert!(src().join(format!("{leaf}.rs")).is_file(), "{leaf}.rs");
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
    let mut files = vec!["cli.rs".to_string()];
    files.extend(LEAVES.iter().map(|l| format!("{l}.rs")));
    files.extend(
        modules_in("commands")
            .iter()
            .map(|c| format!("commands/{c}.rs")),
    );
    files.push("commands/mod.rs".into());
    files.extend(
        modules_in("experiments")
            .iter()
            .map(|e| format!("experiments/{e}.rs")),
    );
    files.push("experiments/mod.rs".into());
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
        let f = format!("commands/{c}.rs");
        for p in paths(&read(&f)) {
            assert!(
                !p.starts_with("super::") && p != "crate::commands",
                "{f} names {p}"
            );
        }
    }
}

#[test]
fn experiments_use_only_common_and_the_leaves() {
    for e in modules_in("experiments") {
        let f = format!("experiments/{e}.rs");
        for p in paths(&read(&f)) {
            let allowed = match p.split_once("::") {
                Some(("super", m)) => e != "common" && m == "common",
                Some(("crate", m)) => LEAVES.contains(&m),
                _ => false,
            };
            assert!(allowed, "{f} names {p}");
        }
    }
}

#[test]
fn leaves_import_no_command_experiment_or_cli() {
    for leaf in LEAVES {
        let f = format!("{leaf}.rs");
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

/// Every `.rs` file under `src/`, relative to it.
fn all_sources() -> Vec<String> {
    let mut files = vec!["cli.rs".to_string(), "lib.rs".into(), "main.rs".into()];
    files.extend(LEAVES.iter().map(|l| format!("{l}.rs")));
    for dir in ["commands", "experiments"] {
        files.push(format!("{dir}/mod.rs"));
        files.extend(modules_in(dir).iter().map(|m| format!("{dir}/{m}.rs")));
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
