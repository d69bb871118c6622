//! Section 4.1: the 1-D quadratic reward `r(x) = theta1 (x - theta2)^2` on 21 states of
//! `[-1, 1]`, learned by Algorithm 1 (PolicyWalk) from an optimal expert; Figure 3.
//!
//! "Iteration k" is the posterior after `k - 1` queries: iteration 1 is the posterior of the
//! initial demonstration alone. Each iteration runs the chain (carried over from the last
//! iteration, `burn_in` steps then `N` samples `thinning` steps apart), computes `Hbar`,
//! queries its largest state and adds the expert's answer.

use crate::solving::OptimalSolution;
use active_irl_core::StateId;
use std::path::{Path, PathBuf};
use std::time::Instant;

use active_irl_core::active::{Expert, PolicyExpert};
use active_irl_core::worlds::{Line, World};
use active_irl_core::{Mdp, Pair, Quadratic, Reward, RewardModel, Transitions, solve};
use clap::Args;
use plotters::coord::Shift;
use plotters::prelude::*;
use rayon::prelude::*;
use serde_json::{Value, json};

use super::common::{
    at_least, create_out, files_in, plot_error, progress, seconds, trial_seed, write_file,
    write_summary, write_svg,
};
use crate::criteria::CriterionChoice;
use crate::errors::{CliError, Context};
use crate::flags::{check_eta, positive};
use crate::io::{MdpFile, MdpParts};
use crate::learner::{Algorithm, Learner, LearnerError};
use crate::model::ModelChoice;

/// The paper's initial demonstration: `(-1, R), (-0.9, R), (-0.8, R), (0.8, L), (0.9, L),
/// (1.0, L)` (action 0 is left, 1 is right).
pub const INITIAL_DEMO: [(StateId, u8); 6] = [(0, 1), (1, 1), (2, 1), (18, 0), (19, 0), (20, 0)];

/// The true parameters: `r(x) = -(x - 0.15)^2`.
pub const TRUE_THETA: [f32; 2] = [-1.0, 0.15];

/// Flags of `experiment quadratic`.
#[derive(Args, Debug, Clone)]
pub struct QuadraticArgs {
    /// The seed of the first trial (the one drawn in the figure).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Independent trials (one seed each, run in parallel).
    #[arg(long, default_value_t = 1)]
    pub trials: usize,
    /// Iterations per trial (posterior estimates; one query each).
    #[arg(long, default_value_t = 5)]
    pub iterations: usize,
    /// Posterior samples `N` per iteration.
    #[arg(long, default_value_t = 400)]
    pub samples: usize,
    /// PolicyWalk's burn-in steps per iteration.
    #[arg(long, default_value_t = 500)]
    pub burn_in: u32,
    /// PolicyWalk's steps between kept samples.
    #[arg(long, default_value_t = 5)]
    pub thinning: u32,
    /// PolicyWalk's grid step over `theta`.
    #[arg(value_parser = crate::flags::f32_flag, long, default_value_t = 0.05)]
    pub delta: f32,
    /// The learner's confidence `eta` in the expert.
    #[arg(value_parser = crate::flags::f32_flag, long, default_value_t = 500.0)]
    pub eta: f32,
    /// The discount.
    #[arg(value_parser = crate::flags::f32_flag, long, default_value_t = 0.9)]
    pub gamma: f32,
    /// Histogram bins `K` of the entropy criterion.
    #[arg(long, default_value_t = 10)]
    pub bins: usize,
    /// The output folder.
    #[arg(long, default_value = "results/quadratic")]
    pub out: PathBuf,
}

