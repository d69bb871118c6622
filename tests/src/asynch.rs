//! Driving the core's async loop in the tests: an async expert that makes its task wait, and
//! the smallest executor (a no-op waker, polled in a loop).

use std::future::{Future, poll_fn};
use std::pin::pin;
use std::task::{Context, Poll, Waker};

use active_irl_core::active::{AsyncExpert, Expert};

/// An async expert that is pending once before each answer (waking its task), then answers
/// as `E`.
pub struct Hesitant<E> {
    inner: E,
    /// The answers given.
    pub answers: usize,
}

impl<E> Hesitant<E> {
    /// Wraps `inner`.
    pub fn new(inner: E) -> Self {
        Hesitant { inner, answers: 0 }
    }
}

impl<E: Expert> AsyncExpert for Hesitant<E> {
    type Error = E::Error;
    async fn answer(&mut self, state: active_irl_core::StateId) -> Result<u8, E::Error> {
        let mut waited = false;
        poll_fn(|cx| {
            if waited {
                return Poll::Ready(());
            }
            waited = true;
            cx.waker().wake_by_ref();
            Poll::Pending
        })
        .await;
        self.answers += 1;
        self.inner.answer(state)
    }
}

/// Polls `future` with a no-op waker until it is ready; its output and the polls it took.
pub fn block_on<F: Future>(future: F) -> (F::Output, usize) {
    let mut future = pin!(future);
    let mut cx = Context::from_waker(Waker::noop());
    for polls in 1..100_000 {
        if let Poll::Ready(out) = future.as_mut().poll(&mut cx) {
            return (out, polls);
        }
    }
    panic!("the future never finished");
}
