//! The unit tests of the solvers.

use core::cell::Cell;

use super::backup::changed_states;
use super::evaluation::{PaddedEvaluation, divide_unless_by_one};
use super::rows::{BLOCK_LANES, POLICY_BLOCKS};
use super::scan::max_abs_cells;
use super::stop::ValuesScale;
use super::*;
use crate::error::{Error, Field};
use crate::mdp::{LayoutRows, Mdp, PADDED_WIDTH, Reward};
use rand_core::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

/// A float of either sign spread over many binades: `m * 2^e`, `m` in `[1, 2)`.
fn spread(rng: &mut Xoshiro256PlusPlus) -> f32 {
    let bits = rng.next_u32();
    let mantissa = 1.0 + (bits >> 9) as f32 / (1u32 << 23) as f32;
    let exponent = ((bits >> 1) & 0x1f) as i32 - 16;
    let sign = if bits & 1 == 0 { 1.0 } else { -1.0 };
    sign * mantissa * libm::exp2f(exponent as f32)
}

/// The largest magnitude taken in lanes is the state-by-state loop's, and the checks of
/// values and actions taken without an exit at each entry name the first entry at fault:
/// random lengths (every remainder of the lanes), NaN, infinities and signed zeros at
/// random places.
#[test]
fn the_scans_in_lanes_give_the_loops_results() {
    fn sequential(v: &[f32]) -> f32 {
        let mut m = 0.0f32;
        for x in v {
            if x.abs() > m {
                m = x.abs();
            }
        }
        m
    }
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(5);
    let odd = [
        f32::NAN,
        f32::INFINITY,
        f32::NEG_INFINITY,
        -0.0,
        0.0,
        f32::MAX,
    ];
    for _ in 0..3_000 {
        let len = (rng.next_u32() % 40) as usize;
        let mut v = [0.0f32; 40];
        let mut policy = [0u8; 40];
        for (x, a) in v.iter_mut().zip(&mut policy) {
            *x = spread(&mut rng);
            *a = (rng.next_u32() % 4) as u8;
        }
        for _ in 0..rng.next_u32() % 3 {
            let at = (rng.next_u32() % 40) as usize;
            v[at] = odd[(rng.next_u32() % 6) as usize];
            policy[at] = 4 + (rng.next_u32() % 3) as u8;
        }
        let (v, policy) = (&v[..len], &policy[..len]);
        assert_eq!(max_abs(v).to_bits(), sequential(v).to_bits(), "{v:?}");
        let cells: [Cell<f32>; 40] = core::array::from_fn(|i| Cell::new(*v.get(i).unwrap_or(&0.0)));
        assert_eq!(
            max_abs_cells(&cells[..len]).to_bits(),
            sequential(v).to_bits()
        );
        let first_bad = v.iter().position(|x| !x.is_finite());
        match crate::error::check_finite(Field::Values, v) {
            Ok(()) => assert_eq!(first_bad, None),
            Err(Error::NotFinite { at, .. }) => assert_eq!(Some(at), first_bad),
            Err(e) => panic!("{e:?}"),
        }
        let first_out = policy.iter().position(|&a| a >= 4);
        match check_actions(policy, 4) {
            Ok(()) => assert_eq!(first_out, None),
            Err(Error::Index { at, value, .. }) => {
                assert_eq!((Some(at), value), (first_out, policy[at] as usize))
            }
            Err(e) => panic!("{e:?}"),
        }
    }
}

/// Skipping a division by exactly 1 gives the division's bits: every finite or infinite
/// numerator (random bit patterns, zeros of both signs, subnormals, the extremes) over 1
/// and over the divisors of states with a self-loop, which are divided.
#[test]
fn a_division_by_one_is_skipped_with_the_bits_of_the_division() {
    let special = [
        0.0,
        -0.0,
        f32::MIN_POSITIVE,
        -f32::MIN_POSITIVE / 8.0,
        f32::MAX,
        f32::MIN,
        f32::INFINITY,
        f32::NEG_INFINITY,
        1.0,
        -1.0,
    ];
    for divisor in [1.0, 1.0 - 0.95 * 0.925, 1.0 - 0.95 * 0.05, 0.05, 2.0] {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(31);
        let random = core::iter::repeat_with(|| f32::from_bits(rng.next_u32())).take(20_000);
        for n in special.into_iter().chain(random.filter(|n| !n.is_nan())) {
            let got = divide_unless_by_one(n, divisor);
            assert_eq!(got.to_bits(), (n / divisor).to_bits(), "{n:e} / {divisor}");
        }
    }
}

