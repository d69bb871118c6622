//! The core's checked constructors on arbitrary slices and counts: each returns a value or a
//! typed error, never panics; what they accept keeps its promises (valid transitions, a
//! demonstration in range, buffers of the stated lengths, a box, a probability table).

#![no_main]

use active_irl_core::StateId;
use active_irl_core::mdp::{PADDED_WIDTH, PaddedStorage};
use active_irl_core::sizing::LoopSizing;
use active_irl_core::summary::PosteriorSummary;
use active_irl_core::worlds::{Chain, GridWorld, Line, World};
use active_irl_core::{
    BoltzmannPolicy, BoxPrior, Demonstration, Pair, Prior, TransitionStorage, Transitions,
    WorkspaceMut,
};
use active_irl_fuzz::{all_finite, check_transitions, ok_or_shown};
use arbitrary::Arbitrary;
use libfuzzer_sys::fuzz_target;

/// The storages' capacities.
const S: usize = 9;
const A: usize = 4;
const NNZ: usize = 40;

/// A count: usually small, sometimes anything.
#[derive(Arbitrary, Debug, Clone, Copy)]
enum Count {
    Small(u8),
    Any(usize),
}

impl Count {
    fn get(self) -> usize {
        match self {
            Count::Small(n) => n as usize % 17,
            Count::Any(n) => n,
        }
    }
}

#[derive(Arbitrary, Debug)]
enum Case {
    Csr {
        states: Count,
        actions: Count,
        run_end: Vec<u32>,
        next: Vec<u16>,
        prob: Vec<f32>,
    },
    Padded {
        states: Count,
        actions: Count,
        next: Vec<[u16; PADDED_WIDTH]>,
        prob: Vec<[f32; PADDED_WIDTH]>,
    },
    Demo {
        states: Count,
        actions: Count,
        pairs: Vec<(StateId, u8)>,
        fits: (Count, Count),
    },
    Workspace {
        states: Count,
        actions: Count,
        floats: u16,
        bytes: u16,
        values: Vec<f32>,
    },
    Box {
        lo: Vec<f32>,
        hi: Vec<f32>,
        uniform: (f32, f32),
        params: Count,
        theta: Vec<f32>,
    },
    Summary {
        states: Count,
        actions: Count,
        bins: Count,
        reward_len: Count,
        extra: i8,
    },
    Boltzmann {
        q: Vec<f32>,
        actions: Count,
        eta: f32,
        x: Count,
        a: Count,
    },
    Storage {
        states: Count,
        written: Count,
        run_end: Vec<u32>,
        next: Vec<u16>,
        prob: Vec<f32>,
        padded: bool,
    },
    Grid {
        width: Count,
        height: Count,
        slip: f32,
        lens: (u16, u16, u16),
    },
    Chain {
        states: Count,
        lens: (u16, u16, u16),
    },
    Line {
        states: Count,
        lo: f32,
        hi: f32,
        lens: (u16, u16, u16),
    },
    LearnerStorage {
        plan: PlanSizes,
    },
}

/// The sizes of a `LoopSizing`: the storage's own plan, or fuzzed ones.
#[derive(Arbitrary, Debug)]
enum PlanSizes {
    Storage,
    Fuzzed {
        states: Count,
        actions: Count,
        params: Count,
        reward_len: Count,
        bins: Count,
        queries: Count,
        demo_capacity: Count,
        map_memory: u8,
    },
}

/// The plan of the fuzzed learner storage: a tabular state reward on `S` states and `A`
/// actions, 2 queries, room for 8 pairs.
const STORAGE_PLAN: LoopSizing = LoopSizing {
    queries: 2,
    ..LoopSizing::new(S, A, NNZ, S, 8)
};

fuzz_target!(|case: Case| run(case));

