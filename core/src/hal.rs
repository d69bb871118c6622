//! An [`Expert`] behind `embedded-hal` 1.0 pins: the device shows the queried state, raises a
//! request line, and waits for one of `A` buttons (one input pin per action).
//!
//! The protocol of one [`Expert::answer`]:
//!
//! 1. the [`Presenter`] shows the state (a display, a serial line, or nothing: `()`);
//! 2. the request pin goes active (high): a query is pending;
//! 3. the buttons are polled every [`PinExpertConfig::poll_interval_us`]; an answer is taken
//!    when exactly one button has read pressed for [`PinExpertConfig::debounce_polls`]
//!    consecutive polls (any change of the pressed set restarts the count: a bounce);
//! 4. the request pin goes inactive (low): the answer is acknowledged;
//! 5. the buttons must then read released for `debounce_polls` polls, so that the next query
//!    does not see the same press.
//!
//! Waiting in steps 3 or 5 longer than [`PinExpertConfig::timeout_polls`] polls is a
//! timeout. Every failure is a [`PinExpertError`], which reaches the caller of
//! [`crate::active::ActiveLearner::step`] unchanged (as `StepError::Expert`); the counts of
//! the last answer are available from [`PinExpert::last_status`].
//!
//! Under the `embedded-hal-async` feature, `asynch::AsyncPinExpert` follows the same
//! protocol with `embedded-hal-async` waits and delays.

use embedded_hal::delay::DelayNs;
use embedded_hal::digital::{self, ErrorKind, InputPin, OutputPin};

use crate::active::Expert;
use crate::mdp::StateId;

#[cfg(feature = "embedded-hal-async")]
#[cfg_attr(docsrs, doc(cfg(feature = "embedded-hal-async")))]
pub mod asynch;
#[cfg(feature = "embedded-hal-async")]
mod race;

/// Shows the queried state to the person (or the machine) that answers.
pub trait Presenter {
    /// Shows `state`; an error ends the query with [`PinExpertError::Present`].
    fn show(&mut self, state: StateId) -> Result<(), ErrorKind>;
}

/// Shows nothing (the state is known by other means).
impl Presenter for () {
    fn show(&mut self, _state: StateId) -> Result<(), ErrorKind> {
        Ok(())
    }
}

/// Timing of the polling loop. All times are counted in polls, so the behaviour does not
/// depend on a clock.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct PinExpertConfig {
    /// The delay between two polls, in microseconds.
    pub poll_interval_us: u32,
    /// Consecutive equal polls that make a press (or a release) count; at least 1.
    pub debounce_polls: u32,
    /// The polls to wait for a press, and again for the release, before a timeout.
    pub timeout_polls: u32,
    /// Whether a pressed button reads high (else low).
    pub active_high: bool,
}

impl PinExpertConfig {
    /// 1 ms polls, 5 ms debouncing, a 30 s timeout, active-high buttons.
    pub const DEFAULT: PinExpertConfig = PinExpertConfig {
        poll_interval_us: 1_000,
        debounce_polls: 5,
        timeout_polls: 30_000,
        active_high: true,
    };
}

impl Default for PinExpertConfig {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// Why the last query failed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PinExpertError {
    /// No stable press within the timeout.
    Timeout {
        /// The state asked.
        state: StateId,
        /// The polls made.
        polls: u32,
    },
    /// The buttons were not released within the timeout after an answer.
    ReleaseTimeout {
        /// The state asked.
        state: StateId,
        /// The action that was taken.
        action: u8,
    },
    /// The request pin failed.
    RequestPin(ErrorKind),
    /// A button pin failed.
    Button {
        /// The button (action) whose read failed.
        action: u8,
        /// Its error.
        kind: ErrorKind,
    },
    /// The "any button" line of an `asynch::AsyncPinExpert` failed while it was awaited.
    Line(ErrorKind),
    /// The presenter failed.
    Present(ErrorKind),
    /// The configuration is unusable (no buttons, more than 255, or `debounce_polls == 0`).
    Config,
}

