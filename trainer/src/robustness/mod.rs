//! Robustness and generalisation of a policy (paper §4, Fig. 4): many
//! deterministic closed-loop flights from unseen starts, with the model's
//! closure Ψ = {A, B, μ, ν, C_T, C_R} perturbed by proportional log-normal
//! noise, and with the disturbances a real MAV meets (sensor noise, actuator
//! delay, torque quantisation).
//!
//! Every flight has its own random stream, derived from the seed, the
//! condition's index and the flight's index, so the flights are the same
//! for any thread count. A flight at σ = 0 without disturbances is exactly
//! the flight of `glider eval` ([`crate::flight::eval::fly`]) from the same start.
//!
//! Pieces: [`Condition`] (what is perturbed), [`StartSet`] (where flights
//! start), [`run`] (all flights, in parallel), [`report`] (the summary
//! statistics), [`figures`] (envelopes, starts, landing scatter).

pub mod estimation_figures;
pub mod figures;
mod flight;
pub mod report;
pub mod sensors;

use flight::Pilot;
pub use flight::{fly_perturbed, FlightRecord, Path2};

use crate::common::randomize::lognormal_factor;
use crate::flight::eval::{EvalError, Precision};
use glider_core::{height_above_ground, training_start, State};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Names of the closure parameters Ψ in the order of [`glider_core::Closure::scaled`].
pub const PSI: [&str; 6] = ["A", "B", "mu", "nu", "C_T", "C_R"];

/// At most this many distinct starts are kept as nominal trajectories for
/// the starts figure.
pub const MAX_FIGURE_STARTS: usize = 64;

/// The x positions of the `paper` start set (rest, θ = 0): −40 … 40 in
/// steps of 5, most of them outside the training range U(−10, 10).
pub fn paper_starts() -> Vec<State<f64>> {
    (0..=16)
        .map(|i| State {
            x: -40.0 + 5.0 * i as f64,
            ..State::default()
        })
        .collect()
}

impl From<crate::fsio::InputError> for RobustnessError {
    fn from(e: crate::fsio::InputError) -> Self {
        RobustnessError::StartInput(e)
    }
}

/// Bad input to a robustness study.
#[derive(Debug, thiserror::Error)]
pub enum RobustnessError {
    /// A parameter that cannot be used (σ < 0, no flights, …).
    #[error("{0}")]
    Invalid(String),
    /// The start file cannot be read.
    #[error("cannot read the start file {path}")]
    StartFile {
        /// The file.
        path: String,
        /// The cause.
        #[source]
        source: csv::Error,
    },
    /// The start file is missing, not a regular file, or too large.
    /// (The OS error is part of the message, not a `source`, so that an
    /// error chain says it once.)
    #[error("start file: {0}")]
    StartInput(crate::fsio::InputError),
    /// A start state that cannot be flown.
    #[error("start {index} ({state}): {problem}")]
    BadStart {
        /// 0-based row.
        index: usize,
        /// The state, as text.
        state: String,
        /// What is wrong with it.
        problem: String,
    },
    /// The policy cannot be flown.
    #[error(transparent)]
    Eval(#[from] EvalError),
}

/// What is perturbed in one set of flights. Each disturbance is reported in
/// a condition of its own.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Condition {
    /// Short name, e.g. `sigma=0.2` or `delay=1`.
    pub name: String,
    /// σ of the log-normal factor on each parameter of Ψ (0: nominal).
    pub sigma: f64,
    /// Gaussian noise on each observation feature, as a fraction of the
    /// feature's standardisation scale (its standard deviation in training).
    pub obs_noise: f64,
    /// The torque computed at interval k is applied at interval k + delay
    /// (zero torque until then).
    pub delay: u32,
    /// Torque quantised to this many bits (2^b levels evenly over [−1, 1]);
    /// 0: not quantised.
    pub quantize_bits: u32,
    /// Flying from sensors: the sensor set and what the policy is fed
    /// (none: the policy sees the true state).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sensors: Option<sensors::SensorCondition>,
}

