//! Scratch: the MAP path of the cost experiment's trials.
use active_irl::experiments::common::{GridMdp, random_queries, trial_seed};
use active_irl::optimal::Optimal;
use active_irl_core::active::{BoltzmannExpert, Expert};
use active_irl_core::map::MapIterate;
use active_irl_core::worlds::World;
use active_irl_core::*;
use rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

fn main() {
    let side: usize = std::env::var("SIDE")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(10);
    let eta: f32 = std::env::var("ETA")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(50.0);
    let npairs: usize = std::env::var("PAIRS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(20);
    let stable: u32 = std::env::var("STABLE")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(0);
    let grid = GridMdp::new(side, 0.1, 0.95).unwrap();
    let mdp = grid.mdp().unwrap();
    let s = grid.grid.num_states();
    for t in 0..3u64 {
        let mut setup = Xoshiro256PlusPlus::seed_from_u64(trial_seed(0, t, 0));
        let target: Vec<f32> = (0..s).map(|_| random::uniform01(&mut setup)).collect();
        let states = random_queries(s, npairs, &mut setup);
        let q = Optimal::solve(&mdp, Reward::state(&mdp, &target).unwrap())
            .unwrap()
            .q;
        let mut expert = BoltzmannExpert::new_checked(
            &q,
            4,
            eta,
            Xoshiro256PlusPlus::seed_from_u64(trial_seed(0, t, 2)),
        )
        .unwrap();
        let pairs: Vec<Pair> = states
            .iter()
            .map(|&x| Pair {
                state: x,
                action: expert.answer(x).unwrap(),
            })
            .collect();
        let demo = Demonstration::new_checked(&mdp, &pairs).unwrap();
        let problem =
            Problem::new_checked(mdp, Tabular::new(RewardKind::State, s, 4), eta).unwrap();
        let prior = BoxPrior::uniform(0.0, 1.0).unwrap();
        let post = Posterior::new_checked(&problem, &prior, demo).unwrap();
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(trial_seed(0, t, 1));
        let mut theta = vec![0.0; s];
        prior.jittered_start(&mut rng, &mut theta);
        let (mut a, mut b) = (
            active_irl::memory::HostWorkspace::new(s, 4),
            active_irl::memory::HostWorkspace::new(s, 4),
        );
        let (mut wa, mut wb) = (a.try_view().unwrap(), b.try_view().unwrap());
        let (mut g, mut tr) = (vec![0.0; s], vec![0.0; s]);
        let mut pairs = vec![0.0; 2 * 8 * s];
        let mem: u32 = std::env::var("MEM")
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(10);
        let opts = MapOptions {
            stable_steps: stable,
            max_iterations: 300,
            memory: mem,
            ..MapOptions::DEFAULT
        };
        let np = 2 * opts.memory as usize * s;
        let mut st = MapState::new_checked(
            post,
            opts,
            active_irl_core::map::MapBuffers {
                solution: &mut wa,
                spare: &mut wb,
                theta: &mut theta,
                grad: &mut g,
                trial: &mut tr,
                pairs: &mut pairs[..np],
            },
        )
        .unwrap();
        println!("trial {t}: start ll {}", st.log_likelihood());
        let mut path = vec![];
        st.run(&mut |it: &MapIterate| path.push(*it)).unwrap();
        for it in path
            .iter()
            .filter(|it| it.iteration % 10 == 0 || it.iteration < 6)
        {
            println!(
                "  {:4} solves {:4} ll {:10.5} alpha {:.3e} {:?}",
                it.iteration, it.solves, it.log_likelihood, it.step_size, it.status
            );
        }
        println!(
            "  end {:?} after {} steps {} solves ll {}",
            st.status(),
            st.iterations(),
            st.solves(),
            st.log_likelihood()
        );
    }
}
