//! Seeded random sparse transition rows in the CSR layout: the random MDPs of the `solve`
//! bench (16-bit next states, `solve/random.rs`) and of the `large` bench (32-bit ones).

use std::fmt::Debug;

use rand_core::Rng;
use rand_xoshiro::Xoshiro256PlusPlus;

/// A uniform index in `0..n` (the modulo bias is irrelevant here).
pub(crate) fn index(rng: &mut Xoshiro256PlusPlus, n: usize) -> usize {
    (rng.next_u64() % n as u64) as usize
}

/// The CSR arrays (run ends, next states of type `I`, probabilities) of `rows` random rows
/// over `states` states, drawn from `rng`: each row's `lo..=hi` next states (uniform) are
/// distinct, uniform and ascending (as a sparse matrix lists them), their probabilities in
/// proportion to weights `0.05 + weight(rng)` drawn after them.
pub(crate) fn random_rows<I>(
    rng: &mut Xoshiro256PlusPlus,
    (states, rows): (usize, usize),
    (lo, hi): (usize, usize),
    mut weight: impl FnMut(&mut Xoshiro256PlusPlus) -> f64,
) -> (Vec<u32>, Vec<I>, Vec<f32>)
where
    I: Copy + Ord + TryFrom<usize>,
    I::Error: Debug,
{
    let (mut run_end, mut next, mut prob) = (Vec::new(), Vec::new(), Vec::new());
    let mut row: Vec<I> = Vec::with_capacity(hi);
    for _ in 0..rows {
        let k = lo + index(rng, hi - lo + 1);
        row.clear();
        while row.len() < k {
            let y = I::try_from(index(rng, states)).expect("a next state of the index type");
            if !row.contains(&y) {
                row.push(y);
            }
        }
        row.sort_unstable();
        let weights: Vec<f64> = (0..k).map(|_| 0.05 + weight(rng)).collect();
        let total: f64 = weights.iter().sum();
        next.extend_from_slice(&row);
        prob.extend(weights.iter().map(|w| (w / total) as f32));
        run_end.push(u32::try_from(next.len()).expect("a run end of 32 bits"));
    }
    (run_end, next, prob)
}
