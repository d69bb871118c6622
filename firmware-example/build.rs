//! Writes link/memory.x into OUT_DIR as the memory.x that cortex-m-rt's link.x includes (with
//! the RAM length below), and the experiment's sizes (`config.rs`)
//! from the environment, so that `scripts/firmware-sizes` can build other sizes of the same
//! program. Unset, every variable takes the default of the checked run (`scripts/firmware-check`):
//!
//! | variable | meaning | default |
//! |---|---|---|
//! | `FIRMWARE_GRID` | the grid's side (states = side^2) | 8 (4 on the Cortex-M0) |
//! | `FIRMWARE_ALGORITHM` | 1 (PolicyWalk) or 2 (MAP + local sampler) | 2 |
//! | `FIRMWARE_SAMPLES` | posterior samples `N` per iteration | 20 |
//! | `FIRMWARE_BURN_IN` | PolicyWalk's burn-in steps (Algorithm 1) | 500 |
//! | `FIRMWARE_THINNING` | PolicyWalk's steps between samples (Algorithm 1) | 5 |
//! | `FIRMWARE_ITERATIONS` | iterations of the loop | 6 |
//! | `FIRMWARE_RAM_KIB` | the RAM that memory.x gives the linker | 64 (16 on the Cortex-M0) |
//!
//! The target picks the board's clock for the firmware's instruction counts (`CLOCK_HZ`):
//! 16 MHz on `thumbv6m-none-eabi` (QEMU's micro:bit, an nRF51 with 16 KiB of RAM), 25 MHz
//! on the others (the mps2 boards).

use std::env;
use std::fs;
use std::path::PathBuf;

fn var(name: &str, default: u32, range: std::ops::RangeInclusive<u32>) -> u32 {
    println!("cargo:rerun-if-env-changed={name}");
    let value = match env::var(name) {
        Ok(text) => text
            .parse()
            .unwrap_or_else(|_| panic!("{name}={text}: not a whole number")),
        Err(_) => default,
    };
    assert!(
        range.contains(&value),
        "{name}={value}: give {} to {}",
        range.start(),
        range.end()
    );
    value
}

fn main() {
    let out = PathBuf::from(env::var_os("OUT_DIR").expect("OUT_DIR"));
    // The Cortex-M0 board is the micro:bit: 16 KiB of RAM, a 16 MHz clock.
    let m0 = env::var("TARGET").is_ok_and(|t| t.starts_with("thumbv6m"));
    let grid = var("FIRMWARE_GRID", if m0 { 4 } else { 8 }, 2..=64);
    let algorithm = var("FIRMWARE_ALGORITHM", 2, 1..=2);
    let samples = var("FIRMWARE_SAMPLES", 20, 1..=100_000);
    let burn_in = var("FIRMWARE_BURN_IN", 500, 0..=1_000_000);
    let thinning = var("FIRMWARE_THINNING", 5, 1..=1_000);
    let iterations = var("FIRMWARE_ITERATIONS", 6, 1..=50);
    // mps2-an385 and mps2-an386 have 4 MiB of SRAM at 0x20000000.
    let ram_kib = var("FIRMWARE_RAM_KIB", if m0 { 16 } else { 64 }, 16..=4096);
    let clock_hz: u64 = if m0 { 16_000_000 } else { 25_000_000 };

    let config = format!(
        "// Written by build.rs from the FIRMWARE_* environment variables.\n\
         const WIDTH: usize = {grid};\n\
         const HEIGHT: usize = {grid};\n\
         const ALGORITHM: u32 = {algorithm};\n\
         const SAMPLES: u32 = {samples};\n\
         const BURN_IN: u32 = {burn_in};\n\
         const THINNING: u32 = {thinning};\n\
         const ITERATIONS: usize = {iterations};\n\
         const CLOCK_HZ: u64 = {clock_hz};\n"
    );
    fs::write(out.join("config.rs"), config).expect("write config.rs");

    let memory = fs::read_to_string("link/memory.x").expect("read link/memory.x");
    let ram_line = "RAM   : ORIGIN = 0x20000000, LENGTH = 64K";
    assert!(
        memory.contains(ram_line),
        "memory.x: no `{ram_line}` to set"
    );
    let memory = memory.replace(ram_line, &ram_line.replace("64K", &format!("{ram_kib}K")));
    fs::write(out.join("memory.x"), memory).expect("write memory.x");
    println!("cargo:rustc-link-search={}", out.display());
    println!("cargo:rerun-if-changed=link/memory.x");
    println!("cargo:rerun-if-changed=build.rs");
}
