//! Accuracy and speed of the core's `exp` and `ln` against `f64` references, side by side with
//! `libm`, `micromath` and `std` (the platform's libm), over the ranges the core uses.
//!
//! ```text
//! cargo run --release -p active-irl --example math_accuracy
//! cargo run --release -p active-irl --example math_accuracy --features active-irl-core/fast-math
//! ```
//!
//! Errors are of the `f32` result against `f64::exp` / `f64::ln` of the same `f32` input:
//! absolute, relative (points with a zero reference skipped) and in units of the last place of
//! the reference in `f32`. Speed is the median over repeated passes of the mean time per call
//! over all points of the range, each input and result passed through `black_box` (so calls
//! are independent and may overlap in the pipeline: a throughput, not a latency).

use std::hint::black_box;
use std::time::Instant;

use active_irl_core::math;

const POINTS: usize = 1_000_000;
const PASSES: usize = 11;

/// `n` points from `lo` to `hi` inclusive, evenly spaced.
fn linear(lo: f64, hi: f64, n: usize) -> Vec<f32> {
    (0..n)
        .map(|i| (lo + (hi - lo) * i as f64 / (n - 1) as f64) as f32)
        .collect()
}

/// `n` points from `lo` to `hi` inclusive, evenly spaced in the logarithm.
fn logarithmic(lo: f64, hi: f64, n: usize) -> Vec<f32> {
    let (a, b) = (lo.ln(), hi.ln());
    (0..n)
        .map(|i| (a + (b - a) * i as f64 / (n - 1) as f64).exp() as f32)
        .collect()
}

/// The spacing of `f32` numbers at magnitude `|v|` (subnormal spacing below the normal range).
fn ulp_f32(v: f64) -> f64 {
    let exponent = ((v.abs().to_bits() >> 52) & 0x7ff) as i32 - 1023;
    2f64.powi(exponent.max(-126) - 23)
}

#[derive(Default)]
struct Errors {
    abs: f64,
    abs_at: f32,
    rel: f64,
    rel_at: f32,
    ulps: f64,
    ulps_at: f32,
}

fn errors(inputs: &[f32], f: impl Fn(f32) -> f32, reference: impl Fn(f64) -> f64) -> Errors {
    let mut e = Errors::default();
    for &x in inputs {
        let want = reference(x as f64);
        let got = f(x) as f64;
        let abs = if got == want { 0.0 } else { (got - want).abs() };
        if abs.is_nan() || abs > e.abs {
            e.abs = abs;
            e.abs_at = x;
        }
        if want != 0.0 {
            let rel = abs / want.abs();
            if rel.is_nan() || rel > e.rel {
                e.rel = rel;
                e.rel_at = x;
            }
            let ulps = abs / ulp_f32(want);
            if ulps.is_nan() || ulps > e.ulps {
                e.ulps = ulps;
                e.ulps_at = x;
            }
        }
    }
    e
}

/// Median over `PASSES` passes of the mean ns per call of `f` over `inputs`.
fn ns_per_call(inputs: &[f32], f: impl Fn(f32) -> f32) -> f64 {
    // One untimed pass to warm caches and branch predictors.
    for &x in inputs {
        black_box(f(black_box(x)));
    }
    let mut samples: Vec<f64> = (0..PASSES)
        .map(|_| {
            let t = Instant::now();
            for &x in inputs {
                black_box(f(black_box(x)));
            }
            t.elapsed().as_nanos() as f64 / inputs.len() as f64
        })
        .collect();
    samples.sort_by(f64::total_cmp);
    samples[PASSES / 2]
}

