//! Subcommands of the `glider` binary, one module each.
pub mod simulate;
