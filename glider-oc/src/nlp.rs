//! The multiple-shooting transcription of the landing problem.
//!
//! Variables: the states at the shooting nodes s_0 … s_M (s_0 fixed to the
//! start), one torque per interval τ_0 … τ_{M−1} (|τ| ≤ 1) and one time
//! parameter p. Interval k lasts L_k = a_k·p + b_k: either every interval
//! lasts p/M (the *scaled* grid, p = T) or all but the last last Δt and the
//! last lasts p (the *fixed* grid, p = the final fractional interval).
//!
//! Constraints: the shooting defects s_{k+1} − Φ(s_k, τ_k, L_k) = 0, where Φ
//! is glider-core's own RK4 ([`glider_core::rk4_step`], the same substeps as
//! [`glider_core::advance`], bit for bit); the height over the ground ≥ the
//! margin (0 unless a repair raised it) at every interior node and at every
//! interval's midpoint substep; and the
//! landing x_M = 100, y_M = ground(100), θ_M = π/4 + 2πN.
//!
//! Derivatives are exact: one forward-mode [`Dual`] sweep per interval with
//! the 8 seeds (s_k, τ_k, L_k).

use super::dual::Dual;
use super::hyper::Hyper;
use super::ipopt::Nlp;
use glider_core::{ground, height_above_ground, rk4_step, Objective, Params, Real, State};

/// Bounds on the node states (x, y, θ, u, v, w): the task's −50 ≤ x ≤ 200
/// and generous boxes elsewhere, so that no iterate can run off to a state
/// where the model blows up.
pub const STATE_BOX: [(f64, f64); 6] = [
    (-50.0, 200.0),
    (-200.0, 50.0),
    (-1e19, 1e19),
    (-20.0, 20.0),
    (-20.0, 20.0),
    (-20.0, 20.0),
];

/// Number of dual seeds per interval: 6 states, the torque, the length.
pub const SEEDS: usize = 8;

/// The end state and the midpoint-substep state of one interval.
pub fn shoot<R: Real>(p: &Params<R>, s: &State<R>, tau: R, len: R, substeps: u32) -> [State<R>; 2] {
    let n = substeps.max(1);
    let h = len / R::from_f64(n as f64);
    let half = (n / 2).max(1);
    let mut s = *s;
    let mut mid = s;
    for j in 0..n {
        s = rk4_step(p, &s, tau, h);
        if j + 1 == half {
            mid = s;
        }
    }
    [s, mid]
}

/// The transcribed problem.
#[derive(Clone, Debug)]
pub struct Shooting {
    /// The glider.
    pub params: Params<f64>,
    /// The same glider in dual numbers.
    pub dual_params: Params<Dual<SEEDS>>,
    /// The same glider in hyper-dual numbers (`None`: L-BFGS Hessian).
    pub hyper_params: Option<Params<Hyper>>,
    /// Time or energy.
    pub objective: Objective,
    /// RK4 substeps per interval.
    pub substeps: u32,
    /// Interval lengths L_k = a[k]·p + b[k].
    pub a: Vec<f64>,
    /// See `a`.
    pub b: Vec<f64>,
    /// Bounds on p.
    pub p_bounds: (f64, f64),
    /// Start state.
    pub start: State<f64>,
    /// Target x.
    pub x_goal: f64,
    /// Target θ (π/4 + 2πN).
    pub theta_goal: f64,
    /// Print a progress line every this many iterations (0: never).
    pub progress_every: usize,
    /// A label for the progress lines.
    pub label: String,
    /// The least height over the ground required at the constrained points
    /// (interior nodes and midpoint substeps); 0 is the task's ground. A
    /// solve whose flight dips under the ground between those points is
    /// repaired by raising it ([`crate::solve`]).
    pub ground_margin: f64,
}

