//! Angles: wrapping to [−π, π] and `sin`/`cos`, which `core` does not have.
//!
//! `sin_cos` reduces x to r = x − k·π/2 with |r| ≤ π/4 (a three-part
//! Cody-Waite split of π/2, so the reduction loses no precision for the
//! angles a robot sees: |x| < 6000 in f32, 10⁶ in f64) and evaluates the Taylor polynomials of
//! sin r to r¹⁵ and cos r to r¹⁶. On |r| ≤ π/4 the first omitted terms are
//! (π/4)¹⁷/17! ≈ 5e-17 and (π/4)¹⁸/18! ≈ 2e-18, below half an f64 ulp of the
//! result, so the error is a few rounding errors of the evaluation type.

use crate::scalar::Scalar;

/// Taylor coefficients of sin r / r in powers of r²: (−1)ⁿ/(2n+1)!.
const SIN_COEFFS: [f64; 8] = [
    1.0,
    -1.0 / 6.0,
    1.0 / 120.0,
    -1.0 / 5040.0,
    1.0 / 362_880.0,
    -1.0 / 39_916_800.0,
    1.0 / 6_227_020_800.0,
    -1.0 / 1_307_674_368_000.0,
];

/// Taylor coefficients of cos r in powers of r²: (−1)ⁿ/(2n)!.
const COS_COEFFS: [f64; 9] = [
    1.0,
    -1.0 / 2.0,
    1.0 / 24.0,
    -1.0 / 720.0,
    1.0 / 40_320.0,
    -1.0 / 3_628_800.0,
    1.0 / 479_001_600.0,
    -1.0 / 87_178_291_200.0,
    1.0 / 20_922_789_888_000.0,
];

/// Horner evaluation of Σ cₙ·tⁿ.
#[inline]
fn horner<R: Scalar>(coeffs: &[f64], t: R) -> R {
    coeffs
        .iter()
        .rev()
        .fold(R::ZERO, |acc, &c| acc * t + R::from_f64(c))
}

/// x − k·π/2 through the split π/2 = A + B + C (exact products k·A, k·B).
#[inline]
fn minus_quarter_turns<R: Scalar>(x: R, k: i64) -> R {
    let kr = R::from_i64(k);
    ((x - kr * R::FRAC_PI_2_A) - kr * R::FRAC_PI_2_B) - kr * R::FRAC_PI_2_C
}

/// `(sin x, cos x)`; both NaN when `x` is not finite.
pub fn sin_cos<R: Scalar>(x: R) -> (R, R) {
    if !x.is_finite() {
        return (R::NAN, R::NAN);
    }
    let k = (x * R::FRAC_2_PI).round_i64();
    let r = minus_quarter_turns(x, k);
    let r2 = r * r;
    let s = r * horner(&SIN_COEFFS, r2);
    let c = horner(&COS_COEFFS, r2);
    // x = k·π/2 + r: rotate (sin r, cos r) by k quarter turns.
    match k & 3 {
        0 => (s, c),
        1 => (c, -s),
        2 => (-s, -c),
        _ => (-c, s),
    }
}

/// `theta` wrapped into [−π, π] (`PI` of the type; which end ±π lands on
/// depends on rounding); NaN when `theta` is not finite.
///
/// The tracking error θ_e = θ_t − θ_p (eq. 11) is an angle difference: the
/// law's region box spans a range around 0, so θ_e must be taken modulo 2π.
pub fn wrap_angle<R: Scalar>(theta: R) -> R {
    if !theta.is_finite() {
        return R::NAN;
    }
    // 1/(2π) = (2/π)/4: scaling by 4 is exact.
    let quarter = R::HALF * R::HALF;
    let turns = (theta * R::FRAC_2_PI * quarter).round_i64();
    let mut r = minus_quarter_turns(theta, turns.saturating_mul(4));
    if r > R::PI {
        r = minus_quarter_turns(r, 4);
    } else if r < -R::PI {
        r = minus_quarter_turns(r, -4);
    }
    r
}

