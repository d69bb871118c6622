//! Value iteration on several threads: [`value_iteration`], the states cut into blocks of
//! consecutive states ([`blocks`]), the number of threads an MDP is worth
//! ([`useful_threads`]), and [`Threads`], the core's [`ValuesSolver`] that solves a
//! likelihood's values with it.
//!
//! With `T > 1` threads the states are cut into `K = max(BLOCKS, T)` blocks. Each sweep,
//! every thread claims blocks one at a time: first those of its own run of consecutive
//! blocks (the `t`-th of `T` equal runs), then any other still free, from the far end of
//! another thread's run (a thread on a slow core sweeps fewer). It sweeps each
//! Gauss-Seidel-style with the core's [`BlockSweep`] over its private copy of the values:
//! the states of the block read the values of the block already updated in this sweep (in
//! the core's even/odd order) and every other state's value as it was at the end of the
//! previous sweep (Jacobi across the blocks). A thread publishes each block it swept with its
//! residual. Before it sweeps a block it brings its copy up to the previous sweep over the
//! states the block reads ([`Transitions::reads_of`](active_irl_core::Transitions::reads_of)),
//! copying from the published blocks the pieces of 1,024 states that it holds from another
//! sweep: a thread that sweeps its own run again finds those current but for the edges that
//! its neighbours' blocks read, so on a grid it copies little more than it publishes. After a
//! barrier (which spins before it sleeps: `barrier`) every thread takes the same decision of
//! the core's [`StopRule`] over the largest residual of all the blocks (`worker`), and at the
//! end copies all the published blocks.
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
//! A block's sweep reads the same numbers whichever thread sweeps it and whenever, so the
//! result depends on the blocks only: the same bits from run to run, and for every thread
//! count from 2 to [`BLOCKS`] (the same blocks). With one thread it is the core's
//! [`solve::value_iteration`](active_irl_core::solve::value_iteration), bit for bit; with more it differs from it within the tolerance
//! (both are within `eps / 2` of `V*`).

use std::num::NonZeroUsize;
use std::ops::Range;

use active_irl_core::solve::{BlockSweep, StopRule, ValuesSolver};
use active_irl_core::{Error, Mdp, Reward, SolveOptions, SolveReport};

mod barrier;
mod worker;

/// The first state of every block is a multiple of this: even, so that a block's even/odd
/// order is the whole sweep's restricted to it, and 16 values (64 bytes, a cache line), so
/// that no two threads write one line of the published values.
pub const BLOCK_ALIGN: usize = 16;

/// The blocks of a solve on more than one thread (more when there are more threads, one
/// each): enough that a thread on a core slowed down by another job sweeps fewer of them and
/// the others do not wait for it (docs/BENCHMARKS.md, value iteration on several threads),
/// few enough that the sweeps stay Gauss-Seidel's over long runs of states.
pub const BLOCKS: usize = 16;

/// The transition nonzeros a thread needs to pay its way ([`useful_threads`]): the threads'
/// claims, copies and barrier cost a few microseconds a sweep, the sweep of this many
/// nonzeros several times that (docs/BENCHMARKS.md, value iteration on several threads).
pub const NONZEROS_PER_THREAD: usize = 100_000;

/// How a parallel solve ended, and on how many threads.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ParallelReport {
    /// The core's report: status, sweeps, the last residual (over all the blocks), the
    /// certified error bound.
    pub report: SolveReport,
    /// The threads that swept: at most the number asked for, fewer when the MDP has fewer
    /// groups of [`BLOCK_ALIGN`] states.
    pub threads: usize,
}

/// The threads worth using on `mdp`, at most `threads`: one for each [`NONZEROS_PER_THREAD`]
/// nonzeros of its transitions, and at least one.
pub fn useful_threads(mdp: &Mdp<'_>, threads: NonZeroUsize) -> NonZeroUsize {
    let worth = mdp.transitions().num_nonzeros() / NONZEROS_PER_THREAD;
    NonZeroUsize::new(worth.min(threads.get())).unwrap_or(NonZeroUsize::MIN)
}