impl Condition {
    /// The nominal model with no disturbance, or model noise σ.
    pub fn model_noise(sigma: f64) -> Self {
        Self {
            name: format!("sigma={sigma}"),
            sigma,
            obs_noise: 0.0,
            delay: 0,
            quantize_bits: 0,
            sensors: None,
        }
    }

    /// Whether nothing is random in this condition.
    pub fn is_deterministic(&self) -> bool {
        self.sigma == 0.0 && self.obs_noise == 0.0 && self.sensors.is_none()
    }

    fn check(&self) -> Result<(), RobustnessError> {
        let bad = |m: String| Err(RobustnessError::Invalid(m));
        if !(self.sigma.is_finite() && self.sigma >= 0.0 && self.sigma <= 10.0) {
            return bad(format!("sigma must be in [0, 10], got {}", self.sigma));
        }
        if !(self.obs_noise.is_finite() && self.obs_noise >= 0.0 && self.obs_noise <= 10.0) {
            return bad(format!(
                "obs-noise must be in [0, 10], got {}",
                self.obs_noise
            ));
        }
        if self.delay > 100 {
            return bad(format!(
                "delay must be at most 100 intervals, got {}",
                self.delay
            ));
        }
        if let Some(s) = &self.sensors {
            s.spec.check().map_err(RobustnessError::Invalid)?;
        }
        if self.quantize_bits == 1 || self.quantize_bits > 24 {
            return bad(format!(
                "quantize must be 2 … 24 bits, got {}",
                self.quantize_bits
            ));
        }
        Ok(())
    }
}

/// Where the flights start.
#[derive(Clone, Debug, PartialEq)]
pub enum StartSet {
    /// Flight i starts at `states[i % len]`.
    Fixed(Vec<State<f64>>),
    /// Each flight draws its start from the training distribution
    /// ([`training_start`]) with its own stream.
    Train,
}

impl StartSet {
    /// Checks every fixed start: finite and above the ground.
    ///
    /// # Errors
    /// [`RobustnessError::BadStart`] naming the first bad start.
    pub fn check(&self) -> Result<(), RobustnessError> {
        if let StartSet::Fixed(states) = self {
            if states.is_empty() {
                return Err(RobustnessError::Invalid("the start set is empty".into()));
            }
            for (index, s) in states.iter().enumerate() {
                let problem = if ![s.x, s.y, s.theta, s.u, s.v, s.w]
                    .iter()
                    .all(|v| v.is_finite())
                {
                    Some("not finite")
                } else if height_above_ground(s) <= 0.0 {
                    Some("on or below the ground")
                } else if s.theta.abs() > 1e4 || [s.u, s.v, s.w].iter().any(|v| v.abs() > 1e3) {
                    Some("|θ| must be at most 1e4 and |u|, |v|, |w| at most 1e3")
                } else {
                    None
                };
                if let Some(p) = problem {
                    return Err(RobustnessError::BadStart {
                        index,
                        state: format!(
                            "x={} y={} theta={} u={} v={} w={}",
                            s.x, s.y, s.theta, s.u, s.v, s.w
                        ),
                        problem: p.into(),
                    });
                }
            }
        }
        Ok(())
    }

    /// Reads start states from a CSV with the columns `x,y,theta,u,v,w`.
    ///
    /// # Errors
    /// The file cannot be read or parsed, or a start is bad.
    pub fn from_csv(path: &Path) -> Result<Self, RobustnessError> {
        #[derive(Deserialize)]
        struct Row {
            x: f64,
            y: f64,
            theta: f64,
            u: f64,
            v: f64,
            w: f64,
        }
        let err = |source| RobustnessError::StartFile {
            path: path.display().to_string(),
            source,
        };
        let file = crate::fsio::open_table(path, crate::fsio::MAX_CSV_BYTES)?;
        let mut rdr = csv::Reader::from_reader(file);
        let mut states = Vec::new();
        for row in rdr.deserialize::<Row>() {
            let r = row.map_err(err)?;
            states.push(State {
                x: r.x,
                y: r.y,
                theta: r.theta,
                u: r.u,
                v: r.v,
                w: r.w,
            });
        }
        let set = StartSet::Fixed(states);
        set.check()?;
        Ok(set)
    }

