//! A trajectory read back for drawing, and what the paper's Fig. 2 derives
//! from it: snapshots, the vertex tracks, passive branches, the u–v window.

use super::{read_columns, PlotError};
use crate::flight::simulate::{simulate_from, Schedule, SimSpec};
use glider_core::{rk4_step, Params, State};
use std::ops::Range;
use std::path::Path;

/// The columns of a trajectory CSV, in order.
pub const COLUMNS: [&str; 8] = ["t", "x", "y", "theta", "u", "v", "w", "tau"];

/// A flight as rows `t,x,y,theta,u,v,w,tau`, every value finite.
#[derive(Clone, Debug, PartialEq)]
pub struct Trajectory {
    /// The rows; row i's τ is the torque held from row i to row i + 1.
    pub rows: Vec<[f64; 8]>,
}

impl Trajectory {
    /// Reads a trajectory CSV (columns found by name in the header).
    ///
    /// # Errors
    /// An unreadable file, a missing column, no data rows, or a value that
    /// is not a finite number ([`PlotError::NonFinite`] names the row).
    pub fn read(path: &Path) -> Result<Self, PlotError> {
        let c = read_columns(path, &COLUMNS)?;
        let n = c[0].len();
        let mut rows = Vec::with_capacity(n);
        for i in 0..n {
            let mut r = [0.0; 8];
            for (j, (v, col)) in r.iter_mut().zip(&c).enumerate() {
                *v = col[i];
                if !v.is_finite() {
                    return Err(PlotError::NonFinite {
                        path: path.display().to_string(),
                        row: i + 1,
                        column: COLUMNS[j].to_string(),
                    });
                }
            }
            rows.push(r);
        }
        Ok(Self { rows })
    }

    /// Column `j` (0 = t … 7 = τ).
    pub fn col(&self, j: usize) -> Vec<f64> {
        self.rows.iter().map(|r| r[j]).collect()
    }

    /// The state of row `i`.
    pub fn state(&self, i: usize) -> State<f64> {
        let r = &self.rows[i];
        State {
            x: r[1],
            y: r[2],
            theta: r[3],
            u: r[4],
            v: r[5],
            w: r[6],
        }
    }
}

/// The rows drawn as snapshots: every `every`-th row from the first, and the
/// last row (the landing) if it is not among them.
pub fn snapshot_rows(n: usize, every: usize) -> Vec<usize> {
    let every = every.max(1);
    let mut v: Vec<usize> = (0..n).step_by(every).collect();
    if n > 0 && v.last() != Some(&(n - 1)) {
        v.push(n - 1);
    }
    v
}

/// The outline of the body at state `s`: `n` points of the ellipse with
/// semi-axes 1 (along θ) and `beta`, centred on (x, y).
pub fn ellipse(s: &State<f64>, beta: f64, n: usize) -> Vec<(f64, f64)> {
    let (st, ct) = s.theta.sin_cos();
    (0..n)
        .map(|k| {
            let (sp, cp) = (2.0 * std::f64::consts::PI * k as f64 / n as f64).sin_cos();
            (
                s.x + cp * ct - beta * sp * st,
                s.y + cp * st + beta * sp * ct,
            )
        })
        .collect()
}

/// The two vertices (ends of the major axis) of the body at state `s`.
pub fn vertices(s: &State<f64>) -> [(f64, f64); 2] {
    let (st, ct) = s.theta.sin_cos();
    [(s.x + ct, s.y + st), (s.x - ct, s.y - st)]
}

/// How the flight was integrated: needed to fill in the states between rows
/// and to fly passive branches.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Body {
    /// Aspect ratio β.
    pub beta: f64,
    /// Density ratio ρ*.
    pub rho: f64,
    /// Control interval Δt of the rows.
    pub dt: f64,
    /// RK4 substeps per control interval.
    pub substeps: u32,
}

