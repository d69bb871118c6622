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

/// The padded layout (what `MdpFile::mdp` hands out when every state-action has at most four
/// next states) solves bit for bit as the CSR layout: `solve --json` and `loglik --json`
/// of every vector, through the library on both layouts and through the binary.
#[test]
fn padded_and_csr_layouts_give_the_same_bits() {
    use active_irl::commands::{loglik, solve};
    let mut padded = 0;
    for name in GRADIENT_VECTORS {
        let v = load_vector(name);
        let (mdp, demo) = write_case("layouts", &v);
        let csr = v.mdp.clone().without_padding();
        assert!(!csr.mdp().unwrap().transitions().is_padded());
        if v.mdp.mdp().unwrap().transitions().is_padded() {
            padded += 1;
        }
        let theta = v.theta.clone();
        let solve_args = solve::Args {
            mdp: mdp.clone().into(),
            theta: theta.clone(),
            tolerance: 1e-5,
            threads: None,
            json: true,
            time: None,
            input: Default::default(),
        };
        let a = solve::run_on(&v.mdp, &solve_args).unwrap();
        let b = solve::run_on(&csr, &solve_args).unwrap();
        assert_eq!(a, b, "{name}: solve");
        let mut cli = vec!["solve".to_string(), mdp.clone(), "--json".into()];
        let theta_text = theta_arg(&v);
        if let Some(t) = &theta_text {
            cli.extend(["--theta".into(), t.clone()]);
        }
        let out = active_irl_tests::run_ok(&cli);
        assert_eq!(
            String::from_utf8_lossy(&out.stdout),
            b,
            "{name}: solve --json"
        );
        if v.demo.is_empty() {
            continue;
        }
        let loglik_args = loglik::Args {
            mdp: mdp.clone().into(),
            demo: demo.clone().into(),
            eta: v.eta,
            theta,
            tolerance: 1e-5,
            json: true,
            input: Default::default(),
            threads: Default::default(),
        };
        let a = loglik::run_on(&v.mdp, &v.demo, &loglik_args).unwrap();
        let b = loglik::run_on(&csr, &v.demo, &loglik_args).unwrap();
        assert_eq!(a, b, "{name}: loglik");
    }
    assert!(
        padded >= 4,
        "the grid vectors use the padded layout: {padded}"
    );
}

#[test]
fn solve_time_reports_a_median_and_the_same_solution() {
    let name = GRADIENT_VECTORS[0];
    let v = load_vector(name);
    let (mdp, _) = write_case("solve-time", &v);
    let mut plain = vec!["solve", mdp.as_str(), "--json"];
    let theta = theta_arg(&v);
    if let Some(t) = &theta {
        plain.extend(["--theta", t]);
    }
    let untimed = run_json(&plain);
    assert!(
        untimed.get("solve_seconds").is_none(),
        "no time unless asked"
    );
    let mut timed = plain.clone();
    timed.extend(["--time", "3"]);
    let out = run_json(&timed);
    let seconds = out["solve_seconds"].as_f64().expect("solve_seconds");
    assert!(seconds > 0.0 && seconds < 60.0, "{seconds}");
    for key in ["values", "q", "policy", "iterations", "status"] {
        assert_eq!(out[key], untimed[key], "{key}: timing changes nothing");
    }
    let mut zero = plain.clone();
    zero.extend(["--time", "0"]);
    let refused = active_irl_tests::run_cli(&zero);
    assert_eq!(refused.status.code(), Some(2), "--time 0 is bad input");
}
