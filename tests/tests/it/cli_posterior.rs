//! The `posterior` and `query` commands: PolicyWalk against the exact posterior of
//! `posterior_tiny3`, the local sampler's bookkeeping, determinism, the paper's quadratic
//! first query, and flag validation.

use std::path::{Path, PathBuf};
use std::process::Output;

use active_irl_tests::{Vector, assert_close, cli, flatten, load_vector, temp_dir, vectors_dir};
use serde_json::Value;

fn run(args: &[&str]) -> Output {
    cli().args(args).output().expect("cli runs")
}

fn run_json(args: &[&str]) -> Value {
    let out = run(args);
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|e| panic!("{args:?}: stdout is not JSON: {e}"))
}

fn write_case(test: &str, v: &Vector) -> (String, String) {
    let dir = temp_dir(&format!("{test}-{}", v.name));
    let mdp = dir.join("case.mdp.json");
    let demo = dir.join("case.demo.json");
    std::fs::write(&mdp, serde_json::to_vec(&v.json["mdp"]).unwrap()).unwrap();
    std::fs::write(&demo, serde_json::to_vec(&v.json["demo"]).unwrap()).unwrap();
    (mdp.display().to_string(), demo.display().to_string())
}

fn tiny3(test: &str) -> (Vector, String, String) {
    let v = load_vector("posterior_tiny3");
    let (mdp, demo) = write_case(test, &v);
    (v, mdp, demo)
}

fn rows_of(v: &Value) -> Vec<Vec<f64>> {
    v.as_array()
        .expect("a list of rows")
        .iter()
        .map(flatten)
        .collect()
}

fn assert_shape(out: &Value, s: usize, a: usize) {
    for key in ["mean_policy", "policy_variance"] {
        let rows = rows_of(&out[key]);
        assert_eq!(rows.len(), s, "{key}: S rows");
        assert!(rows.iter().all(|r| r.len() == a), "{key}: rows of A");
    }
    assert_eq!(flatten(&out["entropy"]).len(), s, "entropy: S");
    let query = out["query"].as_u64().expect("query") as usize;
    assert!(query < s, "query {query}");
    let entropy = flatten(&out["entropy"]);
    let max = entropy.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    assert_eq!(entropy[query], max, "the query is the argmax");
    assert_eq!(
        entropy.iter().position(|&h| h == max),
        Some(query),
        "ties to the lowest index"
    );
}

fn assert_normalised(out: &Value) {
    for (x, row) in rows_of(&out["mean_policy"]).iter().enumerate() {
        let sum: f64 = row.iter().sum();
        assert!((sum - 1.0).abs() <= 1e-4, "mean_policy[{x}] sums to {sum}");
    }
}

#[test]
fn mcmc_matches_the_exact_posterior_mean_policy() {
    let (v, mdp, demo) = tiny3("mcmc");
    let s = v.mdp.num_states;
    let a = v.mdp.num_actions();
    let out = run_json(&[
        "posterior",
        &mdp,
        &demo,
        "--method",
        "mcmc",
        "--samples",
        "20000",
        "--thinning",
        "1",
        "--burn-in",
        "0",
        "--delta",
        "0.5",
        "--bounds",
        "-1,1",
        "--eta",
        "5",
        "--seed",
        "2009",
        "--json",
    ]);
    assert_shape(&out, s, a);
    assert_normalised(&out);
    let got: Vec<f32> = flatten(&out["mean_policy"])
        .iter()
        .map(|&x| x as f32)
        .collect();
    assert_close(
        "posterior_tiny3",
        "mean_policy",
        &got,
        &v.expected("posterior_mean_boltzmann"),
        0.02,
    );
    let acceptance = out["acceptance"].as_f64().expect("acceptance for mcmc");
    assert!(
        acceptance > 0.0 && acceptance < 1.0,
        "acceptance {acceptance}"
    );
    assert!(out["solves"].as_u64().is_some_and(|n| n > 0), "solves");
    assert_eq!(flatten(&out["mean_reward"]).len(), s, "mean_reward: S");
    assert!(
        flatten(&out["policy_variance"]).iter().all(|&x| x >= 0.0),
        "variances are >= 0"
    );
}

