//! The gliding-and-perching task of paper section 3: ground, costs, shaped
//! and terminal rewards, termination, observation and start states.

use crate::integrator::{advance, IntervalEnd, DEFAULT_SUBSTEPS, MAX_SUBSTEPS};
use crate::model::{Param, ParamError, ParamProblem};
use crate::{Params, Real, State};
use core::fmt;

/// What the controller minimises: the one objective type of the workspace
/// (the policy file stores it as a postcard varint, `Time` = 0,
/// `Energy` = 1; configs and JSON spell it `time` / `energy`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Objective {
    /// Landing time: c_t = Δt, terminal weight K = 50.
    Time,
    /// Control energy: c_t = τ²Δt, terminal weight K = 20.
    Energy,
}

impl Objective {
    /// The paper's terminal-reward weight K.
    pub fn default_k(self) -> f64 {
        match self {
            Objective::Time => 50.0,
            Objective::Energy => 20.0,
        }
    }
    /// Lower-case name (`time` / `energy`).
    pub fn name(self) -> &'static str {
        match self {
            Objective::Time => "time",
            Objective::Energy => "energy",
        }
    }
}

/// The target landing position x_G (paper section 3).
pub const X_GOAL: f64 = 100.0;

/// The target perching angle θ_G in degrees (45°, π/4).
pub const THETA_GOAL_DEG: f64 = 45.0;

/// The landing tolerance of the paper's figures in x: |x_T − x_G| ≤ 0.1.
pub const X_TOLERANCE: f64 = 0.1;

/// The landing tolerance of the paper's figures in θ: |θ_T − θ_G| ≤ 1°.
pub const THETA_TOLERANCE_DEG: f64 = 1.0;

/// Whether a landing at (x_T, θ_T in degrees) lies within `dx` of x_G and
/// `dtheta_deg` of θ_G.
pub fn lands_within(x_t: f64, theta_t_deg: f64, dx: f64, dtheta_deg: f64) -> bool {
    (x_t - X_GOAL).abs() <= dx && (theta_t_deg - THETA_GOAL_DEG).abs() <= dtheta_deg
}

/// Height of the ground: y_G(x) = −50 − 0.4·max(0, min(x − 50, 100 − x)),
/// a V-shaped recess between x = 50 and 100, deepest (−60) at x = 75.
#[inline]
pub fn ground<R: Real>(x: R) -> R {
    let depth = (x - R::from_f64(50.0))
        .min(R::from_f64(100.0) - x)
        .max(R::ZERO);
    R::from_f64(-50.0) - R::from_f64(0.4) * depth
}

/// Signed height of the centre of mass above the ground.
#[inline]
pub fn height_above_ground<R: Real>(s: &State<R>) -> R {
    s.y - ground(s.x)
}

/// θ wrapped into [0, 2π).
#[inline]
pub fn wrap_angle<R: Real>(theta: R) -> R {
    let two_pi = R::from_f64(2.0) * R::PI;
    let w = theta - two_pi * (theta / two_pi).floor();
    if w >= two_pi || w < R::ZERO {
        R::ZERO
    } else {
        w
    }
}

/// Number of observation features.
pub const N_FEATURES: usize = 7;

/// The agent's observation of a state: (u, v, w, x, y, cos θ, sin θ).
/// This is the one definition of the features, used by training and by the
/// flight controller alike.
#[inline]
pub fn features<R: Real>(s: &State<R>) -> [R; N_FEATURES] {
    [s.u, s.v, s.w, s.x, s.y, s.theta.cos(), s.theta.sin()]
}

/// The evaluation start: at rest at the origin with θ = 0.
pub fn origin_start<R: Real>() -> State<R> {
    State::default()
}

/// The reference code's randomised training start, from four numbers
/// `uniform` in [0, 1): x0 ~ U(−10, 10), y0 = 0, θ0 ~ U(−π, π),
/// u, v ~ U(−0.1, 0.1), w = 0.
pub fn training_start<R: Real>(uniform: [R; 4]) -> State<R> {
    let two = R::from_f64(2.0);
    State {
        x: R::from_f64(-10.0) + R::from_f64(20.0) * uniform[0],
        y: R::ZERO,
        theta: -R::PI + two * R::PI * uniform[1],
        u: R::from_f64(-0.1) + R::from_f64(0.2) * uniform[2],
        v: R::from_f64(-0.1) + R::from_f64(0.2) * uniform[3],
        w: R::ZERO,
    }
}

/// Settings of the task. `TaskConfig::new` gives the paper's values.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TaskConfig<R> {
    /// Time or energy.
    pub objective: Objective,
    /// Terminal-reward weight K (50 time, 20 energy).
    pub k: R,
    /// Target landing position x_G = 100.
    pub x_goal: R,
    /// Target perching angle θ_G = π/4.
    pub theta_goal: R,
    /// Control interval Δt = 0.5.
    pub dt: R,
    /// RK4 substeps per control interval.
    pub substeps: u32,
    /// The episode ends (out of bounds) if x < `x_min` = −50 ...
    pub x_min: R,
    /// ... or x > `x_max` = 200.
    pub x_max: R,
    /// The episode ends (time limit) once t > `t_max` = 5000.
    pub t_max: R,
    /// The angle bonus is paid only for `perch_lo` < x_T < `perch_hi` (95, 105).
    pub perch_lo: R,
    /// Upper end of the perch window.
    pub perch_hi: R,
}

