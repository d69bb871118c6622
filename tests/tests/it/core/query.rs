//! The query selections among the askable states: never another state, fewer when fewer
//! are askable, and the plain selections' draws when every state is.

use active_irl_core::query::{
    Criterion, Random, Strategy, count_askable, select_top, select_top_among, top_states_among,
    zero_scores,
};
use rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

/// The selections among the askable states never pick another, ask fewer when fewer
/// are askable (none when none is), and, with every state askable, draw exactly what the
/// plain selections draw.
#[test]
fn selections_skip_the_states_left_out() {
    let flat = [0.0f32; 8];
    let peaked = [0.1f32, 0.9, 0.5, 0.9, 0.2, 0.0, 0.3, 0.9];
    let askable = |x: usize| !x.is_multiple_of(3); // 1, 2, 4, 5, 7
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(4);
    for _ in 0..200 {
        for scores in [&flat, &peaked] {
            let mut out = [99; 3];
            assert_eq!(select_top_among(scores, askable, &mut out, &mut rng), Ok(3));
            assert!(out.iter().all(|&x| askable(x as usize)), "{out:?}");
            assert_eq!(
                Random.select_among(scores, askable, &mut out, &mut rng),
                Ok(3)
            );
            assert!(out.iter().all(|&x| askable(x as usize)), "{out:?}");
        }
        let mut out = [99; 7];
        assert_eq!(
            select_top_among(&peaked, askable, &mut out, &mut rng),
            Ok(5)
        );
        assert_eq!(
            Strategy::Random.select_among(&flat, askable, &mut out, &mut rng),
            Ok(5)
        );
        let mut five = [out[0], out[1], out[2], out[3], out[4]];
        five.sort_unstable();
        assert_eq!(five, [1, 2, 4, 5, 7]);
    }
    let mut out = [0; 2];
    assert_eq!(top_states_among(&peaked, askable, &mut out), 2);
    assert_eq!(
        out,
        [1, 7],
        "the largest askable, lowest first (3 is left out)"
    );
    assert_eq!(
        select_top_among(&flat, |_| false, &mut out, &mut rng),
        Ok(0)
    );
    assert_eq!(
        Random.select_among(&flat, |_| false, &mut out, &mut rng),
        Ok(0)
    );

    // Every state askable: the same draws as the plain selections.
    let (mut a, mut b) = (
        Xoshiro256PlusPlus::seed_from_u64(9),
        Xoshiro256PlusPlus::seed_from_u64(9),
    );
    for _ in 0..100 {
        let (mut x, mut y) = ([0; 3], [0; 3]);
        select_top(&flat, &mut x, &mut a).unwrap();
        assert_eq!(select_top_among(&flat, |_| true, &mut y, &mut b), Ok(3));
        assert_eq!(x, y);
        Random.select(&flat, &mut x, &mut a).unwrap();
        assert_eq!(Random.select_among(&flat, |_| true, &mut y, &mut b), Ok(3));
        assert_eq!(x, y);
    }
}

#[test]
fn zero_scores_clears_the_uninformative_states() {
    let mut scores = [1.0f32, 2.0, 3.0];
    zero_scores(&mut scores, |x| x == 1);
    assert_eq!(scores, [1.0, 0.0, 3.0]);
    assert_eq!(count_askable(3, |x| x != 1), 2);
}
