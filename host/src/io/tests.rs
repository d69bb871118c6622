//! The readers and writers on a small MDP file, its demonstrations and broken variants.

use active_irl_core::{Pair, RewardKind};

use super::*;

const SMALL: &str = r#"{
        "format": "active-irl/mdp-v1",
        "gamma": 0.9,
        "actions": ["N", "S"],
        "num_states": 2,
        "transitions": [
            [[[1, 0.6], [0, 0.4]], [[0, 1]]],
            [[[1, 0.5], [0, 0.25], [1, 0.25]], [[0, 0.9999999]]]
        ],
        "reward": [[0, 1], [2, 3]],
        "features": [[1, 0], [0, 1]],
        "grid": {"width": 1, "height": 2},
        "state_names": ["a", "b"]
    }"#;

fn small() -> MdpFile {
    parse_mdp("small.json", SMALL.as_bytes()).expect("valid")
}

fn small_with(key: &str, value: &str) -> String {
    let mut v: serde_json::Value = serde_json::from_str(SMALL).unwrap();
    v[key] = serde_json::from_str(value).unwrap();
    v.to_string()
}

fn err_of(text: &str) -> InputError {
    parse_mdp("m.json", text.as_bytes()).expect_err("must be rejected")
}

#[test]
fn csr_layout_merge_and_renormalise() {
    let m = small();
    assert_eq!(m.num_actions(), 2);
    assert_eq!(m.run_end, vec![2, 3, 5, 6]);
    assert_eq!(m.next, vec![1, 0, 0, 1, 0, 0]);
    assert_eq!(m.prob[..3], [0.6, 0.4, 1.0]);
    // [1, 0.5] and [1, 0.25] merged, first appearance first.
    assert_eq!(m.prob[3..5], [0.75, 0.25]);
    assert_eq!(m.prob[5], 1.0);
    assert_eq!(
        m.reward,
        Some(RewardData::StateAction(vec![0.0, 1.0, 2.0, 3.0]))
    );
    assert_eq!(
        m.reward.as_ref().map(RewardData::kind),
        Some(RewardKind::StateAction)
    );
    assert_eq!(
        m.features,
        Some(Features {
            num_params: 2,
            values: vec![1.0, 0.0, 0.0, 1.0]
        })
    );
    assert_eq!(
        m.grid,
        Some(Grid {
            width: 1,
            height: 2
        })
    );
    let mdp = m.mdp().expect("core accepts it");
    assert_eq!(mdp.num_states(), 2);
    assert!((mdp.gamma() - 0.9).abs() < 1e-7);
}

#[test]
fn names_and_indices() {
    let m = small();
    assert_eq!(m.action_index("N"), Some(0));
    assert_eq!(m.action_index("S"), Some(1));
    assert_eq!(m.action_index("1"), Some(1));
    assert_eq!(m.action_index("2"), None);
    assert_eq!(m.action_index("+1"), None);
    assert_eq!(m.action_index(""), None);
    assert_eq!(m.action_index("99999999999999999999999"), None);
    assert_eq!(m.state_name(1), "b");
    assert_eq!(m.state_name(7), "7");
    let mut no_names = m.clone();
    no_names.state_names = None;
    assert_eq!(no_names.state_name(1), "1");
}

