//! `glider simulate`.
use anyhow::{bail, Result};
use clap::Args;
use glider_core::{Objective, State, TaskConfig};
use std::io::Write as _;
use std::path::PathBuf;
use trainer::flight::eval::Precision;
use trainer::flight::meta::{write_trajectory, FlightMeta, COLUMNS};
use trainer::flight::simulate::{simulate_from, summary, Schedule, SimSpec};

/// Fly a glider under a given torque schedule and write its trajectory.
#[derive(Debug, Args)]
pub struct SimulateArgs {
    /// Aspect ratio β = b/a, in (0, 1].
    #[arg(long, default_value_t = 0.1, allow_negative_numbers = true)]
    pub beta: f64,
    /// Density ratio ρ* = ρ_s/ρ_f (> 0).
    #[arg(long, default_value_t = 200.0, allow_negative_numbers = true)]
    pub rho: f64,
    /// Start position x0 (y0 = 0, at rest).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub x0: f64,
    /// Start angle θ0 (radians).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub theta0: f64,
    /// Start from this state instead of rest: `X,Y,THETA,U,V,W` (e.g. a row
    /// of a trajectory CSV without its t and tau; the clock starts at 0).
    #[arg(long, conflicts_with_all = ["x0", "theta0"], value_delimiter = ',',
          allow_negative_numbers = true, value_name = "X,Y,THETA,U,V,W")]
    pub start: Option<Vec<f64>>,
    /// One torque held for the whole flight, in [−1, 1].
    #[arg(long, conflicts_with = "torques", allow_negative_numbers = true)]
    pub torque: Option<f64>,
    /// A file with one torque per line, the k-th held during [0.5k, 0.5(k+1)).
    #[arg(long)]
    pub torques: Option<PathBuf>,
    /// RK4 substeps per control interval Δt = 0.5.
    #[arg(long, default_value_t = glider_core::DEFAULT_SUBSTEPS)]
    pub substeps: u32,
    /// Precision of the simulation.
    #[arg(long, value_enum, default_value_t = Precision::F64)]
    pub precision: Precision,
    /// Ignore the task's out-of-bounds (x < −50, x > 200) and time-limit
    /// (t > 5000) rules: fly until the ground is reached.
    #[arg(long)]
    pub unbounded: bool,
    /// Output CSV: t,x,y,theta,u,v,w,tau (and its sidecar `.meta.json`
    /// with β, ρ*, Δt, substeps, precision).
    #[arg(long)]
    pub out: PathBuf,
}

/// Runs `glider simulate`.
pub fn run(a: SimulateArgs) -> Result<()> {
    trainer::fsio::check_output(&a.out)?;
    trainer::fsio::check_output(&trainer::flight::meta::sidecar_path(&a.out))?;
    if let Some(t) = a.torque {
        if t.is_finite() && !(-1.0..=1.0).contains(&t) {
            bail!("--torque must be in [-1, 1] (the controller's τ = tanh a), got {t}");
        }
    }
    if a.start.is_none() {
        let b = TaskConfig::<f64>::new(Objective::Time);
        if !(a.unbounded || (a.x0 >= b.x_min && a.x0 <= b.x_max)) {
            bail!(
                "--x0 must be in [{}, {}] (the task's bounds; --unbounded lifts them), got {}",
                b.x_min,
                b.x_max,
                a.x0
            );
        }
        if !a.theta0.is_finite() {
            bail!("--theta0 must be finite, got {}", a.theta0);
        }
    }
    let schedule = match (&a.torque, &a.torques) {
        (Some(t), None) => Schedule(vec![*t]),
        (None, Some(f)) => Schedule::from_file(f)?,
        (None, None) => Schedule(vec![0.0]),
        (Some(_), Some(_)) => bail!("give either --torque or --torques, not both"),
    };
    let spec = SimSpec {
        beta: a.beta,
        rho: a.rho,
        x0: a.x0,
        theta0: a.theta0,
        schedule,
        substeps: a.substeps,
        unbounded: a.unbounded,
    };
    let start = match a.start.as_deref() {
        // θ0 reduced as `glider eval` reduces it (a huge θ0 would freeze
        // θ in f32: θ + Δθ = θ).
        None => State::at_rest(
            a.x0,
            0.0,
            trainer::flight::trajectory::reduce_theta0(a.theta0),
        ),
        Some(&[x, y, theta, u, v, w]) => State {
            x,
            y,
            theta,
            u,
            v,
            w,
        },
        Some(_) => bail!("--start takes six numbers X,Y,THETA,U,V,W"),
    };
    let r = match a.precision {
        Precision::F32 => simulate_from::<f32>(&spec, &start)?,
        Precision::F64 => simulate_from::<f64>(&spec, &start)?,
    };
    let rows: Vec<Vec<f64>> = r.rows.iter().map(|r| r.to_vec()).collect();
    let meta = FlightMeta {
        columns: COLUMNS.into(),
        beta: a.beta,
        rho: a.rho,
        dt: TaskConfig::<f64>::new(Objective::Time).dt,
        substeps: a.substeps,
        precision: format!("{:?}", a.precision).to_lowercase(),
        writer: "glider simulate".into(),
        policy: None,
    };
    write_trajectory(&a.out, &rows, &meta)?;
    trainer::fsio::wrote(&a.out);
    trainer::fsio::wrote(&trainer::flight::meta::sidecar_path(&a.out));
    writeln!(
        std::io::stdout(),
        "{}",
        summary(r.outcome, r.t, &r.end, r.energy)
    )?;
    Ok(())
}