/// One iteration of one trial.
#[derive(Clone, Debug)]
pub struct QuadIteration {
    /// 1-based.
    pub iteration: usize,
    /// The queried state.
    pub query: StateId,
    /// Whether the greedy actions of the mean policy are optimal in every state.
    pub optimal: bool,
    /// The largest `Hbar`.
    pub max_entropy: f32,
    /// MDP solves spent (policy evaluations and full solves).
    pub solves: u32,
    /// PolicyWalk's acceptance rate.
    pub acceptance: f32,
    /// The sampled `theta`s (`N x 2`; kept for the figure's trial only).
    pub samples: Vec<[f32; 2]>,
    /// The mean policy's `pi(x, right)` (kept for the figure's trial only).
    pub mean_right: Vec<f32>,
    /// Its posterior variance.
    pub var_right: Vec<f32>,
    /// `Hbar(x)`.
    pub entropy: Vec<f32>,
}

/// The lower corner of the prior's box over `theta`.
static BOX_LO: [f32; 2] = [-1.0, -1.0];
/// The upper corner of the prior's box.
static BOX_HI: [f32; 2] = [0.0, 1.0];

/// The true reward's `Q*` and its greedy policy (the expert's).
struct Target {
    q: Vec<f32>,
    policy: Vec<u8>,
}

/// The line problem's owned transitions and positions.
struct LineProblem {
    run_end: Vec<u32>,
    next: Vec<u16>,
    prob: Vec<f32>,
    positions: Vec<f32>,
    gamma: f32,
}

impl LineProblem {
    fn new(gamma: f32) -> Result<Self, CliError> {
        let line = Line::paper();
        let n = line.num_states();
        let (mut run_end, mut next, mut prob) = (
            vec![0; n * 2],
            vec![0; line.max_nonzeros()],
            vec![0.0; line.max_nonzeros()],
        );
        let nnz = line
            .build(&mut run_end, &mut next, &mut prob)
            .context("line")?;
        next.truncate(nnz);
        prob.truncate(nnz);
        let mut positions = vec![0.0; n];
        line.positions(&mut positions).context("line")?;
        let problem = LineProblem {
            run_end,
            next,
            prob,
            positions,
            gamma,
        };
        problem.mdp()?;
        Ok(problem)
    }

    fn mdp(&self) -> Result<Mdp<'_>, CliError> {
        let t = Transitions::new_checked(
            self.positions.len(),
            2,
            &self.run_end,
            &self.next,
            &self.prob,
        )
        .context("line")?;
        Mdp::new_checked(t, self.gamma).context("--gamma")
    }

    /// The line as an MDP file: its transitions in the CSR layout (the file's padded
    /// layout left out, so the learner solves on these very rows) and its positions as the
    /// state names (each written in full, so that they read back bit for bit), no reward.
    fn file(&self) -> Result<MdpFile, CliError> {
        let actions = Line::ACTIONS.iter().map(|a| a.to_string()).collect();
        let csr = (self.run_end.clone(), self.next.clone(), self.prob.clone());
        let mut parts = MdpParts::new(self.gamma, actions, self.positions.len(), csr);
        parts.state_names = Some(self.positions.iter().map(|x| format!("{x}")).collect());
        Ok(MdpFile::from_parts("line", parts)?.without_padding())
    }

    /// `Q*` of the true reward and its greedy policy (the expert).
    fn target(&self) -> Result<Target, CliError> {
        let mdp = self.mdp()?;
        let model = Quadratic::new_checked(&self.positions).context("model")?;
        let s = self.positions.len();
        let mut r = vec![0.0; s];
        model.reward(&TRUE_THETA, &mut r);
        let reward = Reward::state(&mdp, &r).context("target")?;
        let OptimalSolution { q, policy, .. } =
            OptimalSolution::solve(&mdp, reward).context("target")?;
        Ok(Target { q, policy })
    }
}

/// The resolved settings of `experiment quadratic`: the flags, checked.
struct Settings<'a> {
    args: &'a QuadraticArgs,
}

impl<'a> Settings<'a> {
    /// Every flag check of `experiment quadratic`.
    fn resolve(args: &'a QuadraticArgs) -> Result<Self, CliError> {
        at_least("--trials", args.trials, 1)?;
        at_least("--iterations", args.iterations, 1)?;
        at_least("--samples", args.samples, 1)?;
        at_least("--bins", args.bins, 1)?;
        positive("--delta", args.delta)?;
        check_eta(args.eta)?;
        Ok(Settings { args })
    }

