//! Every gradient/likelihood vector through the CLI's `--json` output.

use active_irl_tests::{
    GRADIENT_VECTORS, Vector, assert_close, flatten, load_vector, run_json, write_case,
};
use serde_json::Value;

fn as_f32(v: &Value) -> Vec<f32> {
    flatten(v).into_iter().map(|x| x as f32).collect()
}

fn theta_arg(v: &Vector) -> Option<String> {
    v.theta.as_ref().map(|t| {
        t.iter()
            .map(|x| x.to_string())
            .collect::<Vec<_>>()
            .join(",")
    })
}

#[test]
fn solve_json_matches_every_vector() {
    for name in GRADIENT_VECTORS {
        let v = load_vector(name);
        let (mdp, _) = write_case("solve", &v);
        let mut args = vec!["solve", mdp.as_str(), "--json"];
        let theta = theta_arg(&v);
        if let Some(t) = &theta {
            args.extend(["--theta", t]);
        }
        let out = run_json(&args);
        let tol = 1e-4 * v.q_scale();
        assert_close(
            name,
            "values",
            &as_f32(&out["values"]),
            &v.expected("V"),
            tol,
        );
        assert_close(name, "q", &as_f32(&out["q"]), &v.expected("Q"), tol);
        let policy: Vec<f64> = flatten(&out["policy"]);
        assert_eq!(policy, v.expected("policy"), "{name}: policy");
        assert!(
            out["iterations"].as_u64().is_some_and(|n| n > 0),
            "{name}: iterations"
        );
        assert!(
            matches!(
                out["status"].as_str(),
                Some("converged" | "precision_floor")
            ),
            "{name}: status"
        );
        assert_eq!(
            out["q"].as_array().map(Vec::len),
            Some(v.mdp.num_states()),
            "{name}: q is S rows"
        );
    }
}

#[test]
fn loglik_json_matches_every_vector() {
    for name in GRADIENT_VECTORS {
        let v = load_vector(name);
        let (mdp, demo) = write_case("loglik", &v);
        let eta = v.eta.to_string();
        let mut args = vec![
            "loglik",
            mdp.as_str(),
            demo.as_str(),
            "--eta",
            eta.as_str(),
            "--json",
        ];
        let theta = theta_arg(&v);
        if let Some(t) = &theta {
            args.extend(["--theta", t]);
        }
        let out = run_json(&args);
        let tol = 1e-4 * (v.eta as f64 * v.q_scale()).max(1.0) * v.n();
        let loglik = out["loglik"].as_f64().expect("loglik");
        assert!(
            (loglik - v.expected_scalar("loglik")).abs() <= tol,
            "{name}: loglik {loglik}"
        );
        for key in ["grad_state", "grad_state_action"] {
            let want = v.expected(key);
            assert_close(
                name,
                key,
                &as_f32(&out[key]),
                &want,
                v.gradient_tolerance(&want),
            );
        }
        if theta.is_some() {
            let want = v.expected("grad_theta");
            assert_close(
                name,
                "grad_theta",
                &as_f32(&out["grad_theta"]),
                &want,
                v.gradient_tolerance(&want),
            );
        } else {
            assert!(
                out.get("grad_theta").is_none(),
                "{name}: grad_theta only with features"
            );
        }
    }
}
