//! The Boltzmann policy at extreme confidence: its rows sum to one and its logarithms, the
//! likelihood and its `Q` gradient stay finite.

use active_irl_core::StateId;
use active_irl_core::{BoltzmannPolicy, Demonstration, Mdp, Pair, Transitions};
use active_irl_tests::strategies::{config, q_entry};
use proptest::prelude::*;

use super::{core_err, solve_argmax};

proptest! {
    #![proptest_config(config(128))]

    /// Boltzmann probabilities sum to one per state and stay finite for
    /// `eta = 500` (and random `eta` up to 500) with `|Q| <= 1000`.
    #[test]
    fn boltzmann_rows_sum_to_one_at_extreme_confidence(
        (s, a, q) in (1usize..=6, 1usize..=6)
            .prop_flat_map(|(s, a)| (Just(s), Just(a), prop::collection::vec(q_entry(), s * a))),
        other_eta in 0.0f32..=500.0,
        demo in prop::collection::vec((any::<StateId>(), any::<u8>()), 0..=8),
    ) {
        for eta in [500.0f32, other_eta] {
            let pi = BoltzmannPolicy::new_checked(&q, a, eta).map_err(core_err)?;
            prop_assert_eq!(pi.num_states(), s);
            let mut probs = vec![0.0f32; s * a];
            let mut logs = vec![0.0f32; s * a];
            pi.write_probs(&mut probs).map_err(core_err)?;
            pi.write_log_probs(&mut logs).map_err(core_err)?;
            let mut row = vec![0.0f32; a];
            for x in 0..s {
                let p_x = &probs[x * a..(x + 1) * a];
                let sum: f32 = p_x.iter().sum();
                prop_assert!((sum - 1.0).abs() <= 1e-5, "eta {eta}, state {x}: sum {sum}, {p_x:?}");
                prop_assert!(p_x.iter().all(|p| p.is_finite() && (0.0..=1.0 + 1e-6).contains(p)));
                // The best action is at least as likely as the uniform share.
                let best = solve_argmax(&q[x * a..(x + 1) * a]);
                prop_assert!(p_x[best] >= 1.0 / a as f32 - 1e-6);
                pi.write_state_probs(x, &mut row).map_err(core_err)?;
                prop_assert_eq!(row.as_slice(), p_x);
                for b in 0..a {
                    let l = pi.log_prob(x, b).expect("in range");
                    prop_assert!(l.is_finite() && l <= 1e-6, "log L({x},{b}) = {l}");
                    prop_assert_eq!(l, logs[x * a + b]);
                }
            }
            prop_assert!(logs.iter().all(|l| l.is_finite()));
            // The likelihood of a demonstration and its Q gradient are finite, and each
            // demonstrated state's gradient row sums to zero (softmax).
            let pairs: Vec<Pair> = demo
                .iter()
                .map(|&(x, b)| Pair { state: x % s as StateId, action: b % a as u8 })
                .collect();
            let run_end: Vec<u32> = (1..=(s * a) as u32).collect();
            let next = vec![0u16; s * a];
            let prob = vec![1.0f32; s * a];
            let t = Transitions::new_checked(s, a, &run_end, &next, &prob).map_err(core_err)?;
            let mdp = Mdp::new_checked(t, 0.5).map_err(core_err)?;
            let demo = Demonstration::new_checked(&mdp, &pairs).map_err(core_err)?;
            let ll = pi.log_likelihood(&demo).map_err(core_err)?;
            prop_assert!(ll.is_finite() && ll <= 1e-5 * pairs.len() as f32, "loglik {ll}");
            let mut g = vec![0.0f32; s * a];
            pi.dloglik_dq(&demo, &mut g).map_err(core_err)?;
            prop_assert!(g.iter().all(|v| v.is_finite()));
            for x in 0..s {
                let sum: f32 = g[x * a..(x + 1) * a].iter().sum();
                let count = pairs.iter().filter(|p| p.state as usize == x).count() as f32;
                prop_assert!(sum.abs() <= 1e-5 * eta.max(1.0) * count.max(1.0) * a as f32,
                    "state {x}: dL/dQ row sums to {sum}");
            }
        }
    }
}
