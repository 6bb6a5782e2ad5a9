//! The network: architecture, activations, and the one forward-pass kernel.
//!
//! Everything that computes a number lives in this module, and both the
//! const-generic [`Policy`](crate::Policy) and the runtime-sized
//! [`forward_dyn`] call the same private kernels, so a policy gives the same
//! bits whichever entry point flies it and on whichever target.
//!
//! # Arithmetic, fixed forever
//! * Standardisation: `z[i] = (x[i] - mean[i]) * scale[i]`.
//! * Dense layer, for each output neuron `j` in order:
//!   `acc = bias[j]; for i in 0..n_in { acc = acc + w[j*n_in + i] * z[i] }`,
//!   then the activation. One sequential accumulator; `*` and `+` are
//!   separately rounded (never a fused multiply-add).
//! * Hidden layers use the policy's [`Activation`]; the output layer is
//!   linear.
//! * `tanh` is `libm::tanhf`; `softsign(x) = x / (1 + libm::fabsf(x))`;
//!   `relu(x) = if x > 0 { x } else { 0 }`.
//!
//! The kernel computes eight (`ROWS`) output neurons at a time, each with its own
//! accumulator summed in the order above (the interleaving of independent
//! neurons does not change any neuron's bits), so each input is loaded once
//! per eight multiply-accumulates. On hard-float ARM (`thumbv7em-none-eabihf`)
//! the block is four neurons and the inner loop is inline assembly
//! (`arm_kernel.rs`): per row and four inputs one `vldmia` and four
//! `vmla.f32`, 1.74 executed instructions per multiply-accumulate for
//! 7→128³→1 (2.66 with the compiler's loop; `firmware/qemu-cortex-m4/FIGURES.md`).
//! ARMv7 `VMLA` is the *chained* multiply-accumulate — the product is rounded
//! before the add, unlike the fused `VFMA` — so it gives the same bits as the
//! host's separate `mulss`/`addss`.

use serde::{Deserialize, Serialize};

/// Most hidden layers a policy file may declare.
pub const MAX_HIDDEN_LAYERS: usize = 8;

/// Activation of the hidden layers (the output layer is always linear).
///
/// Serialised as a postcard varint: `Softsign` = 0, `Tanh` = 1, `Relu` = 2.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Activation {
    /// `x / (1 + |x|)` — what the paper's Racer networks use.
    Softsign,
    /// `libm::tanhf(x)`.
    Tanh,
    /// `max(x, 0)` (`0` for `x <= 0`, including `-0.0` and NaN).
    Relu,
}

impl Activation {
    /// Applies the activation to one value, exactly as the forward pass does.
    #[inline(always)]
    pub fn apply(self, x: f32) -> f32 {
        match self {
            Activation::Softsign => softsign(x),
            Activation::Tanh => tanh(x),
            Activation::Relu => relu(x),
        }
    }
}

#[inline(always)]
fn softsign(x: f32) -> f32 {
    x / (1.0 + libm::fabsf(x))
}

#[inline(always)]
fn tanh(x: f32) -> f32 {
    libm::tanhf(x)
}

#[inline(always)]
fn relu(x: f32) -> f32 {
    if x > 0.0 {
        x
    } else {
        0.0
    }
}

#[inline(always)]
fn identity(x: f32) -> f32 {
    x
}

/// Why an [`Arch`] is not a usable network.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum ArchError {
    /// The input count, the output count or a hidden width is zero.
    ZeroSize,
    /// More than [`MAX_HIDDEN_LAYERS`] hidden layers.
    TooManyLayers,
    /// The parameter count (or its size in bytes) overflows `usize`.
    TooLarge,
}

impl core::fmt::Display for ArchError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            ArchError::ZeroSize => f.write_str("a layer of the network has size zero"),
            ArchError::TooManyLayers => write!(f, "more than {MAX_HIDDEN_LAYERS} hidden layers"),
            ArchError::TooLarge => f.write_str("the network's parameter count overflows"),
        }
    }
}

#[cfg(feature = "std")]
impl std::error::Error for ArchError {}

/// The shape of a policy network: input count, hidden widths, hidden
/// activation, output count.
///
/// A value of this type that came from [`Arch::new`] or from a validated
/// policy file is always usable (non-zero sizes, parameter count fits in
/// memory arithmetic); [`Arch::check`] says whether one is.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Arch {
    inputs: u32,
    hidden: heapless::Vec<u32, MAX_HIDDEN_LAYERS>,
    activation: Activation,
    outputs: u32,
}

