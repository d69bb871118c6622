//! The async API (feature `embedded-hal-async`): `ActiveLearner::step_async` with an expert
//! whose futures are ready or pending as the optimiser cannot see, and (unproven)
//! `AsyncPinExpert` over opaque pins, line and delay, each polled by the smallest executor (a
//! no-op waker, an opaque number of polls, none after the future is ready).

use core::future::{Future, poll_fn};
use core::pin::pin;
use core::task::{Context, Poll, Waker};

use active_irl_core::active::{ActiveLearner, AsyncExpert, AsyncStep, Expert};
use active_irl_core::likelihood::LikelihoodGradient;
use active_irl_core::query::Criterion;
use active_irl_core::{BoxPrior, StateId, WorkspaceMut};
use rand_xoshiro::Xoshiro256PlusPlus;

use crate::groups::n;

/// Polls `future` an opaque number of times, stopping when it is ready.
pub(crate) fn poll_opaquely<F: Future>(future: F) -> Option<F::Output> {
    let mut future = pin!(future);
    let mut cx = Context::from_waker(Waker::noop());
    for _ in 0..n(4u32) {
        if let Poll::Ready(out) = future.as_mut().poll(&mut cx) {
            return Some(out);
        }
    }
    None
}

/// Ready or pending, as the optimiser cannot see.
pub(crate) async fn opaque_readiness() {
    poll_fn(|_| {
        if n(true) {
            Poll::Ready(())
        } else {
            Poll::Pending
        }
    })
    .await
}

/// A blocking expert's answers, each after an opaque wait.
struct Awaited<'e, E>(&'e mut E);

impl<E: Expert> AsyncExpert for Awaited<'_, E> {
    type Error = E::Error;
    async fn answer(&mut self, state: StateId) -> Result<u8, E::Error> {
        opaque_readiness().await;
        self.0.answer(state)
    }
}

/// `step_async` of a learner, with `expert` behind an opaque wait.
#[inline(never)]
pub(crate) fn step_async<L, C, E>(
    learner: &mut ActiveLearner<'_, &L, &BoxPrior<'_>, C, WorkspaceMut<'_>>,
    expert: &mut E,
    rng: &mut Xoshiro256PlusPlus,
) -> Option<AsyncStep<E::Error>>
where
    L: for<'w> LikelihoodGradient<WorkspaceMut<'w>>,
    C: Criterion,
    E: Expert,
{
    poll_opaquely(learner.step_async(&mut Awaited(expert), rng, &mut ()))
}

/// `AsyncPinExpert`: unproven (in the `unproven` group). The state machines of its nested
/// `async fn`s keep the compiler's "resumed after completion" panic, which only a poll after
/// `Ready` reaches and which the optimiser does not remove across the polls of the nested
/// futures.
#[cfg(feature = "unproven")]
pub(crate) mod pins {
    use active_irl_core::Error;
    use active_irl_core::active::AsyncExpert;
    use active_irl_core::hal::PinExpertConfig;
    use active_irl_core::hal::asynch::AsyncPinExpert;
    use embedded_hal::digital::ErrorType;
    use embedded_hal_async::delay::DelayNs;
    use embedded_hal_async::digital::Wait;

    use super::{opaque_readiness, poll_opaquely};
    use crate::groups::{OpaquePin, keep, n};

    /// The line and the delay, each wait opaque.
    struct OpaqueWait;

    impl ErrorType for OpaqueWait {
        type Error = core::convert::Infallible;
    }

    impl Wait for OpaqueWait {
        async fn wait_for_high(&mut self) -> Result<(), Self::Error> {
            opaque_readiness().await;
            Ok(())
        }
        async fn wait_for_low(&mut self) -> Result<(), Self::Error> {
            self.wait_for_high().await
        }
        async fn wait_for_rising_edge(&mut self) -> Result<(), Self::Error> {
            self.wait_for_low().await?;
            self.wait_for_high().await
        }
        async fn wait_for_falling_edge(&mut self) -> Result<(), Self::Error> {
            self.wait_for_high().await?;
            self.wait_for_low().await
        }
        async fn wait_for_any_edge(&mut self) -> Result<(), Self::Error> {
            if n(true) {
                self.wait_for_rising_edge().await
            } else {
                self.wait_for_falling_edge().await
            }
        }
    }

    impl DelayNs for OpaqueWait {
        async fn delay_ns(&mut self, ns: u32) {
            keep(ns);
            opaque_readiness().await
        }
    }

    #[inline(never)]
    pub(crate) fn async_pin_expert() -> Result<(), Error> {
        let config = PinExpertConfig {
            poll_interval_us: n(1000),
            debounce_polls: n(5),
            timeout_polls: n(1000),
            active_high: n(true),
        };
        let buttons = [OpaquePin, OpaquePin, OpaquePin];
        let mut e = AsyncPinExpert::new(OpaquePin, buttons, OpaqueWait, OpaqueWait, (), config);
        keep(poll_opaquely(e.answer(n(3))));
        keep(poll_opaquely(AsyncExpert::answer(&mut &mut e, n(2))));
        keep((e.last_status(), e.config()));
        let _ = e.release();
        let mut none = AsyncPinExpert::<_, OpaquePin, _, _, _, 0>::new(
            OpaquePin,
            [],
            OpaqueWait,
            OpaqueWait,
            (),
            config,
        );
        keep(poll_opaquely(none.answer(n(1))));
        Ok(())
    }
}
