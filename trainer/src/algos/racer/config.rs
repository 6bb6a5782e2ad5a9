//! Racer's settings ([`Config`]): its own, one or two lines per field
//! here, beside the shared ones ([`Shared`]); the measurements behind the
//! defaults that depart from the reference code are in `docs/racer-config.md`.

use crate::common::config::flat_config;
use crate::common::{in_range, positive, AlgoConfig, Shared, TrainError};
use glider_core::Objective;

/// Every setting of a Racer run. The defaults are the reference code's
/// (`docs/reference-settings.md`) unless the field says otherwise;
/// `docs/racer-config.md` has the measurements behind the departures.
#[derive(Clone, Debug, PartialEq)]
pub struct Config {
    /// The settings every algorithm shares (task, body, network, seed,
    /// threads, checkpoints, validation, reward weights).
    pub shared: Shared,
    /// Multiplier of the output layer's initial weights (0.1).
    pub output_init_scale: f32,
    /// Initial policy std σ (√0.2 ≈ 0.447); σ is learned but stays near
    /// where the first few hundred episodes put it.
    pub init_std: f64,
    /// Sampled steps per gradient step (256).
    pub batch_size: usize,
    /// Adam step size before annealing (3e-4; the reference code's is 1e-4).
    pub learning_rate: f32,
    /// Annealing rate a: lr/(1 + a·t) and c_max = 1 + C/(1 + a·t), t the
    /// gradient step (2e-7).
    pub anneal_rate: f64,
    /// Adam β1 (0.9).
    pub adam_beta1: f32,
    /// Adam β2 (0.999).
    pub adam_beta2: f32,
    /// Adam ε (1e-7; the reference code's ≈ 1.2e-7).
    pub adam_eps: f32,
    /// L2 coefficient added to the gradient (1e-6).
    pub l2: f32,
    /// Replay memory size in transitions, oldest episodes first. `None`:
    /// [`Config::default_memory_size`] (2^17 time, 2^19 energy).
    pub memory_size: Option<usize>,
    /// Gradient steps per environment step (1).
    pub updates_per_step: f64,
    /// Discount γ. `None`: [`Config::default_gamma`] (0.99 time, 1 energy;
    /// the reference code's is 1 for both).
    pub gamma: Option<f64>,
    /// Retrace λ: the trace is cut by c = λ·min(1, ρ) (1, as the reference).
    pub retrace_lambda: f64,
    /// ReF-ER C: c_max = 1 + C/(1 + a·t) (1).
    pub refer_c: f64,
    /// ReF-ER D: target far-policy fraction of the memory (0.05).
    pub refer_d: f64,
    /// ReF-ER η: step of the β update (1e-4, the learning rate).
    pub refer_eta: f64,
    /// σ annealing (not in the reference code): from this environment step
    /// on, σ ≤ max(sigma_final, sigma_anneal_from·2^(−(t − start)/halflife)).
    /// `None` (default): σ is learned freely.
    pub sigma_anneal_start: Option<u64>,
    /// The cap at `sigma_anneal_start`.
    pub sigma_anneal_from: f64,
    /// Environment steps per halving of the σ cap.
    pub sigma_anneal_halflife: f64,
    /// The lowest σ cap.
    pub sigma_final: f64,
    /// Lockstep schedule (false): each environment step runs beside a
    /// gradient step on a second thread, which also refreshes the previous
    /// batch's Retrace targets (so a batch reads targets one step old);
    /// the result is the same for 1 or 2 threads (`racer/lockstep.rs`).
    pub lockstep: bool,
    /// Share of each batch whose gradient the learner thread computes in
    /// the lockstep schedule (0.75); the acting thread takes the rest.
    pub lockstep_split: f64,
}

// The fields' order in `config.toml` and in checkpoints: that of the
// flat config before `Shared` was nested (checkpoints keep their bytes).
flat_config! {
    Config {
        shared: [objective, body_beta, body_rho, substeps, seed, hidden],
        own: [output_init_scale, init_std, batch_size, learning_rate, anneal_rate, adam_beta1,
              adam_beta2, adam_eps, l2, memory_size],
        shared: [warmup_steps],
        own: [updates_per_step, gamma, retrace_lambda, refer_c, refer_d, refer_eta],
        shared: [threads, checkpoint_every],
        own: [sigma_anneal_start, sigma_anneal_from, sigma_anneal_halflife, sigma_final],
        shared: [validation_starts, validation_seed, validation_confirm, randomize_model,
                 terminal_weight, cost_weight, precision_weight, precision_width_x,
                 precision_width_theta],
        own: [lockstep, lockstep_split],
    }
}

