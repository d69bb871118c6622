//! An independent float64 reference of the `FORMATS.md` semantics, written from the
//! definitions there, for tests whose expected values are not in a vector file: exact `Q*`
//! (value iteration, then policy iteration with a dense linear solve), the Boltzmann policy
//! in log space, the log-likelihood of a demonstration and the policy error.
//!
//! Nothing here calls the core's solvers, its likelihood or its `math` module: only the MDP's
//! transition table is read from the core (`Transitions::run`), so a test that compares the
//! core with these functions compares two implementations.

use active_irl_core::{Mdp, Pair};

/// A dense float64 copy of an MDP: `p[(x * A + a) * S + y] = P_a(x, y)`.
#[derive(Clone, Debug)]
pub struct RefMdp {
    /// `S`.
    pub num_states: usize,
    /// `A`.
    pub num_actions: usize,
    /// `gamma`.
    pub gamma: f64,
    /// The transition probabilities, `S A S` numbers.
    pub p: Vec<f64>,
}

impl RefMdp {
    /// Copies the core MDP's transitions (repeated next states summed, padding ignored).
    pub fn from_core(mdp: &Mdp<'_>) -> Self {
        let (s, a) = (mdp.num_states(), mdp.num_actions());
        let mut p = vec![0.0f64; s * a * s];
        for x in 0..s {
            for b in 0..a {
                let (next, prob) = mdp.transitions().run(x, b).expect("in range");
                for (&y, &q) in next.iter().zip(prob) {
                    p[(x * a + b) * s + y as usize] += f64::from(q);
                }
            }
        }
        RefMdp {
            num_states: s,
            num_actions: a,
            gamma: f64::from(mdp.gamma()),
            p,
        }
    }

    fn row(&self, x: usize, b: usize) -> &[f64] {
        let s = self.num_states;
        &self.p[(x * self.num_actions + b) * s..(x * self.num_actions + b + 1) * s]
    }

    /// `Q(x, a) = r(x, a) + gamma sum_y P_a(x, y) V(y)`.
    fn backup(&self, r: &[f64], v: &[f64]) -> Vec<f64> {
        let (s, a) = (self.num_states, self.num_actions);
        let mut q = vec![0.0; s * a];
        for x in 0..s {
            for b in 0..a {
                let ev: f64 = self.row(x, b).iter().zip(v).map(|(p, v)| p * v).sum();
                q[x * a + b] = r[x * a + b] + self.gamma * ev;
            }
        }
        q
    }

    /// `V^pi` of a deterministic policy by a dense linear solve of `(I - gamma P_pi) V = r_pi`.
    pub fn evaluate(&self, r: &[f64], policy: &[usize]) -> Vec<f64> {
        let (s, a) = (self.num_states, self.num_actions);
        let mut m = vec![0.0f64; s * (s + 1)];
        for x in 0..s {
            let row = self.row(x, policy[x]);
            for y in 0..s {
                m[x * (s + 1) + y] = f64::from(u8::from(x == y)) - self.gamma * row[y];
            }
            m[x * (s + 1) + s] = r[x * a + policy[x]];
        }
        solve_dense(&mut m, s)
    }

    /// Exact `Q*` of a state-action reward (`S A` numbers; see [`broadcast`] for a state
    /// reward): value iteration (to 1e-13, at most 60 sweeps), then policy iteration with
    /// exact evaluations until the greedy policy is stable (ties to the lowest action).
    pub fn q_star(&self, r: &[f64]) -> Vec<f64> {
        let (s, a) = (self.num_states, self.num_actions);
        assert_eq!(r.len(), s * a, "reward length");
        let mut v = vec![0.0f64; s];
        // Some sweeps bring the greedy policy close; policy iteration makes it exact.
        for _ in 0..60 {
            let q = self.backup(r, &v);
            let next: Vec<f64> = q
                .chunks_exact(a)
                .map(|row| row.iter().copied().fold(f64::NEG_INFINITY, f64::max))
                .collect();
            let change = next
                .iter()
                .zip(&v)
                .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
            v = next;
            if change <= 1e-13 * (1.0 + v.iter().fold(0.0f64, |m, x| m.max(x.abs()))) {
                break;
            }
        }
        let mut policy = greedy(&self.backup(r, &v), a);
        for _ in 0..1_000 {
            v = self.evaluate(r, &policy);
            let q = self.backup(r, &v);
            // Improve only where an action is better by more than rounding, so that exact
            // ties keep the lowest index and the iteration stops.
            let mut changed = false;
            for x in 0..s {
                let row = &q[x * a..(x + 1) * a];
                let best = greedy_row(row);
                let scale = 1e-12 * (1.0 + row[policy[x]].abs());
                if row[best] > row[policy[x]] + scale {
                    policy[x] = best;
                    changed = true;
                }
            }
            if !changed {
                return q;
            }
        }
        panic!("reference policy iteration did not stabilise");
    }
}

