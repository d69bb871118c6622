//! The loop from an async task (feature `embedded-hal-async`): an [`AsyncExpert`] answers
//! with a future, and [`ActiveLearner::step_async`] awaits it between `ask` and `tell`.

use core::future::Future;

use rand_core::Rng;

use super::{ActiveLearner, Iteration, StepError};
use crate::likelihood::{LikelihoodGradient, Prior};
use crate::mdp::StateId;
use crate::observe::Observer;
use crate::query::Criterion;

/// The oracle of an async task: answers a state with the action it would take there, when it
/// is ready (a person at a button, a message over a link). Its error reaches the caller of
/// [`ActiveLearner::step_async`] unchanged. Implement it with `async fn answer`.
pub trait AsyncExpert {
    /// Why an answer failed.
    type Error;
    /// The action for `state`.
    fn answer(&mut self, state: StateId) -> impl Future<Output = Result<u8, Self::Error>>;
}

impl<E: AsyncExpert + ?Sized> AsyncExpert for &mut E {
    type Error = E::Error;
    fn answer(&mut self, state: StateId) -> impl Future<Output = Result<u8, E::Error>> {
        (**self).answer(state)
    }
}

/// What [`ActiveLearner::step_async`] gives: `()`, or the learner's or the expert's error.
pub type AsyncStep<E> = Result<(), StepError<E>>;

impl<L, P, C, W> ActiveLearner<'_, L, P, C, W>
where
    L: LikelihoodGradient<W>,
    P: Prior,
    C: Criterion,
{
    /// [`step`](Self::step) with an [`AsyncExpert`]: [`ask`](Self::ask), then each answer
    /// awaited and told, in the same order and with the same draws from `rng`, so the same
    /// answers give the same iteration, bit for bit. `ask` itself does not yield: it is the
    /// long part (the posterior step), and runs to its end in the task that awaits this.
    pub async fn step_async<E: AsyncExpert + ?Sized, R: Rng + ?Sized, O>(
        &mut self,
        expert: &mut E,
        rng: &mut R,
        observer: &mut O,
    ) -> AsyncStep<E::Error>
    where
        O: for<'s> Observer<Iteration<'s>> + ?Sized,
    {
        let mut question = self.first_question(rng)?;
        while let Some(q) = question {
            let answer = expert.answer(q.state).await;
            question = self.answered(q, answer.map_err(StepError::Expert)?, rng)?;
        }
        self.show_last(observer)
    }
}
