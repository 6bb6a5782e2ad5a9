//! Seed studies: how long training runs take to reach a figure, and their
//! learning curves, read back from run directories (`evals.csv`,
//! `episodes.csv`, `config.toml` as `glider train` writes them).
//!
//! Time to a figure is the wall-clock (`wall_s` of `evals.csv`, counted
//! across resumes) of the first periodic deterministic evaluation from the
//! origin that lands within the tolerance with a cost at most the bound. The
//! median over runs counts a run that never reached it as infinitely slow, so
//! a median is reported only when more than half of the runs reached it.

use crate::racer::{Config, ObjectiveName};
use serde::Serialize;
use std::path::Path;

/// Errors while reading a run directory.
#[derive(Debug, thiserror::Error)]
pub enum StudyError {
    /// A file is missing, not a regular file, or too large.
    #[error(transparent)]
    File(#[from] crate::fsio::InputError),
    /// A file is unreadable.
    #[error("cannot read {path}: {msg}")]
    Read {
        /// The file.
        path: String,
        /// The cause.
        msg: String,
    },
    /// A row or the config does not parse.
    #[error("{path}: {msg}")]
    Parse {
        /// The file.
        path: String,
        /// What is wrong.
        msg: String,
    },
}

/// A figure to reach: landing tolerance and a bound on the objective's cost.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Figure {
    /// Largest |x_T − 100|.
    pub dx: f64,
    /// Largest |θ_T − 45°| in degrees.
    pub dtheta_deg: f64,
    /// Largest T (time objective) or E (energy objective).
    pub max_cost: f64,
}

impl Figure {
    /// The figures: within 0.1 and 1°, and T ≤ 121 (time) or
    /// E ≤ 4.5 (energy).
    pub fn for_objective(o: ObjectiveName) -> Self {
        Self {
            dx: 0.1,
            dtheta_deg: 1.0,
            max_cost: match o {
                ObjectiveName::Time => 121.0,
                ObjectiveName::Energy => 4.5,
            },
        }
    }
}

/// One row of `evals.csv`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct EvalRow {
    /// Episode after which it was taken.
    pub episode: u64,
    /// Environment steps by then.
    pub env_steps: u64,
    /// Wall-clock seconds since the run started.
    pub wall_s: f64,
    /// `landed`, `out_of_bounds`, ...
    pub outcome: String,
    /// Final x.
    pub x_t: f64,
    /// Final θ, degrees in [0, 360).
    pub theta_t_deg: f64,
    /// Landing time.
    pub t: f64,
    /// Energy.
    pub e: f64,
}

impl EvalRow {
    /// Whether it landed within the figure's tolerance.
    pub fn lands_within(&self, f: &Figure) -> bool {
        self.outcome == "landed"
            && (self.x_t - 100.0).abs() <= f.dx
            && (self.theta_t_deg - 45.0).abs() <= f.dtheta_deg
    }
}

/// One point of a learning curve: the stochastic training landings of a
/// block of episodes.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct CurvePoint {
    /// Last episode of the block.
    pub episode: u64,
    /// Mean |x_T − 100| over the landings of the block.
    pub mean_abs_dx: f64,
    /// Landings in the block.
    pub landings: usize,
}

/// What one run directory shows.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RunSummary {
    /// The run directory.
    pub run: String,
    /// Objective from its config.
    pub objective: ObjectiveName,
    /// Seed from its config.
    pub seed: u64,
    /// The figure checked.
    pub figure: Figure,
    /// Episodes in `episodes.csv`.
    pub episodes: u64,
    /// Wall-clock of the last evaluation.
    pub wall_s: f64,
    /// First evaluation landing within the tolerance.
    pub first_landing: Option<EvalRow>,
    /// First evaluation meeting the whole figure.
    pub first_figure: Option<EvalRow>,
    /// Least-cost evaluation within the tolerance.
    pub best: Option<EvalRow>,
    /// Learning curve in blocks of episodes.
    pub curve: Vec<CurvePoint>,
}

fn read_err(path: &Path, e: impl std::fmt::Display) -> StudyError {
    StudyError::Read {
        path: path.display().to_string(),
        msg: e.to_string(),
    }
}

fn parse_err(path: &Path, msg: impl Into<String>) -> StudyError {
    StudyError::Parse {
        path: path.display().to_string(),
        msg: msg.into(),
    }
}

/// Reads the rows of a CSV as string records keyed by the header.
fn records(path: &Path, need: &[&str]) -> Result<Vec<Vec<String>>, StudyError> {
    let file = crate::fsio::open_regular(path, crate::fsio::MAX_CSV_BYTES)?;
    let mut rdr = csv::Reader::from_reader(file);
    let header = rdr.headers().map_err(|e| read_err(path, e))?.clone();
    let mut idx = Vec::new();
    for n in need {
        let i = header
            .iter()
            .position(|h| h == *n)
            .ok_or_else(|| parse_err(path, format!("no column {n:?}")))?;
        idx.push(i);
    }
    let mut out = Vec::new();
    for rec in rdr.records() {
        let rec = rec.map_err(|e| parse_err(path, e.to_string()))?;
        out.push(
            idx.iter()
                .map(|&i| rec.get(i).unwrap_or("").to_string())
                .collect(),
        );
    }
    Ok(out)
}