#[cfg(test)]
mod tests {
    use super::{sin_cos, wrap_angle};

    /// f64 sin/cos against std on |x| ≤ 100: the reduction is exact up to
    /// k·ulp(C) ≪ 1e-16 and the polynomial adds a few ulp of 1 (1.1e-16).
    const F64_TRIG_TOL: f64 = 1e-15;
    /// f32 sin/cos against std's f64 on |x| ≤ 100: the f32 input is exact,
    /// the reduction adds the rounding of r (≈ ulp(1)/2 = 6e-8) and the
    /// polynomial a few f32 ulp of 1.
    const F32_TRIG_TOL: f64 = 3e-7;

    #[test]
    fn sin_cos_f64_matches_std() {
        for i in -20_000..=20_000 {
            let x = i as f64 * 0.005 + 1e-4;
            let (s, c) = sin_cos(x);
            assert!((s - x.sin()).abs() < F64_TRIG_TOL, "sin {x}");
            assert!((c - x.cos()).abs() < F64_TRIG_TOL, "cos {x}");
        }
    }

    #[test]
    fn sin_cos_f32_matches_std() {
        for i in -20_000..=20_000 {
            let x = (i as f64 * 0.005 + 1e-4) as f32;
            let (s, c) = sin_cos(x);
            let xd = x as f64;
            assert!((s as f64 - xd.sin()).abs() < F32_TRIG_TOL, "sin {x}");
            assert!((c as f64 - xd.cos()).abs() < F32_TRIG_TOL, "cos {x}");
        }
    }

    /// Large angles, where the split reduction matters: f32 up to 5000 rad
    /// (k < 2¹², the exactness limit of k·A, k·B), f64 up to 10⁵ rad. The
    /// f32 input's own rounding is excluded (std evaluates the same f32
    /// value in f64); the result is one rounding of r plus the polynomial.
    #[test]
    fn sin_cos_stays_accurate_for_large_angles() {
        for i in 0..=5_000 {
            let x = i as f32 * 0.999_7 + 0.123;
            let (s, c) = sin_cos(x);
            let xd = x as f64;
            assert!((s as f64 - xd.sin()).abs() < F32_TRIG_TOL, "sin {x}");
            assert!((c as f64 - xd.cos()).abs() < F32_TRIG_TOL, "cos {x}");
            let y = -(i as f64) * 20.000_3 - 0.321;
            let (s, c) = sin_cos(y);
            assert!((s - y.sin()).abs() < F64_TRIG_TOL, "sin {y}");
            assert!((c - y.cos()).abs() < F64_TRIG_TOL, "cos {y}");
        }
    }

    #[test]
    fn sin_cos_of_non_finite_is_nan() {
        for x in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let (s, c) = sin_cos(x);
            assert!(s.is_nan() && c.is_nan());
        }
    }

    #[test]
    fn wrap_angle_lands_in_minus_pi_to_pi_and_keeps_the_angle() {
        use core::f64::consts::PI;
        for i in -5_000..=5_000 {
            let theta = i as f64 * 0.01 + 3e-3;
            let w = wrap_angle(theta);
            assert!((-PI..=PI).contains(&w), "{theta} -> {w}");
            // Same angle: sin and cos unchanged.
            assert!((w.sin() - theta.sin()).abs() < 1e-13, "{theta}");
            assert!((w.cos() - theta.cos()).abs() < 1e-13, "{theta}");
        }
        assert_eq!(wrap_angle(PI).abs(), PI);
        assert_eq!(wrap_angle(-PI).abs(), PI);
        assert_eq!(wrap_angle(0.0_f64), 0.0);
        let w32 = wrap_angle(7.0_f32);
        assert!((w32 as f64 - (7.0 - 2.0 * PI)).abs() < 1e-6);
        assert!(wrap_angle(f32::NAN).is_nan());
    }
}
