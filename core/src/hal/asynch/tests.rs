//! `AsyncPinExpert` on a simulated bench: virtual time, the buttons' levels as a script over
//! it, and a minimal executor that polls the expert's future with a no-op waker and, while it
//! is pending, moves the clock to the earliest time that one of its waits named.

extern crate std;

use core::cell::{Cell, RefCell};
use core::convert::Infallible;
use core::future::{Future, poll_fn};
use core::pin::pin;
use core::task::{Context, Poll, Waker};
use std::vec;
use std::vec::Vec;

use embedded_hal::digital::{ErrorKind, ErrorType, InputPin, OutputPin};
use embedded_hal_async::delay::DelayNs;
use embedded_hal_async::digital::Wait;

use super::AsyncPinExpert;
use crate::active::AsyncExpert;
use crate::hal::{PinExpertConfig, PinExpertError, PinExpertStatus};

const CONFIG: PinExpertConfig = PinExpertConfig {
    poll_interval_us: 1_000,
    debounce_polls: 3,
    timeout_polls: 1_000,
    active_high: true,
};

/// What the expert did to the bench, and when (microseconds).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Event {
    /// The request pin set high (`true`) or low.
    Request(bool),
    /// A wait for the line's level, high (`true`) or low.
    Await(bool),
    /// A delay of this many microseconds.
    Delay(u32),
}

/// The simulated hardware: which buttons are pressed from when (a bit set per segment), and
/// whether they and the line read high when pressed.
struct Bench {
    script: Vec<(u64, u8)>,
    active_high: bool,
    line_fails: bool,
    now: Cell<u64>,
    wake_at: Cell<Option<u64>>,
    events: RefCell<Vec<(u64, Event)>>,
}

impl Bench {
    fn new(script: &[(u64, u8)]) -> Self {
        Bench {
            script: script.to_vec(),
            active_high: true,
            line_fails: false,
            now: Cell::new(0),
            wake_at: Cell::new(None),
            events: RefCell::new(Vec::new()),
        }
    }

    fn pressed(&self) -> u8 {
        let now = self.now.get();
        let at = self.script.iter().rev().find(|&&(from, _)| from <= now);
        at.map_or(0, |&(_, set)| set)
    }

    fn log(&self, event: Event) {
        self.events.borrow_mut().push((self.now.get(), event));
    }

    /// Asks to be polled again at `t`.
    fn wake_at(&self, t: u64) {
        let earliest = self.wake_at.get().map_or(t, |w| w.min(t));
        self.wake_at.set(Some(earliest));
    }

    fn events(&self) -> Vec<Event> {
        self.events.borrow().iter().map(|&(_, e)| e).collect()
    }

    /// Polls `future` to its end, moving the clock while it is pending.
    fn run<F: Future>(&self, future: F) -> F::Output {
        let mut future = pin!(future);
        let mut cx = Context::from_waker(Waker::noop());
        for _ in 0..100_000 {
            if let Poll::Ready(out) = future.as_mut().poll(&mut cx) {
                return out;
            }
            let next = self
                .wake_at
                .take()
                .expect("pending, and nothing will wake it");
            self.now.set(next.max(self.now.get()));
        }
        panic!("the expert never finished");
    }
}

struct Request<'b>(&'b Bench);
impl ErrorType for Request<'_> {
    type Error = Infallible;
}
impl OutputPin for Request<'_> {
    fn set_high(&mut self) -> Result<(), Infallible> {
        self.0.log(Event::Request(true));
        Ok(())
    }
    fn set_low(&mut self) -> Result<(), Infallible> {
        self.0.log(Event::Request(false));
        Ok(())
    }
}

struct Button<'b> {
    bench: &'b Bench,
    action: u8,
}
impl ErrorType for Button<'_> {
    type Error = Infallible;
}
impl InputPin for Button<'_> {
    fn is_high(&mut self) -> Result<bool, Infallible> {
        let bench = self.bench;
        Ok((bench.pressed() & (1 << self.action) != 0) == bench.active_high)
    }
    fn is_low(&mut self) -> Result<bool, Infallible> {
        self.is_high().map(|h| !h)
    }
}

