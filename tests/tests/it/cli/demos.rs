//! Demonstrations as files: `gen demo` (its pairs follow the target's policy, its
//! trajectories the MDP's transitions, its flags and seed are honoured), states by name or by
//! index in the demonstration files (the same results either way, bad names refused), and the
//! text outputs that label states with both.

use std::path::Path;

use active_irl_tests::{assert_input_error, flatten, run_cli, run_json, run_ok, temp_dir};
use serde_json::Value;

/// A 6 x 6 grid world with a smooth reward (seed 2), written into `dir`.
fn grid(dir: &Path) -> String {
    let out = run_ok(&[
        "gen",
        "gridworld",
        "--width",
        "6",
        "--height",
        "6",
        "--reward",
        "smooth",
        "--seed",
        "2",
    ]);
    let path = dir.join("grid.mdp.json");
    std::fs::write(&path, &out.stdout).unwrap();
    path.to_str().unwrap().to_string()
}

/// The pairs `(state, action index)` of a CSV demonstration with actions named N, S, E, W.
fn csv_pairs(text: &str) -> Vec<(usize, usize)> {
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("state,action"));
    lines
        .map(|line| {
            let (s, a) = line.split_once(',').expect("state,action");
            let a = ["N", "S", "E", "W"]
                .iter()
                .position(|n| *n == a)
                .unwrap_or_else(|| panic!("action {a:?} written by name"));
            (s.parse().expect("a state index"), a)
        })
        .collect()
}

/// `gen demo` with `args` after the target: its stdout as text.
fn gen_demo(target: &str, args: &[&str]) -> String {
    let mut all = vec!["gen", "demo", target];
    all.extend_from_slice(args);
    String::from_utf8(run_ok(&all).stdout).unwrap()
}

/// How many pairs take an action optimal for the target (`solve`'s `Q*`, the policy error's
/// tie tolerance).
fn optimal_count(mdp: &str, pairs: &[(usize, usize)]) -> usize {
    let solved = run_json(&["solve", mdp, "--json"]);
    let q: Vec<Vec<f64>> = solved["q"]
        .as_array()
        .unwrap()
        .iter()
        .map(flatten)
        .collect();
    pairs
        .iter()
        .filter(|&&(x, a)| {
            let v = q[x].iter().cloned().fold(f64::NEG_INFINITY, f64::max);
            q[x][a] >= v - 1e-6 * (1.0 + v.abs())
        })
        .count()
}

#[test]
fn greedy_pairs_take_an_optimal_action_and_boltzmann_ones_nearly_always_with_a_large_eta() {
    let dir = temp_dir("gen-demo-policy");
    let mdp = grid(&dir);
    let greedy = csv_pairs(&gen_demo(&mdp, &["--pairs", "300", "--seed", "4"]));
    assert_eq!(greedy.len(), 300);
    assert_eq!(
        optimal_count(&mdp, &greedy),
        300,
        "greedy: every pair optimal"
    );

    let sharp = csv_pairs(&gen_demo(
        &mdp,
        &["--pairs", "300", "--seed", "4", "--expert-eta", "500"],
    ));
    let sharp_ok = optimal_count(&mdp, &sharp);
    assert!(sharp_ok >= 270, "eta 500: {sharp_ok} of 300 optimal");

    // eta 0 draws the actions uniformly: far from all optimal, so the flag is used.
    let random = csv_pairs(&gen_demo(
        &mdp,
        &["--pairs", "300", "--seed", "4", "--expert-eta", "0"],
    ));
    let random_ok = optimal_count(&mdp, &random);
    assert!(random_ok < 150, "eta 0: {random_ok} of 300 optimal");
}

