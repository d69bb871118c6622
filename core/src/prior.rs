//! Priors over the reward parameters (paper eq. 4: `P(r | D) ∝ L_r(D) P(r)`).
//!
//! Every prior lives on a box of support `lo_i <= theta_i <= hi_i` (the MAP projects onto it,
//! PolicyWalk rejects proposals that leave it, the local sampler clamps or rejects) and has a
//! log-density there, up to an additive constant, with its gradient: what the MAP adds to the
//! likelihood's, PolicyWalk to its acceptance ratio and the local sampler to its weights
//! (`prior x likelihood / proposal`). The uniform [`BoxPrior`] is the paper's and the first
//! implementation.

use rand_core::Rng;

use crate::error::{Error, Field, check_len};

/// A prior `P(theta)` on a box.
pub trait Prior {
    /// Checks that the prior is defined for `num_params` parameters (and is well formed:
    /// finite bounds with `lo <= hi`, ...). Every algorithm calls it once before it starts.
    fn check_params(&self, num_params: usize) -> Result<(), Error>;

    /// The support of parameter `i`: `lo_i <= theta_i <= hi_i`.
    fn bounds(&self, i: usize) -> (f32, f32);

    /// `ln P(theta)` up to an additive constant; `-inf` outside the support.
    fn log_density(&self, theta: &[f32]) -> f32;

    /// Adds `d ln P / d theta` at `theta` (inside the support) to `grad`.
    fn add_gradient(&self, theta: &[f32], grad: &mut [f32]);

    /// Whether `theta` lies in the support.
    fn contains(&self, theta: &[f32]) -> bool {
        theta.iter().enumerate().all(|(i, &t)| {
            let (lo, hi) = self.bounds(i);
            lo <= t && t <= hi
        })
    }

    /// Clamps `theta` into the support.
    fn project(&self, theta: &mut [f32]) {
        for (i, t) in theta.iter_mut().enumerate() {
            let (lo, hi) = self.bounds(i);
            // Not `f32::clamp`: its `lo <= hi` assertion is a panic path.
            *t = crate::math::clamp(*t, lo, hi);
        }
    }

    /// A start for the MAP: the centre of the support plus a seeded jitter of +-5 % of each
    /// side, written into `out` (never a constant reward, where every action ties and the
    /// gradient has no uphill direction).
    fn jittered_start<R: Rng + ?Sized>(&self, rng: &mut R, out: &mut [f32]) {
        for (i, t) in out.iter_mut().enumerate() {
            let (lo, hi) = self.bounds(i);
            let u = crate::random::uniform01(rng) * 2.0 - 1.0;
            *t = 0.5 * (lo + hi) + 0.05 * (hi - lo) * u;
            if !t.is_finite() {
                // A finite box wider than f32's range (`lo + hi` or `hi - lo` overflows,
                // found by fuzzing): the same point, computed without the overflow.
                *t = 0.5 * lo + 0.5 * hi + (0.05 * hi - 0.05 * lo) * u;
            }
        }
    }

    /// The widest side of the support over `num_params` parameters (the MAP's step scale).
    fn widest_side(&self, num_params: usize) -> f32 {
        (0..num_params)
            .map(|i| self.bounds(i))
            .fold(0.0f32, |m, (lo, hi)| m.max(hi - lo))
    }
}

impl<P: Prior + ?Sized> Prior for &P {
    fn check_params(&self, num_params: usize) -> Result<(), Error> {
        (**self).check_params(num_params)
    }
    fn bounds(&self, i: usize) -> (f32, f32) {
        (**self).bounds(i)
    }
    fn log_density(&self, theta: &[f32]) -> f32 {
        (**self).log_density(theta)
    }
    fn add_gradient(&self, theta: &[f32], grad: &mut [f32]) {
        (**self).add_gradient(theta, grad)
    }
    fn contains(&self, theta: &[f32]) -> bool {
        (**self).contains(theta)
    }
    fn project(&self, theta: &mut [f32]) {
        (**self).project(theta)
    }
}

