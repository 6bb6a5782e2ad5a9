//! Puts memory.x where the linker finds it, and embeds the policy file.
//!
//! The policy is `$GLIDER_POLICY` (a path; relative paths are taken from
//! this crate's directory), by default the committed trained time policy
//! `../../policies/time-b0.1-r200.policy` (7→64→64→64→1); a policy uploaded
//! later must have the same architecture. Its bytes are copied to
//! `$OUT_DIR/policy.bin` unchanged; the firmware validates them at boot.
//! The controller's compile-time sizes come from the file's architecture.
//! A file that does not decode is still embedded (so that the firmware's
//! boot-time check reports it) with the default policy's sizes.

fn main() {
    glider_firmware_support::build::embed_policy("../../policies/time-b0.1-r200.policy");
}
