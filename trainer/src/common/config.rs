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
/// network, seed, threads, checkpoints, validation, reward weights): the
/// `shared` part of each algorithm's config. In `config.toml` and in
/// checkpoints its fields stand among the algorithm's own, flat
/// (`flat_config!`). The defaults are the reference code's
/// (`docs/reference-settings.md`) unless the field says otherwise;
/// `docs/racer-config.md` has the measurements behind the departures.
#[derive(Clone, Debug, PartialEq)]
pub struct Shared {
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
    /// Hidden layer widths, softsign (3 × 64; the reference code's 3 × 128
    /// costs Racer 2.5× per step and learned no faster per episode). PPO's
    /// actor and critic both have them.
    pub hidden: Vec<usize>,
    /// Threads that split each gradient batch (PPO: each minibatch) (2; the
    /// result depends on the count only; 1 reproduces the Racer runs made
    /// before this default). 0: measured when the run starts
    /// ([`crate::common::Algorithm::gradient_rates`]) and the count that
    /// pays picked ([`crate::common::run::pick_threads`]); the run's
    /// `config.toml` records the count, so a resume or a rerun with it gives
    /// the same bits.
    pub threads: usize,
    /// Checkpoint every this many episodes (200; 0: only at the end).
    pub checkpoint_every: u64,
    /// Transitions gathered with the initial policy before the first
    /// gradient step; the standardisation is taken from them (2^13). For a
    /// replay memory (Racer, NAF) no longer than the warm-up plus an
    /// episode, the warm-up ends once the run has flown `memory_size` steps.
    pub warmup_steps: usize,
    /// Starts in the validation set on which every evaluation scores the
    /// network (`evals.csv`, `--keep-best`; [`crate::common::validation`]; 32, 0:
    /// the origin flight alone).
    pub validation_starts: usize,
    /// Seed of the validation set (2,000,003; not the training seed nor
    /// [`crate::common::validation::TEST_SEED`]).
    pub validation_seed: u64,
    /// Starts of a second, disjoint set flown only for networks perfect on
    /// the validation set, whose misses then rank them (0: none;
    /// [`crate::common::validation`]).
    pub validation_confirm: usize,
    /// σ of the log-normal factor on each parameter of Ψ drawn for every
    /// training episode (`--randomize-model`; [`crate::common::randomize`]); also the
    /// validation flights' model (0: the nominal model).
    pub randomize_model: f64,
    /// Terminal-reward weight K of the training reward, K·(exp(−Δx²) +
    /// exp(−10Δθ²)) on landing. `None` (default): the paper's (50 time, 20
    /// energy; [`glider_core::Objective::default_k`]). Only the training
    /// reward (and the logged return) depend on it: the evaluations' x_T,
    /// θ_T, T and E, the selection and the figures do not.
    pub terminal_weight: Option<f64>,
    /// Weight W of the running cost in the training reward: each step's
    /// reward is progress − W·cost (Δt time, τ²Δt energy) plus the landing
    /// bonus ([`crate::common::env::TrainingFlight::step`]). `None` (default): the
    /// paper's, 1. Like `terminal_weight`, only the training reward and the
    /// logged return depend on it.
    pub cost_weight: Option<f64>,
    /// Weight K_p of an extra, sharper landing bonus in the training reward,
    /// K_p·(exp(−(Δx/w_x)²) + exp(−(Δθ/w_θ)²)) on landing (the angle term
    /// inside the perch window, as the paper's;
    /// [`crate::common::env::precision_bonus`]): it pays for the last tenths
    /// of x and degrees of θ that the paper's broad bonus barely tells apart.
    /// `None` (default): no such bonus. Like `terminal_weight`, only the
    /// training reward and the logged return depend on it.
    pub precision_weight: Option<f64>,
    /// Width w_x of the precision bonus's x term (0.25).
    pub precision_width_x: f64,
    /// Width w_θ of the precision bonus's angle term, in degrees (2.5).
    pub precision_width_theta: f64,
    /// The sensor set whose extended Kalman filter's estimate the policy is
    /// fed in training and in the run's evaluations (`glider train
    /// --sensors FILE.toml`; [`crate::common::sensors`]); `None` (default):
    /// the true state. A setting of the run, not of the network: it is not
    /// a field of `config.toml` nor of the checkpoint's config (so neither
    /// changes for runs without it) but of `run.json`, from which a resume
    /// restores it.
    pub sensors: Option<crate::common::sensors::SensorSpec>,
}