/// [`ValuesScale`] stays above `max |V|` through sweeps that move the values in any
/// direction and by any amount (sign flips, growth, cancellation), each change rounded as
/// a sweep rounds it; taking `max |V|` resets it to the exact value.
#[test]
fn the_values_scale_bounds_max_abs_through_any_sweep() {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(12);
    for _ in 0..2_000 {
        let mut v = [0.0f32; 5];
        for x in &mut v {
            *x = spread(&mut rng);
        }
        let mut scale = ValuesScale::new(max_abs(&v));
        for sweep in 0..200 {
            let mut change = 0.0f32;
            for x in &mut v {
                // A small step most of the time (a contraction near its end), a large
                // one now and then.
                let step = if rng.next_u32() % 4 == 0 {
                    spread(&mut rng)
                } else {
                    *x * spread(&mut rng) * 1e-3
                };
                let new = *x + step;
                change = change.max((new - *x).abs());
                *x = new;
            }
            scale.add(change);
            assert!(
                scale.bound >= max_abs(&v),
                "sweep {sweep}: {} < {v:?}",
                scale.bound
            );
            if sweep % 50 == 49 {
                // A zero residual is at any floor: the test takes the exact maximum.
                assert!(scale.at_floor(0.0, 0.0, true, || max_abs(&v)));
                assert_eq!(scale.bound, max_abs(&v));
            }
        }
    }
}

/// The floor test takes `max |V|` only when the bound could pass, and then decides with
/// the exact value: a bound far above `max |V|` that passes is replaced, one that cannot
/// pass is not.
#[test]
fn the_values_scale_decides_with_the_exact_maximum() {
    let mut scale = ValuesScale::new(1.0);
    // Within 4 ulps of a bound of 1: the exact maximum (1e-3) is taken, and fails.
    let mut taken = false;
    assert!(!scale.at_floor(2.0 * f32::EPSILON, 0.0, false, || {
        taken = true;
        1e-3
    }));
    assert!(taken);
    assert_eq!(scale.bound, 1e-3);
    // A residual no bound of 1e-3 could pass: nothing taken.
    assert!(!scale.at_floor(1e-4, 0.0, true, || unreachable!()));
    // The reward's scale counts: 4 ulps of 1 + 1e-3.
    assert!(scale.at_floor(3.0 * f32::EPSILON, 1.0, false, || 1e-3));
}

/// One sweep of value iteration and of policy evaluation, on every layout and branch
/// (CSR, padded with one action, padded with four actions whose rows share their next
/// states), updates the even states, then the odd ones: on the chain `x -> x + 1` (the
/// last state absorbing), `gamma = 1/2`, `r = 1`, from `V = 0`, state 1 reads state 2's
/// new value (1) and states 0 and 2 read the old zeros, so `V = [1, 1.5, 1, 1]`, where the
/// state order would give `[1, 1, 1, 1]` (policy evaluation's last entry is 2, its
/// self-loop solved: [`self_solved`]).
#[test]
fn one_sweep_updates_the_even_states_then_the_odd_ones() {
    use crate::mdp::{Mdp, Reward, Transitions};
    const S: usize = 4;
    let succ = |x: usize| (x + 1).min(S - 1) as u16;
    let run_end: [u32; S] = [1, 2, 3, 4];
    let next: [u16; S] = core::array::from_fn(succ);
    let prob = [1.0f32; S];
    let one: [[u16; PADDED_WIDTH]; S] = core::array::from_fn(|x| [succ(x); PADDED_WIDTH]);
    let one_p = [[1.0f32, 0.0, 0.0, 0.0]; S];
    let four: [[u16; PADDED_WIDTH]; 4 * S] =
        core::array::from_fn(|row| [succ(row / 4); PADDED_WIDTH]);
    let four_p = [[1.0f32, 0.0, 0.0, 0.0]; 4 * S];
    let layouts = [
        Transitions::new_checked(S, 1, &run_end, &next, &prob).unwrap(),
        Transitions::padded_checked(S, 1, &one, &one_p).unwrap(),
        Transitions::padded_checked(S, 4, &four, &four_p).unwrap(),
    ];
    assert!(layouts[2].shares_next_states());
    let once = SolveOptions {
        tolerance: 1e-6,
        max_iterations: 1,
    };
    for transitions in layouts {
        let a_n = transitions.num_actions();
        let mdp = Mdp::new_checked(transitions, 0.5).unwrap();
        let r = [1.0f32; S];
        let reward = Reward::state(&mdp, &r).unwrap();
        let mut v = [0.0f32; S];
        let mut q = [0.0f32; 4 * S];
        let report = value_iteration(&mdp, reward, &mut v, &mut q[..S * a_n], once).unwrap();
        assert_eq!(report.status, SolveStatus::IterationLimit);
        assert_eq!(v, [1.0, 1.5, 1.0, 1.0], "value iteration, {a_n} action(s)");
        let mut v = [0.0f32; S];
        let report = evaluate_policy(&mdp, reward, &[0; S], &mut v, once).unwrap();
        assert_eq!(report.status, SolveStatus::IterationLimit);
        // Policy evaluation solves the absorbing state's self-loop: 1 / (1 - 1/2).
        assert_eq!(
            v,
            [1.0, 1.5, 1.0, 2.0],
            "policy evaluation, {a_n} action(s)"
        );
    }
}

