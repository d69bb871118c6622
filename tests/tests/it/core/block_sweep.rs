//! Value iteration's sweep over a block of states (`solve::BlockSweep`) and the stop rule as a
//! value (`solve::StopRule`), on every layout (CSR, chunked, padded with four actions whose
//! rows share their next states, padded with two actions that do not) and both reward kinds:
//! the block of every state is value iteration's sweep to the bit, with the same residuals,
//! statuses and report; any other block updates its states, and only them, in the even/odd
//! order of their offsets from its first state, as a state-by-state reference computes them;
//! the constructor and the sweep refuse what does not fit. `Transitions::reads_of` holds every
//! value a block's sweep reads and no more (the chunked layout with its padding elsewhere
//! and the wide layouts too).

use std::cell::Cell;
use std::ops::Range;

use active_irl_core::mdp::{CHUNK_WIDTH, PADDED_WIDTH, chunk_count, fill_chunks};
use active_irl_core::solve::{BlockSweep, StopRule, ValueIteration, value_iteration};
use active_irl_core::{Error, Field, Mdp, Reward, RewardKind, SolveOptions, Transitions};
use active_irl_tests::strategies::{
    OwnedMdp, PaddedGrid, WidePaddedGrid, seeded_random_mdp, seeded_reward,
};
use rand_core::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

const OPTIONS: SolveOptions = SolveOptions {
    tolerance: 1e-6,
    max_iterations: 400,
};

/// The padded rows of an MDP: next states and probabilities.
type PaddedRows = (Vec<[u16; PADDED_WIDTH]>, Vec<[f32; PADDED_WIDTH]>);

/// One MDP's transitions in the CSR layout, its chunks, and its padded rows.
struct Layouts {
    csr: OwnedMdp,
    chunks: (Vec<u32>, Vec<[u16; CHUNK_WIDTH]>, Vec<[f32; CHUNK_WIDTH]>),
    padded: Option<PaddedRows>,
}

impl Layouts {
    fn new(csr: OwnedMdp, padded: Option<PaddedRows>) -> Self {
        let c = chunk_count(&csr.run_end);
        let mut chunks = (
            vec![0; csr.run_end.len()],
            vec![[0; 4]; c],
            vec![[0.0; 4]; c],
        );
        let rows = (&csr.run_end[..], &csr.next[..], &csr.prob[..]);
        fill_chunks(rows, &mut chunks.0, &mut chunks.1, &mut chunks.2).unwrap();
        Layouts {
            csr,
            chunks,
            padded,
        }
    }

    /// A slippery grid world, with its padded rows (sharing their next states).
    fn grid(side: usize) -> Self {
        let g = PaddedGrid::new(side);
        Layouts::new(g.csr, Some((g.next, g.prob)))
    }

    /// A seeded random MDP of two actions and at most three next states a row, with the
    /// padded rows of the same pairs (which do not share their next states).
    fn random(states: usize) -> Self {
        let csr = seeded_random_mdp(states, 2);
        let padded = (0..csr.run_end.len())
            .map(|row| {
                let start = row.checked_sub(1).map_or(0, |r| csr.run_end[r] as usize);
                let end = csr.run_end[row] as usize;
                let (mut n, mut p) = ([0u16; 4], [0f32; 4]);
                n[..end - start].copy_from_slice(&csr.next[start..end]);
                p[..end - start].copy_from_slice(&csr.prob[start..end]);
                (n, p)
            })
            .unzip();
        Layouts::new(csr, Some(padded))
    }

    /// Each layout's MDP, named.
    fn mdps(&self) -> Vec<(&'static str, Mdp<'_>)> {
        let c = &self.csr;
        let (s, a) = (c.num_states, c.num_actions);
        let csr = (&c.run_end[..], &c.next[..], &c.prob[..]);
        let (e, n, p) = &self.chunks;
        let mut mdps = vec![
            ("csr", c.mdp()),
            (
                "chunked",
                Mdp::new_checked(
                    Transitions::chunked_checked(s, a, csr, e, n, p).unwrap(),
                    c.gamma,
                )
                .unwrap(),
            ),
        ];
        if let Some((n, p)) = &self.padded {
            let t = Transitions::padded_checked(s, a, n, p).unwrap();
            mdps.push(("padded", Mdp::new_checked(t, c.gamma).unwrap()));
        }
        mdps
    }
}

fn bits(v: &[f32]) -> Vec<u32> {
    v.iter().map(|x| x.to_bits()).collect()
}

