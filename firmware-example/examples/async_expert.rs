//! The core's async loop on an embassy executor: an async task asks the learner's questions
//! with `ActiveLearner::step_async`, and an `AsyncPinExpert` awaits the answers on simulated
//! pins (a teacher with bouncing contacts behind one request pin, two buttons and their "any
//! button" line). The same learner is then run with the blocking `step` and the teacher's
//! answers given directly, and the two runs must agree bit for bit: the same demonstration,
//! `theta` and policy.
//!
//! `cargo run --release --example async_expert` in firmware-example/ runs it on QEMU's
//! mps2-an386; it exits with status 0 when the runs agree and the pins gave the teacher's
//! answers. The board has no timer that embassy-time drives, so the delay is a simulated
//! clock: each poll of a pending delay moves virtual time on by at most 100 us and wakes the
//! task again, and the buttons read the teacher's contacts at that time.

#![no_std]
#![no_main]

use core::cell::Cell;
use core::convert::Infallible;
use core::future::poll_fn;
use core::task::Poll;

use active_irl_core::active::{ActiveLearner, Expert, Iteration, StepError};
use active_irl_core::hal::asynch::AsyncPinExpert;
use active_irl_core::hal::{PinExpertConfig, PinExpertError, Presenter};
use active_irl_core::posterior::Inference;
use active_irl_core::query::Entropy;
use active_irl_core::sizing::LoopSizing;
use active_irl_core::worlds::{Chain, World};
use active_irl_core::{
    BoxPrior, Error, LearnerStorage, Mdp, Pair, Prior, RewardKind, Tabular, TabularLikelihood,
    Transitions, WorkspaceMut,
};
use cortex_m_semihosting::debug;
use defmt_semihosting as _;
use embassy_executor::Spawner;
use embedded_hal::digital::{ErrorKind, ErrorType, InputPin, OutputPin};
use embedded_hal_async::delay::DelayNs;
use embedded_hal_async::digital::Wait;
use rand_core::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use static_cell::ConstStaticCell;

// --- The problem: a chain of 8 states, the teacher heading for state 5. ---

const S: usize = 8;
const A: usize = 2;
/// The chain is deterministic: one successor per state-action.
const NNZ: usize = S * A;
const GOAL: u16 = 5;
const QUESTIONS: usize = 6;
const DEMO_CAPACITY: usize = 1 + QUESTIONS;
const SEED: u64 = 7;
const PLAN: LoopSizing = LoopSizing::new(S, A, NNZ, S, DEMO_CAPACITY);

type Memory = active_irl_core::learner_storage!(PLAN);
/// One learner's memory for each run, in .bss.
static BLOCKING_MEMORY: ConstStaticCell<Memory> = ConstStaticCell::new(LearnerStorage::new());
static ASYNC_MEMORY: ConstStaticCell<Memory> = ConstStaticCell::new(LearnerStorage::new());

type Learner<'a> =
    ActiveLearner<'a, TabularLikelihood<'a, Tabular>, BoxPrior<'static>, Entropy, WorkspaceMut<'a>>;

/// The teacher's answer: towards the goal (`L` is 0, `R` is 1), `L` at the goal itself.
fn teacher(state: u16) -> u8 {
    u8::from(state < GOAL)
}

/// The learner over the chain's transitions, with its memory and a jittered start drawn
/// from `rng`; the demonstration so far is `R` in state 0.
fn new_learner<'a>(
    transitions: Transitions<'a>,
    memory: &'a mut Memory,
    rng: &mut impl Rng,
) -> Result<Learner<'a>, Error> {
    let mdp = Mdp::new_checked(transitions, 0.9)?;
    let problem = TabularLikelihood::new_checked(mdp, Tabular::new(RewardKind::State, S, A), 5.0)?;
    let prior = BoxPrior::uniform(0.0, 1.0)?;
    let buffers = memory.lend(&PLAN)?;
    let first = Pair {
        state: 0,
        action: teacher(0),
    };
    buffers
        .demonstration
        .push(first)
        .map_err(|_| Error::Capacity {
            field: active_irl_core::Field::Samples,
            capacity: DEMO_CAPACITY,
        })?;
    prior.jittered_start(rng, buffers.posterior.theta);
    ActiveLearner::new_checked(problem, prior, Entropy, Inference::local(20), buffers)
}

/// What a run ends with, compared bit for bit.
#[derive(Clone, Copy, PartialEq, Eq)]
struct Outcome {
    pairs: [Pair; DEMO_CAPACITY],
    theta_bits: [u32; S],
    policy: [u8; S],
}