/// Solves the `n x (n + 1)` augmented system in place (Gaussian elimination with partial
/// pivoting); returns the solution.
fn solve_dense(m: &mut [f64], n: usize) -> Vec<f64> {
    let w = n + 1;
    for col in 0..n {
        let pivot = (col..n)
            .max_by(|&i, &j| m[i * w + col].abs().total_cmp(&m[j * w + col].abs()))
            .expect("a row");
        if pivot != col {
            for k in 0..w {
                m.swap(col * w + k, pivot * w + k);
            }
        }
        let d = m[col * w + col];
        assert!(d != 0.0, "singular system");
        for row in col + 1..n {
            let f = m[row * w + col] / d;
            if f != 0.0 {
                for k in col..w {
                    m[row * w + k] -= f * m[col * w + k];
                }
            }
        }
    }
    let mut x = vec![0.0f64; n];
    for row in (0..n).rev() {
        let mut acc = m[row * w + n];
        for k in row + 1..n {
            acc -= m[row * w + k] * x[k];
        }
        x[row] = acc / m[row * w + row];
    }
    x
}

/// A state reward broadcast to every action: `r(x, a) = r(x)`.
pub fn broadcast(state_reward: &[f64], num_actions: usize) -> Vec<f64> {
    state_reward
        .iter()
        .flat_map(|&r| std::iter::repeat_n(r, num_actions))
        .collect()
}

/// The first index of the largest entry of a row (ties to the lowest index).
pub fn greedy_row(row: &[f64]) -> usize {
    let mut best = 0;
    for (i, &v) in row.iter().enumerate() {
        if v > row[best] {
            best = i;
        }
    }
    best
}

/// The greedy policy of a `Q` table (ties to the lowest index).
pub fn greedy(q: &[f64], num_actions: usize) -> Vec<usize> {
    q.chunks_exact(num_actions).map(greedy_row).collect()
}

/// `ln L(x, a) = eta Q(x, a) - logsumexp_b eta Q(x, b)` for every state-action.
pub fn log_boltzmann(q: &[f64], num_actions: usize, eta: f64) -> Vec<f64> {
    let mut out = Vec::with_capacity(q.len());
    for row in q.chunks_exact(num_actions) {
        let m = row.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let lse = eta * m + row.iter().map(|&v| (eta * (v - m)).exp()).sum::<f64>().ln();
        out.extend(row.iter().map(|&v| eta * v - lse));
    }
    out
}

/// The Boltzmann policy `L(x, a)`.
pub fn boltzmann(q: &[f64], num_actions: usize, eta: f64) -> Vec<f64> {
    log_boltzmann(q, num_actions, eta)
        .into_iter()
        .map(f64::exp)
        .collect()
}

/// `sum_i ln L(x_i, a_i)`.
pub fn log_likelihood(q: &[f64], num_actions: usize, eta: f64, pairs: &[Pair]) -> f64 {
    let logs = log_boltzmann(q, num_actions, eta);
    pairs
        .iter()
        .map(|p| logs[p.state as usize * num_actions + p.action as usize])
        .sum()
}

/// The policy error of `policy` against the target's `Q*`: the fraction of states where
/// `Q*(x, policy(x)) < V*(x) - 1e-6 (1 + |V*(x)|)`.
pub fn policy_error(q_target: &[f64], num_actions: usize, policy: &[u8]) -> f64 {
    let wrong = q_target
        .chunks_exact(num_actions)
        .zip(policy)
        .filter(|&(row, &b)| {
            let v = row.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            row[b as usize] < v - 1e-6 * (1.0 + v.abs())
        })
        .count();
    wrong as f64 / policy.len() as f64
}

/// The upper `1e-6` quantile of the chi-square distribution with `df` degrees of freedom
/// (Wilson-Hilferty; within a few per cent for `df >= 1`): a correct sampler exceeds it
/// with probability about one in a million.
pub fn chi_square_critical(df: usize) -> f64 {
    // The standard normal's upper 1e-6 quantile.
    let z = 4.753_424_3;
    let k = df as f64;
    let c = 2.0 / (9.0 * k);
    k * (1.0 - c + z * c.sqrt()).powi(3)
}

/// Pearson's statistic `sum (observed - expected)^2 / expected`.
pub fn chi_square(observed: &[u64], expected: &[f64]) -> f64 {
    observed
        .iter()
        .zip(expected)
        .map(|(&o, &e)| (o as f64 - e).powi(2) / e)
        .sum()
}
