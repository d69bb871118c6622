//! The async twin of [`PinExpert`](super::PinExpert): an [`AsyncExpert`] behind
//! `embedded-hal` 1.0 pins that awaits the buttons instead of polling them in a loop
//! (feature `embedded-hal-async`).
//!
//! The protocol is [`PinExpert`](super::PinExpert)'s: show the state, raise the request pin,
//! take a press once exactly one button has read pressed for
//! [`PinExpertConfig::debounce_polls`] consecutive reads, lower the request pin, then wait
//! for the release the same way. What changes is the waiting. While no button is pressed
//! (or, after the answer, while one still is), the expert does not poll: it awaits the
//! **line**, one input pin `W: Wait` that is active while any button is pressed (with the
//! buttons' polarity, [`PinExpertConfig::active_high`]): the buttons wired-OR onto an
//! interrupt-capable pin, or on a part whose buttons share one interrupt, a pin of it. It
//! awaits the level (`wait_for_high` or `wait_for_low`), not an edge, so a press between the
//! last read and the wait is not lost. Once the line has the level, the buttons are read
//! every [`PinExpertConfig::poll_interval_us`] (an `embedded-hal-async` `DelayNs`) until the
//! reading is stable or falls back (a bounce), as `PinExpert` does.
//!
//! Why one line rather than a wait on each of the `A` buttons at once: awaiting `A` futures
//! together needs them pinned in place, and pinning the elements of an array of futures
//! (`[F; A]`, `A` a const generic) takes `unsafe` code, which the core forbids. One line needs
//! one future at a time, which `core::pin::pin!` pins safely.
//!
//! **The timeout needs no executor and no timer of its own.** Each wait for the line is raced
//! against the `DelayNs` for the time of the polls left,
//! `(timeout_polls - reads) * poll_interval_us` microseconds (saturating at `u32::MAX`); the
//! delay finishing first is a timeout. A phase makes at most
//! [`PinExpertConfig::timeout_polls`] reads, so `PinExpertError::Timeout`'s `polls` are the
//! reads made, and each wait between two reads is bounded by the delay. To bound the whole
//! answer by a clock instead, wrap the future in your executor's timeout (for example
//! `embassy_time::with_timeout`); a future dropped before it finishes leaves the request pin
//! high, and the next query raises it again.
//!
//! [`ActiveLearner::step_async`](crate::active::ActiveLearner::step_async) drives the learner
//! with any [`AsyncExpert`].

use embedded_hal::digital::{self, InputPin, OutputPin};
use embedded_hal_async::delay::DelayNs;
use embedded_hal_async::digital::Wait;

use super::race::{Winner, race};
use super::{
    Debounce, Phase, PinExpertConfig, PinExpertError, PinExpertStatus, Presenter, Protocol,
    Reading, Waited, read_buttons,
};
use crate::active::AsyncExpert;
use crate::mdp::StateId;

/// The async expert behind one request pin `Q`, `A` button pins `I` (button `a` answers
/// action `a`), the "any button" line `W`, an async delay `D` and a presenter `P`.
#[derive(Debug)]
pub struct AsyncPinExpert<Q, I, W, D, P, const A: usize> {
    protocol: Protocol<Q, P>,
    buttons: [I; A],
    line: W,
    delay: D,
}

/// Whether the expert awaits the line after `reading` in `phase`, rather than reading again
/// after one poll interval: during the press while nothing is pressed, during the release
/// while something is.
fn awaits_line(phase: Phase, reading: Reading) -> bool {
    (phase == Phase::Press) == (reading == Reading::Released)
}

impl<Q, I, W, D, P, const A: usize> AsyncPinExpert<Q, I, W, D, P, A> {
    /// Wraps the pins. The request pin is not touched until the first query.
    pub fn new(
        request: Q,
        buttons: [I; A],
        line: W,
        delay: D,
        presenter: P,
        config: PinExpertConfig,
    ) -> Self {
        AsyncPinExpert {
            protocol: Protocol::new(request, presenter, config),
            buttons,
            line,
            delay,
        }
    }

    /// The counts of the last successful answer (its polls are the reads made).
    pub fn last_status(&self) -> PinExpertStatus {
        self.protocol.last_status
    }

    /// The configuration.
    pub fn config(&self) -> PinExpertConfig {
        self.protocol.config
    }

    /// Gives the pins, the line, the delay and the presenter back.
    pub fn release(self) -> (Q, [I; A], W, D, P) {
        let Protocol {
            request, presenter, ..
        } = self.protocol;
        (request, self.buttons, self.line, self.delay, presenter)
    }
}

impl<Q, I, W, D, P, const A: usize> AsyncPinExpert<Q, I, W, D, P, A>
where
    I: InputPin,
    W: Wait,
    D: DelayNs,
{
    /// Reads the buttons until the phase's reading has been seen `debounce_polls` times in a
    /// row, awaiting the line or the poll interval between two reads; or a timeout, or a pin
    /// error.
    async fn settle(&mut self, phase: Phase) -> Waited {
        let config = self.protocol.config;
        let mut debounce = Debounce::new(phase);
        while debounce.polls < config.timeout_polls {
            let reading = match read_buttons(&mut self.buttons, config.active_high) {
                Ok(reading) => reading,
                Err(e) => return debounce.end(Err(Some(e))),
            };
            if debounce.feed(reading, config.debounce_polls) {
                return debounce.end(Ok(reading));
            }
            if awaits_line(phase, reading) {
                let left = config.timeout_polls.saturating_sub(debounce.polls);
                let left_us = left.saturating_mul(config.poll_interval_us);
                match self.await_line(phase, left_us).await {
                    Ok(true) => {}
                    Ok(false) => return debounce.end(Err(None)),
                    Err(e) => return debounce.end(Err(Some(e))),
                }
            } else {
                self.delay.delay_us(config.poll_interval_us).await;
            }
        }
        debounce.end(Err(None))
    }

    /// Awaits the line's level of `phase` (active for a press, inactive for the release) for
    /// at most `left_us` microseconds: whether it came in time.
    async fn await_line(&mut self, phase: Phase, left_us: u32) -> Result<bool, PinExpertError> {
        let high = (phase == Phase::Press) == self.protocol.config.active_high;
        let line = &mut self.line;
        let level = async move {
            if high {
                line.wait_for_high().await
            } else {
                line.wait_for_low().await
            }
        };
        match race(level, self.delay.delay_us(left_us)).await {
            Winner::First(Ok(())) => Ok(true),
            Winner::First(Err(e)) => Err(PinExpertError::Line(digital::Error::kind(&e))),
            Winner::Second(()) => Ok(false),
        }
    }
}

impl<Q, I, W, D, P, const A: usize> AsyncExpert for AsyncPinExpert<Q, I, W, D, P, A>
where
    Q: OutputPin,
    I: InputPin,
    W: Wait,
    D: DelayNs,
    P: Presenter,
{
    type Error = PinExpertError;
    /// Asks `state` and returns the action, with the detailed error on failure.
    async fn answer(&mut self, state: StateId) -> Result<u8, PinExpertError> {
        let mut status = self.protocol.begin(state, A)?;
        let pressed = self.settle(Phase::Press).await;
        self.protocol.acknowledge(&mut status, pressed)?;
        let released = self.settle(Phase::Release).await;
        self.protocol.finish(status, released)
    }
}

#[cfg(test)]
mod tests;
