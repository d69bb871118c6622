//! Scratch: the cost breakdown of the firmware's run on the host.
use active_irl::memory::LearnerMemory;
use active_irl::optimal::Optimal;
use active_irl_core::active::{ActiveLearner, DemoStore, PolicyExpert};
use active_irl_core::posterior::Inference;
use active_irl_core::query::Entropy;
use active_irl_core::sampler::{LocalOptions, LocalProposal, OffBox};
use active_irl_core::worlds::{GridWorld, World};
use active_irl_core::*;
use rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

fn main() {
    let g = GridWorld::new_checked(8, 8, 0.1).unwrap();
    let (mut n, mut p) = (vec![[0u16; 4]; 256], vec![[0f32; 4]; 256]);
    g.build_padded(&mut n, &mut p).unwrap();
    let mdp = Mdp::new_checked(Transitions::padded_checked(64, 4, &n, &p).unwrap(), 0.95).unwrap();
    let mut r = vec![0.0; 64];
    g.goal_reward(g.state(6, 5).unwrap(), &mut r).unwrap();
    let target = Optimal::solve(&mdp, Reward::state(&mdp, &r).unwrap()).unwrap();
    let mut demo = DemoStore::<64>::new();
    for s in [0u16, 7, 56, 63] {
        demo.push(Pair {
            state: s,
            action: target.policy[s as usize],
        })
        .unwrap();
    }
    let prior = BoxPrior::uniform(0.0, 1.0).unwrap();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(7);
    let mut theta = vec![0.0; 64];
    prior.jittered_start(&mut rng, &mut theta);
    let inference = Inference::Local {
        map: MapOptions::DEFAULT,
        local: LocalOptions {
            radius: 0.1,
            proposal: LocalProposal::UniformBall,
            off_box: OffBox::Clamp,
        },
        samples: 20,
    };
    let mut mem = LearnerMemory::new(64, 4, 64, 10, 64, 2);
    let buffers = mem.buffers(&theta, demo.as_mut_view()).unwrap();
    let problem = Problem::new_checked(mdp, Tabular::new(RewardKind::State, 64, 4), 5.0).unwrap();
    let mut learner =
        ActiveLearner::new_checked(problem, prior, Entropy, inference, buffers).unwrap();
    let mut expert = PolicyExpert::new(&target.policy);
    for _ in 0..6 {
        learner
            .step(
                &mut expert,
                &mut rng,
                &mut |it: &active_irl_core::active::Iteration<'_>| {
                    println!(
                        "it {} queries {:?} map {:?} steps {} cost {:?}",
                        it.iteration,
                        it.queries,
                        it.estimate.map_status,
                        it.estimate.map_iterations,
                        it.estimate.cost
                    );
                },
            )
            .map_err(|_| ())
            .unwrap();
    }
    println!("total {:?}", learner.total_cost());
}
