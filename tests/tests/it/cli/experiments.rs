//! Smoke tests of `active-irl experiment ...` at reduced settings: the files are written and
//! their shapes and values are sane. The paper's claims are measured by the full runs
//! (docs/RESULTS.md), not asserted here, except two of the puddle world's: its fitted
//! Q-iteration against the exact lattice solution, and where its first two iterations ask.

use std::path::Path;

use active_irl_tests::{assert_input_error, cli, run_cli, run_ok, temp_dir};
use serde_json::Value;

fn run(args: &[&str]) -> String {
    String::from_utf8_lossy(&run_ok(args).stdout).into_owned()
}

fn read(dir: &Path, name: &str) -> String {
    std::fs::read_to_string(dir.join(name)).unwrap_or_else(|e| panic!("{name}: {e}"))
}

fn summary(dir: &Path) -> Value {
    serde_json::from_str(&read(dir, "summary.json")).expect("summary.json is JSON")
}

fn assert_svg(dir: &Path, name: &str) {
    let svg = read(dir, name);
    assert!(svg.starts_with("<svg"), "{name} is an SVG");
    assert!(svg.trim_end().ends_with("</svg>"), "{name} is complete");
}

fn rows(csv: &str, header: &str) -> Vec<Vec<String>> {
    let mut lines = csv.lines();
    assert_eq!(lines.next(), Some(header), "CSV header");
    lines
        .map(|l| l.split(',').map(str::to_string).collect::<Vec<_>>())
        .inspect(|r| assert_eq!(r.len(), header.split(',').count(), "columns: {r:?}"))
        .collect()
}

fn check_common(s: &Value) {
    assert!(s["settings"].is_object(), "settings");
    assert!(!s["seeds"].is_null(), "seeds");
    let wall = s["wall_seconds"].as_f64().expect("wall_seconds");
    assert!(wall >= 0.0 && wall.is_finite());
    assert!(s["mdp_solves"].as_u64().is_some(), "mdp_solves");
}

#[test]
fn quadratic_writes_queries_and_optimality() {
    let dir = temp_dir("experiment-quadratic");
    let out = dir.to_str().unwrap();
    let text = run(&[
        "experiment",
        "quadratic",
        "--trials",
        "2",
        "--samples",
        "40",
        "--burn-in",
        "50",
        "--iterations",
        "3",
        "--seed",
        "1",
        "--out",
        out,
    ]);
    assert!(text.contains("quadratic"), "{text}");
    let r = rows(&read(&dir, "queries.csv"), "trial,iteration,state,x");
    assert_eq!(r.len(), 2 * 3, "one row per trial and iteration");
    for row in &r {
        let state: usize = row[2].parse().unwrap();
        let x: f64 = row[3].parse().unwrap();
        assert!(state < 21);
        assert!((x - (-1.0 + 0.1 * state as f64)).abs() < 1e-6, "{row:?}");
    }
    let s = summary(&dir);
    check_common(&s);
    let by = s["optimal_by_iteration"]
        .as_array()
        .expect("optimal_by_iteration");
    assert_eq!(by.len(), 3);
    // Each fraction is a count of the 2 trials.
    for f in by {
        let f = f.as_f64().unwrap();
        assert!(
            [0.0, 0.5, 1.0].contains(&f),
            "{f} is not a fraction of 2 trials"
        );
    }
    assert_svg(&dir, "figure3.svg");
}

/// Checks `curve.csv` against `trials.csv` for a grid of `num_states` states: each trial's
/// error is a policy error (a whole number of states out of `num_states`), and each curve
/// point is the mean and standard error of the trials' errors at its size.
fn check_curve(dir: &Path, trials: usize, sizes: &[usize], num_states: usize) {
    let r = rows(
        &read(dir, "curve.csv"),
        "strategy,demo_size,mean_error,std_error,trials",
    );
    let per_trial = rows(&read(dir, "trials.csv"), "strategy,trial,demo_size,error");
    assert_eq!(
        per_trial.len(),
        2 * trials * sizes.len(),
        "one row per trial and size"
    );
    for t in &per_trial {
        let e: f64 = t[3].parse().unwrap();
        let wrong = e * num_states as f64;
        assert!(
            (wrong - wrong.round()).abs() < 1e-4 && (0.0..=num_states as f64).contains(&wrong),
            "{t:?}: not a fraction of the {num_states} states"
        );
    }
    assert_eq!(r.len(), 2 * sizes.len());
    for strategy in ["active", "random"] {
        let mine: Vec<&Vec<String>> = r.iter().filter(|row| row[0] == strategy).collect();
        let got: Vec<usize> = mine.iter().map(|row| row[1].parse().unwrap()).collect();
        assert_eq!(got, sizes, "{strategy}: increasing demonstration sizes");
        for row in mine {
            let (mean, se): (f64, f64) = (row[2].parse().unwrap(), row[3].parse().unwrap());
            assert_eq!(row[4].parse::<usize>().unwrap(), trials);
            // The curve is the mean and standard error of the trials' errors at that size
            // (recomputed here from trials.csv, written with 6 decimals).
            let errors: Vec<f64> = per_trial
                .iter()
                .filter(|t| t[0] == strategy && t[2] == row[1])
                .map(|t| t[3].parse().unwrap())
                .collect();
            assert_eq!(
                errors.len(),
                trials,
                "{strategy} at {}: one error per trial",
                row[1]
            );
            let n = errors.len() as f64;
            let m = errors.iter().sum::<f64>() / n;
            let sd = (errors.iter().map(|e| (e - m) * (e - m)).sum::<f64>() / (n - 1.0)).sqrt();
            assert!(
                (mean - m).abs() <= 1e-6,
                "{row:?}: mean of {errors:?} is {m}"
            );
            assert!(
                (se - sd / n.sqrt()).abs() <= 1e-6,
                "{row:?}: stderr of {errors:?}"
            );
        }
    }
    // Both strategies start from the same initial demonstration, so the same first error.
    let first: Vec<&String> = r
        .iter()
        .filter(|row| row[1] == "10")
        .map(|row| &row[2])
        .collect();
    assert_eq!(first[0], first[1], "same learner, same start");
}

