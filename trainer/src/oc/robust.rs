//! Open-loop OC against closed-loop policies under model noise (paper
//! section 5's robustness claim): each of the six closure coefficients
//! Ψ = {A, B, μ, ν, C_T, C_R} multiplied by its own log-normal factor ξ,
//! ln ξ ~ N(−s²/2, s²) with s² = ln(1 + σ²) (mean 1, standard deviation σ),
//! drawn once per flight; the OC torque schedule and the policy fly the same
//! draws.

use glider_core::{
    origin_start, wrap_angle, Closure, Episode, Objective, Outcome, Params, TaskConfig,
};
use rand::Rng;

/// The six log-normal factors (A, B, μ, ν, C_T, C_R) of one draw with
/// relative standard deviation `sigma`, as `glider robustness` draws them.
pub fn lognormal_factors<G: Rng>(rng: &mut G, sigma: f64) -> [f64; 6] {
    std::array::from_fn(|_| crate::common::randomize::lognormal_factor(rng, sigma))
}

/// Where one flight ended.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Landing {
    /// How it ended.
    pub outcome: Outcome,
    /// Final x.
    pub x_t: f64,
    /// Final θ in degrees, wrapped into [0, 360).
    pub theta_t_deg: f64,
    /// Flight time.
    pub t: f64,
    /// Control energy.
    pub e: f64,
}

fn landing(ep: &Episode<f64>, outcome: Outcome) -> Landing {
    let s = ep.state();
    Landing {
        outcome,
        x_t: s.x,
        theta_t_deg: wrap_angle(s.theta).to_degrees(),
        t: ep.time(),
        e: ep.energy(),
    }
}

fn episode(beta: f64, rho: f64, factors: [f64; 6], substeps: u32) -> Option<Episode<f64>> {
    let closure = Closure::<f64>::paper().scaled(factors);
    let params = Params::with_closure(beta, rho, closure).ok()?;
    let task = TaskConfig::new(Objective::Time).with_substeps(substeps);
    Episode::new(params, task, origin_start()).ok()
}

/// Flies the torque schedule open-loop (the k-th torque over the k-th
/// interval, the last held on), as `glider simulate --torques` does.
pub fn fly_schedule(
    beta: f64,
    rho: f64,
    factors: [f64; 6],
    torques: &[f64],
    substeps: u32,
) -> Option<Landing> {
    let mut ep = episode(beta, rho, factors, substeps)?;
    let mut k = 0;
    loop {
        let tau = torques[k.min(torques.len() - 1)];
        k += 1;
        if let Some(o) = ep.step_torque(tau).ok()?.outcome {
            return Some(landing(&ep, o));
        }
    }
}

/// Flies a policy file closed-loop (its mean action through
/// policy-runtime, as `glider eval` and `glider robustness` do) on the body
/// it records, from rest at the origin.
pub fn fly_policy(bytes: &[u8], factors: [f64; 6]) -> Option<Landing> {
    let f = crate::robustness::fly_perturbed(
        bytes,
        origin_start(),
        factors,
        crate::flight::eval::Precision::F64,
    )
    .ok()?;
    let outcome = [
        Outcome::Landed,
        Outcome::OutOfBounds,
        Outcome::TimeLimit,
        Outcome::NonFinite,
    ]
    .into_iter()
    .find(|o| o.name() == f.outcome)?;
    Some(Landing {
        outcome,
        x_t: f.x_t,
        theta_t_deg: f.theta_t_deg,
        t: f.t,
        e: f.e,
    })
}

/// Summary of a set of landings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Spread {
    /// Flights.
    pub n: usize,
    /// Share that landed (not out of bounds).
    pub landed: f64,
    /// Share landed with |x_T − 100| ≤ 1.
    pub within_1: f64,
    /// Share landed with |x_T − 100| ≤ 5.
    pub within_5: f64,
    /// Median |x_T − 100| (all flights).
    pub median_dx: f64,
    /// 90th percentile of |x_T − 100|.
    pub p90_dx: f64,
    /// Median |θ_T − 45°| of the landed flights (degrees, wrapped).
    pub median_dtheta: f64,
}

fn quantile(v: &mut [f64], q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

/// The spread of `l`.
pub fn spread(l: &[Landing]) -> Spread {
    let n = l.len().max(1) as f64;
    let landed: Vec<&Landing> = l.iter().filter(|x| x.outcome == Outcome::Landed).collect();
    let dx = |x: &Landing| (x.x_t - 100.0).abs();
    let share = |d: f64| landed.iter().filter(|x| dx(x) <= d).count() as f64 / n;
    let mut dxs: Vec<f64> = l.iter().map(dx).collect();
    let mut dth: Vec<f64> = landed
        .iter()
        .map(|x| {
            let d = (x.theta_t_deg - 45.0).rem_euclid(360.0);
            d.min(360.0 - d)
        })
        .collect();
    Spread {
        n: l.len(),
        landed: landed.len() as f64 / n,
        within_1: share(1.0),
        within_5: share(5.0),
        median_dx: quantile(&mut dxs.clone(), 0.5),
        p90_dx: quantile(&mut dxs, 0.9),
        median_dtheta: quantile(&mut dth, 0.5),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn factors_have_mean_one_and_the_given_spread() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let sigma = 0.4;
        let draws: Vec<f64> = (0..20000)
            .flat_map(|_| lognormal_factors(&mut rng, sigma))
            .collect();
        let n = draws.len() as f64;
        let mean = draws.iter().sum::<f64>() / n;
        let sd = (draws.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / n).sqrt();
        assert!((mean - 1.0).abs() < 0.01, "mean {mean}");
        assert!((sd - sigma).abs() < 0.01, "sd {sd}");
        assert!(draws.iter().all(|&x| x > 0.0));
    }
}
