//! Racer with Remember-and-Forget Experience Replay (ReF-ER), top to bottom.
//!
//! Paper section 3.1 (Novati, Mahadevan & Koumoutsakos 2019) and Novati &
//! Koumoutsakos, *Remember and Forget for Experience Replay* (ICML 2019), as
//! the reference code (smarties) runs it for the glider; `docs/reference-settings.md`
//! lists its settings; [`Config`]'s defaults start from them, and its field
//! docs say where (and why) they differ.
//!
//! # The pieces, in the order one training step uses them
//! 1. **Acting.** One network maps the standardised observation s to
//!    (V(s), l(s), m(s)); the policy is π(a|s) = N(m(s), σ²) with one learned
//!    σ (variance = softplus of a parameter). Actions are drawn from π,
//!    redrawn beyond ±3σ; torque τ = tanh a. Each step stores s, a, the
//!    behaviour policy μ = (m, σ) and the reward. Starts are randomised
//!    ([`glider_core::training_start`]).
//! 2. **Memory.** Whole episodes, oldest removed first once more than
//!    [`Config::memory_size`] transitions are held. Observations are
//!    standardised with the mean and std of the memory when training starts
//!    (after [`Config::warmup_steps`] random-policy steps), then frozen.
//!    Rewards are divided by √(mean r²) over the memory.
//! 3. **Q.** Q(s, a) = V(s) − ½·P(s)·((a − m)² − σ²), P = pos(l) > 0: a
//!    quadratic advantage centred on the mean, so E_π[Q] = V.
//! 4. **Retrace** (γ = 1 in the reference code; here 0.99 for the time
//!    task by default, [`Config::gamma`]), [`retrace`]: Q_ret(t) = r_t + γ·V(s_{t+1}) +
//!    γ·min(1, ρ_{t+1})·(Q_ret(t+1) − Q(s_{t+1}, a_{t+1})); after a
//!    terminal state the bootstrap is 0, after a truncation V(s_T). V, Q and
//!    ρ = π/μ of a step are refreshed each time it is sampled, and its
//!    episode's Q_ret recomputed backwards from there.
//! 5. **Update** ([`sample_loss`]), per sampled step, with
//!    c_max = 1 + C/(1 + a·t): if ρ > c_max or ρ < 1/c_max the step is
//!    far-policy and gives only the gradient of (1 − β)·KL(μ‖π); otherwise
//!    V and l get β·min(1, ρ)·(Q_ret − Q)·∇Q, the policy (m, σ) gets
//!    β·ρ·(Q_ret − V)·∇log π plus the (1 − β)·KL(μ‖π) gradient.
//! 6. **β** ([`update_beta`]): β ← (1 − η)β if the far-policy fraction of
//!    the memory exceeds D, else β ← (1 − η)β + η.
//! 7. **Adam** with L2 added to the gradient, lr/(1 + a·t); one gradient step
//!    (a batch of B sampled steps) per environment step.
//!
//! The batch of one gradient step can be split over [`Config::threads`]
//! threads (kept for the whole run in a [`crate::pool::SpinPool`]); each
//! computes its part of the gradient, and the parts are summed in thread
//! order, so a seed and a thread count give the same bits on every run.

use crate::nn::{Adam, AdamSettings, Mlp, Tape};
use glider_core::{
    training_start, wrap_angle, Episode, EpisodeError, Objective, Outcome, Params, TaskConfig,
    N_FEATURES,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;
use std::path::Path;

/// What the controller minimises (the serialisable form of
/// [`glider_core::Objective`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum ObjectiveName {
    /// Landing time.
    Time,
    /// Control energy ∫τ² dt.
    Energy,
}

impl From<ObjectiveName> for Objective {
    fn from(o: ObjectiveName) -> Self {
        match o {
            ObjectiveName::Time => Objective::Time,
            ObjectiveName::Energy => Objective::Energy,
        }
    }
}