/// The "any button" line.
struct Line<'b>(&'b Bench);
impl ErrorType for Line<'_> {
    type Error = ErrorKind;
}
impl Line<'_> {
    async fn level(&mut self, high: bool) -> Result<(), ErrorKind> {
        let bench = self.0;
        bench.log(Event::Await(high));
        if bench.line_fails {
            return Err(ErrorKind::Other);
        }
        poll_fn(|_| {
            if ((bench.pressed() != 0) == bench.active_high) == high {
                return Poll::Ready(Ok(()));
            }
            let now = bench.now.get();
            if let Some(&(from, _)) = bench.script.iter().find(|&&(from, _)| from > now) {
                bench.wake_at(from);
            }
            Poll::Pending
        })
        .await
    }
}
impl Wait for Line<'_> {
    async fn wait_for_rising_edge(&mut self) -> Result<(), ErrorKind> {
        panic!("the expert awaits levels, not edges")
    }
    async fn wait_for_falling_edge(&mut self) -> Result<(), ErrorKind> {
        panic!("the expert awaits levels, not edges")
    }
    async fn wait_for_any_edge(&mut self) -> Result<(), ErrorKind> {
        panic!("the expert awaits levels, not edges")
    }
    async fn wait_for_high(&mut self) -> Result<(), ErrorKind> {
        self.level(true).await
    }
    async fn wait_for_low(&mut self) -> Result<(), ErrorKind> {
        self.level(false).await
    }
}

struct Clock<'b>(&'b Bench);
impl DelayNs for Clock<'_> {
    async fn delay_ns(&mut self, ns: u32) {
        self.delay_us(ns / 1_000).await
    }
    async fn delay_us(&mut self, us: u32) {
        let bench = self.0;
        bench.log(Event::Delay(us));
        let deadline = bench.now.get() + us as u64;
        poll_fn(|_| {
            if bench.now.get() >= deadline {
                return Poll::Ready(());
            }
            bench.wake_at(deadline);
            Poll::Pending
        })
        .await
    }
}

type Expert<'b> = AsyncPinExpert<Request<'b>, Button<'b>, Line<'b>, Clock<'b>, (), 3>;

fn expert(bench: &Bench, config: PinExpertConfig) -> Expert<'_> {
    let buttons = [0, 1, 2].map(|action| Button { bench, action });
    AsyncPinExpert::new(
        Request(bench),
        buttons,
        Line(bench),
        Clock(bench),
        (),
        config,
    )
}

fn status(s: PinExpertStatus) -> (crate::StateId, u8, u32, u32, u32) {
    (s.state, s.action, s.press_polls, s.release_polls, s.bounces)
}

const B0: u8 = 1;
const B1: u8 = 2;
const B2: u8 = 4;

/// The race's delay for the polls left after `reads` reads.
fn left(reads: u32) -> Event {
    Event::Delay((CONFIG.timeout_polls - reads) * CONFIG.poll_interval_us)
}

#[test]
fn a_clean_press_is_awaited_debounced_acknowledged_and_released() {
    let bench = Bench::new(&[(0, 0), (5_000, B1), (50_000, 0)]);
    let mut e = expert(&bench, CONFIG);
    assert_eq!(bench.run(e.answer(7)), Ok(1));
    // One read finds nothing, the line is awaited; three reads 1 ms apart take the press.
    // The request goes low; one read sees the button held, the line is awaited low; three
    // reads take the release.
    let d = Event::Delay(1_000);
    assert_eq!(
        bench.events(),
        vec![
            Event::Request(true),
            Event::Await(true),
            left(1),
            d,
            d,
            Event::Request(false),
            Event::Await(false),
            left(1),
            d,
            d,
        ]
    );
    let times: Vec<u64> = bench.events.borrow().iter().map(|&(t, _)| t).collect();
    assert_eq!(times[5], 7_000, "acknowledged at the third pressed read");
    assert_eq!(
        bench.now.get(),
        52_000,
        "released at the third released read"
    );
    assert_eq!(status(e.last_status()), (7, 1, 4, 4, 0));
}

#[test]
fn bounces_and_a_glitch_of_another_button_are_rejected() {
    // Button 0 glitches for half a millisecond (one read); button 2's contact bounces on the
    // press and on the release.
    let bench = Bench::new(&[
        (0, 0),
        (2_000, B0),
        (2_500, 0),
        (5_000, B2),
        (5_800, 0),
        (6_200, B2),
        (20_000, 0),
        (20_800, B2),
        (21_500, 0),
    ]);
    let mut e = expert(&bench, CONFIG);
    assert_eq!(bench.run(e.answer(3)), Ok(2));
    let s = e.last_status();
    assert_eq!(
        status(s),
        (3, 2, 8, 6, 3),
        "the glitch and the press's bounce, then the release's bounce"
    );
    assert_eq!(bench.now.get(), 23_500);
    let requests: Vec<Event> = bench
        .events()
        .into_iter()
        .filter(|e| matches!(e, Event::Request(_)))
        .collect();
    assert_eq!(requests, [Event::Request(true), Event::Request(false)]);
}

