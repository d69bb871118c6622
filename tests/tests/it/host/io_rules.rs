//! The rules of FORMATS.md for the MDP and demonstration files, one table row per rule
//! (the base MDP broken one way, or bytes, and the field the error must name), plus the
//! accepted edge cases, the test vectors, round trips and a no-panic fuzz loop over the
//! readers.

use std::path::{Path, PathBuf};

use active_irl::io::{
    self, Features, Grid, InputError, JournalEntry, MdpFile, MdpParts, RewardData, demo_csv_line,
    demo_to_json_value, parse_demo, parse_journal, parse_mdp,
};
use active_irl_core::Pair;
use active_irl_tests::table::Input::{Edit, Raw, Text};
use active_irl_tests::table::{Rule, for_each_case, rule};
use active_irl_tests::vectors_dir;
use serde_json::{Value, json};

const MDP_FILE: &str = "bad.mdp.json";
const DEMO_FILE: &str = "bad.demo";

/// A valid 4-state, 2-action MDP with every optional field.
fn base() -> Value {
    json!({
        "format": "active-irl/mdp-v1",
        "gamma": 0.9,
        "actions": ["L", "R"],
        "num_states": 4,
        "transitions": [
            [[[0, 1.0]], [[1, 0.9], [0, 0.1]]],
            [[[0, 1.0]], [[2, 1.0]]],
            [[[1, 1.0]], [[3, 1.0]]],
            [[[2, 0.5], [3, 0.5]], [[3, 1.0]]]
        ],
        "reward": [0.0, 0.0, 0.0, 1.0],
        "features": [[1.0, 0.0], [0.0, 1.0], [0.5, 0.5], [0.0, 0.0]],
        "grid": {"width": 2, "height": 2},
        "state_names": ["a", "b", "c", "d"]
    })
}

fn parse(v: &Value) -> Result<MdpFile, InputError> {
    parse_mdp(MDP_FILE, &serde_json::to_vec(v).unwrap())
}

fn with(key: &str, value: Value) -> Value {
    let mut v = base();
    v[key] = value;
    v
}

fn base_mdp() -> MdpFile {
    parse(&base()).expect("the base MDP is valid")
}

fn transitions_with(x: usize, a: usize, list: Value) -> Value {
    let mut v = base();
    v["transitions"][x][a] = list;
    v
}

/// Removes `key` from the object `v`.
fn remove(v: &mut Value, key: &str) {
    v.as_object_mut().expect("an object").remove(key);
}

/// Removes the last entry of the list `v`.
fn pop(v: &mut Value) {
    v.as_array_mut().expect("a list").pop();
}

/// Appends `entry` to the list `v`.
fn push(v: &mut Value, entry: Value) {
    v.as_array_mut().expect("a list").push(entry);
}

/// `n` distinct action names.
fn action_names(n: usize) -> Value {
    json!((0..n).map(|i| format!("a{i}")).collect::<Vec<_>>())
}

/// Checks that `e` is about `file` and `field` (`""`: the file as a whole), that its message
/// says every one of `says`, and that its display names the file and the field.
fn check_error(e: &InputError, file: &str, field: &str, says: &[&str]) {
    assert_eq!(e.field, field, "wrong field in: {e}");
    assert_eq!(e.file, file, "wrong file in: {e}");
    let shown = e.to_string();
    assert!(
        shown.starts_with(&format!("{file}: ")),
        "file not named: {shown}"
    );
    if !field.is_empty() {
        assert!(
            shown.contains(&format!(": {field}: ")),
            "field not named: {shown}"
        );
    }
    for fragment in says {
        assert!(e.message.contains(fragment), "{fragment:?} not said: {e}");
    }
}

