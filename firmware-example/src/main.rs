//! Active IRL (Algorithm 2: MAP + local sampler + entropy queries) on a Cortex-M4F
//! (`thumbv7em-none-eabihf`, QEMU's mps2-an386), a Cortex-M3 without an FPU
//! (`thumbv7m-none-eabi`, mps2-an385) or a Cortex-M0 with 16 KiB of RAM
//! (`thumbv6m-none-eabi`, the micro:bit's nRF51): the same source for all three.
//!
//! An 8x8 slippery grid world (4x4 on the Cortex-M0) with a goal reward is built by the core's `GridWorld`; a
//! simulated teacher who knows the goal answers the learner's queries through
//! `embedded-hal` pins (`active_irl_core::hal::PinExpert`). The learner is set up exactly as
//! `active-irl active --algorithm 2 --model tabular` on the host sets it up (the same start
//! `theta`, the same generator stream, the same settings), so the queried states and the
//! final policy error are the host's. Everything lives in one zero-initialised `static` and
//! on the stack: there is no allocator. The learner's part of the `static` is declared from
//! the core's `sizing::LoopSizing`, and checked against it at compile time.
//!
//! The sizes come from `build.rs` (`FIRMWARE_GRID`, `FIRMWARE_ALGORITHM`, `FIRMWARE_SAMPLES`,
//! ...; unset, the checked run's), so `scripts/firmware-sizes` measures other sizes with the
//! same program.
//!
//! Machine-readable lines (parsed by `scripts/firmware-check` and `scripts/firmware-sizes`):
//! `CALIBRATE ...`, `MATH ...` (instructions per `exp` and `ln` call), `PLAN ...` (the
//! sizing's bytes), `TARGET ...` (a cold solve), `EVALUATE ...` (a policy evaluation),
//! `CONFIG ...`, `ITER ...` (one per iteration, with
//! instruction counts per phase), `TOTAL ...`, `RESULT ...`, `POLICY ...`, `THETA ...`,
//! `STACK ...`, then `DONE`. Any error or panic exits with a non-zero semihosting status.

#![no_std]
#![no_main]

use core::hint::black_box;
use core::mem::size_of;
use core::sync::atomic::{AtomicU32, Ordering};