#[cfg(feature = "defmt")]
impl defmt::Format for PinExpertError {
    fn format(&self, f: defmt::Formatter<'_>) {
        match *self {
            PinExpertError::Timeout { state, polls } => {
                defmt::write!(f, "Timeout {{ state: {}, polls: {} }}", state, polls)
            }
            PinExpertError::ReleaseTimeout { state, action } => {
                defmt::write!(
                    f,
                    "ReleaseTimeout {{ state: {}, action: {} }}",
                    state,
                    action
                )
            }
            PinExpertError::RequestPin(_) => defmt::write!(f, "RequestPin"),
            PinExpertError::Button { action, .. } => {
                defmt::write!(f, "Button {{ action: {} }}", action)
            }
            PinExpertError::Line(_) => defmt::write!(f, "Line"),
            PinExpertError::Present(_) => defmt::write!(f, "Present"),
            PinExpertError::Config => defmt::write!(f, "Config"),
        }
    }
}

/// The counts of the last successful answer.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct PinExpertStatus {
    /// The state asked.
    pub state: StateId,
    /// The action answered.
    pub action: u8,
    /// Polls until the press was accepted.
    pub press_polls: u32,
    /// Polls until the release was accepted.
    pub release_polls: u32,
    /// Changes of the pressed set that restarted the debouncing (press and release).
    pub bounces: u32,
}

/// The expert behind one request pin `Q`, `A` button pins `I` (button `a` answers action
/// `a`), a delay `D` and a presenter `P`.
#[derive(Debug)]
pub struct PinExpert<Q, I, D, P, const A: usize> {
    protocol: Protocol<Q, P>,
    buttons: [I; A],
    delay: D,
}

/// What the buttons read in one poll.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Reading {
    Released,
    One(u8),
    Several,
}

/// The two waits of a query: for the press, then for the release.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Phase {
    Press,
    Release,
}

impl Phase {
    /// Whether `reading` is what this phase waits for.
    fn wanted(self, reading: Reading) -> bool {
        match self {
            Phase::Press => matches!(reading, Reading::One(_)),
            Phase::Release => reading == Reading::Released,
        }
    }
}

/// The debouncing of one phase: the polls made, the run of equal readings, the bounces.
struct Debounce {
    phase: Phase,
    polls: u32,
    bounces: u32,
    previous: Option<Reading>,
    run: u32,
}

/// How a phase ended: its counts, and the reading it waited for, `Err(None)` on a timeout or
/// `Err(Some(e))` on a pin error.
struct Waited {
    polls: u32,
    bounces: u32,
    outcome: Result<Reading, Option<PinExpertError>>,
}

impl Debounce {
    fn new(phase: Phase) -> Self {
        Debounce {
            phase,
            polls: 0,
            bounces: 0,
            previous: None,
            run: 0,
        }
    }

    /// Counts one poll that read `reading`: whether the phase's reading has now been seen
    /// `needed` times in a row. A change away from a wanted reading is a bounce.
    fn feed(&mut self, reading: Reading, needed: u32) -> bool {
        self.polls += 1;
        if self.previous == Some(reading) {
            self.run += 1;
        } else {
            if self.previous.is_some_and(|r| self.phase.wanted(r)) {
                self.bounces += 1;
            }
            self.previous = Some(reading);
            self.run = 1;
        }
        self.phase.wanted(reading) && self.run >= needed
    }

    /// The phase's end, with `outcome`.
    fn end(&self, outcome: Result<Reading, Option<PinExpertError>>) -> Waited {
        Waited {
            polls: self.polls,
            bounces: self.bounces,
            outcome,
        }
    }
}

/// The request pin, the presenter, the configuration and the last status: the protocol's
/// steps around the two waits, shared by [`PinExpert`] and `asynch::AsyncPinExpert`.
#[derive(Debug)]
struct Protocol<Q, P> {
    request: Q,
    presenter: P,
    config: PinExpertConfig,
    last_status: PinExpertStatus,
}

impl<Q, P> Protocol<Q, P> {
    fn new(request: Q, presenter: P, config: PinExpertConfig) -> Self {
        Protocol {
            request,
            presenter,
            config,
            last_status: PinExpertStatus::default(),
        }
    }
}

