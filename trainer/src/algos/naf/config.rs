//! NAF's settings ([`Config`]) and their sources.

use crate::common::config::flat_config;
use crate::common::{in_range, positive, AlgoConfig, Shared, TrainError};

use super::N_OUTPUTS;

/// Every setting of a NAF run. Sources: Gu et al. 2016 (section 6 and
/// appendix: Adam, learning rate 1e-3, batch 64, τ = 0.001, γ = 0.99,
/// replay 10⁶); the task, body, network and warm-up are Racer's, so that
/// the algorithms differ only in how they learn.
#[derive(Clone, Debug, PartialEq)]
pub struct Config {
    /// The settings every algorithm shares (task, body, network, seed,
    /// threads, checkpoints, validation, reward weights).
    pub shared: Shared,
    /// Multiplier of the output layer's initial weights (0.1, as Racer's).
    pub output_init_scale: f32,
    /// Std of the exploration noise on the action (0.3, the σ of the OU
    /// noise in common NAF/DDPG implementations).
    pub noise_std: f64,
    /// Sampled transitions per gradient step (64, Gu et al.).
    pub batch_size: usize,
    /// Adam step size (1e-3, Gu et al.).
    pub learning_rate: f32,
    /// Adam β1 (0.9).
    pub adam_beta1: f32,
    /// Adam β2 (0.999).
    pub adam_beta2: f32,
    /// Adam ε (1e-8).
    pub adam_eps: f32,
    /// L2 coefficient added to the gradient (0).
    pub l2: f32,
    /// Replay memory size in transitions (2^19 ≈ 5·10⁵; Gu et al. 10⁶).
    pub memory_size: usize,
    /// Gradient steps per environment step (1, as Racer's).
    pub updates_per_step: f64,
    /// Discount γ (0.99, Gu et al.).
    pub gamma: f64,
    /// Polyak rate τ of the target network (0.001, Gu et al.).
    pub polyak: f64,
    /// Bound on |μ| (2: tanh 2 ≈ 0.96): beyond it the loss adds
    /// ½(|μ| − bound)², since the critic's gradient vanishes where τ = tanh a
    /// saturates and μ then drifts (Gu et al.'s actions were bounded).
    pub mu_bound: f64,
}

// The fields' order in `config.toml` and in checkpoints: that of the
// flat config before `Shared` was nested (checkpoints keep their bytes).
flat_config! {
    Config {
        shared: [objective, body_beta, body_rho, substeps, seed, hidden],
        own: [output_init_scale, noise_std, batch_size, learning_rate, adam_beta1, adam_beta2,
              adam_eps, l2, memory_size],
        shared: [warmup_steps],
        own: [updates_per_step, gamma, polyak, mu_bound],
        shared: [threads, checkpoint_every, validation_starts, validation_seed, validation_confirm,
                 randomize_model, terminal_weight, cost_weight, precision_weight, precision_width_x,
                 precision_width_theta],
    }
}

impl Default for Config {
    fn default() -> Self {
        Self {
            shared: Shared::default(),
            output_init_scale: 0.1,
            noise_std: 0.3,
            batch_size: 64,
            learning_rate: 1e-3,
            adam_beta1: 0.9,
            adam_beta2: 0.999,
            adam_eps: 1e-8,
            l2: 0.0,
            memory_size: 1 << 19,
            updates_per_step: 1.0,
            gamma: 0.99,
            polyak: 0.001,
            mu_bound: 2.0,
        }
    }
}

impl AlgoConfig for Config {
    const OUTPUTS: usize = N_OUTPUTS;

    fn shared(&self) -> &Shared {
        &self.shared
    }

    fn shared_mut(&mut self) -> &mut Shared {
        &mut self.shared
    }

    fn batch_size(&self) -> usize {
        self.batch_size
    }

    fn validate_own(&self) -> Result<(), TrainError> {
        let bad = |m: String| Err(TrainError::InvalidConfig(m));
        positive("learning_rate", self.learning_rate as f64)?;
        positive("noise_std", self.noise_std)?;
        positive("adam_eps", self.adam_eps as f64)?;
        positive("output_init_scale", self.output_init_scale as f64)?;
        positive("updates_per_step", self.updates_per_step)?;
        positive("mu_bound", self.mu_bound)?;
        in_range("adam_beta1", self.adam_beta1 as f64, 0.0, 1.0, false)?;
        in_range("adam_beta2", self.adam_beta2 as f64, 0.0, 1.0, false)?;
        in_range("gamma", self.gamma, 0.0, 1.0, true)?;
        in_range("polyak", self.polyak, 0.0, 1.0, true)?;
        if !(self.l2 >= 0.0 && self.l2.is_finite()) {
            return bad(format!(
                "l2 must be finite and non-negative, got {}",
                self.l2
            ));
        }
        if self.memory_size > crate::common::memory::MAX_MEMORY_SIZE {
            return Err(TrainError::InvalidConfig(format!(
                "memory_size ({}) is larger than {} (2^24 transitions, gigabytes of memory)",
                self.memory_size,
                crate::common::memory::MAX_MEMORY_SIZE
            )));
        }
        if self.batch_size == 0 || self.batch_size > self.memory_size {
            return bad(format!(
                "batch_size ({}) must lie in 1..=memory_size ({})",
                self.batch_size, self.memory_size
            ));
        }
        if self.shared.warmup_steps < self.batch_size || self.shared.warmup_steps > self.memory_size
        {
            return bad(format!(
                "warmup_steps ({}) must lie between batch_size ({}) and memory_size ({})",
                self.shared.warmup_steps, self.batch_size, self.memory_size
            ));
        }
        Ok(())
    }
}
