//! The posterior and entropy vectors: PolicyWalk against the exact enumerated posterior, the
//! local sampler against the exact posterior restricted to its ball, and the entropy
//! criterion.

use active_irl_core::entropy::{PosteriorSummary, bin_index};
use active_irl_core::query::top_states;
use active_irl_core::sampler::{
    LocalOptions, LocalProposal, LocalSampler, OffBox, PolicyWalk, SampleSink, WalkOptions,
    WalkStep,
};
use active_irl_core::{
    BoltzmannPolicy, BoxPrior, Demonstration, Likelihood, Posterior, Prior, Problem, RewardKind,
    SolveOptions, Tabular, solve,
};
use active_irl_tests::{WorkspaceBuffers, assert_close, flatten, load_vector};
use rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

#[test]
fn policy_walk_matches_the_exact_posterior() {
    let v = load_vector("posterior_tiny3");
    let mdp = v.mdp.mdp().unwrap();
    let (s, a) = (mdp.num_states(), mdp.num_actions());
    let demo = Demonstration::new_checked(&mdp, &v.demo).unwrap();
    let problem = Problem::new_checked(mdp, Tabular::new(RewardKind::State, s, a), v.eta)
        .unwrap()
        .with_options(
            SolveOptions {
                tolerance: 1e-6,
                max_iterations: 100_000,
            },
            SolveOptions::DEFAULT,
        )
        .unwrap();
    let grid = &v.json["reward_grid"];
    let (lo, hi, step) = (
        grid["lo"].as_f64().unwrap() as f32,
        grid["hi"].as_f64().unwrap() as f32,
        grid["step"].as_f64().unwrap() as f32,
    );
    let prior = BoxPrior::uniform(lo, hi).unwrap();
    let n_per_dim = grid["n_per_dim"].as_u64().unwrap() as u32;
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(2009);
    // A uniform random grid point, as the reference chains started.
    let mut theta: Vec<f32> = (0..s)
        .map(|_| lo + step * active_irl_core::random::below(&mut rng, n_per_dim) as f32)
        .collect();
    let mut proposal_theta = vec![0.0; s];
    let (mut b1, mut b2) = (WorkspaceBuffers::new(s, a), WorkspaceBuffers::new(s, a));
    let (mut current, mut proposal) = (b1.view(s, a), b2.view(s, a));
    let posterior = Posterior::new_checked(&problem, &prior, demo).unwrap();
    let mut walk = PolicyWalk::new_checked(
        posterior,
        WalkStep::Uniform(step),
        &mut current,
        &mut proposal,
        &mut theta,
        &mut proposal_theta,
    )
    .unwrap();
    let steps = 50_000;
    let mut buf = vec![0.0; PosteriorSummary::required_len(s, a, 10, s)];
    let mut summary = PosteriorSummary::new_checked(s, a, 10, s, &mut buf).unwrap();
    let options = WalkOptions {
        step: WalkStep::Uniform(step),
        burn_in: 0,
        thinning: 1,
    };
    let report = walk
        .sample(
            &mut rng,
            options,
            steps,
            &mut SampleSink::new(&mut summary),
            &mut (),
        )
        .unwrap();
    assert_eq!(report.steps as usize, steps);
    assert_eq!(summary.samples() as usize, steps, "one sample per step");
    assert!(
        report.acceptance() > 0.2 && report.acceptance() < 0.8,
        "acceptance {}",
        report.acceptance()
    );
    assert!(
        report.full_solves < report.cost.solves,
        "the policy-evaluation shortcut saves solves: {report:?}"
    );
    let tol = &v.json["meta"]["recommended_tolerance"]["n=50000"];
    let mut mean_reward = vec![0.0; s];
    summary.mean_reward(&mut mean_reward).unwrap();
    assert_close(
        "posterior_tiny3",
        "mean reward",
        &mean_reward,
        &v.expected("posterior_mean_reward"),
        tol["reward"].as_f64().unwrap(),
    );
    let mut mean_policy = vec![0.0; s * a];
    summary.mean_policy(&mut mean_policy).unwrap();
    assert_close(
        "posterior_tiny3",
        "mean policy",
        &mean_policy,
        &v.expected("posterior_mean_boltzmann"),
        tol["policy"].as_f64().unwrap(),
    );
}

