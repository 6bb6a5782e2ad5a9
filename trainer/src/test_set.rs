//! The test-set figures of a trained policy for `glider train`'s JSON
//! report ([`test_figures`]): the flights of `glider robustness --starts
//! train --sigma 0 --flights 1000` (seed [`TEST_SEED`]), disjoint from the
//! validation set. The run loop ([`crate::common::run`]) is handed them,
//! so that it does not depend on [`crate::robustness`].

use crate::common::run::RunError;
use crate::common::validation::TEST_SEED;
use crate::flight::eval::Precision;
use crate::robustness::report::{summarise, ConditionSummary};
use crate::robustness::{run, Condition, StartSet, Study};
use serde::Serialize;

/// Flights of the test set flown for the JSON report (the flights of
/// `glider robustness --starts train --sigma 0 --flights 1000`).
pub const TEST_FLIGHTS: u64 = 1000;

/// The test set's figures of the policy in `bytes`.
///
/// # Errors
/// [`RunError::Test`]: a policy that cannot be flown.
pub fn test_figures(bytes: &[u8]) -> Result<TestReport, RunError> {
    let study = Study {
        conditions: vec![Condition::model_noise(0.0)],
        flights: TEST_FLIGHTS,
        starts: StartSet::Train,
        seed: TEST_SEED,
        precision: Precision::F64,
    };
    let r = run(bytes, &study, &|| {}).map_err(|e| RunError::Test(Box::new(e)))?;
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
