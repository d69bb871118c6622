//! The outputs of `experiment puddle`: `samples.csv`, `queries.csv`, `figure5.svg`,
//! `summary.json` and the printed summary, with where each iteration's queries fall (within
//! `sqrt(alpha)`, the bumps' width, of the target goal or puddle, and among the cells that
//! locate each centre when the lattice reference exists).

use active_irl_core::StateId;
use std::path::Path;
use std::time::Instant;

use active_irl_core::Cost;
use plotters::prelude::*;
use serde_json::{Value, json};

use super::super::common::{
    files_in, plot_error, seconds, trial_seed, write_file, write_summary, write_svg,
};
use super::world::{GOAL, HI, LO, PUDDLE, Reference, STEP, TRUE_THETA, near};
use super::{PuddleIteration, Settings};
use crate::errors::CliError;

/// What a run hands to the report.
pub struct Outcome<'a> {
    /// The candidate states.
    pub positions: &'a [[f32; 2]],
    /// The expert's greedy policy (the target's fitted `Q`).
    pub expert: &'a [u8],
    pub records: &'a [PuddleIteration],
    /// The exact lattice solution, when one move is one cell.
    pub reference: Option<&'a Reference>,
    /// The target's solve (the expert's).
    pub target_cost: Cost,
    /// FQI solves and sweeps in all, the target's included.
    pub solves: u64,
    pub sweeps: u64,
}

/// The mean and the standard deviation of each parameter over the samples.
pub fn moments(samples: &[[f32; 6]]) -> ([f64; 6], [f64; 6]) {
    let n = samples.len() as f64;
    let mean: [f64; 6] =
        core::array::from_fn(|i| samples.iter().map(|t| t[i] as f64).sum::<f64>() / n);
    let std: [f64; 6] = core::array::from_fn(|i| {
        (samples
            .iter()
            .map(|t| (t[i] as f64 - mean[i]).powi(2))
            .sum::<f64>()
            / n)
            .sqrt()
    });
    (mean, std)
}

/// Where one iteration's queries fall.
struct Placement {
    near_goal: usize,
    near_puddle: usize,
    /// Among the cells whose greedy action changes when the centre moves by one move (no
    /// reference: `None`).
    goal_sensitive: Option<usize>,
    puddle_sensitive: Option<usize>,
}

impl Placement {
    fn of(queries: &[StateId], out: &Outcome<'_>, radius: f32) -> Self {
        let points = || queries.iter().map(|&x| out.positions[x as usize]);
        let count = |at: usize| {
            points()
                .filter(|&p| near(p, &TRUE_THETA, at, radius))
                .count()
        };
        let among = |cells: &[bool]| queries.iter().filter(|&&x| cells[x as usize]).count();
        Placement {
            near_goal: count(GOAL),
            near_puddle: count(PUDDLE),
            goal_sensitive: out.reference.map(|r| among(&r.goal_sensitive)),
            puddle_sensitive: out.reference.map(|r| among(&r.puddle_sensitive)),
        }
    }
}

/// `samples.csv`: every iteration's samples.
fn samples_csv(records: &[PuddleIteration]) -> String {
    let mut csv = String::from(
        "iteration,sample,mu_goal_x,mu_goal_y,mu_puddle_x,mu_puddle_y,r_goal,r_puddle\n",
    );
    for (i, rec) in records.iter().enumerate() {
        for (j, t) in rec.samples.iter().enumerate() {
            csv.push_str(&format!(
                "{},{j},{},{},{},{},{},{}\n",
                i + 1,
                t[0],
                t[1],
                t[2],
                t[3],
                t[4],
                t[5]
            ));
        }
    }
    csv
}

/// `queries.csv`: every iteration's queries, where they are and the expert's answers.
fn queries_csv(records: &[PuddleIteration], positions: &[[f32; 2]], expert: &[u8]) -> String {
    let mut qcsv = String::from("iteration,state,x,y,action\n");
    for (i, rec) in records.iter().enumerate() {
        for &x in &rec.queries {
            let p = positions[x as usize];
            qcsv.push_str(&format!(
                "{},{x},{:.4},{:.4},{}\n",
                i + 1,
                p[0],
                p[1],
                ["N", "S", "E", "W"][expert[x as usize] as usize]
            ));
        }
    }
    qcsv
}

/// The distance of the mean centre at `a` ([`GOAL`], [`PUDDLE`]) from the true one.
fn centre_error(m: &[f64; 6], a: usize) -> f64 {
    ((m[a] - TRUE_THETA[a] as f64).powi(2) + (m[a + 1] - TRUE_THETA[a + 1] as f64).powi(2)).sqrt()
}

/// The files of a run.
const FILES: [&str; 4] = ["samples.csv", "queries.csv", FIGURE, "summary.json"];

/// The figure's file.
const FIGURE: &str = "figure5.svg";

