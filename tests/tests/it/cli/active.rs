//! The `active` command: a simulated expert, a person at the terminal (piped stdin), an
//! interrupted session resumed with every earlier answer intact, and determinism.

use std::ffi::OsStr;
use std::io::Write;
use std::process::{Output, Stdio};

use active_irl_tests::table::{Named, for_each_case};
use active_irl_tests::{assert_input_error, cli, fill_args, quadratic_files, run_ok, temp_dir};
use serde_json::Value;

fn run<S: AsRef<OsStr>>(args: &[S], stdin: &str) -> Output {
    let mut child = cli()
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // The child may stop reading early (an interrupted session): ignore a broken pipe.
    let _ = child.stdin.take().unwrap().write_all(stdin.as_bytes());
    child.wait_with_output().unwrap()
}

fn algorithm1<'a>(mdp: &'a str, demo: &'a str, out: &'a str, iterations: &'a str) -> Vec<&'a str> {
    vec![
        "active",
        mdp,
        "--demo",
        demo,
        "--algorithm",
        "1",
        "--iterations",
        iterations,
        "--model",
        "quadratic",
        "--bounds=-1,0,-1,1",
        "--eta",
        "500",
        "--samples",
        "100",
        "--delta",
        "0.05",
        "--burn-in",
        "200",
        "--seed",
        "4",
        "--out",
        out,
        "--json",
    ]
}

#[test]
fn a_simulated_expert_answers_the_quadratics_queries_with_its_greedy_actions() {
    let dir = temp_dir("active-target");
    let (mdp, demo) = quadratic_files(&dir);
    let out = dir.join("answers.csv").display().to_string();
    let mut args = algorithm1(&mdp, &demo, &out, "4");
    args.extend(["--target", mdp.as_str()]);
    let result = run(&args, "");
    assert!(
        result.status.success(),
        "{}",
        String::from_utf8_lossy(&result.stderr)
    );
    let v: Value = serde_json::from_slice(&result.stdout).unwrap();
    let iterations = v["iterations"].as_array().unwrap();
    assert_eq!(iterations.len(), 4);
    let first = iterations[0]["queries"][0].as_u64().unwrap();
    assert!(
        (3..=17).contains(&first),
        "first query strictly between the demonstrated regions: {first}"
    );
    for it in iterations {
        // A policy error is a whole number of the 21 states.
        let wrong = it["policy_error"].as_f64().unwrap() * 21.0;
        assert!((wrong - wrong.round()).abs() < 1e-4, "{wrong} of 21 states");
        assert!(it["solves"].as_u64().unwrap() > 0);
    }
    assert_eq!(v["demo_size"], 10);
    // Every answer is in the file, in order, and they are the target's greedy actions.
    let saved = std::fs::read_to_string(&out).unwrap();
    let lines: Vec<&str> = saved.lines().collect();
    assert_eq!(lines[0], "state,action");
    assert_eq!(lines.len(), 5);
    for (line, it) in lines[1..].iter().zip(iterations) {
        let (state, action) = line.split_once(',').unwrap();
        assert_eq!(
            state.parse::<u64>().unwrap(),
            it["queries"][0].as_u64().unwrap()
        );
        let x = -1.0 + 0.1 * state.parse::<f64>().unwrap();
        let optimal = if x < 0.149 { "r" } else { "l" };
        assert_eq!(action, optimal, "answer for x = {x}");
    }
}

#[test]
fn human_expert_interrupted_and_resumed_matches_an_uninterrupted_session() {
    let dir = temp_dir("active-human");
    let (mdp, demo) = quadratic_files(&dir);
    // The person answers like the optimal teacher: right of x = 0.15 go left, else right.
    let teacher = |state: u64| {
        if -1.0 + 0.1 * state as f64 > 0.149 {
            "l"
        } else {
            "r"
        }
    };

    // An uninterrupted session, answering each question as it is shown (we learn the
    // questions from the saved answers of a run with the simulated expert).
    let reference_out = dir.join("reference.csv").display().to_string();
    let mut args = algorithm1(&mdp, &demo, &reference_out, "4");
    args.extend(["--target", mdp.as_str()]);
    assert!(run(&args, "").status.success());
    let reference = std::fs::read_to_string(&reference_out).unwrap();
    let states: Vec<u64> = reference
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap().parse().unwrap())
        .collect();
    let answers: Vec<&str> = states.iter().map(|&s| teacher(s)).collect();

    // The person: a typo first (asked again), then two answers, then the session ends.
    let out = dir.join("answers.csv").display().to_string();
    let mut args = algorithm1(&mdp, &demo, &out, "4");
    args.extend(["--expert", "human"]);
    let first = run(&args, &format!("up\n{}\n{}\n", answers[0], answers[1]));
    assert!(!first.status.success(), "an interrupted session fails");
    let stderr = String::from_utf8_lossy(&first.stderr);
    assert!(stderr.contains("not one of the actions"), "{stderr}");
    assert!(stderr.contains("--resume"), "{stderr}");
    assert!(first.stdout.is_empty(), "no partial result on stdout");
    let saved = std::fs::read_to_string(&out).unwrap();
    assert_eq!(
        saved.lines().count(),
        3,
        "both answers saved before the interruption: {saved}"
    );

    // Without --resume the file is not overwritten.
    let refused = run(&args, "");
    assert_eq!(refused.status.code(), Some(2));
    assert_eq!(std::fs::read_to_string(&out).unwrap(), saved);

    // Resumed: the earlier answers are replayed, the rest asked.
    args.push("--resume");
    let second = run(&args, &format!("{}\n{}\n", answers[2], answers[3]));
    assert!(
        second.status.success(),
        "{}",
        String::from_utf8_lossy(&second.stderr)
    );
    let all = std::fs::read_to_string(&out).unwrap();
    assert!(all.starts_with(&saved), "earlier answers intact");
    assert_eq!(
        all, reference,
        "the same questions and answers as the uninterrupted session"
    );
    let v: Value = serde_json::from_slice(&second.stdout).unwrap();
    assert_eq!(v["demo_size"], 10);
    assert!(v["policy_error"].is_null(), "no target, no policy error");
}

