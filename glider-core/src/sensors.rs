//! What a small gliding MAV measures each control interval: a gyro, an
//! accelerometer and, every few intervals, an external position fix.
//!
//! All quantities are in the model's non-dimensional units (length: the
//! semi-major axis a; time: a/U with U² = (ρ* − 1)·β·g·a, so that the net
//! weight in equations 2.1–2.2 is 1). The nominal values and the reasoning
//! that scales real MEMS and positioning figures into these units are in
//! `docs/sensors.md`.
//!
//! - **gyro**: `w + b + n`, white noise n ~ N(0, σ_g²) per sample and a bias b
//!   that starts at N(0, σ_b0²) and walks by N(0, σ_bw²) per control interval;
//! - **accelerometer**: the body-frame specific force (kinematic acceleration
//!   of the centre of mass minus gravity, i.e. the non-gravitational force per
//!   unit mass), computed from the model's own right-hand side
//!   ([`specific_force`]), plus white noise N(0, σ_a²) on each axis;
//! - **position fix**: `(x, y)` plus white noise N(0, σ_p²) on each axis at
//!   intervals 0, P, 2P, … (P = `fix_period`; 0: never).
//!
//! The noise comes from a SplitMix64 stream and Box–Muller in f64 through
//! `libm` (no `std`, no fused multiply-add), so a seed gives the same noise
//! bits on a desktop and on a Cortex-M4F, and the same noise for an f32 and
//! an f64 body (each draw is rounded to `R` once).

use crate::{Params, Real, State};
use core::fmt;

/// The sensor set: noise levels, the fix rate and the seed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SensorConfig<R> {
    /// σ_g: standard deviation of the gyro's white noise per sample
    /// (non-dimensional rate, 1/(a/U)).
    pub gyro_noise: R,
    /// σ_bw: standard deviation of the gyro bias' random-walk step per
    /// control interval.
    pub gyro_bias_walk: R,
    /// σ_b0: standard deviation of the gyro bias at the start of a flight.
    pub gyro_bias_init: R,
    /// σ_a: standard deviation of the accelerometer's white noise on each
    /// body axis (non-dimensional acceleration, U²/a).
    pub accel_noise: R,
    /// σ_p: standard deviation of the position fix on each of x and y
    /// (non-dimensional length, a).
    pub fix_noise: R,
    /// A fix arrives at control intervals 0, P, 2P, …; 0 means never.
    pub fix_period: u32,
    /// Seed of the noise stream.
    pub seed: u64,
}

impl<R: Real> SensorConfig<R> {
    /// The nominal sensor set of `docs/sensors.md` (a consumer MEMS IMU with
    /// airframe vibration, a vision-class position fix at ≈ 22 Hz) with
    /// `seed`.
    pub fn nominal(seed: u64) -> Self {
        Self {
            gyro_noise: R::from_f64(2.0e-4),
            gyro_bias_walk: R::from_f64(2.0e-6),
            gyro_bias_init: R::from_f64(2.0e-3),
            accel_noise: R::from_f64(2.5e-3),
            fix_noise: R::from_f64(0.2),
            fix_period: 4,
            seed,
        }
    }

    /// Perfect sensors: no noise, no bias, a fix every interval.
    pub fn perfect(seed: u64) -> Self {
        Self {
            gyro_noise: R::ZERO,
            gyro_bias_walk: R::ZERO,
            gyro_bias_init: R::ZERO,
            accel_noise: R::ZERO,
            fix_noise: R::ZERO,
            fix_period: 1,
            seed,
        }
    }

    /// Checks that every σ is finite and not negative.
    ///
    /// # Errors
    /// [`SensorError::Invalid`] naming the first bad field.
    pub fn validate(&self) -> Result<(), SensorError> {
        let fields = [
            ("gyro_noise", self.gyro_noise),
            ("gyro_bias_walk", self.gyro_bias_walk),
            ("gyro_bias_init", self.gyro_bias_init),
            ("accel_noise", self.accel_noise),
            ("fix_noise", self.fix_noise),
        ];
        for (name, v) in fields {
            if !v.is_finite() || v < R::ZERO {
                return Err(SensorError::Invalid {
                    field: name,
                    value: v.to_f64(),
                });
            }
        }
        Ok(())
    }
}

