//! The MDP reader on arbitrary bytes: a result or an `InputError`, never a panic. A file it
//! accepts is a valid MDP for the core (its transitions and `gamma` pass the checked
//! constructors, its reward and features are finite), and what the writer makes of it reads
//! back as the same MDP.

#![no_main]

use active_irl::io::{RewardData, parse_mdp};
use active_irl_fuzz::{all_finite, check_transitions};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let file = match parse_mdp("fuzz.json", data) {
        Ok(file) => file,
        Err(e) => {
            // The error names the file and says what is wrong.
            assert!(e.to_string().starts_with("fuzz.json: ") && !e.message.is_empty());
            return;
        }
    };
    let mdp = file.mdp().expect("an accepted file is a valid MDP");
    check_transitions(mdp.transitions());
    assert_eq!(mdp.num_states(), file.num_states());
    assert_eq!(mdp.num_actions(), file.actions().len());
    if let Some(reward) = file.reward() {
        let expected = reward.kind().len(file.num_states(), file.num_actions());
        assert_eq!(reward.values().len(), expected);
        assert!(all_finite(reward.values()), "{reward:?}");
        assert!(matches!(
            reward,
            RewardData::State(_) | RewardData::StateAction(_)
        ));
    }
    if let Some(f) = file.features() {
        assert!(f.num_params >= 1);
        assert_eq!(f.values.len(), file.num_states() * f.num_params);
        assert!(all_finite(&f.values));
    }
    if let Some(names) = file.state_names() {
        assert_eq!(names.len(), file.num_states());
    }
    for x in [0, file.num_states() - 1, file.num_states()] {
        let _ = file.state_name(x);
    }
    for a in 0..=file.num_actions() {
        let name = file.action_name(a);
        if a < file.num_actions() {
            // The names are distinct, so a name finds its own action.
            assert_eq!(file.action_index(&name), Some(a as u8), "{name:?}");
        }
    }

    // The writer's output reads back as the same MDP (probabilities to within rounding:
    // the reader renormalises each list in f64).
    let text = serde_json::to_vec(&file.to_json_value()).expect("serialisable");
    let again = parse_mdp("again.json", &text).unwrap_or_else(|e| {
        panic!(
            "the writer's output does not read back: {e}\n{}",
            String::from_utf8_lossy(&text)
        )
    });
    assert_eq!(again.gamma(), file.gamma());
    assert_eq!(again.actions(), file.actions());
    assert_eq!(again.num_states(), file.num_states());
    let (again_run_end, again_next, again_prob) = again.csr();
    let (run_end, next, prob) = file.csr();
    assert_eq!(again_run_end, run_end);
    assert_eq!(again_next, next);
    for (p, q) in again_prob.iter().zip(prob) {
        assert!((p - q).abs() <= 1e-6, "probability {q} read back as {p}");
    }
    assert_eq!(again.reward(), file.reward());
    assert_eq!(again.features(), file.features());
    assert_eq!(again.grid(), file.grid());
    assert_eq!(again.state_names(), file.state_names());
});