/// Policy evaluation solves each state's self-loop within the sweep: one state that stays
/// with probability 1 reaches `r / (1 - gamma)` in its first sweep (value iteration's form
/// would move it by `gamma` of its error a sweep), on both layouts; and a self-loop whose
/// repeated pairs sum past 1 (within the row tolerance) still divides by a positive
/// `1 - gamma`, where `1 - gamma * stay` would turn the value's sign.
#[test]
fn policy_evaluation_solves_each_states_self_loop() {
    use crate::mdp::{Mdp, Reward, Transitions};
    let one_p = [[1.0f32, 0.0, 0.0, 0.0]];
    let layouts = [
        Transitions::new_checked(1, 1, &[1], &[0], &[1.0]).unwrap(),
        Transitions::padded_checked(1, 1, &[[0; PADDED_WIDTH]], &one_p).unwrap(),
    ];
    for transitions in layouts {
        let mdp = Mdp::new_checked(transitions, 0.9).unwrap();
        let reward = Reward::state(&mdp, &[1.0]).unwrap();
        let mut v = [0.0f32];
        let report = evaluate_policy(&mdp, reward, &[0], &mut v, SolveOptions::DEFAULT).unwrap();
        assert_eq!(v, [1.0 / (1.0 - 0.9f32)], "{report:?}");
        // The second sweep changes nothing: converged with a zero bound.
        assert_eq!(report.iterations, 2, "{report:?}");
        assert_eq!(report.error_bound, 0.0, "{report:?}");
    }
    let gamma = 1.0 - f32::EPSILON / 2.0;
    let over_p = [[0.6f32, 0.400_005, 0.0, 0.0]];
    let over = [
        Transitions::new_checked(1, 1, &[2], &[0, 0], &[0.6, 0.400_005]).unwrap(),
        Transitions::padded_checked(1, 1, &[[0; PADDED_WIDTH]], &over_p).unwrap(),
    ];
    for transitions in over {
        let mdp = Mdp::new_checked(transitions, gamma).unwrap();
        let reward = Reward::state(&mdp, &[1.0]).unwrap();
        let mut v = [0.0f32];
        let once = SolveOptions {
            max_iterations: 1,
            ..SolveOptions::DEFAULT
        };
        evaluate_policy(&mdp, reward, &[0], &mut v, once).unwrap();
        assert_eq!(
            v,
            [1.0 / (1.0 - gamma)],
            "padded {}",
            transitions.is_padded()
        );
    }
}