/// A sensor configuration or a glider the sensor model cannot describe.
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub enum SensorError {
    /// A σ that is NaN, infinite or negative.
    Invalid {
        /// The field of [`SensorConfig`].
        field: &'static str,
        /// Its value.
        value: f64,
    },
    /// ρ* ≤ 1: a body that is not heavier than the fluid has no gravity
    /// scale in these units.
    NotHeavierThanFluid,
}

impl fmt::Display for SensorError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SensorError::Invalid { field, value } => {
                write!(
                    f,
                    "sensor {field} = {value}: must be finite and not negative"
                )
            }
            SensorError::NotHeavierThanFluid => {
                f.write_str("the sensor model needs rho* > 1 (a body heavier than the fluid)")
            }
        }
    }
}

impl core::error::Error for SensorError {}

/// What the sensors report at the start of one control interval.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Measurement<R> {
    /// Gyro: body rate w plus bias and noise.
    pub gyro: R,
    /// Accelerometer: body-frame specific force (along the major axis, along
    /// the minor axis) plus noise.
    pub accel: [R; 2],
    /// Position fix (x, y) plus noise, at the intervals of the fix period.
    pub fix: Option<[R; 2]>,
}

impl<R: Real> Measurement<R> {
    /// Whether every number it carries is finite.
    pub fn is_finite(&self) -> bool {
        self.gyro.is_finite()
            && self.accel[0].is_finite()
            && self.accel[1].is_finite()
            && match self.fix {
                Some(p) => p[0].is_finite() && p[1].is_finite(),
                None => true,
            }
    }
}

/// The magnitude of gravity in the model's units, 1/((ρ* − 1)·β): the
/// acceleration unit is U²/a = (ρ* − 1)·β·g.
///
/// # Errors
/// [`SensorError::NotHeavierThanFluid`] for ρ* ≤ 1.
pub fn gravity<R: Real>(p: &Params<R>) -> Result<R, SensorError> {
    let excess = p.rho() - R::ONE;
    if !excess.is_finite() || excess <= R::ZERO {
        return Err(SensorError::NotHeavierThanFluid);
    }
    Ok(R::ONE / (excess * p.beta()))
}

/// The body-frame specific force of state `s`: the acceleration of the
/// centre of mass, (u̇ − w·v, v̇ + w·u) with u̇, v̇ from the model's
/// right-hand side, minus gravity (0, −g) rotated into the body frame,
/// (−g·sin θ, −g·cos θ). It does not depend on the torque. `g` is
/// [`gravity`] of the same parameters.
#[inline]
pub fn specific_force<R: Real>(p: &Params<R>, s: &State<R>, g: R) -> [R; 2] {
    let d = p.rhs(s, R::ZERO);
    let (sin_t, cos_t) = s.theta.sin_cos();
    [d.u - s.w * s.v + g * sin_t, d.v + s.w * s.u + g * cos_t]
}

/// SplitMix64 (Steele, Lea & Flood 2014): a 64-bit counter through a
/// bijective mixer; small, fast, and the same on every target.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SplitMix64 {
    state: u64,
}

