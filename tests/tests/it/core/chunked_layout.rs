//! The chunked layout against the CSR layout it is built from, on seeded random MDPs of 1 to
//! 20 next states a row (rows of exactly 4, 5 and 8 among them, self-loops, repeated next
//! states and zero probabilities): value iteration, policy evaluation, the `Q` backup, the
//! Bellman residual and the likelihood gradient give the same bits (values, `Q`, policies,
//! statuses and sweep counts), and the constructor rejects chunks that differ from the rows.

use active_irl_core::StateId;
use active_irl_core::mdp::{CHUNK_WIDTH, chunk_count, fill_chunks};
use active_irl_core::solve::{
    bellman_residual, evaluate_policy, greedy_policy, q_from_values, value_iteration,
};
use active_irl_core::{
    Demonstration, Error, Mdp, Pair, Reward, RewardKind, SolveOptions, Tabular, TabularLikelihood,
    Transitions,
};
use active_irl_tests::WorkspaceBuffers;
use rand_core::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

const OPTIONS: SolveOptions = SolveOptions {
    tolerance: 1e-6,
    max_iterations: 5_000,
};

fn below(rng: &mut Xoshiro256PlusPlus, n: usize) -> usize {
    (rng.next_u64() % n as u64) as usize
}

pub(super) fn unit(rng: &mut Xoshiro256PlusPlus) -> f32 {
    (rng.next_u32() >> 8) as f32 / (1u32 << 24) as f32
}

/// A random MDP's CSR arrays and its chunks.
pub(super) struct Case {
    pub(super) states: usize,
    pub(super) actions: usize,
    pub(super) gamma: f32,
    pub(super) csr: (Vec<u32>, Vec<u16>, Vec<f32>),
    pub(super) chunks: (Vec<u32>, Vec<[u16; CHUNK_WIDTH]>, Vec<[f32; CHUNK_WIDTH]>),
}

impl Case {
    /// Rows of 1-20 pairs (every fifth row 4, 5 or 8 long), a self-loop in about a third,
    /// a repeated next state or a zero probability now and then.
    pub(super) fn new(seed: u64) -> Case {
        Case::with_rows(seed, |rng, (states, _), x, row| {
            let len = match row % 5 {
                0 => [4, 5, 8][below(rng, 3)],
                _ => 1 + below(rng, 20),
            };
            let mut next: Vec<u16> = Vec::with_capacity(len);
            for k in 0..len {
                next.push(match below(rng, 8) {
                    0 if k > 0 => next[k - 1],
                    1 | 2 => x as u16,
                    _ => below(rng, states) as u16,
                });
            }
            next
        })
    }

    /// Rows of at most `max_len` pairs whose next states are their state's: each state's
    /// list drawn once (1 to `max_len` states, a self-loop or a repeat now and then) and
    /// every row of it listing them in that order, with probabilities of its own.
    fn sharing(seed: u64, max_len: usize) -> Case {
        let mut list: (usize, Vec<u16>) = (usize::MAX, vec![]);
        Case::with_rows(seed, move |rng, (states, _), x, _| {
            if list.0 != x {
                let len = 1 + below(rng, max_len);
                let mut next: Vec<u16> = Vec::with_capacity(len);
                for k in 0..len {
                    next.push(match below(rng, 8) {
                        0 if k > 0 => next[k - 1],
                        1 => x as u16,
                        _ => below(rng, states) as u16,
                    });
                }
                list = (x, next);
            }
            list.1.clone()
        })
    }

    /// Rows of 1 to 4 pairs, each with next states of its own (the chunks one a row), over
    /// at least `min_states` states.
    fn one_chunk(seed: u64, min_states: usize) -> Case {
        Case::with_rows_over(seed, min_states, |rng, (states, _), _, _| {
            (0..1 + below(rng, 4))
                .map(|_| below(rng, states) as u16)
                .collect()
        })
    }

    /// A random MDP of 2-31 states and 1-5 actions whose row `row` (of state `x`) has the
    /// next states `next(rng, (states, actions), x, row)`, probabilities in proportion to
    /// weights `0.1 + U(0, 1)`, one of them 0 now and then.
    fn with_rows(
        seed: u64,
        next_of: impl FnMut(&mut Xoshiro256PlusPlus, (usize, usize), usize, usize) -> Vec<u16>,
    ) -> Case {
        Case::with_rows_over(seed, 2, next_of)
    }

