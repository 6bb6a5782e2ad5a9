//! The environment without Python: the task's settings, one environment
//! slot (an [`Episode`] with its generator), and what a step reports.
//!
//! Everything here is glider-core's and the trainer's code: the body
//! ([`Params`], or the episode's Ψ-randomised body of `glider train
//! --randomize-model`, [`trainer::common::randomize::episode_body`]), the task
//! ([`TaskConfig`], [`Episode::step_torque`]: the paper's rewards), the start
//! ([`training_start`] from four uniforms of a ChaCha8 generator, as the
//! trainer draws them), the observation ([`policy_runtime::observation`]) and
//! the squash τ = tanhf(a) ([`policy_runtime::squash`]).

use glider_core::{
    origin_start, training_start, wrap_angle, Episode, EpisodeError, Objective, Outcome, Params,
    State, TaskConfig, N_FEATURES,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use trainer::algos::racer;

/// Why a setting, a start or an action was refused (the message is the
/// Rust error's).
#[derive(Debug, Clone, PartialEq)]
pub enum CoreError {
    /// A task or body setting (objective, β, ρ*, substeps, Δt, σ, t_max).
    Setting(String),
    /// A start state glider-core refuses, or a malformed start option.
    Start(String),
    /// A NaN or infinite action or torque, or a wrongly shaped action array.
    Action(String),
    /// `step` before `reset`, or after the episode ended.
    State(String),
}

impl std::fmt::Display for CoreError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            CoreError::Setting(m) | CoreError::Start(m) | CoreError::Action(m) => f.write_str(m),
            CoreError::State(m) => f.write_str(m),
        }
    }
}

impl std::error::Error for CoreError {}

/// Parses `time` / `energy`.
///
/// # Errors
/// [`CoreError::Setting`] for any other name.
pub fn parse_objective(name: &str) -> Result<Objective, CoreError> {
    match name {
        "time" => Ok(Objective::Time),
        "energy" => Ok(Objective::Energy),
        _ => Err(CoreError::Setting(format!(
            "unknown objective {name:?}: expected \"time\" or \"energy\""
        ))),
    }
}

/// Where an episode starts.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Start {
    /// The training distribution ([`training_start`]).
    Train,
    /// At rest at the origin ([`origin_start`], the paper's evaluation).
    Origin,
    /// This state (x, y, θ, u, v, w).
    State([f64; 6]),
}

/// The settings every slot shares.
#[derive(Clone, Debug)]
pub struct Settings {
    /// The trainer's config that carries β, ρ*, substeps, σ (its seed is
    /// set per slot): the Ψ randomisation is the trainer's own.
    cfg: racer::Config,
    task: TaskConfig<f64>,
    nominal: Params<f64>,
    /// The start of an episode that `reset` gives no start for (and of
    /// every auto-reset).
    pub default_start: Start,
}

impl Settings {
    /// Checks and builds the settings.
    ///
    /// # Errors
    /// [`CoreError::Setting`] for an invalid β, ρ*, substeps, Δt, σ or t_max.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        objective: &str,
        beta: f64,
        rho: f64,
        substeps: u32,
        dt: f64,
        randomize_model: f64,
        t_max: Option<f64>,
        default_start: Start,
    ) -> Result<Self, CoreError> {
        let objective = parse_objective(objective)?;
        let nominal =
            Params::<f64>::new(beta, rho).map_err(|e| CoreError::Setting(e.to_string()))?;
        let mut task = TaskConfig::<f64>::new(objective).with_substeps(substeps);
        task.dt = dt;
        task.validate()
            .map_err(|e| CoreError::Setting(e.to_string()))?;
        if let Some(t) = t_max {
            if !(t.is_finite() && t > 0.0) {
                return Err(CoreError::Setting(format!(
                    "invalid t_max = {t}: must be finite and positive"
                )));
            }
            task.t_max = t;
        }
        if !(randomize_model.is_finite() && randomize_model >= 0.0) {
            return Err(CoreError::Setting(format!(
                "invalid randomize_model = {randomize_model}: must be finite and >= 0"
            )));
        }
        let cfg = racer::Config {
            shared: trainer::common::Shared {
                objective,
                body_beta: beta,
                body_rho: rho,
                substeps,
                randomize_model,
                ..trainer::common::Shared::default()
            },
            ..racer::Config::default()
        };
        if let Start::State(s) = default_start {
            check_start(&task, s)?;
        }
        Ok(Self {
            cfg,
            task,
            nominal,
            default_start,
        })
    }

    /// The task flown (paper values unless t_max, Δt or substeps were set).
    pub fn task(&self) -> &TaskConfig<f64> {
        &self.task
    }

    /// The body of episode `episode` of a slot seeded with `seed`: the
    /// nominal body, or with σ > 0 the body `glider train --randomize-model σ
    /// --seed SEED` flies in its episode `episode` (0-based).
    fn body(&self, seed: u64, episode: u64) -> Result<Params<f64>, CoreError> {
        if self.cfg.shared.randomize_model == 0.0 {
            return Ok(self.nominal);
        }
        let mut cfg = self.cfg.clone();
        cfg.shared.seed = seed;
        trainer::common::randomize::episode_body(&cfg, episode)
            .map_err(|e| CoreError::Setting(e.to_string()))
    }
}

/// Checks that the episode can start at `s`, with glider-core's message.
fn check_start(task: &TaskConfig<f64>, s: [f64; 6]) -> Result<(), CoreError> {
    let p = Params::<f64>::new(0.1, 200.0).map_err(|e| CoreError::Setting(e.to_string()))?;
    Episode::new(p, *task, state_of(s))
        .map(|_| ())
        .map_err(|e| CoreError::Start(e.to_string()))
}

