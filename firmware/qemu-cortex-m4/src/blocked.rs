//! A register-blocked forward pass, built only into the measurement image
//! (feature `measure`) to show what policy-runtime's dense kernel could
//! reach on a Cortex-M4F with the same bits. It is never flown.
//!
//! The arithmetic is policy-runtime's, unchanged (`mlp` module docs): for
//! each output neuron `j`, `acc = bias[j]; acc = acc + w[j][i]·z[i]` for
//! `i = 0, 1, …` with one accumulator, separately rounded `*` and `+`
//! (the compiler emits the unfused `vmla.f32`), then the activation through
//! policy-runtime's own [`Activation::apply`]. The only change is the order
//! in which independent neurons are computed: four rows at a time, so that
//! each input `z[i]` is loaded once for four multiply-accumulates
//! (5 loads + 4 `vmla` per 4 MACs instead of 8 loads + 4 `vmla`).
//! scripts/measure-firmware.sh checks that its output bits equal
//! `Policy::forward`'s.

use policy_runtime::{Activation, PolicyView};

/// Widest layer the prototype handles (fixed stack buffers).
pub const MAX_WIDTH: usize = 256;

/// `out[j] = act(bias[j] + Σ_i w[j][i]·x[i])`, rows four at a time.
/// `layer` is `W` row-major then `bias`, as in the policy file.
#[inline(always)]
fn dense4(layer: &[f32], x: &[f32], out: &mut [f32], act: Option<Activation>) {
    let n_in = x.len();
    let n_out = out.len();
    let (w, bias) = layer.split_at(n_in * n_out);
    let apply = |a: f32| match act {
        Some(f) => f.apply(a),
        None => a,
    };
    let mut rows = w.chunks_exact(4 * n_in);
    let mut biases = bias.chunks_exact(4);
    let mut outs = out.chunks_exact_mut(4);
    for ((block, b), o) in (&mut rows).zip(&mut biases).zip(&mut outs) {
        let (r0, rest) = block.split_at(n_in);
        let (r1, rest) = rest.split_at(n_in);
        let (r2, r3) = rest.split_at(n_in);
        let (mut a0, mut a1, mut a2, mut a3) = (b[0], b[1], b[2], b[3]);
        for ((((&xi, &w0), &w1), &w2), &w3) in x.iter().zip(r0).zip(r1).zip(r2).zip(r3) {
            a0 += w0 * xi;
            a1 += w1 * xi;
            a2 += w2 * xi;
            a3 += w3 * xi;
        }
        o[0] = apply(a0);
        o[1] = apply(a1);
        o[2] = apply(a2);
        o[3] = apply(a3);
    }
    // Rows left over (n_out not a multiple of 4): one at a time.
    let rest_w = rows.remainder();
    for ((row, &b), o) in rest_w
        .chunks_exact(n_in)
        .zip(biases.remainder())
        .zip(outs.into_remainder())
    {
        let mut a = b;
        for (&wi, &xi) in row.iter().zip(x) {
            a += wi * xi;
        }
        *o = apply(a);
    }
}

/// The whole forward pass of `view` on `input` with [`dense4`]; output 0.
///
/// # Panics
/// If a layer is wider than [`MAX_WIDTH`].
#[inline(never)]
pub fn forward(view: &PolicyView<'_>, input: &[f32]) -> f32 {
    let arch = view.arch();
    let n_in = arch.inputs();
    assert!(n_in <= MAX_WIDTH && arch.hidden().iter().all(|&h| h as usize <= MAX_WIDTH));
    let mut a = [0.0f32; MAX_WIDTH];
    let mut b = [0.0f32; MAX_WIDTH];
    let (mut src, mut dst) = (&mut a, &mut b);
    for (((o, &x), &m), &s) in src.iter_mut().zip(input).zip(view.mean()).zip(view.scale()) {
        *o = (x - m) * s;
    }
    let mut weights = view.weights();
    let mut width = n_in;
    let n_layers = arch.layers().count();
    for (l, (i, o)) in arch.layers().enumerate() {
        let (layer, tail) = weights.split_at(o * (i + 1));
        weights = tail;
        let act = if l + 1 == n_layers {
            None
        } else {
            Some(arch.activation())
        };
        dense4(layer, &src[..i], &mut dst[..o], act);
        core::mem::swap(&mut src, &mut dst);
        width = o;
    }
    src[..width].first().copied().unwrap_or(0.0)
}
