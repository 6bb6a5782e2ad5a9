//! PPO's settings ([`Config`]) and their sources.

use crate::common::{in_range, positive, AlgoConfig, Shared, TrainError};
use glider_core::Objective;
use serde::{Deserialize, Serialize};

/// Every setting of a PPO run. Sources: Schulman et al. 2017 (clip 0.2,
/// the MuJoCo settings: 2048 steps per batch, 10 epochs, minibatch 64,
/// γ = 0.99, λ = 0.95, Adam 3e-4) and the defaults of CleanRL's
/// `ppo_continuous_action.py` and Stable-Baselines3's PPO (value-loss
/// clipping, vf_coef 0.5, ent_coef 0, max_grad_norm 0.5, Adam ε 1e-5,
/// log σ starting at 0); task, body, network sizes and warm-up are Racer's.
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
    /// Hidden layer widths of both networks, softsign (3 × 64, Racer's).
    pub hidden: Vec<usize>,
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
    /// Steps flown with the initial policy for the standardisation (2^13).
    pub warmup_steps: usize,
    /// Threads that split each minibatch (2; the result depends on the count).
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
            warmup_steps: 1 << 13,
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
            ("warmup_steps", self.warmup_steps),
        ] {
            if v == 0 || v > 1 << 24 {
                return Err(TrainError::InvalidConfig(format!(
                    "{name} must lie in 1..=2^24, got {v}"
                )));
            }
        }
        self.shared().validate(1, self.minibatch_size)
    }
}
