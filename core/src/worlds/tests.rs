//! Tests of the worlds against the float64 vectors.

use super::*;
use crate::mdp::Transitions;

const GRID5: &str = include_str!("../../../tests/vectors/grid5x5_slip01.json");
const GRID10: &str = include_str!("../../../tests/vectors/grid10x10_slip02.json");
const GRID3X2: &str = include_str!("../../../tests/vectors/grid3x2_det.json");
const GRID15: &str = include_str!("../../../tests/vectors/grid15x15_goal.json");
const GRID4: &str = include_str!("../../../tests/vectors/grid4x4_state_action.json");
const ENTROPY5: &str = include_str!("../../../tests/vectors/entropy_grid5x5.json");
const CHAIN3: &str = include_str!("../../../tests/vectors/chain3.json");
const QUAD: &str = include_str!("../../../tests/vectors/files/quadratic1d_paper.mdp.json");

type GridStorage = TransitionStorage<225, 4, 3600>;

fn built_grid(w: usize, h: usize, slip: f32) -> GridStorage {
    let mut storage = GridStorage::new();
    GridWorld::new_checked(w, h, slip)
        .unwrap()
        .build_into(&mut storage)
        .map(|_| ())
        .unwrap();
    storage
}

/// Every run of `t` is non-empty, strictly ascending and free of zero probabilities.
fn assert_canonical(t: &Transitions<'_>) {
    for x in 0..t.num_states() {
        for a in 0..t.num_actions() {
            let (next, prob) = t.run(x, a).unwrap();
            assert!(!next.is_empty());
            assert!(next.windows(2).all(|w| w[0] < w[1]), "{x} {a} {next:?}");
            assert!(prob.iter().all(|&p| p > 0.0 && p <= 1.0));
        }
    }
}

fn prob_of(t: &Transitions<'_>, x: usize, a: usize, y: usize) -> f32 {
    let (next, prob) = t.run(x, a).unwrap();
    next.iter()
        .zip(prob)
        .filter(|(n, _)| **n as usize == y)
        .map(|(_, p)| *p)
        .sum()
}

// --- A tiny scanner for the vectors' compact JSON (no dependencies). ---

/// The text right after `"key":` (first occurrence).
fn after<'a>(json: &'a str, key: &str) -> &'a str {
    let mut pat = [0u8; 64];
    let n = key.len() + 3;
    pat[0] = b'"';
    pat[1..=key.len()].copy_from_slice(key.as_bytes());
    pat[key.len() + 1] = b'"';
    pat[key.len() + 2] = b':';
    let pat = core::str::from_utf8(&pat[..n]).unwrap();
    let at = json.find(pat).unwrap_or_else(|| panic!("no key {key}"));
    &json[at + n..]
}

fn int_field(json: &str, key: &str) -> usize {
    let rest = after(json, key);
    let end = rest.find(|c: char| !c.is_ascii_digit()).unwrap();
    rest[..end].parse().unwrap()
}

/// Walks the nested number arrays at `"key":`, calling `leaf(path, numbers)` for every
/// innermost array of numbers; `path[d]` is the index at depth `d` (the leaf's own depth
/// included as its position in its parent). Returns the number of top-level entries.
fn scan_arrays(json: &str, key: &str, mut leaf: impl FnMut(&[usize], &[f64])) -> usize {
    let s = after(json, key).as_bytes();
    assert_eq!(s[0], b'[');
    let mut path = [0usize; 8];
    let mut depth = 0usize;
    let mut nums = [0f64; 8];
    let mut len = 0usize;
    let mut i = 0usize;
    loop {
        match s[i] {
            b'[' => {
                depth += 1;
                path[depth] = 0;
                len = 0;
                i += 1;
            }
            b']' => {
                if len > 0 {
                    leaf(&path[1..depth], &nums[..len]);
                    len = 0;
                }
                depth -= 1;
                if depth == 0 {
                    return path[1];
                }
                path[depth] += 1;
                i += 1;
            }
            b',' => i += 1,
            _ => {
                let end = s[i..].iter().position(|&c| c == b',' || c == b']').unwrap();
                let text = core::str::from_utf8(&s[i..i + end]).unwrap();
                nums[len] = text.parse().unwrap();
                len += 1;
                i += end;
            }
        }
    }
}

/// Compares the `"transitions"` of `json` with `t`, up to order (repeats summed) and
/// `tol`; returns the number of pairs in the file.
fn compare_transitions(json: &str, t: &Transitions<'_>, tol: f64) -> usize {
    // Collect each state-action list, then compare at the start of the next one.
    let mut cur = (usize::MAX, usize::MAX);
    let mut pairs = [(0usize, 0f64); 16];
    let mut len = 0usize;
    let mut total = 0usize;
    let check = |(x, a): (usize, usize), pairs: &[(usize, f64)]| {
        let (next, prob) = t.run(x, a).unwrap();
        // Every stored entry is accounted for by the file and vice versa.
        for (&y, &p) in next.iter().zip(prob) {
            let want: f64 = pairs
                .iter()
                .filter(|(n, _)| *n == y as usize)
                .map(|(_, q)| q)
                .sum();
            assert!(
                (f64::from(p) - want).abs() <= tol,
                "{x} {a} -> {y}: {p} vs {want}"
            );
        }
        for (n, q) in pairs {
            assert!(
                *q == 0.0 || next.contains(&(*n as u16)),
                "{x} {a} -> {n} missing"
            );
        }
    };
    let states = scan_arrays(json, "transitions", |path, nums| {
        assert_eq!((path.len(), nums.len()), (3, 2));
        let key = (path[0], path[1]);
        if key != cur {
            if cur.0 != usize::MAX {
                check(cur, &pairs[..len]);
            }
            cur = key;
            len = 0;
        }
        pairs[len] = (nums[0] as usize, nums[1]);
        len += 1;
        total += 1;
    });
    check(cur, &pairs[..len]);
    assert_eq!(states, t.num_states());
    total
}

