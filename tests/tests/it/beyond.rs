//! Beyond the paper: the GMRF prior's gradient against finite differences (proptest), the
//! prior in PolicyWalk's acceptance against the exact enumerated posterior, the expected
//! value difference by hand, the smooth reward, the criteria and priors on the command line,
//! and `experiment compare`: a reduced run, and shards merged equal to one run.

use std::path::Path;

use active_irl::metrics::ValueDifference;
use active_irl::priors::{GraphSource, PriorSpec, PriorStorage};
use active_irl::solving::OptimalSolution;
use active_irl_core::sampler::{PolicyWalk, SampleSink, WalkOptions, WalkStep};
use active_irl_core::summary::PosteriorSummary;
use active_irl_core::{
    BoxPrior, Demonstration, GmrfPrior, Likelihood, LogPosterior, Mdp, Neighbours, Prior, Reward,
    RewardKind, SolveOptions, Tabular, TabularLikelihood, Transitions,
};
use active_irl_tests::strategies::{config, random_mdp};
use active_irl_tests::{
    WorkspaceBuffers, assert_input_error, load_vector, quadratic_files, run_cli, run_ok, temp_dir,
};
use proptest::prelude::*;
use rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;
use serde_json::Value;

/// The CSR neighbour lists of the states an MDP links.
fn linked(t: &Transitions<'_>) -> (Vec<u32>, Vec<u16>) {
    let s = t.num_states();
    let (mut ends, mut nb) = (vec![0u32; s], vec![0u16; s * s]);
    let k = Neighbours::from_transitions(t, &mut ends, &mut nb).unwrap();
    nb.truncate(k);
    (ends, nb)
}

proptest! {
    #![proptest_config(config(64))]

    /// `d ln P / d theta` of the GMRF against central differences of `ln P`, on the graph of
    /// a random MDP, at a random point inside the box. `ln P` is quadratic, so the central
    /// difference is exact up to the rounding of `ln P` itself.
    #[test]
    fn gmrf_gradient_matches_finite_differences(
        m in random_mdp(1),
        strength in 0.0f32..10.0,
        raw in prop::collection::vec(-0.9f32..0.9, 6),
    ) {
        let mdp = m.mdp();
        let s = mdp.num_states();
        let (ends, nb) = linked(mdp.transitions());
        let graph = Neighbours::new_checked(&ends, &nb).unwrap();
        let prior = GmrfPrior::new_checked(BoxPrior::uniform(-1.0, 1.0).unwrap(), strength, graph)
            .unwrap();
        prior.check_params(s).unwrap();
        let theta = &raw[..s];
        let mut grad = vec![0.0f32; s];
        prior.add_gradient(theta, &mut grad);
        let h = 0.05f32;
        let scale = prior.log_density(theta).abs().max(1.0);
        for i in 0..s {
            let (mut up, mut down) = (theta.to_vec(), theta.to_vec());
            up[i] += h;
            down[i] -= h;
            let fd = (prior.log_density(&up) as f64 - prior.log_density(&down) as f64)
                / (2.0 * h as f64);
            let tol = 1e-3 * (1.0 + grad[i].abs() as f64)
                + 8.0 * f32::EPSILON as f64 * (scale as f64 + 4.0 * strength as f64) / h as f64;
            prop_assert!(
                (fd - grad[i] as f64).abs() <= tol,
                "state {}: finite difference {} against gradient {} (tolerance {})",
                i, fd, grad[i], tol
            );
        }
    }
}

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

/// The GMRF's energy by hand, in f64: `sum over edges (r_i - r_j)^2`.
fn energy(ends: &[u32], nb: &[u16], theta: &[f64]) -> f64 {
    let mut e = 0.0;
    let mut start = 0usize;
    for (i, &end) in ends.iter().enumerate() {
        for &j in &nb[start..end as usize] {
            if (j as usize) > i {
                e += (theta[i] - theta[j as usize]).powi(2);
            }
        }
        start = end as usize;
    }
    e
}

