//! # trainer
//!
//! The std side of glider: simulation from the command line, Racer training
//! and its baselines, evaluation, export of policies in the postcard format
//! of `policy-runtime`, experiments and plots. The `glider` binary
//! (`src/main.rs`) is a thin command-line layer over this library.
#![warn(missing_docs)]

pub mod checkpoint;
pub mod eval;
pub mod export;
pub mod flight_meta;
pub mod fsio;
pub mod nn;
#[cfg(feature = "oc")]
pub mod oc;
pub mod plot;
pub mod pool;
pub mod racer;
pub mod randomize;
pub mod robustness;
pub mod simulate;
pub mod study;
pub mod sweep;
pub mod validation;
