//! What a training run flies to judge a network: the origin flight and the
//! validation set ([`evaluate`], in parallel on the run's threads). The
//! test set of the final report is the caller's ([`super::Run::train`]'s `test`;
//! `glider train`: [`crate::test_set`]).

use crate::common::evaluate::{metadata, ActorNet};
use crate::common::Algorithm;
use crate::eval::{EvalError, Flight, Precision};
use crate::validation::{fly_set_with, ValidationStart, ValidationSummary};
use policy_runtime::Metadata;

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
/// network, flown through the runtime's forward pass on the actor directly.
///
/// # Errors
/// [`EvalError`].
pub fn evaluate<A: Algorithm>(
    algo: &A,
    precision: Precision,
    set: &[ValidationStart],
) -> Result<(Flight, ValidationSummary), EvalError> {
    let (net, md) = actor_net(algo)?;
    fly_evaluation(&net, &md, precision, set)
}

/// The flights of [`evaluate`] for the runtime form of the network: the
/// origin flight beside the set's, on rayon's current pool.
///
/// # Errors
/// A flight that cannot be flown at all (the origin flight's error first).
pub fn fly_evaluation(
    net: &ActorNet,
    md: &Metadata,
    precision: Precision,
    set: &[ValidationStart],
) -> Result<(Flight, ValidationSummary), EvalError> {
    let (origin, flights) = rayon::join(
        || fly_origin(net, md, precision),
        || fly_each(net, md, precision, set),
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
) -> Result<Flight, EvalError> {
    let mut n = net.clone();
    crate::eval::fly_with(&mut |s| n.torque(s), md, 0.0, 0.0, precision)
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
) -> Result<ValidationSummary, EvalError> {
    Ok(ValidationSummary::of(&fly_each(net, md, precision, set)?))
}

/// [`fly_set_with`] of `net` over `set`, each flight with its own copy of
/// the network on rayon's current pool, collected in order: neither the
/// flights nor the first error depend on the pool's size.
fn fly_each(
    net: &ActorNet,
    md: &Metadata,
    precision: Precision,
    set: &[ValidationStart],
) -> Result<Vec<Option<Flight>>, EvalError> {
    use rayon::prelude::*;
    let flights: Vec<Result<Option<Flight>, EvalError>> = set
        .par_iter()
        .map(|v| {
            let mut n = net.clone();
            fly_set_with(&mut |s| n.torque(s), md, std::slice::from_ref(v), precision)
                .map(|mut f| f.pop().flatten())
        })
        .collect();
    flights.into_iter().collect()
}