use active_irl_core::active::{ActiveLearner, Expert, Iteration, StepError};
use active_irl_core::hal::{PinExpert, PinExpertConfig};
use active_irl_core::mdp::{PADDED_WIDTH, PaddedStorage};
use active_irl_core::posterior::Inference;
use active_irl_core::query::{Entropy, top_states};
use active_irl_core::sampler::{LocalOptions, WalkOptions, WalkStep};
use active_irl_core::sizing::LoopSizing;
use active_irl_core::solve::PolicyRows;
use active_irl_core::worlds::{GridWorld, MAX_SUCCESSORS, World};
use active_irl_core::{
    BoxPrior, Error, Field, LearnerStorage, Mdp, Pair, Prior, Reward, RewardKind, SolveOptions,
    Tabular, TabularLikelihood, WorkspaceMut, math, solve,
};
#[cfg(feature = "gmrf")]
use active_irl_core::{GmrfPrior, Neighbours};
use cortex_m::peripheral::SYST;
use cortex_m::peripheral::syst::SystClkSource;
use cortex_m_rt::{ExceptionFrame, entry, exception};
use cortex_m_semihosting::debug;
use defmt_semihosting as _;
use rand_core::{Rng, SeedableRng, TryRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use static_cell::{ConstStaticCell, StaticCell};

mod teacher;
use teacher::{Button, Clock, RequestPin, Screen, Teacher};

// --- The experiment (printed in the CONFIG line; the host run is built from it). ---

// WIDTH, HEIGHT, ALGORITHM, SAMPLES, BURN_IN, THINNING, ITERATIONS (see build.rs).
include!(concat!(env!("OUT_DIR"), "/config.rs"));
const SLIP: f32 = 0.1;
const GAMMA: f32 = 0.95;
/// Two cells in from the right, three up from the bottom: (6, 5) on the 8x8 grid.
const GOAL: (usize, usize) = (WIDTH - 2, HEIGHT - 3);
const SEED: u64 = 7;
const QUERIES: usize = 2;
/// The local sampler's radius: [`LocalOptions::DEFAULT`]'s.
const RADIUS: f32 = LocalOptions::DEFAULT.radius;
/// PolicyWalk's grid step: the host's default, a twentieth of the box side.
const DELTA: f32 = (HI - LO) / 20.0;
const ETA: f32 = 5.0;
const BINS: usize = 10;
const LO: f32 = 0.0;
const HI: f32 = 1.0;
const S: usize = WIDTH * HEIGHT;
const A: usize = GridWorld::NUM_ACTIONS;
/// Tabular state reward: one parameter per state.
const P: usize = S;
const NNZ: usize = S * A * MAX_SUCCESSORS;
/// The states of the initial demonstration (the four corners); the teacher gives their
/// actions.
const DEMO_STATES: [u16; 4] = [0, (WIDTH - 1) as u16, (S - WIDTH) as u16, (S - 1) as u16];
const DEMO_CAPACITY: usize = DEMO_STATES.len() + ITERATIONS * QUERIES;
/// The GMRF prior's `lambda` (feature `gmrf`; the host's `--prior gmrf --strength`); 0 for
/// the box, as the CONFIG line reports it.
const GMRF_STRENGTH: f32 = if cfg!(feature = "gmrf") { 5.0 } else { 0.0 };
/// The directed neighbour entries of the grid: each of its undirected edges twice.
#[cfg(feature = "gmrf")]
const GRID_NEIGHBOURS: usize = 2 * ((WIDTH - 1) * HEIGHT + WIDTH * (HEIGHT - 1));

/// The learner's memory, sized by the core: everything below is declared from it.
const PLAN: LoopSizing = LoopSizing {
    bins: BINS,
    queries: QUERIES,
    ..LoopSizing::new(S, A, NNZ, P, DEMO_CAPACITY)
};

/// SysTick runs from the core clock (`CLOCK_HZ`: 25 MHz on the mps2 boards, 16 MHz on the
/// micro:bit); under `-icount shift=0` one instruction is one nanosecond, so one tick is
/// `10^9 / CLOCK_HZ` instructions (40 on the mps2 boards, 62.5 on the micro:bit; checked by
/// CALIBRATE). Counted in half instructions, so that both are whole.
const HALF_INSTRUCTIONS_PER_TICK: u64 = 2_000_000_000 / CLOCK_HZ;

/// The blocks of the policy rows lent to the workspaces: the MDP's, from the plan.
const ROW_BLOCKS: usize = PLAN.policy_row_blocks();
/// The rows lent to each workspace, sized to the MDP.
type Rows = PolicyRows<ROW_BLOCKS>;

// --- Memory: everything big, in one zero-initialised static (.bss). ---

/// Everything the learner borrows (`ActiveBuffers`), declared from [`PLAN`].
type LoopMemory = active_irl_core::learner_storage!(PLAN);

// The plan is the memory, byte for byte, on this target.
const _: () = assert!(size_of::<LoopMemory>() == PLAN.learner_bytes());
const _: () = assert!(size_of::<PaddedStorage<S, A>>() == PLAN.padded_transitions_bytes());
// The lent rows are the plan's (which lends none past the MDPs whose values the solvers copy).
const _: () =
    assert!(PLAN.policy_rows_bytes() == 0 || size_of::<Rows>() == PLAN.policy_rows_bytes());

/// The prior's memory: its box and (feature `gmrf`) the GMRF's neighbour graph, the
/// grid's 4-neighbours in CSR form, as `Neighbours::grid` writes them (the host builds the
/// same lists). The prior borrows it for the whole run.
struct PriorMemory {
    lo: [f32; P],
    hi: [f32; P],
    #[cfg(feature = "gmrf")]
    neighbour_ends: [u32; S],
    #[cfg(feature = "gmrf")]
    neighbours: [u16; GRID_NEIGHBOURS],
}

/// The firmware's own buffers: the teacher's target, and the scratch of the standalone
/// phase measurements.
struct Scratch {
    goal_reward: [f32; S],
    target_q: [f32; S * A],
    target_policy: [u8; S],
    values: [f32; S],
    entropy_again: [f32; S],
    /// The mean policy of the entropy phase, then the `Q` of the cold solve.
    mean_again: [f32; S * A],
    queries_again: [u16; QUERIES],
}

struct Memory {
    learner: LoopMemory,
    /// The rows of the policy each of the two workspaces last evaluated (lent to them), and before that of the
    /// teacher's policy (EVALUATE): outside the stack.
    rows: [Rows; 2],
    transitions: PaddedStorage<S, A>,
    prior: PriorMemory,
    scratch: Scratch,
    /// The learner itself (its references into the fields above): in the static, not in
    /// `main`'s frame under every call of the run. A `StaticCell` (uninitialised until set),
    /// so the static stays all zeros, in .bss (an `Option`'s `None` would not be).
    active: StaticCell<Learner>,
}

impl Memory {
    const fn new() -> Self {
        Memory {
            learner: LearnerStorage::new(),
            rows: [Rows::new(), Rows::new()],
            transitions: PaddedStorage::new(),
            prior: PriorMemory {
                lo: [0.0; P],
                hi: [0.0; P],
                #[cfg(feature = "gmrf")]
                neighbour_ends: [0; S],
                #[cfg(feature = "gmrf")]
                neighbours: [0; GRID_NEIGHBOURS],
            },
            active: StaticCell::new(),
            scratch: Scratch {
                goal_reward: [0.0; S],
                target_q: [0.0; S * A],
                target_policy: [0; S],
                values: [0.0; S],
                entropy_again: [0.0; S],
                mean_again: [0.0; S * A],
                queries_again: [0; QUERIES],
            },
        }
    }
}

/// All zeros, so it lands in .bss (no flash image). `ConstStaticCell::take` hands out the one
/// `&'static mut` without building the value on the stack first (as `cortex_m::singleton!`
/// would) and without `unsafe`.
static MEMORY: ConstStaticCell<Memory> = ConstStaticCell::new(Memory::new());

// --- Instruction counting with SysTick. ---

static WRAPS: AtomicU32 = AtomicU32::new(0);

#[exception]
fn SysTick() {
    // Only this handler writes: a load and a store (the Cortex-M0 has no atomic add).
    WRAPS.store(WRAPS.load(Ordering::Relaxed) + 1, Ordering::Relaxed);
}

fn start_clock(mut syst: SYST) {
    syst.set_clock_source(SystClkSource::Core);
    syst.set_reload(0x00FF_FFFF);
    syst.clear_current();
    syst.enable_interrupt();
    syst.enable_counter();
    // The counter starts at 0 and reloads on the first tick without an interrupt: wait for
    // that, so that `ticks` never goes back.
    while SYST::get_current() == 0 {}
}

/// SysTick ticks since `start_clock`.
fn ticks() -> u64 {
    loop {
        let before = WRAPS.load(Ordering::Relaxed);
        let current = SYST::get_current();
        if WRAPS.load(Ordering::Relaxed) == before {
            return ((before as u64) << 24) + (0x00FF_FFFF - current) as u64;
        }
    }
}

fn instructions(from: u64, to: u64) -> u64 {
    (to - from) * HALF_INSTRUCTIONS_PER_TICK / 2
}

/// Runs a loop of exactly `2 * n` instructions (`subs` + `bne`) and returns the ticks.
fn calibrate(n: u32) -> u64 {
    let t0 = ticks();
    // SAFETY: a register-only countdown loop.
    unsafe {
        core::arch::asm!(
            "2:",
            "subs {n}, {n}, #1",
            "bne 2b",
            n = inout(reg) n => _,
            options(nomem, nostack),
        );
    }
    ticks() - t0
}

// --- A generator that notes when it is first drawn from (the sampler's start). ---

struct NotingRng<R> {
    inner: R,
    first_draw: Option<u64>,
}

impl<R: Rng> TryRng for NotingRng<R> {
    type Error = core::convert::Infallible;
    fn try_next_u32(&mut self) -> Result<u32, Self::Error> {
        self.note();
        Ok(self.inner.next_u32())
    }
    fn try_next_u64(&mut self) -> Result<u64, Self::Error> {
        self.note();
        Ok(self.inner.next_u64())
    }
    fn try_fill_bytes(&mut self, dst: &mut [u8]) -> Result<(), Self::Error> {
        self.note();
        self.inner.fill_bytes(dst);
        Ok(())
    }
}

impl<R> NotingRng<R> {
    fn note(&mut self) {
        if self.first_draw.is_none() {
            self.first_draw = Some(ticks());
        }
    }
}

/// An expert that notes when it is first asked (the end of the query choice).
struct NotingExpert<E> {
    inner: E,
    first_call: Option<u64>,
}

impl<E: Expert> Expert for NotingExpert<E> {
    type Error = E::Error;
    fn answer(&mut self, state: u16) -> Result<u8, E::Error> {
        if self.first_call.is_none() {
            self.first_call = Some(ticks());
        }
        self.inner.answer(state)
    }
}

// --- Helpers of the run. ---

/// The host's `snap_to_grid` for one parameter: the grid point `lo + k delta` nearest to `t`
/// inside the box (the start of PolicyWalk).
fn snap_to_grid(t: f32, lo: f32, hi: f32, delta: f32) -> f32 {
    let max_k = libm::floorf((hi - lo) / delta).max(0.0);
    let k = libm::roundf((t.clamp(lo, hi) - lo) / delta).clamp(0.0, max_k);
    let v = lo + k * delta;
    // Rounding of `lo + k delta` may overshoot `hi` by an ulp.
    if v > hi {
        (lo + (k - 1.0).max(0.0) * delta).min(hi)
    } else {
        v
    }
}

/// Instructions per call of the core's `exp` and `ln` (the backends that `fast-math`
/// switches), over 1,000 arguments spread like the likelihood's: `exp` on `[-20, 0]`, `ln`
/// on `(0, 1]`.
#[inline(never)]
fn math_costs() {
    const CALLS: u32 = 1_000;
    let time = |f: fn(f32) -> f32, arg: fn(u32) -> f32| {
        // The loop alone, then the loop with the call.
        let t0 = ticks();
        let mut acc = 0.0f32;
        for i in 0..CALLS {
            acc += black_box(arg(black_box(i)));
        }
        let t1 = ticks();
        for i in 0..CALLS {
            acc += f(black_box(arg(black_box(i))));
        }
        let t2 = ticks();
        black_box(acc);
        let with = instructions(t1, t2);
        let without = instructions(t0, t1);
        with.saturating_sub(without) / CALLS as u64
    };
    let exp = time(math::exp, |i| -20.0 * i as f32 / CALLS as f32);
    let ln = time(math::ln, |i| (i + 1) as f32 / CALLS as f32);
    defmt::info!(
        "MATH exp_instructions={=u64} ln_instructions={=u64}",
        exp,
        ln
    );
}

// --- The run. ---

fn fail(what: &str, e: Error) -> ! {
    defmt::error!("ERROR {}: {}", what, e);
    debug::exit(debug::EXIT_FAILURE);
    loop {
        cortex_m::asm::bkpt();
    }
}

trait OrFail<T> {
    fn or_fail(self, what: &str) -> T;
}

impl<T> OrFail<T> for Result<T, Error> {
    fn or_fail(self, what: &str) -> T {
        match self {
            Ok(v) => v,
            Err(e) => fail(what, e),
        }
    }
}

/// The prior of the run: the paper's uniform box, or (feature `gmrf`) the GMRF on the
/// grid's 4-neighbours inside the same box.
#[cfg(not(feature = "gmrf"))]
type LoopPrior = BoxPrior<'static>;
#[cfg(feature = "gmrf")]
type LoopPrior = GmrfPrior<'static>;

/// The learner of the run, over the `static` memory.
type Learner = ActiveLearner<
    'static,
    TabularLikelihood<'static, Tabular>,
    LoopPrior,
    Entropy,
    WorkspaceMut<'static>,
>;

/// The teacher's pins as the learner's expert, noting when it is first asked.
type LoopExpert<'t> = NotingExpert<PinExpert<RequestPin<'t>, Button<'t>, Clock<'t>, Screen<'t>, A>>;

#[entry]
fn main() -> ! {
    let peripherals = cortex_m::Peripherals::take().expect("peripherals");
    start_clock(peripherals.SYST);
    calibration();
    math_costs();
    defmt::info!(
        "PLAN learner_bytes={=usize} transitions_bytes={=usize} total_bytes={=usize} memory_bytes={=usize} rows_bytes={=usize}",
        PLAN.learner_bytes(),
        PLAN.padded_transitions_bytes(),
        PLAN.learner_bytes() + PLAN.padded_transitions_bytes(),
        size_of::<Memory>(),
        PLAN.policy_rows_bytes(),
    );

    let memory = MEMORY.take();
    let (l, rows, active, storage, prior, m) = (
        &mut memory.learner,
        &mut memory.rows,
        &memory.active,
        &mut memory.transitions,
        &mut memory.prior,
        &mut memory.scratch,
    );
    let grid = GridWorld::new_checked(WIDTH, HEIGHT, SLIP).or_fail("grid");
    let transitions = grid.build_into_padded(storage).or_fail("grid build");
    let mdp = Mdp::new_checked(transitions, GAMMA).or_fail("mdp");
    let goal = grid.state(GOAL.0, GOAL.1).unwrap_or(0);
    grid.goal_reward(goal, &mut m.goal_reward).or_fail("goal");
    teacher_policy(&mdp, m, &mut rows[0]);
    let teacher = Teacher::new(&m.target_policy);

    let mut rng = NotingRng {
        inner: Xoshiro256PlusPlus::seed_from_u64(SEED),
        first_draw: None,
    };
    let learner = set_up_learner(
        l,
        rows,
        active,
        mdp,
        prior,
        &m.target_policy,
        &mut rng.inner,
    );
    let mut expert = pin_expert(&teacher);
    let mut run = run_loop(learner, &mut expert, &mut rng, m);
    final_estimate(learner, &mut rng, m, &mut run);
    report(learner, &run, &teacher);

    report_stack();
    defmt::info!("DONE");
    debug::exit(debug::EXIT_SUCCESS);
    loop {
        cortex_m::asm::bkpt();
    }
}

/// Counts the instructions of a countdown loop (the CALIBRATE line).
#[inline(never)]
fn calibration() {
    let calibration_loops = 100_000;
    let calibration_ticks = calibrate(calibration_loops);
    defmt::info!(
        "CALIBRATE instructions={=u32} ticks={=u64} clock_hz={=u64}",
        2 * calibration_loops,
        calibration_ticks,
        CLOCK_HZ
    );
}

/// The teacher's policy: greedy in the true reward (as the host's --target), into
/// `m.target_q` and `m.target_policy`; and that policy evaluated from zero values (the
/// TARGET and EVALUATE lines).
#[inline(never)]
fn teacher_policy(mdp: &Mdp<'_>, m: &mut Scratch, rows: &mut Rows) {
    let t0 = ticks();
    let reward = Reward::state(mdp, &m.goal_reward).or_fail("reward");
    let report = solve::value_iteration(
        mdp,
        reward,
        &mut m.values,
        &mut m.target_q,
        SolveOptions::DEFAULT,
    )
    .or_fail("target solve");
    let target_solve = instructions(t0, ticks());
    solve::greedy_policy(&m.target_q, A, &mut m.target_policy).or_fail("target policy");
    defmt::info!(
        "TARGET solve_instructions={=u64} sweeps={=u32} nonzeros={=usize}",
        target_solve,
        report.iterations,
        mdp.transitions().num_nonzeros()
    );
    // The teacher's policy evaluated from zero values: the Gauss-Seidel evaluation sweep
    // that the local sampler's warm solves (and PolicyWalk) spend most of their time in,
    // measured on its own (`m.values` is zeroed again before its next use).
    m.values.fill(0.0);
    let t0 = ticks();
    // `solve::evaluate_policy` over rows outside the stack.
    let evaluation = solve::PolicyEvaluator::new(mdp, reward, rows)
        .evaluate(&m.target_policy, &mut m.values, SolveOptions::DEFAULT)
        .or_fail("target evaluation");
    let target_evaluation = instructions(t0, ticks());
    defmt::info!(
        "EVALUATE instructions={=u64} sweeps={=u32} slots={=usize}",
        target_evaluation,
        evaluation.iterations,
        S * PADDED_WIDTH
    );
}

/// The learner as the host's `active --algorithm 2 --model tabular` sets it up: the lent
/// memory, the initial demonstration (the teacher's actions in [`DEMO_STATES`]; the CONFIG
/// line), the prior, the jittered start (snapped to PolicyWalk's grid for Algorithm 1)
/// drawn first from `rng`, and the inference settings.
// Not inlined: the learner is built in this frame and moved into `active`, so that no
// frame holds it during the run.
#[inline(never)]
fn set_up_learner(
    l: &'static mut LoopMemory,
    rows: &'static mut [Rows; 2],
    active: &'static StaticCell<Learner>,
    mdp: Mdp<'static>,
    p: &'static mut PriorMemory,
    target_policy: &[u8; S],
    rng: &mut Xoshiro256PlusPlus,
) -> &'static mut Learner {
    let mut buffers = l.lend(&PLAN).or_fail("memory");
    let [solution_rows, proposal_rows] = rows;
    buffers.posterior = buffers
        .posterior
        .with_policy_rows(solution_rows, proposal_rows);
    for &state in &DEMO_STATES {
        let action = target_policy[state as usize];
        if buffers.demonstration.push(Pair { state, action }).is_err() {
            fail(
                "demo",
                Error::Capacity {
                    field: Field::Samples,
                    capacity: DEMO_CAPACITY,
                },
            );
        }
    }
    report_config(&DEMO_STATES.map(|s| target_policy[s as usize]));
    p.lo.fill(LO);
    p.hi.fill(HI);
    let prior = loop_prior(p);
    prior.jittered_start(rng, buffers.posterior.theta);
    let inference = if ALGORITHM == 1 {
        for t in buffers.posterior.theta.iter_mut() {
            *t = snap_to_grid(*t, LO, HI, DELTA);
        }
        let walk = WalkOptions {
            step: WalkStep::Uniform(DELTA),
            burn_in: BURN_IN,
            thinning: THINNING,
        };
        Inference::PolicyWalk {
            walk,
            samples: SAMPLES,
        }
    } else {
        Inference::local(SAMPLES)
    };
    let model = Tabular::new(RewardKind::State, S, A);
    let problem = TabularLikelihood::new_checked(mdp, model, ETA).or_fail("problem");
    let learner = ActiveLearner::new_checked(problem, prior, Entropy, inference, buffers);
    active.init(learner.or_fail("learner"))
}

