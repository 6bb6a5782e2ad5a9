//! The flight-pattern classifier (paper section 4, Fig. 3a): bounding,
//! tumbling or mixed, from a flight's rows `t,x,y,theta,u,v,w,tau`.
//!
//! Bounding: glides at a small angle of attack under negative torque,
//! interrupted by bursts of positive torque and 180° turns, so the angular
//! velocity w is near zero most of the time and the torque switches sign.
//! Tumbling: a nearly constant torque and a steady rotation, so w keeps one
//! sign at a nearly constant rate and the angle of attack sweeps through
//! every value. Like the paper's Fig. 2, the classifier leaves out the
//! initial transient and the final perching manoeuvre: it looks at the rows
//! with [`WINDOW`]`.0 · T ≤ t ≤ `[`WINDOW`]`.1 · T`.
//!
//! Features of that window ([`Features`]):
//! - `glide_fraction`: the fraction of the rows at an angle of attack
//!   α = atan(|v| / |u|) below [`GLIDE_ALPHA_DEG`];
//! - `w_cv`: the standard deviation of w over |mean w|;
//! - `tau_sd`: the standard deviation of the torque τ;
//! - `tau_switches`: the sign changes of τ with hysteresis
//!   ±[`TAU_SWITCH`] (a change counts once τ has crossed from below −0.2 to
//!   above 0.2 or back);
//! - `half_turns`: the net rotation (θ_end − θ_start) / π.
//!
//! Verdict ([`classify_window`]): **bounding** if `glide_fraction ≥`
//! [`BOUNDING_GLIDE`], `w_cv ≥` [`BOUNDING_W_CV`] and `tau_switches ≥`
//! [`BOUNDING_SWITCHES`]; **tumbling** if `glide_fraction ≤`
//! [`TUMBLING_GLIDE`], `w_cv ≤` [`TUMBLING_W_CV`], `tau_sd ≤`
//! [`TUMBLING_TAU_SD`] and `|half_turns| ≥` [`TUMBLING_HALF_TURNS`]; else
//! **mixed**. The whole window's verdict is [`classify`]'s, except that a
//! window whose first half bounds and second half tumbles (or the reverse)
//! is mixed: the policy alternated between the two patterns. A window of
//! fewer than [`MIN_ROWS`] rows is **undetermined**.
//!
//! The thresholds sit between the committed policies' flights: the
//! time-optimal (0.1, 100) and (0.1, 200) flights glide 56% and 54% of the
//! window with w_cv 0.96 and 0.90 and 19 and 14 torque switches; the
//! energy-optimal (0.1, 200) flight, a steady tumble, glides 27% with w_cv
//! 0.15 and τ's standard deviation 0.04.
use serde::{Deserialize, Serialize};

/// The part of the flight looked at, as fractions of its duration T.
pub const WINDOW: (f64, f64) = (0.15, 0.85);
/// Angle of attack below which a row counts as gliding (degrees).
pub const GLIDE_ALPHA_DEG: f64 = 20.0;
/// Hysteresis of a torque sign change.
pub const TAU_SWITCH: f64 = 0.2;
/// Least gliding fraction of a bounding flight.
pub const BOUNDING_GLIDE: f64 = 0.4;
/// Least w_cv of a bounding flight (rotation in bursts).
pub const BOUNDING_W_CV: f64 = 0.5;
/// Least torque sign changes of a bounding flight (one burst: two).
pub const BOUNDING_SWITCHES: u32 = 2;
/// Largest gliding fraction of a tumbling flight (a uniform sweep of α over
/// 0 … 90° gives 20/90 ≈ 0.22).
pub const TUMBLING_GLIDE: f64 = 0.35;
/// Largest w_cv of a tumbling flight (steady rotation).
pub const TUMBLING_W_CV: f64 = 0.35;
/// Largest torque standard deviation of a tumbling flight.
pub const TUMBLING_TAU_SD: f64 = 0.25;
/// Least net rotation of a tumbling flight, in half turns.
pub const TUMBLING_HALF_TURNS: f64 = 2.0;
/// Fewest rows in the window for a verdict.
pub const MIN_ROWS: usize = 20;

/// A flight pattern.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Pattern {
    /// Glides at small angle of attack interrupted by 180° turns.
    Bounding,
    /// Steady rotation under nearly constant torque.
    Tumbling,
    /// Both, or neither clearly.
    Mixed,
    /// Too short a flight to tell.
    Undetermined,
}

impl Pattern {
    /// `bounding`, `tumbling`, `mixed` or `undetermined`.
    pub fn name(self) -> &'static str {
        match self {
            Pattern::Bounding => "bounding",
            Pattern::Tumbling => "tumbling",
            Pattern::Mixed => "mixed",
            Pattern::Undetermined => "undetermined",
        }
    }
}

