//! The GMRF prior in the core: its gradient against finite differences (proptest), and
//! PolicyWalk with it against the exact enumerated posterior.

use active_irl_core::sampler::{PolicyWalk, SampleSink, WalkOptions, WalkStep};
use active_irl_core::summary::PosteriorSummary;
use active_irl_core::{
    BoxPrior, Demonstration, GmrfPrior, Likelihood, LogPosterior, Neighbours, Prior, RewardKind,
    SolveOptions, Tabular, TabularLikelihood, Transitions,
};
use active_irl_tests::strategies::{config, random_mdp};
use active_irl_tests::{WorkspaceBuffers, load_vector};
use proptest::prelude::*;
use rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

/// The CSR neighbour lists of the states an MDP links.
fn linked(t: &Transitions<'_>) -> (Vec<u32>, Vec<u16>) {
    let s = t.num_states();
    let (mut ends, mut nb) = (vec![0u32; s], vec![0u16; s * s]);
    let k = Neighbours::from_transitions(t, &mut ends, &mut nb).unwrap();
    nb.truncate(k);
    (ends, nb)
}

proptest! {
    #![proptest_config(config(64))]

    /// `d ln P / d theta` of the GMRF against central differences of `ln P`, on the graph of
    /// a random MDP, at a random point inside the box. `ln P` is quadratic, so the central
    /// difference is exact up to the rounding of `ln P` itself.
    #[test]
    fn gmrf_gradient_matches_finite_differences(
        m in random_mdp(1),
        strength in 0.0f32..10.0,
        raw in prop::collection::vec(-0.9f32..0.9, 6),
    ) {
        let mdp = m.mdp();
        let s = mdp.num_states();
        let (ends, nb) = linked(mdp.transitions());
        let graph = Neighbours::new_checked(&ends, &nb).unwrap();
        let prior = GmrfPrior::new_checked(BoxPrior::uniform(-1.0, 1.0).unwrap(), strength, graph)
            .unwrap();
        prior.check_params(s).unwrap();
        let theta = &raw[..s];
        let mut grad = vec![0.0f32; s];
        prior.add_gradient(theta, &mut grad);
        let h = 0.05f32;
        let scale = prior.log_density(theta).abs().max(1.0);
        for i in 0..s {
            let (mut up, mut down) = (theta.to_vec(), theta.to_vec());
            up[i] += h;
            down[i] -= h;
            let fd = (prior.log_density(&up) as f64 - prior.log_density(&down) as f64)
                / (2.0 * h as f64);
            let tol = 1e-3 * (1.0 + grad[i].abs() as f64)
                + 8.0 * f32::EPSILON as f64 * (scale as f64 + 4.0 * strength as f64) / h as f64;
            prop_assert!(
                (fd - grad[i] as f64).abs() <= tol,
                "state {}: finite difference {} against gradient {} (tolerance {})",
                i, fd, grad[i], tol
            );
        }
    }
}

/// The GMRF's energy by hand, in f64: `sum over edges (r_i - r_j)^2`.
fn energy(ends: &[u32], nb: &[u16], theta: &[f64]) -> f64 {
    let mut e = 0.0;
    let mut start = 0usize;
    for (i, &end) in ends.iter().enumerate() {
        for &j in &nb[start..end as usize] {
            if (j as usize) > i {
                e += (theta[i] - theta[j as usize]).powi(2);
            }
        }
        start = end as usize;
    }
    e
}

