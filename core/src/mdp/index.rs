//! The integer types of the layouts' next states ([`StateIndex`]): `u16` for MDPs of at most
//! [`MAX_STATES`](super::MAX_STATES) states (the firmware's layouts: two bytes a pair), `u32`
//! past them (the wide layouts of the feature `wide-states`).

/// A next state's index as a layout stores it: read as a `usize` where the rows index the
/// values.
pub(crate) trait StateIndex: Copy + PartialEq + core::fmt::Debug {
    /// The state's index.
    fn index(self) -> usize;
    /// State `x` as this type, `None` when it does not fit.
    fn from_index(x: usize) -> Option<Self>;
}

impl StateIndex for u16 {
    #[inline(always)]
    fn index(self) -> usize {
        usize::from(self)
    }

    #[inline(always)]
    fn from_index(x: usize) -> Option<Self> {
        u16::try_from(x).ok()
    }
}

impl StateIndex for u32 {
    /// Lossless on the 32- and 64-bit targets the crate builds for.
    #[inline(always)]
    fn index(self) -> usize {
        self as usize
    }

    #[inline(always)]
    fn from_index(x: usize) -> Option<Self> {
        u32::try_from(x).ok()
    }
}
