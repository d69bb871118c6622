//! The query criteria on the command line: every criterion with both priors in `active`, and
//! every criterion with both samplers in `query`.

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
            if ["information-gain", "var", "variance"].contains(&criterion) {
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