#[test]
fn trajectories_follow_the_transitions_from_the_start_state() {
    let dir = temp_dir("gen-demo-trajectories");
    let mdp = grid(&dir);
    let file: Value = serde_json::from_slice(&std::fs::read(&mdp).unwrap()).unwrap();
    let (k, h) = (6, 15);
    let out: Value = serde_json::from_str(&gen_demo(
        &mdp,
        &[
            "--trajectories",
            "6",
            "--horizon",
            "15",
            "--start",
            "(2,3)",
            "--expert-eta",
            "3",
            "--seed",
            "9",
            "--format",
            "json",
        ],
    ))
    .unwrap();
    assert_eq!(out["format"], "active-irl/demo-v1");
    let actions = ["N", "S", "E", "W"];
    let pairs: Vec<(u64, usize)> = out["pairs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| {
            let a = p["action"].as_str().expect("the action by name");
            let a = actions.iter().position(|n| *n == a).unwrap();
            (p["state"].as_u64().expect("the state by index"), a)
        })
        .collect();
    assert_eq!(pairs.len(), k * h);
    let mut moved = 0;
    for (i, w) in pairs.windows(2).enumerate() {
        if i % h == 0 {
            assert_eq!(w[0].0, 2 + 3 * 6, "trajectory {} starts at (2,3)", i / h);
        }
        if i % h == h - 1 {
            continue;
        }
        let ((x, a), (y, _)) = (w[0], w[1]);
        let row = file["transitions"][x as usize][a].as_array().unwrap();
        let p: f64 = row
            .iter()
            .filter(|e| e[0].as_u64() == Some(y))
            .map(|e| e[1].as_f64().unwrap())
            .sum();
        assert!(p > 0.0, "pair {i}: {x} -{a}-> {y} has probability 0");
        moved += usize::from(x != y);
    }
    assert!(moved > k * h / 2, "the walks move: {moved}");
}

