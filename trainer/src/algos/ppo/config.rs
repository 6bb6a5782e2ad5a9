//! PPO's settings ([`Config`]) and their sources.

use crate::common::config::flat_config;
use crate::common::{in_range, positive, AlgoConfig, Shared, TrainError};

/// Every setting of a PPO run. Sources: Schulman et al. 2017 (clip 0.2,
/// the MuJoCo settings: 2048 steps per batch, 10 epochs, minibatch 64,
/// γ = 0.99, λ = 0.95, Adam 3e-4) and the defaults of CleanRL's
/// `ppo_continuous_action.py` and Stable-Baselines3's PPO (value-loss
/// clipping, vf_coef 0.5, ent_coef 0, max_grad_norm 0.5, Adam ε 1e-5,
/// log σ starting at 0); task, body, network sizes and warm-up are Racer's.
#[derive(Clone, Debug, PartialEq)]
pub struct Config {
    /// The settings every algorithm shares (task, body, network, seed,
    /// threads, checkpoints, validation, reward weights).
    pub shared: Shared,
    /// Multiplier of the output layers' initial weights (0.1, Racer's).
    pub output_init_scale: f32,
    /// Initial log σ (0: σ = 1, CleanRL/SB3).
    pub init_log_std: f64,
    /// Steps per on-policy batch, whole episodes (2048).
    pub rollout_steps: usize,
    /// Passes over each batch (10).
    pub epochs: usize,
    /// Steps per minibatch (64).
    pub minibatch_size: usize,
    /// Adam step size (3e-4, constant as SB3's).
    pub learning_rate: f32,
    /// Adam ε (1e-5, CleanRL).
    pub adam_eps: f32,
    /// Discount γ (0.99).
    pub gamma: f64,
    /// GAE λ (0.95).
    pub gae_lambda: f64,
    /// Surrogate and value clip range ε (0.2).
    pub clip: f64,
    /// Weight of the value loss (0.5).
    pub vf_coef: f64,
    /// Weight of the entropy bonus (0).
    pub ent_coef: f64,
    /// Largest global gradient norm (0.5).
    pub max_grad_norm: f64,
}

// The fields' order in `config.toml` and in checkpoints: that of the
// flat config before `Shared` was nested (checkpoints keep their bytes).
flat_config! {
    Config {
        shared: [objective, body_beta, body_rho, substeps, seed, hidden],
        own: [output_init_scale, init_log_std, rollout_steps, epochs, minibatch_size, learning_rate,
              adam_eps, gamma, gae_lambda, clip, vf_coef, ent_coef, max_grad_norm],
        shared: [warmup_steps, threads, checkpoint_every, validation_starts, validation_seed,
                 validation_confirm, randomize_model, terminal_weight, cost_weight, precision_weight,
                 precision_width_x, precision_width_theta],
    }
}

impl Default for Config {
    fn default() -> Self {
        Self {
            shared: Shared::default(),
            output_init_scale: 0.1,
            init_log_std: 0.0,
            rollout_steps: 2048,
            epochs: 10,
            minibatch_size: 64,
            learning_rate: 3e-4,
            adam_eps: 1e-5,
            gamma: 0.99,
            gae_lambda: 0.95,
            clip: 0.2,
            vf_coef: 0.5,
            ent_coef: 0.0,
            max_grad_norm: 0.5,
        }
    }
}

impl AlgoConfig for Config {
    const OUTPUTS: usize = 1;

    fn shared(&self) -> &Shared {
        &self.shared
    }

    fn shared_mut(&mut self) -> &mut Shared {
        &mut self.shared
    }

    fn batch_size(&self) -> usize {
        self.minibatch_size
    }

    fn validate_own(&self) -> Result<(), TrainError> {
        positive("learning_rate", self.learning_rate as f64)?;
        positive("adam_eps", self.adam_eps as f64)?;
        positive("output_init_scale", self.output_init_scale as f64)?;
        positive("clip", self.clip)?;
        positive("max_grad_norm", self.max_grad_norm)?;
        in_range("init_log_std", self.init_log_std, -10.0, 5.0, true)?;
        in_range("gamma", self.gamma, 0.0, 1.0, true)?;
        in_range("gae_lambda", self.gae_lambda, 0.0, 1.0, true)?;
        in_range("vf_coef", self.vf_coef, 0.0, 1e6, true)?;
        in_range("ent_coef", self.ent_coef, 0.0, 1e6, true)?;
        for (name, v) in [
            ("rollout_steps", self.rollout_steps),
            ("epochs", self.epochs),
            ("minibatch_size", self.minibatch_size),
            ("warmup_steps", self.shared.warmup_steps),
        ] {
            if v == 0 || v > 1 << 24 {
                return Err(TrainError::InvalidConfig(format!(
                    "{name} must lie in 1..=2^24, got {v}"
                )));
            }
        }
        Ok(())
    }
}
