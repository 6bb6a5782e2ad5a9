//! Flying from sensors: the sensor model of [`glider_core::sensors`]
//! between the body and the policy, and what the policy is fed, either the
//! raw readings ([`Feed::Raw`]) or the state of the extended Kalman filter
//! of `glider-estimator` ([`Feed::Estimator`]). `glider robustness
//! --sensors FILE.toml` flies policies so ([`crate::robustness::sensors`]);
//! `glider train --sensors FILE.toml` trains with the filter in the loop
//! ([`crate::common::env::TrainingFlight`], and its evaluations through
//! [`SensorPilot`]). `docs/sensors.md` describes both; the measured rates
//! are in `results/estimation/`.

use glider_core::sensors::{Measurement, SensorConfig, Sensors};
use glider_core::{Params, Real, State};
use glider_estimator::{initial_sigma, Ekf, EstimatorConfig, NoiseModel, N_STATES};
use rand::Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// A sensor set as written in a `--sensors` TOML file (every σ in the
/// model's non-dimensional units, see `docs/sensors.md`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorSpec {
    /// σ of the gyro's white noise per sample.
    pub gyro_noise: f64,
    /// σ of the gyro bias' random-walk step per control interval.
    pub gyro_bias_walk: f64,
    /// σ of the gyro bias at the start.
    pub gyro_bias_init: f64,
    /// σ of the accelerometer's noise on each body axis.
    pub accel_noise: f64,
    /// σ of the position fix on x and on y.
    pub fix_noise: f64,
    /// A fix every this many control intervals (0: never).
    pub fix_period: u32,
    /// σ of the initial estimate's error in θ (radians; default 0.05).
    #[serde(default = "default_init_theta")]
    pub init_theta: f64,
    /// σ of the initial estimate's error in u and v (default 0.01).
    #[serde(default = "default_init_velocity")]
    pub init_velocity: f64,
    /// σ of the initial estimate's error in w (default 0.01).
    #[serde(default = "default_init_rate")]
    pub init_rate: f64,
}

fn default_init_theta() -> f64 {
    0.05
}
fn default_init_velocity() -> f64 {
    0.01
}
fn default_init_rate() -> f64 {
    0.01
}

impl SensorSpec {
    /// Reads and checks a `--sensors` file.
    ///
    /// # Errors
    /// A message naming the file: unreadable, not TOML, an unknown or
    /// missing field, or a value out of range. It is one line.
    pub fn load(path: &Path) -> Result<Self, String> {
        let text = crate::fsio::read_text(path, crate::fsio::MAX_CONFIG_BYTES)
            .map_err(|e| format!("--sensors {}: {e}", path.display()))?;
        let spec: SensorSpec = toml::from_str(&text).map_err(|e| {
            let line = e
                .span()
                .map(|s| {
                    let upto = &text.as_bytes()[..s.start.min(text.len())];
                    format!(
                        " (line {})",
                        upto.iter().filter(|&&b| b == b'\n').count() + 1
                    )
                })
                .unwrap_or_default();
            format!(
                "--sensors {} does not parse{line}: {}",
                path.display(),
                e.message().replace('\n', " ")
            )
        })?;
        spec.check()
            .map_err(|m| format!("--sensors {}: {m}", path.display()))?;
        Ok(spec)
    }

    /// Checks the ranges: every σ finite and not negative (and below 10),
    /// the filter's σ positive, the noises the filter divides by positive,
    /// the fix period at most 10,000.
    ///
    /// # Errors
    /// The first bad field, as a message.
    pub fn check(&self) -> Result<(), String> {
        let fields = [
            ("gyro_noise", self.gyro_noise, true),
            ("gyro_bias_walk", self.gyro_bias_walk, false),
            ("gyro_bias_init", self.gyro_bias_init, false),
            ("accel_noise", self.accel_noise, true),
            ("fix_noise", self.fix_noise, true),
            ("init_theta", self.init_theta, true),
            ("init_velocity", self.init_velocity, true),
            ("init_rate", self.init_rate, true),
        ];
        for (name, v, positive) in fields {
            let ok = v.is_finite() && v <= 10.0 && if positive { v > 0.0 } else { v >= 0.0 };
            if !ok {
                let want = if positive { "(0, 10]" } else { "[0, 10]" };
                return Err(format!("{name} must be in {want}, got {v}"));
            }
        }
        if self.fix_period > 10_000 {
            return Err(format!(
                "fix_period must be 0 … 10000 intervals, got {}",
                self.fix_period
            ));
        }
        Ok(())
    }

    /// The sensor model's configuration in precision `R` with `seed`.
    pub fn config<R: Real>(&self, seed: u64) -> SensorConfig<R> {
        SensorConfig {
            gyro_noise: R::from_f64(self.gyro_noise),
            gyro_bias_walk: R::from_f64(self.gyro_bias_walk),
            gyro_bias_init: R::from_f64(self.gyro_bias_init),
            accel_noise: R::from_f64(self.accel_noise),
            fix_noise: R::from_f64(self.fix_noise),
            fix_period: self.fix_period,
            seed,
        }
    }