impl Default for Shared {
    fn default() -> Self {
        Self {
            objective: Objective::Time,
            body_beta: 0.1,
            body_rho: 200.0,
            substeps: glider_core::DEFAULT_SUBSTEPS,
            seed: 1,
            hidden: vec![64, 64, 64],
            threads: 2,
            checkpoint_every: 200,
            warmup_steps: 1 << 13,
            validation_starts: crate::common::validation::DEFAULT_VALIDATION_STARTS,
            validation_seed: crate::common::validation::DEFAULT_VALIDATION_SEED,
            validation_confirm: 0,
            randomize_model: 0.0,
            terminal_weight: None,
            cost_weight: None,
            precision_weight: None,
            precision_width_x: 0.25,
            precision_width_theta: 2.5,
            sensors: None,
        }
    }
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
        if let Some(spec) = &self.sensors {
            spec.check()
                .map_err(|m| TrainError::InvalidConfig(format!("sensors: {m}")))?;
        }
        if self.validation_starts > crate::common::validation::MAX_VALIDATION_STARTS {
            return bad(format!(
                "validation_starts must be at most {}, got {}",
                crate::common::validation::MAX_VALIDATION_STARTS,
                self.validation_starts
            ));
        }
        if self.validation_confirm > crate::common::validation::MAX_VALIDATION_STARTS {
            return bad(format!(
                "validation_confirm must be at most {}, got {}",
                crate::common::validation::MAX_VALIDATION_STARTS,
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
        if self.validation_seed == self.seed
            || self.validation_seed == crate::common::validation::TEST_SEED
        {
            return bad(format!(
                "validation_seed ({}) must differ from the training seed ({}) and from the \
                 test-set seed {} of `glider robustness --starts train`",
                self.validation_seed,
                self.seed,
                crate::common::validation::TEST_SEED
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

/// An algorithm's settings: the [`Shared`] ones and its own, one flat TOML
/// table (`glider train --config`, the run's `config.toml`) whose field
/// order `flat_config!` fixes.
pub trait AlgoConfig:
    Clone + std::fmt::Debug + Default + PartialEq + Serialize + DeserializeOwned
{
    /// Outputs of the network the size checks count (Racer: V, l, m).
    const OUTPUTS: usize;
    /// The shared settings.
    fn shared(&self) -> &Shared;
    /// The shared settings, to change (the command line's overrides).
    fn shared_mut(&mut self) -> &mut Shared;
    /// The samples of one gradient batch that the threads split (at least
    /// [`Shared::threads`]).
    fn batch_size(&self) -> usize;
    /// Writes the objective-dependent defaults into the config, so that the
    /// run directory records what the run uses.
    fn resolve(&mut self) {}
    /// Refuses settings of the algorithm's own that make no sense, with a
    /// message naming the field ([`AlgoConfig::validate`] checks the rest).
    ///
    /// # Errors
    /// [`TrainError::InvalidConfig`].
    fn validate_own(&self) -> Result<(), TrainError>;
    /// Refuses settings that make no sense, with a message naming the field:
    /// the algorithm's own ([`AlgoConfig::validate_own`]), then the shared
    /// ones ([`Shared::validate`]).
    ///
    /// # Errors
    /// [`TrainError::InvalidConfig`] and the other config errors.
    fn validate(&self) -> Result<(), TrainError> {
        self.validate_own()?;
        self.shared().validate(Self::OUTPUTS, self.batch_size())
    }
}

/// `Serialize` and `Deserialize` for an algorithm's config `$Config` (a
/// struct with a `shared: Shared` field besides its own), flat: the fields
/// listed, in groups of the shared ones and the config's own, in the order
/// they are written (`config.toml`, the JSON report) and encoded
/// (checkpoints: postcard writes a struct as its fields one after another,
/// so the bytes are those of the flat struct the configs were before
/// `Shared` was nested). Reading a TOML table takes any subset of the
/// fields, the rest from `$Config::default()`, and refuses a key that is
/// not one, naming it. A field left out of the lists, or listed twice, does
/// not compile — except [`Shared::sensors`], a setting of the run
/// (`run.json`) that is never written here and reads as `None`.
///
/// ```ignore
/// flat_config! {
///     Config {
///         shared: [objective, body_beta, body_rho, substeps, seed, hidden],
///         own: [batch_size, learning_rate],
///         shared: [warmup_steps, threads, checkpoint_every, /* … */],
///     }
/// }
/// ```
macro_rules! flat_config {
    ($Config:ident { $($side:ident: [$($field:ident),+ $(,)?]),+ $(,)? }) => {
        impl $Config {
            /// Every field, in the order of `config.toml` and of checkpoints.
            pub const FIELDS: &'static [&'static str] = &[$($(stringify!($field)),+),+];
        }

        impl serde::Serialize for $Config {
            fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
                use serde::ser::SerializeStruct;
                let this = self;
                $crate::common::config::flat_config!(@complete this [] [] $($side: [$($field),+])+);
                let mut st = s.serialize_struct(stringify!($Config), Self::FIELDS.len())?;
                $($(
                    st.serialize_field(
                        stringify!($field),
                        &$crate::common::config::flat_config!(@at $side this $field),
                    )?;
                )+)+
                st.end()
            }
        }

        impl<'de> serde::Deserialize<'de> for $Config {
            fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
                struct Flat;
                impl<'de> serde::de::Visitor<'de> for Flat {
                    type Value = $Config;

                    fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                        write!(f, "the fields of {}::{}", module_path!(), stringify!($Config))
                    }

                    // A checkpoint: every field, in order.
                    fn visit_seq<A: serde::de::SeqAccess<'de>>(
                        self,
                        mut seq: A,
                    ) -> Result<$Config, A::Error> {
                        let mut cfg = $Config::default();
                        let mut i = 0;
                        $($(
                            $crate::common::config::flat_config!(@at $side cfg $field) = seq
                                .next_element()?
                                .ok_or_else(|| serde::de::Error::invalid_length(i, &self))?;
                            i += 1;
                        )+)+
                        let _ = i;
                        Ok(cfg)
                    }

                    // A TOML table (or JSON object): any of the fields, by name.
                    fn visit_map<A: serde::de::MapAccess<'de>>(
                        self,
                        mut map: A,
                    ) -> Result<$Config, A::Error> {
                        let mut cfg = $Config::default();
                        let mut seen: Vec<&'static str> = Vec::new();
                        while let Some(key) = map.next_key::<String>()? {
                            let Some(&name) = $Config::FIELDS.iter().find(|&&f| f == key) else {
                                return Err(serde::de::Error::unknown_field(&key, $Config::FIELDS));
                            };
                            if seen.contains(&name) {
                                return Err(serde::de::Error::duplicate_field(name));
                            }
                            seen.push(name);
                            match name {
                                $($(
                                    stringify!($field) => {
                                        $crate::common::config::flat_config!(@at $side cfg $field) =
                                            map.next_value()?;
                                    }
                                )+)+
                                _ => unreachable!("{name} is in FIELDS"),
                            }
                        }
                        Ok(cfg)
                    }
                }
                d.deserialize_struct(stringify!($Config), $Config::FIELDS, Flat)
            }
        }
    };
    // Where a field lives.
    (@at shared $v:ident $field:ident) => { $v.shared.$field };
    (@at own $v:ident $field:ident) => { $v.$field };
    // Destructures the config and its `Shared` with the listed fields and
    // no `..`: a field left out (or listed twice) is a compile error.
    (@complete $v:ident [$($own:ident)*] [$($sh:ident)*]) => {
        let Self { shared: _, $($own: _),* } = $v;
        let $crate::common::Shared { $($sh: _,)* sensors: _ } = &$v.shared;
    };
    (@complete $v:ident [$($own:ident)*] [$($sh:ident)*] own: [$($f:ident),+] $($rest:tt)*) => {
        $crate::common::config::flat_config!(@complete $v [$($own)* $($f)+] [$($sh)*] $($rest)*)
    };
    (@complete $v:ident [$($own:ident)*] [$($sh:ident)*] shared: [$($f:ident),+] $($rest:tt)*) => {
        $crate::common::config::flat_config!(@complete $v [$($own)*] [$($sh)* $($f)+] $($rest)*)
    };
}
pub(crate) use flat_config;
