//! The posterior and entropy vectors: PolicyWalk against the exact enumerated posterior, the
//! local sampler against the exact posterior restricted to its ball, and the entropy
//! criterion.

use active_irl_core::Pair;
use active_irl_core::StateId;
use active_irl_core::query::top_states;
use active_irl_core::sampler::{
    LocalOptions, LocalProposal, LocalSampler, OffBox, PolicyWalk, SampleSink, WalkOptions,
    WalkStep,
};
use active_irl_core::summary::{PosteriorSummary, bin_index};
use active_irl_core::{
    BoltzmannPolicy, BoxPrior, Cost, Demonstration, Error, Likelihood, LogPosterior, Prior,
    RewardKind, SolveOptions, Tabular, TabularLikelihood, solve,
};
use active_irl_tests::reference::{self, RefMdp};
use active_irl_tests::{WorkspaceBuffers, assert_close, flatten, load_vector};
use rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

#[test]
fn policy_walk_matches_the_exact_posterior() {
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

/// The exact posterior mean policy under the uniform prior of the box `[lo, hi]^S`,
/// restricted to `region`, by the midpoint rule on a cubic grid of step `h`, from the
/// independent `f64` reference (`active_irl_tests::reference`), not the core's solver.
fn exact_mean_policy(
    mdp: &RefMdp,
    pairs: &[Pair],
    eta: f64,
    (lo, hi, h): (f64, f64, f64),
    region: impl Fn(&[f64]) -> bool,
) -> Vec<f64> {
    let (s, a) = (mdp.num_states, mdp.num_actions);
    let n = ((hi - lo) / h).round() as usize;
    let (mut weights, mut policies) = (Vec::new(), Vec::new());
    let mut idx = vec![0usize; s];
    'outer: loop {
        let theta: Vec<f64> = idx.iter().map(|&k| lo + h * (k as f64 + 0.5)).collect();
        if region(&theta) {
            let q = mdp.q_star(&reference::broadcast(&theta, a));
            weights.push(reference::log_likelihood(&q, a, eta, pairs));
            policies.push(reference::boltzmann(&q, a, eta));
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
    weighted_mean(&weights, &policies, s * a).0
}

/// The self-normalised mean of `values` under the log weights, and the delta-method
/// standard error of each entry, `sqrt(sum_i w_i^2 (f_i - mean)^2)` with `sum_i w_i = 1`
/// (the Monte Carlo error of an importance-sampling estimate).
fn weighted_mean(log_weights: &[f64], values: &[Vec<f64>], len: usize) -> (Vec<f64>, Vec<f64>) {
    let m = log_weights
        .iter()
        .copied()
        .fold(f64::NEG_INFINITY, f64::max);
    let w: Vec<f64> = log_weights.iter().map(|l| (l - m).exp()).collect();
    let total: f64 = w.iter().sum();
    let mean: Vec<f64> = (0..len)
        .map(|k| w.iter().zip(values).map(|(wi, f)| wi * f[k]).sum::<f64>() / total)
        .collect();
    let se = (0..len)
        .map(|k| {
            w.iter()
                .zip(values)
                .map(|(wi, f)| (wi / total * (f[k] - mean[k])).powi(2))
                .sum::<f64>()
                .sqrt()
        })
        .collect();
    (mean, se)
}

/// The Monte Carlo tolerance of a weighted estimate from the recorded samples: the
/// reference policies at the sampled points under the core's log weights give the
/// estimate's standard error per entry; the check allows `4 SE` at the worst entry (a
/// correct sampler fails it with probability below about 1e-4 per entry) plus `1e-3` for
/// the midpoint rule of the exact reference and the core's `f32` policies.
fn monte_carlo_tolerance(mdp: &RefMdp, eta: f64, thetas: &[f32], log_weights: &[f32]) -> f64 {
    let (s, a) = (mdp.num_states, mdp.num_actions);
    let (mut lw, mut policies) = (Vec::new(), Vec::new());
    for (row, &w) in thetas.chunks_exact(s).zip(log_weights) {
        if w == f32::NEG_INFINITY {
            continue;
        }
        let theta: Vec<f64> = row.iter().map(|&t| f64::from(t)).collect();
        let q = mdp.q_star(&reference::broadcast(&theta, a));
        lw.push(f64::from(w));
        policies.push(reference::boltzmann(&q, a, eta));
    }
    let (_, se) = weighted_mean(&lw, &policies, s * a);
    4.0 * se.iter().copied().fold(0.0, f64::max) + 1e-3
}

#[test]
fn local_sampler_matches_the_exact_posterior_in_its_ball() {
    let v = load_vector("posterior_tiny3");
    let mdp = v.mdp.mdp().unwrap();
    let (s, a) = (mdp.num_states(), mdp.num_actions());
    let demo = Demonstration::new_checked(&mdp, &v.demo).unwrap();
    let problem =
        TabularLikelihood::new_checked(mdp, Tabular::new(RewardKind::State, s, a), v.eta).unwrap();
    let prior = BoxPrior::uniform(-1.0, 1.0).unwrap();
    let points = flatten(&v.json["expected"]["points"]);
    let map = v.json["expected"]["map_index"].as_u64().unwrap() as usize;
    let center: Vec<f32> = points[map * s..(map + 1) * s]
        .iter()
        .map(|&x| x as f32)
        .collect();
    let radius = 0.5;
    let reference_mdp = RefMdp::from_core(&mdp);
    let eta = f64::from(v.eta);
    let c64: Vec<f64> = center.iter().map(|&c| f64::from(c)).collect();
    let in_ball = |t: &[f64]| {
        let d2: f64 = t.iter().zip(&c64).map(|(t, c)| (t - c) * (t - c)).sum();
        d2 <= f64::from(radius * radius)
    };
    let want = exact_mean_policy(&reference_mdp, &v.demo, eta, (-1.0, 1.0, 0.02), in_ball);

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
    let posterior = LogPosterior::new_checked(&problem, &prior, demo).unwrap();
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
    let tol = monte_carlo_tolerance(&reference_mdp, eta, &thetas, &log_weights);
    assert!(
        tol < 0.02,
        "the Monte Carlo tolerance {tol} is no sharper than before"
    );
    assert_close(
        "posterior_tiny3 ball",
        "mean policy",
        &mean_policy,
        &want,
        tol,
    );
}

/// The Gaussian local proposals weigh each point by `prior x likelihood / proposal`: each
/// recorded log weight equals the reference log-likelihood at the point plus `|z|^2 / 2`
/// (`z = (theta - centre) / eps`, the proposal's log-density up to its constant), the same
/// constant for every point (within the vectors' README log-likelihood tolerance); points
/// off the box weigh zero (untruncated, `OffBox::Reject`) or never occur (truncated); and the
/// weighted mean policy is the exact posterior mean over the box, which is what both
/// proposals cover (by quadrature from the `f64` reference), within its Monte Carlo error.
/// Without the density correction the weights are off by `|z|^2 / 2`, several nats.
#[test]
fn gaussian_proposals_weigh_by_the_exact_posterior_over_the_box() {
    let v = load_vector("posterior_tiny3");
    let mdp = v.mdp.mdp().unwrap();
    let (s, a) = (mdp.num_states(), mdp.num_actions());
    let demo = Demonstration::new_checked(&mdp, &v.demo).unwrap();
    let problem =
        TabularLikelihood::new_checked(mdp, Tabular::new(RewardKind::State, s, a), v.eta).unwrap();
    let prior = BoxPrior::uniform(-1.0, 1.0).unwrap();
    let points = flatten(&v.json["expected"]["points"]);
    let map = v.json["expected"]["map_index"].as_u64().unwrap() as usize;
    let center: Vec<f32> = points[map * s..(map + 1) * s]
        .iter()
        .map(|&x| x as f32)
        .collect();
    let reference_mdp = RefMdp::from_core(&mdp);
    let eta = f64::from(v.eta);
    let want = exact_mean_policy(&reference_mdp, &v.demo, eta, (-1.0, 1.0, 0.04), |_| true);
    // The README's log-likelihood tolerance: eps32 max(1, eta q) n, q = max|Q| <= 1/(1-gamma).
    let q_bound = 1.0 / (1.0 - f64::from(mdp.gamma()));
    let ll_tol = 1e-4 * (eta * q_bound).max(1.0) * v.demo.len() as f64;
    let radius = 0.6f32;
    for proposal in [LocalProposal::Gaussian, LocalProposal::TruncatedGaussian] {
        let n = 4000;
        let (mut b, mut m) = (WorkspaceBuffers::new(s, a), WorkspaceBuffers::new(s, a));
        let (mut ws, mut near) = (b.view(s, a), m.view(s, a));
        let mut buf = vec![0.0; PosteriorSummary::required_len(s, a, 10, s)];
        let mut summary = PosteriorSummary::new_checked(s, a, 10, s, &mut buf).unwrap();
        let mut point = vec![0.0; s];
        let (mut thetas, mut log_weights) = (vec![f32::NAN; n * s], vec![f32::NAN; n]);
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(11);
        let options = LocalOptions {
            radius,
            proposal,
            off_box: OffBox::Reject,
        };
        let posterior = LogPosterior::new_checked(&problem, &prior, demo).unwrap();
        problem.solve(&center, &mut near).unwrap();
        let mut sampler =
            LocalSampler::new_checked(posterior, &center, options, &near, &mut ws, &mut point)
                .unwrap();
        let mut sink = SampleSink::new(&mut summary)
            .with_thetas(&mut thetas)
            .with_log_weights(&mut log_weights);
        let report = sampler.run(&mut rng, n, &mut sink).unwrap();
        let mut residuals = Vec::new();
        for (row, &w) in thetas.chunks_exact(s).zip(&log_weights) {
            assert_eq!(
                prior.contains(row),
                w != f32::NEG_INFINITY,
                "{proposal:?}: {row:?} weighs {w}"
            );
            if w == f32::NEG_INFINITY {
                continue;
            }
            let theta: Vec<f64> = row.iter().map(|&t| f64::from(t)).collect();
            let q = reference_mdp.q_star(&reference::broadcast(&theta, a));
            let ll = reference::log_likelihood(&q, a, eta, &v.demo);
            let z2: f64 = theta
                .iter()
                .zip(&center)
                .map(|(t, &c)| ((t - f64::from(c)) / f64::from(radius)).powi(2))
                .sum();
            residuals.push(f64::from(w) - (ll + 0.5 * z2));
        }
        match proposal {
            LocalProposal::TruncatedGaussian => {
                assert_eq!(report.off_box, 0, "the truncated proposal stays in the box")
            }
            _ => assert!(report.off_box > 0, "some untruncated points leave the box"),
        }
        residuals.sort_by(f64::total_cmp);
        let median = residuals[residuals.len() / 2];
        let worst = residuals
            .iter()
            .map(|r| (r - median).abs())
            .fold(0.0, f64::max);
        assert!(
            worst <= ll_tol,
            "{proposal:?}: log weight - (log-likelihood + |z|^2/2) varies by {worst} > {ll_tol}"
        );
        let mut mean_policy = vec![0.0; s * a];
        summary.mean_policy(&mut mean_policy).unwrap();
        let tol = monte_carlo_tolerance(&reference_mdp, eta, &thetas, &log_weights);
        assert_close(
            &format!("posterior_tiny3 box, {proposal:?}"),
            "mean policy",
            &mean_policy,
            &want,
            tol,
        );
    }
}

#[test]
fn the_entropy_vector_gives_the_mean_entropy_the_query_and_the_bins() {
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
    let mut query = [0; 1];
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

/// A small problem of the tests below: two states, two actions (0 stays, 1 moves to the other
/// state), a state reward, `eta` 3.
fn two_state_problem<'a>(
    run_end: &'a [u32],
    next: &'a [u16],
    prob: &'a [f32],
) -> TabularLikelihood<'a, Tabular> {
    let t = active_irl_core::Transitions::new_checked(2, 2, run_end, next, prob).unwrap();
    let mdp = active_irl_core::Mdp::new_checked(t, 0.9).unwrap();
    TabularLikelihood::new_checked(mdp, Tabular::new(RewardKind::State, 2, 2), 3.0).unwrap()
}

/// Everything a likelihood answers at `theta`, through `L` as given.
fn answers<'w, L: active_irl_core::LikelihoodGradient<active_irl_core::WorkspaceMut<'w>>>(
    l: L,
    theta: &[f32],
    demo: &Demonstration<'_>,
    ws: &mut active_irl_core::WorkspaceMut<'w>,
    near: &mut active_irl_core::WorkspaceMut<'w>,
) -> String {
    let dims = (
        l.num_params(),
        l.num_states(),
        l.num_actions(),
        l.reward_len(),
    );
    let checked = l.check_solution(ws);
    let solved = l.solve(theta, near).unwrap();
    let near_cost = l.solve_near(theta, near, ws).unwrap();
    let ll = l.log_likelihood(ws, demo).unwrap();
    let mut policy = [0.0f32; 4];
    l.write_policy(ws, &mut policy).unwrap();
    let mut grad = [0.0f32; 2];
    let grad_cost = l.gradient(theta, ws, demo, &mut grad).unwrap();
    format!(
        "{dims:?} {checked:?} {solved:?} {near_cost:?} {ll} {policy:?} {:?} {:?} {:?} {grad:?} {grad_cost:?}",
        l.reward(ws),
        l.greedy_policy(ws),
        l.q_values(ws)
    )
}

/// A likelihood behind a reference (how `LogPosterior` and the samplers hold one) answers as
/// the likelihood itself, method by method.
#[test]
fn a_likelihood_behind_a_reference_answers_as_itself() {
    let (run_end, next, prob) = ([1u32, 2, 3, 4], [0u16, 1, 1, 0], [1.0f32; 4]);
    let problem = two_state_problem(&run_end, &next, &prob);
    let pairs = [
        Pair {
            state: 0,
            action: 1,
        },
        Pair {
            state: 1,
            action: 0,
        },
    ];
    let demo = Demonstration::new_checked(problem.mdp(), &pairs).unwrap();
    let theta = [0.2f32, 0.9];
    let mut got = Vec::new();
    for by_reference in [false, true] {
        let (mut b1, mut b2) = (WorkspaceBuffers::new(2, 2), WorkspaceBuffers::new(2, 2));
        let (mut ws, mut near) = (b1.view(2, 2), b2.view(2, 2));
        // `&TabularLikelihood` is the likelihood here, through the core's `impl Likelihood for &L`.
        let reference: &TabularLikelihood<'_, Tabular> = &problem;
        got.push(if by_reference {
            answers(reference, &theta, &demo, &mut ws, &mut near)
        } else {
            answers(problem, &theta, &demo, &mut ws, &mut near)
        });
    }
    assert_eq!(got[0], got[1]);
    // And the answers are the problem's: the greedy policy moves to state 1, then stays.
    assert!(got[0].contains("[1, 0]"), "{}", got[0]);
}

/// The value losses recorded with a sample are `max_a Q(x, a) - Q(x, pi(x))` for the given
/// policy, computed here from the sample's `Q*`; a sample of weight `-inf` records none.
#[test]
fn a_sample_records_the_value_loss_of_the_given_policy() {
    let (run_end, next, prob) = ([1u32, 2, 3, 4], [0u16, 1, 1, 0], [1.0f32; 4]);
    let problem = two_state_problem(&run_end, &next, &prob);
    let theta = [0.2f32, 0.9];
    let mut b = WorkspaceBuffers::new(2, 2);
    let mut ws = b.view(2, 2);
    problem.solve(&theta, &mut ws).unwrap();
    let q = problem.q_values(&ws).unwrap().to_vec();
    // The policy to score: the worse action in each state.
    let policy = [0u8, 1];
    let want: Vec<f32> = (0..2)
        .map(|x| q[2 * x].max(q[2 * x + 1]) - q[2 * x + policy[x] as usize])
        .collect();
    assert!(want.iter().all(|&l| l > 0.0), "{q:?}");
    let mut buf = vec![0.0f32; PosteriorSummary::required_len(2, 2, 4, 2)];
    let mut summary = PosteriorSummary::new_checked(2, 2, 4, 2, &mut buf).unwrap();
    let mut losses = [f32::NAN; 4];
    let mut sink = SampleSink::new(&mut summary).with_value_losses(&mut losses, &policy);
    sink.record(&problem, &ws, &theta, 0.0).unwrap();
    sink.record(&problem, &ws, &theta, f32::NEG_INFINITY)
        .unwrap();
    assert_eq!(losses[..2], want[..]);
    assert_eq!(losses[2..], [0.0, 0.0]);
}

/// Records what Algorithm 1's posterior step shows its observer.
#[derive(Default)]
struct WalkLog {
    steps: Vec<active_irl_core::sampler::WalkIterate>,
    map_steps: usize,
}

impl active_irl_core::posterior::StepObserver for WalkLog {
    fn walk_step(&mut self, iterate: &active_irl_core::sampler::WalkIterate) {
        self.steps.push(*iterate);
    }
    fn map_step(&mut self, _: &active_irl_core::map::MapIterate) {
        self.map_steps += 1;
    }
}

/// PolicyWalk started off its grid rejects a proposal off the box rather than clamp it to
/// the edge. The box is `[0, 1]`, the step 0.3 and the start 0.05, so the chain's grid is
/// 0.05, 0.35, 0.65, 0.95 and neither edge is a whole number of steps from the start (from an
/// on-grid start, a clamped proposal lands on the grid and the two cannot be told apart). The
/// posterior is flat (one state, one action: every log-likelihood is 0; a uniform box prior),
/// so a clamped proposal would be accepted and the chain would sit on an edge. Every step:
/// the chain is on its grid and never on an edge; a step that counts an off-box proposal is a
/// rejection that leaves `theta` bit for bit where it was, at an end of the grid, without a
/// solve; the other steps solve once.
#[test]
fn a_walk_started_off_its_grid_rejects_off_box_proposals_instead_of_clamping_them() {
    let t = active_irl_core::Transitions::new_checked(1, 1, &[1], &[0], &[1.0]).unwrap();
    let mdp = active_irl_core::Mdp::new_checked(t, 0.9).unwrap();
    let problem =
        TabularLikelihood::new_checked(mdp, Tabular::new(RewardKind::State, 1, 1), 1.0).unwrap();
    let pairs = [Pair {
        state: 0,
        action: 0,
    }];
    let demo = Demonstration::new_checked(problem.mdp(), &pairs).unwrap();
    let prior = BoxPrior::uniform(0.0, 1.0).unwrap();
    let posterior = LogPosterior::new_checked(&problem, &prior, demo).unwrap();
    let (step, start) = (0.3f32, 0.05f32);
    let grid = [0.05f32, 0.35, 0.65, 0.95];
    let (mut b1, mut b2) = (WorkspaceBuffers::new(1, 1), WorkspaceBuffers::new(1, 1));
    let (mut current, mut proposal) = (b1.view(1, 1), b2.view(1, 1));
    let (mut theta, mut proposal_theta) = ([start], [0.0f32]);
    let mut walk = PolicyWalk::new_checked(
        posterior,
        WalkStep::Uniform(step),
        &mut current,
        &mut proposal,
        &mut theta,
        &mut proposal_theta,
    )
    .unwrap();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(7);
    let mut off_box_at = [0u32; 4];
    for n in 1..=4000u32 {
        let (before, report_before) = (walk.theta()[0], walk.report());
        let accepted = walk.step(&mut rng).unwrap();
        let (after, report) = (walk.theta()[0], walk.report());
        assert!(
            after != 0.0 && after != 1.0,
            "step {n}: the chain sits on an edge at {after} (from {before})"
        );
        let k = grid
            .iter()
            .position(|g| (after - g).abs() < 1e-4)
            .unwrap_or_else(|| panic!("step {n}: {after} is off the grid {grid:?}"));
        assert_eq!(report.steps, n);
        if report.off_box > report_before.off_box {
            assert_eq!(report.off_box, report_before.off_box + 1, "step {n}");
            assert!(!accepted, "step {n}: an off-box proposal was accepted");
            assert_eq!(report.accepted, report_before.accepted, "step {n}");
            assert_eq!(
                after.to_bits(),
                before.to_bits(),
                "step {n}: the chain moved"
            );
            assert!(k == 0 || k == 3, "step {n}: off the box from {before}");
            assert_eq!(
                report.cost, report_before.cost,
                "step {n}: an off-box solve"
            );
            off_box_at[k] += 1;
        } else {
            assert_eq!(
                report.cost.solves,
                report_before.cost.solves + 1,
                "step {n}: an in-box proposal is solved once"
            );
        }
    }
    let report = walk.report();
    assert!(
        off_box_at[0] > 0 && off_box_at[3] > 0,
        "off-box proposals at both ends of the grid: {off_box_at:?}"
    );
    assert_eq!(report.off_box, off_box_at[0] + off_box_at[3]);
    // The rejections include every off-box proposal.
    assert!(
        report.steps - report.accepted >= report.off_box,
        "{report:?}"
    );
}

/// `estimate_walk` shows its observer every step of the chain, burn-in and thinning
/// included, numbered from 1, with the acceptances and solves its report counts.
#[test]
fn the_walk_shows_its_observer_every_step() {
    let v = load_vector("posterior_tiny3");
    let mdp = v.mdp.mdp().unwrap();
    let (s, a) = (mdp.num_states(), mdp.num_actions());
    let demo = Demonstration::new_checked(&mdp, &v.demo).unwrap();
    let problem =
        TabularLikelihood::new_checked(mdp, Tabular::new(RewardKind::State, s, a), v.eta).unwrap();
    let prior = BoxPrior::uniform(-1.0, 1.0).unwrap();
    let posterior = LogPosterior::new_checked(&problem, &prior, demo).unwrap();
    let mut memory = active_irl::memory::StepMemory::new(s, a, s, 10, s);
    let mut buffers = memory.buffers(&vec![0.0; s]).unwrap();
    let walk = WalkOptions {
        step: WalkStep::Uniform(0.25),
        burn_in: 30,
        thinning: 3,
    };
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(7);
    let mut log = WalkLog::default();
    let estimate = active_irl_core::posterior::estimate_walk(
        posterior,
        walk,
        40,
        &mut buffers,
        &mut rng,
        &mut log,
    )
    .unwrap();
    let report = estimate.walk.unwrap();
    assert_eq!(report.steps, 30 + 40 * 3);
    assert_eq!(log.steps.len(), report.steps as usize);
    assert_eq!(log.map_steps, 0, "Algorithm 1 has no MAP");
    for (k, it) in log.steps.iter().enumerate() {
        assert_eq!(it.step as usize, k + 1);
        assert!(it.log_likelihood.is_finite());
    }
    let accepted = log.steps.iter().filter(|it| it.accepted).count();
    assert_eq!(accepted, report.accepted as usize);
    assert!(accepted > 0 && accepted < log.steps.len(), "{report:?}");
    assert_eq!(log.steps.last().unwrap().solves, report.cost.solves);
}

/// The tabular problem behind a wrapper that keeps `Likelihood::solve_near_own`'s default
/// (which calls `solve_near`): everything else forwarded.
struct DefaultNearOwn<'p>(&'p TabularLikelihood<'p, Tabular>);

impl<'w> Likelihood<active_irl_core::WorkspaceMut<'w>> for DefaultNearOwn<'_> {
    fn num_params(&self) -> usize {
        self.0.num_params()
    }
    fn num_states(&self) -> usize {
        Likelihood::<active_irl_core::WorkspaceMut<'w>>::num_states(self.0)
    }
    fn num_actions(&self) -> usize {
        Likelihood::<active_irl_core::WorkspaceMut<'w>>::num_actions(self.0)
    }
    fn reward_len(&self) -> usize {
        Likelihood::<active_irl_core::WorkspaceMut<'w>>::reward_len(self.0)
    }
    fn check_solution(&self, ws: &active_irl_core::WorkspaceMut<'w>) -> Result<(), Error> {
        self.0.check_solution(ws)
    }
    fn solve(
        &self,
        theta: &[f32],
        ws: &mut active_irl_core::WorkspaceMut<'w>,
    ) -> Result<Cost, Error> {
        self.0.solve(theta, ws)
    }
    fn solve_near(
        &self,
        theta: &[f32],
        near: &active_irl_core::WorkspaceMut<'w>,
        ws: &mut active_irl_core::WorkspaceMut<'w>,
    ) -> Result<Cost, Error> {
        self.0.solve_near(theta, near, ws)
    }
    fn log_likelihood(
        &self,
        ws: &active_irl_core::WorkspaceMut<'w>,
        demo: &Demonstration<'_>,
    ) -> Result<f32, Error> {
        self.0.log_likelihood(ws, demo)
    }
    fn write_policy(
        &self,
        ws: &active_irl_core::WorkspaceMut<'w>,
        out: &mut [f32],
    ) -> Result<(), Error> {
        self.0.write_policy(ws, out)
    }
    fn reward<'s>(&self, ws: &'s active_irl_core::WorkspaceMut<'w>) -> &'s [f32] {
        self.0.reward(ws)
    }
    fn greedy_policy<'s>(&self, ws: &'s active_irl_core::WorkspaceMut<'w>) -> &'s [u8] {
        self.0.greedy_policy(ws)
    }
    fn q_values<'s>(&self, ws: &'s active_irl_core::WorkspaceMut<'w>) -> Option<&'s [f32]> {
        self.0.q_values(ws)
    }
}