fn num<T: std::str::FromStr>(path: &Path, row: usize, s: &str) -> Result<T, StudyError> {
    s.parse()
        .map_err(|_| parse_err(path, format!("row {}: {s:?} is not a number", row + 1)))
}

/// Reads `evals.csv`.
///
/// # Errors
/// A missing file, column or number.
pub fn read_evals(path: &Path) -> Result<Vec<EvalRow>, StudyError> {
    let cols = [
        "episode",
        "env_steps",
        "wall_s",
        "outcome",
        "x_T",
        "theta_T",
        "T",
        "E",
    ];
    let mut out = Vec::new();
    for (i, r) in records(path, &cols)?.iter().enumerate() {
        out.push(EvalRow {
            episode: num(path, i, &r[0])?,
            env_steps: num(path, i, &r[1])?,
            wall_s: num(path, i, &r[2])?,
            outcome: r[3].clone(),
            x_t: num(path, i, &r[4])?,
            theta_t_deg: num(path, i, &r[5])?,
            t: num(path, i, &r[6])?,
            e: num(path, i, &r[7])?,
        });
    }
    Ok(out)
}

/// The learning curve of a per-episode CSV (`episode, x_T, outcome`): mean
/// |x_T − 100| of the landed episodes in blocks of `block` episodes.
///
/// # Errors
/// A missing file, column or number.
pub fn learning_curve(path: &Path, block: u64) -> Result<(u64, Vec<CurvePoint>), StudyError> {
    let block = block.max(1);
    let mut curve = Vec::new();
    let (mut sum, mut n, mut last) = (0.0, 0usize, 0u64);
    let mut cur_block = None;
    for (i, r) in records(path, &["episode", "x_T", "outcome"])?
        .iter()
        .enumerate()
    {
        let ep: u64 = num(path, i, &r[0])?;
        let b = (ep.max(1) - 1) / block;
        if cur_block.is_some_and(|c| c != b) {
            curve.push(CurvePoint {
                episode: last,
                mean_abs_dx: if n > 0 { sum / n as f64 } else { f64::NAN },
                landings: n,
            });
            (sum, n) = (0.0, 0);
        }
        cur_block = Some(b);
        last = ep;
        if r[2] == "landed" {
            let x: f64 = num(path, i, &r[1])?;
            sum += (x - 100.0).abs();
            n += 1;
        }
    }
    if cur_block.is_some() {
        curve.push(CurvePoint {
            episode: last,
            mean_abs_dx: if n > 0 { sum / n as f64 } else { f64::NAN },
            landings: n,
        });
    }
    Ok((last, curve))
}

/// Summarises one run directory against the figure that `figure` gives for
/// the run's objective (e.g. [`Figure::for_objective`]).
///
/// # Errors
/// Missing or malformed files.
pub fn summarize(
    dir: &Path,
    figure: impl FnOnce(ObjectiveName) -> Figure,
    block: u64,
) -> Result<RunSummary, StudyError> {
    let cfg_path = dir.join("config.toml");
    let text = crate::fsio::read_text(&cfg_path, crate::fsio::MAX_CONFIG_BYTES)?;
    let cfg: Config = toml::from_str(&text).map_err(|e| parse_err(&cfg_path, e.to_string()))?;
    let figure = figure(cfg.objective);
    let evals = read_evals(&dir.join("evals.csv"))?;
    let (episodes, curve) = learning_curve(&dir.join("episodes.csv"), block)?;
    let cost = |r: &EvalRow| match cfg.objective {
        ObjectiveName::Time => r.t,
        ObjectiveName::Energy => r.e,
    };
    let within: Vec<&EvalRow> = evals.iter().filter(|r| r.lands_within(&figure)).collect();
    let first_landing = within.first().map(|r| (*r).clone());
    let first_figure = within
        .iter()
        .find(|r| cost(r) <= figure.max_cost)
        .map(|r| (*r).clone());
    let best = within
        .iter()
        .min_by(|a, b| cost(a).total_cmp(&cost(b)))
        .map(|r| (*r).clone());
    Ok(RunSummary {
        run: dir.display().to_string(),
        objective: cfg.objective,
        seed: cfg.seed,
        figure,
        episodes,
        wall_s: evals.last().map_or(0.0, |r| r.wall_s),
        first_landing,
        first_figure,
        best,
        curve,
    })
}

/// The median of values where `None` stands for "never" (+∞); `None` if the
/// median itself is never (half or more of the values are `None`) or there
/// are no values.
pub fn median_or_never(values: &[Option<f64>]) -> Option<f64> {
    let mut v: Vec<f64> = values.iter().map(|x| x.unwrap_or(f64::INFINITY)).collect();
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    let m = if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    };
    m.is_finite().then_some(m)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn median_counts_never_as_slowest() {
        assert_eq!(
            median_or_never(&[Some(3.0), Some(1.0), Some(2.0)]),
            Some(2.0)
        );
        assert_eq!(median_or_never(&[Some(3.0), None, Some(1.0)]), Some(3.0));
        assert_eq!(median_or_never(&[Some(3.0), None, None]), None);
        assert_eq!(median_or_never(&[Some(1.0), Some(3.0)]), Some(2.0));
        assert_eq!(median_or_never(&[]), None);
    }
}