type Function = (&'static str, fn(f32) -> f32);

fn micromath_exp(x: f32) -> f32 {
    micromath::F32Ext::exp(x)
}

fn micromath_ln(x: f32) -> f32 {
    micromath::F32Ext::ln(x)
}

fn identity(x: f32) -> f32 {
    x
}

const EXP_FUNCTIONS: [Function; 5] = [
    ("core math::exp", math::exp),
    ("libm::expf", libm::expf),
    ("micromath exp", micromath_exp),
    ("std f32::exp", f32::exp),
    ("(loop only)", identity),
];

const LN_FUNCTIONS: [Function; 5] = [
    ("core math::ln", math::ln),
    ("libm::logf", libm::logf),
    ("micromath ln", micromath_ln),
    ("std f32::ln", f32::ln),
    ("(loop only)", identity),
];

fn table(title: &str, inputs: &[f32], functions: &[Function], reference: fn(f64) -> f64) {
    println!("{title} ({} points)", inputs.len());
    println!(
        "  {:<16} {:>10} {:>13} {:>10} {:>13} {:>10} {:>13} {:>8}",
        "function", "max abs", "at x", "max rel", "at x", "max ulps", "at x", "ns/call"
    );
    for &(name, f) in functions {
        let ns = ns_per_call(inputs, f);
        if name.starts_with('(') {
            println!("  {name:<16} {:>82.2}", ns);
            continue;
        }
        let e = errors(inputs, f, reference);
        println!(
            "  {:<16} {:>10.3e} {:>13.6e} {:>10.3e} {:>13.6e} {:>10.1} {:>13.6e} {:>8.2}",
            name, e.abs, e.abs_at, e.rel, e.rel_at, e.ulps, e.ulps_at, ns
        );
    }
    println!();
}

/// How many of `inputs` give bit-identical results under `a` and `b`.
fn identical(inputs: &[f32], a: fn(f32) -> f32, b: fn(f32) -> f32) -> usize {
    inputs
        .iter()
        .filter(|&&x| a(x).to_bits() == b(x).to_bits())
        .count()
}

fn main() {
    let exp_ranges = [
        ("exp on [-87, 0], linear", linear(-87.0, 0.0, POINTS)),
        ("exp on [-20, 20], linear", linear(-20.0, 20.0, POINTS)),
    ];
    let ln_ranges = [
        (
            "ln on [1e-30, 1], log-spaced",
            logarithmic(1e-30, 1.0, POINTS),
        ),
        ("ln on [1, 1e6], log-spaced", logarithmic(1.0, 1e6, POINTS)),
    ];

    // The core does not export which backend it was built with; tell it by the results.
    let all_exp: Vec<f32> = exp_ranges
        .iter()
        .flat_map(|(_, v)| v.iter().copied())
        .collect();
    let all_ln: Vec<f32> = ln_ranges
        .iter()
        .flat_map(|(_, v)| v.iter().copied())
        .collect();
    let n = all_exp.len();
    let (as_libm, as_micromath) = (
        identical(&all_exp, math::exp, libm::expf),
        identical(&all_exp, math::exp, micromath_exp),
    );
    let backend = if as_libm == n {
        "libm (default)"
    } else if as_micromath == n {
        "micromath (feature fast-math)"
    } else {
        "unknown"
    };
    println!("core math::exp backend: {backend}");
    println!(
        "  bit-identical to libm::expf on {as_libm}/{n} points, to micromath on {as_micromath}/{n}"
    );
    let (ln_libm, ln_micromath) = (
        identical(&all_ln, math::ln, libm::logf),
        identical(&all_ln, math::ln, micromath_ln),
    );
    println!(
        "core math::ln: bit-identical to libm::logf on {ln_libm}/{m}, to micromath on \
         {ln_micromath}/{m}",
        m = all_ln.len()
    );
    println!(
        "errors against f64 of the same f32 input; ns/call: median of {PASSES} passes, \
         independent calls through black_box"
    );
    println!();

    // Untimed warm-up (clock ramp-up, page faults), so the first row is not penalised.
    for (_, inputs) in &exp_ranges {
        ns_per_call(inputs, math::exp);
    }
    for (title, inputs) in &exp_ranges {
        table(title, inputs, &EXP_FUNCTIONS, f64::exp);
    }
    for (title, inputs) in &ln_ranges {
        table(title, inputs, &LN_FUNCTIONS, f64::ln);
    }
}