/// The `N MDP solves` and `theta` of `map`'s human-readable output.
fn map_solves_and_theta(mdp: &str, demo: &str, seed: &str) -> (u64, Vec<f64>) {
    let out = run(&[
        "map", mdp, demo, "--bounds", "-1,1", "--eta", "5", "--seed", seed,
    ]);
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    let first = text.lines().next().unwrap();
    let solves = first
        .split(", ")
        .find_map(|part| part.strip_suffix(" MDP solves"))
        .and_then(|n| n.trim().parse().ok())
        .unwrap_or_else(|| panic!("no solves in {first:?}"));
    let json = run_json(&[
        "map", mdp, demo, "--bounds", "-1,1", "--eta", "5", "--seed", seed, "--json",
    ]);
    (solves, flatten(&json["theta"]))
}

#[test]
fn local_runs_the_map_then_one_solve_per_sample() {
    let (v, mdp, demo) = tiny3("local");
    let samples = 300;
    let out = run_json(&[
        "posterior",
        &mdp,
        &demo,
        "--method",
        "local",
        "--samples",
        &samples.to_string(),
        "--bounds",
        "-1,1",
        "--eta",
        "5",
        "--seed",
        "7",
        "--json",
    ]);
    assert_shape(&out, v.mdp.num_states, v.mdp.num_actions());
    assert_normalised(&out);
    assert!(out.get("acceptance").is_none(), "acceptance only for mcmc");
    let solves = out["solves"].as_u64().expect("solves");
    assert!(solves >= samples, "solves {solves}");
    // The MAP starts from the same seeded jitter as `map --seed`, so its solves and theta
    // are exactly `map`'s; off-box points are clamped, so each sample costs one solve.
    let (map_solves, map_theta) = map_solves_and_theta(&mdp, &demo, "7");
    assert_eq!(solves, map_solves + samples, "MAP solves + N");
    assert_eq!(
        flatten(&out["map_theta"]),
        map_theta,
        "the ball's centre is the MAP"
    );
}

#[test]
fn the_same_seed_gives_the_same_bytes() {
    let (_, mdp, demo) = tiny3("determinism");
    for method in ["mcmc", "local"] {
        let args = |seed: &'static str| {
            vec![
                "posterior".to_string(),
                mdp.clone(),
                demo.clone(),
                "--method".into(),
                method.into(),
                "--samples".into(),
                "200".into(),
                "--bounds".into(),
                "-1,1".into(),
                "--eta".into(),
                "5".into(),
                "--seed".into(),
                seed.into(),
                "--json".into(),
            ]
        };
        let a = cli().args(args("11")).output().unwrap();
        let b = cli().args(args("11")).output().unwrap();
        let c = cli().args(args("12")).output().unwrap();
        assert!(a.status.success() && b.status.success() && c.status.success());
        assert_eq!(a.stdout, b.stdout, "{method}: same seed, same output");
        if method == "mcmc" {
            let ja: Value = serde_json::from_slice(&a.stdout).unwrap();
            let jc: Value = serde_json::from_slice(&c.stdout).unwrap();
            assert_ne!(
                ja["mean_reward"], jc["mean_reward"],
                "another seed, another chain"
            );
        }
    }
}

fn quadratic_files(test: &str) -> (String, String) {
    let dir = temp_dir(test);
    let out = run(&["gen", "quadratic"]);
    assert!(out.status.success());
    let mdp = dir.join("quadratic.mdp.json");
    std::fs::write(&mdp, &out.stdout).unwrap();
    let demo: PathBuf = vectors_dir().join("files/quadratic1d_paper.demo.csv");
    (mdp.display().to_string(), demo.display().to_string())
}

#[test]
fn the_first_quadratic_query_lies_between_the_demonstrated_regions() {
    let (mdp, demo) = quadratic_files("quadratic-query");
    for seed in ["0", "1", "2"] {
        let out = run_json(&[
            "query",
            &mdp,
            &demo,
            "--model",
            "quadratic",
            "--bounds",
            "-1,0,-1,1",
            "--eta",
            "500",
            "--samples",
            "400",
            "--delta",
            "0.05",
            "--count",
            "1",
            "--seed",
            seed,
            "--json",
        ]);
        let states = flatten(&out["states"]);
        assert_eq!(states.len(), 1, "seed {seed}: one state");
        let x = states[0] as usize;
        assert!(
            x > 3 && x < 17,
            "seed {seed}: query {x} (x = {})",
            -1.0 + 0.1 * x as f64
        );
        let entropy = flatten(&out["entropy"]);
        assert_eq!(entropy.len(), 21);
    }
}