/// PolicyWalk with the GMRF prior samples the exact posterior `L(D | r) P(r)` on its grid:
/// the tiny MDP of `posterior_tiny3` (3 states, every pair linked), the rewards on the grid
/// `{-1, -0.5, ..., 1}^3`, `lambda = 1`. The exact posterior is enumerated over the 125 points
/// with the prior computed by hand; the chain's mean reward and mean squared neighbour
/// differences must match it, and must not match the box prior's (the test would catch a
/// walk that ignored the prior).
#[test]
fn policy_walk_with_the_gmrf_matches_the_exact_posterior() {
    let v = load_vector("posterior_tiny3");
    let mdp = v.mdp.mdp().unwrap();
    let (s, a) = (mdp.num_states(), mdp.num_actions());
    let demo = Demonstration::new_checked(&mdp, &v.demo).unwrap();
    let problem = TabularLikelihood::new_checked(mdp, Tabular::new(RewardKind::State, s, a), v.eta)
        .unwrap()
        .with_options(
            SolveOptions {
                tolerance: 1e-6,
                max_iterations: 100_000,
            },
            SolveOptions::DEFAULT,
        )
        .unwrap();
    let (ends, nb) = linked(mdp.transitions());
    assert_eq!(nb.len(), 6, "every pair of the 3 states is linked");
    let strength = 1.0f32;
    let graph = Neighbours::new_checked(&ends, &nb).unwrap();
    let prior =
        GmrfPrior::new_checked(BoxPrior::uniform(-1.0, 1.0).unwrap(), strength, graph).unwrap();
    // The exact posteriors (GMRF and box) by enumeration.
    let step = 0.5f32;
    let mut b = WorkspaceBuffers::new(s, a);
    let mut ws = b.view(s, a);
    let mut points = Vec::new();
    for k in 0..125usize {
        let theta: Vec<f32> = (0..s)
            .map(|i| -1.0 + step * ((k / 5usize.pow((s - 1 - i) as u32)) % 5) as f32)
            .collect();
        problem.solve(&theta, &mut ws).unwrap();
        let ll = problem.log_likelihood(&ws, &demo).unwrap() as f64;
        let t64: Vec<f64> = theta.iter().map(|&t| t as f64).collect();
        let lp = -(strength as f64) * energy(&ends, &nb, &t64);
        points.push((t64, ll, lp));
    }
    let moments = |with_prior: bool| {
        let logw: Vec<f64> = points
            .iter()
            .map(|(_, ll, lp)| ll + if with_prior { *lp } else { 0.0 })
            .collect();
        let top = logw.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        let w: Vec<f64> = logw.iter().map(|l| (l - top).exp()).collect();
        let total: f64 = w.iter().sum();
        let mean: Vec<f64> = (0..s)
            .map(|i| {
                w.iter()
                    .zip(&points)
                    .map(|(wi, p)| wi * p.0[i])
                    .sum::<f64>()
                    / total
            })
            .collect();
        let sq = w
            .iter()
            .zip(&points)
            .map(|(wi, p)| wi * energy(&ends, &nb, &p.0))
            .sum::<f64>()
            / total;
        (mean, sq)
    };
    let (exact_mean, exact_sq) = moments(true);
    let (box_mean, box_sq) = moments(false);
    // The box posterior of the enumeration is the vector's.
    for (got, want) in box_mean.iter().zip(v.expected("posterior_mean_reward")) {
        assert!((got - want).abs() < 1e-4, "box posterior {got} vs {want}");
    }
    let gap = exact_mean
        .iter()
        .zip(&box_mean)
        .map(|(g, b)| (g - b).abs())
        .fold(0.0, f64::max);
    assert!(gap > 0.15, "the prior moves the mean reward by {gap}");
    assert!(
        box_sq - exact_sq > 0.5,
        "the prior shrinks the differences: {box_sq} vs {exact_sq}"
    );
    // The chain.
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(11);
    let mut theta = vec![0.0f32; s];
    let mut proposal_theta = vec![0.0; s];
    let (mut b1, mut b2) = (WorkspaceBuffers::new(s, a), WorkspaceBuffers::new(s, a));
    let (mut current, mut proposal) = (b1.view(s, a), b2.view(s, a));
    let posterior = LogPosterior::new_checked(&problem, &prior, demo).unwrap();
    let mut walk = PolicyWalk::new_checked(
        posterior,
        WalkStep::Uniform(step),
        &mut current,
        &mut proposal,
        &mut theta,
        &mut proposal_theta,
    )
    .unwrap();
    let steps = 100_000;
    let mut buf = vec![0.0; PosteriorSummary::required_len(s, a, 10, s)];
    let mut summary = PosteriorSummary::new_checked(s, a, 10, s, &mut buf).unwrap();
    let mut thetas = vec![0.0f32; steps * s];
    let options = WalkOptions {
        step: WalkStep::Uniform(step),
        burn_in: 1000,
        thinning: 1,
    };
    walk.sample(
        &mut rng,
        options,
        steps,
        &mut SampleSink::new(&mut summary).with_thetas(&mut thetas),
        &mut (),
    )
    .unwrap();
    let mut mean = vec![0.0f32; s];
    summary.mean_reward(&mut mean).unwrap();
    // The recommended tolerance of the vector at 100,000 steps (the GMRF's posterior is
    // narrower than the box's, so it is conservative here).
    for (i, (&got, want)) in mean.iter().zip(&exact_mean).enumerate() {
        assert!(
            (got as f64 - want).abs() < 0.0464,
            "state {i}: chain {got} vs exact {want} (box {})",
            box_mean[i]
        );
    }
    let chain_sq = thetas
        .chunks_exact(s)
        .map(|t| energy(&ends, &nb, &t.iter().map(|&x| x as f64).collect::<Vec<_>>()))
        .sum::<f64>()
        / steps as f64;
    assert!(
        (chain_sq - exact_sq).abs() < 0.1,
        "mean energy: chain {chain_sq} vs exact {exact_sq} (box {box_sq})"
    );
}