    /// [`Case::with_rows`] over `min_states` to `min_states + 29` states.
    fn with_rows_over(
        seed: u64,
        min_states: usize,
        mut next_of: impl FnMut(&mut Xoshiro256PlusPlus, (usize, usize), usize, usize) -> Vec<u16>,
    ) -> Case {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
        let (states, actions) = (min_states + below(&mut rng, 30), 1 + below(&mut rng, 5));
        let (mut run_end, mut next, mut prob) = (vec![], vec![], vec![]);
        for row in 0..states * actions {
            let ys = next_of(&mut rng, (states, actions), row / actions, row);
            let len = ys.len();
            let mut weights: Vec<f32> = (0..len).map(|_| 0.1 + unit(&mut rng)).collect();
            if len > 2 && below(&mut rng, 6) == 0 {
                weights[below(&mut rng, len)] = 0.0;
            }
            let total: f32 = weights.iter().sum();
            next.extend_from_slice(&ys);
            prob.extend(weights.iter().map(|w| w / total));
            run_end.push(next.len() as u32);
        }
        let gamma = 0.5 + 0.45 * unit(&mut rng);
        Case {
            states,
            actions,
            gamma,
            csr: (run_end, next, prob),
            chunks: (vec![], vec![], vec![]),
        }
        .rechunked()
    }

    /// The case with its chunks built anew from its CSR arrays.
    fn rechunked(mut self) -> Case {
        let (run_end, next, prob) = &self.csr;
        let c = chunk_count(run_end);
        let mut chunks = (vec![0; run_end.len()], vec![[0; 4]; c], vec![[0.0; 4]; c]);
        fill_chunks(
            (run_end, next, prob),
            &mut chunks.0,
            &mut chunks.1,
            &mut chunks.2,
        )
        .expect("chunks");
        self.chunks = chunks;
        self
    }

    fn csr(&self) -> Transitions<'_> {
        let (r, n, p) = &self.csr;
        Transitions::new_checked(self.states, self.actions, r, n, p).expect("csr")
    }

    fn chunked(&self) -> Transitions<'_> {
        let (r, n, p) = &self.csr;
        let (e, cn, cp) = &self.chunks;
        Transitions::chunked_checked(self.states, self.actions, (r, n, p), e, cn, cp)
            .expect("chunked")
    }
}

fn bits(v: &[f32]) -> Vec<u32> {
    v.iter().map(|x| x.to_bits()).collect()
}

/// Everything the solvers give on one layout, as bits.
pub(super) fn solve_all(
    case: &Case,
    t: Transitions<'_>,
    r: &[f32],
    kind: RewardKind,
    seed: u64,
) -> String {
    let mdp = Mdp::new_checked(t, case.gamma).unwrap();
    let (s, a) = (case.states, case.actions);
    let reward = Reward::new_checked(&mdp, kind, r).unwrap();
    let (mut v, mut q) = (vec![0.0; s], vec![0.0; s * a]);
    let solved = value_iteration(&mdp, reward, &mut v, &mut q, OPTIONS).unwrap();
    let mut policy = vec![0u8; s];
    greedy_policy(&q, a, &mut policy).unwrap();
    let residual = bellman_residual(&mdp, reward, &v).unwrap();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let other: Vec<u8> = (0..s).map(|_| below(&mut rng, a) as u8).collect();
    let mut ve = vec![0.0; s];
    let evaluated = evaluate_policy(&mdp, reward, &other, &mut ve, OPTIONS).unwrap();
    let mut q2 = vec![0.0; s * a];
    q_from_values(&mdp, reward, &ve, &mut q2).unwrap();
    // The gradient of a tabular reward of `kind` at a demonstration of random pairs.
    let pairs: Vec<Pair> = (0..6)
        .map(|_| Pair {
            state: below(&mut rng, s) as StateId,
            action: below(&mut rng, a) as u8,
        })
        .collect();
    let demo = Demonstration::new_checked(&mdp, &pairs).unwrap();
    let l = TabularLikelihood::new_checked(mdp, Tabular::new(kind, s, a), 3.0).unwrap();
    let mut buffers = WorkspaceBuffers::new(s, a);
    let mut ws = buffers.view(s, a);
    let mut grad = vec![0.0; r.len()];
    let solved_again = l.solve_with_report(r, &mut ws).unwrap();
    let adjoint = l
        .gradient_with_report(r, &mut ws, &demo, &mut grad)
        .unwrap();
    format!(
        "{solved:?} {:?} {:?} {policy:?} {} | {evaluated:?} {:?} {:?} | {solved_again:?} \
         {adjoint:?} {:?} {:?}",
        bits(&v),
        bits(&q),
        residual.to_bits(),
        bits(&ve),
        bits(&q2),
        bits(&grad),
        bits(ws.adjoint()),
    )
}

