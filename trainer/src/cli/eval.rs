//! `glider eval`: a deterministic closed-loop flight of a policy file.
use anyhow::Result;
use clap::Args;
use policy_runtime::PolicyView;
use std::io::Write as _;
use std::path::PathBuf;
use trainer::flight::eval::{fly, read_policy, EvalError, Precision};
use trainer::flight::meta::{write_trajectory, FlightMeta};

/// Fly a policy file deterministically (its mean action, through
/// policy-runtime) from rest and print outcome, x_T, θ_T, T, E.
#[derive(Debug, Args)]
pub struct EvalArgs {
    /// The policy file.
    #[arg(long)]
    pub policy: PathBuf,
    /// Start x (y0 = 0, at rest).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub x0: f64,
    /// Start angle θ0 in radians.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub theta0: f64,
    /// Precision of the simulated body (the policy is always f32).
    #[arg(long, value_enum, default_value_t = Precision::F64)]
    pub precision: Precision,
    /// Write the trajectory (t,x,y,theta,u,v,w,tau) to this CSV, and its
    /// sidecar `.meta.json` (β, ρ*, Δt, substeps, precision, policy); both
    /// are named on standard error (`wrote …`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Print the result as JSON.
    #[arg(long)]
    pub json: bool,
}

/// Runs `glider eval`.
///
/// # Errors
/// An unreadable or invalid policy file, invalid start, I/O.
pub fn run(a: EvalArgs) -> Result<()> {
    if let Some(out) = &a.out {
        trainer::fsio::check_output(out)?;
        trainer::fsio::check_output(&trainer::flight::meta::sidecar_path(out))?;
    }
    let bytes = read_policy(&a.policy)?;
    let f = fly(bytes.as_bytes(), a.x0, a.theta0, a.precision)?;
    if let Some(out) = &a.out {
        let md = *PolicyView::from_bytes(bytes.as_bytes())
            .map_err(EvalError::Decode)?
            .metadata();
        let meta = FlightMeta::of_policy(&md, a.precision, "glider eval", &a.policy);
        write_trajectory(out, &f.rows, &meta)?;
        trainer::fsio::wrote(out);
        trainer::fsio::wrote(&trainer::flight::meta::sidecar_path(out));
    }
    if a.json {
        writeln!(std::io::stdout(), "{}", serde_json::to_string_pretty(&f)?)?;
    } else {
        writeln!(
            std::io::stdout(),
            "{}: x_T = {:.4}, θ_T = {:.3}°, T = {:.3}, E = {:.4}",
            f.outcome,
            f.x_t,
            f.theta_t_deg,
            f.t,
            f.e
        )?;
    }
    Ok(())
}
