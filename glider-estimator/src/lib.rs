//! # glider-estimator
//!
//! An extended Kalman filter that turns what the glider's sensors report
//! ([`glider_core::sensors`]: gyro, accelerometer, position fix) into the
//! state (x, y, θ, u, v, w) the policy flies on, plus the gyro's bias.
//!
//! `#![no_std]`, no allocation, no panics on data, f32 (what flies on the
//! microcontroller). Fixed-size linear algebra with `nalgebra`'s `SMatrix`
//! (no default features, its `libm` feature); no fused multiply-add is
//! written anywhere, so the same inputs give the same bits on a desktop and
//! on a Cortex-M4F.
//!
//! ## The filter
//! - **State** `[x, y, θ, u, v, w, b]`: the model's state and the gyro bias b
//!   (the accelerometer's bias is not estimated: see `docs/sensors.md`).
//! - **Predict** ([`Ekf::predict`]) with the torque held over the interval:
//!   glider-core's own [`rk4_step`] over one control interval Δt in
//!   `substeps` steps. The dynamics do not depend on x and y, so the
//!   interval is integrated from x = y = 0 and the displacement added: the
//!   f32 positions near x = 100 do not cost the velocities' precision. The
//!   Jacobian is a central finite difference of that same map in θ, u, v, w
//!   (step 1e-3; x, y and b enter it as identity columns, exactly): the
//!   Jacobian of the integrator the filter actually runs, with no second
//!   hand-written copy of equations 2.1–2.6 to keep in step with the model.
//!   The bias follows a random walk. P ← F P Fᵀ + Q.
//! - **Update** ([`Ekf::update`]) one scalar at a time (the sensors' noises
//!   are independent): gyro `w + b`, the two accelerometer axes
//!   ([`specific_force`], re-linearised by central differences at the current
//!   estimate before each axis), then the fix's x and y if there is one.
//!   Covariance in Joseph form, then symmetrised.
//! - **Refusals**: a NaN or infinite measurement or torque is refused with
//!   [`EstimatorError`] and the filter is left exactly as it was; a step
//!   whose covariance would stop being positive (or whose state would stop
//!   being finite) is refused the same way.
//! - **Elementary functions**: the filter calls only glider-core's (libm
//!   `sinf`/`cosf`/`sqrtf` through [`glider_core::Real`]); why not
//!   `micromath` is in `docs/sensors.md`.

#![no_std]
#![forbid(unsafe_code)]
#![warn(missing_docs)]

use core::fmt;
use glider_core::sensors::{gravity, specific_force, Measurement, SensorConfig, SensorError};
use glider_core::{rk4_step, Params, State};
use nalgebra::{SMatrix, SVector};

/// Number of filter states: x, y, θ, u, v, w and the gyro bias b.
pub const N_STATES: usize = 7;

/// A filter state vector.
pub type Vector = SVector<f32, N_STATES>;
/// A filter covariance (or Jacobian).
pub type Matrix = SMatrix<f32, N_STATES, N_STATES>;

/// Index of the gyro bias in the state vector.
pub const BIAS: usize = 6;

/// The step of the central finite differences in θ, u and w.
const FD_STEP: f32 = 1.0e-3;

/// Why the filter refused a step. The filter's state and covariance are
/// those from before the call whenever one is returned.
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub enum EstimatorError {
    /// A measurement with a NaN or infinite component.
    NonFiniteMeasurement,
    /// A NaN or infinite torque.
    NonFiniteTorque,
    /// The prediction left the finite numbers (the dynamics blew up).
    NonFiniteState,
    /// The covariance (or an innovation's variance) stopped being positive.
    CovarianceNotPositive,
    /// A noise level or initial spread that is NaN, infinite or negative,
    /// or a Δt that is not positive.
    InvalidConfig(&'static str),
    /// The glider cannot be described by the sensor model (ρ* ≤ 1).
    Sensor(SensorError),
}

impl fmt::Display for EstimatorError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            EstimatorError::NonFiniteMeasurement => f.write_str("measurement is not finite"),
            EstimatorError::NonFiniteTorque => f.write_str("torque is not finite"),
            EstimatorError::NonFiniteState => f.write_str("prediction is not finite"),
            EstimatorError::CovarianceNotPositive => f.write_str("covariance is not positive"),
            EstimatorError::InvalidConfig(what) => write!(f, "invalid estimator setting {what}"),
            EstimatorError::Sensor(e) => write!(f, "{e}"),
        }
    }
}

