//! The one definition of the controller a policy file describes: body state
//! (f32 or f64) → observation → standardisation → forward pass → torque.
//!
//! Every user calls these functions: the training rollouts
//! (`trainer/src/common/env.rs`), `glider eval` at both body precisions, the host
//! tests, the firmware and the C ABI (`policy-runtime-capi`). The steps are
//! specified in `docs/policy-format.md` ("The controller").

use glider_core::{features, Real, State, N_FEATURES};

/// The observation the policy sees, `[u, v, w, x, y, cos θ, sin θ]`, built
/// in f32 from a body state of any precision: every state component is
/// first rounded to the nearest f32 (θ too), then `cos θ` and `sin θ` are
/// `libm::cosf`/`libm::sinf` of that f32 θ.
///
/// For an f32 state this is [`glider_core::features`]; for an f64 state it
/// is `features(&state.cast::<f32>())`, not the f64 features rounded.
#[inline]
pub fn observation<R: Real>(state: &State<R>) -> [f32; N_FEATURES] {
    features(&state.cast::<f32>())
}

/// The output squash: the torque `τ = tanhf(a)` (`libm::tanhf`, in f32) of
/// the policy's output 0 `a`. A body simulated in f64 holds `τ as f64`.
#[inline]
pub fn squash(action: f32) -> f32 {
    libm::tanhf(action)
}
