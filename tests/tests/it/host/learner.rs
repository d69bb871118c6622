//! The host's high-level learner (`active_irl::learner::Learner`): ask, tell and retract,
//! its errors, and the same queries and policy as `active-irl active --json` for the same
//! settings and seed, for both algorithms.

use active_irl::io::{MdpFile, read_mdp};
use active_irl::learner::{Algorithm, Learner, LearnerError};
use active_irl::metrics::TargetScore;
use active_irl_core::Pair;
use active_irl_core::StateId;
use active_irl_core::solve::greedy_policy;
use active_irl_tests::{run_json, run_ok, temp_dir};
use serde_json::{Value, json};

/// A 4 x 4 grid world with a smooth reward, written to `dir` by `active-irl gen`.
fn grid_file(dir: &std::path::Path) -> (String, MdpFile) {
    let out = run_ok(&[
        "gen",
        "gridworld",
        "--width",
        "4",
        "--height",
        "4",
        "--reward",
        "smooth",
        "--seed",
        "2",
    ]);
    let path = dir.join("grid.mdp.json");
    std::fs::write(&path, &out.stdout).expect("write the MDP file");
    let file = read_mdp(&path).expect("read the MDP file");
    (path.display().to_string(), file)
}

/// The greedy policy of the file's own reward: the simulated expert of `--target`.
fn expert_policy(file: &MdpFile) -> Vec<u8> {
    let target = TargetScore::new(file, file.clone(), "target").expect("target");
    let mut policy = vec![0; file.num_states()];
    greedy_policy(target.q(), file.num_actions(), &mut policy).expect("greedy");
    policy
}

fn learner(file: &MdpFile, algorithm: Algorithm) -> Learner {
    Learner::builder(file.clone())
        .demo(vec![Pair {
            state: 0,
            action: 1,
        }])
        .algorithm(algorithm)
        .samples(20)
        .queries(2)
        .seed(3)
        .build()
        .expect("the learner builds")
}

#[test]
fn learner_matches_the_active_command_for_both_algorithms() {
    let dir = temp_dir("host_learner_matches_active");
    let (mdp, file) = grid_file(&dir);
    let demo = dir.join("demo.csv");
    std::fs::write(&demo, "state,action\n0,1\n").expect("demo");
    let expert = expert_policy(&file);
    for (flag, algorithm) in [("1", Algorithm::Mcmc), ("2", Algorithm::Local)] {
        let out = dir.join(format!("answers-{flag}.csv"));
        let cli = run_json(&[
            "active",
            &mdp,
            "--demo",
            &demo.display().to_string(),
            "--algorithm",
            flag,
            "--iterations",
            "3",
            "--queries-per-iter",
            "2",
            "--samples",
            "20",
            "--seed",
            "3",
            "--target",
            &mdp,
            "--out",
            &out.display().to_string(),
            "--json",
        ]);
        let mut learner = learner(&file, algorithm);
        for (i, record) in cli["iterations"]
            .as_array()
            .expect("iterations")
            .iter()
            .enumerate()
        {
            let queries = learner.ask().expect("ask").to_vec();
            assert_eq!(
                json!(queries),
                record["queries"],
                "algorithm {flag}, iteration {i}"
            );
            let mut report = None;
            for &state in &queries {
                report = learner.tell(state, expert[state as usize]).expect("tell");
            }
            let report = report.expect("the last answer completes the batch");
            assert_eq!(json!(report.answers), record["answers"]);
            assert_eq!(json!(report.solves), record["solves"]);
            assert_eq!(json!(report.demo_size), record["demo_size"]);
        }
        // The command reports the final estimate, over every answer.
        learner.finish().expect("finish");
        assert_eq!(json!(learner.policy()), cli["policy"], "algorithm {flag}");
        assert_eq!(json!(learner.theta()), cli["theta"], "algorithm {flag}");
        assert_eq!(json!(learner.solves()), cli["solves"], "algorithm {flag}");
        assert_eq!(json!(learner.demonstration().len()), cli["demo_size"]);
    }
}

