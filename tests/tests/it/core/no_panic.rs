//! The core's checked entry points never panic: arbitrary slices, counts and numbers
//! (zero, huge, NaN, infinite, negative, out of range, non-monotone) give `Ok` or `Err`.
//!
//! Where the outcome is easy to predict independently (a reference validator of the CSR
//! rules, the length and finiteness checks), the tests also assert it, and a few specific
//! errors are pinned down, so that a checker that accepts everything would fail.
//!
//! The panics these tests found in the core (since fixed) are kept as regression tests at the
//! end of this file, each with its input; the arbitrary-input tests feed those inputs too
//! (run ends past the nonzeros, a one-cell grid, corrupt storage counts, directly built
//! invalid boxes, zero and overflowing action counts and sizes). Some former inputs can no
//! longer be written: the workspace's buffers and the storage's counts are private, so safe
//! code can neither swap a buffer nor write policy bytes behind `from_slices`'s checks, and
//! sets counts only through `TransitionStorage::fill`, which validates them.

use active_irl::memory::LearnerMemory;
use active_irl_core::active::{ActiveLearner, DemoStore};
use active_irl_core::gradient::{solve_adjoint, state_gradient};
use active_irl_core::map::{MAX_MEMORY, MapBuffers, pairs_len};
use active_irl_core::mdp::{MAX_ACTIONS, MAX_STATES, PROBABILITY_SUM_TOLERANCE};
use active_irl_core::query::Entropy;
use active_irl_core::sampler::{LocalProposal, OffBox};
use active_irl_core::solve;
use active_irl_core::worlds::{Chain, GridWorld, Line, MAX_WORLD_STATES, World};
use active_irl_core::{
    BoltzmannPolicy, BoxPrior, Demonstration, Error, Field, GaussianBumps, Likelihood,
    LikelihoodGradient, Linear, LogPosterior, MapOptions, MapState, Mdp, Pair, Prior, Quadratic,
    Reward, RewardKind, RewardModel, SolveOptions, Tabular, TabularLikelihood, TransitionStorage,
    Transitions, WorkspaceMut,
};
use active_irl_tests::strategies::{
    Corruption, Junk, Len, NearValid, RawTransitions, builders, config, fill, junk, len,
    near_valid, pool, raw_transitions, wild_count, wild_f32,
};
use active_irl_tests::table::{Named, for_each_case};
use active_irl_tests::{WorkspaceBuffers, all_finite, local_inference};
use proptest::prelude::*;
use rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

/// The CSR rules of `Transitions::new_checked`, written out independently.
fn reference_valid(s: usize, a: usize, run_end: &[u32], next: &[u16], prob: &[f32]) -> bool {
    if !(1..=MAX_STATES).contains(&s) || !(1..=MAX_ACTIONS).contains(&a) {
        return false;
    }
    if run_end.len() != s * a {
        return false;
    }
    let nnz = *run_end.last().expect("s * a >= 1") as usize;
    if next.len() != nnz || prob.len() != nnz {
        return false;
    }
    let mut start = 0usize;
    for &end in run_end {
        let end = end as usize;
        // Strictly increasing, up to the last: no run may reach past the nonzeros.
        if end <= start || end > nnz {
            return false;
        }
        let mut sum = 0.0f32;
        for k in start..end {
            if next[k] as usize >= s || !prob[k].is_finite() || !(0.0..=1.0).contains(&prob[k]) {
                return false;
            }
            sum += prob[k];
        }
        if (sum - 1.0).abs() > PROBABILITY_SUM_TOLERANCE {
            return false;
        }
        start = end;
    }
    true
}

/// Checks the accessors of validated transitions.
fn check_transitions(t: &Transitions<'_>, s: usize, a: usize) {
    assert_eq!((t.num_states(), t.num_actions()), (s, a));
    for x in 0..s {
        for b in 0..a {
            let (next, prob) = t.run(x, b).expect("in range");
            assert!(!next.is_empty() && next.len() == prob.len());
            assert!(next.iter().all(|&y| (y as usize) < s));
        }
    }
    assert!(t.run(s, 0).is_none() && t.run(0, a).is_none());
    let (run_end, next, _) = t.csr().expect("a CSR layout");
    assert_eq!(run_end.len(), s * a);
    assert_eq!(t.num_nonzeros(), next.len());
}

/// Throws arbitrary inputs at everything downstream of a valid MDP.
fn exercise_mdp(mdp: &Mdp<'_>, j: &Junk) {
    let (s, a) = (mdp.num_states(), mdp.num_actions());
    let sa = s * a;

    // Reward::new_checked: Ok exactly when the length is right and all entries are finite.
    let kind = if j.kind {
        RewardKind::StateAction
    } else {
        RewardKind::State
    };
    let values = j.buf(0, kind.len(s, a));
    let reward = Reward::new_checked(mdp, kind, &values);
    assert_eq!(
        reward.is_ok(),
        values.len() == kind.len(s, a) && all_finite(&values)
    );
    if values.len() != kind.len(s, a) {
        assert_eq!(
            reward.unwrap_err(),
            Error::Shape {
                field: Field::Reward,
                expected: kind.len(s, a),
                got: values.len(),
            }
        );
    }
    let zeros = vec![0.0f32; kind.len(s, a)];
    let reward = reward.unwrap_or_else(|_| Reward::new_checked(mdp, kind, &zeros).unwrap());
    let _ = Reward::state(mdp, &values);
    let _ = Reward::state_action(mdp, &values);

    // The solvers with buffers of arbitrary lengths and arbitrary options.
    let options = j.options();
    let (mut v, mut q) = (j.buf(1, s), j.buf(3, sa));
    let lengths_ok = v.len() == s && q.len() == sa;
    let v_finite = all_finite(&v);
    let report = solve::value_iteration(mdp, reward, &mut v, &mut q, options);
    assert_eq!(
        report.is_ok(),
        lengths_ok && options.check().is_ok() && v_finite,
        "{report:?}"
    );
    let _ = solve::q_from_values(mdp, reward, &v, &mut q);
    let _ = solve::bellman_residual(mdp, reward, &v);
    let mut policy = j.bytes.clone();
    let _ = solve::greedy_policy(&q, a, &mut policy);
    let _ = solve::greedy_policy(&q, j.num_actions, &mut policy);
    let _ = solve::is_greedy(&q, a, &policy);
    let _ = solve::is_greedy(&q, j.num_actions, &policy);
    let mut v_pi = j.buf(4, s);
    let _ = solve::evaluate_policy(mdp, reward, &policy, &mut v_pi, options);
    let _ = solve::max_abs(&v);
    let _ = solve::stop_threshold(j.tolerance, mdp.gamma());

    // Demonstrations: Ok exactly when every index is in range.
    let pairs = j.pairs();
    let demo = Demonstration::new_checked(mdp, &pairs);
    let in_range = pairs
        .iter()
        .all(|p| (p.state as usize) < s && (p.action as usize) < a);
    assert_eq!(demo.is_ok(), in_range);
    if let Err(e) = demo {
        assert!(
            matches!(e, Error::Index { field, limit, .. }
                if (field == Field::DemoState && limit == s)
                    || (field == Field::DemoAction && limit == a)),
            "{e:?}"
        );
    }
    let no_pairs: [Pair; 0] = [];
    let demo = demo.unwrap_or_else(|_| Demonstration::new_checked(mdp, &no_pairs).unwrap());

    // The Boltzmann policy of an arbitrary table.
    let q_any = j.buf(5, sa);
    let expect_ok = (1..=MAX_ACTIONS).contains(&j.num_actions)
        && !q_any.is_empty()
        && q_any.len().is_multiple_of(j.num_actions)
        && all_finite(&q_any)
        && j.eta.is_finite()
        && j.eta >= 0.0;
    let pi = BoltzmannPolicy::new_checked(&q_any, j.num_actions, j.eta);
    assert_eq!(pi.is_ok(), expect_ok, "{pi:?}");
    for pi in [pi.ok(), BoltzmannPolicy::new_checked(&q, a, j.eta).ok()]
        .into_iter()
        .flatten()
    {
        let _ = pi.log_prob(j.index.0, j.index.1);
        let _ = pi.log_prob(j.index.1, j.index.1);
        let mut out = j.buf(6, pi.num_states() * pi.num_actions());
        let _ = pi.write_probs(&mut out);
        let _ = pi.write_log_probs(&mut out);
        let mut row = j.buf(7, pi.num_actions());
        let _ = pi.write_state_probs(j.index.1, &mut row);
        let _ = pi.write_state_probs(j.index.0, &mut row);
        let _ = pi.log_likelihood(&demo);
        let _ = pi.dloglik_dq(&demo, &mut out);
    }

    // The adjoint solve and the state gradient with arbitrary buffers.
    let (d, mut mu, mut mu_scratch) = (j.buf(8, s), j.buf(9, s), j.buf(10, s));
    let _ = solve_adjoint(mdp, &policy, &d, &mut mu, &mut mu_scratch, options);
    let mut out = j.buf(11, s);
    let r = state_gradient(&q_any, j.num_actions, &mut out);
    assert_eq!(
        r.is_ok(),
        j.num_actions >= 1 && out.len().checked_mul(j.num_actions) == Some(q_any.len())
    );

    // Problems over every reward model, some of the wrong size.
    let (ds, da) = j.dims;
    let dims = [(s, a), (s + ds, a), (s, a + da), (ds, da)];
    let (ms, ma) = dims[(j.index.1 + ds) % dims.len()];
    exercise_problem(mdp, Tabular::new(kind, ms, ma), demo, j);
    let features = j.buf(12, s * (1 + da));
    if let Ok(linear) = Linear::new_checked(&features, ms, 1 + da) {
        exercise_problem(mdp, linear, demo, j);
    }
    let positions = j.buf(13, ms);
    if let Ok(quadratic) = Quadratic::new_checked(&positions) {
        exercise_problem(mdp, quadratic, demo, j);
    }
    let flat = j.buf(14, 2 * ms);
    let points: Vec<[f32; 2]> = flat.chunks_exact(2).map(|c| [c[0], c[1]]).collect();
    if let Ok(bumps) = GaussianBumps::new_checked(&points, j.alpha) {
        exercise_problem(mdp, bumps, demo, j);
    }
}

