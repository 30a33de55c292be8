//! A priori round-off bound of the emitted module's arithmetic.
//!
//! Let `ε` be the unit round-off of the emitted type (`2^-24` for `f32`,
//! `2^-53` for `f64`), `n` the state dimension and `R_j = max(|x_min_j|,
//! |x_max_j|)` the input range. Each table entry is rounded once (relative
//! error `ε`), and a dot product `c + Σ_j w_j x_j` of `n` products and `n`
//! sums has error at most `γ_{n+1} (|c| + Σ_j |w_j| |x_j|)`, `γ_k = kε/(1-kε)`
//! (Higham, Accuracy and Stability of Numerical Algorithms, eq. 3.5). So:
//!
//! * **Location**: a node test `a·x <= b` can go the wrong way only when
//!   `|a·x - b| <= δ`, `δ = max_k (n+2)ε (|b_k| + Σ_j |a_kj| R_j)` (with
//!   `n + 2` absorbing the table rounding and `γ`'s denominator). As normals
//!   have unit length, x is then within Euclidean distance `δ` of the tested
//!   hyperplane, and since `|b_k| <= ‖a_k‖₁ R_max` for a plane that meets the
//!   box, `δ <= 2(n+2)ε √n R_max`: about `1.0e-6 R_max` for f32 at n = 3
//!   (`1.2e-6 R_max` at n = 4). Feasibility (box test, guards) is exact up to
//!   the same `δ` of the feasible set's boundary.
//! * **Law**: with the right leaf, output `i` is off by at most
//!   `E_i = max_l (n+2)ε (|g_li| + Σ_j |f_lij| R_j)`.
//! * **Wrong side**: a test misjudged within `δ` of its hyperplane sends x to
//!   a cell whose law `l` is exact at a point y with `|x - y| <= δ` (the
//!   other side of that hyperplane); the optimal law is continuous and
//!   piecewise affine, so `|u_l(x) - u*(x)| <= |F_l(x - y)| + |u*(y) - u*(x)|
//!   <= 2 L_i δ`, `L_i = max_l ‖f_li‖₂`.
//!
//! Hence `|u_emitted,i(x) - u*_i(x)| <= E_i + 2 L_i δ` at every x where the
//! emitted module and the exact law both give an input. This assumes one
//! misjudged test per walk (two hyperplanes both within `δ` of x meet near a
//! lower-dimensional face, a set of measure `O(δ²)`), and `x` already in the
//! emitted type (rounding a caller's `f64` state adds `L_i ε |x|`).
//!
//! The grid in front of the tree (`emit::grid`) changes none of this: its
//! cell index only chooses where the walk starts, every test it skips is
//! decided on the whole cell with a margin beyond the test's round-off, and
//! the tests that remain are the root walk's, in the same arithmetic, so the
//! module reaches the leaf of the root walk (`evaluate_emitted`) or one
//! that gives the same input bit for bit on the whole cell.

use serde::{Deserialize, Serialize};

use super::{ExplicitLaw, FloatKind};

/// The a priori bound of [`ExplicitLaw::roundoff_bound`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RoundoffBound {
    /// Unit round-off `ε` of the emitted type.
    pub unit: f64,
    /// `R_max`, the largest |bound| of the region box.
    pub input_range: f64,
    /// `δ`: node tests and feasibility are exact beyond this distance.
    pub location: f64,
    /// `E_i`: the law evaluation error, per output.
    pub law: Vec<f64>,
    /// `L_i`: the largest gain row norm, per output.
    pub lipschitz: Vec<f64>,
    /// `E_i + 2 L_i δ`: the output error bound, per output.
    pub output: Vec<f64>,
}

impl ExplicitLaw {
    /// The round-off bound of the emitted module (module docs of
    /// `ir::bound` give the derivation).
    pub fn roundoff_bound(&self) -> RoundoffBound {
        let unit = match self.float {
            FloatKind::F32 => f64::from(f32::EPSILON) / 2.0,
            FloatKind::F64 => f64::EPSILON / 2.0,
        };
        let n = self.n_x;
        let k = (n + 2) as f64 * unit;
        let range: Vec<f64> = self
            .x_min
            .iter()
            .zip(&self.x_max)
            .map(|(lo, hi)| lo.abs().max(hi.abs()) * (1.0 + unit))
            .collect();
        let weighted = |c: f64, w: &[f64]| {
            c.abs() + w.iter().zip(&range).map(|(a, r)| a.abs() * r).sum::<f64>()
        };
        let tree = &self.tree;
        let location = (0..tree.plane_count())
            .map(|p| k * weighted(tree.plane_b[p], &tree.plane_a[p * n..(p + 1) * n]))
            .fold(0.0, f64::max);
        let mut law = vec![0.0_f64; self.n_u];
        let mut lipschitz = vec![0.0_f64; self.n_u];
        for l in &self.laws {
            for i in 0..self.n_u {
                let f = &l.f[i * n..(i + 1) * n];
                law[i] = law[i].max(k * weighted(l.g[i], f));
                lipschitz[i] = lipschitz[i].max(f.iter().map(|v| v * v).sum::<f64>().sqrt());
            }
        }
        let output = law
            .iter()
            .zip(&lipschitz)
            .map(|(e, l)| e + 2.0 * l * location)
            .collect();
        RoundoffBound {
            unit,
            input_range: range.iter().copied().fold(0.0, f64::max),
            location,
            law,
            lipschitz,
            output,
        }
    }
}