/// Every rule of the MDP file, broken in the base MDP, and the field the error names.
#[rustfmt::skip]
const MDP_RULES: &[Rule] = &[
    // format
    rule("format_v2",             Edit(|v| v["format"] = json!("active-irl/mdp-v2")), "format"),
    rule("format_of_a_demo",      Edit(|v| v["format"] = json!("active-irl/demo-v1")), "format"),
    rule("format_number",         Edit(|v| v["format"] = json!(1)), "format"),
    rule("format_missing",        Edit(|v| remove(v, "format")), "format"),
    // gamma: in [0, 1) as an f32, a number
    rule("gamma_1",               Edit(|v| v["gamma"] = json!(1.0)), "gamma"),
    rule("gamma_1_integer",       Edit(|v| v["gamma"] = json!(1)), "gamma"),
    rule("gamma_negative",        Edit(|v| v["gamma"] = json!(-0.01)), "gamma"),
    // 1 - 1e-12 is below 1 in f64 but is 1 as an f32, which the core rejects.
    rule("gamma_1_as_f32",        Edit(|v| v["gamma"] = json!(1.0 - 1e-12)), "gamma"),
    rule("gamma_string",          Edit(|v| v["gamma"] = json!("NaN")), "gamma"),
    rule("gamma_null",            Edit(|v| v["gamma"] = json!(null)), "gamma"),
    rule("gamma_list",            Edit(|v| v["gamma"] = json!([0.5])), "gamma"),
    // JSON cannot hold NaN or infinity; serde_json rejects an overflowing literal as a syntax
    // error (with its position), so no field is named, only the file.
    rule("gamma_1e999",           Text(|t| t.replacen("\"gamma\":0.9", "\"gamma\":1e999", 1)), "").says(&["line 1"]),
    // actions: 1 to 255 distinct names
    rule("actions_repeated",      Edit(|v| v["actions"] = json!(["L", "R", "L"])), "actions[2]").says(&["actions[0]"]),
    rule("actions_none",          Edit(|v| v["actions"] = json!([])), "actions"),
    rule("actions_256",           Edit(|v| v["actions"] = action_names(256)), "actions"),
    rule("actions_string",        Edit(|v| v["actions"] = json!("LR")), "actions"),
    rule("actions_number",        Edit(|v| v["actions"] = json!(["L", 7])), "actions[1]"),
    // num_states: 1 to 4294967295 (32-bit state indices), an integer, checked against the
    // data
    rule("num_states_0",          Edit(|v| v["num_states"] = json!(0)), "num_states"),
    rule("num_states_2_32",       Edit(|v| v["num_states"] = json!(4_294_967_296u64)), "num_states"),
    rule("num_states_65536",      Edit(|v| v["num_states"] = json!(65536)), "transitions"),
    rule("num_states_negative",   Edit(|v| v["num_states"] = json!(-1)), "num_states"),
    rule("num_states_float",      Edit(|v| v["num_states"] = json!(4.0)), "num_states"),
    rule("num_states_1e30",       Edit(|v| v["num_states"] = json!(1e30)), "num_states"),
    rule("num_states_string",     Edit(|v| v["num_states"] = json!("4")), "num_states"),
    // A huge count must neither allocate nor pass: only the data present is trusted.
    rule("num_states_beyond_u64", Text(|t| t.replacen("\"num_states\":4", "\"num_states\":99999999999999999999999999", 1)), "num_states"),
    rule("num_states_65535",      Edit(|v| v["num_states"] = json!(65535)), "transitions"),
    // transitions: one list per state, of one list per action
    rule("transitions_3_of_4",    Edit(|v| pop(&mut v["transitions"])), "transitions").says(&["3", "4"]),
    rule("transitions_object",    Edit(|v| v["transitions"] = json!({})), "transitions"),
    rule("transitions_missing",   Edit(|v| remove(v, "transitions")), "transitions"),
    rule("action_lists_1_of_2",   Edit(|v| pop(&mut v["transitions"][2])), "transitions[2]"),
    rule("action_lists_3_of_2",   Edit(|v| push(&mut v["transitions"][1], json!([[0, 1.0]]))), "transitions[1]"),
    rule("action_lists_number",   Edit(|v| v["transitions"][3] = json!(5)), "transitions[3]"),
    rule("list_empty",            Edit(|v| v["transitions"][3][1] = json!([])), "transitions[3][1]"),
    rule("list_null",             Edit(|v| v["transitions"][3][1] = json!(null)), "transitions[3][1]"),
    // [next, probability] pairs
    rule("pair_of_one",           Edit(|v| v["transitions"][1][0] = json!([[0]])), "transitions[1][0][0]"),
    rule("pair_of_three",         Edit(|v| v["transitions"][1][0] = json!([[0, 1.0], [1, 0.0, 0]])), "transitions[1][0][1]"),
    rule("pair_flat",             Edit(|v| v["transitions"][1][0] = json!([0, 1.0])), "transitions[1][0][0]"),
    rule("next_4",                Edit(|v| v["transitions"][3][1] = json!([[3, 0.5], [4, 0.5]])), "transitions[3][1][1]").says(&["num_states = 4"]),
    rule("next_negative",         Edit(|v| v["transitions"][0][0] = json!([[-1, 1.0]])), "transitions[0][0][0]"),
    rule("next_float",            Edit(|v| v["transitions"][0][0] = json!([[1.5, 1.0]])), "transitions[0][0][0]"),
    rule("next_string",           Edit(|v| v["transitions"][0][0] = json!([["1", 1.0]])), "transitions[0][0][0]"),
    rule("next_huge",             Edit(|v| v["transitions"][0][0] = json!([[99999999999u64, 1.0]])), "transitions[0][0][0]"),
    rule("p_negative_second",     Edit(|v| v["transitions"][2][0] = json!([[1, 1.1], [0, -0.1]])), "transitions[2][0][0]"),
    rule("p_negative_middle",     Edit(|v| v["transitions"][2][0] = json!([[1, 0.5], [0, -0.1], [2, 0.6]])), "transitions[2][0][1]"),
    rule("p_above_one",           Edit(|v| v["transitions"][2][1] = json!([[3, 1.5]])), "transitions[2][1][0]").says(&["1.5"]),
    rule("p_string",              Edit(|v| v["transitions"][2][1] = json!([[3, "1"]])), "transitions[2][1][0]"),
    rule("p_sum_0_7",             Edit(|v| v["transitions"][3][0] = json!([[2, 0.5], [3, 0.2]])), "transitions[3][0]").says(&["sum to 0.7", "expected 1"]),
    // Beyond the 1e-6 tolerance, on either side.
    rule("p_sum_below_tolerance", Edit(|v| v["transitions"][3][0] = json!([[2, 0.5], [3, 0.499998]])), "transitions[3][0]"),
    rule("p_sum_above_tolerance", Edit(|v| v["transitions"][3][0] = json!([[2, 0.5], [3, 0.500002]])), "transitions[3][0]"),
    // reward: S numbers or S rows of A, finite as f32
    rule("reward_3_of_4",         Edit(|v| v["reward"] = json!([0.0, 0.0, 1.0])), "reward"),
    rule("reward_empty",          Edit(|v| v["reward"] = json!([])), "reward"),
    rule("reward_number",         Edit(|v| v["reward"] = json!(1.0)), "reward"),
    rule("reward_row_short",      Edit(|v| v["reward"] = json!([[0, 1], [0, 1], [0], [0, 1]])), "reward[2]"),
    rule("reward_row_number",     Edit(|v| v["reward"] = json!([[0, 1], [0, 1], [0, 1], 3])), "reward[3]"),
    rule("reward_mixed",          Edit(|v| v["reward"] = json!([0, [0, 1], 0, 0])), "reward[1]"),
    rule("reward_1e300",          Edit(|v| v["reward"] = json!([0.0, 1e300, 0.0, 0.0])), "reward[1]").says(&["finite"]),
    rule("reward_row_1e39",       Edit(|v| v["reward"] = json!([[0, 1], [0, 1], [0, -1e39], [0, 1]])), "reward[2][1]"),
    rule("reward_string",         Edit(|v| v["reward"] = json!([0.0, "1", 0.0, 0.0])), "reward[1]"),
    // features: S rows of the same positive length, finite as f32
    rule("features_ragged",       Edit(|v| v["features"] = json!([[1, 0], [0, 1], [0.5], [0, 0]])), "features[2]"),
    rule("features_3_rows",       Edit(|v| v["features"] = json!([[1, 0], [0, 1], [0, 0]])), "features"),
    rule("features_1e300",        Edit(|v| v["features"] = json!([[1, 0], [0, 1], [0, 1e300], [0, 0]])), "features[2][1]"),
    rule("features_number_row",   Edit(|v| v["features"] = json!([[1, 0], [0, 1], 0, [0, 0]])), "features[2]"),
    rule("features_empty_rows",   Edit(|v| v["features"] = json!([[], [], [], []])), "features[0]"),
    rule("features_one_empty",    Edit(|v| v["features"] = json!([[1], [], [1], [1]])), "features[1]"),
    // grid: width x height = num_states, nothing else
    rule("grid_3x2",              Edit(|v| v["grid"] = json!({"width": 3, "height": 2})), "grid").says(&["num_states = 4"]),
    rule("grid_overflowing",      Edit(|v| v["grid"] = json!({"width": 4294967296u64, "height": 4294967296u64})), "grid"),
    rule("grid_width_0",          Edit(|v| v["grid"] = json!({"width": 0, "height": 4})), "grid.width"),
    rule("grid_no_height",        Edit(|v| v["grid"] = json!({"width": 4})), "grid.height"),
    rule("grid_unknown_field",    Edit(|v| v["grid"] = json!({"width": 2, "height": 2, "wrap": true})), "grid.wrap"),
    rule("grid_list",             Edit(|v| v["grid"] = json!([2, 2])), "grid"),
    // state_names: S strings
    rule("state_names_3_of_4",    Edit(|v| v["state_names"] = json!(["a", "b", "c"])), "state_names"),
    rule("state_names_number",    Edit(|v| v["state_names"] = json!(["a", "b", "c", 4])), "state_names[3]"),
    // unknown and missing fields
    rule("unknown_field",         Edit(|v| v["rewards"] = json!([0, 0, 0, 1])), "rewards").says(&["unknown"]),
    rule("misspelt_field",        Edit(|v| { remove(v, "gamma"); v["gama"] = json!(0.9) }), "gama").says(&["gamma"]),
    rule("actions_missing",       Edit(|v| remove(v, "actions")), "actions").says(&["missing"]),
    rule("only_format",           Edit(|v| *v = json!({"format": "active-irl/mdp-v1"})), "gamma").says(&["actions", "num_states", "transitions"]),
    // malformed files: about the file as a whole
    rule("empty",                 Raw(b""), ""),
    rule("blank",                 Raw(b"   "), ""),
    rule("unclosed",              Raw(b"{"), ""),
    rule("trailing_comma",        Raw(b"{\"format\": \"active-irl/mdp-v1\",}"), ""),
    rule("a_list",                Raw(b"[]"), ""),
    rule("a_number",              Raw(b"42"), ""),
    rule("a_string",              Raw(b"\"active-irl/mdp-v1\""), ""),
    rule("null",                  Raw(b"null"), ""),
    rule("trailing_text",         Raw(b"{\"format\": \"active-irl/mdp-v1\"} trailing"), ""),
    rule("deeply_nested",         Text(|_| "[".repeat(100_000)), ""),
    rule("syntax_error_line_3",   Raw(b"{\n\"format\": \"active-irl/mdp-v1\",\n\"gamma\": 0.9 x}"), "").says(&["line 3"]),
];

