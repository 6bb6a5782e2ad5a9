//! The parts every training algorithm shares, one concept per module.
//!
//! | module | what |
//! |---|---|
//! | [`net`] | the dense network (batched forward/backward on sgemm) and Adam |
//! | [`memory`] | the episodic replay memory (Racer, NAF) |
//! | [`rollout`] | the on-policy batch and GAE(λ) (PPO) |
//! | [`standardize`] | the observation standardiser and the reward scale |
//! | [`randomize`] | the per-episode randomised body (log-normal factors on Ψ) |
//! | [`validation`] | the held-out validation, confirmation and test starts, and the scores that select a network on them |
//! | [`sensors`] | the sensor model and the state estimator between a flight and its policy (`--sensors`) |
//! | [`env`](mod@env) | one training flight in the environment: start, observation, action noise, step |
//! | [`evaluate`] | the exported actor: policy file contents and deterministic flights through `policy-runtime`'s forward pass |
//! | [`checkpoint`] | the checkpoint file: a header naming the algorithm, CRC, postcard body |
//! | [`config`] | the settings every algorithm shares ([`Shared`]) and the config trait ([`AlgoConfig`]) |
//! | [`csvlog`] | the typed rows of `episodes.csv` and `evals.csv`, shared by writer and reader |
//! | [`run`] | the training-run loop: run directory, CSV logs, checkpoints, resume, keep-best, export |
//!
//! An algorithm (`crate::algos`) is a type implementing [`Algorithm`]: a
//! config ([`AlgoConfig`]), a state that serialises whole between episodes,
//! and [`Algorithm::run_episode`], which flies one training episode and
//! learns from it.

pub mod checkpoint;
pub mod config;
pub mod csvlog;
pub mod env;
pub mod evaluate;
pub mod memory;
pub mod net;
pub mod randomize;
pub mod rollout;
pub mod run;
pub mod sensors;
pub mod standardize;
pub mod validation;

pub use config::{
    in_range, positive, AlgoConfig, Shared, MAX_COST_WEIGHT, MAX_HIDDEN_WIDTH, MAX_NETWORK_PARAMS,
    MAX_TERMINAL_WEIGHT,
};

use glider_core::{EpisodeError, Objective, Outcome, ParamError};
use serde::{de::DeserializeOwned, Deserialize, Serialize};