    /// The seed of trial `t`: `--seed` for the first (the figure's), derived for the others.
    fn seed(&self, t: usize) -> u64 {
        if t == 0 {
            self.args.seed
        } else {
            trial_seed(self.args.seed, t as u64, 0)
        }
    }
}

/// The learner of one trial: Algorithm 1 (PolicyWalk) of the quadratic model under the
/// box prior, with the entropy criterion, on the paper's initial demonstration, from the
/// box centre (on the walk's grid), every random draw seeded with `seed`; it keeps the
/// samples (for the figure).
fn learner(file: &MdpFile, args: &QuadraticArgs, seed: u64) -> Result<Learner, LearnerError> {
    let demo: Vec<Pair> = INITIAL_DEMO
        .iter()
        .map(|&(state, action)| Pair { state, action })
        .collect();
    Learner::builder(file.clone())
        .demo(demo)
        .algorithm(Algorithm::Mcmc)
        .model(ModelChoice::Quadratic)
        .bounds(&[BOX_LO[0], BOX_HI[0], BOX_LO[1], BOX_HI[1]])
        .criterion(CriterionChoice::Entropy)
        .eta(args.eta)
        .samples(args.samples as u32)
        .delta(args.delta)
        .burn_in(args.burn_in)
        .thinning(args.thinning)
        .bins(args.bins)
        .queries(1)
        .seed(seed)
        .start([-0.5, 0.0])
        .keep_samples()
        .build()
}

/// Runs one trial with the learner (Algorithm 1 with the entropy criterion and the optimal
/// expert); `keep` keeps the samples and policies of every iteration for the figure.
fn run_trial(
    file: &MdpFile,
    args: &QuadraticArgs,
    seed: u64,
    target: &Target,
    keep: bool,
) -> Result<Vec<QuadIteration>, CliError> {
    let what = "quadratic trial";
    let within = |e: LearnerError| e.within(what);
    let (s, a) = (file.num_states(), 2usize);
    let mut learner = learner(file, args, seed).map_err(within)?;
    let mut teacher = PolicyExpert::new(&target.policy);
    let mut var = vec![0.0; s * a];
    let mut out = Vec::with_capacity(args.iterations);
    for iteration in 1..=args.iterations {
        let query = learner.ask().map_err(within)?[0];
        let action = teacher.answer(query).context(what)?;
        let Some(report) = learner.tell(query, action).map_err(within)? else {
            break;
        };
        learner.policy_variance(&mut var).map_err(within)?;
        let optimal = solve::policy_error(&target.q, a, learner.policy()).context(what)? == 0.0;
        let posterior = learner.posterior().map_err(within)?;
        let right = |v: &[f32]| v.chunks_exact(2).map(|p| p[1]).collect::<Vec<f32>>();
        let kept = |f: &dyn Fn() -> Vec<f32>| if keep { f() } else { Vec::new() };
        out.push(QuadIteration {
            iteration,
            query,
            optimal,
            max_entropy: report.max_entropy,
            solves: report.solves,
            acceptance: report.acceptance,
            samples: if keep {
                learner
                    .sample_thetas()
                    .chunks_exact(2)
                    .map(|t| [t[0], t[1]])
                    .collect()
            } else {
                Vec::new()
            },
            mean_right: kept(&|| right(posterior.mean_policy)),
            var_right: kept(&|| right(&var)),
            entropy: kept(&|| posterior.entropy.to_vec()),
        });
    }
    Ok(out)
}

/// Runs `experiment quadratic`.
pub fn run(args: &QuadraticArgs) -> Result<String, CliError> {
    let start = Instant::now();
    let st = Settings::resolve(args)?;
    let lp = LineProblem::new(args.gamma)?;
    let target = lp.target()?;
    create_out(&args.out)?;
    let trials = run_trials(&st, &lp, &target)?;
    report(&st, &lp, &trials, start)
}