/// Writes `samples.csv`, `queries.csv`, the figure and `summary.json`, and returns the
/// printed summary.
pub fn report(st: &Settings<'_>, out: &Outcome<'_>, start: Instant) -> Result<String, CliError> {
    let args = st.args;
    let radius = args.alpha.sqrt();
    let records = out.records;
    write_file(&args.out, "samples.csv", &samples_csv(records))?;
    let queries = queries_csv(records, out.positions, out.expert);
    write_file(&args.out, "queries.csv", &queries)?;
    draw(&args.out.join(FIGURE), records, out.positions, radius)
        .map_err(|e| plot_error(FIGURE, e))?;
    let wall = seconds(start);
    write_summary(&args.out, &summary(st, out, wall))?;
    let mut text = format!(
        "puddle world (section 4.2): fitted Q-iteration ({}) on {} transitions, gamma {}; Algorithm 1 with N = {}, {} queries per iteration\n",
        args.regressor.name(),
        args.batch,
        args.gamma,
        args.samples,
        args.queries_per_iter
    );
    if let Some(r) = out.reference {
        let (agree, _) = r.agreement(out.expert);
        text.push_str(&format!(
            "the target's fitted greedy policy is optimal on the exact lattice in {agree} of {} cells\n",
            out.expert.len()
        ));
    }
    for (i, r) in records.iter().enumerate() {
        let at = Placement::of(&r.queries, out, radius);
        text.push_str(&format!(
            "iteration {}: mean mu_goal ({:.2}, {:.2}) [true (0.80, 0.80)], mu_puddle ({:.2}, {:.2}) [true (0.45, 0.45)], r_goal {:.2}, r_puddle {:.2}; acceptance {:.2}; queries within {radius:.3} of the goal {}, of the puddle {}\n",
            i + 1,
            r.mean[0],
            r.mean[1],
            r.mean[2],
            r.mean[3],
            r.mean[4],
            r.mean[5],
            r.acceptance,
            at.near_goal,
            at.near_puddle
        ));
    }
    text.push_str(&format!(
        "{} FQI solves ({} sweeps), {wall:.2} s; wrote {}\n",
        out.solves,
        out.sweeps,
        files_in(&args.out, &FILES)
    ));
    Ok(text)
}

/// `summary.json`'s record of each iteration.
fn iterations_json(out: &Outcome<'_>, radius: f32) -> Vec<Value> {
    out.records
        .iter()
        .enumerate()
        .map(|(i, r)| {
            let at = Placement::of(&r.queries, out, radius);
            json!({
                "iteration": i + 1,
                "demo_size": r.demo_before.len(),
                "posterior_mean": r.mean,
                "posterior_std": r.std,
                "goal_centre_error": centre_error(&r.mean, GOAL),
                "puddle_centre_error": centre_error(&r.mean, PUDDLE),
                "acceptance": r.acceptance,
                "queries": r.queries,
                "queries_near_goal": at.near_goal,
                "queries_near_puddle": at.near_puddle,
                "queries_goal_sensitive": at.goal_sensitive,
                "queries_puddle_sensitive": at.puddle_sensitive,
            })
        })
        .collect()
}

/// `summary.json`'s check of the fitted Q-iteration: the target's solve and, with the
/// lattice reference, its greedy policy against the exact one.
fn fqi_json(out: &Outcome<'_>, max_sweeps: u32) -> Value {
    let sweeps = out.target_cost.value_sweeps;
    let exact = out.reference.map(|r| {
        let (agree, regret) = r.agreement(out.expert);
        json!({
            "cells": out.expert.len(),
            "target_greedy_optimal_cells": agree,
            "target_mean_regret": regret,
            "goal_sensitive_cells": r.goal_sensitive.iter().filter(|&&c| c).count(),
            "puddle_sensitive_cells": r.puddle_sensitive.iter().filter(|&&c| c).count(),
        })
    });
    json!({
        "target_sweeps": sweeps,
        "target_converged": out.target_cost.iteration_limits == 0 && sweeps < max_sweeps as u64,
        "lattice_reference": exact,
    })
}

/// `summary.json`.
fn summary(st: &Settings<'_>, out: &Outcome<'_>, wall: f64) -> Value {
    let args = st.args;
    let radius = args.alpha.sqrt();
    let last = &out.records[out.records.len() - 1];
    json!({
        "experiment": "puddle",
        "settings": {
            "iterations": args.iterations, "samples": args.samples, "chains": args.chains,
            "burn_in": args.burn_in, "thinning": args.thinning,
            "queries_per_iter": args.queries_per_iter, "initial": args.initial,
            "batch": args.batch, "regressor": args.regressor.name(),
            "bandwidth": args.bandwidth, "rbf": args.rbf, "grid": args.grid,
            "noise": args.noise, "alpha": args.alpha, "gamma": args.gamma, "eta": args.eta,
            "bins": args.bins, "true_theta": TRUE_THETA, "box_lo": LO, "box_hi": HI,
            "step": STEP, "near_radius": radius,
        },
        "seeds": {"run": args.seed, "batch_and_demo": trial_seed(args.seed, 0, 0),
                  "chains": (0..args.chains).map(|c| trial_seed(args.seed, 1, c as u64)).collect::<Vec<_>>(),
                  "queries": trial_seed(args.seed, 2, 0)},
        "fqi": fqi_json(out, 1000),
        "iterations": iterations_json(out, radius),
        "final_goal_centre_error": centre_error(&last.mean, GOAL),
        "final_puddle_centre_error": centre_error(&last.mean, PUDDLE),
        "paper": {"claim": "after the first iteration the samples already spread around the true parameters; queries go around the goal and the puddle"},
        "mdp_solves": out.solves,
        "fqi_sweeps": out.sweeps,
        "wall_seconds": wall,
        "files": FILES,
    })
}

