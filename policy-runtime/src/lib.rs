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
//! ## Cost on a Cortex-M4F
//! Measured with `size-probe/measure.sh`: minimal `#![no_main]`
//! `thumbv7em-none-eabihf` images (release, `opt-level = 3`, LTO, one
//! codegen unit, `panic = "abort"`, rustc 1.95) that embed a 7→64→64→1
//! softsign policy with [`include_policy!`], validate it, and fly it;
//! `arm-none-eabi-size` of each, minus a baseline image that does the same
//! volatile I/O without a policy:
//!
//! | image | flash | static RAM |
//! |---|---|---|
//! | validate only ([`Policy::from_bytes`]) | 27,424 B = 19,076 B policy file + 8,348 B decoder, CRC and value checks (the value checks, f64 metadata comparisons included: +3,368 B) | 0 |
//! | + [`Policy::forward`] on raw inputs | 32,038 B (+4,614 B: the layer kernel for the four activations, `tanhf`) | 0 |
//! | + [`Controller::torque`] (state range check, features, output `tanhf`) | 43,970 B (+11,932 B: `libm` `sinf`/`cosf` with their argument reduction and soft-float `f64` helpers, which glider-core's features pull in) | 0 |
//!
//! The policy file (4,751 f32 = 19,004 B of parameters plus 72 B of
//! header, padding and CRC) stays in flash and is read in place: no RAM for
//! weights. RAM is the stack only: by the frames in the disassembly, about
//! 0.9 KB at the deepest point of the forward pass (the caller's frame
//! holding the decoded handle, plus the 4·(7 + 64 + 64 + 1) = 544 B of
//! activation buffers, plus the layer kernel's 112 B), up to 1.5 KB when
//! `sinf`/`cosf` take their large-argument path. The handle itself
//! ([`Policy`]: slices into the file, the hidden activation, the metadata)
//! is about 150 B wherever the caller keeps it.
//!
//! ## Host timings
//! `cargo bench -p policy-runtime --bench forward`, one forward pass
//! (softsign), on this project's shared 2-core development VM (x86-64,
//! noisy; one run, the plain one-row loop of the first version measured in
//! the same session in brackets): 7→64→64→1 ≈ 1.10 µs (5.66 µs),
//! 7→128→128→1 ≈ 3.94 µs (29.0 µs), 7→128→128→128→1 ≈ 7.40 µs (55.1 µs),
//! ≈ 6.9 µs through [`forward_dyn`]. The kernel runs eight output neurons
//! side by side, eight independent add chains, while each neuron keeps the
//! fixed summation order. On hard-float ARM an inline-assembly inner loop
//! (`vldmia` + chained `vmla.f32`, four rows at a time) executes 1.74
//! instructions per multiply-accumulate on a Cortex-M4F for 7→128³→1, 2.03
//! for the committed 7→64³→1 policies (`firmware/qemu-cortex-m4/FIGURES.md`).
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

pub use control::{observation, squash};
pub use crc::crc32;
pub use format::{
    encode_into, encoded_len, DecodeError, EncodeError, Evaluation, Metadata, Objective,
    PolicyParts, PolicyView, FORMAT_VERSION, MAGIC, MAX_NAME_LEN,
};
pub use mlp::{dense, forward_dyn, Activation, Arch, ArchError, ShapeError, MAX_HIDDEN_LAYERS};
pub use policy::{Controller, Policy, Policy2, Policy3};
pub use state::{check_state, StateError, STATE_LIMIT};
#[cfg(feature = "std")]
pub use std_support::{encode, AlignedBytes, DynController, PolicySpec};
pub use validate::{check_params, MAX_DT, MAX_H, MAX_PARAM_ABS, MAX_PREACTIVATION, MIN_DT, MIN_H};