fn check_grid_vector(json: &str, slip: f32) {
    let mdp = after(json, "mdp");
    let (w, h) = (int_field(mdp, "width"), int_field(mdp, "height"));
    assert_eq!(int_field(mdp, "num_states"), w * h);
    let storage = built_grid(w, h, slip);
    let t = storage.transitions().unwrap();
    let total = compare_transitions(mdp, &t, 1e-6);
    // No merging or dropping differences either: the same number of pairs.
    assert_eq!(total, t.num_nonzeros());
}

#[test]
fn grid_vectors_match() {
    check_grid_vector(GRID5, 0.1);
    check_grid_vector(GRID10, 0.2);
    check_grid_vector(GRID3X2, 0.0);
    check_grid_vector(GRID15, 0.3);
    check_grid_vector(GRID4, 0.1);
    check_grid_vector(ENTROPY5, 0.1);
}

#[test]
fn chain_and_line_vectors_match() {
    let mut chain = TransitionStorage::<3, 2, 6>::new();
    Chain::new_checked(3)
        .unwrap()
        .build_into(&mut chain)
        .map(|_| ())
        .unwrap();
    let t = chain.transitions().unwrap();
    assert_eq!(compare_transitions(after(CHAIN3, "mdp"), &t, 0.0), 6);

    let line = Line::paper();
    let mut storage = TransitionStorage::<21, 2, 42>::new();
    line.build_into(&mut storage).unwrap();
    let t = storage.transitions().unwrap();
    assert_eq!(compare_transitions(QUAD, &t, 0.0), 42);

    let mut features = [0f32; 63];
    line.quadratic_features(&mut features).unwrap();
    let rows = scan_arrays(QUAD, "features", |path, nums| {
        assert_eq!((path.len(), nums.len()), (1, 3));
        for (k, want) in nums.iter().enumerate() {
            let got = f64::from(features[path[0] * 3 + k]);
            assert!((got - want).abs() <= 1e-7, "{path:?} {k}: {got} vs {want}");
        }
    });
    assert_eq!(rows, 21);
}

// --- GridWorld ---

#[test]
fn grid_rejects_bad_parameters() {
    let count = |field, got| Error::Count {
        field,
        min: 1,
        max: super::MAX_WORLD_STATES,
        got,
    };
    assert_eq!(
        GridWorld::new_checked(0, 3, 0.1),
        Err(count(Field::Grid, 0))
    );
    assert_eq!(
        GridWorld::new_checked(3, 0, 0.1),
        Err(count(Field::Grid, 0))
    );
    if cfg!(feature = "wide-states") {
        assert_eq!(
            GridWorld::new_checked(65536, 65536, 0.1),
            Err(count(Field::NumStates, 65536 * 65536))
        );
    } else {
        assert_eq!(
            GridWorld::new_checked(256, 256, 0.1),
            Err(count(Field::NumStates, 65536))
        );
        assert_eq!(
            GridWorld::new_checked(65535, 65535, 0.1),
            Err(count(Field::NumStates, 65535 * 65535))
        );
    }
    assert!(matches!(
        GridWorld::new_checked(usize::MAX, 2, 0.1),
        Err(Error::Count { .. })
    ));
    assert!(matches!(
        GridWorld::new_checked(usize::MAX, usize::MAX, 0.1),
        Err(Error::Count { .. })
    ));
    assert!(matches!(
        GridWorld::new_checked(super::MAX_WORLD_STATES + 1, 1, 0.1),
        Err(Error::Count {
            field: Field::Grid,
            ..
        })
    ));
    for slip in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
        assert_eq!(
            GridWorld::new_checked(2, 2, slip),
            Err(Error::NotFinite {
                field: Field::Option,
                at: 0
            })
        );
    }
    for slip in [-0.1, 1.0001, -f32::MIN_POSITIVE] {
        assert!(matches!(
            GridWorld::new_checked(2, 2, slip),
            Err(Error::OutOfRange {
                field: Field::Option,
                ..
            })
        ));
    }
    assert!(GridWorld::new_checked(1, 65535, 0.0).is_ok());
    assert!(GridWorld::new_checked(255, 257, 1.0).is_ok());
}

#[test]
fn grid_accessors_and_geometry() {
    let g = GridWorld::new_checked(4, 3, 0.25).unwrap();
    assert_eq!((g.width(), g.height(), g.slip()), (4, 3, 0.25));
    assert_eq!(g.num_states(), 12);
    assert_eq!(g.max_nonzeros(), 12 * 16);
    assert_eq!(GridWorld::ACTIONS, ["N", "S", "E", "W"]);
    assert_eq!(g.state(1, 2), Some(9));
    assert_eq!(g.state(4, 0), None);
    assert_eq!(g.state(0, 3), None);
    assert_eq!(g.state(usize::MAX, usize::MAX), None);
    assert_eq!(g.coords(9), Some((1, 2)));
    assert_eq!(g.coords(12), None);
    for s in 0..12 {
        let (x, y) = g.coords(s).unwrap();
        assert_eq!(g.state(x, y), Some(s));
    }
    assert_eq!(g.chebyshev(0, 11), Some(3));
    assert_eq!(g.chebyshev(11, 0), Some(3));
    assert_eq!(g.chebyshev(5, 5), Some(0));
    assert_eq!(g.chebyshev(0, 9), Some(2));
    assert_eq!(g.chebyshev(0, 12), None);
    assert_eq!(g.chebyshev(usize::MAX, 0), None);
    // Moves: N adds width, E adds one; walls stay.
    assert_eq!(g.step(5, 0), Some(9));
    assert_eq!(g.step(5, 1), Some(1));
    assert_eq!(g.step(5, 2), Some(6));
    assert_eq!(g.step(5, 3), Some(4));
    assert_eq!(g.step(11, 0), Some(11));
    assert_eq!(g.step(11, 2), Some(11));
    assert_eq!(g.step(0, 1), Some(0));
    assert_eq!(g.step(0, 3), Some(0));
    assert_eq!(g.step(0, 4), None);
    assert_eq!(g.step(12, 0), None);
}