    /// The filter's initial standard deviations.
    pub fn sigma0(&self) -> [f32; N_STATES] {
        initial_sigma(
            &self.config::<f32>(0),
            self.init_theta as f32,
            self.init_velocity as f32,
            self.init_rate as f32,
        )
    }
}

/// What the policy is fed in a sensor condition.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Feed {
    /// The raw readings: x, y the last fix; θ the gyro integrated
    /// (trapezoid) from the initial estimate; w the gyro reading; u, v the
    /// inertial velocity from the last two fixes (the initial estimate's
    /// before the second) turned into the body frame by that θ.
    Raw,
    /// The extended Kalman filter's state.
    Estimator,
}

impl Feed {
    /// `raw` or `ekf`, as in condition names.
    pub fn short(self) -> &'static str {
        match self {
            Feed::Raw => "raw",
            Feed::Estimator => "ekf",
        }
    }
}

/// The raw feed's memory.
pub(crate) struct RawObserver {
    theta: f64,
    last_gyro: Option<f64>,
    pos: [f64; 2],
    /// Inertial velocity.
    vel: [f64; 2],
    /// The last fix and the interval it came at.
    last_fix: Option<([f64; 2], u32)>,
    dt: f64,
    k: u32,
}

/// The estimate of one flight.
pub(crate) enum Observer {
    Raw(Box<RawObserver>),
    Ekf(Box<Ekf>),
}

/// The sensors and the observer of one flight.
pub struct SensorFlight<R: Real> {
    sensors: Sensors<R>,
    observer: Observer,
    /// Updates the filter refused (the state was kept).
    pub refused: u32,
}

fn m32<R: Real>(z: &Measurement<R>) -> Measurement<f32> {
    let f = |v: R| v.to_f64() as f32;
    Measurement {
        gyro: f(z.gyro),
        accel: [f(z.accel[0]), f(z.accel[1])],
        fix: z.fix.map(|p| [f(p[0]), f(p[1])]),
    }
}

impl<R: Real> SensorFlight<R> {
    /// The sensors `spec` for a body with `params` flown from `start`, fed
    /// to the policy as `feed`, the filter's model `est_params` over `dt`;
    /// draws, in order from `rng`: the sensors' seed, then the initial
    /// estimate's error in x, y, θ, u, v, w, b.
    ///
    /// # Errors
    /// A sensor set or filter the core refuses, as a message.
    pub fn new<G: Rng + ?Sized>(
        spec: &SensorSpec,
        feed: Feed,
        params: Params<R>,
        est_params: Params<f32>,
        dt: f64,
        start: State<f64>,
        rng: &mut G,
    ) -> Result<Self, String> {
        let seed: u64 = rng.gen();
        let sensors = Sensors::new(spec.config::<R>(seed), params).map_err(|e| e.to_string())?;
        let sigma0 = spec.sigma0();
        let truth = [
            start.x,
            start.y,
            start.theta,
            start.u,
            start.v,
            start.w,
            sensors.bias().to_f64(),
        ];
        let mut x0 = [0.0f64; N_STATES];
        for i in 0..N_STATES {
            let z: f64 = StandardNormal.sample(rng);
            x0[i] = truth[i] + sigma0[i] as f64 * z;
        }
        let s0 = State {
            x: x0[0],
            y: x0[1],
            theta: x0[2],
            u: x0[3],
            v: x0[4],
            w: x0[5],
        };
        let observer = match feed {
            Feed::Raw => {
                let (sn, cs) = (s0.theta.sin(), s0.theta.cos());
                Observer::Raw(Box::new(RawObserver {
                    theta: s0.theta,
                    last_gyro: None,
                    pos: [s0.x, s0.y],
                    vel: [s0.u * cs - s0.v * sn, s0.u * sn + s0.v * cs],
                    last_fix: None,
                    dt,
                    k: 0,
                }))
            }
            Feed::Estimator => {
                let config = EstimatorConfig {
                    params: est_params,
                    dt: dt as f32,
                    substeps: glider_estimator::DEFAULT_SUBSTEPS,
                    noise: NoiseModel::from_sensors(&spec.config::<f32>(0)),
                };
                let ekf =
                    Ekf::new(config, s0.cast(), x0[6] as f32, sigma0).map_err(|e| e.to_string())?;
                Observer::Ekf(Box::new(ekf))
            }
        };
        Ok(Self {
            sensors,
            observer,
            refused: 0,
        })
    }