/// Arbitrary calls on a problem (when its constructor accepts the model).
fn exercise_problem<M: RewardModel + Copy>(
    mdp: &Mdp<'_>,
    model: M,
    demo: Demonstration<'_>,
    j: &Junk,
) {
    let (s, a) = (mdp.num_states(), mdp.num_actions());
    let expected_len = model.kind().len(s, a);
    let problem = TabularLikelihood::new_checked(*mdp, model, j.eta);
    let eta_ok = j.eta.is_finite() && j.eta >= 0.0;
    assert_eq!(
        problem.is_ok(),
        eta_ok && model.reward_len() == expected_len,
        "{:?}",
        problem.err()
    );
    let Ok(problem) = problem else { return };
    let with = problem.with_options(j.options(), j.options());
    assert_eq!(with.is_ok(), j.options().check().is_ok());
    let problem = problem
        .with_options(j.bounded_options(), j.bounded_options())
        .expect("bounded options are valid");

    let p = model.num_params();
    let (ws_s, ws_a) = [(s, a), (s, a), (s, a), (s + 1, a), (s, a + 1), (0, a)][j.index.1 % 6];
    let f32_len = j.lens[15].of(WorkspaceMut::f32_len(ws_s, ws_a));
    let mut floats = vec![0.0f32; f32_len];
    let mut bytes = vec![0u8; WorkspaceMut::u8_len(ws_s)];
    let ws = WorkspaceMut::from_slices(ws_s, ws_a, &mut floats, &mut bytes);
    assert_eq!(ws.is_ok(), f32_len == WorkspaceMut::f32_len(ws_s, ws_a));
    let Ok(mut ws) = ws else { return };
    let dims_ok = (ws_s, ws_a) == (s, a);

    // evaluate: wrong theta lengths and NaN theta are errors with the right facts.
    let theta = j.buf(1, p);
    let mut grad = j.buf(2, p);
    let eval = problem.evaluate(&theta, &mut ws, &demo, Some(&mut grad));
    if dims_ok && theta.len() != p {
        assert_eq!(
            eval,
            Err(Error::Shape {
                field: Field::Theta,
                expected: p,
                got: theta.len(),
            })
        );
    } else if dims_ok && !all_finite(&theta) {
        let at = theta.iter().position(|t| !t.is_finite()).unwrap();
        assert_eq!(
            eval,
            Err(Error::NotFinite {
                field: Field::Theta,
                at,
            })
        );
    } else if !dims_ok {
        assert!(eval.is_err());
    }
    let _ = problem.solve(&theta, &mut ws);
    let _ = problem.solve_with_report(&theta, &mut ws);
    let _ = problem.log_likelihood(&ws, &demo);
    let _ = problem.boltzmann(&ws).map(|pi| pi.num_states());
    let _ = problem.gradient(&theta, &mut ws, &demo, &mut grad);
    let _ = problem.gradient_with_report(&theta, &mut ws, &demo, &mut grad);
    let mut nan_theta = theta.clone();
    if let Some(t) = nan_theta.first_mut() {
        *t = f32::NAN;
        let e = problem.evaluate(&nan_theta, &mut ws, &demo, None);
        assert!(e.is_err());
    }
    // Warm policy iteration near another solution, and the solution's views.
    let mut near_floats = vec![0.0f32; WorkspaceMut::f32_len(ws_s, ws_a)];
    let mut near_bytes = vec![0u8; WorkspaceMut::u8_len(ws_s)];
    if let Ok(near) = WorkspaceMut::from_slices(ws_s, ws_a, &mut near_floats, &mut near_bytes) {
        let _ = problem.solve_near(&theta, &near, &mut ws);
    }
    let mut policy_out = j.buf(3, s * a);
    let _ = problem.write_policy(&ws, &mut policy_out);
    let _ = (problem.reward(&ws).len(), problem.greedy_policy(&ws).len());
    let _ = (ws.values(), ws.q(), ws.policy(), ws.reward());
    let _ = (ws.grad_state_action(), ws.adjoint());
    let (values, adjoint) = (j.buf(4, ws_s), j.buf(8, ws_s));
    for (r, v) in [
        (ws.set_values(&values), &values),
        (ws.set_adjoint(&adjoint), &adjoint),
    ] {
        assert_eq!(r.is_ok(), v.len() == ws_s && all_finite(v), "{r:?}");
    }

    // MAP from arbitrary starts, buffers, priors and options.
    let (lo, hi, which) = j.bounds;
    let lo_v = fill(&[lo, -1.0, lo], j.lens[3].of(p));
    let hi_v = fill(&[hi, 1.0, 2.0], j.lens[4].of(p));
    let prior = if which % 2 == 0 {
        BoxPrior::uniform(lo, hi)
    } else {
        BoxPrior::per_parameter(&lo_v, &hi_v)
    };
    let prior_ok = if which % 2 == 0 {
        lo.is_finite() && hi.is_finite() && lo <= hi
    } else {
        lo_v.len() == hi_v.len()
            && lo_v
                .iter()
                .zip(&hi_v)
                .all(|(l, h)| l.is_finite() && h.is_finite() && l <= h)
    };
    assert_eq!(prior.is_ok(), prior_ok, "{prior:?}");
    // A box the constructors reject can still be built from the public variants, and goes on
    // to the MAP (see `a_directly_built_invalid_box_is_refused_by_the_map`).
    let prior = prior.unwrap_or(if which % 2 == 0 {
        BoxPrior::Uniform { lo, hi }
    } else {
        BoxPrior::PerParameter {
            lo: &lo_v,
            hi: &hi_v,
        }
    });
    let _ = prior.bounds(j.index.0);
    let _ = prior.log_volume(p.min(64));
    let _ = prior.check_params(p);
    let mut probe = theta.clone();
    if prior_ok {
        // `project` and the start are unchecked: they take the box to be valid.
        prior.project(&mut probe);
        let mut jittered = j.buf(9, p);
        prior.jittered_start(&mut Xoshiro256PlusPlus::seed_from_u64(0), &mut jittered);
        let _ = prior.widest_side(p.min(64));
    }
    let _ = prior.contains(&probe);
    let _ = prior.log_density(&probe);
    let mut prior_grad = j.buf(10, p);
    prior.add_gradient(&probe, &mut prior_grad);

    let (mut start, mut map_grad, mut trial) = (j.buf(5, p), j.buf(6, p), j.buf(7, p));
    let start_len = start.len();
    let lengths_ok = prior.check_params(p).is_ok() && map_grad.len() == p && trial.len() == p;
    // The posterior checks the prior once (see `a_directly_built_invalid_box_is_refused_by_the_map`).
    let posterior = LogPosterior::new_checked(&problem, &prior, demo);
    assert_eq!(
        posterior.is_ok(),
        prior.check_params(p).is_ok(),
        "{:?}",
        posterior.as_ref().err()
    );
    let mut spare_floats = vec![0.0f32; WorkspaceMut::f32_len(ws_s, ws_a)];
    let mut spare_bytes = vec![0u8; WorkspaceMut::u8_len(ws_s)];
    let Ok(mut spare) = WorkspaceMut::from_slices(ws_s, ws_a, &mut spare_floats, &mut spare_bytes)
    else {
        return;
    };
    let pairs_want = pairs_len(p, (j.map.memory as usize).min(MAX_MEMORY));
    let mut pairs = vec![0.0f32; j.lens[14].of(pairs_want)];
    let pairs_ok = pairs.len() == pairs_want;
    let map = posterior.and_then(|posterior| {
        let buffers = MapBuffers {
            solution: &mut ws,
            spare: &mut spare,
            theta: &mut start,
            grad: &mut map_grad,
            trial: &mut trial,
            pairs: &mut pairs,
        };
        MapState::new_checked(posterior, j.map, buffers)
    });
    match map {
        Ok(mut state) => {
            assert!(prior.contains(state.theta()));
            for _ in 0..3 {
                if state.step().is_err() {
                    break;
                }
            }
            let _ = state.run(&mut |_: &active_irl_core::map::MapIterate| {});
            let _ = (state.theta(), state.gradient(), state.log_likelihood());
            let _ = (state.iterate(), state.status(), state.solves());
            let _ = (state.solution().policy(), state.cost(), state.iterations());
        }
        Err(e) => {
            if start_len != p && lengths_ok && dims_ok && pairs_ok {
                // The posterior checked the prior; the MAP checks its options first, then
                // theta's length.
                assert!(
                    matches!(
                        e,
                        Error::OutOfRange {
                            field: Field::Option,
                            ..
                        } | Error::Count {
                            field: Field::Option,
                            ..
                        }
                    ) || e
                        == Error::Shape {
                            field: Field::Theta,
                            expected: p,
                            got: start_len,
                        },
                    "{e:?}"
                );
            }
        }
    }
}

