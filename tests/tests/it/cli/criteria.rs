//! The query criteria on the command line: every criterion with both priors in `active`,
//! every criterion with both samplers in `query`, and PAC-EIG's flags.

use active_irl_tests::{run_ok, smooth_grid_files, temp_dir};
use serde_json::Value;

/// Every criterion with the box and the GMRF prior in `active`: the demonstration grows by
/// the queries, inside the grid, and `fresh` asks only states without a pair.
#[test]
fn every_criterion_and_prior_runs_in_active() {
    let dir = temp_dir("criteria-active");
    let (mdp, demo) = smooth_grid_files(&dir);
    let (mdp, demo) = (mdp.as_str(), demo.as_str());
    for (k, criterion) in [
        "entropy",
        "information-gain",
        "var",
        "action-gap",
        "pac-eig",
        "variance",
        "random",
        "fresh",
    ]
    .iter()
    .enumerate()
    {
        for prior in [
            &["--prior", "box"][..],
            &["--prior", "gmrf", "--strength", "2"][..],
        ] {
            let answers = dir.join(format!("answers-{k}-{}.csv", prior.len()));
            let mut args = vec![
                "active",
                mdp,
                "--demo",
                demo,
                "--algorithm",
                "2",
                "--iterations",
                "2",
                "--queries-per-iter",
                "2",
                "--samples",
                "10",
                "--target",
                mdp,
                "--strategy",
                criterion,
                "--proposal",
                "truncated-gaussian",
                "--radius",
                "0.05",
                "--json",
                "--out",
            ];
            let answers = answers.to_str().unwrap().to_string();
            args.push(&answers);
            args.extend_from_slice(prior);
            let out = run_ok(&args);
            let v: Value = serde_json::from_slice(&out.stdout).unwrap();
            assert_eq!(v["demo_size"], 8, "{criterion} {prior:?}");
            let asked: Vec<u64> = v["iterations"]
                .as_array()
                .unwrap()
                .iter()
                .flat_map(|it| it["queries"].as_array().unwrap().clone())
                .map(|q| q.as_u64().unwrap())
                .collect();
            assert!(asked.iter().all(|&q| q < 16));
            if *criterion == "fresh" {
                assert!(
                    asked.iter().all(|q| ![0, 5, 10, 15].contains(q)),
                    "fresh asks only states without a pair: {asked:?}"
                );
            }
        }
    }
}

