//! A small dense network for training: batched forward and backward passes on
//! `matrixmultiply`'s sgemm, and Adam.
//!
//! The parameters of all layers live in one flat `Vec<f32>`, layer after
//! layer, each as the weights `W[out][in]` (row-major) followed by the
//! biases `b[out]`: the layout of `policy-runtime`'s policy file, so export
//! is a copy. Hidden layers use softsign `z / (1 + |z|)`; the output layer is
//! linear.
//!
//! The batched pass here is for training only. Its sums are reordered by the
//! GEMM kernel, so its results can differ from `policy-runtime`'s sequential
//! forward pass in the last bits; evaluation and export go through the
//! runtime.

use rand::Rng;
use serde::{Deserialize, Serialize};

/// Softsign, the hidden activation: z / (1 + |z|).
#[inline]
pub fn softsign(z: f32) -> f32 {
    z / (1.0 + z.abs())
}

/// A multilayer perceptron: sizes `[n_in, h1, ..., n_out]`, flat parameters.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Mlp {
    /// Layer widths, input first, output last.
    pub sizes: Vec<usize>,
    /// All weights and biases, layer by layer: `W[out][in]` then `b[out]`.
    pub params: Vec<f32>,
}

/// Activations of one batched forward pass, kept for the backward pass.
#[derive(Clone, Debug, Default)]
pub struct Tape {
    batch: usize,
    /// `acts[0]` is the input, `acts[l + 1]` the output of layer `l`.
    acts: Vec<Vec<f32>>,
    /// Scratch for the backward pass (gradient of a layer's output).
    delta: Vec<f32>,
    delta_in: Vec<f32>,
}

impl Tape {
    /// The network output of the last forward pass, `batch × n_out` row-major.
    pub fn output(&self) -> &[f32] {
        self.acts.last().map(|v| v.as_slice()).unwrap_or(&[])
    }
}

/// `c = alpha·a·b + beta·c` with explicit strides (a wrapper over sgemm that
/// checks the extents of the slices first).
#[allow(clippy::too_many_arguments)]
fn gemm(
    m: usize,
    k: usize,
    n: usize,
    a: &[f32],
    rsa: usize,
    csa: usize,
    b: &[f32],
    rsb: usize,
    csb: usize,
    beta: f32,
    c: &mut [f32],
    rsc: usize,
) {
    if m == 0 || n == 0 {
        return;
    }
    let last = |rows: usize, cols: usize, rs: usize, cs: usize| (rows - 1) * rs + (cols - 1) * cs;
    assert!(
        k == 0 || last(m, k, rsa, csa) < a.len(),
        "gemm: a too short"
    );
    assert!(
        k == 0 || last(k, n, rsb, csb) < b.len(),
        "gemm: b too short"
    );
    assert!(last(m, n, rsc, 1) < c.len(), "gemm: c too short");
    // SAFETY: the asserts above keep every element the kernel touches
    // (rows < m, k, columns < k, n at the given strides) inside the slices,
    // and `c` is borrowed mutably, so it does not alias `a` or `b`.
    unsafe {
        matrixmultiply::sgemm(
            m,
            k,
            n,
            1.0,
            a.as_ptr(),
            rsa as isize,
            csa as isize,
            b.as_ptr(),
            rsb as isize,
            csb as isize,
            beta,
            c.as_mut_ptr(),
            rsc as isize,
            1,
        );
    }
}

impl Mlp {
    /// A network with Glorot-uniform weights, zero biases, and the output
    /// layer's weights multiplied by `output_scale`.
    pub fn new<G: Rng>(sizes: &[usize], output_scale: f32, rng: &mut G) -> Self {
        assert!(sizes.len() >= 2 && sizes.iter().all(|&s| s > 0));
        let n: usize = sizes.windows(2).map(|w| w[0] * w[1] + w[1]).sum();
        let mut params = Vec::with_capacity(n);
        let n_layers = sizes.len() - 1;
        for (l, w) in sizes.windows(2).enumerate() {
            let (n_in, n_out) = (w[0], w[1]);
            let bound = (6.0 / (n_in + n_out) as f64).sqrt();
            let scale = if l + 1 == n_layers { output_scale } else { 1.0 };
            for _ in 0..n_in * n_out {
                let u: f64 = rng.gen_range(-bound..bound);
                params.push(u as f32 * scale);
            }
            params.resize(params.len() + n_out, 0.0);
        }
        Self {
            sizes: sizes.to_vec(),
            params,
        }
    }

    /// Number of layers (weight matrices).
    pub fn n_layers(&self) -> usize {
        self.sizes.len() - 1
    }

    /// Offset of layer `l`'s weights in `params` (its biases follow them).
    pub fn layer_offset(&self, l: usize) -> usize {
        self.sizes[..=l]
            .windows(2)
            .map(|w| w[0] * w[1] + w[1])
            .sum()
    }

