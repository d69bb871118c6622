//! Query criteria: which states to ask the expert about next.
//!
//! A [`Criterion`] scores every state from the posterior of one iteration (a
//! [`PosteriorView`]: the streamed [`PosteriorSummary`], `Hbar` and the mean policy) and
//! selects the `q` distinct states to ask. The paper's criterion is [`Entropy`] (eq. 11: the
//! largest `Hbar(x)`); [`Random`] is the baseline that ignores the posterior. [`Strategy`]
//! chooses between them at run time.
//!
//! The selection helpers are public so that other loops reuse them: [`top_states`] (the `q`
//! largest scores, ties to the lowest index), [`select_top`] (the same, but the slots left
//! among the states tied at the cut are drawn uniformly with the seeded generator, so a
//! collapsed posterior with `Hbar = 0` everywhere asks random states rather than 0, 1, 2,
//! ...), [`fill_from_ties`] and [`random_distinct`]. Nothing allocates.

use rand_core::Rng;

use crate::entropy::PosteriorSummary;
use crate::error::{Error, Field, check_len};
use crate::random;

/// What a criterion sees of one iteration's posterior.
#[derive(Clone, Copy, Debug)]
pub struct PosteriorView<'a> {
    /// The streamed summary of the weighted samples.
    pub summary: &'a PosteriorSummary<'a>,
    /// `Hbar(x)` (eq. 11), `S` numbers.
    pub entropy: &'a [f32],
    /// The posterior mean policy `pi_D(x, a)` (eq. 3), `S A` numbers.
    pub mean_policy: &'a [f32],
    /// The learner's current policy (`S` actions).
    pub learned_policy: &'a [u8],
}

/// A query criterion: scores the states, then selects the queries.
pub trait Criterion {
    /// Whether the criterion looks at the posterior samples at all. When it does not, the
    /// loop skips Algorithm 2's local sampler (the summary is the MAP alone).
    fn uses_posterior(&self) -> bool {
        true
    }

    /// Writes a score per state into `out` (length `S`): the larger, the more worth asking.
    fn scores(&mut self, view: &PosteriorView<'_>, out: &mut [f32]) -> Result<(), Error>;

    /// Writes `out.len()` distinct states chosen from `scores` into `out`. The default takes
    /// the largest scores with the ties at the cut drawn uniformly ([`select_top`]).
    fn select<R: Rng + ?Sized>(
        &mut self,
        scores: &[f32],
        out: &mut [u16],
        rng: &mut R,
    ) -> Result<(), Error> {
        select_top(scores, out, rng)
    }
}

impl<C: Criterion + ?Sized> Criterion for &mut C {
    fn uses_posterior(&self) -> bool {
        (**self).uses_posterior()
    }
    fn scores(&mut self, view: &PosteriorView<'_>, out: &mut [f32]) -> Result<(), Error> {
        (**self).scores(view, out)
    }
    fn select<R: Rng + ?Sized>(
        &mut self,
        scores: &[f32],
        out: &mut [u16],
        rng: &mut R,
    ) -> Result<(), Error> {
        (**self).select(scores, out, rng)
    }
}

/// The paper's criterion (eqs. 10-11): `Hbar(x) = (1/|A|) sum_a H(mu_xa)`, the mean over the
/// actions of the entropy of the binned posterior distribution of `pi(x, a)`; the states of
/// largest `Hbar` are asked.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Entropy;

impl Criterion for Entropy {
    fn scores(&mut self, view: &PosteriorView<'_>, out: &mut [f32]) -> Result<(), Error> {
        check_len(Field::Buffer, out, view.entropy.len())?;
        out.copy_from_slice(view.entropy);
        Ok(())
    }
}

/// The baseline: distinct states drawn uniformly, whatever the posterior.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Random;

impl Criterion for Random {
    fn uses_posterior(&self) -> bool {
        false
    }

    fn scores(&mut self, _view: &PosteriorView<'_>, out: &mut [f32]) -> Result<(), Error> {
        out.fill(0.0);
        Ok(())
    }

    fn select<R: Rng + ?Sized>(
        &mut self,
        scores: &[f32],
        out: &mut [u16],
        rng: &mut R,
    ) -> Result<(), Error> {
        check_selection(scores.len(), out)?;
        random_distinct(scores.len(), out, 0, rng);
        Ok(())
    }
}

/// The core's criteria, chosen at run time.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Strategy {
    /// [`Entropy`], the paper's.
    Entropy,
    /// [`Random`], the baseline. With Algorithm 2 the loop then skips the local sampler
    /// (`Hbar = 0`); with Algorithm 1 the chain still runs, since the learner's policy is
    /// the posterior mean's.
    Random,
}

impl Criterion for Strategy {
    fn uses_posterior(&self) -> bool {
        match self {
            Strategy::Entropy => Entropy.uses_posterior(),
            Strategy::Random => Random.uses_posterior(),
        }
    }

    fn scores(&mut self, view: &PosteriorView<'_>, out: &mut [f32]) -> Result<(), Error> {
        match self {
            Strategy::Entropy => Entropy.scores(view, out),
            Strategy::Random => Random.scores(view, out),
        }
    }

    fn select<R: Rng + ?Sized>(
        &mut self,
        scores: &[f32],
        out: &mut [u16],
        rng: &mut R,
    ) -> Result<(), Error> {
        match self {
            Strategy::Entropy => Entropy.select(scores, out, rng),
            Strategy::Random => Random.select(scores, out, rng),
        }
    }
}