impl Arch {
    /// A checked architecture.
    ///
    /// # Errors
    /// [`ArchError`] if a size is zero, there are more than
    /// [`MAX_HIDDEN_LAYERS`] hidden layers, or the parameter count overflows.
    pub fn new(
        inputs: u32,
        hidden: &[u32],
        activation: Activation,
        outputs: u32,
    ) -> Result<Self, ArchError> {
        let hidden = heapless::Vec::from_slice(hidden).map_err(|()| ArchError::TooManyLayers)?;
        let arch = Self {
            inputs,
            hidden,
            activation,
            outputs,
        };
        arch.check()?;
        Ok(arch)
    }

    /// Checks the invariants [`Arch::new`] establishes.
    ///
    /// # Errors
    /// As [`Arch::new`].
    pub fn check(&self) -> Result<(), ArchError> {
        if self.inputs == 0 || self.outputs == 0 || self.hidden.contains(&0) {
            return Err(ArchError::ZeroSize);
        }
        self.checked_param_count().ok_or(ArchError::TooLarge)?;
        Ok(())
    }

    /// Number of inputs (observation length).
    pub fn inputs(&self) -> usize {
        self.inputs as usize
    }

    /// Widths of the hidden layers, first to last.
    pub fn hidden(&self) -> &[u32] {
        &self.hidden
    }

    /// Activation of the hidden layers.
    pub fn activation(&self) -> Activation {
        self.activation
    }

    /// Number of outputs.
    pub fn outputs(&self) -> usize {
        self.outputs as usize
    }

    /// `(n_in, n_out)` of each dense layer in order, the output layer last.
    pub fn layers(&self) -> impl Iterator<Item = (usize, usize)> + '_ {
        let ins = core::iter::once(self.inputs).chain(self.hidden.iter().copied());
        let outs = self
            .hidden
            .iter()
            .copied()
            .chain(core::iter::once(self.outputs));
        ins.zip(outs).map(|(i, o)| (i as usize, o as usize))
    }

    /// Number of weights and biases of the dense layers (standardisation
    /// excluded): `Σ n_out·(n_in + 1)`.
    pub fn weight_count(&self) -> usize {
        // Checked at construction; saturates for an unchecked value.
        self.checked_weight_count().unwrap_or(usize::MAX)
    }

    /// Number of f32 in the parameter block of the file: `2·inputs`
    /// (standardisation mean and scale) plus [`Arch::weight_count`].
    pub fn param_count(&self) -> usize {
        self.checked_param_count().unwrap_or(usize::MAX)
    }

    /// Length of the `scratch` slice [`forward_dyn`] needs:
    /// `inputs + 2·max(hidden)`.
    pub fn scratch_len(&self) -> usize {
        let widest = self.hidden.iter().copied().max().unwrap_or(0) as usize;
        self.inputs().saturating_add(widest.saturating_mul(2))
    }

    fn checked_weight_count(&self) -> Option<usize> {
        let mut n: usize = 0;
        for (i, o) in self.layers() {
            n = n.checked_add(o.checked_mul(i.checked_add(1)?)?)?;
        }
        Some(n)
    }

    fn checked_param_count(&self) -> Option<usize> {
        let n = self
            .checked_weight_count()?
            .checked_add(self.inputs().checked_mul(2)?)?;
        // The byte length must be representable too.
        n.checked_mul(4)?;
        Some(n)
    }
}

/// Why [`forward_dyn`] refused its arguments.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum ShapeError {
    /// `params.len() != arch.param_count()`.
    Params,
    /// `input.len() != arch.inputs()`.
    Input,
    /// `output.len() != arch.outputs()`.
    Output,
    /// `scratch.len() < arch.scratch_len()`.
    Scratch,
}

impl core::fmt::Display for ShapeError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            ShapeError::Params => "parameter slice length differs from the architecture's",
            ShapeError::Input => "input length differs from the architecture's",
            ShapeError::Output => "output length differs from the architecture's",
            ShapeError::Scratch => "scratch slice shorter than Arch::scratch_len()",
        })
    }
}

#[cfg(feature = "std")]
impl std::error::Error for ShapeError {}