/// Runs `Transitions::new_checked` (and, on success, everything downstream) on raw input,
/// run ends above `run_end.last()` included (see `a_run_end_past_the_nonzeros_is_an_error`).
fn transitions_case(raw: &RawTransitions, j: &Junk) {
    let (s, a) = (raw.num_states, raw.num_actions);
    let mut run_end = raw.run_end.clone();
    if raw.fit_rows
        && let Some(rows) = s.checked_mul(a).filter(|&r| (1..=64).contains(&r))
    {
        let fill_with = run_end.last().copied().unwrap_or(1);
        run_end.resize(rows, fill_with);
    }
    if raw.sorted {
        run_end.sort_unstable();
    }
    if raw.cumulative {
        let mut total = 0u32;
        for e in &mut run_end {
            total += 1 + u32::from(*e % 8 == 7);
            *e = total;
        }
    }
    let last = run_end.last().copied().unwrap_or(0);
    let (mut next, mut prob) = (raw.next.clone(), raw.prob.clone());
    if raw.fit_nonzeros && last <= 64 {
        next.resize(last as usize, 0);
        prob.resize(last as usize, 1.0);
    }
    if raw.tidy && (1..=MAX_STATES).contains(&s) {
        prob.iter_mut().for_each(|p| *p = 1.0);
        next.iter_mut().for_each(|y| *y %= s as u16);
    }
    let result = Transitions::new_checked(s, a, &run_end, &next, &prob);
    assert_eq!(
        result.is_ok(),
        reference_valid(s, a, &run_end, &next, &prob),
        "{result:?}"
    );
    match result {
        Ok(t) => {
            check_transitions(&t, s, a);
            let mdp = Mdp::new_checked(t, raw.gamma);
            let gamma_ok = raw.gamma.is_finite() && (0.0..1.0).contains(&raw.gamma);
            assert_eq!(mdp.is_ok(), gamma_ok);
            let mdp = mdp.unwrap_or_else(|_| Mdp::new_checked(t, 0.9).unwrap());
            exercise_mdp(&mdp, j);
        }
        Err(e) => {
            let _ = e.to_string();
            if !(1..=MAX_STATES).contains(&s) {
                assert!(matches!(e, Error::Count { field: Field::NumStates, got, .. } if got == s));
            } else if !(1..=MAX_ACTIONS).contains(&a) {
                assert!(
                    matches!(e, Error::Count { field: Field::NumActions, got, .. } if got == a)
                );
            } else if run_end.len() != s * a {
                assert_eq!(
                    e,
                    Error::Shape {
                        field: Field::RunEnd,
                        expected: s * a,
                        got: run_end.len(),
                    }
                );
            }
        }
    }
}

/// The row (state-action) whose run holds nonzero `k`.
fn row_of(run_end: &[u32], k: usize) -> usize {
    run_end.iter().position(|&e| k < e as usize).unwrap()
}

