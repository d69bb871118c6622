//! The host's prior storage: the GMRF of a grid-world's transitions is the grid's GMRF.

use active_irl::priors::{GraphSource, PriorSpec, PriorStorage};
use active_irl_core::{Prior, Transitions};

/// A grid-world's transitions link exactly its 4-neighbours: the GMRF of an MDP file without
/// a `grid` field is the grid's GMRF when the file is a grid.
#[test]
fn a_grid_worlds_transitions_link_its_four_neighbours() {
    use active_irl_core::worlds::{GridWorld, World};
    let grid = GridWorld::new_checked(4, 3, 0.1).unwrap();
    let (s, a) = (grid.num_states(), grid.num_actions());
    let mut run_end = vec![0u32; s * a];
    let (mut next, mut prob) = (
        vec![0u16; grid.max_nonzeros()],
        vec![0.0f32; grid.max_nonzeros()],
    );
    let nnz = grid.build(&mut run_end, &mut next, &mut prob).unwrap();
    let t = Transitions::new_checked(s, a, &run_end, &next[..nnz], &prob[..nnz]).unwrap();
    let (lo, hi) = (vec![0.0; s], vec![1.0; s]);
    let spec = PriorSpec::Gmrf { strength: 1.0 };
    let by_grid = PriorStorage::new(
        &spec,
        &lo,
        &hi,
        GraphSource::Grid {
            width: 4,
            height: 3,
        },
    )
    .unwrap();
    let by_links = PriorStorage::new(&spec, &lo, &hi, GraphSource::Transitions(t)).unwrap();
    assert_eq!(by_grid.edges(), 3 * 3 + 4 * 2);
    assert_eq!(by_links.edges(), by_grid.edges());
    let theta: Vec<f32> = (0..s).map(|x| ((x * 7) % 5) as f32 / 5.0).collect();
    let (pg, pl) = (by_grid.prior().unwrap(), by_links.prior().unwrap());
    assert!((pg.log_density(&theta) - pl.log_density(&theta)).abs() < 1e-5);
}