impl Default for Config {
    fn default() -> Self {
        Self {
            shared: Shared::default(),
            output_init_scale: 0.1,
            init_std: 0.2f64.sqrt(),
            batch_size: 256,
            learning_rate: 3e-4,
            anneal_rate: 2e-7,
            adam_beta1: 0.9,
            adam_beta2: 0.999,
            adam_eps: 1e-7,
            l2: 1e-6,
            memory_size: None,
            updates_per_step: 1.0,
            gamma: None,
            retrace_lambda: 1.0,
            refer_c: 1.0,
            refer_d: 0.05,
            refer_eta: 1e-4,
            sigma_anneal_start: None,
            sigma_anneal_from: 0.6,
            sigma_anneal_halflife: 2e5,
            sigma_final: 0.1,
            lockstep: false,
            lockstep_split: 0.75,
        }
    }
}

impl Config {
    /// The discount of `objective` when [`Config::gamma`] is not set.
    pub fn default_gamma(objective: Objective) -> f64 {
        match objective {
            Objective::Time => 0.99,
            Objective::Energy => 1.0,
        }
    }

    /// The replay memory size of an objective when [`Config::memory_size`]
    /// is not set: 2^17 transitions for the time-optimal task, 2^19 for the
    /// energy-optimal one.
    pub fn default_memory_size(objective: Objective) -> usize {
        match objective {
            Objective::Time => 1 << 17,
            Objective::Energy => 1 << 19,
        }
    }

    /// The replay memory size this run uses.
    pub fn memory_size(&self) -> usize {
        self.memory_size
            .unwrap_or_else(|| Self::default_memory_size(self.shared.objective))
    }

    /// The discount γ this run uses.
    pub fn gamma(&self) -> f64 {
        self.gamma
            .unwrap_or_else(|| Self::default_gamma(self.shared.objective))
    }

    /// Refuses settings that make no sense ([`AlgoConfig::validate`]).
    ///
    /// # Errors
    /// [`TrainError::InvalidConfig`] and the other config errors.
    pub fn validate(&self) -> Result<(), TrainError> {
        <Self as AlgoConfig>::validate(self)
    }

    /// The nominal body's parameters ([`Shared::body`]).
    ///
    /// # Errors
    /// [`TrainError::Param`] for an invalid β or ρ*.
    pub fn body(&self) -> Result<glider_core::Params<f64>, TrainError> {
        self.shared.body()
    }

    /// The task ([`Shared::task`]).
    pub fn task(&self) -> glider_core::TaskConfig<f64> {
        self.shared.task()
    }

    /// Layer widths of the network: 7 features in, (V, l, m) out.
    pub fn layer_sizes(&self) -> Vec<usize> {
        self.shared.layer_sizes(N_OUTPUTS)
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

    fn resolve(&mut self) {
        self.gamma = Some(self.gamma());
        self.memory_size = Some(self.memory_size());
    }

    fn validate_own(&self) -> Result<(), TrainError> {
        let bad = |m: String| Err(TrainError::InvalidConfig(m));
        positive("learning_rate", self.learning_rate as f64)?;
        positive("init_std", self.init_std)?;
        positive("adam_eps", self.adam_eps as f64)?;
        positive("refer_c", self.refer_c)?;
        positive("output_init_scale", self.output_init_scale as f64)?;
        positive("sigma_anneal_from", self.sigma_anneal_from)?;
        positive("sigma_anneal_halflife", self.sigma_anneal_halflife)?;
        positive("sigma_final", self.sigma_final)?;
        for (name, v) in [
            ("anneal_rate", self.anneal_rate),
            ("l2", self.l2 as f64),
            ("updates_per_step", self.updates_per_step),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(format!("{name} must be finite and non-negative, got {v}"));
            }
        }
        in_range("adam_beta1", self.adam_beta1 as f64, 0.0, 1.0, false)?;
        in_range("adam_beta2", self.adam_beta2 as f64, 0.0, 1.0, false)?;
        for (name, v) in [("refer_d", self.refer_d), ("refer_eta", self.refer_eta)] {
            if !(v > 0.0 && v < 1.0) {
                return bad(format!("{name} must lie in (0, 1), got {v}"));
            }
        }
        if !(self.gamma() > 0.0 && self.gamma() <= 1.0) {
            return bad(format!("gamma must lie in (0, 1], got {}", self.gamma()));
        }
        in_range("retrace_lambda", self.retrace_lambda, 0.0, 1.0, true)?;
        if self.batch_size == 0 {
            return bad("batch_size must be at least 1".into());
        }
        if self.lockstep {
            if !(self.lockstep_split > 0.0 && self.lockstep_split < 1.0) {
                return bad(format!(
                    "lockstep_split must lie in (0, 1), got {}",
                    self.lockstep_split
                ));
            }
            if self.batch_size < 2 {
                return bad(
                    "the lockstep schedule splits the batch: batch_size must be at least 2".into(),
                );
            }
            if self.updates_per_step > 1.0 {
                return bad(format!(
                    "the lockstep schedule pairs each environment step with at most one gradient step: updates_per_step must be at most 1, got {}",
                    self.updates_per_step
                ));
            }
            if self.shared.threads > 2 {
                return bad(format!(
                    "the lockstep schedule runs on 1 or 2 threads, got threads = {}",
                    self.shared.threads
                ));
            }
        }
        let memory = self.memory_size();
        if memory > crate::common::memory::MAX_MEMORY_SIZE {
            return bad(format!(
                "memory_size ({memory}) is larger than {} (2^24 transitions, gigabytes of memory)",
                crate::common::memory::MAX_MEMORY_SIZE
            ));
        }
        if self.batch_size > memory {
            return bad(format!(
                "batch_size ({}) is larger than memory_size ({memory})",
                self.batch_size
            ));
        }
        if self.shared.warmup_steps < self.batch_size || self.shared.warmup_steps > memory {
            return bad(format!(
                "warmup_steps ({}) must lie between batch_size ({}) and memory_size ({memory})",
                self.shared.warmup_steps, self.batch_size
            ));
        }
        Ok(())
    }
}