fn near_valid_case(c: &NearValid, j: &Junk) {
    let m = &c.mdp;
    let (s, a) = (m.num_states, m.num_actions);
    let (mut run_end, mut next, mut prob) = (m.run_end.clone(), m.next.clone(), m.prob.clone());
    let nnz = next.len();
    let rows = s * a;
    let expected = match c.corruption {
        Corruption::None => None,
        Corruption::Prob(k, p) => {
            let k = k % nnz;
            prob[k] = p;
            let row = row_of(&run_end, k);
            if !p.is_finite() {
                Some(Error::NotFinite {
                    field: Field::Probability,
                    at: k,
                })
            } else if !(0.0..=1.0).contains(&p) {
                Some(Error::OutOfRange {
                    field: Field::Probability,
                    at: k,
                    value: p,
                })
            } else {
                let start = if row == 0 {
                    0
                } else {
                    run_end[row - 1] as usize
                };
                let sum: f32 = prob[start..run_end[row] as usize].iter().sum();
                ((sum - 1.0).abs() > PROBABILITY_SUM_TOLERANCE).then_some(Error::ProbabilitySum {
                    state: row / a,
                    action: row % a,
                    sum,
                })
            }
        }
        Corruption::Next(k, y) => {
            let k = k % nnz;
            let y = y.max(s as u16);
            next[k] = y;
            Some(Error::Index {
                field: Field::NextState,
                at: k,
                value: y as usize,
                limit: s,
            })
        }
        Corruption::DropRunEnd => {
            run_end.pop();
            Some(Error::Shape {
                field: Field::RunEnd,
                expected: rows,
                got: rows - 1,
            })
        }
        Corruption::SwapRunEnds(i, k) => {
            // Never the last entry: that would change the nonzero count (a plain Shape error).
            if rows > 2 {
                let (i, k) = (i % (rows - 1), k % (rows - 1));
                run_end.swap(i, k);
            }
            None
        }
        Corruption::EmptyRun(i) => {
            if rows >= 2 {
                let i = i % (rows - 1);
                run_end[i] = if i == 0 { 0 } else { run_end[i - 1] };
                Some(Error::EmptyRun {
                    state: i / a,
                    action: i % a,
                })
            } else {
                None
            }
        }
        Corruption::ExtraNonzero => {
            next.push(0);
            Some(Error::Shape {
                field: Field::NextState,
                expected: nnz,
                got: nnz + 1,
            })
        }
    };
    let result = Transitions::new_checked(s, a, &run_end, &next, &prob);
    match (&c.corruption, expected) {
        (Corruption::SwapRunEnds(..), _) => {
            let monotone = run_end.windows(2).all(|w| w[0] < w[1]);
            assert_eq!(
                result.is_ok(),
                run_end == m.run_end && monotone,
                "{result:?}"
            );
        }
        (_, Some(e)) => assert_eq!(result.unwrap_err(), e),
        (_, None) => assert!(result.is_ok(), "{result:?}"),
    }
    if let Ok(t) = result {
        check_transitions(&t, s, a);
        let mdp =
            Mdp::new_checked(t, m.gamma).unwrap_or_else(|_| Mdp::new_checked(t, 0.5).unwrap());
        exercise_mdp(&mdp, j);
    }
}

proptest! {
    #![proptest_config(config(512))]

    /// Arbitrary CSR input, then everything downstream: never a panic, and `Ok` exactly when
    /// the reference validator says the input is valid. (512 cases: this test also does the
    /// work of the former `transitions_never_panic_on_any_run_end`, its unsteered twin.)
    #[test]
    fn transitions_and_everything_downstream_never_panic(raw in raw_transitions(), j in junk()) {
        transitions_case(&raw, &j);
    }
}

proptest! {
    #![proptest_config(config(256))]

    /// Valid random MDPs with one corruption give the specific error of that corruption; the
    /// valid ones run everything downstream with arbitrary buffers, numbers and options.
    #[test]
    fn near_valid_mdps_give_the_right_error(c in near_valid(), j in junk()) {
        near_valid_case(&c, &j);
    }
}

/// Builds with buffers of the chosen lengths; on success the output is valid CSR.
fn build_with(
    num_states: usize,
    num_actions: usize,
    nnz: usize,
    lens: [Len; 3],
    build: impl FnOnce(&mut [u32], &mut [u16], &mut [f32]) -> Result<usize, Error>,
) {
    if num_states > 4096 {
        // Large models: only the cheap failing shapes (empty buffers).
        // Past the 16-bit builders' limit, the count is refused first.
        let r = build(&mut [], &mut [], &mut []);
        let refused = if num_states > MAX_STATES {
            Field::NumStates
        } else {
            Field::RunEnd
        };
        assert!(
            matches!(r, Err(Error::Shape { field, .. } | Error::Count { field, .. }) if field == refused),
            "{r:?}"
        );
        return;
    }
    let rows = num_states * num_actions;
    let mut run_end = vec![7u32; lens[0].of(rows)];
    let mut next = vec![7u16; lens[1].of(nnz)];
    let mut prob = vec![7.0f32; lens[2].of(nnz)];
    let before = (run_end.clone(), next.clone(), prob.clone());
    match build(&mut run_end, &mut next, &mut prob) {
        Ok(written) => {
            assert_eq!(written, nnz);
            let t = Transitions::new_checked(
                num_states,
                num_actions,
                &run_end,
                &next[..written],
                &prob[..written],
            );
            assert!(t.is_ok(), "builder wrote invalid transitions: {t:?}");
        }
        Err(e) => {
            assert!(matches!(e, Error::Shape { .. }), "{e:?}");
            // A failed build writes nothing.
            assert_eq!((run_end, next, prob), before);
        }
    }
}

