//! The demonstration reader on arbitrary bytes, against one of a few MDPs chosen by the first
//! byte (action names that are words, that are each other's indices, that hold commas or
//! spaces; 300 states): a result or an `InputError`, never a panic. What it accepts is a valid
//! demonstration of that MDP, and what the JSON and CSV writers make of it reads back as the
//! same pairs.

#![no_main]

use std::sync::OnceLock;

use active_irl::io::{
    DEMO_CSV_HEADER, MdpFile, demo_csv_line, demo_to_json_value, parse_demo, parse_mdp,
};
use active_irl_core::Demonstration;
use libfuzzer_sys::fuzz_target;

/// An MDP file with `states` self-looping states and these action names.
fn mdp(states: usize, actions: &[&str], names: bool) -> MdpFile {
    let lists: Vec<String> = (0..states)
        .map(|x| {
            let row = vec![format!("[[{x}, 1.0]]"); actions.len()].join(", ");
            format!("[{row}]")
        })
        .collect();
    let state_names = if names {
        let n: Vec<String> = (0..states).map(|x| format!("\"s{x}\"")).collect();
        format!(", \"state_names\": [{}]", n.join(", "))
    } else {
        String::new()
    };
    let json = format!(
        "{{\"format\": \"active-irl/mdp-v1\", \"gamma\": 0.9, \"actions\": {}, \"num_states\": {states}, \"transitions\": [{}]{state_names}}}",
        serde_json::to_string(actions).expect("names"),
        lists.join(", ")
    );
    parse_mdp("fixture.json", json.as_bytes()).expect("the fixtures are valid MDPs")
}

fn fixtures() -> &'static [MdpFile] {
    static FIXTURES: OnceLock<Vec<MdpFile>> = OnceLock::new();
    FIXTURES.get_or_init(|| {
        vec![
            mdp(4, &["N", "S", "E", "W"], false),
            mdp(3, &["1", "0", "2"], true),
            mdp(2, &["a,b", " c", "", "state", "\u{e9}t\u{e9}"], false),
            mdp(300, &["x"], false),
        ]
    })
}

fuzz_target!(|data: &[u8]| {
    let Some((&pick, bytes)) = data.split_first() else {
        return;
    };
    let fixtures = fixtures();
    let file = &fixtures[pick as usize % fixtures.len()];
    let pairs = match parse_demo("fuzz.demo", bytes, file) {
        Ok(pairs) => pairs,
        Err(e) => {
            // The error names the file and says what is wrong.
            assert!(e.to_string().starts_with("fuzz.demo: ") && !e.message.is_empty());
            return;
        }
    };
    Demonstration::with_dims(file.num_states(), file.num_actions(), &pairs)
        .expect("an accepted demonstration fits its MDP");

    let json = serde_json::to_vec(&demo_to_json_value(&pairs, file)).expect("serialisable");
    let again = parse_demo("again.json", &json, file).unwrap_or_else(|e| {
        panic!(
            "the JSON writer's output does not read back: {e}\n{}",
            String::from_utf8_lossy(&json)
        )
    });
    assert_eq!(again, pairs, "JSON round trip");

    let mut csv = String::from(DEMO_CSV_HEADER);
    for &p in &pairs {
        csv.push_str(&demo_csv_line(p, file));
    }
    let again = parse_demo("again.csv", csv.as_bytes(), file)
        .unwrap_or_else(|e| panic!("the CSV writer's output does not read back: {e}\n{csv}"));
    assert_eq!(again, pairs, "CSV round trip");
});
