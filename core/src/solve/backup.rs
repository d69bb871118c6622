//! The `Q` backup `Q(x,a) = r(x,a) + gamma sum_y P_a(x,y) V(y)` of given values, in full or
//! near a known one, per layout of the transitions.

use core::ops::Range;

use super::scan::at;
use crate::error::{Error, Field, check_len};
#[cfg(feature = "wide-states")]
use crate::mdp::SharedRows;
use crate::mdp::{
    LayoutRows, Mdp, PADDED_WIDTH, PaddedRows, Reward, RewardKind, Rows, SmallValues, StateIndex,
    Values, padded_dot, padded_dot_gathered, padded_dots_gathered, padded_gather,
};

/// `Q(x,a) = r(x,a) + gamma sum_y P_a(x,y) V(y)` for given values (one backup, no max).
pub fn q_from_values(
    mdp: &Mdp<'_>,
    reward: Reward<'_>,
    values: &[f32],
    q: &mut [f32],
) -> Result<(), Error> {
    q_from_values_in(mdp, reward, values, q, None)
}

/// [`q_from_values`], a small MDP's values copied into `small` (lent by the caller: not in a
/// stack frame) when it is given.
pub(crate) fn q_from_values_in(
    mdp: &Mdp<'_>,
    reward: Reward<'_>,
    values: &[f32],
    q: &mut [f32],
    small: Option<&mut SmallValues>,
) -> Result<(), Error> {
    let (s, a_n) = (mdp.num_states(), mdp.num_actions());
    check_len(Field::Reward, reward.values(), reward.kind().len(s, a_n))?;
    check_len(Field::Values, values, s)?;
    check_len(Field::Q, q, s * a_n)?;
    let small = small.and_then(|small| small.fill(values).then_some(&*small));
    backup_q_of(mdp, &reward, values, q, 0..values.len(), small);
    Ok(())
}

/// [`q_from_values`] for a reward near one whose backup of the same `values` is known:
/// `near_q` must be `q_from_values(mdp, near_reward, values)` (the same MDP, a reward of the
/// same kind). A state whose reward entries have the bits of `near_reward`'s takes its `Q`
/// rows from `near_q` (the same sums of the same numbers); the states from the first to the
/// last one whose reward changed are backed up. The result has the bits of
/// [`q_from_values`]. PolicyWalk's proposal changes one parameter: for a tabular state
/// reward, one state's rows. Returns the states backed up (empty when no reward changed):
/// outside them the reward is `near_reward`'s, to the bit.
pub fn q_from_values_near(
    mdp: &Mdp<'_>,
    reward: Reward<'_>,
    values: &[f32],
    q: &mut [f32],
    near_reward: &[f32],
    near_q: &[f32],
) -> Result<Range<usize>, Error> {
    q_from_values_near_in(mdp, reward, (values, q), (near_reward, near_q), None)
}

/// [`q_from_values_near`], a small MDP's values copied into `small` (lent by the caller: not
/// in a stack frame) when it is given.
pub(crate) fn q_from_values_near_in(
    mdp: &Mdp<'_>,
    reward: Reward<'_>,
    (values, q): (&[f32], &mut [f32]),
    (near_reward, near_q): (&[f32], &[f32]),
    small: Option<&mut SmallValues>,
) -> Result<Range<usize>, Error> {
    let (s, a_n) = (mdp.num_states(), mdp.num_actions());
    let r = reward.values();
    check_len(Field::Reward, r, reward.kind().len(s, a_n))?;
    check_len(Field::Reward, near_reward, r.len())?;
    check_len(Field::Values, values, s)?;
    check_len(Field::Q, q, s * a_n)?;
    check_len(Field::Q, near_q, s * a_n)?;
    // Equal lengths (checked): a copy without a length assertion.
    crate::error::copy_checked(q, near_q);
    // Every state backed up in the range gets the bits it had, changed or not.
    let changed = changed_states(&reward, near_reward, a_n);
    if !changed.is_empty() {
        let small = small.and_then(|small| small.fill(values).then_some(&*small));
        backup_q_of(mdp, &reward, values, q, changed.clone(), small);
    }
    Ok(changed)
}

