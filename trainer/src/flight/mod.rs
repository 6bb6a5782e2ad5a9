//! Every deterministic flight, one concept per module:
//!
//! | module | what |
//! |---|---|
//! | [`eval`] | a policy file's closed-loop flight through the runtime's forward pass (`glider eval`; training's evaluations fly their actor with [`eval::fly_with`]) |
//! | [`simulate`] | a body under a torque schedule (`glider simulate`) |
//! | [`meta`] | the JSON sidecar a flight's trajectory CSV carries |
//! | [`trajectory`] | the trajectory row and the start angle, shared by the others |

pub mod eval;
pub mod meta;
pub mod simulate;
pub mod trajectory;
