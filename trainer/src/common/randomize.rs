//! Robust training (`glider train --randomize-model SIGMA`): each training
//! episode flies a body whose closure Ψ = {A, B, μ, ν, C_T, C_R} is the
//! paper's with every parameter multiplied by its own factor ξ from the
//! log-normal of `glider robustness`
//! ([`lognormal_factor`]: mean 1, standard deviation σ).
//!
//! The factors of episode k come from a generator of their own, seeded by
//! the config's `seed` on stream [`MODEL_STREAM`] + k: a function of the seed
//! and the episode's index only, so a resumed run and any thread count draw
//! the same models, and the training generator (stream 0) is untouched — at
//! σ = 0 nothing is drawn and the run is bit for bit the nominal one.

use crate::common::{AlgoConfig, TrainError};
use glider_core::{Closure, Params};
use rand::Rng;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

/// One log-normal factor ξ with mean 1 and standard deviation `sigma`:
/// ln ξ ~ N(−s²/2, s²), s² = ln(1 + σ²). σ = 0 gives exactly 1.
pub fn lognormal_factor(rng: &mut impl Rng, sigma: f64) -> f64 {
    if sigma == 0.0 {
        return 1.0;
    }
    let s2 = (1.0 + sigma * sigma).ln();
    let z: f64 = StandardNormal.sample(rng);
    (-0.5 * s2 + s2.sqrt() * z).exp()
}

/// The first stream of the model generator (episode k uses this + k).
pub const MODEL_STREAM: u64 = 1 << 62;

/// The factors ξ on A, B, μ, ν, C_T, C_R of episode `episode` (0-based) of
/// a run with `cfg` (all exactly 1 at σ = 0).
pub fn episode_factors<C: AlgoConfig>(cfg: &C, episode: u64) -> [f64; 6] {
    let cfg = cfg.shared();
    let sigma = cfg.randomize_model;
    if sigma == 0.0 {
        return [1.0; 6];
    }
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
    rng.set_stream(MODEL_STREAM.wrapping_add(episode));
    std::array::from_fn(|_| lognormal_factor(&mut rng, sigma))
}

/// The body of episode `episode`: the nominal body at σ = 0, else the
/// closure scaled by [`episode_factors`].
///
/// # Errors
/// [`TrainError::Param`] for an invalid body.
pub fn episode_body<C: AlgoConfig>(cfg: &C, episode: u64) -> Result<Params<f64>, TrainError> {
    let s = cfg.shared();
    if s.randomize_model == 0.0 {
        return s.body();
    }
    let closure = Closure::<f64>::paper().scaled(episode_factors(cfg, episode));
    Params::with_closure(s.body_beta, s.body_rho, closure).map_err(TrainError::Param)
}
