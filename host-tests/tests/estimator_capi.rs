//! The estimator through the C ABI: the same bits as `glider-estimator`
//! called from Rust over a whole flight from simulated sensors, refused
//! NaN/∞ inputs with the estimate kept, and the misuse statuses.

use glider_core::sensors::{SensorConfig, Sensors};
use glider_core::{Episode, Params, State, TaskConfig};
use glider_estimator::{initial_sigma, Ekf, EstimatorConfig, NoiseModel, DEFAULT_SUBSTEPS};
use policy_runtime::{AlignedBytes, Controller};
use policy_runtime_capi::*;

fn time_policy() -> AlignedBytes {
    AlignedBytes::read(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../policies/time-b0.1-r200.policy"
    ))
    .unwrap()
}

fn validated(bytes: &[u8]) -> Box<GliderPolicy> {
    let mut p = Box::new(GliderPolicy {
        storage: [0xa5a5_a5a5_a5a5_a5a5; GLIDER_POLICY_STORAGE_WORDS],
    });
    let st = unsafe { glider_policy_validate(bytes.as_ptr(), bytes.len(), &mut *p) };
    assert_eq!(st, GliderStatus::Ok);
    p
}

fn garbage() -> Box<GliderEstimator> {
    Box::new(GliderEstimator {
        storage: [0x5a5a_5a5a_5a5a_5a5a; GLIDER_ESTIMATOR_STORAGE_WORDS],
    })
}

fn noise(c: &SensorConfig<f32>) -> GliderSensorNoise {
    GliderSensorNoise {
        gyro: c.gyro_noise,
        gyro_bias_walk: c.gyro_bias_walk,
        accel: c.accel_noise,
        fix: c.fix_noise,
    }
}

fn estimate(est: &GliderEstimator) -> GliderEstimate {
    let mut out = GliderEstimate::default();
    assert_eq!(
        unsafe { glider_estimator_state(est, &mut out) },
        GliderStatus::Ok
    );
    out
}

fn bits(e: &GliderEstimate) -> Vec<u32> {
    let s = e.state;
    [s.x, s.y, s.theta, s.u, s.v, s.w, e.bias]
        .iter()
        .chain(e.sigma.iter())
        .map(|v| v.to_bits())
        .collect()
}

/// The closed loop from sensors (f32 plant, nominal sensors, the time
/// policy's controller on the estimate), once through the C ABI and once
/// through the Rust crate: every estimate, σ and torque the same bits.
#[test]
fn c_abi_estimator_is_the_rust_filter_bit_for_bit() {
    let bytes = time_policy();
    let policy = validated(bytes.as_bytes());
    let controller = Controller::<64, 64, 64, 1>::from_bytes(bytes.as_bytes()).unwrap();
    let md = *controller.policy().metadata();
    let params = Params::<f32>::new(md.beta as f32, md.rho as f32).unwrap();
    let cfg = SensorConfig::<f32>::nominal(11);
    let start = State::at_rest(2.0, 0.0, 0.3);
    let mut sensors = Sensors::new(cfg, params).unwrap();
    let sigma = initial_sigma(&cfg, 0.05, 0.01, 0.01);
    let init = GliderEstimate {
        state: State {
            x: 2.1,
            y: -0.1,
            theta: 0.32,
            ..start
        }
        .into(),
        bias: 0.0,
        sigma,
    };
    let mut est = garbage();
    let st = unsafe { glider_estimator_init(&mut *est, &*policy, &noise(&cfg), &init) };
    assert_eq!(st, GliderStatus::Ok);
    let mut rust = Ekf::new(
        EstimatorConfig {
            params,
            dt: md.dt as f32,
            substeps: DEFAULT_SUBSTEPS,
            noise: NoiseModel::from_sensors(&cfg),
        },
        init.state.into(),
        0.0,
        sigma,
    )
    .unwrap();
    let mut task = TaskConfig::<f32>::new(md.objective).with_substeps(md.substeps);
    task.dt = md.dt as f32;
    let mut ep = Episode::new(params, task, start).unwrap();
    let mut steps = 0;
    while ep.outcome().is_none() {
        let z = sensors.measure(ep.state());
        let cz = GliderMeasurement {
            gyro: z.gyro,
            accel: z.accel,
            has_fix: z.fix.is_some() as u32,
            fix: z.fix.unwrap_or([0.0; 2]),
        };
        assert_eq!(
            unsafe { glider_estimator_update(&mut *est, &cz) },
            GliderStatus::Ok
        );
        rust.update(&z).unwrap();
        let c = estimate(&est);
        let p = rust.covariance();
        let r = GliderEstimate {
            state: rust.state().into(),
            bias: rust.bias(),
            sigma: std::array::from_fn(|i| libm::sqrtf(p[(i, i)])),
        };
        assert_eq!(bits(&c), bits(&r), "interval {steps}");
        let tau = controller.torque(&c.state.into()).unwrap();
        assert_eq!(
            tau.to_bits(),
            controller.torque(&rust.state()).unwrap().to_bits()
        );
        ep.step_torque(tau).unwrap();
        assert_eq!(
            unsafe { glider_estimator_predict(&mut *est, tau) },
            GliderStatus::Ok
        );
        rust.predict(tau).unwrap();
        steps += 1;
    }
    assert!(steps > 100, "{steps} intervals");
    // The flight from the estimate lands near the target.
    assert!((ep.state().x - 100.0).abs() < 1.0, "x_T = {}", ep.state().x);
}