fn run(case: Case) {
    match case {
        Case::Csr {
            states,
            actions,
            run_end,
            next,
            prob,
        } => csr(states, actions, run_end, next, prob),
        Case::Padded {
            states,
            actions,
            next,
            prob,
        } => padded(states, actions, next, prob),
        Case::Demo {
            states,
            actions,
            pairs,
            fits,
        } => demo(states, actions, pairs, fits),
        Case::Workspace {
            states,
            actions,
            floats,
            bytes,
            values,
        } => workspace(states, actions, floats, bytes, values),
        Case::Box {
            lo,
            hi,
            uniform,
            params,
            theta,
        } => box_prior(lo, hi, uniform, params, theta),
        Case::Summary {
            states,
            actions,
            bins,
            reward_len,
            extra,
        } => summary(states, actions, bins, reward_len, extra),
        Case::Boltzmann {
            q,
            actions,
            eta,
            x,
            a,
        } => boltzmann(q, actions, eta, x, a),
        Case::Storage {
            states,
            written,
            run_end,
            next,
            prob,
            padded,
        } => transition_storage(states, written, run_end, next, prob, padded),
        Case::Grid {
            width,
            height,
            slip,
            lens,
        } => grid(width, height, slip, lens),
        Case::Chain { states, lens } => chain(states, lens),
        Case::Line {
            states,
            lo,
            hi,
            lens,
        } => line(states, lo, hi, lens),
        Case::LearnerStorage { plan } => learner_storage(plan),
    }
}

/// CSR transitions: what `new_checked` accepts is valid.
fn csr(states: Count, actions: Count, run_end: Vec<u32>, next: Vec<u16>, prob: Vec<f32>) {
    if let Some(t) = ok_or_shown(Transitions::new_checked(
        states.get(),
        actions.get(),
        &run_end,
        &next,
        &prob,
    )) {
        check_transitions(&t);
        assert_eq!(t.num_nonzeros(), next.len());
        assert!(t.csr().is_some() && t.padded().is_none() && !t.is_padded());
    }
}

/// Padded transitions: what `padded_checked` accepts is valid.
fn padded(
    states: Count,
    actions: Count,
    next: Vec<[u16; PADDED_WIDTH]>,
    prob: Vec<[f32; PADDED_WIDTH]>,
) {
    if let Some(t) = ok_or_shown(Transitions::padded_checked(
        states.get(),
        actions.get(),
        &next,
        &prob,
    )) {
        check_transitions(&t);
        assert!(t.is_padded() && t.csr().is_none());
    }
}

/// A demonstration: accepted exactly when every pair is in range.
fn demo(states: Count, actions: Count, pairs: Vec<(StateId, u8)>, fits: (Count, Count)) {
    let pairs: Vec<Pair> = pairs
        .into_iter()
        .map(|(state, action)| Pair { state, action })
        .collect();
    let (s, a) = (states.get(), actions.get());
    let ok = pairs
        .iter()
        .all(|p| (p.state as usize) < s && (p.action as usize) < a);
    let demo = Demonstration::with_dims(s, a, &pairs);
    assert_eq!(demo.is_ok(), ok, "{demo:?}");
    if let Ok(d) = demo {
        assert_eq!(d.len(), pairs.len());
        let (fs, fa) = (fits.0.get(), fits.1.get());
        assert_eq!(d.check_fits(fs, fa).is_ok(), s <= fs && a <= fa);
    }
}