#[test]
fn no_press_times_out_on_the_delay_and_withdraws_the_request() {
    let bench = Bench::new(&[(0, 0)]);
    let mut e = expert(&bench, CONFIG);
    assert_eq!(
        bench.run(e.answer(5)),
        Err(PinExpertError::Timeout { state: 5, polls: 1 })
    );
    assert_eq!(
        bench.events(),
        [
            Event::Request(true),
            Event::Await(true),
            left(1),
            Event::Request(false)
        ]
    );
    assert_eq!(
        bench.now.get(),
        999_000,
        "the polls left, at the poll interval"
    );
    assert_eq!(
        e.last_status(),
        PinExpertStatus::default(),
        "no answer kept"
    );
}

#[test]
fn two_buttons_held_time_out_after_the_polls() {
    let bench = Bench::new(&[(0, B0 | B1)]);
    let config = PinExpertConfig {
        timeout_polls: 20,
        ..CONFIG
    };
    let mut e = expert(&bench, config);
    let timeout = PinExpertError::Timeout {
        state: 4,
        polls: 20,
    };
    assert_eq!(bench.run(e.answer(4)), Err(timeout));
    assert_eq!(bench.events().last(), Some(&Event::Request(false)));
}

#[test]
fn a_held_button_is_a_release_timeout() {
    let bench = Bench::new(&[(0, B1)]);
    let mut e = expert(&bench, CONFIG);
    assert_eq!(
        bench.run(e.answer(9)),
        Err(PinExpertError::ReleaseTimeout {
            state: 9,
            action: 1
        })
    );
    let events = bench.events();
    assert_eq!(
        events[..3],
        [
            Event::Request(true),
            Event::Delay(1_000),
            Event::Delay(1_000)
        ]
    );
    assert_eq!(
        events[3..],
        [Event::Request(false), Event::Await(false), left(1)]
    );
}

#[test]
fn active_low_buttons_and_line() {
    let mut bench = Bench::new(&[(0, 0), (3_000, B2), (9_000, 0)]);
    bench.active_high = false;
    let config = PinExpertConfig {
        active_high: false,
        ..CONFIG
    };
    let mut e = expert(&bench, config);
    assert_eq!(bench.run(e.answer(0)), Ok(2));
    assert_eq!(
        bench.events()[1],
        Event::Await(false),
        "a press pulls the line low"
    );
    assert_eq!(bench.events()[6], Event::Await(true));
}

#[test]
fn a_line_error_is_reported_and_withdraws_the_request() {
    let mut bench = Bench::new(&[(0, 0)]);
    bench.line_fails = true;
    let mut e = expert(&bench, CONFIG);
    assert_eq!(
        bench.run(e.answer(1)),
        Err(PinExpertError::Line(ErrorKind::Other))
    );
    assert_eq!(bench.events().last(), Some(&Event::Request(false)));
}

#[test]
fn an_unusable_configuration_touches_no_pin() {
    let bench = Bench::new(&[(0, B1)]);
    let config = PinExpertConfig {
        debounce_polls: 0,
        ..CONFIG
    };
    let mut e = expert(&bench, config);
    assert_eq!(bench.run(e.answer(1)), Err(PinExpertError::Config));
    assert!(bench.events().is_empty());
}

#[test]
fn two_queries_in_a_row_through_a_mutable_reference() {
    let bench = Bench::new(&[(0, 0), (2_000, B0), (10_000, 0), (30_000, B2), (40_000, 0)]);
    async fn through<E: AsyncExpert>(mut expert: E, state: crate::StateId) -> Result<u8, E::Error> {
        expert.answer(state).await
    }
    let mut e = expert(&bench, CONFIG);
    assert_eq!(bench.run(through(&mut e, 4)), Ok(0));
    assert_eq!(bench.run(through(&mut e, 6)), Ok(2));
    assert_eq!(status(e.last_status()), (6, 2, 4, 4, 0));
    let (_, _, _, _, ()) = e.release();
}
