//! The panic-freedom proof of `active-irl-core`: a `thumbv7em-none-eabihf` binary that calls
//! the core's public API end to end on inputs the optimiser cannot see (every slice, count
//! and number goes through `core::hint::black_box`), built in release with LTO, whose panic
//! handler calls a function that does not exist. The optimiser removes every panic call
//! that it can prove unreachable; if any survives, the handler is referenced and the link
//! fails with an undefined symbol. So a successful build proves that no input reaches a
//! panic in the API linked here (on this target, at this optimisation level).
//!
//! Each group of the API is one `#[inline(never)]` function, so that the report build
//! (`--features report`, a handler that exists) can attribute the surviving panic call sites
//! to a group (`scripts/panic-check --report`). The group behind the `unproven` feature is
//! the API that still has a panic path the optimiser cannot remove (the `Display` of the
//! errors, through `core::fmt`; `AsyncPinExpert`'s nested futures, see `asynch`): the proof
//! build leaves it out, and docs/DEVELOPING.md lists it.
//!
//! What a successful link proves is about the core's own implementations: the algorithms
//! are generic, and they are linked here with the core's likelihood (`TabularLikelihood` over each
//! reward model), prior (`BoxPrior`), criteria and experts. A caller's own `Likelihood`,
//! `Prior` or `Criterion` is code this binary cannot see.
//!
//! The binary is never run: `main` only has to reach every group.

#![no_std]
#![no_main]

mod asynch;
mod groups;
mod learning;

use core::hint::black_box;

#[cortex_m_rt::entry]
fn main() -> ! {
    groups::run_all();
    loop {
        black_box(());
    }
}

#[cfg(not(feature = "report"))]
#[panic_handler]
fn panic(_info: &core::panic::PanicInfo<'_>) -> ! {
    unsafe extern "C" {
        // Deliberately never defined: referencing it makes the link fail.
        fn this_function_does_not_exist_if_no_panic_path_survives() -> !;
    }
    // SAFETY: never executed; the proof is that this call is removed as unreachable (and
    // if it is not, the binary does not link, so it never runs either).
    unsafe { this_function_does_not_exist_if_no_panic_path_survives() }
}

#[cfg(feature = "report")]
#[panic_handler]
fn panic(_info: &core::panic::PanicInfo<'_>) -> ! {
    loop {
        black_box(());
    }
}