/// The blocks of a grid world at least eight wide are all independent (no state reads
/// one updated before it in its block), so they are updated four at once; on a 6-wide
/// grid a state's north neighbour is three states back in its half, and the blocks that
/// hold both are updated in state order. The layouts test compares both grids' policy
/// evaluations with the CSR layout's bit for bit.
#[test]
fn policy_blocks_are_independent_unless_a_state_reads_an_earlier_one_of_its_block() {
    use crate::mdp::{Mdp, PaddedStorage, Reward};
    use crate::worlds::{GridWorld, World};
    for (w, h, dependent) in [(10usize, 10usize, 0usize), (8, 8, 0), (6, 4, 6)] {
        let n = w * h;
        let g = GridWorld::new_checked(w, h, 0.1).unwrap();
        let mut storage = PaddedStorage::<100, 4>::new();
        let mdp = Mdp::new_checked(g.build_into_padded(&mut storage).unwrap(), 0.95).unwrap();
        let reward = [0.5f32; 100];
        let reward = Reward::state(&mdp, &reward[..n]).unwrap();
        let policy = [1u8; 100];
        let LayoutRows::Padded(rows) = mdp.transitions().layout_rows() else {
            panic!("padded");
        };
        let evaluation = PaddedEvaluation {
            rows,
            a_n: 4,
            gamma: 0.95,
            policy: &policy[..n],
        };
        let mut blocks = <PolicyRows>::new();
        assert!(blocks.fill(
            evaluation,
            reward.values(),
            1,
            &|r, _| r.first(),
            false,
            0..0
        ));
        let filled = &blocks.blocks[..blocks.len];
        assert_eq!(filled.len(), 2 * (n / 2).div_ceil(BLOCK_LANES), "{w}x{h}");
        let states: usize = filled.iter().map(|b| usize::from(b.lanes)).sum();
        assert_eq!(states, n, "{w}x{h}");
        let found = filled.iter().filter(|b| b.dependent).count();
        assert_eq!(found, dependent, "{w}x{h}");
    }
}

/// A policy that changes in one state copies that state's row again and looks again for
/// reads within its block: in a 16-state MDP whose action 0 stays and whose action 1 takes
/// state 14 halfway to state 8, updated before it in its block (8, 10, 12, 14), state 14
/// going with action 1 makes that block one to update in state order (the first block
/// untouched); the kept evaluator gives the bits of a fresh one for each policy.
#[test]
fn a_changed_state_of_a_block_is_looked_at_again() {
    use crate::mdp::{Mdp, Reward, Transitions};
    let mut next = [[0u16; PADDED_WIDTH]; 32];
    let mut prob = [[0.0f32; PADDED_WIDTH]; 32];
    for x in 0..16 {
        for a in 0..2 {
            next[2 * x + a] = [x as u16; PADDED_WIDTH];
            prob[2 * x + a] = [1.0, 0.0, 0.0, 0.0];
        }
    }
    next[2 * 14 + 1] = [8, 14, 14, 14];
    prob[2 * 14 + 1] = [0.5, 0.5, 0.0, 0.0];
    let transitions = Transitions::padded_checked(16, 2, &next, &prob).unwrap();
    let mdp = Mdp::new_checked(transitions, 0.9).unwrap();
    let reward: [f32; 16] = core::array::from_fn(|x| (x % 5) as f32 + 1.0);
    let reward = Reward::state(&mdp, &reward).unwrap();
    let stay = [0u8; 16];
    let mut toward_8 = stay;
    toward_8[14] = 1;
    let mut rows = <PolicyRows>::new();
    let mut evaluator = PolicyEvaluator::new(&mdp, reward, &mut rows);
    for policy in [&stay, &toward_8, &stay] {
        let (mut kept, mut fresh) = ([0.0f32; 16], [0.0f32; 16]);
        let a = evaluator
            .evaluate(policy, &mut kept, SolveOptions::DEFAULT)
            .unwrap();
        let b = evaluate_policy(&mdp, reward, policy, &mut fresh, SolveOptions::DEFAULT);
        assert_eq!(a, b.unwrap());
        assert_eq!(kept.map(f32::to_bits), fresh.map(f32::to_bits));
        let blocks = &evaluator.rows.blocks[..evaluator.rows.len];
        let dependent: [bool; 4] = core::array::from_fn(|b| blocks[b].dependent);
        assert_eq!(dependent, [false, policy[14] == 1, false, false]);
    }
}