impl<Q: OutputPin, P: Presenter> Protocol<Q, P> {
    /// Checks the configuration for `buttons` buttons, shows `state` and raises the request.
    fn begin(&mut self, state: StateId, buttons: usize) -> Result<PinExpertStatus, PinExpertError> {
        if buttons == 0 || buttons > 256 || self.config.debounce_polls == 0 {
            return Err(PinExpertError::Config);
        }
        self.presenter
            .show(state)
            .map_err(PinExpertError::Present)?;
        self.request.set_high().map_err(request_error)?;
        Ok(PinExpertStatus {
            state,
            ..PinExpertStatus::default()
        })
    }

    /// Takes the press: acknowledges an answer (the request goes low), or withdraws the
    /// request and returns the first error.
    fn acknowledge(
        &mut self,
        status: &mut PinExpertStatus,
        pressed: Waited,
    ) -> Result<(), PinExpertError> {
        status.press_polls = pressed.polls;
        status.bounces = pressed.bounces;
        let action = match pressed.outcome {
            Ok(Reading::One(a)) => a,
            other => {
                // Withdraw the request; the first error is the one reported.
                let _ = self.request.set_low();
                return Err(match other {
                    Err(Some(e)) => e,
                    _ => PinExpertError::Timeout {
                        state: status.state,
                        polls: status.press_polls,
                    },
                });
            }
        };
        self.request.set_low().map_err(request_error)?;
        status.action = action;
        Ok(())
    }

    /// Takes the release: the answer, kept as the last status, or the error.
    fn finish(
        &mut self,
        mut status: PinExpertStatus,
        released: Waited,
    ) -> Result<u8, PinExpertError> {
        status.release_polls = released.polls;
        status.bounces += released.bounces;
        let (state, action) = (status.state, status.action);
        let reading = released.outcome;
        reading.map_err(|e| e.unwrap_or(PinExpertError::ReleaseTimeout { state, action }))?;
        self.last_status = status;
        Ok(action)
    }
}

fn request_error<E: digital::Error>(e: E) -> PinExpertError {
    PinExpertError::RequestPin(e.kind())
}

/// Reads every button once: none, one or several pressed.
fn read_buttons<I: InputPin, const A: usize>(
    buttons: &mut [I; A],
    active_high: bool,
) -> Result<Reading, PinExpertError> {
    let mut reading = Reading::Released;
    for (a, pin) in buttons.iter_mut().enumerate() {
        let high = pin.is_high().map_err(|e| PinExpertError::Button {
            action: a as u8,
            kind: digital::Error::kind(&e),
        })?;
        if high == active_high {
            reading = match reading {
                Reading::Released => Reading::One(a as u8),
                _ => Reading::Several,
            };
        }
    }
    Ok(reading)
}

impl<Q, I, D, P, const A: usize> PinExpert<Q, I, D, P, A>
where
    Q: OutputPin,
    I: InputPin,
    D: DelayNs,
    P: Presenter,
{
    /// Wraps the pins. The request pin is not touched until the first query.
    pub fn new(
        request: Q,
        buttons: [I; A],
        delay: D,
        presenter: P,
        config: PinExpertConfig,
    ) -> Self {
        PinExpert {
            protocol: Protocol::new(request, presenter, config),
            buttons,
            delay,
        }
    }

    /// The counts of the last successful answer.
    pub fn last_status(&self) -> PinExpertStatus {
        self.protocol.last_status
    }

    /// The configuration.
    pub fn config(&self) -> PinExpertConfig {
        self.protocol.config
    }

    /// Gives the pins, the delay and the presenter back.
    pub fn release(self) -> (Q, [I; A], D, P) {
        let Protocol {
            request, presenter, ..
        } = self.protocol;
        (request, self.buttons, self.delay, presenter)
    }

    /// Asks `state` and returns the action, with the detailed error on failure.
    pub fn ask(&mut self, state: StateId) -> Result<u8, PinExpertError> {
        let mut status = self.protocol.begin(state, A)?;
        let pressed = self.wait_stable(Phase::Press);
        self.protocol.acknowledge(&mut status, pressed)?;
        let released = self.wait_stable(Phase::Release);
        self.protocol.finish(status, released)
    }

    /// Polls until the phase's reading has been seen `debounce_polls` times in a row, or a
    /// timeout, or a pin error.
    fn wait_stable(&mut self, phase: Phase) -> Waited {
        let config = self.protocol.config;
        let mut debounce = Debounce::new(phase);
        while debounce.polls < config.timeout_polls {
            if debounce.polls > 0 {
                self.delay.delay_us(config.poll_interval_us);
            }
            let reading = match read_buttons(&mut self.buttons, config.active_high) {
                Ok(reading) => reading,
                Err(e) => return debounce.end(Err(Some(e))),
            };
            if debounce.feed(reading, config.debounce_polls) {
                return debounce.end(Ok(reading));
            }
        }
        debounce.end(Err(None))
    }
}