#[test]
fn grid_probabilities_and_walls() {
    let storage = built_grid(5, 5, 0.1);
    let t = storage.transitions().unwrap();
    assert_canonical(&t);
    let g = GridWorld::new_checked(5, 5, 0.1).unwrap();
    assert_eq!(t.num_nonzeros(), g.num_nonzeros());
    assert!(g.num_nonzeros() <= g.max_nonzeros());
    let other = 0.1f32 / 3.0;
    // Interior cell (1, 1) = 6, action N: 0.9 to 11, slip/3 to 1, 5, 7.
    assert_eq!(t.run(6, 0).unwrap().0, &[1, 5, 7, 11]);
    assert!((prob_of(&t, 6, 0, 11) - 0.9).abs() < 1e-6);
    for y in [1, 5, 7] {
        assert!((prob_of(&t, 6, 0, y) - other).abs() < 1e-6);
    }
    // Corner (0, 0), action S: into the wall; S and W both stay.
    assert_eq!(t.run(0, 1).unwrap().0, &[0, 1, 5]);
    assert!((prob_of(&t, 0, 1, 0) - (0.9 + other)).abs() < 1e-6);
    // Corner (0, 0), action E: E succeeds, S and W slips stay.
    assert!((prob_of(&t, 0, 2, 1) - 0.9).abs() < 1e-6);
    assert!((prob_of(&t, 0, 2, 0) - 2.0 * other).abs() < 1e-6);
    // Corner (4, 4), action N.
    assert_eq!(t.run(24, 0).unwrap().0, &[19, 23, 24]);
    assert!((prob_of(&t, 24, 0, 24) - (0.9 + other)).abs() < 1e-6);
    // Edge (2, 0), action W.
    assert!((prob_of(&t, 2, 3, 1) - 0.9).abs() < 1e-6);
    assert!((prob_of(&t, 2, 3, 2) - other).abs() < 1e-6);
}

#[test]
fn grid_slip_zero_is_deterministic() {
    let g = GridWorld::new_checked(3, 2, 0.0).unwrap();
    assert_eq!(g.num_nonzeros(), 6 * 4);
    let storage = built_grid(3, 2, 0.0);
    let t = storage.transitions().unwrap();
    assert_canonical(&t);
    for x in 0..6 {
        for a in 0..4 {
            let (next, prob) = t.run(x, a).unwrap();
            assert_eq!(next, &[g.step(x, a).unwrap() as u16]);
            assert_eq!(prob, &[1.0]);
        }
    }
}

#[test]
fn grid_slip_one_never_takes_the_intended_move() {
    let storage = built_grid(4, 4, 1.0);
    let t = storage.transitions().unwrap();
    assert_canonical(&t);
    let g = GridWorld::new_checked(4, 4, 1.0).unwrap();
    let third = 1.0f32 / 3.0;
    // Interior (1, 1) = 5, N: never to 9, a third each to 1, 4, 6.
    assert_eq!(t.run(5, 0).unwrap().0, &[1, 4, 6]);
    assert!(
        t.run(5, 0)
            .unwrap()
            .1
            .iter()
            .all(|p| (p - third).abs() < 1e-6)
    );
    // Corner 0, N: S and W stay (2/3), E 1/3.
    assert_eq!(t.run(0, 0).unwrap().0, &[0, 1]);
    assert!((prob_of(&t, 0, 0, 0) - 2.0 * third).abs() < 1e-6);
    // Corner 0, S (into the wall): N, E, W happen, so it stays only via W.
    assert!((prob_of(&t, 0, 1, 0) - third).abs() < 1e-6);
    for x in 0..16 {
        for a in 0..4 {
            let intended = g.step(x, a).unwrap();
            let others: usize = (0..4)
                .filter(|&b| b != a && g.step(x, b) == Some(intended))
                .count();
            let want = others as f32 * third;
            assert!((prob_of(&t, x, a, intended) - want).abs() < 1e-6);
        }
    }
}

#[test]
fn grid_degenerate_shapes_validate() {
    for (w, h) in [(1, 1), (1, 5), (5, 1), (2, 2), (7, 3)] {
        for slip in [0.0, 1e-30, 0.05, 0.5, 0.75, 1.0, -0.0] {
            let g = GridWorld::new_checked(w, h, slip).unwrap();
            let mut storage = GridStorage::new();
            g.build_into(&mut storage).unwrap();
            assert_eq!(storage.num_states(), w * h);
            assert_eq!(storage.num_nonzeros(), g.num_nonzeros());
            let t = storage.transitions().unwrap();
            assert_canonical(&t);
        }
    }
    // 1x1: every move stays, a single entry of probability one.
    let storage = built_grid(1, 1, 0.3);
    let t = storage.transitions().unwrap();
    for a in 0..4 {
        let (next, prob) = t.run(0, a).unwrap();
        assert_eq!(next, &[0]);
        assert!((prob[0] - 1.0).abs() < 1e-6);
    }
}

