//! The rigorous rounding bound of the training pass against the runtime's
//! ([`ErrorBound`]), the training network it is evaluated on, and the
//! largest differences found ([`Diffs`]).

use glider_core::N_FEATURES;
use trainer::common::net::Mlp;
use trainer::common::standardize::Standardizer;

/// The trainer's training network for a policy, the row of its output that
/// is the policy mean, and its standardisation.
pub(crate) struct TrainNet {
    pub(crate) mlp: Mlp,
    pub(crate) row: usize,
    pub(crate) norm: Standardizer,
}

/// A per-sample bound on |f̃(x) − f(x)|, f the exact (real-arithmetic)
/// network on the (shared, bit-identical) standardised input and f̃ either
/// f32 evaluation: the runtime's sequential one or the trainer's sgemm one.
///
/// Per neuron, any summation order (with or without FMA) of
/// `b + Σᵢ wᵢ hᵢ` over `n` inputs satisfies
/// `|fl(z) − z| ≤ γₙ₊₁ (|b| + Σ|wᵢ h̃ᵢ|)`, `γₖ = k·u/(1 − k·u)`, `u = 2⁻²⁴`
/// (Higham, Accuracy and Stability of Numerical Algorithms, §3.1; sgemm adds
/// the bias after its dot product, one more rounding, hence n+1); inputs
/// already off by `Eᵢ` add `Σ|wᵢ|Eᵢ`; softsign is 1-Lipschitz and its two
/// roundings (1 + |z|, the division) add `γ₂ |h|`; plus an absolute
/// `(n + 2)·2⁻¹⁴⁹` per neuron for gradual underflow. The bound is evaluated
/// in f64 around an f64 forward pass (whose own error, ~1e-16 relative, is
/// covered by a 1 % margin). The difference between the two f32 passes is
/// then at most twice it.
pub(crate) struct ErrorBound {
    pub(crate) h: Vec<f64>,
    pub(crate) e: Vec<f64>,
    pub(crate) h2: Vec<f64>,
    pub(crate) e2: Vec<f64>,
    /// `|b| + Σ|w|(|h| + E)` of the output neuron: the magnitude scale of
    /// its sum.
    pub(crate) scale: f64,
}

impl ErrorBound {
    pub(crate) fn new() -> Self {
        Self {
            h: Vec::new(),
            e: Vec::new(),
            h2: Vec::new(),
            e2: Vec::new(),
            scale: 0.0,
        }
    }

    /// (f64 reference output, bound on |f32 pass − exact|).
    pub(crate) fn eval(&mut self, net: &TrainNet, x: &[f32; N_FEATURES]) -> (f64, f64) {
        const U: f64 = 1.0 / 16_777_216.0;
        let tiny = f64::from(f32::from_bits(1));
        let gamma = |k: usize| (k as f64 * U) / (1.0 - k as f64 * U);
        self.h.clear();
        self.h.extend(x.iter().map(|&v| f64::from(v)));
        self.e.clear();
        self.e.resize(N_FEATURES, 0.0);
        let nl = net.mlp.n_layers();
        for l in 0..nl {
            let (w, b) = net.mlp.layer(l);
            let n_in = net.mlp.sizes[l];
            let last = l + 1 == nl;
            let rows = if last {
                net.row..net.row + 1
            } else {
                0..net.mlp.sizes[l + 1]
            };
            let g = gamma(n_in + 1);
            self.h2.clear();
            self.e2.clear();
            self.scale = 0.0;
            for j in rows {
                let wr = &w[j * n_in..(j + 1) * n_in];
                let bj = f64::from(b[j]);
                let mut z = bj;
                let mut s = bj.abs();
                let mut prop = 0.0;
                for ((&wi, &hi), &ei) in wr.iter().zip(&self.h).zip(&self.e) {
                    let wi = f64::from(wi);
                    z += wi * hi;
                    s += wi.abs() * (hi.abs() + ei);
                    prop += wi.abs() * ei;
                }
                let ez = prop + g * s + (n_in + 2) as f64 * tiny;
                self.scale = s;
                if last {
                    self.h2.push(z);
                    self.e2.push(ez);
                } else {
                    let a = z / (1.0 + z.abs());
                    self.h2.push(a);
                    self.e2.push(ez + gamma(2) * (a.abs() + ez) + 2.0 * tiny);
                }
            }
            std::mem::swap(&mut self.h, &mut self.h2);
            std::mem::swap(&mut self.e, &mut self.e2);
        }
        (self.h[0], self.e[0] * 1.01)
    }
}

/// The largest training-vs-runtime differences over one network's states.
#[derive(Default)]
pub(crate) struct Diffs {
    /// Ordinary states (along flights, uniform) compared.
    pub(crate) compared: usize,
    /// Of them, with identical bits.
    pub(crate) identical: usize,
    pub(crate) max_abs: f64,
    pub(crate) max_rel: f64,
    pub(crate) max_ulp: u64,
    /// Largest ULP distance where |a| > 1e-3 (near a = 0 the sum cancels and
    /// ULPs of the result say little).
    pub(crate) max_ulp_over_1e3: u64,
    /// Largest |Δ| / (u · (|b| + Σ|w h|)) of the output neuron, u = 2⁻²⁴.
    pub(crate) max_in_u_of_scale: f64,
    /// Largest |Δ| / (2 · bound), over every state with a finite bound.
    pub(crate) max_ratio_to_bound: f64,
    /// Largest 2 · bound / (u · scale): how loose the bound is.
    pub(crate) max_bound_in_u_of_scale: f64,
    /// Extreme states with finite outputs and bound, checked against it.
    pub(crate) extreme_checked: usize,
    /// States skipped (non-finite output, input or bound).
    pub(crate) skipped: usize,
}
