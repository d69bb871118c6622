//! An active session from Rust: writes a 5 x 5 grid world with a smooth reward into a
//! temporary folder, loads it with [`Learner::open`], and lets a simulated expert (the
//! greedy policy of the file's own reward) answer each question. Prints the queries and the
//! final policy error. Run with `cargo run --release -p active-irl --example session`.

use std::io::Write;

use active_irl::commands::generate::{self, GenKind};
use active_irl::generators::GenReward;
use active_irl::learner::{Algorithm, Learner};
use active_irl::metrics::TargetScore;
use active_irl_core::solve::greedy_policy;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = tempfile::tempdir()?;
    let path = dir.path().join("grid.mdp.json");
    let (reward, goal, seed) = (GenReward::Smooth, None, 3);
    let kind = GenKind::Gridworld {
        width: 5,
        height: 5,
        slip: 0.1,
        gamma: 0.95,
        reward,
        goal,
        seed,
    };
    std::fs::write(&path, generate::run(&generate::Args { kind })?)?;
    let file = active_irl::io::read_mdp(&path)?;
    let target = TargetScore::new(&file, file.clone(), "the file's reward")?;
    let mut expert = vec![0; file.num_states()];
    greedy_policy(target.q(), file.num_actions(), &mut expert)?;
    let mut learner = Learner::open(&path)?
        .algorithm(Algorithm::Local)
        .samples(30)
        .queries(2)
        .seed(1)
        .build()?;
    let mut out = std::io::stdout().lock();
    for _ in 0..5 {
        let queries = learner.ask()?.to_vec();
        writeln!(out, "iteration {}: asked {queries:?}", learner.iteration())?;
        for state in queries {
            learner.tell(state, expert[state as usize])?;
        }
    }
    // The final estimate, over every answer told (the last `ask` came before its answers).
    let last = learner.finish()?;
    let error = target.policy_error(last.policy)?;
    writeln!(out, "final policy error {error:.3}")?;
    Ok(())
}