/// The CONFIG line: the experiment, from which the host run is built.
#[inline(never)]
fn report_config(demo_actions: &[u8]) {
    defmt::info!(
        "CONFIG width={=usize} height={=usize} slip={=f32} gamma={=f32} goal_x={=usize} goal_y={=usize} seed={=u64} algorithm={=u32} iterations={=usize} queries_per_iter={=usize} samples={=u32} radius={=f32} delta={=f32} burn_in={=u32} thinning={=u32} eta={=f32} bins={=usize} lo={=f32} hi={=f32} demo_states={=[?]} demo_actions={=[u8]} fast_math={=bool} gmrf_strength={=f32}",
        WIDTH,
        HEIGHT,
        SLIP,
        GAMMA,
        GOAL.0,
        GOAL.1,
        SEED,
        ALGORITHM,
        ITERATIONS,
        QUERIES,
        SAMPLES,
        RADIUS,
        DELTA,
        BURN_IN,
        THINNING,
        ETA,
        BINS,
        LO,
        HI,
        &DEMO_STATES[..],
        demo_actions,
        cfg!(feature = "fast-math"),
        GMRF_STRENGTH,
    );
}

/// The paper's uniform box `p.lo..p.hi`.
#[cfg(not(feature = "gmrf"))]
fn loop_prior(p: &'static mut PriorMemory) -> LoopPrior {
    BoxPrior::per_parameter(&p.lo, &p.hi).or_fail("bounds")
}