proptest! {
    #![proptest_config(config(256))]

    /// GridWorld, Chain and Line constructors with arbitrary sizes and numbers, and their
    /// builders with buffers of the wrong sizes.
    #[test]
    fn builders_never_panic(b in builders()) {
        let (i, k) = b.index;
        match GridWorld::new_checked(b.width, b.height, b.slip) {
            Ok(g) => {
                let s = g.num_states();
                prop_assert!((1..=MAX_WORLD_STATES).contains(&s));
                prop_assert!((0.0..=1.0).contains(&b.slip));
                let _ = (g.state(i, k), g.coords(i), g.chebyshev(i, k), g.step(i, k % 6));
                let _ = (g.width(), g.height(), g.slip(), g.max_nonzeros());
                let nnz = if s <= 4096 { g.num_nonzeros() } else { 0 };
                // A single cell included: see `one_cell_grid_builds_valid_transitions`.
                let build = |r: &mut [u32], n: &mut [u16], p: &mut [f32]| g.build(r, n, p);
                build_with(s, GridWorld::NUM_ACTIONS, nnz, b.lens, build);
                let mut storage = TransitionStorage::<9, 4, 144>::new();
                let r = g.build_into(&mut storage);
                prop_assert_eq!(r.is_ok(), s <= 9, "{:?}", r);
                if r.is_ok() {
                    prop_assert!(storage.transitions().is_ok());
                    prop_assert_eq!(
                        (storage.num_states(), storage.num_nonzeros()),
                        (s, g.num_nonzeros())
                    );
                    // Arbitrary counts over what the build left (a zero nonzero count
                    // included: see `storage_counts_past_the_filled_part_are_refused`):
                    // validated, and an error after the build leaves the storage empty.
                    let r = storage.fill(b.storage_states, |_, _, _| Ok(b.storage_nonzeros));
                    match r {
                        Ok(t) => prop_assert_eq!(
                            (t.num_states(), t.num_nonzeros()),
                            (b.storage_states, b.storage_nonzeros)
                        ),
                        // Too many states for the storage: refused before the build runs.
                        Err(Error::Capacity {
                            field: Field::NumStates,
                            capacity: 9,
                        }) => prop_assert!(b.storage_states > 9),
                        Err(_) => prop_assert_eq!(storage.num_states(), 0),
                    }
                    prop_assert_eq!(storage.transitions().is_ok(), storage.num_states() > 0);
                }
                let mut reward = vec![0.0f32; b.lens[0].of(s)];
                let r = g.goal_reward(i % (s + 2), &mut reward);
                prop_assert_eq!(r.is_ok(), reward.len() == s && i % (s + 2) < s);
            }
            Err(e) => prop_assert!(
                matches!(
                    e,
                    Error::Count { .. } | Error::NotFinite { .. } | Error::OutOfRange { .. }
                ),
                "{:?}",
                e
            ),
        }
        match Chain::new_checked(b.n) {
            Ok(c) => {
                let s = c.num_states();
                let _ = c.step(i, k % 4);
                let build = |r: &mut [u32], n: &mut [u16], p: &mut [f32]| c.build(r, n, p);
                build_with(s, Chain::NUM_ACTIONS, c.max_nonzeros(), b.lens, build);
                let mut storage = TransitionStorage::<8, 2, 16>::new();
                prop_assert_eq!(c.build_into(&mut storage).is_ok(), s <= 8);
            }
            Err(e) => prop_assert_eq!(
                e,
                Error::Count { field: Field::NumStates, min: 2, max: MAX_STATES, got: b.n }
            ),
        }
        match Line::new_checked(b.n, b.lo, b.hi) {
            Ok(line) => {
                let s = line.num_states();
                prop_assert!(b.lo < b.hi);
                let _ = (line.position(i), line.step(i, k % 4), line.lo(), line.hi());
                let mut x = vec![0.0f32; b.lens[1].of(s)];
                let r = line.positions(&mut x);
                prop_assert_eq!(r.is_ok(), x.len() == s);
                if r.is_ok() {
                    prop_assert!(all_finite(&x));
                }
                let mut phi = vec![0.0f32; b.lens[2].of(3 * s)];
                let r = line.quadratic_features(&mut phi);
                prop_assert_eq!(r.is_ok(), phi.len() == 3 * s);
                if r.is_ok() {
                    prop_assert!(all_finite(&phi));
                }
                let build = |r: &mut [u32], n: &mut [u16], p: &mut [f32]| line.build(r, n, p);
                build_with(s, Line::NUM_ACTIONS, line.max_nonzeros(), b.lens, build);
                let mut storage = TransitionStorage::<8, 2, 16>::new();
                let _ = line.build_into(&mut storage);
            }
            Err(e) => prop_assert!(
                matches!(
                    e,
                    Error::Count { .. }
                        | Error::NotFinite { .. }
                        | Error::OutOfRange { .. }
                        | Error::Bounds { .. }
                ),
                "{:?}",
                e
            ),
        }
        let _ = Line::paper().num_states();
    }

    /// Workspaces, reward models and priors built from arbitrary sizes and numbers.
    #[test]
    fn small_constructors_never_panic(
        s in wild_count(MAX_STATES),
        a in wild_count(MAX_ACTIONS),
        float_len in len(),
        byte_len in len(),
        values in pool(),
        p in wild_count(8),
        alpha in wild_f32(),
        (lo, hi) in (wild_f32(), wild_f32()),
        bound_lens in (len(), len()),
    ) {
        // WorkspaceMut::from_slices: Ok exactly at the documented lengths.
        let want = s.checked_mul(a).and_then(|sa| sa.checked_add(s)).and_then(|n| n.checked_mul(4));
        let small = want.filter(|&n| n <= 4096);
        let mut floats = vec![0.0f32; float_len.of(small.unwrap_or(3))];
        let mut bytes = vec![0u8; byte_len.of(if small.is_some() { s } else { 2 })];
        let (f_len, b_len) = (floats.len(), bytes.len());
        let ws = WorkspaceMut::from_slices(s, a, &mut floats, &mut bytes);
        prop_assert_eq!(ws.is_ok(), want == Some(f_len) && b_len == s, "{:?}", ws.err());
        if let Ok(mut ws) = ws {
            ws.reset();
            prop_assert_eq!((ws.num_states(), ws.num_actions()), (s, a));
        }

        // Reward models.
        let features = fill(&values, float_len.of(s.saturating_mul(p).min(4096)));
        let linear = Linear::new_checked(&features, s, p);
        let expect = s >= 1
            && p >= 1
            && s.checked_mul(p) == Some(features.len())
            && all_finite(&features);
        prop_assert_eq!(linear.is_ok(), expect, "{:?}", linear.err());
        if let Ok(m) = linear {
            prop_assert_eq!((m.num_params(), m.reward_len(), m.kind()), (p, s, RewardKind::State));
            let theta = fill(&values, p);
            let mut r = vec![0.0f32; s];
            m.reward(&theta, &mut r);
            let mut g = vec![0.0f32; p];
            m.vjp(&theta, &r, &mut g);
        }
        let positions = fill(&values, float_len.of(s.min(64)));
        let quadratic = Quadratic::new_checked(&positions);
        prop_assert_eq!(quadratic.is_ok(), !positions.is_empty() && all_finite(&positions));
        let points: Vec<[f32; 2]> = positions.chunks_exact(2).map(|c| [c[0], c[1]]).collect();
        let bumps = GaussianBumps::new_checked(&points, alpha);
        prop_assert_eq!(
            bumps.is_ok(),
            !points.is_empty()
                && all_finite(points.as_flattened())
                && alpha.is_finite()
                && alpha > 0.0
        );
        // Sizes that overflow included: see `a_tabular_model_of_an_overflowing_size_does_not_panic`.
        for kind in [RewardKind::State, RewardKind::StateAction] {
            let _ = Tabular::new(kind, s, a).num_params();
        }

        // Priors.
        let uniform = BoxPrior::uniform(lo, hi);
        prop_assert_eq!(uniform.is_ok(), lo.is_finite() && hi.is_finite() && lo <= hi);
        if let Err(e) = uniform {
            // Compared bitwise: the bounds may be NaN.
            prop_assert!(
                matches!(e, Error::Bounds { at: 0, lo: l, hi: h }
                    if l.to_bits() == lo.to_bits() && h.to_bits() == hi.to_bits()),
                "{:?}",
                e
            );
        }
        let lo_v = fill(&[lo, -1.0], bound_lens.0.of(3));
        let hi_v = fill(&[hi, 1.0], bound_lens.1.of(3));
        let per = BoxPrior::per_parameter(&lo_v, &hi_v);
        if lo_v.len() != hi_v.len() {
            prop_assert_eq!(
                per.unwrap_err(),
                Error::Shape { field: Field::Bounds, expected: lo_v.len(), got: hi_v.len() }
            );
        } else if let Ok(prior) = per {
            let mut theta = fill(&values, 3);
            if all_finite(&theta) {
                prior.project(&mut theta);
                prop_assert!(prior.contains(&theta));
            }
            let _ = prior.log_volume(3);
        }
    }
}

// ---- specific errors ---------------------------------------------------------------------

/// The 2-state, 2-action chain of the fixtures: action 0 goes to state 0, action 1 to state 1.
fn chain() -> Transitions<'static> {
    Transitions::new_checked(2, 2, &[1, 2, 3, 4], &[0, 1, 0, 1], &[1.0; 4]).unwrap()
}

fn chain_mdp() -> Mdp<'static> {
    Mdp::new_checked(chain(), 0.9).unwrap()
}

/// One pair demonstrated on the chain.
fn chain_demo() -> Demonstration<'static> {
    Demonstration::new_checked(
        &chain_mdp(),
        &[Pair {
            state: 0,
            action: 1,
        }],
    )
    .unwrap()
}

/// A state-reward problem on the chain, `eta = 1`.
fn chain_problem() -> TabularLikelihood<'static, Tabular> {
    let model = Tabular::new(RewardKind::State, 2, 2);
    TabularLikelihood::new_checked(chain_mdp(), model, 1.0).unwrap()
}