#[test]
fn grid_build_checks_buffers() {
    let g = GridWorld::new_checked(3, 2, 0.1).unwrap();
    let nnz = g.num_nonzeros();
    let mut run_end = [7u32; 25];
    let mut next = [9u16; 96];
    let mut prob = [0.5f32; 96];
    assert_eq!(
        g.build(&mut run_end[..23], &mut next, &mut prob),
        Err(Error::Shape {
            field: Field::RunEnd,
            expected: 24,
            got: 23
        })
    );
    assert_eq!(
        g.build(&mut run_end, &mut next, &mut prob),
        Err(Error::Shape {
            field: Field::RunEnd,
            expected: 24,
            got: 25
        })
    );
    assert_eq!(
        g.build(&mut run_end[..24], &mut next[..nnz - 1], &mut prob),
        Err(Error::Shape {
            field: Field::NextState,
            expected: nnz,
            got: nnz - 1
        })
    );
    assert_eq!(
        g.build(&mut run_end[..24], &mut next, &mut prob[..nnz - 1]),
        Err(Error::Shape {
            field: Field::Probability,
            expected: nnz,
            got: nnz - 1
        })
    );
    assert_eq!(
        g.build(&mut [], &mut [], &mut []),
        Err(Error::Shape {
            field: Field::RunEnd,
            expected: 24,
            got: 0
        })
    );
    // Nothing was written by the failed calls.
    assert!(run_end.iter().all(|&e| e == 7));
    assert!(next.iter().all(|&n| n == 9));
    // Exactly enough and more than enough both work.
    assert_eq!(
        g.build(&mut run_end[..24], &mut next[..nnz], &mut prob[..nnz]),
        Ok(nnz)
    );
    assert_eq!(g.build(&mut run_end[..24], &mut next, &mut prob), Ok(nnz));
    let t = Transitions::new_checked(6, 4, &run_end[..24], &next[..nnz], &prob[..nnz]).unwrap();
    assert_canonical(&t);
}

#[test]
fn grid_huge_sizes_do_not_panic() {
    let g = GridWorld::new_checked(255, 257, 0.2).unwrap();
    assert_eq!(g.num_states(), 65535);
    assert_eq!(g.max_nonzeros(), 65535 * 16);
    let nnz = g.num_nonzeros();
    assert!(nnz <= g.max_nonzeros() && nnz > 65535 * 4);
    let mut run_end = [0u32; 16];
    assert!(matches!(
        g.build(&mut run_end, &mut [], &mut []),
        Err(Error::Shape { .. })
    ));
    let mut small = GridStorage::new();
    assert_eq!(
        g.build_into(&mut small).map(|_| ()),
        Err(Error::Capacity {
            field: Field::NumStates,
            capacity: 225
        })
    );
    let line = GridWorld::new_checked(65535, 1, 0.0).unwrap();
    assert_eq!(line.num_nonzeros(), 65535 * 4);
}

#[test]
fn grid_build_into_storage() {
    let g = GridWorld::new_checked(5, 5, 0.1).unwrap();
    // Exactly sized storage, as firmware would declare it.
    let mut exact = TransitionStorage::<25, 4, 384>::new();
    g.build_into(&mut exact).unwrap();
    assert_eq!((exact.num_states(), exact.num_nonzeros()), (25, 384));
    exact.transitions().unwrap();
    // Too few nonzeros: an error, storage untouched.
    let mut tight = TransitionStorage::<25, 4, 383>::new();
    assert_eq!(
        g.build_into(&mut tight).map(|_| ()),
        Err(Error::Capacity {
            field: Field::NextState,
            capacity: 383
        })
    );
    assert_eq!((tight.num_states(), tight.num_nonzeros()), (0, 0));
    // Larger storage: only the first num_states are used.
    let storage = built_grid(5, 5, 0.1);
    assert_eq!(storage.num_states(), 25);
    let (a, b) = (storage.transitions().unwrap(), exact.transitions().unwrap());
    assert_eq!(a.csr().unwrap(), b.csr().unwrap());
}

#[test]
fn grid_goal_reward() {
    let g = GridWorld::new_checked(3, 3, 0.0).unwrap();
    let mut r = [5.0f32; 9];
    g.goal_reward(4, &mut r).unwrap();
    assert_eq!(r, [0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0]);
    assert_eq!(
        g.goal_reward(9, &mut r),
        Err(Error::Index {
            field: Field::Reward,
            at: 0,
            value: 9,
            limit: 9
        })
    );
    assert_eq!(
        g.goal_reward(0, &mut r[..8]),
        Err(Error::Shape {
            field: Field::Reward,
            expected: 9,
            got: 8
        })
    );
    assert_eq!(r[4], 1.0);
}

// --- Chain and Line ---