/// The features of a window of a flight (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Features {
    /// Rows in the window.
    pub rows: usize,
    /// Fraction of rows with α < [`GLIDE_ALPHA_DEG`].
    pub glide_fraction: f64,
    /// sd(w) / |mean(w)|.
    pub w_cv: f64,
    /// sd(τ).
    pub tau_sd: f64,
    /// Mean τ.
    pub tau_mean: f64,
    /// Sign changes of τ with hysteresis ±[`TAU_SWITCH`].
    pub tau_switches: u32,
    /// (θ_end − θ_start) / π.
    pub half_turns: f64,
}

fn mean_sd(v: impl Iterator<Item = f64> + Clone) -> (f64, f64) {
    let n = v.clone().count().max(1) as f64;
    let m = v.clone().sum::<f64>() / n;
    let var = v.map(|x| (x - m) * (x - m)).sum::<f64>() / n;
    (m, var.sqrt())
}

/// The features of `rows` (each `t,x,y,theta,u,v,w,tau`), all of them.
pub fn features(rows: &[Vec<f64>]) -> Features {
    let rows: Vec<&Vec<f64>> = rows.iter().filter(|r| r.len() >= 8).collect();
    let n = rows.len();
    let glide = rows
        .iter()
        .filter(|r| r[5].abs().atan2(r[4].abs()).to_degrees() < GLIDE_ALPHA_DEG)
        .count();
    let (wm, wsd) = mean_sd(rows.iter().map(|r| r[6]));
    let (tm, tsd) = mean_sd(rows.iter().map(|r| r[7]));
    let mut switches = 0;
    let mut side = 0i8;
    for r in &rows {
        let s = if r[7] > TAU_SWITCH {
            1
        } else if r[7] < -TAU_SWITCH {
            -1
        } else {
            0
        };
        if s != 0 {
            if side != 0 && s != side {
                switches += 1;
            }
            side = s;
        }
    }
    let half_turns = match (rows.first(), rows.last()) {
        (Some(a), Some(b)) => (b[3] - a[3]) / std::f64::consts::PI,
        _ => 0.0,
    };
    Features {
        rows: n,
        glide_fraction: glide as f64 / n.max(1) as f64,
        w_cv: if wm.abs() > 0.0 {
            wsd / wm.abs()
        } else {
            f64::INFINITY
        },
        tau_sd: tsd,
        tau_mean: tm,
        tau_switches: switches,
        half_turns,
    }
}

/// The verdict on one window's features (the module docs give the rule).
pub fn classify_window(f: &Features) -> Pattern {
    if f.rows < MIN_ROWS {
        Pattern::Undetermined
    } else if f.glide_fraction >= BOUNDING_GLIDE
        && f.w_cv >= BOUNDING_W_CV
        && f.tau_switches >= BOUNDING_SWITCHES
    {
        Pattern::Bounding
    } else if f.glide_fraction <= TUMBLING_GLIDE
        && f.w_cv <= TUMBLING_W_CV
        && f.tau_sd <= TUMBLING_TAU_SD
        && f.half_turns.abs() >= TUMBLING_HALF_TURNS
    {
        Pattern::Tumbling
    } else {
        Pattern::Mixed
    }
}

/// The rows of the [`WINDOW`] of a flight.
pub fn window(rows: &[Vec<f64>]) -> &[Vec<f64>] {
    let Some(t_end) = rows.last().and_then(|r| r.first()).copied() else {
        return rows;
    };
    let lo = rows.partition_point(|r| r.first().is_some_and(|&t| t < WINDOW.0 * t_end));
    let hi = rows.partition_point(|r| r.first().is_some_and(|&t| t <= WINDOW.1 * t_end));
    &rows[lo..hi.max(lo)]
}

/// A flight's pattern and the features of its window.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Verdict {
    /// The pattern.
    pub pattern: Pattern,
    /// The window's features.
    pub features: Features,
    /// The first half's verdict.
    pub first_half: Pattern,
    /// The second half's verdict.
    pub second_half: Pattern,
}

/// Classifies a flight from its rows `t,x,y,theta,u,v,w,tau` (as
/// [`crate::flight::eval::Flight::rows`]).
pub fn classify(rows: &[Vec<f64>]) -> Verdict {
    let w = window(rows);
    let features = features(w);
    let (a, b) = w.split_at(w.len() / 2);
    let (first_half, second_half) = (
        classify_window(&features_of(a)),
        classify_window(&features_of(b)),
    );
    let whole = classify_window(&features);
    let alternated = matches!(
        (first_half, second_half),
        (Pattern::Bounding, Pattern::Tumbling) | (Pattern::Tumbling, Pattern::Bounding)
    );
    Verdict {
        pattern: if alternated && whole != Pattern::Undetermined {
            Pattern::Mixed
        } else {
            whole
        },
        features,
        first_half,
        second_half,
    }
}

/// Features of a half window: the half-turn requirement scales with it.
fn features_of(rows: &[Vec<f64>]) -> Features {
    let mut f = features(rows);
    // A half of the window rotates half as far: compare it to the whole
    // window's threshold.
    f.half_turns *= 2.0;
    f.rows *= 2;
    f
}
