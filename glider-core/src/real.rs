//! One numeric abstraction for the f32 flight code and the f64 training code.
//!
//! Every transcendental function goes through [`libm`], never through `std`,
//! and no operation uses a fused multiply-add: the same source therefore
//! produces the same bits on a desktop and on a Cortex-M4F.

use core::fmt::{Debug, Display};
use core::ops::{Add, AddAssign, Div, Mul, MulAssign, Neg, Sub, SubAssign};

/// The floating-point type a simulation runs in (`f32` or `f64`).
pub trait Real:
    Copy
    + Debug
    + Display
    + PartialEq
    + PartialOrd
    + Default
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + AddAssign
    + SubAssign
    + MulAssign
    + 'static
{
    /// 0.
    const ZERO: Self;
    /// 1.
    const ONE: Self;
    /// π.
    const PI: Self;
    /// Machine epsilon of the type.
    const EPSILON: Self;
    /// Converts (rounding to nearest) from `f64`.
    fn from_f64(v: f64) -> Self;
    /// Converts (exactly) to `f64`.
    fn to_f64(self) -> f64;
    /// Sine (libm).
    fn sin(self) -> Self;
    /// Cosine (libm).
    fn cos(self) -> Self;
    /// Sine and cosine together, the same values as [`Real::sin`] and
    /// [`Real::cos`] (f32/f64: libm `sincos`, one argument reduction, the
    /// same bits).
    fn sin_cos(self) -> (Self, Self) {
        (self.sin(), self.cos())
    }
    /// Square root (libm; correctly rounded).
    fn sqrt(self) -> Self;
    /// Hyperbolic tangent (libm).
    fn tanh(self) -> Self;
    /// Exponential (libm).
    fn exp(self) -> Self;
    /// Largest integer not above `self` (libm).
    fn floor(self) -> Self;
    /// Absolute value.
    fn abs(self) -> Self;
    /// Whether the value is neither infinite nor NaN.
    fn is_finite(self) -> bool;
    /// The smaller of two values (`self` if either is NaN).
    #[inline]
    fn min(self, other: Self) -> Self {
        if other < self {
            other
        } else {
            self
        }
    }
    /// The larger of two values (`self` if either is NaN).
    #[inline]
    fn max(self, other: Self) -> Self {
        if other > self {
            other
        } else {
            self
        }
    }
}

macro_rules! impl_real {
    ($t:ty, $sin:ident, $cos:ident, $sincos:ident, $sqrt:ident, $tanh:ident, $exp:ident, $floor:ident, $fabs:ident) => {
        impl Real for $t {
            const ZERO: Self = 0.0;
            const ONE: Self = 1.0;
            const PI: Self = core::f64::consts::PI as $t;
            const EPSILON: Self = <$t>::EPSILON;
            #[inline]
            fn from_f64(v: f64) -> Self {
                v as $t
            }
            #[inline]
            fn to_f64(self) -> f64 {
                self as f64
            }
            #[inline]
            fn sin(self) -> Self {
                libm::$sin(self)
            }
            #[inline]
            fn cos(self) -> Self {
                libm::$cos(self)
            }
            #[inline]
            fn sin_cos(self) -> (Self, Self) {
                libm::$sincos(self)
            }
            #[inline]
            fn sqrt(self) -> Self {
                libm::$sqrt(self)
            }
            #[inline]
            fn tanh(self) -> Self {
                libm::$tanh(self)
            }
            #[inline]
            fn exp(self) -> Self {
                libm::$exp(self)
            }
            #[inline]
            fn floor(self) -> Self {
                libm::$floor(self)
            }
            #[inline]
            fn abs(self) -> Self {
                libm::$fabs(self)
            }
            #[inline]
            fn is_finite(self) -> bool {
                <$t>::is_finite(self)
            }
        }
    };
}

impl_real!(f32, sinf, cosf, sincosf, sqrtf, tanhf, expf, floorf, fabsf);
impl_real!(f64, sin, cos, sincos, sqrt, tanh, exp, floor, fabs);

#[cfg(test)]
mod tests {
    use super::Real;

    /// `sin_cos` is bit for bit `(sin, cos)` (the model's right-hand side
    /// uses it, the golden digests pin the result): every range of the
    /// argument reduction, tiny and huge arguments, signed zeros, ±∞, NaN.
    fn check<R: Real>(bits: impl Fn(R) -> u64, from: impl Fn(f64) -> R) {
        let one = |x: f64| {
            let r = from(x);
            let (s, c) = r.sin_cos();
            if !x.is_finite() {
                assert!(!s.is_finite() && !c.is_finite());
                return;
            }
            assert_eq!(bits(s), bits(r.sin()), "sin {x}");
            assert_eq!(bits(c), bits(r.cos()), "cos {x}");
        };
        let special = [
            0.0,
            -0.0,
            1e-30,
            -1e-300,
            1e-8,
            0.5,
            0.785,
            2.3,
            3.9,
            5.5,
            7.0,
            1e5,
            1e22,
            -1e300,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
        ];
        special.into_iter().for_each(one);
        // A walk over [−40, 40] in steps that are not a multiple of π/4.
        let mut x = -40.0;
        while x < 40.0 {
            one(x);
            x += 0.001_234_567;
        }
    }

    #[test]
    fn sin_cos_is_sin_and_cos_bit_for_bit() {
        check::<f64>(f64::to_bits, |x| x);
        check::<f32>(|v| u64::from(v.to_bits()), |x| x as f32);
    }
}