#[test]
fn chain_checks_and_builds() {
    for n in [0, 1, 65536, usize::MAX] {
        assert_eq!(
            Chain::new_checked(n),
            Err(Error::Count {
                field: Field::NumStates,
                min: 2,
                max: 65535,
                got: n
            })
        );
    }
    assert_eq!(Chain::ACTIONS, ["L", "R"]);
    let c = Chain::new_checked(4).unwrap();
    assert_eq!((c.num_states(), c.max_nonzeros()), (4, 8));
    assert_eq!((c.step(0, 0), c.step(0, 1)), (Some(0), Some(1)));
    assert_eq!((c.step(3, 0), c.step(3, 1)), (Some(2), Some(3)));
    assert_eq!((c.step(4, 0), c.step(0, 2)), (None, None));
    let (mut run_end, mut next, mut prob) = ([0u32; 8], [0u16; 8], [0f32; 8]);
    assert_eq!(c.build(&mut run_end, &mut next, &mut prob), Ok(8));
    assert_eq!(run_end, [1, 2, 3, 4, 5, 6, 7, 8]);
    assert_eq!(next, [0, 1, 0, 2, 1, 3, 2, 3]);
    assert_eq!(prob, [1.0; 8]);
    let t = Transitions::new_checked(4, 2, &run_end, &next, &prob).unwrap();
    assert_canonical(&t);
    assert!(matches!(
        c.build(&mut run_end[..7], &mut next, &mut prob),
        Err(Error::Shape {
            field: Field::RunEnd,
            ..
        })
    ));
    assert!(matches!(
        c.build(&mut run_end, &mut next[..7], &mut prob),
        Err(Error::Shape {
            field: Field::NextState,
            ..
        })
    ));
    assert!(matches!(
        c.build(&mut run_end, &mut next, &mut prob[..7]),
        Err(Error::Shape {
            field: Field::Probability,
            ..
        })
    ));
    let mut small = TransitionStorage::<3, 2, 8>::new();
    assert!(matches!(
        c.build_into(&mut small).map(|_| ()),
        Err(Error::Capacity {
            field: Field::NumStates,
            ..
        })
    ));
    let mut tight = TransitionStorage::<4, 2, 7>::new();
    assert!(matches!(
        c.build_into(&mut tight).map(|_| ()),
        Err(Error::Capacity {
            field: Field::NextState,
            ..
        })
    ));
    let mut big = TransitionStorage::<10, 2, 20>::new();
    c.build_into(&mut big).unwrap();
    assert_eq!((big.num_states(), big.num_nonzeros()), (4, 8));
    assert_eq!(big.transitions().unwrap().csr().unwrap().1, &next);
    // The largest chain counts without overflow.
    assert_eq!(Chain::new_checked(65535).unwrap().max_nonzeros(), 131070);
}

#[test]
fn line_paper_positions_and_features() {
    let line = Line::paper();
    assert_eq!(line, Line::new_checked(21, -1.0, 1.0).unwrap());
    assert_eq!(Line::ACTIONS, ["l", "r"]);
    assert_eq!((line.num_states(), line.lo(), line.hi()), (21, -1.0, 1.0));
    assert_eq!(line.max_nonzeros(), 42);
    let mut x = [0f32; 21];
    line.positions(&mut x).unwrap();
    assert_eq!((x[0], x[10], x[20]), (-1.0, 0.0, 1.0));
    for (i, &xi) in x.iter().enumerate() {
        // The nearest f32 to -1 + i / 10.
        assert_eq!(xi, ((i as f64 - 10.0) / 10.0) as f32);
        assert_eq!(-xi, x[20 - i]);
        assert_eq!(line.position(i), Some(xi));
    }
    assert_eq!(line.position(21), None);
    let mut phi = [0f32; 63];
    line.quadratic_features(&mut phi).unwrap();
    for (i, row) in phi.chunks_exact(3).enumerate() {
        assert_eq!(row[1], x[i]);
        assert_eq!(row[2], 1.0);
        assert!((row[0] - x[i] * x[i]).abs() < 1e-7);
    }
    assert_eq!(&phi[27..33], &[0.01, -0.1, 1.0, 0.0, 0.0, 1.0]);
    assert_eq!(
        line.positions(&mut x[..20]),
        Err(Error::Shape {
            field: Field::Buffer,
            expected: 21,
            got: 20
        })
    );
    assert_eq!(
        line.quadratic_features(&mut phi[..62]),
        Err(Error::Shape {
            field: Field::Features,
            expected: 63,
            got: 62
        })
    );
    // Same dynamics as a 21-state chain.
    let mut a = TransitionStorage::<21, 2, 42>::new();
    let mut b = TransitionStorage::<21, 2, 42>::new();
    line.build_into(&mut a).unwrap();
    Chain::new_checked(21).unwrap().build_into(&mut b).unwrap();
    assert_eq!(
        a.transitions().unwrap().csr().unwrap(),
        b.transitions().unwrap().csr().unwrap()
    );
    assert_eq!(line.step(20, 1), Some(20));
    let (mut run_end, mut next, mut prob) = ([0u32; 42], [0u16; 42], [0f32; 42]);
    assert_eq!(line.build(&mut run_end, &mut next, &mut prob), Ok(42));
}

#[test]
fn line_generalised_and_checked() {
    let line = Line::new_checked(5, 2.0, 4.0).unwrap();
    let mut x = [0f32; 5];
    line.positions(&mut x).unwrap();
    assert_eq!(x, [2.0, 2.5, 3.0, 3.5, 4.0]);
    let two = Line::new_checked(2, -3.0, 5.0).unwrap();
    let mut phi = [0f32; 6];
    two.quadratic_features(&mut phi).unwrap();
    assert_eq!(phi, [9.0, -3.0, 1.0, 25.0, 5.0, 1.0]);
    // Extreme but allowed bounds stay finite.
    let wide = Line::new_checked(65535, -1e18, 1e18).unwrap();
    assert_eq!(wide.position(0), Some(-1e18));
    assert_eq!(wide.position(65534), Some(1e18));
    assert!(wide.position(32767).unwrap().abs() < 1.0);

    assert!(matches!(
        Line::new_checked(1, 0.0, 1.0),
        Err(Error::Count {
            field: Field::NumStates,
            ..
        })
    ));
    assert!(matches!(
        Line::new_checked(usize::MAX, 0.0, 1.0),
        Err(Error::Count { .. })
    ));
    assert_eq!(
        Line::new_checked(3, f32::NAN, 1.0),
        Err(Error::NotFinite {
            field: Field::Bounds,
            at: 0
        })
    );
    assert_eq!(
        Line::new_checked(3, 0.0, f32::INFINITY),
        Err(Error::NotFinite {
            field: Field::Bounds,
            at: 1
        })
    );
    assert_eq!(
        Line::new_checked(3, 0.0, 1e19),
        Err(Error::OutOfRange {
            field: Field::Bounds,
            at: 1,
            value: 1e19
        })
    );
    assert_eq!(
        Line::new_checked(3, 1.0, 1.0),
        Err(Error::Bounds {
            at: 0,
            lo: 1.0,
            hi: 1.0
        })
    );
    assert_eq!(
        Line::new_checked(3, 2.0, -1.0),
        Err(Error::Bounds {
            at: 0,
            lo: 2.0,
            hi: -1.0
        })
    );
}

