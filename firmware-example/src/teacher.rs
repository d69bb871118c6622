//! The simulated teacher behind the example's pins: it knows the target's greedy policy and
//! presses one button per action, with a reaction time and bouncing contacts, on a clock that
//! the expert's delays advance.

use core::cell::Cell;

use active_irl_core::hal::Presenter;
use embedded_hal::delay::DelayNs;
use embedded_hal::digital::{ErrorKind, ErrorType, InputPin, OutputPin};

use crate::S;

/// Reaction time from the request to the first contact.
const REACTION_US: u64 = 150_000;
/// The contact bounces for this long after the first contact and after the release.
const BOUNCE_US: u64 = 4_000;
/// The button is held this long after the acknowledgement.
const HOLD_US: u64 = 60_000;

/// A teacher who knows the target reward: it answers with the greedy policy of the true
/// reward, pressing one button per action, with bouncing contacts.
pub(crate) struct Teacher {
    policy: [u8; S],
    now_us: Cell<u64>,
    now_ns: Cell<u32>,
    shown: Cell<u16>,
    requested_at: Cell<Option<u64>>,
    acked_at: Cell<Option<u64>>,
    answered: Cell<u32>,
}

impl Teacher {
    pub(crate) fn new(policy: &[u8; S]) -> Self {
        Teacher {
            policy: *policy,
            now_us: Cell::new(0),
            now_ns: Cell::new(0),
            shown: Cell::new(0),
            requested_at: Cell::new(None),
            acked_at: Cell::new(None),
            answered: Cell::new(0),
        }
    }

    /// The queries answered so far.
    pub(crate) fn answered(&self) -> u32 {
        self.answered.get()
    }

    fn advance_ns(&self, ns: u32) {
        let total = self.now_ns.get() as u64 + ns as u64;
        self.now_us.set(self.now_us.get() + total / 1000);
        self.now_ns.set((total % 1000) as u32);
    }

    /// Whether button `action` is closed now.
    fn closed(&self, action: u8) -> bool {
        let Some(asked) = self.requested_at.get() else {
            return false;
        };
        if action != self.policy[self.shown.get() as usize] {
            return false;
        }
        let now = self.now_us.get();
        let bouncing = |since: u64| (since / 1000) % 2 == 1;
        let Some(press) = now.checked_sub(asked + REACTION_US) else {
            return false;
        };
        match self.acked_at.get() {
            None => press >= BOUNCE_US || !bouncing(press),
            Some(acked) => {
                let held = now - acked;
                if held < HOLD_US {
                    true
                } else if held < HOLD_US + BOUNCE_US {
                    bouncing(held - HOLD_US)
                } else {
                    // Released: the query is over.
                    self.requested_at.set(None);
                    self.acked_at.set(None);
                    false
                }
            }
        }
    }
}

pub(crate) struct Screen<'t>(pub(crate) &'t Teacher);
impl Presenter for Screen<'_> {
    fn show(&mut self, state: u16) -> Result<(), ErrorKind> {
        self.0.shown.set(state);
        Ok(())
    }
}

pub(crate) struct RequestPin<'t>(pub(crate) &'t Teacher);
impl ErrorType for RequestPin<'_> {
    type Error = core::convert::Infallible;
}
impl OutputPin for RequestPin<'_> {
    fn set_high(&mut self) -> Result<(), Self::Error> {
        self.0.requested_at.set(Some(self.0.now_us.get()));
        self.0.acked_at.set(None);
        Ok(())
    }
    fn set_low(&mut self) -> Result<(), Self::Error> {
        if self.0.requested_at.get().is_some() {
            self.0.acked_at.set(Some(self.0.now_us.get()));
            self.0.answered.set(self.0.answered.get() + 1);
        }
        Ok(())
    }
}

pub(crate) struct Button<'t> {
    pub(crate) teacher: &'t Teacher,
    pub(crate) action: u8,
}
impl ErrorType for Button<'_> {
    type Error = core::convert::Infallible;
}
impl InputPin for Button<'_> {
    fn is_high(&mut self) -> Result<bool, Self::Error> {
        Ok(self.teacher.closed(self.action))
    }
    fn is_low(&mut self) -> Result<bool, Self::Error> {
        Ok(!self.teacher.closed(self.action))
    }
}

pub(crate) struct Clock<'t>(pub(crate) &'t Teacher);
impl DelayNs for Clock<'_> {
    fn delay_ns(&mut self, ns: u32) {
        self.0.advance_ns(ns);
    }
}