/// The exact posterior mean policy restricted to a ball, by quadrature on a fine cubic grid.
fn exact_ball_mean_policy(
    problem: &Problem<'_, Tabular>,
    prior: &BoxPrior<'_>,
    demo: &Demonstration<'_>,
    center: &[f32],
    radius: f32,
) -> Vec<f64> {
    let s = center.len();
    let a = problem.mdp().num_actions();
    let mut b = WorkspaceBuffers::new(s, a);
    let mut ws = b.view(s, a);
    let h = 0.04f32;
    let n = (2.0 * radius / h).round() as i32;
    let (mut weights, mut mean) = (Vec::new(), Vec::new());
    let mut theta = vec![0.0f32; s];
    let mut probs = vec![0.0f32; s * a];
    let mut idx = vec![0i32; s];
    'outer: loop {
        let mut d2 = 0.0;
        for i in 0..s {
            let off = -radius + h * (idx[i] as f32 + 0.5);
            theta[i] = center[i] + off;
            d2 += off * off;
        }
        if d2 <= radius * radius && prior.contains(&theta) {
            problem.solve(&theta, &mut ws).unwrap();
            let ll = problem.log_likelihood(&ws, demo).unwrap() as f64;
            problem
                .boltzmann(&ws)
                .unwrap()
                .write_probs(&mut probs)
                .unwrap();
            weights.push(ll);
            mean.push(probs.iter().map(|&p| p as f64).collect::<Vec<_>>());
        }
        for k in idx.iter_mut() {
            *k += 1;
            if *k < n {
                continue 'outer;
            }
            *k = 0;
        }
        break;
    }
    let m = weights.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    let w: Vec<f64> = weights.iter().map(|l| (l - m).exp()).collect();
    let total: f64 = w.iter().sum();
    (0..s * a)
        .map(|k| w.iter().zip(&mean).map(|(wi, pi)| wi * pi[k]).sum::<f64>() / total)
        .collect()
}

#[test]
fn local_sampler_matches_the_exact_posterior_in_its_ball() {
    let v = load_vector("posterior_tiny3");
    let mdp = v.mdp.mdp().unwrap();
    let (s, a) = (mdp.num_states(), mdp.num_actions());
    let demo = Demonstration::new_checked(&mdp, &v.demo).unwrap();
    let problem = Problem::new_checked(mdp, Tabular::new(RewardKind::State, s, a), v.eta).unwrap();
    let prior = BoxPrior::uniform(-1.0, 1.0).unwrap();
    let points = flatten(&v.json["expected"]["points"]);
    let map = v.json["expected"]["map_index"].as_u64().unwrap() as usize;
    let center: Vec<f32> = points[map * s..(map + 1) * s]
        .iter()
        .map(|&x| x as f32)
        .collect();
    let radius = 0.5;
    let want = exact_ball_mean_policy(&problem, &prior, &demo, &center, radius);

    let n = 4000;
    let (mut b, mut m) = (WorkspaceBuffers::new(s, a), WorkspaceBuffers::new(s, a));
    let (mut ws, mut near) = (b.view(s, a), m.view(s, a));
    let mut buf = vec![0.0; PosteriorSummary::required_len(s, a, 10, s)];
    let mut summary = PosteriorSummary::new_checked(s, a, 10, s, &mut buf).unwrap();
    let mut point = vec![0.0; s];
    let (mut thetas, mut log_weights) = (vec![f32::NAN; n * s], vec![f32::NAN; n]);
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(7);
    let options = LocalOptions {
        radius,
        proposal: LocalProposal::UniformBall,
        off_box: OffBox::Reject,
    };
    let posterior = Posterior::new_checked(&problem, &prior, demo).unwrap();
    // The centre's own solution: the points are solved near it.
    problem.solve(&center, &mut near).unwrap();
    let mut sampler =
        LocalSampler::new_checked(posterior, &center, options, &near, &mut ws, &mut point).unwrap();
    let mut sink = SampleSink::new(&mut summary)
        .with_thetas(&mut thetas)
        .with_log_weights(&mut log_weights);
    let report = sampler.run(&mut rng, n, &mut sink).unwrap();
    assert_eq!(sink.recorded(), n);
    assert_eq!(report.samples as usize, n);
    assert_eq!(summary.samples() as usize, n);
    assert_eq!(
        report.cost.solves + report.off_box,
        report.samples,
        "one solve per kept point"
    );
    // Each point is recorded with its weight: in the ball, and weighted zero exactly when it
    // left the box.
    let rejected = log_weights
        .iter()
        .filter(|&&w| w == f32::NEG_INFINITY)
        .count();
    assert_eq!(rejected, report.off_box as usize);
    assert!(log_weights.iter().all(|w| !w.is_nan()));
    for (row, &w) in thetas.chunks_exact(s).zip(&log_weights) {
        let d2: f32 = row
            .iter()
            .zip(&center)
            .map(|(t, c)| (t - c) * (t - c))
            .sum();
        assert!(
            d2 <= radius * radius * (1.0 + 1e-5),
            "{row:?} outside the ball"
        );
        assert_eq!(prior.contains(row), w != f32::NEG_INFINITY, "{row:?}: {w}");
    }
    let mut mean_policy = vec![0.0; s * a];
    summary.mean_policy(&mut mean_policy).unwrap();
    assert_close(
        "posterior_tiny3 ball",
        "mean policy",
        &mean_policy,
        &want,
        0.02,
    );
}