/// A box `lo_i <= theta_i <= hi_i`: the support of the uniform prior.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum BoxPrior<'a> {
    /// The same bounds for every parameter.
    Uniform {
        /// Lower bound.
        lo: f32,
        /// Upper bound.
        hi: f32,
    },
    /// Bounds per parameter.
    PerParameter {
        /// Lower bounds.
        lo: &'a [f32],
        /// Upper bounds.
        hi: &'a [f32],
    },
}

impl<'a> BoxPrior<'a> {
    /// Checks finite bounds with `lo <= hi`.
    pub fn uniform(lo: f32, hi: f32) -> Result<Self, Error> {
        check_bounds(0, lo, hi)?;
        Ok(BoxPrior::Uniform { lo, hi })
    }

    /// Checks per-parameter bounds (equal lengths, finite, `lo_i <= hi_i`).
    pub fn per_parameter(lo: &'a [f32], hi: &'a [f32]) -> Result<Self, Error> {
        check_len(Field::Bounds, hi, lo.len())?;
        for (i, (&l, &h)) in lo.iter().zip(hi).enumerate() {
            check_bounds(i, l, h)?;
        }
        Ok(BoxPrior::PerParameter { lo, hi })
    }

    /// The bounds of parameter `i` (the uniform box for any `i`).
    pub fn bounds(&self, i: usize) -> (f32, f32) {
        match *self {
            BoxPrior::Uniform { lo, hi } => (lo, hi),
            BoxPrior::PerParameter { lo, hi } => (
                lo.get(i).copied().unwrap_or(0.0),
                hi.get(i).copied().unwrap_or(0.0),
            ),
        }
    }

    /// Checks that the box has `num_params` dimensions and is a box (finite bounds,
    /// `lo <= hi`): every algorithm calls this first, so a prior built directly from the
    /// public variants is checked too.
    fn check_box(&self, num_params: usize) -> Result<(), Error> {
        match *self {
            BoxPrior::Uniform { lo, hi } => check_bounds(0, lo, hi),
            BoxPrior::PerParameter { lo, hi } => {
                check_len(Field::Bounds, lo, num_params)?;
                check_len(Field::Bounds, hi, num_params)?;
                lo.iter()
                    .zip(hi)
                    .enumerate()
                    .try_for_each(|(i, (&l, &h))| check_bounds(i, l, h))
            }
        }
    }

    /// `ln` of the box's volume, `-inf` for a flat box; the uniform prior's density is its
    /// negative inside the box.
    pub fn log_volume(&self, num_params: usize) -> f32 {
        (0..num_params)
            .map(|i| {
                let (lo, hi) = self.bounds(i);
                crate::math::ln(hi - lo)
            })
            .sum()
    }
}

fn check_bounds(at: usize, lo: f32, hi: f32) -> Result<(), Error> {
    if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
        return Err(Error::Bounds { at, lo, hi });
    }
    Ok(())
}

impl Prior for BoxPrior<'_> {
    fn check_params(&self, num_params: usize) -> Result<(), Error> {
        self.check_box(num_params)
    }

    fn bounds(&self, i: usize) -> (f32, f32) {
        BoxPrior::bounds(self, i)
    }

    /// 0 inside the box (the uniform density is constant there), `-inf` outside.
    fn log_density(&self, theta: &[f32]) -> f32 {
        if self.contains(theta) {
            0.0
        } else {
            f32::NEG_INFINITY
        }
    }

    /// Nothing: the density is flat on the box.
    fn add_gradient(&self, _theta: &[f32], _grad: &mut [f32]) {}
}

/// The neighbour graph of a [`GmrfPrior`], in caller storage, validated once: node `i`'s
/// neighbours are `neighbours[ends[i - 1]..ends[i]]` (with `ends[-1] = 0`); the graph is
/// undirected (every edge is listed from both ends) and has no self-loops.
#[derive(Clone, Copy, Debug)]
pub struct Neighbours<'a> {
    ends: &'a [u32],
    neighbours: &'a [u16],
}