/// The GMRF on the grid's 4-neighbours inside the box `p.lo..p.hi`:
/// `ln p(r) = -lambda sum over neighbours (r_i - r_j)^2`.
#[cfg(feature = "gmrf")]
fn loop_prior(p: &'static mut PriorMemory) -> LoopPrior {
    let bounds = BoxPrior::per_parameter(&p.lo, &p.hi).or_fail("bounds");
    let written = Neighbours::grid(WIDTH, HEIGHT, &mut p.neighbour_ends, &mut p.neighbours)
        .or_fail("grid neighbours");
    let graph =
        Neighbours::new_checked(&p.neighbour_ends, &p.neighbours[..written]).or_fail("neighbours");
    GmrfPrior::new_checked(bounds, GMRF_STRENGTH, graph).or_fail("gmrf")
}

/// The teacher behind the pins: a request line, one bouncing button per action, a
/// debounce of 5 polls 1 ms apart.
fn pin_expert(teacher: &Teacher) -> LoopExpert<'_> {
    let config = PinExpertConfig {
        poll_interval_us: 1_000,
        debounce_polls: 5,
        timeout_polls: 30_000,
        active_high: true,
    };
    let buttons: [Button<'_>; A] = core::array::from_fn(|a| Button {
        teacher,
        action: a as u8,
    });
    let pins = PinExpert::new(
        RequestPin(teacher),
        buttons,
        Clock(teacher),
        Screen(teacher),
        config,
    );
    NotingExpert {
        inner: pins,
        first_call: None,
    }
}

