//! The value at risk as ActiveVaR defines it: each weighted sample's expected value
//! difference of the learner's policy, `EVD_i(x) = V*_i(x) - V^pi_i(x)`, against an
//! independent float64 reference (exact `Q*` and a dense solve for `V^pi`), its weighted
//! `alpha`-quantile, the one-step `action-gap` beside it, and PAC-EIG on the same weighted
//! samples against its definition.

use active_irl_core::StateId;
use active_irl_core::query::{ActionGap, Criterion, PacEig, PosteriorView, ValueAtRisk};
use active_irl_core::sampler::{LocalOptions, LocalProposal, LocalSampler, OffBox, SampleSink};
use active_irl_core::summary::PosteriorSummary;
use active_irl_core::{
    BoxPrior, Demonstration, Likelihood, LogPosterior, RewardKind, Tabular, TabularLikelihood,
};
use active_irl_tests::reference::{self, RefMdp};
use active_irl_tests::{WorkspaceBuffers, load_vector};
use rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

/// The weighted `alpha`-quantile by its definition: the samples sorted by value (ties by
/// index), the first whose cumulative weight reaches `alpha` of the total.
fn weighted_quantile(values: &[f64], weights: &[f64], alpha: f64) -> f64 {
    let mut order: Vec<usize> = (0..values.len()).filter(|&i| weights[i] > 0.0).collect();
    order.sort_by(|&i, &j| values[i].total_cmp(&values[j]).then(i.cmp(&j)));
    let total: f64 = weights.iter().sum();
    let mut reached = 0.0;
    for &i in &order {
        reached += weights[i];
        if reached >= alpha * total * (1.0 - 1e-6) {
            return values[i];
        }
    }
    values[*order.last().unwrap()]
}