impl core::error::Error for EstimatorError {}

/// The noise the filter assumes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NoiseModel {
    /// σ of the gyro's white noise per sample.
    pub gyro: f32,
    /// σ of the gyro bias' random-walk step per control interval.
    pub gyro_bias_walk: f32,
    /// σ of the accelerometer's noise on each axis.
    pub accel: f32,
    /// σ of the position fix on each axis.
    pub fix: f32,
    /// σ of the process noise per control interval on x, y, θ, u, v, w:
    /// what the model does not capture (round-off, the integrator's
    /// truncation, small errors in Ψ).
    pub process: [f32; 6],
}

impl NoiseModel {
    /// The sensors' own σ (as the filter's measurement noise) with the
    /// default process noise [`NoiseModel::DEFAULT_PROCESS`].
    pub fn from_sensors(c: &SensorConfig<f32>) -> Self {
        Self {
            gyro: c.gyro_noise,
            gyro_bias_walk: c.gyro_bias_walk,
            accel: c.accel_noise,
            fix: c.fix_noise,
            process: Self::DEFAULT_PROCESS,
        }
    }

    /// Process noise per interval on x, y, θ, u, v, w (see `docs/sensors.md`).
    pub const DEFAULT_PROCESS: [f32; 6] = [1.0e-4, 1.0e-4, 2.0e-6, 2.0e-5, 2.0e-5, 2.0e-6];

    fn check(&self) -> Result<(), EstimatorError> {
        let ok = |v: f32| v.is_finite() && v >= 0.0;
        let pos = |v: f32| v.is_finite() && v > 0.0;
        if !pos(self.gyro) {
            return Err(EstimatorError::InvalidConfig("gyro noise (must be > 0)"));
        }
        if !ok(self.gyro_bias_walk) {
            return Err(EstimatorError::InvalidConfig("gyro bias walk"));
        }
        if !pos(self.accel) {
            return Err(EstimatorError::InvalidConfig("accel noise (must be > 0)"));
        }
        if !pos(self.fix) {
            return Err(EstimatorError::InvalidConfig("fix noise (must be > 0)"));
        }
        if !self.process.iter().all(|&v| ok(v)) {
            return Err(EstimatorError::InvalidConfig("process noise"));
        }
        Ok(())
    }
}

/// What a filter is built from besides its initial estimate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EstimatorConfig {
    /// The glider (the process model's parameters).
    pub params: Params<f32>,
    /// The control interval Δt.
    pub dt: f32,
    /// RK4 steps per interval in the prediction (see `docs/sensors.md`).
    pub substeps: u32,
    /// The assumed noise.
    pub noise: NoiseModel,
}

/// Default RK4 steps per interval in the prediction: h = 0.05 at Δt = 0.5,
/// 5e-9 from the golden trajectories (glider-core's step-size study), far
/// below any sensor's noise.
pub const DEFAULT_SUBSTEPS: u32 = 10;

/// The extended Kalman filter.
#[derive(Clone, Copy, Debug)]
pub struct Ekf {
    config: EstimatorConfig,
    g: f32,
    x: Vector,
    p: Matrix,
}

fn to_state(x: &Vector) -> State<f32> {
    State {
        x: x[0],
        y: x[1],
        theta: x[2],
        u: x[3],
        v: x[4],
        w: x[5],
    }
}

fn vector_finite(x: &Vector) -> bool {
    x.iter().all(|v| v.is_finite())
}