#[test]
fn the_same_seed_asks_the_same_queries_and_another_seed_others() {
    let dir = temp_dir("active-seed");
    let grid = dir.join("grid.mdp.json");
    let out = run_ok(&[
        "gen",
        "gridworld",
        "--width",
        "5",
        "--height",
        "5",
        "--reward",
        "goal",
        "--goal",
        "3,3",
    ]);
    std::fs::write(&grid, &out.stdout).unwrap();
    let grid = grid.display().to_string();
    let run_seed = |seed: &str, name: &str| {
        let answers = dir.join(name).display().to_string();
        let args = [
            "active",
            grid.as_str(),
            "--algorithm",
            "2",
            "--iterations",
            "3",
            "--queries-per-iter",
            "2",
            "--samples",
            "10",
            "--eta",
            "10",
            "--seed",
            seed,
            "--target",
            grid.as_str(),
            "--out",
            answers.as_str(),
            "--json",
        ];
        let o = run(&args, "");
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let v: Value = serde_json::from_slice(&o.stdout).unwrap();
        v["iterations"]
            .as_array()
            .unwrap()
            .iter()
            .map(|it| it["queries"].clone())
            .collect::<Vec<_>>()
    };
    let a = run_seed("1", "a.csv");
    let b = run_seed("1", "b.csv");
    let c = run_seed("2", "c.csv");
    assert_eq!(a, b);
    assert_ne!(a, c);
}

/// A bad `active` command line: exit code 2 and stderr naming the flags.
struct BadFlags {
    name: &'static str,
    /// The arguments before `extra`, with `{mdp}`, `{demo}` and `{out}` filled in.
    base: &'static [&'static str],
    extra: &'static [&'static str],
    names: &'static [&'static str],
}

const fn bad(
    name: &'static str,
    base: &'static [&'static str],
    extra: &'static [&'static str],
    names: &'static [&'static str],
) -> BadFlags {
    BadFlags {
        name,
        base,
        extra,
        names,
    }
}

/// Algorithm 2 with a demonstration and a target.
const TARGET: &[&str] = &[
    "active",
    "{mdp}",
    "--demo",
    "{demo}",
    "--algorithm",
    "2",
    "--target",
    "{mdp}",
    "--out",
    "{out}",
];
/// Neither `--target` nor `--expert`.
const NO_EXPERT: &[&str] = &["active", "{mdp}", "--algorithm", "1", "--out", "{out}"];

impl Named for BadFlags {
    fn name(&self) -> &str {
        self.name
    }
}

#[rustfmt::skip]
const BAD_FLAGS: &[BadFlags] = &[
    bad("queries_per_iter_0", TARGET, &["--queries-per-iter", "0"], &["--queries-per-iter"]),
    bad("samples_0",          TARGET, &["--samples", "0"], &["--samples"]),
    bad("bins_0",             TARGET, &["--bins", "0"], &["--bins"]),
    bad("algorithm_3",        TARGET, &["--algorithm", "3"], &["--algorithm"]),
    bad("radius_negative",    TARGET, &["--radius", "-1"], &["--radius"]),
    bad("no_expert",          NO_EXPERT, &[], &["--target", "--expert"]),
];

#[test]
fn bad_flags_exit_2_naming_the_flag() {
    let dir = temp_dir("active-bad-flags");
    let (mdp, demo) = quadratic_files(&dir);
    let out = dir.join("bad.csv").display().to_string();
    let vars = [
        ("{mdp}", mdp.as_str()),
        ("{demo}", demo.as_str()),
        ("{out}", out.as_str()),
    ];
    for_each_case(BAD_FLAGS, |c| {
        let args = fill_args(&[c.base, c.extra].concat(), &vars);
        assert_input_error(&run(&args, ""), &format!("{args:?}"), c.names);
    });
}
