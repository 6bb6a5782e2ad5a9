//! `glider study`: time to the figure and learning curves over several runs.
use anyhow::{bail, Context, Result};
use clap::Args;
use serde::Serialize;
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::PathBuf;
use trainer::plot::landings::{landings_heatmap, RunLandings};
use trainer::study::{median_or_never, summarize, Figure, RunSummary};

/// Summarise training runs (e.g. one per seed): when each first met the
/// figure, its best evaluation, the median time to the figure, and the
/// learning curves.
#[derive(Debug, Args)]
pub struct StudyArgs {
    /// Run directories written by `glider train` (repeat the flag).
    #[arg(long = "run", required = true)]
    pub runs: Vec<PathBuf>,
    /// Episodes per learning-curve point.
    #[arg(long, default_value_t = 1000)]
    pub block: u64,
    /// Largest |x_T − 100| of the figure.
    #[arg(long, default_value_t = 0.1, allow_negative_numbers = true)]
    pub dx: f64,
    /// Largest |θ_T − 45°| of the figure, degrees.
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    pub dtheta: f64,
    /// Largest cost (T or E) of the figure [default: 121 time, 4.5 energy].
    #[arg(long, allow_negative_numbers = true)]
    pub max_cost: Option<f64>,
    /// Count an evaluation only if at least this share (0 to 1) of its
    /// held-out validation flights land within 1 and 5° as well (1: all of
    /// them); 0 checks the origin flight alone. An evaluation whose
    /// validation flights the run skipped (`val_flights` 0: its origin
    /// flight missed 0.1 and 1°; `glider train --eval-all` flies them all)
    /// never counts.
    #[arg(
        long,
        default_value_t = 0.0,
        allow_negative_numbers = true,
        value_name = "SHARE"
    )]
    pub val_share: f64,
    /// Write the summary as JSON here.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Draw the learning curves into this SVG or PNG (by the extension).
    #[arg(long)]
    pub svg: Option<PathBuf>,
    /// Draw paper Fig. 7 into this SVG or PNG: per run, a heat map of the
    /// training landings x_T in bins per block of episodes, x_G marked.
    #[arg(long)]
    pub landings_svg: Option<PathBuf>,
    /// Episodes per column of the landings heat map.
    #[arg(long, default_value_t = 100)]
    pub landings_block: u64,
    /// Draw only the first N episodes of each run in the landings heat map
    /// (one episode axis for every panel) [default: each run's all].
    #[arg(long, value_name = "N")]
    pub landings_episodes: Option<u64>,
    /// Title of the figure.
    #[arg(long, default_value = "learning curves")]
    pub title: String,
}

#[derive(Serialize)]
struct Study<'a> {
    runs: &'a [RunSummary],
    reached_landing: usize,
    reached_figure: usize,
    median_wall_s_to_landing: Option<f64>,
    median_wall_s_to_figure: Option<f64>,
    median_episodes_to_figure: Option<f64>,
}

fn fmt_opt(v: Option<f64>, unit: &str) -> String {
    v.map_or_else(|| "not reached".into(), |v| format!("{v:.0}{unit}"))
}

