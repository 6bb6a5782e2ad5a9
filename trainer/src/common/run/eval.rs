//! What a training run flies to judge a network: the origin flight and the
//! validation set ([`evaluate`], in parallel on the run's threads), and the
//! run's periodic evaluation of its network ([`Evaluator`]). The
//! test set of the final report is the caller's ([`super::Run::train`]'s `test`;
//! `glider train`: [`crate::test_set`]).

use super::checkpointer::Clock;
use super::{Best, RunError, RunInfo};
use crate::common::csvlog::{EvalRow, Log};
use crate::common::evaluate::{metadata, ActorNet};
use crate::common::sensors::{SensorPilot, SensorSpec};
use crate::common::validation::{
    best_leaves_origin_only, confirmation_set, fly_set_with, needs_confirmation, score_selected,
    validation_can_matter, validation_set, ValidationStart, ValidationSummary,
};
use crate::common::{AlgoConfig, Algorithm, EpisodeSummary, TrainError};
use crate::flight::eval::{fly_with_from, EvalError, Flight, Precision};
use glider_core::Objective;
use glider_core::State;
use policy_runtime::Metadata;
use std::path::Path;

/// The runtime form of `algo`'s current network (its actor) and the
/// metadata its policy file would carry: what every evaluation flies.
///
/// # Errors
/// [`EvalError::Untrained`] before training starts; parameters a policy
/// file may not hold.
pub fn actor_net<A: Algorithm>(algo: &A) -> Result<(ActorNet, Metadata), EvalError> {
    let actor = algo.actor().ok_or(EvalError::Untrained)?;
    Ok((ActorNet::new(&actor)?, metadata(algo)))
}

/// The origin flight and the validation flights of `algo`'s current
/// network, flown through the runtime's forward pass on the actor directly
/// (from the run's sensors, if it has them).
///
/// # Errors
/// [`EvalError`].
pub fn evaluate<A: Algorithm>(
    algo: &A,
    precision: Precision,
    set: &[ValidationStart],
) -> Result<(Flight, ValidationSummary), EvalError> {
    let (net, md) = actor_net(algo)?;
    let sensors = algo.config().shared().sensors.as_ref();
    fly_evaluation(&net, &md, precision, set, sensors)
}

/// The flights of [`evaluate`] for the runtime form of the network: the
/// origin flight beside the set's, on rayon's current pool. With `sensors`
/// the network is fed the extended Kalman filter's estimate from that
/// sensor set's readings ([`SensorPilot`], the same readings at every
/// evaluation).
///
/// # Errors
/// A flight that cannot be flown at all (the origin flight's error first).
pub fn fly_evaluation(
    net: &ActorNet,
    md: &Metadata,
    precision: Precision,
    set: &[ValidationStart],
    sensors: Option<&SensorSpec>,
) -> Result<(Flight, ValidationSummary), EvalError> {
    let (origin, flights) = rayon::join(
        || fly_origin(net, md, precision, sensors),
        || fly_each(net, md, precision, set, sensors),
    );
    Ok((origin?, ValidationSummary::of(&flights?)))
}

/// The origin flight of [`fly_evaluation`] alone, on this thread.
///
/// # Errors
/// A flight that cannot be flown at all.
pub fn fly_origin(
    net: &ActorNet,
    md: &Metadata,
    precision: Precision,
    sensors: Option<&SensorSpec>,
) -> Result<Flight, EvalError> {
    match sensors {
        None => {
            let mut n = net.clone();
            crate::flight::eval::fly_with(&mut |s| n.torque(s), md, 0.0, 0.0, precision)
        }
        Some(_) => fly_one(net, md, precision, &State::default(), [1.0; 6], sensors),
    }
}

/// The summary of `net`'s flights from the starts of `set` (the
/// confirmation set, or the validation set after [`fly_origin`]), in
/// parallel as in [`fly_evaluation`].
///
/// # Errors
/// A flight that cannot be flown at all.
pub fn fly_summary(
    net: &ActorNet,
    md: &Metadata,
    precision: Precision,
    set: &[ValidationStart],
    sensors: Option<&SensorSpec>,
) -> Result<ValidationSummary, EvalError> {
    Ok(ValidationSummary::of(&fly_each(
        net, md, precision, set, sensors,
    )?))
}

/// One flight of a copy of `net` from `start` with Ψ scaled by `xi`, from
/// `sensors` if given ([`fly_with_from`]).
fn fly_one(
    net: &ActorNet,
    md: &Metadata,
    precision: Precision,
    start: &State<f64>,
    xi: [f64; 6],
    sensors: Option<&SensorSpec>,
) -> Result<Flight, EvalError> {
    let mut n = net.clone();
    match sensors {
        None => fly_with_from(&mut |s| n.torque(s), md, start, xi, precision),
        Some(spec) => {
            let mut sp = SensorPilot::new(spec, md.beta, md.rho, md.dt, start)
                .map_err(|m| EvalError::Start(format!("sensors: {m}")))?;
            fly_with_from(
                &mut |s| sp.torque(s, &mut |e| n.torque(e)),
                md,
                start,
                xi,
                precision,
            )
        }
    }
}

