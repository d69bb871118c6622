//! Value iteration on several threads: [`value_iteration`], the states cut into one block of
//! consecutive states a thread ([`blocks`]), and the number of threads an MDP is worth
//! ([`useful_threads`]).
//!
//! Each thread keeps a copy of all the values and sweeps its own block Gauss-Seidel-style with
//! the core's [`BlockSweep`] (the states of its block read the values of the block already
//! updated in this sweep, in the core's even/odd order), and the other blocks' values as they
//! were at the end of the previous sweep (Jacobi across the blocks). After the sweep each
//! thread publishes its block and its residual, waits for the others at a barrier (which
//! spins before it sleeps: `barrier`), and copies their blocks into its copy; every thread then holds the same values and takes the same
//! decision of the core's [`StopRule`] over the largest residual of all the blocks.
//!
//! The certificate stands. One sweep maps the values `V` to `F(V)`: state `x` of block `b`
//! takes `max_a r(x,a) + gamma sum_y P_a(x,y) W(y)`, where `W(y)` is `F(V)(y)` for the states
//! of `b` updated before `x` and `V(y)` for every other state. For two value vectors `U` and
//! `V`, by induction over the states of a block in their order, `|F(U)(x) - F(V)(x)| <= gamma
//! max_y |W_U(y) - W_V(y)| <= gamma ||U - V||` (each `W` entry is an entry of `U`, `V` or of an
//! earlier state's update, already within `gamma ||U - V||`). So `F` is a
//! `gamma`-contraction in the max norm, `V*` is its fixed point (the Bellman equation holds
//! at every state of `V*`), and `||F(V) - V*|| <= gamma / (1 - gamma) ||F(V) - V||`: the stop
//! rule `max |change| <= eps (1 - gamma) / (2 gamma)` over all the blocks bounds the distance
//! to `V*` by `eps / 2`, as for the core's sweep.
//!
//! For a given number of threads the result is the same, bit for bit, from run to run: every
//! block's sweep reads the same numbers whatever the threads' timing (the barrier separates
//! the sweeps, and the published values of a sweep are written before it and read after it).
//! With one thread it is the core's [`solve::value_iteration`], bit for bit; with more it
//! differs from it within the tolerance (both are within `eps / 2` of `V*`).

use std::cell::Cell;
use std::num::NonZeroUsize;
use std::ops::Range;
use std::sync::mpsc::{Sender, channel};
use std::sync::{PoisonError, RwLock};
use std::thread;

use active_irl_core::solve::{self, BlockSweep, StopRule};
use active_irl_core::{Error, Mdp, Reward, SolveOptions, SolveReport};

use barrier::SweepBarrier;

mod barrier;

/// The first state of every block is a multiple of this: even, so that a block's even/odd
/// order is the whole sweep's restricted to it, and 16 values (64 bytes, a cache line), so
/// that no two threads write one line of the published values.
pub const BLOCK_ALIGN: usize = 16;

/// The transition nonzeros a thread needs to pay its way ([`useful_threads`]): the threads'
/// exchange and barrier take 5 to 10 microseconds a sweep on a 2-core x86_64 virtual
/// machine, the sweep of this many nonzeros 25 to 40 (two threads solve a 90x90 grid, 129,600
/// nonzeros, about 1.7 times as fast as one, a 64x64 grid, 65,536, between 0.95 and 1.7
/// times: docs/BENCHMARKS.md, the parallel sweep).
pub const NONZEROS_PER_THREAD: usize = 100_000;

/// How a parallel solve ended, and on how many threads.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ParallelReport {
    /// The core's report: status, sweeps, the last residual (over all the blocks), the
    /// certified error bound.
    pub report: SolveReport,
    /// The threads that swept (the blocks): at most the number asked for, fewer when the MDP
    /// has fewer blocks of [`BLOCK_ALIGN`] states.
    pub threads: usize,
}