impl<Q, I, D, P, const A: usize> Expert for PinExpert<Q, I, D, P, A>
where
    Q: OutputPin,
    I: InputPin,
    D: DelayNs,
    P: Presenter,
{
    type Error = PinExpertError;
    fn answer(&mut self, state: StateId) -> Result<u8, PinExpertError> {
        self.ask(state)
    }
}

#[cfg(test)]
mod tests {
    extern crate std;

    use std::vec;
    use std::vec::Vec;

    use embedded_hal_mock::eh1::MockError;
    use embedded_hal_mock::eh1::delay::NoopDelay;
    use embedded_hal_mock::eh1::digital::{Mock as PinMock, State, Transaction as T};

    use super::*;

    const CONFIG: PinExpertConfig = PinExpertConfig {
        poll_interval_us: 1_000,
        debounce_polls: 3,
        timeout_polls: 20,
        active_high: true,
    };

    /// The button transactions of `polls`, each a list of the `A` levels read.
    fn buttons<const A: usize>(polls: &[[bool; A]]) -> [PinMock; A] {
        core::array::from_fn(|a| {
            let t: Vec<T> = polls
                .iter()
                .map(|p| T::get(if p[a] { State::High } else { State::Low }))
                .collect();
            PinMock::new(&t)
        })
    }

    fn done<const A: usize>(expert: PinExpert<PinMock, PinMock, NoopDelay, (), A>) {
        let (mut q, b, _, _) = expert.release();
        q.done();
        for mut pin in b {
            pin.done();
        }
    }

    const UP: [bool; 3] = [false, false, false];
    const B1: [bool; 3] = [false, true, false];
    const B2: [bool; 3] = [false, false, true];
    const BOTH: [bool; 3] = [false, true, true];

    #[test]
    fn a_clean_press_answers_its_action() {
        let request = PinMock::new(&[T::set(State::High), T::set(State::Low)]);
        let polls = [UP, B1, B1, B1, UP, UP, UP];
        let mut expert = PinExpert::new(request, buttons(&polls), NoopDelay, (), CONFIG);
        assert_eq!(expert.answer(7), Ok(1));
        let s = expert.last_status();
        assert_eq!(
            (s.state, s.action, s.press_polls, s.release_polls, s.bounces),
            (7, 1, 4, 3, 0)
        );
        done(expert);
    }

    #[test]
    fn bounces_restart_the_debouncing() {
        let request = PinMock::new(&[T::set(State::High), T::set(State::Low)]);
        // A bouncing press of button 2 (with a glitch where two read pressed), then a
        // bouncing release.
        let polls = [B2, UP, B2, BOTH, B2, B2, B2, UP, B2, UP, UP, UP];
        let mut expert = PinExpert::new(request, buttons(&polls), NoopDelay, (), CONFIG);
        assert_eq!(expert.answer(3), Ok(2));
        let s = expert.last_status();
        assert_eq!((s.press_polls, s.release_polls), (7, 5));
        assert_eq!(s.bounces, 3, "two during the press, one during the release");
        done(expert);
    }

    #[test]
    fn active_low_buttons() {
        let request = PinMock::new(&[T::set(State::High), T::set(State::Low)]);
        let inverted = |p: [bool; 3]| p.map(|b| !b);
        let polls = [
            inverted(B2),
            inverted(B2),
            inverted(B2),
            inverted(UP),
            inverted(UP),
            inverted(UP),
        ];
        let config = PinExpertConfig {
            active_high: false,
            ..CONFIG
        };
        let mut expert = PinExpert::new(request, buttons(&polls), NoopDelay, (), config);
        assert_eq!(expert.answer(0), Ok(2));
        done(expert);
    }