/// Runs `glider study`.
///
/// # Errors
/// Unreadable run directories, bad thresholds, output errors.
pub fn run(a: StudyArgs) -> Result<()> {
    if let Some(p) = &a.svg {
        // Refuse a figure that cannot be written before writing anything.
        trainer::plot::render::Format::of(p)?;
    }
    if let Some(p) = &a.landings_svg {
        trainer::plot::render::Format::of(p)?;
    }
    if a.landings_block == 0 {
        bail!("--landings-block must be at least 1");
    }
    if a.landings_episodes == Some(0) {
        bail!("--landings-episodes must be at least 1");
    }
    for (name, v) in [("--dx", a.dx), ("--dtheta", a.dtheta)] {
        if !(v.is_finite() && v > 0.0) {
            bail!("{name} must be finite and positive, got {v}");
        }
    }
    if a.max_cost.is_some_and(|c| !(c.is_finite() && c > 0.0)) {
        bail!("--max-cost must be finite and positive");
    }
    if !(0.0..=1.0).contains(&a.val_share) {
        bail!("--val-share must be between 0 and 1, got {}", a.val_share);
    }
    // The outputs last among the argument checks (a bad value is named
    // first), all before any run is read.
    for p in [&a.json, &a.svg, &a.landings_svg].into_iter().flatten() {
        trainer::fsio::check_output(p)?;
    }
    if a.block == 0 {
        bail!("--block must be at least 1");
    }
    let mut runs = Vec::new();
    for d in &a.runs {
        let figure = |o| Figure {
            dx: a.dx,
            dtheta_deg: a.dtheta,
            max_cost: a.max_cost.unwrap_or(Figure::for_objective(o).max_cost),
            min_val_share: a.val_share,
        };
        runs.push(summarize(d, figure, a.block).with_context(|| format!("run {}", d.display()))?);
    }
    let mut rep = String::new();
    writeln!(
        rep,
        "| run | algo | seed | episodes | rolling mean \\|x_T − 100\\| < 1 (wall s, episode) | last landings within ±1 | first within tolerance (wall s, episode) | first at figure (wall s, episode) | best: x_T, θ_T, T, E |")?;
    writeln!(rep, "|---|---|---|---|---|---|---|---|---|")?;
    for r in &runs {
        let hit = |h: &Option<trainer::study::EvalRow>| {
            h.as_ref().map_or_else(
                || "not reached".to_string(),
                |h| format!("{:.0} s, ep {}", h.wall_s, h.episode),
            )
        };
        let best = r.best.as_ref().map_or_else(
            || "—".to_string(),
            |b| {
                format!(
                    "{:.3}, {:.2}°, {:.1}, {:.2} (ep {})",
                    b.x_t, b.theta_t_deg, b.t, b.e, b.episode
                )
            },
        );
        let rolling = r.landings.to_rolling_mean.map_or_else(
            || "not reached".to_string(),
            |h| format!("{:.0} s, ep {}", h.wall_s, h.episode),
        );
        let last = r.landings.last_within_1.map_or_else(
            || "no landing".to_string(),
            |f| format!("{:.1}% of {}", 100.0 * f, r.landings.last),
        );
        writeln!(
            rep,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            r.run,
            r.algo,
            r.seed,
            r.episodes,
            rolling,
            last,
            hit(&r.first_landing),
            hit(&r.first_figure),
            best
        )?;
    }
    // Per algorithm (in the order the runs name them): medians over its runs.
    let mut algos: Vec<&str> = Vec::new();
    for r in &runs {
        if !algos.contains(&r.algo.as_str()) {
            algos.push(&r.algo);
        }
    }
    if algos.len() > 1 {
        writeln!(rep)?;
        writeln!(
            rep,
            "| algo | runs | median episodes to rolling mean < 1 | median wall s to it | median share of last {} landings within ±1 | runs within tolerance | least cost within tolerance |",
            trainer::study::LAST_LANDINGS
        )?;
        writeln!(rep, "|---|---|---|---|---|---|---|")?;
        for algo in &algos {
            let of: Vec<&trainer::study::RunSummary> =
                runs.iter().filter(|r| r.algo == *algo).collect();
            let eps: Vec<Option<f64>> = of
                .iter()
                .map(|r| r.landings.to_rolling_mean.map(|h| h.episode as f64))
                .collect();
            let walls: Vec<Option<f64>> = of
                .iter()
                .map(|r| r.landings.to_rolling_mean.map(|h| h.wall_s))
                .collect();
            let shares: Vec<Option<f64>> = of
                .iter()
                .map(|r| Some(r.landings.last_within_1.unwrap_or(0.0)))
                .collect();
            let share = median_or_never(&shares).unwrap_or(f64::NAN);
            let within = of.iter().filter(|r| r.best.is_some()).count();
            let objective = of[0].objective;
            let least = of
                .iter()
                .filter_map(|r| r.best.as_ref())
                .min_by(|a, b| a.cost(objective).total_cmp(&b.cost(objective)))
                .map_or_else(
                    || "—".to_string(),
                    |b| {
                        format!(
                            "{:.3}, {:.2}°, T {:.2}, E {:.2}",
                            b.x_t, b.theta_t_deg, b.t, b.e
                        )
                    },
                );
            writeln!(
                rep,
                "| {algo} | {} | {} | {} | {:.1}% | {within}/{} | {least} |",
                of.len(),
                fmt_opt(median_or_never(&eps), ""),
                fmt_opt(median_or_never(&walls), " s"),
                100.0 * share,
                of.len(),
            )?;
        }
        writeln!(rep)?;
    }
    let to_landing: Vec<Option<f64>> = runs
        .iter()
        .map(|r| r.first_landing.as_ref().map(|h| h.wall_s))
        .collect();
    let to_figure: Vec<Option<f64>> = runs
        .iter()
        .map(|r| r.first_figure.as_ref().map(|h| h.wall_s))
        .collect();
    let ep_figure: Vec<Option<f64>> = runs
        .iter()
        .map(|r| r.first_figure.as_ref().map(|h| h.episode as f64))
        .collect();
    let study = Study {
        runs: &runs,
        reached_landing: to_landing.iter().flatten().count(),
        reached_figure: to_figure.iter().flatten().count(),
        median_wall_s_to_landing: median_or_never(&to_landing),
        median_wall_s_to_figure: median_or_never(&to_figure),
        median_episodes_to_figure: median_or_never(&ep_figure),
    };
    writeln!(
        rep,
        "figure reached by {}/{} runs; median time to it {} (landing tolerance alone: {}/{}, median {})",
        study.reached_figure,
        runs.len(),
        fmt_opt(study.median_wall_s_to_figure, " s"),
        study.reached_landing,
        runs.len(),
        fmt_opt(study.median_wall_s_to_landing, " s"),
    )?;
    if a.val_share > 0.0 {
        writeln!(
            rep,
            "(an evaluation counts only with at least {:.0}% of its validation flights within 1 and 5° too)",
            100.0 * a.val_share
        )?;
    }
    writeln!(
        rep,
        "learning curves, mean |x_T - 100| of the stochastic training landings per {} episodes:",
        a.block
    )?;
    for r in &runs {
        let pts: Vec<String> = r
            .curve
            .iter()
            .map(|p| format!("{:.2}", p.mean_abs_dx))
            .collect();
        writeln!(rep, "  {} (seed {}): {}", r.run, r.seed, pts.join(", "))?;
    }
    if let Some(p) = &a.json {
        let text = serde_json::to_string_pretty(&study)?;
        trainer::fsio::write_output(p, (text + "\n").as_bytes())?;
        trainer::fsio::wrote(p);
    }
    if let Some(p) = &a.svg {
        let series: Vec<(String, Vec<(f64, f64)>)> = runs
            .iter()
            .map(|r| {
                (
                    format!("seed {}", r.seed),
                    r.curve
                        .iter()
                        .map(|c| (c.episode as f64, c.mean_abs_dx))
                        .collect(),
                )
            })
            .collect();
        trainer::plot::learning_curves_svg(&series, p, &a.title, Some(a.dx))?;
        writeln!(rep, "wrote {}", p.display())?;
    }
    if let Some(p) = &a.landings_svg {
        let mut maps = Vec::new();
        for (d, r) in a.runs.iter().zip(&runs) {
            let rows = trainer::study::read_episodes(&d.join("episodes.csv"))
                .with_context(|| format!("run {}", d.display()))?;
            let last = a.landings_episodes.unwrap_or(u64::MAX);
            maps.push(RunLandings {
                label: format!("{} seed {} ({})", r.algo, r.seed, d.display()),
                episodes: a.landings_episodes.unwrap_or(r.episodes),
                landings: rows
                    .iter()
                    .filter(|e| e.landed() && e.episode <= last)
                    .map(|e| (e.episode, e.x_t))
                    .collect(),
            });
        }
        landings_heatmap(&maps, a.landings_block, p, "training landings x_T")?;
        writeln!(rep, "wrote {}", p.display())?;
    }
    std::io::stdout().write_all(rep.as_bytes())?;
    Ok(())
}
