//! The `posterior` and `query` commands: PolicyWalk against the exact posterior of
//! `posterior_tiny3`, the local sampler's bookkeeping, determinism, the paper's quadratic
//! first query, and flag validation.

use std::path::Path;

use active_irl_tests::table::{Named, for_each_case};
use active_irl_tests::{
    Vector, assert_close, assert_input_error, cli, flatten, load_vector, quadratic_files, run_cli,
    run_json, temp_dir, write_case,
};
use serde_json::Value;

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
    let s = v.mdp.num_states();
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
    // The README's PolicyWalk tolerance at this chain length (20,000 steps): 4 sd / sqrt(n).
    let tol = v.json["meta"]["recommended_tolerance"]["n=20000"]["policy"]
        .as_f64()
        .expect("the vector's tolerance at 20,000 steps");
    assert_close(
        "posterior_tiny3",
        "mean_policy",
        &got,
        &v.expected("posterior_mean_boltzmann"),
        tol,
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
    let out = run_cli(&[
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
    assert_shape(&out, v.mdp.num_states(), v.mdp.num_actions());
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

#[test]
fn the_first_quadratic_query_lies_between_the_demonstrated_regions() {
    let (mdp, demo) = quadratic_files(&temp_dir("quadratic-query"));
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
    let (mdp, demo) = quadratic_files(&temp_dir("quadratic-count"));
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
    let (s, a) = (v.mdp.num_states(), v.mdp.num_actions());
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
    let human = run_cli(&[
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
    if let Some(grid) = v.mdp.grid() {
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

/// A bad flag value of `posterior` and `query`.
struct BadFlag {
    name: &'static str,
    /// The commands it is tried with.
    commands: &'static [&'static str],
    /// Flag-value pairs: each replaces the base's value of its flag, or is appended.
    args: &'static [&'static str],
    /// What stderr must name.
    flag: &'static str,
}

const fn bad(
    name: &'static str,
    commands: &'static [&'static str],
    args: &'static [&'static str],
    flag: &'static str,
) -> BadFlag {
    BadFlag {
        name,
        commands,
        args,
        flag,
    }
}

const BOTH: &[&str] = &["posterior", "query"];

#[rustfmt::skip]
const BAD_FLAGS: &[BadFlag] = &[
    bad("samples_0",             BOTH, &["--samples", "0"], "--samples"),
    bad("bins_0",                BOTH, &["--bins", "0"], "--bins"),
    bad("radius_negative_local", BOTH, &["--radius", "-1", "--method", "local"], "--radius"),
    bad("radius_negative",       BOTH, &["--radius", "-1"], "--radius"),
    bad("delta_0",               BOTH, &["--delta", "0"], "--delta"),
    bad("delta_nan",             BOTH, &["--delta", "nan"], "--delta"),
    bad("algorithm_unknown",     BOTH, &["--method", "foo"], "--algorithm"),
    bad("bounds_inverted",       BOTH, &["--bounds", "1,0"], "--bounds"),
    bad("thinning_0",            BOTH, &["--thinning", "0"], "--thinning"),
    bad("eta_negative",          BOTH, &["--eta", "-1"], "--eta"),
    bad("count_0",               &["query"], &["--count", "0"], "--count"),
    bad("count_above_states",    &["query"], &["--count", "4"], "--count"),
    bad("count_negative",        &["query"], &["--count", "-2"], "--count"),
];

impl Named for BadFlag {
    fn name(&self) -> &str {
        self.name
    }
}

/// The arguments of `command` on `mdp` and `demo` that the flag tests vary.
fn base_args<'a>(command: &'a str, mdp: &'a str, demo: &'a str) -> Vec<&'a str> {
    vec![
        command,
        mdp,
        demo,
        "--bounds",
        "-1,1",
        "--eta",
        "5",
        "--seed",
        "1",
        "--samples",
        "10",
    ]
}

#[test]
fn bad_flags_exit_2_naming_the_flag() {
    let (_, mdp, demo) = tiny3("bad-flags");
    for_each_case(BAD_FLAGS, |c| {
        for &command in c.commands {
            let mut args = base_args(command, &mdp, &demo);
            if command == "query" {
                args.extend(["--count", "1"]);
            }
            for pair in c.args.chunks(2) {
                match args.iter().position(|a| *a == pair[0]) {
                    Some(at) => args[at + 1] = pair[1],
                    None => args.extend(pair),
                }
            }
            assert_input_error(&run_cli(&args), &format!("{args:?}"), &[c.flag]);
        }
    });
}

#[test]
fn a_missing_file_exits_2_with_nothing_on_stdout() {
    let (_, _, demo) = tiny3("missing");
    let missing = Path::new(&demo).with_file_name("nope.mdp.json");
    let missing = missing.display().to_string();
    let out = run_cli(&base_args("posterior", &missing, &demo));
    assert_input_error(&out, "a missing MDP file", &["nope.mdp.json"]);
}

#[test]
fn the_library_call_warm_starts_the_local_map() {
    use active_irl::estimation::{Method, PosteriorSettings, estimate_posterior};
    use active_irl::model::ModelChoice;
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
    assert_eq!(warm.top_states(9).len(), v.mdp.num_states());
    assert_eq!(warm.top_states(1), vec![warm.query]);

    // MCMC from a warm start: the chain starts at the snapped point and stays on the grid.
    settings.method = Method::Mcmc;
    settings.delta = Some(0.5);
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(5);
    let chain = estimate_posterior(&v.mdp, &v.demo, &settings, &mut rng, Some(&map)).unwrap();
    assert!(chain.acceptance.is_some_and(|a| a > 0.0 && a < 1.0));
    assert_eq!(chain.last_theta.len(), v.mdp.num_states());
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
