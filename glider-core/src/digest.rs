//! A bit-level fingerprint of a trajectory, for golden tests that must hold
//! on every target (desktop, Cortex-M4F, Cortex-M7): FNV-1a (64 bit) over the
//! IEEE-754 bits of every value fed in, little-endian byte order.

use crate::{Real, State};

/// FNV-1a, 64 bit.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Digest(u64);

impl Default for Digest {
    fn default() -> Self {
        Self::new()
    }
}

impl Digest {
    /// The FNV-1a offset basis.
    pub const fn new() -> Self {
        Self(0xcbf2_9ce4_8422_2325)
    }
    /// Feeds raw bytes.
    pub fn bytes(&mut self, b: &[u8]) {
        for &x in b {
            self.0 ^= x as u64;
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    /// Feeds the exact bits of an f32.
    pub fn f32(&mut self, v: f32) {
        self.bytes(&v.to_bits().to_le_bytes());
    }
    /// Feeds the exact bits of an f64.
    pub fn f64(&mut self, v: f64) {
        self.bytes(&v.to_bits().to_le_bytes());
    }
    /// Feeds the six components of a state (x, y, θ, u, v, w) at their own
    /// precision: 4 bytes each for f32, 8 for f64.
    pub fn state<R: Real>(&mut self, s: &State<R>) {
        for v in s.to_array() {
            if core::mem::size_of::<R>() == 4 {
                self.f32(v.to_f64() as f32);
            } else {
                self.f64(v.to_f64());
            }
        }
    }
    /// The digest so far.
    pub fn value(&self) -> u64 {
        self.0
    }
}

/// The reference flight of the golden digest test: β = 0.1, ρ* = 200, time
/// objective, from rest at θ0 = 0.1, torque schedule τ_k = 0.6·sin(0.37·k)
/// (libm), until the episode ends; every state after every interval, then
/// T and E, are fed into the digest. Returns (digest, intervals flown).
pub fn reference_flight<R: Real>() -> (u64, u32) {
    use crate::{Episode, Objective, Params, TaskConfig};
    let mut d = Digest::new();
    let Ok(p) = Params::<R>::new(R::from_f64(0.1), R::from_f64(200.0)) else {
        return (0, 0);
    };
    let start = State::at_rest(R::ZERO, R::ZERO, R::from_f64(0.1));
    let Ok(mut ep) = Episode::new(p, TaskConfig::new(Objective::Time), start) else {
        return (0, 0);
    };
    d.state(ep.state());
    let mut k = 0u32;
    while ep.outcome().is_none() {
        let tau = R::from_f64(0.6) * (R::from_f64(0.37) * R::from_f64(k as f64)).sin();
        if ep.step_torque(tau).is_err() {
            break;
        }
        d.state(ep.state());
        k += 1;
    }
    let end = State {
        x: ep.time(),
        y: ep.energy(),
        ..State::default()
    };
    d.state(&end);
    (d.value(), k)
}