/// `query --strategy`: every criterion through the command line, with both samplers. The
/// states are distinct and inside the grid, the scores are the criterion's (one per state,
/// non-negative for the information gain, the variance and the value at risk), `fresh` asks
/// only states without a pair, `entropy` is the default, and each run is seeded.
#[test]
fn every_criterion_runs_in_query() {
    let dir = temp_dir("criteria-query");
    let (mdp, demo) = smooth_grid_files(&dir);
    let (mdp, demo) = (mdp.as_str(), demo.as_str());
    let query = |method: &str, extra: &[&str]| -> Value {
        let mut args = vec![
            "query",
            mdp,
            demo,
            "--count",
            "3",
            "--method",
            method,
            "--eta",
            "5",
            "--bounds",
            "0,1",
            "--samples",
            "12",
            "--burn-in",
            "40",
            "--seed",
            "3",
            "--prior",
            "gmrf",
            "--strength",
            "2",
            "--json",
        ];
        args.extend_from_slice(extra);
        serde_json::from_slice(&run_ok(&args).stdout).unwrap()
    };
    for method in ["local", "mcmc"] {
        let default = query(method, &[]);
        assert_eq!(default["strategy"], "entropy");
        for criterion in [
            "entropy",
            "information-gain",
            "var",
            "action-gap",
            "pac-eig",
            "variance",
            "random",
            "fresh",
        ] {
            let v = query(method, &["--strategy", criterion]);
            let what = format!("{method} {criterion}");
            assert_eq!(v["strategy"], criterion, "{what}");
            let states: Vec<u64> = v["states"]
                .as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_u64().unwrap())
                .collect();
            let mut distinct = states.clone();
            distinct.sort();
            distinct.dedup();
            assert_eq!(distinct.len(), 3, "{what}: {states:?}");
            assert!(states.iter().all(|&x| x < 16), "{what}: {states:?}");
            let scores: Vec<f64> = v["scores"]
                .as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_f64().unwrap())
                .collect();
            assert_eq!(scores.len(), 16, "{what}");
            if [
                "information-gain",
                "var",
                "action-gap",
                "pac-eig",
                "variance",
            ]
            .contains(&criterion)
            {
                assert!(scores.iter().all(|&x| x >= -1e-6), "{what}: {scores:?}");
                // The states of largest score, ties to the lowest index.
                let best = scores.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
                assert_eq!(scores[states[0] as usize], best, "{what}: {scores:?}");
            }
            if criterion == "entropy" {
                assert_eq!(v["states"], default["states"], "{what}: the default");
                assert_eq!(v["scores"], v["entropy"], "{what}: Hbar");
            }
            if criterion == "fresh" {
                assert!(
                    states.iter().all(|q| ![0, 5, 10, 15].contains(q)),
                    "{what}: {states:?}"
                );
                for (x, &score) in scores.iter().enumerate() {
                    let asked = [0, 5, 10, 15].contains(&x);
                    assert_eq!(score, if asked { 0.0 } else { 1.0 }, "{what}: state {x}");
                }
            }
            assert_eq!(
                v,
                query(method, &["--strategy", criterion]),
                "{what}: seeded"
            );
        }
    }
}

/// PAC-EIG's flags: `--epsilon` and `--start-states` change its scores, and bad values are
/// input errors; the value at risk is never below the action gap.
#[test]
fn pac_eig_flags_and_the_value_at_risk_forms() {
    let dir = temp_dir("criteria-pac-eig");
    let (mdp, demo) = smooth_grid_files(&dir);
    let query = |extra: &[&str]| -> Vec<f64> {
        let mut args = vec![
            "query",
            &mdp,
            &demo,
            "--count",
            "2",
            "--samples",
            "30",
            "--eta",
            "20",
            "--json",
        ];
        args.extend_from_slice(extra);
        let v: Value = serde_json::from_slice(&run_ok(&args).stdout).unwrap();
        v["scores"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect()
    };
    let loose = query(&["--strategy", "pac-eig", "--epsilon", "100"]);
    let tight = query(&["--strategy", "pac-eig", "--epsilon", "0.01"]);
    let start = query(&[
        "--strategy",
        "pac-eig",
        "--start-states",
        "0",
        "--epsilon",
        "0.5",
    ]);
    // Every sample is good under a loose threshold: no answer can tell it otherwise.
    assert!(loose.iter().all(|&x| x.abs() < 1e-6), "{loose:?}");
    assert!(tight.iter().chain(&start).all(|&x| x >= 0.0));
    let var = query(&["--strategy", "var"]);
    let gap = query(&["--strategy", "action-gap"]);
    for (x, (v, g)) in var.iter().zip(&gap).enumerate() {
        assert!(
            v + 1e-4 >= *g,
            "state {x}: var {v} below the action gap {g}"
        );
    }
    for (flags, message) in [
        (
            &["--epsilon", "-1"][..],
            "--epsilon: -1 is not a finite number >= 0",
        ),
        (
            &["--start-states", "99"][..],
            "--start-states: state 99 is not a state of the MDP",
        ),
    ] {
        let mut args = vec![
            "query",
            &mdp,
            &demo,
            "--count",
            "1",
            "--strategy",
            "pac-eig",
        ];
        args.extend_from_slice(flags);
        let out = active_irl_tests::run_cli(&args);
        assert_eq!(out.status.code(), Some(2), "{flags:?}");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(stderr.contains(message), "{flags:?}: {stderr}");
    }
}