impl Ekf {
    /// A filter starting at `state` with gyro bias `bias`, each of the seven
    /// states with the standard deviation `sigma0[i]` (uncorrelated).
    ///
    /// # Errors
    /// A bad noise model, Δt, initial spread or start, or ρ* ≤ 1.
    pub fn new(
        config: EstimatorConfig,
        state: State<f32>,
        bias: f32,
        sigma0: [f32; N_STATES],
    ) -> Result<Self, EstimatorError> {
        config.noise.check()?;
        if !(config.dt.is_finite() && config.dt > 0.0) {
            return Err(EstimatorError::InvalidConfig("dt"));
        }
        if !sigma0.iter().all(|&s| s.is_finite() && s > 0.0) {
            return Err(EstimatorError::InvalidConfig(
                "initial standard deviation (must be finite and > 0)",
            ));
        }
        if !state.is_finite() || !bias.is_finite() {
            return Err(EstimatorError::InvalidConfig("initial state (not finite)"));
        }
        let g = gravity(&config.params).map_err(EstimatorError::Sensor)?;
        let a = state.to_array();
        let x = Vector::from_column_slice(&[a[0], a[1], a[2], a[3], a[4], a[5], bias]);
        let mut p = Matrix::zeros();
        for (i, s) in sigma0.iter().enumerate() {
            p[(i, i)] = s * s;
        }
        Ok(Self { config, g, x, p })
    }

    /// The estimated state (x, y, θ, u, v, w).
    pub fn state(&self) -> State<f32> {
        to_state(&self.x)
    }

    /// The estimated gyro bias.
    pub fn bias(&self) -> f32 {
        self.x[BIAS]
    }

    /// The estimate as a vector `[x, y, θ, u, v, w, b]`.
    pub fn vector(&self) -> &Vector {
        &self.x
    }

    /// The covariance of the estimate.
    pub fn covariance(&self) -> &Matrix {
        &self.p
    }

    /// The filter's configuration.
    pub fn config(&self) -> &EstimatorConfig {
        &self.config
    }

    /// One interval of the dynamics under `tau` from `s` (x, y only added).
    fn propagate(&self, s: &State<f32>, tau: f32) -> State<f32> {
        let n = self.config.substeps.max(1);
        let h = self.config.dt / n as f32;
        let mut r = State {
            x: 0.0,
            y: 0.0,
            ..*s
        };
        for _ in 0..n {
            r = rk4_step(&self.config.params, &r, tau, h);
        }
        r.x += s.x;
        r.y += s.y;
        r
    }

    /// Advances the estimate by one control interval under the torque
    /// `tau` that was held over it.
    ///
    /// # Errors
    /// A non-finite torque, a prediction that is not finite, or a
    /// covariance that stops being positive; the filter is unchanged then.
    pub fn predict(&mut self, tau: f32) -> Result<(), EstimatorError> {
        if !tau.is_finite() {
            return Err(EstimatorError::NonFiniteTorque);
        }
        let s = to_state(&self.x);
        let next = self.propagate(&s, tau);
        let mut f = Matrix::identity();
        // Columns θ, u, v, w by central differences; dynamics do not depend
        // on x, y (identity columns) nor on b.
        for j in 2..6 {
            let mut plus = self.x;
            let mut minus = self.x;
            plus[j] += FD_STEP;
            minus[j] -= FD_STEP;
            // Positions do not enter the dynamics: difference the
            // displacements from the origin.
            plus[0] = 0.0;
            plus[1] = 0.0;
            minus[0] = 0.0;
            minus[1] = 0.0;
            let a = self.propagate(&to_state(&plus), tau).to_array();
            let b = self.propagate(&to_state(&minus), tau).to_array();
            let inv = 1.0 / (2.0 * FD_STEP);
            for i in 0..6 {
                f[(i, j)] = (a[i] - b[i]) * inv;
            }
        }
        let mut x = self.x;
        let na = next.to_array();
        x.fixed_rows_mut::<6>(0).copy_from_slice(&na);
        let mut q = Matrix::zeros();
        for (i, s) in self.config.noise.process.iter().enumerate() {
            q[(i, i)] = s * s;
        }
        let bw = self.config.noise.gyro_bias_walk;
        q[(BIAS, BIAS)] = bw * bw;
        let p = symmetric(&(f * self.p * f.transpose() + q));
        if !vector_finite(&x) || !f.iter().all(|v| v.is_finite()) {
            return Err(EstimatorError::NonFiniteState);
        }
        if !positive_diagonal(&p) {
            return Err(EstimatorError::CovarianceNotPositive);
        }
        self.x = x;
        self.p = p;
        Ok(())
    }

