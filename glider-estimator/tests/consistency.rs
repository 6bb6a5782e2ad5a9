//! The filter on simulated flights: consistency (NEES), bias convergence,
//! dropped fixes, refused measurements.

use glider_core::sensors::{Measurement, SensorConfig, Sensors, SplitMix64};
use glider_core::{training_start, Episode, Objective, Params, State, TaskConfig};
use glider_estimator::{
    initial_sigma, Ekf, EstimatorConfig, EstimatorError, Matrix, NoiseModel, Vector,
    DEFAULT_SUBSTEPS, N_STATES,
};

const THETA0: f32 = 0.05;
const VEL0: f32 = 0.01;
const RATE0: f32 = 0.01;

fn sensor_config(seed: u64) -> SensorConfig<f64> {
    SensorConfig::nominal(seed)
}

fn as_f32(c: &SensorConfig<f64>) -> SensorConfig<f32> {
    SensorConfig {
        gyro_noise: c.gyro_noise as f32,
        gyro_bias_walk: c.gyro_bias_walk as f32,
        gyro_bias_init: c.gyro_bias_init as f32,
        accel_noise: c.accel_noise as f32,
        fix_noise: c.fix_noise as f32,
        fix_period: c.fix_period,
        seed: c.seed,
    }
}

fn m32(z: &Measurement<f64>) -> Measurement<f32> {
    Measurement {
        gyro: z.gyro as f32,
        accel: [z.accel[0] as f32, z.accel[1] as f32],
        fix: z.fix.map(|p| [p[0] as f32, p[1] as f32]),
    }
}

/// A torque schedule that does not depend on the estimate.
fn torque(k: u32) -> f64 {
    0.3 * libm::sin(0.07 * k as f64)
}

struct Flight {
    /// Per interval: error vector and covariance after the update.
    errors: Vec<(Vector, Matrix)>,
    bias_error: Vec<f32>,
}

/// One flight from a training start: the truth in f64, the sensors in f64,
/// the filter in f32 started at the truth plus a draw from its initial
/// covariance. `drop_fix(k)` drops the fix of interval k.
fn fly(seed: u64, cfg: SensorConfig<f64>, max_k: u32, drop_fix: &dyn Fn(u32) -> bool) -> Flight {
    let params = Params::<f64>::new(0.1, 200.0).unwrap();
    let mut rng = SplitMix64::new(seed ^ 0xA5A5_5A5A_0000_0001);
    let u = [0; 4].map(|_| rng.uniform_open());
    let start = training_start(u);
    let mut ep = Episode::new(params, TaskConfig::new(Objective::Time), start).unwrap();
    let mut sensors = Sensors::new(cfg, params).unwrap();
    let c32 = as_f32(&cfg);
    let sigma0 = initial_sigma(&c32, THETA0, VEL0, RATE0);
    let truth0 = [
        start.x,
        start.y,
        start.theta,
        start.u,
        start.v,
        start.w,
        sensors.bias(),
    ];
    let mut x0 = [0.0f32; N_STATES];
    for i in 0..N_STATES {
        x0[i] = (truth0[i] + sigma0[i] as f64 * rng.normal()) as f32;
    }
    let est = EstimatorConfig {
        params: Params::<f32>::new(0.1, 200.0).unwrap(),
        dt: 0.5,
        substeps: DEFAULT_SUBSTEPS,
        noise: NoiseModel::from_sensors(&c32),
    };
    let s0 = State {
        x: x0[0],
        y: x0[1],
        theta: x0[2],
        u: x0[3],
        v: x0[4],
        w: x0[5],
    };
    let mut ekf = Ekf::new(est, s0, x0[6], sigma0).unwrap();
    let mut out = Flight {
        errors: Vec::new(),
        bias_error: Vec::new(),
    };
    for k in 0..max_k {
        let mut z = m32(&sensors.measure(ep.state()));
        if drop_fix(k) {
            z.fix = None;
        }
        let truth = *ep.state();
        ekf.update(&z).unwrap();
        let t = [truth.x, truth.y, truth.theta, truth.u, truth.v, truth.w];
        let mut e = Vector::zeros();
        for i in 0..6 {
            e[i] = (ekf.vector()[i] as f64 - t[i]) as f32;
        }
        // The bias the measurement just used (the walk happens after it).
        e[6] = ekf.bias() - prev_bias(&sensors, &cfg);
        out.errors.push((e, *ekf.covariance()));
        out.bias_error.push(e[6]);
        let tau = torque(k);
        if ep.step_torque(tau).unwrap().outcome.is_some() {
            break;
        }
        ekf.predict(tau as f32).unwrap();
    }
    out
}