#[test]
fn estimate_matches_the_active_command_without_iterations() {
    let dir = temp_dir("host_learner_estimate");
    let (mdp, file) = grid_file(&dir);
    let demo = dir.join("demo.csv");
    std::fs::write(&demo, "state,action\n0,1\n").expect("demo");
    let out = dir.join("answers.csv");
    let cli: Value = run_json(&[
        "active",
        &mdp,
        "--demo",
        &demo.display().to_string(),
        "--algorithm",
        "2",
        "--iterations",
        "0",
        "--queries-per-iter",
        "2",
        "--samples",
        "20",
        "--seed",
        "3",
        "--target",
        &mdp,
        "--out",
        &out.display().to_string(),
        "--json",
    ]);
    let mut learner = learner(&file, Algorithm::Local);
    assert!(matches!(
        learner.posterior(),
        Err(LearnerError::NotEstimated)
    ));
    let posterior = learner.estimate().expect("estimate");
    assert_eq!(posterior.entropy.len(), file.num_states());
    assert_eq!(
        posterior.mean_policy.len(),
        file.num_states() * file.num_actions()
    );
    assert_eq!(
        posterior.acceptance, None,
        "the local sampler has no acceptance"
    );
    assert_eq!(json!(learner.policy()), cli["policy"]);
    assert_eq!(json!(learner.theta()), cli["theta"]);
    assert_eq!(json!(learner.solves()), cli["solves"]);
}

#[test]
fn ask_tell_and_retract_keep_the_batch() {
    let dir = temp_dir("host_learner_batch");
    let (_, file) = grid_file(&dir);
    let mut learner = learner(&file, Algorithm::Local);
    assert!(matches!(
        learner.retract(),
        Err(LearnerError::NothingToRetract)
    ));
    let queries = learner.ask().expect("ask").to_vec();
    assert_eq!(queries.len(), 2);
    assert_ne!(queries[0], queries[1], "distinct states");
    assert_eq!(learner.next_question(), Some(queries[0]));
    assert!(matches!(
        learner.ask(),
        Err(LearnerError::BatchOpen { unanswered: 2 })
    ));
    assert!(matches!(
        learner.estimate(),
        Err(LearnerError::BatchOpen { .. })
    ));
    let other = (0..file.num_states() as StateId)
        .find(|x| !queries.contains(x))
        .expect("a state not asked");
    assert!(matches!(
        learner.tell(other, 0),
        Err(LearnerError::NotAsked { .. })
    ));
    assert_eq!(learner.tell(queries[0], 2).expect("tell"), None);
    assert!(matches!(
        learner.tell(queries[0], 1),
        Err(LearnerError::NotAsked { .. })
    ));
    assert_eq!(
        learner.batch(),
        &[Pair {
            state: queries[0],
            action: 2
        }]
    );
    assert_eq!(learner.next_question(), Some(queries[1]));
    let taken = learner.retract().expect("retract");
    assert_eq!(
        taken,
        Pair {
            state: queries[0],
            action: 2
        }
    );
    assert!(learner.batch().is_empty());
    assert_eq!(learner.next_question(), Some(queries[0]), "asked again");
    assert_eq!(
        learner.demonstration().len(),
        1,
        "nothing told to the core yet"
    );
    assert_eq!(learner.tell(queries[0], 1).expect("tell"), None);
    let report = learner
        .tell(queries[1], 3)
        .expect("tell")
        .expect("batch complete");
    assert_eq!(report.iteration, 1);
    assert_eq!(report.queries, queries);
    assert_eq!(report.answers, vec![1, 3]);
    assert_eq!(learner.demonstration().len(), 3);
    assert_eq!(learner.next_question(), None);
    assert!(matches!(
        learner.retract(),
        Err(LearnerError::NothingToRetract)
    ));
    let posterior = learner.posterior().expect("posterior of the last ask");
    assert_eq!(posterior.scores.len(), file.num_states());
    // With no open batch, a pair joins the demonstration at once.
    assert_eq!(learner.tell(other, 0).expect("tell"), None);
    assert_eq!(learner.demonstration().len(), 4);
}

