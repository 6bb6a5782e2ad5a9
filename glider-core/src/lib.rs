//! # glider-core
//!
//! The model of Novati, Mahadevan & Koumoutsakos, *Controlled gliding and
//! perching through deep reinforcement learning* (Phys. Rev. Fluids 4, 2019):
//! a falling ellipse in a quiescent fluid with an active torque
//! (paper section 2), its RK4 integrator with located ground contact, and the
//! task of landing at x = 100 and perching at 45° (section 3).
//!
//! `#![no_std]`, no allocation, no panics on data. One code path serves f32
//! (what flies on a microcontroller) and f64 (what training may use), through
//! the [`Real`] trait; every function goes through `libm` and no code uses
//! fused multiply-add, so the f32 results are bit-identical on a desktop and
//! on a Cortex-M4F.
//!
//! ```
//! use glider_core::{Episode, Objective, Params, TaskConfig, origin_start};
//! let params = Params::<f64>::new(0.1, 200.0).unwrap();
//! let mut ep = Episode::new(params, TaskConfig::new(Objective::Time), origin_start()).unwrap();
//! while ep.outcome().is_none() {
//!     ep.step_torque(0.0).unwrap();
//! }
//! assert!((ep.time() - 60.196152).abs() < 1e-5); // broadside fall
//! ```
//!
//! ## Cost
//! The cost of a control interval and of a whole flight is measured in
//! `docs/embedded.md` ("The model's cost").
#![no_std]
#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod integrator;
pub mod model;
mod real;
pub mod sensors;
pub mod task;

pub use integrator::{advance, rk4_step, Interval, IntervalEnd, DEFAULT_SUBSTEPS};
pub use model::{Closure, Param, ParamError, ParamProblem, Params, State};
pub use real::Real;
pub use sensors::{Measurement, SensorConfig, SensorError, Sensors};
pub use task::lands_within;
pub use task::{
    features, ground, height_above_ground, origin_start, training_start, wrap_angle, Episode,
    EpisodeError, Objective, Outcome, Step, TaskConfig, N_FEATURES, THETA_GOAL_DEG,
    THETA_TOLERANCE_DEG, X_GOAL, X_TOLERANCE,
};
pub mod digest;