/// Network outputs: V, the advantage parameter l, the policy mean m.
pub const N_OUTPUTS: usize = 3;
/// Index of V(s) in the output.
pub const OUT_V: usize = 0;
/// Index of l(s) in the output.
pub const OUT_L: usize = 1;
/// Index of m(s) in the output (the row that the exported actor keeps).
pub const OUT_M: usize = 2;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gamma_and_memory_defaults_follow_the_objective() {
        let time = Config::default();
        assert_eq!(time.gamma(), 0.99);
        assert_eq!(time.memory_size(), 1 << 17);
        let energy = Config {
            shared: Shared {
                objective: Objective::Energy,
                ..Shared::default()
            },
            ..Config::default()
        };
        assert_eq!(energy.gamma(), 1.0);
        assert_eq!(energy.memory_size(), 1 << 19);
        let set = Config {
            gamma: Some(0.9),
            memory_size: Some(1 << 16),
            ..energy.clone()
        };
        assert_eq!(set.gamma(), 0.9);
        assert_eq!(set.memory_size(), 1 << 16);
        // The objective's memory bounds the batch: 2^18 samples fit the
        // energy task's memory, not the time task's.
        let big = |objective| Config {
            shared: Shared {
                objective,
                warmup_steps: 1 << 18,
                threads: 1,
                ..Shared::default()
            },
            batch_size: 1 << 18,
            ..Config::default()
        };
        assert!(big(Objective::Energy).validate().is_ok());
        let e = big(Objective::Time).validate().unwrap_err().to_string();
        assert!(e.contains("memory_size (131072)"), "{e}");
    }

    #[test]
    fn config_refuses_nonsense() {
        let ok = Config::default();
        assert!(ok.validate().is_ok());
        for bad in [
            Config {
                learning_rate: -1e-4,
                ..ok.clone()
            },
            Config {
                batch_size: 1 << 20,
                ..ok.clone()
            },
            Config {
                shared: Shared {
                    hidden: vec![],
                    ..ok.shared.clone()
                },
                ..ok.clone()
            },
            Config {
                shared: Shared {
                    threads: 0,
                    ..ok.shared.clone()
                },
                ..ok.clone()
            },
            Config {
                shared: Shared {
                    body_rho: -1.0,
                    ..ok.shared.clone()
                },
                ..ok.clone()
            },
            Config {
                refer_d: 1.5,
                ..ok.clone()
            },
            Config {
                sigma_final: 0.0,
                ..ok.clone()
            },
            Config {
                gamma: Some(1.5),
                ..ok.clone()
            },
            Config {
                gamma: Some(0.0),
                ..ok.clone()
            },
            Config {
                sigma_anneal_halflife: f64::NAN,
                ..ok.clone()
            },
        ] {
            let e = bad.validate().unwrap_err().to_string();
            assert!(e.starts_with("invalid config"), "{e}");
        }
    }
}