/// The states from the first to the last one with a reward entry that differs in its bits
/// between `reward` and `near_reward` (of the same length), empty when none does.
pub(crate) fn changed_states(reward: &Reward<'_>, near_reward: &[f32], a_n: usize) -> Range<usize> {
    let r = reward.values();
    let differs = |(now, then): (&f32, &f32)| now.to_bits() != then.to_bits();
    let Some(first) = r.iter().zip(near_reward).position(differs) else {
        return 0..0;
    };
    let last = r
        .iter()
        .zip(near_reward)
        .rposition(differs)
        .unwrap_or(first);
    // The entries of one state: 1, or `A` (at least 1: checked).
    let per_state = reward.kind().len(1, a_n).max(1);
    first / per_state..last / per_state + 1
}

/// `q = r + gamma P v` for every state-action (checked inputs), reading `v` from `small`
/// when it is given (a [`SmallValues`] copy of it: no second copy).
pub(super) fn backup_q_from(
    mdp: &Mdp<'_>,
    reward: &Reward<'_>,
    v: &[f32],
    small: Option<&SmallValues>,
    q: &mut [f32],
) {
    backup_q_of(mdp, reward, v, q, 0..v.len(), small);
}

/// [`backup_q_from`] for the states in `states` (a range within `0..S`); the other states' `Q`
/// rows are left as they are; `small`: a [`SmallValues`] copy of `v` to read from, if the
/// caller holds one. (One copy for both: the firmware's flash.)
#[inline(never)]
fn backup_q_of(
    mdp: &Mdp<'_>,
    reward: &Reward<'_>,
    v: &[f32],
    q: &mut [f32],
    states: Range<usize>,
    small: Option<&SmallValues>,
) {
    let a_n = mdp.num_actions();
    let gamma = mdp.gamma();
    if v.is_empty() {
        return;
    }
    let padded = matches!(mdp.transitions().layout_rows(), LayoutRows::Padded(_));
    if small.is_none() && padded && SmallValues::fits(v.len()) {
        return backup_q_copying(mdp, reward, v, q, states);
    }
    let r = reward.values();
    match (reward.kind(), mdp.transitions().layout_rows()) {
        (RewardKind::State, LayoutRows::Padded(rows)) => {
            let value = |x, _, e| at(r, x) + gamma * e;
            padded_backup(rows, a_n, (v, small), q, states, value)
        }
        (RewardKind::StateAction, LayoutRows::Padded(rows)) => {
            let value = |_, row, e| at(r, row) + gamma * e;
            padded_backup(rows, a_n, (v, small), q, states, value)
        }
        (_, LayoutRows::Csr(rows)) => rows_backup(rows, reward, gamma, a_n, v, q, states),
        (_, LayoutRows::Chunked(rows)) => rows_backup(rows, reward, gamma, a_n, v, q, states),
        #[cfg(feature = "wide-states")]
        (RewardKind::State, LayoutRows::WidePadded(rows)) => {
            let value = |x, _, e| at(r, x) + gamma * e;
            padded_backup(rows, a_n, (v, None), q, states, value)
        }
        #[cfg(feature = "wide-states")]
        (RewardKind::StateAction, LayoutRows::WidePadded(rows)) => {
            let value = |_, row, e| at(r, row) + gamma * e;
            padded_backup(rows, a_n, (v, None), q, states, value)
        }
        #[cfg(feature = "wide-states")]
        (RewardKind::State, LayoutRows::WideShared(rows)) => {
            let value = |x, _, e| at(r, x) + gamma * e;
            shared_backup(rows, a_n, (v, q), states, &value)
        }
        #[cfg(feature = "wide-states")]
        (RewardKind::StateAction, LayoutRows::WideShared(rows)) => {
            let value = |_, row, e| at(r, row) + gamma * e;
            shared_backup(rows, a_n, (v, q), states, &value)
        }
        #[cfg(feature = "wide-states")]
        (_, LayoutRows::WideCsr(rows)) => rows_backup(rows, reward, gamma, a_n, v, q, states),
    }
}

/// [`backup_q_of`] over a layout's [`Rows`] (the CSR and the chunked layouts).
#[inline(always)]
fn rows_backup<R: Rows>(
    rows: R,
    reward: &Reward<'_>,
    gamma: f32,
    a_n: usize,
    v: &[f32],
    q: &mut [f32],
    states: Range<usize>,
) {
    let first = states.start.saturating_mul(a_n);
    let rows_of_states = q.iter_mut().enumerate().skip(first);
    for (row, q_row) in rows_of_states.take(states.len().saturating_mul(a_n)) {
        // `a_n >= 1` (checked); `max(1)` lets the compiler drop the division panic.
        *q_row = reward.at(row / a_n.max(1), row) + gamma * rows.expectation(row, v);
    }
}