    /// Corrects the estimate with one interval's measurement (gyro,
    /// accelerometer, the fix if there is one). Without a fix (a dropped or
    /// not yet due fix) only the inertial sensors correct the estimate.
    ///
    /// # Errors
    /// [`EstimatorError::NonFiniteMeasurement`] for a NaN or infinite
    /// number anywhere in `z` (nothing of it is used), or a covariance that
    /// stops being positive; the filter is unchanged then.
    pub fn update(&mut self, z: &Measurement<f32>) -> Result<(), EstimatorError> {
        if !z.is_finite() {
            return Err(EstimatorError::NonFiniteMeasurement);
        }
        let n = self.config.noise;
        let mut x = self.x;
        let mut p = self.p;
        // Gyro: w + b.
        let mut h = Vector::zeros();
        h[5] = 1.0;
        h[BIAS] = 1.0;
        let y = z.gyro - (x[5] + x[BIAS]);
        scalar_update(&mut x, &mut p, &h, y, n.gyro * n.gyro)?;
        // Accelerometer, one axis at a time, linearised at the current estimate.
        for axis in 0..2 {
            let (pred, h) = self.accel_model(&x, axis);
            scalar_update(&mut x, &mut p, &h, z.accel[axis] - pred, n.accel * n.accel)?;
        }
        if let Some(fix) = z.fix {
            for axis in 0..2 {
                let mut h = Vector::zeros();
                h[axis] = 1.0;
                let y = fix[axis] - x[axis];
                scalar_update(&mut x, &mut p, &h, y, n.fix * n.fix)?;
            }
        }
        if !vector_finite(&x) {
            return Err(EstimatorError::NonFiniteState);
        }
        if !positive_diagonal(&p) {
            return Err(EstimatorError::CovarianceNotPositive);
        }
        self.x = x;
        self.p = p;
        Ok(())
    }

    /// The predicted accelerometer reading on `axis` at `x` and its
    /// gradient in the filter's states (central differences in θ, u, v, w).
    fn accel_model(&self, x: &Vector, axis: usize) -> (f32, Vector) {
        let params = &self.config.params;
        let pred = specific_force(params, &to_state(x), self.g)[axis];
        let mut h = Vector::zeros();
        for j in 2..6 {
            let mut plus = *x;
            let mut minus = *x;
            plus[j] += FD_STEP;
            minus[j] -= FD_STEP;
            let a = specific_force(params, &to_state(&plus), self.g)[axis];
            let b = specific_force(params, &to_state(&minus), self.g)[axis];
            h[j] = (a - b) / (2.0 * FD_STEP);
        }
        (pred, h)
    }
}

/// One scalar measurement with gradient `h`, innovation `y` and variance
/// `r`: Kalman gain, state correction, Joseph-form covariance.
fn scalar_update(
    x: &mut Vector,
    p: &mut Matrix,
    h: &Vector,
    y: f32,
    r: f32,
) -> Result<(), EstimatorError> {
    let ph = *p * h;
    let s = h.dot(&ph) + r;
    if !(s.is_finite() && s > 0.0) {
        return Err(EstimatorError::CovarianceNotPositive);
    }
    let k = ph / s;
    *x += k * y;
    let a = Matrix::identity() - k * h.transpose();
    let joseph = a * *p * a.transpose() + k * k.transpose() * r;
    *p = symmetric(&joseph);
    Ok(())
}

fn symmetric(p: &Matrix) -> Matrix {
    (p + p.transpose()) * 0.5
}

fn positive_diagonal(p: &Matrix) -> bool {
    p.iter().all(|v| v.is_finite()) && (0..N_STATES).all(|i| p[(i, i)] > 0.0)
}

/// The sensors' initial spread as the filter's initial standard deviations:
/// position σ_p on x and y, `theta`, `velocity` on u and v, `rate` on w and
/// the initial bias spread σ_b0 of the sensor set (at least 1e-6).
pub fn initial_sigma(
    sensors: &SensorConfig<f32>,
    theta: f32,
    velocity: f32,
    rate: f32,
) -> [f32; N_STATES] {
    let floor = |v: f32| if v > 1.0e-6 { v } else { 1.0e-6 };
    [
        floor(sensors.fix_noise),
        floor(sensors.fix_noise),
        floor(theta),
        floor(velocity),
        floor(velocity),
        floor(rate),
        floor(sensors.gyro_bias_init),
    ]
}
