//! Behaviour cloning from optimal-control demonstrations (`glider imitate`).
//!
//! A demonstration is a `glider oc` solution directory (`summary.json` and
//! `torques.txt`): the optimal torque schedule from one start. [`load_demo`]
//! replays it through a [`TrainingFlight`] of the run's config — the
//! observations a training episode would see, bit for bit — and pairs each
//! observation with the action a = atanh(τ) whose squash is the optimal
//! torque. By Bellman's principle every state on an optimal flight is the
//! start of an optimal flight, so each step is a demonstration in itself.
//! [`fit`] regresses a policy network (the config's hidden layers, one
//! output) onto those pairs by least squares with Adam; the result is a
//! policy file like any other, to fly, to evaluate, or to fine-tune with
//! `glider train --init-policy` on the paper's reward.
//!
//! Cloning an open-loop schedule gives a closed-loop policy only near the
//! demonstrated flights; away from them (the compounding error of behaviour
//! cloning) the reinforcement learning that follows has to correct it.

use crate::common::config::Shared;
use crate::common::env::TrainingFlight;
use crate::common::net::{Adam, AdamSettings, Mlp, Tape};
use crate::common::standardize::Standardizer;
use crate::common::{AlgoConfig, TrainError};
use crate::flight::simulate::Schedule;
use crate::fsio::{read_text, InputError};
use glider_core::{Objective, Outcome, Params, State, N_FEATURES};
use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use std::path::{Path, PathBuf};

/// Largest `summary.json` or `torques.txt` read (bytes).
const MAX_DEMO_BYTES: u64 = 16 << 20;

/// The largest |τ| cloned: a = atanh(τ) is infinite at the bound, so a
/// bang-bang torque of ±1 is cloned as ±0.999 (a = ±3.80).
pub const MAX_CLONED_TORQUE: f64 = 0.999;

/// The settings of a behaviour-cloning fit, one field each.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ImitateConfig {
    /// Passes over all demonstration steps (400).
    pub epochs: usize,
    /// Steps per gradient step (64).
    pub batch_size: usize,
    /// Adam step size (1e-3), decayed as lr/(1 + epoch/epochs·9) to a tenth.
    pub learning_rate: f32,
    /// L2 coefficient added to the gradient (1e-6, Racer's).
    pub l2: f32,
    /// Multiplier of the output layer's initial weights (0.1, Racer's).
    pub output_init_scale: f32,
    /// Seed of the initial weights and of the batches' order.
    pub seed: u64,
}

impl Default for ImitateConfig {
    fn default() -> Self {
        Self {
            epochs: 400,
            batch_size: 64,
            learning_rate: 1e-3,
            l2: 1e-6,
            output_init_scale: 0.1,
            seed: 1,
        }
    }
}

/// Why a demonstration or a fit was refused.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ImitateError {
    /// A file could not be read.
    #[error("{path}: {source}")]
    Read {
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: InputError,
    },
    /// A file is not what `glider oc` writes.
    #[error("{path}: {message}")]
    Format {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// The demonstration is of another problem than the config's.
    #[error("{path}: the demonstration {message}")]
    Mismatch {
        /// The demonstration's directory.
        path: PathBuf,
        /// What differs.
        message: String,
    },
    /// `torques.txt` is unreadable, holds a line that is not a number, or
    /// holds no torque.
    #[error(transparent)]
    Torques(crate::flight::simulate::SimulateError),
    /// The replay was refused by the simulation.
    #[error("{path}: replay: {source}")]
    Replay {
        /// The demonstration's directory.
        path: PathBuf,
        /// Why.
        #[source]
        source: TrainError,
    },
    /// Nothing to fit.
    #[error("no demonstration steps to fit")]
    Empty,
    /// A setting is out of range.
    #[error("{0}")]
    InvalidConfig(String),
}

/// How the replay of a demonstration through the training simulation ended,
/// beside what `glider oc` reported for it.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ReplayCheck {
    /// The demonstration's directory.
    pub dir: String,
    /// Its start x0 and θ0 (radians).
    pub x0: f64,
    /// Start angle θ0 (radians).
    pub theta0: f64,
    /// Whether it starts in flight (y0, u0, v0 or w0 not zero: a state of
    /// another flight, labelled by its optimum).
    pub in_flight: bool,
    /// `glider oc`'s landing time and energy.
    pub oc_t: f64,
    /// `glider oc`'s energy.
    pub oc_e: f64,
    /// Whole turns of the optimum.
    pub turns: i64,
    /// The replay's outcome (`landed`, …).
    pub outcome: &'static str,
    /// The replay's landing x_T, θ_T (degrees, wrapped), T and E.
    pub x_t: f64,
    /// θ_T in degrees, wrapped to (−180, 180].
    pub theta_t_deg: f64,
    /// Landing time of the replay.
    pub t: f64,
    /// Energy of the replay.
    pub e: f64,
    /// Steps cloned.
    pub steps: usize,
}

