//! The floating-point types a generated law may use (`codegen.float`: `f32`
//! or `f64`), with the few operations the runtime needs and `core` lacks.
//!
//! `core` has no `round`, `sin` or `cos` for floats (those live in `std`), so
//! this crate implements the ones it uses with `+ - * /`, comparisons and
//! saturating `as` casts only: no dependency, no `unsafe`, no panic path.

use core::ops::{Add, Div, Mul, Neg, Sub};

mod sealed {
    /// Only `f32` and `f64` implement [`super::Scalar`].
    pub trait Sealed {}
    impl Sealed for f32 {}
    impl Sealed for f64 {}
}

/// A floating-point scalar: `f32` or `f64` (sealed).
pub trait Scalar:
    sealed::Sealed
    + Copy
    + PartialOrd
    + core::fmt::Debug
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
{
    /// 0.
    const ZERO: Self;
    /// 1.
    const ONE: Self;
    /// ½.
    const HALF: Self;
    /// Not a number.
    const NAN: Self;
    /// +∞ (an unbounded input's upper bound).
    const INFINITY: Self;
    /// −∞ (an unbounded input's lower bound).
    const NEG_INFINITY: Self;
    /// π rounded to this type.
    const PI: Self;
    /// 2/π rounded to this type.
    const FRAC_2_PI: Self;
    /// π/2 = A + B + C (Cody-Waite split): A and B have few enough
    /// significant bits that k·A and k·B are exact for the quarter-turn
    /// counts k of any angle a robot sees (|k| < 2¹² for f32, 2²⁰ for f64),
    /// so x − k·A − k·B − k·C reduces an angle with no cancellation error.
    const FRAC_PI_2_A: Self;
    /// Second part of π/2 (see `FRAC_PI_2_A`).
    const FRAC_PI_2_B: Self;
    /// Third part of π/2, rounded (see `FRAC_PI_2_A`).
    const FRAC_PI_2_C: Self;

    /// `v` rounded to this type.
    fn from_f64(v: f64) -> Self;
    /// This value as `f64` (exact).
    fn to_f64(self) -> f64;
    /// Neither infinite nor NaN.
    fn is_finite(self) -> bool;
    /// NaN.
    fn is_nan(self) -> bool;
    /// Truncation toward zero as `i64` (saturating; NaN gives 0, as `as` does).
    fn trunc_i64(self) -> i64;
    /// `k` rounded to this type.
    fn from_i64(k: i64) -> Self;

    /// |x| (NaN stays NaN).
    #[inline]
    fn abs(self) -> Self {
        if self < Self::ZERO {
            -self
        } else {
            self
        }
    }

    /// The nearest integer to `self` (halves away from zero), as `i64`;
    /// saturates for |x| ≥ 2⁶³ and gives 0 for NaN.
    #[inline]
    fn round_i64(self) -> i64 {
        let t = self.trunc_i64();
        let d = self - Self::from_i64(t);
        if d >= Self::HALF {
            t.saturating_add(1)
        } else if d <= -Self::HALF {
            t.saturating_sub(1)
        } else {
            t
        }
    }
}

impl Scalar for f64 {
    const ZERO: Self = 0.0;
    const ONE: Self = 1.0;
    const HALF: Self = 0.5;
    const NAN: Self = f64::NAN;
    const INFINITY: Self = f64::INFINITY;
    const NEG_INFINITY: Self = f64::NEG_INFINITY;
    const PI: Self = core::f64::consts::PI;
    const FRAC_2_PI: Self = core::f64::consts::FRAC_2_PI;
    // fdlibm's pio2_1 (33 bits), pio2_2 (33 bits) and pio2_2t.
    const FRAC_PI_2_A: Self = 1.570_796_326_734_125_6;
    const FRAC_PI_2_B: Self = 6.077_100_506_303_966e-11;
    const FRAC_PI_2_C: Self = 2.022_266_248_795_950_6e-21;

    #[inline]
    fn from_f64(v: f64) -> Self {
        v
    }
    #[inline]
    fn to_f64(self) -> f64 {
        self
    }
    #[inline]
    fn is_finite(self) -> bool {
        f64::is_finite(self)
    }
    #[inline]
    fn is_nan(self) -> bool {
        f64::is_nan(self)
    }
    #[inline]
    fn trunc_i64(self) -> i64 {
        self as i64
    }
    #[inline]
    fn from_i64(k: i64) -> Self {
        k as f64
    }
}

impl Scalar for f32 {
    const ZERO: Self = 0.0;
    const ONE: Self = 1.0;
    const HALF: Self = 0.5;
    const NAN: Self = f32::NAN;
    const INFINITY: Self = f32::INFINITY;
    const NEG_INFINITY: Self = f32::NEG_INFINITY;
    const PI: Self = core::f32::consts::PI;
    const FRAC_2_PI: Self = core::f32::consts::FRAC_2_PI;
    // 1.5703125 = 201/128 (8 bits), then the next 12 bits of π/2, then the
    // rest rounded to f32.
    const FRAC_PI_2_A: Self = 1.570_312_5;
    const FRAC_PI_2_B: Self = 4.837_513e-4;
    const FRAC_PI_2_C: Self = 7.549_79e-8;

    #[inline]
    fn from_f64(v: f64) -> Self {
        v as f32
    }
    #[inline]
    fn to_f64(self) -> f64 {
        self as f64
    }
    #[inline]
    fn is_finite(self) -> bool {
        f32::is_finite(self)
    }
    #[inline]
    fn is_nan(self) -> bool {
        f32::is_nan(self)
    }
    #[inline]
    fn trunc_i64(self) -> i64 {
        self as i64
    }
    #[inline]
    fn from_i64(k: i64) -> Self {
        k as f32
    }
}

#[cfg(test)]
mod tests {
    use super::Scalar;

    /// A + B + C against π/2 in f64: the f32 parts carry 8 + 12 + 24 bits,
    /// so their sum is π/2 to about 2⁻⁴⁴ ≈ 6e-14 (relative).
    const SPLIT_SUM_TOL: f64 = 1e-13;

    #[test]
    fn pi_splits_sum_to_pi_over_2() {
        let sum32 = <f32 as Scalar>::FRAC_PI_2_A as f64
            + <f32 as Scalar>::FRAC_PI_2_B as f64
            + <f32 as Scalar>::FRAC_PI_2_C as f64;
        assert!((sum32 - core::f64::consts::FRAC_PI_2).abs() < SPLIT_SUM_TOL);
        let sum64 = <f64 as Scalar>::FRAC_PI_2_A + <f64 as Scalar>::FRAC_PI_2_B;
        assert_eq!(sum64, core::f64::consts::FRAC_PI_2);
        // A and B short enough that k·A, k·B are exact for |k| < 2¹².
        let k = 4095.0_f32;
        let a = <f32 as Scalar>::FRAC_PI_2_A;
        let b = <f32 as Scalar>::FRAC_PI_2_B;
        assert_eq!((k * a) as f64, 4095.0 * a as f64);
        assert_eq!((k * b) as f64, 4095.0 * b as f64);
    }

    #[test]
    fn round_i64_matches_std_round() {
        for i in -400..=400 {
            let x = i as f64 * 0.25 + 1e-3 * (i % 7) as f64;
            assert_eq!(x.round_i64(), x.round() as i64, "x = {x}");
            let y = x as f32;
            assert_eq!(y.round_i64(), y.round() as i64, "y = {y}");
        }
        assert_eq!(f64::NAN.round_i64(), 0);
        assert_eq!(f64::INFINITY.round_i64(), i64::MAX);
    }
}