impl<'a> Neighbours<'a> {
    /// Checks the CSR lists: `ends` non-decreasing with `ends.last() == neighbours.len()`,
    /// every neighbour a node (`< ends.len()`), no self-loop, and every edge listed from both
    /// ends (`O(E * degree)`).
    pub fn new_checked(ends: &'a [u32], neighbours: &'a [u16]) -> Result<Self, Error> {
        let n = ends.len();
        if n == 0 || n > crate::mdp::MAX_STATES {
            return Err(Error::Count {
                field: Field::Features,
                min: 1,
                max: crate::mdp::MAX_STATES,
                got: n,
            });
        }
        check_len(
            Field::Features,
            neighbours,
            ends.last().map_or(0, |&e| e as usize),
        )?;
        let graph = Neighbours { ends, neighbours };
        let mut start = 0usize;
        for (i, &end) in ends.iter().enumerate() {
            let end = end as usize;
            if end < start || end > neighbours.len() {
                return Err(Error::Index {
                    field: Field::Features,
                    at: i,
                    value: end,
                    limit: neighbours.len() + 1,
                });
            }
            for (k, &j) in neighbours[start..end].iter().enumerate() {
                let j = j as usize;
                if j >= n || j == i || !graph.of(j).contains(&(i as u16)) {
                    return Err(Error::Index {
                        field: Field::Features,
                        at: start + k,
                        value: j,
                        limit: n,
                    });
                }
            }
            start = end;
        }
        Ok(graph)
    }

    /// The number of nodes.
    pub fn num_nodes(&self) -> usize {
        self.ends.len()
    }

    /// The neighbours of node `i` (empty out of range).
    pub fn of(&self, i: usize) -> &'a [u16] {
        let start = match i.checked_sub(1) {
            Some(prev) => self.ends.get(prev).map_or(0, |&e| e as usize),
            None => 0,
        };
        let end = self.ends.get(i).map_or(start, |&e| e as usize);
        self.neighbours.get(start..end).unwrap_or(&[])
    }

    /// The 4-neighbours of a `width x height` grid (state `x + y * width`), written into
    /// `ends` (length `width * height`) and `neighbours` (at least `4 * width * height`);
    /// returns the number of neighbours written. Errors ([`Error::Shape`]) when a buffer is
    /// too small, before anything is written.
    pub fn grid(
        width: usize,
        height: usize,
        ends: &mut [u32],
        neighbours: &mut [u16],
    ) -> Result<usize, Error> {
        let n = width.saturating_mul(height);
        if n == 0 || n > crate::mdp::MAX_STATES {
            return Err(Error::Count {
                field: Field::Grid,
                min: 1,
                max: crate::mdp::MAX_STATES,
                got: n,
            });
        }
        check_len(Field::Features, ends, n)?;
        let total = 2 * (width - 1) * height + 2 * width * (height - 1);
        if neighbours.len() < total {
            return Err(Error::Shape {
                field: Field::Features,
                expected: total,
                got: neighbours.len(),
            });
        }
        let mut k = 0usize;
        // `width >= 1` (checked above); `max(1)` lets the compiler drop the division panic.
        let w = width.max(1);
        for (s, end) in ends.iter_mut().enumerate() {
            let (x, y) = (s % w, s / w);
            let candidates = [
                (y + 1 < height).then(|| s + width),
                (y > 0).then(|| s - width),
                (x + 1 < width).then(|| s + 1),
                (x > 0).then(|| s - 1),
            ];
            for j in candidates.into_iter().flatten() {
                if let Some(slot) = neighbours.get_mut(k) {
                    *slot = j as u16;
                    k += 1;
                }
            }
            *end = k as u32;
        }
        Ok(k)
    }

    /// The states linked by any transition of `transitions` (in either direction, self-links
    /// left out), written into `ends` (length `S`) and `neighbours`; returns the number
    /// written. `O(S * nonzeros)`: meant for setting up, once. Errors ([`Error::Shape`]) when
    /// `neighbours` is too small (its first entries are then written), [`Error::Count`] past
    /// [`MAX_STATES`](crate::mdp::MAX_STATES) states (the graph holds 16-bit states).
    pub fn from_transitions(
        transitions: &crate::mdp::Transitions<'_>,
        ends: &mut [u32],
        neighbours: &mut [u16],
    ) -> Result<usize, Error> {
        let (s, a) = (transitions.num_states(), transitions.num_actions());
        if s > crate::mdp::MAX_STATES {
            return Err(Error::Count {
                field: Field::NumStates,
                min: 1,
                max: crate::mdp::MAX_STATES,
                got: s,
            });
        }
        check_len(Field::Features, ends, s)?;
        let mut k = 0usize;
        for x in 0..s {
            // The candidates in ascending order, each once: y linked to x either way.
            for y in 0..s {
                if y == x {
                    continue;
                }
                let linked = |from: usize, to: usize| {
                    (0..a).any(|b| {
                        transitions.run(from, b).is_some_and(|(next, prob)| {
                            next.iter()
                                .zip(prob)
                                .any(|(&n, &p)| n as usize == to && p > 0.0)
                        })
                    })
                };
                if linked(x, y) || linked(y, x) {
                    let Some(slot) = neighbours.get_mut(k) else {
                        return Err(Error::Shape {
                            field: Field::Features,
                            expected: k + 1,
                            got: neighbours.len(),
                        });
                    };
                    *slot = y as u16;
                    k += 1;
                }
            }
            if let Some(end) = ends.get_mut(x) {
                *end = k as u32;
            }
        }
        Ok(k)
    }
}