/// Every setting of a training run. The defaults are the reference code's
/// (FACTS.md) unless the field says otherwise.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Config {
    /// Time- or energy-optimal task.
    pub objective: ObjectiveName,
    /// Aspect ratio β of the body (0.1).
    pub body_beta: f64,
    /// Density ratio ρ* of the body (200).
    pub body_rho: f64,
    /// RK4 substeps per control interval (100).
    pub substeps: u32,
    /// Seed of the one random generator of the run.
    pub seed: u64,
    /// Hidden layer widths, softsign. Default 3 × 64; the reference code's
    /// 3 × 128 costs about 2.5× the time per gradient step here (see
    /// `benches/racer.rs`) and learned no faster per episode on the time task
    /// (seed 1, mean |x_T − 100| of the stochastic landings per 1000
    /// episodes: 3 × 64 at learning rate 3e-4 56.2, 26.1, 2.3, 0.70, 0.40;
    /// 3 × 128 at 1e-4 50.6, 30.7, 7.7, 0.81, 0.61).
    pub hidden: Vec<usize>,
    /// Multiplier of the output layer's initial weights (0.1).
    pub output_init_scale: f32,
    /// Initial policy std σ (√0.2 ≈ 0.447). Measured on the time task,
    /// seed 3, against the default's mean |x_T − 100| of the last 100
    /// stochastic landings (2.42 at episode 2,000, 0.48 at 3,000, 0.27 at
    /// 4,000): 0.2 gave 24.6 at 3,000 (σ settles at 0.27), 0.1 gave 23.6 at
    /// 4,000 (σ 0.15), 1.0 gave 55.8 at 800 (default 36.1; σ 1.22). σ is
    /// learned, but stays near where the first few hundred episodes put it.
    pub init_std: f64,
    /// Sampled steps per gradient step (256). 128 makes a step 1.7× cheaper
    /// but learned far more slowly per episode (time task, seed 3: mean
    /// |x_T − 100| of the last 100 landings 44.9 at episode 2,000, default
    /// 2.42).
    pub batch_size: usize,
    /// Adam step size before annealing. Default 3e-4 (the reference code's
    /// is 1e-4). Measured on the time task, seed 1, 3 × 64 network, mean
    /// |x_T − 100| of the stochastic landings per 1000 episodes: 1e-4 74.4,
    /// 47.5, 42.9, 34.3, 28.2; 3e-4 56.2, 26.1, 2.3, 0.70, 0.40; 1e-3 48.1,
    /// 23.8, 9.1. (With 3 × 128, 3e-4 had learned more slowly than 1e-4.)
    /// Raising it to 1e-3 late in a run does not speed up the fall of T
    /// either (seed 3's γ = 0.99, 2^19 run continued from episode 8,976:
    /// median T per 500 episodes 124.7, 124.1, 123.9 against 124.3, 123.5,
    /// 123.0 at 3e-4).
    pub learning_rate: f32,
    /// Annealing rate a: lr/(1 + a·t) and c_max = 1 + C/(1 + a·t), t the
    /// gradient step (2e-7).
    pub anneal_rate: f64,
    /// Adam β1 (0.9).
    pub adam_beta1: f32,
    /// Adam β2 (0.999).
    pub adam_beta2: f32,
    /// Adam ε (1e-7; the reference code's is ≈ 1.2e-7, the difference is
    /// immaterial next to √v̂ of the gradients seen here).
    pub adam_eps: f32,
    /// L2 coefficient added to the gradient (1e-6).
    pub l2: f32,
    /// Replay memory size in transitions; oldest episodes go first. `None`
    /// (default): [`Config::default_memory_size`] of the objective, 2^17
    /// for the time-optimal task and the reference code's 2^19 for the
    /// energy-optimal one. Measured on the time task by continuing seed 3's
    /// 30-minute run (γ = 0.99, 2^19, at episode 8,976, T 124.3) with only
    /// the memory size changed, median T of the deterministic evaluations
    /// near x_G per 500 episodes from episode 9,000: 2^19 124.3, 123.9,
    /// 123.5, 123.0; 2^18 123.8, 123.1, 122.3, 122.0; 2^17 123.5, 122.4,
    /// 121.9. A memory that turns over sooner holds samples nearer the
    /// current policy, and T falls about twice as fast once the landings
    /// are reliable. Early learning from scratch was not hurt (mean
    /// |x_T − 100| of the stochastic landings per 1000 episodes, seeds 2,
    /// 3: 2^17 14.7, 0.27 and 29.8, 1.41; 2^19 14.9, 0.21 and 32.1, 1.89).
    /// The seed study with 2^17 and 2 threads (one run at a time, 30
    /// minutes): T = 118.4, 118.2, 117.3 for seeds 1, 2, 3, T ≤ 121 first
    /// at 974 s, 1,085 s, 944 s; with 2^19 and one core per run it had been
    /// 124.8, 126.0, 124.3.
    /// The energy task keeps 2^19 by default. Measured there (issue 12,
    /// seed 2, the share of the stochastic training landings within
    /// |x_T − 100| ≤ 1 and |θ_T − 45°| ≤ 5° per 500 episodes): γ = 1 with
    /// 2^19 perches almost never (0, 0, 0, 0, 2, 3, 4% up to episode 3,464);
    /// γ = 0.99 with 2^19 little more (1, 2, 3, 6% up to episode 2,000);
    /// γ = 0.99 with 2^17 learns it (1, 6, 33, 57, 59, 71, 68, 69%; seed 3:
    /// 0, 2, 5, 26, 51, 62, 61%): `results/validation/README.md`, whose
    /// `energy.toml` sets both for the re-trained energy policy.
    pub memory_size: Option<usize>,
    /// Transitions gathered with the initial policy before the first
    /// gradient step; the observation standardisation is taken from them.
    /// Not given in FACTS.md; 2^13 here (about 40 episodes).
    pub warmup_steps: usize,
    /// Gradient steps per environment step (1). 0.5 (time task, seed 3,
    /// 2.5 M env steps in 18 minutes) had no evaluation within the landing
    /// tolerance, its flights near x_G took T ≈ 131–133; the default was
    /// within tolerance 13 times by then, best T 129.6.
    pub updates_per_step: f64,
    /// Discount γ. `None` (default): [`Config::default_gamma`] of the
    /// objective, 0.99 for the time-optimal task and 1 for the
    /// energy-optimal one (the reference code's γ is 1 for both).
    /// Measured on the time task, seed 3, 30 minutes on one core each, two
    /// runs side by side, memory 2^19 (first evaluation within the landing
    /// tolerance; T of the exported policy):
    /// γ = 1: 800 s, T 128.8 (seeds 1, 2: 130.0, 129.3); 0.998: lands short
    /// (x_T ≈ 82, T ≈ 104 at episode 4,000, as SAC and PPO do); 0.995:
    /// 286 s, T 129.0; **0.99: 1,185 s, T 124.3** (seed 1: 35 s, T 124.8; seed 2: 71 s, T 126.0),
    /// still falling by ≈ 0.5 per 500 episodes at the end; 0.98: 162 s,
    /// T 124.9; 0.985 from episode 8,976 of the 0.99 run on changed
    /// nothing (median T per 500 episodes 124.4, 123.9 against 124.3,
    /// 123.9). With γ < 1 the stochastic training landings perch far
    /// better too (mean |θ_T − 45°| of the last 100: 2–3° against 60°,
    /// 62° and 4° for γ = 1 at episode 8,000). Two effects: the Retrace
    /// targets sum ≈ 100 instead of ≈ 250 noisy steps, and the progress
    /// reward |x_G − x_{t−1}| − |x_G − x_t|, potential-based only for
    /// γ = 1, now pays early progress more — a push towards fast flights,
    /// while the landing bonus, paid at the last step, keeps its full
    /// weight for the decisions that place the landing. The energy task
    /// keeps γ = 1 by default; γ = 0.99 with a 2^17 memory is what made its
    /// landings perch from other starts ([`Config::memory_size`]).
    pub gamma: Option<f64>,
    /// Retrace λ: the trace is cut by c = λ·min(1, ρ) (1, as FACTS.md's
    /// Retrace, which has no λ). Below 1 the targets lean on the learned V
    /// and Q sooner: less variance from the ≈ 260 noisy actions of a flight,
    /// more bias from the critic. Measured on the time task, seed 3: λ = 0.95
    /// and 0.8 left the mean |x_T − 100| of the last 100 landings at 18.0 and
    /// 24.8 at episode 4,000 (default 0.27): the biased targets undervalue
    /// the landing bonus and the flights stop short, as SAC's and PPO's do.
    pub retrace_lambda: f64,
    /// ReF-ER C: c_max = 1 + C/(1 + a·t) (1).
    pub refer_c: f64,
    /// ReF-ER D: target far-policy fraction of the memory (0.05). 0.1
    /// (time task, seed 3, 25 minutes) landed as the default did (best T
    /// within tolerance 129.6 against 129.6 by the same wall-clock).
    pub refer_d: f64,
    /// ReF-ER η: step of the β update (1e-4, the learning rate).
    pub refer_eta: f64,
    /// Threads that split each batch (deterministic for a given count: the
    /// split, and so the result, depends on the count only). Default 2, the
    /// cores of the 2-core reference machine: a run has the machine to
    /// itself (run several one after another, not side by side; the
    /// workers spin between gradient steps). Time task, seed 3, first
    /// minute on an idle machine: 1 thread 1,560 gradient steps/s, 2
    /// threads 2,176/s (1.40×; spawning the threads at every step instead
    /// of keeping them gave 1,907/s), and 1,267/s per run when two 1-thread
    /// runs share the machine. 1 reproduces the runs made before this
    /// default changed.
    pub threads: usize,
    /// Checkpoint every this many episodes (0: only at the end).
    pub checkpoint_every: u64,
    /// σ annealing (not in the reference code): from this environment step
    /// on, σ is held at or below the cap
    /// `max(sigma_final, sigma_anneal_from · 2^(−(t − start)/sigma_anneal_halflife))`
    /// (t in environment steps), so that once the landings are reliable the
    /// critic learns the value of a nearly deterministic policy, which is
    /// the one that is evaluated and exported. `None` (default): σ is
    /// learned freely. Measured on the time task, seed 3 (start 10⁶ steps,
    /// from 0.6, half-life 2·10⁵ steps, floor 0.1 or 0.25): ReF-ER's β fell
    /// from 0.90 to 0.002 within 10⁵ steps of the start and stayed at 0 —
    /// the memory (2^19 steps) still held the wide-σ behaviour, so most
    /// samples turned far-policy — and no evaluation came within the
    /// landing tolerance in the 5½ minutes after (stopped at 1,096 s),
    /// where the same run without annealing is within it from 800 s on
    /// (both with γ = 1). σ can only shrink by ≈ 15% per memory turnover
    /// before the far-policy fraction passes D, i.e. a half-life of
    /// ≈ 2.6·10⁶ steps, beyond a 30-minute run.
    pub sigma_anneal_start: Option<u64>,
    /// The cap at `sigma_anneal_start`.
    pub sigma_anneal_from: f64,
    /// Environment steps per halving of the σ cap.
    pub sigma_anneal_halflife: f64,
    /// The lowest σ cap.
    pub sigma_final: f64,
    /// Starts in the validation set on which every evaluation scores the
    /// network (`evals.csv`, `--keep-best`; [`crate::validation`]), drawn
    /// from the training start distribution. Default 32 (an evaluation then
    /// costs 33 flights, ≈ 0.9 of a training episode, hence `--eval-every`
    /// 10 by default). 0: the origin flight alone, as before.
    pub validation_starts: usize,
    /// Seed of the validation set (default 2,000,003; must differ from
    /// [`Config::seed`] and from [`crate::validation::TEST_SEED`], the seed
    /// of the test set of `glider robustness --starts train`).
    pub validation_seed: u64,
    /// σ of the log-normal factor on each parameter of Ψ drawn for every
    /// training episode (`--randomize-model`; [`crate::randomize`]); also
    /// the validation flights' model. 0 (default): the nominal model.
    pub randomize_model: f64,
}