#[test]
fn every_mdp_rule_is_rejected_naming_the_field() {
    for_each_case(MDP_RULES, |r| {
        let e = parse_mdp(MDP_FILE, &r.input.bytes(&base())).expect_err("must be rejected");
        check_error(&e, MDP_FILE, r.field, r.says);
    });
}

/// Every rule of the demonstration files (JSON and CSV) over the base MDP.
#[rustfmt::skip]
const DEMO_RULES: &[Rule] = &[
    // JSON: the format, known fields
    rule("format_of_an_mdp",     Raw(br#"{"format": "active-irl/mdp-v1", "pairs": []}"#), "format"),
    rule("format_missing",       Raw(br#"{"pairs": []}"#), "format"),
    rule("unknown_field",        Raw(br#"{"format": "active-irl/demo-v1", "pairs": [], "eta": 1}"#), "eta"),
    rule("pairs_missing",        Raw(br#"{"format": "active-irl/demo-v1"}"#), "pairs"),
    rule("pairs_object",         Raw(br#"{"format": "active-irl/demo-v1", "pairs": {}}"#), "pairs"),
    rule("unclosed",             Raw(br#"{"format": "#), ""),
    // actions: a name of the MDP or an index below A
    rule("action_unknown_name",  Raw(br#"{"format": "active-irl/demo-v1", "pairs": [{"state": 0, "action": "L"}, {"state": 1, "action": "Up"}]}"#), "pairs[1].action").says(&["\"Up\""]),
    rule("action_null",          Raw(br#"{"format": "active-irl/demo-v1", "pairs": [{"state": 0, "action": null}]}"#), "pairs[0].action"),
    rule("csv_action_unknown",   Raw(b"state,action\n0,L\n1,Up\n"), "line 3"),
    rule("action_index_2",       Raw(br#"{"format": "active-irl/demo-v1", "pairs": [{"state": 0, "action": 2}]}"#), "pairs[0].action"),
    rule("action_index_negative", Raw(br#"{"format": "active-irl/demo-v1", "pairs": [{"state": 0, "action": -1}]}"#), "pairs[0].action"),
    rule("csv_action_index_2",   Raw(b"state,action\n0,2\n"), "line 2"),
    // states: an index below S
    rule("state_4",              Raw(br#"{"format": "active-irl/demo-v1", "pairs": [{"state": 0, "action": 0}, {"state": 0, "action": 0}, {"state": 4, "action": 0}]}"#), "pairs[2].state"),
    rule("state_huge",           Raw(br#"{"format": "active-irl/demo-v1", "pairs": [{"state": 99999999999, "action": 0}]}"#), "pairs[0].state"),
    rule("state_unknown_name",   Raw(br#"{"format": "active-irl/demo-v1", "pairs": [{"state": "one", "action": 0}]}"#), "pairs[0].state"),
    rule("state_bool",           Raw(br#"{"format": "active-irl/demo-v1", "pairs": [{"state": true, "action": 0}]}"#), "pairs[0].state"),
    rule("state_missing",        Raw(br#"{"format": "active-irl/demo-v1", "pairs": [{"action": 0}]}"#), "pairs[0].state"),
    rule("pair_unknown_field",   Raw(br#"{"format": "active-irl/demo-v1", "pairs": [{"state": 0, "action": 0, "t": 1}]}"#), "pairs[0].t"),
    rule("csv_state_4",          Raw(b"state,action\n4,L\n"), "line 2"),
    // CSV: the header `state,action`, then `state,action` lines
    rule("csv_no_header",        Raw(b"0,L\n1,R\n"), "line 1"),
    rule("csv_semicolon",        Raw(b"state;action\n0,L\n"), "line 1"),
    rule("csv_capitalised",      Raw(b"State,Action\n0,L\n"), "line 1"),
    rule("csv_third_column",     Raw(b"state,action,time\n0,L\n"), "line 1"),
    rule("empty",                Raw(b""), ""),
    rule("csv_one_field",        Raw(b"state,action\n0,L\n1\n"), "line 3"),
    rule("csv_three_fields",     Raw(b"state,action\n0,L\n1,R,2\n"), "line 3"),
    rule("csv_state_not_number", Raw(b"state,action\n0,L\nx,R\n"), "line 3"),
    rule("csv_state_negative",   Raw(b"state,action\n0,L\n-1,R\n"), "line 3"),
    rule("csv_blank_line",       Raw(b"state,action\n0,L\n\n1,R\n"), "line 3"),
    rule("csv_not_utf8",         Raw(b"state,action\n0,L\n1,\xFF\n"), "line 3"),
];

#[test]
fn every_demo_rule_is_rejected_naming_the_field() {
    let m = base_mdp();
    for_each_case(DEMO_RULES, |r| {
        let e = parse_demo(DEMO_FILE, &r.input.bytes(&base()), &m).expect_err("must be rejected");
        check_error(&e, DEMO_FILE, r.field, r.says);
    });
}

// ---- accepted edge cases -----------------------------------------------------------------

/// A file whose rows list their next states in ascending order, with at most four a state
/// in all, is handed to the solvers with each state's rows listing the same next states
/// (zero where an action does not reach one), and value iteration on it gives the bits of
/// the file's CSR rows; a row out of order (the base MDP's `[[1, 0.9], [0, 0.1]]`) keeps
/// the rows as they are.
#[test]
fn rows_in_ascending_order_share_their_next_states_with_the_csr_bits() {
    use active_irl_core::solve::{SolveOptions, value_iteration};
    use active_irl_core::{Mdp, Reward, RewardKind, Transitions};
    assert!(!base_mdp().transitions().unwrap().shares_next_states());
    let m = parse(&transitions_with(0, 1, json!([[0, 0.1], [1, 0.9]]))).unwrap();
    let t = m.transitions().unwrap();
    assert!(t.is_padded() && t.shares_next_states());
    assert_eq!(
        t.run(0, 0).unwrap(),
        (&[0, 1, 0, 0][..], &[1.0, 0.0, 0.0, 0.0][..])
    );
    assert_eq!(
        t.run(0, 1).unwrap(),
        (&[0, 1, 0, 0][..], &[0.1, 0.9, 0.0, 0.0][..])
    );
    assert_eq!(
        t.run(3, 1).unwrap(),
        (&[2, 3, 3, 3][..], &[0.0, 1.0, 0.0, 0.0][..])
    );
    // The file's CSR arrays (32-bit next states) in the wide CSR layout.
    let (run_end, next, prob) = m.csr();
    let csr = Transitions::wide_checked(4, 2, run_end, next, prob).unwrap();
    let reward = [0.3f32, -0.7, 0.1, 1.0];
    let mut v = [[0.0f32; 4]; 2];
    let mut q = [[0.0f32; 8]; 2];
    for (t, (v, q)) in [t, csr].into_iter().zip(v.iter_mut().zip(&mut q)) {
        let mdp = Mdp::new_checked(t, 0.9).unwrap();
        let r = Reward::new_checked(&mdp, RewardKind::State, &reward).unwrap();
        value_iteration(&mdp, r, v, q, SolveOptions::DEFAULT).unwrap();
    }
    assert_eq!(v[0].map(f32::to_bits), v[1].map(f32::to_bits));
    assert_eq!(q[0].map(f32::to_bits), q[1].map(f32::to_bits));
}

/// What `gen gridworld` writes (its rows list their next states in ascending order) reads back
/// with rows that share their next states, at every slip: the CLI's solves take the shared
/// sweep on the grid worlds it generates.
#[test]
fn generated_grid_worlds_read_back_with_shared_next_states() {
    for slip in ["0", "0.1", "0.3"] {
        let out = active_irl_tests::run_ok(&[
            "gen",
            "gridworld",
            "--width",
            "7",
            "--height",
            "4",
            "--slip",
            slip,
        ]);
        let m = parse_mdp("gen.mdp.json", &out.stdout).unwrap();
        let t = m.transitions().unwrap();
        assert!(t.is_padded() && t.shares_next_states(), "slip {slip}");
    }
}

#[test]
fn base_mdp_is_valid_and_core_accepts_it() {
    let m = base_mdp();
    assert_eq!(m.num_states(), 4);
    assert_eq!(m.num_actions(), 2);
    assert_eq!(m.csr().0, vec![1, 3, 4, 5, 6, 7, 9, 10]);
    assert_eq!(m.csr().1, vec![0, 1, 0, 0, 2, 1, 3, 2, 3, 3]);
    let mdp = m.mdp().expect("core accepts it");
    assert_eq!(mdp.num_states(), 4);
    assert_eq!(
        m.reward(),
        Some(&RewardData::State(vec![0.0, 0.0, 0.0, 1.0]))
    );
    assert_eq!(m.features().as_ref().map(|f| f.num_params), Some(2));
    assert_eq!(
        m.grid(),
        Some(io::Grid {
            width: 2,
            height: 2
        })
    );
    assert_eq!(m.state_name(3), "d");
    assert_eq!(m.action_index("R"), Some(1));
    assert_eq!(m.action_index("0"), Some(0));
    assert_eq!(m.action_index("2"), None);
}

#[test]
fn optional_fields_may_be_left_out() {
    let mut v = base();
    for k in ["reward", "features", "grid", "state_names"] {
        v.as_object_mut().unwrap().remove(k);
    }
    let m = parse(&v).unwrap();
    assert!(m.reward().is_none() && m.features().is_none());
    assert!(m.grid().is_none() && m.state_names().is_none());
    assert_eq!(m.state_name(2), "2");
}

#[test]
fn gamma_zero_is_accepted() {
    assert!(parse(&with("gamma", json!(0))).is_ok());
}

#[test]
fn two_hundred_fifty_five_actions_are_accepted() {
    let names: Vec<String> = (0..255).map(|i| format!("a{i}")).collect();
    let lists: Vec<Value> = (0..255).map(|_| json!([[0, 1.0]])).collect();
    let v = json!({
        "format": "active-irl/mdp-v1", "gamma": 0.5, "actions": names, "num_states": 1,
        "transitions": [lists]
    });
    let m = parse(&v).unwrap();
    assert_eq!(m.num_actions(), 255);
    assert_eq!(m.action_index("a254"), Some(254));
    assert!(m.mdp().is_ok());
}

#[test]
fn sum_within_tolerance_is_accepted_and_renormalised() {
    let m = parse(&transitions_with(3, 0, json!([[2, 0.5], [3, 0.4999999]]))).unwrap();
    let row = 3 * 2;
    let (s, e) = (m.csr().0[row - 1] as usize, m.csr().0[row] as usize);
    assert_eq!(&m.csr().1[s..e], &[2, 3]);
    let p = &m.csr().2[s..e];
    let sum: f64 = p.iter().map(|&q| f64::from(q)).sum();
    assert!((sum - 1.0).abs() < 1e-7, "renormalised sum {sum}");
    assert!((f64::from(p[0]) - 0.5 / 0.9999999).abs() < 1e-7, "{p:?}");
    assert!(m.mdp().is_ok());
    // A single entry just short of 1 becomes exactly 1.
    let m = parse(&transitions_with(0, 0, json!([[0, 0.9999995]]))).unwrap();
    assert_eq!(m.csr().2[0], 1.0);
}

#[test]
fn repeated_next_is_summed() {
    let m = parse(&transitions_with(
        0,
        1,
        json!([[1, 0.3], [0, 0.2], [1, 0.5]]),
    ))
    .unwrap();
    assert_eq!(m.csr().0[..2], [1, 3]);
    assert_eq!(m.csr().1[1..3], [1, 0]);
    assert!((m.csr().2[1] - 0.8).abs() < 1e-7 && (m.csr().2[2] - 0.2).abs() < 1e-7);
    assert!(m.mdp().is_ok());
}

#[test]
fn state_action_reward_is_read_row_major() {
    let m = parse(&with("reward", json!([[0, 1], [2, 3], [4, 5], [6, 7]]))).unwrap();
    let expected: Vec<f32> = (0..8).map(|i| i as f32).collect();
    assert_eq!(m.reward(), Some(&RewardData::StateAction(expected)));
}

#[test]
fn read_mdp_names_the_path_as_given() {
    let path = Path::new("no-such-dir/missing.mdp.json");
    let e = io::read_mdp(path).unwrap_err();
    assert_eq!(e.file, "no-such-dir/missing.mdp.json");
    assert!(
        e.to_string().starts_with("no-such-dir/missing.mdp.json: "),
        "{e}"
    );
}

// ---- demonstrations ----------------------------------------------------------------------

#[test]
fn demo_json_and_csv_are_read() {
    let m = base_mdp();
    let json = br#"{"format": "active-irl/demo-v1", "pairs": [{"state": 3, "action": "R"}, {"state": 0, "action": 0}, {"state": 3, "action": 1}]}"#;
    let expected = vec![
        Pair {
            state: 3,
            action: 1,
        },
        Pair {
            state: 0,
            action: 0,
        },
        Pair {
            state: 3,
            action: 1,
        },
    ];
    assert_eq!(parse_demo(DEMO_FILE, json, &m).unwrap(), expected);
    let csv = b"  state,action  \r\n3,R\r\n0,0\r\n3,1\r\n\r\n";
    assert_eq!(parse_demo(DEMO_FILE, csv, &m).unwrap(), expected);
    let empty = br#"  {"format": "active-irl/demo-v1", "pairs": []}"#;
    assert!(parse_demo(DEMO_FILE, empty, &m).unwrap().is_empty());
    assert!(
        parse_demo(DEMO_FILE, b"state,action\n", &m)
            .unwrap()
            .is_empty()
    );
}

#[test]
fn demo_writers_round_trip() {
    let m = base_mdp();
    let pairs = vec![
        Pair {
            state: 2,
            action: 0,
        },
        Pair {
            state: 2,
            action: 1,
        },
        Pair {
            state: 0,
            action: 1,
        },
    ];
    let v = demo_to_json_value(&pairs, &m);
    assert_eq!(v["pairs"][1]["action"], json!("R"));
    let bytes = serde_json::to_vec(&v).unwrap();
    assert_eq!(parse_demo(DEMO_FILE, &bytes, &m).unwrap(), pairs);
    let mut csv = String::from(io::DEMO_CSV_HEADER);
    for &p in &pairs {
        csv.push_str(&demo_csv_line(p, &m));
    }
    assert_eq!(csv, "state,action\n2,L\n2,R\n0,R\n");
    assert_eq!(parse_demo(DEMO_FILE, csv.as_bytes(), &m).unwrap(), pairs);
}

// ---- test vectors ------------------------------------------------------------------------

fn vector_files() -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(vectors_dir())
        .expect("vectors dir")
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "json"))
        .collect();
    files.sort();
    files
}

fn assert_same_mdp(a: &MdpFile, b: &MdpFile) {
    assert_eq!(a.gamma(), b.gamma());
    assert_eq!(a.actions(), b.actions());
    assert_eq!(a.num_states(), b.num_states());
    assert_eq!(a.csr().0, b.csr().0);
    assert_eq!(a.csr().1, b.csr().1);
    assert_eq!(a.csr().2.len(), b.csr().2.len());
    for (p, q) in a.csr().2.iter().zip(b.csr().2) {
        assert!((p - q).abs() <= 1e-7, "{p} vs {q}");
    }
    assert_eq!(a.reward(), b.reward());
    assert_eq!(a.features(), b.features());
    assert_eq!(a.grid(), b.grid());
    assert_eq!(a.state_names(), b.state_names());
}

#[test]
fn every_vector_is_read_accepted_by_the_core_and_written_back() {
    let files = vector_files();
    assert!(files.len() >= 10, "found {} vectors", files.len());
    for path in files {
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        let doc: Value = serde_json::from_slice(&std::fs::read(&path).unwrap()).unwrap();
        let mdp_bytes = serde_json::to_vec(&doc["mdp"]).unwrap();
        let m = parse_mdp(&name, &mdp_bytes).unwrap_or_else(|e| panic!("{e}"));
        m.mdp()
            .unwrap_or_else(|e| panic!("{name}: core rejects: {e}"));
        assert_eq!(
            m.num_states() as u64,
            doc["mdp"]["num_states"].as_u64().unwrap()
        );
        if let Some(r) = &m.reward() {
            let kind = r.kind();
            let mdp = m.mdp().unwrap();
            active_irl_core::Reward::new_checked(&mdp, kind, r.values())
                .unwrap_or_else(|e| panic!("{name}: reward: {e}"));
        }
        if let Some(demo) = doc.get("demo") {
            let demo_bytes = serde_json::to_vec(demo).unwrap();
            let pairs = parse_demo(&name, &demo_bytes, &m).unwrap_or_else(|e| panic!("{e}"));
            assert_eq!(pairs.len(), demo["pairs"].as_array().unwrap().len());
            let mdp = m.mdp().unwrap();
            active_irl_core::Demonstration::new_checked(&mdp, &pairs).unwrap();
        }
        // And the writer round-trips it.
        let back = serde_json::to_vec(&m.to_json_value()).unwrap();
        let m2 = parse_mdp("back.json", &back).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_same_mdp(&m, &m2);
    }
}

#[test]
fn the_quadratic_files_are_read_and_their_json_and_csv_demos_agree() {
    let dir = vectors_dir().join("files");
    let m = io::read_mdp(&dir.join("quadratic1d_paper.mdp.json")).unwrap();
    assert_eq!(m.num_states(), 21);
    assert_eq!(m.actions(), ["l", "r"]);
    assert_eq!(m.features().as_ref().map(|f| f.num_params), Some(3));
    m.mdp().unwrap();
    let from_json = io::read_demo(&dir.join("quadratic1d_paper.demo.json"), &m).unwrap();
    let from_csv = io::read_demo(&dir.join("quadratic1d_paper.demo.csv"), &m).unwrap();
    assert_eq!(from_json.len(), 6);
    assert_eq!(from_json, from_csv);
    assert_eq!(
        from_json[0],
        Pair {
            state: 0,
            action: 1
        }
    );
    assert_eq!(
        from_json[5],
        Pair {
            state: 20,
            action: 0
        }
    );
    // The same MDP is embedded in the vector of the same name.
    let doc: Value = serde_json::from_slice(
        &std::fs::read(vectors_dir().join("quadratic1d_paper.json")).unwrap(),
    )
    .unwrap();
    let embedded = parse_mdp("v.json", &serde_json::to_vec(&doc["mdp"]).unwrap()).unwrap();
    assert_same_mdp(&m, &embedded);
}

#[test]
fn to_json_value_round_trips() {
    for v in [
        base(),
        with("reward", json!([[0, 1], [2, 3], [4, 5], [6, 7.5]])),
    ] {
        let m = parse(&v).unwrap();
        let written = m.to_json_value();
        assert_eq!(written["format"], json!("active-irl/mdp-v1"));
        let back = parse_mdp("back.json", &serde_json::to_vec(&written).unwrap()).unwrap();
        assert_eq!(back, m);
        // Numbers are written short (0.9, not 0.8999999761581421).
        assert_eq!(written["gamma"], json!(0.9));
    }
}

// ---- no panic, whatever the bytes ----------------------------------------------------------

/// A tiny deterministic LCG (Knuth's MMIX constants); the high bits are the good ones.
struct Lcg(u64);

impl Lcg {
    fn next(&mut self) -> u64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        self.0 >> 33
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

const JSONISH: &[u8] = b"{}[],:\"0123456789.-+eE \nabcdeflnrstu\\";

fn random_bytes(rng: &mut Lcg) -> Vec<u8> {
    let len = rng.below(80);
    (0..len)
        .map(|_| {
            if rng.below(2) == 0 {
                JSONISH[rng.below(JSONISH.len())]
            } else {
                rng.next() as u8
            }
        })
        .collect()
}

fn mutate(rng: &mut Lcg, valid: &[u8]) -> Vec<u8> {
    let mut b = valid.to_vec();
    for _ in 0..1 + rng.below(4) {
        let at = rng.below(b.len() + 1);
        let byte = if rng.below(3) == 0 {
            rng.next() as u8
        } else {
            JSONISH[rng.below(JSONISH.len())]
        };
        match rng.below(4) {
            0 if at < b.len() => b[at] ^= 1 << rng.below(8),
            1 if at < b.len() => {
                b.remove(at);
            }
            2 if at < b.len() => b[at] = byte,
            _ => b.insert(at, byte),
        }
    }
    b
}

#[test]
fn fuzz_readers_never_panic() {
    let mdp_text = std::fs::read(vectors_dir().join("files/quadratic1d_paper.mdp.json")).unwrap();
    let base_text = serde_json::to_vec_pretty(&base()).unwrap();
    let demo_json = std::fs::read(vectors_dir().join("files/quadratic1d_paper.demo.json")).unwrap();
    let demo_csv = std::fs::read(vectors_dir().join("files/quadratic1d_paper.demo.csv")).unwrap();
    let m = parse_mdp("q.json", &mdp_text).unwrap();
    let mut rng = Lcg(0x5eed_1234_abcd_0001);
    let (mut ok, mut err) = (0usize, 0usize);
    for _ in 0..2000 {
        let bytes = random_bytes(&mut rng);
        for accepted in [
            parse_mdp("fuzz", &bytes).is_ok(),
            parse_demo("fuzz", &bytes, &m).is_ok(),
        ] {
            if accepted {
                ok += 1;
            } else {
                err += 1;
            }
        }
    }
    for i in 0..3000 {
        let valid = if i % 2 == 0 { &mdp_text } else { &base_text };
        let bytes = mutate(&mut rng, valid);
        if let Ok(parsed) = parse_mdp("fuzz", &bytes) {
            // Whatever the reader accepts, the core accepts too.
            parsed.mdp().expect("an accepted file is a valid MDP");
            ok += 1;
        } else {
            err += 1;
        }
        let demo = if i % 2 == 0 { &demo_json } else { &demo_csv };
        let bytes = mutate(&mut rng, demo);
        if let Ok(pairs) = parse_demo("fuzz", &bytes, &m) {
            let mdp = m.mdp().unwrap();
            active_irl_core::Demonstration::new_checked(&mdp, &pairs)
                .expect("an accepted demo is valid");
            ok += 1;
        } else {
            err += 1;
        }
    }
    // Both outcomes must occur, or the mutations test nothing.
    assert!(ok > 100 && err > 100, "ok {ok}, err {err}");
}

/// An edit of an MDP file's parts that `MdpFile::from_parts` must refuse, naming the field.
struct PartsRule {
    name: &'static str,
    edit: fn(&mut MdpParts),
    field: &'static str,
}

impl active_irl_tests::table::Named for PartsRule {
    fn name(&self) -> &str {
        self.name
    }
}

#[rustfmt::skip]
const PARTS_RULES: &[PartsRule] = &[
    PartsRule { name: "gamma_one", edit: |p| p.gamma = 1.0, field: "gamma" },
    PartsRule { name: "gamma_nan", edit: |p| p.gamma = f32::NAN, field: "gamma" },
    PartsRule { name: "no_actions", edit: |p| p.actions.clear(), field: "actions" },
    PartsRule { name: "duplicate_action", edit: |p| p.actions[1] = p.actions[0].clone(), field: "actions[1]" },
    PartsRule { name: "no_states", edit: |p| p.num_states = 0, field: "num_states" },
    PartsRule { name: "run_end_short", edit: |p| { p.run_end.pop(); }, field: "transitions" },
    PartsRule { name: "probability_sum", edit: |p| p.prob[0] *= 0.5, field: "transitions" },
    PartsRule { name: "next_out_of_range", edit: |p| p.next[0] = 99, field: "transitions" },
    PartsRule { name: "reward_length", edit: |p| p.reward = Some(RewardData::State(vec![0.0])), field: "reward" },
    PartsRule { name: "reward_nan", edit: |p| p.reward = Some(RewardData::State(vec![f32::NAN; 4])), field: "reward[0]" },
    PartsRule { name: "features_shape", edit: |p| p.features = Some(Features { num_params: 3, values: vec![0.0; 8] }), field: "features" },
    PartsRule { name: "features_empty_rows", edit: |p| p.features = Some(Features { num_params: 0, values: vec![] }), field: "features" },
    PartsRule { name: "grid", edit: |p| p.grid = Some(Grid { width: 3, height: 1 }), field: "grid" },
    PartsRule { name: "state_names", edit: |p| p.state_names = Some(vec!["a".into()]), field: "state_names" },
];

#[test]
fn mdp_parts_are_checked_like_a_file() {
    let base = base_mdp();
    let back = MdpFile::from_parts("parts", base.clone().into_parts()).unwrap();
    assert_eq!(back, base, "the parts of a valid file build it again");
    for_each_case(PARTS_RULES, |r| {
        let mut parts = base.clone().into_parts();
        (r.edit)(&mut parts);
        let e = MdpFile::from_parts("parts", parts).expect_err("must be refused");
        assert_eq!(e.file, "parts");
        assert_eq!(e.field, r.field, "{e}");
    });
}

#[test]
fn the_padded_layout_keeps_each_rows_pairs_in_order_and_pads_with_zero_probability() {
    let m = base_mdp();
    let t = m.mdp().unwrap();
    let t = t.transitions();
    let (next, prob) = t
        .padded()
        .expect("every row of the base has at most 4 pairs");
    let (run_end, csr_next, csr_prob) = m.csr();
    let mut start = 0;
    for (row, &end) in run_end.iter().enumerate() {
        let end = end as usize;
        let state = row / m.num_actions();
        // The row's real pairs, in the file's order (the base has no zero probability).
        let pairs: Vec<(u32, f32)> = next[row]
            .iter()
            .zip(&prob[row])
            .filter(|&(_, &p)| p != 0.0)
            .map(|(&y, &p)| (u32::from(y), p))
            .collect();
        let csr: Vec<(u32, f32)> = csr_next[start..end]
            .iter()
            .copied()
            .zip(csr_prob[start..end].iter().copied())
            .collect();
        assert_eq!(pairs, csr, "row {row}");
        // A padding slot names the own state or one that another action of the state
        // reaches (the shared next states), never a state the state cannot reach.
        let state_rows = state * m.num_actions()..(state + 1) * m.num_actions();
        let state_start = state_rows
            .start
            .checked_sub(1)
            .map_or(0, |r| run_end[r] as usize);
        let reached = &csr_next[state_start..run_end[state_rows.end - 1] as usize];
        for (&y, &p) in next[row].iter().zip(&prob[row]) {
            if p == 0.0 {
                assert!(
                    y as usize == state || reached.contains(&u32::from(y)),
                    "row {row}: {y}"
                );
            }
        }
        start = end;
    }
    // State 0 lists (1, 0) in a row, not ascending: its rows keep the file's order and pad
    // with their own state; states 1 to 3 share their next states.
    assert_eq!(t.run(0, 1).unwrap().0, &[1, 0, 0, 0][..]);
    assert_eq!(
        t.run(1, 0).unwrap(),
        (&[0, 2, 1, 1][..], &[1.0, 0.0, 0.0, 0.0][..])
    );
    // Five next states in one list: the CSR layout.
    let mut v = base();
    v["num_states"] = json!(5);
    v["transitions"] = json!(vec![
        vec![
            json!([
                [0, 0.2],
                [1, 0.2],
                [2, 0.2],
                [3, 0.2],
                [4, 0.2]
            ]);
            2
        ];
        5
    ]);
    for key in ["reward", "features", "grid", "state_names"] {
        remove(&mut v, key);
    }
    let wide = parse(&v).unwrap();
    assert!(!wide.mdp().unwrap().transitions().is_padded());
}

#[test]
fn an_answer_journal_reads_retractions_and_a_torn_line() {
    let m = base_mdp();
    let name = |a: u8| m.action_name(a as usize);
    let text = format!(
        "state,action\n0,{}\nretract\n1,{}\n2,{}",
        name(0),
        name(1),
        name(0)
    );
    let j = parse_journal("j.csv", text.as_bytes(), &m).unwrap();
    assert!(j.has_header);
    assert_eq!(
        j.entries,
        vec![
            (
                2,
                JournalEntry::Answer(Pair {
                    state: 0,
                    action: 0
                })
            ),
            (3, JournalEntry::Retract),
            (
                4,
                JournalEntry::Answer(Pair {
                    state: 1,
                    action: 1
                })
            ),
        ]
    );
    let torn = j.torn.as_ref().expect("no newline at the end");
    assert_eq!(torn.line, 5);
    assert_eq!(
        torn.parsed,
        Some(Some(JournalEntry::Answer(Pair {
            state: 2,
            action: 0
        })))
    );
    assert_eq!(
        j.answers(),
        vec![Pair {
            state: 1,
            action: 1
        }]
    );
    // Half a line does not parse; a half header neither; JSON is not a journal.
    let half = parse_journal("j.csv", b"state,action\n0,", &m).unwrap();
    assert_eq!(half.torn.map(|t| (t.offset, t.parsed)), Some((13, None)));
    let header = parse_journal("j.csv", b"state,act", &m).unwrap();
    assert!(!header.has_header && header.torn.unwrap().parsed.is_none());
    assert!(parse_journal("j.csv", b"{}", &m).is_err());
    // A demonstration has no retractions.
    let e = parse_demo("d.csv", b"state,action\n0,0\nretract\n", &m).unwrap_err();
    assert_eq!(e.field, "line 3");
}
