//! Observers: a hook that sees every iterate of an iterative algorithm (argmin style).
//!
//! Every solver's `run` takes an `&mut impl Observer<Iterate>`. `()` is the no-op observer,
//! and any `FnMut(&Iterate)` closure is one too.

/// Sees each iterate of an algorithm; the default does nothing.
pub trait Observer<I> {
    /// Called once per iteration, after the iterate is updated.
    fn observe(&mut self, iterate: &I) {
        let _ = iterate;
    }
}

impl<I> Observer<I> for () {}

impl<I, F: FnMut(&I)> Observer<I> for F {
    fn observe(&mut self, iterate: &I) {
        self(iterate)
    }
}