fn cells(v: &mut [f32]) -> &[Cell<f32>] {
    Cell::from_mut(v).as_slice_of_cells()
}

/// The sweep of `states` state by state from the transitions' pairs, in the even/odd order
/// of the offsets from the first: each row's sum from `+0` in pair order, the state reward
/// added after the largest row's (`r(x) + gamma max_a E_a`), a state-action reward to each
/// row's (`max_a r(x,a) + gamma E_a`). Returns the largest change.
fn reference_sweep(mdp: &Mdp<'_>, reward: &Reward<'_>, v: &mut [f32], states: Range<usize>) -> f32 {
    let (t, a_n, gamma, r) = (
        mdp.transitions(),
        mdp.num_actions(),
        mdp.gamma(),
        reward.values(),
    );
    let order = states
        .clone()
        .step_by(2)
        .chain(states.clone().skip(1).step_by(2));
    let mut residual = 0.0f32;
    for x in order {
        let mut best = f32::NEG_INFINITY;
        for a in 0..a_n {
            let (next, prob) = t.run(x, a).unwrap();
            let mut e = 0.0f32;
            for (&y, &p) in next.iter().zip(prob) {
                e += p * v[y as usize];
            }
            let q = match reward.kind() {
                RewardKind::State => e,
                RewardKind::StateAction => r[x * a_n + a] + gamma * e,
            };
            if q > best {
                best = q;
            }
        }
        let value = match reward.kind() {
            RewardKind::State => r[x] + gamma * best,
            RewardKind::StateAction => best,
        };
        residual = residual.max((value - v[x]).abs());
        v[x] = value;
    }
    residual
}

fn cases() -> Vec<Layouts> {
    vec![Layouts::grid(10), Layouts::grid(23), Layouts::random(97)]
}

#[test]
fn the_block_of_every_state_is_a_sweep_of_value_iteration() {
    for layouts in cases() {
        for (name, mdp) in layouts.mdps() {
            for kind in [RewardKind::State, RewardKind::StateAction] {
                let r = seeded_reward(&mdp, kind, 3);
                let reward = Reward::new_checked(&mdp, kind, &r).unwrap();
                let (s, a) = (mdp.num_states(), mdp.num_actions());
                let what = format!("{name}, {s} states, {kind:?}");
                let (mut v, mut q) = (vec![0.0; s], vec![0.0; s * a]);
                let mut vi =
                    ValueIteration::new_checked(&mdp, reward, &mut v, &mut q, OPTIONS).unwrap();
                let mut block_v = vec![0.0; s];
                let block = BlockSweep::new_checked(&mdp, reward, 0..s).unwrap();
                let mut stop = StopRule::new_checked(&mdp, &reward, &block_v, OPTIONS).unwrap();
                let status = loop {
                    let residual = block.sweep(cells(&mut block_v)).unwrap();
                    assert_eq!(residual.to_bits(), vi.step().to_bits(), "{what}");
                    stop.record(residual, || active_irl_core::solve::max_abs(&block_v));
                    assert_eq!(stop.status(), vi.status(), "{what}");
                    if let Some(status) = stop.status() {
                        break status;
                    }
                };
                drop(vi);
                assert_eq!(bits(&v), bits(&block_v), "{what}");
                // The report of a whole solve: the same status, sweeps, residual and bound.
                let (mut v, mut q) = (vec![0.0; s], vec![0.0; s * a]);
                let solved = value_iteration(&mdp, reward, &mut v, &mut q, OPTIONS).unwrap();
                assert_eq!(stop.report(status), solved, "{what}");
                assert_eq!(stop.iterations(), solved.iterations, "{what}");
                assert_eq!(bits(&v), bits(&block_v), "{what}");
            }
        }
    }
}

