//! The threads of a parallel solve: their start ([`on_threads`]), the blocks they take in turn
//! each sweep, the published blocks they exchange ([`Shared`]) and their loop.

use std::cell::Cell;
use std::num::NonZeroUsize;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc::{Sender, channel};
use std::sync::{PoisonError, RwLock};
use std::thread;

use active_irl_core::solve::{self, BlockSweep, StopRule};
use active_irl_core::{Error, SolveReport};

use super::barrier::SweepBarrier;

/// What a worker returns: its values and the report (the same in every worker).
pub(super) type Solved = Result<(Vec<f32>, SolveReport), Error>;

/// Runs `threads` workers over the blocks of `sweeps`, the first on the calling thread, from
/// `start`; `None` when a thread could not be started (then none has swept).
pub(super) fn on_threads(
    sweeps: &[BlockSweep<'_>],
    threads: usize,
    stop: StopRule,
    start: &[f32],
) -> Option<Solved> {
    if threads <= 1 || sweeps.len() <= 1 {
        return Some(on_this_thread(sweeps, stop, start));
    }
    let shared = Shared::new(sweeps, threads, start);
    thread::scope(|scope| {
        let mut go: Vec<Sender<()>> = Vec::with_capacity(threads);
        for _ in 1..threads {
            let (send, wait) = channel();
            let shared = &shared;
            let worker = move || -> Option<Solved> {
                wait.recv().ok()?;
                Some(sweep_blocks(sweeps, shared, stop, start))
            };
            // A thread refused: the started ones see their channel closed and return.
            thread::Builder::new().spawn_scoped(scope, worker).ok()?;
            go.push(send);
        }
        // Every started thread holds its receiver until this send: none fails.
        go.iter().try_for_each(|send| send.send(())).ok()?;
        Some(sweep_blocks(sweeps, &shared, stop, start))
    })
}

/// The solve of one block of all the states on the calling thread (the core's sweep).
pub(super) fn on_this_thread(sweeps: &[BlockSweep<'_>], stop: StopRule, start: &[f32]) -> Solved {
    let shared = Shared::new(sweeps, 1, start);
    sweep_blocks(sweeps, &shared, stop, start)
}

/// What the workers share: each block's values and residual after a sweep, in two slots the
/// sweeps take in turn (the slot of the sweep before holds the values a sweep starts from:
/// `start` before the first), the count of the blocks taken, and the barrier that ends each
/// sweep (whose early threads spin first when there are no more threads than cores).
struct Shared {
    slots: [Vec<RwLock<Published>>; 2],
    /// The blocks taken so far, failed takes included: `blocks + threads` each sweep, as each
    /// thread fails once.
    taken: AtomicUsize,
    threads: usize,
    barrier: SweepBarrier,
}

/// One block's values and residual after a sweep.
struct Published {
    values: Vec<f32>,
    residual: Result<f32, Error>,
}

impl Shared {
    /// The slots of `sweeps`' blocks for `threads` threads (none for one block, which
    /// publishes nothing), both holding the blocks of `start`.
    fn new(sweeps: &[BlockSweep<'_>], threads: usize, start: &[f32]) -> Self {
        let published = |sweep: &BlockSweep<'_>| Published {
            values: start.get(sweep.states()).unwrap_or(&[]).to_vec(),
            residual: Ok(0.0),
        };
        let slot = || match sweeps {
            [_] => Vec::new(),
            _ => sweeps.iter().map(|s| RwLock::new(published(s))).collect(),
        };
        let cores = thread::available_parallelism().map_or(1, NonZeroUsize::get);
        Shared {
            slots: [slot(), slot()],
            taken: AtomicUsize::new(0),
            threads,
            barrier: SweepBarrier::new(threads, threads <= cores),
        }
    }

    /// The next block of sweep `sweep` (counted from 0) that no thread has taken, if any.
    fn take(&self, sweep: u32) -> Option<usize> {
        let blocks = self.slots[0].len();
        let first = (sweep as usize).wrapping_mul(blocks + self.threads);
        let taken = self
            .taken
            .fetch_add(1, Ordering::AcqRel)
            .wrapping_sub(first);
        (taken < blocks).then_some(taken)
    }
}

/// A worker: each sweep, sweeps the blocks it takes of its own copy of the values (from
/// `start`), publishes each and puts its old values back; after the barrier copies every
/// published block into its copy; stops when `stop` says so (every worker after the same
/// sweep, with the same values and report).
fn sweep_blocks(
    sweeps: &[BlockSweep<'_>],
    shared: &Shared,
    mut stop: StopRule,
    start: &[f32],
) -> Solved {
    let mut values = start.to_vec();
    loop {
        let residual = match sweeps {
            [only] => only.sweep(Cell::from_mut(&mut values[..]).as_slice_of_cells())?,
            _ => {
                let sweep = stop.iterations();
                let now = &shared.slots[(sweep % 2) as usize];
                let before = &shared.slots[(1 - sweep % 2) as usize];
                while let Some(block) = shared.take(sweep) {
                    // Every block taken is one of `sweeps` (and of each slot).
                    let (Some(own), Some(published), Some(old)) =
                        (sweeps.get(block), now.get(block), before.get(block))
                    else {
                        continue;
                    };
                    let swept = own.sweep(Cell::from_mut(&mut values[..]).as_slice_of_cells());
                    let own_values = values.get_mut(own.states()).unwrap_or(&mut []);
                    let mut published = published.write().unwrap_or_else(PoisonError::into_inner);
                    copy(&mut published.values, own_values);
                    published.residual = swept;
                    copy(
                        own_values,
                        &old.read().unwrap_or_else(PoisonError::into_inner).values,
                    );
                }
                shared.barrier.wait();
                gather(now, sweeps, &mut values)?
            }
        };
        stop.record(residual, || solve::max_abs(&values));
        if let Some(status) = stop.status() {
            return Ok((values, stop.report(status)));
        }
    }
}

/// Copies every published block into `values` and returns the largest residual of all the
/// blocks, or the first block's error in block order.
fn gather(
    slot: &[RwLock<Published>],
    sweeps: &[BlockSweep<'_>],
    values: &mut [f32],
) -> Result<f32, Error> {
    let mut residual = 0.0f32;
    for (published, sweep) in slot.iter().zip(sweeps) {
        let published = published.read().unwrap_or_else(PoisonError::into_inner);
        if let Some(target) = values.get_mut(sweep.states()) {
            copy(target, &published.values);
        }
        let block_residual = published.residual?;
        if block_residual > residual {
            residual = block_residual;
        }
    }
    Ok(residual)
}

/// `to[i] = from[i]` over the common length (the blocks' lengths match).
pub(super) fn copy(to: &mut [f32], from: &[f32]) {
    let n = to.len().min(from.len());
    if let (Some(to), Some(from)) = (to.get_mut(..n), from.get(..n)) {
        to.copy_from_slice(from);
    }
}
