//! Second-order forward-mode numbers ("hyper-duals"): a value, its gradient
//! and its Hessian with respect to N seeds, implementing glider-core's
//! [`Real`], for the exact Hessian of the shooting map.
//!
//! As with [`super::dual::Dual`], the value part is computed by exactly the
//! f64 operations of the plain simulation; comparisons look at the value.

use core::fmt;
use core::ops::{Add, AddAssign, Div, Mul, MulAssign, Neg, Sub, SubAssign};
use glider_core::Real;

/// Number of seeds (the 6 states, the torque, the interval length).
pub const N: usize = 8;
/// Entries of a packed symmetric N×N matrix.
pub const PACKED: usize = N * (N + 1) / 2;

/// The (i, j), i ≤ j, of each packed entry, in the order j = 0..N, i = 0..=j
/// (the order of [`super::hessian`]'s structure).
const PAIRS: [(usize, usize); PACKED] = {
    let mut p = [(0, 0); PACKED];
    let mut at = 0;
    let mut j = 0;
    while j < N {
        let mut i = 0;
        while i <= j {
            p[at] = (i, j);
            at += 1;
            i += 1;
        }
        j += 1;
    }
    p
};

/// Index of entry (i, j) in the packed storage.
#[inline]
pub fn packed(i: usize, j: usize) -> usize {
    let (i, j) = if i <= j { (i, j) } else { (j, i) };
    j * (j + 1) / 2 + i
}

/// A value with gradient `g` and Hessian `h` (symmetric, packed: entry
/// (i, j), i ≤ j, at [`packed`]`(i, j)`).
#[derive(Clone, Copy, Debug)]
pub struct Hyper {
    /// The value.
    pub v: f64,
    /// First derivatives.
    pub g: [f64; N],
    /// Second derivatives, packed.
    pub h: [f64; PACKED],
}

impl Hyper {
    /// A constant.
    #[inline]
    pub const fn constant(v: f64) -> Self {
        Self {
            v,
            g: [0.0; N],
            h: [0.0; PACKED],
        }
    }

    /// The `i`-th seed with value `v`.
    #[inline]
    pub fn var(v: f64, i: usize) -> Self {
        let mut r = Self::constant(v);
        r.g[i] = 1.0;
        r
    }

    /// f(self) given f, f' and f'' at the value.
    #[inline]
    fn chain(&self, f: f64, d1: f64, d2: f64) -> Self {
        let mut r = Self::constant(f);
        for (rg, g) in r.g.iter_mut().zip(&self.g) {
            *rg = d1 * g;
        }
        for ((rh, h), &(i, j)) in r.h.iter_mut().zip(&self.h).zip(&PAIRS) {
            *rh = d1 * h + d2 * self.g[i] * self.g[j];
        }
        r
    }
}

impl Default for Hyper {
    fn default() -> Self {
        Self::constant(0.0)
    }
}

impl PartialEq for Hyper {
    fn eq(&self, o: &Self) -> bool {
        self.v == o.v
    }
}

impl PartialOrd for Hyper {
    fn partial_cmp(&self, o: &Self) -> Option<core::cmp::Ordering> {
        self.v.partial_cmp(&o.v)
    }
}

impl fmt::Display for Hyper {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Display::fmt(&self.v, f)
    }
}

impl Add for Hyper {
    type Output = Self;
    #[inline]
    fn add(mut self, o: Self) -> Self {
        self.v += o.v;
        for (a, b) in self.g.iter_mut().zip(o.g) {
            *a += b;
        }
        for (a, b) in self.h.iter_mut().zip(o.h) {
            *a += b;
        }
        self
    }
}

impl Sub for Hyper {
    type Output = Self;
    #[inline]
    fn sub(mut self, o: Self) -> Self {
        self.v -= o.v;
        for (a, b) in self.g.iter_mut().zip(o.g) {
            *a -= b;
        }
        for (a, b) in self.h.iter_mut().zip(o.h) {
            *a -= b;
        }
        self
    }
}

impl Mul for Hyper {
    type Output = Self;
    #[inline]
    fn mul(self, o: Self) -> Self {
        let mut r = Self::constant(self.v * o.v);
        for ((rg, a), b) in r.g.iter_mut().zip(&self.g).zip(&o.g) {
            *rg = a * o.v + self.v * b;
        }
        for (((rh, a), b), &(i, j)) in r.h.iter_mut().zip(&self.h).zip(&o.h).zip(&PAIRS) {
            *rh = a * o.v + self.v * b + self.g[i] * o.g[j] + o.g[i] * self.g[j];
        }
        r
    }
}