/// A Gaussian Markov random field on the reward (the structured prior the paper names as the
/// way out of its negative result): `ln P(r) = -lambda sum over edges (r_i - r_j)^2` on a
/// neighbour graph ([`Neighbours`]: a grid's 4-neighbours, or the states an MDP links), inside
/// a box. Neighbouring rewards are pulled together with strength `lambda`, so one answer
/// informs the states around the one asked.
#[derive(Clone, Copy, Debug)]
pub struct GmrfPrior<'a> {
    bounds: BoxPrior<'a>,
    strength: f32,
    graph: Neighbours<'a>,
}

impl<'a> GmrfPrior<'a> {
    /// Checks `strength >= 0` (finite); the box and the graph are checked against the number
    /// of parameters by [`Prior::check_params`].
    pub fn new_checked(
        bounds: BoxPrior<'a>,
        strength: f32,
        graph: Neighbours<'a>,
    ) -> Result<Self, Error> {
        if !(strength.is_finite() && strength >= 0.0) {
            return Err(Error::OutOfRange {
                field: Field::Option,
                at: 0,
                value: strength,
            });
        }
        Ok(GmrfPrior {
            bounds,
            strength,
            graph,
        })
    }

    /// `lambda`.
    pub fn strength(&self) -> f32 {
        self.strength
    }

    /// The neighbour graph.
    pub fn graph(&self) -> &Neighbours<'a> {
        &self.graph
    }
}

impl Prior for GmrfPrior<'_> {
    /// The box's checks, and one graph node per parameter.
    fn check_params(&self, num_params: usize) -> Result<(), Error> {
        self.bounds.check_box(num_params)?;
        if self.graph.num_nodes() != num_params {
            return Err(Error::Shape {
                field: Field::Features,
                expected: num_params,
                got: self.graph.num_nodes(),
            });
        }
        Ok(())
    }

    fn bounds(&self, i: usize) -> (f32, f32) {
        self.bounds.bounds(i)
    }

    /// `-lambda sum_{i < j neighbours} (theta_i - theta_j)^2` (compensated), `-inf` outside
    /// the box.
    fn log_density(&self, theta: &[f32]) -> f32 {
        if !self.contains(theta) {
            return f32::NEG_INFINITY;
        }
        let mut energy = crate::math::Compensated::new();
        for (i, &ti) in theta.iter().enumerate() {
            for &j in self.graph.of(i) {
                if (j as usize) > i
                    && let Some(&tj) = theta.get(j as usize)
                {
                    energy = energy.plus((ti - tj) * (ti - tj));
                }
            }
        }
        -self.strength * energy.value()
    }

    /// `d/d theta_i = -2 lambda sum_{j neighbour of i} (theta_i - theta_j)`.
    fn add_gradient(&self, theta: &[f32], grad: &mut [f32]) {
        for (i, (&ti, g)) in theta.iter().zip(grad.iter_mut()).enumerate() {
            let mut pull = 0.0f32;
            for &j in self.graph.of(i) {
                if let Some(&tj) = theta.get(j as usize) {
                    pull += ti - tj;
                }
            }
            *g -= 2.0 * self.strength * pull;
        }
    }
}