/// The rows a policy evaluation keeps (lent to a workspace, or on the stack of
/// `evaluate_policy` and of a `solve_near` into a workspace without rows) are the 5.3 KiB the
/// README and `docs/EMBEDDED.md` count: 32 blocks of four states with their actions and the
/// copy of the values (4.4 KiB with `small-ram`, whose copy is 128 B).
#[test]
fn policy_rows_take_the_stack_the_docs_count() {
    assert_eq!(POLICY_BLOCKS * BLOCK_LANES, POLICY_ROWS_STATES);
    let size = core::mem::size_of::<PolicyRows>();
    let docs = if cfg!(feature = "small-ram") {
        4400..=4600
    } else {
        5200..=5500
    };
    assert!(docs.contains(&size), "{size} B");
    extern crate std;
    let shown = std::format!("{:?}", <PolicyRows>::new());
    assert!(shown.starts_with("PolicyRows"), "{shown}");
}

/// `policy_blocks` counts each half's blocks of four states: 16 states take 4 blocks, 5
/// take 2 (3 even states, 2 odd), 128 the default 32, and more than 128 none (those
/// evaluations read the MDP's rows).
#[test]
fn policy_blocks_count_each_halfs_blocks_of_four() {
    let counts = [0, 1, 2, 4, 5, 16, 17, 100, 128, 129, 1000].map(policy_blocks);
    assert_eq!(counts, [0, 1, 2, 2, 2, 4, 5, 26, 32, 0, 0]);
    assert_eq!(policy_blocks(POLICY_ROWS_STATES), POLICY_BLOCKS);
    let small = core::mem::size_of::<PolicyRows<{ policy_blocks(16) }>>();
    let block = core::mem::size_of::<PolicyBlock>();
    assert_eq!(
        small + (POLICY_BLOCKS - 4) * block,
        core::mem::size_of::<PolicyRows>()
    );
}

/// Rows sized to the MDP (`policy_blocks`) hold its policy's rows as the default does, and
/// rows too small for it hold nothing: every evaluation has the bits of a fresh one either
/// way, and a copy into rows too small holds nothing.
#[test]
fn rows_sized_to_the_mdp_or_too_small_give_the_bits_of_the_default() {
    use crate::mdp::{Mdp, PaddedStorage, Reward};
    use crate::worlds::{GridWorld, World};
    let g = GridWorld::new_checked(4, 4, 0.2).unwrap();
    let mut storage = PaddedStorage::<16, 4>::new();
    let mdp = Mdp::new_checked(g.build_into_padded(&mut storage).unwrap(), 0.9).unwrap();
    let reward: [f32; 16] = core::array::from_fn(|x| ((x * 5) % 7) as f32 / 6.0);
    let reward = Reward::state(&mdp, &reward).unwrap();
    let first: [u8; 16] = core::array::from_fn(|x| ((x * 3 + 1) % 4) as u8);
    let mut second = first;
    second[9] = (second[9] + 2) % 4;
    let mut sized = PolicyRows::<{ policy_blocks(16) }>::new();
    let mut small = PolicyRows::<3>::new();
    for policy in [&first, &first, &second] {
        let mut fresh = [0.0f32; 16];
        let want = evaluate_policy(&mdp, reward, policy, &mut fresh, SolveOptions::DEFAULT);
        for rows in [&mut *sized as &mut LentPolicyRows, &mut *small] {
            let mut values = [0.0f32; 16];
            let got = PolicyEvaluator::new(&mdp, reward, rows).evaluate(
                policy,
                &mut values,
                SolveOptions::DEFAULT,
            );
            assert_eq!(got, want);
            assert_eq!(values.map(f32::to_bits), fresh.map(f32::to_bits));
        }
        assert!(sized.is_held() && sized.holds(policy) && !small.is_held());
        let mut copy = PolicyRows::<3>::new();
        copy.copy_from(&sized);
        assert!(!copy.is_held());
    }
}