    #[test]
    fn no_press_is_a_timeout_and_withdraws_the_request() {
        let request = PinMock::new(&[T::set(State::High), T::set(State::Low)]);
        let polls = vec![UP; 20];
        let mut expert = PinExpert::new(request, buttons(&polls), NoopDelay, (), CONFIG);
        assert_eq!(
            expert.answer(5),
            Err(PinExpertError::Timeout {
                state: 5,
                polls: 20
            })
        );
        done(expert);
    }

    #[test]
    fn a_held_button_is_a_release_timeout() {
        let request = PinMock::new(&[T::set(State::High), T::set(State::Low)]);
        let polls = vec![B1; 3 + 20];
        let mut expert = PinExpert::new(request, buttons(&polls), NoopDelay, (), CONFIG);
        assert_eq!(
            expert.answer(9),
            Err(PinExpertError::ReleaseTimeout {
                state: 9,
                action: 1
            })
        );
        done(expert);
    }

    #[test]
    fn a_pin_error_is_reported_with_its_button() {
        let request = PinMock::new(&[T::set(State::High), T::set(State::Low)]);
        let b0 = PinMock::new(&[T::get(State::Low)]);
        let b1 =
            PinMock::new(
                &[T::get(State::Low).with_error(MockError::Io(std::io::ErrorKind::Other))],
            );
        let mut expert = PinExpert::new(request, [b0, b1], NoopDelay, (), CONFIG);
        assert_eq!(
            expert.answer(1),
            Err(PinExpertError::Button {
                action: 1,
                kind: ErrorKind::Other
            })
        );
        let (mut q, b, _, _) = expert.release();
        q.done();
        for mut pin in b {
            pin.done();
        }
    }

    #[test]
    fn a_failing_request_pin_stops_before_polling() {
        let request = PinMock::new(&[
            T::set(State::High).with_error(MockError::Io(std::io::ErrorKind::Other))
        ]);
        let mut expert = PinExpert::new(request, buttons::<3>(&[]), NoopDelay, (), CONFIG);
        assert_eq!(
            expert.answer(1),
            Err(PinExpertError::RequestPin(ErrorKind::Other))
        );
        done(expert);
    }

    #[test]
    fn polls_are_spaced_by_the_delay() {
        use embedded_hal_mock::eh1::delay::{CheckedDelay, Transaction as D};
        let request = PinMock::new(&[T::set(State::High), T::set(State::Low)]);
        // 3 polls to the press and 3 to the release: no delay before the first poll of
        // each wait, one before each later poll.
        let polls = [B1, B1, B1, UP, UP, UP];
        let delays: Vec<D> = (0..4).map(|_| D::delay_us(1_000)).collect();
        let mut expert = PinExpert::new(
            request,
            buttons(&polls),
            CheckedDelay::new(&delays),
            (),
            CONFIG,
        );
        assert_eq!(expert.answer(2), Ok(1));
        let (mut q, b, mut d, _) = expert.release();
        q.done();
        d.done();
        for mut pin in b {
            pin.done();
        }
    }

    struct Shown(Vec<StateId>);
    impl Presenter for &mut Shown {
        fn show(&mut self, state: StateId) -> Result<(), ErrorKind> {
            self.0.push(state);
            Ok(())
        }
    }

    #[test]
    fn two_queries_in_a_row_and_the_presenter_sees_the_states() {
        let request = PinMock::new(&[
            T::set(State::High),
            T::set(State::Low),
            T::set(State::High),
            T::set(State::Low),
        ]);
        let polls = [B1, B1, B1, UP, UP, UP, B2, B2, B2, UP, UP, UP];
        let mut shown = Shown(Vec::new());
        let mut expert = PinExpert::new(request, buttons(&polls), NoopDelay, &mut shown, CONFIG);
        assert_eq!(expert.answer(4), Ok(1));
        assert_eq!(expert.answer(6), Ok(2));
        let (mut q, b, _, _) = expert.release();
        q.done();
        for mut pin in b {
            pin.done();
        }
        assert_eq!(shown.0, [4, 6]);
    }
}
