//! NAF's settings ([`Config`]) and their sources.

use crate::common::{in_range, positive, AlgoConfig, Shared, TrainError};
use glider_core::Objective;
use serde::{Deserialize, Serialize};

use super::N_OUTPUTS;

/// Every setting of a NAF run. Sources: Gu et al. 2016 (section 6 and
/// appendix: Adam, learning rate 1e-3, batch 64, τ = 0.001, γ = 0.99,
/// replay 10⁶); the task, body, network and warm-up are Racer's, so that
/// the algorithms differ only in how they learn.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Config {
    /// Time- or energy-optimal task.
    pub objective: Objective,
    /// Aspect ratio β of the body (0.1).
    pub body_beta: f64,
    /// Density ratio ρ* of the body (200).
    pub body_rho: f64,
    /// RK4 substeps per control interval (100).
    pub substeps: u32,
    /// Seed of the one random generator of the run.
    pub seed: u64,
    /// Hidden layer widths, softsign (3 × 64, as Racer's).
    pub hidden: Vec<usize>,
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
    /// Transitions gathered with the initial policy before the first
    /// gradient step; the standardisation is taken from them (2^13, Racer's). For a
    /// memory no longer than the warm-up plus an episode, the warm-up ends
    /// once the run has flown `memory_size` steps.
    pub warmup_steps: usize,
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
    /// Threads that split each batch (2; the result depends on the count).
    pub threads: usize,
    /// Checkpoint every this many episodes (0: only at the end).
    pub checkpoint_every: u64,
    /// Starts in the validation set on which every evaluation scores the
    /// network (`evals.csv`, `--keep-best`; [`crate::validation`]; 32, 0:
    /// the origin flight alone).
    pub validation_starts: usize,
    /// Seed of the validation set (2,000,003; not the training seed nor
    /// [`crate::validation::TEST_SEED`]).
    pub validation_seed: u64,
    /// Starts of a second, disjoint set flown only for networks perfect on
    /// the validation set, whose misses then rank them (0: none;
    /// [`crate::validation`]).
    pub validation_confirm: usize,
    /// σ of the log-normal factor on each parameter of Ψ drawn for every
    /// training episode (`--randomize-model`; [`crate::randomize`]); also the
    /// validation flights' model (0: the nominal model).
    pub randomize_model: f64,
    /// Terminal-reward weight K of the training reward, K·(exp(−Δx²) +
    /// exp(−10Δθ²)) on landing. `None` (default): the paper's (50 time, 20
    /// energy). Only the training reward (and the logged return) depend on
    /// it: the evaluations' x_T, θ_T, T and E, the selection and the
    /// figures do not.
    pub terminal_weight: Option<f64>,
    /// Weight W of the running cost in the training reward: each step's
    /// reward is progress − W·cost (Δt time, τ²Δt energy) plus the landing
    /// bonus. `None` (default): the paper's, 1. Like `terminal_weight`, only
    /// the training reward and the logged return depend on it.
    pub cost_weight: Option<f64>,
    /// Weight K_p of an extra, sharper landing bonus in the training reward,
    /// K_p·(exp(−(Δx/w_x)²) + exp(−(Δθ/w_θ)²)) on landing (the angle term
    /// inside the perch window, as the paper's): it pays for the last tenths
    /// of x and degrees of θ that the paper's broad bonus barely tells apart.
    /// `None` (default): no such bonus. Like `terminal_weight`, only the
    /// training reward and the logged return depend on it.
    pub precision_weight: Option<f64>,
    /// Width w_x of the precision bonus's x term (0.25).
    pub precision_width_x: f64,
    /// Width w_θ of the precision bonus's angle term, in degrees (2.5).
    pub precision_width_theta: f64,
}

impl Default for Config {
    fn default() -> Self {
        Self {
            objective: Objective::Time,
            body_beta: 0.1,
            body_rho: 200.0,
            substeps: glider_core::DEFAULT_SUBSTEPS,
            seed: 1,
            hidden: vec![64, 64, 64],
            output_init_scale: 0.1,
            noise_std: 0.3,
            batch_size: 64,
            learning_rate: 1e-3,
            adam_beta1: 0.9,
            adam_beta2: 0.999,
            adam_eps: 1e-8,
            l2: 0.0,
            memory_size: 1 << 19,
            warmup_steps: 1 << 13,
            updates_per_step: 1.0,
            gamma: 0.99,
            polyak: 0.001,
            mu_bound: 2.0,
            threads: 2,
            checkpoint_every: 200,
            validation_starts: crate::validation::DEFAULT_VALIDATION_STARTS,
            validation_seed: crate::validation::DEFAULT_VALIDATION_SEED,
            validation_confirm: 0,
            randomize_model: 0.0,
            terminal_weight: None,
            cost_weight: None,
            precision_weight: None,
            precision_width_x: 0.25,
            precision_width_theta: 2.5,
        }
    }
}

impl AlgoConfig for Config {
    fn shared(&self) -> Shared {
        Shared {
            objective: self.objective,
            body_beta: self.body_beta,
            body_rho: self.body_rho,
            substeps: self.substeps,
            seed: self.seed,
            hidden: self.hidden.clone(),
            threads: self.threads,
            checkpoint_every: self.checkpoint_every,
            warmup_steps: self.warmup_steps,
            validation_starts: self.validation_starts,
            validation_seed: self.validation_seed,
            validation_confirm: self.validation_confirm,
            randomize_model: self.randomize_model,
            terminal_weight: self.terminal_weight,
            cost_weight: self.cost_weight,
            precision_weight: self.precision_weight,
            precision_width_x: self.precision_width_x,
            precision_width_theta: self.precision_width_theta,
        }
    }

    fn set_shared(&mut self, s: Shared) {
        self.objective = s.objective;
        self.body_beta = s.body_beta;
        self.body_rho = s.body_rho;
        self.substeps = s.substeps;
        self.seed = s.seed;
        self.hidden = s.hidden;
        self.threads = s.threads;
        self.checkpoint_every = s.checkpoint_every;
        self.warmup_steps = s.warmup_steps;
        self.validation_starts = s.validation_starts;
        self.validation_seed = s.validation_seed;
        self.validation_confirm = s.validation_confirm;
        self.randomize_model = s.randomize_model;
        self.terminal_weight = s.terminal_weight;
        self.cost_weight = s.cost_weight;
        self.precision_weight = s.precision_weight;
        self.precision_width_x = s.precision_width_x;
        self.precision_width_theta = s.precision_width_theta;
    }

    fn validate(&self) -> Result<(), TrainError> {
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
        if self.warmup_steps < self.batch_size || self.warmup_steps > self.memory_size {
            return bad(format!(
                "warmup_steps ({}) must lie between batch_size ({}) and memory_size ({})",
                self.warmup_steps, self.batch_size, self.memory_size
            ));
        }
        self.shared().validate(N_OUTPUTS, self.batch_size)
    }
}