/// Runs every trial, in parallel.
fn run_trials(
    st: &Settings<'_>,
    lp: &LineProblem,
    target: &Target,
) -> Result<Vec<Vec<QuadIteration>>, CliError> {
    let args = st.args;
    let file = lp.file()?;
    let bar = progress(args.trials as u64, "quadratic trials");
    let trials: Vec<Result<Vec<QuadIteration>, CliError>> = (0..args.trials)
        .into_par_iter()
        .map(|t| {
            let r = run_trial(&file, args, st.seed(t), target, t == 0);
            bar.inc(1);
            r
        })
        .collect();
    bar.finish_and_clear();
    trials.into_iter().collect()
}

/// `queries.csv`: every trial's query at each iteration.
fn queries_csv(lp: &LineProblem, trials: &[Vec<QuadIteration>]) -> String {
    let mut csv = String::from("trial,iteration,state,x\n");
    for (t, its) in trials.iter().enumerate() {
        for it in its {
            csv.push_str(&format!(
                "{t},{},{},{:.2}\n",
                it.iteration, it.query, lp.positions[it.query as usize]
            ));
        }
    }
    csv
}

/// What the summary reports over the trials.
struct Findings {
    optimal_by_iteration: Vec<f64>,
    optimal_at_or_before: Vec<f64>,
    first_optimal: Vec<Option<usize>>,
    /// The distribution of the queries per iteration: x -> count.
    query_distribution: Vec<Value>,
    first_queries: Vec<f64>,
    solves: u64,
}

impl Findings {
    fn new(lp: &LineProblem, trials: &[Vec<QuadIteration>], n: usize) -> Self {
        let x = |s: StateId| lp.positions[s as usize];
        let frac = |f: &dyn Fn(&[QuadIteration], usize) -> bool| -> Vec<f64> {
            (0..n)
                .map(|i| trials.iter().filter(|its| f(its, i)).count() as f64 / trials.len() as f64)
                .collect()
        };
        let query_distribution = (0..n)
            .map(|i| {
                let mut counts = std::collections::BTreeMap::<StateId, usize>::new();
                for its in trials {
                    *counts.entry(its[i].query).or_default() += 1;
                }
                let list: Vec<_> = counts
                    .iter()
                    .map(|(&s, &c)| json!({"x": round2(x(s)), "count": c}))
                    .collect();
                json!({"iteration": i + 1, "queries": list})
            })
            .collect();
        Findings {
            optimal_by_iteration: frac(&|its, i| its[i].optimal),
            optimal_at_or_before: frac(&|its, i| its[..=i].iter().any(|it| it.optimal)),
            first_optimal: trials
                .iter()
                .map(|its| its.iter().find(|it| it.optimal).map(|it| it.iteration))
                .collect(),
            query_distribution,
            first_queries: trials[0].iter().map(|it| round2(x(it.query))).collect(),
            solves: trials.iter().flatten().map(|it| it.solves as u64).sum(),
        }
    }
}

/// Writes `queries.csv`, the figure and `summary.json`, and returns the printed summary.
fn report(
    st: &Settings<'_>,
    lp: &LineProblem,
    trials: &[Vec<QuadIteration>],
    start: Instant,
) -> Result<String, CliError> {
    let (args, n) = (st.args, st.args.iterations);
    write_file(&args.out, "queries.csv", &queries_csv(lp, trials))?;
    let f = Findings::new(lp, trials, n);
    let first = &trials[0];
    let figure = args.out.join("figure3.svg");
    draw_figure(&figure, &lp.positions, first, n).map_err(|e| plot_error("figure3.svg", e))?;
    let wall = seconds(start);
    write_summary(&args.out, &summary(st, lp, first, &f, wall))?;
    let mut text = format!(
        "quadratic (section 4.1): {} trial(s), N = {}, eta = {}, {} iterations\n",
        args.trials, args.samples, args.eta, n
    );
    text.push_str(&format!(
        "trial 0 (seed {}): queries x = {:?} (paper: 0, 0.3, 0.1, 0.2); mean policy optimal from iteration {} (paper: 5)\n",
        args.seed,
        f.first_queries,
        f.first_optimal[0].map_or("never".to_string(), |i| i.to_string())
    ));
    text.push_str(&format!(
        "fraction of trials optimal at iteration 1..{n}: {:?}\n",
        f.optimal_by_iteration
            .iter()
            .map(|f| (f * 1000.0).round() / 1000.0)
            .collect::<Vec<_>>()
    ));
    if let Some(by5) = f.optimal_at_or_before.get(4) {
        text.push_str(&format!("optimal at or before iteration 5: {by5:.3}\n"));
    }
    text.push_str(&format!(
        "{} MDP solves, {:.2} s; wrote {}\n",
        f.solves,
        wall,
        files_in(&args.out, &["queries.csv", "figure3.svg", "summary.json"])
    ));
    Ok(text)
}