/// A workspace over buffers of fuzzed lengths: made exactly when they are the right ones.
fn workspace(states: Count, actions: Count, floats: u16, bytes: u16, values: Vec<f32>) {
    let (s, a) = (states.get(), actions.get());
    let mut f = vec![1.5f32; floats as usize];
    let mut b = vec![7u8; bytes as usize];
    let lengths_ok = f.len() == WorkspaceMut::f32_len(s, a) && b.len() == WorkspaceMut::u8_len(s);
    let made = WorkspaceMut::from_slices(s, a, &mut f, &mut b);
    assert!(
        made.is_ok() || !lengths_ok || s.checked_mul(a).is_none(),
        "{made:?}"
    );
    if let Ok(mut ws) = made {
        assert!(lengths_ok);
        assert_eq!((ws.num_states(), ws.num_actions()), (s, a));
        assert_eq!(ws.values().len(), s);
        assert_eq!(ws.q().len(), s * a);
        assert!(ws.policy().iter().all(|&p| (p as usize) < a.max(1)));
        let set = ws.set_values(&values);
        assert_eq!(set.is_ok(), values.len() == s && all_finite(&values));
        let _ = ws.set_adjoint(&values);
        ws.reborrow().reset();
        assert!(ws.values().iter().all(|&v| v == 0.0));
    }
    // The const lengths never overflow (they saturate).
    let _ = (WorkspaceMut::f32_len(s, a), WorkspaceMut::u8_len(s));
}

/// The box priors: a projected or jittered point is inside the box.
fn box_prior(lo: Vec<f32>, hi: Vec<f32>, uniform: (f32, f32), params: Count, theta: Vec<f32>) {
    let p = params.get();
    for prior in [
        BoxPrior::per_parameter(&lo, &hi),
        BoxPrior::uniform(uniform.0, uniform.1),
        Ok(BoxPrior::PerParameter { lo: &lo, hi: &hi }),
        Ok(BoxPrior::Uniform {
            lo: uniform.0,
            hi: uniform.1,
        }),
    ]
    .into_iter()
    .flatten()
    {
        let checked = prior.check_params(p).is_ok();
        let _ = prior.log_volume(p.min(64));
        let mut t = theta.clone();
        let _ = (prior.contains(&t), prior.log_density(&t), prior.bounds(p));
        let mut g = vec![0.0; t.len()];
        prior.add_gradient(&t, &mut g);
        if checked {
            prior.project(&mut t);
            if all_finite(&theta) && t.len() <= p.max(1) {
                assert!(prior.contains(&t), "projected {theta:?} to {t:?}");
            }
            let mut rng =
                <rand_xoshiro::Xoshiro256PlusPlus as rand_core::SeedableRng>::seed_from_u64(1);
            prior.jittered_start(&mut rng, &mut t);
            if t.len() <= p {
                assert!(prior.contains(&t), "jittered start {t:?} outside the box");
            }
            let _ = prior.widest_side(p.min(64));
        }
    }
}

/// A summary over a buffer of about the required length: one sample has no entropy.
fn summary(states: Count, actions: Count, bins: Count, reward_len: Count, extra: i8) {
    let (s, a, k, r) = (states.get(), actions.get(), bins.get(), reward_len.get());
    let len = PosteriorSummary::required_len(s, a, k, r);
    let len = len.saturating_add_signed(extra as isize);
    if len > 1 << 16 {
        return;
    }
    let mut buffer = vec![0.0f32; len];
    if let Ok(mut summary) = PosteriorSummary::new_checked(s, a, k, r, &mut buffer) {
        assert_eq!((summary.num_states(), summary.num_actions()), (s, a));
        let policy = vec![1.0 / a as f32; s * a];
        let reward = vec![0.5; r];
        summary.add(&policy, &reward).expect("a valid sample");
        let mut h = vec![0.0; s];
        summary.mean_entropy(&mut h).expect("one sample");
        assert!(
            h.iter().all(|&v| v == 0.0),
            "one sample has no entropy: {h:?}"
        );
    }
}

/// A Boltzmann policy: its probability table has rows in `[0, 1]` that sum to one.
fn boltzmann(q: Vec<f32>, actions: Count, eta: f32, x: Count, a: Count) {
    let Some(pi) = ok_or_shown(BoltzmannPolicy::new_checked(&q, actions.get(), eta)) else {
        return;
    };
    let (s, n) = (pi.num_states(), pi.num_actions());
    assert_eq!(s * n, q.len());
    let _ = pi.log_prob(x.get(), a.get());
    let mut out = vec![0.0; q.len()];
    pi.write_log_probs(&mut out).expect("the right length");
    pi.write_probs(&mut out).expect("the right length");
    // A probability table: each row in [0, 1], summing to one.
    for row in out.chunks(n) {
        let sum: f32 = row.iter().sum();
        assert!(row.iter().all(|p| (0.0..=1.0).contains(p)), "{row:?}");
        assert!((sum - 1.0).abs() < 1e-3, "row sums to {sum}: {row:?}");
    }
    let mut row = vec![0.0; n];
    let _ = pi.write_state_probs(x.get(), &mut row);
}

