//! One flight of a study: the policy file's controller (through
//! `policy-runtime`) with the condition's disturbances between it and a
//! body whose closure Ψ is scaled.

use super::sensors::{SensorFlight, TraceRow};
use super::{flight_rng, Condition, RobustnessError};
use crate::flight::eval::{EvalError, Precision};
use glider_core::{
    wrap_angle, Closure, Episode, Objective, Outcome, Params, Real, State, TaskConfig, N_FEATURES,
};
use policy_runtime::{check_state, observation, squash, PolicyView, StateError};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// One flight's record (a row of `flights.csv`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FlightRecord {
    /// Index of the condition.
    pub condition: usize,
    /// Index of the flight within the condition.
    pub flight: u64,
    /// The factors ξ on A, B, μ, ν, C_T, C_R.
    pub xi_a: f64,
    /// ξ on B.
    pub xi_b: f64,
    /// ξ on μ.
    pub xi_mu: f64,
    /// ξ on ν.
    pub xi_nu: f64,
    /// ξ on C_T.
    pub xi_ct: f64,
    /// ξ on C_R.
    pub xi_cr: f64,
    /// Start x.
    pub x0: f64,
    /// Start y.
    pub y0: f64,
    /// Start θ (radians).
    pub theta0: f64,
    /// Start u.
    pub u0: f64,
    /// Start v.
    pub v0: f64,
    /// Start w.
    pub w0: f64,
    /// Final x.
    pub x_t: f64,
    /// Final θ in degrees, wrapped into [0, 360).
    pub theta_t_deg: f64,
    /// Flight time T.
    pub t: f64,
    /// Energy E = Σ τ² Δt.
    pub e: f64,
    /// How it ended (`landed`, `out_of_bounds`, `time_limit`, `non_finite`).
    pub outcome: String,
}

/// A flown trajectory: (x, y) at each interval start and at the end.
pub type Path2 = Vec<(f64, f64)>;

/// A policy ready to fly: its view and its per-feature scales.
pub(super) struct Pilot<'a> {
    view: PolicyView<'a>,
    objective: Objective,
}

impl<'a> Pilot<'a> {
    pub(super) fn new(bytes: &'a [u8]) -> Result<Self, EvalError> {
        let view = PolicyView::from_bytes(bytes).map_err(EvalError::Decode)?;
        if view.arch().inputs() != N_FEATURES || view.arch().outputs() < 1 {
            return Err(EvalError::Shape(policy_runtime::ShapeError::Input));
        }
        let objective = view.metadata().objective;
        Ok(Self { view, objective })
    }

    pub(super) fn fly(
        &self,
        cond: &Condition,
        start: State<f64>,
        xi: [f64; 6],
        precision: Precision,
        rng: &mut ChaCha8Rng,
        path: Option<&mut Path2>,
    ) -> Result<FlightRecord, EvalError> {
        match precision {
            Precision::F32 => self.fly_r::<f32>(cond, start, xi, rng, path, None),
            Precision::F64 => self.fly_r::<f64>(cond, start, xi, rng, path, None),
        }
    }

    /// [`Pilot::fly`] with every interval of a sensor condition traced.
    pub(super) fn fly_traced(
        &self,
        cond: &Condition,
        start: State<f64>,
        xi: [f64; 6],
        precision: Precision,
        rng: &mut ChaCha8Rng,
        trace: &mut Vec<TraceRow>,
    ) -> Result<FlightRecord, EvalError> {
        match precision {
            Precision::F32 => self.fly_r::<f32>(cond, start, xi, rng, None, Some(trace)),
            Precision::F64 => self.fly_r::<f64>(cond, start, xi, rng, None, Some(trace)),
        }
    }