    /// Measures the true state `s` (the start, or the state after the
    /// interval [`SensorFlight::held`] reported) and returns the state to
    /// feed the policy, with the filter's σ (NaN for the raw feed). An
    /// update the filter refuses keeps its state (counted in `refused`).
    pub fn observe(&mut self, s: &State<R>) -> (State<f32>, [f64; 6]) {
        let z = m32(&self.sensors.measure(s));
        match &mut self.observer {
            Observer::Raw(r) => {
                let g = z.gyro as f64;
                if let Some(prev) = r.last_gyro {
                    r.theta += 0.5 * r.dt * (prev + g);
                }
                r.last_gyro = Some(g);
                if let Some(fix) = z.fix {
                    let fix = [fix[0] as f64, fix[1] as f64];
                    if let Some((prev, k)) = r.last_fix {
                        let span = (r.k - k) as f64 * r.dt;
                        r.vel = [(fix[0] - prev[0]) / span, (fix[1] - prev[1]) / span];
                    }
                    r.last_fix = Some((fix, r.k));
                    r.pos = fix;
                }
                r.k += 1;
                let (sn, cs) = (r.theta.sin(), r.theta.cos());
                let st = State {
                    x: r.pos[0],
                    y: r.pos[1],
                    theta: r.theta,
                    u: r.vel[0] * cs + r.vel[1] * sn,
                    v: -r.vel[0] * sn + r.vel[1] * cs,
                    w: g,
                };
                (st.cast(), [f64::NAN; 6])
            }
            Observer::Ekf(f) => {
                if f.update(&z).is_err() {
                    self.refused += 1;
                }
                let p = f.covariance();
                let sd = std::array::from_fn(|i| (p[(i, i)] as f64).sqrt());
                (f.state(), sd)
            }
        }
    }

    /// The torque `tau` was held over the interval just flown (the filter
    /// predicts over it; a refused prediction is counted in `refused`).
    pub fn held(&mut self, tau: f32) {
        if let Observer::Ekf(f) = &mut self.observer {
            if f.predict(tau).is_err() {
                self.refused += 1;
            }
        }
    }
}

/// Seed of the sensors of a run's evaluation flights ([`SensorPilot`]): a
/// flight from `start` draws its sensors and initial estimate from
/// `ChaCha8Rng::seed_from_u64(eval_sensor_seed(start))`, a mix of this and
/// the bits of the start's six components. Every evaluation of a run sees
/// the same readings from the same start (common random numbers), so two
/// networks are ranked by their flying, not by their luck with the noise.
pub const EVAL_SENSOR_SEED: u64 = 4_000_037;

/// The seed of the sensors of the evaluation flight from `start`
/// ([`EVAL_SENSOR_SEED`]; splitmix64 over the components' bits).
pub fn eval_sensor_seed(start: &State<f64>) -> u64 {
    let mut h = EVAL_SENSOR_SEED;
    for c in start.to_array() {
        h ^= c.to_bits();
        h = h.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = h;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        h = z ^ (z >> 31);
    }
    h
}

/// A pilot flown from sensors: the readings of the true state the flight
/// hands it go through the extended Kalman filter, whose estimate the inner
/// pilot (the network) is given; the torque it returns is what the filter
/// predicts with. The deterministic evaluations of a `--sensors` run fly
/// their pilots through it (`crate::common::run::fly_evaluation`).
pub struct SensorPilot {
    flight: SensorFlight<f64>,
}

impl SensorPilot {
    /// The sensors `spec` of the body `beta`, `rho` (nominal: the filter's
    /// model too) with control interval `dt`, flown from `start`
    /// ([`eval_sensor_seed`]).
    ///
    /// # Errors
    /// A body or sensor set the core refuses, as a message.
    pub fn new(
        spec: &SensorSpec,
        beta: f64,
        rho: f64,
        dt: f64,
        start: &State<f64>,
    ) -> Result<Self, String> {
        use rand::SeedableRng;
        let params = Params::<f64>::new(beta, rho).map_err(|e| e.to_string())?;
        let est = Params::<f32>::new(beta as f32, rho as f32).map_err(|e| e.to_string())?;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(eval_sensor_seed(start));
        let flight = SensorFlight::new(spec, Feed::Estimator, params, est, dt, *start, &mut rng)?;
        Ok(Self { flight })
    }

    /// The torque of `inner` for the estimate after reading the true state
    /// `truth`; the filter then predicts with it.
    ///
    /// # Errors
    /// `inner`'s refusal of the estimate.
    pub fn torque(
        &mut self,
        truth: &State<f32>,
        inner: &mut dyn FnMut(&State<f32>) -> Result<f32, policy_runtime::StateError>,
    ) -> Result<f32, policy_runtime::StateError> {
        let (fed, _) = self.flight.observe(&truth.cast::<f64>());
        let tau = inner(&fed)?;
        self.flight.held(tau);
        Ok(tau)
    }
}
