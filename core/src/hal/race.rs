//! The race of two futures, without an executor or an allocation: the first to finish wins and
//! the other is dropped. [`super::asynch::AsyncPinExpert`] races its wait for a button against
//! the delay of the time left, which makes its timeout.

use core::future::{Future, poll_fn};
use core::pin::pin;
use core::task::Poll;

/// Which of the two finished first.
pub(crate) enum Winner<A, B> {
    First(A),
    Second(B),
}

/// Polls `first`, then `second`, each time the task is woken, until one is ready; `first`
/// wins a tie.
pub(crate) async fn race<A: Future, B: Future>(
    first: A,
    second: B,
) -> Winner<A::Output, B::Output> {
    let mut first = pin!(first);
    let mut second = pin!(second);
    poll_fn(|cx| {
        if let Poll::Ready(a) = first.as_mut().poll(cx) {
            return Poll::Ready(Winner::First(a));
        }
        second.as_mut().poll(cx).map(Winner::Second)
    })
    .await
}