    /// One flight. At σ = 0 with no disturbance it is the same sequence of
    /// operations as [`crate::flight::eval::fly`] (tested bit for bit).
    fn fly_r<R: Real>(
        &self,
        cond: &Condition,
        start: State<f64>,
        xi: [f64; 6],
        rng: &mut ChaCha8Rng,
        mut path: Option<&mut Path2>,
        mut trace: Option<&mut Vec<TraceRow>>,
    ) -> Result<FlightRecord, EvalError> {
        let md = *self.view.metadata();
        let closure = Closure::<R>::paper().scaled(xi.map(R::from_f64));
        let params = Params::<R>::with_closure(R::from_f64(md.beta), R::from_f64(md.rho), closure)
            .map_err(EvalError::Param)?;
        let mut task = TaskConfig::<R>::new(self.objective).with_substeps(md.substeps);
        task.dt = R::from_f64(md.dt);
        let s0 = State {
            x: R::from_f64(start.x),
            y: R::from_f64(start.y),
            theta: R::from_f64(start.theta),
            u: R::from_f64(start.u),
            v: R::from_f64(start.v),
            w: R::from_f64(start.w),
        };
        let mut ep = Episode::new(params, task, s0).map_err(EvalError::Episode)?;
        // The filter's model is the nominal glider (it does not know ξ).
        let mut sensors = match &cond.sensors {
            Some(sc) => {
                let est =
                    Params::<f32>::new(md.beta as f32, md.rho as f32).map_err(EvalError::Param)?;
                Some(
                    SensorFlight::new(&sc.spec, sc.feed, params, est, md.dt, start, rng)
                        .map_err(|e| EvalError::Start(format!("sensors: {e}")))?,
                )
            }
            None => None,
        };
        let arch = self.view.arch();
        let mut scratch = vec![0.0f32; arch.scratch_len()];
        let mut out = vec![0.0f32; arch.outputs()];
        let scale = self.view.scale();
        let mut pending: VecDeque<f32> = VecDeque::new();
        let levels = if cond.quantize_bits > 0 {
            ((1u64 << cond.quantize_bits) - 1) as f64
        } else {
            0.0
        };
        let outcome = loop {
            if let Some(p) = path.as_deref_mut() {
                p.push((ep.state().x.to_f64(), ep.state().y.to_f64()));
            }
            // The policy file's controller (policy-runtime): the state is
            // range-checked and rounded to f32, observed, run through the
            // network, squashed by tanhf; only the disturbances sit between.
            let s32 = match sensors.as_mut() {
                Some(sf) => {
                    let (fed, sd) = sf.observe(ep.state());
                    if let Some(t) = trace.as_deref_mut() {
                        let f = fed.cast::<f64>();
                        t.push(TraceRow {
                            t: ep.time().to_f64(),
                            truth: ep.state().cast::<f64>().to_array(),
                            fed: f.to_array(),
                            sd,
                        });
                    }
                    fed
                }
                None => ep.state().cast::<f32>(),
            };
            check_state(&s32).map_err(|why| EvalError::State {
                t: ep.time().to_f64(),
                why,
            })?;
            let mut obs = observation(&s32);
            if cond.obs_noise > 0.0 {
                for (o, &sc) in obs.iter_mut().zip(scale) {
                    let z: f64 = StandardNormal.sample(rng);
                    *o += (cond.obs_noise * z / sc as f64) as f32;
                }
            }
            // Shapes were checked when the view was made.
            self.view
                .forward(&obs, &mut scratch, &mut out)
                .map_err(EvalError::Shape)?;
            let mut a = out[0];
            if !a.is_finite() {
                return Err(EvalError::State {
                    t: ep.time().to_f64(),
                    why: StateError::NonFiniteAction,
                });
            }
            if cond.delay > 0 {
                pending.push_back(a);
                a = if pending.len() > cond.delay as usize {
                    pending.pop_front().unwrap_or(0.0)
                } else {
                    0.0
                };
            }
            let mut tau = squash(a) as f64;
            if levels > 0.0 {
                tau = ((tau + 1.0) * 0.5 * levels).round() / levels * 2.0 - 1.0;
            }
            let step = ep
                .step_torque(R::from_f64(tau))
                .map_err(EvalError::Episode)?;
            if let Some(sf) = sensors.as_mut() {
                sf.held(tau as f32);
            }
            if let Some(o) = step.outcome {
                break o;
            }
        };
        let s = ep.state();
        if let Some(p) = path {
            p.push((s.x.to_f64(), s.y.to_f64()));
        }
        Ok(FlightRecord {
            condition: 0,
            flight: 0,
            xi_a: xi[0],
            xi_b: xi[1],
            xi_mu: xi[2],
            xi_nu: xi[3],
            xi_ct: xi[4],
            xi_cr: xi[5],
            x0: start.x,
            y0: start.y,
            theta0: start.theta,
            u0: start.u,
            v0: start.v,
            w0: start.w,
            x_t: s.x.to_f64(),
            theta_t_deg: wrap_angle(s.theta).to_f64().to_degrees(),
            t: ep.time().to_f64(),
            e: ep.energy().to_f64(),
            outcome: outcome_name(outcome).into(),
        })
    }
}

fn outcome_name(o: Outcome) -> &'static str {
    o.name()
}

/// One flight of the policy in `bytes` from `start` with Ψ scaled by `xi`
/// and no other disturbance: the flight a study makes for that draw.
///
/// # Errors
/// A policy that cannot be flown.
pub fn fly_perturbed(
    bytes: &[u8],
    start: State<f64>,
    xi: [f64; 6],
    precision: Precision,
) -> Result<FlightRecord, RobustnessError> {
    let pilot = Pilot::new(bytes)?;
    let mut rng = flight_rng(0, 0, 0);
    let nominal = Condition::model_noise(0.0);
    Ok(pilot.fly(&nominal, start, xi, precision, &mut rng, None)?)
}
