//! The sensor conditions of `glider robustness --sensors FILE.toml`: the
//! sensor set and feed of [`crate::common::sensors`] a condition flies
//! with, and the trace of a flight's estimate against its truth that the
//! estimation figures draw.

pub use crate::common::sensors::{Feed, SensorFlight, SensorSpec};
use serde::{Deserialize, Serialize};

/// The sensor part of a condition.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SensorCondition {
    /// The file it came from.
    pub file: String,
    /// The sensor set.
    pub spec: SensorSpec,
    /// What the policy is fed.
    pub feed: Feed,
}

/// One interval of a traced flight: the truth, what the policy was fed and
/// (for the filter) its standard deviations, each in (x, y, θ, u, v, w).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TraceRow {
    /// Time at the interval's start.
    pub t: f64,
    /// The true state.
    pub truth: [f64; 6],
    /// The state the policy was given.
    pub fed: [f64; 6],
    /// The filter's σ of each component (NaN for the raw feed).
    pub sd: [f64; 6],
}
