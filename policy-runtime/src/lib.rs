//! # policy-runtime
//!
//! What a flight controller links to fly a learned glider policy: a
//! fixed-size f32 multilayer perceptron, the postcard policy file it is
//! stored in, and the `state → torque` controller. `no_std`, no
//! allocation, no panics on data. The trainer depends on this crate (not the
//! other way round) and calls the same forward-pass code, so host and
//! microcontroller compute the same bits.
//!
//! ## Flying a policy from flash
//! ```
//! # use policy_runtime::*;
//! # let spec = PolicySpec {
//! #     arch: Arch::new(7, &[4, 4], Activation::Softsign, 1).unwrap(),
//! #     mean: vec![0.0; 7], scale: vec![1.0; 7],
//! #     weights: vec![0.01; 4 * 8 + 4 * 5 + 5],
//! #     metadata: Metadata { beta: 0.1, rho: 200.0, objective: Objective::Time, dt: 0.5,
//! #         substeps: 100, seed: 1, training_steps: 0, eval: None },
//! #     name: "doc".into(),
//! # };
//! # let file = AlignedBytes::new(&encode(&spec).unwrap());
//! # let bytes: &[u8] = file.as_bytes();
//! // On the microcontroller:
//! // static POLICY: &[u8] = policy_runtime::include_policy!("policy.glpf");
//! let ctl = Controller::<4, 4, 0, 1>::from_bytes(bytes)?; // 7→4→4→1, validated once
//! use glider_core::State;
//! let state = State::<f32>::default();
//! // A non-finite or out-of-range state is refused: the caller decides what
//! // to command instead (here: hold the last torque).
//! let mut last = 0.0;
//! let tau = match ctl.torque(&state) {
//!     Ok(tau) => tau,
//!     Err(StateError::NonFinite | StateError::OutOfRange) => last,
//!     Err(_) => 0.0,
//! };
//! last = tau;
//! assert!(last.abs() < 1.0);
//! assert!(ctl.torque(&State { u: f32::NAN, ..state }).is_err());
//! # Ok::<(), DecodeError>(())
//! ```
//!
//! ## The API
//! * [`Policy`]`<'a, IN, H1, H2, H3, OUT>` (aliases [`Policy2`], [`Policy3`];
//!   a width of 0 means "no such hidden layer"):
//!   [`Policy::from_bytes`]`(&'a [u8]) -> Result<Policy, DecodeError>`,
//!   [`Policy::forward`]`(&[f32; IN]) -> [f32; OUT]`, [`Policy::metadata`],
//!   [`Policy::name`].
//! * [`PolicyView`]`<'a>`: any architecture, sizes at run time:
//!   [`PolicyView::from_bytes`], [`PolicyView::arch`],
//!   [`PolicyView::forward`]`(input, scratch, output)`.
//! * [`forward_dyn`]`(arch, params, input, scratch, output)` and the layer
//!   kernel [`dense`]: **the trainer must evaluate and export through these**
//!   (or through [`PolicyView`]), never through a forward pass of its own.
//! * [`Controller`]`<'a, H1, H2, H3, OUT>` for the glider (7 inputs):
//!   [`Controller::action`]`(&State<f32>) -> Result<f32, StateError>` (the
//!   policy mean, output 0) and [`Controller::torque`] = `libm::tanhf(action)`:
//!   a state with a non-finite component or one beyond ±[`STATE_LIMIT`] is
//!   refused ([`StateError`]), never turned into a NaN torque; the observation is
//!   [`glider_core::features`]. With `std`: `DynController` for run-time
//!   sizes.
//! * Encoding: [`encode_into`]`(&PolicyParts, &mut [u8])` (no_std, no
//!   allocation) and, with feature `std`,
//!   `encode(&PolicySpec) -> Result<Vec<u8>, EncodeError>`.
//! * Aligned bytes: [`include_policy!`] for flash, `AlignedBytes` (std) for
//!   files read at run time.
//!
//! ## Arithmetic
//! Fixed forever (a change would change every policy's outputs): see
//! [`mlp`]. In short: `z = (x − mean)·scale`; per neuron
//! `acc = bias; acc = acc + w·z` left to right with one accumulator, plain
//! `*` and `+` (never fused); softsign `x/(1+|x|)`, `libm::tanhf`; linear
//! output layer. Rust does not contract `a*b + c` into an FMA, and every
//! transcendental function is `libm`'s software one, so the results are
//! identical on x86-64, aarch64 and `thumbv7em-none-eabihf`.
//!
//! ## The policy file
//! Specified byte by byte in `docs/policy-format.md`: a postcard struct
//! (magic `GLPF`, [`FORMAT_VERSION`], architecture, metadata, name, 0–3
//! bytes of padding, the parameter block of little-endian f32 at a file
//! offset that is a multiple of 4, CRC-32). Validation checks all of it once,
//! and then the values ([`check_params`], [`Metadata::check`]: scales, magnitudes,
//! a derived overflow bound, physical metadata bounds); the parameters are then read in place from the file's bytes, so a
//! policy in flash costs no RAM for weights. **Little-endian targets only**
//! (a compile error elsewhere); the buffer must be 4-byte aligned, else
//! [`DecodeError::Misaligned`].
//!
//! ## Cost
//! Flash, RAM and time of validation, the forward pass and the controller,
//! on a Cortex-M4F and on the host, are measured in `docs/embedded.md`
//! ("The runtime's cost").
#![no_std]
#![warn(missing_docs)]
#![deny(unsafe_op_in_unsafe_fn)]

#[cfg(feature = "std")]
extern crate std;

#[cfg(all(target_arch = "arm", target_abi = "eabihf"))]
mod arm_kernel;
mod canonical;
mod control;
mod crc;
mod format;
pub mod mlp;
mod policy;
mod state;
#[cfg(feature = "std")]
mod std_support;
mod validate;
mod view;

pub use control::{observation, squash};
pub use crc::crc32;
pub use format::{
    encode_into, encoded_len, DecodeError, EncodeError, Evaluation, Metadata, Objective,
    PolicyParts, FORMAT_VERSION, MAGIC, MAX_NAME_LEN,
};
pub use mlp::{dense, forward_dyn, Activation, Arch, ArchError, ShapeError, MAX_HIDDEN_LAYERS};
pub use policy::{Controller, Policy, Policy2, Policy3};
pub use state::{check_state, StateError, STATE_LIMIT};
#[cfg(feature = "std")]
pub use std_support::{encode, AlignedBytes, DynController, PolicySpec};
pub use validate::{check_params, MAX_DT, MAX_H, MAX_PARAM_ABS, MAX_PREACTIVATION, MIN_DT, MIN_H};
pub use view::PolicyView;