#[test]
fn query_takes_distinct_states_in_decreasing_entropy() {
    let (mdp, demo) = quadratic_files("quadratic-count");
    let out = run_json(&[
        "query",
        &mdp,
        &demo,
        "--model",
        "quadratic",
        "--bounds",
        "-1,0,-1,1",
        "--eta",
        "500",
        "--samples",
        "100",
        "--count",
        "5",
        "--seed",
        "3",
        "--json",
    ]);
    let states: Vec<usize> = flatten(&out["states"])
        .iter()
        .map(|&x| x as usize)
        .collect();
    let entropy = flatten(&out["entropy"]);
    assert_eq!(states.len(), 5);
    for (i, &x) in states.iter().enumerate() {
        assert!(!states[..i].contains(&x), "distinct: {states:?}");
        // No state left out has a larger entropy (or an equal one with a lower index).
        for (y, &h) in entropy.iter().enumerate() {
            if !states.contains(&y) {
                assert!(
                    h < entropy[x] || (h == entropy[x] && y > x),
                    "{y} beats {x}"
                );
            }
        }
    }
}

#[test]
fn a_state_action_reward_gives_a_state_action_mean_reward_and_a_grid_picture() {
    let v = load_vector("grid4x4_state_action");
    let (mdp, demo) = write_case("state-action", &v);
    let (s, a) = (v.mdp.num_states, v.mdp.num_actions());
    let out = run_json(&[
        "posterior",
        &mdp,
        &demo,
        "--samples",
        "50",
        "--bounds",
        "0,1",
        "--eta",
        "2",
        "--seed",
        "1",
        "--json",
    ]);
    assert_shape(&out, s, a);
    let reward = rows_of(&out["mean_reward"]);
    assert_eq!(reward.len(), s);
    assert!(reward.iter().all(|r| r.len() == a));
    let human = run(&[
        "posterior",
        &mdp,
        &demo,
        "--method",
        "local",
        "--samples",
        "20",
        "--bounds",
        "0,1",
        "--eta",
        "2",
        "--seed",
        "1",
    ]);
    assert!(human.status.success());
    let text = String::from_utf8(human.stdout).unwrap();
    assert!(text.starts_with("posterior by local: 20 samples"), "{text}");
    assert!(text.contains("query: state"), "{text}");
    if let Some(grid) = v.mdp.grid {
        let picture: Vec<&str> = text
            .lines()
            .skip_while(|l| !l.starts_with("entropy"))
            .skip(1)
            .take(grid.height)
            .collect();
        assert_eq!(picture.len(), grid.height, "{text}");
        for line in picture {
            let digits: Vec<&str> = line.split_whitespace().collect();
            assert_eq!(digits.len(), grid.width, "{line:?}");
            assert!(
                digits
                    .iter()
                    .all(|d| d.len() == 1 && d.as_bytes()[0].is_ascii_digit())
            );
        }
    }
}

fn assert_rejected(args: &[&str], flag: &str) {
    let out = run(args);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{args:?}: {stderr}");
    assert!(out.stdout.is_empty(), "{args:?}: nothing on stdout");
    assert!(stderr.contains(flag), "{args:?}: {stderr:?} names {flag}");
}

