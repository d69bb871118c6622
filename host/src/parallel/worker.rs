//! The threads of a parallel solve: their start ([`on_threads`]), the blocks they claim each
//! sweep ([`Shared::claim`]), the published blocks they exchange ([`Published`]), the pieces
//! of the values each thread refreshes in its own copy ([`Local`]) and their loop.

use std::cell::Cell;
use std::num::NonZeroUsize;
use std::ops::Range;
use std::sync::atomic::{AtomicU32, Ordering};
use std::sync::mpsc::{Sender, channel};
use std::sync::{PoisonError, RwLock};
use std::thread;

use active_irl_core::solve::{self, BlockSweep, StopRule};
use active_irl_core::{Error, SolveReport};

use super::barrier::SweepBarrier;

/// What a worker returns: its values and the report (the same in every worker).
pub(super) type Solved = Result<(Vec<f32>, SolveReport), Error>;

/// The states of a piece, the unit in which a thread refreshes its copy of the values: a
/// block's states from its first in runs of this many (the last shorter). 4 KB of values.
const PIECE: usize = 1024;

/// A block of a parallel solve: its sweep, and the states its sweep reads (its own and the
/// next states of its rows, zero pairs included) as one range that holds them all.
#[derive(Clone, Debug)]
pub(super) struct Block<'m> {
    pub(super) sweep: BlockSweep<'m>,
    pub(super) reads: Range<usize>,
}

