//! The body and settings behind a trajectory CSV, carried in a sidecar file.
//!
//! A trajectory CSV (`t,x,y,theta,u,v,w,tau`) holds states, not the body that
//! flew them. `glider simulate --out F.csv` and `glider eval --out F.csv`
//! therefore also write `F.meta.json` beside it (the CSV's extension replaced
//! by `meta.json`) with β, ρ*, Δt, the substeps and the precision. The CSV
//! itself keeps exactly its header line and rows, so every reader of these
//! files works unchanged; `glider plot --style paper` reads the sidecar (or
//! `--beta`/`--rho` flags) to draw the body at its true aspect ratio and to fly
//! the passive branches.

use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use thiserror::Error;

/// What flew a trajectory.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FlightMeta {
    /// The columns of the CSV, `t,x,y,theta,u,v,w,tau`.
    pub columns: String,
    /// Aspect ratio β of the body.
    pub beta: f64,
    /// Density ratio ρ* of the body.
    pub rho: f64,
    /// Control interval Δt (the spacing of the rows but the last).
    pub dt: f64,
    /// RK4 substeps per control interval.
    pub substeps: u32,
    /// Precision of the simulated body, `f64` or `f32`.
    pub precision: String,
    /// The command that wrote the CSV (`glider simulate`, `glider eval`).
    pub writer: String,
    /// The policy file flown, for `glider eval`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub policy: Option<String>,
}

impl FlightMeta {
    /// The sidecar of a closed-loop flight of the policy file `policy`
    /// (metadata `md`) on a body of `precision`, written by `writer`.
    pub fn of_policy(
        md: &policy_runtime::Metadata,
        precision: crate::flight::eval::Precision,
        writer: &str,
        policy: &Path,
    ) -> Self {
        Self {
            columns: COLUMNS.into(),
            beta: md.beta,
            rho: md.rho,
            dt: md.dt,
            substeps: md.substeps,
            precision: format!("{precision:?}").to_lowercase(),
            writer: writer.into(),
            policy: Some(policy.display().to_string()),
        }
    }
}

/// Reading or writing a sidecar failed.
#[derive(Debug, Error)]
pub enum MetaError {
    /// The file could not be read or written.
    #[error("cannot {action} {path}")]
    Io {
        /// `read` or `write`.
        action: &'static str,
        /// The sidecar.
        path: String,
        /// The OS error.
        source: std::io::Error,
    },
    /// The trajectory CSV itself could not be written.
    #[error(transparent)]
    Csv(#[from] crate::flight::simulate::SimulateError),
    /// An output that may not or cannot be written.
    #[error(transparent)]
    Output(#[from] crate::fsio::OutputError),
    /// The sidecar is not valid JSON of a [`FlightMeta`].
    #[error("{path} is not a trajectory sidecar")]
    Parse {
        /// The sidecar.
        path: String,
        /// The parser's error.
        source: serde_json::Error,
    },
}

/// The sidecar of trajectory `csv`: its extension replaced by `meta.json`
/// (`traj.csv` → `traj.meta.json`).
pub fn sidecar_path(csv: &Path) -> PathBuf {
    csv.with_extension("meta.json")
}

/// Writes the sidecar of `csv` ([`crate::fsio::write_output`]: atomic, and
/// an existing sidecar this run did not write is kept unless `--force`).
///
/// # Errors
/// [`MetaError::Output`].
pub fn write(csv: &Path, meta: &FlightMeta) -> Result<(), MetaError> {
    let path = sidecar_path(csv);
    let text = serde_json::to_string_pretty(meta).expect("a FlightMeta serialises") + "\n";
    crate::fsio::write_output(&path, text.as_bytes())?;
    Ok(())
}

/// Reads the sidecar of `csv`, `None` if there is none.
///
/// # Errors
/// A sidecar that exists but cannot be read or parsed.
pub fn read(csv: &Path) -> Result<Option<FlightMeta>, MetaError> {
    let path = sidecar_path(csv);
    let p = path.display().to_string();
    let text = match std::fs::read_to_string(&path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(source) => {
            return Err(MetaError::Io {
                action: "read",
                path: p,
                source,
            })
        }
    };
    serde_json::from_str(&text)
        .map(Some)
        .map_err(|source| MetaError::Parse { path: p, source })
}

/// Writes trajectory `rows` to `csv` (header `t,x,y,theta,u,v,w,tau`) and
/// its sidecar; if the sidecar cannot be written, the CSV is removed again.
///
/// # Errors
/// The CSV or the sidecar cannot be written.
pub fn write_trajectory(csv: &Path, rows: &[Vec<f64>], meta: &FlightMeta) -> Result<(), MetaError> {
    // Both outputs are checked before either is written.
    crate::fsio::check_output(csv)?;
    crate::fsio::check_output(&sidecar_path(csv))?;
    crate::flight::simulate::write_csv(csv, &meta.columns, rows)?;
    if let Err(e) = write(csv, meta) {
        let _ = std::fs::remove_file(csv);
        return Err(e);
    }
    Ok(())
}

/// The trajectory columns every writer uses.
pub const COLUMNS: &str = "t,x,y,theta,u,v,w,tau";
