//! The host's expected value difference (`metrics::ValueDifference`), by hand.

use active_irl::metrics::ValueDifference;
use active_irl::solving::OptimalSolution;
use active_irl_core::{Mdp, Reward, Transitions};

/// The EVD by hand: two states, `stay` or `move` (deterministic), reward `[0, 1]`,
/// `gamma = 0.5`. `V* = [1, 2]` (move to state 1, then stay); always staying gives
/// `V = [0, 2]`: EVD `(1 + 0) / 2 = 0.5`. The optimal policy's EVD is 0.
#[test]
fn expected_value_difference_by_hand() {
    let run_end = [1u32, 2, 3, 4];
    let next = [0u16, 1, 1, 0];
    let prob = [1.0f32; 4];
    let t = Transitions::new_checked(2, 2, &run_end, &next, &prob).unwrap();
    let mdp = Mdp::new_checked(t, 0.5).unwrap();
    let r = [0.0f32, 1.0];
    let reward = Reward::state(&mdp, &r).unwrap();
    let optimal = OptimalSolution::solve(&mdp, reward).unwrap();
    assert_eq!(optimal.policy, vec![1, 0]);
    let mut evd = ValueDifference::new(&mdp, reward, &optimal).unwrap();
    assert!((evd.optimal_values()[0] - 1.0).abs() < 1e-4);
    assert_eq!(evd.evd(&mdp, reward, &optimal.policy).unwrap(), 0.0);
    let stay = evd.evd(&mdp, reward, &[0, 0]).unwrap();
    assert!((stay - 0.5).abs() < 1e-4, "{stay}");
}