#[test]
fn var_action_gap_and_pac_eig_match_their_definitions_on_weighted_samples() {
    let v = load_vector("posterior_tiny3");
    let mdp = v.mdp.mdp().unwrap();
    let (s, a) = (mdp.num_states(), mdp.num_actions());
    let demo = Demonstration::new_checked(&mdp, &v.demo).unwrap();
    let problem =
        TabularLikelihood::new_checked(mdp, Tabular::new(RewardKind::State, s, a), v.eta).unwrap();
    let prior = BoxPrior::uniform(-1.0, 1.0).unwrap();
    let center = vec![0.2f32; s];
    // The learner's policy: a fixed one, not optimal for every sample.
    let policy: Vec<u8> = (0..s).map(|x| (x % a) as u8).collect();

    // Weighted samples: Gaussian proposals around the centre, weighted by the posterior.
    let n = 300;
    let (mut b, mut m) = (WorkspaceBuffers::new(s, a), WorkspaceBuffers::new(s, a));
    let (mut ws, mut near) = (b.view(s, a), m.view(s, a));
    let mut buf = vec![0.0; PosteriorSummary::required_len(s, a, 10, s)];
    let mut summary = PosteriorSummary::new_checked(s, a, 10, s, &mut buf).unwrap();
    let mut point = vec![0.0; s];
    let (mut thetas, mut log_weights) = (vec![0.0f32; n * s], vec![0.0f32; n]);
    let mut losses = vec![0.0f32; n * s];
    let mut policies = vec![0.0f32; n * s * a];
    let options = LocalOptions {
        radius: 0.6,
        proposal: LocalProposal::Gaussian,
        off_box: OffBox::Reject,
    };
    let posterior = LogPosterior::new_checked(&problem, &prior, demo).unwrap();
    problem.solve(&center, &mut near).unwrap();
    let mut sampler =
        LocalSampler::new_checked(posterior, &center, options, &near, &mut ws, &mut point).unwrap();
    let mut sink = SampleSink::new(&mut summary)
        .with_thetas(&mut thetas)
        .with_log_weights(&mut log_weights)
        .with_value_losses(&mut losses, &policy)
        .with_policies(&mut policies);
    sampler
        .run(&mut Xoshiro256PlusPlus::seed_from_u64(3), n, &mut sink)
        .unwrap();
    let one_step = losses.clone();
    let mut scratch = vec![0.0f32; s];
    assert!(
        problem
            .value_differences(&policy, &mut losses, &mut scratch)
            .unwrap()
    );

    // The reference: each sample's EVD in float64, and its weight.
    let reference_mdp = RefMdp::from_core(&mdp);
    let pi: Vec<usize> = policy.iter().map(|&p| p as usize).collect();
    let top = log_weights
        .iter()
        .copied()
        .fold(f32::NEG_INFINITY, f32::max);
    let weights: Vec<f64> = log_weights
        .iter()
        .map(|&w| f64::from(w - top).exp())
        .collect();
    let mut evd = vec![0.0f64; n * s];
    for i in 0..n {
        let theta: Vec<f64> = thetas[i * s..(i + 1) * s]
            .iter()
            .map(|&t| f64::from(t))
            .collect();
        let r = reference::broadcast(&theta, a);
        let q = reference_mdp.q_star(&r);
        let v_pi = reference_mdp.evaluate(&r, &pi);
        for x in 0..s {
            let v_star = q[x * a..(x + 1) * a]
                .iter()
                .copied()
                .fold(f64::MIN, f64::max);
            evd[i * s + x] = v_star - v_pi[x];
            let got = f64::from(losses[i * s + x]);
            if weights[i] > 0.0 {
                assert!(
                    (got - evd[i * s + x]).abs() < 2e-4,
                    "sample {i}, state {x}: {got} vs {}",
                    evd[i * s + x]
                );
                // The value difference counts the later steps' losses too.
                assert!(got + 1e-5 >= f64::from(one_step[i * s + x]));
            }
        }
    }

    let mean_policy = vec![1.0 / a as f32; s * a];
    let view = |value_losses| PosteriorView {
        summary: &summary,
        entropy: &[],
        mean_policy: &mean_policy,
        learned_policy: &policy,
        demonstration: &v.demo,
        log_weights: &log_weights,
        value_losses,
        sample_policies: &policies,
    };
    let alpha = 0.9;
    let mut pairs = vec![(0.0f32, 0.0f32); n];
    let mut var = ValueAtRisk::new_checked(alpha, &mut pairs).unwrap();
    assert!(var.reads_value_differences());
    let mut scores = vec![0.0f32; s];
    var.scores(&view(&losses), &mut scores).unwrap();
    let mut unweighted_differs = false;
    for x in 0..s {
        let column: Vec<f64> = (0..n).map(|i| evd[i * s + x]).collect();
        let want = weighted_quantile(&column, &weights, f64::from(alpha));
        assert!(
            (f64::from(scores[x]) - want).abs() < 2e-3,
            "state {x}: {} vs {want}",
            scores[x]
        );
        let equal = weighted_quantile(&column, &vec![1.0; n], f64::from(alpha));
        unweighted_differs |= (equal - want).abs() > 1e-2;
    }
    // The weights matter here: a quantile that forgot them would fail the check above.
    assert!(unweighted_differs);

    let mut pairs = vec![(0.0f32, 0.0f32); n];
    let mut gap = ActionGap(ValueAtRisk::new_checked(alpha, &mut pairs).unwrap());
    assert!(!gap.reads_value_differences());
    let mut gap_scores = vec![0.0f32; s];
    gap.scores(&view(&one_step), &mut gap_scores).unwrap();
    for x in 0..s {
        let column: Vec<f64> = (0..n).map(|i| f64::from(one_step[i * s + x])).collect();
        let want = weighted_quantile(&column, &weights, f64::from(alpha));
        assert!((f64::from(gap_scores[x]) - want).abs() < 1e-5);
        assert!(
            scores[x] + 1e-4 >= gap_scores[x],
            "{x}: var below the action gap"
        );
    }
    // PAC-EIG from the same samples: each sample's Boltzmann policy against the reference's,
    // and the scores against the definition, for every state as the start and for one.
    let eta = f64::from(v.eta);
    let mut pi_ref = vec![0.0f64; n * s * a];
    for i in 0..n {
        let theta: Vec<f64> = thetas[i * s..(i + 1) * s]
            .iter()
            .map(|&t| f64::from(t))
            .collect();
        let q = reference_mdp.q_star(&reference::broadcast(&theta, a));
        let pi = reference::boltzmann(&q, a, eta);
        for (k, &p) in pi.iter().enumerate() {
            pi_ref[i * s * a + k] = p;
            if weights[i] > 0.0 {
                let got = f64::from(policies[i * s * a + k]);
                assert!((got - p).abs() < 1e-4, "policy {i} {k}: {got} vs {p}");
            }
        }
    }
    for (epsilon, starts) in [(0.05f32, vec![]), (0.2, vec![]), (0.1, vec![0 as StateId])] {
        let regret: Vec<f64> = (0..n)
            .map(|i| {
                let row = &evd[i * s..(i + 1) * s];
                if starts.is_empty() {
                    row.iter().sum::<f64>() / s as f64
                } else {
                    starts.iter().map(|&x| row[x as usize]).sum::<f64>() / starts.len() as f64
                }
            })
            .collect();
        let good: Vec<bool> = regret.iter().map(|&r| r <= f64::from(epsilon)).collect();
        let want = |w: &[f64]| pac_eig_reference(&pi_ref, w, &good, (n, s, a));
        let mut pairs = vec![(0.0f32, 0.0f32); n];
        let mut pac = PacEig::new_checked(epsilon, &starts, &mut pairs).unwrap();
        assert!(pac.reads_value_differences());
        let mut got = vec![0.0f32; s];
        pac.scores(&view(&losses), &mut got).unwrap();
        let reference = want(&weights);
        // Within two thousandths of the largest score (the f32 sums and logarithms).
        let tol = 2e-3 * reference.iter().copied().fold(1e-4, f64::max);
        for x in 0..s {
            assert!(
                (f64::from(got[x]) - reference[x]).abs() < tol,
                "epsilon {epsilon} {starts:?} state {x}: {} vs {}",
                got[x],
                reference[x]
            );
        }
        let good_mass: f64 = (0..n).filter(|&i| good[i]).map(|i| weights[i]).sum();
        let fraction = good_mass / weights.iter().sum::<f64>();
        assert!(
            fraction > 0.0 && fraction < 1.0,
            "epsilon {epsilon}: {fraction} good"
        );
        // The weights matter: a PAC-EIG of equal weights differs.
        let equal = want(&vec![1.0; n]);
        let gap = (0..s)
            .map(|x| (equal[x] - reference[x]).abs())
            .fold(0.0, f64::max);
        let top = reference.iter().copied().fold(0.0, f64::max);
        let worst = (0..s)
            .map(|x| (f64::from(got[x]) - reference[x]).abs())
            .fold(0.0, f64::max);
        assert!(
            gap > 10.0 * tol,
            "epsilon {epsilon}: {gap} (scores up to {top}, core off by {worst})"
        );
    }
}