/// The flight with `per_interval` states per control interval: from each row
/// the interval is integrated again with glider-core's RK4 under the row's
/// torque at the flight's step h = Δt/substeps (the paper's closure), so the
/// vertex tracks and the u–v curve are the body's own path, not straight
/// lines between rows; the next row itself closes each interval. Rows
/// `range` only.
///
/// # Errors
/// [`PlotError::Setting`] for invalid β or ρ*.
pub fn dense(
    f: &Trajectory,
    body: &Body,
    range: Range<usize>,
    per_interval: u32,
) -> Result<Vec<(State<f64>, f64)>, PlotError> {
    let p = Params::<f64>::new(body.beta, body.rho)
        .map_err(|e| PlotError::Setting(format!("body: {e}")))?;
    let n = body.substeps.max(1);
    let h = body.dt / n as f64;
    let stride = (n / per_interval.max(1)).max(1);
    let mut out = Vec::new();
    let end = range.end.min(f.rows.len());
    for i in range.start..end {
        let tau = f.rows[i][7];
        let mut s = f.state(i);
        out.push((s, tau));
        if i + 1 >= end {
            break;
        }
        let span = f.rows[i + 1][0] - f.rows[i][0];
        let mut j = 1u32;
        while (j as f64) * h < span - 1e-12 && j <= n {
            s = rk4_step(&p, &s, tau, h);
            if j % stride == 0 && s.is_finite() {
                out.push((s, tau));
            }
            j += 1;
        }
    }
    Ok(out)
}

/// The rows passive branches start from: `k` evenly spaced rows strictly
/// between the first and the last (row ⌊j·(n−1)/(k+1)⌉ for j = 1..k, no
/// repeats).
pub fn branch_rows(n: usize, k: usize) -> Vec<usize> {
    if n < 3 {
        return Vec::new();
    }
    let mut v: Vec<usize> = (1..=k)
        .map(|j| ((j as f64) * (n - 1) as f64 / (k + 1) as f64).round() as usize)
        .filter(|&i| i > 0 && i < n - 1)
        .collect();
    v.dedup();
    v
}

/// The passive branch from row `i`: the state of that row flown on with
/// τ = 0 through glider-core at f64 until it touches the ground, the task's
/// out-of-bounds and time-limit rules dropped — exactly what
/// `glider simulate --beta β --rho ρ* --start X,Y,THETA,U,V,W --torque 0
/// --unbounded --substeps S` computes (Δt = 0.5; the clock starts at 0).
///
/// # Errors
/// [`PlotError::Branch`] if glider-core refuses the parameters or state.
pub fn passive_branch(f: &Trajectory, i: usize, body: &Body) -> Result<Vec<[f64; 8]>, PlotError> {
    let spec = SimSpec {
        beta: body.beta,
        rho: body.rho,
        x0: 0.0,
        theta0: 0.0,
        schedule: Schedule(vec![0.0]),
        substeps: body.substeps,
        unbounded: true,
    };
    simulate_from::<f64>(&spec, &f.state(i))
        .map(|r| r.rows)
        .map_err(|source| PlotError::Branch { row: i + 1, source })
}

/// The rows of the u–v panel: the initial transient and the final perching
/// manoeuvre are left out by horizontal progress. With p = (x − x₀)/(x_T − x₀)
/// the fraction of the way flown, the panel shows the rows from the first
/// with p ≥ `from` to the last with p ≤ `to` (the paper's figure omits
/// both ends without saying where; `glider plot` takes 0.2 and 0.8 unless
/// `--uv-window` says otherwise). A flight that does not move sideways
/// (x_T = x₀) is cut by the same fractions of its time instead.
pub fn uv_rows(f: &Trajectory, from: f64, to: f64) -> Range<usize> {
    let n = f.rows.len();
    if n == 0 {
        return 0..0;
    }
    let (first, last) = (&f.rows[0], &f.rows[n - 1]);
    let (col, a, b) = if (last[1] - first[1]).abs() > 1e-9 {
        (1, first[1], last[1])
    } else {
        (0, first[0], last[0])
    };
    let progress = |r: &[f64; 8]| {
        if b == a {
            0.0
        } else {
            (r[col] - a) / (b - a)
        }
    };
    let start = f.rows.iter().position(|r| progress(r) >= from);
    let end = f.rows.iter().rposition(|r| progress(r) <= to);
    match (start, end) {
        (Some(s), Some(e)) if s <= e => s..e + 1,
        _ => 0..0,
    }
}