/// The nonzero `(successor, probability)` pairs of a run, sorted by successor (a padded row
/// carries zero-probability padding).
fn nonzero_run(t: &Transitions<'_>, x: usize, a: usize) -> ([(u16, f32); 8], usize) {
    let (next, prob) = t.run(x, a).unwrap();
    let mut pairs = [(0u16, 0.0f32); 8];
    let mut n = 0;
    for (&y, &p) in next.iter().zip(prob) {
        if p > 0.0 {
            pairs[n] = (y, p);
            n += 1;
        }
    }
    pairs[..n].sort_by_key(|&(y, _)| y);
    (pairs, n)
}

/// The padded build (the firmware's `static`) holds the probabilities of the CSR build for
/// every state and action, and value iteration on the two layouts reaches the same `Q*`,
/// also beyond the small-MDP value cache (17 x 17 = 289 states, more than 256).
#[test]
fn grid_build_into_padded_storage_matches_the_csr_build() {
    use crate::mdp::{Mdp, Reward, RewardKind};
    use crate::solve::{SolveOptions, value_iteration};
    const S: usize = 289;
    for (w, h) in [(5usize, 5usize), (17, 17)] {
        let n = w * h;
        let g = GridWorld::new_checked(w, h, 0.1).unwrap();
        let mut csr = TransitionStorage::<S, 4, { S * 16 }>::new();
        let mut padded = PaddedStorage::<S, 4>::new();
        let a = g.build_into(&mut csr).unwrap();
        let b = g.build_into_padded(&mut padded).unwrap();
        assert!(b.is_padded() && !a.is_padded());
        assert_eq!((a.num_states(), b.num_states()), (n, n));
        for x in 0..n {
            for act in 0..4 {
                let (pa, na) = nonzero_run(&a, x, act);
                let (pb, nb) = nonzero_run(&b, x, act);
                assert_eq!(pa[..na], pb[..nb], "{w}x{h}: state {x}, action {act}");
            }
        }
        let mut reward = [0.0f32; S];
        for (x, r) in reward.iter_mut().enumerate() {
            *r = ((x * 37) % 11) as f32 / 10.0;
        }
        let (mut va, mut vb) = ([0.0f32; S], [0.0f32; S]);
        let (mut qa, mut qb) = ([0.0f32; 4 * S], [0.0f32; 4 * S]);
        for (t, v, q) in [(a, &mut va, &mut qa), (b, &mut vb, &mut qb)] {
            let mdp = Mdp::new_checked(t, 0.95).unwrap();
            let r = Reward::new_checked(&mdp, RewardKind::State, &reward[..n]).unwrap();
            value_iteration(&mdp, r, &mut v[..n], &mut q[..4 * n], SolveOptions::DEFAULT).unwrap();
        }
        // Both within 5e-6 of Q* (the certificate at the default tolerance) plus rounding.
        for (i, (x, y)) in qa[..4 * n].iter().zip(&qb[..4 * n]).enumerate() {
            assert!((x - y).abs() <= 1e-4, "{w}x{h}: Q[{i}] {x} against {y}");
        }
        // The storage says how many of its states are in use.
        assert_eq!(padded.num_states(), n);
        assert_eq!(PaddedStorage::<S, 4>::new().num_states(), 0);
    }
}

/// A run keeps at most four distinct successors, merged and in ascending order; a state past
/// `MAX_WIDE_STATES` and a non-positive probability are dropped, whether the run is full or
/// not; a state past the 16-bit limit is kept.
#[test]
fn successors_keep_four_states_in_order_and_drop_the_rest() {
    let mut run = Successors::EMPTY;
    run.push(crate::mdp::MAX_WIDE_STATES + 1, 0.5);
    run.push(2, 0.0);
    run.push(2, -0.5);
    assert!(run.is_empty());
    run.push(MAX_STATES + 1, 0.5);
    assert_eq!(run.pairs().next(), Some((MAX_STATES + 1, 0.5)));
    let mut run = Successors::EMPTY;
    for y in [5, 1, 3, 1, 0, 9, crate::mdp::MAX_WIDE_STATES + 1] {
        run.push(y, 0.125);
    }
    let mut got = [(0usize, 0.0f32); 4];
    for (slot, pair) in got.iter_mut().zip(run.pairs()) {
        *slot = pair;
    }
    assert_eq!(run.len(), 4);
    assert_eq!(got, [(0, 0.125), (1, 0.25), (3, 0.125), (5, 0.125)]);
}

