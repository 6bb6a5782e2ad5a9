//! The flight-pattern classifier (paper section 4, Fig. 3a): bounding,
//! tumbling, fluttering or mixed, from a flight's rows
//! `t,x,y,theta,u,v,w,tau` — from its kinematics (θ and w, the angle of
//! attack), not from its torque.
//!
//! Bounding: glides at a small angle of attack, the attitude held (w ≈ 0),
//! interrupted by quick 180° turns, so the rotation comes in bursts.
//! Tumbling: a steady rotation, θ monotone, w never near zero — whatever
//! the torque does (a tumble's torque may be modulated at the rotation
//! frequency; that does not make it a glide). Fluttering (a passive
//! regime of Andersen et al. 2005, light or low-inertia bodies): θ swings
//! back and forth with no net rotation. Like the paper's Fig. 2, the
//! classifier leaves out the initial transient and the final perching
//! manoeuvre: it looks at the rows with
//! [`WINDOW`]`.0 · T ≤ t ≤ `[`WINDOW`]`.1 · T`.
//!
//! Features of that window ([`Features`]) used by the verdict:
//! - `glide_share`: the fraction of the rows in a glide: |w| <
//!   [`GLIDE_W`] and an angle of attack α = atan(|v| / |u|) below
//!   [`GLIDE_ALPHA_DEG`];
//! - `monotonicity`: the fraction of the rows whose w has the sign of the
//!   net rotation θ_end − θ_start;
//! - `w_cv`: the standard deviation of w over |mean w|;
//! - `w_reversals`: the sign changes of w with hysteresis ±[`W_REVERSAL`];
//! - `half_turns`: the net rotation (θ_end − θ_start) / π.
//!
//! Verdict ([`classify_window`]), in this order: fewer than [`MIN_ROWS`]
//! rows: **undetermined**; **fluttering** if `|half_turns| <`
//! [`FLUTTER_HALF_TURNS`] and `w_reversals ≥` [`FLUTTER_REVERSALS`];
//! **tumbling** if `monotonicity ≥` [`TUMBLING_MONOTONE`], `glide_share ≤`
//! [`TUMBLING_GLIDE`], `w_cv ≤` [`TUMBLING_W_CV`] and `|half_turns| ≥`
//! [`MIN_HALF_TURNS`]; **bounding** if `glide_share ≥` [`BOUNDING_GLIDE`],
//! `w_cv ≥` [`BOUNDING_W_CV`] and `|half_turns| ≥` [`MIN_HALF_TURNS`];
//! else **mixed**. The whole window's verdict is [`classify`]'s, except
//! that a window whose first half bounds and second half tumbles (or the
//! reverse) is mixed: the policy alternated between the two patterns.
//!
//! The thresholds come from the physics and from labelled flights none of
//! them was tuned on the sweep's cells with (docs/sweep.md gives the
//! reasons and the validation: passive descents of the model in Andersen's
//! fluttering and tumbling regimes, constant-torque tumbles, constructed
//! flights). The torque's features (`tau_sd`, `tau_mean`, `tau_switches`)
//! and the older `glide_fraction` (α alone) are still computed and
//! reported, not used.
use serde::{Deserialize, Serialize};

/// The part of the flight looked at, as fractions of its duration T.
pub const WINDOW: (f64, f64) = (0.15, 0.85);
/// Angle of attack below which a row can count as gliding (degrees).
pub const GLIDE_ALPHA_DEG: f64 = 20.0;
/// |w| below which a row can count as gliding: the attitude held, less
/// than 3° of rotation per control interval Δt = 0.5.
pub const GLIDE_W: f64 = 0.1;
/// Hysteresis of a sign change of w.
pub const W_REVERSAL: f64 = 0.05;
/// Hysteresis of a torque sign change (reported only).
pub const TAU_SWITCH: f64 = 0.2;
/// Least glide share of a bounding flight: above a flutter's (its swings'
/// turning points, 0.03–0.10 in the passive flutters) and a tumble's
/// (≤ 0.01), so the glides are held, not passed through.
pub const BOUNDING_GLIDE: f64 = 0.15;
/// Least w_cv of a bounding flight: rotation in bursts. Bursts taking a
/// share f of the time with w = 0 between them give w_cv = √((1 − f)/f),
/// 0.5 at f = 0.8.
pub const BOUNDING_W_CV: f64 = 0.5;
/// Largest glide share of a tumbling flight: no glide phase.
pub const TUMBLING_GLIDE: f64 = 0.05;
/// Least monotonicity of a tumbling flight: θ turns one way (2% of the
/// rows allowed the other way).
pub const TUMBLING_MONOTONE: f64 = 0.98;
/// Largest w_cv of a tumbling flight: w modulated by the attitude but
/// steady (a sinusoidal modulation of amplitude A about the mean m gives
/// w_cv = A/(√2 m): 0.5 keeps w above ≈ 0.3 m; passive tumbles 0.38–0.44).
pub const TUMBLING_W_CV: f64 = 0.5;
/// Least net rotation of a bounding or tumbling flight, in half turns (one
/// full turn, or two 180° bounds).
pub const MIN_HALF_TURNS: f64 = 2.0;
/// Largest net rotation of a fluttering flight, in half turns: θ swings
/// about a mean attitude.
pub const FLUTTER_HALF_TURNS: f64 = 1.0;
/// Fewest reversals of w of a fluttering flight: two swings each way.
pub const FLUTTER_REVERSALS: u32 = 4;
/// Fewest rows in the window for a verdict.
pub const MIN_ROWS: usize = 20;

