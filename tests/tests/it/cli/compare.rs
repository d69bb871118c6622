//! The harness `experiment compare`: a reduced run of every criterion on the same trials,
//! shards merged equal to one run, and the flags of `query` and of the harness.

use std::path::Path;

use active_irl_tests::{
    assert_input_error, read_output, run_cli, run_ok, smooth_grid_files, temp_dir,
};
use serde_json::Value;

/// The criteria a comparison runs by default.
const CRITERIA: usize = 8;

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
    assert_eq!(rows.len(), CRITERIA * 5);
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
        "action-gap",
        "pac-eig",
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

/// A random MDP without a grid: `S` states, `A` actions, each action moving to 2 random
/// states (a fixed linear congruential generator), `gamma` 0.9, two features per state.
fn random_mdp(s: usize, a: usize, seed: u64) -> Value {
    let mut x = seed;
    let mut next = move || {
        x = x
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (x >> 33) as usize
    };
    let transitions: Vec<Value> = (0..s)
        .map(|_| {
            let per_action: Vec<Value> = (0..a)
                .map(|_| {
                    let (n1, n2) = (next() % s, next() % s);
                    let p = 0.2 + 0.6 * (next() % 100) as f64 / 100.0;
                    serde_json::json!([[n1, p], [n2, 1.0 - p]])
                })
                .collect();
            Value::Array(per_action)
        })
        .collect();
    let features: Vec<Value> = (0..s)
        .map(|_| serde_json::json!([(next() % 10) as f64 / 10.0, (next() % 10) as f64 / 10.0]))
        .collect();
    serde_json::json!({
        "format": "active-irl/mdp-v1",
        "gamma": 0.9,
        "actions": (0..a).map(|i| format!("a{i}")).collect::<Vec<_>>(),
        "num_states": s,
        "transitions": transitions,
        "features": features,
    })
}

/// `Q(x, a) = r(x) + gamma sum_y P(y | x, a) V(y)` of the file's transitions, in `f64`.
fn q_value(mdp: &Value, r: &[f64], v: &[f64], x: usize, a: usize) -> f64 {
    let gamma = mdp["gamma"].as_f64().unwrap();
    let next: f64 = mdp["transitions"][x][a]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p[1].as_f64().unwrap() * v[p[0].as_u64().unwrap() as usize])
        .sum();
    r[x] + gamma * next
}

/// `V*` by value iteration, and `V^pi` of `policy` by policy evaluation, in `f64`, to 1e-12.
fn values_f64(mdp: &Value, r: &[f64], policy: Option<&[usize]>) -> Vec<f64> {
    let (s, a) = (r.len(), mdp["actions"].as_array().unwrap().len());
    let mut v = vec![0.0; s];
    loop {
        let new: Vec<f64> = (0..s)
            .map(|x| match policy {
                Some(pi) => q_value(mdp, r, &v, x, pi[x]),
                None => (0..a)
                    .map(|u| q_value(mdp, r, &v, x, u))
                    .fold(f64::NEG_INFINITY, f64::max),
            })
            .collect();
        let change = new
            .iter()
            .zip(&v)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        v = new;
        if change < 1e-12 {
            return v;
        }
    }
}

