//! Classic 4th-order Runge–Kutta over one control interval, with ground
//! contact checked after every substep and located inside the substep.
//!
//! # Step-size study
//! Largest error against `glider-core/tests/data/golden/` (adaptive Dormand–Prince 8(5,3)
//! at rtol 1e-11), f64, measured by
//! `cargo test -p glider-core --release --test golden -- --nocapture step_size_study`:
//!
//! | substeps per Δt = 0.5 | h | passive files: max \|Δx\|,\|Δy\| | passive: landing-time error | constant torque 0.3 (tumbling, t ≤ 200): max \|Δx\|,\|Δy\| |
//! |---|---|---|---|---|
//! | 5   | 0.1   | 7.9e-8  | 6.9e-8  | 8.7e-3 |
//! | 10  | 0.05  | 5.0e-9  | 4.3e-9  | 5.5e-4 |
//! | 25  | 0.02  | 1.3e-10 | 1.1e-10 | 1.4e-5 |
//! | 50  | 0.01  | 2.6e-11 | 7.7e-12 | 8.7e-7 |
//! | 100 | 0.005 | 2.6e-11 | 1.0e-12 | 5.4e-8 |
//!
//! The passive flights reach the golden files' own tolerance at h = 0.01;
//! the tumbling glide, the hard case (θ turns 389 rad in 200 time units),
//! keeps converging at fourth order. The default, [`DEFAULT_SUBSTEPS`] = 100,
//! the reference code's value, holds every golden case to 1e-7. At f32 the
//! same code drifts from the golden (and from f64) by 3e-5 (passive,
//! β = 0.1, ρ* = 200) to 3e-3 (thin light body β = 0.025, ρ* = 50) in
//! position, 1.1e-2 on the tumbling glide: round-off, not truncation.

use crate::{Params, Real, State};

/// Default RK4 substeps per control interval (h = 0.005 at Δt = 0.5, as in the reference code); see the
/// step-size study in this module's docs.
pub const DEFAULT_SUBSTEPS: u32 = 100;

/// Largest accepted number of substeps per interval.
pub const MAX_SUBSTEPS: u32 = 100_000;

/// One classic RK4 step of length `h` under the constant torque `tau`.
#[inline]
pub fn rk4_step<R: Real>(p: &Params<R>, s: &State<R>, tau: R, h: R) -> State<R> {
    let half = R::from_f64(0.5) * h;
    let k1 = p.rhs(s, tau);
    let k2 = p.rhs(&s.add_scaled(&k1, half), tau);
    let k3 = p.rhs(&s.add_scaled(&k2, half), tau);
    let k4 = p.rhs(&s.add_scaled(&k3, h), tau);
    let two = R::from_f64(2.0);
    let sixth = h / R::from_f64(6.0);
    State {
        x: s.x + sixth * (k1.x + two * k2.x + two * k3.x + k4.x),
        y: s.y + sixth * (k1.y + two * k2.y + two * k3.y + k4.y),
        theta: s.theta + sixth * (k1.theta + two * k2.theta + two * k3.theta + k4.theta),
        u: s.u + sixth * (k1.u + two * k2.u + two * k3.u + k4.u),
        v: s.v + sixth * (k1.v + two * k2.v + two * k3.v + k4.v),
        w: s.w + sixth * (k1.w + two * k2.w + two * k3.w + k4.w),
    }
}

/// How an interval ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum IntervalEnd {
    /// The whole interval was integrated.
    Completed,
    /// The body touched the ground inside the interval.
    Contact,
    /// A component of the state became NaN or infinite.
    NonFinite,
}

/// The result of [`advance`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Interval<R> {
    /// State at the end (at the contact point for [`IntervalEnd::Contact`],
    /// the last finite state for [`IntervalEnd::NonFinite`]).
    pub state: State<R>,
    /// Time integrated inside the interval (`dt` unless it ended early).
    pub elapsed: R,
    /// Why it ended.
    pub end: IntervalEnd,
}

/// Integrates `dt` with `substeps` RK4 steps under the constant torque `tau`.
///
/// `above(s)` is the signed height of `s` over the ground; contact is the
/// first substep after which it is ≤ 0. The contact point is then located
/// inside that substep by bisection on the length of a single RK4 step from
/// the substep's start, down to the resolution of `R` (in f64 the contact
/// time is found to about 1e-18 inside a substep), so that landing time and
/// position are continuous functions of the torque, not quantised to `h`.
///
/// `substeps` of 0 is treated as 1.
pub fn advance<R: Real, G: Fn(&State<R>) -> R>(
    p: &Params<R>,
    start: &State<R>,
    tau: R,
    dt: R,
    substeps: u32,
    above: G,
) -> Interval<R> {
    let n = substeps.max(1);
    let h = dt / R::from_f64(n as f64);
    let mut s = *start;
    for j in 0..n {
        let next = rk4_step(p, &s, tau, h);
        if !next.is_finite() {
            return Interval {
                state: s,
                elapsed: R::from_f64(j as f64) * h,
                end: IntervalEnd::NonFinite,
            };
        }
        let g = above(&next);
        if g <= R::ZERO {
            let (state, hc) = locate_contact(p, &s, &next, tau, h, &above);
            return Interval {
                state,
                elapsed: R::from_f64(j as f64) * h + hc,
                end: IntervalEnd::Contact,
            };
        }
        s = next;
    }
    Interval {
        state: s,
        elapsed: dt,
        end: IntervalEnd::Completed,
    }
}

/// Bisection on the step length in (0, h]: returns the state reached by the
/// shortest step found with `above ≤ 0`, and that step's length.
fn locate_contact<R: Real, G: Fn(&State<R>) -> R>(
    p: &Params<R>,
    s0: &State<R>,
    end: &State<R>,
    tau: R,
    h: R,
    above: &G,
) -> (State<R>, R) {
    let mut lo = R::ZERO;
    let mut hi = h;
    let mut hi_state = *end;
    let half = R::from_f64(0.5);
    // 64 halvings exhaust the resolution of f64; f32 stops earlier.
    for _ in 0..64 {
        let mid = lo + half * (hi - lo);
        if !(mid > lo && mid < hi) {
            break;
        }
        let sm = rk4_step(p, s0, tau, mid);
        if !sm.is_finite() {
            break;
        }
        if above(&sm) <= R::ZERO {
            hi = mid;
            hi_state = sm;
        } else {
            lo = mid;
        }
    }
    (hi_state, hi)
}