#[test]
fn refused_inputs_keep_the_estimate_and_misuse_is_reported() {
    let bytes = time_policy();
    let policy = validated(bytes.as_bytes());
    let cfg = SensorConfig::<f32>::nominal(1);
    let init = GliderEstimate {
        state: State::at_rest(0.0, 0.0, 0.1).into(),
        bias: 0.0,
        sigma: initial_sigma(&cfg, 0.05, 0.01, 0.01),
    };
    let mut est = garbage();
    // Not initialised, NULL pointers.
    assert_eq!(
        unsafe { glider_estimator_predict(&mut *est, 0.0) },
        GliderStatus::NotInitialised
    );
    let mut out = GliderEstimate::default();
    assert_eq!(
        unsafe { glider_estimator_state(&*est, &mut out) },
        GliderStatus::NotInitialised
    );
    assert_eq!(
        unsafe { glider_estimator_init(std::ptr::null_mut(), &*policy, &noise(&cfg), &init) },
        GliderStatus::NullPointer
    );
    assert_eq!(
        unsafe { glider_estimator_init(&mut *est, &*policy, std::ptr::null(), &init) },
        GliderStatus::NullPointer
    );
    // A noise the filter cannot divide by, a NaN initial spread.
    let mut bad = noise(&cfg);
    bad.accel = 0.0;
    assert_eq!(
        unsafe { glider_estimator_init(&mut *est, &*policy, &bad, &init) },
        GliderStatus::EstimatorRejected
    );
    let mut bad_init = init;
    bad_init.sigma[2] = f32::NAN;
    assert_eq!(
        unsafe { glider_estimator_init(&mut *est, &*policy, &noise(&cfg), &bad_init) },
        GliderStatus::EstimatorRejected
    );
    // After a failed init the storage is not live.
    assert_eq!(
        unsafe { glider_estimator_predict(&mut *est, 0.0) },
        GliderStatus::NotInitialised
    );

    assert_eq!(
        unsafe { glider_estimator_init(&mut *est, &*policy, &noise(&cfg), &init) },
        GliderStatus::Ok
    );
    assert_eq!(
        unsafe { glider_estimator_predict(&mut *est, 0.2) },
        GliderStatus::Ok
    );
    let good = GliderMeasurement {
        gyro: 0.01,
        accel: [0.0, 0.05],
        has_fix: 1,
        fix: [0.1, -0.2],
    };
    assert_eq!(
        unsafe { glider_estimator_update(&mut *est, &good) },
        GliderStatus::Ok
    );
    let before = bits(&estimate(&est));
    let bad_z = [
        GliderMeasurement {
            gyro: f32::NAN,
            ..good
        },
        GliderMeasurement {
            accel: [f32::INFINITY, 0.0],
            ..good
        },
        GliderMeasurement {
            fix: [0.0, f32::NAN],
            ..good
        },
    ];
    for z in bad_z {
        assert_eq!(
            unsafe { glider_estimator_update(&mut *est, &z) },
            GliderStatus::NonFiniteMeasurement
        );
        assert_eq!(bits(&estimate(&est)), before);
    }
    // A NaN in a fix that is not there is not used: no fix, an update.
    let no_fix = GliderMeasurement {
        has_fix: 0,
        fix: [f32::NAN; 2],
        ..good
    };
    assert_eq!(
        unsafe { glider_estimator_update(&mut *est, &no_fix) },
        GliderStatus::Ok
    );
    let before = bits(&estimate(&est));
    assert_eq!(
        unsafe { glider_estimator_predict(&mut *est, f32::NAN) },
        GliderStatus::NonFiniteTorque
    );
    assert_eq!(bits(&estimate(&est)), before);
    assert_eq!(
        unsafe { glider_estimator_update(&mut *est, std::ptr::null()) },
        GliderStatus::NullPointer
    );
    // Every new status has a message.
    for s in [
        GliderStatus::NonFiniteMeasurement,
        GliderStatus::NonFiniteTorque,
        GliderStatus::EstimatorDiverged,
        GliderStatus::EstimatorRejected,
    ] {
        let m = unsafe { std::ffi::CStr::from_ptr(glider_status_message(s as u32)) };
        assert!(m.to_str().unwrap().contains("estimat"), "{m:?}");
    }
}
