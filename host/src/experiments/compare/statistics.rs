//! The statistics of `experiment compare`: the mean curves over the trials, the pairs each
//! criterion needs to reach a threshold, and the paired bootstrap of their ratio to random.

use active_irl_core::random;
use rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

use super::settings::Settings;
use super::trials::TrialRecord;
#[cfg(test)]
use super::{args::CompareArgs, trials::CriterionRun};
use crate::experiments::common::{mean_and_stderr, trial_seed};

/// The statistics of one criterion at every size.
pub(super) struct Curve {
    pub(super) mean: Vec<f64>,
    pub(super) stderr: Vec<f64>,
    pub(super) mean_evd: Vec<f64>,
    /// The standard error of the mean EVD (the figure's band).
    pub(super) stderr_evd: Vec<f64>,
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
        stderr_evd: Vec::new(),
    };
    for i in 0..sizes {
        let e: Vec<f64> = errors.iter().map(|row| row[i]).collect();
        let v: Vec<f64> = evd.iter().map(|row| row[i]).collect();
        let (m, se) = mean_and_stderr(&e);
        out.mean.push(m);
        out.stderr.push(se);
        let (mv, sv) = mean_and_stderr(&v);
        out.mean_evd.push(mv);
        out.stderr_evd.push(sv);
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

/// `pairs_c / pairs_random` when both reach the threshold; no ratio when either does not
/// (a side that does not reach within `--max-pairs` has no count of pairs to divide).
fn ratio(c: Option<usize>, r: Option<usize>) -> Option<f64> {
    match (c, r) {
        (Some(c), Some(r)) => Some(c as f64 / r as f64),
        _ => None,
    }
}

/// How many trials' own error curves never reach `threshold` (criterion `c`).
pub(super) fn trials_not_reached(records: &[TrialRecord], c: usize, threshold: f64) -> usize {
    records
        .iter()
        .filter(|r| !r.runs[c].errors.iter().any(|&e| e <= threshold))
        .count()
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
    /// The ratio of the mean curves' pairs; `None` when either does not reach.
    pub(super) ratio: Option<f64>,
    /// The 2.5% and 97.5% quantiles over the resamples where both reach; `None` when none.
    pub(super) interval: Option<(f64, f64)>,
    /// The resamples where both reach.
    pub(super) defined: usize,
    /// The resamples where the criterion's mean curve does not reach.
    pub(super) criterion_missed: usize,
    /// The resamples where random's mean curve does not reach.
    pub(super) random_missed: usize,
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
    // missed[c][k]: the resamples where the criterion, and where random, does not reach.
    let mut missed = vec![vec![(0usize, 0usize); st.thresholds.len()]; st.criteria.len()];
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
                let p = pairs_to_reach(m, sizes, th);
                missed[c][k].0 += usize::from(p.is_none());
                missed[c][k].1 += usize::from(r.is_none());
                if let Some(x) = ratio(p, r) {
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
                        interval: (!xs.is_empty())
                            .then(|| (quantile(&xs, 0.025), quantile(&xs, 0.975))),
                        defined: xs.len(),
                        criterion_missed: missed[c][k].0,
                        random_missed: missed[c][k].1,
                    }
                })
                .collect()
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use clap::Parser;

    use super::*;

    #[derive(Parser)]
    struct Flags {
        #[command(flatten)]
        compare: CompareArgs,
    }

    /// A trial where `entropy` falls to 0 at the last size and `random` stays at 0.5.
    fn record(trial: u64, sizes: usize) -> TrialRecord {
        let run = |errors: Vec<f64>| CriterionRun {
            evd: vec![0.0; errors.len()],
            errors,
            solves: 1,
            policy: Vec::new(),
        };
        let mut falling = vec![0.5; sizes];
        falling[sizes - 1] = 0.0;
        TrialRecord {
            trial,
            runs: vec![run(falling), run(vec![0.5; sizes])],
        }
    }

    /// When random never reaches a threshold the criterion reaches, there is no ratio (not
    /// 0, which would read as a win), no interval, and every resample is counted as random's
    /// miss.
    #[test]
    fn a_threshold_random_does_not_reach_has_no_ratio() {
        let flags = Flags::parse_from([
            "compare",
            "--criteria",
            "entropy,random",
            "--thresholds",
            "0.1",
            "--bootstrap",
            "20",
        ]);
        let (st, _) = Settings::resolve(&flags.compare).unwrap();
        let sizes = st.sizes();
        let records: Vec<TrialRecord> = (0..4).map(|t| record(t, sizes.len())).collect();
        let curves: Vec<Curve> = (0..2).map(|c| curve(&records, c, sizes.len())).collect();
        let con = contrasts(&st, &records, &sizes, &curves, 1);
        let x = &con[0][0];
        assert_eq!(x.ratio, None);
        assert_eq!(x.interval, None);
        assert_eq!((x.defined, x.criterion_missed, x.random_missed), (0, 0, 20));
        assert_eq!(trials_not_reached(&records, 1, 0.1), 4);
        assert_eq!(trials_not_reached(&records, 0, 0.1), 0);
    }
}