/// PolicyWalk over the tabular problem itself (its own `solve_near_own`), through a reference
/// (the core's forwarding `impl Likelihood for &L`) and through a wrapper that keeps the
/// trait's default `solve_near_own` takes one chain, step by step: the same parameters,
/// log-posterior bits and report, in workspaces lent policy rows.
#[test]
fn a_walk_takes_one_chain_through_the_problem_a_reference_or_the_default_near_solve() {
    use active_irl_core::mdp::PaddedStorage;
    use active_irl_core::solve::PolicyRows;
    use active_irl_core::worlds::{GridWorld, World};
    let mut storage = PaddedStorage::<64, 4>::new();
    let g = GridWorld::new_checked(8, 8, 0.1).unwrap();
    let mdp = active_irl_core::Mdp::new_checked(g.build_into_padded(&mut storage).unwrap(), 0.95)
        .unwrap();
    let pairs: Vec<Pair> = (0..12)
        .map(|k| Pair {
            state: (k * 5 % 64) as StateId,
            action: (k % 4) as u8,
        })
        .collect();
    let demo = Demonstration::new_checked(&mdp, &pairs).unwrap();
    let problem =
        TabularLikelihood::new_checked(mdp, Tabular::new(RewardKind::State, 64, 4), 5.0).unwrap();
    let prior = BoxPrior::uniform(0.0, 1.0).unwrap();
    let reference = &problem;
    let wrapper = DefaultNearOwn(&problem);
    let mut chains: Vec<Vec<(bool, Vec<f32>, u32)>> = Vec::new();
    let mut reports = Vec::new();
    for way in 0..3 {
        let (mut b0, mut b1) = (WorkspaceBuffers::new(64, 4), WorkspaceBuffers::new(64, 4));
        let (mut r0, mut r1) = (<PolicyRows>::new(), <PolicyRows>::new());
        let mut w0 = b0.view(64, 4).with_policy_rows(&mut r0);
        let mut w1 = b1.view(64, 4).with_policy_rows(&mut r1);
        let (mut theta, mut proposal) = (vec![0.5f32; 64], vec![0.0f32; 64]);
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(11);
        let step = WalkStep::Uniform(0.05);
        let mut steps = Vec::new();
        macro_rules! walk {
            ($likelihood:expr) => {{
                let posterior = LogPosterior::new_checked($likelihood, &prior, demo).unwrap();
                let mut walk = PolicyWalk::new_checked(
                    posterior,
                    step,
                    &mut w0,
                    &mut w1,
                    &mut theta,
                    &mut proposal,
                )
                .unwrap();
                for _ in 0..200 {
                    let accepted = walk.step(&mut rng).unwrap();
                    steps.push((
                        accepted,
                        walk.theta().to_vec(),
                        walk.log_posterior().to_bits(),
                    ));
                }
                walk.report()
            }};
        }
        let report = match way {
            0 => walk!(&problem),
            1 => walk!(&reference),
            _ => walk!(&wrapper),
        };
        chains.push(steps);
        reports.push(report);
    }
    assert_eq!(chains[0], chains[1], "through a reference");
    assert_eq!(chains[0], chains[2], "through the default solve_near_own");
    assert_eq!(reports[0], reports[1]);
    assert_eq!(reports[0], reports[2]);
    assert!(
        reports[0].accepted > 0 && reports[0].full_solves > 1,
        "{:?}",
        reports[0]
    );
}