impl Outcome {
    fn of(learner: &Learner<'_>) -> Self {
        let mut out = Outcome {
            pairs: [Pair::default(); DEMO_CAPACITY],
            theta_bits: [0; S],
            policy: [0; S],
        };
        for (o, p) in out.pairs.iter_mut().zip(learner.demonstration()) {
            *o = *p;
        }
        for (o, t) in out.theta_bits.iter_mut().zip(learner.theta()) {
            *o = t.to_bits();
        }
        for (o, a) in out.policy.iter_mut().zip(learner.learned_policy()) {
            *o = *a;
        }
        out
    }

    fn report(&self, run: &str) {
        let states = self.pairs.map(|p| p.state);
        let actions = self.pairs.map(|p| p.action);
        defmt::info!(
            "{=str}: states {} answers {=[u8]} policy {=[u8]} theta bits {:x}",
            run,
            states,
            &actions[..],
            &self.policy[..],
            self.theta_bits
        );
    }
}

// --- The simulated teacher behind the pins, on a virtual clock. ---

/// From the request to the first contact.
const REACTION_NS: u64 = 120_000_000;
/// How long the contacts bounce, on the press and on the release.
const BOUNCE_NS: u64 = 3_000_000;
/// How long the button stays down after the acknowledgement.
const HOLD_NS: u64 = 40_000_000;
/// The most a poll of a pending delay moves the clock.
const STEP_NS: u64 = 100_000;

/// The clock, the state shown and the request's times.
struct Bench {
    now_ns: Cell<u64>,
    shown: Cell<u16>,
    requested_at: Cell<Option<u64>>,
    acked_at: Cell<Option<u64>>,
}

impl Bench {
    /// Whether the contact is closed `since` ns into a bounce that starts open (`closing`
    /// false) or closed: it flips every 0.7 ms.
    fn bouncing(since: u64, closing: bool) -> bool {
        (since / 700_000).is_multiple_of(2) == closing
    }

    /// Waits until the line reads `high`, checking it each time the task is polled (the
    /// clock moves in the delay raced against the wait).
    async fn line(&self, high: bool) -> Result<(), Infallible> {
        poll_fn(|cx| {
            if (self.closed(0) || self.closed(1)) == high {
                return Poll::Ready(Ok(()));
            }
            cx.waker().wake_by_ref();
            Poll::Pending
        })
        .await
    }

    /// Whether button `action` is closed now.
    fn closed(&self, action: u8) -> bool {
        let now = self.now_ns.get();
        let Some(asked) = self.requested_at.get() else {
            return false;
        };
        if action != teacher(self.shown.get()) || now < asked + REACTION_NS {
            return false;
        }
        let pressed_for = now - asked - REACTION_NS;
        match self.acked_at.get() {
            None => pressed_for >= BOUNCE_NS || Bench::bouncing(pressed_for, true),
            Some(acked) if now < acked + HOLD_NS => true,
            Some(acked) => {
                let releasing_for = now - acked - HOLD_NS;
                releasing_for < BOUNCE_NS && Bench::bouncing(releasing_for, false)
            }
        }
    }
}

/// The bench shows the state (to the teacher) and is the request pin.
impl Presenter for &Bench {
    fn show(&mut self, state: u16) -> Result<(), ErrorKind> {
        self.shown.set(state);
        Ok(())
    }
}

impl ErrorType for &Bench {
    type Error = Infallible;
}

impl OutputPin for &Bench {
    fn set_high(&mut self) -> Result<(), Infallible> {
        self.requested_at.set(Some(self.now_ns.get()));
        self.acked_at.set(None);
        Ok(())
    }
    fn set_low(&mut self) -> Result<(), Infallible> {
        self.acked_at.set(Some(self.now_ns.get()));
        Ok(())
    }
}

struct Button<'b>(&'b Bench, u8);
impl ErrorType for Button<'_> {
    type Error = Infallible;
}
impl InputPin for Button<'_> {
    fn is_high(&mut self) -> Result<bool, Infallible> {
        Ok(self.0.closed(self.1))
    }
    fn is_low(&mut self) -> Result<bool, Infallible> {
        Ok(!self.0.closed(self.1))
    }
}

/// The "any button" line: high while a button is closed.
struct Line<'b>(&'b Bench);
impl ErrorType for Line<'_> {
    type Error = Infallible;
}
impl Wait for Line<'_> {
    async fn wait_for_high(&mut self) -> Result<(), Infallible> {
        self.0.line(true).await
    }
    async fn wait_for_low(&mut self) -> Result<(), Infallible> {
        self.0.line(false).await
    }
    async fn wait_for_rising_edge(&mut self) -> Result<(), Infallible> {
        self.0.line(false).await?;
        self.0.line(true).await
    }
    async fn wait_for_falling_edge(&mut self) -> Result<(), Infallible> {
        self.0.line(true).await?;
        self.0.line(false).await
    }
    async fn wait_for_any_edge(&mut self) -> Result<(), Infallible> {
        let now = self.0.closed(0) || self.0.closed(1);
        self.0.line(!now).await
    }
}

