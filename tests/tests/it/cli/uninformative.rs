//! States that can teach nothing and states a user excludes are never asked: a
//! FrozenLake-like grid whose holes are absorbing (every action stays, reward 0) under every
//! criterion in `active` and `query`, and `--exclude-states` in both.

use std::path::Path;

use active_irl_tests::{assert_input_error, run_cli, run_json, run_ok, temp_dir};
use serde_json::Value;

/// FrozenLake 4x4's holes (cells (1,1), (3,1), (3,2), (0,3)).
const HOLES: [u64; 4] = [5, 7, 11, 12];

/// A 4 x 4 grid (slip 0.2, the goal at (3,3)) whose holes absorb: each of their actions
/// stays with probability 1, reward 0. Returns the MDP's path and a demonstration's (two
/// pairs away from the holes).
fn frozen_lake(dir: &Path) -> (String, String) {
    let out = run_ok(&[
        "gen",
        "gridworld",
        "--width",
        "4",
        "--height",
        "4",
        "--reward",
        "goal",
        "--goal",
        "3,3",
        "--slip",
        "0.2",
    ]);
    let mut v: Value = serde_json::from_slice(&out.stdout).unwrap();
    for &h in &HOLES {
        let stay = serde_json::json!([[h, 1.0]]);
        v["transitions"][h as usize] = Value::Array(vec![stay; 4]);
        v["reward"][h as usize] = serde_json::json!(0.0);
    }
    let mdp = dir.join("lake.mdp.json");
    std::fs::write(&mdp, serde_json::to_vec(&v).unwrap()).unwrap();
    let demo = dir.join("demo.csv");
    std::fs::write(&demo, "state,action\n0,E\n14,E\n").unwrap();
    (
        mdp.to_str().unwrap().to_string(),
        demo.to_str().unwrap().to_string(),
    )
}

/// Every state asked over an `active --json` run's iterations.
fn asked(v: &Value) -> Vec<u64> {
    v["iterations"]
        .as_array()
        .unwrap()
        .iter()
        .flat_map(|it| it["queries"].as_array().unwrap().clone())
        .map(|q| q.as_u64().unwrap())
        .collect()
}

const CRITERIA: [&str; 6] = [
    "entropy",
    "information-gain",
    "var",
    "variance",
    "random",
    "fresh",
];

/// `active` with every criterion and several seeds never asks a hole (the criteria's scores
/// are level there, and `random` and `fresh` drew them), and says that four states were
/// left out as uninformative.
#[test]
fn active_never_asks_an_absorbing_hole() {
    let dir = temp_dir("uninformative-active");
    let (mdp, demo) = frozen_lake(&dir);
    let (mut holes_asked, mut left_out) = (Vec::new(), Vec::new());
    for criterion in CRITERIA {
        for seed in ["0", "1", "2"] {
            let answers = dir.join(format!("answers-{criterion}-{seed}.csv"));
            let v = run_json(&[
                "active",
                &mdp,
                "--algorithm",
                "2",
                "--demo",
                &demo,
                "--target",
                &mdp,
                "--strategy",
                criterion,
                "--seed",
                seed,
                "--iterations",
                "3",
                "--queries-per-iter",
                "3",
                "--samples",
                "10",
                "--eta",
                "20",
                "--json",
                "--out",
                answers.to_str().unwrap(),
            ]);
            let asked = asked(&v);
            assert_eq!(asked.len(), 9, "{criterion} seed {seed}: {asked:?}");
            if asked.iter().any(|x| HOLES.contains(x)) {
                holes_asked.push(format!("{criterion} seed {seed}: {asked:?}"));
            }
            left_out.push((criterion, v["left_out"].clone()));
        }
    }
    assert!(holes_asked.is_empty(), "holes asked: {holes_asked:?}");
    for (criterion, l) in left_out {
        assert_eq!(l["uninformative"], 4, "{criterion}");
        assert_eq!(l["excluded"], 0, "{criterion}");
    }
}

/// With more queries per iteration than askable states, an iteration asks every askable
/// state once (12 of the 16), and the text says what was left out.
#[test]
fn active_asks_fewer_when_fewer_states_can_teach() {
    let dir = temp_dir("uninformative-fewer");
    let (mdp, demo) = frozen_lake(&dir);
    let answers = dir.join("answers.csv");
    let answers = answers.to_str().unwrap();
    let args = |json: bool| {
        let mut a = vec![
            "active",
            &mdp,
            "--algorithm",
            "2",
            "--demo",
            &demo,
            "--target",
            &mdp,
            "--strategy",
            "fresh",
            "--iterations",
            "1",
            "--queries-per-iter",
            "14",
            "--samples",
            "5",
            "--out",
            answers,
        ];
        if json {
            a.push("--json");
        }
        a.iter().map(|s| s.to_string()).collect::<Vec<_>>()
    };
    let v = run_json(&args(true));
    let mut asked = asked(&v);
    asked.sort_unstable();
    let askable: Vec<u64> = (0..16).filter(|x| !HOLES.contains(x)).collect();
    assert_eq!(asked, askable);
    let _ = std::fs::remove_file(answers);
    let text = String::from_utf8(run_ok(&args(false)).stdout).unwrap();
    assert!(
        text.contains(
            "left out: 4 states (every action alike, no answer can inform: 4; excluded: 0)"
        ),
        "{text}"
    );
}

