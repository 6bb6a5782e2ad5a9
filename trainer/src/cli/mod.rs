//! Subcommands of the `glider` binary, one module each.
pub mod plot;
pub mod simulate;
