//! # policy-runtime-capi
//!
//! The C ABI of `policy-runtime`, for C/C++ flight stacks: validate a
//! policy blob into caller-owned storage, read its architecture and
//! metadata, and run its controller (state in, torque out; or raw
//! observation in, torque out). Plus a small software-in-the-loop plant
//! (`glider_sim_*`: `glider-core`'s f32 body and task) so that a C program
//! can fly the closed loop exactly as the Rust firmware does, and the state
//! estimator (`glider_estimator_*`: `glider-estimator`'s extended Kalman
//! filter, fed the sensor readings, handing the controller its state).
//!
//! * No allocation: every object lives in storage the caller owns
//!   ([`GliderPolicy`], [`GliderSim`], the `scratch` floats).
//! * No unwinding: the static library is built with `panic = "abort"`
//!   (`cargo build -p policy-runtime-capi --profile capi`), and no panic is
//!   reachable from any input: every defect is a [`GliderStatus`].
//! * Every function returns a [`GliderStatus`] (or a plain value that
//!   cannot fail); `GLIDER_STATUS_OK` is 0.
//!
//! The header `include/glider_policy.h` is generated from this crate by
//! cbindgen (`tests/header.rs` fails when it is stale; regenerate with
//! `GLIDER_BLESS=1 cargo test -p policy-runtime-capi --test header`). The
//! integration guide is `docs/c-integration.md`.
#![cfg_attr(target_os = "none", no_std)]
#![warn(missing_docs)]
#![deny(unsafe_op_in_unsafe_fn)]

mod controller;
mod estimator;
mod sim;
mod status;

pub use controller::*;
pub use estimator::*;
pub use sim::*;
pub use status::*;

use core::ffi::c_char;

/// The policy file format version this library reads
/// (`policy_runtime::FORMAT_VERSION`).
pub const GLIDER_FORMAT_VERSION: u16 = 1;

/// Number of observation features a controller policy takes
/// (`u, v, w, x, y, cos θ, sin θ`).
pub const GLIDER_N_FEATURES: usize = 7;

/// Most hidden layers a policy may have.
pub const GLIDER_MAX_HIDDEN_LAYERS: usize = 8;

/// Longest policy name in bytes.
pub const GLIDER_MAX_NAME_LEN: usize = 64;

/// Bytes of [`GliderMetadata`]'s `name`: the longest name plus a NUL.
pub const GLIDER_NAME_BUF_LEN: usize = 65;

const _: () = assert!(GLIDER_NAME_BUF_LEN == GLIDER_MAX_NAME_LEN + 1);

/// This library's version, `"MAJOR.MINOR.PATCH"`, NUL-terminated, static.
#[no_mangle]
pub extern "C" fn glider_library_version() -> *const c_char {
    concat!(env!("CARGO_PKG_VERSION"), "\0").as_ptr().cast()
}

/// The policy file format version this library reads.
#[no_mangle]
pub extern "C" fn glider_format_version() -> u16 {
    policy_runtime::FORMAT_VERSION
}

#[cfg(target_os = "none")]
#[panic_handler]
fn panic(_: &core::panic::PanicInfo<'_>) -> ! {
    // Not reachable from any input (see the crate docs); if it ever were,
    // stop here rather than run on with a broken invariant.
    loop {
        core::hint::spin_loop();
    }
}
