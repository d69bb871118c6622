//! What the fuzz targets share: numbers that are usually in a useful range (and sometimes
//! anything an `f32` can be), small valid MDPs built from arbitrary bytes, and the checks of
//! the property "no panic, no non-finite output from finite input, a result or a typed
//! error".

use active_irl_core::mdp::PADDED_WIDTH;
use active_irl_core::{Error, Mdp, Transitions};
use arbitrary::{Arbitrary, Unstructured};

/// A number that is usually in `[0, 1]` (a `u16` scaled), and one time in sixteen any `f32`
/// at all (NaN, infinities, huge, tiny, negative): the first keeps the fuzzer deep in the
/// pipeline, the second probes the checks.
#[derive(Clone, Copy, Debug)]
pub struct Unit(pub f32);

impl<'a> Arbitrary<'a> for Unit {
    fn arbitrary(u: &mut Unstructured<'a>) -> arbitrary::Result<Self> {
        if u.ratio(1u8, 16u8)? {
            Ok(Unit(f32::arbitrary(u)?))
        } else {
            Ok(Unit(f32::from(u16::arbitrary(u)?) / f32::from(u16::MAX)))
        }
    }

    fn size_hint(_depth: usize) -> (usize, Option<usize>) {
        (1, Some(5))
    }
}

impl Unit {
    /// `lo + (hi - lo) * self` (the raw number itself when it is not in `[0, 1]`).
    pub fn within(self, lo: f32, hi: f32) -> f32 {
        if (0.0..=1.0).contains(&self.0) {
            lo + (hi - lo) * self.0
        } else {
            self.0
        }
    }
}

/// Whether every entry is finite.
pub fn all_finite(v: &[f32]) -> bool {
    v.iter().all(|x| x.is_finite())
}

/// The largest `|v_i|` (infinite when an entry is not finite).
pub fn max_abs(v: &[f32]) -> f32 {
    v.iter().fold(0.0f32, |m, &x| {
        if x.is_finite() {
            m.max(x.abs())
        } else {
            f32::INFINITY
        }
    })
}

/// Panics (the fuzzer's finding) when an output that must be finite is not.
#[track_caller]
pub fn assert_finite(what: &str, v: &[f32]) {
    if let Some(i) = v.iter().position(|x| !x.is_finite()) {
        panic!("{what}[{i}] = {} is not finite (of {v:?})", v[i]);
    }
}

/// Ends the caller with `()` on a typed error: every `Err` of the core is an [`Error`], so
/// an error is an allowed outcome; the property is about everything else.
#[macro_export]
macro_rules! ok {
    ($e:expr) => {
        match $e {
            Ok(v) => v,
            Err(e) => {
                // Every error formats (the `Display` of the core's errors is not covered by
                // the panic-freedom proof: `core::fmt` keeps panic paths of its own).
                let _: String = $crate::shown(&e);
                return;
            }
        }
    };
}

/// The message of a core error (formatting it is part of what is fuzzed).
pub fn shown(e: &Error) -> String {
    let text = e.to_string();
    assert!(!text.is_empty());
    text
}

/// The value of a result, formatting its error.
pub fn ok_or_shown<T>(r: Result<T, Error>) -> Option<T> {
    r.map_err(|e| shown(&e)).ok()
}

/// One state-action's transitions: up to [`PADDED_WIDTH`] successors (taken modulo the
/// number of states) with positive integer weights, normalised.
#[derive(Arbitrary, Clone, Copy, Debug, Default)]
pub struct Row {
    pub len: u8,
    pub next: [u8; PADDED_WIDTH],
    pub weight: [u8; PADDED_WIDTH],
}

/// A small valid MDP: 1 to 12 states, 1 to 4 actions, 1 to 4 successors per state-action,
/// `gamma` in `[0, 0.99]` (or, rarely, any `f32`: then `Mdp::new_checked` must refuse it),
/// in the CSR or the padded layout.
#[derive(Arbitrary, Clone, Debug)]
pub struct SmallMdp {
    pub states: u8,
    pub actions: u8,
    pub rows: Vec<Row>,
    pub gamma: Unit,
    pub padded: bool,
}

/// The arrays of a [`SmallMdp`], owned.
#[derive(Clone, Debug)]
pub struct OwnedMdp {
    pub num_states: usize,
    pub num_actions: usize,
    pub gamma: f32,
    pub padded: bool,
    pub run_end: Vec<u32>,
    pub next: Vec<u16>,
    pub prob: Vec<f32>,
    pub padded_next: Vec<[u16; PADDED_WIDTH]>,
    pub padded_prob: Vec<[f32; PADDED_WIDTH]>,
}

impl SmallMdp {
    pub const MAX_STATES: usize = 12;
    pub const MAX_ACTIONS: usize = 4;

    /// The arrays, always a valid MDP (only `gamma` may be invalid).
    pub fn build(&self) -> OwnedMdp {
        let s = 1 + self.states as usize % Self::MAX_STATES;
        let a = 1 + self.actions as usize % Self::MAX_ACTIONS;
        let mut m = OwnedMdp {
            num_states: s,
            num_actions: a,
            gamma: self.gamma.within(0.0, 0.99),
            padded: self.padded,
            run_end: Vec::with_capacity(s * a),
            next: Vec::new(),
            prob: Vec::new(),
            padded_next: Vec::with_capacity(s * a),
            padded_prob: Vec::with_capacity(s * a),
        };
        for i in 0..s * a {
            let row = self.rows.get(i).copied().unwrap_or_default();
            let len = 1 + row.len as usize % PADDED_WIDTH;
            let total: f64 = row.weight[..len].iter().map(|&w| f64::from(w) + 1.0).sum();
            let mut pn = [(i / a) as u16; PADDED_WIDTH];
            let mut pp = [0.0f32; PADDED_WIDTH];
            for k in 0..len {
                let y = (row.next[k] as usize % s) as u16;
                let p = ((f64::from(row.weight[k]) + 1.0) / total) as f32;
                m.next.push(y);
                m.prob.push(p);
                pn[k] = y;
                pp[k] = p;
            }
            m.run_end.push(m.next.len() as u32);
            m.padded_next.push(pn);
            m.padded_prob.push(pp);
        }
        m
    }
}

impl OwnedMdp {
    /// The core's view; the transitions are valid by construction (a failure here is the
    /// harness's bug, and panics), `gamma` may not be.
    pub fn mdp(&self) -> Result<Mdp<'_>, Error> {
        let (s, a) = (self.num_states, self.num_actions);
        let t = if self.padded {
            Transitions::padded_checked(s, a, &self.padded_next, &self.padded_prob)
        } else {
            Transitions::new_checked(s, a, &self.run_end, &self.next, &self.prob)
        };
        Mdp::new_checked(t.expect("the harness builds valid transitions"), self.gamma)
    }
}

/// Checks what every valid `Transitions` promises: each row is non-empty, its next states
/// are states and its probabilities sum to one; `run` refuses what is out of range.
pub fn check_transitions(t: &Transitions<'_>) {
    let (s, a) = (t.num_states(), t.num_actions());
    for x in 0..s {
        for b in 0..a {
            let (next, prob) = t.run(x, b).expect("in range");
            assert!(
                !next.is_empty() && next.len() == prob.len(),
                "row ({x}, {b})"
            );
            assert!(next.iter().all(|&y| (y as usize) < s), "row ({x}, {b})");
            let sum: f32 = prob.iter().sum();
            assert!((sum - 1.0).abs() <= 1e-4, "row ({x}, {b}) sums to {sum}");
        }
    }
    assert!(t.run(s, 0).is_none() && t.run(0, a).is_none());
}
