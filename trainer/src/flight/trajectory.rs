//! What every recorded flight shares: the trajectory row and the start
//! angle's reduction.

use glider_core::{Real, State};

/// One CSV row: `t,x,y,theta,u,v,w,tau` (all as f64).
pub type Row = [f64; 8];

/// The CSV row of state `s` at time `t` with torque `tau` (every value as f64).
pub fn row<R: Real>(t: R, s: &State<R>, tau: f64) -> Row {
    [
        t.to_f64(),
        s.x.to_f64(),
        s.y.to_f64(),
        s.theta.to_f64(),
        s.u.to_f64(),
        s.v.to_f64(),
        s.w.to_f64(),
        tau,
    ]
}

/// θ0 reduced into [−π, π] if it lies outside [−2π, 2π] (inside, it is kept
/// bit for bit): in f32, θ stops changing for |θ0| ≳ 10⁴, where the
/// increments of a control interval fall below half an ulp.
pub fn reduce_theta0(theta0: f64) -> f64 {
    let two_pi = 2.0 * std::f64::consts::PI;
    if theta0.abs() <= two_pi {
        theta0
    } else {
        let r = theta0.rem_euclid(two_pi);
        if r > std::f64::consts::PI {
            r - two_pi
        } else {
            r
        }
    }
}