/// The threads worth using on `mdp`, at most `threads`: one for each [`NONZEROS_PER_THREAD`]
/// nonzeros of its transitions, and at least one.
pub fn useful_threads(mdp: &Mdp<'_>, threads: NonZeroUsize) -> NonZeroUsize {
    let worth = mdp.transitions().num_nonzeros() / NONZEROS_PER_THREAD;
    NonZeroUsize::new(worth.min(threads.get())).unwrap_or(NonZeroUsize::MIN)
}

/// The blocks of `num_states` states for `threads` threads: consecutive ranges that cover
/// `0..num_states` in order, each starting at a multiple of [`BLOCK_ALIGN`] and holding as
/// many groups of [`BLOCK_ALIGN`] states as another, or one more (the last group may be
/// shorter); fewer than `threads` when there are fewer groups (one block for an MDP of at
/// most [`BLOCK_ALIGN`] states).
pub fn blocks(num_states: usize, threads: NonZeroUsize) -> Vec<Range<usize>> {
    let groups = num_states.div_ceil(BLOCK_ALIGN).max(1);
    let count = threads.get().min(groups);
    let edge = |i: usize| (i * groups / count * BLOCK_ALIGN).min(num_states);
    (0..count).map(|i| edge(i)..edge(i + 1)).collect()
}

/// `V*` of `mdp` for `reward` by value iteration on up to `threads` threads (one block of
/// [`blocks`] each), warm-started from `values` (length `S`, finite), which holds `V*` on
/// return; the stop rule, the statuses and the report are the core's
/// ([`solve::value_iteration`] with `options`). `Q*` is not computed: back it up from the
/// values ([`solve::q_from_values`]). Errors: the core's checks of the options, the reward
/// and the values. When the system refuses a thread, the solve runs on the calling thread
/// alone.
pub fn value_iteration(
    mdp: &Mdp<'_>,
    reward: Reward<'_>,
    values: &mut [f32],
    options: SolveOptions,
    threads: NonZeroUsize,
) -> Result<ParallelReport, Error> {
    let stop = StopRule::new_checked(mdp, &reward, values, options)?;
    let sweeps = blocks(mdp.num_states(), threads)
        .into_iter()
        .map(|states| BlockSweep::new_checked(mdp, reward, states))
        .collect::<Result<Vec<_>, _>>()?;
    let (solved, threads) = match on_threads(&sweeps, stop, values) {
        Some(solved) => (solved, sweeps.len()),
        None => {
            let all = BlockSweep::new_checked(mdp, reward, 0..mdp.num_states())?;
            let shared = Shared::new(&[all]);
            (sweep_blocks((0, &all), &[all], &shared, stop, values), 1)
        }
    };
    let (solution, report) = solved?;
    copy(values, &solution);
    Ok(ParallelReport { report, threads })
}

/// What a worker returns: its values and the report (the same in every worker).
type Solved = Result<(Vec<f32>, SolveReport), Error>;