/// Why training cannot go on (every algorithm).
#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    /// A setting that makes no sense; the message names it.
    #[error("invalid config: {0}")]
    InvalidConfig(String),
    /// An invalid body (β, ρ*) or task (substeps) setting.
    #[error("invalid config: body or task")]
    Param(#[source] ParamError),
    /// Settings the exported policy's metadata would not pass.
    #[error("invalid config: substeps = {substeps}")]
    Metadata {
        /// The substeps asked for.
        substeps: u32,
        /// The runtime's objection.
        #[source]
        source: policy_runtime::DecodeError,
    },
    /// A non-finite loss, gradient or weight.
    #[error("training diverged at gradient step {grad_step}: {what} is not finite")]
    Diverged {
        /// Gradient steps taken before the failure.
        grad_step: u64,
        /// What went non-finite.
        what: &'static str,
    },
    /// The worker threads could not be started.
    #[error("cannot start the worker threads")]
    Threads(#[source] std::io::Error),
    /// The simulation refused a start or a step.
    #[error("episode")]
    Episode(#[source] EpisodeError),
    /// Reading, writing or decoding a checkpoint.
    #[error(transparent)]
    Checkpoint(#[from] checkpoint::CheckpointError),
}

/// The counters of a run.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Counters {
    /// Episodes finished.
    pub episodes: u64,
    /// Environment steps taken.
    pub env_steps: u64,
    /// Gradient steps taken.
    pub grad_steps: u64,
}

/// What one training episode did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EpisodeSummary {
    /// Episode number (1-based).
    pub episode: u64,
    /// Environment steps taken in total after this episode.
    pub env_steps: u64,
    /// Gradient steps taken in total after this episode.
    pub grad_steps: u64,
    /// Final x.
    pub x_t: f64,
    /// Final θ wrapped into [0, 2π).
    pub theta_t: f64,
    /// Flight time.
    pub t: f64,
    /// Control energy ∫τ² dt.
    pub e: f64,
    /// Sum of the unscaled rewards.
    pub ret: f64,
    /// How it ended.
    pub outcome: Outcome,
}

/// A training algorithm: its state serialises whole (a checkpoint) between
/// episodes.
pub trait Algorithm: Sized + Serialize + DeserializeOwned {
    /// The name on the command line (`--algo`), in checkpoints and in
    /// `config.toml` (at most [`checkpoint::ALGO_LEN`] bytes).
    const NAME: &'static str;
    /// Its settings.
    type Config: AlgoConfig;
    /// A fresh run. It refuses an invalid config
    /// ([`AlgoConfig::validate`]): the one check of a fresh run's config
    /// ([`run::Run::fresh`] relies on it).
    ///
    /// # Errors
    /// An invalid config.
    fn new(cfg: Self::Config) -> Result<Self, TrainError>;
    /// The run's settings.
    fn config(&self) -> &Self::Config;
    /// The run's settings, to restore what the checkpoint does not hold
    /// (a resumed run's [`Shared::sensors`], from `run.json`).
    fn config_mut(&mut self) -> &mut Self::Config;
    /// Flies one training episode, learning during or after it.
    ///
    /// # Errors
    /// [`TrainError::Diverged`] (the state is not to be used further),
    /// [`TrainError::Episode`].
    fn run_episode(&mut self) -> Result<EpisodeSummary, TrainError>;
    /// The counters.
    fn counters(&self) -> Counters;
    /// The actor to evaluate and export: `None` before training starts.
    fn actor(&self) -> Option<evaluate::Actor<'_>>;
    /// A short status for the progress line (e.g. `σ 0.447 β 0.900`).
    fn status(&self) -> String;
    /// Rebuilds what a checkpoint does not hold (indices), after loading.
    fn after_load(&mut self) {}
    /// Gradient steps per second of `cfg`'s network and batch on 1, 2, …,
    /// `max_threads` threads, measured now on this machine: what a run with
    /// `threads = 0` picks its count from ([`run::pick_threads`]). `None`:
    /// the algorithm does not measure it, and `threads = 0` is refused.
    fn gradient_rates(
        cfg: &Self::Config,
        max_threads: usize,
    ) -> Option<Result<Vec<f64>, TrainError>> {
        let _ = (cfg, max_threads);
        None
    }
    /// Starts a fresh run's actor from a policy file (`glider train
    /// --init-policy`): its hidden layers, output row and input
    /// standardisation ([`evaluate::load_actor`]). Only before the first
    /// episode; the algorithms that do not support it say so.
    ///
    /// # Errors
    /// [`TrainError::InvalidConfig`] naming why.
    fn init_from_policy(&mut self, bytes: &[u8]) -> Result<(), TrainError> {
        let _ = bytes;
        Err(TrainError::InvalidConfig(format!(
            "--init-policy: {} cannot start from a policy file (Racer can)",
            Self::NAME
        )))
    }

    /// Writes the whole state to `path` ([`checkpoint::save`]).
    ///
    /// # Errors
    /// [`TrainError::Checkpoint`].
    fn save(&self, path: &std::path::Path) -> Result<(), TrainError> {
        Ok(checkpoint::save(self, path)?)
    }

    /// Reads a state written by [`Algorithm::save`], refusing any damage
    /// and another algorithm's checkpoint.
    ///
    /// # Errors
    /// [`TrainError::Checkpoint`] or an invalid config.
    fn load(path: &std::path::Path) -> Result<Self, TrainError> {
        Self::load_marked(path).map(|(a, _)| a)
    }

    /// [`Algorithm::save`] for a training run: the checkpoint's header
    /// records the run's id and how far its logs are written.
    ///
    /// # Errors
    /// [`TrainError::Checkpoint`].
    fn save_marked(
        &self,
        path: &std::path::Path,
        mark: &checkpoint::RunMark,
    ) -> Result<(), TrainError> {
        Ok(checkpoint::save_marked(self, path, mark)?)
    }

    /// [`Algorithm::load`] and the run mark of the checkpoint.
    ///
    /// # Errors
    /// [`TrainError::Checkpoint`] or an invalid config.
    fn load_marked(path: &std::path::Path) -> Result<(Self, checkpoint::RunMark), TrainError> {
        let (mut a, mark): (Self, _) = checkpoint::load_marked(path)?;
        a.config().validate()?;
        a.after_load();
        Ok((a, mark))
    }
}

/// The algorithm names `glider train --algo` accepts.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum AlgoName {
    /// Racer with ReF-ER (paper section 3.1; the default).
    Racer,
    /// Normalised advantage functions (Gu et al. 2016).
    Naf,
    /// Proximal policy optimisation (Schulman et al. 2017).
    Ppo,
}

impl AlgoName {
    /// The name as in checkpoints and configs.
    pub fn as_str(self) -> &'static str {
        match self {
            AlgoName::Racer => "racer",
            AlgoName::Naf => "naf",
            AlgoName::Ppo => "ppo",
        }
    }

    /// The name for `s`, if it is one.
    pub fn parse(s: &str) -> Option<Self> {
        [AlgoName::Racer, AlgoName::Naf, AlgoName::Ppo]
            .into_iter()
            .find(|a| a.as_str() == s)
    }
}

/// Draws a standard normal number (Box–Muller, one draw per call, the
/// cosine branch) from `rng`: two uniforms per call.
pub fn normal<G: rand::Rng>(rng: &mut G) -> f64 {
    let u1: f64 = rng.gen();
    let u2: f64 = rng.gen();
    (-2.0 * (1.0 - u1).ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
}

/// A standard normal number redrawn beyond ±3 ([`normal`] until |z| ≤ 3).
pub fn truncated_normal<G: rand::Rng>(rng: &mut G) -> f64 {
    loop {
        let z = normal(rng);
        if z.abs() <= 3.0 {
            return z;
        }
    }
}

/// Parses an objective name (`time` / `energy`) on the command line.
///
/// # Errors
/// A message listing the names.
pub fn parse_objective(s: &str) -> Result<Objective, String> {
    match s {
        "time" => Ok(Objective::Time),
        "energy" => Ok(Objective::Energy),
        _ => Err("expected `time` or `energy`".into()),
    }
}
