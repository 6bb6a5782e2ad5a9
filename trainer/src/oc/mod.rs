//! The trainer's side of optimal control (`glider oc`; cargo feature `oc`):
//! the figure that sets an OC flight beside a policy's ([`plot`]) and the
//! flights of an OC torque schedule and a policy under the paper's
//! Ψ-noise ([`robust`]). The solver itself (multiple shooting with
//! glider-core's RK4, exact derivatives, IPOPT) is the crate `glider-oc`.

pub mod plot;
pub mod robust;