impl Default for Config {
    fn default() -> Self {
        Self {
            objective: ObjectiveName::Time,
            body_beta: 0.1,
            body_rho: 200.0,
            substeps: glider_core::DEFAULT_SUBSTEPS,
            seed: 1,
            hidden: vec![64, 64, 64],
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
            warmup_steps: 1 << 13,
            updates_per_step: 1.0,
            gamma: None,
            retrace_lambda: 1.0,
            refer_c: 1.0,
            refer_d: 0.05,
            refer_eta: 1e-4,
            threads: 2,
            checkpoint_every: 200,
            sigma_anneal_start: None,
            sigma_anneal_from: 0.6,
            sigma_anneal_halflife: 2e5,
            sigma_final: 0.1,
            validation_starts: crate::validation::DEFAULT_VALIDATION_STARTS,
            validation_seed: crate::validation::DEFAULT_VALIDATION_SEED,
            randomize_model: 0.0,
        }
    }
}

/// Widest accepted hidden layer in a [`Config`].
pub const MAX_HIDDEN_WIDTH: usize = 4096;

/// Most weights and biases of the network in a [`Config`] (2^24: 64 MiB of
/// f32, times the optimiser's copies).
pub const MAX_NETWORK_PARAMS: usize = 1 << 24;

/// The first bytes of a checkpoint file ([`Racer::save`]).
pub const CHECKPOINT_MAGIC: &[u8; 12] = b"GLIDER-RACER";

/// Checkpoint layout version, after [`CHECKPOINT_MAGIC`] as a little-endian
/// u16; then the body's length and CRC-32 and the postcard body
/// ([`crate::checkpoint`]). Changes whenever the serialised state or the
/// frame changes (2: `Config::retrace_lambda`; 3: the σ annealing fields and
/// the optional `Config::gamma`; 4: the optional `Config::memory_size`;
/// 5: the body's length and CRC-32 in the header; 6: the validation set and
/// `Config::randomize_model`).
pub const CHECKPOINT_VERSION: u16 = 6;

/// Why training cannot go on.
#[derive(Debug, thiserror::Error)]
pub enum RacerError {
    /// A setting that makes no sense; the message names it.
    #[error("invalid config: {0}")]
    InvalidConfig(String),
    /// A non-finite loss, gradient or weight.
    #[error("training diverged at gradient step {grad_step}: {what} is not finite")]
    Diverged {
        /// Gradient steps taken before the failure.
        grad_step: u64,
        /// What went non-finite.
        what: &'static str,
    },
    /// The worker threads could not be started.
    #[error("cannot start the worker threads: {0}")]
    Threads(String),
    /// The simulation refused a start or a step.
    #[error("episode: {0}")]
    Episode(EpisodeError),
    /// Reading or writing a checkpoint.
    #[error("checkpoint {path}")]
    Io {
        /// The file.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    /// A checkpoint written by another version of the trainer (or not a
    /// checkpoint at all).
    #[error(
        "checkpoint {path} is not a version-{expected} Racer checkpoint ({found}); \
         resume it with the glider build that wrote it"
    )]
    Version {
        /// The file.
        path: String,
        /// What the header holds.
        found: String,
        /// [`CHECKPOINT_VERSION`].
        expected: u16,
    },
    /// A checkpoint that does not decode.
    #[error("checkpoint {path} does not decode")]
    Codec {
        /// The file.
        path: String,
        /// The cause.
        source: postcard::Error,
    },
    /// A damaged checkpoint: wrong length or CRC.
    #[error("checkpoint {path} refused: {what}")]
    Corrupt {
        /// The file.
        path: String,
        /// What failed.
        what: String,
    },
    /// A checkpoint that is not a regular file or is too large.
    #[error(transparent)]
    Input(#[from] crate::fsio::InputError),
}

impl Config {
    /// The discount of `objective` when [`Config::gamma`] is not set.
    pub fn default_gamma(objective: ObjectiveName) -> f64 {
        match objective {
            ObjectiveName::Time => 0.99,
            ObjectiveName::Energy => 1.0,
        }
    }

    /// The replay memory size of an objective when [`Config::memory_size`]
    /// is not set: 2^17 transitions for the time-optimal task, 2^19 for the
    /// energy-optimal one.
    pub fn default_memory_size(objective: ObjectiveName) -> usize {
        match objective {
            ObjectiveName::Time => 1 << 17,
            ObjectiveName::Energy => 1 << 19,
        }
    }

    /// The replay memory size this run uses.
    pub fn memory_size(&self) -> usize {
        self.memory_size
            .unwrap_or_else(|| Self::default_memory_size(self.objective))
    }

    /// The discount γ this run uses.
    pub fn gamma(&self) -> f64 {
        self.gamma
            .unwrap_or_else(|| Self::default_gamma(self.objective))
    }

