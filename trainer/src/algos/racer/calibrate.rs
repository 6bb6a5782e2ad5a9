//! The thread count picked by measurement (`threads = 0`, `glider train
//! --threads auto`): gradient steps per second of the config's network and
//! batch on 1, 2, … threads, timed on a synthetic batch before the run
//! starts. The result of a run depends on its thread count (the batch split
//! changes the order of the gradient's sums), so the count picked is written
//! into the run's `config.toml` and a resume uses it: a run is bit for bit
//! the run with that count given by hand.
//!
//! Only the gradient is timed: it is what the threads split (the
//! environment step and the Retrace refresh run on the learner's thread in
//! the sequential schedule), and it is the part whose split pays or not by
//! network size and CPU: a 16² network's batch is too small to pay for the
//! synchronisation, a 64³ one's pays ≈ 1.3× on the 2-core development
//! machine (`cargo bench -p trainer --bench threads`).

use super::batch::{part_bounds, part_gradient, pooled_gradient, LossConsts, Sample, Worker};
use super::loss::sigma_param_for;
use super::Config;
use crate::common::net::Mlp;
use crate::common::TrainError;
use crate::pool::SpinPool;
use glider_core::N_FEATURES;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::time::Instant;

/// Rounds of timing per thread count (interleaved across the counts, so that
/// a slow spell of the machine hits them alike; the median round is kept).
const ROUNDS: usize = 7;
/// Wall-clock each round aims at, in seconds.
const ROUND_S: f64 = 0.02;

/// One thread count's buffers, part bounds and pool.
type Setup = (Vec<Worker>, Vec<(usize, usize)>, Option<SpinPool>);

/// Gradient steps per second of `cfg`'s network and batch on 1, 2, …,
/// `max_threads` threads (index 0: 1 thread), capped at what the config
/// allows (the batch size; 2 for the lockstep schedule). A synthetic batch
/// and a network from a fixed seed: the run's random generator is not
/// touched. Takes ≈ 0.1–0.5 s.
///
/// # Errors
/// [`TrainError::Threads`] if a worker thread cannot be started.
pub fn gradient_rates(cfg: &Config, max_threads: usize) -> Result<Vec<f64>, TrainError> {
    let b = cfg.batch_size.max(1);
    let mut max = max_threads.clamp(1, 64).min(b);
    if cfg.lockstep {
        max = max.min(2);
    }
    let mut rng = ChaCha8Rng::seed_from_u64(0x0074_6872_6561_6473);
    let net = Mlp::new(&cfg.layer_sizes(), cfg.output_init_scale, &mut rng);
    let batch: Vec<Sample> = (0..b)
        .map(|_| {
            let mut x = [0.0f32; N_FEATURES];
            for v in &mut x {
                *v = rng.gen_range(-1.0..1.0);
            }
            Sample {
                x,
                a: rng.gen_range(-1.0..1.0),
                mu_m: rng.gen_range(-0.5..0.5),
                mu_s: 0.45,
                q_ret: rng.gen_range(-1.0..1.0),
            }
        })
        .collect();
    let k = LossConsts {
        c_max: 2.0,
        beta: 0.9,
        sigma_p: sigma_param_for(cfg.init_std),
        inv_b: 1.0 / b as f64,
    };
    let mut setups = Vec::with_capacity(max);
    for n in 1..=max {
        let pool = if n > 1 {
            Some(SpinPool::new(n).map_err(TrainError::Threads)?)
        } else {
            None
        };
        setups.push((vec![Worker::default(); n], part_bounds(b, n, None), pool));
    }
    let step = |(workers, bounds, pool): &mut Setup| match pool {
        None => part_gradient(&net, k, &mut workers[0], &batch),
        Some(pool) => pooled_gradient(pool, &net, k, workers, &batch, bounds),
    };
    // Warm up every count and size a round by the 1-thread step.
    let mut reps = 1usize;
    for (i, s) in setups.iter_mut().enumerate() {
        for _ in 0..3 {
            step(s);
        }
        if i == 0 {
            let t0 = Instant::now();
            for _ in 0..5 {
                step(s);
            }
            let one = t0.elapsed().as_secs_f64() / 5.0;
            reps = ((ROUND_S / one.max(1e-9)).ceil() as usize).clamp(3, 10_000);
        }
    }
    let mut times = vec![Vec::with_capacity(ROUNDS); max];
    for _ in 0..ROUNDS {
        for (i, s) in setups.iter_mut().enumerate() {
            let t0 = Instant::now();
            for _ in 0..reps {
                step(s);
            }
            times[i].push(t0.elapsed().as_secs_f64());
        }
    }
    Ok(times
        .into_iter()
        .map(|mut t| {
            t.sort_by(f64::total_cmp);
            reps as f64 / t[t.len() / 2].max(1e-12)
        })
        .collect())
}