/// Runs one worker a block of `sweeps`, the first on the calling thread, from `start`; `None`
/// when a thread could not be started (then none has swept).
fn on_threads(sweeps: &[BlockSweep<'_>], stop: StopRule, start: &[f32]) -> Option<Solved> {
    let first = sweeps.first()?;
    let shared = Shared::new(sweeps);
    thread::scope(|scope| {
        let mut go: Vec<Sender<()>> = Vec::with_capacity(sweeps.len());
        for own in sweeps.iter().enumerate().skip(1) {
            let (send, wait) = channel();
            let shared = &shared;
            let worker = move || -> Option<Solved> {
                wait.recv().ok()?;
                Some(sweep_blocks(own, sweeps, shared, stop, start))
            };
            // A thread refused: the started ones see their channel closed and return.
            thread::Builder::new().spawn_scoped(scope, worker).ok()?;
            go.push(send);
        }
        go.iter().try_for_each(|send| send.send(())).ok()?;
        Some(sweep_blocks((0, first), sweeps, &shared, stop, start))
    })
}

/// What the workers share: each block's values and residual after a sweep, in two slots the
/// sweeps take in turn (a worker writes the next sweep's slot while another may still read
/// this one's), and the barrier that ends each sweep (whose early threads spin first when
/// there are no more threads than cores).
struct Shared {
    slots: [Vec<RwLock<Published>>; 2],
    barrier: SweepBarrier,
}

/// One block's values and residual after a sweep.
struct Published {
    values: Vec<f32>,
    residual: Result<f32, Error>,
}

impl Shared {
    /// The slots of `sweeps`' blocks (none for one block, which publishes nothing).
    fn new(sweeps: &[BlockSweep<'_>]) -> Self {
        let published = |sweep: &BlockSweep<'_>| Published {
            values: vec![0.0; sweep.states().len()],
            residual: Ok(0.0),
        };
        let slot = || match sweeps {
            [_] => Vec::new(),
            _ => sweeps.iter().map(|s| RwLock::new(published(s))).collect(),
        };
        let cores = thread::available_parallelism().map_or(1, NonZeroUsize::get);
        Shared {
            slots: [slot(), slot()],
            barrier: SweepBarrier::new(sweeps.len(), sweeps.len() <= cores),
        }
    }
}

/// The worker of `own`, the block `index` of `sweeps`: sweeps its block of its own copy of
/// the values (from `start`), publishes it, takes the other blocks' after the barrier, and
/// stops when `stop` says so (every worker after the same sweep, with the same values and
/// report).
fn sweep_blocks(
    (index, own): (usize, &BlockSweep<'_>),
    sweeps: &[BlockSweep<'_>],
    shared: &Shared,
    mut stop: StopRule,
    start: &[f32],
) -> Solved {
    let mut values = start.to_vec();
    loop {
        let swept = own.sweep(Cell::from_mut(&mut values[..]).as_slice_of_cells());
        let residual = if sweeps.len() == 1 {
            swept?
        } else {
            let slot = &shared.slots[(stop.iterations() % 2) as usize];
            if let Some(published) = slot.get(index) {
                let mut published = published.write().unwrap_or_else(PoisonError::into_inner);
                copy(&mut published.values, block_of(&values, own.states()));
                published.residual = swept;
            }
            shared.barrier.wait();
            gather(slot, sweeps, index, &mut values, swept)?
        };
        stop.record(residual, || solve::max_abs(&values));
        if let Some(status) = stop.status() {
            return Ok((values, stop.report(status)));
        }
    }
}

/// Copies the other blocks' published values into `values` and returns the largest residual
/// of all the blocks (`own` is this block's), or the first block's error in block order.
fn gather(
    slot: &[RwLock<Published>],
    sweeps: &[BlockSweep<'_>],
    index: usize,
    values: &mut [f32],
    own: Result<f32, Error>,
) -> Result<f32, Error> {
    let mut residual = 0.0f32;
    for (block, (published, sweep)) in slot.iter().zip(sweeps).enumerate() {
        let block_residual = if block == index {
            own
        } else {
            let published = published.read().unwrap_or_else(PoisonError::into_inner);
            let states = sweep.states();
            if let Some(target) = values.get_mut(states) {
                copy(target, &published.values);
            }
            published.residual
        }?;
        if block_residual > residual {
            residual = block_residual;
        }
    }
    Ok(residual)
}

/// The values of `states` (empty when out of range, which a block never is).
fn block_of(values: &[f32], states: Range<usize>) -> &[f32] {
    values.get(states).unwrap_or(&[])
}

/// `to[i] = from[i]` over the common length (the blocks' lengths match).
fn copy(to: &mut [f32], from: &[f32]) {
    let n = to.len().min(from.len());
    if let (Some(to), Some(from)) = (to.get_mut(..n), from.get(..n)) {
        to.copy_from_slice(from);
    }
}