    /// The distinct starts to draw in the starts figure (at most
    /// [`MAX_FIGURE_STARTS`]); for `Train`, the first flights' starts.
    fn figure_starts(&self, seed: u64) -> Vec<State<f64>> {
        match self {
            StartSet::Fixed(s) => s.iter().take(MAX_FIGURE_STARTS).copied().collect(),
            StartSet::Train => (0..MAX_FIGURE_STARTS as u64)
                .map(|i| self.start(&mut flight_rng(seed, u64::MAX, i)))
                .collect(),
        }
    }

    fn start(&self, rng: &mut ChaCha8Rng) -> State<f64> {
        match self {
            StartSet::Fixed(_) => unreachable!("fixed starts are indexed"),
            StartSet::Train => training_start([rng.gen(), rng.gen(), rng.gen(), rng.gen()]),
        }
    }

    fn start_for(&self, flight: u64, rng: &mut ChaCha8Rng) -> State<f64> {
        match self {
            StartSet::Fixed(s) => s[(flight % s.len() as u64) as usize],
            StartSet::Train => self.start(rng),
        }
    }
}

/// The starts of the first `n` flights of `glider robustness --starts train
/// --seed SEED` in a condition without model noise (σ = 0, which draws no
/// ξ): with the default seed [`crate::common::validation::TEST_SEED`], the test set
/// that the validation set of training is disjoint from.
pub fn train_starts(seed: u64, n: u64) -> Vec<State<f64>> {
    (0..n)
        .map(|i| StartSet::Train.start(&mut flight_rng(seed, 0, i)))
        .collect()
}

/// The random stream of one flight: a function of the seed, the condition
/// and the flight only (never of the thread that flies it).
fn flight_rng(seed: u64, condition: u64, flight: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(condition.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ flight);
    rng
}

/// Everything a study needs besides the policy.
#[derive(Clone, Debug)]
pub struct Study {
    /// The conditions, flown in this order.
    pub conditions: Vec<Condition>,
    /// Flights per condition.
    pub flights: u64,
    /// Where they start.
    pub starts: StartSet,
    /// The seed of every random draw.
    pub seed: u64,
    /// Precision of the simulated body.
    pub precision: Precision,
}

impl Study {
    /// Checks the whole study before anything is flown.
    ///
    /// # Errors
    /// [`RobustnessError`] naming the first problem.
    pub fn check(&self) -> Result<(), RobustnessError> {
        if self.conditions.is_empty() {
            return Err(RobustnessError::Invalid("no condition to fly".into()));
        }
        if self.flights == 0 || self.flights > 10_000_000 {
            return Err(RobustnessError::Invalid(format!(
                "flights must be 1 … 10^7, got {}",
                self.flights
            )));
        }
        for c in &self.conditions {
            c.check()?;
        }
        self.starts.check()
    }
}

/// Flight `i` of condition `ci`: its own stream draws ξ, then the start
/// (for `train` starts), then the sensor noise.
fn fly_indexed(
    pilot: &Pilot<'_>,
    study: &Study,
    ci: usize,
    cond: &Condition,
    i: u64,
) -> Result<(FlightRecord, Path2), EvalError> {
    let mut rng = flight_rng(study.seed, ci as u64, i);
    let xi: [f64; 6] = std::array::from_fn(|_| lognormal_factor(&mut rng, cond.sigma));
    let start = study.starts.start_for(i, &mut rng);
    let mut p = Path2::new();
    let mut rec = pilot.fly(cond, start, xi, study.precision, &mut rng, Some(&mut p))?;
    rec.condition = ci;
    rec.flight = i;
    Ok((rec, p))
}