#[test]
fn states_are_drawn_from_the_list_and_the_seed_fixes_the_file() {
    let dir = temp_dir("gen-demo-states");
    let mdp = grid(&dir);
    let args = [
        "--pairs",
        "100",
        "--states",
        "(0,0), 7,(5,5)",
        "--seed",
        "1",
    ];
    let text = gen_demo(&mdp, &args);
    let pairs = csv_pairs(&text);
    let mut seen: Vec<usize> = pairs.iter().map(|p| p.0).collect();
    seen.sort_unstable();
    seen.dedup();
    assert_eq!(seen, vec![0, 7, 35], "the listed states, each drawn");

    assert_eq!(gen_demo(&mdp, &args), text, "the same seed, the same file");
    let other = gen_demo(
        &mdp,
        &["--pairs", "100", "--states", "(0,0),7,(5,5)", "--seed", "2"],
    );
    assert_ne!(other, text, "another seed, another file");
    let walk = ["--trajectories", "3", "--horizon", "10", "--seed", "5"];
    assert_eq!(gen_demo(&mdp, &walk), gen_demo(&mdp, &walk));
    let walk6 = ["--trajectories", "3", "--horizon", "10", "--seed", "6"];
    assert_ne!(gen_demo(&mdp, &walk), gen_demo(&mdp, &walk6));

    // --out: the format by the extension, the file whole, nothing on stdout.
    let json = dir.join("demo.json");
    let out = run_ok(&[
        "gen",
        "demo",
        &mdp,
        "--pairs",
        "100",
        "--states",
        "(0,0),7,(5,5)",
        "--seed",
        "1",
        "--out",
        json.to_str().unwrap(),
    ]);
    assert!(out.stdout.is_empty());
    let written: Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    let states: Vec<usize> = written["pairs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["state"].as_u64().unwrap() as usize)
        .collect();
    assert_eq!(states, pairs.iter().map(|p| p.0).collect::<Vec<_>>());
}

#[test]
fn gen_demo_refuses_a_target_without_reward_and_bad_flags() {
    let dir = temp_dir("gen-demo-errors");
    let mdp = grid(&dir);
    let bare = dir.join("bare.mdp.json");
    let out = run_ok(&["gen", "gridworld", "--width", "2", "--height", "2"]);
    std::fs::write(&bare, &out.stdout).unwrap();
    let bare = bare.to_str().unwrap();
    let cases: &[(&[&str], &[&str])] = &[
        (
            &["gen", "demo", bare, "--pairs", "3"],
            &["bare.mdp.json", "reward"],
        ),
        (&["gen", "demo", &mdp, "--pairs", "0"], &["--pairs", "0"]),
        (
            &["gen", "demo", &mdp, "--pairs", "3", "--states", "(6,0)"],
            &["--states", "(6,0)"],
        ),
        (
            &[
                "gen",
                "demo",
                &mdp,
                "--trajectories",
                "2",
                "--horizon",
                "3",
                "--start",
                "x",
            ],
            &["--start", "\"x\""],
        ),
        (
            &["gen", "demo", &mdp, "--pairs", "3", "--expert-eta", "-1"],
            &["--expert-eta"],
        ),
        (
            &["gen", "demo", &mdp, "--pairs", "3", "--out", "d.txt"],
            &["--out", "d.txt"],
        ),
        (
            &["gen", "demo", &mdp, "--trajectories", "2"],
            &["--horizon"],
        ),
        (&["gen", "demo", &mdp], &["--pairs"]),
    ];
    for (args, fragments) in cases {
        assert_input_error(&run_cli(args), &format!("{args:?}"), fragments);
    }
}

/// `text` written to `dir/name`; its path.
fn write(dir: &Path, name: &str, text: &str) -> String {
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path.to_str().unwrap().to_string()
}

#[test]
fn a_demonstration_by_names_gives_the_results_of_the_same_by_indices() {
    let dir = temp_dir("demo-names");
    let mdp = grid(&dir);
    let by_index = write(&dir, "index.csv", "state,action\n0,E\n7,N\n14,E\n35,W\n");
    let by_name = write(
        &dir,
        "names.csv",
        "state,action\n(0,0),E\n (1,1) ,N\n(2,2),E\n(5,5),W\n",
    );
    let json = write(
        &dir,
        "names.json",
        r#"{"format": "active-irl/demo-v1", "pairs": [{"state": "(0,0)", "action": "E"},
            {"state": 7, "action": "N"}, {"state": "14", "action": 2}, {"state": "(5,5)", "action": "W"}]}"#,
    );
    let commands: [&[&str]; 2] = [
        &["map", "--eta", "20", "--bounds", "0,1", "--json"],
        &[
            "posterior",
            "--eta",
            "20",
            "--bounds",
            "0,1",
            "--samples",
            "40",
            "--seed",
            "1",
            "--json",
        ],
    ];
    for command in commands {
        let outputs: Vec<Vec<u8>> = [&by_index, &by_name, &json]
            .iter()
            .map(|demo| {
                let mut args = vec![command[0], mdp.as_str(), demo.as_str()];
                args.extend_from_slice(&command[1..]);
                run_ok(&args).stdout
            })
            .collect();
        assert_eq!(outputs[0], outputs[1], "{}: CSV names", command[0]);
        assert_eq!(outputs[0], outputs[2], "{}: JSON names", command[0]);
    }
}

