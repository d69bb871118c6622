//! The wide layouts (32-bit next states, the core's feature `wide-states`) against the
//! 16-bit ones: the same bits from every solver on seeded random CSR MDPs and on grid worlds
//! in both the CSR and the padded layouts, the limits of each constructor, and a grid past
//! 65,535 states solved in both wide layouts to its certificate.

use active_irl_core::mdp::{MAX_STATES, MAX_WIDE_STATES, PADDED_WIDTH};
use active_irl_core::solve::{bellman_residual, greedy_policy, value_iteration};
use active_irl_core::worlds::{GridWorld, World};
use active_irl_core::{Error, Field, Mdp, Reward, RewardKind, SolveOptions, Transitions};
use rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

use super::chunked_layout::{Case, solve_all, unit};

/// A grid world's four layouts: 16- and 32-bit, CSR and padded.
struct GridLayouts {
    states: usize,
    csr: (Vec<u32>, Vec<u16>, Vec<f32>),
    wide_csr: (Vec<u32>, Vec<u32>, Vec<f32>),
    padded: (Vec<[u16; PADDED_WIDTH]>, Vec<[f32; PADDED_WIDTH]>),
    wide_padded: (Vec<[u32; PADDED_WIDTH]>, Vec<[f32; PADDED_WIDTH]>),
}

impl GridLayouts {
    /// The layouts of `grid`; the 16-bit ones empty past their limit.
    fn new(grid: &GridWorld) -> GridLayouts {
        let (s, rows, nnz) = (
            grid.num_states(),
            grid.num_states() * 4,
            grid.num_nonzeros(),
        );
        let narrow = s <= MAX_STATES;
        let (rows16, nnz16) = if narrow { (rows, nnz) } else { (0, 0) };
        let mut csr = (vec![0; rows16], vec![0; nnz16], vec![0.0; nnz16]);
        let mut padded = (vec![[0; 4]; rows16], vec![[0.0; 4]; rows16]);
        if narrow {
            grid.build(&mut csr.0, &mut csr.1, &mut csr.2).unwrap();
            grid.build_padded(&mut padded.0, &mut padded.1).unwrap();
        }
        let mut wide_csr = (vec![0; rows], vec![0; nnz], vec![0.0; nnz]);
        grid.build_wide(&mut wide_csr.0, &mut wide_csr.1, &mut wide_csr.2)
            .unwrap();
        let mut wide_padded = (vec![[0; 4]; rows], vec![[0.0; 4]; rows]);
        grid.build_wide_padded(&mut wide_padded.0, &mut wide_padded.1)
            .unwrap();
        GridLayouts {
            states: s,
            csr,
            wide_csr,
            padded,
            wide_padded,
        }
    }

    /// The four, 16-bit CSR first.
    fn all(&self) -> [Transitions<'_>; 4] {
        let s = self.states;
        let (r, n, p) = &self.csr;
        let (wr, wn, wp) = &self.wide_csr;
        [
            Transitions::new_checked(s, 4, r, n, p).unwrap(),
            Transitions::wide_checked(s, 4, wr, wn, wp).unwrap(),
            Transitions::padded_checked(s, 4, &self.padded.0, &self.padded.1).unwrap(),
            Transitions::wide_padded_checked(s, 4, &self.wide_padded.0, &self.wide_padded.1)
                .unwrap(),
        ]
    }
}

/// The wide CSR layout of a random case's CSR arrays.
fn widened(case: &Case) -> Vec<u32> {
    case.csr.1.iter().map(|&y| u32::from(y)).collect()
}

#[test]
fn the_wide_csr_layout_solves_with_the_bits_of_the_16_bit_one() {
    for seed in 0..200u64 {
        let case = Case::new(seed);
        let (r, n, p) = &case.csr;
        let wide_next = widened(&case);
        let narrow = Transitions::new_checked(case.states, case.actions, r, n, p).unwrap();
        let wide = Transitions::wide_checked(case.states, case.actions, r, &wide_next, p).unwrap();
        assert!(wide.is_wide() && !narrow.is_wide() && wide.csr().is_none());
        assert_eq!(wide.num_alike_states(), narrow.num_alike_states());
        for x in 0..case.states {
            for a in 0..case.actions {
                let listed: Vec<(usize, f32)> = narrow.pairs(x, a).unwrap().collect();
                assert_eq!(wide.pairs(x, a).unwrap().collect::<Vec<_>>(), listed);
            }
        }
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed ^ 0x5eed);
        for kind in [RewardKind::State, RewardKind::StateAction] {
            let reward: Vec<f32> = (0..kind.len(case.states, case.actions))
                .map(|_| 2.0 * unit(&mut rng) - 1.0)
                .collect();
            let want = solve_all(&case, narrow, &reward, kind, seed);
            assert_eq!(
                solve_all(&case, wide, &reward, kind, seed),
                want,
                "seed {seed}"
            );
        }
    }
}