/// A [`PolicyEvaluator`] kept across policies copies the rows again for each new one:
/// every evaluation has the bits of a fresh [`evaluate_policy`] from the same values,
/// also when an earlier policy comes back and when the policy changes in one state (only
/// its row recopied), and a new evaluator over the same rows under another reward copies
/// them afresh.
#[test]
fn a_policy_evaluator_gives_each_policy_the_bits_of_a_fresh_evaluation() {
    use crate::mdp::{Mdp, PaddedStorage, Reward};
    use crate::worlds::{GridWorld, World};
    let g = GridWorld::new_checked(10, 10, 0.1).unwrap();
    let mut storage = PaddedStorage::<100, 4>::new();
    let mdp = Mdp::new_checked(g.build_into_padded(&mut storage).unwrap(), 0.95).unwrap();
    let mut reward = [0.0f32; 100];
    for (x, r) in reward.iter_mut().enumerate() {
        *r = ((x * 37) % 11) as f32 / 10.0;
    }
    let reward = Reward::state(&mdp, &reward).unwrap();
    let first: [u8; 100] = core::array::from_fn(|x| ((x * 7 + x / 3) % 4) as u8);
    let mut one_changed = first;
    one_changed[42] = (one_changed[42] + 1) % 4;
    let other = [2u8; 100];
    let loose = SolveOptions {
        tolerance: 1e-2,
        ..SolveOptions::DEFAULT
    };
    let mut rows = <PolicyRows>::new();
    let mut evaluator = PolicyEvaluator::new(&mdp, reward, &mut rows);
    let mut kept = [0.0f32; 100];
    let mut fresh = [0.0f32; 100];
    for (policy, options) in [
        (&first, loose),
        (&first, SolveOptions::DEFAULT),
        (&one_changed, SolveOptions::DEFAULT),
        (&other, loose),
        (&first, SolveOptions::DEFAULT),
    ] {
        let a = evaluator.evaluate(policy, &mut kept, options).unwrap();
        let b = evaluate_policy(&mdp, reward, policy, &mut fresh, options).unwrap();
        assert_eq!(a, b);
        assert_eq!(kept.map(f32::to_bits), fresh.map(f32::to_bits));
    }
    // The same rows under another reward: a new evaluator copies them afresh, even for
    // the policy they hold.
    let mut other_reward = [0.0f32; 100];
    for (x, r) in other_reward.iter_mut().enumerate() {
        *r = ((x * 13) % 7) as f32 / 3.0;
    }
    let other_reward = Reward::state(&mdp, &other_reward).unwrap();
    let mut evaluator = PolicyEvaluator::new(&mdp, other_reward, &mut rows);
    let (mut kept, mut fresh) = ([0.0f32; 100], [0.0f32; 100]);
    let a = evaluator
        .evaluate(&first, &mut kept, SolveOptions::DEFAULT)
        .unwrap();
    let b = evaluate_policy(
        &mdp,
        other_reward,
        &first,
        &mut fresh,
        SolveOptions::DEFAULT,
    );
    assert_eq!(a, b.unwrap());
    assert_eq!(kept.map(f32::to_bits), fresh.map(f32::to_bits));
}

/// `r` as a state-action reward of `mdp`, or as a state reward.
fn reward_of<'a>(mdp: &Mdp<'_>, r: &'a [f32], state_action: bool) -> Reward<'a> {
    if state_action {
        Reward::state_action(mdp, r).unwrap()
    } else {
        Reward::state(mdp, r).unwrap()
    }
}