#[test]
fn a_name_that_looks_like_an_index_wins() {
    let text = small_with("actions", r#"["1", "0"]"#);
    let m = parse_mdp("m.json", text.as_bytes()).unwrap();
    assert_eq!(m.action_index("1"), Some(0));
    assert_eq!(m.action_index("0"), Some(1));
    let line = demo_csv_line(
        Pair {
            state: 1,
            action: 0,
        },
        &m,
    );
    assert_eq!(line, "1,1\n");
    let demo = format!("{DEMO_CSV_HEADER}{line}");
    assert_eq!(
        parse_demo("d.csv", demo.as_bytes(), &m).unwrap(),
        vec![Pair {
            state: 1,
            action: 0
        }]
    );
}

#[test]
fn csv_line_falls_back_to_index_for_unsafe_names() {
    let text = small_with("actions", r#"["a,b", " c"]"#);
    let m = parse_mdp("m.json", text.as_bytes()).unwrap();
    assert_eq!(
        demo_csv_line(
            Pair {
                state: 0,
                action: 0
            },
            &m
        ),
        "0,0\n"
    );
    assert_eq!(
        demo_csv_line(
            Pair {
                state: 1,
                action: 1
            },
            &m
        ),
        "1,1\n"
    );
}

#[test]
fn display_with_and_without_field() {
    let e = InputError::new("f.json", "gamma", "bad");
    assert_eq!(e.to_string(), "f.json: gamma: bad");
    let e = InputError::new("f.json", "", "bad");
    assert_eq!(e.to_string(), "f.json: bad");
}

#[test]
fn syntax_errors_keep_the_position() {
    let e = err_of("{\n  \"format\": \"active-irl/mdp-v1\",\n  \"gamma\": 0.9,,\n}");
    assert_eq!(e.field, "");
    assert!(e.message.contains("line 3"), "{e}");
    assert!(e.to_string().starts_with("m.json: "), "{e}");
}

#[test]
fn empty_and_non_object_files() {
    assert!(err_of("").message.contains("empty"));
    assert!(err_of(" \n\t").message.contains("empty"));
    assert!(err_of("[1, 2]").message.contains("a list of 2 items"));
    assert!(err_of("null").message.contains("null"));
}

#[test]
fn repeated_key_is_rejected() {
    let text = SMALL.replacen("\"gamma\": 0.9,", "\"gamma\": 0.9, \"gamma\": 0.5,", 1);
    let e = err_of(&text);
    assert_eq!(e.field, "gamma");
    assert!(e.message.contains("more than once"), "{e}");
    let text = small_with("grid", r#"{"width": 1, "height": 2}"#).replacen(
        "\"height\":2",
        "\"height\":2,\"height\":2",
        1,
    );
    assert_eq!(err_of(&text).field, "grid.height");
}

#[test]
fn unknown_field_suggests_a_name() {
    let text = SMALL.replacen("\"gamma\"", "\"gammma\"", 1);
    let e = err_of(&text);
    assert_eq!(e.field, "gammma");
    assert!(e.message.contains("did you mean \"gamma\""), "{e}");
}

#[test]
fn missing_fields_are_all_named() {
    let e = err_of(r#"{"format": "active-irl/mdp-v1", "gamma": 0.5}"#);
    assert_eq!(e.field, "actions");
    assert!(e.message.contains("num_states"), "{e}");
    assert!(e.message.contains("transitions"), "{e}");
    let e = err_of(r#"{"gamma": 0.5}"#);
    assert_eq!(e.field, "format");
}

#[test]
fn gamma_that_rounds_to_one_in_f32() {
    let e = err_of(&small_with("gamma", "0.99999999999"));
    assert_eq!(e.field, "gamma");
    assert!(e.message.contains("32-bit"), "{e}");
    assert_eq!(err_of(&small_with("gamma", "-0.1")).field, "gamma");
    assert_eq!(err_of(&small_with("gamma", "\"0.5\"")).field, "gamma");
}

#[test]
fn pair_shape_and_types() {
    let set = |t: &str| small_with("transitions", t);
    let e = err_of(&set(r#"[[[[1, 0.5, 3]], [[0, 1]]], [[[0, 1]], [[0, 1]]]]"#));
    assert_eq!(e.field, "transitions[0][0][0]");
    let e = err_of(&set(r#"[[[[1.0, 1]], [[0, 1]]], [[[0, 1]], [[0, 1]]]]"#));
    assert_eq!(e.field, "transitions[0][0][0]");
    let e = err_of(&set(r#"[[[[-1, 1]], [[0, 1]]], [[[0, 1]], [[0, 1]]]]"#));
    assert_eq!(e.field, "transitions[0][0][0]");
    let e = err_of(&set(r#"[[[[0, 1]], [[0, "1"]]], [[[0, 1]], [[0, 1]]]]"#));
    assert_eq!(e.field, "transitions[0][1][0]");
    let e = err_of(&set(r#"[[[[0, 1]], 5], [[[0, 1]], [[0, 1]]]]"#));
    assert_eq!(e.field, "transitions[0][1]");
    let e = err_of(&set(r#"[[[[0, 1]], [[0, 1]]], {}]"#));
    assert_eq!(e.field, "transitions[1]");
}

#[test]
fn reward_kinds_mixed() {
    assert_eq!(
        err_of(&small_with("reward", "[1, [1, 2]]")).field,
        "reward[1]"
    );
    assert_eq!(
        err_of(&small_with("reward", "[[1, 2], 1]")).field,
        "reward[1]"
    );
    assert_eq!(
        err_of(&small_with("reward", "[1, null]")).field,
        "reward[1]"
    );
    let m = parse_mdp("m.json", small_with("reward", "[1, -2.5]").as_bytes()).unwrap();
    assert_eq!(m.reward, Some(RewardData::State(vec![1.0, -2.5])));
}

#[test]
fn grid_sides_and_overflow() {
    let e = err_of(&small_with("grid", r#"{"width": 0, "height": 2}"#));
    assert_eq!(e.field, "grid.width");
    let e = err_of(&small_with(
        "grid",
        r#"{"width": 18446744073709551615, "height": 2}"#,
    ));
    assert_eq!(e.field, "grid");
    assert!(e.message.contains("overflows"), "{e}");
    let e = err_of(&small_with("grid", r#"{"width": 1}"#));
    assert_eq!(e.field, "grid.height");
    let e = err_of(&small_with(
        "grid",
        r#"{"width": 1, "height": 2, "depth": 1}"#,
    ));
    assert_eq!(e.field, "grid.depth");
}

#[test]
fn to_json_value_round_trips() {
    let m = small();
    let bytes = serde_json::to_vec(&m.to_json_value()).unwrap();
    let back = parse_mdp("back.json", &bytes).unwrap();
    assert_eq!(back, m);
    // Short decimals, not the f64 expansion of the f32.
    assert!(String::from_utf8(bytes).unwrap().contains("0.6"));
}

#[test]
fn the_json_line_is_the_json_value_as_text() {
    let state_reward = parse_mdp("s.json", small_with("reward", "[0.5, -1e-7]").as_bytes());
    let mut bare: serde_json::Value = serde_json::from_str(SMALL).unwrap();
    for key in ["reward", "features", "grid", "state_names"] {
        bare.as_object_mut().unwrap().remove(key);
    }
    let bare = parse_mdp("b.json", bare.to_string().as_bytes());
    for m in [small(), state_reward.unwrap(), bare.unwrap()] {
        let line = m.to_json_line();
        // The keys in the value's (sorted) order, the numbers as it writes them.
        assert_eq!(line, format!("{}\n", m.to_json_value()));
        assert_eq!(parse_mdp("back.json", line.as_bytes()).unwrap(), m);
    }
    let line = small().to_json_line();
    assert!(line.starts_with(r#"{"actions":["N","S"],"features":[[1.0,0.0],[0.0,1.0]],"#));
    assert!(line.contains(r#""grid":{"height":2,"width":1},"num_states":2,"reward":[[0.0,1.0],"#));
    assert!(line.ends_with("[[[1,0.75],[0,0.25]],[[0,1.0]]]]}\n"));
}

#[test]
fn to_json_value_never_panics_on_inconsistent_fields() {
    let mut m = small();
    m.run_end = vec![100, 1];
    m.num_states = 3;
    m.reward = Some(RewardData::StateAction(vec![f32::NAN]));
    let v = m.to_json_value();
    assert!(v.is_object());
    assert!(parse_mdp("x.json", v.to_string().as_bytes()).is_err());
    assert!(parse_mdp("x.json", m.to_json_line().as_bytes()).is_err());
}

#[test]
fn demo_json_and_csv() {
    let m = small();
    let json = br#"{"format": "active-irl/demo-v1", "pairs": [{"state": 1, "action": "S"}, {"action": 0, "state": 0}]}"#;
    let expect = vec![
        Pair {
            state: 1,
            action: 1,
        },
        Pair {
            state: 0,
            action: 0,
        },
    ];
    assert_eq!(parse_demo("d.json", json, &m).unwrap(), expect);
    let csv = b"\xEF\xBB\xBF state , action \r\n1,S\r\n 0 , 0 \r\n\r\n\n";
    assert_eq!(parse_demo("d.csv", csv, &m).unwrap(), expect);
    let back = demo_to_json_value(&expect, &m).to_string();
    assert_eq!(parse_demo("d.json", back.as_bytes(), &m).unwrap(), expect);
    let lines: String = expect.iter().map(|&p| demo_csv_line(p, &m)).collect();
    assert_eq!(lines, "1,S\n0,N\n");
    assert!(parse_demo("d.csv", b"state,action", &m).unwrap().is_empty());
    let empty = br#"{"format": "active-irl/demo-v1", "pairs": []}"#;
    assert!(parse_demo("d.json", empty, &m).unwrap().is_empty());
}

#[test]
fn demo_errors() {
    let m = small();
    let e = |bytes: &[u8]| parse_demo("d", bytes, &m).expect_err("must be rejected");
    assert_eq!(e(b"").field, "");
    assert_eq!(e(b"state,action\n0,N\n\n1,S\n").field, "line 3");
    assert_eq!(e(b"state,action\n0\n").field, "line 2");
    assert_eq!(e(b"state,action\n0,N,1\n").field, "line 2");
    assert_eq!(e(b"state,action\n-1,N\n").field, "line 2");
    assert_eq!(e(b"state,action\n0,\xFF\n").field, "line 2");
    assert_eq!(e(b"action,state\n").field, "line 1");
    let j = |s: &str| e(s.as_bytes()).field;
    assert_eq!(j(r#"{"pairs": []}"#), "format");
    assert_eq!(j(r#"{"format": "active-irl/demo-v1"}"#), "pairs");
    assert_eq!(
        j(r#"{"format": "active-irl/demo-v1", "pairs": [{"state": 0}]}"#),
        "pairs[0].action"
    );
    assert_eq!(
        j(r#"{"format": "active-irl/demo-v1", "pairs": [{"state": 0, "action": "N", "x": 1}]}"#),
        "pairs[0].x"
    );
    assert_eq!(
        j(r#"{"format": "active-irl/demo-v1", "pairs": [{"state": 0, "action": "1"}]}"#),
        "pairs[0].action"
    );
    assert_eq!(
        j(r#"{"format": "active-irl/demo-v1", "pairs": [{"state": 0.0, "action": 1}]}"#),
        "pairs[0].state"
    );
    assert_eq!(
        j(r#"{"format": "active-irl/demo-v1", "pairs": [7]}"#),
        "pairs[0]"
    );
}

#[test]
fn states_are_found_by_index_or_name_and_labelled_with_both() {
    let m = small();
    let lookup = StateLookup::new(&m);
    assert_eq!(lookup.find("b"), Ok(1));
    assert_eq!(lookup.find("0"), Ok(0));
    assert!(
        lookup
            .find("B")
            .unwrap_err()
            .contains("unknown state \"B\"")
    );
    assert!(lookup.find("2").is_err());
    assert_eq!(m.state_label(1), "1 (b)");

    // Without names, a grid names its cells `(x,y)`; the label keeps their parentheses.
    let mut grid = small();
    grid.state_names = None;
    let lookup = StateLookup::new(&grid);
    assert_eq!(lookup.find("(0,1)"), Ok(1));
    assert!(lookup.find("(1,0)").is_err());
    assert!(lookup.names_hold_commas());
    assert_eq!(grid.state_label(1), "1 (0,1)");

    // Neither names nor grid: the index alone.
    grid.grid = None;
    assert_eq!(grid.state_label(1), "1");
    assert!(grid.state_display_name(1).is_none());
    assert!(!StateLookup::new(&grid).names_hold_commas());

    // A shared name and a name that is another state's index are ambiguous; a name equal to
    // its own index is not.
    for (names, text) in [(["x", "x"], "x"), (["1", "y"], "1")] {
        let mut m = small();
        m.state_names = Some(names.iter().map(|n| n.to_string()).collect());
        let message = StateLookup::new(&m).find(text).unwrap_err();
        assert!(message.contains("ambiguous"), "{names:?} {text}: {message}");
    }
    let mut m = small();
    m.state_names = Some(vec!["0".into(), "one".into()]);
    assert_eq!(StateLookup::new(&m).find("0"), Ok(0));
    assert_eq!(m.state_label(0), "0");
}

#[test]
fn a_csv_state_may_be_a_name_with_commas() {
    let mut m = small();
    m.state_names = Some(vec!["(0,0)".into(), "b".into()]);
    let pairs = parse_demo("d.csv", b"state,action\n(0,0),S\nb,N\n1,1\n", &m).unwrap();
    let want = [(0, 1), (1, 0), (1, 1)].map(|(state, action)| Pair { state, action });
    assert_eq!(pairs, want);
    // No name holds a comma: a third field is still refused as such.
    let e = parse_demo("d.csv", b"state,action\n0,1,S\n", &small()).unwrap_err();
    assert!(e.to_string().contains("expected `state,action`"), "{e}");
}

#[test]
fn transition_rows_merge_renormalise_and_check_like_the_reader() {
    let mut rows = TransitionRows::new("P", 3, 1).expect("dims");
    rows.push_row("P[0][0]", &[(1, 0.25), (2, 0.5), (1, 0.25)])
        .expect("row 0");
    rows.push_row("P[0][1]", &[(1, 0.5), (1, 0.5 + 5e-7)])
        .expect("row 1");
    rows.push_row("P[0][2]", &[(2, 1.0)]).expect("row 2");
    let (run_end, next, prob) = rows.finish();
    assert_eq!(run_end, vec![2, 3, 4]);
    assert_eq!(next, vec![1, 2, 1, 2]);
    assert_eq!(prob, vec![0.5, 0.5, 1.0, 1.0]);
    // The same rows as a file's transitions give the same arrays.
    let text = r#"{"format": "active-irl/mdp-v1", "gamma": 0.9, "actions": ["a"], "num_states": 3,
        "transitions": [[[[1, 0.25], [2, 0.5], [1, 0.25]]], [[[1, 0.5], [1, 0.5000005]]], [[[2, 1]]]]}"#;
    let file = parse_mdp("f", text.as_bytes()).expect("file");
    assert_eq!(file.csr(), (&run_end[..], &next[..], &prob[..]));

    let err = |pairs: &[(i64, f64)]| {
        let mut rows = TransitionRows::new("P", 3, 1).expect("dims");
        rows.push_row("P[0][0]", pairs)
            .expect_err("a bad row")
            .to_string()
    };
    assert_eq!(
        err(&[(0, 0.5)]),
        "P: P[0][0]: probabilities sum to 0.5, expected 1 (within 1e-6)"
    );
    assert_eq!(err(&[(3, 1.0)]), "P: P[0][0]: next state 3 is not in 0..3");
    assert_eq!(
        err(&[(-1, 1.0)]),
        "P: P[0][0]: next state -1 is not in 0..3"
    );
    assert_eq!(
        err(&[(0, 1.5), (1, -0.5)]),
        "P: P[0][0]: probability 1.5 (to state 0) is outside [0, 1]"
    );
    assert_eq!(
        err(&[(0, f64::NAN)]),
        "P: P[0][0]: probability NaN (to state 0) is outside [0, 1]"
    );
    assert!(err(&[]).contains("no next state"));
    let too_many = TransitionRows::new("P", 5_000_000_000, 1)
        .err()
        .expect("too many states");
    assert_eq!(
        too_many.to_string(),
        "P: num_states: 5000000000 is outside 1 to 4294967295"
    );
    assert!(TransitionRows::new("P", 3, 0).is_err());
}

/// The transitions of `text` (an MDP file) read in the compact form and as the plain JSON
/// tree: the same arrays, or the same error.
fn both_forms(text: &str) -> [Result<mdp_transitions::CsrArrays, InputError>; 2] {
    let context = ErrorContext { file: "m.json" };
    let compact = json_transitions::parse_mdp_json(context, text.as_bytes())
        .expect("valid JSON")
        .transitions
        .expect("has transitions");
    let tree = json::parse_json(context, text.as_bytes()).expect("valid JSON");
    let json::JsonValue::Obj(entries) = tree else {
        panic!("an object")
    };
    let (_, value) = entries
        .into_vec()
        .into_iter()
        .find(|(k, _)| k == "transitions")
        .unwrap();
    let plain = json_transitions::Transitions::Json(value);
    [&compact, &plain].map(|t| mdp_transitions::parse_transitions(context, t, 2, 2))
}

#[test]
fn compact_and_plain_transitions_read_alike() {
    let cases = [
        r#"[[[[1, 0.6], [0, 0.4]], [[0, 1]]], [[[1, 0.5], [0, 0.25], [1, 0.25]], [[0, 1.0]]]]"#,
        // Shapes the compact form does not take, first and after pairs it took.
        r#"[[[[1, 0.5, 3]], [[0, 1]]], [[[0, 1]], [[0, 1]]]]"#,
        r#"[[[[1, 0.5], [0, 0.25], [1.0, 0.25]], [[0, 1]]], [[[0, 1]], [[0, 1]]]]"#,
        r#"[[[[1, 0.5], [0, 0.25], "x"], [[0, 1]]], [[[0, 1]], [[0, 1]]]]"#,
        r#"[[[[1, 0.5], [0, "0.5"]], [[0, 1]]], [[[0, 1]], [[0, 1]]]]"#,
        r#"[[[[1, 0.5], [-1, 0.5]], [[0, 1]]], [[[0, 1]], [[0, 1]]]]"#,
        r#"[[[[1, 0.5], [4294967296, 0.5]], [[0, 1]]], [[[0, 1]], [[0, 1]]]]"#,
        // Values the checks refuse in compact lists.
        r#"[[[[1, 0.5], [2, 0.5]], [[0, 1]]], [[[0, 1]], [[0, 1]]]]"#,
        r#"[[[[1, 1.5], [0, -0.5]], [[0, 1]]], [[[0, 1]], [[0, 1]]]]"#,
        r#"[[[[1, 0.5], [0, 0.2]], [[0, 1]]], [[[0, 1]], [[0, 1]]]]"#,
        r#"[[[], [[0, 1]]], [[[0, 1]], [[0, 1]]]]"#,
        // Entries and lists that are not lists, or too few or many.
        r#"[[[[0, 1]], 5], [[[0, 1]], [[0, 1]]]]"#,
        r#"[[[[0, 1]], [[0, 1]]], {}]"#,
        r#"[[[[0, 1]]], [[[0, 1]], [[0, 1]]]]"#,
        r#"[[[[0, 1]], [[0, 1]], [[0, 1]]], [[[0, 1]], [[0, 1]]]]"#,
        r#"[[[[0, 1]], [[0, 1]]]]"#,
        r#"{"a": 1}"#,
        r#"null"#,
    ];
    for t in cases {
        let [compact, plain] = both_forms(&small_with("transitions", t));
        assert_eq!(compact, plain, "{t}");
    }
    let [first, _] = both_forms(&small_with("transitions", cases[0]));
    assert_eq!(first.expect("valid").0, vec![2, 3, 5, 6]);
    let [third, _] = both_forms(&small_with("transitions", cases[3]));
    assert_eq!(third.expect_err("refused").field, "transitions[0][0][2]");
}