/// What the loop gives the report: every query and answer, the last policy error, the
/// instructions per phase summed over the iterations, and the whole loop's.
struct LoopRun {
    queries: [u16; ITERATIONS * QUERIES],
    answers: [u8; ITERATIONS * QUERIES],
    policy_error: f32,
    /// map, sampler, entropy, expert, solve_cold, total.
    totals: [u64; 6],
    instructions: u64,
    /// The solves of the final estimate (after the loop).
    final_solves: u64,
}

/// The instructions of one iteration's phases.
struct Phases {
    map: u64,
    sampler: u64,
    entropy: u64,
    expert: u64,
    solve_cold: u64,
    total: u64,
}

/// The [`ITERATIONS`] steps of the learner, each timed by phase (an ITER line each).
fn run_loop(
    learner: &mut Learner,
    expert: &mut LoopExpert<'_>,
    rng: &mut NotingRng<Xoshiro256PlusPlus>,
    m: &mut Scratch,
) -> LoopRun {
    let mut run = LoopRun {
        queries: [0; ITERATIONS * QUERIES],
        answers: [0; ITERATIONS * QUERIES],
        policy_error: 0.0,
        totals: [0; 6],
        instructions: 0,
        final_solves: 0,
    };
    let loop_start = ticks();
    for i in 0..ITERATIONS {
        rng.first_draw = None;
        expert.first_call = None;
        let before = learner.demonstration().len();
        let mut solves = 0u32;
        let mut iteration_queries = [0u16; QUERIES];
        let t_start = ticks();
        let stepped = learner.step(expert, rng, &mut |it: &Iteration<'_>| {
            solves = it.solves;
            iteration_queries.copy_from_slice(it.queries);
        });
        let t_end = ticks();
        match stepped {
            Ok(()) => {}
            Err(StepError::Learner(e)) => fail("step", e),
            Err(StepError::Expert(e)) => {
                defmt::error!("ERROR expert: {}", e);
                debug::exit(debug::EXIT_FAILURE);
                loop {
                    cortex_m::asm::bkpt();
                }
            }
        }
        let sampler_start = rng.first_draw.unwrap_or(t_end);
        let asked = expert.first_call.unwrap_or(t_end);
        let (entropy, solve_cold) = measure_phases(learner, m);
        run.policy_error =
            solve::policy_error(&m.target_q, A, learner.learned_policy()).or_fail("error");
        let sampler_and_choice = instructions(sampler_start, asked);
        let phases = Phases {
            map: instructions(t_start, sampler_start),
            sampler: sampler_and_choice.saturating_sub(entropy),
            entropy,
            expert: instructions(asked, t_end),
            solve_cold,
            total: instructions(t_start, t_end),
        };
        let answers = &learner.demonstration()[before..];
        for (k, (q, pair)) in iteration_queries.iter().zip(answers).enumerate() {
            run.queries[i * QUERIES + k] = *q;
            run.answers[i * QUERIES + k] = pair.action;
        }
        report_iteration(i, &iteration_queries, &mut run, solves, &phases, expert);
    }
    run.instructions = instructions(loop_start, ticks());
    run
}