/// Policy evaluation (the even states, then the odd ones) reaches the policy's fixed point on
/// both layouts, for odd and even widths, within the policy rows' copy (25 and 24 states),
/// past it within the small-MDP value cache (144) and past both (289): the
/// residual `|V - (r + gamma P_pi V)|` is within what the report certifies (`(1 + gamma)`
/// times its error bound, plus the rounding of values up to `1 / (1 - gamma)`), and the two
/// layouts agree within that. A sweep that skipped or repeated a state, or wrote one half from
/// stale values only, would fail the first check or stop early.
#[test]
fn policy_evaluation_reaches_the_policys_fixed_point_on_both_layouts() {
    use crate::mdp::{Mdp, Reward, RewardKind};
    use crate::solve::{SolveOptions, evaluate_policy};
    const S: usize = 289;
    const GAMMA: f32 = 0.95;
    for (w, h) in [(5usize, 5usize), (6, 4), (12, 12), (17, 17)] {
        let n = w * h;
        let g = GridWorld::new_checked(w, h, 0.1).unwrap();
        let mut csr = TransitionStorage::<S, 4, { S * 16 }>::new();
        let mut padded = PaddedStorage::<S, 4>::new();
        let layouts = [
            g.build_into(&mut csr).unwrap(),
            g.build_into_padded(&mut padded).unwrap(),
        ];
        let mut reward = [0.0f32; S];
        let mut policy = [0u8; S];
        for x in 0..n {
            reward[x] = ((x * 37) % 11) as f32 / 10.0;
            policy[x] = ((x * 7 + x / 3) % 4) as u8;
        }
        let mut values = [[0.0f32; S]; 2];
        for (t, v) in layouts.iter().zip(&mut values) {
            let mdp = Mdp::new_checked(*t, GAMMA).unwrap();
            let r = Reward::new_checked(&mdp, RewardKind::State, &reward[..n]).unwrap();
            let report =
                evaluate_policy(&mdp, r, &policy[..n], &mut v[..n], SolveOptions::DEFAULT).unwrap();
            assert!(report.status.is_converged(), "{w}x{h}: {report:?}");
            assert!(report.iterations > 10, "{w}x{h}: {report:?}");
            let allowed = (1.0 + GAMMA) * report.error_bound + 1e-5;
            for x in 0..n {
                let (next, prob) = t.run(x, policy[x] as usize).unwrap();
                let expected: f32 = next
                    .iter()
                    .zip(prob)
                    .map(|(&y, &p)| p * v[y as usize])
                    .sum();
                let fixed_point = reward[x] + GAMMA * expected;
                assert!(
                    (v[x] - fixed_point).abs() <= allowed,
                    "{w}x{h}, padded {}: V[{x}] = {} against {fixed_point} ({report:?})",
                    t.is_padded(),
                    v[x]
                );
            }
        }
        for (x, (a, b)) in values[0][..n].iter().zip(&values[1][..n]).enumerate() {
            assert!((a - b).abs() <= 1e-4, "{w}x{h}: V[{x}] {a} against {b}");
        }
        // The padded rows written out as CSR runs (the same terms in the same order, the
        // zero pads included) evaluate to the same bits: both layouts sweep in one order.
        let mut run_end = [0u32; 4 * S];
        let mut next = [0u16; 16 * S];
        let mut prob = [0.0f32; 16 * S];
        let mut k = 0;
        for (row, end) in run_end[..4 * n].iter_mut().enumerate() {
            let (ys, ps) = layouts[1].run(row / 4, row % 4).unwrap();
            for (&y, &p) in ys.iter().zip(ps) {
                (next[k], prob[k]) = (y, p);
                k += 1;
            }
            *end = k as u32;
        }
        let same_rows =
            Transitions::new_checked(n, 4, &run_end[..4 * n], &next[..k], &prob[..k]).unwrap();
        assert!(!same_rows.is_padded());
        let mdp = Mdp::new_checked(same_rows, GAMMA).unwrap();
        let r = Reward::new_checked(&mdp, RewardKind::State, &reward[..n]).unwrap();
        let mut v = [0.0f32; S];
        evaluate_policy(&mdp, r, &policy[..n], &mut v[..n], SolveOptions::DEFAULT).unwrap();
        for x in 0..n {
            assert_eq!(
                v[x].to_bits(),
                values[1][x].to_bits(),
                "{w}x{h}: V[{x}] {} against {}",
                v[x],
                values[1][x]
            );
        }
    }
}

/// A grid world's padded build lists each state's four neighbours in every row, also without
/// slip (where each action reaches one of them): the rows share their next states, and value
/// iteration on them (each state's values read once for its four rows) gives the bits of the
/// CSR build and of the same rows padded one by one (each row's successors, then padding),
/// for state and state-action rewards, below and above the small-MDP value cache.
#[test]
fn value_iteration_on_rows_that_share_next_states_gives_the_csr_bits() {
    use crate::mdp::{Mdp, Reward, RewardKind};
    use crate::solve::{SolveOptions, value_iteration};
    const S: usize = 289;
    for (w, h, slip) in [
        (5usize, 5usize, 0.0f32),
        (6, 4, 0.1),
        (17, 17, 0.0),
        (17, 17, 0.3),
    ] {
        let n = w * h;
        let g = GridWorld::new_checked(w, h, slip).unwrap();
        let mut csr = TransitionStorage::<S, 4, { S * 16 }>::new();
        let mut padded = PaddedStorage::<S, 4>::new();
        let (a, b) = (
            g.build_into(&mut csr).unwrap(),
            g.build_into_padded(&mut padded).unwrap(),
        );
        assert!(b.shares_next_states() && !a.shares_next_states(), "{w}x{h}");
        // The same rows, each padded on its own.
        let mut next = [[0u16; PADDED_WIDTH]; 4 * S];
        let mut prob = [[0.0f32; PADDED_WIDTH]; 4 * S];
        for (row, (n_row, p_row)) in next[..4 * n].iter_mut().zip(&mut prob[..4 * n]).enumerate() {
            let (ys, ps) = a.run(row / 4, row % 4).unwrap();
            *n_row = [(row / 4) as u16; PADDED_WIDTH];
            n_row[..ys.len()].copy_from_slice(ys);
            p_row[..ps.len()].copy_from_slice(ps);
        }
        let c = Transitions::padded_checked(n, 4, &next[..4 * n], &prob[..4 * n]).unwrap();
        assert_eq!(c.shares_next_states(), slip > 0.0, "{w}x{h}, slip {slip}");
        let mut reward = [0.0f32; 4 * S];
        for (i, r) in reward.iter_mut().enumerate() {
            *r = ((i * 37) % 11) as f32 / 10.0 - 0.3;
        }
        for kind in [RewardKind::State, RewardKind::StateAction] {
            let len = kind.len(n, 4);
            let mut v = [[0.0f32; S]; 3];
            let mut q = [[0.0f32; 4 * S]; 3];
            for (t, (v, q)) in [a, b, c].into_iter().zip(v.iter_mut().zip(&mut q)) {
                let mdp = Mdp::new_checked(t, 0.95).unwrap();
                let r = Reward::new_checked(&mdp, kind, &reward[..len]).unwrap();
                value_iteration(&mdp, r, &mut v[..n], &mut q[..4 * n], SolveOptions::DEFAULT)
                    .unwrap();
            }
            for layout in [1, 2] {
                for (x, (got, want)) in v[layout][..n].iter().zip(&v[0][..n]).enumerate() {
                    assert_eq!(got.to_bits(), want.to_bits(), "{w}x{h} {kind:?}: V[{x}]");
                }
                let (got, want) = (&q[layout][..4 * n], &q[0][..4 * n]);
                for (i, (got, want)) in got.iter().zip(want).enumerate() {
                    assert_eq!(got.to_bits(), want.to_bits(), "{w}x{h} {kind:?}: Q[{i}]");
                }
            }
        }
    }
}

