//! The general layouts on random sparse MDPs: 1k, 10k and 60k states (the core indexes states
//! by `u16`: at most 65,535), 8, 6 and 4 actions,
//! 5 to 20 distinct next states a row (ascending, as a sparse matrix lists them), seeded, and
//! the 10k one's sizes with the rows of each state listing the same next states (`r10ks`);
//! one sweep and one cold solve in the CSR and the chunked layouts, whose results are
//! checked bit for bit against each other.

use std::hint::black_box;
use std::time::{Duration, Instant};

use active_irl_core::mdp::{CHUNK_WIDTH, chunk_count, fill_chunks};
use active_irl_core::solve::{ValueIteration, value_iteration};
use active_irl_core::{Mdp, Reward, SolveReport, Transitions};
use criterion::{BenchmarkId, Criterion, Throughput};
use rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

use crate::random_rows::random_rows;
use crate::{GAMMA, OPTIONS, time_ns, unit};

/// `(states, actions)` of the random MDPs.
const SIZES: [(usize, usize); 3] = [(1_000, 8), (10_000, 6), (60_000, 4)];
/// The next states of a row: `MIN_SUCCESSORS..=MAX_SUCCESSORS`, uniform.
const MIN_SUCCESSORS: usize = 5;
const MAX_SUCCESSORS: usize = 20;

/// Where the solvers read the transitions from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Layout {
    Csr,
    Chunked,
    Padded,
}

impl Layout {
    /// The suffix of a case's name: none for CSR, `c` chunked, `p` padded.
    pub(crate) fn suffix(self) -> &'static str {
        match self {
            Layout::Csr => "",
            Layout::Chunked => "c",
            Layout::Padded => "p",
        }
    }
}

/// The chunked layout of CSR arrays, owned.
pub(crate) struct Chunks {
    end: Vec<u32>,
    next: Vec<[u16; CHUNK_WIDTH]>,
    prob: Vec<[f32; CHUNK_WIDTH]>,
}

impl Chunks {
    /// The chunks of the CSR arrays (checked by [`Chunks::transitions`]).
    pub(crate) fn of(run_end: &[u32], next: &[u16], prob: &[f32]) -> Chunks {
        let chunks = chunk_count(run_end);
        let mut c = Chunks {
            end: vec![0; run_end.len()],
            next: vec![[0; CHUNK_WIDTH]; chunks],
            prob: vec![[0.0; CHUNK_WIDTH]; chunks],
        };
        fill_chunks((run_end, next, prob), &mut c.end, &mut c.next, &mut c.prob).expect("chunks");
        c
    }

    /// The checked transitions of `csr` in the chunked layout.
    pub(crate) fn transitions<'a>(
        &'a self,
        states: usize,
        actions: usize,
        csr: (&'a [u32], &'a [u16], &'a [f32]),
    ) -> Transitions<'a> {
        Transitions::chunked_checked(states, actions, csr, &self.end, &self.next, &self.prob)
            .expect("chunked transitions")
    }
}

/// One random sparse MDP with a state reward uniform in `[-1, 1]`, in both general layouts.
pub(crate) struct RandomMdp {
    num_states: usize,
    num_actions: usize,
    run_end: Vec<u32>,
    next: Vec<u16>,
    prob: Vec<f32>,
    chunks: Chunks,
    reward: Vec<f32>,
    /// Whether the rows of each state list the same next states (each row's probabilities
    /// its own).
    shared: bool,
}

impl RandomMdp {
    /// Zero values and `Q` to solve into.
    fn zero_values(&self) -> (Vec<f32>, Vec<f32>) {
        let s = self.num_states;
        (vec![0.0; s], vec![0.0; s * self.num_actions])
    }

    fn new(num_states: usize, num_actions: usize, shared: bool) -> RandomMdp {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(0x5eed_7a9d + num_states as u64);
        let rows = if shared {
            num_states
        } else {
            num_states * num_actions
        };
        let (mut run_end, mut next, mut prob) = random_rows::<u16>(
            &mut rng,
            (num_states, rows),
            (MIN_SUCCESSORS, MAX_SUCCESSORS),
            |rng| f64::from(unit(rng)),
        );
        if shared {
            (run_end, next, prob) = share_rows((&run_end, &next), num_actions, &mut rng);
        }
        let reward = (0..num_states)
            .map(|_| 2.0 * unit(&mut rng) - 1.0)
            .collect();
        let chunks = Chunks::of(&run_end, &next, &prob);
        RandomMdp {
            num_states,
            num_actions,
            run_end,
            next,
            prob,
            chunks,
            reward,
            shared,
        }
    }

    /// `r1k`, `r10k`, `r60k` (`r10ks` when the rows share their next states), with the
    /// layout's suffix.
    fn name(&self, layout: Layout) -> String {
        let shared = if self.shared { "s" } else { "" };
        format!("r{}k{shared}{}", self.num_states / 1000, layout.suffix())
    }