/// Checks `1 <= out.len() <= num_states <= 65535`.
fn check_selection(num_states: usize, out: &[u16]) -> Result<(), Error> {
    if num_states > crate::mdp::MAX_STATES {
        return Err(Error::Count {
            field: Field::NumStates,
            min: 1,
            max: crate::mdp::MAX_STATES,
            got: num_states,
        });
    }
    if out.is_empty() || out.len() > num_states {
        return Err(Error::Count {
            field: Field::Samples,
            min: 1,
            max: num_states,
            got: out.len(),
        });
    }
    Ok(())
}

/// Writes the `out.len()` distinct states with the largest `scores` into `out`, in
/// decreasing order, ties to the lowest index; returns how many were written (at most
/// `scores.len()`). Runs in `O(S q)` without allocating; NaN never wins.
pub fn top_states(scores: &[f32], out: &mut [u16]) -> usize {
    let count = out.len().min(scores.len());
    for i in 0..count {
        // The best score is kept with its state rather than read back as `scores[b]` (a
        // bounds check).
        let mut best: Option<(usize, f32)> = None;
        for (x, &h) in scores.iter().enumerate() {
            if out[..i].iter().any(|&s| s as usize == x) {
                continue;
            }
            // `>` keeps the lowest index among ties; NaN never wins.
            if best.is_none_or(|(_, top)| h > top) {
                best = Some((x, h));
            }
        }
        out[i] = best.map_or(0, |(x, _)| x) as u16;
    }
    count
}

/// The `out.len()` states of largest score ([`top_states`]), except that the slots left at
/// the cut are drawn uniformly among all the states tied at the cut: the states strictly
/// above the cut are certain; the rest is a uniform draw (without replacement) from the tie.
///
/// Errors: [`Error::Count`] unless `1 <= out.len() <= scores.len() <= 65535`.
pub fn select_top<R: Rng + ?Sized>(
    scores: &[f32],
    out: &mut [u16],
    rng: &mut R,
) -> Result<(), Error> {
    check_selection(scores.len(), out)?;
    let q = out.len();
    top_states(scores, out);
    // `out` is not empty and holds states (checked, and written by `top_states`); `get` has
    // no panic path.
    let Some(&cut) = out.last().and_then(|&x| scores.get(x as usize)) else {
        return Ok(());
    };
    let sure = scores.iter().filter(|&&h| h > cut).count().min(q);
    let tied = scores.iter().filter(|&&h| h == cut).count();
    if tied > q - sure {
        fill_from_ties(scores, cut, tied, out, sure, rng);
    }
    Ok(())
}

/// Fills `out[from..]` with distinct states drawn uniformly among the `tied` states whose
/// score equals `cut` (`tied` must be their count, at least `out.len() - from`), avoiding
/// those already in `out[..from]`.
pub fn fill_from_ties<R: Rng + ?Sized>(
    scores: &[f32],
    cut: f32,
    tied: usize,
    out: &mut [u16],
    from: usize,
    rng: &mut R,
) {
    let tied = tied.min(scores.iter().filter(|&&h| h == cut).count());
    // Without enough tied states the draw below could not finish.
    let free = tied
        - out[..from.min(out.len())]
            .iter()
            .filter(|&&x| scores.get(x as usize) == Some(&cut))
            .count()
            .min(tied);
    if free < out.len().saturating_sub(from) {
        return;
    }
    for i in from..out.len() {
        loop {
            let j = random::below(rng, tied as u32) as usize;
            let x = scores
                .iter()
                .enumerate()
                .filter(|&(_, &h)| h == cut)
                .nth(j)
                .map_or(0, |(x, _)| x) as u16;
            if !out[..i].contains(&x) {
                out[i] = x;
                break;
            }
        }
    }
}

/// Writes distinct uniformly drawn states of `0..num_states` into `out[from..]`, avoiding
/// those already in `out[..from]`. Does nothing when there are not enough states left.
pub fn random_distinct<R: Rng + ?Sized>(
    num_states: usize,
    out: &mut [u16],
    from: usize,
    rng: &mut R,
) {
    let num_states = num_states.min(crate::mdp::MAX_STATES);
    if out.len() > num_states || from > out.len() {
        return;
    }
    for i in from..out.len() {
        loop {
            let x = random::below(rng, num_states as u32) as u16;
            if !out[..i].contains(&x) {
                out[i] = x;
                break;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand_core::SeedableRng;
    use rand_xoshiro::Xoshiro256PlusPlus;

    #[test]
    fn top_states_takes_distinct_largest_lowest_first() {
        let h = [0.1, 0.5, 0.5, 0.2, 0.5];
        let mut out = [0u16; 3];
        assert_eq!(top_states(&h, &mut out), 3);
        assert_eq!(out, [1, 2, 4]);
        let mut out = [0u16; 9];
        assert_eq!(top_states(&h, &mut out), 5);
        assert_eq!(&out[..5], &[1, 2, 4, 3, 0]);
    }

    #[test]
    fn select_top_draws_the_tie_and_keeps_the_sure_states() {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(3);
        let h = [0.9, 0.5, 0.5, 0.5, 0.1];
        let mut seen = [false; 5];
        for _ in 0..200 {
            let mut out = [0u16; 2];
            select_top(&h, &mut out, &mut rng).unwrap();
            assert_eq!(out[0], 0);
            assert!((1..=3).contains(&out[1]));
            seen[out[1] as usize] = true;
        }
        assert_eq!(seen, [false, true, true, true, false]);
        let mut out = [0u16; 6];
        assert!(select_top(&h, &mut out, &mut rng).is_err());
    }

    #[test]
    fn helpers_never_loop_forever_on_impossible_requests() {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
        let mut out = [7u16; 3];
        random_distinct(2, &mut out, 0, &mut rng);
        assert_eq!(out, [7, 7, 7]);
        fill_from_ties(&[0.0, 1.0], 1.0, 1, &mut out, 0, &mut rng);
        assert_eq!(out, [7, 7, 7]);
    }
}