fn state_of(s: [f64; 6]) -> State<f64> {
    State {
        x: s[0],
        y: s[1],
        theta: s[2],
        u: s[3],
        v: s[4],
        w: s[5],
    }
}

/// The end of an episode: what `info` carries.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct End {
    /// Why it ended.
    pub outcome: Outcome,
    /// Final x (x_T on landing).
    pub x_t: f64,
    /// Final θ in degrees, wrapped into [0, 360) (θ_T).
    pub theta_t_deg: f64,
    /// Time flown T.
    pub t: f64,
    /// Energy E = Σ τ²·(time held).
    pub e: f64,
}

/// What one step of one slot gave.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepOut {
    /// The observation after the step (the controller's 7 features).
    pub obs: [f32; N_FEATURES],
    /// The paper's reward r_t.
    pub reward: f64,
    /// Landed or out of bounds: a terminal state.
    pub terminated: bool,
    /// The time limit (or a non-finite state): a truncation.
    pub truncated: bool,
    /// Set when the episode ended in this step.
    pub end: Option<End>,
}

/// Whether an outcome is a terminal state (the trainer's rule,
/// [`trainer::common::env::is_terminal`]) rather than a truncation.
pub fn is_terminal(o: Outcome) -> bool {
    trainer::common::env::is_terminal(o)
}

/// One environment: its episode, its generator and its episode count.
#[derive(Clone, Debug)]
pub struct Slot {
    ep: Option<Episode<f64>>,
    rng: ChaCha8Rng,
    seed: u64,
    episodes: u64,
}

impl Slot {
    /// A slot seeded with `seed` (not yet reset).
    pub fn new(seed: u64) -> Self {
        Self {
            ep: None,
            rng: ChaCha8Rng::seed_from_u64(seed),
            seed,
            episodes: 0,
        }
    }

    /// Reseeds the generator (stream 0 of `seed`, as the trainer's run
    /// generator) and the episode count of the Ψ randomisation.
    pub fn seed(&mut self, seed: u64) {
        self.rng = ChaCha8Rng::seed_from_u64(seed);
        self.seed = seed;
        self.episodes = 0;
    }

    /// Starts a new episode at `start`; on error the slot is unchanged.
    ///
    /// # Errors
    /// [`CoreError::Start`] for a state glider-core refuses,
    /// [`CoreError::Setting`] for a randomised body it refuses.
    pub fn reset(
        &mut self,
        settings: &Settings,
        start: Start,
    ) -> Result<[f32; N_FEATURES], CoreError> {
        let body = settings.body(self.seed, self.episodes)?;
        let mut rng = self.rng.clone();
        let state = match start {
            Start::Train => {
                let u: [f64; 4] = std::array::from_fn(|_| rng.gen());
                training_start(u)
            }
            Start::Origin => origin_start(),
            Start::State(s) => state_of(s),
        };
        let ep = Episode::new(body, settings.task, state)
            .map_err(|e| CoreError::Start(e.to_string()))?;
        self.rng = rng;
        self.episodes += 1;
        let obs = policy_runtime::observation(ep.state());
        self.ep = Some(ep);
        Ok(obs)
    }

    /// Holds the torque `tau` for one control interval.
    ///
    /// # Errors
    /// [`CoreError::Action`] for a non-finite torque, [`CoreError::State`]
    /// before the first reset or after the end; the slot is unchanged then.
    pub fn step_torque(&mut self, tau: f64) -> Result<StepOut, CoreError> {
        if !tau.is_finite() {
            return Err(CoreError::Action(format!("torque {tau} is not finite")));
        }
        let ep = self
            .ep
            .as_mut()
            .ok_or_else(|| CoreError::State("step before reset: call reset() first".into()))?;
        let s = ep.step_torque(tau).map_err(|e| match e {
            EpisodeError::Finished(_) => CoreError::State(format!("{e}: call reset()")),
            other => CoreError::State(other.to_string()),
        })?;
        let obs = policy_runtime::observation(ep.state());
        let end = s.outcome.map(|outcome| {
            let st = ep.state();
            End {
                outcome,
                x_t: st.x,
                theta_t_deg: wrap_angle(st.theta).to_degrees(),
                t: ep.time(),
                e: ep.energy(),
            }
        });
        Ok(StepOut {
            obs,
            reward: s.reward,
            terminated: s.outcome.is_some_and(is_terminal),
            truncated: s.outcome.is_some_and(|o| !is_terminal(o)),
            end,
        })
    }

    /// Applies the action `a`: τ = tanhf(a as f32), held as f64 — the
    /// trainer's and the controller's squash, bit for bit.
    ///
    /// # Errors
    /// As [`Slot::step_torque`]; a NaN or infinite `a` is refused.
    pub fn step(&mut self, action: f64) -> Result<StepOut, CoreError> {
        check_action(action)?;
        self.step_torque(torque_of(action))
    }

    /// The episode, if reset.
    pub fn episode(&self) -> Option<&Episode<f64>> {
        self.ep.as_ref()
    }
}

/// Refuses a NaN or infinite action.
///
/// # Errors
/// [`CoreError::Action`].
pub fn check_action(a: f64) -> Result<(), CoreError> {
    if a.is_finite() {
        Ok(())
    } else {
        Err(CoreError::Action(format!("action {a} is not finite")))
    }
}

/// τ = tanhf(a as f32) as f64.
pub fn torque_of(action: f64) -> f64 {
    policy_runtime::squash(action as f32) as f64
}