/// PolicyWalk with the GMRF prior samples the exact posterior `L(D | r) P(r)` on its grid:
/// the tiny MDP of `posterior_tiny3` (3 states, every pair linked), the rewards on the grid
/// `{-1, -0.5, ..., 1}^3`, `lambda = 1`. The exact posterior is enumerated over the 125 points
/// with the prior computed by hand; the chain's mean reward and mean squared neighbour
/// differences must match it, and must not match the box prior's (the test would catch a
/// walk that ignored the prior).
#[test]
fn policy_walk_with_the_gmrf_matches_the_exact_posterior() {
    let v = load_vector("posterior_tiny3");
    let mdp = v.mdp.mdp().unwrap();
    let (s, a) = (mdp.num_states(), mdp.num_actions());
    let demo = Demonstration::new_checked(&mdp, &v.demo).unwrap();
    let problem = TabularLikelihood::new_checked(mdp, Tabular::new(RewardKind::State, s, a), v.eta)
        .unwrap()
        .with_options(
            SolveOptions {
                tolerance: 1e-6,
                max_iterations: 100_000,
            },
            SolveOptions::DEFAULT,
        )
        .unwrap();
    let (ends, nb) = linked(mdp.transitions());
    assert_eq!(nb.len(), 6, "every pair of the 3 states is linked");
    let strength = 1.0f32;
    let graph = Neighbours::new_checked(&ends, &nb).unwrap();
    let prior =
        GmrfPrior::new_checked(BoxPrior::uniform(-1.0, 1.0).unwrap(), strength, graph).unwrap();
    // The exact posteriors (GMRF and box) by enumeration.
    let step = 0.5f32;
    let mut b = WorkspaceBuffers::new(s, a);
    let mut ws = b.view(s, a);
    let mut points = Vec::new();
    for k in 0..125usize {
        let theta: Vec<f32> = (0..s)
            .map(|i| -1.0 + step * ((k / 5usize.pow((s - 1 - i) as u32)) % 5) as f32)
            .collect();
        problem.solve(&theta, &mut ws).unwrap();
        let ll = problem.log_likelihood(&ws, &demo).unwrap() as f64;
        let t64: Vec<f64> = theta.iter().map(|&t| t as f64).collect();
        let lp = -(strength as f64) * energy(&ends, &nb, &t64);
        points.push((t64, ll, lp));
    }
    let moments = |with_prior: bool| {
        let logw: Vec<f64> = points
            .iter()
            .map(|(_, ll, lp)| ll + if with_prior { *lp } else { 0.0 })
            .collect();
        let top = logw.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        let w: Vec<f64> = logw.iter().map(|l| (l - top).exp()).collect();
        let total: f64 = w.iter().sum();
        let mean: Vec<f64> = (0..s)
            .map(|i| {
                w.iter()
                    .zip(&points)
                    .map(|(wi, p)| wi * p.0[i])
                    .sum::<f64>()
                    / total
            })
            .collect();
        let sq = w
            .iter()
            .zip(&points)
            .map(|(wi, p)| wi * energy(&ends, &nb, &p.0))
            .sum::<f64>()
            / total;
        (mean, sq)
    };
    let (exact_mean, exact_sq) = moments(true);
    let (box_mean, box_sq) = moments(false);
    // The box posterior of the enumeration is the vector's.
    for (got, want) in box_mean.iter().zip(v.expected("posterior_mean_reward")) {
        assert!((got - want).abs() < 1e-4, "box posterior {got} vs {want}");
    }
    let gap = exact_mean
        .iter()
        .zip(&box_mean)
        .map(|(g, b)| (g - b).abs())
        .fold(0.0, f64::max);
    assert!(gap > 0.15, "the prior moves the mean reward by {gap}");
    assert!(
        box_sq - exact_sq > 0.5,
        "the prior shrinks the differences: {box_sq} vs {exact_sq}"
    );
    // The chain.
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(11);
    let mut theta = vec![0.0f32; s];
    let mut proposal_theta = vec![0.0; s];
    let (mut b1, mut b2) = (WorkspaceBuffers::new(s, a), WorkspaceBuffers::new(s, a));
    let (mut current, mut proposal) = (b1.view(s, a), b2.view(s, a));
    let posterior = LogPosterior::new_checked(&problem, &prior, demo).unwrap();
    let mut walk = PolicyWalk::new_checked(
        posterior,
        WalkStep::Uniform(step),
        &mut current,
        &mut proposal,
        &mut theta,
        &mut proposal_theta,
    )
    .unwrap();
    let steps = 100_000;
    let mut buf = vec![0.0; PosteriorSummary::required_len(s, a, 10, s)];
    let mut summary = PosteriorSummary::new_checked(s, a, 10, s, &mut buf).unwrap();
    let mut thetas = vec![0.0f32; steps * s];
    let options = WalkOptions {
        step: WalkStep::Uniform(step),
        burn_in: 1000,
        thinning: 1,
    };
    walk.sample(
        &mut rng,
        options,
        steps,
        &mut SampleSink::new(&mut summary).with_thetas(&mut thetas),
        &mut (),
    )
    .unwrap();
    let mut mean = vec![0.0f32; s];
    summary.mean_reward(&mut mean).unwrap();
    // The recommended tolerance of the vector at 100,000 steps (the GMRF's posterior is
    // narrower than the box's, so it is conservative here).
    for (i, (&got, want)) in mean.iter().zip(&exact_mean).enumerate() {
        assert!(
            (got as f64 - want).abs() < 0.0464,
            "state {i}: chain {got} vs exact {want} (box {})",
            box_mean[i]
        );
    }
    let chain_sq = thetas
        .chunks_exact(s)
        .map(|t| energy(&ends, &nb, &t.iter().map(|&x| x as f64).collect::<Vec<_>>()))
        .sum::<f64>()
        / steps as f64;
    assert!(
        (chain_sq - exact_sq).abs() < 0.1,
        "mean energy: chain {chain_sq} vs exact {exact_sq} (box {box_sq})"
    );
}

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

