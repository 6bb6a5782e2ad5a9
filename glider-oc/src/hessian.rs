//! The exact Hessian of the shooting problem's Lagrangian, by one
//! second-order ([`Hyper`]) sweep per interval.
//!
//! Interval k touches only (s_k, τ_k, p): its block is 8×8 (the length seed
//! mapped onto p through L_k = a_k·p + b_k), so the Hessian is block
//! diagonal apart from p's row, with 36 lower-triangle entries per interval
//! (the (p, p) entries of all intervals add up, as IPOPT's triplets do).

use super::hyper::{packed, Hyper};
use super::nlp::{shoot, Shooting, SEEDS};
use glider_core::{height_above_ground, Objective, Params, State};

impl Shooting {
    fn block(&self, k: usize) -> [usize; SEEDS] {
        let n = self.node(k);
        [
            n,
            n + 1,
            n + 2,
            n + 3,
            n + 4,
            n + 5,
            self.torque(k),
            self.time_param(),
        ]
    }

    /// The Hessian's lower-triangle structure (row ≥ column), 36 entries per interval.
    pub fn hessian_structure(&self) -> Vec<(usize, usize)> {
        let mut e = Vec::with_capacity(36 * self.intervals());
        for k in 0..self.intervals() {
            let b = self.block(k);
            for j in 0..SEEDS {
                for i in 0..=j {
                    e.push((b[j], b[i]));
                }
            }
        }
        e
    }

    /// The Hessian of σ·f + λᵀg at `x`, in the order of the structure.
    ///
    /// `params` is the glider in hyper-dual numbers.
    pub fn hessian_values(
        &self,
        params: &Params<Hyper>,
        x: &[f64],
        sigma: f64,
        lambda: &[f64],
        values: &mut [f64],
    ) {
        let mut at = 0;
        for k in 0..self.intervals() {
            let s = self.state(x, k).to_array();
            let hs = State {
                x: Hyper::var(s[0], 0),
                y: Hyper::var(s[1], 1),
                theta: Hyper::var(s[2], 2),
                u: Hyper::var(s[3], 3),
                v: Hyper::var(s[4], 4),
                w: Hyper::var(s[5], 5),
            };
            let tau_v = x[self.torque(k)];
            let len_v = self.length(x, k);
            let tau = Hyper::var(tau_v, 6);
            let len = Hyper::var(len_v, 7);
            let [end, mid] = shoot(params, &hs, tau, len, self.substeps);
            let mut w = [0.0; super::hyper::PACKED];
            let r0 = self.defect_row_of(k);
            for (r, e) in end.to_array().iter().enumerate() {
                let l = lambda[r0 + r];
                for (wi, hi) in w.iter_mut().zip(&e.h) {
                    *wi -= l * hi;
                }
            }
            let lm = lambda[self.mid_row_of(k)];
            let hm = height_above_ground(&mid);
            for (wi, hi) in w.iter_mut().zip(&hm.h) {
                *wi += lm * hi;
            }
            if self.objective == Objective::Energy {
                w[packed(6, 6)] += sigma * 2.0 * len_v;
                w[packed(6, 7)] += sigma * 2.0 * tau_v;
            }
            let a = self.a[k];
            for j in 0..SEEDS {
                for i in 0..=j {
                    let f = match (i == 7, j == 7) {
                        (true, true) => a * a,
                        (false, false) => 1.0,
                        _ => a,
                    };
                    values[at] = f * w[packed(i, j)];
                    at += 1;
                }
            }
        }
    }
}
