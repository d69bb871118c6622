//! Bad input through the binary: one case per FORMATS.md rule (and malformed JSON, an empty
//! file, NaN-like and huge numbers), each exiting with code 2, a message on stderr that names
//! the file and the field, and nothing on stdout.

use std::path::Path;

use active_irl_tests::{cli, temp_dir};
use serde_json::{Value, json};

fn base() -> Value {
    json!({
        "format": "active-irl/mdp-v1",
        "gamma": 0.9,
        "actions": ["L", "R"],
        "num_states": 3,
        "transitions": [
            [[[0, 1.0]], [[1, 1.0]]],
            [[[0, 1.0]], [[2, 1.0]]],
            [[[1, 1.0]], [[2, 1.0]]]
        ],
        "reward": [0.0, 0.0, 1.0]
    })
}

fn with(edit: impl FnOnce(&mut Value)) -> Vec<u8> {
    let mut v = base();
    edit(&mut v);
    serde_json::to_vec(&v).unwrap()
}

/// Runs `args` (with `{mdp}` and `{demo}` replaced) and checks exit code 2, an empty stdout and
/// a message naming `file` and `field`.
fn assert_rejected(
    dir: &Path,
    case: &str,
    mdp: &[u8],
    demo: &[u8],
    command: &[&str],
    file: &str,
    field: &str,
) {
    let mdp_path = dir.join(format!("{case}.mdp.json"));
    let demo_path = dir.join(format!("{case}.demo.json"));
    std::fs::write(&mdp_path, mdp).unwrap();
    std::fs::write(&demo_path, demo).unwrap();
    let (mdp_s, demo_s) = (
        mdp_path.display().to_string(),
        demo_path.display().to_string(),
    );
    let args: Vec<&str> = command
        .iter()
        .map(|a| match *a {
            "{mdp}" => mdp_s.as_str(),
            "{demo}" => demo_s.as_str(),
            other => other,
        })
        .collect();
    let out = cli().args(&args).output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(
        out.status.code(),
        Some(2),
        "{case}: exit code; stderr: {stderr}"
    );
    assert!(out.stdout.is_empty(), "{case}: partial result on stdout");
    assert!(
        stderr.contains(&format!("{case}.{file}")),
        "{case}: file not named: {stderr}"
    );
    assert!(
        stderr.contains(field),
        "{case}: field {field:?} not named: {stderr}"
    );
    assert!(!stderr.contains("panicked"), "{case}: {stderr}");
}

#[test]
fn every_mdp_rule_exits_2_naming_the_field() {
    let dir = temp_dir("cli-bad-mdp");
    let good_demo = br#"{"format": "active-irl/demo-v1", "pairs": [{"state": 0, "action": "R"}]}"#;
    let cases: Vec<(&str, Vec<u8>, &str)> = vec![
        (
            "format",
            with(|v| v["format"] = json!("active-irl/mdp-v2")),
            "format",
        ),
        ("gamma", with(|v| v["gamma"] = json!(1.0)), "gamma"),
        ("gamma_string", with(|v| v["gamma"] = json!("NaN")), "gamma"),
        (
            "actions_dup",
            with(|v| v["actions"] = json!(["L", "L"])),
            "actions",
        ),
        (
            "actions_empty",
            with(|v| v["actions"] = json!([])),
            "actions",
        ),
        (
            "num_states",
            with(|v| v["num_states"] = json!(0)),
            "num_states",
        ),
        (
            "num_states_huge",
            with(|v| v["num_states"] = json!(1e30)),
            "num_states",
        ),
        (
            "transitions_count",
            with(|v| v["num_states"] = json!(4)),
            "transitions",
        ),
        (
            "transitions_actions",
            with(|v| v["transitions"][1] = json!([[[0, 1.0]]])),
            "transitions[1]",
        ),
        (
            "transitions_empty",
            with(|v| v["transitions"][2][0] = json!([])),
            "transitions[2][0]",
        ),
        (
            "next_range",
            with(|v| v["transitions"][0][1] = json!([[3, 1.0]])),
            "transitions[0][1][0]",
        ),
        (
            "next_huge",
            with(|v| v["transitions"][0][1] = json!([[99999999999u64, 1.0]])),
            "transitions[0][1][0]",
        ),
        (
            "p_negative",
            with(|v| v["transitions"][1][0] = json!([[0, -0.5], [1, 1.5]])),
            "transitions[1][0][0]",
        ),
        (
            "p_sum",
            with(|v| v["transitions"][2][1] = json!([[2, 0.7]])),
            "transitions[2][1]",
        ),
        (
            "reward_len",
            with(|v| v["reward"] = json!([0.0, 1.0])),
            "reward",
        ),
        (
            "reward_row",
            with(|v| v["reward"] = json!([[0.0, 1.0], [0.0], [1.0, 1.0]])),
            "reward[1]",
        ),
        (
            "reward_inf",
            with(|v| v["reward"] = json!([0.0, 1e300, 1.0])),
            "reward[1]",
        ),
        (
            "features_ragged",
            with(|v| v["features"] = json!([[1.0], [1.0, 2.0], [0.0]])),
            "features[1]",
        ),
        (
            "grid",
            with(|v| v["grid"] = json!({"width": 2, "height": 2})),
            "grid",
        ),
        (
            "state_names",
            with(|v| v["state_names"] = json!(["a"])),
            "state_names",
        ),
        (
            "unknown_field",
            with(|v| v["rewards"] = json!([0.0, 0.0, 1.0])),
            "rewards",
        ),
        (
            "malformed",
            b"{\"format\": \"active-irl/mdp-v1\", ".to_vec(),
            "line 1",
        ),
        ("empty", Vec::new(), "mdp.json"),
    ];
    for (case, mdp, field) in &cases {
        assert_rejected(
            &dir,
            case,
            mdp,
            good_demo,
            &["solve", "{mdp}", "--json"],
            "mdp.json",
            field,
        );
    }
}

#[test]
fn every_demo_rule_exits_2_naming_the_field() {
    let dir = temp_dir("cli-bad-demo");
    let mdp = with(|_| {});
    let cases: Vec<(&str, &[u8], &str)> = vec![
        ("format", br#"{"format": "demo", "pairs": []}"#, "format"),
        (
            "state",
            br#"{"format": "active-irl/demo-v1", "pairs": [{"state": 3, "action": 0}]}"#,
            "pairs[0].state",
        ),
        (
            "action_name",
            br#"{"format": "active-irl/demo-v1", "pairs": [{"state": 0, "action": "up"}]}"#,
            "pairs[0].action",
        ),
        (
            "action_index",
            br#"{"format": "active-irl/demo-v1", "pairs": [{"state": 0, "action": 7}]}"#,
            "pairs[0].action",
        ),
        (
            "unknown",
            br#"{"format": "active-irl/demo-v1", "pairs": [], "note": 1}"#,
            "note",
        ),
        ("csv_header", b"x,y\n0,L\n", "line 1"),
        ("csv_line", b"state,action\n0,L\n1\n", "line 3"),
    ];
    for (case, demo, field) in &cases {
        assert_rejected(
            &dir,
            case,
            &mdp,
            demo,
            &["loglik", "{mdp}", "{demo}", "--eta", "1", "--json"],
            "demo.json",
            field,
        );
    }
}