/// One demonstration: observation–action pairs along an optimal flight.
#[derive(Clone, Debug)]
pub struct Demo {
    /// The controller's observations, one per control interval.
    pub obs: Vec<[f32; N_FEATURES]>,
    /// The actions a = atanh(τ) (τ clipped to ±[`MAX_CLONED_TORQUE`]).
    pub action: Vec<f32>,
    /// How its replay ended.
    pub replay: ReplayCheck,
}

/// The fields of a `glider oc` summary that a demonstration needs.
#[derive(Debug, serde::Deserialize)]
struct OcSummary {
    objective: String,
    beta: f64,
    rho: f64,
    #[serde(default)]
    x0: f64,
    #[serde(default)]
    theta0: f64,
    #[serde(default)]
    y0: f64,
    #[serde(default)]
    u0: f64,
    #[serde(default)]
    v0: f64,
    #[serde(default)]
    w0: f64,
    #[serde(rename = "T")]
    t: f64,
    #[serde(rename = "E")]
    e: f64,
    turns: i64,
    status: String,
    interval: f64,
    substeps: u32,
}

/// Reads the `glider oc` solution in `dir` and replays it through a training
/// flight of `cfg` (the nominal body, no sensors).
///
/// # Errors
/// [`ImitateError`]: unreadable or malformed files, a solution that did not
/// converge, another objective, body, control interval or substep count
/// than the config's, a config with sensors, or a refused replay.
pub fn load_demo<C: AlgoConfig>(cfg: &C, dir: &Path) -> Result<Demo, ImitateError> {
    let shared: &Shared = cfg.shared();
    let spath = dir.join("summary.json");
    let read = |p: &Path| {
        read_text(p, MAX_DEMO_BYTES).map_err(|source| ImitateError::Read {
            path: p.to_path_buf(),
            source,
        })
    };
    let s: OcSummary = serde_json::from_str(&read(&spath)?).map_err(|e| ImitateError::Format {
        path: spath.clone(),
        message: format!("not a glider oc summary: {e}"),
    })?;
    let mismatch = |message: String| ImitateError::Mismatch {
        path: dir.to_path_buf(),
        message,
    };
    if shared.sensors.is_some() {
        return Err(ImitateError::InvalidConfig(
            "imitate clones flights from the true state: the config's `sensors` is not supported"
                .into(),
        ));
    }
    if !matches!(
        s.status.as_str(),
        "Solve_Succeeded" | "Solved_To_Acceptable_Level"
    ) {
        return Err(mismatch(format!("did not converge (IPOPT: {})", s.status)));
    }
    let objective = match shared.objective {
        Objective::Time => "time",
        Objective::Energy => "energy",
    };
    if s.objective != objective {
        return Err(mismatch(format!(
            "is of the {} task, the config's is {objective}",
            s.objective
        )));
    }
    if s.beta != shared.body_beta || s.rho != shared.body_rho {
        return Err(mismatch(format!(
            "is of the body beta {} rho* {}, the config's is beta {} rho* {}",
            s.beta, s.rho, shared.body_beta, shared.body_rho
        )));
    }
    let task = shared.task();
    if s.interval != task.dt || s.substeps != shared.substeps {
        return Err(mismatch(format!(
            "was solved with interval {} and {} substeps, the config flies {} and {}",
            s.interval, s.substeps, task.dt, shared.substeps
        )));
    }
    let tpath = dir.join("torques.txt");
    let torques = Schedule::from_file(&tpath)
        .map_err(ImitateError::Torques)?
        .0;
    if let Some(k) = torques.iter().position(|t| t.abs() > 1.0 + 1e-9) {
        return Err(ImitateError::Format {
            path: tpath,
            message: format!("torque {} ({}) is outside [-1, 1]", k + 1, torques[k]),
        });
    }
    let params = Params::new(shared.body_beta, shared.body_rho)
        .map_err(|e| mismatch(format!("body: {e:?}")))?;
    let start = State {
        x: s.x0,
        y: s.y0,
        theta: s.theta0,
        u: s.u0,
        v: s.v0,
        w: s.w0,
    };
    let replay_err = |source| ImitateError::Replay {
        path: dir.to_path_buf(),
        source,
    };
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let mut flight =
        TrainingFlight::from_state(cfg, params, start, &mut rng).map_err(replay_err)?;
    let (mut obs, mut action) = (Vec::new(), Vec::new());
    let mut outcome = Outcome::TimeLimit;
    for &tau in &torques {
        let a = tau.clamp(-MAX_CLONED_TORQUE, MAX_CLONED_TORQUE).atanh() as f32;
        obs.push(flight.observation());
        action.push(a);
        if let Some(o) = flight.step(a).map_err(replay_err)?.outcome {
            outcome = o;
            break;
        }
    }
    let end = flight.summary(1, 0, 0, outcome);
    let replay = ReplayCheck {
        dir: dir.display().to_string(),
        x0: s.x0,
        theta0: s.theta0,
        in_flight: s.y0 != 0.0 || s.u0 != 0.0 || s.v0 != 0.0 || s.w0 != 0.0,
        oc_t: s.t,
        oc_e: s.e,
        turns: s.turns,
        outcome: outcome.name(),
        x_t: end.x_t,
        theta_t_deg: end.theta_t.to_degrees(),
        t: end.t,
        e: end.e,
        steps: obs.len(),
    };
    Ok(Demo {
        obs,
        action,
        replay,
    })
}

