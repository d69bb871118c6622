//! `active`'s final estimate: after the last batch is told, one more posterior step over the
//! whole demonstration gives the reported policy, so the last batch's answers are learned as
//! well as the earlier ones.

use active_irl_tests::{run_json, run_ok, temp_dir};
use serde_json::Value;

/// How many of `iterations`' answers `policy` agrees with, and how many answers there are.
fn agreement(iterations: &[Value], policy: &[Value]) -> (usize, usize) {
    let mut agree = 0;
    let mut total = 0;
    for it in iterations {
        let queries = it["queries"].as_array().unwrap();
        let answers = it["answers"].as_array().unwrap();
        for (q, a) in queries.iter().zip(answers) {
            total += 1;
            agree += usize::from(policy[q.as_u64().unwrap() as usize] == *a);
        }
    }
    (agree, total)
}

#[test]
fn the_final_policy_learns_the_last_batch_as_well_as_the_earlier_ones() {
    let dir = temp_dir("final-estimate");
    let grid = run_ok(&[
        "gen",
        "gridworld",
        "--width",
        "6",
        "--height",
        "6",
        "--reward",
        "goal",
        "--goal",
        "5,5",
    ]);
    let mdp = dir.join("grid.mdp.json");
    std::fs::write(&mdp, &grid.stdout).unwrap();
    let mdp = mdp.display().to_string();
    let (mut last, mut earlier) = ((0, 0), (0, 0));
    let mut sizes = Vec::new();
    for seed in 1..=4 {
        let out = dir
            .join(format!("answers-{seed}.csv"))
            .display()
            .to_string();
        let seed = seed.to_string();
        // `--target` without `--expert-eta`: the greedy expert of the target's reward.
        let v = run_json(&[
            "active",
            &mdp,
            "--algorithm",
            "2",
            "--eta",
            "20",
            "--iterations",
            "5",
            "--queries-per-iter",
            "4",
            "--seed",
            &seed,
            "--target",
            &mdp,
            "--out",
            &out,
            "--json",
        ]);
        let iterations = v["iterations"].as_array().unwrap();
        let policy = v["policy"].as_array().unwrap();
        // Each iteration's estimate saw the answers of the iterations before it.
        sizes.push(
            iterations
                .iter()
                .map(|it| it["demo_size"].clone())
                .collect::<Vec<_>>(),
        );
        assert_eq!(v["demo_size"], 20, "seed {seed}");
        let (n, k) = iterations.split_at(iterations.len() - 1);
        let (a, t) = agreement(k, policy);
        last = (last.0 + a, last.1 + t);
        let (a, t) = agreement(n, policy);
        earlier = (earlier.0 + a, earlier.1 + t);
    }
    let rate = |(a, t): (usize, usize)| a as f64 / t as f64;
    assert!(
        rate(last) >= rate(earlier) - 0.1,
        "the final policy agrees with the last batch's answers at {}/{} of its states but with \
         the earlier batches' at {}/{}",
        last.0,
        last.1,
        earlier.0,
        earlier.1
    );
    for size in sizes {
        assert_eq!(size, [0, 4, 8, 12, 16], "the iterations' demo_size");
    }
}