/// `summary.json`.
fn summary(
    st: &Settings<'_>,
    lp: &LineProblem,
    first: &[QuadIteration],
    f: &Findings,
    wall: f64,
) -> Value {
    let (args, n) = (st.args, st.args.iterations);
    let x = |s: StateId| lp.positions[s as usize];
    let seeds: Vec<u64> = (0..args.trials).map(|t| st.seed(t)).collect();
    json!({
        "experiment": "quadratic",
        "settings": {
            "iterations": n, "samples": args.samples, "burn_in": args.burn_in,
            "thinning": args.thinning, "delta": args.delta, "eta": args.eta,
            "gamma": args.gamma, "bins": args.bins, "trials": args.trials,
            "box": {"theta1": [-1.0, 0.0], "theta2": [-1.0, 1.0]},
            "true_theta": TRUE_THETA,
            "initial_demo": INITIAL_DEMO.iter().map(|&(s, a)| json!({"x": round2(x(s)), "action": if a == 1 {"R"} else {"L"}})).collect::<Vec<_>>(),
        },
        "seeds": seeds,
        "optimal_by_iteration": f.optimal_by_iteration,
        "optimal_at_or_before_iteration": f.optimal_at_or_before,
        "optimal_by_iteration_5": f.optimal_at_or_before.get(4).copied(),
        "first_optimal_iteration": f.first_optimal,
        "figure_trial": {
            "seed": args.seed,
            "queries_x": f.first_queries,
            "first_optimal_iteration": f.first_optimal[0],
            "max_entropy": first.iter().map(|it| it.max_entropy).collect::<Vec<_>>(),
            "acceptance": first.iter().map(|it| it.acceptance).collect::<Vec<_>>(),
        },
        "query_distribution": f.query_distribution,
        "paper": {"queries_x": [0.0, 0.3, 0.1, 0.2], "first_optimal_iteration": 5},
        "mdp_solves": f.solves,
        "wall_seconds": wall,
        "files": ["queries.csv", "figure3.svg", "summary.json"],
    })
}

/// A position rounded to two decimals, in `f64` (so the JSON shows 0.1, not 0.10000000149).
fn round2(x: f32) -> f64 {
    (x as f64 * 100.0).round() / 100.0
}

/// Figure 3: for iterations 1, 2 and 5 (those that ran), the sampled reward curves (top) and
/// the mean policy `pi(x, R)` with its variance (bottom).
fn draw_figure(
    path: &Path,
    xs: &[f32],
    its: &[QuadIteration],
    n: usize,
) -> Result<(), Box<dyn std::error::Error>> {
    let shown: Vec<usize> = [1usize, 2, 5].into_iter().filter(|&i| i <= n).collect();
    write_svg(path, (400 * shown.len() as u32, 640), |root| {
        root.fill(&WHITE)?;
        let rows = root.split_evenly((2, shown.len()));
        let true_model = Quadratic::new_checked(xs).map_err(|e| format!("{e}"))?;
        let mut r_true = vec![0.0f32; xs.len()];
        true_model.reward(&TRUE_THETA, &mut r_true);
        for (col, &i) in shown.iter().enumerate() {
            let it = &its[i - 1];
            draw_rewards(&rows[col], i, it, xs, &r_true)?;
            draw_policy(&rows[shown.len() + col], i, it, xs)?;
        }
        root.present()?;
        Ok(())
    })
}

