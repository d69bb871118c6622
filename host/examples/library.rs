//! The host crate as a library: read an MDP file and a demonstration, solve the MDP for the
//! file's reward, and score the demonstration under the Boltzmann expert of that reward.
//!
//! ```sh
//! cargo run --release -p active-irl --example library -- grid.mdp.json demo.csv 20
//! ```
//!
//! It prints what `active-irl solve` and `active-irl loglik --eta 20` print first.
use std::error::Error;
use std::path::Path;

use active_irl::io;
use active_irl_core::solve::{self, SolveOptions};
use active_irl_core::{Demonstration, Reward, Tabular, TabularLikelihood, WorkspaceMut};

fn main() -> Result<(), Box<dyn Error>> {
    let args: Vec<String> = std::env::args().collect();
    let [_, mdp_path, demo_path, eta] = args.as_slice() else {
        return Err("usage: library MDP DEMO ETA".into());
    };
    let eta: f32 = eta.parse()?;

    // The readers check every rule of docs/FORMATS.md and name the file, field and index.
    let file = io::read_mdp(Path::new(mdp_path))?;
    let pairs = io::read_demo(Path::new(demo_path), &file)?;
    let reward = file.reward().ok_or("the MDP file has no reward")?;
    let (s, a) = (file.num_states(), file.num_actions());

    // Value iteration into caller memory: V*, Q*, then the greedy policy.
    let mdp = file.mdp()?;
    let r = Reward::new_checked(&mdp, reward.kind(), reward.values())?;
    let (mut values, mut q, mut policy) = (vec![0.0; s], vec![0.0; s * a], vec![0u8; s]);
    let report = solve::value_iteration(&mdp, r, &mut values, &mut q, SolveOptions::DEFAULT)?;
    solve::greedy_policy(&q, a, &mut policy)?;
    println!(
        "solved in {} sweeps ({:?})",
        report.iterations, report.status
    );
    let names: Vec<String> = policy.iter().map(|&p| file.action_name(p.into())).collect();
    println!("greedy policy by state index: {}", names.join(" "));

    // The demonstration's log-likelihood under the Boltzmann expert (eq. 2), with the
    // file's reward as the tabular parameter.
    let demo = Demonstration::new_checked(&mdp, &pairs)?;
    let problem = TabularLikelihood::new_checked(mdp, Tabular::new(reward.kind(), s, a), eta)?;
    let mut floats = vec![0f32; WorkspaceMut::f32_len(s, a)];
    let mut bytes = vec![0u8; WorkspaceMut::u8_len(s)];
    let mut workspace = WorkspaceMut::from_slices(s, a, &mut floats, &mut bytes)?;
    let eval = problem.evaluate(reward.values(), &mut workspace, &demo, None)?;
    println!(
        "log-likelihood {:.6} of {} pairs (eta {eta})",
        eval.log_likelihood,
        pairs.len()
    );
    Ok(())
}
