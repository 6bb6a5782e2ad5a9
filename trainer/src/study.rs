//! Seed studies: how long training runs take to reach a figure, and their
//! learning curves, read back from run directories (`evals.csv`,
//! `episodes.csv`, `config.toml` as `glider train` writes them).
//!
//! Time to a figure is the wall-clock (`wall_s` of `evals.csv`, counted
//! across resumes) of the first periodic deterministic evaluation from the
//! origin that lands within the tolerance with a cost at most the bound. The
//! median over runs counts a run that never reached it as infinitely slow, so
//! a median is reported only when more than half of the runs reached it.
//! With [`Figure::min_val_share`] above 0 an evaluation counts only if that
//! share of its held-out validation flights perches too (within 1 and 5°),
//! the criterion for "perches from any start".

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

/// A figure to reach: landing tolerance and a bound on the objective's cost,
/// of the origin flight, and optionally a share of the held-out validation
/// flights that must perch as well.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Figure {
    /// Largest |x_T − 100|.
    pub dx: f64,
    /// Largest |θ_T − 45°| in degrees.
    pub dtheta_deg: f64,
    /// Largest T (time objective) or E (energy objective).
    pub max_cost: f64,
    /// Least share (0 to 1) of the evaluation's validation flights that land
    /// within |x_T − 100| ≤ 1 and |θ_T − 45°| ≤ 5° (`val_within_1_5deg`);
    /// 0 checks the origin flight only. An evaluation without validation
    /// flights (logs from before the validation set) meets only 0.
    pub min_val_share: f64,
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
            min_val_share: 0.0,
        }
    }

    /// Whether evaluation `r` lands within the tolerance and meets the
    /// validation share (its cost is not checked).
    pub fn lands(&self, r: &EvalRow) -> bool {
        if !r.lands_within(self.dx, self.dtheta_deg) {
            return false;
        }
        if self.min_val_share <= 0.0 {
            return true;
        }
        r.val_flights > 0
            && f64::from(r.val_within_1_5deg) >= self.min_val_share * f64::from(r.val_flights)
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
    /// First evaluation landing within the tolerance (and meeting the
    /// validation share, [`Figure::lands`]).
    pub first_landing: Option<EvalRow>,
    /// First evaluation meeting the whole figure.
    pub first_figure: Option<EvalRow>,
    /// Least-cost evaluation within the tolerance (and meeting the
    /// validation share).
    pub best: Option<EvalRow>,
    /// Learning curve in blocks of episodes.
    pub curve: Vec<CurvePoint>,
    /// How the stochastic training landings centre on the goal (paper Fig. 7).
    pub landings: LandingStats,
}

/// Episodes in the rolling window of [`LandingStats::to_rolling_mean`].
pub const ROLLING_WINDOW: usize = 100;
/// Landings counted by [`LandingStats::last_within_1`].
pub const LAST_LANDINGS: usize = 1000;

/// The training landings of one run against the goal x_G = 100: when they
/// centred on it and how they ended.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LandingStats {
    /// Episodes in the rolling window ([`ROLLING_WINDOW`]).
    pub window: usize,
    /// First episode after which the mean |x_T − 100| over the last `window`
    /// episodes (every episode, landed or not, at its final x) is below
    /// [`X_TOLERANCE_TRAINING`]; `None` if never.
    pub to_rolling_mean: Option<Hit>,
    /// Landings counted at the end ([`LAST_LANDINGS`], fewer if the run
    /// landed fewer times).
    pub last: usize,
    /// Fraction of those landings with |x_T − 100| ≤ 1 (`None` without any
    /// landing).
    pub last_within_1: Option<f64>,
}

/// Where in a run something first happened.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Hit {
    /// The episode.
    pub episode: u64,
    /// Environment steps at the end of that episode.
    pub env_steps: u64,
    /// Wall-clock at that episode, seconds: interpolated in the episode
    /// number between the periodic evaluations of `evals.csv` (which carry
    /// the run's wall-clock), from 0 at episode 0.
    pub wall_s: f64,
}

/// The band of the rolling-mean criterion: |x_T − 100| < 1.
pub const X_TOLERANCE_TRAINING: f64 = 1.0;

/// Wall-clock at `episode` from the evaluations' (episode, wall_s) pairs:
/// linear between them, from (0, 0), at the last evaluation's rate beyond it.
fn wall_at(evals: &[EvalRow], episode: u64) -> f64 {
    let (mut e0, mut w0) = (0.0, 0.0);
    for r in evals {
        let (e1, w1) = (r.episode as f64, r.wall_s);
        if episode as f64 <= e1 {
            return if e1 > e0 {
                w0 + (w1 - w0) * (episode as f64 - e0) / (e1 - e0)
            } else {
                w1
            };
        }
        (e0, w0) = (e1, w1);
    }
    if e0 > 0.0 {
        w0 * episode as f64 / e0
    } else {
        0.0
    }
}