impl<R: Real> TaskConfig<R> {
    /// The paper's task for `objective`, with [`DEFAULT_SUBSTEPS`].
    pub fn new(objective: Objective) -> Self {
        Self {
            objective,
            k: R::from_f64(objective.default_k()),
            x_goal: R::from_f64(X_GOAL),
            theta_goal: R::PI / R::from_f64(4.0),
            dt: R::from_f64(0.5),
            substeps: DEFAULT_SUBSTEPS,
            x_min: R::from_f64(-50.0),
            x_max: R::from_f64(200.0),
            t_max: R::from_f64(5000.0),
            perch_lo: R::from_f64(95.0),
            perch_hi: R::from_f64(105.0),
        }
    }

    /// The same task with another number of substeps.
    pub fn with_substeps(mut self, substeps: u32) -> Self {
        self.substeps = substeps;
        self
    }

    /// Checks substeps and Δt.
    ///
    /// # Errors
    /// [`ParamError`] for substeps outside 1..=100000 or a Δt that is not
    /// finite and positive.
    pub fn validate(&self) -> Result<(), ParamError> {
        if self.substeps == 0 || self.substeps > MAX_SUBSTEPS {
            return Err(ParamError {
                param: Param::Substeps,
                problem: ParamProblem::OutOfRange,
                value: self.substeps as f64,
            });
        }
        if !self.dt.is_finite() || self.dt <= R::ZERO {
            return Err(ParamError {
                param: Param::Dt,
                problem: if self.dt.is_finite() {
                    ParamProblem::NotPositive
                } else {
                    ParamProblem::NotFinite
                },
                value: self.dt.to_f64(),
            });
        }
        Ok(())
    }

    /// Running cost of holding `tau` for `elapsed`: Δt (time) or τ²Δt (energy).
    #[inline]
    pub fn cost(&self, tau: R, elapsed: R) -> R {
        match self.objective {
            Objective::Time => elapsed,
            Objective::Energy => tau * tau * elapsed,
        }
    }

    /// Terminal bonus K·(exp(−(x_G − x_T)²) + exp(−10(θ_G − θ_T)²)), the angle
    /// term only inside the perch window; θ_T is wrapped into [0, 2π) first.
    pub fn landing_bonus(&self, s: &State<R>) -> R {
        let dx = self.x_goal - s.x;
        let mut b = (-(dx * dx)).exp();
        if s.x > self.perch_lo && s.x < self.perch_hi {
            let dth = self.theta_goal - wrap_angle(s.theta);
            b += (-(R::from_f64(10.0) * dth * dth)).exp();
        }
        self.k * b
    }
}

/// Why an episode ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Outcome {
    /// Touched the ground (the terminal bonus was paid).
    Landed,
    /// Left −50 ≤ x ≤ 200.
    OutOfBounds,
    /// t passed the time limit (a truncation, not a terminal state).
    TimeLimit,
    /// A NaN or infinite action or state.
    NonFinite,
}

impl Outcome {
    /// Lower-case name used in CSV and JSON files.
    pub fn name(self) -> &'static str {
        match self {
            Outcome::Landed => "landed",
            Outcome::OutOfBounds => "out_of_bounds",
            Outcome::TimeLimit => "time_limit",
            Outcome::NonFinite => "non_finite",
        }
    }
}

impl fmt::Display for Outcome {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Misuse of an [`Episode`].
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub enum EpisodeError {
    /// A parameter of the task is invalid.
    Param(ParamError),
    /// The start state has a NaN or infinite component.
    NonFiniteStart,
    /// The start state is on or below the ground.
    StartBelowGround,
    /// `step` was called after the episode ended.
    Finished(Outcome),
}

impl fmt::Display for EpisodeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            EpisodeError::Param(e) => write!(f, "{e}"),
            EpisodeError::NonFiniteStart => f.write_str("start state is not finite"),
            EpisodeError::StartBelowGround => f.write_str("start state is on or below the ground"),
            EpisodeError::Finished(o) => write!(f, "episode already ended ({o})"),
        }
    }
}

impl From<ParamError> for EpisodeError {
    fn from(e: ParamError) -> Self {
        EpisodeError::Param(e)
    }
}

/// What one control interval produced.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Step<R> {
    /// The torque that was held (τ = tanh a for [`Episode::step`]).
    pub tau: R,
    /// Reward r_t (shaped reward, plus the terminal reward on landing).
    pub reward: R,
    /// Running cost c_t of this interval (for the part actually flown).
    pub cost: R,
    /// Time flown in this interval (Δt, or less if the episode ended inside it).
    pub elapsed: R,
    /// Set when the episode ended in this interval.
    pub outcome: Option<Outcome>,
}

