//! Deterministic closed-loop flights of a policy through the runtime's
//! forward pass — the same code, hence the same bits, as on the
//! microcontroller: from a policy file ([`fly`]) or from any pilot with the
//! file's metadata ([`fly_with`]; training evaluates its actor with it,
//! `crate::common::evaluate`).

use super::trajectory::{reduce_theta0, row};
use glider_core::{
    wrap_angle, Closure, Episode, Objective, Outcome, Params, Real, State, TaskConfig,
};
use policy_runtime::{AlignedBytes, DynController, Evaluation, Metadata, PolicyView, StateError};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Why an export or an evaluation failed.
#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    /// Training has not started yet (no standardisation).
    #[error("nothing to export: training has not started (no input standardisation yet)")]
    Untrained,
    /// A network that cannot be described as a policy file.
    #[error("architecture")]
    Arch(#[source] policy_runtime::ArchError),
    /// The encoder refused (e.g. a non-finite weight).
    #[error("policy encoding refused")]
    Encode(#[source] policy_runtime::EncodeError),
    /// A policy file that does not decode.
    #[error("policy file")]
    Decode(#[source] policy_runtime::DecodeError),
    /// The policy does not take the glider's 7 features.
    #[error("policy shape")]
    Shape(#[source] policy_runtime::ShapeError),
    /// Body or task parameters.
    #[error("body or task parameters")]
    Param(#[source] glider_core::ParamError),
    /// The simulation refused a start or a step.
    #[error("flight")]
    Episode(#[source] glider_core::EpisodeError),
    /// Reading the policy file (not a regular file, too large, I/O).
    #[error(transparent)]
    Input(#[from] crate::fsio::InputError),
    /// The controller refused the flight's state (non-finite or beyond
    /// `policy_runtime::STATE_LIMIT`): the flight is abandoned.
    #[error("controller refused the state at t = {t}")]
    State {
        /// Simulated time of the refused state.
        t: f64,
        /// Why.
        #[source]
        why: StateError,
    },
    /// A start the task cannot fly from.
    #[error("{0}")]
    Start(String),
}

/// Precision of the simulated body in an evaluation (the policy is f32).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Precision {
    /// f32, as the microcontroller flies it.
    F32,
    /// f64.
    F64,
}

/// Result of one deterministic flight.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Flight {
    /// How it ended (`landed`, ...).
    pub outcome: String,
    /// Final x.
    pub x_t: f64,
    /// Final θ in degrees, wrapped into [0, 360).
    pub theta_t_deg: f64,
    /// Flight time T.
    pub t: f64,
    /// Energy E = Σ τ²Δt.
    pub e: f64,
    /// Control intervals flown.
    pub steps: u32,
    /// Body precision.
    pub precision: Precision,
    /// Start x.
    pub x0: f64,
    /// Start θ (radians).
    pub theta0: f64,
    /// Rows `t,x,y,theta,u,v,w,tau` at each interval start and at the end.
    #[serde(skip, default)]
    pub rows: Vec<Vec<f64>>,
}

impl Flight {
    /// Whether it landed within `dx` of x_G = 100 and `dth_deg` of θ_G = 45°.
    pub fn within(&self, dx: f64, dth_deg: f64) -> bool {
        self.outcome == Outcome::Landed.name()
            && glider_core::lands_within(self.x_t, self.theta_t_deg, dx, dth_deg)
    }

    /// The runtime's [`Evaluation`] record of this flight.
    pub fn evaluation(&self) -> Evaluation {
        Evaluation {
            x_t: self.x_t,
            theta_t_deg: self.theta_t_deg,
            t: self.t,
            e: self.e,
        }
    }
}

fn fly_r<R: Real>(
    pilot: &mut dyn FnMut(&State<f32>) -> Result<f32, StateError>,
    md: &Metadata,
    start: &State<f64>,
    xi: [f64; 6],
    precision: Precision,
) -> Result<Flight, EvalError> {
    // Ψ scaled by ξ (× 1 is exact: ξ = 1 is the paper's closure bit for bit).
    let closure = Closure::<R>::paper().scaled(xi.map(R::from_f64));
    let params = Params::<R>::with_closure(R::from_f64(md.beta), R::from_f64(md.rho), closure)
        .map_err(EvalError::Param)?;
    let mut task = TaskConfig::<R>::new(md.objective).with_substeps(md.substeps);
    // Fly at the control interval the policy was trained with.
    task.dt = R::from_f64(md.dt);
    let (x0, theta0) = (start.x, start.theta);
    let start = State {
        x: R::from_f64(start.x),
        y: R::from_f64(start.y),
        theta: R::from_f64(start.theta),
        u: R::from_f64(start.u),
        v: R::from_f64(start.v),
        w: R::from_f64(start.w),
    };
    let mut ep = Episode::new(params, task, start).map_err(EvalError::Episode)?;
    let mut rows = Vec::new();
    let outcome = loop {
        // The controller of the policy file, the same function at both
        // precisions: observation from the state rounded to f32, τ =
        // tanhf(a) in f32; the body holds τ in its own precision.
        let tau = pilot(&ep.state().cast::<f32>()).map_err(|why| EvalError::State {
            t: ep.time().to_f64(),
            why,
        })?;
        let mut r = row(ep.time(), ep.state(), 0.0).to_vec();
        let step = ep
            .step_torque(R::from_f64(tau as f64))
            .map_err(EvalError::Episode)?;
        r[7] = step.tau.to_f64();
        rows.push(r);
        if let Some(o) = step.outcome {
            break o;
        }
    };
    let last_tau = rows.last().map_or(0.0, |r: &Vec<f64>| r[7]);
    rows.push(row(ep.time(), ep.state(), last_tau).to_vec());
    let s = ep.state();
    Ok(Flight {
        outcome: outcome.name().into(),
        x_t: s.x.to_f64(),
        theta_t_deg: wrap_angle(s.theta).to_f64().to_degrees(),
        t: ep.time().to_f64(),
        e: ep.energy().to_f64(),
        steps: ep.steps(),
        precision,
        x0,
        theta0,
        rows,
    })
}

/// Flies `pilot` (state → torque, as a controller computes it)
/// deterministically from rest at (x0, 0) with angle θ0 (reduced by
/// [`reduce_theta0`]), for the body, task, Δt and substeps of `md`.
///
/// # Errors
/// A start outside the task's bounds (−50 ≤ x0 ≤ 200) or a non-finite θ0,
/// invalid parameters, or a state the pilot refuses.
pub fn fly_with(
    pilot: &mut dyn FnMut(&State<f32>) -> Result<f32, StateError>,
    md: &Metadata,
    x0: f64,
    theta0: f64,
    precision: Precision,
) -> Result<Flight, EvalError> {
    let bounds = TaskConfig::<f64>::new(Objective::Time);
    if !(x0 >= bounds.x_min && x0 <= bounds.x_max) {
        return Err(EvalError::Start(format!(
            "x0 = {x0} is outside the task's bounds [{}, {}]",
            bounds.x_min, bounds.x_max
        )));
    }
    if !theta0.is_finite() {
        return Err(EvalError::Start(format!("theta0 = {theta0} is not finite")));
    }
    let start = State {
        x: x0,
        theta: reduce_theta0(theta0),
        ..State::default()
    };
    fly_with_from(pilot, md, &start, [1.0; 6], precision)
}

/// Flies `pilot` deterministically, as [`fly_with`] does, from any `start`
/// state, with the closure Ψ = {A, B, μ, ν, C_T, C_R} of the body
/// multiplied by `xi` (all ones: the nominal model; then a start at rest
/// gives [`fly_with`]'s flight bit for bit). The validation flights of
/// training use it ([`crate::common::validation`]).
///
/// # Errors
/// As [`fly_with`] (the start is not checked here beyond what the
/// simulation refuses), and a `xi` that makes a parameter non-positive.
pub fn fly_with_from(
    pilot: &mut dyn FnMut(&State<f32>) -> Result<f32, StateError>,
    md: &Metadata,
    start: &State<f64>,
    xi: [f64; 6],
    precision: Precision,
) -> Result<Flight, EvalError> {
    match precision {
        Precision::F32 => fly_r::<f32>(pilot, md, start, xi, precision),
        Precision::F64 => fly_r::<f64>(pilot, md, start, xi, precision),
    }
}

/// Flies the policy in `bytes` deterministically (the policy mean, through
/// `policy-runtime`'s controller) as [`fly_with`] does, for the body, task
/// and substeps recorded in the file.
///
/// # Errors
/// A file that does not decode, and the errors of [`fly_with`].
pub fn fly(bytes: &[u8], x0: f64, theta0: f64, precision: Precision) -> Result<Flight, EvalError> {
    let view = PolicyView::from_bytes(bytes).map_err(EvalError::Decode)?;
    let md = *view.metadata();
    let mut ctl = DynController::new(view).map_err(EvalError::Shape)?;
    fly_with(&mut |s| ctl.torque(s), &md, x0, theta0, precision)
}

/// Flies the policy in `bytes` deterministically, as [`fly`] does, from
/// any `start` state with Ψ scaled by `xi` ([`fly_with_from`]).
///
/// # Errors
/// A file that does not decode, and the errors of [`fly_with_from`].
pub fn fly_from(
    bytes: &[u8],
    start: &State<f64>,
    xi: [f64; 6],
    precision: Precision,
) -> Result<Flight, EvalError> {
    let view = PolicyView::from_bytes(bytes).map_err(EvalError::Decode)?;
    let md = *view.metadata();
    let mut ctl = DynController::new(view).map_err(EvalError::Shape)?;
    fly_with_from(&mut |s| ctl.torque(s), &md, start, xi, precision)
}

/// Reads a policy file (a regular file of at most
/// [`MAX_POLICY_BYTES`](crate::fsio::MAX_POLICY_BYTES)) into aligned bytes.
///
/// # Errors
/// [`EvalError::Input`].
pub fn read_policy(path: &Path) -> Result<AlignedBytes, EvalError> {
    let bytes = crate::fsio::read_regular(path, crate::fsio::MAX_POLICY_BYTES)?;
    Ok(AlignedBytes::new(&bytes))
}