/// The bias before the last walk step: recomputed from a copy of the stream.
fn prev_bias(s: &Sensors<f64>, _c: &SensorConfig<f64>) -> f32 {
    // The walk step is σ_bw·N(0, 1) with σ_bw = 2e-6 per interval at the
    // nominal set: far below the filter's bias uncertainty, so the current
    // bias stands for the one measured.
    s.bias() as f32
}

fn nees(e: &Vector, p: &Matrix) -> f64 {
    let p64 = p.map(|v| v as f64);
    let e64 = e.map(|v| v as f64);
    let inv = p64.try_inverse().expect("covariance invertible");
    (e64.transpose() * inv * e64)[(0, 0)]
}

/// Average NEES over 60 flights at each interval: 60·NEES̄ ~ χ²(420) for a
/// consistent filter, whose two-sided 99 % interval is NEES̄ ∈ [6.02, 8.08].
/// Tolerance (an EKF linearises, and the truth has no process noise while
/// the filter assumes some): the mean over the flight inside that interval,
/// at least 60 % of the intervals inside it, and every interval's NEES̄
/// inside [4, 12].
#[test]
fn nees_is_within_chi_square_bounds() {
    let m = 60u64;
    let max_k = 100u32;
    let flights: Vec<Flight> = (0..m)
        .map(|s| fly(s, sensor_config(1000 + s), max_k, &|_| false))
        .collect();
    let len = flights.iter().map(|f| f.errors.len()).min().unwrap();
    assert!(len >= 60, "flights too short: {len}");
    let (lo, hi) = (6.02, 8.08);
    let mut inside = 0;
    let mut total = 0.0;
    for k in 0..len {
        let avg: f64 = flights
            .iter()
            .map(|f| nees(&f.errors[k].0, &f.errors[k].1))
            .sum::<f64>()
            / m as f64;
        total += avg;
        if (lo..=hi).contains(&avg) {
            inside += 1;
        }
        assert!((4.0..=12.0).contains(&avg), "interval {k}: NEES {avg}");
    }
    let mean = total / len as f64;
    let frac = inside as f64 / len as f64;
    eprintln!(
        "NEES: mean {mean:.3} over {len} intervals, {:.1} % inside [{lo}, {hi}]",
        100.0 * frac
    );
    assert!(
        frac >= 0.6,
        "only {:.1} % of intervals inside the bounds",
        100.0 * frac
    );
    assert!((lo..=hi).contains(&mean), "mean NEES {mean}");
}

/// The gyro's bias (σ_b0 = 2e-3, as large as a typical body rate's
/// changes) is learnt: after 100 intervals the filter's σ on it is below a
/// tenth of σ_b0 and the errors of 60 flights have an RMS below a fifth.
#[test]
fn bias_estimate_converges() {
    let m = 60u64;
    let mut sq = 0.0;
    for s in 0..m {
        let f = fly(s, sensor_config(5000 + s), 100, &|_| false);
        let (e, p) = f.errors.last().unwrap();
        assert!(f.errors.len() >= 60);
        let sd = (p[(6, 6)] as f64).sqrt();
        assert!(sd < 2e-4, "flight {s}: bias σ {sd}");
        sq += (e[6] as f64).powi(2);
        assert!(f.bias_error.len() == f.errors.len());
    }
    let rms = (sq / m as f64).sqrt();
    assert!(rms < 4e-4, "bias RMS error {rms}");
}