/// `query` never returns a hole either, whatever the criterion, and scores them 0.
#[test]
fn query_never_returns_an_absorbing_hole() {
    let dir = temp_dir("uninformative-query");
    let (mdp, demo) = frozen_lake(&dir);
    for criterion in CRITERIA {
        for seed in ["0", "1", "2", "3"] {
            let v = run_json(&[
                "query",
                &mdp,
                &demo,
                "--count",
                "6",
                "--strategy",
                criterion,
                "--method",
                "local",
                "--eta",
                "20",
                "--bounds",
                "0,1",
                "--samples",
                "10",
                "--seed",
                seed,
                "--json",
            ]);
            let states: Vec<u64> = v["states"]
                .as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_u64().unwrap())
                .collect();
            assert_eq!(states.len(), 6, "{criterion}");
            assert!(
                states.iter().all(|x| !HOLES.contains(x)),
                "{criterion} seed {seed}: {states:?}"
            );
            for &h in &HOLES {
                assert_eq!(v["scores"][h as usize], 0.0, "{criterion}: hole {h}");
            }
            assert_eq!(v["left_out"]["uninformative"], 4);
        }
    }
}

/// `--exclude-states` is honoured by `query` and `active` (on a grid without holes), counted
/// in the output, and a state out of range is an input error naming the flag.
#[test]
fn excluded_states_are_never_asked() {
    let dir = temp_dir("uninformative-exclude");
    let out = run_ok(&[
        "gen",
        "gridworld",
        "--width",
        "3",
        "--height",
        "3",
        "--reward",
        "random",
        "--seed",
        "1",
    ]);
    let mdp = dir.join("grid.mdp.json");
    std::fs::write(&mdp, &out.stdout).unwrap();
    let mdp = mdp.to_str().unwrap();
    let demo = dir.join("demo.csv");
    std::fs::write(&demo, "state,action\n0,E\n").unwrap();
    let demo = demo.to_str().unwrap();
    let excluded = [1u64, 2, 4, 6, 8];
    for criterion in ["entropy", "random", "fresh"] {
        for seed in ["0", "1", "2"] {
            let v = run_json(&[
                "query",
                mdp,
                demo,
                "--count",
                "4",
                "--strategy",
                criterion,
                "--method",
                "local",
                "--eta",
                "5",
                "--bounds",
                "0,1",
                "--samples",
                "10",
                "--seed",
                seed,
                "--exclude-states",
                "1,2,4,6,8",
                "--json",
            ]);
            let mut states: Vec<u64> = v["states"]
                .as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_u64().unwrap())
                .collect();
            states.sort_unstable();
            assert_eq!(states, [0, 3, 5, 7], "{criterion} seed {seed}");
            assert_eq!(v["left_out"]["excluded"], 5);
            assert_eq!(v["left_out"]["uninformative"], 0);

            let answers = dir.join(format!("answers-{criterion}-{seed}.csv"));
            let v = run_json(&[
                "active",
                mdp,
                "--algorithm",
                "2",
                "--demo",
                demo,
                "--target",
                mdp,
                "--strategy",
                criterion,
                "--seed",
                seed,
                "--iterations",
                "3",
                "--queries-per-iter",
                "2",
                "--samples",
                "10",
                "--exclude-states",
                "1,2,4,6,8",
                "--json",
                "--out",
                answers.to_str().unwrap(),
            ]);
            let asked = asked(&v);
            assert_eq!(asked.len(), 6);
            assert!(
                asked.iter().all(|x| !excluded.contains(x)),
                "{criterion} seed {seed}: {asked:?}"
            );
            assert_eq!(v["left_out"]["excluded"], 5);
        }
    }
    let out = run_cli(&[
        "query",
        mdp,
        demo,
        "--count",
        "1",
        "--method",
        "local",
        "--eta",
        "5",
        "--bounds",
        "0,1",
        "--samples",
        "10",
        "--seed",
        "0",
        "--exclude-states",
        "9",
    ]);
    assert_input_error(&out, "a state out of range", &["--exclude-states", "9"]);
    let answers = dir.join("answers-all.csv");
    let out = run_cli(&[
        "active",
        mdp,
        "--algorithm",
        "2",
        "--target",
        mdp,
        "--exclude-states",
        "0,1,2,3,4,5,6,7,8",
        "--out",
        answers.to_str().unwrap(),
    ]);
    assert_input_error(
        &out,
        "every state excluded",
        &["--exclude-states", "every state"],
    );
}