/// `q_from_values_near` gives the bits of a full backup whatever states changed (none,
/// the first, the last, two far apart, all), for a state and a state-action reward, on
/// the padded grid (rows sharing their next states), the same grid in CSR, and a padded
/// MDP of two actions; the states it leaves to `near_q` are those whose reward kept its
/// bits.
#[test]
fn a_backup_near_a_known_one_gives_the_bits_of_a_full_backup() {
    use crate::mdp::{Mdp, PaddedStorage, TransitionStorage, Transitions};
    use crate::worlds::{GridWorld, World};
    let g = GridWorld::new_checked(10, 10, 0.1).unwrap();
    let mut padded = PaddedStorage::<100, 4>::new();
    let mut csr = TransitionStorage::<100, 4, 1600>::new();
    let mut next = [[0u16; PADDED_WIDTH]; 200];
    let mut prob = [[0.0f32; PADDED_WIDTH]; 200];
    for x in 0..100 {
        next[2 * x] = [x as u16; PADDED_WIDTH];
        prob[2 * x] = [1.0, 0.0, 0.0, 0.0];
        next[2 * x + 1] = [((x + 1) % 100) as u16, ((x + 37) % 100) as u16, 0, 0];
        prob[2 * x + 1] = [0.75, 0.25, 0.0, 0.0];
    }
    let mdps = [
        Mdp::new_checked(g.build_into_padded(&mut padded).unwrap(), 0.95).unwrap(),
        Mdp::new_checked(g.build_into(&mut csr).unwrap(), 0.95).unwrap(),
        Mdp::new_checked(
            Transitions::padded_checked(100, 2, &next, &prob).unwrap(),
            0.9,
        )
        .unwrap(),
    ];
    let values: [f32; 100] = core::array::from_fn(|x| ((x * 29) % 13) as f32 / 7.0 - 0.5);
    for mdp in &mdps {
        let a_n = mdp.num_actions();
        for state_action in [false, true] {
            let len = if state_action { 100 * a_n } else { 100 };
            let near: [f32; 400] = core::array::from_fn(|i| ((i * 37) % 11) as f32 / 10.0);
            let near = &near[..len];
            let mut near_q = [0.0f32; 400];
            q_from_values(
                mdp,
                reward_of(mdp, near, state_action),
                &values,
                &mut near_q[..100 * a_n],
            )
            .unwrap();
            let per_state = len / 100;
            for changed in [&[][..], &[0], &[99], &[3, 57], &[0, 42, 99]] {
                let mut now = [0.0f32; 400];
                now[..len].copy_from_slice(near);
                for &x in changed {
                    now[x * per_state + per_state - 1] += 0.25;
                }
                let (mut full, mut known) = ([0.0f32; 400], [0.0f32; 400]);
                let reward = reward_of(mdp, &now[..len], state_action);
                q_from_values(mdp, reward, &values, &mut full[..100 * a_n]).unwrap();
                let (q, near_q) = (&mut known[..100 * a_n], &near_q[..100 * a_n]);
                let backed_up = q_from_values_near(mdp, reward, &values, q, near, near_q);
                let what = (a_n, state_action, changed);
                // The states from the first to the last changed one.
                let expected = match changed {
                    [] => 0..0,
                    [first, .., last] => *first..last + 1,
                    [only] => *only..only + 1,
                };
                assert_eq!(backed_up, Ok(expected), "{what:?}");
                assert_eq!(full.map(f32::to_bits), known.map(f32::to_bits), "{what:?}");
                // The changed states' rows did change: the test sees a stale copy.
                for &x in changed {
                    let rows = x * a_n..(x + 1) * a_n;
                    assert_ne!(full[rows.clone()], near_q[rows], "{what:?} {x}");
                }
            }
            // Every state changed; and a near reward of another length is refused.
            let all: [f32; 400] = core::array::from_fn(|i| near.get(i).map_or(0.0, |r| r * 2.0));
            let (mut full, mut known) = ([0.0f32; 400], [0.0f32; 400]);
            let reward = reward_of(mdp, &all[..len], state_action);
            q_from_values(mdp, reward, &values, &mut full[..100 * a_n]).unwrap();
            let (q, near_q) = (&mut known[..100 * a_n], &near_q[..100 * a_n]);
            let short = &near[..len - 1];
            assert!(q_from_values_near(mdp, reward, &values, q, short, near_q).is_err());
            let backed_up = q_from_values_near(mdp, reward, &values, q, near, near_q);
            // The states from the first to the last one with a nonzero entry (doubled):
            // a state reward is 0 at states 0 and 99.
            let expected = if state_action { 0..100 } else { 1..99 };
            assert_eq!(backed_up, Ok(expected), "{len}");
            assert_eq!(full.map(f32::to_bits), known.map(f32::to_bits));
        }
    }
}

