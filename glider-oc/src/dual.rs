//! Forward-mode dual numbers that implement glider-core's [`Real`], so that
//! the simulator's own generic RK4 code yields exact first derivatives.
//!
//! A [`Dual<N>`] carries a value and its N partial derivatives; every
//! operation applies the chain rule to the derivative part and computes the
//! value part with exactly the f64 operations (libm functions through
//! `f64: Real`) the plain simulation uses, so the value of a dual evaluation
//! is bit-identical to the f64 evaluation of the same code.
//!
//! Comparisons look at the value only (branches, e.g. the ground's `min` and
//! `max`, follow the value, and the derivative is that of the branch taken).

use core::fmt;
use core::ops::{Add, AddAssign, Div, Mul, MulAssign, Neg, Sub, SubAssign};
use glider_core::Real;

/// A value with `N` partial derivatives.
#[derive(Clone, Copy, Debug)]
pub struct Dual<const N: usize> {
    /// The value.
    pub v: f64,
    /// The partial derivatives.
    pub d: [f64; N],
}

impl<const N: usize> Dual<N> {
    /// A constant (all derivatives zero).
    #[inline]
    pub const fn constant(v: f64) -> Self {
        Self { v, d: [0.0; N] }
    }

    /// The `i`-th independent variable with value `v` (∂/∂x_i = 1).
    #[inline]
    pub fn var(v: f64, i: usize) -> Self {
        let mut d = [0.0; N];
        d[i] = 1.0;
        Self { v, d }
    }

    /// Applies a function with value `v` and derivative `dv` at `self`.
    #[inline]
    fn chain(self, v: f64, dv: f64) -> Self {
        let mut d = self.d;
        for x in &mut d {
            *x *= dv;
        }
        Self { v, d }
    }
}

impl<const N: usize> Default for Dual<N> {
    fn default() -> Self {
        Self::constant(0.0)
    }
}

impl<const N: usize> PartialEq for Dual<N> {
    fn eq(&self, other: &Self) -> bool {
        self.v == other.v
    }
}

impl<const N: usize> PartialOrd for Dual<N> {
    fn partial_cmp(&self, other: &Self) -> Option<core::cmp::Ordering> {
        self.v.partial_cmp(&other.v)
    }
}

impl<const N: usize> fmt::Display for Dual<N> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Display::fmt(&self.v, f)
    }
}

impl<const N: usize> Add for Dual<N> {
    type Output = Self;
    #[inline]
    fn add(mut self, o: Self) -> Self {
        self.v += o.v;
        for (a, b) in self.d.iter_mut().zip(o.d) {
            *a += b;
        }
        self
    }
}

impl<const N: usize> Sub for Dual<N> {
    type Output = Self;
    #[inline]
    fn sub(mut self, o: Self) -> Self {
        self.v -= o.v;
        for (a, b) in self.d.iter_mut().zip(o.d) {
            *a -= b;
        }
        self
    }
}

impl<const N: usize> Mul for Dual<N> {
    type Output = Self;
    #[inline]
    fn mul(self, o: Self) -> Self {
        let mut d = [0.0; N];
        for ((r, a), b) in d.iter_mut().zip(self.d).zip(o.d) {
            *r = a * o.v + self.v * b;
        }
        Self { v: self.v * o.v, d }
    }
}

impl<const N: usize> Div for Dual<N> {
    type Output = Self;
    #[inline]
    fn div(self, o: Self) -> Self {
        let v = self.v / o.v;
        let mut d = [0.0; N];
        for ((r, a), b) in d.iter_mut().zip(self.d).zip(o.d) {
            *r = (a - v * b) / o.v;
        }
        Self { v, d }
    }
}

impl<const N: usize> Neg for Dual<N> {
    type Output = Self;
    #[inline]
    fn neg(mut self) -> Self {
        self.v = -self.v;
        for a in &mut self.d {
            *a = -*a;
        }
        self
    }
}

impl<const N: usize> AddAssign for Dual<N> {
    #[inline]
    fn add_assign(&mut self, o: Self) {
        *self = *self + o;
    }
}

impl<const N: usize> SubAssign for Dual<N> {
    #[inline]
    fn sub_assign(&mut self, o: Self) {
        *self = *self - o;
    }
}

impl<const N: usize> MulAssign for Dual<N> {
    #[inline]
    fn mul_assign(&mut self, o: Self) {
        *self = *self * o;
    }
}

impl<const N: usize> Real for Dual<N> {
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
        self.chain(Real::sin(self.v), Real::cos(self.v))
    }
    #[inline]
    fn cos(self) -> Self {
        self.chain(Real::cos(self.v), -Real::sin(self.v))
    }
    #[inline]
    fn sqrt(self) -> Self {
        let r = Real::sqrt(self.v);
        self.chain(r, 0.5 / r)
    }
    #[inline]
    fn tanh(self) -> Self {
        let t = Real::tanh(self.v);
        self.chain(t, 1.0 - t * t)
    }
    #[inline]
    fn exp(self) -> Self {
        let e = Real::exp(self.v);
        self.chain(e, e)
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
        self.v.is_finite() && self.d.iter().all(|x| x.is_finite())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn f<R: Real>(x: R, y: R) -> R {
        (x * y).sin() + (x / y).exp() - (x * x + y * y).sqrt() * y.tanh() + (-x).abs() * y.cos()
    }

    #[test]
    fn matches_central_differences_and_plain_values() {
        let (x, y) = (0.7_f64, -1.3_f64);
        let d = f(Dual::<2>::var(x, 0), Dual::<2>::var(y, 1));
        assert_eq!(d.v.to_bits(), f(x, y).to_bits());
        let h = 1e-6;
        let fx = (f(x + h, y) - f(x - h, y)) / (2.0 * h);
        let fy = (f(x, y + h) - f(x, y - h)) / (2.0 * h);
        assert!((d.d[0] - fx).abs() < 1e-8, "{} vs {fx}", d.d[0]);
        assert!((d.d[1] - fy).abs() < 1e-8, "{} vs {fy}", d.d[1]);
    }
}