    fn mdp(&self, layout: Layout) -> Mdp<'_> {
        let csr = (&self.run_end[..], &self.next[..], &self.prob[..]);
        let t = match layout {
            Layout::Chunked => self
                .chunks
                .transitions(self.num_states, self.num_actions, csr),
            _ => Transitions::new_checked(self.num_states, self.num_actions, csr.0, csr.1, csr.2)
                .expect("transitions"),
        };
        Mdp::new_checked(t, GAMMA).expect("mdp")
    }

    /// A cold solve: its report, values, `Q` and time (one run: seconds at 100k states).
    fn cold_solve(&self, layout: Layout) -> (SolveReport, Vec<f32>, Vec<f32>, f64) {
        let mdp = self.mdp(layout);
        let reward = Reward::state(&mdp, &self.reward).expect("reward");
        let mut values = vec![0.0; self.num_states];
        let mut q = vec![0.0; self.num_states * self.num_actions];
        let t = Instant::now();
        let report = value_iteration(&mdp, reward, &mut values, &mut q, OPTIONS).expect("solve");
        let ns = t.elapsed().as_nanos() as f64;
        (report, values, q, ns)
    }
}

/// CSR rows of `actions` rows a state from one list of next states a state (`run_end`,
/// `next`: one row a state): each row lists its state's, with probabilities of its own (in
/// proportion to weights `0.05 + U(0, 1)`).
fn share_rows(
    (run_end, next): (&[u32], &[u16]),
    actions: usize,
    rng: &mut Xoshiro256PlusPlus,
) -> (Vec<u32>, Vec<u16>, Vec<f32>) {
    let (mut ends, mut ys, mut ps) = (vec![], vec![], vec![]);
    let mut start = 0usize;
    for &end in run_end {
        let list = &next[start..end as usize];
        start = end as usize;
        for _ in 0..actions {
            let weights: Vec<f64> = list.iter().map(|_| 0.05 + f64::from(unit(rng))).collect();
            let total: f64 = weights.iter().sum();
            ys.extend_from_slice(list);
            ps.extend(weights.iter().map(|w| (w / total) as f32));
            ends.push(u32::try_from(ys.len()).expect("a run end of 32 bits"));
        }
    }
    (ends, ys, ps)
}

/// The random MDPs of [`SIZES`], and the 10k one's sizes with rows that share each state's
/// next states.
pub(crate) fn random_mdps() -> Vec<RandomMdp> {
    let mut mdps: Vec<RandomMdp> = SIZES
        .iter()
        .map(|&(states, actions)| RandomMdp::new(states, actions, false))
        .collect();
    mdps.push(RandomMdp::new(10_000, 6, true));
    mdps
}

/// The layouts a random MDP is timed in (it does not fit the padded one).
const LAYOUTS: [Layout; 2] = [Layout::Csr, Layout::Chunked];

/// The random MDPs' table: ns per sweep and per nonzero from `V = 0`, and one cold solve,
/// whose report, values and `Q` must have the same bits in both layouts.
pub(crate) fn print_random_summary(mdps: &[RandomMdp]) {
    println!(
        "random sparse MDPs: {MIN_SUCCESSORS}-{MAX_SUCCESSORS} next states a row, state reward \
         in [-1, 1], gamma {GAMMA}, eps {}; a sweep is the median of 7 batches of >= 100 ms, \
         a cold solve one run",
        OPTIONS.tolerance
    );
    println!(
        "{:>6} {:>6} {:>7} {:>8} | {:>9} {:>7} | {:>9} {:>6} | status",
        "mdp", "states", "actions", "nnz", "sweep ns", "ns/nnz", "cold ms", "sweeps"
    );
    for m in mdps {
        let mut first: Option<(SolveReport, Vec<f32>, Vec<f32>)> = None;
        for layout in LAYOUTS {
            let mdp = m.mdp(layout);
            let nnz = mdp.transitions().num_nonzeros();
            let reward = Reward::state(&mdp, &m.reward).expect("reward");
            let (mut values, mut q) = m.zero_values();
            let mut vi = ValueIteration::new_checked(&mdp, reward, &mut values, &mut q, OPTIONS)
                .expect("value iteration");
            let sweep = time_ns(
                || {
                    black_box(vi.step());
                },
                Duration::from_millis(100),
            );
            let (report, values, q, cold_ns) = m.cold_solve(layout);
            println!(
                "{:>6} {:>6} {:>7} {:>8} | {:>9.0} {:>7.3} | {:>9.1} {:>6} | {}",
                m.name(layout),
                m.num_states,
                m.num_actions,
                nnz,
                sweep,
                sweep / nnz as f64,
                cold_ns / 1e6,
                report.iterations,
                report.status.as_str()
            );
            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            match &first {
                None => first = Some((report, values, q)),
                Some((r, v, w)) => {
                    assert_eq!((r, bits(v), bits(w)), (&report, bits(&values), bits(&q)));
                }
            }
        }
    }
}

/// One sweep of each random MDP in each general layout (throughput in nonzeros).
pub(crate) fn bench_random_sweep(c: &mut Criterion, mdps: &[RandomMdp]) {
    let mut group = c.benchmark_group("sweep");
    group
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2));
    for m in mdps {
        for layout in LAYOUTS {
            let mdp = m.mdp(layout);
            let reward = Reward::state(&mdp, &m.reward).expect("reward");
            let (mut values, mut q) = m.zero_values();
            let mut vi = ValueIteration::new_checked(&mdp, reward, &mut values, &mut q, OPTIONS)
                .expect("value iteration");
            group.throughput(Throughput::Elements(mdp.transitions().num_nonzeros() as u64));
            group.bench_function(BenchmarkId::from_parameter(m.name(layout)), |bench| {
                bench.iter(|| vi.step())
            });
        }
    }
    group.finish();
}
