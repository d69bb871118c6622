//! Tabular MDPs over borrowed slices: sparse transitions, a discount and a reward.
//!
//! The transitions of state-action row `i = x * A + a` come in one of two layouts:
//!
//! - **CSR** ([`Transitions::new_checked`]): the pairs `(next[k], prob[k])` for `k` in
//!   `run_end[i - 1]..run_end[i]` (with `run_end[-1] = 0`), any number per row;
//! - **padded** ([`Transitions::padded_checked`]): exactly [`PADDED_WIDTH`] pairs per row,
//!   `(next[i][k], prob[i][k])`, the unused ones with probability 0 at the end. Worlds with few
//!   successors per state-action (the grid world has at most four) use it: the solvers' inner
//!   loops then have a fixed length, no row boundaries to read and nothing to check, which
//!   more than halves the instructions per nonzero on a Cortex-M4F;
//! - **chunked** ([`Transitions::chunked_checked`]): the CSR arrays together with each row's
//!   pairs again in fixed-width chunks of [`CHUNK_WIDTH`] (the last padded with probability
//!   0), which [`fill_chunks`] builds from the CSR arrays into the caller's slices of
//!   [`chunk_count`] chunks: rows of any length, with the padded layout's fixed-width inner
//!   loop (fewer ns per nonzero than CSR: `docs/BENCHMARKS.md`).
//!
//! The CSR and the padded layouts hold next states as `u16`, for MDPs of at most
//! [`MAX_STATES`] states (two bytes a pair: the firmware's layouts). With the feature
//! `wide-states` they come with `u32` next states too (`Transitions::wide_checked`,
//! `Transitions::wide_padded_checked`: up to [`MAX_WIDE_STATES`] states), the same solver
//! code over the other index type; [`Transitions::pairs`] reads the rows of any layout.
//!
#![cfg_attr(
    feature = "wide-states",
    doc = r#"```
use active_irl_core::worlds::{GridWorld, World};
use active_irl_core::{Mdp, Reward, RewardKind, SolveOptions, Transitions, solve};

// A 300 x 300 grid: 90,000 states, past the 16-bit layouts.
let grid = GridWorld::new_checked(300, 300, 0.1)?;
let (s, rows) = (grid.num_states(), grid.num_states() * 4);
let (mut next, mut prob) = (vec![[0u32; 4]; rows], vec![[0f32; 4]; rows]);
grid.build_wide_padded(&mut next, &mut prob)?;
let mdp = Mdp::new_checked(Transitions::wide_padded_checked(s, 4, &next, &prob)?, 0.95)?;
let mut r = vec![0.0; s];
r[grid.state(200, 120).unwrap()] = 1.0;
let reward = Reward::new_checked(&mdp, RewardKind::State, &r)?;
let (mut v, mut q) = (vec![0.0; s], vec![0.0; rows]);
let report = solve::value_iteration(&mdp, reward, &mut v, &mut q, SolveOptions::DEFAULT)?;
assert!(report.error_bound <= 1e-4);
# Ok::<(), active_irl_core::Error>(())
```"#
)]
//!
//! All give bit-identical solves for the same transitions (padding adds `0 * v = 0` after the
//! real terms). Everything is checked once by the constructor; after that the solvers' loops
//! cannot index out of bounds, and they have no panic path either (every access is proven in
//! range or falls back to an empty row).
//!
//! The public model types each have their file: the transitions and their limits
//! (`transitions`), the discounted MDP (`discounted`), the reward (`reward`), the
//! demonstration (`demonstration`); apart from them, the owned storage of transitions
//! (`storage`), the layouts' arrays and their row access (`layout`), the padded layout's
//! kernels (`padded`), the chunked layout's build, check and row access (`chunked`), the
//! index types of the next states (`index`), and the values the rows read (`values`).

mod chunked;
mod demonstration;
mod discounted;
mod index;
mod layout;
mod padded;
mod reads;
mod reward;
mod storage;
mod transitions;
mod values;

pub(crate) use chunked::ChunkedRows;
pub use chunked::{CHUNK_WIDTH, chunk_count, fill_chunks};
pub use demonstration::{Demonstration, MAX_STATE_ID, Pair, StateId};
pub use discounted::Mdp;
pub(crate) use index::StateIndex;
#[cfg(feature = "wide-states")]
pub(crate) use layout::SharedRows;
pub(crate) use layout::{LayoutRows, PaddedRows, Rows, with_rows};
pub use padded::{PADDED_WIDTH, PaddedRowsRef};
pub(crate) use padded::{
    padded_dot, padded_dot_gathered, padded_dot_off_self, padded_dots_gathered, padded_gather,
    padded_off_self,
};
pub use reward::{Reward, RewardKind};
pub use storage::{PaddedStorage, TransitionStorage};
pub use transitions::{
    MAX_ACTIONS, MAX_STATES, MAX_WIDE_STATES, PROBABILITY_SUM_TOLERANCE, Pairs, Transitions,
};
pub(crate) use values::{SMALL_STATES, SmallValues, StateCells, Values};
