//! `glider plot`.
use anyhow::{bail, Result};
use clap::Args;
use std::io::Write as _;
use std::path::PathBuf;

/// Draw an SVG figure of a flight or of a training run.
#[derive(Debug, Args)]
pub struct PlotArgs {
    /// A trajectory CSV (`t,x,y,theta,u,v,w,tau`, from `simulate` or `eval --out`).
    #[arg(long, conflicts_with = "training")]
    pub trajectory: Option<PathBuf>,
    /// A training run's per-episode CSV (columns `episode`, `x_T`).
    #[arg(long)]
    pub training: Option<PathBuf>,
    /// Episodes in the running mean of the learning curve.
    #[arg(long, default_value_t = 100)]
    pub window: usize,
    /// Title of the figure (default: the input's file name).
    #[arg(long)]
    pub title: Option<String>,
    /// Output SVG file.
    #[arg(long)]
    pub out: PathBuf,
}

/// Runs `glider plot`.
pub fn run(a: PlotArgs) -> Result<()> {
    let title = |p: &PathBuf| {
        a.title.clone().unwrap_or_else(|| {
            p.file_name()
                .map(|f| f.to_string_lossy().into_owned())
                .unwrap_or_default()
        })
    };
    match (&a.trajectory, &a.training) {
        (Some(t), None) => trainer::plot::trajectory_svg(t, &a.out, &title(t))?,
        (None, Some(t)) => trainer::plot::learning_curve_svg(t, &a.out, &title(t), a.window)?,
        _ => bail!("give --trajectory FILE or --training FILE"),
    }
    writeln!(std::io::stdout(), "wrote {}", a.out.display())?;
    Ok(())
}