/// Figure 5: for the first and the last iteration, the posterior samples of both centres
/// against the targets (with a circle of radius `sqrt(alpha)`), the demonstration and the
/// queried states.
fn draw(
    path: &Path,
    records: &[PuddleIteration],
    positions: &[[f32; 2]],
    radius: f32,
) -> Result<(), Box<dyn std::error::Error>> {
    let shown: Vec<usize> = if records.len() > 1 {
        vec![0, records.len() - 1]
    } else {
        vec![0]
    };
    write_svg(path, (480 * shown.len() as u32, 500), |root| {
        root.fill(&WHITE)?;
        let panels = root.split_evenly((1, shown.len()));
        for (panel, &i) in panels.iter().zip(&shown) {
            draw_panel(panel, i, &records[i], positions, radius)?;
        }
        root.present()?;
        Ok(())
    })
}

/// One panel of Figure 5.
fn draw_panel<DB: DrawingBackend>(
    panel: &DrawingArea<DB, plotters::coord::Shift>,
    i: usize,
    rec: &PuddleIteration,
    positions: &[[f32; 2]],
    radius: f32,
) -> Result<(), Box<dyn std::error::Error>>
where
    DB::ErrorType: 'static,
{
    let mut chart = ChartBuilder::on(panel)
        .caption(format!("iteration {}", i + 1), ("sans-serif", 18))
        .margin(10)
        .x_label_area_size(30)
        .y_label_area_size(36)
        .build_cartesian_2d(0.0f32..1.0f32, 0.0f32..1.0f32)?;
    chart.configure_mesh().x_desc("x").y_desc("y").draw()?;
    for (at, colour, label) in [
        (GOAL, BLUE, "mu_goal samples"),
        (PUDDLE, RED, "mu_puddle samples"),
    ] {
        let dots = rec
            .samples
            .iter()
            .map(|t| Circle::new((t[at], t[at + 1]), 2, colour.mix(0.3).filled()));
        chart
            .draw_series(dots)?
            .label(label)
            .legend(move |(x, y)| Circle::new((x + 8, y), 3, colour.filled()));
    }
    let demo = rec.demo_before.iter().map(|p| {
        let q = positions[p.state as usize];
        TriangleMarker::new((q[0], q[1]), 5, BLACK.mix(0.5).filled())
    });
    chart
        .draw_series(demo)?
        .label("demonstration")
        .legend(|(x, y)| TriangleMarker::new((x + 8, y), 5, BLACK.mix(0.5).filled()));
    let queries = rec.queries.iter().map(|&x| {
        let q = positions[x as usize];
        Cross::new((q[0], q[1]), 6, GREEN.stroke_width(2))
    });
    chart
        .draw_series(queries)?
        .label("queries")
        .legend(|(x, y)| Cross::new((x + 8, y), 5, GREEN.stroke_width(2)));
    for (at, colour) in [(GOAL, BLUE), (PUDDLE, RED)] {
        // The ring as short chords, those inside the square only.
        let point = |k: usize| {
            let a = k as f32 * std::f32::consts::TAU / 64.0;
            let p = (
                TRUE_THETA[at] + radius * a.cos(),
                TRUE_THETA[at + 1] + radius * a.sin(),
            );
            ((0.0..=1.0).contains(&p.0) && (0.0..=1.0).contains(&p.1)).then_some(p)
        };
        let chords = (0..64).filter_map(|k| {
            Some(PathElement::new(
                vec![point(k)?, point(k + 1)?],
                colour.mix(0.6),
            ))
        });
        chart.draw_series(chords)?;
    }
    let targets = [(GOAL, BLUE), (PUDDLE, RED)]
        .map(|(at, c)| Circle::new((TRUE_THETA[at], TRUE_THETA[at + 1]), 8, c.stroke_width(3)));
    chart
        .draw_series(targets)?
        .label("targets (ring: sqrt(alpha))")
        .legend(|(x, y)| Circle::new((x + 8, y), 5, BLACK.stroke_width(2)));
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()?;
    Ok(())
}