/// The landing statistics of a run's episode rows (see [`LandingStats`]).
pub fn landing_stats(
    rows: &[EpisodeRow],
    evals: &[EvalRow],
    window: usize,
    last: usize,
) -> LandingStats {
    let window = window.max(1);
    let mut to_rolling_mean = None;
    let mut sum = 0.0;
    for (i, r) in rows.iter().enumerate() {
        sum += (r.x_t - X_GOAL).abs();
        if i >= window {
            sum -= (rows[i - window].x_t - X_GOAL).abs();
        }
        if i + 1 >= window && sum / (window as f64) < X_TOLERANCE_TRAINING {
            to_rolling_mean = Some(Hit {
                episode: r.episode,
                env_steps: r.env_steps,
                wall_s: wall_at(evals, r.episode),
            });
            break;
        }
    }
    let landed: Vec<&EpisodeRow> = rows.iter().filter(|r| r.landed()).collect();
    let tail = &landed[landed.len().saturating_sub(last)..];
    let within = tail
        .iter()
        .filter(|r| (r.x_t - X_GOAL).abs() <= X_TOLERANCE_TRAINING)
        .count();
    LandingStats {
        window,
        to_rolling_mean,
        last: tail.len(),
        last_within_1: (!tail.is_empty()).then(|| within as f64 / tail.len() as f64),
    }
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
    let rows = read_episodes(&dir.join("episodes.csv"))?;
    let (episodes, curve) = curve_of(&rows, block);
    let landings = landing_stats(&rows, &evals, ROLLING_WINDOW, LAST_LANDINGS);
    let cost = |r: &EvalRow| r.cost(cfg.objective);
    let within: Vec<&EvalRow> = evals.iter().filter(|r| figure.lands(r)).collect();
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
        landings,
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

    fn ep(episode: u64, x_t: f64, landed: bool) -> EpisodeRow {
        EpisodeRow {
            episode,
            env_steps: 100 * episode,
            x_t,
            theta_t_deg: 45.0,
            t: 100.0,
            e: 1.0,
            ret: 0.0,
            outcome: if landed { "landed" } else { "out_of_bounds" }.into(),
        }
    }

    fn eval(episode: u64, wall_s: f64) -> EvalRow {
        EvalRow {
            episode,
            env_steps: 100 * episode,
            grad_steps: 0,
            wall_s,
            outcome: "landed".into(),
            x_t: 100.0,
            theta_t_deg: 45.0,
            t: 100.0,
            e: 1.0,
            val_flights: 0,
            val_landed: 0,
            val_within_1: 0,
            val_within_1_5deg: 0,
            val_within_0_1_1deg: 0,
            val_mean_t: f64::NAN,
            val_mean_e: f64::NAN,
            val_mean_err: 0.0,
            conf_flights: 0,
            conf_within_1_5deg: 0,
        }
    }

    #[test]
    fn rolling_mean_counts_every_episode_and_interpolates_wall_clock() {
        // Episodes 1–10 land 50 short, 11–20 at the goal but one of them
        // out of bounds at x = 200 (an error of 100 within the window).
        let mut rows: Vec<EpisodeRow> = (1..=10).map(|i| ep(i, 50.0, true)).collect();
        rows.extend((11..=20).map(|i| ep(i, if i == 12 { 200.0 } else { 100.5 }, i != 12)));
        let evals = [eval(10, 20.0), eval(20, 60.0)];
        let s = landing_stats(&rows, &evals, 5, 4);
        // Window of 5 ending at episode 17 is the first clear of episode 12.
        let hit = s.to_rolling_mean.unwrap();
        assert_eq!((hit.episode, hit.env_steps), (17, 1700));
        assert!((hit.wall_s - 48.0).abs() < 1e-12, "{}", hit.wall_s);
        // The last 4 landings are 17–20, all within ±1.
        assert_eq!(s.last, 4);
        assert_eq!(s.last_within_1, Some(1.0));
        // Never centred: a window of 20 includes the short landings.
        let s = landing_stats(&rows, &evals, 20, 1000);
        assert_eq!(s.to_rolling_mean, None);
        assert_eq!(s.last, 19);
        assert!((s.last_within_1.unwrap() - 9.0 / 19.0).abs() < 1e-12);
        // Beyond the last evaluation the wall-clock goes on at its rate.
        assert!((wall_at(&evals, 30) - 90.0).abs() < 1e-12);
        assert_eq!(landing_stats(&[], &[], 5, 5).last_within_1, None);
    }
}