/// Checks that `case`'s chunked layout solves with the bits of its CSR layout, for a random
/// state and a random state-action reward.
fn assert_solves_as_csr(case: &Case, seed: u64) {
    let (csr, chunked) = (case.csr(), case.chunked());
    assert!(chunked.is_chunked() && !csr.is_chunked() && !chunked.is_padded());
    assert_eq!(chunked.num_nonzeros(), csr.num_nonzeros());
    assert_eq!(chunked.csr(), csr.csr());
    assert_eq!(chunked.num_alike_states(), csr.num_alike_states());
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed ^ 0xabc);
    for kind in [RewardKind::State, RewardKind::StateAction] {
        let r: Vec<f32> = (0..kind.len(case.states, case.actions))
            .map(|_| 2.0 * unit(&mut rng) - 1.0)
            .collect();
        let want = solve_all(case, csr, &r, kind, seed);
        let got = solve_all(case, chunked, &r, kind, seed);
        assert_eq!(want, got, "seed {seed}, {kind:?}");
    }
}

#[test]
fn the_chunked_layout_solves_with_the_bits_of_csr() {
    for seed in 0..300u64 {
        let case = Case::new(seed);
        assert_solves_as_csr(&case, seed);
    }
}

/// Rows that share their state's next states in at most 8 chunks are read once a state, rows
/// of one chunk each with the padded layout's loops, and both solve with the bits of CSR;
/// rows of more than 8 chunks are not taken as shared.
#[test]
fn rows_that_share_next_states_or_take_one_chunk_solve_with_the_bits_of_csr() {
    for seed in 0..100u64 {
        let shared = Case::sharing(seed, 32);
        assert!(shared.chunked().shares_next_states(), "seed {seed}");
        assert!(!shared.csr().shares_next_states());
        assert_solves_as_csr(&shared, seed);
        // Past 256 states the sweeps read the values in place, not from a copy.
        for min_states in [2, 300] {
            assert_solves_as_csr(&Case::one_chunk(seed, min_states), seed);
        }
        let one_shared = Case::sharing(seed, 4);
        assert!(one_shared.chunked().shares_next_states());
        assert_solves_as_csr(&one_shared, seed);
    }
    // Rows of up to 60 pairs: shared in 8 chunks at most.
    let long = (0..50u64)
        .map(|seed| Case::sharing(seed, 60))
        .find(|case| case.csr.0.first().is_some_and(|&end| end > 32))
        .expect("a first row of more than 32 pairs");
    assert!(!long.chunked().shares_next_states());
    assert_solves_as_csr(&long, 7);
    // One row's last next state moved: its state's rows no longer share theirs.
    let mut apart = (0..50u64)
        .map(|seed| Case::sharing(seed, 12))
        .find(|case| case.actions > 1)
        .expect("an MDP of two actions or more");
    assert!(apart.chunked().shares_next_states());
    let states = apart.states as u16;
    let last = apart.csr.1.last_mut().unwrap();
    *last = (*last + 1) % states;
    let apart = apart.rechunked();
    assert!(!apart.chunked().shares_next_states());
    assert_solves_as_csr(&apart, 5);
}