/// The arguments of a reduced comparison on the MDP file `mdp` with the target `target`.
fn mdp_args(mdp: &str, target: &[&str], out: &str) -> Vec<String> {
    let mut args: Vec<String> = [
        "experiment",
        "compare",
        "--mdp",
        mdp,
        "--trials",
        "3",
        "--initial",
        "3",
        "--max-pairs",
        "9",
        "--samples",
        "6",
        "--bootstrap",
        "50",
        "--prior",
        "gmrf",
        "--strength",
        "1",
        "--out",
        out,
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    args.extend(target.iter().map(|s| s.to_string()));
    args
}

/// `compare --mdp` on a 12-state, 3-action MDP without a grid and a target reward file: it
/// writes the files, its summary and its table name the file, and each trial's final EVD is
/// the EVD of its final policy under the target computed here in `f64` (`V*` by value
/// iteration, `V^pi` by policy evaluation).
#[test]
fn compare_runs_on_an_mdp_file() {
    let dir = temp_dir("experiment-compare-mdp");
    let mdp = random_mdp(12, 3, 7);
    let reward: Vec<f64> = (0..12).map(|x| ((x * 7) % 12) as f64 / 11.0).collect();
    let mut target = mdp.clone();
    target["reward"] = serde_json::json!(reward);
    let (mdp_path, target_path) = (dir.join("random12.mdp.json"), dir.join("goal.mdp.json"));
    std::fs::write(&mdp_path, mdp.to_string()).unwrap();
    std::fs::write(&target_path, target.to_string()).unwrap();
    let (m, t) = (mdp_path.to_str().unwrap(), target_path.to_str().unwrap());
    let out = dir.join("out");
    let args = mdp_args(m, &["--target-reward", t], out.to_str().unwrap());
    let text = String::from_utf8(run_ok(&args).stdout).unwrap();
    assert!(
        text.contains("random12.mdp.json (12 states), target goal.mdp.json: reward"),
        "{text}"
    );
    let s: Value = serde_json::from_slice(&read_output(&out, "summary.json")).unwrap();
    assert_eq!(s["settings"]["mdp"], "random12.mdp.json");
    assert_eq!(s["settings"]["world"], "file");
    assert_eq!(s["settings"]["states"], 12);
    assert!(s["settings"]["size"].is_null() && s["settings"]["slip"].is_null());
    let csv = String::from_utf8(read_output(&out, "trials.csv")).unwrap();
    let svg = String::from_utf8(read_output(&out, "compare.svg")).unwrap();
    assert!(
        svg.contains("random12.mdp.json"),
        "the figure names the file"
    );
    let mut checked = 0;
    for (c, entry) in s["criteria"].as_object().unwrap() {
        for (trial, policy) in entry["final_policies"]
            .as_array()
            .unwrap()
            .iter()
            .enumerate()
        {
            let pi: Vec<usize> = policy
                .as_str()
                .unwrap()
                .split(' ')
                .map(|a| a.parse().unwrap())
                .collect();
            let (best, value) = (
                values_f64(&mdp, &reward, None),
                values_f64(&mdp, &reward, Some(&pi)),
            );
            let evd = best.iter().zip(&value).map(|(b, v)| b - v).sum::<f64>() / 12.0;
            let row = format!("{c},{trial},9,");
            let line = csv.lines().find(|l| l.starts_with(&row)).unwrap();
            let got: f64 = line.rsplit(',').next().unwrap().parse().unwrap();
            assert!(
                (got - evd).abs() < 1e-3,
                "{c} trial {trial}: {got} against {evd}"
            );
            checked += 1;
        }
    }
    assert_eq!(checked, CRITERIA * 3);
    // A linear target over the file's features runs too.
    let out = dir.join("theta");
    let args = mdp_args(m, &["--target-theta", "1,-0.5"], out.to_str().unwrap());
    run_ok(&args);
    let s: Value = serde_json::from_slice(&read_output(&out, "summary.json")).unwrap();
    assert_eq!(s["settings"]["target"], "--target-theta 1,-0.5");
}

/// `--mdp`'s target is checked against the file, and the grid-only flags are refused.
#[test]
fn compare_mdp_flags_are_checked() {
    let dir = temp_dir("experiment-compare-mdp-flags");
    let mdp = random_mdp(12, 3, 7);
    let mut other = random_mdp(12, 2, 8);
    other["reward"] = serde_json::json!(vec![0.5; 12]);
    let mut fewer = random_mdp(10, 3, 9);
    fewer["reward"] = serde_json::json!(vec![0.5; 10]);
    let paths: Vec<String> = [
        ("m.mdp.json", &mdp),
        ("two.mdp.json", &other),
        ("ten.mdp.json", &fewer),
    ]
    .iter()
    .map(|(name, v)| {
        let p = dir.join(name);
        std::fs::write(&p, v.to_string()).unwrap();
        p.to_str().unwrap().to_string()
    })
    .collect();
    let out = dir.join("out");
    let o = out.to_str().unwrap();
    let cases: Vec<(Vec<String>, &[&str])> = vec![
        (
            mdp_args(&paths[0], &["--target-reward", &paths[1]], o),
            &["two.mdp.json", "actions", "m.mdp.json"],
        ),
        (
            mdp_args(&paths[0], &["--target-reward", &paths[2]], o),
            &["ten.mdp.json", "10 states", "m.mdp.json"],
        ),
        (
            mdp_args(&paths[0], &["--target-reward", &paths[0]], o),
            &["m.mdp.json", "reward"],
        ),
        (
            mdp_args(&paths[0], &["--target-theta", "1"], o),
            &["--target-theta", "2 columns"],
        ),
        (mdp_args(&paths[0], &[], o), &["--mdp", "--target-reward"]),
        (
            mdp_args(&paths[0], &["--target-theta", "1,1", "--size", "4"], o),
            &["--size", "--mdp"],
        ),
        (
            mdp_args(&paths[0], &["--target-theta", "1,1", "--slip", "0.2"], o),
            &["--slip", "--mdp"],
        ),
        (
            mdp_args(&paths[0], &["--target-theta", "1,1", "--reward", "goal"], o),
            &["--reward", "--mdp"],
        ),
    ];
    for (args, fragments) in &cases {
        let refs: Vec<&str> = args.iter().map(String::as_str).collect();
        assert_input_error(&run_cli(&refs), &format!("{args:?}"), fragments);
    }
    assert!(
        !out.exists(),
        "nothing written before the flags are checked"
    );
}

/// A threshold no criterion reaches within `--max-pairs` (a policy error below 0) is `not
/// reached` in the table and `null` in the summary, never a number; the figure has one band
/// a criterion and panel, and its title says the world and the prior in words.
#[test]
fn not_reached_is_never_a_number() {
    let dir = temp_dir("experiment-compare-not-reached");
    let out = dir.join("out");
    let mut args = compare_args(out.to_str().unwrap());
    args.push("--thresholds=0.5,-1".into());
    let text = String::from_utf8(run_ok(&args).stdout).unwrap();
    assert!(text.contains("-1: not reached -"), "{text}");
    let random = text.lines().find(|l| l.starts_with("random ")).unwrap();
    assert!(random.contains("not reached"), "{random}");
    let s: Value = serde_json::from_slice(&read_output(&out, "summary.json")).unwrap();
    for (c, entry) in s["criteria"].as_object().unwrap() {
        assert!(entry["pairs_to_reach"]["-1"].is_null(), "{c}");
        assert_eq!(entry["trials_not_reached"]["-1"], 3, "{c}");
        let x = &entry["pairs_ratio_to_random"]["-1"];
        assert!(
            x["ratio"].is_null() && x["interval_95"].is_null(),
            "{c}: {x}"
        );
        assert_eq!(x["resamples_defined"], 0, "{c}");
        assert_eq!(x["resamples_not_reached"]["random"], 50, "{c}");
    }
    let svg = String::from_utf8(read_output(&out, "compare.svg")).unwrap();
    assert_eq!(
        svg.matches("<polygon").count(),
        2 * CRITERIA,
        "one band a criterion and panel"
    );
    for words in [
        "Policy error against demonstration size",
        "smooth rewards on a 4x4 grid, GMRF prior (strength 2)",
    ] {
        assert!(svg.contains(words), "{words:?} not in the figure");
    }
}
