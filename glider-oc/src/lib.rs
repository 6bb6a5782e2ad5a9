//! Optimal control of the same glider with IPOPT (behind `glider oc`, the
//! trainer's cargo feature `oc`): the optimal
//! landing from rest at the origin to x_T = 100, θ_T = π/4 + 2πN, with the
//! ground as a path constraint, |τ| ≤ 1 and T free.
//!
//! # Transcription
//! Multiple shooting ([`nlp`]) with glider-core's own RK4 as the shooting
//! map, so the optimum is one of the exact simulator the policies fly;
//! derivatives exact by forward-mode dual numbers ([`dual`]) through the
//! generic [`glider_core::Real`] code; IPOPT 3.11 with MUMPS through a thin
//! FFI ([`ipopt`]).
//!
//! # Free final time on a fixed torque grid
//! The torque is piecewise constant on the RL's Δt = 0.5 grid, so the answer
//! is a torque file for `glider simulate --torques`. T is free in two phases:
//! 1. *scaled grid*: M intervals of length T/M with T a variable (smooth in
//!    T; M = the guess's T/Δt rounded), at 10 RK4 substeps per interval (a
//!    tenth of the cost) — this finds the optimal T and a warm start;
//! 2. *fixed grid*: N = ⌈T/Δt⌉ − 1 intervals of exactly Δt and one final
//!    interval of free length h ∈ (0, Δt], started from phase 1's solution
//!    resampled onto the grid; if h ends at one of its bounds, N is moved by
//!    one and the phase is repeated (at most 3 times).
//!
//! The final interval is integrated with the same number of substeps as the
//! others (of length h/substeps). Every full interval is bit-identical to
//! `glider simulate`'s; the last one differs from the simulator's located
//! contact only by RK4's truncation error.

#![warn(missing_docs)]

pub mod dual;
pub mod guess;
pub mod hessian;
pub mod hyper;
pub mod ipopt;
pub mod nlp;
pub mod solve;

pub use guess::Reference;
pub use nlp::{shoot, Shooting};

use glider_core::{height_above_ground, Params, State};

/// One row of an OC trajectory: `t,x,y,theta,u,v,w,tau,node` (node = 1 at
/// a shooting node, 0 at an intermediate substep).
pub type Row = [f64; 9];

/// The flight of a solution, integrated interval by interval from its
/// shooting nodes, every `every`-th substep recorded (and every node), and
/// the smallest height over the ground over all substep states except the
/// landing point itself.
pub fn flight_rows(sh: &Shooting, x: &[f64], every: u32) -> (Vec<Row>, f64) {
    let params: &Params<f64> = &sh.params;
    let n = sh.substeps.max(1);
    let mut rows = Vec::new();
    let mut clearance = f64::INFINITY;
    let mut t0 = 0.0;
    let m = sh.intervals();
    for k in 0..m {
        let tau = x[sh.torque(k)];
        let len = sh.length(x, k);
        let h = len / n as f64;
        let mut s = sh.state(x, k);
        rows.push(row(t0, &s, tau, 1.0));
        if k > 0 {
            clearance = clearance.min(height_above_ground(&s));
        }
        for j in 0..n {
            s = glider_core::rk4_step(params, &s, tau, h);
            let last = k + 1 == m && j + 1 == n;
            if !last {
                clearance = clearance.min(height_above_ground(&s));
                if (j + 1) % every.max(1) == 0 && j + 1 < n {
                    rows.push(row(t0 + (j + 1) as f64 * h, &s, tau, 0.0));
                }
            }
        }
        t0 += len;
    }
    let last_tau = x[sh.torque(m - 1)];
    rows.push(row(t0, &sh.state(x, m), last_tau, 1.0));
    (rows, clearance)
}

fn row(t: f64, s: &State<f64>, tau: f64, node: f64) -> Row {
    [t, s.x, s.y, s.theta, s.u, s.v, s.w, tau, node]
}

/// The largest mismatch between each shooting node s_{k+1} and glider-core's
/// [`glider_core::advance`] from node s_k over interval k (with ground
/// contact detection, as an episode flies it): the replay check.
pub fn replay_defect(sh: &Shooting, x: &[f64]) -> f64 {
    let mut worst = 0.0_f64;
    for k in 0..sh.intervals() {
        let iv = glider_core::advance(
            &sh.params,
            &sh.state(x, k),
            x[sh.torque(k)],
            sh.length(x, k),
            sh.substeps,
            height_above_ground,
        );
        for (a, b) in iv
            .state
            .to_array()
            .iter()
            .zip(sh.state(x, k + 1).to_array())
        {
            worst = worst.max((a - b).abs());
        }
    }
    worst
}