/// One more posterior step over the whole demonstration, every answer told (the last
/// iteration's policy is that of its `ask`, made before its answers), as the host's `active`
/// ends: the final policy, its error and the solves it took.
fn final_estimate(
    learner: &mut Learner,
    rng: &mut NotingRng<Xoshiro256PlusPlus>,
    m: &Scratch,
    run: &mut LoopRun,
) {
    let last = learner.estimate(rng).or_fail("final estimate");
    run.final_solves = u64::from(last.cost.solves);
    run.policy_error =
        solve::policy_error(&m.target_q, A, learner.learned_policy()).or_fail("error");
}

/// The entropy phase again on the learner's summary (mean `Hbar`, mean policy, top states),
/// and one cold solve of the MAP reward: their instructions.
#[inline(never)]
fn measure_phases(learner: &Learner, m: &mut Scratch) -> (u64, u64) {
    let t_entropy = ticks();
    let summary = learner.summary();
    summary
        .mean_entropy(&mut m.entropy_again)
        .or_fail("entropy");
    summary
        .mean_policy(&mut m.mean_again)
        .or_fail("mean policy");
    top_states(&m.entropy_again, &mut m.queries_again);
    let entropy = instructions(t_entropy, ticks());
    // One cold solve of the MAP reward (its `Q` over the mean policy, read no more).
    let t_solve = ticks();
    let map_mdp = learner.likelihood().mdp();
    let map_reward = Reward::state(map_mdp, learner.theta()).or_fail("map reward");
    m.values.fill(0.0);
    solve::value_iteration(
        map_mdp,
        map_reward,
        &mut m.values,
        &mut m.mean_again,
        SolveOptions::DEFAULT,
    )
    .or_fail("cold solve");
    (entropy, instructions(t_solve, ticks()))
}

