//! Every gradient/likelihood vector through the core library API, with the f32 tolerances of
//! `tests/vectors/README.md`.

use active_irl::io::RewardData;
use active_irl_core::{
    BoltzmannPolicy, Demonstration, Linear, RewardKind, RewardModel, Tabular, TabularLikelihood,
};
use active_irl_tests::{GRADIENT_VECTORS, Vector, WorkspaceBuffers, assert_close, load_vector};

struct Outcome {
    values: Vec<f32>,
    q: Vec<f32>,
    policy: Vec<u8>,
    loglik: f32,
    grad_state_action: Vec<f32>,
    grad_theta: Vec<f32>,
}

fn run<M: RewardModel>(v: &Vector, model: M, theta: &[f32]) -> Outcome {
    let mdp = v.mdp.mdp().expect("valid mdp");
    let demo = Demonstration::new_checked(&mdp, &v.demo).expect("valid demo");
    let problem = TabularLikelihood::new_checked(mdp, model, v.eta).expect("valid problem");
    let (s, a) = (mdp.num_states(), mdp.num_actions());
    let mut buffers = WorkspaceBuffers::new(s, a);
    let mut ws = buffers.view(s, a);
    let mut grad_theta = vec![0.0; theta.len()];
    let eval = problem
        .evaluate(theta, &mut ws, &demo, Some(&mut grad_theta))
        .expect("evaluate");
    assert!(
        eval.solve.status.is_converged(),
        "{}: solve {:?}",
        v.name,
        eval.solve
    );
    assert!(
        eval.adjoint.is_some_and(|r| r.status.is_converged()),
        "{}: adjoint {:?}",
        v.name,
        eval.adjoint
    );
    Outcome {
        values: ws.values().to_vec(),
        q: ws.q().to_vec(),
        policy: ws.policy().to_vec(),
        loglik: eval.log_likelihood,
        grad_state_action: ws.grad_state_action().to_vec(),
        grad_theta,
    }
}

fn check(v: &Vector, out: &Outcome) {
    let q_scale = v.q_scale();
    let eta = v.eta as f64;
    let a = v.mdp.num_actions();
    assert_close(&v.name, "V", &out.values, &v.expected("V"), 1e-4 * q_scale);
    assert_close(&v.name, "Q", &out.q, &v.expected("Q"), 1e-4 * q_scale);
    let policy: Vec<u8> = v.expected("policy").iter().map(|&p| p as u8).collect();
    assert_eq!(out.policy, policy, "{}: policy", v.name);

    let boltzmann_tol = 1e-4 * (eta * q_scale).max(1.0);
    let pi = BoltzmannPolicy::new_checked(&out.q, a, v.eta).unwrap();
    let mut probs = vec![0.0; out.q.len()];
    pi.write_probs(&mut probs).unwrap();
    assert_close(
        &v.name,
        "boltzmann",
        &probs,
        &v.expected("boltzmann"),
        boltzmann_tol,
    );
    let mut logs = vec![0.0; out.q.len()];
    pi.write_log_probs(&mut logs).unwrap();
    let want_logs = v.expected("log_boltzmann");
    for (i, (&got, &want)) in logs.iter().zip(&want_logs).enumerate() {
        if want > -50.0 {
            assert!(
                (got as f64 - want).abs() <= boltzmann_tol,
                "{}: log_boltzmann[{i}]: {got} vs {want}",
                v.name
            );
        }
    }
    let loglik_tol = boltzmann_tol * v.n();
    assert!(
        (out.loglik as f64 - v.expected_scalar("loglik")).abs() <= loglik_tol,
        "{}: loglik {} vs {}",
        v.name,
        out.loglik,
        v.expected_scalar("loglik")
    );

    let want = v.expected("grad_state_action");
    assert_close(
        &v.name,
        "grad_state_action",
        &out.grad_state_action,
        &want,
        v.gradient_tolerance(&want),
    );
    let grad_state: Vec<f32> = out
        .grad_state_action
        .chunks(a)
        .map(|row| row.iter().sum())
        .collect();
    let want = v.expected("grad_state");
    assert_close(
        &v.name,
        "grad_state",
        &grad_state,
        &want,
        v.gradient_tolerance(&want),
    );
}

#[test]
fn every_gradient_vector_matches_through_the_tabular_model() {
    for name in GRADIENT_VECTORS {
        let v = load_vector(name);
        let (s, a) = (v.mdp.num_states(), v.mdp.num_actions());
        let (kind, reward) = match v.mdp.reward().as_ref().expect("vector has a reward") {
            RewardData::State(r) => (RewardKind::State, r.clone()),
            RewardData::StateAction(r) => (RewardKind::StateAction, r.clone()),
        };
        let out = run(&v, Tabular::new(kind, s, a), &reward);
        check(&v, &out);
        // For a tabular model grad_theta is the reward gradient itself.
        let want = match kind {
            RewardKind::State => v.expected("grad_state"),
            RewardKind::StateAction => v.expected("grad_state_action"),
        };
        assert_close(
            name,
            "grad_theta (tabular)",
            &out.grad_theta,
            &want,
            v.gradient_tolerance(&want),
        );
    }
}

#[test]
fn feature_vectors_match_through_the_linear_model() {
    let mut seen = 0;
    for name in GRADIENT_VECTORS {
        let v = load_vector(name);
        let (Some(features), Some(theta)) = (v.mdp.features(), v.theta.as_ref()) else {
            continue;
        };
        let model =
            Linear::new_checked(&features.values, v.mdp.num_states(), features.num_params).unwrap();
        let out = run(&v, model, theta);
        check(&v, &out);
        let want = v.expected("grad_theta");
        assert_close(
            name,
            "grad_theta",
            &out.grad_theta,
            &want,
            v.gradient_tolerance(&want),
        );
        seen += 1;
    }
    assert_eq!(seen, 2, "the two quadratic vectors carry features");
}

#[test]
fn offtarget_gradient_is_large_and_matched() {
    // Guards against a test that passes only because everything is ~0.
    let v = load_vector("quadratic1d_offtarget");
    let want = v.expected("grad_theta");
    assert!(want.iter().any(|g| g.abs() > 100.0), "{want:?}");
}