#[test]
fn a_block_updates_its_states_in_even_odd_order_and_no_other() {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(17);
    for layouts in cases() {
        for (name, mdp) in layouts.mdps() {
            let s = mdp.num_states();
            for kind in [RewardKind::State, RewardKind::StateAction] {
                let r = seeded_reward(&mdp, kind, 5);
                let reward = Reward::new_checked(&mdp, kind, &r).unwrap();
                let start: Vec<f32> = seeded_reward(&mdp, RewardKind::State, 9);
                // Blocks that start at even and odd states, one state, the last ones, none.
                let mut blocks = vec![0..1, s - 1..s, 3..3, 1..s, s / 2..s];
                for _ in 0..8 {
                    let a = (rng.next_u32() as usize) % s;
                    let b = (rng.next_u32() as usize) % (s + 1);
                    blocks.push(a.min(b)..a.max(b));
                }
                for states in blocks {
                    let what = format!("{name}, {s} states, {kind:?}, {states:?}");
                    let sweep = BlockSweep::new_checked(&mdp, reward, states.clone()).unwrap();
                    assert_eq!(sweep.states(), states, "{what}");
                    let (mut got, mut want) = (start.clone(), start.clone());
                    for _ in 0..3 {
                        let residual = sweep.sweep(cells(&mut got)).unwrap();
                        let expected = reference_sweep(&mdp, &reward, &mut want, states.clone());
                        assert_eq!(residual.to_bits(), expected.to_bits(), "{what}");
                        assert_eq!(bits(&got), bits(&want), "{what}");
                    }
                    let outside = (0..s).filter(|x| !states.contains(x));
                    for x in outside {
                        assert_eq!(got[x].to_bits(), start[x].to_bits(), "{what}: state {x}");
                    }
                }
            }
        }
    }
}

#[test]
fn a_block_sweep_refuses_what_does_not_fit() {
    let layouts = Layouts::grid(4);
    let (_, mdp) = layouts.mdps().remove(0);
    let r = vec![0.5; 16];
    let reward = Reward::state(&mdp, &r).unwrap();
    let past_end = Error::Index {
        field: Field::States,
        at: 1,
        value: 17,
        limit: 17,
    };
    assert_eq!(
        BlockSweep::new_checked(&mdp, reward, 0..17).unwrap_err(),
        past_end
    );
    let backwards = Error::Index {
        field: Field::States,
        at: 0,
        value: 5,
        limit: 4,
    };
    #[allow(clippy::reversed_empty_ranges)]
    let range = 5..3;
    assert_eq!(
        BlockSweep::new_checked(&mdp, reward, range).unwrap_err(),
        backwards
    );
    // A reward of another MDP (another length).
    let other = Layouts::grid(3);
    let (_, small) = other.mdps().remove(0);
    let small_r = vec![0.5; 9];
    let small_reward = Reward::state(&small, &small_r).unwrap();
    assert!(matches!(
        BlockSweep::new_checked(&mdp, small_reward, 0..4),
        Err(Error::Shape {
            field: Field::Reward,
            ..
        })
    ));
    // Values of another length; an empty block sweeps nothing.
    let sweep = BlockSweep::new_checked(&mdp, reward, 16..16).unwrap();
    let mut short = vec![0.0; 15];
    assert!(matches!(
        sweep.sweep(cells(&mut short)),
        Err(Error::Shape {
            field: Field::Values,
            ..
        })
    ));
    let mut v = vec![1.0; 16];
    assert_eq!(sweep.sweep(cells(&mut v)), Ok(0.0));
    assert_eq!(v, vec![1.0; 16]);
    // The stop rule checks what value iteration checks.
    let mut v = vec![0.0; 16];
    v[3] = f32::NAN;
    assert_eq!(
        StopRule::new_checked(&mdp, &reward, &v, OPTIONS).unwrap_err(),
        Error::NotFinite {
            field: Field::Values,
            at: 3
        }
    );
    let bad = SolveOptions {
        max_iterations: 0,
        ..OPTIONS
    };
    assert!(StopRule::new_checked(&mdp, &reward, &[0.0; 16], bad).is_err());
    assert!(StopRule::new_checked(&mdp, &reward, &[0.0; 15], OPTIONS).is_err());
}

/// The chunks of `layouts` with the padding of each row's last chunk naming a state far from
/// the row's (`S - 1`, `S - 2`, `S - 3` in turn, or `0`): allowed, and read by the sweep.
fn padding_elsewhere(layouts: &Layouts) -> Vec<[u16; CHUNK_WIDTH]> {
    let (c, (ends, next, _)) = (&layouts.csr, &layouts.chunks);
    let s = c.num_states;
    let mut next = next.clone();
    for (row, &end) in c.run_end.iter().enumerate() {
        let start = row.checked_sub(1).map_or(0, |r| c.run_end[r] as usize);
        let len = end as usize - start;
        let last = ends[row] as usize - 1;
        if !len.is_multiple_of(CHUNK_WIDTH) {
            let far = [s - 1, s - 2, s - 3, 0][row % 4] as u16;
            next[last][len % CHUNK_WIDTH..].fill(far);
        }
    }
    next
}