#[test]
fn the_wide_layouts_of_grid_worlds_solve_with_the_bits_of_the_16_bit_ones() {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(32);
    for (seed, (w, h)) in [(1, 1), (1, 5), (4, 3), (7, 7), (12, 9), (16, 16)]
        .into_iter()
        .enumerate()
    {
        let grid = GridWorld::new_checked(w, h, 0.05 + 0.3 * unit(&mut rng)).unwrap();
        let layouts = GridLayouts::new(&grid);
        let [csr, wide_csr, padded, wide_padded] = layouts.all();
        assert!(wide_padded.is_padded() && wide_padded.is_wide());
        assert_eq!(
            wide_padded.shares_next_states(),
            padded.shares_next_states()
        );
        let case = Case {
            states: grid.num_states(),
            actions: 4,
            gamma: 0.9,
            csr: layouts.csr.clone(),
            ..Case::new(0)
        };
        for kind in [RewardKind::State, RewardKind::StateAction] {
            let reward: Vec<f32> = (0..kind.len(case.states, 4))
                .map(|_| 2.0 * unit(&mut rng) - 1.0)
                .collect();
            let seed = seed as u64;
            let want = solve_all(&case, csr, &reward, kind, seed);
            assert_eq!(solve_all(&case, wide_csr, &reward, kind, seed), want);
            let want = solve_all(&case, padded, &reward, kind, seed);
            assert_eq!(solve_all(&case, wide_padded, &reward, kind, seed), want);
        }
    }
}

#[test]
fn each_layout_refuses_what_its_indices_cannot_hold() {
    let count = |max, got| Error::Count {
        field: Field::NumStates,
        min: 1,
        max,
        got,
    };
    let too_many = MAX_STATES + 1;
    assert_eq!(
        Transitions::new_checked(too_many, 1, &[], &[], &[]).unwrap_err(),
        count(MAX_STATES, too_many)
    );
    assert_eq!(
        Transitions::padded_checked(too_many, 1, &[], &[]).unwrap_err(),
        count(MAX_STATES, too_many)
    );
    // The wide layouts take that count (the arrays are then too short) but not 2^32.
    assert!(matches!(
        Transitions::wide_checked(too_many, 1, &[], &[], &[]),
        Err(Error::Shape {
            field: Field::RunEnd,
            ..
        })
    ));
    assert_eq!(
        Transitions::wide_padded_checked(MAX_WIDE_STATES + 1, 1, &[], &[]).unwrap_err(),
        count(MAX_WIDE_STATES, MAX_WIDE_STATES + 1)
    );
    // A next state past the states, in a wide row.
    assert_eq!(
        Transitions::wide_checked(2, 1, &[1, 2], &[1, 70_000], &[1.0, 1.0]).unwrap_err(),
        Error::Index {
            field: Field::NextState,
            at: 1,
            value: 70_000,
            limit: 2
        }
    );
    // The 16-bit builders refuse a grid past their limit; the wide ones build it.
    let grid = GridWorld::new_checked(300, 300, 0.1).unwrap();
    assert_eq!(
        grid.build(&mut [], &mut [], &mut []).unwrap_err(),
        count(MAX_STATES, 90_000)
    );
    assert_eq!(
        grid.build_padded(&mut [], &mut []).unwrap_err(),
        count(MAX_STATES, 90_000)
    );
}

/// A 300 x 300 grid (90,000 states): both wide layouts give the same bits, the solve meets
/// its certificate, and the greedy policy walks every cell of the goal's row and column
/// towards the goal.
#[test]
fn a_grid_past_65535_states_solves_in_both_wide_layouts() {
    let grid = GridWorld::new_checked(300, 300, 0.1).unwrap();
    let layouts = GridLayouts::new(&grid);
    let (s, goal) = (grid.num_states(), grid.state(200, 120).unwrap());
    let (wr, wn, wp) = &layouts.wide_csr;
    let wide_csr = Transitions::wide_checked(s, 4, wr, wn, wp).unwrap();
    let (pn, pp) = &layouts.wide_padded;
    let wide_padded = Transitions::wide_padded_checked(s, 4, pn, pp).unwrap();
    assert!(wide_padded.shares_next_states());
    let mut reward = vec![0.0f32; s];
    reward[goal] = 1.0;
    let options = SolveOptions {
        tolerance: 1e-4,
        max_iterations: 2_000,
    };
    let mut solved = Vec::new();
    for t in [wide_csr, wide_padded] {
        let mdp = Mdp::new_checked(t, 0.95).unwrap();
        let r = Reward::new_checked(&mdp, RewardKind::State, &reward).unwrap();
        let (mut v, mut q) = (vec![0.0f32; s], vec![0.0f32; s * 4]);
        let report = value_iteration(&mdp, r, &mut v, &mut q, options).unwrap();
        assert!(report.status.is_converged(), "{report:?}");
        let residual = bellman_residual(&mdp, r, &v).unwrap();
        assert!(
            residual * 0.95 / 0.05 <= report.error_bound.max(1e-4) * 1.01,
            "{residual}"
        );
        let mut policy = vec![0u8; s];
        greedy_policy(&q, 4, &mut policy).unwrap();
        solved.push((v, q, policy, report));
    }
    let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&solved[0].0), bits(&solved[1].0));
    assert_eq!(bits(&solved[0].1), bits(&solved[1].1));
    assert_eq!(solved[0].3, solved[1].3);
    let policy = &solved[1].2;
    // Actions N, S, E, W: west of the goal go east, south of it go north.
    let (n, e) = (0u8, 2u8);
    for x in 0..200 {
        assert_eq!(policy[grid.state(x, 120).unwrap()], e, "({x}, 120)");
    }
    for y in 0..120 {
        assert_eq!(policy[grid.state(200, y).unwrap()], n, "(200, {y})");
    }
}
