//! The state estimator (`glider-estimator`'s extended Kalman filter) behind
//! the C ABI: init from a policy's body and an initial estimate, predict
//! with the torque held, update with one interval's sensor readings, read
//! the estimate. Refused inputs leave the estimate exactly as it was.

use core::mem::{align_of, size_of};

use glider_core::sensors::Measurement;
use glider_core::Params;
use glider_estimator::{Ekf, EstimatorConfig, EstimatorError, NoiseModel, N_STATES};

use crate::controller::{policy_ref, GliderPolicy, GliderState};
use crate::status::GliderStatus;

/// 64-bit words of [`GliderEstimator`]'s storage.
pub const GLIDER_ESTIMATOR_STORAGE_WORDS: usize = 80;

/// Number of estimated states: x, y, θ, u, v, w and the gyro bias.
pub const GLIDER_ESTIMATOR_STATES: usize = 7;

const _: () = assert!(GLIDER_ESTIMATOR_STATES == N_STATES);

/// Caller-owned storage of one estimator (640 bytes). Filled by
/// `glider_estimator_init`; opaque.
#[repr(C)]
pub struct GliderEstimator {
    /// Opaque.
    pub storage: [u64; GLIDER_ESTIMATOR_STORAGE_WORDS],
}

/// The noise the filter assumes, in the model's units (`docs/sensors.md`).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct GliderSensorNoise {
    /// σ of the gyro's white noise per sample (> 0).
    pub gyro: f32,
    /// σ of the gyro bias' random-walk step per control interval (≥ 0).
    pub gyro_bias_walk: f32,
    /// σ of the accelerometer's noise on each axis (> 0).
    pub accel: f32,
    /// σ of the position fix on each axis (> 0).
    pub fix: f32,
}

/// One control interval's sensor readings.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct GliderMeasurement {
    /// Gyro: body rate plus bias and noise.
    pub gyro: f32,
    /// Accelerometer: body-frame specific force along the major, then the
    /// minor axis.
    pub accel: [f32; 2],
    /// Nonzero when `fix` holds a position fix this interval.
    pub has_fix: u32,
    /// Position fix (x, y); ignored when `has_fix` is 0.
    pub fix: [f32; 2],
}

/// An estimate: the state, the gyro bias, and the standard deviation of
/// each of the seven (x, y, θ, u, v, w, bias). As the input of
/// `glider_estimator_init` the `sigma` are the initial spreads.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct GliderEstimate {
    /// The body state.
    pub state: GliderState,
    /// The gyro bias.
    pub bias: f32,
    /// Standard deviations of x, y, θ, u, v, w and the bias.
    pub sigma: [f32; GLIDER_ESTIMATOR_STATES],
}

const LIVE: u32 = 0x454b_4631;

struct Inner {
    live: u32,
    ekf: Ekf,
}

const _: () = assert!(size_of::<Inner>() <= size_of::<GliderEstimator>());
const _: () = assert!(align_of::<Inner>() <= align_of::<GliderEstimator>());

/// The status for a step the filter refuses: the one mapping from
/// `glider_estimator::EstimatorError` to the C ABI.
pub fn estimator_status(e: &EstimatorError) -> GliderStatus {
    match e {
        EstimatorError::NonFiniteMeasurement => GliderStatus::NonFiniteMeasurement,
        EstimatorError::NonFiniteTorque => GliderStatus::NonFiniteTorque,
        EstimatorError::NonFiniteState | EstimatorError::CovarianceNotPositive => {
            GliderStatus::EstimatorDiverged
        }
        _ => GliderStatus::EstimatorRejected,
    }
}

/// Starts an estimator for the body in the policy's metadata (β, ρ*, Δt,
/// converted to f32; the filter's own 10 RK4 substeps per interval) with
/// the assumed `noise` and the initial estimate `initial` (its `sigma` the
/// initial standard deviations, each finite and > 0).
///
/// `GLIDER_STATUS_ESTIMATOR_REJECTED` for a noise or initial estimate the
/// filter refuses, or a body with ρ* ≤ 1.
///
/// # Safety
/// `est` is NULL or writable storage; `policy` is NULL or points to a
/// `GliderPolicy`; `noise` and `initial` are NULL or readable.
#[no_mangle]
pub unsafe extern "C" fn glider_estimator_init(
    est: *mut GliderEstimator,
    policy: *const GliderPolicy,
    noise: *const GliderSensorNoise,
    initial: *const GliderEstimate,
) -> GliderStatus {
    if est.is_null() {
        return GliderStatus::NullPointer;
    }
    let inner = est.cast::<Inner>();
    // SAFETY: non-NULL, writable, large and aligned enough (asserted).
    unsafe { core::ptr::addr_of_mut!((*inner).live).write(0) };
    // SAFETY: forwarded caller contract.
    let view = match unsafe { policy_ref(policy) } {
        Ok(v) => v,
        Err(s) => return s,
    };
    if noise.is_null() || initial.is_null() {
        return GliderStatus::NullPointer;
    }
    // SAFETY: non-NULL and readable (caller).
    let (n, init) = unsafe { (noise.read(), initial.read()) };
    let m = view.metadata();
    let Ok(params) = Params::<f32>::new(m.beta as f32, m.rho as f32) else {
        return GliderStatus::EstimatorRejected;
    };
    let config = EstimatorConfig {
        params,
        dt: m.dt as f32,
        substeps: glider_estimator::DEFAULT_SUBSTEPS,
        noise: NoiseModel {
            gyro: n.gyro,
            gyro_bias_walk: n.gyro_bias_walk,
            accel: n.accel,
            fix: n.fix,
            process: NoiseModel::DEFAULT_PROCESS,
        },
    };
    let ekf = match Ekf::new(config, init.state.into(), init.bias, init.sigma) {
        Ok(e) => e,
        Err(e) => return estimator_status(&e),
    };
    // SAFETY: as above.
    unsafe { inner.write(Inner { live: LIVE, ekf }) };
    GliderStatus::Ok
}