/// Adds iteration `i`'s phases to the totals and prints its ITER line.
#[inline(never)]
fn report_iteration(
    i: usize,
    queries: &[u16; QUERIES],
    run: &mut LoopRun,
    solves: u32,
    phases: &Phases,
    expert: &LoopExpert<'_>,
) {
    let p = phases;
    for (sum, x) in
        run.totals
            .iter_mut()
            .zip([p.map, p.sampler, p.entropy, p.expert, p.solve_cold, p.total])
    {
        *sum += x;
    }
    let status = expert.inner.last_status();
    defmt::info!(
        "ITER iteration={=usize} queries={=[?]} answers={=[u8]} policy_error={=f32} policy_error_bits={=u32:#x} solves={=u32} map={=u64} sampler={=u64} entropy={=u64} expert={=u64} solve_cold={=u64} total={=u64} press_polls={=u32} bounces={=u32}",
        i + 1,
        &queries[..],
        &run.answers[i * QUERIES..(i + 1) * QUERIES],
        run.policy_error,
        run.policy_error.to_bits(),
        solves,
        p.map,
        p.sampler,
        p.entropy,
        p.expert,
        p.solve_cold,
        p.total,
        status.press_polls,
        status.bounces,
    );
}

/// The TOTAL, RESULT, POLICY and THETA lines.
#[inline(never)]
fn report(learner: &Learner, run: &LoopRun, teacher: &Teacher) {
    let t = &run.totals;
    defmt::info!(
        "TOTAL map={=u64} sampler={=u64} entropy={=u64} expert={=u64} solve_cold={=u64} steps={=u64} loop={=u64}",
        t[0],
        t[1],
        t[2],
        t[3],
        t[4],
        t[5],
        run.instructions
    );
    defmt::info!(
        "RESULT queries={=[?]} answers={=[u8]} policy_error={=f32} policy_error_bits={=u32:#x} demo_size={=usize} solves={=u64} teacher_answers={=u32}",
        &run.queries[..],
        &run.answers[..],
        run.policy_error,
        run.policy_error.to_bits(),
        learner.demonstration().len(),
        learner.total_solves() + run.final_solves,
        teacher.answered(),
    );
    defmt::info!("POLICY policy={=[u8]}", learner.learned_policy());
    let mut theta_bits = [0u32; P];
    for (bits, t) in theta_bits.iter_mut().zip(learner.theta().iter()) {
        *bits = t.to_bits();
    }
    defmt::info!("THETA bits={=[?]}", &theta_bits[..]);
}