impl SplitMix64 {
    /// A stream from `seed`.
    pub fn new(seed: u64) -> Self {
        Self { state: seed }
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// A uniform draw in (0, 1) (53 random bits, never 0).
    pub fn uniform_open(&mut self) -> f64 {
        ((self.next_u64() >> 11) as f64 + 0.5) * (1.0 / (1u64 << 53) as f64)
    }

    /// A standard normal draw (Box–Muller, the cosine branch; libm).
    pub fn normal(&mut self) -> f64 {
        let u1 = self.uniform_open();
        let u2 = self.uniform_open();
        libm::sqrt(-2.0 * libm::log(u1)) * libm::cos(2.0 * core::f64::consts::PI * u2)
    }
}

/// The sensors of one flight: the configuration, the gyro bias and the
/// noise stream.
#[derive(Clone, Copy, Debug)]
pub struct Sensors<R: Real> {
    config: SensorConfig<R>,
    params: Params<R>,
    g: R,
    bias: R,
    rng: SplitMix64,
    k: u32,
}

impl<R: Real> Sensors<R> {
    /// The sensors of a glider with `params`; the initial bias is drawn first
    /// from the stream.
    ///
    /// # Errors
    /// A bad configuration, or ρ* ≤ 1.
    pub fn new(config: SensorConfig<R>, params: Params<R>) -> Result<Self, SensorError> {
        config.validate()?;
        let g = gravity(&params)?;
        let mut rng = SplitMix64::new(config.seed);
        let bias = config.gyro_bias_init * R::from_f64(rng.normal());
        Ok(Self {
            config,
            params,
            g,
            bias,
            rng,
            k: 0,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &SensorConfig<R> {
        &self.config
    }

    /// Gravity in the model's units ([`gravity`]).
    pub fn gravity(&self) -> R {
        self.g
    }

    /// The gyro's current bias (truth, for tests and figures).
    pub fn bias(&self) -> R {
        self.bias
    }

    /// Control intervals measured so far.
    pub fn intervals(&self) -> u32 {
        self.k
    }

    /// The measurement of the true state `s` at the start of the next
    /// control interval; then the bias walks one interval.
    ///
    /// The draws, in order: gyro noise, accelerometer noise (u, then v axis),
    /// the fix's noise (x, then y) when a fix is due, the bias step.
    pub fn measure(&mut self, s: &State<R>) -> Measurement<R> {
        let c = self.config;
        let gyro = s.w + self.bias + c.gyro_noise * R::from_f64(self.rng.normal());
        let f = specific_force(&self.params, s, self.g);
        let au = f[0] + c.accel_noise * R::from_f64(self.rng.normal());
        let av = f[1] + c.accel_noise * R::from_f64(self.rng.normal());
        let fix = if c.fix_period > 0 && self.k % c.fix_period == 0 {
            let nx = c.fix_noise * R::from_f64(self.rng.normal());
            let ny = c.fix_noise * R::from_f64(self.rng.normal());
            Some([s.x + nx, s.y + ny])
        } else {
            None
        };
        self.bias += c.gyro_bias_walk * R::from_f64(self.rng.normal());
        self.k = self.k.wrapping_add(1);
        Measurement {
            gyro,
            accel: [au, av],
            fix,
        }
    }
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;
    use crate::integrator::rk4_step;

    fn params() -> Params<f64> {
        Params::new(0.1, 200.0).unwrap()
    }

    #[test]
    fn same_seed_same_bits_other_seed_other_noise() {
        let s = State::at_rest(1.0, -2.0, 0.3);
        let run = |seed| {
            let mut m = Sensors::new(SensorConfig::<f64>::nominal(seed), params()).unwrap();
            (0..50).map(|_| m.measure(&s)).collect::<std::vec::Vec<_>>()
        };
        assert_eq!(run(7), run(7));
        assert_ne!(run(7), run(8));
    }

    #[test]
    fn f32_and_f64_draw_the_same_noise() {
        let s = State::at_rest(1.0, -2.0, 0.3);
        let mut a = Sensors::new(SensorConfig::<f64>::nominal(3), params()).unwrap();
        let c32 = SensorConfig::<f32> {
            gyro_noise: 2.0e-4,
            gyro_bias_walk: 2.0e-6,
            gyro_bias_init: 2.0e-3,
            accel_noise: 2.5e-3,
            fix_noise: 0.2,
            fix_period: 4,
            seed: 3,
        };
        let mut b = Sensors::new(c32, Params::<f32>::new(0.1, 200.0).unwrap()).unwrap();
        for _ in 0..20 {
            let ma = a.measure(&s);
            let mb = b.measure(&s.cast());
            assert!((ma.gyro - mb.gyro as f64).abs() < 1e-6);
            assert_eq!(ma.fix.is_some(), mb.fix.is_some());
            if let (Some(p), Some(q)) = (ma.fix, mb.fix) {
                assert!((p[0] - q[0] as f64).abs() < 1e-5);
            }
        }
    }

    #[test]
    fn fix_arrives_every_period() {
        let s = State::at_rest(0.0, 0.0, 0.0);
        for period in [0u32, 1, 3, 5] {
            let mut c = SensorConfig::<f64>::nominal(1);
            c.fix_period = period;
            let mut m = Sensors::new(c, params()).unwrap();
            for k in 0..40u32 {
                let got = m.measure(&s).fix.is_some();
                assert_eq!(got, period > 0 && k % period == 0, "period {period} k {k}");
            }
        }
    }

    #[test]
    fn perfect_sensors_read_the_truth() {
        let p = params();
        let s = State {
            x: 3.0,
            y: -4.0,
            theta: 0.7,
            u: 0.4,
            v: -0.1,
            w: 0.05,
        };
        let mut m = Sensors::new(SensorConfig::perfect(9), p).unwrap();
        let z = m.measure(&s);
        assert_eq!(z.gyro, s.w);
        assert_eq!(z.fix, Some([s.x, s.y]));
        assert_eq!(z.accel, specific_force(&p, &s, gravity(&p).unwrap()));
    }

    /// The specific force is the inertial acceleration minus gravity: check
    /// it against a finite difference of the inertial velocity along a
    /// trajectory.
    #[test]
    fn specific_force_is_acceleration_minus_gravity() {
        let p = params();
        let g = gravity(&p).unwrap();
        let mut s = State {
            x: 0.0,
            y: 0.0,
            theta: 0.4,
            u: 0.8,
            v: -0.2,
            w: 0.03,
        };
        let h = 1e-4;
        for _ in 0..10 {
            s = rk4_step(&p, &s, 0.1, 0.05);
        }
        let vel = |s: &State<f64>| {
            let (sn, cs) = (libm::sin(s.theta), libm::cos(s.theta));
            [s.u * cs - s.v * sn, s.u * sn + s.v * cs]
        };
        let a = rk4_step(&p, &s, 0.0, h);
        let b = rk4_step(&p, &s, 0.0, -h);
        let (va, vb) = (vel(&a), vel(&b));
        let acc = [(va[0] - vb[0]) / (2.0 * h), (va[1] - vb[1]) / (2.0 * h)];
        // specific force, inertial frame = acc − (0, −g)
        let f_in = [acc[0], acc[1] + g];
        let (sn, cs) = (libm::sin(s.theta), libm::cos(s.theta));
        let f_body = [f_in[0] * cs + f_in[1] * sn, -f_in[0] * sn + f_in[1] * cs];
        let f = specific_force(&p, &s, g);
        assert!((f[0] - f_body[0]).abs() < 1e-7, "{f:?} {f_body:?}");
        assert!((f[1] - f_body[1]).abs() < 1e-7, "{f:?} {f_body:?}");
    }

    #[test]
    fn bias_walks_with_the_configured_spread() {
        // Over many flights, Var(b_K − b_0) = K·σ_bw² and Var(b_0) = σ_b0².
        let s = State::at_rest(0.0, 0.0, 0.0);
        let mut c = SensorConfig::<f64>::nominal(0);
        c.gyro_bias_walk = 1e-3;
        c.gyro_bias_init = 0.01;
        let (n, k) = (2000u64, 100u32);
        let (mut s0, mut sd) = (0.0, 0.0);
        for seed in 0..n {
            c.seed = seed;
            let mut m = Sensors::new(c, params()).unwrap();
            let b0 = m.bias();
            for _ in 0..k {
                m.measure(&s);
            }
            s0 += b0 * b0;
            sd += (m.bias() - b0) * (m.bias() - b0);
        }
        let var0 = s0 / n as f64;
        let vard = sd / n as f64;
        // Sample variances of 2000 draws: relative standard error √(2/2000) ≈ 3 %.
        assert!((var0 / 1e-4 - 1.0).abs() < 0.1, "{var0}");
        assert!((vard / (k as f64 * 1e-6) - 1.0).abs() < 0.1, "{vard}");
    }

    #[test]
    fn normal_draws_have_unit_variance() {
        let mut r = SplitMix64::new(42);
        let n = 100_000;
        let (mut m1, mut m2) = (0.0, 0.0);
        for _ in 0..n {
            let z = r.normal();
            m1 += z;
            m2 += z * z;
        }
        assert!((m1 / n as f64).abs() < 0.01);
        assert!((m2 / n as f64 - 1.0).abs() < 0.02);
    }

    #[test]
    fn bad_config_is_refused() {
        let mut c = SensorConfig::<f64>::nominal(0);
        c.accel_noise = f64::NAN;
        assert!(matches!(
            Sensors::new(c, params()),
            Err(SensorError::Invalid {
                field: "accel_noise",
                ..
            })
        ));
        c = SensorConfig::nominal(0);
        c.fix_noise = -1.0;
        assert!(c.validate().is_err());
        let light = Params::new(0.1, 1.0).unwrap();
        assert_eq!(
            Sensors::new(SensorConfig::nominal(0), light).err(),
            Some(SensorError::NotHeavierThanFluid)
        );
    }
}