/// A value per parameter: the same for all, or one each.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PerParameter<'a> {
    /// The same for every parameter.
    Uniform(f32),
    /// One per parameter.
    Each(&'a [f32]),
}

impl PerParameter<'_> {
    /// The value of parameter `i` (0 out of range).
    pub fn at(&self, i: usize) -> f32 {
        match *self {
            PerParameter::Uniform(v) => v,
            PerParameter::Each(v) => v.get(i).copied().unwrap_or(0.0),
        }
    }

    fn check(&self, num_params: usize, positive: bool) -> Result<(), Error> {
        let ok = |v: f32| v.is_finite() && (!positive || v > 0.0);
        match *self {
            PerParameter::Uniform(v) if !ok(v) => Err(Error::OutOfRange {
                field: Field::Option,
                at: 0,
                value: v,
            }),
            PerParameter::Uniform(_) => Ok(()),
            PerParameter::Each(v) => {
                check_len(Field::Option, v, num_params)?;
                match v.iter().position(|&x| !ok(x)) {
                    Some(at) => Err(Error::OutOfRange {
                        field: Field::Option,
                        at,
                        value: v[at],
                    }),
                    None => Ok(()),
                }
            }
        }
    }
}

/// An independent Gaussian prior per parameter, `ln P(theta) = -sum_i (theta_i - m_i)^2 /
/// (2 s_i^2)`, inside a box (for the parameterised models: a linear model's weights, the
/// quadratic's `theta`, the bumps' centres).
#[derive(Clone, Copy, Debug)]
pub struct GaussianPrior<'a> {
    bounds: BoxPrior<'a>,
    mean: PerParameter<'a>,
    std: PerParameter<'a>,
}

impl<'a> GaussianPrior<'a> {
    /// The prior with the given means and standard deviations (checked against the number of
    /// parameters by [`Prior::check_params`]: finite means, positive finite deviations).
    pub fn new(bounds: BoxPrior<'a>, mean: PerParameter<'a>, std: PerParameter<'a>) -> Self {
        GaussianPrior { bounds, mean, std }
    }
}

