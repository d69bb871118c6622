//! The expected value difference on the command line: in `active --target` and in
//! `experiment gridworld` (with a prior and another criterion).

use active_irl_tests::{
    assert_input_error, read_output, run_cli, run_ok, smooth_grid_files, temp_dir,
};
use serde_json::Value;

/// `active --target` reports the expected value difference beside the policy error: at
/// every iteration (non-negative, 0 with the policy error 0 of an optimal policy), and the
/// final one is the last iteration's; without a target it is null.
#[test]
fn active_reports_the_expected_value_difference() {
    let dir = temp_dir("evd-active");
    let (mdp, demo) = smooth_grid_files(&dir);
    let (mdp, demo) = (mdp.as_str(), demo.as_str());
    let answers = dir.join("answers.csv");
    let answers = answers.to_str().unwrap();
    let base = [
        "active",
        mdp,
        "--demo",
        demo,
        "--algorithm",
        "2",
        "--iterations",
        "3",
        "--queries-per-iter",
        "2",
        "--samples",
        "8",
        "--target",
        mdp,
        "--out",
        answers,
    ];
    let mut args = base.to_vec();
    args.push("--json");
    let v: Value = serde_json::from_slice(&run_ok(&args).stdout).unwrap();
    let iterations = v["iterations"].as_array().unwrap();
    assert_eq!(iterations.len(), 3);
    for it in iterations {
        let evd = it["evd"].as_f64().unwrap();
        let error = it["policy_error"].as_f64().unwrap();
        assert!(evd >= -1e-5, "{it}");
        if error == 0.0 {
            assert!(evd.abs() < 1e-5, "{it}");
        }
    }
    // The final EVD is the final estimate's (over every answer), scored the same way.
    let evd = v["evd"].as_f64().unwrap();
    assert!(evd >= -1e-5, "{v}");
    if v["policy_error"].as_f64().unwrap() == 0.0 {
        assert!(evd.abs() < 1e-5, "{v}");
    }
    let answers = dir.join("answers-text.csv");
    let mut args = base.to_vec();
    let last = args.len() - 1;
    args[last] = answers.to_str().unwrap();
    let text = String::from_utf8(run_ok(&args).stdout).unwrap();
    assert!(text.contains("final expected value difference"), "{text}");
    assert!(text.contains(", EVD "), "{text}");
}

/// The experiments report the EVD too, and take the prior: the paper's grid-world with the
/// general reward and a GMRF prior.
#[test]
fn gridworld_experiment_takes_the_prior_and_reports_the_evd() {
    let dir = temp_dir("evd-gridworld");
    let text = String::from_utf8(
        run_ok(&[
            "experiment",
            "gridworld",
            "--reward",
            "general",
            "--prior",
            "gmrf",
            "--strength",
            "3",
            "--size",
            "4",
            "--trials",
            "2",
            "--samples",
            "5",
            "--queries-per-iter",
            "4",
            "--max-pairs",
            "14",
            "--out",
            dir.to_str().unwrap(),
        ])
        .stdout,
    )
    .unwrap();
    assert!(
        text.contains("expected value difference at 14 pairs"),
        "{text}"
    );
    let s: Value = serde_json::from_slice(&read_output(&dir, "summary.json")).unwrap();
    assert_eq!(s["settings"]["prior"]["kind"], "gmrf");
    assert_eq!(s["settings"]["strategy"], "entropy");
    for w in ["active", "random"] {
        assert!(s["final_evd"][w].as_f64().unwrap() >= -1e-5, "{w}");
    }
    // Another criterion as the active arm; random stays the same (the same trials).
    let other = temp_dir("evd-gridworld-var");
    let text = String::from_utf8(
        run_ok(&[
            "experiment",
            "gridworld",
            "--reward",
            "general",
            "--prior",
            "gmrf",
            "--strength",
            "3",
            "--strategy",
            "var",
            "--size",
            "4",
            "--trials",
            "2",
            "--samples",
            "5",
            "--queries-per-iter",
            "4",
            "--max-pairs",
            "14",
            "--out",
            other.to_str().unwrap(),
        ])
        .stdout,
    )
    .unwrap();
    assert!(text.contains("--strategy var"), "{text}");
    let t: Value = serde_json::from_slice(&read_output(&other, "summary.json")).unwrap();
    assert_eq!(t["settings"]["strategy"], "var");
    assert_eq!(t["final_error"]["random"], s["final_error"]["random"]);
    // The goal reward's loop is the paper's entropy.
    let out = run_cli(&[
        "experiment",
        "gridworld",
        "--strategy",
        "fresh",
        "--out",
        other.to_str().unwrap(),
    ]);
    assert_input_error(&out, "goal with --strategy", &["--strategy"]);
}