/// `count` blocks of `num_states` states: consecutive ranges that cover `0..num_states` in
/// order, each starting at a multiple of [`BLOCK_ALIGN`] and holding as many groups of
/// [`BLOCK_ALIGN`] states as another, or one more (the last group may be shorter); fewer than
/// `count` when there are fewer groups (one block for an MDP of at most [`BLOCK_ALIGN`]
/// states).
pub fn blocks(num_states: usize, count: NonZeroUsize) -> Vec<Range<usize>> {
    let groups = num_states.div_ceil(BLOCK_ALIGN).max(1);
    let count = count.get().min(groups);
    let edge = |i: usize| (i * groups / count * BLOCK_ALIGN).min(num_states);
    (0..count).map(|i| edge(i)..edge(i + 1)).collect()
}

/// `V*` of `mdp` for `reward` by value iteration on up to `threads` threads, warm-started
/// from `values` (length `S`, finite), which holds `V*` on return; the stop rule, the
/// statuses and the report are the core's ([`solve::value_iteration`](active_irl_core::solve::value_iteration) with `options`). With
/// one thread, or an MDP of one group of [`BLOCK_ALIGN`] states, one block of all the states;
/// otherwise `max(BLOCKS, threads)` of [`blocks`] (fewer when there are fewer groups), and at
/// most as many threads as blocks. `Q*` is not computed: back it up from the values
/// ([`solve::q_from_values`](active_irl_core::solve::q_from_values)). Errors: the core's checks of the options, the reward and the
/// values. When the system refuses a thread, the solve runs on the calling thread alone.
pub fn value_iteration(
    mdp: &Mdp<'_>,
    reward: Reward<'_>,
    values: &mut [f32],
    options: SolveOptions,
    threads: NonZeroUsize,
) -> Result<ParallelReport, Error> {
    let stop = StopRule::new_checked(mdp, &reward, values, options)?;
    let s = mdp.num_states();
    let count = match threads.get() {
        1 => NonZeroUsize::MIN,
        t => NonZeroUsize::new(t.max(BLOCKS)).unwrap_or(NonZeroUsize::MIN),
    };
    let blocks = blocks(s, count)
        .into_iter()
        .map(|states| block(mdp, reward, states))
        .collect::<Result<Vec<_>, _>>()?;
    let threads = threads.get().min(blocks.len());
    let (solved, threads) = match worker::on_threads(&blocks, threads, stop, values) {
        Some(solved) => (solved, threads),
        None => {
            let all = [block(mdp, reward, 0..s)?];
            (worker::on_this_thread(&all, stop, values), 1)
        }
    };
    let (solution, report) = solved?;
    worker::copy(values, &solution);
    Ok(ParallelReport { report, threads })
}

/// The block of `states`: its checked sweep and the range of the states its sweep reads.
fn block<'m>(
    mdp: &Mdp<'m>,
    reward: Reward<'m>,
    states: Range<usize>,
) -> Result<worker::Block<'m>, Error> {
    let sweep = BlockSweep::new_checked(mdp, reward, states.clone())?;
    // One block of all the states (a solve on one thread) reads them all: no scan.
    let reads = if states.len() == mdp.num_states() {
        states
    } else {
        mdp.transitions().reads_of(states)
    };
    Ok(worker::Block { sweep, reads })
}

/// Value iteration on at most this many threads (as many as the MDP is worth,
/// [`useful_threads`]), lent to a [`TabularLikelihood`](active_irl_core::TabularLikelihood)
/// ([`with_values_solver`](active_irl_core::TabularLikelihood::with_values_solver)): the
/// values of its solves past 65,535 states, to the solve's tolerance rather than bit for bit
/// those of one thread (the sweeps' order is this module's).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Threads(pub NonZeroUsize);

impl ValuesSolver for Threads {
    fn solve_values(
        &self,
        mdp: &Mdp<'_>,
        reward: Reward<'_>,
        values: &mut [f32],
        options: SolveOptions,
    ) -> Result<SolveReport, Error> {
        let threads = useful_threads(mdp, self.0);
        value_iteration(mdp, reward, values, options, threads).map(|solved| solved.report)
    }
}