    /// Weights `W[out][in]` and biases of layer `l`.
    pub fn layer(&self, l: usize) -> (&[f32], &[f32]) {
        let (n_in, n_out) = (self.sizes[l], self.sizes[l + 1]);
        let o = self.layer_offset(l);
        (
            &self.params[o..o + n_in * n_out],
            &self.params[o + n_in * n_out..o + n_in * n_out + n_out],
        )
    }

    /// Multiply–accumulates of one sample's forward pass.
    pub fn macs(&self) -> usize {
        self.sizes.windows(2).map(|w| w[0] * w[1]).sum()
    }

    /// One sample's forward pass through `policy_runtime`'s dense-layer
    /// kernel, layer by layer: the exported policy's sums, bit for bit
    /// (the batched [`Mlp::forward`] reorders them).
    pub fn forward_one(&self, input: &[f32]) -> Vec<f32> {
        let mut x = input.to_vec();
        let mut y = Vec::new();
        let last = self.n_layers() - 1;
        for l in 0..=last {
            let o = self.layer_offset(l);
            let n_out = self.sizes[l + 1];
            let params = &self.params[o..o + n_out * (x.len() + 1)];
            y.clear();
            y.resize(n_out, 0.0);
            let act = (l < last).then_some(policy_runtime::Activation::Softsign);
            policy_runtime::dense(params, &x, &mut y, act);
            std::mem::swap(&mut x, &mut y);
        }
        x
    }

    /// Batched forward pass: `x` is `batch × n_in` row-major; the output,
    /// `batch × n_out`, is `tape.output()`.
    pub fn forward(&self, x: &[f32], batch: usize, tape: &mut Tape) {
        assert_eq!(x.len(), batch * self.sizes[0], "forward: input size");
        let nl = self.n_layers();
        tape.batch = batch;
        tape.acts.resize_with(nl + 1, Vec::new);
        tape.acts[0].clear();
        tape.acts[0].extend_from_slice(x);
        for l in 0..nl {
            let (n_in, n_out) = (self.sizes[l], self.sizes[l + 1]);
            let (w, b) = self.layer(l);
            let (head, tail) = tape.acts.split_at_mut(l + 1);
            let input = &head[l];
            let out = &mut tail[0];
            out.clear();
            for _ in 0..batch {
                out.extend_from_slice(b);
            }
            // Z (batch × out) = X (batch × in) · Wᵀ (in × out) + b
            gemm(
                batch, n_in, n_out, input, n_in, 1, w, 1, n_in, 1.0, out, n_out,
            );
            if l + 1 < nl {
                for z in out.iter_mut() {
                    *z = softsign(*z);
                }
            }
        }
    }

    /// Backward pass of the last `forward` through `tape`: `d_out`
    /// (`batch × n_out`) is the gradient of the loss with respect to the
    /// output; the parameter gradient is *added* to `grad`.
    pub fn backward(&self, tape: &mut Tape, d_out: &[f32], grad: &mut [f32]) {
        let nl = self.n_layers();
        let batch = tape.batch;
        assert_eq!(d_out.len(), batch * self.sizes[nl], "backward: d_out size");
        assert_eq!(grad.len(), self.params.len(), "backward: grad size");
        let Tape {
            acts,
            delta,
            delta_in,
            ..
        } = tape;
        delta.clear();
        delta.extend_from_slice(d_out);
        for l in (0..nl).rev() {
            let (n_in, n_out) = (self.sizes[l], self.sizes[l + 1]);
            if l + 1 < nl {
                // softsign'(z) = 1/(1+|z|)² = (1 − |y|)²
                for (d, &y) in delta.iter_mut().zip(acts[l + 1].iter()) {
                    let s = 1.0 - y.abs();
                    *d *= s * s;
                }
            }
            let o = self.layer_offset(l);
            let (gw, rest) = grad[o..].split_at_mut(n_in * n_out);
            // dW (out × in) += dZᵀ (out × batch) · X (batch × in)
            gemm(
                n_out, batch, n_in, delta, 1, n_out, &acts[l], n_in, 1, 1.0, gw, n_in,
            );
            let gb = &mut rest[..n_out];
            for r in 0..batch {
                for (g, &d) in gb.iter_mut().zip(&delta[r * n_out..(r + 1) * n_out]) {
                    *g += d;
                }
            }
            if l > 0 {
                let (w, _) = self.layer(l);
                delta_in.clear();
                delta_in.resize(batch * n_in, 0.0);
                // dX (batch × in) = dZ (batch × out) · W (out × in)
                gemm(
                    batch, n_out, n_in, delta, n_out, 1, w, n_in, 1, 0.0, delta_in, n_in,
                );
                std::mem::swap(delta, delta_in);
            }
        }
    }
}

/// Adam with L2 regularisation added to the gradient.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Adam {
    /// First-moment estimate.
    pub m: Vec<f32>,
    /// Second-moment estimate.
    pub v: Vec<f32>,
    /// Steps taken.
    pub t: u64,
}

