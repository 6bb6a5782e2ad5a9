//! What a training run flies to judge a network: the origin flight and the
//! validation set ([`evaluate`], in parallel on the run's threads), and the
//! test set of the final report ([`test_figures`]).

use super::RunError;
use crate::common::evaluate::{metadata, ActorNet};
use crate::common::Algorithm;
use crate::eval::{EvalError, Flight, Precision};
use crate::robustness::report::{summarise, ConditionSummary};
use crate::validation::{fly_set_with, ValidationStart, ValidationSummary, TEST_SEED};
use serde::Serialize;

/// Flights of the test set flown for the JSON report (the flights of
/// `glider robustness --starts train --sigma 0 --flights 1000`).
pub const TEST_FLIGHTS: u64 = 1000;

/// The origin flight and the validation flights of `algo`'s current
/// network, flown through the runtime's forward pass on the actor directly.
///
/// # Errors
/// [`EvalError`].
pub fn evaluate<A: Algorithm>(
    algo: &A,
    precision: Precision,
    set: &[ValidationStart],
) -> Result<(Flight, ValidationSummary), EvalError> {
    let actor = algo.actor().ok_or(EvalError::Untrained)?;
    let net = ActorNet::new(&actor)?;
    fly_evaluation(&net, &metadata(algo), precision, set)
}

/// The flights of [`evaluate`] for the runtime form of the network.
///
/// # Errors
/// A flight that cannot be flown at all.
pub fn fly_evaluation(
    net: &ActorNet,
    md: &policy_runtime::Metadata,
    precision: Precision,
    set: &[ValidationStart],
) -> Result<(Flight, ValidationSummary), EvalError> {
    use rayon::prelude::*;
    // The origin flight (index 0) and the set's, each with its own copy of
    // the network, on rayon's current pool; collected in order, so that
    // neither the result nor the first error depends on the pool's size.
    let mut flights: Vec<Result<Option<Flight>, EvalError>> = (0..=set.len())
        .into_par_iter()
        .map(|i| {
            let mut n = net.clone();
            let mut pilot = |s: &glider_core::State<f32>| n.torque(s);
            if i == 0 {
                return crate::eval::fly_with(&mut pilot, md, 0.0, 0.0, precision).map(Some);
            }
            let one = std::slice::from_ref(&set[i - 1]);
            fly_set_with(&mut pilot, md, one, precision).map(|mut v| v.pop().flatten())
        })
        .collect();
    let origin = flights.remove(0)?.ok_or(EvalError::Untrained)?;
    let val: Vec<Option<Flight>> = flights.into_iter().collect::<Result<_, _>>()?;
    Ok((origin, ValidationSummary::of(&val)))
}

/// The summary of `net`'s flights from the starts of `set` (the
/// confirmation set), in parallel as in [`fly_evaluation`].
///
/// # Errors
/// A flight that cannot be flown at all.
pub fn fly_summary(
    net: &ActorNet,
    md: &policy_runtime::Metadata,
    precision: Precision,
    set: &[ValidationStart],
) -> Result<ValidationSummary, EvalError> {
    use rayon::prelude::*;
    let flights: Vec<Result<Option<Flight>, EvalError>> = set
        .par_iter()
        .map(|v| {
            let mut n = net.clone();
            let mut pilot = |s: &glider_core::State<f32>| n.torque(s);
            fly_set_with(&mut pilot, md, std::slice::from_ref(v), precision)
                .map(|mut f| f.pop().flatten())
        })
        .collect();
    let flights: Vec<Option<Flight>> = flights.into_iter().collect::<Result<_, _>>()?;
    Ok(ValidationSummary::of(&flights))
}

/// The test set's figures of the policy in `bytes`: the flights of
/// `glider robustness --starts train --sigma 0 --flights 1000` (seed
/// [`TEST_SEED`]), disjoint from the validation set.
///
/// # Errors
/// A policy that cannot be flown.
pub fn test_figures(bytes: &[u8]) -> Result<TestReport, RunError> {
    use crate::robustness::{run, Condition, StartSet, Study};
    let study = Study {
        conditions: vec![Condition::model_noise(0.0)],
        flights: TEST_FLIGHTS,
        starts: StartSet::Train,
        seed: TEST_SEED,
        precision: Precision::F64,
    };
    let r = run(bytes, &study, &|| {}).map_err(RunError::Test)?;
    Ok(TestReport {
        seed: TEST_SEED,
        summary: summarise(0, &study.conditions[0], &r.flights),
    })
}

/// The test-set part of the JSON report.
#[derive(Debug, Serialize)]
pub struct TestReport {
    /// The seed of `glider robustness` whose starts were flown.
    pub seed: u64,
    /// What the flights did.
    pub summary: ConditionSummary,
}
