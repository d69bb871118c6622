//! The harness `experiment compare`: a reduced run of every criterion on the same trials,
//! shards merged equal to one run, and the flags of `query` and of the harness.

use std::path::Path;

use active_irl_tests::{
    assert_input_error, read_output, run_cli, run_ok, smooth_grid_files, temp_dir,
};
use serde_json::Value;

/// A reduced comparison: 3 trials on a 4 x 4 grid, every criterion.
fn compare_args(out: &str) -> Vec<String> {
    [
        "experiment",
        "compare",
        "--size",
        "4",
        "--trials",
        "3",
        "--initial",
        "4",
        "--max-pairs",
        "12",
        "--samples",
        "6",
        "--bootstrap",
        "50",
        "--prior",
        "gmrf",
        "--strength",
        "2",
        "--out",
        out,
    ]
    .iter()
    .map(|s| s.to_string())
    .collect()
}

/// A reduced comparison writes one curve row per criterion and size from the same trials
/// (the same error at the initial size), random's ratio to itself 1, each criterion's solves,
/// no wall time, and the figure.
#[test]
fn compare_runs_every_criterion_on_the_same_trials() {
    let dir = temp_dir("experiment-compare");
    let out = dir.join("full");
    let text = String::from_utf8(run_ok(&compare_args(out.to_str().unwrap())).stdout).unwrap();
    assert!(text.contains("pairs over random's"), "{text}");
    let csv = String::from_utf8(read_output(&out, "curve.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(
        lines.next(),
        Some("criterion,demo_size,mean_error,std_error,mean_evd,trials")
    );
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    // Sizes 4, 6, ..., 12: five per criterion.
    assert_eq!(rows.len(), 6 * 5);
    for r in &rows {
        let (err, evd): (f64, f64) = (r[2].parse().unwrap(), r[4].parse().unwrap());
        assert!((0.0..=1.0).contains(&err) && evd >= -1e-4, "{r:?}");
        assert_eq!(r[5], "3");
    }
    // The same trials: every criterion starts from the same error at the initial size.
    let first: Vec<&str> = rows.iter().filter(|r| r[1] == "4").map(|r| r[2]).collect();
    assert!(first.windows(2).all(|w| w[0] == w[1]), "{first:?}");
    let s: Value = serde_json::from_slice(&read_output(&out, "summary.json")).unwrap();
    assert!(
        s.get("wall_seconds").is_none(),
        "no wall time: a merge must equal one run"
    );
    let random = &s["criteria"]["random"]["pairs_ratio_to_random"];
    for (_, x) in random.as_object().unwrap() {
        if !x["ratio"].is_null() {
            assert_eq!(x["ratio"], 1.0);
        }
    }
    for c in [
        "entropy",
        "information-gain",
        "var",
        "variance",
        "random",
        "fresh",
    ] {
        assert!(s["criteria"][c]["mdp_solves"].as_u64().unwrap() > 0, "{c}");
    }
    let svg = String::from_utf8(read_output(&out, "compare.svg")).unwrap();
    assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
}

/// `--shard K/N` and `experiment merge` give byte for byte the files of one run (one shard
/// on one thread, the other on two).
#[test]
fn shards_merged_equal_one_run() {
    let dir = temp_dir("experiment-compare-shards");
    let (full, shards) = (dir.join("full"), dir.join("shards"));
    run_ok(&compare_args(full.to_str().unwrap()));
    for (k, threads) in [(0, "1"), (1, "2")] {
        let mut args = compare_args(shards.to_str().unwrap());
        args.extend(["--shard".into(), format!("{k}/2")]);
        let out = active_irl_tests::cli()
            .args(&args)
            .env("RAYON_NUM_THREADS", threads)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    let merged = dir.join("merged");
    let s0 = shards.join("shard-0-of-2.json");
    let s1 = shards.join("shard-1-of-2.json");
    run_ok(&[
        "experiment",
        "merge",
        s1.to_str().unwrap(),
        s0.to_str().unwrap(),
        "--out",
        merged.to_str().unwrap(),
    ]);
    for name in ["curve.csv", "trials.csv", "summary.json", "compare.svg"] {
        assert!(
            read_output(&full, name) == read_output(&merged, name),
            "{name} differs"
        );
    }
    // A missing shard, a shard twice, and shards of different runs are refused.
    let bad: &[&[&str]] = &[
        &["experiment", "merge", s0.to_str().unwrap()],
        &[
            "experiment",
            "merge",
            s0.to_str().unwrap(),
            s0.to_str().unwrap(),
        ],
    ];
    for args in bad {
        assert_eq!(run_cli(args).status.code(), Some(2), "{args:?}");
    }
    let other = dir.join("other");
    let mut args = compare_args(other.to_str().unwrap());
    args.extend(["--seed".into(), "5".into(), "--shard".into(), "1/2".into()]);
    run_ok(&args);
    let out = run_cli(&[
        "experiment",
        "merge",
        s0.to_str().unwrap(),
        other.join("shard-1-of-2.json").to_str().unwrap(),
    ]);
    assert_input_error(&out, "merge of two runs", &["settings"]);
}

/// Wrong criterion, prior and harness flags: exit code 2 with the flag named, before any
/// work.
#[test]
fn query_and_harness_flags_are_checked() {
    let dir = temp_dir("compare-bad-flags");
    let (mdp, demo) = smooth_grid_files(&dir);
    let (mdp, demo) = (mdp.as_str(), demo.as_str());
    let out = dir.join("out");
    let out = out.to_str().unwrap();
    let q = [
        "query",
        mdp,
        demo,
        "--count",
        "2",
        "--eta",
        "5",
        "--bounds",
        "0,1",
        "--samples",
        "5",
        "--seed",
        "1",
    ];
    let with = |base: &[&str], extra: &[&str]| -> Vec<String> {
        base.iter().chain(extra).map(|s| s.to_string()).collect()
    };
    let c = [
        "experiment",
        "compare",
        "--size",
        "3",
        "--trials",
        "1",
        "--max-pairs",
        "6",
        "--initial",
        "2",
        "--samples",
        "2",
        "--out",
        out,
    ];
    let cases: Vec<(Vec<String>, &[&str])> = vec![
        (with(&q, &["--strategy", "entropic"]), &["--strategy"]),
        (
            with(&q, &["--strategy", "var", "--alpha", "0"]),
            &["--alpha"],
        ),
        (
            with(&q, &["--prior", "gmrf", "--strength", "nan"]),
            &["--strength"],
        ),
        (
            with(&q, &["--prior", "gaussian", "--prior-std", "1,2"]),
            &["--prior-std", "16"],
        ),
        (
            with(&c, &["--criteria", "entropy,entropy"]),
            &["--criteria", "twice"],
        ),
        (with(&c, &["--criteria", "bald"]), &["--criteria"]),
        (with(&c, &["--spread", "0"]), &["--spread"]),
        (with(&c, &["--shard", "2/2"]), &["--shard"]),
        (
            with(&c, &["--prior", "box", "--strength", "1"]),
            &["--strength"],
        ),
        (with(&c, &["--alpha", "2"]), &["--alpha"]),
    ];
    for (args, fragments) in &cases {
        let refs: Vec<&str> = args.iter().map(String::as_str).collect();
        assert_input_error(&run_cli(&refs), &format!("{args:?}"), fragments);
    }
    assert!(
        !Path::new(out).exists(),
        "nothing written before the flags are checked"
    );
}
