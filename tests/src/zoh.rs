//! An independent zero-order-hold discretisation (not nalgebra's `exp`),
//! to check the discrete model (A, B) that `mpcgen` hands the reference:
//!
//! [A_d B_d; 0 I] = exp([A B; 0 0]·T),
//!
//! with the exponential by scaling and squaring of a Taylor series: scale
//! M by 2⁻ˢ until ‖M‖∞ ≤ ½, sum 30 terms (remainder ≤ 2⁻³⁰/30! ≈ 0), and
//! square s times.

use nalgebra::DMatrix;

/// Taylor terms: (½)³⁰/30! ≈ 4e-42, far below f64 resolution.
const TERMS: usize = 30;

/// exp(m).
pub fn expm(m: &DMatrix<f64>) -> DMatrix<f64> {
    let n = m.nrows();
    let norm = (0..n)
        .map(|i| m.row(i).iter().map(|v| v.abs()).sum::<f64>())
        .fold(0.0, f64::max);
    let mut squarings = 0;
    let mut scale = 1.0;
    while norm * scale > 0.5 {
        scale *= 0.5;
        squarings += 1;
    }
    let ms = m * scale;
    let mut term = DMatrix::<f64>::identity(n, n);
    let mut sum = term.clone();
    for k in 1..=TERMS {
        term = &term * &ms / k as f64;
        sum += &term;
    }
    for _ in 0..squarings {
        sum = &sum * &sum;
    }
    sum
}

/// (A_d, B_d) of ẋ = A x + B u held over `ts`.
pub fn zoh(a: &DMatrix<f64>, b: &DMatrix<f64>, ts: f64) -> (DMatrix<f64>, DMatrix<f64>) {
    let (n, m) = (a.nrows(), b.ncols());
    let mut blk = DMatrix::zeros(n + m, n + m);
    blk.view_mut((0, 0), (n, n)).copy_from(&(a * ts));
    blk.view_mut((0, n), (n, m)).copy_from(&(b * ts));
    let e = expm(&blk);
    (
        e.view((0, 0), (n, n)).into_owned(),
        e.view((0, n), (n, m)).into_owned(),
    )
}
