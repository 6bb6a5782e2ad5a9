//! The settings every algorithm shares ([`Shared`]: task, body, network,
//! seed, threads, checkpoints, validation, reward weights), their checks,
//! and the trait of an algorithm's config ([`AlgoConfig`]).

use super::TrainError;
use glider_core::{Objective, Params, TaskConfig, N_FEATURES};
use serde::{de::DeserializeOwned, Serialize};

/// Widest accepted hidden layer in a config.
pub const MAX_HIDDEN_WIDTH: usize = 4096;

/// Most weights and biases of one network in a config (2^24: 64 MiB of
/// f32, times the optimiser's copies).
pub const MAX_NETWORK_PARAMS: usize = 1 << 24;

/// The largest [`Shared::terminal_weight`] a config may set.
pub const MAX_TERMINAL_WEIGHT: f64 = 1e4;

/// Largest accepted running-cost weight (`cost_weight`).
pub const MAX_COST_WEIGHT: f64 = 1e3;

/// The settings every algorithm has, with the same meaning (task, body,
/// network, seed, threads, checkpoints): the fields of the same names in
/// each algorithm's config.
#[derive(Clone, Debug, PartialEq)]
pub struct Shared {
    /// Time- or energy-optimal task.
    pub objective: Objective,
    /// Aspect ratio β of the body.
    pub body_beta: f64,
    /// Density ratio ρ* of the body.
    pub body_rho: f64,
    /// RK4 substeps per control interval.
    pub substeps: u32,
    /// Seed of the one random generator of the run.
    pub seed: u64,
    /// Hidden layer widths (softsign).
    pub hidden: Vec<usize>,
    /// Threads that split each gradient batch.
    pub threads: usize,
    /// Checkpoint every this many episodes (0: only at the end).
    pub checkpoint_every: u64,
    /// Environment steps before the first gradient step.
    pub warmup_steps: usize,
    /// Starts in the validation set of the evaluations ([`crate::validation`]).
    pub validation_starts: usize,
    /// Seed of the validation set.
    pub validation_seed: u64,
    /// Starts of the confirmation set, flown for networks perfect on the
    /// validation set ([`crate::validation`]; 0: none).
    pub validation_confirm: usize,
    /// σ of the per-episode log-normal factors on Ψ ([`crate::randomize`]).
    pub randomize_model: f64,
    /// Terminal-reward weight K of the training reward (`None`: the paper's,
    /// 50 time, 20 energy; [`glider_core::Objective::default_k`]).
    pub terminal_weight: Option<f64>,
    /// Weight W of the running cost (Δt or τ²Δt) in the training reward
    /// (`None`: the paper's, 1; [`crate::common::env::Flight::step`]).
    pub cost_weight: Option<f64>,
    /// Weight K_p of the sharper landing bonus of the training reward
    /// (`None`: none; [`crate::common::env::precision_bonus`]).
    pub precision_weight: Option<f64>,
    /// Width of the precision bonus's x term.
    pub precision_width_x: f64,
    /// Width of the precision bonus's angle term, in degrees.
    pub precision_width_theta: f64,
}

impl Shared {
    /// The body's parameters.
    ///
    /// # Errors
    /// [`TrainError::Param`] for an invalid β or ρ*.
    pub fn body(&self) -> Result<Params<f64>, TrainError> {
        Params::new(self.body_beta, self.body_rho).map_err(TrainError::Param)
    }

    /// The task (paper settings with [`Shared::substeps`] and, if set,
    /// [`Shared::terminal_weight`]).
    pub fn task(&self) -> TaskConfig<f64> {
        let mut task = TaskConfig::new(self.objective).with_substeps(self.substeps);
        if let Some(k) = self.terminal_weight {
            task.k = k;
        }
        task
    }

    /// Layer widths of a network with `outputs` outputs: 7 features in.
    pub fn layer_sizes(&self, outputs: usize) -> Vec<usize> {
        let mut s = vec![N_FEATURES];
        s.extend_from_slice(&self.hidden);
        s.push(outputs);
        s
    }