/// The rows share their next states only when every state's rows list the same ones, pair
/// by pair; a padded layout says so, a CSR layout never does.
#[test]
fn rows_share_next_states_only_when_every_state_lists_the_same_ones() {
    let next = [[0u16, 1, 1, 1], [0, 1, 1, 1], [1, 0, 0, 0], [1, 0, 0, 0]];
    let prob = [
        [1.0f32, 0.0, 0.0, 0.0],
        [0.5, 0.5, 0.0, 0.0],
        [1.0, 0.0, 0.0, 0.0],
        [0.0, 1.0, 0.0, 0.0],
    ];
    assert!(
        Transitions::padded_checked(2, 2, &next, &prob)
            .unwrap()
            .shares_next_states()
    );
    // The same transitions, the second state's second row listing its pairs in another order.
    let mut other = next;
    other[3] = [0, 1, 1, 1];
    let prob_other = [prob[0], prob[1], prob[2], [1.0, 0.0, 0.0, 0.0]];
    assert!(
        !Transitions::padded_checked(2, 2, &other, &prob_other)
            .unwrap()
            .shares_next_states()
    );
    // One action: each state's single row shares with itself.
    assert!(
        Transitions::padded_checked(4, 1, &next, &prob)
            .unwrap()
            .shares_next_states()
    );
    let csr = Transitions::new_checked(2, 1, &[1, 2], &[1, 0], &[1.0, 1.0]).unwrap();
    assert!(!csr.shares_next_states());
}

/// A world of six states whose state 0 reaches {5, 3} under one action and {1, 4, 3} under
/// the other, state 1 five states in all, and every other state itself.
struct Spread;

impl World for Spread {
    fn num_states(&self) -> usize {
        6
    }

    fn action_names(&self) -> &'static [&'static str] {
        &["a", "b"]
    }

    fn successors(&self, state: usize, action: usize) -> Successors {
        let mut run = Successors::EMPTY;
        let pairs: &[(usize, f32)] = match (state, action) {
            (0, 0) => &[(5, 0.75), (3, 0.25)],
            (0, _) => &[(1, 0.5), (4, 0.25), (3, 0.25)],
            (1, 0) => &[(0, 0.5), (1, 0.25), (2, 0.25)],
            (1, _) => &[(3, 0.5), (4, 0.5)],
            (s, _) => &[(s, 1.0)],
        };
        for &(y, p) in pairs {
            run.push(y, p);
        }
        run
    }

    fn step(&self, state: usize, _: usize) -> Option<usize> {
        (state < 6).then_some(state)
    }
}

/// The padded build lists a state's reachable states (ascending, whatever the order its
/// actions reach them in) in each of its rows when there are at most four, and falls back
/// to each row's own successors (then padding) for a state that reaches five: the rows then
/// do not share their next states, and the probabilities are those of the CSR build.
#[test]
fn the_padded_build_lists_a_states_reachable_states_when_at_most_four() {
    let mut next = [[0u16; PADDED_WIDTH]; 12];
    let mut prob = [[0.0f32; PADDED_WIDTH]; 12];
    Spread.build_padded(&mut next, &mut prob).unwrap();
    assert_eq!((next[0], prob[0]), ([1, 3, 4, 5], [0.0, 0.25, 0.0, 0.75]));
    assert_eq!((next[1], prob[1]), ([1, 3, 4, 5], [0.5, 0.25, 0.25, 0.0]));
    assert_eq!((next[2], prob[2]), ([0, 1, 2, 1], [0.5, 0.25, 0.25, 0.0]));
    assert_eq!((next[3], prob[3]), ([3, 4, 1, 1], [0.5, 0.5, 0.0, 0.0]));
    assert_eq!((next[4], prob[4]), ([2, 2, 2, 2], [1.0, 0.0, 0.0, 0.0]));
    let t = Transitions::padded_checked(6, 2, &next, &prob).unwrap();
    assert!(!t.shares_next_states());
    // With state 1 reaching four states, every state's rows share them.
    next[3] = [0, 1, 2, 3];
    prob[3] = [0.0, 0.0, 0.0, 1.0];
    next[2] = [0, 1, 2, 3];
    assert!(
        Transitions::padded_checked(6, 2, &next, &prob)
            .unwrap()
            .shares_next_states()
    );
}