#[test]
fn bad_flags_exit_2_naming_the_flag() {
    let (_, mdp, demo) = tiny3("bad-flags");
    let base = |command: &'static str| -> Vec<String> {
        [
            command,
            &mdp,
            &demo,
            "--bounds",
            "-1,1",
            "--eta",
            "5",
            "--seed",
            "1",
            "--samples",
            "10",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect()
    };
    let cases: &[(&[&str], &str)] = &[
        (&["--samples", "0"], "--samples"),
        (&["--bins", "0"], "--bins"),
        (&["--radius", "-1", "--method", "local"], "--radius"),
        (&["--radius", "-1"], "--radius"),
        (&["--delta", "0"], "--delta"),
        (&["--delta", "nan"], "--delta"),
        (&["--method", "foo"], "--method"),
        (&["--bounds", "1,0"], "--bounds"),
        (&["--thinning", "0"], "--thinning"),
        (&["--eta", "-1"], "--eta"),
    ];
    for command in ["posterior", "query"] {
        for (extra, flag) in cases {
            let mut args = base(command);
            if command == "query" {
                args.extend(["--count".to_string(), "1".to_string()]);
            }
            // A later flag overrides the base's value.
            let overridden: Vec<String> =
                if extra[0] == "--samples" || extra[0] == "--bounds" || extra[0] == "--eta" {
                    let mut a = args.clone();
                    let at = a.iter().position(|x| x == extra[0]).unwrap();
                    a[at + 1] = extra[1].to_string();
                    a
                } else {
                    let mut a = args.clone();
                    a.extend(extra.iter().map(|s| s.to_string()));
                    a
                };
            let refs: Vec<&str> = overridden.iter().map(String::as_str).collect();
            assert_rejected(&refs, flag);
        }
    }
    for count in ["0", "4", "-2"] {
        let mut args = base("query");
        args.extend(["--count".to_string(), count.to_string()]);
        let refs: Vec<&str> = args.iter().map(String::as_str).collect();
        assert_rejected(&refs, "--count");
    }
}

#[test]
fn a_missing_file_exits_2_with_nothing_on_stdout() {
    let (_, _, demo) = tiny3("missing");
    let missing = Path::new(&demo).with_file_name("nope.mdp.json");
    let out = run(&[
        "posterior",
        &missing.display().to_string(),
        &demo,
        "--bounds",
        "-1,1",
        "--eta",
        "5",
        "--seed",
        "1",
        "--samples",
        "10",
    ]);
    assert_eq!(out.status.code(), Some(2));
    assert!(out.stdout.is_empty());
}

#[test]
fn the_library_call_warm_starts_the_local_map() {
    use active_irl::cli::ModelChoice;
    use active_irl::posterior::{Method, PosteriorSettings, estimate_posterior};
    use rand_core::SeedableRng;
    use rand_xoshiro::Xoshiro256PlusPlus;

    let v = load_vector("posterior_tiny3");
    let mut settings = PosteriorSettings::new(Method::Local, v.eta, &[-1.0, 1.0], 100);
    settings.model = ModelChoice::Tabular;
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(5);
    let cold = estimate_posterior(&v.mdp, &v.demo, &settings, &mut rng, None).unwrap();
    let map = cold.map_theta.clone().expect("local has a MAP");
    assert_eq!(cold.last_theta, map);
    assert!(cold.acceptance.is_none());
    let warm = estimate_posterior(&v.mdp, &v.demo, &settings, &mut rng, Some(&map)).unwrap();
    assert!(
        warm.solves < cold.solves,
        "warm {} < cold {}",
        warm.solves,
        cold.solves
    );
    // The warm ascent only continues the cold one (the MAP stops on a small gain, so it may
    // still creep a little along the likelihood's flat directions).
    let warm_map = warm.map_theta.clone().unwrap();
    for (w, c) in warm_map.iter().zip(&map) {
        assert!((w - c).abs() < 5e-2, "{warm_map:?} vs {map:?}");
    }
    assert_eq!(warm.top_states(2).len(), 2);
    assert_eq!(warm.top_states(9).len(), v.mdp.num_states);
    assert_eq!(warm.top_states(1), vec![warm.query]);

    // MCMC from a warm start: the chain starts at the snapped point and stays on the grid.
    settings.method = Method::Mcmc;
    settings.delta = Some(0.5);
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(5);
    let chain = estimate_posterior(&v.mdp, &v.demo, &settings, &mut rng, Some(&map)).unwrap();
    assert!(chain.acceptance.is_some_and(|a| a > 0.0 && a < 1.0));
    assert_eq!(chain.last_theta.len(), v.mdp.num_states);
    assert!(
        chain
            .last_theta
            .iter()
            .all(|t| ((t + 1.0) / 0.5 - ((t + 1.0) / 0.5).round()).abs() < 1e-3),
        "on the grid: {:?}",
        chain.last_theta
    );
    // Bad settings are input errors (exit code 2) naming the flag.
    settings.samples = 0;
    let err = estimate_posterior(&v.mdp, &v.demo, &settings, &mut rng, None).unwrap_err();
    assert_eq!(err.code, 2);
    assert!(err.message.contains("--samples"), "{}", err.message);
}
