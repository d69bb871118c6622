//! The posterior's kept samples (`PosteriorSettings::keep_samples`, what the Python module's
//! `Mdp.posterior` returns): each sample's parameters and normalised weight, with the rest
//! of the result unchanged, for both algorithms.

use active_irl::estimation::{Method, PosteriorSettings};
use active_irl::generators::{GenReward, GridShape, gridworld_parts};
use active_irl::io::MdpFile;
use active_irl::learner::estimate_posterior;
use active_irl_core::Pair;

fn grid() -> MdpFile {
    let shape = GridShape {
        width: 4,
        height: 3,
        slip: 0.1,
        gamma: 0.9,
    };
    let parts = gridworld_parts(shape, GenReward::Goal, Some(&[3, 2]), 0).expect("grid");
    MdpFile::from_parts("grid", parts).expect("file")
}

#[test]
fn kept_samples_are_the_posteriors_and_change_nothing_else() {
    let file = grid();
    let pairs = [(0, 2), (3, 0), (6, 2), (9, 2)].map(|(state, action)| Pair { state, action });
    for method in [Method::Mcmc, Method::Local] {
        let mut settings = PosteriorSettings::new(method, 5.0, &[0.0, 1.0], 25);
        let plain = estimate_posterior(&file, &pairs, &settings, 3).expect("plain");
        settings.keep_samples = true;
        let kept = estimate_posterior(&file, &pairs, &settings, 3).expect("kept");
        assert!(plain.sample_thetas.is_empty() && plain.sample_weights.is_empty());
        assert_eq!(kept.mean_policy, plain.mean_policy, "{method:?}");
        assert_eq!(kept.entropy, plain.entropy);
        assert_eq!(kept.solves, plain.solves);
        assert_eq!(kept.sample_thetas.len(), 25 * 12);
        assert_eq!(kept.sample_weights.len(), 25);
        let total: f32 = kept.sample_weights.iter().sum();
        assert!((total - 1.0).abs() < 1e-5, "{total}");
        if method == Method::Mcmc {
            assert!(kept.sample_weights.iter().all(|&w| w == 1.0 / 25.0));
        }
        // The mean reward is the weighted mean of the samples (the tabular model).
        for (x, &mean) in kept.mean_reward.iter().enumerate() {
            let weighted: f32 = (0..25)
                .map(|i| kept.sample_weights[i] * kept.sample_thetas[i * 12 + x])
                .sum();
            assert!(
                (weighted - mean).abs() < 1e-4,
                "{method:?} {x}: {weighted} {mean}"
            );
        }
    }
}