/// One flight: the state, the clock, the running costs, and the rules that
/// end it.
#[derive(Clone, Copy, Debug)]
pub struct Episode<R: Real> {
    params: Params<R>,
    task: TaskConfig<R>,
    state: State<R>,
    steps: u32,
    t: R,
    energy: R,
    outcome: Option<Outcome>,
}

impl<R: Real> Episode<R> {
    /// An episode starting at `start`.
    ///
    /// # Errors
    /// An invalid task config, or a start state that is not finite or not
    /// above the ground.
    pub fn new(
        params: Params<R>,
        task: TaskConfig<R>,
        start: State<R>,
    ) -> Result<Self, EpisodeError> {
        task.validate()?;
        let mut e = Self {
            params,
            task,
            state: start,
            steps: 0,
            t: R::ZERO,
            energy: R::ZERO,
            outcome: None,
        };
        e.reset(start)?;
        Ok(e)
    }

    /// Restarts at `start` (the clock and costs are zeroed).
    ///
    /// # Errors
    /// A start state that is not finite or not above the ground; the episode
    /// is left unchanged then.
    pub fn reset(&mut self, start: State<R>) -> Result<(), EpisodeError> {
        if !start.is_finite() {
            return Err(EpisodeError::NonFiniteStart);
        }
        if height_above_ground(&start) <= R::ZERO {
            return Err(EpisodeError::StartBelowGround);
        }
        self.state = start;
        self.steps = 0;
        self.t = R::ZERO;
        self.energy = R::ZERO;
        self.outcome = None;
        Ok(())
    }

    /// Applies the action `a` (torque τ = tanh a) for one control interval.
    ///
    /// # Errors
    /// [`EpisodeError::Finished`] if the episode has already ended.
    pub fn step(&mut self, action: R) -> Result<Step<R>, EpisodeError> {
        self.step_torque(action.tanh())
    }

    /// Holds the torque `tau` for one control interval (any finite value;
    /// a policy's torques lie in (−1, 1)).
    ///
    /// A non-finite `tau` ends the episode with [`Outcome::NonFinite`] and
    /// reward 0 without moving the state.
    ///
    /// # Errors
    /// [`EpisodeError::Finished`] if the episode has already ended.
    pub fn step_torque(&mut self, tau: R) -> Result<Step<R>, EpisodeError> {
        if let Some(o) = self.outcome {
            return Err(EpisodeError::Finished(o));
        }
        if !tau.is_finite() {
            self.outcome = Some(Outcome::NonFinite);
            return Ok(Step {
                tau,
                reward: R::ZERO,
                cost: R::ZERO,
                elapsed: R::ZERO,
                outcome: self.outcome,
            });
        }
        let task = &self.task;
        let prev = self.state;
        let iv = advance(
            &self.params,
            &prev,
            tau,
            task.dt,
            task.substeps,
            height_above_ground,
        );
        let cost = task.cost(tau, iv.elapsed);
        self.state = iv.state;
        self.steps += 1;
        self.t = R::from_f64((self.steps - 1) as f64) * task.dt + iv.elapsed;
        self.energy += tau * tau * iv.elapsed;
        let progress = (task.x_goal - prev.x).abs() - (task.x_goal - iv.state.x).abs();
        let mut reward = progress - cost;
        let outcome = match iv.end {
            IntervalEnd::NonFinite => Some(Outcome::NonFinite),
            IntervalEnd::Contact => {
                reward += task.landing_bonus(&iv.state);
                Some(Outcome::Landed)
            }
            IntervalEnd::Completed => {
                if iv.state.x < task.x_min || iv.state.x > task.x_max {
                    Some(Outcome::OutOfBounds)
                } else if self.t > task.t_max {
                    Some(Outcome::TimeLimit)
                } else {
                    None
                }
            }
        };
        if outcome == Some(Outcome::NonFinite) {
            reward = R::ZERO;
        }
        self.outcome = outcome;
        Ok(Step {
            tau,
            reward,
            cost,
            elapsed: iv.elapsed,
            outcome,
        })
    }

    /// The observation of the current state ([`features`]).
    pub fn observe(&self) -> [R; N_FEATURES] {
        features(&self.state)
    }
    /// The current state.
    pub fn state(&self) -> &State<R> {
        &self.state
    }
    /// Time flown so far (the landing time T once landed).
    pub fn time(&self) -> R {
        self.t
    }
    /// Control energy so far, E = Σ τ²·(time held).
    pub fn energy(&self) -> R {
        self.energy
    }
    /// Control intervals started so far.
    pub fn steps(&self) -> u32 {
        self.steps
    }
    /// Why the episode ended, if it has.
    pub fn outcome(&self) -> Option<Outcome> {
        self.outcome
    }
    /// The glider's parameters.
    pub fn params(&self) -> &Params<R> {
        &self.params
    }
    /// The task's settings.
    pub fn task(&self) -> &TaskConfig<R> {
        &self.task
    }
}

impl core::error::Error for EpisodeError {}