/// Flights `0..n` of the sensor condition `cond`, each traced interval by
/// interval, drawn from the random streams of condition `stream` (so two
/// feeds of one sensor set can be traced on the same starts and the same
/// sensor noise): the flight `i` of condition `stream` in `flights.csv` when
/// `cond` is that condition.
///
/// # Errors
/// A policy that cannot be flown.
pub fn traces(
    bytes: &[u8],
    study: &Study,
    cond: &Condition,
    stream: usize,
    n: u64,
) -> Result<Vec<(FlightRecord, Vec<sensors::TraceRow>)>, RobustnessError> {
    let pilot = Pilot::new(bytes)?;
    let out = (0..n)
        .into_par_iter()
        .map(|i| {
            let mut rng = flight_rng(study.seed, stream as u64, i);
            let xi: [f64; 6] = std::array::from_fn(|_| lognormal_factor(&mut rng, cond.sigma));
            let start = study.starts.start_for(i, &mut rng);
            let mut t = Vec::new();
            let rec = pilot.fly_traced(cond, start, xi, study.precision, &mut rng, &mut t)?;
            Ok((rec, t))
        })
        .collect::<Result<Vec<_>, EvalError>>()?;
    Ok(out)
}

/// The result of a study.
#[derive(Clone, Debug)]
pub struct StudyResult {
    /// Every flight, condition by condition, in flight order.
    pub flights: Vec<FlightRecord>,
    /// Per condition: the x–y envelope of all its trajectories.
    pub envelopes: Vec<figures::Envelope>,
    /// The nominal trajectories (σ = 0, no disturbance) from the distinct
    /// starts, for the starts figure.
    pub nominal_paths: Vec<Path2>,
}

/// Flies every flight of `study` with the policy in `bytes`, in parallel
/// on rayon's current pool; `progress` is called once per finished flight.
///
/// # Errors
/// A policy that cannot be flown, or a study that fails [`Study::check`].
pub fn run(
    bytes: &[u8],
    study: &Study,
    progress: &(dyn Fn() + Sync),
) -> Result<StudyResult, RobustnessError> {
    study.check()?;
    let pilot = Pilot::new(bytes)?;
    let nominal = Condition::model_noise(0.0);
    let nominal_paths = study
        .starts
        .figure_starts(study.seed)
        .par_iter()
        .map(|&s| {
            let mut p = Path2::new();
            let mut rng = flight_rng(study.seed, u64::MAX - 1, 0);
            pilot
                .fly(
                    &nominal,
                    s,
                    [1.0; 6],
                    study.precision,
                    &mut rng,
                    Some(&mut p),
                )
                .map(|_| p)
        })
        .collect::<Result<Vec<_>, _>>()?;
    let mut flights = Vec::with_capacity(study.conditions.len() * study.flights as usize);
    let mut envelopes = Vec::new();
    for (ci, cond) in study.conditions.iter().enumerate() {
        // Chunks bound the memory held by the trajectories of the envelope.
        let mut env = figures::Envelope::new();
        if cond.is_deterministic() {
            if let StartSet::Fixed(states) = &study.starts {
                // Nothing random: flight i is flight i mod (distinct starts).
                let n = (states.len() as u64).min(study.flights);
                let once: Vec<(FlightRecord, Path2)> = (0..n)
                    .into_par_iter()
                    .map(|i| fly_indexed(&pilot, study, ci, cond, i))
                    .collect::<Result<Vec<_>, EvalError>>()?;
                for (_, p) in &once {
                    env.add(p);
                }
                for i in 0..study.flights {
                    let mut rec = once[(i % n) as usize].0.clone();
                    rec.flight = i;
                    flights.push(rec);
                    progress();
                }
                envelopes.push(env);
                continue;
            }
        }
        let chunk = 4096u64;
        let mut first = 0u64;
        while first < study.flights {
            let last = (first + chunk).min(study.flights);
            let done: Vec<(FlightRecord, Path2)> = (first..last)
                .into_par_iter()
                .map(|i| {
                    let r = fly_indexed(&pilot, study, ci, cond, i);
                    progress();
                    r
                })
                .collect::<Result<Vec<_>, EvalError>>()?;
            for (rec, p) in done {
                env.add(&p);
                flights.push(rec);
            }
            first = last;
        }
        envelopes.push(env);
    }
    Ok(StudyResult {
        flights,
        envelopes,
        nominal_paths,
    })
}