/// `acc` plus the dot product of `w` and `x`, summed strictly left to right
/// into one accumulator. Unrolled by four; the unrolling does not change the
/// order of the additions.
#[inline(always)]
fn dot(mut acc: f32, w: &[f32], x: &[f32]) -> f32 {
    let mut wc = w.chunks_exact(4);
    let mut xc = x.chunks_exact(4);
    for (wq, xq) in (&mut wc).zip(&mut xc) {
        acc += wq[0] * xq[0];
        acc += wq[1] * xq[1];
        acc += wq[2] * xq[2];
        acc += wq[3] * xq[3];
    }
    for (a, b) in wc.remainder().iter().zip(xc.remainder()) {
        acc += a * b;
    }
    acc
}

/// Output neurons per block of the dense kernel.
#[cfg(not(all(target_arch = "arm", target_abi = "eabihf")))]
const ROWS: usize = 8;
#[cfg(all(target_arch = "arm", target_abi = "eabihf"))]
use crate::arm_kernel::{dot_rows, ROWS};
/// Unrolling of the input loop of [`dot_rows`].
#[cfg(not(all(target_arch = "arm", target_abi = "eabihf")))]
const UNROLL: usize = 4;

/// `ROWS` rows at once: `acc[r]` plus the dot product of row `r` of `w` and
/// `x`, for `r = 0..ROWS`, where `w` holds the rows back to back
/// (`w[r·n + i]`, `n = x.len()`). Each row keeps its own accumulator,
/// summed strictly left to right exactly as [`dot`] does; only the
/// interleaving of the independent rows differs, so every `acc[r]` gets the
/// bits `dot` would give it. Each `x[i]` is loaded once for `ROWS`
/// multiply-accumulates.
#[cfg(not(all(target_arch = "arm", target_abi = "eabihf")))]
#[inline(always)]
fn dot_rows(acc: [f32; ROWS], w: &[f32], x: &[f32]) -> [f32; ROWS] {
    let n = x.len();
    let mut a = acc;
    // The length the unchecked reads below rely on (always true for the
    // caller's exact blocks; checked once, outside the loop).
    if w.len() != ROWS * n {
        return a;
    }
    let mut i = 0;
    while i + UNROLL <= n {
        for k in 0..UNROLL {
            // SAFETY: i + k < n, and r·n + i + k < ROWS·n = w.len().
            let xk = unsafe { *x.get_unchecked(i + k) };
            for (r, ar) in a.iter_mut().enumerate() {
                *ar += unsafe { *w.get_unchecked(r * n + i + k) } * xk;
            }
        }
        i += UNROLL;
    }
    while i < n {
        // SAFETY: as above.
        let xk = unsafe { *x.get_unchecked(i) };
        for (r, ar) in a.iter_mut().enumerate() {
            *ar += unsafe { *w.get_unchecked(r * n + i) } * xk;
        }
        i += 1;
    }
    a
}

/// The dense-layer kernel. `params` is `W[n_out][n_in]` row-major followed
/// by `bias[n_out]`, with `n_in = input.len()`, `n_out = output.len()`.
/// Never panics: callers guarantee the lengths (if `params` were too short
/// the output would be left untouched).
///
/// Rows are computed `ROWS` at a time ([`dot_rows`]), the last
/// `n_out % ROWS` one at a time ([`dot`]); each output neuron's sum is the
/// sequential one of the module docs either way.
#[inline(always)]
fn dense_with<F: Fn(f32) -> f32>(params: &[f32], input: &[f32], output: &mut [f32], act: F) {
    let n_in = input.len();
    let n_out = output.len();
    let Some((w, rest)) = params.split_at_checked(n_out * n_in) else {
        return;
    };
    let Some(bias) = rest.get(..n_out) else {
        return;
    };
    if n_in == 0 {
        for (o, &b) in output.iter_mut().zip(bias) {
            *o = act(b);
        }
        return;
    }
    let mut blocks = w.chunks_exact(ROWS * n_in);
    let mut outs = output.chunks_exact_mut(ROWS);
    let mut biases = bias.chunks_exact(ROWS);
    for ((block, o), b) in (&mut blocks).zip(&mut outs).zip(&mut biases) {
        let mut acc = [0.0; ROWS];
        acc.copy_from_slice(b);
        let acc = dot_rows(acc, block, input);
        for (o, a) in o.iter_mut().zip(acc) {
            *o = act(a);
        }
    }
    for ((row, &b), o) in blocks
        .remainder()
        .chunks_exact(n_in)
        .zip(biases.remainder())
        .zip(outs.into_remainder())
    {
        *o = act(dot(b, row, input));
    }
}

