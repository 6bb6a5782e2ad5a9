//! # trainer
//!
//! The std side of glider: simulation from the command line, training
//! (Racer, and the paper's comparison algorithms), evaluation, export of
//! policies in the postcard format of `policy-runtime`, experiments and
//! plots. The `glider` binary (`src/main.rs`) is a thin command-line layer
//! over this library.
//!
//! Training: [`common`] holds the parts every algorithm shares (network,
//! memories, standardisation, rollouts, evaluation, checkpoints, logs, the
//! run loop); [`algos`] the algorithms.
#![warn(missing_docs)]

pub mod algos;
pub mod common;
pub mod export;
pub mod flight;
pub mod fsio;
pub mod imitate;
#[cfg(feature = "oc")]
pub mod oc;
pub mod plot;
pub mod pool;
pub mod robustness;
pub mod study;
pub mod sweep;
pub mod test_set;
