//! The rules of FORMATS.md for the MDP and demonstration files, one test per rule, plus the
//! test vectors, round trips and a no-panic fuzz loop over the readers.

use std::path::{Path, PathBuf};

use active_irl::io::{
    self, InputError, MdpFile, RewardData, demo_csv_line, demo_to_json_value, parse_demo, parse_mdp,
};
use active_irl_core::Pair;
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

fn without(key: &str) -> Value {
    let mut v = base();
    v.as_object_mut().unwrap().remove(key);
    v
}

/// Asserts that `v` is rejected with `field`, and that the message names the file and field.
fn rejects(v: &Value, field: &str) -> InputError {
    let e = parse(v).expect_err("must be rejected");
    check_error(&e, MDP_FILE, field);
    e
}

fn check_error(e: &InputError, file: &str, field: &str) {
    assert_eq!(e.field, field, "wrong field in: {e}");
    assert_eq!(e.file, file, "wrong file in: {e}");
    let shown = e.to_string();
    assert!(
        shown.starts_with(&format!("{file}: ")),
        "file not named: {shown}"
    );
    assert!(
        shown.contains(&format!(": {field}: ")),
        "field not named: {shown}"
    );
}

fn base_mdp() -> MdpFile {
    parse(&base()).expect("the base MDP is valid")
}

fn demo_rejects(bytes: &[u8], field: &str) -> InputError {
    let e = parse_demo(DEMO_FILE, bytes, &base_mdp()).expect_err("must be rejected");
    check_error(&e, DEMO_FILE, field);
    e
}

fn transitions_with(x: usize, a: usize, list: Value) -> Value {
    let mut v = base();
    v["transitions"][x][a] = list;
    v
}

// ---- The base case -----------------------------------------------------------------------

