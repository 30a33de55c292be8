//! Helpers shared by the integration tests.
#![allow(dead_code)]

use formation::{ErrorStats, Metrics, PursuerMetrics};

/// Relative change of P between Riccati iterations at which it has converged.
const RICCATI_TOL: f64 = 1e-12;
/// Iteration cap of the Riccati recursion (it converges in a few thousand).
const RICCATI_MAX_ITER: usize = 200_000;

type M3 = [[f64; 3]; 3];

/// The zero-order-hold unicycle error model at v_ref, w_ref = 0 over `ts`
/// (SPEC-FORMAT.md): A = I + A_c T (A_c nilpotent), B = B_c T + A_c B_c T²/2.
pub fn unicycle_model(v: f64, ts: f64) -> (M3, [[f64; 2]; 3]) {
    let a = [[1.0, 0.0, 0.0], [0.0, 1.0, v * ts], [0.0, 0.0, 1.0]];
    let b = [[ts, 0.0], [0.0, v * ts * ts / 2.0], [0.0, ts]];
    (a, b)
}

/// DLQR gain K = (BᵀSB + R)⁻¹ BᵀSA (eq. 15) by iterating the Riccati
/// recursion to convergence, for diagonal Q and R.
pub fn dlqr_gain(q: [f64; 3], r: [f64; 2], v: f64, ts: f64) -> [[f64; 3]; 2] {
    let (a, b) = unicycle_model(v, ts);
    let mut p: M3 = [[0.0; 3]; 3];
    for i in 0..3 {
        p[i][i] = q[i];
    }
    let mut k = [[0.0; 3]; 2];
    for _ in 0..RICCATI_MAX_ITER {
        // BᵀP (2×3), BᵀPB + R (2×2), BᵀPA (2×3).
        let mut btp = [[0.0; 3]; 2];
        for i in 0..2 {
            for j in 0..3 {
                btp[i][j] = (0..3).map(|l| b[l][i] * p[l][j]).sum();
            }
        }
        let mut s = [[0.0; 2]; 2];
        for i in 0..2 {
            for j in 0..2 {
                s[i][j] = (0..3).map(|l| btp[i][l] * b[l][j]).sum::<f64>()
                    + if i == j { r[i] } else { 0.0 };
            }
        }
        let det = s[0][0] * s[1][1] - s[0][1] * s[1][0];
        let inv = [
            [s[1][1] / det, -s[0][1] / det],
            [-s[1][0] / det, s[0][0] / det],
        ];
        let mut btpa = [[0.0; 3]; 2];
        for i in 0..2 {
            for j in 0..3 {
                btpa[i][j] = (0..3).map(|l| btp[i][l] * a[l][j]).sum();
            }
        }
        for i in 0..2 {
            for j in 0..3 {
                k[i][j] = (0..2).map(|l| inv[i][l] * btpa[l][j]).sum();
            }
        }
        // P⁺ = Q + Aᵀ P (A − B K).
        let mut abk = a;
        for i in 0..3 {
            for j in 0..3 {
                abk[i][j] -= (0..2).map(|l| b[i][l] * k[l][j]).sum::<f64>();
            }
        }
        let mut pn: M3 = [[0.0; 3]; 3];
        for i in 0..3 {
            for j in 0..3 {
                let pabk: f64 = (0..3)
                    .map(|l| a[l][i] * (0..3).map(|m| p[l][m] * abk[m][j]).sum::<f64>())
                    .sum();
                pn[i][j] = pabk + if i == j { q[i] } else { 0.0 };
            }
        }
        let scale = pn.iter().flatten().fold(0.0_f64, |m, x| m.max(x.abs()));
        let diff = (0..3)
            .flat_map(|i| (0..3).map(move |j| (i, j)))
            .fold(0.0_f64, |m, (i, j)| m.max((pn[i][j] - p[i][j]).abs()));
        p = pn;
        if diff <= RICCATI_TOL * scale {
            break;
        }
    }
    k
}

/// The largest value of `f` over the pursuers.
pub fn worst(m: &Metrics, f: impl Fn(&PursuerMetrics) -> f64) -> f64 {
    m.pursuers.iter().map(f).fold(0.0, f64::max)
}

/// |mean| of a statistic.
pub fn abs_mean(s: &ErrorStats) -> f64 {
    s.mean.abs()
}