/// Indices into the variable vector.
impl Shooting {
    /// Number of intervals M.
    pub fn intervals(&self) -> usize {
        self.a.len()
    }
    /// Index of the first component of node k's state.
    pub fn node(&self, k: usize) -> usize {
        6 * k
    }
    /// Index of torque k.
    pub fn torque(&self, k: usize) -> usize {
        6 * (self.intervals() + 1) + k
    }
    /// Index of the time parameter p.
    pub fn time_param(&self) -> usize {
        7 * self.intervals() + 6
    }
    /// Node k's state in `x`.
    pub fn state(&self, x: &[f64], k: usize) -> State<f64> {
        let i = self.node(k);
        State {
            x: x[i],
            y: x[i + 1],
            theta: x[i + 2],
            u: x[i + 3],
            v: x[i + 4],
            w: x[i + 5],
        }
    }
    /// Length of interval k under `x`.
    pub fn length(&self, x: &[f64], k: usize) -> f64 {
        self.a[k] * x[self.time_param()] + self.b[k]
    }
    /// Flight time T = Σ L_k.
    pub fn total_time(&self, x: &[f64]) -> f64 {
        (0..self.intervals()).map(|k| self.length(x, k)).sum()
    }
    /// Control energy E = Σ τ_k² L_k.
    pub fn energy(&self, x: &[f64]) -> f64 {
        (0..self.intervals())
            .map(|k| x[self.torque(k)] * x[self.torque(k)] * self.length(x, k))
            .sum()
    }
    /// Row of the first defect of interval k.
    fn defect_row(k: usize) -> usize {
        6 * k
    }
    /// Row of the first defect of interval k.
    pub fn defect_row_of(&self, k: usize) -> usize {
        Self::defect_row(k)
    }
    fn node_row(&self, k: usize) -> usize {
        6 * self.intervals() + (k - 1)
    }
    fn mid_row(&self, k: usize) -> usize {
        7 * self.intervals() - 1 + k
    }
    /// Row of interval k's midpoint-height constraint.
    pub fn mid_row_of(&self, k: usize) -> usize {
        self.mid_row(k)
    }
    fn terminal_row(&self) -> usize {
        8 * self.intervals() - 1
    }
    /// The largest shooting defect (max norm) at `x`.
    pub fn max_defect(&self, x: &[f64]) -> f64 {
        let mut g = vec![0.0; self.m()];
        self.eval_constraints(x, &mut g);
        g[..6 * self.intervals()]
            .iter()
            .fold(0.0_f64, |a, v| a.max(v.abs()))
    }

    fn eval_constraints(&self, x: &[f64], g: &mut [f64]) {
        let m = self.intervals();
        for k in 0..m {
            let s = self.state(x, k);
            let [end, mid] = shoot(
                &self.params,
                &s,
                x[self.torque(k)],
                self.length(x, k),
                self.substeps,
            );
            let next = self.state(x, k + 1).to_array();
            for (i, (n, e)) in next.iter().zip(end.to_array()).enumerate() {
                g[Self::defect_row(k) + i] = n - e;
            }
            g[self.mid_row(k)] = height_above_ground(&mid);
            if k >= 1 {
                g[self.node_row(k)] = height_above_ground(&s);
            }
        }
        let last = self.state(x, m);
        let t = self.terminal_row();
        g[t] = last.x - self.x_goal;
        g[t + 1] = last.y - ground(self.x_goal);
        g[t + 2] = last.theta - self.theta_goal;
    }
}

