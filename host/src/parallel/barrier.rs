//! The barrier that ends each parallel sweep ([`SweepBarrier`]): a thread that arrives early
//! spins for a while, yielding its core now and then, and sleeps after that.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Condvar, Mutex, PoisonError};
use std::time::{Duration, Instant};

/// How long a thread that arrives early spins before it sleeps. A sweep's threads arrive
/// within a few microseconds of each other; with a barrier that puts them to sleep, two
/// threads spent 34 to 37 microseconds a sweep in it on a 2-core x86_64 virtual machine (a
/// wake-up goes through the hypervisor: docs/BENCHMARKS.md, value iteration on several
/// threads), about as long as a whole sweep of a 128x128 grid on two threads. The spinning
/// thread yields its core every few spins: the scheduler may have put both threads of a
/// short solve on one core, and the other one is then waiting for it.
pub(super) const SPIN: Duration = Duration::from_micros(200);

/// The spins between two reads of the clock.
const SPINS_PER_CHECK: u32 = 64;

/// A reusable barrier of `parties` threads, like `std::sync::Barrier`, whose waiting threads
/// spin (yielding) for up to [`SPIN`] when `spin` is set, then sleep on a condition
/// variable.
pub(super) struct SweepBarrier {
    parties: usize,
    spin: bool,
    /// The threads arrived at the current generation.
    arrived: AtomicUsize,
    /// The generations passed (wrapping): a waiter leaves when it changes.
    generation: AtomicUsize,
    lock: Mutex<()>,
    passed: Condvar,
}

impl SweepBarrier {
    /// A barrier of `parties` threads (at least 1); `spin`: whether a waiting thread spins
    /// first (only when every thread has a core to itself).
    pub(super) fn new(parties: usize, spin: bool) -> Self {
        SweepBarrier {
            parties: parties.max(1),
            spin,
            arrived: AtomicUsize::new(0),
            generation: AtomicUsize::new(0),
            lock: Mutex::new(()),
            passed: Condvar::new(),
        }
    }

    /// Waits until every party has called `wait` for this generation. Everything a party
    /// wrote before its call happens before everything any party does after its return.
    pub(super) fn wait(&self) {
        let generation = self.generation.load(Ordering::Acquire);
        if self.arrived.fetch_add(1, Ordering::AcqRel) + 1 == self.parties {
            // The last party: no other can arrive again before the generation moves on.
            self.arrived.store(0, Ordering::Relaxed);
            let guard = self.lock.lock().unwrap_or_else(PoisonError::into_inner);
            self.generation.fetch_add(1, Ordering::AcqRel);
            drop(guard);
            self.passed.notify_all();
            return;
        }
        let moved_on = || self.generation.load(Ordering::Acquire) != generation;
        if self.spin {
            let start = Instant::now();
            while start.elapsed() < SPIN {
                for _ in 0..SPINS_PER_CHECK {
                    if moved_on() {
                        return;
                    }
                    std::hint::spin_loop();
                }
                // Another thread of this solve may be waiting for this core.
                std::thread::yield_now();
            }
        }
        let mut guard = self.lock.lock().unwrap_or_else(PoisonError::into_inner);
        while !moved_on() {
            guard = self
                .passed
                .wait(guard)
                .unwrap_or_else(PoisonError::into_inner);
        }
    }
}

#[cfg(test)]
mod tests {
    use std::sync::atomic::{AtomicUsize, Ordering};

    use super::SweepBarrier;

    /// No party leaves a generation before every party has arrived at it, and every write of
    /// a generation is seen after it: with and without spinning, with more threads than cores.
    #[test]
    fn no_party_passes_before_all_have_arrived() {
        for (parties, spin) in [(2, true), (3, true), (2, false), (5, false)] {
            let barrier = SweepBarrier::new(parties, spin);
            let arrivals = AtomicUsize::new(0);
            let generations = 2_000;
            std::thread::scope(|scope| {
                for _ in 0..parties {
                    scope.spawn(|| {
                        for generation in 1..=generations {
                            arrivals.fetch_add(1, Ordering::Relaxed);
                            barrier.wait();
                            let seen = arrivals.load(Ordering::Relaxed);
                            assert!(seen >= generation * parties, "{seen} {generation}");
                            // Nobody starts the next generation's arrivals before all have
                            // read this one's.
                            barrier.wait();
                            assert!(seen <= generation * parties, "{seen} {generation}");
                        }
                    });
                }
            });
            assert_eq!(arrivals.load(Ordering::Relaxed), generations * parties);
        }
    }
}