/// A row whose products are all `-0` sums to `+0` in the CSR layout (its sum starts at `+0`),
/// and so in the chunked one, whose rows of one chunk take the padded layout's loops: with
/// every value and reward `-0`, the values stay `-0` only if a row's sum is `-0`.
#[test]
fn a_row_of_negative_zero_products_sums_to_positive_zero_in_every_general_layout() {
    let case = Case::one_chunk(11, 2);
    let (s, a) = (case.states, case.actions);
    for t in [case.csr(), case.chunked()] {
        let mdp = Mdp::new_checked(t, case.gamma).unwrap();
        let r = vec![-0.0f32; s];
        let reward = Reward::new_checked(&mdp, RewardKind::State, &r).unwrap();
        let (mut v, mut q) = (vec![-0.0f32; s], vec![0.0; s * a]);
        value_iteration(&mdp, reward, &mut v, &mut q, OPTIONS).unwrap();
        // `-0 + gamma * (+0)` is `+0`.
        assert!(v.iter().all(|x| x.to_bits() == 0), "{v:?}");
    }
}

#[test]
fn chunks_are_each_rows_pairs_in_order_then_padding() {
    // Rows of 5, 4 and 1 pairs: 2, 1 and 1 chunks.
    let run_end = [5u32, 9, 10];
    let next = [0u16, 1, 2, 0, 1, 2, 2, 0, 1, 0];
    let prob = [0.2f32, 0.2, 0.2, 0.2, 0.2, 0.25, 0.25, 0.25, 0.25, 1.0];
    assert_eq!(chunk_count(&run_end), 4);
    let (mut end, mut n, mut p) = ([0u32; 3], [[9u16; 4]; 4], [[9f32; 4]; 4]);
    fill_chunks((&run_end, &next, &prob), &mut end, &mut n, &mut p).unwrap();
    assert_eq!(end, [2, 3, 4]);
    assert_eq!(n, [[0, 1, 2, 0], [1, 1, 1, 1], [2, 2, 0, 1], [0, 0, 0, 0]]);
    assert_eq!(p[1], [0.2, 0.0, 0.0, 0.0]);
    assert_eq!(p[3], [1.0, 0.0, 0.0, 0.0]);
    let t = Transitions::chunked_checked(3, 1, (&run_end, &next, &prob), &end, &n, &p).unwrap();
    assert_eq!(t.run(0, 0), Some((&next[..5], &prob[..5])));
    // Too few chunks to fill.
    let short = fill_chunks((&run_end, &next, &prob), &mut end, &mut n[..3], &mut p[..3]);
    assert!(matches!(short, Err(Error::Shape { .. })));

    // Chunks that are not the rows' are rejected: a pair moved, a probability changed, a
    // padding probability that is not +0, a padding state out of range, a wrong chunk end.
    let check = |end: &[u32], n: &[[u16; 4]], p: &[[f32; 4]]| {
        Transitions::chunked_checked(3, 1, (&run_end, &next, &prob), end, n, p).map(|_| ())
    };
    let mut bad = n;
    bad[0].swap(0, 1);
    assert!(matches!(check(&end, &bad, &p), Err(Error::Index { .. })));
    let mut bad = p;
    bad[2][0] = 0.3;
    assert!(matches!(
        check(&end, &n, &bad),
        Err(Error::OutOfRange { .. })
    ));
    bad = p;
    bad[1][3] = -0.0;
    assert!(matches!(
        check(&end, &n, &bad),
        Err(Error::OutOfRange { .. })
    ));
    let mut bad = n;
    bad[3][2] = 3;
    assert!(matches!(check(&end, &bad, &p), Err(Error::Index { .. })));
    // Any state in range pads.
    bad[3][2] = 2;
    assert!(check(&end, &bad, &p).is_ok());
    assert!(matches!(
        check(&[1, 3, 4], &n, &p),
        Err(Error::Index { .. })
    ));
    assert!(matches!(
        check(&end, &n[..3], &p[..3]),
        Err(Error::Shape { .. })
    ));
    // The CSR arrays are checked as by `new_checked`.
    let bad_prob = [0.5f32; 10];
    let t = Transitions::chunked_checked(3, 1, (&run_end, &next, &bad_prob), &end, &n, &p);
    assert!(matches!(t, Err(Error::ProbabilitySum { .. })));
}