    /// Refuses settings that make no sense, with a message naming the field.
    ///
    /// # Errors
    /// [`RacerError::InvalidConfig`].
    pub fn validate(&self) -> Result<(), RacerError> {
        let bad = |m: String| Err(RacerError::InvalidConfig(m));
        let pos = |name: &str, v: f64| -> Result<(), RacerError> {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(RacerError::InvalidConfig(format!(
                    "{name} must be finite and positive, got {v}"
                )))
            }
        };
        pos("learning_rate", self.learning_rate as f64)?;
        pos("init_std", self.init_std)?;
        pos("adam_eps", self.adam_eps as f64)?;
        pos("refer_c", self.refer_c)?;
        pos("output_init_scale", self.output_init_scale as f64)?;
        pos("sigma_anneal_from", self.sigma_anneal_from)?;
        pos("sigma_anneal_halflife", self.sigma_anneal_halflife)?;
        pos("sigma_final", self.sigma_final)?;
        for (name, v) in [
            ("anneal_rate", self.anneal_rate),
            ("l2", self.l2 as f64),
            ("updates_per_step", self.updates_per_step),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(format!("{name} must be finite and non-negative, got {v}"));
            }
        }
        for (name, v) in [
            ("adam_beta1", self.adam_beta1 as f64),
            ("adam_beta2", self.adam_beta2 as f64),
        ] {
            if !(0.0..1.0).contains(&v) {
                return bad(format!("{name} must lie in [0, 1), got {v}"));
            }
        }
        for (name, v) in [("refer_d", self.refer_d), ("refer_eta", self.refer_eta)] {
            if !(v > 0.0 && v < 1.0) {
                return bad(format!("{name} must lie in (0, 1), got {v}"));
            }
        }
        if !(self.gamma() > 0.0 && self.gamma() <= 1.0) {
            return bad(format!("gamma must lie in (0, 1], got {}", self.gamma()));
        }
        if !(0.0..=1.0).contains(&self.retrace_lambda) {
            return bad(format!(
                "retrace_lambda must lie in [0, 1], got {}",
                self.retrace_lambda
            ));
        }
        if !(self.randomize_model.is_finite() && (0.0..=10.0).contains(&self.randomize_model)) {
            return bad(format!(
                "randomize_model (--randomize-model) must be in [0, 10], got {}",
                self.randomize_model
            ));
        }
        if self.validation_starts > crate::validation::MAX_VALIDATION_STARTS {
            return bad(format!(
                "validation_starts must be at most {}, got {}",
                crate::validation::MAX_VALIDATION_STARTS,
                self.validation_starts
            ));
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
        let sizes = self.layer_sizes();
        let params: usize = sizes.windows(2).map(|w| w[1] * (w[0] + 1)).sum();
        if params > MAX_NETWORK_PARAMS {
            return bad(format!(
                "hidden = {:?} gives {params} network parameters, more than {MAX_NETWORK_PARAMS}",
                self.hidden
            ));
        }
        if self.batch_size == 0 {
            return bad("batch_size must be at least 1".into());
        }
        let memory = self.memory_size();
        if self.batch_size > memory {
            return bad(format!(
                "batch_size ({}) is larger than memory_size ({memory})",
                self.batch_size
            ));
        }
        if self.warmup_steps < self.batch_size || self.warmup_steps > memory {
            return bad(format!(
                "warmup_steps ({}) must lie between batch_size ({}) and memory_size ({memory})",
                self.warmup_steps, self.batch_size
            ));
        }
        if self.threads == 0 || self.threads > 64 || self.threads > self.batch_size {
            return bad(format!(
                "threads must lie in 1..=min(64, batch_size), got {}",
                self.threads
            ));
        }
        self.task()
            .validate()
            .map_err(|e| RacerError::InvalidConfig(e.to_string()))?;
        self.body()?;
        // The exported policy's metadata must pass the runtime's checks.
        let md = policy_runtime::Metadata {
            beta: self.body_beta,
            rho: self.body_rho,
            objective: glider_core::Objective::from(self.objective).into(),
            dt: self.task().dt,
            substeps: self.substeps,
            seed: self.seed,
            training_steps: 0,
            eval: None,
        };
        md.check()
            .map_err(|e| RacerError::InvalidConfig(format!("substeps = {}: {e}", self.substeps)))
    }

    /// The body's parameters.
    ///
    /// # Errors
    /// [`RacerError::InvalidConfig`] for an invalid β or ρ*.
    pub fn body(&self) -> Result<Params<f64>, RacerError> {
        Params::new(self.body_beta, self.body_rho)
            .map_err(|e| RacerError::InvalidConfig(format!("body: {e}")))
    }

    /// The task (paper settings with [`Config::substeps`]).
    pub fn task(&self) -> TaskConfig<f64> {
        TaskConfig::new(self.objective.into()).with_substeps(self.substeps)
    }

    /// Layer widths of the network: 7 features in, (V, l, m) out.
    pub fn layer_sizes(&self) -> Vec<usize> {
        let mut s = vec![N_FEATURES];
        s.extend_from_slice(&self.hidden);
        s.push(N_OUTPUTS);
        s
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

/// The positive map of the advantage curvature, P = pos(l) =
/// ½(l + √(l² + 1)) (smooth, > 0, ≈ l for large l; the reference code's
/// map for positive outputs).
#[inline]
pub fn pos(l: f64) -> f64 {
    0.5 * (l + (l * l + 1.0).sqrt())
}

/// d pos / d l.
#[inline]
pub fn dpos(l: f64) -> f64 {
    0.5 * (1.0 + l / (l * l + 1.0).sqrt())
}

/// softplus(p) = ln(1 + eᵖ), computed without overflow.
#[inline]
pub fn softplus(p: f64) -> f64 {
    if p > 30.0 {
        p
    } else {
        p.exp().ln_1p()
    }
}

/// The policy std for the σ parameter p: σ = √softplus(p).
#[inline]
pub fn sigma_of(p: f64) -> f64 {
    softplus(p).sqrt()
}

/// dσ/dp for σ = √softplus(p).
#[inline]
pub fn dsigma_dp(p: f64) -> f64 {
    let sig = 1.0 / (1.0 + (-p).exp());
    sig / (2.0 * sigma_of(p))
}

/// The σ parameter for a given std: softplus⁻¹(σ²).
pub fn sigma_param_for(std: f64) -> f64 {
    (std * std).exp_m1().ln()
}

/// Log-density of N(m, σ²) at a.
#[inline]
pub fn log_normal(a: f64, m: f64, s: f64) -> f64 {
    let z = (a - m) / s;
    -0.5 * z * z - s.ln() - 0.5 * (2.0 * std::f64::consts::PI).ln()
}

/// Whether a step with importance weight ρ is far-policy for c_max.
#[inline]
pub fn is_far(rho: f64, c_max: f64) -> bool {
    !(rho <= c_max && rho >= 1.0 / c_max)
}

/// The ReF-ER β update for the far-policy fraction of the memory.
#[inline]
pub fn update_beta(beta: f64, far_fraction: f64, d: f64, eta: f64) -> f64 {
    if far_fraction > d {
        (1.0 - eta) * beta
    } else {
        (1.0 - eta) * beta + eta
    }
}

/// One sampled step as the update sees it: the network's outputs and σ
/// parameter now, and what the memory holds.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SampleIn {
    /// V(s).
    pub v: f64,
    /// l(s) (raw output; P = pos(l)).
    pub l: f64,
    /// m(s).
    pub m: f64,
    /// σ parameter (σ = √softplus(p)).
    pub sigma_p: f64,
    /// The action taken.
    pub a: f64,
    /// Behaviour policy mean.
    pub mu_m: f64,
    /// Behaviour policy std.
    pub mu_s: f64,
    /// Retrace target (scaled reward units).
    pub q_ret: f64,
    /// ReF-ER β.
    pub beta: f64,
    /// ReF-ER c_max.
    pub c_max: f64,
}

/// The update's result for one sampled step.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SampleOut {
    /// ρ = π(a|s)/μ(a|s) under the current policy.
    pub rho: f64,
    /// V(s) now.
    pub v: f64,
    /// Q(s, a) now.
    pub q: f64,
    /// Far-policy for c_max.
    pub far: bool,
    /// Value of the surrogate loss (for diagnostics and gradient checks).
    pub loss: f64,
    /// d loss / d V.
    pub d_v: f64,
    /// d loss / d l.
    pub d_l: f64,
    /// d loss / d m.
    pub d_m: f64,
    /// d loss / d σ parameter.
    pub d_sigma_p: f64,
}

/// KL(μ‖π) for 1-D Gaussians μ = N(mu_m, mu_s²), π = N(m, s²).
#[inline]
pub fn kl_mu_pi(mu_m: f64, mu_s: f64, m: f64, s: f64) -> f64 {
    (s / mu_s).ln() + (mu_s * mu_s + (mu_m - m) * (mu_m - m)) / (2.0 * s * s) - 0.5
}

/// The surrogate loss of one sampled step, with the quantities that the
/// update holds constant (ρ, Q_ret − V in the policy gradient; m and σ inside
/// Q) taken from `frozen`, and everything else from `live`. Its gradient with
/// respect to `live` at `live == frozen` is what [`sample_loss`] returns; the
/// gradient checks use it.
pub fn surrogate(live: &SampleIn, frozen: &SampleIn) -> f64 {
    let f = frozen;
    let fs = sigma_of(f.sigma_p);
    let rho = (log_normal(f.a, f.m, fs) - log_normal(f.a, f.mu_m, f.mu_s)).exp();
    let s = sigma_of(live.sigma_p);
    let kl = (1.0 - f.beta) * kl_mu_pi(f.mu_m, f.mu_s, live.m, s);
    if is_far(rho, f.c_max) {
        return kl;
    }
    let q = live.v - 0.5 * pos(live.l) * ((f.a - f.m).powi(2) - fs * fs);
    let value = f.beta * rho.min(1.0) * 0.5 * (f.q_ret - q).powi(2);
    let adv = f.q_ret - f.v;
    let pg = -f.beta * rho * adv * log_normal(f.a, live.m, s);
    value + pg + kl
}

/// ρ, Q and the gradient of the Racer/ReF-ER loss of one sampled step
/// (module docs, point 5), in f64.
pub fn sample_loss(x: &SampleIn) -> SampleOut {
    let s = sigma_of(x.sigma_p);
    let rho = (log_normal(x.a, x.m, s) - log_normal(x.a, x.mu_m, x.mu_s)).exp();
    let d = x.a - x.m;
    let p = pos(x.l);
    let q = x.v - 0.5 * p * (d * d - s * s);
    let far = is_far(rho, x.c_max);
    // KL(μ‖π) gradient with respect to π's mean and std.
    let w_kl = 1.0 - x.beta;
    let dkl_dm = (x.m - x.mu_m) / (s * s);
    let dkl_ds = 1.0 / s - (x.mu_s * x.mu_s + (x.mu_m - x.m).powi(2)) / (s * s * s);
    let mut out = SampleOut {
        rho,
        v: x.v,
        q,
        far,
        loss: w_kl * kl_mu_pi(x.mu_m, x.mu_s, x.m, s),
        d_v: 0.0,
        d_l: 0.0,
        d_m: w_kl * dkl_dm,
        d_sigma_p: 0.0,
    };
    let mut d_s = w_kl * dkl_ds;
    if !far {
        let err = x.q_ret - q;
        let wq = x.beta * rho.min(1.0);
        out.loss += wq * 0.5 * err * err;
        out.d_v = -wq * err;
        out.d_l = wq * err * 0.5 * (d * d - s * s) * dpos(x.l);
        let c = x.beta * rho * (x.q_ret - x.v);
        out.loss -= c * log_normal(x.a, x.m, s);
        out.d_m -= c * d / (s * s);
        d_s -= c * (d * d / (s * s * s) - 1.0 / s);
    }
    out.d_sigma_p = d_s * dsigma_dp(x.sigma_p);
    out
}

