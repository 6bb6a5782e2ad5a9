//! What the glider's board crates (`firmware/qemu-cortex-m4`,
//! `firmware/stm32f405`) share, written once: their build script
//! (feature `build`, std, on the host: [`build::embed_policy`]) and the peak
//! stack measurement (feature `stack`, no_std, Cortex-M: [`stack`]).
#![cfg_attr(not(feature = "build"), no_std)]

#[cfg(feature = "build")]
pub mod build;
#[cfg(feature = "stack")]
pub mod stack;
