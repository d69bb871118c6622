//! MDPs past 65,535 states on the command line: `gen gridworld` writes a 300 x 300 grid,
//! `solve` solves it with the bits of the core's wide padded layout, and a demonstration
//! naming a state its 16-bit pairs cannot hold is an input error that says why.

use active_irl_core::mdp::PADDED_WIDTH;
use active_irl_core::solve::value_iteration;
use active_irl_core::worlds::{GridWorld, World};
use active_irl_core::{Mdp, Reward, RewardKind, SolveOptions, Transitions};
use active_irl_tests::{assert_input_error, flatten, run_cli, run_json, run_ok, temp_dir};

#[test]
fn a_grid_past_65535_states_is_generated_and_solved() {
    let dir = temp_dir("large-grid");
    let out = run_ok(&[
        "gen",
        "gridworld",
        "--width",
        "300",
        "--height",
        "300",
        "--reward",
        "goal",
        "--goal",
        "200,120",
    ]);
    let path = dir.join("grid.mdp.json");
    std::fs::write(&path, &out.stdout).unwrap();
    let path = path.to_str().unwrap();
    // One thread: the core's sweep (more threads give other bits within the tolerance).
    let solved = run_json(&["solve", path, "--json", "--threads", "1"]);
    let values: Vec<f32> = flatten(&solved["values"])
        .iter()
        .map(|&v| v as f32)
        .collect();
    assert_eq!(values.len(), 90_000);

    // The core's solve of the same grid in the wide padded layout, from V = 0.
    let grid = GridWorld::new_checked(300, 300, 0.1).unwrap();
    let s = grid.num_states();
    let (mut next, mut prob) = (vec![[0u32; PADDED_WIDTH]; s * 4], vec![[0.0; 4]; s * 4]);
    grid.build_wide_padded(&mut next, &mut prob).unwrap();
    let t = Transitions::wide_padded_checked(s, 4, &next, &prob).unwrap();
    let mdp = Mdp::new_checked(t, 0.95).unwrap();
    let mut reward = vec![0.0f32; s];
    reward[grid.state(200, 120).unwrap()] = 1.0;
    let r = Reward::new_checked(&mdp, RewardKind::State, &reward).unwrap();
    let (mut v, mut q) = (vec![0.0f32; s], vec![0.0f32; s * 4]);
    let report = value_iteration(&mdp, r, &mut v, &mut q, SolveOptions::DEFAULT).unwrap();
    assert_eq!(solved["iterations"], report.iterations);
    let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&values), bits(&v));

    // A demonstration pair at state 70,000 cannot be held: an input error naming the limit.
    let demo = dir.join("far.csv");
    std::fs::write(&demo, "state,action\n70000,N\n").unwrap();
    let out = run_cli(&["map", path, demo.to_str().unwrap()]);
    assert_input_error(
        &out,
        "a pair past 65535",
        &["70000", "0 to 65535", "16-bit"],
    );
}