/// Adam's constants.
#[derive(Clone, Copy, Debug)]
pub struct AdamSettings {
    /// Step size.
    pub lr: f32,
    /// First-moment decay β1.
    pub beta1: f32,
    /// Second-moment decay β2.
    pub beta2: f32,
    /// ε in the denominator.
    pub eps: f32,
    /// L2 coefficient λ: λ·w is added to the gradient.
    pub l2: f32,
}

impl Adam {
    /// Zero moments for `n` parameters.
    pub fn new(n: usize) -> Self {
        Self {
            m: vec![0.0; n],
            v: vec![0.0; n],
            t: 0,
        }
    }

    /// One step on `params` with gradient `grad` (with bias correction).
    pub fn step(&mut self, params: &mut [f32], grad: &[f32], s: AdamSettings) {
        assert_eq!(params.len(), self.m.len());
        assert_eq!(grad.len(), self.m.len());
        self.t += 1;
        let t = self.t as i32;
        let c1 = 1.0 - s.beta1.powi(t);
        let c2 = 1.0 - s.beta2.powi(t);
        let step = s.lr * c2.sqrt() / c1;
        let eps = s.eps * c2.sqrt();
        for (((p, &g), m), v) in params
            .iter_mut()
            .zip(grad)
            .zip(self.m.iter_mut())
            .zip(self.v.iter_mut())
        {
            let g = g + s.l2 * *p;
            *m = s.beta1 * *m + (1.0 - s.beta1) * g;
            *v = s.beta2 * *v + (1.0 - s.beta2) * g * g;
            *p -= step * *m / (v.sqrt() + eps);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn loss(net: &Mlp, x: &[f32], batch: usize, w: &[f32]) -> f64 {
        let mut tape = Tape::default();
        net.forward(x, batch, &mut tape);
        tape.output()
            .iter()
            .zip(w)
            .map(|(&o, &w)| o as f64 * w as f64)
            .sum()
    }

    #[test]
    #[allow(clippy::needless_range_loop)]
    fn backward_matches_finite_differences() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut net = Mlp::new(&[4, 6, 5, 3], 1.0, &mut rng);
        for p in net.params.iter_mut() {
            *p += rng.gen_range(-0.3..0.3);
        }
        let batch = 5;
        let x: Vec<f32> = (0..batch * 4).map(|_| rng.gen_range(-2.0..2.0)).collect();
        let w: Vec<f32> = (0..batch * 3).map(|_| rng.gen_range(-1.0..1.0)).collect();
        let mut tape = Tape::default();
        net.forward(&x, batch, &mut tape);
        let mut grad = vec![0.0; net.params.len()];
        net.backward(&mut tape, &w, &mut grad);
        let h = 1e-2f32;
        let mut worst = 0.0f64;
        for i in 0..net.params.len() {
            let p0 = net.params[i];
            net.params[i] = p0 + h;
            let lp = loss(&net, &x, batch, &w);
            net.params[i] = p0 - h;
            let lm = loss(&net, &x, batch, &w);
            net.params[i] = p0;
            let fd = (lp - lm) / (2.0 * h as f64);
            let err = (fd - grad[i] as f64).abs() / (1e-2 + fd.abs().max(grad[i].abs() as f64));
            worst = worst.max(err);
        }
        assert!(worst < 2e-2, "worst relative gradient error {worst}");
    }

    #[test]
    fn forward_matches_naive_sums() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let net = Mlp::new(&[3, 4, 2], 0.5, &mut rng);
        let x = [0.5f32, -1.0, 2.0, 0.1, 0.2, 0.3];
        let mut tape = Tape::default();
        net.forward(&x, 2, &mut tape);
        for r in 0..2 {
            let xi = &x[r * 3..r * 3 + 3];
            let (w0, b0) = net.layer(0);
            let h: Vec<f32> = (0..4)
                .map(|j| softsign(b0[j] + (0..3).map(|i| w0[j * 3 + i] * xi[i]).sum::<f32>()))
                .collect();
            let (w1, b1) = net.layer(1);
            for j in 0..2 {
                let o = b1[j] + (0..4).map(|i| w1[j * 4 + i] * h[i]).sum::<f32>();
                assert!((o - tape.output()[r * 2 + j]).abs() < 1e-5);
            }
        }
    }

    #[test]
    fn adam_minimises_a_quadratic() {
        let mut p = vec![3.0f32, -2.0];
        let mut adam = Adam::new(2);
        let s = AdamSettings {
            lr: 0.05,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
            l2: 0.0,
        };
        for _ in 0..2000 {
            let g = vec![2.0 * p[0], 2.0 * p[1]];
            adam.step(&mut p, &g, s);
        }
        assert!(p[0].abs() < 1e-2 && p[1].abs() < 1e-2, "{p:?}");
    }
}
