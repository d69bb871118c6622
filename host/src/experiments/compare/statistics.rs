//! The statistics of `experiment compare`: the mean curves over the trials, the pairs each
//! criterion needs to reach a threshold, and the paired bootstrap of their ratio to random.

use active_irl_core::random;
use rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

use super::settings::Settings;
use super::trials::TrialRecord;
use crate::experiments::common::{mean_and_stderr, trial_seed};

/// The statistics of one criterion at every size.
pub(super) struct Curve {
    pub(super) mean: Vec<f64>,
    pub(super) stderr: Vec<f64>,
    pub(super) mean_evd: Vec<f64>,
}

/// `errors[trial][size]` of criterion `c`.
fn matrix(records: &[TrialRecord], c: usize, evd: bool) -> Vec<&[f64]> {
    records
        .iter()
        .map(|r| {
            if evd {
                r.runs[c].evd.as_slice()
            } else {
                r.runs[c].errors.as_slice()
            }
        })
        .collect()
}

/// The mean error, its standard error and the mean EVD of criterion `c` at every size.
pub(super) fn curve(records: &[TrialRecord], c: usize, sizes: usize) -> Curve {
    let (errors, evd) = (matrix(records, c, false), matrix(records, c, true));
    let mut out = Curve {
        mean: Vec::new(),
        stderr: Vec::new(),
        mean_evd: Vec::new(),
    };
    for i in 0..sizes {
        let e: Vec<f64> = errors.iter().map(|row| row[i]).collect();
        let v: Vec<f64> = evd.iter().map(|row| row[i]).collect();
        let (m, se) = mean_and_stderr(&e);
        out.mean.push(m);
        out.stderr.push(se);
        out.mean_evd.push(mean_and_stderr(&v).0);
    }
    out
}

/// The first size whose mean error is at most `threshold`.
pub(super) fn pairs_to_reach(mean: &[f64], sizes: &[usize], threshold: f64) -> Option<usize> {
    mean.iter().position(|&m| m <= threshold).map(|i| sizes[i])
}

/// The mean error curve over the trials `pick` (indices into `rows`, repeats allowed).
fn resampled_mean(rows: &[&[f64]], pick: &[usize], sizes: usize) -> Vec<f64> {
    let mut mean = vec![0.0; sizes];
    for &t in pick {
        for (m, &e) in mean.iter_mut().zip(rows[t]) {
            *m += e;
        }
    }
    let n = pick.len().max(1) as f64;
    mean.iter_mut().for_each(|m| *m /= n);
    mean
}

/// `pairs_c / pairs_random`: `+inf` when only random reaches the threshold, 0 when only `c`
/// does, NaN when neither does.
fn ratio(c: Option<usize>, r: Option<usize>) -> f64 {
    match (c, r) {
        (Some(c), Some(r)) => c as f64 / r as f64,
        (None, Some(_)) => f64::INFINITY,
        (Some(_), None) => 0.0,
        (None, None) => f64::NAN,
    }
}

/// The `q`-quantile of sorted values (nearest rank).
fn quantile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let at = (q * (sorted.len() - 1) as f64).round() as usize;
    sorted[at.min(sorted.len() - 1)]
}

/// One criterion against random at one threshold.
pub(super) struct Contrast {
    pub(super) ratio: f64,
    pub(super) interval: (f64, f64),
    pub(super) defined: usize,
}

/// The paired bootstrap of the ratio of pairs to `threshold`, criterion `c` against random
/// `r`: the trials are resampled with replacement, the same resample for both.
pub(super) fn contrasts(
    st: &Settings,
    records: &[TrialRecord],
    sizes: &[usize],
    curves: &[Curve],
    random: usize,
) -> Vec<Vec<Contrast>> {
    let n = records.len();
    let rows: Vec<Vec<&[f64]>> = (0..st.criteria.len())
        .map(|c| matrix(records, c, false))
        .collect();
    // ratios[c][k]: the resamples' ratios at threshold k.
    let mut ratios =
        vec![vec![Vec::with_capacity(st.bootstrap); st.thresholds.len()]; st.criteria.len()];
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(trial_seed(st.seed, u64::MAX, 3));
    let mut pick = vec![0usize; n];
    for _ in 0..st.bootstrap {
        for p in pick.iter_mut() {
            *p = random::below(&mut rng, n as u32) as usize;
        }
        let means: Vec<Vec<f64>> = rows
            .iter()
            .map(|r| resampled_mean(r, &pick, sizes.len()))
            .collect();
        for (k, &th) in st.thresholds.iter().enumerate() {
            let r = pairs_to_reach(&means[random], sizes, th);
            for (c, m) in means.iter().enumerate() {
                let x = ratio(pairs_to_reach(m, sizes, th), r);
                if !x.is_nan() {
                    ratios[c][k].push(x);
                }
            }
        }
    }
    ratios
        .into_iter()
        .enumerate()
        .map(|(c, per)| {
            per.into_iter()
                .enumerate()
                .map(|(k, mut xs)| {
                    xs.sort_by(f64::total_cmp);
                    let th = st.thresholds[k];
                    Contrast {
                        ratio: ratio(
                            pairs_to_reach(&curves[c].mean, sizes, th),
                            pairs_to_reach(&curves[random].mean, sizes, th),
                        ),
                        interval: (quantile(&xs, 0.025), quantile(&xs, 0.975)),
                        defined: xs.len(),
                    }
                })
                .collect()
        })
        .collect()
}
