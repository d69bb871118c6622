//! The priors on the command line: the smooth reward of `gen gridworld` they are tried on,
//! the box, GMRF and Gaussian priors in `map`, `posterior` and `query`, and their flags.

use active_irl_tests::{
    assert_input_error, quadratic_files, run_cli, run_ok, smooth_grid_files, temp_dir,
};
use serde_json::Value;

/// `gen gridworld --reward smooth` writes a reward scaled to `[0, 1]`, the same for the same
/// seed.
#[test]
fn gen_smooth_writes_a_reward_in_the_unit_interval() {
    let out = run_ok(&[
        "gen",
        "gridworld",
        "--width",
        "6",
        "--height",
        "5",
        "--reward",
        "smooth",
        "--seed",
        "4",
    ]);
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    let r: Vec<f64> = v["reward"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert_eq!(r.len(), 30);
    let lo = r.iter().cloned().fold(f64::INFINITY, f64::min);
    let hi = r.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    assert_eq!((lo, hi), (0.0, 1.0));
    let again = run_ok(&[
        "gen",
        "gridworld",
        "--width",
        "6",
        "--height",
        "5",
        "--reward",
        "smooth",
        "--seed",
        "4",
    ]);
    assert_eq!(out.stdout, again.stdout, "seeded");
}

/// A strong GMRF flattens the MAP reward, a narrow Gaussian holds it at its mean, and the GMRF
/// runs with the local sampler in `posterior` and `query`.
#[test]
fn priors_shape_the_map_and_run_in_posterior_and_query() {
    let dir = temp_dir("priors-map-posterior-query");
    let (mdp, demo) = smooth_grid_files(&dir);
    let (mdp, demo) = (mdp.as_str(), demo.as_str());
    let map = |prior: &[&str]| -> Vec<f64> {
        let mut args = vec!["map", mdp, demo, "--eta", "5", "--bounds", "0,1", "--json"];
        args.extend_from_slice(prior);
        let v: Value = serde_json::from_slice(&run_ok(&args).stdout).unwrap();
        v["reward"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect()
    };
    let spread = |r: &[f64]| {
        let m = r.iter().sum::<f64>() / r.len() as f64;
        r.iter().map(|x| (x - m).powi(2)).sum::<f64>()
    };
    let plain = map(&[]);
    let smooth = map(&["--prior", "gmrf", "--strength", "20"]);
    assert!(
        spread(&smooth) < 0.5 * spread(&plain),
        "a strong GMRF flattens the MAP: {} vs {}",
        spread(&smooth),
        spread(&plain)
    );
    let gaussian = map(&[
        "--prior",
        "gaussian",
        "--prior-mean",
        "0.5",
        "--prior-std",
        "0.01",
    ]);
    assert!(
        gaussian.iter().all(|r| (r - 0.5).abs() < 0.05),
        "{gaussian:?}"
    );
    for command in ["posterior", "query"] {
        let mut args = vec![
            command,
            mdp,
            demo,
            "--method",
            "local",
            "--eta",
            "5",
            "--bounds",
            "0,1",
            "--samples",
            "10",
            "--seed",
            "1",
            "--prior",
            "gmrf",
            "--proposal",
            "truncated-gaussian",
            "--radius",
            "0.05",
            "--json",
        ];
        if command == "query" {
            args.extend_from_slice(&["--count", "2"]);
        }
        let v: Value = serde_json::from_slice(&run_ok(&args).stdout).unwrap();
        assert_eq!(v["entropy"].as_array().unwrap().len(), 16, "{command}");
    }
}

/// Wrong prior flags (and a criterion's `--alpha`): exit code 2 with the flag named, before
/// any answer is written.
#[test]
fn prior_and_criterion_flags_are_checked() {
    let dir = temp_dir("priors-bad-flags");
    let (mdp, demo) = smooth_grid_files(&dir);
    let (mdp, demo) = (mdp.as_str(), demo.as_str());
    let (line, _) = quadratic_files(&dir);
    let line = line.as_str();
    let answers = dir.join("answers.csv");
    let answers = answers.to_str().unwrap();
    let cases: &[(&[&str], &[&str])] = &[
        (
            &[
                "map",
                mdp,
                demo,
                "--eta",
                "5",
                "--bounds",
                "0,1",
                "--strength",
                "1",
            ],
            &["--strength", "--prior gmrf"],
        ),
        (
            &[
                "map",
                mdp,
                demo,
                "--eta",
                "5",
                "--bounds",
                "0,1",
                "--prior",
                "gmrf",
                "--strength",
                "-1",
            ],
            &["--strength"],
        ),
        (
            &[
                "map",
                mdp,
                demo,
                "--eta",
                "5",
                "--bounds",
                "0,1",
                "--prior",
                "gaussian",
                "--prior-std",
                "0",
            ],
            &["--prior-std"],
        ),
        (
            &[
                "map",
                mdp,
                demo,
                "--eta",
                "5",
                "--bounds",
                "0,1",
                "--prior",
                "gaussian",
                "--prior-mean",
                "1,2",
            ],
            &["--prior-mean", "16"],
        ),
        (
            &[
                "active",
                mdp,
                "--algorithm",
                "2",
                "--target",
                mdp,
                "--out",
                answers,
                "--strategy",
                "var",
                "--alpha",
                "1.5",
            ],
            &["--alpha"],
        ),
        (
            &[
                "active",
                line,
                "--algorithm",
                "2",
                "--target",
                line,
                "--out",
                answers,
                "--model",
                "quadratic",
                "--prior",
                "gmrf",
            ],
            &["--prior gmrf", "tabular"],
        ),
    ];
    for (args, fragments) in cases {
        let out = run_cli(args);
        assert_input_error(&out, &format!("{args:?}"), fragments);
    }
    assert!(
        !answers_written(answers),
        "no answer file before the flags are checked"
    );
}

fn answers_written(path: &str) -> bool {
    std::fs::read_to_string(path).is_ok_and(|t| t.lines().count() > 1)
}
