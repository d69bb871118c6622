//! The CLI under hostile conditions and its messages: output to a closed pipe and
//! to a full disk, inputs that are devices or too large, a torn answer file, two sessions on
//! one file, answers left over on resume, the loop's loose numbers, the flags' messages, the
//! person's keys (any case, `?`, `u` and its replay), and outputs written whole or not at all.

use std::ffi::OsStr;
use std::io::Write;
use std::path::Path;
use std::process::{Child, Output, Stdio};
use std::time::{Duration, Instant};

use active_irl_tests::table::{Named, for_each_case};
use active_irl_tests::{assert_input_error, cli, run_cli, run_ok, temp_dir};
use serde_json::Value;

fn spawn<S: AsRef<OsStr>>(args: &[S]) -> Child {
    cli()
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the CLI starts")
}

/// Runs the CLI with `stdin` piped in.
fn run_with_stdin<S: AsRef<OsStr>>(args: &[S], stdin: &str) -> Output {
    let mut child = spawn(args);
    // The child may stop reading early: ignore a broken pipe.
    let _ = child
        .stdin
        .take()
        .expect("stdin")
        .write_all(stdin.as_bytes());
    child.wait_with_output().expect("the CLI ends")
}

fn stderr_of(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

fn no_panic(out: &Output, what: &str) {
    let err = stderr_of(out);
    assert!(!err.contains("panicked"), "{what}: {err}");
}

/// A 3 x 3 goal grid-world in `dir`.
fn grid(dir: &Path) -> String {
    let out = run_ok(&[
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
    let path = dir.join("grid.mdp.json");
    std::fs::write(&path, &out.stdout).unwrap();
    path.display().to_string()
}

/// `active` on `mdp` with Algorithm 2 and small settings, writing to `out`.
fn active_args(mdp: &str, out: &str, iterations: &str, queries: &str) -> Vec<String> {
    [
        "active",
        mdp,
        "--algorithm",
        "2",
        "--samples",
        "5",
        "--seed",
        "3",
        "--iterations",
        iterations,
        "--queries-per-iter",
        queries,
        "--out",
        out,
        "--json",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect()
}

fn with(mut args: Vec<String>, extra: &[&str]) -> Vec<String> {
    args.extend(extra.iter().map(|s| s.to_string()));
    args
}

fn json_of(out: &Output) -> Value {
    assert!(out.status.success(), "{}", stderr_of(out));
    serde_json::from_slice(&out.stdout).expect("stdout is JSON")
}

/// A reference run with the target as the simulated expert: its JSON and its answer file.
fn reference(dir: &Path, mdp: &str, name: &str, iterations: &str) -> (Value, String) {
    let out = dir.join(name).display().to_string();
    let v = json_of(&run_cli(&with(
        active_args(mdp, &out, iterations, "1"),
        &["--target", mdp],
    )));
    (v, std::fs::read_to_string(&out).unwrap())
}

// ---------------------------------------------------------------------------------------------
// Item 2: output

#[test]
fn a_closed_stdout_ends_quietly() {
    let dir = temp_dir("rel-closed-pipe");
    let mdp = grid(&dir);
    let out = dir.join("a.csv").display().to_string();
    let mut args = active_args(&mdp, &out, "4", "1");
    args.retain(|a| a != "--json");
    args.extend(["--target".into(), mdp.clone()]);
    let mut child = spawn(&args);
    // The reader goes away before the first line is written.
    drop(child.stdout.take());
    let done = child.wait_with_output().unwrap();
    no_panic(&done, "closed pipe");
    assert_eq!(done.status.code(), Some(0), "{}", stderr_of(&done));
    assert!(stderr_of(&done).is_empty(), "quietly: {}", stderr_of(&done));
}

#[test]
fn a_full_disk_on_stdout_is_exit_1_with_a_message() {
    let dir = temp_dir("rel-dev-full");
    let mdp = grid(&dir);
    for (i, text_mode) in [true, false].into_iter().enumerate() {
        let out = dir.join(format!("a{i}.csv")).display().to_string();
        let mut args = with(active_args(&mdp, &out, "2", "1"), &["--target", &mdp]);
        if text_mode {
            args.retain(|a| a != "--json");
        }
        let full = std::fs::OpenOptions::new()
            .write(true)
            .open("/dev/full")
            .unwrap();
        let done = cli().args(&args).stdout(full).output().unwrap();
        no_panic(&done, "/dev/full");
        assert_eq!(done.status.code(), Some(1), "{}", stderr_of(&done));
        assert!(stderr_of(&done).contains("stdout"), "{}", stderr_of(&done));
    }
}

// ---------------------------------------------------------------------------------------------
// Item 3: hostile paths and sizes

#[test]
fn devices_are_refused_and_inputs_have_a_size_limit() {
    let dir = temp_dir("rel-hostile-paths");
    let mdp = grid(&dir);
    let start = Instant::now();
    let out = run_cli(&["solve", "/dev/zero"]);
    assert_input_error(&out, "solve /dev/zero", &["/dev/zero", "character device"]);
    assert!(start.elapsed() < Duration::from_secs(10), "no reading");
    let answers = dir.join("x.csv").display().to_string();
    let out = run_cli(&with(
        active_args(&mdp, &answers, "1", "1"),
        &["--demo", "/dev/zero", "--target", &mdp],
    ));
    assert_input_error(&out, "--demo /dev/zero", &["/dev/zero", "character device"]);

    // A file above the limit, and the flag that raises it.
    let out = run_cli(&["solve", &mdp, "--max-input-bytes", "100"]);
    assert_input_error(&out, "limit", &[&mdp, "100 bytes", "--max-input-bytes"]);
    run_ok(&["solve", &mdp, "--max-input-bytes", "1M"]);

    // A pipe that never ends is cut at the limit.
    let mut yes = std::process::Command::new("yes")
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let out = cli()
        .args(["solve", "/dev/stdin", "--max-input-bytes", "64K"])
        .stdin(yes.stdout.take().unwrap())
        .output()
        .unwrap();
    let _ = yes.kill();
    let _ = yes.wait();
    assert_input_error(&out, "endless pipe", &["/dev/stdin", "65536 bytes"]);
}

#[test]
fn the_answer_file_must_be_a_regular_file() {
    let dir = temp_dir("rel-answer-kind");
    let mdp = grid(&dir);
    for out in ["/dev/full", dir.to_str().unwrap()] {
        let done = run_cli(&with(active_args(&mdp, out, "1", "1"), &["--target", &mdp]));
        assert_input_error(&done, out, &[out, "--out", "regular file"]);
    }
}

// ---------------------------------------------------------------------------------------------
// Item 4: a torn last line

#[test]
fn a_torn_last_line_is_completed_or_cut_before_anything_is_appended() {
    let dir = temp_dir("rel-torn");
    let mdp = grid(&dir);
    let (want, full) = reference(&dir, &mdp, "reference.csv", "3");
    assert!(full.ends_with('\n') && full.lines().count() == 4, "{full}");
    // The crash left the last answer without its newline, or cut inside it.
    for (name, cut) in [
        ("whole.csv", 1),
        ("half.csv", 3),
        ("header.csv", full.len() - 5),
    ] {
        let torn = &full[..full.len() - cut];
        let path = dir.join(name);
        std::fs::write(&path, torn).unwrap();
        let out = path.display().to_string();
        let done = run_cli(&with(
            active_args(&mdp, &out, "3", "1"),
            &["--target", &mdp, "--resume"],
        ));
        let got = json_of(&done);
        assert_eq!(got, want, "{name}: the same result");
        assert_eq!(std::fs::read_to_string(&path).unwrap(), full, "{name}");
        let err = stderr_of(&done);
        if cut == 1 {
            assert!(err.contains("completed"), "{name}: {err}");
        } else {
            let line = torn.lines().count();
            assert!(err.contains("warning"), "{name}: {err}");
            assert!(err.contains(&format!("line {line}")), "{name}: {err}");
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Item 5: one session per file

fn wait_for_header(path: &Path) {
    let start = Instant::now();
    while !std::fs::read_to_string(path).is_ok_and(|t| t.starts_with("state,action\n")) {
        assert!(start.elapsed() < Duration::from_secs(20), "no header");
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn a_second_session_on_a_locked_file_is_refused() {
    let dir = temp_dir("rel-lock");
    let mdp = grid(&dir);
    let path = dir.join("shared.csv");
    let out = path.display().to_string();
    let args = with(active_args(&mdp, &out, "2", "1"), &["--expert", "human"]);
    // The first session waits at its first question, holding the file.
    let mut first = spawn(&args);
    wait_for_header(&path);
    let second = run_with_stdin(&with(args.clone(), &["--resume"]), "N\nN\n");
    let _ = first.kill();
    let _ = first.wait();
    let err = stderr_of(&second);
    assert_eq!(second.status.code(), Some(1), "{err}");
    assert!(err.contains("another active session"), "{err}");
    assert!(err.contains(&out), "{err}");
    assert_eq!(
        std::fs::read_to_string(&path).unwrap(),
        "state,action\n",
        "nothing of the second session in the file"
    );
    // A file holding only its header is a started session.
    let refused = run_with_stdin(&args, "N\nN\n");
    assert_input_error(&refused, "header only", &[&out, "--resume"]);
}

// ---------------------------------------------------------------------------------------------
// Item 6: Ctrl-C

#[cfg(unix)]
#[test]
fn sigint_at_a_question_says_where_the_answers_are_and_exits_1() {
    let dir = temp_dir("rel-sigint");
    let mdp = grid(&dir);
    let path = dir.join("int.csv");
    let out = path.display().to_string();
    let mut child = spawn(&with(
        active_args(&mdp, &out, "3", "1"),
        &["--expert", "human"],
    ));
    let mut stdin = child.stdin.take().unwrap();
    stdin.write_all(b"N\n").unwrap();
    let start = Instant::now();
    while std::fs::read_to_string(&path).map_or(0, |t| t.lines().count()) < 2 {
        assert!(start.elapsed() < Duration::from_secs(20), "no answer saved");
        std::thread::sleep(Duration::from_millis(20));
    }
    let killed = std::process::Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(killed.success());
    let done = child.wait_with_output().unwrap();
    drop(stdin);
    let err = stderr_of(&done);
    assert_eq!(done.status.code(), Some(1), "exit 1, not the signal: {err}");
    assert!(err.contains("interrupted") && err.contains(&out), "{err}");
    assert!(err.contains("--resume"), "{err}");
    assert_eq!(std::fs::read_to_string(&path).unwrap().lines().count(), 2);
}

// ---------------------------------------------------------------------------------------------
// Item 7: resume with answers left over, question numbers

#[test]
fn left_over_answers_are_warned_about_and_questions_go_on_numbering() {
    let dir = temp_dir("rel-left-over");
    let mdp = grid(&dir);
    let (_, full) = reference(&dir, &mdp, "six.csv", "6");
    let path = dir.join("six.csv").display().to_string();
    let done = run_cli(&with(
        active_args(&mdp, &path, "2", "1"),
        &["--target", &mdp, "--resume"],
    ));
    let err = stderr_of(&done);
    assert!(done.status.success(), "{err}");
    assert!(
        err.contains("warning") && err.contains("4 answers"),
        "{err}"
    );
    assert!(err.contains("line 4"), "the first unused line: {err}");
    assert_eq!(std::fs::read_to_string(&path).unwrap(), full, "kept");

    // A person resuming after two answers is asked question 3 next.
    let two: String = full.lines().take(3).map(|l| format!("{l}\n")).collect();
    let part = dir.join("part.csv");
    std::fs::write(&part, &two).unwrap();
    let part = part.display().to_string();
    let done = run_with_stdin(
        &with(
            active_args(&mdp, &part, "4", "1"),
            &["--expert", "human", "--resume"],
        ),
        "N\nN\n",
    );
    let err = stderr_of(&done);
    assert!(done.status.success(), "{err}");
    assert!(err.contains("question 3 of 4"), "{err}");
    assert!(!err.contains("question 5"), "{err}");
}

// ---------------------------------------------------------------------------------------------
// Item 8: loose numbers

#[test]
fn no_iterations_give_the_policy_of_the_printed_theta_and_its_error() {
    let dir = temp_dir("rel-zero-iterations");
    let mdp = grid(&dir);
    let out = dir.join("zero.csv").display().to_string();
    let v = json_of(&run_cli(&with(
        active_args(&mdp, &out, "0", "1"),
        &["--target", &mdp],
    )));
    assert!(v["policy_error"].is_number(), "{v}");
    // The greedy policy of theta, solved as the MDP's reward.
    let mut file: Value = serde_json::from_slice(&std::fs::read(&mdp).unwrap()).unwrap();
    file["reward"] = v["theta"].clone();
    let theta_mdp = dir.join("theta.mdp.json");
    std::fs::write(&theta_mdp, file.to_string()).unwrap();
    let solved = json_of(&run_cli(&["solve", theta_mdp.to_str().unwrap(), "--json"]));
    assert_eq!(v["policy"], solved["policy"], "{v}");
}

#[test]
fn map_with_no_iterations_takes_no_step() {
    let dir = temp_dir("rel-map-zero");
    let mdp = grid(&dir);
    let demo = dir.join("d.csv");
    std::fs::write(&demo, "state,action\n0,N\n3,N\n6,E\n").unwrap();
    let demo = demo.display().to_string();
    let args = [
        "map", &mdp, &demo, "--eta", "5", "--bounds", "0,1", "--json",
    ];
    let zero = json_of(&run_cli(&with(
        args.iter().map(|s| s.to_string()).collect(),
        &["--max-iterations", "0"],
    )));
    assert_eq!(zero["iterations"], 0, "{zero}");
    let one = json_of(&run_cli(&with(
        args.iter().map(|s| s.to_string()).collect(),
        &["--max-iterations", "1"],
    )));
    assert_ne!(zero["theta"], one["theta"], "a step moves theta");
}

#[test]
fn a_reward_that_overflows_f32_is_named() {
    let dir = temp_dir("rel-overflow");
    let out = run_ok(&["gen", "chain", "--states", "4"]);
    let mut file: Value = serde_json::from_slice(&out.stdout).unwrap();
    file["reward"] = serde_json::json!([0.0, 0.0, 3e38, 3e38]);
    let path = dir.join("huge.mdp.json");
    std::fs::write(&path, file.to_string()).unwrap();
    let name = path.display().to_string();
    let out = run_cli(&["solve", &name, "--json"]);
    assert_input_error(
        &out,
        "overflow",
        &[&name, "reward", "state ", "32-bit float"],
    );
}

// ---------------------------------------------------------------------------------------------
// Item 9: messages a user can act on

struct Message {
    name: &'static str,
    args: &'static [&'static str],
    says: &'static [&'static str],
    never: &'static [&'static str],
}

impl Named for Message {
    fn name(&self) -> &str {
        self.name
    }
}

#[rustfmt::skip]
const MESSAGES: &[Message] = &[
    Message { name: "eta_overflows", args: &["loglik", "{mdp}", "{demo}", "--eta", "1e39"],
              says: &["--eta", "1e39", "overflows a 32-bit float"], never: &["not a finite number"] },
    Message { name: "eta_negative", args: &["loglik", "{mdp}", "{demo}", "--eta=-1"],
              says: &["--eta", "-1", ">= 0"], never: &["eta[0]"] },
    Message { name: "tolerance_0", args: &["solve", "{mdp}", "--tolerance", "0"],
              says: &["--tolerance", "0", "> 0"], never: &["option[0]"] },
    Message { name: "slip", args: &["gen", "gridworld", "--width", "3", "--height", "3", "--slip", "1.5"],
              says: &["--slip", "1.5", "0 to 1"], never: &["--width"] },
    Message { name: "goal_without_reward", args: &["gen", "gridworld", "--width", "3", "--height", "3", "--goal", "9,9"],
              says: &["--goal", "--reward goal"], never: &[] },
    Message { name: "out_json", args: &["active", "{mdp}", "--algorithm", "2", "--target", "{mdp}", "--out", "{dir}/x.demo.json"],
              says: &["--out", "x.demo.json", ".csv"], never: &[] },
    Message { name: "huge_demo", args: &["active", "{mdp}", "--algorithm", "2", "--target", "{mdp}", "--demo", "{big}", "--out", "{dir}/big.csv"],
              says: &["--demo", "5000 pairs", "4096"], never: &["--iterations x"] },
    Message { name: "too_many_questions", args: &["active", "{mdp}", "--algorithm", "2", "--target", "{mdp}", "--iterations", "5000", "--out", "{dir}/many.csv"],
              says: &["--iterations x --queries-per-iter", "5000", "4096"], never: &[] },
];

#[test]
fn messages_name_the_flag_the_value_and_the_limit() {
    let dir = temp_dir("rel-messages");
    let mdp = grid(&dir);
    let demo = dir.join("d.csv");
    std::fs::write(&demo, "state,action\n0,N\n").unwrap();
    let big = dir.join("big.demo.csv");
    let pairs: String = (0..5000).map(|i| format!("{},N\n", i % 9)).collect();
    std::fs::write(&big, format!("state,action\n{pairs}")).unwrap();
    let vars = [
        ("{mdp}", mdp.clone()),
        ("{demo}", demo.display().to_string()),
        ("{big}", big.display().to_string()),
        ("{dir}", dir.display().to_string()),
    ];
    for_each_case(MESSAGES, |m| {
        let args: Vec<String> = m
            .args
            .iter()
            .map(|a| vars.iter().fold(a.to_string(), |a, (k, v)| a.replace(k, v)))
            .collect();
        let out = run_cli(&args);
        assert_input_error(&out, m.name, m.says);
        for never in m.never {
            assert!(
                !stderr_of(&out).contains(never),
                "{}: {}",
                m.name,
                stderr_of(&out)
            );
        }
    });
}

#[test]
fn a_resume_mismatch_names_the_file_and_the_line() {
    let dir = temp_dir("rel-mismatch");
    let mdp = grid(&dir);
    let (_, full) = reference(&dir, &mdp, "good.csv", "3");
    // The second answer moved to another state.
    let mut lines: Vec<String> = full.lines().map(str::to_string).collect();
    let state: u16 = lines[2].split(',').next().unwrap().parse().unwrap();
    lines[2] = format!("{},N", (state + 1) % 9);
    let bad = dir.join("bad.csv");
    std::fs::write(&bad, lines.join("\n") + "\n").unwrap();
    let bad = bad.display().to_string();
    let out = run_cli(&with(
        active_args(&mdp, &bad, "3", "1"),
        &["--target", &mdp, "--resume"],
    ));
    assert_input_error(&out, "mismatch", &[&bad, "line 3", "asks state"]);
}

// ---------------------------------------------------------------------------------------------
// The person at the terminal

#[test]
fn the_person_sees_the_policy_answers_in_any_case_and_takes_an_answer_back() {
    let dir = temp_dir("rel-person");
    let mdp = grid(&dir);
    // Two questions per batch: the second may take the first back.
    let clean_out = dir.join("clean.csv").display().to_string();
    let args = |out: &str| with(active_args(&mdp, out, "2", "2"), &["--expert", "human"]);
    let clean = run_with_stdin(&args(&clean_out), "N\nE\nN\nE\n");
    let want = json_of(&clean);

    // The same answers, in lower case, with a wrong one taken back and the help shown.
    let undo_out = dir.join("undo.csv");
    let undone = run_with_stdin(
        &args(&undo_out.display().to_string()),
        "w\nu\nn\n?\ne\nu\nn\ne\n",
    );
    assert_eq!(
        json_of(&undone),
        want,
        "the retraction leaves no trace in the result"
    );
    let err = stderr_of(&undone);
    assert!(err.contains("nothing to take back"), "{err}");
    assert!(err.contains("took back"), "{err}");
    assert!(err.contains("keys:"), "{err}");
    assert!(
        err.contains("[@]") && err.contains("the learner's current choice"),
        "{err}"
    );
    assert!(err.contains("your answers are in"), "{err}");
    let journal = std::fs::read_to_string(&undo_out).unwrap();
    assert_eq!(journal.matches("retract\n").count(), 1, "{journal}");

    // Interrupted right after a retraction and resumed: the same result.
    let cut: String = journal
        .lines()
        .take_while(|l| *l != "retract")
        .chain(["retract"])
        .map(|l| format!("{l}\n"))
        .collect();
    let resumed_out = dir.join("resumed.csv");
    std::fs::write(&resumed_out, &cut).unwrap();
    // The one answer before the retraction is taken back: all four are asked again.
    let resumed = run_with_stdin(
        &with(args(&resumed_out.display().to_string()), &["--resume"]),
        "N\nE\nN\nE\n",
    );
    assert_eq!(json_of(&resumed), want, "resumed after a retraction");
}

// ---------------------------------------------------------------------------------------------
// Outputs written whole or not at all

#[test]
fn experiment_outputs_are_renamed_into_place() {
    let dir = temp_dir("rel-atomic");
    let out = dir.join("out");
    std::fs::create_dir_all(&out).unwrap();
    // A file linked to the output's name: a write in place would change it, a rename cannot.
    let witness = dir.join("witness.csv");
    std::fs::write(&witness, "old\n").unwrap();
    std::fs::hard_link(&witness, out.join("queries.csv")).unwrap();
    run_ok(&[
        "experiment",
        "quadratic",
        "--trials",
        "1",
        "--samples",
        "20",
        "--burn-in",
        "20",
        "--iterations",
        "2",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(std::fs::read_to_string(&witness).unwrap(), "old\n");
    let queries = std::fs::read_to_string(out.join("queries.csv")).unwrap();
    assert!(queries.starts_with("trial,iteration"), "{queries}");
    let names: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert!(
        names.iter().all(|n| !n.ends_with(".tmp")),
        "no temporary file left: {names:?}"
    );
    assert!(names.iter().any(|n| n.ends_with(".svg")), "{names:?}");
}