#[test]
fn gridworld_goal_writes_the_curve() {
    let dir = temp_dir("experiment-gridworld-goal");
    let text = run(&[
        "experiment",
        "gridworld",
        "--reward",
        "goal",
        "--size",
        "8",
        "--trials",
        "3",
        "--samples",
        "5",
        "--queries-per-iter",
        "5",
        "--max-pairs",
        "30",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(text.contains("active"), "{text}");
    check_curve(&dir, 3, &[10, 15, 20, 25, 30], 64);
    let s = summary(&dir);
    check_common(&s);
    assert!(s["pairs_to_reach_threshold"].is_object());
    assert_eq!(
        s["goal_table_solves"].as_u64(),
        Some(64),
        "one solve per goal cell"
    );
    assert_svg(&dir, "figure6-goal.svg");
}

#[test]
fn gridworld_runs_do_not_depend_on_the_thread_count() {
    let curve = |threads: &str, name: &str| {
        let dir = temp_dir(name);
        let out = cli()
            .env("RAYON_NUM_THREADS", threads)
            .args([
                "experiment",
                "gridworld",
                "--size",
                "6",
                "--trials",
                "4",
                "--samples",
                "5",
                "--queries-per-iter",
                "4",
                "--max-pairs",
                "22",
                "--out",
                dir.to_str().unwrap(),
            ])
            .output()
            .unwrap();
        assert!(out.status.success());
        read(&dir, "curve.csv")
    };
    assert_eq!(curve("1", "threads-1"), curve("2", "threads-2"));
}

#[test]
fn gridworld_general_writes_the_curve() {
    let dir = temp_dir("experiment-gridworld-general");
    run(&[
        "experiment",
        "gridworld",
        "--reward",
        "general",
        "--size",
        "5",
        "--trials",
        "2",
        "--samples",
        "5",
        "--queries-per-iter",
        "5",
        "--max-pairs",
        "20",
        "--out",
        dir.to_str().unwrap(),
    ]);
    check_curve(&dir, 2, &[10, 15, 20], 25);
    let s = summary(&dir);
    check_common(&s);
    assert!(s["mdp_solves"].as_u64().unwrap() > 0);
    assert_svg(&dir, "figure6-general.svg");
}

#[test]
fn cost_reports_both_methods() {
    let dir = temp_dir("experiment-cost");
    run(&[
        "experiment",
        "cost",
        "--size",
        "5",
        "--trials",
        "1",
        "--burn-in",
        "50",
        "--mcmc-samples",
        "50",
        "--samples",
        "5",
        "--out",
        dir.to_str().unwrap(),
    ]);
    let s = summary(&dir);
    check_common(&s);
    assert_eq!(s["algorithm1"]["steps"].as_u64(), Some(50 + 50 * 5));
    assert!(s["algorithm1"]["solves"].as_f64().unwrap() > 0.0);
    assert!(s["algorithm1"]["seconds"].as_f64().unwrap() >= 0.0);
    assert!(s["algorithm2"]["solves"].as_f64().unwrap() >= 5.0);
    assert!(s["algorithm2"]["seconds"].as_f64().unwrap() >= 0.0);
    assert_svg(&dir, "cost.svg");
}

#[test]
fn bad_flags_are_input_errors() {
    let dir = temp_dir("experiment-bad");
    let out = run_cli(&[
        "experiment",
        "gridworld",
        "--trials",
        "0",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert_input_error(&out, "--trials 0", &["--trials"]);
}

#[test]
fn puddle_writes_samples_and_queries() {
    for regressor in ["kernel", "rbf"] {
        let dir = temp_dir(&format!("experiment-puddle-{regressor}"));
        run(&[
            "experiment",
            "puddle",
            "--regressor",
            regressor,
            "--iterations",
            "2",
            "--samples",
            "8",
            "--burn-in",
            "4",
            "--batch",
            "400",
            "--rbf",
            "4",
            "--grid",
            "8",
            "--queries-per-iter",
            "3",
            "--out",
            dir.to_str().unwrap(),
        ]);
        let samples = rows(
            &read(&dir, "samples.csv"),
            "iteration,sample,mu_goal_x,mu_goal_y,mu_puddle_x,mu_puddle_y,r_goal,r_puddle",
        );
        assert_eq!(samples.len(), 2 * 8, "N samples per iteration");
        for row in &samples {
            let v: Vec<f64> = row[2..].iter().map(|x| x.parse().unwrap()).collect();
            assert!(
                v[..4].iter().all(|m| (0.0..=1.0).contains(m)),
                "centres in the square: {row:?}"
            );
            assert!(
                (0.0..=2.0).contains(&v[4]) && (-2.0..=0.0).contains(&v[5]),
                "{row:?}"
            );
        }
        let queries = rows(&read(&dir, "queries.csv"), "iteration,state,x,y,action");
        assert_eq!(queries.len(), 2 * 3);
        let s = summary(&dir);
        check_common(&s);
        assert_eq!(s["settings"]["regressor"], regressor);
        // An 8 x 8 lattice is not one move per cell: no exact reference.
        assert!(s["fqi"]["lattice_reference"].is_null(), "{}", s["fqi"]);
        for it in s["iterations"].as_array().expect("iterations") {
            let near = |key: &str| it[key].as_u64().unwrap_or_else(|| panic!("{key}: {it}"));
            assert!(
                near("queries_near_goal") + near("queries_near_puddle") <= 3,
                "{it}"
            );
            assert!(it["queries_puddle_sensitive"].is_null(), "{it}");
        }
        assert_svg(&dir, "figure5.svg");
    }
}

/// The target's fitted Q-iteration at the default batch, lattice and discount (`--grid 20`,
/// one move per cell, so the summary has the exact lattice solution): the kernel averager
/// converges and its greedy policy is optimal in at least 90% of the 400 cells; ridge least
/// squares on RBFs reaches the sweep limit and is optimal in fewer.
#[test]
fn puddle_fitted_q_iteration_against_the_exact_lattice_solution() {
    for (regressor, converges) in [("kernel", true), ("rbf", false)] {
        let dir = temp_dir(&format!("experiment-puddle-check-{regressor}"));
        run(&[
            "experiment",
            "puddle",
            "--regressor",
            regressor,
            "--iterations",
            "1",
            "--samples",
            "8",
            "--burn-in",
            "4",
            "--queries-per-iter",
            "3",
            "--out",
            dir.to_str().unwrap(),
        ]);
        let fqi = &summary(&dir)["fqi"];
        assert_eq!(fqi["target_converged"], converges, "{regressor}: {fqi}");
        let exact = &fqi["lattice_reference"];
        assert_eq!(exact["cells"], 400, "{fqi}");
        let optimal = exact["target_greedy_optimal_cells"]
            .as_u64()
            .expect("cells");
        assert_eq!(
            optimal >= 360,
            converges,
            "{regressor}: {optimal} optimal cells"
        );
        for key in ["goal_sensitive_cells", "puddle_sensitive_cells"] {
            let n = exact[key].as_u64().expect(key);
            assert!((10..=200).contains(&n), "{key}: {n}");
        }
    }
}

/// Where the default run stands and asks in its first two iterations (N = 800, 10 queries
/// each, an initial demonstration of 30 cells): after the first, both centres within 0.1 of
/// the target's (the paper's "already spread around the true parameters") and at least 3
/// queries among the cells that locate the puddle (whose exact greedy action changes when it
/// moves by one move); in the second, at least one within `sqrt(alpha)` of the puddle.
/// The slowest test of this file: two full iterations, about 20 s on two cores.
#[test]
fn puddle_samples_stand_around_the_target_and_the_queries_reach_the_puddle() {
    let dir = temp_dir("experiment-puddle-queries");
    run(&[
        "experiment",
        "puddle",
        "--iterations",
        "2",
        "--out",
        dir.to_str().unwrap(),
    ]);
    let s = summary(&dir);
    let its = s["iterations"].as_array().expect("iterations");
    let count = |i: usize, key: &str| its[i][key].as_u64().unwrap_or_else(|| panic!("{key}"));
    let error = |i: usize, key: &str| its[i][key].as_f64().unwrap_or_else(|| panic!("{key}"));
    assert!(error(0, "goal_centre_error") < 0.1, "{}", its[0]);
    assert!(error(0, "puddle_centre_error") < 0.1, "{}", its[0]);
    assert!(count(0, "queries_puddle_sensitive") >= 3, "{}", its[0]);
    assert!(count(1, "queries_near_puddle") >= 1, "{}", its[1]);
}