/// Figure 3's top panel of iteration `i`: the distinct sampled reward curves (at most 200)
/// and the true reward.
fn draw_rewards(
    panel: &DrawingArea<SVGBackend<'_>, Shift>,
    i: usize,
    it: &QuadIteration,
    xs: &[f32],
    r_true: &[f32],
) -> Result<(), Box<dyn std::error::Error>> {
    let mut chart = ChartBuilder::on(panel)
        .caption(
            format!("iteration {i}: sampled rewards"),
            ("sans-serif", 16),
        )
        .margin(8)
        .x_label_area_size(28)
        .y_label_area_size(40)
        .build_cartesian_2d(-1.0f32..1.0f32, -4.0f32..0.2f32)?;
    chart.configure_mesh().x_desc("x").y_desc("r(x)").draw()?;
    let mut distinct: Vec<[f32; 2]> = Vec::new();
    for t in &it.samples {
        let key = [
            (t[0] * 100.0).round() / 100.0,
            (t[1] * 100.0).round() / 100.0,
        ];
        if !distinct.contains(&key) {
            distinct.push(key);
        }
    }
    for t in distinct.iter().take(200) {
        let pts: Vec<(f32, f32)> = (0..=80)
            .map(|j| {
                let x = -1.0 + j as f32 * 0.025;
                (x, t[0] * (x - t[1]) * (x - t[1]))
            })
            .collect();
        chart.draw_series(LineSeries::new(pts, BLUE.mix(0.25)))?;
    }
    chart
        .draw_series(LineSeries::new(
            xs.iter().zip(r_true).map(|(&x, &r)| (x, r)),
            BLACK.stroke_width(2),
        ))?
        .label("true reward")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], BLACK.stroke_width(2)));
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerMiddle)
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()?;
    Ok(())
}

/// Figure 3's bottom panel of iteration `i`: the mean policy `pi(x, R)`, its variance and
/// the query.
fn draw_policy(
    panel: &DrawingArea<SVGBackend<'_>, Shift>,
    i: usize,
    it: &QuadIteration,
    xs: &[f32],
) -> Result<(), Box<dyn std::error::Error>> {
    let mut chart = ChartBuilder::on(panel)
        .caption(
            format!(
                "iteration {i}: mean policy, query x = {:.1}",
                xs[it.query as usize]
            ),
            ("sans-serif", 16),
        )
        .margin(8)
        .x_label_area_size(28)
        .y_label_area_size(40)
        .build_cartesian_2d(-1.05f32..1.05f32, -0.02f32..1.05f32)?;
    chart
        .configure_mesh()
        .x_desc("x")
        .y_desc("pi(x, R)")
        .draw()?;
    chart
        .draw_series(LineSeries::new(
            xs.iter().zip(&it.mean_right).map(|(&x, &p)| (x, p)),
            BLUE.stroke_width(2),
        ))?
        .label("mean pi(x, R)")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], BLUE.stroke_width(2)));
    chart.draw_series(
        xs.iter()
            .zip(&it.mean_right)
            .map(|(&x, &p)| Circle::new((x, p), 3, BLUE.filled())),
    )?;
    chart
        .draw_series(xs.iter().zip(&it.var_right).map(|(&x, &v)| {
            Rectangle::new([(x - 0.03, 0.0), (x + 0.03, v)], RED.mix(0.6).filled())
        }))?
        .label("variance")
        .legend(|(x, y)| Rectangle::new([(x, y - 4), (x + 16, y + 4)], RED.mix(0.6).filled()));
    let qx = xs[it.query as usize];
    chart
        .draw_series(LineSeries::new(
            vec![(qx, -0.02), (qx, 1.05)],
            GREEN.stroke_width(2),
        ))?
        .label("query")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], GREEN.stroke_width(2)));
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::MiddleLeft)
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()?;
    Ok(())
}
