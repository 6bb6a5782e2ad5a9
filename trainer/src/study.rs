//! Seed studies: how long training runs take to reach a figure, and their
//! learning curves, read back from run directories (`evals.csv`,
//! `episodes.csv`, `config.toml` as `glider train` writes them).
//!
//! Time to a figure is the wall-clock (`wall_s` of `evals.csv`, counted
//! across resumes) of the first periodic deterministic evaluation from the
//! origin that lands within the tolerance with a cost at most the bound. The
//! median over runs counts a run that never reached it as infinitely slow, so
//! a median is reported only when more than half of the runs reached it.

pub use crate::common::csvlog::EvalRow;
use crate::common::csvlog::{self, EpisodeRow, LogError};
use glider_core::{Objective, THETA_TOLERANCE_DEG, X_GOAL, X_TOLERANCE};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Errors while reading a run directory.
#[derive(Debug, thiserror::Error)]
pub enum StudyError {
    /// A file is missing, not a regular file, or too large.
    #[error(transparent)]
    File(#[from] crate::fsio::InputError),
    /// A CSV log that does not read.
    #[error(transparent)]
    Log(#[from] LogError),
    /// The config does not parse.
    #[error("{path}")]
    Config {
        /// The file.
        path: String,
        /// The cause.
        #[source]
        source: toml::de::Error,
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
    pub fn for_objective(o: Objective) -> Self {
        Self {
            dx: X_TOLERANCE,
            dtheta_deg: THETA_TOLERANCE_DEG,
            max_cost: match o {
                Objective::Time => 121.0,
                Objective::Energy => 4.5,
            },
        }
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
    /// Algorithm from its config (`racer` for run directories from before
    /// `--algo`).
    pub algo: String,
    /// Objective from its config.
    pub objective: Objective,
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

/// Reads `evals.csv`.
///
/// # Errors
/// A missing file, column or number.
pub fn read_evals(path: &Path) -> Result<Vec<EvalRow>, StudyError> {
    Ok(csvlog::read(path)?)
}

/// Reads `episodes.csv`.
///
/// # Errors
/// A missing file, column or number.
pub fn read_episodes(path: &Path) -> Result<Vec<EpisodeRow>, StudyError> {
    Ok(csvlog::read(path)?)
}

/// The learning curve of `episodes.csv`: mean |x_T − 100| of the landed
/// episodes in blocks of `block` episodes; and the last episode.
///
/// # Errors
/// A missing file, column or number.
pub fn learning_curve(path: &Path, block: u64) -> Result<(u64, Vec<CurvePoint>), StudyError> {
    Ok(curve_of(&read_episodes(path)?, block))
}

/// The learning curve of episode rows (see [`learning_curve`]).
pub fn curve_of(rows: &[EpisodeRow], block: u64) -> (u64, Vec<CurvePoint>) {
    let block = block.max(1);
    let mut curve = Vec::new();
    let (mut sum, mut n, mut last) = (0.0, 0usize, 0u64);
    let mut cur_block = None;
    for r in rows {
        let ep = r.episode;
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
        if r.landed() {
            sum += (r.x_t - X_GOAL).abs();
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
    (last, curve)
}

/// What `glider study` reads of a run's `config.toml`: the algorithm, the
/// objective and the seed (every algorithm's config has the latter two).
#[derive(Debug, Deserialize)]
pub struct RunConfig {
    /// `algo` (absent in run directories from before `--algo`: Racer).
    #[serde(default = "racer_name")]
    pub algo: String,
    /// The objective.
    #[serde(default = "time")]
    pub objective: Objective,
    /// The seed.
    #[serde(default = "one")]
    pub seed: u64,
}

fn racer_name() -> String {
    "racer".into()
}
fn time() -> Objective {
    Objective::Time
}
fn one() -> u64 {
    1
}

/// Reads a run directory's `config.toml`.
///
/// # Errors
/// A missing file or a config that does not parse.
pub fn read_run_config(dir: &Path) -> Result<RunConfig, StudyError> {
    let cfg_path = dir.join("config.toml");
    let text = crate::fsio::read_text(&cfg_path, crate::fsio::MAX_CONFIG_BYTES)?;
    toml::from_str(&text).map_err(|source| StudyError::Config {
        path: cfg_path.display().to_string(),
        source,
    })
}

/// Summarises one run directory against the figure that `figure` gives for
/// the run's objective (e.g. [`Figure::for_objective`]).
///
/// # Errors
/// Missing or malformed files.
pub fn summarize(
    dir: &Path,
    figure: impl FnOnce(Objective) -> Figure,
    block: u64,
) -> Result<RunSummary, StudyError> {
    let cfg = read_run_config(dir)?;
    let figure = figure(cfg.objective);
    let evals = read_evals(&dir.join("evals.csv"))?;
    let (episodes, curve) = learning_curve(&dir.join("episodes.csv"), block)?;
    let cost = |r: &EvalRow| match cfg.objective {
        Objective::Time => r.t,
        Objective::Energy => r.e,
    };
    let within: Vec<&EvalRow> = evals
        .iter()
        .filter(|r| r.lands_within(figure.dx, figure.dtheta_deg))
        .collect();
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
        algo: cfg.algo,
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
