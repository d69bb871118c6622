//! One vocabulary across the commands: every command's and subcommand's `--help` names no
//! Rust item, every flag takes a negative value up to its own check, `--algorithm` (with
//! its hidden alias `--method`) and the shared defaults on `posterior`, `query` and
//! `active`, and the input-size flag only on the commands that read files.

use active_irl_tests::{assert_input_error, run_cli, run_ok, temp_dir};

/// The help of `active-irl` followed by `path`.
fn help(path: &[&str]) -> String {
    let mut args: Vec<&str> = path.to_vec();
    args.push("--help");
    String::from_utf8(run_ok(&args).stdout).unwrap()
}

/// The subcommands a help text lists (its `Commands:` section, `help` left out).
fn subcommands(help: &str) -> Vec<String> {
    help.lines()
        .skip_while(|l| !l.starts_with("Commands:"))
        .skip(1)
        .take_while(|l| l.starts_with("  "))
        .filter_map(|l| l.split_whitespace().next())
        .filter(|&name| name != "help")
        .map(str::to_string)
        .collect()
}

/// Every command path (`[]`, `["solve"]`, `["experiment", "compare"]`, ...) with its help.
fn every_help() -> Vec<(Vec<String>, String)> {
    let mut found = Vec::new();
    let mut todo = vec![Vec::<String>::new()];
    while let Some(path) = todo.pop() {
        let refs: Vec<&str> = path.iter().map(String::as_str).collect();
        let text = help(&refs);
        for sub in subcommands(&text) {
            let mut next = path.clone();
            next.push(sub);
            todo.push(next);
        }
        found.push((path, text));
    }
    found
}

/// Output fields that help texts may name in backticks although they are snake_case.
const OUTPUT_FIELDS: &[&str] = &["solve_seconds"];

/// Why a backticked span names a Rust item, if it does: a path (`a::b`), a snake_case
/// identifier that is no output field (a function's or a field's name), a CamelCase
/// identifier (a type's), or a call `name()`.
fn rust_item(span: &str) -> Option<&'static str> {
    let ident = |s: &str| {
        !s.is_empty()
            && s.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
            && s.starts_with(|c: char| c.is_ascii_alphabetic())
    };
    let bare = span.strip_suffix("()").unwrap_or(span);
    if span.contains("::") {
        return Some("a Rust path");
    }
    if span.ends_with("()") && ident(bare) {
        return Some("a function call");
    }
    if ident(bare) && bare.contains('_') && !OUTPUT_FIELDS.contains(&bare) {
        return Some("a snake_case identifier");
    }
    let capitals = bare.chars().filter(char::is_ascii_uppercase).count();
    let lower = bare.chars().any(|c| c.is_ascii_lowercase());
    if ident(bare) && capitals >= 2 && lower && bare.starts_with(|c: char| c.is_ascii_uppercase()) {
        return Some("a CamelCase type name");
    }
    None
}

#[test]
fn no_help_text_names_a_rust_item() {
    let helps = every_help();
    let names: Vec<String> = helps.iter().map(|(p, _)| p.join(" ")).collect();
    for expected in [
        "solve",
        "posterior",
        "query",
        "active",
        "gen gridworld",
        "experiment merge",
    ] {
        assert!(
            names.iter().any(|n| n == expected),
            "{expected} in {names:?}"
        );
    }
    for (path, text) in &helps {
        let command = format!("active-irl {} --help", path.join(" "));
        for bad in ["::", "[`", " fn ", "Self"] {
            assert!(!text.contains(bad), "{command}: {bad:?} in\n{text}");
        }
        for (i, span) in text.split('`').enumerate() {
            if i % 2 == 1
                && let Some(why) = rust_item(span)
            {
                panic!("{command}: `{span}` is {why}:\n{text}");
            }
        }
    }
}

/// The flags of a help text that take a value.
fn value_flags(help: &str) -> Vec<String> {
    help.lines()
        .filter_map(|l| {
            let l = l.trim_start();
            let l = l.strip_prefix("-h, ").unwrap_or(l);
            let (flag, rest) = l.split_once(' ')?;
            (flag.starts_with("--") && rest.starts_with('<')).then(|| flag.to_string())
        })
        .collect()
}