/// Retrace targets of one episode, backwards from step `from` (inclusive)
/// to 0: `q_ret[t] = scale·r[t] + γ·(v[t+1] + λ·min(1, ρ[t+1])·(q_ret[t+1] − q[t+1]))`,
/// with `q_ret[n−1] = scale·r[n−1] + γ·v_end` (`v_end` = 0 after a terminal
/// state, V(s_T) after a truncation).
///
/// Computed in f32 as `q_ret[t] = a_t + b_t·q_ret[t+1]` with
/// `a_t = scale·r[t] + γ·(v[t+1] − c·q[t+1])`, `b_t = γ·c`, `c = λ·min(1, ρ[t+1])`:
/// the only serial dependency is one multiply and one add per step (this
/// loop runs for every sampled step, it was 40% of a gradient step when it
/// carried the f64 form). A refresh from `from` gives the same bits as one
/// from the end when the later entries did not change.
#[allow(clippy::too_many_arguments)]
pub fn retrace(
    rewards: &[f32],
    v: &[f32],
    q: &[f32],
    rho: &[f32],
    v_end: f64,
    scale: f64,
    gamma: f64,
    lambda: f64,
    q_ret: &mut [f32],
    from: usize,
) {
    let n = rewards.len();
    if n == 0 {
        return;
    }
    let from = from.min(n - 1);
    let (scale, gamma, lambda) = (scale as f32, gamma as f32, lambda as f32);
    let mut next = if from + 1 == n {
        q_ret[from] = scale * rewards[from] + gamma * v_end as f32;
        if from == 0 {
            return;
        }
        q_ret[from]
    } else {
        q_ret[from + 1]
    };
    let top = if from + 1 == n { from - 1 } else { from };
    for t in (0..=top).rev() {
        let c = lambda * rho[t + 1].min(1.0);
        let a = scale * rewards[t] + gamma * (v[t + 1] - c * q[t + 1]);
        next = a + (gamma * c) * next;
        q_ret[t] = next;
    }
}

/// Input standardisation (x − mean)·scale, frozen when training starts;
/// f32 as in `policy-runtime`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Standardizer {
    /// Per-feature mean.
    pub mean: [f32; N_FEATURES],
    /// Per-feature 1/std.
    pub scale: [f32; N_FEATURES],
}

impl Standardizer {
    /// Standardises one observation, exactly as the runtime does.
    #[inline]
    pub fn apply(&self, x: &[f32; N_FEATURES]) -> [f32; N_FEATURES] {
        let mut o = [0.0; N_FEATURES];
        for i in 0..N_FEATURES {
            o[i] = (x[i] - self.mean[i]) * self.scale[i];
        }
        o
    }
}

/// One stored episode.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StoredEpisode {
    /// Observations s_0..s_{n−1}, then the final s_n.
    pub obs: Vec<[f32; N_FEATURES]>,
    /// Actions a_t.
    pub action: Vec<f32>,
    /// Behaviour mean at t.
    pub mu_m: Vec<f32>,
    /// Behaviour std at t.
    pub mu_s: Vec<f32>,
    /// Unscaled reward r_t.
    pub reward: Vec<f32>,
    /// V(s_t) when last computed.
    pub v: Vec<f32>,
    /// Q(s_t, a_t) when last computed.
    pub q: Vec<f32>,
    /// ρ_t when last computed.
    pub rho: Vec<f32>,
    /// Retrace target of step t (scaled units).
    pub q_ret: Vec<f32>,
    /// Whether s_n is terminal (landed / out of bounds) rather than truncated.
    pub terminal: bool,
    /// V(s_n) when the episode was stored (used after a truncation).
    pub v_end: f32,
}

impl StoredEpisode {
    fn len(&self) -> usize {
        self.action.len()
    }
    fn refresh(&mut self, scale: f64, gamma: f64, lambda: f64, from: usize) {
        let v_end = if self.terminal {
            0.0
        } else {
            self.v_end as f64
        };
        retrace(
            &self.reward,
            &self.v,
            &self.q,
            &self.rho,
            v_end,
            scale,
            gamma,
            lambda,
            &mut self.q_ret,
            from,
        );
    }
}

/// Episodic replay memory.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Memory {
    /// Episodes, oldest first.
    pub episodes: VecDeque<StoredEpisode>,
    /// Transitions held.
    pub total: usize,
    /// Far-policy transitions held (for the c_max in force).
    pub far: usize,
    /// Start offset of each episode in the flat index.
    starts: Vec<usize>,
}

impl Memory {
    fn reindex(&mut self) {
        self.starts.clear();
        let mut s = 0;
        for e in &self.episodes {
            self.starts.push(s);
            s += e.len();
        }
        self.total = s;
    }
    /// Episode and step of flat index `i`.
    fn locate(&self, i: usize) -> (usize, usize) {
        let e = self.starts.partition_point(|&s| s <= i) - 1;
        (e, i - self.starts[e])
    }
    fn mean_square_reward(&self) -> f64 {
        let mut s = 0.0;
        for e in &self.episodes {
            for &r in &e.reward {
                s += r as f64 * r as f64;
            }
        }
        s / self.total.max(1) as f64
    }
    fn count_far(&mut self, c_max: f64) {
        self.far = self
            .episodes
            .iter()
            .flat_map(|e| e.rho.iter())
            .filter(|&&r| is_far(r as f64, c_max))
            .count();
    }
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

#[derive(Clone, Debug, Default)]
struct Worker {
    tape: Tape,
    x: Vec<f32>,
    d_out: Vec<f32>,
    grad: Vec<f32>,
    out: Vec<SampleOut>,
    d_sigma_p: f64,
}

/// The state of a training run: network, optimiser, memory, generator and
/// counters. It serialises whole (a checkpoint) between episodes.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Racer {
    /// The run's settings.
    pub cfg: Config,
    /// The network: standardised s → (V, l, m).
    pub net: Mlp,
    adam: Adam,
    /// The σ parameter (σ = √softplus(p)).
    pub sigma_p: f32,
    sigma_adam: Adam,
    /// ReF-ER β.
    pub beta_ref: f64,
    /// Replay memory.
    pub memory: Memory,
    /// Input standardisation, set when training starts.
    pub norm: Option<Standardizer>,
    /// 1/√(mean r²) over the memory.
    pub reward_scale: f64,
    rng: ChaCha8Rng,
    grad_credit: f64,
    /// Gradient steps taken.
    pub grad_steps: u64,
    /// Environment steps taken.
    pub env_steps: u64,
    /// Episodes finished.
    pub episodes: u64,
    /// Episodes dropped because the simulation went non-finite.
    pub dropped: u64,
    #[serde(skip)]
    workers: Vec<Worker>,
    #[serde(skip)]
    batch_idx: Vec<(usize, usize)>,
    /// Worker threads for `threads > 1`, kept for the whole run (spawning
    /// threads at every gradient step cost much of what the split saved).
    #[serde(skip)]
    pool: Option<std::sync::Arc<crate::pool::SpinPool>>,
}

impl Racer {
    /// A fresh run.
    ///
    /// # Errors
    /// [`RacerError::InvalidConfig`].
    pub fn new(cfg: Config) -> Result<Self, RacerError> {
        cfg.validate()?;
        let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
        let net = Mlp::new(&cfg.layer_sizes(), cfg.output_init_scale, &mut rng);
        let n = net.params.len();
        Ok(Self {
            adam: Adam::new(n),
            sigma_p: sigma_param_for(cfg.init_std) as f32,
            sigma_adam: Adam::new(1),
            beta_ref: 1.0,
            memory: Memory::default(),
            norm: None,
            reward_scale: 1.0,
            rng,
            grad_credit: 0.0,
            grad_steps: 0,
            env_steps: 0,
            episodes: 0,
            dropped: 0,
            workers: Vec::new(),
            batch_idx: Vec::new(),
            pool: None,
            net,
            cfg,
        })
    }

    /// The policy std σ now.
    pub fn sigma(&self) -> f64 {
        sigma_of(self.sigma_p as f64)
    }