/// [`backup_q`] over the padded layout, state by state: `q(x, a) = value(x, row, E_row[v])`
/// (reading `v` from the caller's [`SmallValues`] copy of it when there is one).
#[inline(always)]
fn padded_backup<I: StateIndex>(
    rows: PaddedRows<'_, I>,
    a_n: usize,
    (v, small): (&[f32], Option<&SmallValues>),
    q: &mut [f32],
    states: Range<usize>,
    value: impl Fn(usize, usize, f32) -> f32,
) {
    match small {
        Some(small) => padded_backup_in(rows, a_n, small, q, states, &value),
        None => padded_backup_in(rows, a_n, v, q, states, &value),
    }
}

/// [`backup_q_of`] through a [`SmallValues`] copy of `v` of its own (`v` of at most `SMALL_STATES`
/// entries). Not inlined: the copy (1 KiB) is in this frame only, not in its callers'; and
/// the sweep that reads it is [`backup_q_of`]'s own, not a second one.
#[inline(never)]
fn backup_q_copying(
    mdp: &Mdp<'_>,
    reward: &Reward<'_>,
    v: &[f32],
    q: &mut [f32],
    states: Range<usize>,
) {
    let mut small = const { SmallValues::empty() };
    let small = small.fill(v).then_some(&small);
    backup_q_of(mdp, reward, v, q, states, small);
}

/// [`padded_backup`] reading from `reads`. Four actions (the grid-worlds') take each state's
/// rows and `Q` entries as fixed-size arrays, so the loop over them unrolls.
#[inline(always)]
fn padded_backup_in<V: Values + ?Sized, I: StateIndex>(
    rows: PaddedRows<'_, I>,
    a_n: usize,
    reads: &V,
    q: &mut [f32],
    states: Range<usize>,
    value: &impl Fn(usize, usize, f32) -> f32,
) {
    let first = states.start;
    if a_n == 4 {
        // Out of range (not the case: the callers' ranges lie in `0..S`): no state.
        let next = rows.next.as_chunks::<4>().0.get(states.clone());
        let (prob, q) = four_rows_of(rows.prob, q, states);
        let states = next.unwrap_or(&[]).iter().zip(prob).zip(q);
        if rows.shared_next {
            padded_states_backup::<true, _, _, _, _, _>(states, first, 4, reads, value);
        } else {
            padded_states_backup::<false, _, _, _, _, _>(states, first, 4, reads, value);
        }
    } else if a_n > 0 {
        // `max(1)` where the chunks are made: no zero-size or division panic path.
        let a_n = a_n.max(1);
        let of_states = states.start.saturating_mul(a_n)..states.end.saturating_mul(a_n);
        let mut next = rows.next.get(of_states).unwrap_or(&[]).chunks_exact(a_n);
        let next = core::iter::from_fn(move || next.next());
        let states = rows_of(next, (rows.prob, q), states, a_n);
        padded_states_backup::<false, _, _, _, _, _>(states, first, a_n, reads, value);
    }
}

/// [`backup_q_of`] over the shared layout: [`padded_backup_in`]'s loops over each state's
/// next states, stored once for it.
#[cfg(feature = "wide-states")]
#[inline(always)]
fn shared_backup(
    rows: SharedRows<'_>,
    a_n: usize,
    (v, q): (&[f32], &mut [f32]),
    states: Range<usize>,
    value: &impl Fn(usize, usize, f32) -> f32,
) {
    let first = states.start;
    let next = rows
        .next
        .as_chunks::<1>()
        .0
        .get(states.clone())
        .unwrap_or(&[]);
    if a_n == 4 {
        let (prob, q) = four_rows_of(rows.prob, q, states);
        let states = next.iter().zip(prob).zip(q);
        padded_states_backup::<true, _, _, _, _, _>(states, first, 4, v, value);
    } else {
        // `max(1)`: no zero-size or division panic path (a checked MDP has an action).
        let states = rows_of(next.iter(), (rows.prob, q), states, a_n.max(1));
        padded_states_backup::<true, _, _, _, _, _>(states, first, a_n, v, value);
    }
}