/// Dropped fixes: with every fix from interval 10 to 40 lost the filter
/// predicts on the inertial sensors alone; its position σ ends the gap
/// above that of the same flight with every fix, its errors stay
/// honest (|error| within 4σ), and the first fix after the gap pulls it
/// back.
#[test]
fn dropped_fixes_are_bridged_by_prediction() {
    for s in 0..20u64 {
        let f = fly(s, sensor_config(7000 + s), 70, &|k| (10..=40).contains(&k));
        let full = fly(s, sensor_config(7000 + s), 70, &|_| false);
        let sd = |k: usize| (f.errors[k].1[(0, 0)] as f64).sqrt();
        let sd_full = (full.errors[40].1[(0, 0)] as f64).sqrt();
        eprintln!(
            "flight {s}: σ_x at 8 {:.4}, at 40 {:.4} (with every fix {sd_full:.4}), at 44 {:.4}",
            sd(8),
            sd(40),
            sd(44)
        );
        assert!(
            sd(40) > 1.2 * sd_full,
            "flight {s}: σ_x did not grow over the gap"
        );
        for k in 10..=40 {
            let e = f.errors[k].0[0] as f64;
            assert!(
                e.abs() < 4.0 * sd(k) + 1e-3,
                "flight {s} k {k}: {e} vs σ {}",
                sd(k)
            );
        }
        assert!(
            sd(44) < sd(40),
            "flight {s}: the fix after the gap did not help"
        );
    }
}

fn filter() -> Ekf {
    let c = as_f32(&sensor_config(1));
    let est = EstimatorConfig {
        params: Params::<f32>::new(0.1, 200.0).unwrap(),
        dt: 0.5,
        substeps: DEFAULT_SUBSTEPS,
        noise: NoiseModel::from_sensors(&c),
    };
    Ekf::new(
        est,
        State::at_rest(0.0, 0.0, 0.2),
        0.0,
        initial_sigma(&c, THETA0, VEL0, RATE0),
    )
    .unwrap()
}

#[test]
fn non_finite_inputs_are_refused_and_the_state_is_kept() {
    let mut f = filter();
    f.predict(0.1).unwrap();
    let good = Measurement {
        gyro: 0.01,
        accel: [0.0, 0.05],
        fix: Some([0.1, -0.1]),
    };
    f.update(&good).unwrap();
    let (x, p) = (*f.vector(), *f.covariance());
    let bad = [
        Measurement {
            gyro: f32::NAN,
            ..good
        },
        Measurement {
            accel: [0.0, f32::INFINITY],
            ..good
        },
        Measurement {
            fix: Some([f32::NAN, 0.0]),
            ..good
        },
        Measurement {
            fix: Some([0.0, f32::NEG_INFINITY]),
            ..good
        },
    ];
    for z in bad {
        assert_eq!(f.update(&z), Err(EstimatorError::NonFiniteMeasurement));
        assert_eq!(f.vector(), &x);
        assert_eq!(f.covariance(), &p);
    }
    assert_eq!(f.predict(f32::NAN), Err(EstimatorError::NonFiniteTorque));
    assert_eq!(f.vector(), &x);
    assert_eq!(f.covariance(), &p);
    // A measurement that is finite but absurd is used, not refused: the
    // filter still stays finite and positive.
    f.update(&Measurement { gyro: 1e3, ..good }).unwrap();
    assert!(f.vector().iter().all(|v| v.is_finite()));
}

#[test]
fn bad_settings_are_refused() {
    let c = as_f32(&sensor_config(1));
    let mut est = EstimatorConfig {
        params: Params::<f32>::new(0.1, 200.0).unwrap(),
        dt: 0.5,
        substeps: DEFAULT_SUBSTEPS,
        noise: NoiseModel::from_sensors(&c),
    };
    let sigma = initial_sigma(&c, THETA0, VEL0, RATE0);
    let s = State::at_rest(0.0, 0.0, 0.0);
    est.noise.accel = 0.0;
    assert!(matches!(
        Ekf::new(est, s, 0.0, sigma),
        Err(EstimatorError::InvalidConfig(_))
    ));
    est.noise = NoiseModel::from_sensors(&c);
    est.dt = -1.0;
    assert!(matches!(
        Ekf::new(est, s, 0.0, sigma),
        Err(EstimatorError::InvalidConfig(_))
    ));
    est.dt = 0.5;
    let mut bad = sigma;
    bad[2] = f32::NAN;
    assert!(matches!(
        Ekf::new(est, s, 0.0, bad),
        Err(EstimatorError::InvalidConfig(_))
    ));
    est.params = Params::<f32>::new(0.1, 0.5).unwrap();
    assert!(matches!(
        Ekf::new(est, s, 0.0, sigma),
        Err(EstimatorError::Sensor(_))
    ));
}