#[test]
fn every_flag_takes_a_negative_value_up_to_its_own_check() {
    let dir = temp_dir("vocabulary-negative");
    let missing = dir.join("none.mdp.json").display().to_string();
    for (path, text) in every_help() {
        let usage = text.lines().find(|l| l.starts_with("Usage:")).unwrap_or("");
        if usage.contains("<COMMAND>") {
            continue;
        }
        // The positional arguments (the `Arguments:` section): files that do not exist.
        let positional = text
            .lines()
            .skip_while(|l| !l.starts_with("Arguments:"))
            .skip(1)
            .take_while(|l| !l.is_empty())
            .filter(|l| l.trim_start().starts_with('<'))
            .count();
        for flag in value_flags(&text) {
            if flag == "--out" {
                continue; // a folder: the command would run
            }
            let mut args: Vec<String> = path.clone();
            args.extend((0..positional).map(|_| missing.clone()));
            // A negative value, then an extra argument that stops every command before it runs
            // (`experiment merge` takes it for a shard file, which does not exist).
            args.extend([flag.clone(), "-0.5".to_string(), "EXTRA".to_string()]);
            let out = run_cli(&args);
            let stderr = String::from_utf8_lossy(&out.stderr);
            assert_eq!(out.status.code(), Some(2), "{args:?}: {stderr}");
            assert!(
                !stderr.contains("unexpected argument '-"),
                "{args:?}: the negative value was taken for a flag: {stderr}"
            );
        }
    }
}

#[test]
fn negative_numbers_reach_the_range_checks() {
    let dir = temp_dir("vocabulary-range");
    let grid = run_ok(&[
        "gen",
        "gridworld",
        "--width",
        "3",
        "--height",
        "3",
        "--reward",
        "goal",
        "--goal",
        "2,2",
    ]);
    let mdp = dir.join("grid.mdp.json");
    std::fs::write(&mdp, &grid.stdout).unwrap();
    let demo = dir.join("demo.csv");
    std::fs::write(&demo, "state,action\n0,E\n").unwrap();
    let (mdp, demo) = (mdp.display().to_string(), demo.display().to_string());
    let out = dir.join("answers.csv").display().to_string();
    let cases: &[(&[&str], &str)] = &[
        (
            &[
                "gen",
                "gridworld",
                "--width",
                "3",
                "--height",
                "3",
                "--gamma",
                "-0.5",
            ],
            "--gamma",
        ),
        (
            &[
                "gen",
                "gridworld",
                "--width",
                "3",
                "--height",
                "3",
                "--slip",
                "-0.1",
            ],
            "--slip",
        ),
        (&["map", &mdp, &demo, "--eta", "-1"], "--eta"),
        (&["map", &mdp, &demo, "--tolerance", "-1"], "--tolerance"),
        (&["solve", &mdp, "--threads", "-2"], "--threads"),
        (&["loglik", &mdp, &demo, "--eta", "-2"], "--eta"),
        (&["posterior", &mdp, &demo, "--samples", "-3"], "--samples"),
        (&["query", &mdp, &demo, "--count", "-1"], "--count"),
        (
            &["query", &mdp, &demo, "--count", "1", "--alpha", "-0.5"],
            "--alpha",
        ),
        (
            &[
                "active",
                &mdp,
                "--target",
                &mdp,
                "--out",
                &out,
                "--expert-eta",
                "-2",
            ],
            "--expert-eta",
        ),
        (&["experiment", "gridworld", "--eta", "-1"], "--eta"),
    ];
    for (args, flag) in cases {
        let result = run_cli(args);
        assert_input_error(&result, flag, &[flag]);
        let stderr = String::from_utf8_lossy(&result.stderr);
        assert!(stderr.starts_with("active-irl: "), "{args:?}: {stderr}");
    }
}

