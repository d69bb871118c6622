//! The minimal program of docs/EMBEDDED.md: an MDP in flash, the learner's memory in one
//! `static` sized by the core, the ask/tell loop in the main loop, and the answers delivered
//! by an interrupt. No `unsafe`, no allocator.
//!
//! `cargo run --release --example minimal` in firmware-example/ runs it on QEMU's mps2-an386
//! (`--target thumbv7m-none-eabi`: mps2-an385); it exits with status 0 once the learner's
//! policy is the teacher's.

#![no_std]
#![no_main]

use core::sync::atomic::{AtomicU32, Ordering};

use active_irl_core::active::ActiveLearner;
use active_irl_core::posterior::Inference;
use active_irl_core::query::Entropy;
use active_irl_core::sizing::LoopSizing;
use active_irl_core::{
    BoxPrior, Error, LearnerStorage, Mdp, Pair, Prior, RewardKind, Tabular, TabularLikelihood,
    Transitions,
};
use cortex_m::peripheral::syst::SystClkSource;
use cortex_m_rt::{entry, exception};
use cortex_m_semihosting::debug;
use defmt_semihosting as _;
use rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;
use static_cell::ConstStaticCell;

// --- The MDP: a corridor of 8 cells (actions L, R), built at compile time into flash. ---

const S: usize = 8;
const A: usize = 2;
/// One successor per state-action: the corridor is deterministic.
const NNZ: usize = S * A;

/// The CSR arrays of the corridor (see `active_irl_core::mdp`): row `x A + a` holds the one
/// successor of `x` under `a`, with probability 1.
const fn corridor() -> ([u32; S * A], [u16; NNZ], [f32; NNZ]) {
    let (mut run_end, mut next) = ([0u32; S * A], [0u16; NNZ]);
    let mut x = 0;
    while x < S {
        next[x * A] = if x == 0 { 0 } else { x - 1 } as u16; // L
        next[x * A + 1] = if x + 1 == S { x } else { x + 1 } as u16; // R
        run_end[x * A] = (x * A + 1) as u32;
        run_end[x * A + 1] = (x * A + 2) as u32;
        x += 1;
    }
    (run_end, next, [1.0; NNZ])
}
const CORRIDOR: ([u32; S * A], [u16; NNZ], [f32; NNZ]) = corridor();
static RUN_END: [u32; S * A] = CORRIDOR.0;
static NEXT: [u16; NNZ] = CORRIDOR.1;
static PROB: [f32; NNZ] = CORRIDOR.2;

// --- The learner's memory: one static, declared from the core's sizing. ---

const QUESTIONS: usize = 6;
/// One initial pair and one answer per question.
const DEMO_CAPACITY: usize = 1 + QUESTIONS;
/// A tabular state reward (`P = S`), one query per iteration, 10 entropy bins.
const PLAN: LoopSizing = LoopSizing::new(S, A, NNZ, S, DEMO_CAPACITY);

/// Everything the learner borrows, declared from the plan.
type Memory = active_irl_core::learner_storage!(PLAN);

// The sizing is the memory, byte for byte.
const _: () = assert!(core::mem::size_of::<Memory>() == PLAN.learner_bytes());

/// All zeros: in .bss, no flash image; `take()` hands out the one `&'static mut`.
static MEMORY: ConstStaticCell<Memory> = ConstStaticCell::new(LearnerStorage::new());

// --- The answers, from an interrupt. ---

/// The pending question: its state + 1 (0: none).
static QUESTION: AtomicU32 = AtomicU32::new(0);
/// The answer to it: the action + 1 (0: none yet).
static ANSWER: AtomicU32 = AtomicU32::new(0);

/// The expert's interrupt. SysTick stands in for a button's GPIO interrupt here: when a
/// question is pending it "reads the buttons", and this teacher always presses R (the goal
/// is at the right end).
#[exception]
fn SysTick() {
    if QUESTION.load(Ordering::Acquire) != 0 && ANSWER.load(Ordering::Relaxed) == 0 {
        let right = 1;
        ANSWER.store(right + 1, Ordering::Release);
    }
}

/// Shows the question and sleeps until the interrupt has answered it.
fn answer_of(state: u16) -> u8 {
    ANSWER.store(0, Ordering::Relaxed);
    QUESTION.store(state as u32 + 1, Ordering::Release);
    loop {
        let answer = ANSWER.load(Ordering::Acquire);
        if answer != 0 {
            QUESTION.store(0, Ordering::Relaxed);
            return (answer - 1) as u8;
        }
        cortex_m::asm::wfi();
    }
}

// --- The loop. ---

fn run() -> Result<bool, Error> {
    let transitions = Transitions::new_checked(S, A, &RUN_END, &NEXT, &PROB)?;
    let mdp = Mdp::new_checked(transitions, 0.9)?;
    let problem = TabularLikelihood::new_checked(mdp, Tabular::new(RewardKind::State, S, A), 5.0)?;
    let prior = BoxPrior::uniform(0.0, 1.0)?;
    let inference = Inference::local(20);

    let buffers = MEMORY.take().lend(&PLAN)?;
    // The demonstration so far: R in the leftmost cell (capacity checked by the plan).
    let _ = buffers.demonstration.push(Pair {
        state: 0,
        action: 1,
    });
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
    prior.jittered_start(&mut rng, buffers.posterior.theta);
    let mut learner = ActiveLearner::new_checked(problem, prior, Entropy, inference, buffers)?;

    for _ in 0..QUESTIONS {
        // The posterior step and the choice of the question (the long part: run it from
        // the main loop or a low-priority task, never from an interrupt).
        let mut asked = [0u16; PLAN.queries];
        asked.copy_from_slice(learner.ask(&mut rng)?);
        for &state in &asked {
            let action = answer_of(state);
            learner.tell(state, action)?;
            defmt::info!("asked state {=u16}: action {=u8}", state, action);
        }
    }
    // Once more with every answer told: the learner's final policy.
    learner.estimate(&mut rng)?;
    let policy = learner.learned_policy();
    defmt::info!("learned policy {=[u8]}", policy);
    Ok(policy.iter().all(|&a| a == 1))
}

#[entry]
fn main() -> ! {
    let mut core = cortex_m::Peripherals::take().expect("the core peripherals, once");
    // The "button" interrupt every 10 ms of the 25 MHz clock.
    core.SYST.set_clock_source(SystClkSource::Core);
    core.SYST.set_reload(250_000);
    core.SYST.clear_current();
    core.SYST.enable_interrupt();
    core.SYST.enable_counter();

    let exit = match run() {
        Ok(true) => debug::EXIT_SUCCESS,
        Ok(false) => {
            defmt::error!("the learned policy is not the teacher's");
            debug::EXIT_FAILURE
        }
        Err(e) => {
            defmt::error!("error: {}", e);
            debug::EXIT_FAILURE
        }
    };
    debug::exit(exit);
    loop {
        cortex_m::asm::wfi();
    }
}

/// The core does not panic; a panic here is the program's own (`expect` above). On a device,
/// log and reset (`cortex_m::peripheral::SCB::sys_reset`); under QEMU, exit with a failure.
/// `info` is left unread: reading any of it (the message, even the location) keeps every
/// panic site's formatting code, `core::fmt` with its float printing, about 4 KiB of flash.
/// A debugger finds the panic from the stack.
#[panic_handler]
fn panic(_info: &core::panic::PanicInfo<'_>) -> ! {
    defmt::error!("panic");
    debug::exit(debug::EXIT_FAILURE);
    loop {
        cortex_m::asm::wfi();
    }
}