/// The stack's high-water mark: cortex-m-rt (feature `paint-stack`) painted everything
/// between `_stack_end` (the end of .bss/.uninit) and `_stack_start` with 0xcccccccc; the
/// lowest word that is no longer paint is as deep as the stack went.
#[inline(never)]
fn report_stack() {
    unsafe extern "C" {
        static _stack_start: u32;
        static _stack_end: u32;
    }
    let top = core::ptr::addr_of!(_stack_start) as usize;
    let bottom = core::ptr::addr_of!(_stack_end) as usize;
    let mut at = bottom;
    while at < top {
        // SAFETY: word-aligned addresses inside the RAM region reserved for the stack.
        let word = unsafe { core::ptr::read_volatile(at as *const u32) };
        if word != 0xcccc_cccc {
            break;
        }
        at += 4;
    }
    const RAM_ORIGIN: usize = 0x2000_0000;
    defmt::info!(
        "STACK used={=usize} available={=usize} static_ram={=usize} ram_total={=usize}",
        top - at,
        top - bottom,
        bottom - RAM_ORIGIN,
        top - RAM_ORIGIN
    );
}

#[exception]
unsafe fn HardFault(_frame: &ExceptionFrame) -> ! {
    defmt::error!("HARDFAULT");
    debug::exit(debug::EXIT_FAILURE);
    loop {
        cortex_m::asm::bkpt();
    }
}

/// `info` is left unread: reading any of it (the message, even the location) keeps every
/// panic site's formatting code, `core::fmt` with its float printing, about 30 KiB of flash
/// (docs/EMBEDDED.md).
#[panic_handler]
fn panic(_info: &core::panic::PanicInfo<'_>) -> ! {
    defmt::error!("PANIC");
    debug::exit(debug::EXIT_FAILURE);
    loop {
        cortex_m::asm::bkpt();
    }
}

#[defmt::panic_handler]
fn defmt_panic() -> ! {
    debug::exit(debug::EXIT_FAILURE);
    loop {
        cortex_m::asm::bkpt();
    }
}