#[test]
fn posterior_query_and_active_share_the_algorithm_flag_and_the_defaults() {
    let dir = temp_dir("vocabulary-defaults");
    let grid = run_ok(&[
        "gen",
        "gridworld",
        "--width",
        "3",
        "--height",
        "3",
        "--reward",
        "goal",
        "--goal",
        "2,2",
    ]);
    let mdp = dir.join("grid.mdp.json");
    std::fs::write(&mdp, &grid.stdout).unwrap();
    let demo = dir.join("demo.csv");
    std::fs::write(&demo, "state,action\n0,E\n1,N\n").unwrap();
    let (mdp, demo) = (mdp.display().to_string(), demo.display().to_string());
    let text = |args: &[&str]| String::from_utf8(run_ok(args).stdout).unwrap();
    for command in ["posterior", "query"] {
        let count: &[&str] = if command == "query" {
            &["--count", "1"]
        } else {
            &[]
        };
        let with = |extra: &[&str]| {
            let mut args = vec![command, &mdp, &demo];
            args.extend_from_slice(count);
            args.extend_from_slice(extra);
            text(&args)
        };
        // `active`'s defaults: Algorithm 2, `--eta 5 --bounds 0,1 --samples 100 --seed 0`.
        let defaults = with(&[]);
        let spelled = with(&[
            "--algorithm",
            "2",
            "--eta",
            "5",
            "--bounds",
            "0,1",
            "--samples",
            "100",
            "--seed",
            "0",
        ]);
        assert_eq!(defaults, spelled, "{command}");
        assert!(
            defaults.starts_with("posterior by local: 100 samples"),
            "{defaults}"
        );
        // `--method` and the values `mcmc` and `local` stay as hidden aliases.
        let one = with(&["--algorithm", "1", "--samples", "5"]);
        assert_eq!(
            one,
            with(&["--method", "mcmc", "--samples", "5"]),
            "{command}"
        );
        assert_eq!(
            one,
            with(&["--algorithm", "mcmc", "--samples", "5"]),
            "{command}"
        );
        assert!(one.starts_with("posterior by mcmc"), "{one}");
        let help = help(&[command]);
        assert!(help.contains("--algorithm <ALGORITHM>"), "{help}");
        assert!(!help.contains("--method"), "{help}");
    }
    let active = help(&["active"]);
    assert!(active.contains("[default: 2]"), "{active}");
    // The input-size flag: on the commands that read files, not on `gen`.
    let out = run_cli(&["solve", &mdp, "--max-input-bytes", "10"]);
    assert_input_error(&out, "limit", &["--max-input-bytes", "10 bytes"]);
    let out = run_cli(&["gen", "chain", "--states", "3", "--max-input-bytes", "10"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(!help(&["gen", "chain"]).contains("--max-input-bytes"));
    assert!(help(&["posterior"]).contains("--max-input-bytes"));
}

#[test]
fn one_iteration_is_singular_and_a_human_session_prints_its_final_map_once() {
    let dir = temp_dir("vocabulary-human");
    let grid = run_ok(&[
        "gen",
        "gridworld",
        "--width",
        "3",
        "--height",
        "3",
        "--reward",
        "goal",
        "--goal",
        "2,2",
    ]);
    let mdp = dir.join("grid.mdp.json");
    std::fs::write(&mdp, &grid.stdout).unwrap();
    let mdp = mdp.display().to_string();
    let out = dir.join("answers.csv").display().to_string();
    let mut child = active_irl_tests::cli()
        .args([
            "active",
            &mdp,
            "--iterations",
            "1",
            "--samples",
            "10",
            "--expert",
            "human",
            "--out",
            &out,
        ])
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    use std::io::Write;
    // An old binary may stop before it reads: ignore a broken pipe.
    let _ = child.stdin.take().unwrap().write_all(b"E\n");
    let result = child.wait_with_output().unwrap();
    let stdout = String::from_utf8(result.stdout).unwrap();
    let stderr = String::from_utf8(result.stderr).unwrap();
    assert!(stdout.contains("\n1 iteration, 1 pairs"), "{stdout}");
    // The final map: on stdout with the result, not again on stderr.
    let end = stderr.rsplit("final policy").next().unwrap();
    assert!(!end.contains('>') && !end.contains('^'), "{stderr}");
    let rows = stdout.lines().filter(|l| l.starts_with(' ')).count();
    assert_eq!(rows, 3, "{stdout}");
}
