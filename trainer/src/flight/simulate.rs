//! Open-loop simulation: fly a given torque schedule and record the trajectory.

use super::trajectory::{reduce_theta0, row, Row};
use glider_core::{Episode, Objective, Outcome, Params, Real, State, TaskConfig};
use std::fmt::Write as _;
use std::path::Path;
use thiserror::Error;

/// Errors of the simulate command.
#[derive(Debug, Error)]
pub enum SimulateError {
    /// A physical or numerical parameter was refused by glider-core.
    #[error(transparent)]
    Param(#[from] glider_core::ParamError),
    /// The episode could not start.
    #[error("{0}")]
    Episode(glider_core::EpisodeError),
    /// The torques file could not be read (missing, not a regular file,
    /// larger than [`MAX_TORQUES_BYTES`](crate::fsio::MAX_TORQUES_BYTES),
    /// not UTF-8).
    #[error("cannot read torques file {path}: {reason}")]
    TorquesIo {
        /// The file.
        path: String,
        /// What went wrong.
        reason: String,
    },
    /// A line of the torques file is not a finite number.
    #[error("torques file {path}, line {line}: {text:?} is not a finite number")]
    TorquesParse {
        /// The file.
        path: String,
        /// 1-based line number.
        line: usize,
        /// The offending text.
        text: String,
    },
    /// The torques file has no torque.
    #[error("torques file {path} holds no torque")]
    TorquesEmpty {
        /// The file.
        path: String,
    },
    /// A torque given on the command line is not finite.
    #[error("torque {0} is not a finite number")]
    NonFiniteTorque(f64),
    /// Writing the CSV failed, or it may not be overwritten.
    #[error(transparent)]
    Output(#[from] crate::fsio::OutputError),
}

/// The torque schedule: the k-th torque is held during [kΔt, (k+1)Δt), the
/// last one to the end of the flight.
#[derive(Clone, Debug, PartialEq)]
pub struct Schedule(pub Vec<f64>);

impl Schedule {
    /// Reads one torque per line (blank lines and `#` comments skipped).
    ///
    /// # Errors
    /// The file cannot be read, a line is not a finite number, or there is no torque.
    pub fn from_file(path: &Path) -> Result<Self, SimulateError> {
        let p = path.display().to_string();
        let text = crate::fsio::read_text(path, crate::fsio::MAX_TORQUES_BYTES).map_err(|e| {
            SimulateError::TorquesIo {
                path: p.clone(),
                reason: e.reason(),
            }
        })?;
        let mut v = Vec::new();
        for (i, line) in text.lines().enumerate() {
            let t = line.trim();
            if t.is_empty() || t.starts_with('#') {
                continue;
            }
            match t.parse::<f64>() {
                Ok(x) if x.is_finite() => v.push(x),
                _ => {
                    return Err(SimulateError::TorquesParse {
                        path: p,
                        line: i + 1,
                        text: t.to_string(),
                    })
                }
            }
        }
        if v.is_empty() {
            return Err(SimulateError::TorquesEmpty { path: p });
        }
        Ok(Self(v))
    }

    /// The torque held in interval `k`.
    pub fn at(&self, k: usize) -> f64 {
        self.0[k.min(self.0.len() - 1)]
    }
}

/// What to simulate.
#[derive(Clone, Debug)]
pub struct SimSpec {
    /// Aspect ratio β.
    pub beta: f64,
    /// Density ratio ρ*.
    pub rho: f64,
    /// Start x.
    pub x0: f64,
    /// Start angle θ0.
    pub theta0: f64,
    /// Torque schedule.
    pub schedule: Schedule,
    /// RK4 substeps per control interval.
    pub substeps: u32,
    /// Drop the out-of-bounds and time-limit rules: fly until ground contact
    /// (a hard cap of t = 10⁶ still applies).
    pub unbounded: bool,
}

/// The recorded flight.
#[derive(Clone, Debug)]
pub struct SimResult {
    /// One row at the start of every control interval and a final row at the
    /// exact end (ground contact or termination).
    pub rows: Vec<Row>,
    /// Why the flight ended.
    pub outcome: Outcome,
    /// Landing (or end) time T.
    pub t: f64,
    /// End state.
    pub end: State<f64>,
    /// E = Σ τ² Δt.
    pub energy: f64,
}

/// Flies `spec` at precision `R` from rest at (`spec.x0`, 0) with angle `spec.theta0`.
///
/// # Errors
/// Invalid parameters or start state.
pub fn simulate<R: Real>(spec: &SimSpec) -> Result<SimResult, SimulateError> {
    // θ0 beyond ±2π is reduced (f32 cannot turn a huge angle).
    let theta0 = reduce_theta0(spec.theta0);
    let start = State::at_rest(spec.x0, 0.0, theta0);
    simulate_from::<R>(spec, &start)
}

/// Flies `spec` at precision `R` from the state `start` (any state above the
/// ground; `spec.x0` and `spec.theta0` are ignored). The clock starts at 0.
///
/// # Errors
/// Invalid parameters or start state.
pub fn simulate_from<R: Real>(
    spec: &SimSpec,
    start: &State<f64>,
) -> Result<SimResult, SimulateError> {
    if let Some(&bad) = spec.schedule.0.iter().find(|t| !t.is_finite()) {
        return Err(SimulateError::NonFiniteTorque(bad));
    }
    let params = Params::<R>::new(R::from_f64(spec.beta), R::from_f64(spec.rho))?;
    let mut task = TaskConfig::<R>::new(Objective::Time).with_substeps(spec.substeps);
    if spec.unbounded {
        task.x_min = R::from_f64(-1e30);
        task.x_max = R::from_f64(1e30);
        task.t_max = R::from_f64(1e6);
    }
    task.validate()?;
    let start: State<R> = start.cast();
    let mut ep = Episode::new(params, task, start).map_err(SimulateError::Episode)?;
    let mut rows = Vec::new();
    let mut k = 0usize;
    let outcome = loop {
        let tau = R::from_f64(spec.schedule.at(k));
        rows.push(row(ep.time(), ep.state(), tau.to_f64()));
        let step = ep.step_torque(tau).map_err(SimulateError::Episode)?;
        k += 1;
        if let Some(o) = step.outcome {
            rows.push(row(ep.time(), ep.state(), tau.to_f64()));
            break o;
        }
    };
    Ok(SimResult {
        rows,
        outcome,
        t: ep.time().to_f64(),
        end: ep.state().cast(),
        energy: ep.energy().to_f64(),
    })
}

/// Writes the trajectory CSV ([`crate::fsio::write_output`]: atomic, and an
/// existing file this run did not write is kept unless `--force`).
///
/// # Errors
/// The file may not or cannot be written.
pub fn write_csv(path: &Path, header: &str, rows: &[Vec<f64>]) -> Result<(), SimulateError> {
    crate::fsio::write_output(path, csv_text(header, rows).as_bytes())?;
    Ok(())
}

/// The text [`write_csv`] writes: `header`, then one line per row, each
/// value in Rust's shortest round-trip form.
pub fn csv_text(header: &str, rows: &[Vec<f64>]) -> String {
    let mut text = String::with_capacity(64 * (rows.len() + 1));
    text.push_str(header);
    text.push('\n');
    for r in rows {
        for (i, v) in r.iter().enumerate() {
            if i > 0 {
                text.push(',');
            }
            let _ = write!(text, "{v:?}");
        }
        text.push('\n');
    }
    text
}

/// The one-line summary printed after a flight.
pub fn summary(outcome: Outcome, t: f64, end: &State<f64>, energy: f64) -> String {
    format!(
        "outcome={} T={:.6} x_T={:.6} theta_T={:.4}deg E={:.6}",
        outcome,
        t,
        end.x,
        glider_core::wrap_angle(end.theta).to_degrees(),
        energy
    )
}