/// Dispatches on the activation once per layer; `None` is the linear
/// output layer.
#[inline]
pub(crate) fn dense_layer(
    params: &[f32],
    input: &[f32],
    output: &mut [f32],
    act: Option<Activation>,
) {
    match act {
        None => dense_with(params, input, output, identity),
        Some(Activation::Softsign) => dense_with(params, input, output, softsign),
        Some(Activation::Tanh) => dense_with(params, input, output, tanh),
        Some(Activation::Relu) => dense_with(params, input, output, relu),
    }
}

/// `out[i] = (x[i] - mean[i]) * scale[i]` over the common length.
#[inline]
pub(crate) fn standardise_into(x: &[f32], mean: &[f32], scale: &[f32], out: &mut [f32]) {
    for (((o, &x), &m), &s) in out.iter_mut().zip(x).zip(mean).zip(scale) {
        *o = (x - m) * s;
    }
}

/// One dense layer: `output[j] = act(bias[j] + Σ_i W[j][i]·input[i])`,
/// summed in the crate's fixed order. `act = None` is linear.
///
/// `params` holds `W` row-major (`W[j][i]` at `j·n_in + i`) followed by
/// `bias`, so its length is `n_out·(n_in + 1)` with `n_in = input.len()`
/// and `n_out = output.len()`.
///
/// # Panics
/// If `params.len() != output.len() * (input.len() + 1)`.
pub fn dense(params: &[f32], input: &[f32], output: &mut [f32], act: Option<Activation>) {
    assert_eq!(
        Some(params.len()),
        input
            .len()
            .checked_add(1)
            .and_then(|n| n.checked_mul(output.len())),
        "dense: params length must be n_out * (n_in + 1)"
    );
    dense_layer(params, input, output, act);
}

/// The forward pass with sizes known only at run time — **the function the
/// trainer must call** to evaluate or export a policy, so that its numbers are
/// bit-identical to what the microcontroller computes with
/// [`Policy::forward`](crate::Policy::forward).
///
/// `params` is the policy's parameter block: `mean[inputs]`,
/// `scale[inputs]`, then each dense layer's `W` (row-major) and `bias`, first
/// layer first (see `docs/policy-format.md`). `scratch` needs at least
/// [`Arch::scratch_len`] elements; its contents on entry do not matter.
///
/// # Errors
/// [`ShapeError`] if a slice length does not match `arch`; nothing is
/// computed then.
pub fn forward_dyn(
    arch: &Arch,
    params: &[f32],
    input: &[f32],
    scratch: &mut [f32],
    output: &mut [f32],
) -> Result<(), ShapeError> {
    let n_in = arch.inputs();
    if params.len() != arch.param_count() {
        return Err(ShapeError::Params);
    }
    if input.len() != n_in {
        return Err(ShapeError::Input);
    }
    if output.len() != arch.outputs() {
        return Err(ShapeError::Output);
    }
    if scratch.len() < arch.scratch_len() {
        return Err(ShapeError::Scratch);
    }
    let widest = (arch.scratch_len() - n_in) / 2;
    let (z, rest) = scratch.split_at_mut(n_in);
    let (a, rest) = rest.split_at_mut(widest);
    let b = &mut rest[..widest];
    let (stdz, mut weights) = params.split_at(2 * n_in);
    let (mean, scale) = stdz.split_at(n_in);
    standardise_into(input, mean, scale, z);

    // The slice lengths below are in range: `params.len()` equals the
    // architecture's parameter count and every hidden width is at most
    // `widest` (both checked above).
    let act = Some(arch.activation());
    // Which buffer holds the current layer's input: z, a or b.
    let mut src = Buf::Z;
    let mut n_prev = n_in;
    for &h in arch.hidden() {
        let h = h as usize;
        let (layer, tail) = weights.split_at(h * (n_prev + 1));
        weights = tail;
        src = match src {
            Buf::Z => {
                dense_layer(layer, z, &mut a[..h], act);
                Buf::A
            }
            Buf::A => {
                dense_layer(layer, &a[..n_prev], &mut b[..h], act);
                Buf::B
            }
            Buf::B => {
                dense_layer(layer, &b[..n_prev], &mut a[..h], act);
                Buf::A
            }
        };
        n_prev = h;
    }
    let last: &[f32] = match src {
        Buf::Z => z,
        Buf::A => &a[..n_prev],
        Buf::B => &b[..n_prev],
    };
    dense_layer(weights, last, output, None);
    Ok(())
}

#[derive(Clone, Copy)]
enum Buf {
    Z,
    A,
    B,
}