#[test]
fn an_unknown_or_ambiguous_state_name_is_refused_with_the_file_and_line() {
    let dir = temp_dir("demo-bad-names");
    let mdp = grid(&dir);
    let named = write(
        &dir,
        "named.mdp.json",
        r#"{"format": "active-irl/mdp-v1", "gamma": 0.9, "actions": ["a"], "num_states": 3,
            "transitions": [[[[0, 1]]], [[[1, 1]]], [[[2, 1]]]], "reward": [0, 0, 1],
            "state_names": ["1", "twin", "twin"]}"#,
    );
    let cases = [
        (
            &mdp,
            "off.csv",
            "state,action\n0,E\n(6,0),N\n",
            vec!["off.csv", "line 3", "\"(6,0)\""],
        ),
        (
            &mdp,
            "word.csv",
            "state,action\nhome,E\n",
            vec!["word.csv", "line 2", "\"home\""],
        ),
        (
            &mdp,
            "big.csv",
            "state,action\n36,E\n",
            vec!["big.csv", "line 2", "\"36\""],
        ),
        (
            &mdp,
            "off.json",
            r#"{"format": "active-irl/demo-v1", "pairs": [{"state": 0, "action": "E"}, {"state": "(0,6)", "action": "E"}]}"#,
            vec!["off.json", "pairs[1].state", "\"(0,6)\""],
        ),
        (
            &named,
            "twin.csv",
            "state,action\ntwin,a\n",
            vec!["twin.csv", "line 2", "\"twin\"", "ambiguous"],
        ),
        (
            &named,
            "one.csv",
            "state,action\n0,a\n1,a\n",
            vec!["one.csv", "line 3", "\"1\"", "ambiguous"],
        ),
    ];
    for (mdp, name, text, fragments) in cases {
        let demo = write(&dir, name, text);
        let out = run_cli(&["map", mdp, &demo, "--eta", "5", "--bounds", "0,1"]);
        assert_input_error(&out, name, &fragments);
    }
    // An index that is no state's name is no ambiguity.
    let demo = write(&dir, "zero.csv", "state,action\n0,a\n");
    run_ok(&[
        "map",
        named.as_str(),
        &demo,
        "--eta",
        "5",
        "--bounds",
        "0,1",
    ]);
}

#[test]
fn the_text_outputs_label_a_state_by_index_and_name() {
    let dir = temp_dir("demo-state-labels");
    let mdp = grid(&dir);
    let demo = write(&dir, "demo.csv", "state,action\n(0,0),E\n(1,1),N\n");
    let sampler = [
        "--eta",
        "20",
        "--bounds",
        "0,1",
        "--samples",
        "40",
        "--seed",
        "1",
    ];
    let mut args = vec!["posterior", mdp.as_str(), demo.as_str()];
    args.extend_from_slice(&sampler);
    let text = String::from_utf8(run_ok(&args).stdout).unwrap();
    let json = {
        args.push("--json");
        run_json(&args)
    };
    let query = json["query"].as_u64().unwrap() as usize;
    let label = format!("query: state {query} ({},{}) (Hbar", query % 6, query / 6);
    assert!(text.contains(&label), "{label:?} in {text}");

    let mut args = vec!["query", mdp.as_str(), demo.as_str(), "--count", "2"];
    args.extend_from_slice(&sampler);
    let text = String::from_utf8(run_ok(&args).stdout).unwrap();
    args.push("--json");
    let states: Vec<usize> = run_json(&args)["states"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s.as_u64().unwrap() as usize)
        .collect();
    let labels: Vec<String> = states
        .iter()
        .map(|x| format!("{x} ({},{})", x % 6, x / 6))
        .collect();
    let line = format!("queries (entropy): {}\n", labels.join(", "));
    assert!(text.contains(&line), "{line:?} in {text}");
}

#[test]
fn active_labels_the_states_it_asks_by_index_and_name() {
    let dir = temp_dir("active-state-labels");
    let mdp = grid(&dir);
    let out = dir.join("answers.csv");
    let args = [
        "active",
        mdp.as_str(),
        "--target",
        mdp.as_str(),
        "--algorithm",
        "2",
        "--iterations",
        "2",
        "--queries-per-iter",
        "2",
        "--samples",
        "30",
        "--out",
        out.to_str().unwrap(),
    ];
    let text = String::from_utf8(run_ok(&args).stdout).unwrap();
    let lines: Vec<&str> = text
        .lines()
        .filter(|l| l.starts_with("iteration "))
        .collect();
    assert_eq!(lines.len(), 2, "{text}");
    for line in lines {
        let asked = line.split_once(": queried ").unwrap().1;
        let asked = asked.split(" (").collect::<Vec<_>>();
        // "7 (1,1), 12 (0,2) (n solves...": the index, then its cell.
        for pair in asked.windows(2).take(2) {
            let x: usize = pair[0].rsplit(", ").next().unwrap().parse().unwrap();
            let cell = format!("{},{})", x % 6, x / 6);
            assert!(pair[1].starts_with(&cell), "{line}: {x} then {cell}");
        }
    }
}