/// The owned transition storages, filled with fuzzed rows: what they give is valid.
fn transition_storage(
    states: Count,
    written: Count,
    run_end: Vec<u32>,
    next: Vec<u16>,
    prob: Vec<f32>,
    padded: bool,
) {
    if padded {
        let mut storage = PaddedStorage::<S, A>::new();
        let r = storage.fill(states.get(), |n, p| {
            for (row, src) in n.iter_mut().zip(next.chunks(PADDED_WIDTH)) {
                for (d, &v) in row.iter_mut().zip(src) {
                    *d = v;
                }
            }
            for (row, src) in p.iter_mut().zip(prob.chunks(PADDED_WIDTH)) {
                for (d, &v) in row.iter_mut().zip(src) {
                    *d = v;
                }
            }
            Ok(())
        });
        if let Ok(t) = r {
            check_transitions(&t);
        }
        let _ = storage.transitions().map(|t| check_transitions(&t));
    } else {
        let mut storage = TransitionStorage::<S, A, NNZ>::new();
        let r = storage.fill(states.get(), |e, n, p| {
            for (d, &v) in e.iter_mut().zip(&run_end) {
                *d = v;
            }
            for (d, &v) in n.iter_mut().zip(&next) {
                *d = v;
            }
            for (d, &v) in p.iter_mut().zip(&prob) {
                *d = v;
            }
            Ok(written.get())
        });
        if let Ok(t) = r {
            check_transitions(&t);
        }
        let _ = storage.transitions().map(|t| check_transitions(&t));
        let _ = (storage.num_states(), storage.num_nonzeros());
    }
}

/// A grid world, built every way.
fn grid(width: Count, height: Count, slip: f32, lens: (u16, u16, u16)) {
    if let Some(grid) = ok_or_shown(GridWorld::new_checked(width.get(), height.get(), slip)) {
        let n = grid.num_states();
        let _ = grid.chebyshev(0, n - 1);
        let _ = grid.coords(n);
        let mut goal = vec![0.0; n.min(1 << 12)];
        let _ = grid.goal_reward(n / 2, &mut goal);
        exercise_world(&grid, lens);
    }
}

/// A chain, built every way.
fn chain(states: Count, lens: (u16, u16, u16)) {
    if let Ok(chain) = Chain::new_checked(states.get()) {
        exercise_world(&chain, lens);
    }
}

/// The paper's line: finite positions and features, built every way.
fn line(states: Count, lo: f32, hi: f32, lens: (u16, u16, u16)) {
    if let Some(line) = ok_or_shown(Line::new_checked(states.get(), lo, hi)) {
        let n = line.num_states();
        if n <= 1 << 12 {
            let mut x = vec![0.0; n];
            line.positions(&mut x).expect("the right length");
            assert!(all_finite(&x));
            let mut f = vec![0.0; 3 * n];
            line.quadratic_features(&mut f).expect("the right length");
            assert!(all_finite(&f), "{f:?}");
        }
        let _ = line.position(n - 1);
        exercise_world(&line, lens);
    }
}