/// A state-reward problem on one state with one action.
fn one_state_problem() -> TabularLikelihood<'static, Tabular> {
    let t = Transitions::new_checked(1, 1, &[1], &[0], &[1.0]).unwrap();
    let mdp = Mdp::new_checked(t, 0.9).unwrap();
    TabularLikelihood::new_checked(mdp, Tabular::new(RewardKind::State, 1, 1), 1.0).unwrap()
}

/// `WorkspaceMut::from_slices` over `floats` and `bytes` zeroes.
fn workspace(s: usize, a: usize, floats: usize, bytes: usize) -> Result<(), Error> {
    let (mut f, mut b) = (vec![0.0f32; floats], vec![0u8; bytes]);
    WorkspaceMut::from_slices(s, a, &mut f, &mut b).map(drop)
}

/// Value iteration on the chain (reward `[0, 1]`) from `start`, with a `q` of `q_len`.
fn chain_solve(mut start: [f32; 2], q_len: usize, options: SolveOptions) -> Result<(), Error> {
    let mdp = chain_mdp();
    let reward = Reward::state(&mdp, &[0.0, 1.0]).unwrap();
    let mut q = vec![0.0f32; q_len];
    solve::value_iteration(&mdp, reward, &mut start, &mut q, options).map(drop)
}

/// Policy evaluation on the chain (reward `[0, 1]`).
fn chain_evaluate_policy(policy: &[u8]) -> Result<(), Error> {
    let mdp = chain_mdp();
    let reward = Reward::state(&mdp, &[0.0, 1.0]).unwrap();
    solve::evaluate_policy(&mdp, reward, policy, &mut [0.0; 2], SolveOptions::DEFAULT).map(drop)
}

/// `chain_problem().evaluate(theta)`, with a gradient of `grad` entries when given.
fn chain_evaluate(theta: &[f32], grad: Option<usize>) -> Result<(), Error> {
    let mut buffers = WorkspaceBuffers::new(2, 2);
    let mut grad = grad.map(|n| vec![0.0f32; n]);
    chain_problem()
        .evaluate(
            theta,
            &mut buffers.view(2, 2),
            &chain_demo(),
            grad.as_deref_mut(),
        )
        .map(drop)
}

/// `MapState::new_checked` on the chain problem from a zero `theta` of `theta_len`.
fn chain_map(prior: BoxPrior<'_>, theta_len: usize) -> Result<(), Error> {
    let problem = chain_problem();
    let (mut buffers, mut spare) = (WorkspaceBuffers::new(2, 2), WorkspaceBuffers::new(2, 2));
    let (mut theta, mut g, mut trial) = (vec![0.0f32; theta_len], [0.0f32; 2], [0.0f32; 2]);
    let (mut ws, mut spare) = (buffers.view(2, 2), spare.view(2, 2));
    let options = MapOptions::DEFAULT;
    let mut pairs = vec![0.0; pairs_len(2, options.memory as usize)];
    let posterior = LogPosterior::new_checked(&problem, &prior, chain_demo())?;
    let buffers = MapBuffers {
        solution: &mut ws,
        spare: &mut spare,
        theta: &mut theta,
        grad: &mut g,
        trial: &mut trial,
        pairs: &mut pairs,
    };
    MapState::new_checked(posterior, options, buffers).map(drop)
}

fn grid2x2() -> GridWorld {
    GridWorld::new_checked(2, 2, 0.1).unwrap()
}

/// The 2x2 grid built into buffers of `run_end` and `next` entries (and 64 probabilities).
fn grid_build(run_end: usize, next: usize) -> Result<(), Error> {
    let (mut r, mut n, mut p) = (vec![0u32; run_end], vec![0u16; next], vec![0f32; 64]);
    grid2x2().build(&mut r, &mut n, &mut p).map(drop)
}

/// The 16-bit build of a `width x height` grid into empty buffers.
fn grid_build_of(width: usize, height: usize) -> Result<(), Error> {
    let grid = GridWorld::new_checked(width, height, 0.1)?;
    grid.build(&mut [], &mut [], &mut []).map(drop)
}

/// What a failing call must return.
enum Want {
    /// Exactly this error.
    Is(Error),
    /// An error this accepts (where a fact is approximate, computed, or not the point).
    Like(fn(&Error) -> bool),
}

/// A call of a checked entry point that must fail, and its error.
struct ErrorCase {
    name: &'static str,
    call: fn() -> Result<(), Error>,
    want: Want,
}

impl Named for ErrorCase {
    fn name(&self) -> &str {
        self.name
    }
}

const fn case(name: &'static str, call: fn() -> Result<(), Error>, want: Want) -> ErrorCase {
    ErrorCase { name, call, want }
}

use Want::{Is, Like};
use {Error as E, Field as F};