/// A flight pattern.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Pattern {
    /// Glides at small angle of attack interrupted by 180° turns.
    Bounding,
    /// Steady rotation one way, never gliding.
    Tumbling,
    /// θ swings back and forth with no net rotation (passive light bodies).
    Fluttering,
    /// Both, or neither clearly.
    Mixed,
    /// Too short a flight to tell.
    Undetermined,
}

impl Pattern {
    /// `bounding`, `tumbling`, `fluttering`, `mixed` or `undetermined`.
    pub fn name(self) -> &'static str {
        match self {
            Pattern::Bounding => "bounding",
            Pattern::Tumbling => "tumbling",
            Pattern::Fluttering => "fluttering",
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
    /// Fraction of rows with |w| < [`GLIDE_W`] and α < [`GLIDE_ALPHA_DEG`].
    pub glide_share: f64,
    /// Fraction of rows whose w has the sign of θ_end − θ_start.
    pub monotonicity: f64,
    /// Sign changes of w with hysteresis ±[`W_REVERSAL`].
    pub w_reversals: u32,
    /// Mean |w|.
    pub w_mean_abs: f64,
    /// sd(w) / |mean(w)|.
    pub w_cv: f64,
    /// (θ_end − θ_start) / π.
    pub half_turns: f64,
    /// Fraction of rows with α < [`GLIDE_ALPHA_DEG`], whatever w (reported
    /// only).
    pub glide_fraction: f64,
    /// sd(τ) (reported only).
    pub tau_sd: f64,
    /// Mean τ (reported only).
    pub tau_mean: f64,
    /// Sign changes of τ with hysteresis ±[`TAU_SWITCH`] (reported only).
    pub tau_switches: u32,
}

fn mean_sd(v: impl Iterator<Item = f64> + Clone) -> (f64, f64) {
    let n = v.clone().count().max(1) as f64;
    let m = v.clone().sum::<f64>() / n;
    let var = v.map(|x| (x - m) * (x - m)).sum::<f64>() / n;
    (m, var.sqrt())
}

/// Sign changes of `v` with hysteresis ±`h`: a change counts once the
/// value has crossed from below −h to above h or back.
fn sign_changes(v: impl Iterator<Item = f64>, h: f64) -> u32 {
    let (mut changes, mut side) = (0, 0i8);
    for x in v {
        let s = if x > h {
            1
        } else if x < -h {
            -1
        } else {
            0
        };
        if s != 0 {
            if side != 0 && s != side {
                changes += 1;
            }
            side = s;
        }
    }
    changes
}

fn alpha_deg(r: &[f64]) -> f64 {
    r[5].abs().atan2(r[4].abs()).to_degrees()
}

/// The features of `rows` (each `t,x,y,theta,u,v,w,tau`), all of them.
pub fn features(rows: &[Vec<f64>]) -> Features {
    let rows: Vec<&Vec<f64>> = rows.iter().filter(|r| r.len() >= 8).collect();
    let n = rows.len();
    let share = |k: usize| k as f64 / n.max(1) as f64;
    let glide = rows
        .iter()
        .filter(|r| alpha_deg(r) < GLIDE_ALPHA_DEG)
        .count();
    let held = rows
        .iter()
        .filter(|r| r[6].abs() < GLIDE_W && alpha_deg(r) < GLIDE_ALPHA_DEG)
        .count();
    let (wm, wsd) = mean_sd(rows.iter().map(|r| r[6]));
    let (tm, tsd) = mean_sd(rows.iter().map(|r| r[7]));
    let net = match (rows.first(), rows.last()) {
        (Some(a), Some(b)) => b[3] - a[3],
        _ => 0.0,
    };
    let along = rows.iter().filter(|r| r[6] * net > 0.0).count();
    Features {
        rows: n,
        glide_share: share(held),
        monotonicity: share(along),
        w_reversals: sign_changes(rows.iter().map(|r| r[6]), W_REVERSAL),
        w_mean_abs: rows.iter().map(|r| r[6].abs()).sum::<f64>() / n.max(1) as f64,
        w_cv: if wm.abs() > 0.0 {
            wsd / wm.abs()
        } else {
            f64::INFINITY
        },
        half_turns: net / std::f64::consts::PI,
        glide_fraction: share(glide),
        tau_sd: tsd,
        tau_mean: tm,
        tau_switches: sign_changes(rows.iter().map(|r| r[7]), TAU_SWITCH),
    }
}

/// The verdict on one window's features (the module docs give the rule).
pub fn classify_window(f: &Features) -> Pattern {
    let turns = f.half_turns.abs();
    if f.rows < MIN_ROWS {
        Pattern::Undetermined
    } else if turns < FLUTTER_HALF_TURNS && f.w_reversals >= FLUTTER_REVERSALS {
        Pattern::Fluttering
    } else if f.monotonicity >= TUMBLING_MONOTONE
        && f.glide_share <= TUMBLING_GLIDE
        && f.w_cv <= TUMBLING_W_CV
        && turns >= MIN_HALF_TURNS
    {
        Pattern::Tumbling
    } else if f.glide_share >= BOUNDING_GLIDE && f.w_cv >= BOUNDING_W_CV && turns >= MIN_HALF_TURNS
    {
        Pattern::Bounding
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
    f.w_reversals *= 2;
    f.rows *= 2;
    f
}
