//! Summary statistics of a robustness study, per condition: how many
//! flights landed, how many within the landing tolerances, and the median
//! and 90th percentile of the landing errors, T and E.

use super::{Condition, FlightRecord};
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;

/// Landing within this distance of x_G counts as "near" (paper Fig. 4's
/// "neighbourhood of the target").
pub const NEAR_X: f64 = 1.0;
/// The project's landing tolerance in x.
pub const TOL_X: f64 = 0.1;
/// Perch angle within this many degrees of 45° counts as a perch.
pub const NEAR_THETA_DEG: f64 = 5.0;
/// The project's landing tolerance in θ (degrees).
pub const TOL_THETA_DEG: f64 = 1.0;

/// Median and 90th percentile of a quantity.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Quantiles {
    /// Median.
    pub median: f64,
    /// 90th percentile.
    pub p90: f64,
}

impl Quantiles {
    /// Of `values` (NaN if empty; the nearest-rank definition).
    pub fn of(mut values: Vec<f64>) -> Self {
        if values.is_empty() {
            return Self {
                median: f64::NAN,
                p90: f64::NAN,
            };
        }
        values.sort_by(f64::total_cmp);
        let at = |q: f64| {
            let k = ((q * values.len() as f64).ceil() as usize).clamp(1, values.len());
            values[k - 1]
        };
        Self {
            median: at(0.5),
            p90: at(0.9),
        }
    }
}

/// The summary of one condition (`summary.json`'s `conditions[i]`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ConditionSummary {
    /// The condition.
    pub condition: Condition,
    /// Flights flown.
    pub flights: u64,
    /// Fraction that touched the ground (not out of bounds, not timed out).
    pub landed: f64,
    /// Fraction landed with |x_T − 100| ≤ 1.
    pub x_within_1: f64,
    /// Fraction landed with |x_T − 100| ≤ 0.1.
    pub x_within_0_1: f64,
    /// Fraction landed with |θ_T − 45°| ≤ 5°.
    pub theta_within_5deg: f64,
    /// Fraction landed with |θ_T − 45°| ≤ 1°.
    pub theta_within_1deg: f64,
    /// Fraction landed with |x_T − 100| ≤ 1 and |θ_T − 45°| ≤ 5°.
    pub both_1_and_5deg: f64,
    /// Fraction landed with |x_T − 100| ≤ 0.1 and |θ_T − 45°| ≤ 1° (the
    /// project's landing tolerance).
    pub both_0_1_and_1deg: f64,
    /// |x_T − 100| over all flights.
    pub x_error: Quantiles,
    /// |θ_T − 45°| (degrees, θ_T wrapped into [0, 360)) over all flights.
    pub theta_error_deg: Quantiles,
    /// Flight time T over all flights.
    pub t: Quantiles,
    /// Energy E over all flights.
    pub e: Quantiles,
}

/// Summarises the flights of condition `index`.
pub fn summarise(
    index: usize,
    condition: &Condition,
    flights: &[FlightRecord],
) -> ConditionSummary {
    let mine: Vec<&FlightRecord> = flights.iter().filter(|f| f.condition == index).collect();
    let n = mine.len().max(1) as f64;
    let frac = |p: &dyn Fn(&FlightRecord) -> bool| mine.iter().filter(|f| p(f)).count() as f64 / n;
    let landed = |f: &FlightRecord| f.outcome == glider_core::Outcome::Landed.name();
    let dx = |f: &FlightRecord| (f.x_t - 100.0).abs();
    let dth = |f: &FlightRecord| (f.theta_t_deg - 45.0).abs();
    ConditionSummary {
        condition: condition.clone(),
        flights: mine.len() as u64,
        landed: frac(&|f| landed(f)),
        x_within_1: frac(&|f| landed(f) && dx(f) <= NEAR_X),
        x_within_0_1: frac(&|f| landed(f) && dx(f) <= TOL_X),
        theta_within_5deg: frac(&|f| landed(f) && dth(f) <= NEAR_THETA_DEG),
        theta_within_1deg: frac(&|f| landed(f) && dth(f) <= TOL_THETA_DEG),
        both_1_and_5deg: frac(&|f| landed(f) && dx(f) <= NEAR_X && dth(f) <= NEAR_THETA_DEG),
        both_0_1_and_1deg: frac(&|f| landed(f) && dx(f) <= TOL_X && dth(f) <= TOL_THETA_DEG),
        x_error: Quantiles::of(mine.iter().map(|f| dx(f)).collect()),
        theta_error_deg: Quantiles::of(mine.iter().map(|f| dth(f)).collect()),
        t: Quantiles::of(mine.iter().map(|f| f.t).collect()),
        e: Quantiles::of(mine.iter().map(|f| f.e).collect()),
    }
}

/// `summary.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// The policy file flown.
    pub policy: String,
    /// The start set (`origin`, `paper`, `train` or the start file).
    pub starts: String,
    /// The seed.
    pub seed: u64,
    /// Body precision (`f32` or `f64`).
    pub precision: String,
    /// Wall-clock of all flights, seconds.
    pub wall_s: f64,
    /// Flights per second over all conditions.
    pub flights_per_s: f64,
    /// Threads used.
    pub threads: usize,
    /// One entry per condition.
    pub conditions: Vec<ConditionSummary>,
}

fn pct(f: f64) -> String {
    format!("{:.1}%", 100.0 * f)
}

/// `summary.md`: one table row per condition.
pub fn markdown(s: &Summary) -> String {
    let mut md = String::new();
    let _ = writeln!(
        md,
        "# Robustness of `{}`\n\nStarts: `{}`; seed {}; body {}; {} flights in {:.1} s ({:.0} flights/s, {} threads).\n",
        s.policy,
        s.starts,
        s.seed,
        s.precision,
        s.conditions.iter().map(|c| c.flights).sum::<u64>(),
        s.wall_s,
        s.flights_per_s,
        s.threads
    );
    md.push_str(
        "| condition | flights | landed | \\|x_T−100\\| ≤ 1 | ≤ 0.1 | \\|θ_T−45°\\| ≤ 5° | ≤ 1° | both ≤ 1, 5° | both ≤ 0.1, 1° | \\|x_T−100\\| median / p90 | \\|θ_T−45°\\| median / p90 | T median / p90 | E median / p90 |\n",
    );
    md.push_str("|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
    for c in &s.conditions {
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {:.3} / {:.3} | {:.2}° / {:.2}° | {:.1} / {:.1} | {:.2} / {:.2} |",
            c.condition.name,
            c.flights,
            pct(c.landed),
            pct(c.x_within_1),
            pct(c.x_within_0_1),
            pct(c.theta_within_5deg),
            pct(c.theta_within_1deg),
            pct(c.both_1_and_5deg),
            pct(c.both_0_1_and_1deg),
            c.x_error.median,
            c.x_error.p90,
            c.theta_error_deg.median,
            c.theta_error_deg.p90,
            c.t.median,
            c.t.p90,
            c.e.median,
            c.e.p90
        );
    }
    md.push_str(
        "\nFractions are of all flights; a flight that left −50 ≤ x ≤ 200 or ran past t = 5000 counts as not landed. θ_T is wrapped into [0°, 360°) before |θ_T − 45°| is taken, as in the task's terminal reward.\n",
    );
    md
}