#[test]
fn base_mdp_is_valid_and_core_accepts_it() {
    let m = base_mdp();
    assert_eq!(m.num_states, 4);
    assert_eq!(m.num_actions(), 2);
    assert_eq!(m.run_end, vec![1, 3, 4, 5, 6, 7, 9, 10]);
    assert_eq!(m.next, vec![0, 1, 0, 0, 2, 1, 3, 2, 3, 3]);
    let mdp = m.mdp().expect("core accepts it");
    assert_eq!(mdp.num_states(), 4);
    assert_eq!(m.reward, Some(RewardData::State(vec![0.0, 0.0, 0.0, 1.0])));
    assert_eq!(m.features.as_ref().map(|f| f.num_params), Some(2));
    assert_eq!(
        m.grid,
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
    assert!(m.reward.is_none() && m.features.is_none());
    assert!(m.grid.is_none() && m.state_names.is_none());
    assert_eq!(m.state_name(2), "2");
}

// ---- format ------------------------------------------------------------------------------

#[test]
fn bad_format_string() {
    rejects(&with("format", json!("active-irl/mdp-v2")), "format");
    rejects(&with("format", json!("active-irl/demo-v1")), "format");
    rejects(&with("format", json!(1)), "format");
    rejects(&without("format"), "format");
}

// ---- gamma -------------------------------------------------------------------------------

#[test]
fn gamma_one_is_rejected() {
    rejects(&with("gamma", json!(1.0)), "gamma");
    rejects(&with("gamma", json!(1)), "gamma");
    rejects(&with("gamma", json!(-0.01)), "gamma");
    // 1 - 1e-12 is below 1 in f64 but is 1 as an f32, which the core rejects.
    rejects(&with("gamma", json!(1.0 - 1e-12)), "gamma");
    assert!(parse(&with("gamma", json!(0))).is_ok());
}

#[test]
fn gamma_not_a_number_is_rejected() {
    rejects(&with("gamma", json!("NaN")), "gamma");
    rejects(&with("gamma", json!(null)), "gamma");
    rejects(&with("gamma", json!([0.5])), "gamma");
    // JSON cannot hold NaN or infinity; serde_json rejects an overflowing literal as a syntax
    // error (with its position), so no field is named, only the file.
    let text =
        serde_json::to_string(&base())
            .unwrap()
            .replacen("\"gamma\":0.9", "\"gamma\":1e999", 1);
    assert!(text.contains("1e999"));
    let e = parse_mdp(MDP_FILE, text.as_bytes()).expect_err("1e999 must be rejected");
    assert!(e.to_string().starts_with("bad.mdp.json: "), "{e}");
    assert!(e.field.is_empty() || e.field == "gamma", "{e}");
    assert!(e.message.contains("line 1"), "position kept: {e}");
}

// ---- actions -----------------------------------------------------------------------------

#[test]
fn duplicate_action_names() {
    let e = rejects(&with("actions", json!(["L", "R", "L"])), "actions[2]");
    assert!(e.message.contains("actions[0]"), "{e}");
}

#[test]
fn zero_and_256_actions() {
    rejects(&with("actions", json!([])), "actions");
    let names: Vec<String> = (0..256).map(|i| format!("a{i}")).collect();
    rejects(&with("actions", json!(names)), "actions");
    rejects(&with("actions", json!("LR")), "actions");
    rejects(&with("actions", json!(["L", 7])), "actions[1]");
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

// ---- num_states --------------------------------------------------------------------------

#[test]
fn num_states_zero_and_65536() {
    rejects(&with("num_states", json!(0)), "num_states");
    rejects(&with("num_states", json!(65536)), "num_states");
    rejects(&with("num_states", json!(-1)), "num_states");
    rejects(&with("num_states", json!(4.0)), "num_states");
    rejects(&with("num_states", json!(1e30)), "num_states");
    rejects(&with("num_states", json!("4")), "num_states");
    // A huge count must neither allocate nor pass: only the data present is trusted.
    let text = serde_json::to_string(&base()).unwrap().replacen(
        "\"num_states\":4",
        "\"num_states\":99999999999999999999999999",
        1,
    );
    let e = parse_mdp(MDP_FILE, text.as_bytes()).unwrap_err();
    check_error(&e, MDP_FILE, "num_states");
}

#[test]
fn num_states_65535_is_checked_against_the_data() {
    // Allowed count, but the transitions hold only 4 entries.
    rejects(&with("num_states", json!(65535)), "transitions");
}

// ---- transitions -------------------------------------------------------------------------

#[test]
fn transitions_count_mismatch() {
    let mut v = base();
    v["transitions"].as_array_mut().unwrap().pop();
    let e = rejects(&v, "transitions");
    assert!(e.message.contains('3') && e.message.contains('4'), "{e}");
    rejects(&with("transitions", json!({})), "transitions");
    rejects(&without("transitions"), "transitions");
}

#[test]
fn wrong_number_of_action_lists() {
    let mut v = base();
    v["transitions"][2].as_array_mut().unwrap().pop();
    rejects(&v, "transitions[2]");
    let mut v = base();
    v["transitions"][1]
        .as_array_mut()
        .unwrap()
        .push(json!([[0, 1.0]]));
    rejects(&v, "transitions[1]");
    let mut v = base();
    v["transitions"][3] = json!(5);
    rejects(&v, "transitions[3]");
}

#[test]
fn empty_transition_list() {
    rejects(&transitions_with(3, 1, json!([])), "transitions[3][1]");
    rejects(&transitions_with(3, 1, json!(null)), "transitions[3][1]");
}

#[test]
fn pair_not_two_elements() {
    rejects(
        &transitions_with(1, 0, json!([[0]])),
        "transitions[1][0][0]",
    );
    rejects(
        &transitions_with(1, 0, json!([[0, 1.0], [1, 0.0, 0]])),
        "transitions[1][0][1]",
    );
    rejects(
        &transitions_with(1, 0, json!([0, 1.0])),
        "transitions[1][0][0]",
    );
}

#[test]
fn next_out_of_range() {
    let e = rejects(
        &transitions_with(3, 1, json!([[3, 0.5], [4, 0.5]])),
        "transitions[3][1][1]",
    );
    assert!(e.message.contains("num_states = 4"), "{e}");
    rejects(
        &transitions_with(0, 0, json!([[-1, 1.0]])),
        "transitions[0][0][0]",
    );
    rejects(
        &transitions_with(0, 0, json!([[1.5, 1.0]])),
        "transitions[0][0][0]",
    );
    rejects(
        &transitions_with(0, 0, json!([["1", 1.0]])),
        "transitions[0][0][0]",
    );
    rejects(
        &transitions_with(0, 0, json!([[99999999999u64, 1.0]])),
        "transitions[0][0][0]",
    );
}

#[test]
fn probability_below_zero() {
    rejects(
        &transitions_with(2, 0, json!([[1, 1.1], [0, -0.1]])),
        "transitions[2][0][0]",
    );
    rejects(
        &transitions_with(2, 0, json!([[1, 0.5], [0, -0.1], [2, 0.6]])),
        "transitions[2][0][1]",
    );
}

#[test]
fn probability_above_one() {
    let e = rejects(
        &transitions_with(2, 1, json!([[3, 1.5]])),
        "transitions[2][1][0]",
    );
    assert!(e.message.contains("1.5"), "{e}");
    rejects(
        &transitions_with(2, 1, json!([[3, "1"]])),
        "transitions[2][1][0]",
    );
}

#[test]
fn probabilities_sum_to_0_7() {
    let e = rejects(
        &transitions_with(3, 0, json!([[2, 0.5], [3, 0.2]])),
        "transitions[3][0]",
    );
    assert!(e.message.contains("sum to 0.7"), "{e}");
    assert!(e.message.contains("expected 1"), "{e}");
    // Beyond the 1e-6 tolerance, on either side.
    rejects(
        &transitions_with(3, 0, json!([[2, 0.5], [3, 0.499998]])),
        "transitions[3][0]",
    );
    rejects(
        &transitions_with(3, 0, json!([[2, 0.5], [3, 0.500002]])),
        "transitions[3][0]",
    );
}

#[test]
fn sum_within_tolerance_is_accepted_and_renormalised() {
    let m = parse(&transitions_with(3, 0, json!([[2, 0.5], [3, 0.4999999]]))).unwrap();
    let row = 3 * 2;
    let (s, e) = (m.run_end[row - 1] as usize, m.run_end[row] as usize);
    assert_eq!(&m.next[s..e], &[2, 3]);
    let p = &m.prob[s..e];
    let sum: f64 = p.iter().map(|&q| f64::from(q)).sum();
    assert!((sum - 1.0).abs() < 1e-7, "renormalised sum {sum}");
    assert!((f64::from(p[0]) - 0.5 / 0.9999999).abs() < 1e-7, "{p:?}");
    assert!(m.mdp().is_ok());
    // A single entry just short of 1 becomes exactly 1.
    let m = parse(&transitions_with(0, 0, json!([[0, 0.9999995]]))).unwrap();
    assert_eq!(m.prob[0], 1.0);
}

#[test]
fn repeated_next_is_summed() {
    let m = parse(&transitions_with(
        0,
        1,
        json!([[1, 0.3], [0, 0.2], [1, 0.5]]),
    ))
    .unwrap();
    assert_eq!(m.run_end[..2], [1, 3]);
    assert_eq!(m.next[1..3], [1, 0]);
    assert!((m.prob[1] - 0.8).abs() < 1e-7 && (m.prob[2] - 0.2).abs() < 1e-7);
    assert!(m.mdp().is_ok());
}

// ---- reward ------------------------------------------------------------------------------

#[test]
fn reward_wrong_length() {
    rejects(&with("reward", json!([0.0, 0.0, 1.0])), "reward");
    rejects(&with("reward", json!([])), "reward");
    rejects(&with("reward", json!(1.0)), "reward");
}

#[test]
fn reward_row_wrong_length() {
    rejects(
        &with("reward", json!([[0, 1], [0, 1], [0], [0, 1]])),
        "reward[2]",
    );
    rejects(
        &with("reward", json!([[0, 1], [0, 1], [0, 1], 3])),
        "reward[3]",
    );
    rejects(&with("reward", json!([0, [0, 1], 0, 0])), "reward[1]");
}

#[test]
fn state_action_reward_is_read_row_major() {
    let m = parse(&with("reward", json!([[0, 1], [2, 3], [4, 5], [6, 7]]))).unwrap();
    let expected: Vec<f32> = (0..8).map(|i| i as f32).collect();
    assert_eq!(m.reward, Some(RewardData::StateAction(expected)));
}

#[test]
fn reward_not_finite() {
    let e = rejects(&with("reward", json!([0.0, 1e300, 0.0, 0.0])), "reward[1]");
    assert!(e.message.contains("finite"), "{e}");
    rejects(
        &with("reward", json!([[0, 1], [0, 1], [0, -1e39], [0, 1]])),
        "reward[2][1]",
    );
    rejects(&with("reward", json!([0.0, "1", 0.0, 0.0])), "reward[1]");
}

// ---- features ----------------------------------------------------------------------------

#[test]
fn features_ragged() {
    rejects(
        &with("features", json!([[1, 0], [0, 1], [0.5], [0, 0]])),
        "features[2]",
    );
    rejects(
        &with("features", json!([[1, 0], [0, 1], [0, 0]])),
        "features",
    );
    rejects(
        &with("features", json!([[1, 0], [0, 1], [0, 1e300], [0, 0]])),
        "features[2][1]",
    );
    rejects(
        &with("features", json!([[1, 0], [0, 1], 0, [0, 0]])),
        "features[2]",
    );
}

#[test]
fn features_empty_rows() {
    rejects(&with("features", json!([[], [], [], []])), "features[0]");
    rejects(&with("features", json!([[1], [], [1], [1]])), "features[1]");
}

// ---- grid --------------------------------------------------------------------------------

#[test]
fn grid_mismatch() {
    let e = rejects(&with("grid", json!({"width": 3, "height": 2})), "grid");
    assert!(e.message.contains("num_states = 4"), "{e}");
    rejects(
        &with(
            "grid",
            json!({"width": 4294967296u64, "height": 4294967296u64}),
        ),
        "grid",
    );
    rejects(
        &with("grid", json!({"width": 0, "height": 4})),
        "grid.width",
    );
    rejects(&with("grid", json!({"width": 4})), "grid.height");
    rejects(
        &with("grid", json!({"width": 2, "height": 2, "wrap": true})),
        "grid.wrap",
    );
    rejects(&with("grid", json!([2, 2])), "grid");
}

// ---- state_names -------------------------------------------------------------------------

#[test]
fn state_names_wrong_length() {
    rejects(&with("state_names", json!(["a", "b", "c"])), "state_names");
    rejects(
        &with("state_names", json!(["a", "b", "c", 4])),
        "state_names[3]",
    );
}

// ---- unknown and missing fields ----------------------------------------------------------

#[test]
fn unknown_field_at_top_level() {
    let e = rejects(&with("rewards", json!([0, 0, 0, 1])), "rewards");
    assert!(e.message.contains("unknown"), "{e}");
    let mut v = without("gamma");
    v["gama"] = json!(0.9);
    let e = rejects(&v, "gama");
    assert!(e.message.contains("gamma"), "suggests the right name: {e}");
}

#[test]
fn missing_required_fields_are_named() {
    let e = rejects(&without("actions"), "actions");
    assert!(e.message.contains("missing"), "{e}");
    let v = json!({"format": "active-irl/mdp-v1"});
    let e = rejects(&v, "gamma");
    for k in ["actions", "num_states", "transitions"] {
        assert!(e.message.contains(k), "{k} not named: {e}");
    }
}

#[test]
fn malformed_files_are_errors() {
    for text in [
        "",
        "   ",
        "{",
        "{\"format\": \"active-irl/mdp-v1\",}",
        "[]",
        "42",
        "\"active-irl/mdp-v1\"",
        "null",
        "{\"format\": \"active-irl/mdp-v1\"} trailing",
    ] {
        let e = parse_mdp(MDP_FILE, text.as_bytes()).expect_err(text);
        assert!(e.to_string().starts_with("bad.mdp.json: "), "{e}");
    }
    let deep = "[".repeat(100_000);
    assert!(parse_mdp(MDP_FILE, deep.as_bytes()).is_err());
    let e = parse_mdp(
        MDP_FILE,
        b"{\n\"format\": \"active-irl/mdp-v1\",\n\"gamma\": 0.9 x}",
    )
    .unwrap_err();
    assert!(e.message.contains("line 3"), "position kept: {e}");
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
fn demo_bad_format() {
    demo_rejects(br#"{"format": "active-irl/mdp-v1", "pairs": []}"#, "format");
    demo_rejects(br#"{"pairs": []}"#, "format");
    demo_rejects(
        br#"{"format": "active-irl/demo-v1", "pairs": [], "eta": 1}"#,
        "eta",
    );
    demo_rejects(br#"{"format": "active-irl/demo-v1"}"#, "pairs");
    demo_rejects(br#"{"format": "active-irl/demo-v1", "pairs": {}}"#, "pairs");
    let e = parse_demo(DEMO_FILE, b"{\"format\": ", &base_mdp()).unwrap_err();
    assert!(e.to_string().starts_with("bad.demo: "), "{e}");
}

#[test]
fn demo_unknown_action_name() {
    let e = demo_rejects(
        br#"{"format": "active-irl/demo-v1", "pairs": [{"state": 0, "action": "L"}, {"state": 1, "action": "Up"}]}"#,
        "pairs[1].action",
    );
    assert!(e.message.contains("\"Up\""), "{e}");
    demo_rejects(
        br#"{"format": "active-irl/demo-v1", "pairs": [{"state": 0, "action": null}]}"#,
        "pairs[0].action",
    );
    demo_rejects(b"state,action\n0,L\n1,Up\n", "line 3");
}

#[test]
fn demo_action_index_out_of_range() {
    demo_rejects(
        br#"{"format": "active-irl/demo-v1", "pairs": [{"state": 0, "action": 2}]}"#,
        "pairs[0].action",
    );
    demo_rejects(
        br#"{"format": "active-irl/demo-v1", "pairs": [{"state": 0, "action": -1}]}"#,
        "pairs[0].action",
    );
    demo_rejects(b"state,action\n0,2\n", "line 2");
}

#[test]
fn demo_state_out_of_range() {
    demo_rejects(
        br#"{"format": "active-irl/demo-v1", "pairs": [{"state": 0, "action": 0}, {"state": 0, "action": 0}, {"state": 4, "action": 0}]}"#,
        "pairs[2].state",
    );
    demo_rejects(
        br#"{"format": "active-irl/demo-v1", "pairs": [{"state": 99999999999, "action": 0}]}"#,
        "pairs[0].state",
    );
    demo_rejects(
        br#"{"format": "active-irl/demo-v1", "pairs": [{"state": "1", "action": 0}]}"#,
        "pairs[0].state",
    );
    demo_rejects(
        br#"{"format": "active-irl/demo-v1", "pairs": [{"action": 0}]}"#,
        "pairs[0].state",
    );
    demo_rejects(
        br#"{"format": "active-irl/demo-v1", "pairs": [{"state": 0, "action": 0, "t": 1}]}"#,
        "pairs[0].t",
    );
    demo_rejects(b"state,action\n4,L\n", "line 2");
}

#[test]
fn demo_csv_bad_header() {
    demo_rejects(b"0,L\n1,R\n", "line 1");
    demo_rejects(b"state;action\n0,L\n", "line 1");
    demo_rejects(b"State,Action\n0,L\n", "line 1");
    demo_rejects(b"state,action,time\n0,L\n", "line 1");
    let e = parse_demo(DEMO_FILE, b"", &base_mdp()).unwrap_err();
    assert!(e.to_string().starts_with("bad.demo: "), "{e}");
}

#[test]
fn demo_csv_bad_line() {
    demo_rejects(b"state,action\n0,L\n1\n", "line 3");
    demo_rejects(b"state,action\n0,L\n1,R,2\n", "line 3");
    demo_rejects(b"state,action\n0,L\nx,R\n", "line 3");
    demo_rejects(b"state,action\n0,L\n-1,R\n", "line 3");
    demo_rejects(b"state,action\n0,L\n\n1,R\n", "line 3");
    demo_rejects(b"state,action\n0,L\n1,\xFF\n", "line 3");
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

fn vectors_dir() -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/vectors"))
}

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
    assert_eq!(a.gamma, b.gamma);
    assert_eq!(a.actions, b.actions);
    assert_eq!(a.num_states, b.num_states);
    assert_eq!(a.run_end, b.run_end);
    assert_eq!(a.next, b.next);
    assert_eq!(a.prob.len(), b.prob.len());
    for (p, q) in a.prob.iter().zip(&b.prob) {
        assert!((p - q).abs() <= 1e-7, "{p} vs {q}");
    }
    assert_eq!(a.reward, b.reward);
    assert_eq!(a.features, b.features);
    assert_eq!(a.grid, b.grid);
    assert_eq!(a.state_names, b.state_names);
}

#[test]
fn every_vector_parses() {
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
            m.num_states as u64,
            doc["mdp"]["num_states"].as_u64().unwrap()
        );
        if let Some(r) = &m.reward {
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
fn vector_files_parse_and_demo_forms_agree() {
    let dir = vectors_dir().join("files");
    let m = io::read_mdp(&dir.join("quadratic1d_paper.mdp.json")).unwrap();
    assert_eq!(m.num_states, 21);
    assert_eq!(m.actions, ["l", "r"]);
    assert_eq!(m.features.as_ref().map(|f| f.num_params), Some(3));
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