#[test]
fn entropy_vector_hbar_query_and_bins() {
    let v = load_vector("entropy_grid5x5");
    let (s, a) = (v.mdp.num_states(), v.mdp.num_actions());
    let k = v.json["K"].as_u64().unwrap() as usize;
    let n = v.json["N"].as_u64().unwrap() as usize;
    let policies = flatten(&v.json["policies"]);
    let rewards = flatten(&v.json["reward_samples"]);
    let mut buf = vec![0.0; PosteriorSummary::required_len(s, a, k, s)];
    let mut summary = PosteriorSummary::new_checked(s, a, k, s, &mut buf).unwrap();
    for i in 0..n {
        let p: Vec<f32> = policies[i * s * a..(i + 1) * s * a]
            .iter()
            .map(|&x| x as f32)
            .collect();
        let r: Vec<f32> = rewards[i * s..(i + 1) * s]
            .iter()
            .map(|&x| x as f32)
            .collect();
        summary.add(&p, &r).unwrap();
    }
    let mut hbar = vec![0.0; s];
    summary.mean_entropy(&mut hbar).unwrap();
    assert_close("entropy_grid5x5", "hbar", &hbar, &v.expected("hbar"), 1e-5);
    let mut query = [0u16; 1];
    top_states(&hbar, &mut query);
    assert_eq!(query[0] as f64, v.expected_scalar("query"));

    // Recomputing the policies from the sampled rewards gives the same bins and query.
    let mdp = v.mdp.mdp().unwrap();
    let (mut values, mut q, mut policy) = (vec![0.0; s], vec![0.0; s * a], vec![0u8; s]);
    summary.clear();
    let mut target_q = vec![0.0; s * a];
    {
        let target = match v.mdp.reward().as_ref().unwrap() {
            active_irl::io::RewardData::State(r) => r.clone(),
            _ => unreachable!(),
        };
        let reward = active_irl_core::Reward::state(&mdp, &target).unwrap();
        let mut val = vec![0.0; s];
        solve::value_iteration(&mdp, reward, &mut val, &mut target_q, SolveOptions::DEFAULT)
            .unwrap();
    }
    let errors = v.expected("policy_error");
    let greedy = v.expected("greedy_policies");
    let mut probs = vec![0.0; s * a];
    for i in 0..n {
        let r: Vec<f32> = rewards[i * s..(i + 1) * s]
            .iter()
            .map(|&x| x as f32)
            .collect();
        let reward = active_irl_core::Reward::state(&mdp, &r).unwrap();
        solve::value_iteration(&mdp, reward, &mut values, &mut q, SolveOptions::DEFAULT).unwrap();
        solve::greedy_policy(&q, a, &mut policy).unwrap();
        let want: Vec<u8> = greedy[i * s..(i + 1) * s]
            .iter()
            .map(|&x| x as u8)
            .collect();
        assert_eq!(policy, want, "greedy policy of sample {i}");
        let err = solve::policy_error(&target_q, a, &policy).unwrap();
        assert!(
            (err as f64 - errors[i]).abs() < 1e-6,
            "policy error of sample {i}: {err} vs {}",
            errors[i]
        );
        BoltzmannPolicy::new_checked(&q, a, v.eta)
            .unwrap()
            .write_probs(&mut probs)
            .unwrap();
        summary.add(&probs, &r).unwrap();
    }
    summary.mean_entropy(&mut hbar).unwrap();
    assert_close(
        "entropy_grid5x5 (recomputed)",
        "hbar",
        &hbar,
        &v.expected("hbar"),
        1e-5,
    );
    top_states(&hbar, &mut query);
    assert_eq!(query[0] as f64, v.expected_scalar("query"));

    let cases = &v.json["expected"]["bin_cases"];
    let kb = cases["K"].as_u64().unwrap() as usize;
    for (p, b) in flatten(&cases["p"]).iter().zip(flatten(&cases["bin"])) {
        assert_eq!(bin_index(*p, kb) as f64, b, "bin of {p}");
    }
}