#[rustfmt::skip]
const SPECIFIC_ERRORS: &[ErrorCase] = &[
    // Transitions: sums, shapes, counts, runs, next states and probabilities.
    case("run_sums_to_0_7",         || Transitions::new_checked(1, 1, &[2], &[0, 0], &[0.3, 0.4]).map(drop),
         Like(|e| matches!(e, E::ProbabilitySum { state: 0, action: 0, sum } if (sum - 0.7).abs() < 1e-6))),
    // The third state-action of two states x two actions sums to 1.5.
    case("third_run_sums_to_1_5",   || Transitions::new_checked(2, 2, &[1, 2, 4, 5], &[0, 1, 0, 1, 1], &[1.0, 1.0, 0.5, 1.0, 1.0]).map(drop),
         Is(E::ProbabilitySum { state: 1, action: 0, sum: 1.5 })),
    case("run_end_short",           || Transitions::new_checked(2, 2, &[1, 2, 3], &[0, 1, 0], &[1.0; 3]).map(drop),
         Is(E::Shape { field: F::RunEnd, expected: 4, got: 3 })),
    // next and prob must match the last run end.
    case("next_short",              || Transitions::new_checked(1, 2, &[1, 2], &[0], &[1.0]).map(drop),
         Is(E::Shape { field: F::NextState, expected: 2, got: 1 })),
    case("prob_short",              || Transitions::new_checked(1, 2, &[1, 2], &[0, 0], &[1.0]).map(drop),
         Is(E::Shape { field: F::Probability, expected: 2, got: 1 })),
    case("no_states",               || Transitions::new_checked(0, 1, &[], &[], &[]).map(drop),
         Is(E::Count { field: F::NumStates, min: 1, max: MAX_STATES, got: 0 })),
    case("256_actions",             || Transitions::new_checked(1, 256, &[], &[], &[]).map(drop),
         Is(E::Count { field: F::NumActions, min: 1, max: MAX_ACTIONS, got: 256 })),
    case("overflowing_counts",      || Transitions::new_checked(usize::MAX, usize::MAX, &[], &[], &[]).map(drop),
         Like(|e| matches!(e, E::Count { field: F::NumStates, .. }))),
    case("empty_run",               || Transitions::new_checked(2, 1, &[1, 1], &[0], &[1.0]).map(drop),
         Is(E::EmptyRun { state: 1, action: 0 })),
    case("run_ends_decrease",       || Transitions::new_checked(3, 1, &[2, 1, 3], &[0, 0, 0], &[0.5, 0.5, 1.0]).map(drop),
         Is(E::Index { field: F::RunEnd, at: 1, value: 1, limit: 2 })),
    case("next_out_of_range",       || Transitions::new_checked(2, 1, &[1, 2], &[0, 2], &[1.0, 1.0]).map(drop),
         Is(E::Index { field: F::NextState, at: 1, value: 2, limit: 2 })),
    case("prob_nan",                || Transitions::new_checked(1, 1, &[2], &[0, 0], &[f32::NAN, 1.0]).map(drop),
         Is(E::NotFinite { field: F::Probability, at: 0 })),
    case("prob_above_one",          || Transitions::new_checked(1, 1, &[2], &[0, 0], &[1.5, -0.5]).map(drop),
         Is(E::OutOfRange { field: F::Probability, at: 0, value: 1.5 })),
    // MDPs, rewards and demonstrations on the chain.
    case("gamma_1",                 || Mdp::new_checked(chain(), 1.0).map(drop),
         Is(E::OutOfRange { field: F::Gamma, at: 0, value: 1.0 })),
    case("gamma_nan",               || Mdp::new_checked(chain(), f32::NAN).map(drop),
         Is(E::NotFinite { field: F::Gamma, at: 0 })),
    case("reward_long",             || Reward::state(&chain_mdp(), &[0.0; 3]).map(drop),
         Is(E::Shape { field: F::Reward, expected: 2, got: 3 })),
    case("reward_infinite",         || Reward::state_action(&chain_mdp(), &[0.0, 1.0, f32::INFINITY, 0.0]).map(drop),
         Is(E::NotFinite { field: F::Reward, at: 2 })),
    case("demo_state",              || Demonstration::new_checked(&chain_mdp(), &[Pair { state: 0, action: 0 }, Pair { state: 2, action: 0 }]).map(drop),
         Is(E::Index { field: F::DemoState, at: 1, value: 2, limit: 2 })),
    case("demo_action",             || Demonstration::new_checked(&chain_mdp(), &[Pair { state: 1, action: 9 }]).map(drop),
         Is(E::Index { field: F::DemoAction, at: 0, value: 9, limit: 2 })),
    // Workspaces.
    case("workspace_floats_short",  || workspace(2, 2, WorkspaceMut::f32_len(2, 2) - 1, 2),
         Is(E::Shape { field: F::Buffer, expected: 24, got: 23 })),
    case("workspace_policy_short",  || workspace(2, 2, 24, 1),
         Is(E::Shape { field: F::Policy, expected: 2, got: 1 })),
    case("workspace_overflowing",   || workspace(usize::MAX, 2, 24, 2),
         Like(|e| matches!(e, E::Count { .. }))),
    // Value iteration with mismatched buffers and options.
    case("q_short",                 || chain_solve([0.0; 2], 3, SolveOptions::DEFAULT),
         Is(E::Shape { field: F::Q, expected: 4, got: 3 })),
    case("tolerance_0",             || chain_solve([0.0; 2], 4, SolveOptions { tolerance: 0.0, max_iterations: 10 }),
         Is(E::OutOfRange { field: F::Option, at: 0, value: 0.0 })),
    case("start_nan",               || chain_solve([f32::NAN, 0.0], 4, SolveOptions::DEFAULT),
         Is(E::NotFinite { field: F::Values, at: 0 })),
    case("policy_out_of_range",     || chain_evaluate_policy(&[0, 2]),
         Is(E::Index { field: F::Policy, at: 1, value: 2, limit: 2 })),
    // Boltzmann policies.
    case("boltzmann_q_long",        || BoltzmannPolicy::new_checked(&[0.0; 5], 2, 1.0).map(drop),
         Is(E::Shape { field: F::Q, expected: 4, got: 5 })),
    case("boltzmann_eta_negative",  || BoltzmannPolicy::new_checked(&[0.0; 4], 2, -1.0).map(drop),
         Is(E::OutOfRange { field: F::Eta, at: 0, value: -1.0 })),
    case("boltzmann_no_actions",    || BoltzmannPolicy::new_checked(&[0.0; 4], 0, 1.0).map(drop),
         Like(|e| matches!(e, E::Count { field: F::NumActions, got: 0, .. }))),
    // Problems: a model of the wrong size, wrong theta lengths, NaN theta, a short gradient.
    case("model_too_large",         || TabularLikelihood::new_checked(chain_mdp(), Tabular::new(RewardKind::State, 3, 2), 1.0).map(drop),
         Is(E::Shape { field: F::Reward, expected: 2, got: 3 })),
    case("theta_long",              || chain_evaluate(&[0.0; 3], None),
         Is(E::Shape { field: F::Theta, expected: 2, got: 3 })),
    case("theta_nan",               || chain_evaluate(&[0.0, f32::NAN], None),
         Is(E::NotFinite { field: F::Theta, at: 1 })),
    case("gradient_short",          || chain_evaluate(&[0.0, 1.0], Some(1)),
         Is(E::Shape { field: F::Buffer, expected: 2, got: 1 })),
    // MAP with wrong lengths.
    case("map_theta_long",          || chain_map(BoxPrior::uniform(-1.0, 1.0).unwrap(), 3),
         Is(E::Shape { field: F::Theta, expected: 2, got: 3 })),
    case("map_bounds_long",         || chain_map(BoxPrior::per_parameter(&[0.0; 3], &[1.0; 3]).unwrap(), 2),
         Is(E::Shape { field: F::Bounds, expected: 2, got: 3 })),
    // Priors and builders.
    case("uniform_inverted",        || BoxPrior::uniform(1.0, 0.0).map(drop),
         Is(E::Bounds { at: 0, lo: 1.0, hi: 0.0 })),
    case("per_parameter_inverted",  || BoxPrior::per_parameter(&[0.0, 2.0], &[1.0, 1.0]).map(drop),
         Is(E::Bounds { at: 1, lo: 2.0, hi: 1.0 })),
    case("grid_width_0",            || GridWorld::new_checked(0, 3, 0.1).map(drop),
         Is(E::Count { field: F::Grid, min: 1, max: MAX_WORLD_STATES, got: 0 })),
    case("grid_2_32_cells",         || GridWorld::new_checked(65536, 65536, 0.1).map(drop),
         Is(E::Count { field: F::NumStates, min: 1, max: MAX_WORLD_STATES, got: 65536 * 65536 })),
    case("grid_65536_cells_16_bit", || grid_build_of(256, 256),
         Is(E::Count { field: F::NumStates, min: 1, max: MAX_STATES, got: 65536 })),
    case("grid_slip_1_5",           || GridWorld::new_checked(2, 2, 1.5).map(drop),
         Is(E::OutOfRange { field: F::Option, at: 0, value: 1.5 })),
    case("grid_run_end_short",      || grid_build(15, 63),
         Is(E::Shape { field: F::RunEnd, expected: 16, got: 15 })),
    case("grid_next_short",         || grid_build(16, grid2x2().num_nonzeros() - 1),
         Like(|e| matches!(e, E::Shape { field: F::NextState, got, .. } if *got == grid2x2().num_nonzeros() - 1))),
    case("line_empty_interval",     || Line::new_checked(5, 1.0, 1.0).map(drop),
         Is(E::Bounds { at: 0, lo: 1.0, hi: 1.0 })),
    case("chain_of_1",              || Chain::new_checked(1).map(drop),
         Is(E::Count { field: F::NumStates, min: 2, max: MAX_STATES, got: 1 })),
];

#[test]
fn specific_errors_carry_the_facts() {
    for_each_case(SPECIFIC_ERRORS, |c| {
        let e = (c.call)().expect_err("must fail");
        match &c.want {
            Is(want) => assert_eq!(&e, want),
            Like(accepts) => assert!(accepts(&e), "{e:?}"),
        }
    });
}

// ---------------------------------------------------------------------------------------
// Regressions: inputs that made the core panic before it returned an error for them.