/// The simulated clock: a delay is pending until virtual time reaches its end, and each
/// poll moves the time on by at most `STEP_NS`.
struct Clock<'b>(&'b Bench);
impl DelayNs for Clock<'_> {
    async fn delay_ns(&mut self, ns: u32) {
        let now = &self.0.now_ns;
        let end = now.get() + ns as u64;
        poll_fn(|cx| {
            if now.get() >= end {
                return Poll::Ready(());
            }
            now.set(end.min(now.get() + STEP_NS));
            cx.waker().wake_by_ref();
            Poll::Pending
        })
        .await
    }
}

// --- The two runs. ---

/// The teacher's answers, given at once.
struct Direct;
impl Expert for Direct {
    type Error = Infallible;
    fn answer(&mut self, state: u16) -> Result<u8, Infallible> {
        Ok(teacher(state))
    }
}

fn run_blocking(transitions: Transitions<'_>) -> Result<Outcome, StepError<Infallible>> {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(SEED);
    let mut learner = new_learner(transitions, BLOCKING_MEMORY.take(), &mut rng)?;
    for _ in 0..QUESTIONS {
        learner.step(&mut Direct, &mut rng, &mut ())?;
    }
    Ok(Outcome::of(&learner))
}

async fn run_async(transitions: Transitions<'_>) -> Result<Outcome, StepError<PinExpertError>> {
    let bench = Bench {
        now_ns: Cell::new(0),
        shown: Cell::new(0),
        requested_at: Cell::new(None),
        acked_at: Cell::new(None),
    };
    let buttons = [Button(&bench, 0), Button(&bench, 1)];
    let config = PinExpertConfig {
        timeout_polls: 2_000,
        ..PinExpertConfig::DEFAULT
    };
    let (line, clock) = (Line(&bench), Clock(&bench));
    let mut pins = AsyncPinExpert::new(&bench, buttons, line, clock, &bench, config);
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(SEED);
    let mut learner = new_learner(transitions, ASYNC_MEMORY.take(), &mut rng)?;
    let mut log = |it: &Iteration<'_>| {
        let told = it.demonstration.last().copied().unwrap_or_default();
        defmt::info!(
            "iteration {=u32}: asked {=u16}, answered {=u8}",
            it.iteration,
            told.state,
            told.action
        );
    };
    for _ in 0..QUESTIONS {
        learner.step_async(&mut pins, &mut rng, &mut log).await?;
        let s = pins.last_status();
        defmt::info!(
            "  pins: {=u32} reads to the press, {=u32} to the release, {=u32} bounces, t = {=u64} ms",
            s.press_polls,
            s.release_polls,
            s.bounces,
            bench.now_ns.get() / 1_000_000
        );
    }
    Ok(Outcome::of(&learner))
}

/// Both runs over the same chain; whether they agree.
async fn compare() -> Result<bool, Error> {
    let chain = Chain::new_checked(S)?;
    let (mut run_end, mut next, mut prob) = ([0u32; S * A], [0u16; NNZ], [0f32; NNZ]);
    let nnz = chain.build(&mut run_end, &mut next, &mut prob)?;
    let transitions = Transitions::new_checked(S, A, &run_end, &next[..nnz], &prob[..nnz])?;
    let awaited = match run_async(transitions).await {
        Ok(outcome) => outcome,
        Err(StepError::Learner(e)) => return Err(e),
        Err(StepError::Expert(e)) => {
            defmt::error!("the pins: {}", e);
            return Ok(false);
        }
    };
    let blocking = match run_blocking(transitions) {
        Ok(outcome) => outcome,
        Err(StepError::Learner(e)) => return Err(e),
        Err(StepError::Expert(never)) => match never {},
    };
    awaited.report("step_async");
    blocking.report("step");
    Ok(awaited == blocking)
}

fn exit(success: bool) -> ! {
    debug::exit(if success {
        debug::EXIT_SUCCESS
    } else {
        debug::EXIT_FAILURE
    });
    loop {
        cortex_m::asm::wfi();
    }
}

#[embassy_executor::main]
async fn main(_spawner: Spawner) {
    let agree = match compare().await {
        Ok(agree) => agree,
        Err(e) => {
            defmt::error!("error: {}", e);
            false
        }
    };
    if agree {
        defmt::info!("ASYNC step_async and step agree bit for bit");
    } else {
        defmt::error!("ASYNC step_async and step differ");
    }
    exit(agree)
}

/// As in the minimal example: `info` is left unread, which keeps `core::fmt` out.
#[panic_handler]
fn panic(_info: &core::panic::PanicInfo<'_>) -> ! {
    defmt::error!("panic");
    exit(false)
}
