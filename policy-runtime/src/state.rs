//! The state range the controller accepts, and why it refuses a state.

use glider_core::State;

/// Largest accepted magnitude of every state component (x, y, θ, u, v, w)
/// handed to [`Controller::torque`](crate::Controller::torque): 10⁶.
///
/// The glider's task lives far inside it (−50 ≤ x ≤ 200, |u|, |v|, |w| of
/// order 1–10); the value checks of a policy file
/// ([`check_params`](crate::check_params)) guarantee that no state within
/// it can make the forward pass overflow, so a validated policy returns a
/// finite torque for every accepted state.
pub const STATE_LIMIT: f32 = 1.0e6;

/// Why the controller refused a state (no torque was computed).
///
/// A flight controller must decide what to do instead: hold the last
/// torque, command zero, or fail safe (see `docs/embedded.md`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum StateError {
    /// A state component is NaN or infinite.
    NonFinite,
    /// A state component's magnitude exceeds [`STATE_LIMIT`].
    OutOfRange,
    /// The policy's action came out non-finite. Unreachable for a policy
    /// that passed the value checks and a state within [`STATE_LIMIT`];
    /// kept so that no non-finite torque can ever leave the controller.
    NonFiniteAction,
}

impl core::fmt::Display for StateError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            StateError::NonFinite => f.write_str("a state component is not finite"),
            StateError::OutOfRange => write!(
                f,
                "a state component is outside ±{STATE_LIMIT:e}, the controller's range"
            ),
            StateError::NonFiniteAction => f.write_str("the policy's action is not finite"),
        }
    }
}

#[cfg(feature = "std")]
impl std::error::Error for StateError {}

/// Checks that every component of `state` is finite and within
/// ±[`STATE_LIMIT`].
///
/// # Errors
/// [`StateError::NonFinite`] (checked first), [`StateError::OutOfRange`].
pub fn check_state(state: &State<f32>) -> Result<(), StateError> {
    let c = [state.x, state.y, state.theta, state.u, state.v, state.w];
    if c.iter().any(|v| !v.is_finite()) {
        return Err(StateError::NonFinite);
    }
    if c.iter().any(|v| libm::fabsf(*v) > STATE_LIMIT) {
        return Err(StateError::OutOfRange);
    }
    Ok(())
}
