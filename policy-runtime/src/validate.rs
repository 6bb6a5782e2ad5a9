//! Value checks of a decoded policy: what a file with a valid CRC must also
//! satisfy to be flown (`docs/policy-format.md`, "Value checks").
//!
//! The structure of a file says nothing about whether its numbers can be a
//! trained glider policy. These checks refuse, with one [`DecodeError`]
//! variant each:
//!
//! * a standardisation scale that is not a positive normal f32
//!   ([`DecodeError::InvalidScale`]: zero, negative, subnormal);
//! * a subnormal mean or weight ([`DecodeError::SubnormalParam`]);
//! * any parameter with `|p| >` [`MAX_PARAM_ABS`] = 10⁶
//!   ([`DecodeError::ParamTooLarge`]);
//! * a network whose pre-activations could exceed [`MAX_PREACTIVATION`]
//!   = 10³⁰ for some input with every component within ±[`STATE_LIMIT`]
//!   ([`DecodeError::MayOverflow`]; see [`check_params`] for the bound);
//! * metadata outside physical bounds ([`Metadata::check`]).

use glider_core::integrator::MAX_SUBSTEPS;

use crate::format::{DecodeError, Metadata};
use crate::mlp::{Activation, Arch};
use crate::state::STATE_LIMIT;

/// Largest accepted magnitude of any parameter (mean, scale, weight, bias).
pub const MAX_PARAM_ABS: f32 = 1.0e6;

/// Largest accepted bound on any pre-activation of the forward pass, for
/// inputs within ±[`STATE_LIMIT`]: 10³⁰, eight orders of magnitude below
/// `f32::MAX` ≈ 3.4·10³⁸, so the rounding of the f32 sums (relative error
/// at most n·2⁻²⁴ for n terms), of the forward pass and of the bound
/// itself, cannot carry a sum past it.
pub const MAX_PREACTIVATION: f32 = 1.0e30;

/// Accepted control intervals Δt: `MIN_DT..=MAX_DT` (the paper's is 0.5).
pub const MIN_DT: f64 = 0.01;
/// See [`MIN_DT`].
pub const MAX_DT: f64 = 10.0;
/// Accepted RK4 step lengths h = Δt / substeps: `MIN_H..=MAX_H` (the
/// reference code's is 0.005). The lower end bounds the work of a flight
/// (at most 10⁴ RK4 steps per unit of simulated time), the upper end its
/// accuracy.
pub const MIN_H: f64 = 1.0e-4;
/// See [`MIN_H`].
pub const MAX_H: f64 = 0.05;

