//! Observation standardisation and reward scaling, shared by every
//! algorithm.
//!
//! The standardiser (x − mean)·scale is taken once, from the observations
//! gathered before the first gradient step, and then frozen: it becomes
//! the policy file's input standardisation. The reward scale 1/√(mean r²)
//! is Racer's and NAF's (over the replay memory).

use glider_core::N_FEATURES;
use serde::{Deserialize, Serialize};

/// Input standardisation (x − mean)·scale, frozen when training starts;
/// f32 as in `policy-runtime`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Standardizer {
    /// Per-feature mean.
    pub mean: [f32; N_FEATURES],
    /// Per-feature 1/std.
    pub scale: [f32; N_FEATURES],
}

impl Standardizer {
    /// Standardises one observation, exactly as the runtime does.
    #[inline]
    pub fn apply(&self, x: &[f32; N_FEATURES]) -> [f32; N_FEATURES] {
        let mut o = [0.0; N_FEATURES];
        for i in 0..N_FEATURES {
            o[i] = (x[i] - self.mean[i]) * self.scale[i];
        }
        o
    }

    /// Mean and 1/std of `observations` (f64 sums, f32 result; a feature
    /// with variance ≤ 1e-12 gets scale 1).
    pub fn from_observations<'a>(
        observations: impl Iterator<Item = &'a [f32; N_FEATURES]>,
    ) -> Self {
        let mut sum = [0.0f64; N_FEATURES];
        let mut sq = [0.0f64; N_FEATURES];
        let mut n = 0.0;
        for o in observations {
            for i in 0..N_FEATURES {
                sum[i] += o[i] as f64;
                sq[i] += o[i] as f64 * o[i] as f64;
            }
            n += 1.0;
        }
        let mut s = Standardizer {
            mean: [0.0; N_FEATURES],
            scale: [1.0; N_FEATURES],
        };
        for i in 0..N_FEATURES {
            let mean = sum[i] / n;
            let var = (sq[i] / n - mean * mean).max(0.0);
            s.mean[i] = mean as f32;
            s.scale[i] = if var > 1e-12 {
                (1.0 / var.sqrt()) as f32
            } else {
                1.0
            };
        }
        s
    }
}

/// The reward scale 1/√(mean r²) of `rewards` (1 if that is not finite and
/// positive).
pub fn reward_scale<'a>(rewards: impl Iterator<Item = &'a f32>, count: usize) -> f64 {
    let mut s = 0.0;
    for &r in rewards {
        s += r as f64 * r as f64;
    }
    let ms = s / count.max(1) as f64;
    if ms > 0.0 && ms.is_finite() {
        1.0 / ms.sqrt()
    } else {
        1.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn standardised_features_have_zero_mean_and_unit_std() {
        let obs: Vec<[f32; N_FEATURES]> = (0..100)
            .map(|k| {
                let x = k as f32;
                [x, 2.0 * x, -x, 1.0, 0.5 * x, x * x, 3.0]
            })
            .collect();
        let s = Standardizer::from_observations(obs.iter());
        let z: Vec<_> = obs.iter().map(|o| s.apply(o)).collect();
        for i in 0..N_FEATURES {
            let m: f64 = z.iter().map(|o| o[i] as f64).sum::<f64>() / 100.0;
            let v: f64 = z.iter().map(|o| (o[i] as f64 - m).powi(2)).sum::<f64>() / 100.0;
            assert!(m.abs() < 1e-4, "feature {i}: mean {m}");
            // Constant features keep scale 1.
            let want = if i == 3 || i == 6 { 0.0 } else { 1.0 };
            assert!((v - want).abs() < 1e-3, "feature {i}: var {v}");
        }
        assert!((reward_scale([2.0f32, -2.0].iter(), 2) - 0.5).abs() < 1e-12);
        assert_eq!(reward_scale([].iter(), 0), 1.0);
    }
}