/// A run end above `run_end.last()` (the nonzero count that `next` and `prob` are checked
/// against) makes the run loop read `next[3]` of a 3-long slice: `index out of bounds` at
/// `core/src/mdp.rs` (the `next[k]` read in `Transitions::new_checked`), instead of
/// `Error::Index { field: RunEnd, at: 1, value: 3, limit: 5 }`.
#[test]
fn a_run_end_past_the_nonzeros_is_an_error() {
    let r = Transitions::new_checked(1, 2, &[5, 3], &[0, 0, 0], &[0.5, 0.5, 1.0]);
    assert!(r.is_err());
}

/// The same fault through `TransitionStorage::transitions()`: with `num_states` past the
/// filled states the last run end would be an unfilled 0, so `num_nonzeros = 0` would pass the
/// length checks and the first run would read `next[0]` of an empty slice. The counts are set
/// only through `fill`, which must reject them and leave the storage empty.
#[test]
fn storage_counts_past_the_filled_part_are_refused() {
    let g = GridWorld::new_checked(2, 2, 0.1).unwrap();
    let mut storage = TransitionStorage::<9, 4, 144>::new();
    g.build_into(&mut storage).unwrap();
    // The counts are private; `fill` is the one way to set them, and it validates.
    assert!(storage.fill(5, |_, _, _| Ok(0)).is_err());
    assert_eq!((storage.num_states(), storage.num_nonzeros()), (0, 0));
    assert!(storage.transitions().is_err());
}

/// `GridWorld::new_checked(1, 1, slip)` is accepted, but in a single cell all four moves stay
/// put, and `build` sums `(1 - slip) + slip / 3 + slip / 3 + slip / 3` in `f32`: for 279 of
/// the slips `k / 10000` (e.g. `slip = 0.402877`) that is `1.0000001`, so the built transitions
/// fail `Transitions::new_checked` (and `TransitionStorage::transitions`) with
/// `Error::OutOfRange { field: Probability, at: 0, value: 1.0000001 }`. No larger grid showed
/// it over the same slips.
#[test]
fn one_cell_grid_builds_valid_transitions() {
    let g = GridWorld::new_checked(1, 1, 0.402877).unwrap();
    let (mut run_end, mut next, mut prob) = ([0u32; 4], [0u16; 16], [0f32; 16]);
    let nnz = g.build(&mut run_end, &mut next, &mut prob).unwrap();
    let t = Transitions::new_checked(1, 4, &run_end, &next[..nnz], &prob[..nnz]);
    assert!(t.is_ok(), "{t:?}, probabilities {:?}", &prob[..nnz]);
}

/// The box variants are public, so an inverted or NaN box can reach the MAP without
/// `BoxPrior::uniform`/`per_parameter`; `BoxPrior::project` would then call
/// `f32::clamp(lo, hi)`, which panics for `lo > hi` or NaN, and a `PerParameter` box with `hi`
/// shorter than `lo` would panic the same way (`bounds(i)` falls back to `hi = 0`). The MAP
/// takes a `LogPosterior`, whose constructor checks the prior, and the learner checks it too.
#[test]
fn a_directly_built_invalid_box_is_refused_by_the_map() {
    let problem = one_state_problem();
    let no_pairs: [Pair; 0] = [];
    let demo = Demonstration::with_dims(1, 1, &no_pairs).unwrap();
    let boxes = [
        BoxPrior::Uniform { lo: 1.0, hi: 0.0 },
        BoxPrior::Uniform {
            lo: f32::NAN,
            hi: 1.0,
        },
        BoxPrior::PerParameter {
            lo: &[1.0],
            hi: &[],
        },
    ];
    for prior in boxes {
        let (mut buffers, mut spare) = (WorkspaceBuffers::new(1, 1), WorkspaceBuffers::new(1, 1));
        let (mut ws, mut spare) = (buffers.view(1, 1), spare.view(1, 1));
        let (mut theta, mut g, mut trial) = ([0.5f32], [0.0f32], [0.0f32]);
        let mut pairs = vec![0.0; pairs_len(1, MapOptions::DEFAULT.memory as usize)];
        let r = LogPosterior::new_checked(&problem, &prior, demo).and_then(|posterior| {
            let buffers = MapBuffers {
                solution: &mut ws,
                spare: &mut spare,
                theta: &mut theta,
                grad: &mut g,
                trial: &mut trial,
                pairs: &mut pairs,
            };
            MapState::new_checked(posterior, MapOptions::DEFAULT, buffers)
        });
        assert!(
            matches!(
                r,
                Err(Error::Bounds { at: 0, .. }
                    | Error::Shape {
                        field: Field::Bounds,
                        ..
                    })
            ),
            "{prior:?}: {r:?}"
        );
        let mut store = DemoStore::<4>::new();
        let mut memory = LearnerMemory::new(1, 1, 1, 2, 1, 1);
        let buffers = memory.buffers(&[0.5], store.as_mut_view()).unwrap();
        let inference = local_inference(0.1, LocalProposal::UniformBall, OffBox::Clamp, 2);
        let learner = ActiveLearner::new_checked(problem, prior, Entropy, inference, buffers);
        assert!(learner.is_err(), "{prior:?}");
    }
}

/// `WorkspaceMut::from_slices` zeroes the policy bytes, so a gradient before any solve reads
/// a valid policy, not the caller's dirty bytes (an out-of-bounds read in the adjoint, found
/// by this test when the policy was a public field).
#[test]
fn a_gradient_before_any_solve_ignores_dirty_policy_bytes() {
    let problem = one_state_problem();
    let mut floats = vec![0.0f32; WorkspaceMut::f32_len(1, 1)];
    let mut bytes = vec![255u8; 1];
    let mut ws = WorkspaceMut::from_slices(1, 1, &mut floats, &mut bytes).unwrap();
    assert_eq!(ws.policy(), &[0], "from_slices zeroes the policy bytes");
    let mut grad = [0.0f32];
    let no_pairs: [Pair; 0] = [];
    let demo = Demonstration::with_dims(1, 1, &no_pairs).unwrap();
    assert!(problem.gradient(&[0.5], &mut ws, &demo, &mut grad).is_ok());
}

/// `solve::is_greedy(q, 0, policy)` calls `chunks_exact(0)` (`chunk size must be non-zero`);
/// `greedy_policy` checks the same count and returns `Error::Count`.
#[test]
fn is_greedy_is_false_with_zero_actions() {
    assert!(!solve::is_greedy(&[1.0], 0, &[0]));
}

/// `Tabular::new` (infallible) multiplies `num_states * num_actions` unchecked in
/// `RewardKind::len`: `attempt to multiply with overflow` in debug builds (it wraps in
/// release). Its size then fails `TabularLikelihood::new_checked` anyway, so only the panic matters.
#[test]
fn a_tabular_model_of_an_overflowing_size_does_not_panic() {
    let model = Tabular::new(RewardKind::StateAction, usize::MAX, 2);
    let _ = model.num_params();
}

/// `gradient::state_gradient` checks `num_actions != 0` but then computes
/// `out.len() * num_actions` unchecked: `attempt to multiply with overflow`
/// (`core/src/gradient.rs`, in `state_gradient`) in debug builds for a huge count, instead of
/// `Error::Count { field: NumActions, .. }` as `greedy_policy` returns above 255.
#[test]
fn state_gradient_with_a_huge_action_count_is_an_error() {
    let mut out = [0.0f32; 2];
    assert!(state_gradient(&[0.0; 4], usize::MAX, &mut out).is_err());
}