impl Prior for GaussianPrior<'_> {
    fn check_params(&self, num_params: usize) -> Result<(), Error> {
        self.bounds.check_box(num_params)?;
        self.mean.check(num_params, false)?;
        self.std.check(num_params, true)
    }

    fn bounds(&self, i: usize) -> (f32, f32) {
        self.bounds.bounds(i)
    }

    /// `-sum_i (theta_i - m_i)^2 / (2 s_i^2)`, `-inf` outside the box.
    fn log_density(&self, theta: &[f32]) -> f32 {
        if !self.contains(theta) {
            return f32::NEG_INFINITY;
        }
        let terms = theta.iter().enumerate().map(|(i, &t)| {
            let z = (t - self.mean.at(i)) / self.std.at(i);
            -0.5 * z * z
        });
        crate::math::sum(terms)
    }

    /// `-(theta_i - m_i) / s_i^2`.
    fn add_gradient(&self, theta: &[f32], grad: &mut [f32]) {
        for (i, (&t, g)) in theta.iter().zip(grad.iter_mut()).enumerate() {
            let s = self.std.at(i);
            *g -= (t - self.mean.at(i)) / (s * s);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand_core::SeedableRng;
    use rand_xoshiro::Xoshiro256PlusPlus;

    /// A 2 x 2 grid's neighbours (0-1, 0-2, 1-3, 2-3).
    fn square() -> ([u32; 4], [u16; 8]) {
        let (mut ends, mut nb) = ([0u32; 4], [0u16; 8]);
        assert_eq!(Neighbours::grid(2, 2, &mut ends, &mut nb), Ok(8));
        (ends, nb)
    }

    /// The MAP's start is the box centre plus at most 5 % of each side, a different point
    /// per seed.
    #[test]
    fn the_jittered_start_stays_within_five_percent_of_the_centre() {
        let (lo, hi) = ([0.0f32, -10.0, 100.0], [1.0f32, 30.0, 100.5]);
        let prior = BoxPrior::per_parameter(&lo, &hi).unwrap();
        let mut previous = [f32::NAN; 3];
        for seed in 0..200 {
            let mut start = [0.0f32; 3];
            prior.jittered_start(&mut Xoshiro256PlusPlus::seed_from_u64(seed), &mut start);
            for i in 0..3 {
                let (centre, side) = (0.5 * (lo[i] + hi[i]), hi[i] - lo[i]);
                assert!(
                    (start[i] - centre).abs() <= 0.05 * side * (1.0 + 1e-5),
                    "seed {seed}: start[{i}] = {}, centre {centre}, side {side}",
                    start[i]
                );
            }
            assert_ne!(start, previous, "seed {seed}");
            previous = start;
        }
    }

    /// `Neighbours::grid` asks for exactly its `2 (W - 1) H + 2 W (H - 1)` entries (each edge
    /// once from either end): a 3 x 2 grid has 7 edges, 14 entries.
    #[test]
    fn a_grid_needs_room_for_every_edge_from_both_ends() {
        let mut ends = [0u32; 6];
        let mut nb = [0u16; 14];
        assert_eq!(Neighbours::grid(3, 2, &mut ends, &mut nb), Ok(14));
        assert_eq!(ends, [2, 5, 7, 9, 12, 14]);
        assert_eq!(
            Neighbours::grid(3, 2, &mut ends, &mut nb[..13]),
            Err(Error::Shape {
                field: Field::Features,
                expected: 14,
                got: 13
            })
        );
    }

    /// The graph's run ends must not go back, nor past the neighbour list.
    #[test]
    fn neighbour_runs_that_go_back_or_overrun_are_refused() {
        // Nodes 0 and 1 neighbours of each other.
        let nb = [1u16, 0];
        assert!(Neighbours::new_checked(&[1, 2], &nb).is_ok());
        // Two valid runs, then an end (1) before its start (2).
        assert_eq!(
            Neighbours::new_checked(&[1, 2, 1, 2], &nb).err(),
            Some(Error::Index {
                field: Field::Features,
                at: 2,
                value: 1,
                limit: 3
            })
        );
        // A first run past the end of the list.
        assert_eq!(
            Neighbours::new_checked(&[3, 2], &nb).err(),
            Some(Error::Index {
                field: Field::Features,
                at: 0,
                value: 3,
                limit: 3
            })
        );
    }

    /// The strength must be finite and not negative (a negative one would reward rough
    /// rewards).
    #[test]
    fn a_negative_or_infinite_strength_is_refused() {
        let (ends, nb) = square();
        let graph = || Neighbours::new_checked(&ends, &nb).unwrap();
        let bounds = BoxPrior::uniform(0.0, 1.0).unwrap();
        assert!(GmrfPrior::new_checked(bounds, 0.0, graph()).is_ok());
        for strength in [-1.0, -1e-6, f32::INFINITY, f32::NAN] {
            assert!(
                matches!(
                    GmrfPrior::new_checked(bounds, strength, graph()),
                    Err(Error::OutOfRange { .. })
                ),
                "strength {strength}"
            );
        }
    }

    #[test]
    fn gmrf_density_and_gradient_by_hand() {
        let (ends, nb) = square();
        let graph = Neighbours::new_checked(&ends, &nb).unwrap();
        assert_eq!(graph.of(0), &[2, 1]);
        let prior =
            GmrfPrior::new_checked(BoxPrior::uniform(0.0, 1.0).unwrap(), 2.0, graph).unwrap();
        prior.check_params(4).unwrap();
        assert!(prior.check_params(5).is_err());
        let theta = [0.0, 0.5, 1.0, 0.25];
        // Edges: (0,1) 0.25, (0,2) 1, (1,3) 0.0625, (2,3) 0.5625: sum 1.875, times -2.
        assert!((prior.log_density(&theta) - -3.75).abs() < 1e-6);
        let mut g = [0.0f32; 4];
        prior.add_gradient(&theta, &mut g);
        // -2 lambda sum_j (t_i - t_j): node 0: (0 - 0.5) + (0 - 1) = -1.5 -> 6; node 1:
        // (0.5 - 0.25) + (0.5 - 0) -> -3; node 2: 1 + 0.75 -> -7; node 3: -0.25 - 0.75 -> 4.
        assert_eq!(g, [6.0, -3.0, -7.0, 4.0]);
        assert_eq!(prior.log_density(&[2.0, 0.0, 0.0, 0.0]), f32::NEG_INFINITY);
    }

    #[test]
    fn gmrf_gradient_matches_central_differences() {
        let (ends, nb) = square();
        let graph = Neighbours::new_checked(&ends, &nb).unwrap();
        let prior =
            GmrfPrior::new_checked(BoxPrior::uniform(-5.0, 5.0).unwrap(), 0.7, graph).unwrap();
        let theta = [0.3f32, -1.2, 2.0, 0.9];
        let mut g = [0.0f32; 4];
        prior.add_gradient(&theta, &mut g);
        for i in 0..4 {
            let h = 1e-2f32;
            let (mut up, mut down) = (theta, theta);
            up[i] += h;
            down[i] -= h;
            let fd = (prior.log_density(&up) - prior.log_density(&down)) / (2.0 * h);
            assert!(
                (fd - g[i]).abs() < 1e-3 * (1.0 + g[i].abs()),
                "{i}: {fd} vs {}",
                g[i]
            );
        }
    }

    #[test]
    fn neighbours_reject_asymmetric_self_and_out_of_range_lists() {
        // 0 -> 1 without 1 -> 0.
        assert!(Neighbours::new_checked(&[1, 1], &[1]).is_err());
        // A self-loop.
        assert!(Neighbours::new_checked(&[1], &[0]).is_err());
        // A neighbour that is not a node.
        assert!(Neighbours::new_checked(&[1, 2], &[5, 0]).is_err());
        // Ends past the list.
        assert!(Neighbours::new_checked(&[3], &[0]).is_err());
        assert!(Neighbours::new_checked(&[1, 2], &[1, 0]).is_ok());
    }

    #[test]
    fn gaussian_density_and_gradient() {
        let prior = GaussianPrior::new(
            BoxPrior::uniform(-10.0, 10.0).unwrap(),
            PerParameter::Each(&[1.0, -2.0]),
            PerParameter::Uniform(2.0),
        );
        prior.check_params(2).unwrap();
        assert!(prior.check_params(3).is_err());
        let theta = [3.0, -2.0];
        assert!((prior.log_density(&theta) - -0.5).abs() < 1e-6);
        let mut g = [0.0f32; 2];
        prior.add_gradient(&theta, &mut g);
        assert_eq!(g, [-0.5, 0.0]);
        let bad = GaussianPrior::new(
            BoxPrior::uniform(0.0, 1.0).unwrap(),
            PerParameter::Uniform(0.0),
            PerParameter::Uniform(0.0),
        );
        assert!(bad.check_params(1).is_err());
    }

    #[test]
    fn the_jittered_start_of_a_box_wider_than_f32_is_inside_it() {
        // Found by fuzzing: lo + hi overflowed to -inf.
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
        for (lo, hi) in [(-1.7412378e38, -1.7033409e38), (-3e38, 3e38), (0.0, 1.0)] {
            let prior = BoxPrior::uniform(lo, hi).unwrap();
            let mut start = [0.0f32; 4];
            prior.jittered_start(&mut rng, &mut start);
            assert!(prior.contains(&start), "{start:?} outside [{lo}, {hi}]");
        }
    }
}
