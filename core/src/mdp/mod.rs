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
//! All give bit-identical solves for the same transitions (padding adds `0 * v = 0` after the
//! real terms). Everything is checked once by the constructor; after that the solvers' loops
//! cannot index out of bounds, and they have no panic path either (every access is proven in
//! range or falls back to an empty row).
//!
//! The public model types each have their file: the transitions and their limits
//! (`transitions`), the discounted MDP (`discounted`), the reward (`reward`), the
//! demonstration (`demonstration`); apart from them, the owned storage of transitions
//! (`storage`), the layouts' arrays and their row access (`layout`), the padded layout's
//! kernels (`padded`), the chunked layout's build, check and row access (`chunked`), and the values the rows read (`values`).

mod chunked;
mod demonstration;
mod discounted;
mod layout;
mod padded;
mod reward;
mod storage;
mod transitions;
mod values;

pub(crate) use chunked::ChunkedRows;
pub use chunked::{CHUNK_WIDTH, chunk_count, fill_chunks};
pub use demonstration::{Demonstration, Pair};
pub use discounted::Mdp;
pub(crate) use layout::{LayoutRows, PaddedRows, Rows, with_rows};
pub use padded::{PADDED_WIDTH, PaddedRowsRef};
pub(crate) use padded::{
    padded_dot, padded_dot_gathered, padded_dot_off_self, padded_dots_gathered, padded_gather,
    padded_off_self,
};
pub use reward::{Reward, RewardKind};
pub use storage::{PaddedStorage, TransitionStorage};
pub use transitions::{MAX_ACTIONS, MAX_STATES, PROBABILITY_SUM_TOLERANCE, Transitions};
pub(crate) use values::{SMALL_STATES, SmallValues, StateCells, Values};
