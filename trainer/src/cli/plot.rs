//! `glider plot`.
use anyhow::{bail, Result};
use clap::{Args, ValueEnum};
use std::path::PathBuf;
use trainer::plot::paper::{paper_figure, resolve_body, PaperSpec};

/// How a trajectory is drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Style {
    /// The x–y path over the ground, w(t) and τ(t).
    Summary,
    /// The paper's Fig. 2: snapshots coloured by torque at equal x–y scale,
    /// vertex tracks, passive branches, optionally the u–v plane.
    Paper,
}

/// Draw a figure of a flight or of a training run, as SVG or PNG by the
/// extension of `--out`.
#[derive(Debug, Args)]
pub struct PlotArgs {
    /// A trajectory CSV (`t,x,y,theta,u,v,w,tau`, from `simulate` or `eval --out`).
    #[arg(long, conflicts_with = "training")]
    pub trajectory: Option<PathBuf>,
    /// A training run's per-episode CSV (columns `episode`, `x_T`).
    #[arg(long)]
    pub training: Option<PathBuf>,
    /// The energy–time plane: `glider oc` summaries (`summary.json`) and
    /// policy reports (`POLICY.json`), comma-separated; E against T, the
    /// optima joined by a line.
    #[arg(long, value_delimiter = ',', num_args = 1.., value_name = "JSON,...",
          conflicts_with_all = ["trajectory", "training"])]
    pub costs: Vec<PathBuf>,
    /// How to draw a trajectory.
    #[arg(long, value_enum, default_value_t = Style::Summary)]
    pub style: Style,
    /// Paper style: a snapshot of the body every this many rows (control
    /// intervals of Δt = 0.5), and the landing.
    #[arg(long, default_value_t = 4)]
    pub snapshots: usize,
    /// Paper style: passive branches (τ = 0 to the ground) from this many
    /// evenly spaced states of the flight.
    #[arg(long, default_value_t = 0)]
    pub passive_branches: usize,
    /// Paper style: add the u–v panel.
    #[arg(long)]
    pub uv: bool,
    /// Paper style: the u–v panel shows the flight from FROM to TO of the
    /// way from x0 to x_T (leaving out the initial transient and the
    /// perching manoeuvre).
    #[arg(long, value_delimiter = ',', default_values_t = [0.2, 0.8],
          allow_negative_numbers = true, value_name = "FROM,TO")]
    pub uv_window: Vec<f64>,
    /// Paper style: the body's aspect ratio β [default: from the
    /// trajectory's sidecar FILE.meta.json].
    #[arg(long, allow_negative_numbers = true)]
    pub beta: Option<f64>,
    /// Paper style: the body's density ratio ρ* [default: from the sidecar].
    #[arg(long, allow_negative_numbers = true)]
    pub rho: Option<f64>,
    /// Paper style: RK4 substeps per interval for the passive branches and
    /// the states between rows [default: from the sidecar, else 100].
    #[arg(long)]
    pub substeps: Option<u32>,
    /// Episodes in the running mean of the learning curve.
    #[arg(long, default_value_t = 100)]
    pub window: usize,
    /// Title of the figure (default: the input's file name).
    #[arg(long)]
    pub title: Option<String>,
    /// Output file, `.svg` or `.png`.
    #[arg(long)]
    pub out: PathBuf,
}

/// Runs `glider plot`.
pub fn run(a: PlotArgs) -> Result<()> {
    trainer::plot::render::Format::of(&a.out)?;
    trainer::fsio::check_output(&a.out)?;
    if a.window == 0 {
        bail!("--window must be at least 1 (episodes per moving mean), got 0");
    }
    let title = |p: &PathBuf| {
        a.title.clone().unwrap_or_else(|| {
            p.file_name()
                .map(|f| f.to_string_lossy().into_owned())
                .unwrap_or_default()
        })
    };
    let paper_only = a.uv || a.passive_branches > 0 || a.beta.is_some() || a.rho.is_some();
    if a.uv_window.len() != 2 {
        bail!("--uv-window takes two numbers FROM,TO");
    }
    let mut extra = String::new();
    if !a.costs.is_empty() {
        let points = a
            .costs
            .iter()
            .map(|p| trainer::plot::costs::read_point(p))
            .collect::<Result<Vec<_>, _>>()?;
        let title = a
            .title
            .clone()
            .unwrap_or_else(|| "control energy against landing time".into());
        trainer::plot::costs::costs_svg(&points, &title, &a.out)?;
        eprintln!("wrote {} ({} points)", a.out.display(), points.len());
        return Ok(());
    }
    match (&a.trajectory, &a.training) {
        (Some(t), None) if a.style == Style::Paper => {
            // Bad rows are reported before a missing body.
            trainer::plot::flight::Trajectory::read(t)?;
            let body = resolve_body(t, a.beta, a.rho, a.substeps)?;
            let spec = PaperSpec {
                title: title(t),
                body,
                snapshots: a.snapshots,
                passive_branches: a.passive_branches,
                uv: a.uv.then(|| (a.uv_window[0], a.uv_window[1])),
            };
            let r = paper_figure(t, &a.out, &spec)?;
            extra = format!(
                " ({}×{} px, β = {}, ρ* = {}: {} snapshots, {} passive branches{})",
                r.size.0,
                r.size.1,
                body.beta,
                body.rho,
                r.snapshot_rows.len(),
                r.branches.len(),
                r.uv_rows.map_or(String::new(), |u| format!(
                    ", u–v rows {}..{}",
                    u.start, u.end
                ))
            );
        }
        (Some(_), None) if paper_only => {
            bail!("--uv, --passive-branches, --beta and --rho need --style paper")
        }
        (Some(t), None) => trainer::plot::trajectory_svg(t, &a.out, &title(t))?,
        (None, Some(_)) if a.style == Style::Paper => {
            bail!("--style paper draws a --trajectory, not --training")
        }
        (None, Some(t)) => trainer::plot::learning_curve_svg(t, &a.out, &title(t), a.window)?,
        _ => bail!("give --trajectory FILE, --training FILE or --costs JSON,..."),
    }
    eprintln!("wrote {}{extra}", a.out.display());
    Ok(())
}