    /// Checks the shared settings: network sizes (for `outputs` outputs),
    /// threads against the batch, body, task and the exported metadata.
    ///
    /// # Errors
    /// [`TrainError::InvalidConfig`], [`TrainError::Param`],
    /// [`TrainError::Metadata`].
    pub fn validate(&self, outputs: usize, batch_size: usize) -> Result<(), TrainError> {
        let bad = |m: String| Err(TrainError::InvalidConfig(m));
        if self.hidden.is_empty() || self.hidden.contains(&0) {
            return bad(format!(
                "hidden must be non-empty widths > 0, got {:?}",
                self.hidden
            ));
        }
        // Sizes before anything is allocated.
        if self.hidden.len() > policy_runtime::MAX_HIDDEN_LAYERS
            || self.hidden.iter().any(|&h| h > MAX_HIDDEN_WIDTH)
        {
            return bad(format!(
                "hidden must have at most {} layers of at most {MAX_HIDDEN_WIDTH} neurons, got {:?}",
                policy_runtime::MAX_HIDDEN_LAYERS,
                self.hidden
            ));
        }
        let sizes = self.layer_sizes(outputs);
        let params: usize = sizes.windows(2).map(|w| w[1] * (w[0] + 1)).sum();
        if params > MAX_NETWORK_PARAMS {
            return bad(format!(
                "hidden = {:?} gives {params} network parameters, more than {MAX_NETWORK_PARAMS}",
                self.hidden
            ));
        }
        if !(self.randomize_model.is_finite() && (0.0..=10.0).contains(&self.randomize_model)) {
            return bad(format!(
                "randomize_model (--randomize-model) must be in [0, 10], got {}",
                self.randomize_model
            ));
        }
        if let Some(k) = self.terminal_weight {
            if !(k.is_finite() && k > 0.0 && k <= MAX_TERMINAL_WEIGHT) {
                return bad(format!(
                    "terminal_weight must be finite and in (0, {MAX_TERMINAL_WEIGHT}], got {k}"
                ));
            }
        }
        if let Some(w) = self.cost_weight {
            if !(w.is_finite() && w > 0.0 && w <= MAX_COST_WEIGHT) {
                return bad(format!(
                    "cost_weight must be finite and in (0, {MAX_COST_WEIGHT}], got {w}"
                ));
            }
        }
        if let Some(k) = self.precision_weight {
            if !(k.is_finite() && k > 0.0 && k <= MAX_TERMINAL_WEIGHT) {
                return bad(format!(
                    "precision_weight must be finite and in (0, {MAX_TERMINAL_WEIGHT}], got {k}"
                ));
            }
        }
        if !(self.precision_width_x.is_finite()
            && self.precision_width_x > 0.0
            && self.precision_width_x <= 100.0)
        {
            return bad(format!(
                "precision_width_x must be finite and in (0, 100], got {}",
                self.precision_width_x
            ));
        }
        if !(self.precision_width_theta.is_finite()
            && self.precision_width_theta > 0.0
            && self.precision_width_theta <= 180.0)
        {
            return bad(format!(
                "precision_width_theta must be finite and in (0, 180] degrees, got {}",
                self.precision_width_theta
            ));
        }
        if self.validation_starts > crate::validation::MAX_VALIDATION_STARTS {
            return bad(format!(
                "validation_starts must be at most {}, got {}",
                crate::validation::MAX_VALIDATION_STARTS,
                self.validation_starts
            ));
        }
        if self.validation_confirm > crate::validation::MAX_VALIDATION_STARTS {
            return bad(format!(
                "validation_confirm must be at most {}, got {}",
                crate::validation::MAX_VALIDATION_STARTS,
                self.validation_confirm
            ));
        }
        if self.validation_confirm > 0 && self.validation_starts == 0 {
            return bad(
                "validation_confirm needs a validation set (validation_starts > 0): it confirms \
                 the networks perfect on it"
                    .into(),
            );
        }
        if self.validation_seed == self.seed || self.validation_seed == crate::validation::TEST_SEED
        {
            return bad(format!(
                "validation_seed ({}) must differ from the training seed ({}) and from the \
                 test-set seed {} of `glider robustness --starts train`",
                self.validation_seed,
                self.seed,
                crate::validation::TEST_SEED
            ));
        }
        if self.threads == 0 || self.threads > 64 || self.threads > batch_size {
            return bad(format!(
                "threads must lie in 1..=min(64, batch_size) (0 only when a run starts: \
                 the count is then picked by measurement), got {}",
                self.threads
            ));
        }
        self.task().validate().map_err(TrainError::Param)?;
        self.body()?;
        // The exported policy's metadata must pass the runtime's checks.
        let md = policy_runtime::Metadata {
            beta: self.body_beta,
            rho: self.body_rho,
            objective: self.objective,
            dt: self.task().dt,
            substeps: self.substeps,
            seed: self.seed,
            training_steps: 0,
            eval: None,
        };
        md.check().map_err(|source| TrainError::Metadata {
            substeps: self.substeps,
            source,
        })
    }
}

/// A finite and positive setting, or an error naming it.
///
/// # Errors
/// [`TrainError::InvalidConfig`].
pub fn positive(name: &str, v: f64) -> Result<(), TrainError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(TrainError::InvalidConfig(format!(
            "{name} must be finite and positive, got {v}"
        )))
    }
}

/// A setting in `lo..hi` (`closed`: `lo..=hi`), or an error naming it.
///
/// # Errors
/// [`TrainError::InvalidConfig`].
pub fn in_range(name: &str, v: f64, lo: f64, hi: f64, closed: bool) -> Result<(), TrainError> {
    let ok = v >= lo && if closed { v <= hi } else { v < hi };
    if ok {
        Ok(())
    } else {
        let close = if closed { ']' } else { ')' };
        Err(TrainError::InvalidConfig(format!(
            "{name} must lie in [{lo}, {hi}{close}, got {v}"
        )))
    }
}

/// An algorithm's settings: a flat TOML table (`glider train --config`),
/// with the [`Shared`] fields among its own.
pub trait AlgoConfig:
    Clone + std::fmt::Debug + Default + PartialEq + Serialize + DeserializeOwned
{
    /// The shared settings.
    fn shared(&self) -> Shared;
    /// Sets the shared settings (the command line's overrides).
    fn set_shared(&mut self, s: Shared);
    /// Writes the objective-dependent defaults into the config, so that the
    /// run directory records what the run uses.
    fn resolve(&mut self) {}
    /// Refuses settings that make no sense, with a message naming the field.
    ///
    /// # Errors
    /// [`TrainError::InvalidConfig`] and the other config errors.
    fn validate(&self) -> Result<(), TrainError>;
}