/// A fitted policy network: the input standardisation of the demonstrations'
/// observations and the network `[N_FEATURES, hidden…, 1]`.
#[derive(Clone, Debug)]
pub struct Fitted {
    /// Standardisation of the observations.
    pub norm: Standardizer,
    /// The network; its one output is the policy mean a.
    pub net: Mlp,
    /// Mean squared error of a over all steps after each epoch.
    pub loss: Vec<f64>,
    /// Gradient steps taken.
    pub grad_steps: u64,
}

/// Fits a policy network with `hidden` layers to the demonstrations' steps:
/// minibatch least squares on a with Adam, `progress(epoch, loss)` after
/// every epoch. Deterministic for a seed (one thread).
///
/// # Errors
/// [`ImitateError::Empty`] without steps, [`ImitateError::InvalidConfig`]
/// for zero epochs or batch size or a non-positive step size.
pub fn fit(
    demos: &[Demo],
    hidden: &[usize],
    cfg: &ImitateConfig,
    mut progress: impl FnMut(usize, f64),
) -> Result<Fitted, ImitateError> {
    if cfg.epochs == 0
        || cfg.batch_size == 0
        || !cfg.learning_rate.is_finite()
        || cfg.learning_rate <= 0.0
    {
        return Err(ImitateError::InvalidConfig(
            "imitate: epochs and batch size must be at least 1, the step size above 0".into(),
        ));
    }
    let obs: Vec<&[f32; N_FEATURES]> = demos.iter().flat_map(|d| d.obs.iter()).collect();
    let act: Vec<f32> = demos
        .iter()
        .flat_map(|d| d.action.iter().copied())
        .collect();
    if obs.is_empty() {
        return Err(ImitateError::Empty);
    }
    let norm = Standardizer::from_observations(obs.iter().copied());
    let x: Vec<[f32; N_FEATURES]> = obs.iter().map(|o| norm.apply(o)).collect();
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
    let mut sizes = vec![N_FEATURES];
    sizes.extend_from_slice(hidden);
    sizes.push(1);
    let mut net = Mlp::new(&sizes, cfg.output_init_scale, &mut rng);
    let mut adam = Adam::new(net.params.len());
    let mut grad = vec![0.0f32; net.params.len()];
    let mut tape = Tape::default();
    let mut order: Vec<usize> = (0..x.len()).collect();
    let mut batch_x = Vec::with_capacity(cfg.batch_size * N_FEATURES);
    let mut d_out = Vec::with_capacity(cfg.batch_size);
    let mut loss = Vec::with_capacity(cfg.epochs);
    let mut grad_steps = 0u64;
    for epoch in 0..cfg.epochs {
        order.shuffle(&mut rng);
        let lr = cfg.learning_rate / (1.0 + 9.0 * epoch as f32 / cfg.epochs as f32);
        let settings = AdamSettings {
            lr,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-7,
            l2: cfg.l2,
        };
        for chunk in order.chunks(cfg.batch_size) {
            batch_x.clear();
            for &i in chunk {
                batch_x.extend_from_slice(&x[i]);
            }
            net.forward(&batch_x, chunk.len(), &mut tape);
            d_out.clear();
            let n = chunk.len() as f32;
            for (k, &i) in chunk.iter().enumerate() {
                d_out.push(2.0 * (tape.output()[k] - act[i]) / n);
            }
            grad.fill(0.0);
            net.backward(&mut tape, &d_out, &mut grad);
            adam.step(&mut net.params, &grad, settings);
            grad_steps += 1;
        }
        let mut sq = 0.0f64;
        for (xs, acts) in x.chunks(1024).zip(act.chunks(1024)) {
            net.forward(xs.as_flattened(), xs.len(), &mut tape);
            for (out, &a) in tape.output().iter().zip(acts) {
                let d = (out - a) as f64;
                sq += d * d;
            }
        }
        let l = sq / x.len() as f64;
        loss.push(l);
        progress(epoch, l);
    }
    Ok(Fitted {
        norm,
        net,
        loss,
        grad_steps,
    })
}