    /// The σ cap now ([`Config::sigma_anneal_start`]), if annealing has begun.
    pub fn sigma_cap(&self) -> Option<f64> {
        let start = self.cfg.sigma_anneal_start?;
        if self.env_steps < start {
            return None;
        }
        let halvings = (self.env_steps - start) as f64 / self.cfg.sigma_anneal_halflife;
        Some((self.cfg.sigma_anneal_from * 0.5f64.powf(halvings)).max(self.cfg.sigma_final))
    }

    /// c_max now.
    pub fn c_max(&self) -> f64 {
        1.0 + self.cfg.refer_c / (1.0 + self.cfg.anneal_rate * self.grad_steps as f64)
    }

    /// Far-policy fraction of the memory.
    pub fn far_fraction(&self) -> f64 {
        self.memory.far as f64 / self.memory.total.max(1) as f64
    }

    /// The network's (V, l, m) for one raw observation (`None` before
    /// training starts), computed as the flight controller computes its
    /// action: `policy_runtime`'s standardisation and dense-layer kernel, so
    /// that m is, bit for bit, the exported policy's action for this
    /// observation.
    pub fn outputs(&self, obs: &[f32; N_FEATURES]) -> Option<[f32; N_OUTPUTS]> {
        let norm = self.norm.as_ref()?;
        let mut x = norm.apply(obs).to_vec();
        let mut y = Vec::new();
        let last = self.net.n_layers() - 1;
        for l in 0..=last {
            let o = self.net.layer_offset(l);
            let n_out = self.net.sizes[l + 1];
            let params = &self.net.params[o..o + n_out * (x.len() + 1)];
            y.clear();
            y.resize(n_out, 0.0);
            let act = (l < last).then_some(policy_runtime::Activation::Softsign);
            policy_runtime::dense(params, &x, &mut y, act);
            std::mem::swap(&mut x, &mut y);
        }
        Some([x[OUT_V], x[OUT_L], x[OUT_M]])
    }

    fn ensure_workers(&mut self) {
        if self.workers.len() != self.cfg.threads {
            self.workers = vec![Worker::default(); self.cfg.threads];
        }
    }

