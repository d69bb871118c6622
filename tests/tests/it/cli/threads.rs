//! `solve --threads`: the flag's range (exit 2, the flag and the value named), one thread for
//! a small MDP whatever the flag (the output of one thread, to the byte), and the threads a
//! large one takes, with values within the tolerance of one thread's and the count in the
//! JSON and the text.

use active_irl_tests::{assert_input_error, run_cli, run_json, run_ok, temp_dir};
use serde_json::Value;

/// A grid-world file of `side x side` states with a random reward, in `dir`.
fn grid_file(dir: &std::path::Path, side: usize) -> String {
    let side = side.to_string();
    let out = run_ok(&[
        "gen",
        "gridworld",
        "--width",
        &side,
        "--height",
        &side,
        "--reward",
        "random",
        "--seed",
        "3",
    ]);
    let path = dir.join(format!("grid{side}.mdp.json"));
    std::fs::write(&path, &out.stdout).unwrap();
    path.display().to_string()
}

fn values(solved: &Value) -> Vec<f64> {
    let values = solved["values"].as_array().unwrap();
    values.iter().map(|v| v.as_f64().unwrap()).collect()
}

#[test]
fn the_thread_count_must_be_a_count_from_one() {
    let dir = temp_dir("threads-flag");
    let mdp = grid_file(&dir, 3);
    for bad in [
        "0",
        "-1",
        "-0.5",
        "two",
        "1.5",
        "1025",
        "99999999999999999999",
    ] {
        let out = run_cli(&["solve", &mdp, "--threads", bad]);
        assert_input_error(&out, bad, &["--threads"]);
    }
    for bad in ["0", "-1", "1025"] {
        let out = run_cli(&["solve", &mdp, "--threads", bad]);
        assert_input_error(&out, bad, &["--threads", bad]);
    }
}

#[test]
fn a_small_mdp_is_solved_on_one_thread_whatever_the_flag() {
    let dir = temp_dir("threads-small");
    let mdp = grid_file(&dir, 10);
    let plain = run_ok(&["solve", &mdp, "--json"]).stdout;
    for threads in ["1", "2", "8"] {
        let out = run_ok(&["solve", &mdp, "--json", "--threads", threads]).stdout;
        assert_eq!(out, plain, "--threads {threads}");
        let text = run_ok(&["solve", &mdp, "--threads", threads]).stdout;
        let text = String::from_utf8(text).unwrap();
        assert!(
            text.starts_with("solved in ") && text.contains(" sweeps on 1 thread ("),
            "{text}"
        );
    }
    assert_eq!(run_json(&["solve", &mdp, "--json"])["threads"], 1);
}

#[test]
fn a_large_mdp_takes_the_threads_asked_for_within_the_tolerance() {
    let dir = temp_dir("threads-large");
    // 128 x 128 states, 16 padded pairs each: 262,144 nonzeros, worth two threads.
    let mdp = grid_file(&dir, 128);
    let tolerance = "1e-3";
    let one = run_json(&[
        "solve",
        &mdp,
        "--json",
        "--threads",
        "1",
        "--tolerance",
        tolerance,
    ]);
    assert_eq!(one["threads"], 1);
    for threads in [2, 4] {
        let t = threads.to_string();
        let many = run_json(&[
            "solve",
            &mdp,
            "--json",
            "--threads",
            &t,
            "--tolerance",
            tolerance,
        ]);
        // At most one thread for each 100,000 nonzeros.
        assert_eq!(many["threads"], 2, "--threads {t}");
        assert_eq!(many["status"], "converged");
        let gap = values(&one)
            .iter()
            .zip(values(&many))
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(gap <= 1e-3, "--threads {t}: {gap}");
        assert_eq!(many["policy"].as_array().unwrap().len(), 128 * 128);
    }
    let text = run_ok(&["solve", &mdp, "--threads", "2", "--tolerance", tolerance]).stdout;
    let text = String::from_utf8(text).unwrap();
    assert!(
        text.contains(" sweeps on 2 threads (converged, "),
        "{}",
        &text[..200]
    );
}
