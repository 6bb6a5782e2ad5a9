//! Subcommands of the `glider` binary, one module each.
pub mod eval;
pub mod export;
pub mod hil;
pub mod oc;
pub mod plot;
pub mod robustness;
pub mod simulate;
pub mod study;
pub mod sweep;
pub mod train;