/// Rows resumed under another reward recopy the states whose reward or action changed
/// (and only those, so a stale row would show): each evaluation gives the bits of a fresh
/// one, for a state and a state-action reward.
#[test]
fn resumed_rows_recopy_the_states_whose_reward_or_action_changed() {
    use crate::mdp::{Mdp, PaddedStorage};
    use crate::worlds::{GridWorld, World};
    let g = GridWorld::new_checked(10, 10, 0.1).unwrap();
    let mut storage = PaddedStorage::<100, 4>::new();
    let mdp = Mdp::new_checked(g.build_into_padded(&mut storage).unwrap(), 0.95).unwrap();
    let first: [u8; 100] = core::array::from_fn(|x| ((x * 7 + x / 3) % 4) as u8);
    let mut second = first;
    second[7] = (second[7] + 1) % 4;
    for state_action in [false, true] {
        let len = if state_action { 400 } else { 100 };
        let before: [f32; 400] = core::array::from_fn(|i| ((i * 37) % 11) as f32 / 10.0);
        let mut after = before;
        // State 42's reward under its action in `first` and `second`, and states 0
        // and 99 (all entries for a state-action reward).
        for x in [0usize, 42, 99] {
            let entries = if state_action {
                4 * x..4 * x + 4
            } else {
                x..x + 1
            };
            for r in &mut after[entries] {
                *r += 0.5;
            }
        }
        let mut filled = <PolicyRows>::new();
        let mut values = [0.0f32; 100];
        let reward = reward_of(&mdp, &before[..len], state_action);
        PolicyEvaluator::new(&mdp, reward, &mut filled)
            .evaluate(&first, &mut values, SolveOptions::DEFAULT)
            .unwrap();
        // A copy holds what the rows held (the policy and its rows).
        let mut rows = <PolicyRows>::new();
        rows.copy_from(&filled);
        assert!(rows.is_held() && rows.holds(&first) && rows.len == filled.len);
        let mut held = &before;
        for (now, policy) in [(&after, &first), (&after, &second), (&before, &second)] {
            let reward = reward_of(&mdp, &now[..len], state_action);
            let changed = changed_states(&reward, &held[..len], 4);
            held = now;
            let (mut kept, mut fresh) = (values, values);
            let a = PolicyEvaluator::resume(&mdp, reward, &mut rows, changed)
                .evaluate(policy, &mut kept, SolveOptions::DEFAULT)
                .unwrap();
            let b = evaluate_policy(&mdp, reward, policy, &mut fresh, SolveOptions::DEFAULT);
            assert_eq!(a, b.unwrap(), "{state_action}");
            assert_eq!(
                kept.map(f32::to_bits),
                fresh.map(f32::to_bits),
                "{state_action}"
            );
            values = kept;
        }
    }
}

/// The chunked layout's sweep (with or without the feature `chunked-kernels`) solves with the
/// bits of the CSR layout: three states of two actions, rows of 1 to 6 pairs (two chunks).
#[test]
fn the_chunked_sweep_solves_with_the_bits_of_csr() {
    use crate::Transitions;
    use crate::mdp::{CHUNK_WIDTH, chunk_count, fill_chunks};
    let run_end = [6u32, 7, 10, 15, 16, 21];
    let next = [
        0u16, 1, 2, 0, 1, 2, 1, 0, 1, 2, 2, 1, 0, 1, 2, 0, 0, 1, 2, 1, 2,
    ];
    let sixth = 1.0 / 6.0;
    let prob = [
        sixth, sixth, sixth, sixth, sixth, sixth, 1.0, 0.25, 0.25, 0.5, 0.2, 0.2, 0.2, 0.2, 0.2,
        1.0, 0.2, 0.2, 0.2, 0.2, 0.2,
    ];
    assert_eq!(chunk_count(&run_end), 9);
    let (mut end, mut cn, mut cp) = (
        [0u32; 6],
        [[0u16; CHUNK_WIDTH]; 9],
        [[0f32; CHUNK_WIDTH]; 9],
    );
    fill_chunks((&run_end, &next, &prob), &mut end, &mut cn, &mut cp).unwrap();
    let csr = Transitions::new_checked(3, 2, &run_end, &next, &prob).unwrap();
    let chunked = Transitions::chunked_checked(3, 2, (&run_end, &next, &prob), &end, &cn, &cp);
    let solve = |t: Transitions<'_>| {
        let mdp = Mdp::new_checked(t, 0.9).unwrap();
        let r = [1.0f32, -0.5, 0.25];
        let reward = Reward::state(&mdp, &r).unwrap();
        let (mut v, mut q) = ([0.0f32; 3], [0.0f32; 6]);
        let report = value_iteration(&mdp, reward, &mut v, &mut q, SolveOptions::default());
        (report.unwrap(), v.map(f32::to_bits), q.map(f32::to_bits))
    };
    let want = solve(csr);
    assert!(want.0.iterations > 10, "{want:?}");
    assert_eq!(solve(chunked.unwrap()), want);
}