/// The learner storage lent against a plan: lent exactly when the plan gives its sizes (and
/// the summary takes the plan's bins), with buffers of those sizes and an empty
/// demonstration each time.
fn learner_storage(plan: PlanSizes) {
    let plan = match plan {
        PlanSizes::Storage => STORAGE_PLAN,
        PlanSizes::Fuzzed {
            states,
            actions,
            params,
            reward_len,
            bins,
            queries,
            demo_capacity,
            map_memory,
        } => LoopSizing {
            reward_len: reward_len.get(),
            bins: bins.get(),
            queries: queries.get(),
            map_memory: map_memory as usize,
            ..LoopSizing::new(
                states.get(),
                actions.get(),
                0,
                params.get(),
                demo_capacity.get(),
            )
        },
    };
    let mut storage = Box::new(<active_irl_core::learner_storage!(STORAGE_PLAN)>::new());
    let sizes = |p: &LoopSizing| {
        [
            p.states,
            p.actions,
            p.params,
            p.summary_len(),
            p.map_pairs_len(),
            p.queries,
            p.demo_capacity,
        ]
    };
    let same = sizes(&plan) == sizes(&STORAGE_PLAN);
    let lent = storage.lend(&plan);
    assert!(same || lent.is_err(), "lent against {plan:?}");
    if plan == STORAGE_PLAN {
        assert!(lent.is_ok(), "{lent:?}");
    }
    let Ok(buffers) = lent else {
        return;
    };
    let posterior = &buffers.posterior;
    assert_eq!((posterior.theta.len(), posterior.grad.len()), (S, S));
    assert_eq!(posterior.map_pairs.len(), STORAGE_PLAN.map_pairs_len());
    assert_eq!(posterior.summary.num_states(), S);
    assert_eq!(buffers.mean_policy.len(), S * A);
    assert_eq!(buffers.queries.len(), STORAGE_PLAN.queries);
    assert!(buffers.demonstration.is_empty());
    let _ = buffers.demonstration.push(Pair {
        state: 0,
        action: 0,
    });
    let again = storage.lend(&plan).expect("the same plan");
    assert!(
        again.demonstration.is_empty(),
        "a lend empties the demonstration"
    );
}

/// Builds a world into buffers of the fuzzed lengths (the right ones when they are too large
/// to allocate), and into the storages: every success is a valid MDP.
fn exercise_world(world: &impl World, (run_end, nnz, rows): (u16, u16, u16)) {
    let (s, a) = (world.num_states(), world.num_actions());
    if s * a > 1 << 12 {
        return;
    }
    let pick = |fuzzed: u16, right: usize| {
        if fuzzed.is_multiple_of(4) {
            right
        } else {
            fuzzed as usize % (2 * right + 2)
        }
    };
    let need = world.num_nonzeros();
    assert!(need <= world.max_nonzeros());
    let mut e = vec![0u32; pick(run_end, s * a)];
    let mut n = vec![0u16; pick(nnz, need)];
    let mut p = vec![0f32; n.len()];
    if let Ok(written) = world.build(&mut e, &mut n, &mut p) {
        assert_eq!(written, need);
        let t = Transitions::new_checked(s, a, &e, &n[..written], &p[..written])
            .expect("a world builds valid transitions");
        check_transitions(&t);
    }
    let mut pn = vec![[0u16; PADDED_WIDTH]; pick(rows, s * a)];
    let mut pp = vec![[0f32; PADDED_WIDTH]; pn.len()];
    if world.build_padded(&mut pn, &mut pp).is_ok() {
        let t = Transitions::padded_checked(s, a, &pn, &pp)
            .expect("a world builds valid padded transitions");
        check_transitions(&t);
    }
    let mut storage = TransitionStorage::<S, A, NNZ>::new();
    if let Ok(t) = world.build_into(&mut storage) {
        check_transitions(&t);
    }
    let mut storage2 = TransitionStorage::<S, 2, NNZ>::new();
    if let Ok(t) = world.build_into(&mut storage2) {
        check_transitions(&t);
    }
    let mut padded = PaddedStorage::<S, A>::new();
    if let Ok(t) = world.build_into_padded(&mut padded) {
        check_transitions(&t);
    }
    for x in [0, s - 1, s] {
        for b in [0, a - 1, a] {
            let run = world.successors(x, b);
            let _ = (world.step(x, b), run.len());
        }
    }
}