#[test]
fn gen_smooth_writes_a_reward_in_the_unit_interval() {
    let out = run_ok(&[
        "gen",
        "gridworld",
        "--width",
        "6",
        "--height",
        "5",
        "--reward",
        "smooth",
        "--seed",
        "4",
    ]);
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    let r: Vec<f64> = v["reward"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert_eq!(r.len(), 30);
    let lo = r.iter().cloned().fold(f64::INFINITY, f64::min);
    let hi = r.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    assert_eq!((lo, hi), (0.0, 1.0));
    let again = run_ok(&[
        "gen",
        "gridworld",
        "--width",
        "6",
        "--height",
        "5",
        "--reward",
        "smooth",
        "--seed",
        "4",
    ]);
    assert_eq!(out.stdout, again.stdout, "seeded");
}

/// Writes a smooth 4 x 4 grid-world and a demonstration of its greedy policy.
fn smooth_files(dir: &Path) -> (String, String) {
    let mdp = dir.join("grid.mdp.json");
    let out = run_ok(&[
        "gen",
        "gridworld",
        "--width",
        "4",
        "--height",
        "4",
        "--reward",
        "smooth",
        "--seed",
        "2",
    ]);
    std::fs::write(&mdp, &out.stdout).unwrap();
    let demo = dir.join("demo.csv");
    std::fs::write(&demo, "state,action\n0,E\n5,N\n10,W\n15,S\n").unwrap();
    (
        mdp.to_str().unwrap().to_string(),
        demo.to_str().unwrap().to_string(),
    )
}

#[test]
fn every_criterion_and_prior_runs_in_active() {
    let dir = temp_dir("beyond-active");
    let (mdp, demo) = smooth_files(&dir);
    let (mdp, demo) = (mdp.as_str(), demo.as_str());
    for (k, criterion) in [
        "entropy",
        "information-gain",
        "var",
        "variance",
        "random",
        "fresh",
    ]
    .iter()
    .enumerate()
    {
        for prior in [
            &["--prior", "box"][..],
            &["--prior", "gmrf", "--strength", "2"][..],
        ] {
            let answers = dir.join(format!("answers-{k}-{}.csv", prior.len()));
            let mut args = vec![
                "active",
                mdp,
                "--demo",
                demo,
                "--algorithm",
                "2",
                "--iterations",
                "2",
                "--queries-per-iter",
                "2",
                "--samples",
                "10",
                "--target",
                mdp,
                "--strategy",
                criterion,
                "--proposal",
                "truncated-gaussian",
                "--radius",
                "0.05",
                "--json",
                "--out",
            ];
            let answers = answers.to_str().unwrap().to_string();
            args.push(&answers);
            args.extend_from_slice(prior);
            let out = run_ok(&args);
            let v: Value = serde_json::from_slice(&out.stdout).unwrap();
            assert_eq!(v["demo_size"], 8, "{criterion} {prior:?}");
            let asked: Vec<u64> = v["iterations"]
                .as_array()
                .unwrap()
                .iter()
                .flat_map(|it| it["queries"].as_array().unwrap().clone())
                .map(|q| q.as_u64().unwrap())
                .collect();
            assert!(asked.iter().all(|&q| q < 16));
            if *criterion == "fresh" {
                assert!(
                    asked.iter().all(|q| ![0, 5, 10, 15].contains(q)),
                    "fresh asks only states without a pair: {asked:?}"
                );
            }
        }
    }
}

#[test]
fn priors_on_map_posterior_and_query() {
    let dir = temp_dir("beyond-priors");
    let (mdp, demo) = smooth_files(&dir);
    let (mdp, demo) = (mdp.as_str(), demo.as_str());
    let map = |prior: &[&str]| -> Vec<f64> {
        let mut args = vec!["map", mdp, demo, "--eta", "5", "--bounds", "0,1", "--json"];
        args.extend_from_slice(prior);
        let v: Value = serde_json::from_slice(&run_ok(&args).stdout).unwrap();
        v["reward"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect()
    };
    let spread = |r: &[f64]| {
        let m = r.iter().sum::<f64>() / r.len() as f64;
        r.iter().map(|x| (x - m).powi(2)).sum::<f64>()
    };
    let plain = map(&[]);
    let smooth = map(&["--prior", "gmrf", "--strength", "20"]);
    assert!(
        spread(&smooth) < 0.5 * spread(&plain),
        "a strong GMRF flattens the MAP: {} vs {}",
        spread(&smooth),
        spread(&plain)
    );
    let gaussian = map(&[
        "--prior",
        "gaussian",
        "--prior-mean",
        "0.5",
        "--prior-std",
        "0.01",
    ]);
    assert!(
        gaussian.iter().all(|r| (r - 0.5).abs() < 0.05),
        "{gaussian:?}"
    );
    for command in ["posterior", "query"] {
        let mut args = vec![
            command,
            mdp,
            demo,
            "--method",
            "local",
            "--eta",
            "5",
            "--bounds",
            "0,1",
            "--samples",
            "10",
            "--seed",
            "1",
            "--prior",
            "gmrf",
            "--proposal",
            "truncated-gaussian",
            "--radius",
            "0.05",
            "--json",
        ];
        if command == "query" {
            args.extend_from_slice(&["--count", "2"]);
        }
        let v: Value = serde_json::from_slice(&run_ok(&args).stdout).unwrap();
        assert_eq!(v["entropy"].as_array().unwrap().len(), 16, "{command}");
    }
}

#[test]
fn prior_and_criterion_flags_are_checked() {
    let dir = temp_dir("beyond-bad-flags");
    let (mdp, demo) = smooth_files(&dir);
    let (mdp, demo) = (mdp.as_str(), demo.as_str());
    let (line, _) = quadratic_files(&dir);
    let line = line.as_str();
    let answers = dir.join("answers.csv");
    let answers = answers.to_str().unwrap();
    let cases: &[(&[&str], &[&str])] = &[
        (
            &[
                "map",
                mdp,
                demo,
                "--eta",
                "5",
                "--bounds",
                "0,1",
                "--strength",
                "1",
            ],
            &["--strength", "--prior gmrf"],
        ),
        (
            &[
                "map",
                mdp,
                demo,
                "--eta",
                "5",
                "--bounds",
                "0,1",
                "--prior",
                "gmrf",
                "--strength",
                "-1",
            ],
            &["--strength"],
        ),
        (
            &[
                "map",
                mdp,
                demo,
                "--eta",
                "5",
                "--bounds",
                "0,1",
                "--prior",
                "gaussian",
                "--prior-std",
                "0",
            ],
            &["--prior-std"],
        ),
        (
            &[
                "map",
                mdp,
                demo,
                "--eta",
                "5",
                "--bounds",
                "0,1",
                "--prior",
                "gaussian",
                "--prior-mean",
                "1,2",
            ],
            &["--prior-mean", "16"],
        ),
        (
            &[
                "active",
                mdp,
                "--algorithm",
                "2",
                "--target",
                mdp,
                "--out",
                answers,
                "--strategy",
                "var",
                "--alpha",
                "1.5",
            ],
            &["--alpha"],
        ),
        (
            &[
                "active",
                line,
                "--algorithm",
                "2",
                "--target",
                line,
                "--out",
                answers,
                "--model",
                "quadratic",
                "--prior",
                "gmrf",
            ],
            &["--prior gmrf", "tabular"],
        ),
    ];
    for (args, fragments) in cases {
        let out = run_cli(args);
        assert_input_error(&out, &format!("{args:?}"), fragments);
    }
    assert!(
        !answers_written(answers),
        "no answer file before the flags are checked"
    );
}

fn answers_written(path: &str) -> bool {
    std::fs::read_to_string(path).is_ok_and(|t| t.lines().count() > 1)
}

/// A reduced comparison: 3 trials on a 4 x 4 grid, every criterion.
fn compare_args(out: &str) -> Vec<String> {
    [
        "experiment",
        "compare",
        "--size",
        "4",
        "--trials",
        "3",
        "--initial",
        "4",
        "--max-pairs",
        "12",
        "--samples",
        "6",
        "--bootstrap",
        "50",
        "--prior",
        "gmrf",
        "--strength",
        "2",
        "--out",
        out,
    ]
    .iter()
    .map(|s| s.to_string())
    .collect()
}

fn read(dir: &Path, name: &str) -> Vec<u8> {
    std::fs::read(dir.join(name)).unwrap_or_else(|e| panic!("{name}: {e}"))
}

#[test]
fn compare_runs_every_criterion_on_the_same_trials() {
    let dir = temp_dir("experiment-compare");
    let out = dir.join("full");
    let text = String::from_utf8(run_ok(&compare_args(out.to_str().unwrap())).stdout).unwrap();
    assert!(text.contains("pairs over random's"), "{text}");
    let csv = String::from_utf8(read(&out, "curve.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(
        lines.next(),
        Some("criterion,demo_size,mean_error,std_error,mean_evd,trials")
    );
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    // Sizes 4, 6, ..., 12: five per criterion.
    assert_eq!(rows.len(), 6 * 5);
    for r in &rows {
        let (err, evd): (f64, f64) = (r[2].parse().unwrap(), r[4].parse().unwrap());
        assert!((0.0..=1.0).contains(&err) && evd >= -1e-4, "{r:?}");
        assert_eq!(r[5], "3");
    }
    // The same trials: every criterion starts from the same error at the initial size.
    let first: Vec<&str> = rows.iter().filter(|r| r[1] == "4").map(|r| r[2]).collect();
    assert!(first.windows(2).all(|w| w[0] == w[1]), "{first:?}");
    let s: Value = serde_json::from_slice(&read(&out, "summary.json")).unwrap();
    assert!(
        s.get("wall_seconds").is_none(),
        "no wall time: a merge must equal one run"
    );
    let random = &s["criteria"]["random"]["pairs_ratio_to_random"];
    for (_, x) in random.as_object().unwrap() {
        if !x["ratio"].is_null() {
            assert_eq!(x["ratio"], 1.0);
        }
    }
    for c in [
        "entropy",
        "information-gain",
        "var",
        "variance",
        "random",
        "fresh",
    ] {
        assert!(s["criteria"][c]["mdp_solves"].as_u64().unwrap() > 0, "{c}");
    }
    let svg = String::from_utf8(read(&out, "compare.svg")).unwrap();
    assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
}

/// `--shard K/N` and `experiment merge` give byte for byte the files of one run (one shard
/// on one thread, the other on two).
#[test]
fn shards_merged_equal_one_run() {
    let dir = temp_dir("experiment-compare-shards");
    let (full, shards) = (dir.join("full"), dir.join("shards"));
    run_ok(&compare_args(full.to_str().unwrap()));
    for (k, threads) in [(0, "1"), (1, "2")] {
        let mut args = compare_args(shards.to_str().unwrap());
        args.extend(["--shard".into(), format!("{k}/2")]);
        let out = active_irl_tests::cli()
            .args(&args)
            .env("RAYON_NUM_THREADS", threads)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    let merged = dir.join("merged");
    let s0 = shards.join("shard-0-of-2.json");
    let s1 = shards.join("shard-1-of-2.json");
    run_ok(&[
        "experiment",
        "merge",
        s1.to_str().unwrap(),
        s0.to_str().unwrap(),
        "--out",
        merged.to_str().unwrap(),
    ]);
    for name in ["curve.csv", "trials.csv", "summary.json", "compare.svg"] {
        assert!(read(&full, name) == read(&merged, name), "{name} differs");
    }
    // A missing shard, a shard twice, and shards of different runs are refused.
    let bad: &[&[&str]] = &[
        &["experiment", "merge", s0.to_str().unwrap()],
        &[
            "experiment",
            "merge",
            s0.to_str().unwrap(),
            s0.to_str().unwrap(),
        ],
    ];
    for args in bad {
        assert_eq!(run_cli(args).status.code(), Some(2), "{args:?}");
    }
    let other = dir.join("other");
    let mut args = compare_args(other.to_str().unwrap());
    args.extend(["--seed".into(), "5".into(), "--shard".into(), "1/2".into()]);
    run_ok(&args);
    let out = run_cli(&[
        "experiment",
        "merge",
        s0.to_str().unwrap(),
        other.join("shard-1-of-2.json").to_str().unwrap(),
    ]);
    assert_input_error(&out, "merge of two runs", &["settings"]);
}

/// `query --strategy`: every criterion through the command line, with both samplers. The
/// states are distinct and inside the grid, the scores are the criterion's (one per state,
/// non-negative for the information gain, the variance and the value at risk), `fresh` asks
/// only states without a pair, `entropy` is the default, and each run is seeded.
#[test]
fn every_criterion_runs_in_query() {
    let dir = temp_dir("beyond-query");
    let (mdp, demo) = smooth_files(&dir);
    let (mdp, demo) = (mdp.as_str(), demo.as_str());
    let query = |method: &str, extra: &[&str]| -> Value {
        let mut args = vec![
            "query",
            mdp,
            demo,
            "--count",
            "3",
            "--method",
            method,
            "--eta",
            "5",
            "--bounds",
            "0,1",
            "--samples",
            "12",
            "--burn-in",
            "40",
            "--seed",
            "3",
            "--prior",
            "gmrf",
            "--strength",
            "2",
            "--json",
        ];
        args.extend_from_slice(extra);
        serde_json::from_slice(&run_ok(&args).stdout).unwrap()
    };
    for method in ["local", "mcmc"] {
        let default = query(method, &[]);
        assert_eq!(default["strategy"], "entropy");
        for criterion in [
            "entropy",
            "information-gain",
            "var",
            "variance",
            "random",
            "fresh",
        ] {
            let v = query(method, &["--strategy", criterion]);
            let what = format!("{method} {criterion}");
            assert_eq!(v["strategy"], criterion, "{what}");
            let states: Vec<u64> = v["states"]
                .as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_u64().unwrap())
                .collect();
            let mut distinct = states.clone();
            distinct.sort();
            distinct.dedup();
            assert_eq!(distinct.len(), 3, "{what}: {states:?}");
            assert!(states.iter().all(|&x| x < 16), "{what}: {states:?}");
            let scores: Vec<f64> = v["scores"]
                .as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_f64().unwrap())
                .collect();
            assert_eq!(scores.len(), 16, "{what}");
            if ["information-gain", "var", "variance"].contains(&criterion) {
                assert!(scores.iter().all(|&x| x >= -1e-6), "{what}: {scores:?}");
                // The states of largest score, ties to the lowest index.
                let best = scores.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
                assert_eq!(scores[states[0] as usize], best, "{what}: {scores:?}");
            }
            if criterion == "entropy" {
                assert_eq!(v["states"], default["states"], "{what}: the default");
                assert_eq!(v["scores"], v["entropy"], "{what}: Hbar");
            }
            if criterion == "fresh" {
                assert!(
                    states.iter().all(|q| ![0, 5, 10, 15].contains(q)),
                    "{what}: {states:?}"
                );
                for (x, &score) in scores.iter().enumerate() {
                    let asked = [0, 5, 10, 15].contains(&x);
                    assert_eq!(score, if asked { 0.0 } else { 1.0 }, "{what}: state {x}");
                }
            }
            assert_eq!(
                v,
                query(method, &["--strategy", criterion]),
                "{what}: seeded"
            );
        }
    }
}

/// `active --target` reports the expected value difference beside the policy error: at
/// every iteration (non-negative, 0 with the policy error 0 of an optimal policy), and the
/// final one is the last iteration's; without a target it is null.
#[test]
fn active_reports_the_expected_value_difference() {
    let dir = temp_dir("beyond-active-evd");
    let (mdp, demo) = smooth_files(&dir);
    let (mdp, demo) = (mdp.as_str(), demo.as_str());
    let answers = dir.join("answers.csv");
    let answers = answers.to_str().unwrap();
    let base = [
        "active",
        mdp,
        "--demo",
        demo,
        "--algorithm",
        "2",
        "--iterations",
        "3",
        "--queries-per-iter",
        "2",
        "--samples",
        "8",
        "--target",
        mdp,
        "--out",
        answers,
    ];
    let mut args = base.to_vec();
    args.push("--json");
    let v: Value = serde_json::from_slice(&run_ok(&args).stdout).unwrap();
    let iterations = v["iterations"].as_array().unwrap();
    assert_eq!(iterations.len(), 3);
    for it in iterations {
        let evd = it["evd"].as_f64().unwrap();
        let error = it["policy_error"].as_f64().unwrap();
        assert!(evd >= -1e-5, "{it}");
        if error == 0.0 {
            assert!(evd.abs() < 1e-5, "{it}");
        }
    }
    assert_eq!(v["evd"], iterations[2]["evd"]);
    let answers = dir.join("answers-text.csv");
    let mut args = base.to_vec();
    let last = args.len() - 1;
    args[last] = answers.to_str().unwrap();
    let text = String::from_utf8(run_ok(&args).stdout).unwrap();
    assert!(text.contains("final expected value difference"), "{text}");
    assert!(text.contains(", EVD "), "{text}");
}

/// The experiments report the EVD too, and take the prior: the paper's grid-world with the
/// general reward and a GMRF prior.
#[test]
fn gridworld_experiment_takes_the_prior_and_reports_the_evd() {
    let dir = temp_dir("beyond-gridworld");
    let text = String::from_utf8(
        run_ok(&[
            "experiment",
            "gridworld",
            "--reward",
            "general",
            "--prior",
            "gmrf",
            "--strength",
            "3",
            "--size",
            "4",
            "--trials",
            "2",
            "--samples",
            "5",
            "--queries-per-iter",
            "4",
            "--max-pairs",
            "14",
            "--out",
            dir.to_str().unwrap(),
        ])
        .stdout,
    )
    .unwrap();
    assert!(
        text.contains("expected value difference at 14 pairs"),
        "{text}"
    );
    let s: Value = serde_json::from_slice(&read(&dir, "summary.json")).unwrap();
    assert_eq!(s["settings"]["prior"]["kind"], "gmrf");
    assert_eq!(s["settings"]["strategy"], "entropy");
    for w in ["active", "random"] {
        assert!(s["final_evd"][w].as_f64().unwrap() >= -1e-5, "{w}");
    }
    // Another criterion as the active arm; random stays the same (the same trials).
    let other = temp_dir("beyond-gridworld-var");
    let text = String::from_utf8(
        run_ok(&[
            "experiment",
            "gridworld",
            "--reward",
            "general",
            "--prior",
            "gmrf",
            "--strength",
            "3",
            "--strategy",
            "var",
            "--size",
            "4",
            "--trials",
            "2",
            "--samples",
            "5",
            "--queries-per-iter",
            "4",
            "--max-pairs",
            "14",
            "--out",
            other.to_str().unwrap(),
        ])
        .stdout,
    )
    .unwrap();
    assert!(text.contains("--strategy var"), "{text}");
    let t: Value = serde_json::from_slice(&read(&other, "summary.json")).unwrap();
    assert_eq!(t["settings"]["strategy"], "var");
    assert_eq!(t["final_error"]["random"], s["final_error"]["random"]);
    // The goal reward's loop is the paper's entropy.
    let out = run_cli(&[
        "experiment",
        "gridworld",
        "--strategy",
        "fresh",
        "--out",
        other.to_str().unwrap(),
    ]);
    assert_input_error(&out, "goal with --strategy", &["--strategy"]);
}

/// Wrong criterion, prior and harness flags: exit code 2 with the flag named, before any
/// work.
#[test]
fn query_and_harness_flags_are_checked() {
    let dir = temp_dir("beyond-bad-harness");
    let (mdp, demo) = smooth_files(&dir);
    let (mdp, demo) = (mdp.as_str(), demo.as_str());
    let out = dir.join("out");
    let out = out.to_str().unwrap();
    let q = [
        "query",
        mdp,
        demo,
        "--count",
        "2",
        "--eta",
        "5",
        "--bounds",
        "0,1",
        "--samples",
        "5",
        "--seed",
        "1",
    ];
    let with = |base: &[&str], extra: &[&str]| -> Vec<String> {
        base.iter().chain(extra).map(|s| s.to_string()).collect()
    };
    let c = [
        "experiment",
        "compare",
        "--size",
        "3",
        "--trials",
        "1",
        "--max-pairs",
        "6",
        "--initial",
        "2",
        "--samples",
        "2",
        "--out",
        out,
    ];
    let cases: Vec<(Vec<String>, &[&str])> = vec![
        (with(&q, &["--strategy", "entropic"]), &["--strategy"]),
        (
            with(&q, &["--strategy", "var", "--alpha", "0"]),
            &["--alpha"],
        ),
        (
            with(&q, &["--prior", "gmrf", "--strength", "nan"]),
            &["--strength"],
        ),
        (
            with(&q, &["--prior", "gaussian", "--prior-std", "1,2"]),
            &["--prior-std", "16"],
        ),
        (
            with(&c, &["--criteria", "entropy,entropy"]),
            &["--criteria", "twice"],
        ),
        (with(&c, &["--criteria", "bald"]), &["--criteria"]),
        (with(&c, &["--spread", "0"]), &["--spread"]),
        (with(&c, &["--shard", "2/2"]), &["--shard"]),
        (
            with(&c, &["--prior", "box", "--strength", "1"]),
            &["--strength"],
        ),
        (with(&c, &["--alpha", "2"]), &["--alpha"]),
    ];
    for (args, fragments) in &cases {
        let refs: Vec<&str> = args.iter().map(String::as_str).collect();
        assert_input_error(&run_cli(&refs), &format!("{args:?}"), fragments);
    }
    assert!(
        !Path::new(out).exists(),
        "nothing written before the flags are checked"
    );
}