impl Nlp for Shooting {
    fn n(&self) -> usize {
        7 * self.intervals() + 7
    }
    fn m(&self) -> usize {
        8 * self.intervals() + 2
    }
    fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        let n = self.n();
        let mut lo = vec![-1e19; n];
        let mut hi = vec![1e19; n];
        for k in 1..=self.intervals() {
            for (i, b) in STATE_BOX.iter().enumerate() {
                lo[self.node(k) + i] = b.0;
                hi[self.node(k) + i] = b.1;
            }
        }
        for (i, v) in self.start.to_array().into_iter().enumerate() {
            lo[i] = v;
            hi[i] = v;
        }
        for k in 0..self.intervals() {
            lo[self.torque(k)] = -1.0;
            hi[self.torque(k)] = 1.0;
        }
        lo[self.time_param()] = self.p_bounds.0;
        hi[self.time_param()] = self.p_bounds.1;
        (lo, hi)
    }
    fn constraint_bounds(&self) -> (Vec<f64>, Vec<f64>) {
        let m = self.m();
        let mut lo = vec![0.0; m];
        let mut hi = vec![0.0; m];
        for k in 0..self.intervals() {
            lo[self.mid_row(k)] = self.ground_margin;
            hi[self.mid_row(k)] = 1e19;
            if k >= 1 {
                lo[self.node_row(k)] = self.ground_margin;
                hi[self.node_row(k)] = 1e19;
            }
        }
        (lo, hi)
    }
    fn jacobian_structure(&self) -> Vec<(usize, usize)> {
        let mut e = Vec::new();
        let p = self.time_param();
        for k in 0..self.intervals() {
            let r = Self::defect_row(k);
            let (c, cn) = (self.node(k), self.node(k + 1));
            for i in 0..6 {
                e.push((r + i, cn + i));
                for j in 0..6 {
                    e.push((r + i, c + j));
                }
                e.push((r + i, self.torque(k)));
                e.push((r + i, p));
            }
            for j in 0..6 {
                e.push((self.mid_row(k), c + j));
            }
            e.push((self.mid_row(k), self.torque(k)));
            e.push((self.mid_row(k), p));
            if k >= 1 {
                e.push((self.node_row(k), c));
                e.push((self.node_row(k), c + 1));
            }
        }
        let (t, c) = (self.terminal_row(), self.node(self.intervals()));
        e.push((t, c));
        e.push((t + 1, c + 1));
        e.push((t + 2, c + 2));
        e
    }
    fn objective(&mut self, x: &[f64]) -> Option<f64> {
        Some(match self.objective {
            Objective::Time => self.total_time(x),
            Objective::Energy => self.energy(x),
        })
    }
    fn gradient(&mut self, x: &[f64], grad: &mut [f64]) -> Option<()> {
        grad.fill(0.0);
        let p = self.time_param();
        for k in 0..self.intervals() {
            let tau = x[self.torque(k)];
            match self.objective {
                Objective::Time => grad[p] += self.a[k],
                Objective::Energy => {
                    grad[self.torque(k)] = 2.0 * tau * self.length(x, k);
                    grad[p] += tau * tau * self.a[k];
                }
            }
        }
        Some(())
    }
    fn constraints(&mut self, x: &[f64], g: &mut [f64]) -> Option<()> {
        self.eval_constraints(x, g);
        g.iter().all(|v| v.is_finite()).then_some(())
    }
    fn jacobian(&mut self, x: &[f64], values: &mut [f64]) -> Option<()> {
        let mut at = 0;
        let mut put = |v: f64| {
            values[at] = v;
            at += 1;
        };
        for k in 0..self.intervals() {
            let s = self.state(x, k).to_array();
            let ds = State {
                x: Dual::var(s[0], 0),
                y: Dual::var(s[1], 1),
                theta: Dual::var(s[2], 2),
                u: Dual::var(s[3], 3),
                v: Dual::var(s[4], 4),
                w: Dual::var(s[5], 5),
            };
            let tau = Dual::var(x[self.torque(k)], 6);
            let len = Dual::var(self.length(x, k), 7);
            let [end, mid] = shoot(&self.dual_params, &ds, tau, len, self.substeps);
            let end = end.to_array();
            for e in &end {
                put(1.0);
                for j in 0..6 {
                    put(-e.d[j]);
                }
                put(-e.d[6]);
                put(-e.d[7] * self.a[k]);
            }
            let h = height_above_ground(&mid);
            for j in 0..6 {
                put(h.d[j]);
            }
            put(h.d[6]);
            put(h.d[7] * self.a[k]);
            if k >= 1 {
                let hn = height_above_ground(&ds);
                put(hn.d[0]);
                put(hn.d[1]);
            }
        }
        for _ in 0..3 {
            put(1.0);
        }
        values.iter().all(|v| v.is_finite()).then_some(())
    }
    fn hessian_structure(&self) -> Option<Vec<(usize, usize)>> {
        self.hyper_params
            .is_some()
            .then(|| Shooting::hessian_structure(self))
    }
    fn hessian(&mut self, x: &[f64], sigma: f64, lambda: &[f64], values: &mut [f64]) -> Option<()> {
        let p = self.hyper_params?;
        self.hessian_values(&p, x, sigma, lambda, values);
        values.iter().all(|v| v.is_finite()).then_some(())
    }
    fn iteration(&mut self, iter: usize, objective: f64, inf_pr: f64, inf_du: f64) -> bool {
        if self.progress_every > 0 && iter % self.progress_every == 0 {
            eprintln!(
                "oc {}: iteration {iter:4}  objective {objective:.6}  infeasibility {inf_pr:.2e}  dual {inf_du:.2e}",
                self.label
            );
        }
        true
    }
}
