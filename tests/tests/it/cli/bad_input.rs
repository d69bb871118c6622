//! Bad input through the binary: one case per FORMATS.md rule (and malformed JSON, an empty
//! file, NaN-like and huge numbers), each exiting with code 2, a message on stderr that names
//! the file and the field, and nothing on stdout.

use std::path::Path;

use active_irl_tests::table::Input::{Edit, Raw};
use active_irl_tests::table::{Rule, for_each_case, rule};
use active_irl_tests::{assert_input_error, cli, fill_args, temp_dir};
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

/// Rules of the MDP file, each broken in the base MDP.
#[rustfmt::skip]
const MDP_RULES: &[Rule] = &[
    rule("format",              Edit(|v| v["format"] = json!("active-irl/mdp-v2")), "format"),
    rule("gamma",               Edit(|v| v["gamma"] = json!(1.0)), "gamma"),
    rule("gamma_string",        Edit(|v| v["gamma"] = json!("NaN")), "gamma"),
    rule("actions_dup",         Edit(|v| v["actions"] = json!(["L", "L"])), "actions"),
    rule("actions_empty",       Edit(|v| v["actions"] = json!([])), "actions"),
    rule("num_states",          Edit(|v| v["num_states"] = json!(0)), "num_states"),
    rule("num_states_huge",     Edit(|v| v["num_states"] = json!(1e30)), "num_states"),
    rule("transitions_count",   Edit(|v| v["num_states"] = json!(4)), "transitions"),
    rule("transitions_actions", Edit(|v| v["transitions"][1] = json!([[[0, 1.0]]])), "transitions[1]"),
    rule("transitions_empty",   Edit(|v| v["transitions"][2][0] = json!([])), "transitions[2][0]"),
    rule("next_range",          Edit(|v| v["transitions"][0][1] = json!([[3, 1.0]])), "transitions[0][1][0]"),
    rule("next_huge",           Edit(|v| v["transitions"][0][1] = json!([[99999999999u64, 1.0]])), "transitions[0][1][0]"),
    rule("p_negative",          Edit(|v| v["transitions"][1][0] = json!([[0, -0.5], [1, 1.5]])), "transitions[1][0][0]"),
    rule("p_sum",               Edit(|v| v["transitions"][2][1] = json!([[2, 0.7]])), "transitions[2][1]"),
    rule("reward_len",          Edit(|v| v["reward"] = json!([0.0, 1.0])), "reward"),
    rule("reward_row",          Edit(|v| v["reward"] = json!([[0.0, 1.0], [0.0], [1.0, 1.0]])), "reward[1]"),
    rule("reward_inf",          Edit(|v| v["reward"] = json!([0.0, 1e300, 1.0])), "reward[1]"),
    rule("features_ragged",     Edit(|v| v["features"] = json!([[1.0], [1.0, 2.0], [0.0]])), "features[1]"),
    rule("grid",                Edit(|v| v["grid"] = json!({"width": 2, "height": 2})), "grid"),
    rule("state_names",         Edit(|v| v["state_names"] = json!(["a"])), "state_names"),
    rule("unknown_field",       Edit(|v| v["rewards"] = json!([0.0, 0.0, 1.0])), "rewards"),
    rule("malformed",           Raw(b"{\"format\": \"active-irl/mdp-v1\", "), "").says(&["line 1"]),
    rule("empty",               Raw(b""), ""),
];

/// Rules of the demonstration file, each broken in a demonstration of the base MDP.
#[rustfmt::skip]
const DEMO_RULES: &[Rule] = &[
    rule("format",       Raw(br#"{"format": "demo", "pairs": []}"#), "format"),
    rule("state",        Raw(br#"{"format": "active-irl/demo-v1", "pairs": [{"state": 3, "action": 0}]}"#), "pairs[0].state"),
    rule("action_name",  Raw(br#"{"format": "active-irl/demo-v1", "pairs": [{"state": 0, "action": "up"}]}"#), "pairs[0].action"),
    rule("action_index", Raw(br#"{"format": "active-irl/demo-v1", "pairs": [{"state": 0, "action": 7}]}"#), "pairs[0].action"),
    rule("unknown",      Raw(br#"{"format": "active-irl/demo-v1", "pairs": [], "note": 1}"#), "note"),
    rule("csv_header",   Raw(b"x,y\n0,L\n"), "line 1"),
    rule("csv_line",     Raw(b"state,action\n0,L\n1\n"), "line 3"),
];

/// Writes `<case>.mdp.json` and `<case>.demo.json` to `dir`, runs `command` (with `{mdp}` and
/// `{demo}` filled in) and checks exit code 2, an empty stdout and a message naming
/// `<case>.<file>` and the rule's field, and holding what the rule says.
fn assert_rejected(dir: &Path, rule: &Rule, mdp: &[u8], demo: &[u8], command: &[&str], file: &str) {
    let case = rule.name;
    let mdp_path = dir.join(format!("{case}.mdp.json"));
    let demo_path = dir.join(format!("{case}.demo.json"));
    std::fs::write(&mdp_path, mdp).unwrap();
    std::fs::write(&demo_path, demo).unwrap();
    let (mdp_s, demo_s) = (
        mdp_path.display().to_string(),
        demo_path.display().to_string(),
    );
    let args = fill_args(command, &[("{mdp}", &mdp_s), ("{demo}", &demo_s)]);
    let out = cli().args(&args).output().unwrap();
    let file = format!("{case}.{file}");
    let fragments: Vec<&str> = [file.as_str(), rule.field]
        .iter()
        .chain(rule.says)
        .copied()
        .collect();
    assert_input_error(&out, case, &fragments);
}

#[test]
fn every_mdp_rule_exits_2_naming_the_field() {
    let dir = temp_dir("cli-bad-mdp");
    let good_demo = br#"{"format": "active-irl/demo-v1", "pairs": [{"state": 0, "action": "R"}]}"#;
    for_each_case(MDP_RULES, |r| {
        let mdp = r.input.bytes(&base());
        let command = ["solve", "{mdp}", "--json"];
        assert_rejected(&dir, r, &mdp, good_demo, &command, "mdp.json");
    });
}

#[test]
fn every_demo_rule_exits_2_naming_the_field() {
    let dir = temp_dir("cli-bad-demo");
    let mdp = serde_json::to_vec(&base()).unwrap();
    for_each_case(DEMO_RULES, |r| {
        let demo = r.input.bytes(&base());
        let command = ["loglik", "{mdp}", "{demo}", "--eta", "1", "--json"];
        assert_rejected(&dir, r, &mdp, &demo, &command, "demo.json");
    });
}