/// Checks the parameter block `params` (`mean`, `scale`, then the layers)
/// of a policy with architecture `arch` (already checked, and `params` of
/// its length).
///
/// In order: every scale a positive normal f32, no subnormal mean or weight,
/// every `|p| ≤` [`MAX_PARAM_ABS`]; then an interval bound of the forward
/// pass, computed in f32 (hardware arithmetic on a Cortex-M4F; an overflow
/// of the bound itself gives +∞, which is refused) with the policy's own
/// weights: the standardised
/// inputs are bounded by `B₀ = maxᵢ (STATE_LIMIT + |meanᵢ|)·scaleᵢ`; a layer
/// with input bound `B` has pre-activations bounded by
/// `P = maxⱼ (|bⱼ| + B·Σᵢ |Wⱼᵢ|)` (every partial sum of the kernel's
/// left-to-right accumulation is bounded by the same sum); softsign and tanh
/// bound the next input by 1, ReLU by `P`. Every `P` must be at most
/// [`MAX_PREACTIVATION`], so no input within ±[`STATE_LIMIT`] can make the
/// forward pass overflow.
///
/// # Errors
/// [`DecodeError::InvalidScale`], [`DecodeError::SubnormalParam`],
/// [`DecodeError::ParamTooLarge`], [`DecodeError::MayOverflow`].
pub fn check_params(arch: &Arch, params: &[f32]) -> Result<(), DecodeError> {
    let n_in = arch.inputs();
    for (index, &p) in params.iter().enumerate() {
        let is_scale = index >= n_in && index < 2 * n_in;
        if is_scale && !(p.is_normal() && p > 0.0) {
            return Err(DecodeError::InvalidScale {
                index: index - n_in,
            });
        }
        if p.is_subnormal() {
            return Err(DecodeError::SubnormalParam { index });
        }
        if libm::fabsf(p) > MAX_PARAM_ABS {
            return Err(DecodeError::ParamTooLarge { index });
        }
    }
    let (mean, rest) = params.split_at(n_in.min(params.len()));
    let (scale, mut weights) = rest.split_at(n_in.min(rest.len()));
    let mut bound = mean
        .iter()
        .zip(scale)
        .map(|(&m, &s)| (STATE_LIMIT + libm::fabsf(m)) * s)
        .fold(0.0f32, f32::max);
    let depth = arch.hidden().len();
    for (layer, (ni, no)) in arch.layers().enumerate() {
        let len = no * (ni + 1);
        if weights.len() < len {
            // The caller checked the parameter count; a short block is not
            // a policy.
            return Err(DecodeError::Malformed);
        }
        let (this, tail) = weights.split_at(len);
        weights = tail;
        let (w, b) = this.split_at(no * ni);
        let mut worst = 0.0f32;
        for (row, &bj) in w.chunks_exact(ni.max(1)).zip(b) {
            let sum: f32 = row.iter().map(|&x| libm::fabsf(x)).sum();
            worst = worst.max(libm::fabsf(bj) + bound * sum);
        }
        // Not `<=` negated: NaN cannot occur (finite parameters, bounds
        // ≥ 0), +∞ is refused by `>`.
        if worst > MAX_PREACTIVATION {
            return Err(DecodeError::MayOverflow { layer });
        }
        bound = if layer < depth {
            match arch.activation() {
                Activation::Softsign | Activation::Tanh => worst.min(1.0),
                Activation::Relu => worst,
            }
        } else {
            worst
        };
    }
    Ok(())
}

impl Metadata {
    /// Checks the physical bounds of the metadata: β in (0, 1], ρ* finite
    /// and positive, Δt in [[`MIN_DT`], [`MAX_DT`]], substeps in
    /// 1..=[`MAX_SUBSTEPS`](glider_core::integrator::MAX_SUBSTEPS) with h = Δt/substeps in [[`MIN_H`], [`MAX_H`]],
    /// and an evaluation record (if any) with finite x_T, θ_T in [0, 360),
    /// T ≥ 0 and E ≥ 0.
    ///
    /// # Errors
    /// [`DecodeError::InvalidBeta`], [`DecodeError::InvalidRho`],
    /// [`DecodeError::InvalidDt`], [`DecodeError::InvalidSubsteps`],
    /// [`DecodeError::InvalidEvaluation`].
    pub fn check(&self) -> Result<(), DecodeError> {
        if !(self.beta > 0.0 && self.beta <= 1.0) {
            return Err(DecodeError::InvalidBeta);
        }
        if !(self.rho > 0.0 && self.rho.is_finite()) {
            return Err(DecodeError::InvalidRho);
        }
        if !(MIN_DT..=MAX_DT).contains(&self.dt) {
            return Err(DecodeError::InvalidDt);
        }
        let h = self.dt / f64::from(self.substeps.max(1));
        if self.substeps == 0 || self.substeps > MAX_SUBSTEPS || !(MIN_H..=MAX_H).contains(&h) {
            return Err(DecodeError::InvalidSubsteps);
        }
        if let Some(e) = &self.eval {
            let ok = e.x_t.is_finite()
                && (0.0..360.0).contains(&e.theta_t_deg)
                && e.t.is_finite()
                && e.t >= 0.0
                && e.e.is_finite()
                && e.e >= 0.0;
            if !ok {
                return Err(DecodeError::InvalidEvaluation);
            }
        }
        Ok(())
    }
}