/// PAC-EIG by its definition in float64: `H(mix of all) - sum_g P(g) H(mix of g)` at each
/// state, the samples of weights `w` split by `good`.
fn pac_eig_reference(
    pi: &[f64],
    w: &[f64],
    good: &[bool],
    (n, s, a): (usize, usize, usize),
) -> Vec<f64> {
    let total: f64 = w.iter().sum();
    let p_good: f64 = (0..n).filter(|&i| good[i]).map(|i| w[i]).sum::<f64>() / total;
    let entropy = |m: &[f64]| -> f64 { m.iter().filter(|&&p| p > 0.0).map(|&p| -p * p.ln()).sum() };
    let mix = |x: usize, keep: &dyn Fn(usize) -> bool| -> Vec<f64> {
        let mass: f64 = (0..n).filter(|&i| keep(i)).map(|i| w[i]).sum();
        (0..a)
            .map(|b| {
                let m: f64 = (0..n)
                    .filter(|&i| keep(i))
                    .map(|i| w[i] * pi[i * s * a + x * a + b])
                    .sum();
                if mass > 0.0 { m / mass } else { 0.0 }
            })
            .collect()
    };
    (0..s)
        .map(|x| {
            let all = entropy(&mix(x, &|_| true));
            let in_good = entropy(&mix(x, &|i| good[i]));
            let in_bad = entropy(&mix(x, &|i| !good[i]));
            (all - p_good * in_good - (1.0 - p_good) * in_bad).max(0.0)
        })
        .collect()
}