impl Div for Hyper {
    type Output = Self;
    #[inline]
    fn div(self, o: Self) -> Self {
        let q = self.v / o.v;
        let mut r = Self::constant(q);
        for ((rg, a), b) in r.g.iter_mut().zip(&self.g).zip(&o.g) {
            *rg = (a - q * b) / o.v;
        }
        let g = r.g;
        for (((rh, a), b), &(i, j)) in r.h.iter_mut().zip(&self.h).zip(&o.h).zip(&PAIRS) {
            *rh = (a - q * b - g[i] * o.g[j] - o.g[i] * g[j]) / o.v;
        }
        r
    }
}

impl Neg for Hyper {
    type Output = Self;
    #[inline]
    fn neg(mut self) -> Self {
        self.v = -self.v;
        for a in &mut self.g {
            *a = -*a;
        }
        for a in &mut self.h {
            *a = -*a;
        }
        self
    }
}

impl AddAssign for Hyper {
    #[inline]
    fn add_assign(&mut self, o: Self) {
        *self = *self + o;
    }
}

impl SubAssign for Hyper {
    #[inline]
    fn sub_assign(&mut self, o: Self) {
        *self = *self - o;
    }
}

impl MulAssign for Hyper {
    #[inline]
    fn mul_assign(&mut self, o: Self) {
        *self = *self * o;
    }
}

impl Real for Hyper {
    const ZERO: Self = Self::constant(0.0);
    const ONE: Self = Self::constant(1.0);
    const PI: Self = Self::constant(core::f64::consts::PI);
    const EPSILON: Self = Self::constant(f64::EPSILON);

    #[inline]
    fn from_f64(v: f64) -> Self {
        Self::constant(v)
    }
    #[inline]
    fn to_f64(self) -> f64 {
        self.v
    }
    #[inline]
    fn sin(self) -> Self {
        let (s, c) = (Real::sin(self.v), Real::cos(self.v));
        self.chain(s, c, -s)
    }
    #[inline]
    fn cos(self) -> Self {
        let (s, c) = (Real::sin(self.v), Real::cos(self.v));
        self.chain(c, -s, -c)
    }
    #[inline]
    fn sqrt(self) -> Self {
        let r = Real::sqrt(self.v);
        self.chain(r, 0.5 / r, -0.25 / (r * self.v))
    }
    #[inline]
    fn tanh(self) -> Self {
        let t = Real::tanh(self.v);
        let d = 1.0 - t * t;
        self.chain(t, d, -2.0 * t * d)
    }
    #[inline]
    fn exp(self) -> Self {
        let e = Real::exp(self.v);
        self.chain(e, e, e)
    }
    #[inline]
    fn floor(self) -> Self {
        Self::constant(Real::floor(self.v))
    }
    #[inline]
    fn abs(self) -> Self {
        if self.v < 0.0 {
            -self
        } else {
            self
        }
    }
    #[inline]
    fn is_finite(self) -> bool {
        self.v.is_finite()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dual::Dual;

    fn f<R: Real>(x: R, y: R) -> R {
        (x * y).sin() + (x / y).exp() - (x * x + y * y).sqrt() * y.tanh() + (-x).abs() * y.cos()
    }

    #[test]
    fn hessian_matches_differences_of_exact_gradients() {
        let (x, y) = (0.7_f64, -1.3_f64);
        let hy = f(Hyper::var(x, 0), Hyper::var(y, 1));
        assert_eq!(hy.v.to_bits(), f(x, y).to_bits());
        let grad = |x: f64, y: f64| f(Dual::<2>::var(x, 0), Dual::<2>::var(y, 1)).d;
        let e = 1e-6;
        for (i, (dx, dy)) in [(e, 0.0), (0.0, e)].into_iter().enumerate() {
            let (gp, gm) = (grad(x + dx, y + dy), grad(x - dx, y - dy));
            for j in 0..2 {
                let fd = (gp[j] - gm[j]) / (2.0 * e);
                let h = hy.h[packed(i, j)];
                assert!((h - fd).abs() < 1e-7, "h[{i}][{j}] {h} vs {fd}");
                assert!((hy.g[j] - grad(x, y)[j]).abs() < 1e-15);
            }
        }
    }
}