/// [`fly_set_with`]'s flights of `net` over `set` (from `sensors` if
/// given), each flight with its own copy of the network on rayon's current
/// pool, collected in order: neither the flights nor the first error
/// depend on the pool's size. A flight whose state the controller refuses
/// is `None`.
fn fly_each(
    net: &ActorNet,
    md: &Metadata,
    precision: Precision,
    set: &[ValidationStart],
    sensors: Option<&SensorSpec>,
) -> Result<Vec<Option<Flight>>, EvalError> {
    use rayon::prelude::*;
    let flights: Vec<Result<Option<Flight>, EvalError>> = set
        .par_iter()
        .map(|v| match sensors {
            None => {
                let mut n = net.clone();
                fly_set_with(&mut |s| n.torque(s), md, std::slice::from_ref(v), precision)
                    .map(|mut f| f.pop().flatten())
            }
            Some(_) => match fly_one(net, md, precision, &v.state, v.xi, sensors) {
                Ok(f) => Ok(Some(f)),
                Err(EvalError::State { .. }) => Ok(None),
                Err(e) => Err(e),
            },
        })
        .collect();
    flights.into_iter().collect()
}

/// The periodic evaluation of a run's network ([`Evaluator::evaluate`]): the
/// origin flight, the validation set (skipped where it cannot change the
/// selection), the confirmation set, the `evals.csv` row and keep-best.
pub(super) struct Evaluator {
    /// The validation set.
    pub(super) vset: Vec<ValidationStart>,
    /// The confirmation set.
    cset: Vec<ValidationStart>,
    /// The run's threads, for the flights (the result does not depend on
    /// how many).
    pool: rayon::ThreadPool,
    /// The run's objective is energy (the score's cost).
    energy: bool,
    /// The run's sensors ([`Shared::sensors`](crate::common::Shared::sensors)).
    sensors: Option<SensorSpec>,
}

impl Evaluator {
    /// The evaluations of a run of `cfg`.
    ///
    /// # Errors
    /// [`TrainError::Threads`].
    pub(super) fn new(cfg: &impl AlgoConfig) -> Result<Self, RunError> {
        let shared = cfg.shared();
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(shared.threads)
            .thread_name(|i| format!("eval-{i}"))
            .build()
            .map_err(|e| RunError::Train(TrainError::Threads(std::io::Error::other(e))))?;
        Ok(Self {
            vset: validation_set(cfg),
            cset: confirmation_set(cfg),
            pool,
            energy: shared.objective == Objective::Energy,
            sensors: shared.sensors.clone(),
        })
    }

    /// Evaluates `algo`'s network after episode `s`: writes its row to
    /// `evals` (with the wall-clock once flown), and makes it the run's
    /// best (`info.best`; with keep-best also `best`, a checkpoint) if it
    /// scores better than the best so far.
    ///
    /// # Errors
    /// A flight that cannot be flown, I/O.
    pub(super) fn evaluate<A: Algorithm>(
        &self,
        algo: &A,
        s: &EpisodeSummary,
        clock: &Clock,
        info: &mut RunInfo,
        evals: &mut Log<EvalRow>,
        best: &Path,
    ) -> Result<(), RunError> {
        let (net, md) = actor_net(algo)?;
        let (f, val, skipped) = self.fly(&net, &md, info, s.episode)?;
        // A network perfect on the validation set is confirmed on the
        // confirmation set (if the run has one).
        let conf = if needs_confirmation(&val, self.cset.len()) {
            Some(self.pool.install(|| {
                fly_summary(&net, &md, Precision::F64, &self.cset, self.sensors.as_ref())
            })?)
        } else {
            None
        };
        evals.write(&EvalRow::of(s, clock.wall(), &f, &val).with_confirmation(conf.as_ref()))?;
        let sc = score_selected(&f, &val, conf.as_ref(), self.energy, info.selection());
        if !skipped && info.best.as_ref().map_or(true, |b| sc < b.score) {
            if info.keep_best {
                algo.save(best)?;
            }
            if info.perfect_since.is_none() && best_leaves_origin_only(Some(&sc)) {
                info.perfect_since = Some(s.episode);
            }
            info.best = Some(Best {
                episode: s.episode,
                score: sc,
                flight: f,
            });
        }
        Ok(())
    }

    /// The origin flight and the validation set's summary, and whether the
    /// validation flights were skipped. Once the best network is perfect on
    /// the validation set and within the tolerance from the origin, a
    /// network whose origin flight misses the tolerance cannot replace it:
    /// its validation flights are skipped (the row's `val_flights` is 0).
    /// The selection is the same as with them.
    fn fly(
        &self,
        net: &ActorNet,
        md: &Metadata,
        info: &RunInfo,
        episode: u64,
    ) -> Result<(Flight, ValidationSummary, bool), EvalError> {
        let may_skip = !info.eval_all
            && !self.vset.is_empty()
            && info.perfect_since.is_some_and(|p| episode > p);
        if !may_skip {
            let (f, val) = self.pool.install(|| {
                fly_evaluation(net, md, Precision::F64, &self.vset, self.sensors.as_ref())
            })?;
            return Ok((f, val, false));
        }
        let f = fly_origin(net, md, Precision::F64, self.sensors.as_ref())?;
        if validation_can_matter(info.best.as_ref().map(|b| &b.score), &f, info.selection()) {
            let val = self.pool.install(|| {
                fly_summary(net, md, Precision::F64, &self.vset, self.sensors.as_ref())
            })?;
            Ok((f, val, false))
        } else {
            Ok((f, ValidationSummary::of(&[]), true))
        }
    }
}