/// Runs `threads` workers over `blocks`, the first on the calling thread, from `start`;
/// `None` when a thread could not be started (then none has swept).
pub(super) fn on_threads(
    blocks: &[Block<'_>],
    threads: usize,
    stop: StopRule,
    start: &[f32],
) -> Option<Solved> {
    if threads <= 1 || blocks.len() <= 1 {
        return Some(on_this_thread(blocks, stop, start));
    }
    let shared = Shared::new(blocks, threads, start);
    thread::scope(|scope| {
        let mut go: Vec<Sender<()>> = Vec::with_capacity(threads);
        for index in 1..threads {
            let (send, wait) = channel();
            let shared = &shared;
            let worker = move || -> Option<Solved> {
                wait.recv().ok()?;
                Some(sweep_blocks(blocks, shared, index, stop, start))
            };
            // A thread refused: the started ones see their channel closed and return.
            thread::Builder::new().spawn_scoped(scope, worker).ok()?;
            go.push(send);
        }
        // Every started thread holds its receiver until this send: none fails.
        go.iter().try_for_each(|send| send.send(())).ok()?;
        Some(sweep_blocks(blocks, &shared, 0, stop, start))
    })
}

/// The solve of one block of all the states on the calling thread (the core's sweep).
pub(super) fn on_this_thread(blocks: &[Block<'_>], stop: StopRule, start: &[f32]) -> Solved {
    let shared = Shared::new(blocks, 1, start);
    sweep_blocks(blocks, &shared, 0, stop, start)
}

/// What the workers share: each block's values and residual after a sweep, in two slots the
/// sweeps take in turn (the slot of the sweep before holds the values a sweep starts from:
/// `start` before the first), the sweeps in which each block was claimed, and the barrier
/// that ends each sweep (whose early threads spin first when there are no more threads than
/// cores).
struct Shared {
    slots: [Vec<RwLock<Published>>; 2],
    /// For each block, the number of sweeps in which it has been claimed: `k` before sweep
    /// `k` (counted from 0) claims it, `k + 1` after.
    claims: Vec<AtomicU32>,
    threads: usize,
    barrier: SweepBarrier,
}

/// One block's values and residual after a sweep.
struct Published {
    values: Vec<f32>,
    residual: Result<f32, Error>,
}

impl Shared {
    /// The slots of `blocks` for `threads` threads (none for one block, which publishes
    /// nothing), both holding the blocks of `start`.
    fn new(blocks: &[Block<'_>], threads: usize, start: &[f32]) -> Self {
        let published = |block: &Block<'_>| Published {
            values: start.get(block.sweep.states()).unwrap_or(&[]).to_vec(),
            residual: Ok(0.0),
        };
        let slot = || match blocks {
            [_] => Vec::new(),
            _ => blocks.iter().map(|b| RwLock::new(published(b))).collect(),
        };
        let cores = thread::available_parallelism().map_or(1, NonZeroUsize::get);
        Shared {
            slots: [slot(), slot()],
            claims: blocks.iter().map(|_| AtomicU32::new(0)).collect(),
            threads,
            barrier: SweepBarrier::new(threads, threads <= cores),
        }
    }

    /// Claims block `block` in sweep `sweep` for the caller: `true` when no thread has
    /// claimed it in this sweep yet (then none other will).
    fn claim(&self, block: usize, sweep: u32) -> bool {
        self.claims.get(block).is_some_and(|claims| {
            claims
                .compare_exchange(
                    sweep,
                    sweep.wrapping_add(1),
                    Ordering::AcqRel,
                    Ordering::Acquire,
                )
                .is_ok()
        })
    }

    /// The order in which thread `thread` tries the blocks each sweep: its own run of
    /// consecutive blocks (the `thread`-th of `threads` equal runs) first, so that a thread
    /// sweeps the same blocks sweep after sweep while the cores keep pace and finds its copy
    /// of them current; then the others from the one below its run down, wrapping, which takes
    /// a slower thread's blocks from the far end of its run.
    fn order(&self, thread: usize) -> impl Iterator<Item = usize> {
        let (count, threads) = (self.claims.len(), self.threads.max(1));
        let (first, end) = (thread * count / threads, (thread + 1) * count / threads);
        let others =
            (0..count.saturating_sub(end - first)).map(move |i| (first + count - 1 - i) % count);
        (first..end).chain(others)
    }
}

/// A worker's copy of the values and, for each piece of each block, the number of sweeps
/// whose end values the copy holds there (0: `start`).
struct Local {
    values: Vec<f32>,
    held: Vec<Vec<u32>>,
}

impl Local {
    /// A copy of `start`, every piece holding it.
    fn new(blocks: &[Block<'_>], start: &[f32]) -> Self {
        let pieces = |b: &Block<'_>| vec![0; b.sweep.states().len().div_ceil(PIECE)];
        Local {
            values: start.to_vec(),
            held: blocks.iter().map(pieces).collect(),
        }
    }

    /// Makes the copy hold the end values of sweep `sweeps` (counted from 1) over `reads`:
    /// the pieces there that hold other values are copied from `slot`, that sweep's.
    fn refresh(
        &mut self,
        blocks: &[Block<'_>],
        slot: &[RwLock<Published>],
        reads: &Range<usize>,
        sweeps: u32,
    ) {
        for ((block, published), held) in blocks.iter().zip(slot).zip(&mut self.held) {
            let states = block.sweep.states();
            let (low, high) = (reads.start.max(states.start), reads.end.min(states.end));
            if low >= high {
                continue;
            }
            let pieces = (low - states.start) / PIECE..(high - 1 - states.start) / PIECE + 1;
            let Some(held) = held.get_mut(pieces.clone()) else {
                continue;
            };
            if held.iter().all(|&h| h == sweeps) {
                continue;
            }
            let published = published.read().unwrap_or_else(PoisonError::into_inner);
            for (piece, held) in pieces.zip(held) {
                if *held != sweeps {
                    let at = piece * PIECE;
                    let from = published.values.get(at..).unwrap_or(&[]);
                    let to = self.values.get_mut(states.start + at..).unwrap_or(&mut []);
                    copy(to, from.get(..PIECE).unwrap_or(from));
                    *held = sweeps;
                }
            }
        }
    }

    /// Marks every piece of block `block` as holding the end values of sweep `sweeps`.
    fn swept(&mut self, block: usize, sweeps: u32) {
        if let Some(held) = self.held.get_mut(block) {
            held.fill(sweeps);
        }
    }
}

/// A worker (thread `thread` of the solve): each sweep, claims blocks in its order, brings
/// the values each reads up to the previous sweep in its own copy, sweeps the block there
/// and publishes it; after the barrier takes the largest residual of all the blocks; stops
/// when `stop` says so (every worker after the same sweep, with the same report), with all
/// the published values.
fn sweep_blocks(
    blocks: &[Block<'_>],
    shared: &Shared,
    thread: usize,
    mut stop: StopRule,
    start: &[f32],
) -> Solved {
    let mut local = Local::new(blocks, start);
    loop {
        let (now, residual) = match blocks {
            [only] => {
                let cells = Cell::from_mut(&mut local.values[..]).as_slice_of_cells();
                (None, only.sweep.sweep(cells)?)
            }
            _ => {
                let now = sweep_claimed(blocks, shared, thread, stop.iterations(), &mut local);
                shared.barrier.wait();
                (Some(now), largest_residual(now)?)
            }
        };
        // With several blocks the copy is not whole: the published blocks are.
        let max_abs = || now.map_or_else(|| solve::max_abs(&local.values), published_max_abs);
        stop.record(residual, max_abs);
        if let Some(status) = stop.status() {
            if let Some(now) = now {
                gather(now, blocks, &mut local.values);
            }
            return Ok((local.values, stop.report(status)));
        }
    }
}

/// Sweep `sweep` (counted from 0) of the blocks the worker claims; returns the slot it
/// published them in.
fn sweep_claimed<'s>(
    blocks: &[Block<'_>],
    shared: &'s Shared,
    thread: usize,
    sweep: u32,
    local: &mut Local,
) -> &'s [RwLock<Published>] {
    let now = &shared.slots[(sweep % 2) as usize];
    let before = &shared.slots[(1 - sweep % 2) as usize];
    for b in shared.order(thread) {
        let (Some(block), Some(published)) = (blocks.get(b), now.get(b)) else {
            continue;
        };
        if !shared.claim(b, sweep) {
            continue;
        }
        local.refresh(blocks, before, &block.reads, sweep);
        let swept = block
            .sweep
            .sweep(Cell::from_mut(&mut local.values[..]).as_slice_of_cells());
        local.swept(b, sweep + 1);
        let mut published = published.write().unwrap_or_else(PoisonError::into_inner);
        copy(
            &mut published.values,
            local.values.get(block.sweep.states()).unwrap_or(&[]),
        );
        published.residual = swept;
    }
    now
}

/// The largest residual of the blocks published in `slot`, or the first block's error in
/// block order.
fn largest_residual(slot: &[RwLock<Published>]) -> Result<f32, Error> {
    let mut residual = 0.0f32;
    for published in slot {
        let block_residual = published
            .read()
            .unwrap_or_else(PoisonError::into_inner)
            .residual?;
        if block_residual > residual {
            residual = block_residual;
        }
    }
    Ok(residual)
}

/// The largest `|v|` of the values published in `slot`: that of all the values.
fn published_max_abs(slot: &[RwLock<Published>]) -> f32 {
    let largest = |p: &RwLock<Published>| {
        solve::max_abs(&p.read().unwrap_or_else(PoisonError::into_inner).values)
    };
    slot.iter().map(largest).fold(0.0, f32::max)
}

/// Copies every block published in `slot` into `values`.
fn gather(slot: &[RwLock<Published>], blocks: &[Block<'_>], values: &mut [f32]) {
    for (published, block) in slot.iter().zip(blocks) {
        let published = published.read().unwrap_or_else(PoisonError::into_inner);
        if let Some(target) = values.get_mut(block.sweep.states()) {
            copy(target, &published.values);
        }
    }
}

/// `to[i] = from[i]` over the common length (the blocks' lengths match).
pub(super) fn copy(to: &mut [f32], from: &[f32]) {
    let n = to.len().min(from.len());
    if let (Some(to), Some(from)) = (to.get_mut(..n), from.get(..n)) {
        to.copy_from_slice(from);
    }
}
