//! The host's learner (`active_irl::learner::Learner`) driven by arbitrary calls: a small
//! valid MDP file with a finite reward, arbitrary settings (algorithm, criterion, queries,
//! samples, excluded states, a demonstration that may name states and actions out of range),
//! then a run of `ask`, `tell`, `retract`, `estimate` and `finish` in any order. Every call
//! gives a result or a `LearnerError` with a message, never a panic; an answer to an asked
//! question in range is always taken; the learned policy names an action of each state.

#![no_main]

use active_irl::criteria::CriterionChoice;
use active_irl::io::parse_mdp;
use active_irl::learner::{Algorithm, Learner};
use active_irl_core::Pair;
use active_irl_core::StateId;
use active_irl_fuzz::SmallMdp;
use arbitrary::Arbitrary;
use libfuzzer_sys::fuzz_target;

/// One call on the learner.
#[derive(Arbitrary, Debug)]
enum Call {
    Ask,
    /// Answers the next open question with this action (taken modulo the actions when
    /// `in_range`).
    AnswerNext {
        action: u8,
        in_range: bool,
    },
    /// Tells any pair, asked or not, in range or not.
    Tell {
        state: StateId,
        action: u8,
    },
    Retract,
    Estimate,
    Finish,
}

#[derive(Arbitrary, Debug)]
struct Input {
    mdp: SmallMdp,
    reward: Vec<i8>,
    demo: Vec<(StateId, u8)>,
    mcmc: bool,
    criterion: u8,
    queries: u8,
    samples: u8,
    excluded: Vec<u8>,
    seed: u64,
    calls: Vec<Call>,
}

const CRITERIA: [CriterionChoice; 8] = [
    CriterionChoice::Entropy,
    CriterionChoice::InformationGain,
    CriterionChoice::Var,
    CriterionChoice::ActionGap,
    CriterionChoice::PacEig,
    CriterionChoice::Variance,
    CriterionChoice::Random,
    CriterionChoice::Fresh,
];

/// The MDP file of `input` as `active-irl/mdp-v1` JSON, with a state reward in `[-1, 1]`.
fn mdp_json(input: &Input) -> String {
    let m = input.mdp.build();
    let (s, a) = (m.num_states, m.num_actions);
    let actions: Vec<String> = (0..a).map(|i| format!("\"a{i}\"")).collect();
    let mut states = Vec::with_capacity(s);
    let mut start = 0usize;
    for x in 0..s {
        let mut lists = Vec::with_capacity(a);
        for u in 0..a {
            let end = m.run_end[x * a + u] as usize;
            let pairs: Vec<String> = (start..end)
                .map(|k| format!("[{}, {}]", m.next[k], m.prob[k]))
                .collect();
            lists.push(format!("[{}]", pairs.join(", ")));
            start = end;
        }
        states.push(format!("[{}]", lists.join(", ")));
    }
    let reward: Vec<String> = (0..s)
        .map(|x| {
            format!(
                "{}",
                f32::from(input.reward.get(x).copied().unwrap_or(0)) / 128.0
            )
        })
        .collect();
    format!(
        "{{\"format\": \"active-irl/mdp-v1\", \"gamma\": {}, \"actions\": [{}], \
         \"num_states\": {s}, \"transitions\": [{}], \"reward\": [{}]}}",
        m.gamma,
        actions.join(", "),
        states.join(", "),
        reward.join(", ")
    )
}

fuzz_target!(|input: Input| {
    let Ok(file) = parse_mdp("fuzz.mdp.json", mdp_json(&input).as_bytes()) else {
        return; // a gamma the format refuses
    };
    let (s, a) = (file.num_states(), file.num_actions());
    let demo: Vec<Pair> = input
        .demo
        .iter()
        .take(8)
        .map(|&(state, action)| Pair { state, action })
        .collect();
    let excluded: Vec<usize> = input.excluded.iter().take(4).map(|&x| x as usize).collect();
    let built = Learner::builder(file)
        .demo(demo)
        .algorithm(if input.mcmc {
            Algorithm::Mcmc
        } else {
            Algorithm::Local
        })
        .criterion(CRITERIA[input.criterion as usize % CRITERIA.len()])
        .queries(input.queries as usize % 4)
        .samples(u32::from(input.samples % 6))
        .burn_in(5)
        .thinning(1)
        .exclude_states(&excluded)
        .seed(input.seed)
        .build();
    let mut learner = match built {
        Ok(learner) => learner,
        Err(e) => {
            assert!(!e.to_string().is_empty());
            return;
        }
    };
    for call in input.calls.iter().take(6) {
        let result = match *call {
            Call::Ask => learner.ask().map(|_| ()),
            Call::AnswerNext { action, in_range } => match learner.next_question() {
                Some(state) if in_range => {
                    let r = learner.tell(state, action % a as u8).map(|_| ());
                    assert!(r.is_ok(), "an asked question answered in range: {r:?}");
                    r
                }
                Some(state) => learner.tell(state, action).map(|_| ()),
                None => continue,
            },
            Call::Tell { state, action } => learner.tell(state, action).map(|_| ()),
            Call::Retract => learner.retract().map(|_| ()),
            Call::Estimate => learner.estimate().map(|_| ()),
            Call::Finish => learner.finish().map(|_| ()),
        };
        if let Err(e) = result {
            assert!(!e.to_string().is_empty());
        }
        assert_eq!(learner.policy().len(), s);
        assert!(learner.policy().iter().all(|&u| (u as usize) < a));
    }
});