    fn normal(&mut self) -> f64 {
        let u1: f64 = self.rng.gen();
        let u2: f64 = self.rng.gen();
        (-2.0 * (1.0 - u1).ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }

    /// Flies one training episode from a random start, with gradient steps
    /// interleaved (once training has started), and stores it.
    ///
    /// # Errors
    /// [`RacerError::Diverged`] if an update goes non-finite (the state is
    /// then not to be used further), [`RacerError::Episode`] on a refused
    /// start.
    pub fn run_episode(&mut self) -> Result<EpisodeSummary, RacerError> {
        // The nominal body, or this episode's randomised one (no draw from
        // the training generator either way).
        let params = crate::randomize::episode_body(&self.cfg, self.episodes)?;
        let task = self.cfg.task();
        let u: [f64; 4] = std::array::from_fn(|_| self.rng.gen());
        let mut ep = Episode::new(params, task, training_start(u)).map_err(RacerError::Episode)?;
        let mut st = StoredEpisode {
            obs: Vec::new(),
            action: Vec::new(),
            mu_m: Vec::new(),
            mu_s: Vec::new(),
            reward: Vec::new(),
            v: Vec::new(),
            q: Vec::new(),
            rho: Vec::new(),
            q_ret: Vec::new(),
            terminal: true,
            v_end: 0.0,
        };
        let mut ret = 0.0;
        let outcome = loop {
            // The controller's observation (policy_runtime::observation):
            // what the exported policy will see in flight, bit for bit.
            let obs = policy_runtime::observation(ep.state());
            let sigma = self.sigma();
            let (v, l, m) = match self.outputs(&obs) {
                Some(o) => (o[OUT_V] as f64, o[OUT_L] as f64, o[OUT_M] as f64),
                None => (0.0, 0.0, 0.0),
            };
            let z = loop {
                let z = self.normal();
                if z.abs() <= 3.0 {
                    break z;
                }
            };
            let a = (m + sigma * z) as f32;
            // The controller's squash: τ = tanhf(a) in f32, held by the
            // f64 body as `τ as f64`.
            let tau = policy_runtime::squash(a) as f64;
            let step = ep.step_torque(tau).map_err(RacerError::Episode)?;
            let d = a as f64 - m;
            let q = v - 0.5 * pos(l) * (d * d - sigma * sigma);
            st.obs.push(obs);
            st.action.push(a);
            st.mu_m.push(m as f32);
            st.mu_s.push(sigma as f32);
            st.reward.push(step.reward as f32);
            st.v.push(v as f32);
            st.q.push(q as f32);
            st.rho.push(1.0);
            ret += step.reward;
            self.env_steps += 1;
            if self.norm.is_some() {
                self.grad_credit += self.cfg.updates_per_step;
                while self.grad_credit >= 1.0 {
                    self.grad_credit -= 1.0;
                    self.grad_step()?;
                }
            }
            if let Some(o) = step.outcome {
                break o;
            }
        };
        let fin = policy_runtime::observation(ep.state());
        st.obs.push(fin);
        st.terminal = matches!(outcome, Outcome::Landed | Outcome::OutOfBounds);
        if !st.terminal {
            st.v_end = self.outputs(&fin).map_or(0.0, |o| o[OUT_V]);
        }
        self.episodes += 1;
        let s = ep.state();
        let summary = EpisodeSummary {
            episode: self.episodes,
            env_steps: self.env_steps,
            grad_steps: self.grad_steps,
            x_t: s.x,
            theta_t: wrap_angle(s.theta),
            t: ep.time(),
            e: ep.energy(),
            ret,
            outcome,
        };
        if outcome == Outcome::NonFinite {
            self.dropped += 1;
        } else {
            st.q_ret = vec![0.0; st.len()];
            self.store(st);
        }
        Ok(summary)
    }

    fn store(&mut self, st: StoredEpisode) {
        let mem = &mut self.memory;
        mem.total += st.len();
        mem.episodes.push_back(st);
        let memory_size = self.cfg.memory_size();
        while mem.total > memory_size && mem.episodes.len() > 1 {
            if let Some(old) = mem.episodes.pop_front() {
                mem.total -= old.len();
            }
        }
        mem.reindex();
        if self.norm.is_none() && mem.total >= self.cfg.warmup_steps {
            self.norm = Some(standardizer(mem));
        }
        let ms = mem.mean_square_reward();
        self.reward_scale = if ms > 0.0 && ms.is_finite() {
            1.0 / ms.sqrt()
        } else {
            1.0
        };
        let (scale, gamma, lambda) = (self.reward_scale, self.cfg.gamma(), self.cfg.retrace_lambda);
        for e in mem.episodes.iter_mut() {
            let n = e.len();
            e.refresh(scale, gamma, lambda, n);
        }
        let c_max = self.c_max();
        self.memory.count_far(c_max);
    }

    /// One gradient step on a batch sampled from the memory.
    ///
    /// # Errors
    /// [`RacerError::Diverged`] on a non-finite gradient or weight.
    pub fn grad_step(&mut self) -> Result<(), RacerError> {
        let Some(norm) = self.norm.clone() else {
            return Ok(());
        };
        self.ensure_workers();
        let b = self.cfg.batch_size;
        let total = self.memory.total;
        self.batch_idx.clear();
        for _ in 0..b {
            let i = self.rng.gen_range(0..total);
            self.batch_idx.push(self.memory.locate(i));
        }
        let c_max = self.c_max();
        let beta = self.beta_ref;
        let sigma_p = self.sigma_p as f64;
        let n_threads = self.cfg.threads;
        let chunk = b.div_ceil(n_threads);
        let inv_b = 1.0 / b as f64;
        let net = &self.net;
        let memory = &self.memory;
        let idx = &self.batch_idx;
        let work = |w: &mut Worker, part: &[(usize, usize)]| {
            w.x.clear();
            for &(e, t) in part {
                w.x.extend_from_slice(&norm.apply(&memory.episodes[e].obs[t]));
            }
            net.forward(&w.x, part.len(), &mut w.tape);
            let out = w.tape.output();
            w.out.clear();
            w.d_out.clear();
            w.d_sigma_p = 0.0;
            for (k, &(e, t)) in part.iter().enumerate() {
                let ep = &memory.episodes[e];
                let o = &out[k * N_OUTPUTS..(k + 1) * N_OUTPUTS];
                let r = sample_loss(&SampleIn {
                    v: o[OUT_V] as f64,
                    l: o[OUT_L] as f64,
                    m: o[OUT_M] as f64,
                    sigma_p,
                    a: ep.action[t] as f64,
                    mu_m: ep.mu_m[t] as f64,
                    mu_s: ep.mu_s[t] as f64,
                    q_ret: ep.q_ret[t] as f64,
                    beta,
                    c_max,
                });
                let mut d = [0.0f32; N_OUTPUTS];
                d[OUT_V] = (r.d_v * inv_b) as f32;
                d[OUT_L] = (r.d_l * inv_b) as f32;
                d[OUT_M] = (r.d_m * inv_b) as f32;
                w.d_out.extend_from_slice(&d);
                w.d_sigma_p += r.d_sigma_p * inv_b;
                w.out.push(r);
            }
            w.grad.clear();
            w.grad.resize(net.params.len(), 0.0);
            let d_out = std::mem::take(&mut w.d_out);
            net.backward(&mut w.tape, &d_out, &mut w.grad);
            w.d_out = d_out;
        };
        if n_threads == 1 {
            work(&mut self.workers[0], &idx[..]);
        } else {
            let pool = match &self.pool {
                Some(p) if p.threads() == n_threads => p.clone(),
                _ => {
                    let p = crate::pool::SpinPool::new(n_threads)
                        .map_err(|e| RacerError::Threads(e.to_string()))?;
                    let p = std::sync::Arc::new(p);
                    self.pool = Some(p.clone());
                    p
                }
            };
            let slots: Vec<std::sync::Mutex<&mut Worker>> =
                self.workers.iter_mut().map(std::sync::Mutex::new).collect();
            // A panic in a worker is a bug; `run` passes it on.
            pool.run(&|k| {
                let lo = (k * chunk).min(b);
                let hi = ((k + 1) * chunk).min(b);
                let mut w = slots[k].lock().unwrap_or_else(|e| e.into_inner());
                work(&mut w, &idx[lo..hi]);
            });
        }
        // Sum the parts in thread order (deterministic).
        let (head, tail) = self.workers.split_at_mut(1);
        let grad = &mut head[0].grad;
        let mut d_sigma_p = head[0].d_sigma_p;
        for w in tail.iter() {
            for (g, &h) in grad.iter_mut().zip(&w.grad) {
                *g += h;
            }
            d_sigma_p += w.d_sigma_p;
        }
        if !grad.iter().all(|g| g.is_finite()) || !d_sigma_p.is_finite() {
            return Err(RacerError::Diverged {
                grad_step: self.grad_steps,
                what: "gradient",
            });
        }
        let lr =
            self.cfg.learning_rate / (1.0 + self.cfg.anneal_rate * self.grad_steps as f64) as f32;
        let s = AdamSettings {
            lr,
            beta1: self.cfg.adam_beta1,
            beta2: self.cfg.adam_beta2,
            eps: self.cfg.adam_eps,
            l2: self.cfg.l2,
        };
        self.adam.step(&mut self.net.params, grad, s);
        let mut sp = [self.sigma_p];
        self.sigma_adam
            .step(&mut sp, &[d_sigma_p as f32], AdamSettings { l2: 0.0, ..s });
        self.sigma_p = sp[0];
        if let Some(cap) = self.sigma_cap() {
            let p_cap = sigma_param_for(cap) as f32;
            if self.sigma_p > p_cap {
                self.sigma_p = p_cap;
            }
        }
        if !self.sigma_p.is_finite() || !self.net.params.iter().all(|p| p.is_finite()) {
            return Err(RacerError::Diverged {
                grad_step: self.grad_steps,
                what: "weight",
            });
        }
        // Store the new ρ, V, Q of the sampled steps; count far-policy ones.
        let mut k = 0;
        for w in 0..self.workers.len() {
            for j in 0..self.workers[w].out.len() {
                let r = self.workers[w].out[j];
                let (e, t) = self.batch_idx[k];
                k += 1;
                let ep = &mut self.memory.episodes[e];
                let was_far = is_far(ep.rho[t] as f64, c_max);
                ep.rho[t] = r.rho as f32;
                ep.v[t] = r.v as f32;
                ep.q[t] = r.q as f32;
                let now_far = is_far(ep.rho[t] as f64, c_max);
                match (was_far, now_far) {
                    (false, true) => self.memory.far += 1,
                    (true, false) => self.memory.far = self.memory.far.saturating_sub(1),
                    _ => {}
                }
            }
        }
        // Refresh Retrace of the sampled episodes from the latest sampled step.
        self.batch_idx.sort_unstable_by(|a, b| b.cmp(a));
        let mut last_e = usize::MAX;
        let (scale, gamma, lambda) = (self.reward_scale, self.cfg.gamma(), self.cfg.retrace_lambda);
        for &(e, t) in self.batch_idx.iter() {
            if e != last_e {
                last_e = e;
                self.memory.episodes[e].refresh(scale, gamma, lambda, t);
            }
        }
        self.beta_ref = update_beta(
            self.beta_ref,
            self.far_fraction(),
            self.cfg.refer_d,
            self.cfg.refer_eta,
        );
        self.grad_steps += 1;
        Ok(())
    }

    /// Writes the whole state to `path`, framed with its length and CRC-32
    /// ([`crate::checkpoint`]), atomically ([`crate::fsio::write_atomic`]:
    /// temporary file, fsync, rename), so a kill leaves the previous
    /// checkpoint intact.
    ///
    /// # Errors
    /// [`RacerError::Io`].
    pub fn save(&self, path: &Path) -> Result<(), RacerError> {
        let body = postcard::to_stdvec(self).map_err(|source| RacerError::Codec {
            path: path.display().to_string(),
            source,
        })?;
        crate::fsio::write_atomic(path, &crate::checkpoint::frame(&body)).map_err(|source| {
            RacerError::Io {
                path: path.display().to_string(),
                source,
            }
        })
    }

    /// Reads a state written by [`Racer::save`], refusing any damage.
    ///
    /// # Errors
    /// [`RacerError::Input`], [`RacerError::Version`],
    /// [`RacerError::Corrupt`], [`RacerError::Codec`], or an invalid config.
    pub fn load(path: &Path) -> Result<Self, RacerError> {
        let bytes = crate::fsio::read_regular(path, crate::fsio::MAX_CHECKPOINT_BYTES)?;
        let shown = path.display().to_string();
        let body = crate::checkpoint::unframe(&shown, &bytes)?;
        let mut r: Racer = postcard::from_bytes(body).map_err(|source| RacerError::Codec {
            path: shown.clone(),
            source,
        })?;
        r.cfg.validate()?;
        r.memory.reindex();
        Ok(r)
    }
}

/// Mean and 1/std of every stored observation (f64 sums, f32 result).
fn standardizer(mem: &Memory) -> Standardizer {
    let mut sum = [0.0f64; N_FEATURES];
    let mut sq = [0.0f64; N_FEATURES];
    let mut n = 0.0;
    for e in &mem.episodes {
        for o in &e.obs {
            for i in 0..N_FEATURES {
                sum[i] += o[i] as f64;
                sq[i] += o[i] as f64 * o[i] as f64;
            }
            n += 1.0;
        }
    }
    let mut s = Standardizer {
        mean: [0.0; N_FEATURES],
        scale: [1.0; N_FEATURES],
    };
    for i in 0..N_FEATURES {
        let mean = sum[i] / n;
        let var = (sq[i] / n - mean * mean).max(0.0);
        s.mean[i] = mean as f32;
        s.scale[i] = if var > 1e-12 {
            (1.0 / var.sqrt()) as f32
        } else {
            1.0
        };
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn base() -> SampleIn {
        SampleIn {
            v: 0.3,
            l: 0.7,
            m: 0.2,
            sigma_p: sigma_param_for(0.45),
            a: 0.5,
            mu_m: 0.25,
            mu_s: 0.5,
            q_ret: 1.4,
            beta: 0.8,
            c_max: 2.0,
        }
    }

    fn check_grad(x: SampleIn) {
        let g = sample_loss(&x);
        assert!((g.loss - surrogate(&x, &x)).abs() < 1e-12);
        let h = 1e-6;
        let fd = |f: &dyn Fn(&mut SampleIn, f64)| {
            let mut p = x;
            f(&mut p, h);
            let mut m = x;
            f(&mut m, -h);
            (surrogate(&p, &x) - surrogate(&m, &x)) / (2.0 * h)
        };
        let cases: [(f64, f64); 4] = [
            (g.d_v, fd(&|s, h| s.v += h)),
            (g.d_l, fd(&|s, h| s.l += h)),
            (g.d_m, fd(&|s, h| s.m += h)),
            (g.d_sigma_p, fd(&|s, h| s.sigma_p += h)),
        ];
        for (k, (an, num)) in cases.iter().enumerate() {
            assert!(
                (an - num).abs() < 1e-6 * (1.0 + num.abs()),
                "output {k}: {an} vs {num}"
            );
        }
    }

    #[test]
    fn racer_loss_gradient_near_policy() {
        let x = base();
        assert!(!sample_loss(&x).far);
        check_grad(x);
        check_grad(SampleIn {
            q_ret: -3.0,
            a: -0.1,
            l: -1.2,
            ..x
        });
    }

    #[test]
    fn racer_loss_gradient_far_policy() {
        let x = SampleIn {
            a: 1.9,
            mu_m: 1.5,
            m: -0.5,
            ..base()
        };
        let g = sample_loss(&x);
        assert!(g.far, "rho {}", g.rho);
        assert_eq!((g.d_v, g.d_l), (0.0, 0.0));
        check_grad(x);
    }

    #[test]
    fn q_expectation_is_v() {
        // E_π[Q] = V: average Q over a fine quadrature of N(m, σ²).
        let x = base();
        let s = sigma_of(x.sigma_p);
        let (mut num, mut den) = (0.0, 0.0);
        for i in -4000..=4000 {
            let a = x.m + s * i as f64 * 0.002;
            let w = log_normal(a, x.m, s).exp();
            num += w * sample_loss(&SampleIn { a, ..x }).q;
            den += w;
        }
        assert!((num / den - x.v).abs() < 1e-6);
    }

    #[test]
    fn retrace_by_hand() {
        // Three steps, terminal. scale 2, γ = 1.
        let r = [1.0f32, -0.5, 3.0];
        let v = [0.2f32, 0.4, 0.6];
        let q = [0.1f32, 0.3, 0.9];
        let rho = [1.0f32, 0.5, 2.0];
        let mut qr = [0.0f32; 3];
        retrace(&r, &v, &q, &rho, 0.0, 2.0, 1.0, 1.0, &mut qr, 2);
        // q_ret[2] = 2·3 = 6
        // q_ret[1] = 2·(−0.5) + 0.6 + min(1, 2)·(6 − 0.9) = −1 + 0.6 + 5.1 = 4.7
        // q_ret[0] = 2·1 + 0.4 + 0.5·(4.7 − 0.3) = 2 + 0.4 + 2.2 = 4.6
        let want = [4.6f32, 4.7, 6.0];
        for (a, b) in qr.iter().zip(want) {
            assert!((a - b).abs() < 1e-6, "{qr:?}");
        }
        // Truncated: bootstrap from V(s_T) = 1.5, γ = 0.5.
        retrace(&r, &v, &q, &rho, 1.5, 1.0, 0.5, 1.0, &mut qr, 2);
        assert!((qr[2] - (3.0 + 0.75)).abs() < 1e-6);
        // λ = 0.5 halves every trace coefficient.
        retrace(&r, &v, &q, &rho, 0.0, 2.0, 1.0, 0.5, &mut qr, 2);
        // q_ret[1] = −1 + 0.6 + 0.5·1·(6 − 0.9) = 2.15
        // q_ret[0] = 2 + 0.4 + 0.5·0.5·(2.15 − 0.3) = 2.8625
        let want = [2.8625f32, 2.15, 6.0];
        for (a, b) in qr.iter().zip(want) {
            assert!((a - b).abs() < 1e-6, "{qr:?}");
        }
        // λ = 0: one-step targets r + γ·V(s').
        retrace(&r, &v, &q, &rho, 0.0, 2.0, 1.0, 0.0, &mut qr, 2);
        assert!(
            (qr[0] - 2.4).abs() < 1e-6 && (qr[1] + 0.4).abs() < 1e-6,
            "{qr:?}"
        );
    }

    #[test]
    fn retrace_partial_refresh_equals_full_and_f64_form() {
        let n = 300;
        let f = |k: usize, a: f64| ((k as f64 * a).sin() * 1.7) as f32;
        let r: Vec<f32> = (0..n).map(|k| f(k, 0.37)).collect();
        let v: Vec<f32> = (0..n).map(|k| f(k, 0.11)).collect();
        let q: Vec<f32> = (0..n).map(|k| f(k, 0.23)).collect();
        let rho: Vec<f32> = (0..n).map(|k| 0.3 + f(k, 0.05).abs()).collect();
        let mut full = vec![0.0f32; n];
        retrace(&r, &v, &q, &rho, 0.4, 0.8, 1.0, 1.0, &mut full, n);
        for from in [0, 1, 150, n - 2, n - 1] {
            let mut part = full.clone();
            part[..=from].iter_mut().for_each(|x| *x = f32::NAN);
            retrace(&r, &v, &q, &rho, 0.4, 0.8, 1.0, 1.0, &mut part, from);
            assert_eq!(
                part.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
                full.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
                "from {from}"
            );
        }
        // The f64 recursion as the docs state it.
        let mut want = vec![0.0f64; n];
        want[n - 1] = 0.8 * r[n - 1] as f64 + 0.4;
        for t in (0..n - 1).rev() {
            let c = (rho[t + 1] as f64).min(1.0);
            want[t] = 0.8 * r[t] as f64 + v[t + 1] as f64 + c * (want[t + 1] - q[t + 1] as f64);
        }
        for t in 0..n {
            assert!(
                (full[t] as f64 - want[t]).abs() < 1e-4 * (1.0 + want[t].abs()),
                "t {t}"
            );
        }
    }

    #[test]
    fn far_policy_rule_and_beta_update() {
        assert!(!is_far(1.0, 2.0));
        assert!(!is_far(2.0, 2.0) && !is_far(0.5, 2.0));
        assert!(is_far(2.01, 2.0) && is_far(0.49, 2.0));
        assert!(is_far(f64::NAN, 2.0));
        // Above D: shrink; at or below: move towards 1.
        assert!((update_beta(0.5, 0.06, 0.05, 0.1) - 0.45).abs() < 1e-12);
        assert!((update_beta(0.5, 0.05, 0.05, 0.1) - 0.55).abs() < 1e-12);
        assert!((update_beta(1.0, 0.0, 0.05, 0.1) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn sigma_parametrisation() {
        let p = sigma_param_for(0.2f64.sqrt());
        assert!((sigma_of(p) - 0.2f64.sqrt()).abs() < 1e-12);
        let h = 1e-6;
        let fd = (sigma_of(p + h) - sigma_of(p - h)) / (2.0 * h);
        assert!((fd - dsigma_dp(p)).abs() < 1e-8);
    }

    #[test]
    fn gamma_and_memory_defaults_follow_the_objective() {
        let time = Config::default();
        assert_eq!(time.gamma(), 0.99);
        assert_eq!(time.memory_size(), 1 << 17);
        let energy = Config {
            objective: ObjectiveName::Energy,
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
            objective,
            batch_size: 1 << 18,
            warmup_steps: 1 << 18,
            threads: 1,
            ..Config::default()
        };
        assert!(big(ObjectiveName::Energy).validate().is_ok());
        let e = big(ObjectiveName::Time).validate().unwrap_err().to_string();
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
                hidden: vec![],
                ..ok.clone()
            },
            Config {
                threads: 0,
                ..ok.clone()
            },
            Config {
                body_rho: -1.0,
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