/// The smallest range that holds `states` and every next state the rows of `states` store,
/// from the pairs (the padded layouts' zero pairs among them) or from the chunks given.
fn span_by_hand(
    mdp: &Mdp<'_>,
    states: Range<usize>,
    chunks: Option<(&[u32], &[[u16; CHUNK_WIDTH]])>,
) -> Range<usize> {
    let (t, a_n) = (mdp.transitions(), mdp.num_actions());
    let (mut low, mut high) = (states.start, states.end);
    for x in states {
        for a in 0..a_n {
            let named: Vec<usize> = match chunks {
                Some((ends, next)) => {
                    let row = x * a_n + a;
                    let first = row.checked_sub(1).map_or(0, |r| ends[r] as usize);
                    next[first..ends[row] as usize]
                        .iter()
                        .flatten()
                        .map(|&y| y as usize)
                        .collect()
                }
                None => t.pairs(x, a).unwrap().map(|(y, _)| y).collect(),
            };
            for y in named {
                (low, high) = (low.min(y), high.max(y + 1));
            }
        }
    }
    low..high
}

/// `reads_of` is every value a block's sweep reads: sweeping the block over values that are
/// NaN outside it gives the bits of the sweep over the values themselves (a NaN read even
/// with probability 0 would show); and no more: its ends are those of the block or states
/// that its rows name (every layout, the chunked layout with its padding elsewhere too).
#[test]
fn a_block_reads_the_values_of_reads_of_and_no_others() {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(23);
    for layouts in cases() {
        let far = padding_elsewhere(&layouts);
        let c = &layouts.csr;
        let (s, a) = (c.num_states, c.num_actions);
        let csr = (&c.run_end[..], &c.next[..], &c.prob[..]);
        let (ends, next, prob) = &layouts.chunks;
        let t = Transitions::chunked_checked(s, a, csr, ends, &far, prob).unwrap();
        let elsewhere = Mdp::new_checked(t, c.gamma).unwrap();
        // The chunked layouts' spans counted from their chunks, the others' from the pairs.
        let mut mdps: Vec<_> = layouts
            .mdps()
            .into_iter()
            .map(|(n, m)| (n, m, (n == "chunked").then_some((&ends[..], &next[..]))))
            .collect();
        let far_chunks = Some((&ends[..], &far[..]));
        mdps.push(("chunked, padding elsewhere", elsewhere, far_chunks));
        for (name, mdp, chunks) in mdps {
            let r = seeded_reward(&mdp, RewardKind::State, 2);
            let reward = Reward::state(&mdp, &r).unwrap();
            let start = seeded_reward(&mdp, RewardKind::State, 4);
            let mut blocks = vec![0..s, 0..1, s - 1..s, 5..5, s..s];
            for _ in 0..10 {
                let (x, y) = (
                    rng.next_u32() as usize % s,
                    rng.next_u32() as usize % (s + 1),
                );
                blocks.push(x.min(y)..x.max(y));
            }
            for states in blocks {
                let what = format!("{name}, {s} states, {states:?}");
                let reads = mdp.transitions().reads_of(states.clone());
                assert_eq!(reads, span_by_hand(&mdp, states.clone(), chunks), "{what}");
                let mut nan = start.clone();
                for (x, v) in nan.iter_mut().enumerate() {
                    if !reads.contains(&x) {
                        *v = f32::NAN;
                    }
                }
                let mut want = start.clone();
                let sweep = BlockSweep::new_checked(&mdp, reward, states.clone()).unwrap();
                let residual = sweep.sweep(cells(&mut nan)).unwrap();
                assert_eq!(
                    residual.to_bits(),
                    sweep.sweep(cells(&mut want)).unwrap().to_bits(),
                    "{what}"
                );
                assert_eq!(bits(&nan[states.clone()]), bits(&want[states]), "{what}");
            }
        }
    }
}

/// `reads_of` in the wide layouts (a grid past 65,535 states, padded and shared) and out of
/// range: clipped to the states.
#[test]
fn reads_of_holds_a_wide_grids_neighbours_and_clips_its_range() {
    let grid = WidePaddedGrid::new(300);
    for mdp in [grid.mdp(), grid.shared_mdp()] {
        let t = mdp.transitions();
        for states in [0..1, 300..600, 45_000..46_000, 89_999..90_000] {
            assert_eq!(
                t.reads_of(states.clone()),
                span_by_hand(&mdp, states.clone(), None)
            );
        }
        // A row of the grid reaches the rows above and below it, no further.
        assert_eq!(t.reads_of(300..600), 0..900);
        assert_eq!(t.reads_of(89_000..200_000), 88_700..90_000);
        assert_eq!(t.reads_of(95_000..96_000), 90_000..90_000);
    }
}