/// # Safety
/// `est` is NULL or points to a `GliderEstimator`.
unsafe fn ekf_mut<'a>(est: *mut GliderEstimator) -> Result<&'a mut Ekf, GliderStatus> {
    if est.is_null() {
        return Err(GliderStatus::NullPointer);
    }
    let inner = est.cast::<Inner>();
    // SAFETY: non-NULL and points to a GliderEstimator (caller); the first
    // field is a u32 whatever the storage holds.
    if unsafe { core::ptr::addr_of!((*inner).live).read() } != LIVE {
        return Err(GliderStatus::NotInitialised);
    }
    // SAFETY: LIVE only after `glider_estimator_init` wrote a whole `Inner`.
    Ok(unsafe { &mut (*inner).ekf })
}

/// [`ekf_mut`] for reading only.
///
/// # Safety
/// As [`ekf_mut`].
unsafe fn ekf_ref<'a>(est: *const GliderEstimator) -> Result<&'a Ekf, GliderStatus> {
    if est.is_null() {
        return Err(GliderStatus::NullPointer);
    }
    let inner = est.cast::<Inner>();
    // SAFETY: non-NULL and points to a GliderEstimator (caller); the first
    // field is a u32 whatever the storage holds.
    if unsafe { core::ptr::addr_of!((*inner).live).read() } != LIVE {
        return Err(GliderStatus::NotInitialised);
    }
    // SAFETY: LIVE only after `glider_estimator_init` wrote a whole `Inner`.
    Ok(unsafe { &(*inner).ekf })
}

/// Advances the estimate by one control interval under the torque that
/// was held over it. `GLIDER_STATUS_NON_FINITE_TORQUE` or
/// `GLIDER_STATUS_ESTIMATOR_DIVERGED` leave the estimate as it was.
///
/// # Safety
/// `est` is NULL or points to a `GliderEstimator`.
#[no_mangle]
pub unsafe extern "C" fn glider_estimator_predict(
    est: *mut GliderEstimator,
    torque: f32,
) -> GliderStatus {
    // SAFETY: forwarded caller contract.
    let ekf = match unsafe { ekf_mut(est) } {
        Ok(e) => e,
        Err(s) => return s,
    };
    match ekf.predict(torque) {
        Ok(()) => GliderStatus::Ok,
        Err(e) => estimator_status(&e),
    }
}

/// Corrects the estimate with one interval's readings (without a fix when
/// `has_fix` is 0: a dropped fix is an update by the inertial sensors
/// only). `GLIDER_STATUS_NON_FINITE_MEASUREMENT` (any NaN or infinite
/// number that would be used) or `GLIDER_STATUS_ESTIMATOR_DIVERGED` leave
/// the estimate as it was.
///
/// # Safety
/// `est` is NULL or points to a `GliderEstimator`; `z` is NULL or readable.
#[no_mangle]
pub unsafe extern "C" fn glider_estimator_update(
    est: *mut GliderEstimator,
    z: *const GliderMeasurement,
) -> GliderStatus {
    // SAFETY: forwarded caller contract.
    let ekf = match unsafe { ekf_mut(est) } {
        Ok(e) => e,
        Err(s) => return s,
    };
    if z.is_null() {
        return GliderStatus::NullPointer;
    }
    // SAFETY: non-NULL and readable (caller).
    let z = unsafe { z.read() };
    let m = Measurement {
        gyro: z.gyro,
        accel: z.accel,
        fix: (z.has_fix != 0).then_some(z.fix),
    };
    match ekf.update(&m) {
        Ok(()) => GliderStatus::Ok,
        Err(e) => estimator_status(&e),
    }
}

/// The current estimate: state, bias, standard deviations. It only reads
/// the estimator (`const GliderEstimator *`).
///
/// # Safety
/// `est` is NULL or points to a `GliderEstimator`; `out` is NULL or
/// writable.
#[no_mangle]
pub unsafe extern "C" fn glider_estimator_state(
    est: *const GliderEstimator,
    out: *mut GliderEstimate,
) -> GliderStatus {
    // SAFETY: forwarded caller contract.
    let ekf = match unsafe { ekf_ref(est) } {
        Ok(e) => e,
        Err(s) => return s,
    };
    if out.is_null() {
        return GliderStatus::NullPointer;
    }
    let p = ekf.covariance();
    let sigma = core::array::from_fn(|i| libm::sqrtf(p[(i, i)]));
    let e = GliderEstimate {
        state: ekf.state().into(),
        bias: ekf.bias(),
        sigma,
    };
    // SAFETY: `out` is non-NULL and writable (caller).
    unsafe { out.write(e) };
    GliderStatus::Ok
}
