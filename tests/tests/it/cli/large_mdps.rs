//! MDPs past 65,535 states on the command line: `gen gridworld` writes a 300 x 300 grid,
//! `solve` (which holds it in the shared layout) solves it with the bits of the core's wide
//! padded layout, the learning commands take demonstrations at states past 65,535, and
//! `map`, `posterior`, `query` and `active` solve such an MDP on `--threads`.

use active_irl_core::solve::value_iteration;
use active_irl_core::worlds::World;
use active_irl_core::{Reward, RewardKind, SolveOptions};
use active_irl_tests::strategies::WidePaddedGrid;
use active_irl_tests::{assert_input_error, flatten, run_cli, run_json, run_ok, temp_dir};

/// `gen gridworld --width 300 --height 300` with `flags`, written into `dir`: its path.
fn grid_300(dir: &std::path::Path, flags: &[&str]) -> String {
    let mut args = vec!["gen", "gridworld", "--width", "300", "--height", "300"];
    args.extend_from_slice(flags);
    let path = dir.join("grid.mdp.json");
    std::fs::write(&path, run_ok(&args).stdout).unwrap();
    path.to_str().unwrap().to_string()
}

#[test]
fn a_grid_past_65535_states_is_generated_and_solved() {
    let dir = temp_dir("large-grid");
    let path = grid_300(&dir, &["--reward", "goal", "--goal", "200,120"]);
    let path = path.as_str();
    // One thread: the core's sweep (more threads give other bits within the tolerance).
    let solved = run_json(&["solve", path, "--json", "--threads", "1"]);
    let values: Vec<f32> = flatten(&solved["values"])
        .iter()
        .map(|&v| v as f32)
        .collect();
    assert_eq!(values.len(), 90_000);

    // The core's solve of the same grid in the wide padded layout, from V = 0.
    let grid = WidePaddedGrid::new(300);
    let (mdp, s) = (grid.mdp(), grid.world.num_states());
    let mut reward = vec![0.0f32; s];
    reward[grid.world.state(200, 120).unwrap()] = 1.0;
    let r = Reward::new_checked(&mdp, RewardKind::State, &reward).unwrap();
    let (mut v, mut q) = (vec![0.0f32; s], vec![0.0f32; s * 4]);
    let report = value_iteration(&mdp, r, &mut v, &mut q, SolveOptions::DEFAULT).unwrap();
    assert_eq!(solved["iterations"], report.iterations);
    let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&values), bits(&v));
}

/// `loglik` of pairs at states past 65,535 on a typed 300 x 300 grid is the Boltzmann
/// log-likelihood `sum eta Q(x, a) - log sum_b exp(eta Q(x, b))` from `solve`'s `Q` at those
/// very states (a state cut to 16 bits would read another state's row).
#[test]
fn the_learning_commands_take_pairs_past_65535() {
    let dir = temp_dir("large-demo");
    let path = grid_300(&dir, &["--reward", "typed", "--seed", "3"]);
    let path = path.as_str();
    let pairs = [(70_000usize, 0usize), (70_001, 1), (89_999, 2), (5, 3)];
    let demo = dir.join("far.csv");
    let rows: String = pairs.iter().map(|(x, a)| format!("{x},{a}\n")).collect();
    std::fs::write(&demo, format!("state,action\n{rows}")).unwrap();
    let demo = demo.to_str().unwrap();

    let solved = run_json(&[
        "solve",
        path,
        "--json",
        "--threads",
        "1",
        "--tolerance",
        "1e-6",
    ]);
    let from_q = |states: &dyn Fn(usize) -> usize| -> f64 {
        pairs
            .iter()
            .map(|&(x, a)| {
                let q: Vec<f64> = flatten(&solved["q"][states(x)])
                    .iter()
                    .map(|&v| 5.0 * v)
                    .collect();
                let top = q.iter().cloned().fold(f64::MIN, f64::max);
                let log_z = top + q.iter().map(|v| (v - top).exp()).sum::<f64>().ln();
                q[a] - log_z
            })
            .sum()
    };
    let expected = from_q(&|x| x);
    // The check can tell: the states cut to 16 bits give another log-likelihood.
    assert!((expected - from_q(&|x| x % 65_536)).abs() > 1e-2);
    let loglik = run_json(&["loglik", path, demo, "--eta", "5", "--json"]);
    let got = loglik["loglik"].as_f64().unwrap();
    assert!(
        (got - expected).abs() < 1e-3,
        "loglik {got}, from Q {expected}"
    );
    let grad = flatten(&loglik["grad_state"]);
    assert_eq!(grad.len(), 90_000);
    assert!(grad[70_000] != 0.0 && grad[89_999] != 0.0);
}

/// `loglik`, `map`, `posterior`, `query` and `active` take `--threads` (1 to the limit; 0
/// exits 2 naming the flag). Past 65,535 states two threads solve in another order than one:
/// the MAP of a linear reward on a typed 300 x 300 grid comes within the tolerances of one
/// thread's, not to the bit, and so do the log-likelihood and its gradient of a pair at a
/// state whose value the two solve to other last bits.
#[test]
fn the_learning_commands_solve_past_65535_on_threads() {
    let dir = temp_dir("large-threads");
    let path = grid_300(&dir, &["--reward", "typed", "--seed", "3"]);
    let path = path.as_str();
    let demo = dir.join("far.csv");
    std::fs::write(&demo, "state,action\n70000,0\n70001,1\n89999,2\n5,3\n").unwrap();
    let demo = demo.to_str().unwrap();
    let out = dir.join("answers.csv");
    let out = out.to_str().unwrap();
    for command in [
        vec!["loglik", path, demo],
        vec!["map", path, demo],
        vec!["posterior", path, demo],
        vec!["query", path, demo],
        vec![
            "active", path, "--demo", demo, "--target", path, "--out", out,
        ],
    ] {
        let mut args = command.clone();
        args.extend(["--threads", "0"]);
        assert_input_error(&run_cli(&args), "0", &["--threads"]);
    }
    let map = |threads: &str| {
        let mut args = vec!["map", path, demo, "--model", "linear", "--json"];
        args.extend(["--threads", threads]);
        flatten(&run_json(&args)["theta"])
    };
    let (one, two) = (map("1"), map("2"));
    assert_eq!(one.len(), 6);
    assert_ne!(one, two, "two threads solve in another order");
    for (a, b) in one.iter().zip(&two) {
        assert!((a - b).abs() < 1e-2, "{one:?} against {two:?}");
    }
    // A pair at a state whose value two threads solve to other last bits than one (the
    // parallel solve gives the same bits on every run and for every thread count from 2).
    let near = dir.join("near.csv");
    std::fs::write(&near, "state,action\n70156,0\n").unwrap();
    let near = near.to_str().unwrap();
    let loglik = |threads: &str| {
        let args = ["loglik", path, near, "--json", "--threads", threads];
        let out = run_json(&args);
        (out["loglik"].as_f64().unwrap(), flatten(&out["grad_state"]))
    };
    let ((one, one_grad), (two, two_grad)) = (loglik("1"), loglik("2"));
    assert_ne!(one, two, "two threads solve in another order");
    assert!((one - two).abs() < 1e-3, "{one} against {two}");
    assert_eq!(one_grad.len(), 90_000);
    for (a, b) in one_grad.iter().zip(&two_grad) {
        assert!((a - b).abs() < 1e-3, "{a} against {b}");
    }
}