#[test]
fn a_retracted_answer_leaves_no_trace() {
    let dir = temp_dir("host_learner_retract_trace");
    let (_, file) = grid_file(&dir);
    let (mut direct, mut retracted) = (
        learner(&file, Algorithm::Mcmc),
        learner(&file, Algorithm::Mcmc),
    );
    for _ in 0..2 {
        let queries = direct.ask().expect("ask").to_vec();
        assert_eq!(retracted.ask().expect("ask"), &queries[..]);
        retracted.tell(queries[0], 0).expect("tell");
        retracted.retract().expect("retract");
        for &x in &queries {
            direct.tell(x, 1).expect("tell");
            retracted.tell(x, 1).expect("tell");
        }
    }
    assert_eq!(direct.policy(), retracted.policy());
    assert_eq!(direct.theta(), retracted.theta());
    assert_eq!(direct.demonstration(), retracted.demonstration());
    let acceptance = direct.posterior().expect("posterior").acceptance;
    assert!(
        acceptance.is_some_and(|a| (0.0..=1.0).contains(&a)),
        "{acceptance:?}"
    );
}

#[test]
fn bad_input_is_a_typed_error() {
    let dir = temp_dir("host_learner_errors");
    let (path, file) = grid_file(&dir);
    let (s, a) = (file.num_states(), file.num_actions());
    let mut learner = learner(&file, Algorithm::Local);
    let err = learner
        .tell(s as StateId, 0)
        .expect_err("state out of range");
    assert!(
        matches!(err, LearnerError::StateOutOfRange { state, num_states } if state == s && num_states == s)
    );
    assert!(err.to_string().contains("not in 0.."), "{err}");
    let err = learner.tell(0, a as u8).expect_err("action out of range");
    assert!(matches!(err, LearnerError::ActionOutOfRange { action, .. } if action == a));
    let bad_demo = Learner::builder(file.clone())
        .demo(vec![Pair {
            state: s as StateId,
            action: 0,
        }])
        .build();
    assert!(matches!(
        bad_demo,
        Err(LearnerError::StateOutOfRange { .. })
    ));
    let bad_demo = Learner::builder(file.clone())
        .demo(vec![Pair {
            state: 0,
            action: a as u8,
        }])
        .build();
    assert!(matches!(
        bad_demo,
        Err(LearnerError::ActionOutOfRange { .. })
    ));
    let err = Learner::builder(file.clone())
        .queries(0)
        .build()
        .err()
        .expect("no queries");
    assert!(err.to_string().contains("--queries-per-iter"), "{err}");
    assert_eq!(err.exit_code(), 2);
    let err = Learner::builder(file.clone())
        .samples(0)
        .build()
        .err()
        .expect("no samples");
    assert!(err.to_string().contains("--samples"), "{err}");
    let err = Learner::builder(file.clone())
        .eta(-1.0)
        .build()
        .err()
        .expect("eta < 0");
    assert!(err.to_string().contains("eta"), "{err}");
    let err = Learner::builder(file.clone())
        .bounds(&[1.0, 0.0])
        .build()
        .err()
        .expect("box");
    assert!(matches!(err, LearnerError::Host(_)), "{err:?}");
    let missing = dir.join("missing.mdp.json");
    assert!(matches!(
        Learner::open(&missing),
        Err(LearnerError::Host(_))
    ));
    // An empty demonstration is allowed: the first posterior is the prior's.
    let mut empty = Learner::open(&path)
        .expect("open")
        .samples(10)
        .build()
        .expect("build");
    assert!(empty.demonstration().is_empty());
    let posterior = empty.estimate().expect("the prior's posterior");
    assert_eq!(posterior.entropy.len(), s);
}

#[test]
fn a_learner_can_move_to_another_thread() {
    fn send<T: Send>() {}
    send::<Learner>();
}