/// The probabilities and the `Q` entries of the states `states` of four actions, as a
/// state's four rows; none out of range (the callers' ranges lie in `0..S`).
#[inline(always)]
fn four_rows_of<'a, 'q>(
    prob: &'a [[f32; PADDED_WIDTH]],
    q: &'q mut [f32],
    states: Range<usize>,
) -> (&'a [[[f32; PADDED_WIDTH]; 4]], &'q mut [[f32; 4]]) {
    let prob = prob.as_chunks::<4>().0.get(states.clone()).unwrap_or(&[]);
    (
        prob,
        q.as_chunks_mut::<4>().0.get_mut(states).unwrap_or(&mut []),
    )
}

/// Each state of `states` with its next states (`next`, one item a state), its `a_n` rows'
/// probabilities and its `Q` entries, `a_n >= 1`. The chunks are taken in step by hand, not by
/// `zip`, whose length (a division by the chunk size in an outlined `Zip::new`) would keep a
/// panic path.
#[inline(always)]
fn rows_of<'a, 'q, T>(
    mut next: impl Iterator<Item = T>,
    (prob, q): (&'a [[f32; PADDED_WIDTH]], &'q mut [f32]),
    states: Range<usize>,
    a_n: usize,
) -> impl Iterator<Item = ((T, &'a [[f32; PADDED_WIDTH]]), &'q mut [f32])> {
    let rows = states.start.saturating_mul(a_n)..states.end.saturating_mul(a_n);
    let mut prob = prob.get(rows.clone()).unwrap_or(&[]).chunks_exact(a_n);
    let mut q = q.get_mut(rows).unwrap_or(&mut []).chunks_exact_mut(a_n);
    core::iter::from_fn(move || Some(((next.next()?, prob.next()?), q.next()?)))
}

/// The loop of [`padded_backup_in`] over the states' rows and `Q` entries (`N`, `P` and `Q` a
/// state's next states, probabilities and `Q` entries: slices, or arrays of the action count
/// `a_n`).
///
/// `SHARED`: every state's rows list the same next states (as in [`padded_states_sweep`](super::value_iteration::padded_states_sweep)),
/// so the state's next values are read once, from its first row, for all of its rows: the
/// same products added in the same order, so the same bits.
#[inline(always)]
fn padded_states_backup<'a, 'q, const SHARED: bool, V, N, P, Q, I>(
    states: impl Iterator<Item = ((&'a N, &'a P), &'q mut Q)>,
    first: usize,
    a_n: usize,
    reads: &V,
    value: &impl Fn(usize, usize, f32) -> f32,
) where
    V: Values + ?Sized,
    N: AsRef<[[I; PADDED_WIDTH]]> + ?Sized + 'a,
    P: AsRef<[[f32; PADDED_WIDTH]]> + ?Sized + 'a,
    Q: AsMut<[f32]> + ?Sized + 'q,
    I: StateIndex,
{
    for (i, ((next, prob), q_x)) in states.enumerate() {
        let x = first + i;
        if SHARED {
            let Some(values) = next.as_ref().first().and_then(|n| padded_gather(n, reads)) else {
                return;
            };
            // Four actions (the grid-worlds'): the four rows' sums side by side.
            if let Ok(prob) = <&[[f32; PADDED_WIDTH]; 4]>::try_from(prob.as_ref()) {
                let expected = padded_dots_gathered(prob, &values);
                for (a, (e, q_row)) in expected.into_iter().zip(q_x.as_mut()).enumerate() {
                    *q_row = value(x, x * a_n + a, e);
                }
                continue;
            }
            for (a, (p, q_row)) in prob.as_ref().iter().zip(q_x.as_mut()).enumerate() {
                *q_row = value(x, x * a_n + a, padded_dot_gathered(p, &values));
            }
        } else {
            let rows = next.as_ref().iter().zip(prob.as_ref());
            for (a, ((n, p), q_row)) in rows.zip(q_x.as_mut()).enumerate() {
                let Some(expected) = padded_dot(n, p, reads) else {
                    return;
                };
                *q_row = value(x, x * a_n + a, expected);
            }
        }
    }
}
