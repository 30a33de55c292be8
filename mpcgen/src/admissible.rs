//! The maximal output-admissible set of a linear closed loop, for the MPC
//! terminal constraint `"terminal_set": "lqr_admissible"`.
//!
//! For `x⁺ = A x` and output constraints `H x ≤ b`, Gilbert & Tan (1991,
//! "Linear systems with state and control constraints: the theory and
//! application of maximal output admissible sets", IEEE TAC 36(9)) define
//!
//! ```text
//! O∞ = { x : H Aᵏ x ≤ b for all k ≥ 0 },   O_t = { x : H Aᵏ x ≤ b, k = 0..t }.
//! ```
//!
//! O∞ is positively invariant (`A O∞ ⊆ O∞`) and contains every invariant
//! set inside `H x ≤ b`. If `O_t = O_{t+1}` then `O∞ = O_t`: the set is
//! finitely determined with index `t`. Gilbert & Tan show that this happens
//! for some `t` when A is asymptotically stable and the outputs `H x` are
//! confined to a bounded set with 0 in its interior; unobservable states
//! only add directions along which O∞ is unbounded.
//!
//! Bounded outputs are required here. With an output bounded on one side
//! only, the sets `O_t` can stay unbounded while the rows `H Aᵏ` align
//! with A's slowest mode, and the LPs then cannot tell an unbounded
//! maximum from a finite one: `A = diag(0.5, 0.8)` with `x₁ + x₂ ≤ 1`
//! alone is not finitely determined, yet in double precision Clarabel
//! reports the rows of step 55 implied. With bounded outputs and an
//! observable pair, `O_{n-1}` (n the state dimension) is bounded, and so
//! is every set an LP runs over after it.
//!
//! [`maximal_admissible`] therefore reduces the loop to its observable
//! part, takes the rows of steps 0 to r - 1 as they are (r the observable
//! dimension), then runs Gilbert & Tan's test `O_t = O_{t+1}` (one LP per
//! row of step `t + 1`) and drops redundant rows. The LPs go through the
//! crate's [`QpBackend`] (Clarabel).

use nalgebra::{DMatrix, DVector, SVD};
use thiserror::Error;

use crate::model::{eigenvalues, ModelError, UNSTABLE_TOL};
use crate::qp::{default_backend, QpBackend, QpStatus};
use crate::spec::eig_max_iter;

/// A row of step k is implied by the current set when its LP maximum is at
/// most `d + ADMISSIBLE_TOL · max(1, d)`, `d` its offset, in units where the
/// farthest constraint row of step 0 lies at distance 1 from the origin
/// (rows of unit norm). Clarabel solves to 1e-9 ([`crate::qp::clarabel::CLARABEL_EPS`])
/// and, on a stalled solve, to 1e-7; 1e-7 keeps LP round-off from adding
/// rows that change nothing, while the set it returns is at most that much
/// (relative) larger than O∞. The same tolerance decides redundancy.
pub const ADMISSIBLE_TOL: f64 = 1e-7;

/// A direction v is unobservable when `|O v| ≤ OBSERVABLE_TOL · σ_max(O)`,
/// O the observability matrix of the outputs in units of their bounds
/// (`H_i / b_i`). Along such a direction O∞ extends at least `1/OBSERVABLE_TOL`
/// times farther than along the best observed one, far beyond any use as
/// a terminal set, and is taken as unbounded; the value matches the
/// crate's rank tests ([`crate::model::PBH_RANK_TOL`]) and is far above
/// the SVD's round-off (~1e-16 relative).
pub const OBSERVABLE_TOL: f64 = 1e-9;

/// Steps of the Gilbert–Tan iteration before giving up. The index `t` is reached once
/// `‖H Aᵗ⁺¹‖` times the extent of `O_t` drops below the nearest constraint,
/// i.e. after about `ln(extent / distance) / ln(1/ρ)` steps for spectral
/// radius ρ (plus A's transient): 1000 steps cover ρ = 0.99 with a ratio up
/// to 2·10⁴ (`0.99¹⁰⁰⁰ ≈ 4·10⁻⁵`). A set that needs more is too thin in
/// some direction to serve as a terminal constraint (the Jordan block
/// `[[ρ, 1], [0, ρ]]` in the unit box needs 255 steps at ρ = 0.995 and
/// passes the cap at ρ = 0.999), and the cap bounds the work at
/// `1000 · rows(H)` LPs of at most as many rows.
pub const MAX_STEPS: usize = 1000;

/// A polyhedron `{ x : h x ≤ b }`. Rows returned by [`maximal_admissible`]
/// have unit Euclidean norm, so `b[i]` is the distance of facet `i` from the
/// origin, and none is redundant.
#[derive(Debug, Clone, PartialEq)]
pub struct Polyhedron {
    /// Row normals (one row per halfspace, `rows × n`).
    pub h: DMatrix<f64>,
    /// Offsets (`rows`).
    pub b: DVector<f64>,
}

/// Why the maximal output-admissible set could not be computed.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum AdmissibleError {
    /// `a_cl` has no rows: there is no state.
    #[error("A_cl is empty: the state dimension must be at least one")]
    NoState,
    /// A dimension of the input does not match the state dimension or `h`.
    #[error("{what} is {found}, expected {expected}")]
    Dimension {
        /// Which dimension.
        what: &'static str,
        /// What it must be.
        expected: usize,
        /// What it is.
        found: usize,
    },
    /// An input, or a matrix computed from them (`H_i / b_i`, `H A_clᵏ`),
    /// has a NaN or infinite entry.
    #[error("{what} has a non-finite entry")]
    NonFinite {
        /// Which matrix.
        what: &'static str,
    },
    /// A decomposition (the eigenvalues of `a_cl`, the SVD of the
    /// observability matrix) did not converge within its cap.
    #[error(transparent)]
    Decomposition(#[from] ModelError),
    /// `a_cl` is not asymptotically stable: O∞ need not be finitely
    /// determined, nor bounded away from the constraints.
    #[error(
        "A_cl is not asymptotically stable: spectral radius {spectral_radius} \
         (must be below 1 - {UNSTABLE_TOL:e})"
    )]
    NotStable {
        /// The largest eigenvalue modulus.
        spectral_radius: f64,
    },
    /// `b[row] ≤ 0`: the origin is not strictly inside the constraints.
    #[error("b[{row}] = {value} is not positive: the origin must lie strictly inside H x <= b")]
    OriginNotInterior {
        /// The first such row.
        row: usize,
        /// Its offset.
        value: f64,
    },
    /// The output `h[row] · x` has no lower bound over `h x ≤ b` (it is
    /// bounded from above only), so Gilbert & Tan's finite determination
    /// does not apply and the LPs could not tell whether the set closes.
    #[error(
        "row {row} of H bounds its output from above only (no lower bound over H x <= b): \
         the admissible set needs every output bounded on both sides"
    )]
    OutputUnbounded {
        /// The first such row.
        row: usize,
    },
    /// The rows of step `steps` were still not implied by the earlier ones.
    #[error(
        "the admissible set is not finitely determined within {steps} steps \
         (spectral radius too close to 1, or a set very elongated against its constraints)"
    )]
    NotFinitelyDetermined {
        /// The step cap that was reached.
        steps: usize,
    },
    /// An LP failed (solver error, or infeasible although the origin is
    /// strictly inside every row).
    #[error("LP failed: {0}")]
    Lp(String),
    /// The deadline passed before the set was determined.
    #[error("the time limit passed after {steps} steps of the admissible set")]
    TimeLimit {
        /// Steps done.
        steps: usize,
    },
}

/// O∞ = { x : H A_clᵏ x ≤ b for all k ≥ 0 } for `x⁺ = a_cl x` and output
/// constraints `h x ≤ b` (Gilbert & Tan 1991).
///
/// Preconditions, each checked with its [`AdmissibleError`]: `a_cl` square
/// and `h`, `b` of matching sizes; every entry finite; `b > 0` entrywise
/// (the origin strictly inside); `a_cl` asymptotically stable (spectral
/// radius below `1 - UNSTABLE_TOL`); every output `h_i · x` bounded from
/// both sides over `h x ≤ b` (as with boxes on inputs and states). Zero
/// rows of `h` hold everywhere and are dropped.
///
/// The result has unit rows and none redundant. It is unbounded along the
/// unobservable directions of (H, A_cl) ([`OBSERVABLE_TOL`]), bounded
/// otherwise, and has no rows when H is zero. It may exceed O∞ by
/// [`ADMISSIBLE_TOL`] (relative).
///
/// The iteration: with r the observable dimension, the rows of steps
/// 0 to r - 1 bound the set (outputs bounded, pair observable); then for
/// k = r, r+1, …, every row of `H Aᵏ` is maximised over `O_{k-1}`, and when
/// every maximum is within [`ADMISSIBLE_TOL`] of its bound, `O∞ = O_{k-1}`
/// (Gilbert & Tan's test `O_t = O_{t+1}`). Rows that are implied are not
/// added (they would not change the set), nor rows whose normal is zero or
/// whose distance from the origin overflows (no point of representable norm
/// violates them). A maximum the LP reports unbounded counts as not
/// implied. Beyond [`MAX_STEPS`] steps the result is
/// [`AdmissibleError::NotFinitelyDetermined`].
pub fn maximal_admissible(
    a_cl: &DMatrix<f64>,
    h: &DMatrix<f64>,
    b: &DVector<f64>,
) -> Result<Polyhedron, AdmissibleError> {
    maximal_admissible_within(a_cl, h, b, None)
}

/// [`maximal_admissible`], stopping with [`AdmissibleError::TimeLimit`]
/// when `deadline` passes (checked once per step).
pub fn maximal_admissible_within(
    a_cl: &DMatrix<f64>,
    h: &DMatrix<f64>,
    b: &DVector<f64>,
    deadline: Option<std::time::Instant>,
) -> Result<Polyhedron, AdmissibleError> {
    gilbert_tan(a_cl, h, b, MAX_STEPS, deadline).map(|(set, _)| set)
}

/// One row `h · x ≤ d` with `|h| = 1`.
struct Row {
    h: Vec<f64>,
    d: f64,
}

/// The loop restricted to its observable subspace: `x = w z + (unobservable)`
/// with `w` orthonormal (None: the identity, the pair is observable).
struct Observable {
    w: Option<DMatrix<f64>>,
    a: DMatrix<f64>,
    h: DMatrix<f64>,
}

/// The set and its index `t` (`O∞ = O_t`; the first `t ≥ r - 1` with
/// `O_t = O_{t+1}`), with at most `max_steps` steps and until `deadline`.
fn gilbert_tan(
    a_cl: &DMatrix<f64>,
    h: &DMatrix<f64>,
    b: &DVector<f64>,
    max_steps: usize,
    deadline: Option<std::time::Instant>,
) -> Result<(Polyhedron, usize), AdmissibleError> {
    check_input(a_cl, h, b)?;
    let n = a_cl.nrows();
    // Each output in units of its bound: H x ≤ b ⇔ (H_i / b_i) x ≤ 1.
    let hs = DMatrix::from_fn(h.nrows(), n, |i, j| h[(i, j)] / b[i]);
    if hs.iter().any(|x| !x.is_finite()) {
        return Err(AdmissibleError::NonFinite { what: "H_i / b_i" });
    }
    let mut backend = default_backend();
    check_outputs_bounded(&mut backend, &hs)?;
    let Some(obs) = observable_part(a_cl, &hs)? else {
        // H = 0: 0 ≤ b holds everywhere, O∞ = Rⁿ.
        return Ok((empty(n), 0));
    };
    let r = obs.a.nrows();
    // Scale: the farthest row of step 0 at distance 1, so that the LP data
    // are O(1) whatever the units of x (the set scales with b).
    let scale = step_rows(&obs.h, 1.0).map(|row| row.d).fold(0.0, f64::max);
    if scale == 0.0 {
        return Ok((empty(n), 0));
    }
    // O_{r-1}: bounded, so every LP below has a finite maximum.
    let mut g = obs.h.clone(); // H Aᵏ in z
    let mut rows: Vec<Row> = step_rows(&g, scale).collect();
    for _ in 1..r {
        g = next_step(&g, &obs.a)?;
        rows.extend(step_rows(&g, scale));
    }
    let mut determined = None;
    for k in r..=max_steps {
        if deadline.is_some_and(|d| std::time::Instant::now() > d) {
            return Err(AdmissibleError::TimeLimit { steps: k });
        }
        g = next_step(&g, &obs.a)?;
        let current: Vec<&Row> = rows.iter().collect();
        let mut new = Vec::new();
        for row in step_rows(&g, scale) {
            let max = maximise(&mut backend, &current, &row.h)?;
            if !implied(max, row.d) {
                new.push(row);
            }
        }
        if new.is_empty() {
            determined = Some(k - 1);
            break;
        }
        rows.extend(new);
    }
    let Some(index) = determined else {
        return Err(AdmissibleError::NotFinitelyDetermined { steps: max_steps });
    };
    // Redundant rows: maximise each over the rows still kept but itself;
    // rows found redundant leave at once, so of two equal rows one stays.
    let mut keep = vec![true; rows.len()];
    for i in 0..rows.len() {
        keep[i] = false;
        let others: Vec<&Row> = rows
            .iter()
            .zip(&keep)
            .filter(|(_, k)| **k)
            .map(|(r, _)| r)
            .collect();
        let max = maximise(&mut backend, &others, &rows[i].h)?;
        keep[i] = !implied(max, rows[i].d);
    }
    let kept: Vec<&Row> = rows
        .iter()
        .zip(&keep)
        .filter(|(_, k)| **k)
        .map(|(r, _)| r)
        .collect();
    let hz = DMatrix::from_fn(kept.len(), r, |i, j| kept[i].h[j]);
    // Back to x: the rows h_z wᵀ keep unit norm (w has orthonormal columns).
    let hx = match &obs.w {
        Some(w) => hz * w.transpose(),
        None => hz,
    };
    let bx = DVector::from_iterator(kept.len(), kept.iter().map(|row| row.d * scale));
    Ok((Polyhedron { h: hx, b: bx }, index))
}

/// `g A`, checked finite.
fn next_step(g: &DMatrix<f64>, a: &DMatrix<f64>) -> Result<DMatrix<f64>, AdmissibleError> {
    let next = g * a;
    if next.iter().all(|x| x.is_finite()) {
        Ok(next)
    } else {
        Err(AdmissibleError::NonFinite { what: "H A_cl^k" })
    }
}

/// Every output `hs_i · x` bounded below over `hs x ≤ 1` (it is bounded
/// above by its own row): an LP per row.
fn check_outputs_bounded(
    backend: &mut dyn QpBackend,
    hs: &DMatrix<f64>,
) -> Result<(), AdmissibleError> {
    let rows: Vec<(usize, Row)> = (0..hs.nrows())
        .filter_map(|i| unit_row(&row_of(hs, i), 1.0).map(|r| (i, r)))
        .collect();
    let refs: Vec<&Row> = rows.iter().map(|(_, r)| r).collect();
    for (i, row) in &rows {
        let down: Vec<f64> = row.h.iter().map(|x| -x).collect();
        if maximise(backend, &refs, &down)?.is_none() {
            return Err(AdmissibleError::OutputUnbounded { row: *i });
        }
    }
    Ok(())
}

/// The observable part of (hs, a): the SVD of `[hs; hs a; …; hs aⁿ⁻¹]`
/// gives the observable subspace as the span of the right singular vectors
/// above [`OBSERVABLE_TOL`]; the rows `hs aᵏ` lie in it, and `a` maps its
/// complement (the unobservable subspace) into itself, so `hs aᵏ x =
/// (hs w)(wᵀ a w)ᵏ wᵀ x`. None when every output is zero.
fn observable_part(
    a: &DMatrix<f64>,
    hs: &DMatrix<f64>,
) -> Result<Option<Observable>, AdmissibleError> {
    let (n, p) = (a.nrows(), hs.nrows());
    if hs.iter().all(|&x| x == 0.0) {
        return Ok(None);
    }
    let mut obs = DMatrix::zeros(p * n, n);
    let mut block = hs.clone();
    for k in 0..n {
        if k > 0 {
            block = next_step(&block, a)?;
        }
        obs.view_mut((k * p, 0), (p, n)).copy_from(&block);
    }
    let what = "the SVD of the observability matrix";
    let iterations = eig_max_iter(n);
    let svd = SVD::try_new_unordered(obs, false, true, f64::EPSILON, iterations)
        .ok_or(ModelError::NoConvergence { what, iterations })?;
    let v_t = svd
        .v_t
        .ok_or(ModelError::NoConvergence { what, iterations })?;
    let sigma = &svd.singular_values;
    let top = sigma.iter().fold(0.0, |m: f64, &s| m.max(s));
    if sigma.iter().chain(v_t.iter()).any(|x| !x.is_finite()) {
        return Err(AdmissibleError::NonFinite { what });
    }
    let observed: Vec<usize> = (0..sigma.len())
        .filter(|&i| sigma[i] > OBSERVABLE_TOL * top)
        .collect();
    if observed.len() == n {
        return Ok(Some(Observable {
            w: None,
            a: a.clone(),
            h: hs.clone(),
        }));
    }
    let w = v_t.select_rows(&observed).transpose();
    Ok(Some(Observable {
        a: w.transpose() * a * &w,
        h: hs * &w,
        w: Some(w),
    }))
}

/// Row `i` of `m`.
fn row_of(m: &DMatrix<f64>, i: usize) -> Vec<f64> {
    m.row(i).iter().copied().collect()
}

/// The dimension, finiteness, origin and stability preconditions.
fn check_input(
    a: &DMatrix<f64>,
    h: &DMatrix<f64>,
    b: &DVector<f64>,
) -> Result<(), AdmissibleError> {
    let n = a.nrows();
    if n == 0 {
        return Err(AdmissibleError::NoState);
    }
    let dims = [
        ("the number of columns of A_cl", n, a.ncols()),
        ("the number of columns of H", n, h.ncols()),
        ("the length of b", h.nrows(), b.len()),
    ];
    if let Some(&(what, expected, found)) = dims.iter().find(|(_, e, f)| e != f) {
        return Err(AdmissibleError::Dimension {
            what,
            expected,
            found,
        });
    }
    for (what, finite) in [
        ("A_cl", a.iter().all(|x| x.is_finite())),
        ("H", h.iter().all(|x| x.is_finite())),
        ("b", b.iter().all(|x| x.is_finite())),
    ] {
        if !finite {
            return Err(AdmissibleError::NonFinite { what });
        }
    }
    if let Some(row) = b.iter().position(|&v| v <= 0.0) {
        return Err(AdmissibleError::OriginNotInterior { row, value: b[row] });
    }
    let spectral_radius = eigenvalues(a, "the eigenvalues of A_cl")?
        .iter()
        .map(|l| l.norm())
        .fold(0.0, f64::max);
    if spectral_radius >= 1.0 - UNSTABLE_TOL {
        return Err(AdmissibleError::NotStable { spectral_radius });
    }
    Ok(())
}

/// The polyhedron without rows (all of Rⁿ).
fn empty(n: usize) -> Polyhedron {
    Polyhedron {
        h: DMatrix::zeros(0, n),
        b: DVector::zeros(0),
    }
}

/// The rows of one step, `g x ≤ 1`, normalised and divided by `scale`.
fn step_rows(g: &DMatrix<f64>, scale: f64) -> impl Iterator<Item = Row> + '_ {
    (0..g.nrows()).filter_map(move |i| unit_row(&row_of(g, i), scale))
}

/// `r x ≤ 1` as a unit row at distance `1 / |r| / scale`; None when `r` is
/// zero (always satisfied) or the distance overflows.
fn unit_row(r: &[f64], scale: f64) -> Option<Row> {
    // |r| without overflow or underflow of the squares.
    let big = r.iter().fold(0.0, |m: f64, x| m.max(x.abs()));
    if big == 0.0 {
        return None;
    }
    let norm = big * r.iter().map(|x| (x / big) * (x / big)).sum::<f64>().sqrt();
    let d = 1.0 / norm / scale;
    d.is_finite().then(|| Row {
        h: r.iter().map(|x| x / norm).collect(),
        d,
    })
}

/// Whether a row at distance `d` is implied by a set over which its maximum
/// is `max` (None: unbounded).
fn implied(max: Option<f64>, d: f64) -> bool {
    matches!(max, Some(v) if v <= d + ADMISSIBLE_TOL * d.max(1.0))
}

/// `max c · x` over `rows`, `c` of unit norm: None when unbounded. Every
/// row has a positive offset, so the origin is a strictly feasible point
/// and an infeasible status is a solver failure.
fn maximise(
    backend: &mut dyn QpBackend,
    rows: &[&Row],
    c: &[f64],
) -> Result<Option<f64>, AdmissibleError> {
    if rows.is_empty() {
        return Ok(None);
    }
    let n = c.len();
    let a = DMatrix::from_fn(rows.len(), n, |i, j| rows[i].h[j]);
    let d: Vec<f64> = rows.iter().map(|r| r.d).collect();
    let q: Vec<f64> = c.iter().map(|x| -x).collect();
    let sol = backend
        .solve(None, &q, &a, &d)
        .map_err(|e| AdmissibleError::Lp(e.to_string()))?;
    match sol.status {
        QpStatus::Optimal => {
            let v: f64 = c.iter().zip(&sol.x).map(|(c, x)| c * x).sum();
            if v.is_finite() && sol.x.len() == n {
                Ok(Some(v))
            } else {
                Err(AdmissibleError::Lp("the LP optimum is not finite".into()))
            }
        }
        QpStatus::Unbounded => Ok(None),
        QpStatus::Infeasible => Err(AdmissibleError::Lp(
            "LP reported infeasible although the origin satisfies every row".into(),
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::dlqr;
    use crate::qp::clarabel::{ClarabelBackend, CLARABEL_REFERENCE_EPS};

    /// SplitMix64 (Steele, Lea & Flood 2014): seeded and deterministic.
    struct Rng(u64);

    impl Rng {
        fn next_u64(&mut self) -> u64 {
            self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
            let mut z = self.0;
            z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
            z ^ (z >> 31)
        }
        /// Uniform in [lo, hi).
        fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
            lo + (hi - lo) * ((self.next_u64() >> 11) as f64 / (1u64 << 53) as f64)
        }
    }

    fn mat(rows: &[&[f64]]) -> DMatrix<f64> {
        DMatrix::from_fn(rows.len(), rows[0].len(), |i, j| rows[i][j])
    }

    fn vector(v: &[f64]) -> DVector<f64> {
        DVector::from_column_slice(v)
    }

    /// `max c · x` over `p` by a Clarabel solve of its own, at the
    /// reference tolerance; None when unbounded.
    fn lp_max(p: &Polyhedron, c: &[f64]) -> Option<f64> {
        let mut backend = ClarabelBackend::with_tolerance(CLARABEL_REFERENCE_EPS);
        let q: Vec<f64> = c.iter().map(|x| -x).collect();
        let sol = backend.solve(None, &q, &p.h, p.b.as_slice()).unwrap();
        match sol.status {
            QpStatus::Optimal => Some(c.iter().zip(&sol.x).map(|(c, x)| c * x).sum()),
            QpStatus::Unbounded => None,
            QpStatus::Infeasible => panic!("the set excludes the origin"),
        }
    }

    /// The first step `t ≤ steps` at which `x_t = aᵗ x0` violates `h x ≤ b`
    /// by more than a relative 1e-9 (round-off of the simulation), if any.
    fn first_violation(
        a: &DMatrix<f64>,
        h: &DMatrix<f64>,
        b: &DVector<f64>,
        x0: &DVector<f64>,
        steps: usize,
    ) -> Option<usize> {
        let mut x = x0.clone();
        for t in 0..=steps {
            let y = h * &x;
            if (0..b.len()).any(|i| y[i] > b[i] * (1.0 + 1e-9)) {
                return Some(t);
            }
            x = a * &x;
        }
        None
    }

    /// A point in the relative interior of facet `j` of `p` and its
    /// Chebyshev radius within the facet's hyperplane (capped at `cap`):
    /// an LP in coordinates `x = b_j h_j + N y` of that hyperplane.
    fn facet_centre(p: &Polyhedron, j: usize, cap: f64) -> (DVector<f64>, f64) {
        let n = p.h.ncols();
        let hj: DVector<f64> = p.h.row(j).transpose();
        let x0 = &hj * p.b[j];
        if n == 1 {
            return (x0, cap);
        }
        // Householder reflector with P h_j = ∓e₁: its columns 2..n are an
        // orthonormal basis N of the hyperplane's directions.
        let mut v = hj.clone();
        v[0] += if hj[0] >= 0.0 { 1.0 } else { -1.0 };
        let refl = DMatrix::identity(n, n) - &v * v.transpose() * (2.0 / v.dot(&v));
        let basis = refl.columns(1, n - 1).into_owned();
        let (mut rows, mut rhs) = (Vec::new(), Vec::new());
        for i in (0..p.h.nrows()).filter(|&i| i != j) {
            let hn = p.h.row(i) * &basis;
            let slack = p.b[i] - (p.h.row(i) * &x0)[0];
            if hn.norm() < 1e-12 {
                // Parallel to facet j: must not cut the hyperplane off.
                assert!(slack >= -1e-9, "row {i} excludes facet {j}");
                continue;
            }
            let mut r: Vec<f64> = hn.iter().copied().collect();
            r.push(hn.norm());
            rows.push(r);
            rhs.push(slack);
        }
        let mut cap_row = vec![0.0; n];
        cap_row[n - 1] = 1.0;
        rows.push(cap_row);
        rhs.push(cap);
        let a = DMatrix::from_fn(rows.len(), n, |i, k| rows[i][k]);
        let mut q = vec![0.0; n];
        q[n - 1] = -1.0;
        let mut backend = ClarabelBackend::with_tolerance(CLARABEL_REFERENCE_EPS);
        let sol = backend.solve(None, &q, &a, &rhs).unwrap();
        assert_eq!(sol.status, QpStatus::Optimal, "facet {j}");
        let y = DVector::from_column_slice(&sol.x[..n - 1]);
        (x0 + basis * y, sol.x[n - 1])
    }

    /// Steps simulated from each test point: past the index of every set
    /// in these tests (at most a few dozen), and 0.95⁵⁰⁰ ≈ 7·10⁻¹² leaves
    /// nothing of a transient.
    const SIM_STEPS: usize = 500;

    /// Checks that `set` is O∞ of `x⁺ = a x`, `h x ≤ b`, and bounded:
    /// unit rows; inside `h x ≤ b`; invariant (the LP maximum of every row
    /// of `set.h a` over the set within its bound); every row a facet (its
    /// in-facet Chebyshev radius positive); maximal (the centre of each
    /// facet pushed out radially by 1e-4 violates `h x ≤ b` within
    /// [`SIM_STEPS`], pushed in by 1e-4 never does); and random points
    /// near the boundary, more than 1e-5 (relative) inside or outside, are
    /// classified as the simulation classifies them.
    fn check_is_o_inf(
        a: &DMatrix<f64>,
        h: &DMatrix<f64>,
        b: &DVector<f64>,
        set: &Polyhedron,
        rng: &mut Rng,
    ) {
        let n = a.nrows();
        let m = set.h.nrows();
        assert!(m > 0);
        let scale = set.b.max();
        let tol = 1e-6 * scale;
        for j in 0..m {
            assert!(
                (set.h.row(j).norm() - 1.0).abs() < 1e-12,
                "row {j} not unit"
            );
        }
        for i in 0..h.nrows() {
            let hi: Vec<f64> = h.row(i).iter().copied().collect();
            let max = lp_max(set, &hi).expect("bounded");
            assert!(
                max <= b[i] * (1.0 + 1e-6),
                "outside constraint {i}: {max} > {}",
                b[i]
            );
        }
        for j in 0..m {
            let image: Vec<f64> = (set.h.row(j) * a).iter().copied().collect();
            let max = lp_max(set, &image).expect("bounded");
            assert!(
                max <= set.b[j] + tol,
                "not invariant at row {j}: {max} > {}",
                set.b[j]
            );
        }
        let mut inner = Vec::with_capacity(m);
        for j in 0..m {
            let (c, radius) = facet_centre(set, j, scale);
            assert!(
                radius > 1e-6 * scale,
                "row {j} is not a facet (radius {radius:e})"
            );
            let out = &c * (1.0 + 1e-4);
            assert!(
                first_violation(a, h, b, &out, SIM_STEPS).is_some(),
                "just outside facet {j} is admissible: the set is too small"
            );
            let inside = &c * (1.0 - 1e-4);
            assert_eq!(
                first_violation(a, h, b, &inside, SIM_STEPS),
                None,
                "just inside facet {j} is not admissible: the set is too large"
            );
            inner.push(inside);
        }
        // Convex combinations of the inner points (and the origin).
        for _ in 0..20 {
            let w: Vec<f64> = (0..=m).map(|_| rng.uniform(0.0, 1.0)).collect();
            let total: f64 = w.iter().sum();
            let x = inner
                .iter()
                .zip(&w)
                .fold(DVector::zeros(n), |acc, (p, wi)| acc + p * (wi / total));
            assert_eq!(first_violation(a, h, b, &x, SIM_STEPS), None, "{x}");
        }
        // Points along random directions u at t times the boundary's
        // distance s(u) = min over rows with h·u > 0 of b / (h·u), t in
        // [0.5, 1.5]: both sides of the boundary even for thin sets.
        let (mut inside, mut outside) = (0, 0);
        for _ in 0..200 {
            let u = DVector::from_iterator(n, (0..n).map(|_| rng.uniform(-1.0, 1.0)));
            let hu = &set.h * &u;
            let s = (0..m)
                .filter(|&i| hu[i] > 0.0)
                .map(|i| set.b[i] / hu[i])
                .fold(f64::INFINITY, f64::min);
            assert!(s.is_finite(), "the set is unbounded along {u}");
            let x = u * (s * rng.uniform(0.5, 1.5));
            let margin = (&set.b - &set.h * &x).min() / scale;
            let violated = first_violation(a, h, b, &x, SIM_STEPS).is_some();
            if margin > 1e-5 {
                assert!(!violated, "{x} is inside the set but not admissible");
                inside += 1;
            } else if margin < -1e-5 {
                assert!(violated, "{x} is outside the set but admissible");
                outside += 1;
            }
        }
        assert!(
            inside > 0 && outside > 0,
            "{inside} inside, {outside} outside"
        );
    }

    /// Whether `set` has the row `h · x ≤ b` to within `tol` entrywise.
    fn has_row(set: &Polyhedron, h: &[f64], b: f64, tol: f64) -> bool {
        (0..set.h.nrows()).any(|i| {
            (set.b[i] - b).abs() < tol
                && h.iter()
                    .enumerate()
                    .all(|(j, v)| (set.h[(i, j)] - v).abs() < tol)
        })
    }

    /// Sorted (h, b) of a one-dimensional set.
    fn interval(set: &Polyhedron) -> Vec<(f64, f64)> {
        let mut rows: Vec<(f64, f64)> = (0..set.h.nrows())
            .map(|i| (set.h[(i, 0)], set.b[i]))
            .collect();
        rows.sort_by(|x, y| x.0.total_cmp(&y.0));
        rows
    }

    /// x⁺ = 0.5 x and |x| ≤ 1: |0.5ᵏ x| ≤ |x|, so O∞ = [-1, 1] (index 0).
    /// x⁺ = -0.9 x and |2x| ≤ 1: likewise O∞ = [-0.5, 0.5], as unit rows
    /// ±x ≤ 0.5.
    #[test]
    fn admissible_scalar_loops() {
        let h = mat(&[&[1.0], &[-1.0]]);
        let (set, index) =
            gilbert_tan(&mat(&[&[0.5]]), &h, &vector(&[1.0, 1.0]), MAX_STEPS, None).unwrap();
        assert_eq!(index, 0);
        assert_eq!(interval(&set), vec![(-1.0, 1.0), (1.0, 1.0)]);

        let h = mat(&[&[2.0], &[-2.0]]);
        let set = maximal_admissible(&mat(&[&[-0.9]]), &h, &vector(&[1.0, 1.0])).unwrap();
        let rows = interval(&set);
        assert_eq!(rows.len(), 2);
        assert_eq!((rows[0].0, rows[1].0), (-1.0, 1.0));
        assert!((rows[0].1 - 0.5).abs() < 1e-15 && (rows[1].1 - 0.5).abs() < 1e-15);
    }

    /// A = diag(0.5, 0.8), |x₁ + x₂| ≤ 1. The rows are |n_k · x| ≤ 1 with
    /// n_k = (0.5ᵏ, 0.8ᵏ), so O∞ is the polar of conv{±n_k} and its facets
    /// are the hull's vertices. The n_k run from (1, 1) towards 0 above the
    /// diagonal; from -n₀ = (-1, -1) the upper hull goes to the n_k of
    /// largest slope (1 + 0.8ᵏ)/(1 + 0.5ᵏ) = 1, 1.2, 1.312, 1.344, 1.327,
    /// 1.287, … (decreasing after k = 3), i.e. n₃, and on through n₂, n₁
    /// (slopes from n₃: 1.024 to n₂, 0.768 to n₁, 0.558 to n₀; from n₂:
    /// 0.64 to n₁, 0.48 to n₀) to n₀. The n_k with k ≥ 4 lie below the edge
    /// (-n₀, n₃). So O∞ has the eight facets ±n_k · x ≤ 1, k = 0..3, and
    /// index 3 (n₃ is a vertex, so O₂ is larger).
    #[test]
    fn admissible_diagonal_loop_by_hand() {
        let a = mat(&[&[0.5, 0.0], &[0.0, 0.8]]);
        let h = mat(&[&[1.0, 1.0], &[-1.0, -1.0]]);
        let b = vector(&[1.0, 1.0]);
        let (set, index) = gilbert_tan(&a, &h, &b, MAX_STEPS, None).unwrap();
        assert_eq!(index, 3);
        assert_eq!(set.h.nrows(), 8);
        for k in 0..4 {
            let nk = [0.5f64.powi(k), 0.8f64.powi(k)];
            let norm = (nk[0] * nk[0] + nk[1] * nk[1]).sqrt();
            for sign in [1.0, -1.0] {
                let row = [sign * nk[0] / norm, sign * nk[1] / norm];
                assert!(
                    has_row(&set, &row, 1.0 / norm, 1e-9),
                    "facet {sign} n_{k} missing: {set:?}"
                );
            }
        }
        check_is_o_inf(&a, &h, &b, &set, &mut Rng(1));
    }

    /// The shift x⁺ = (x₂, 0) with |x₁| ≤ 1: H A = (0, 1), H A² = 0, so
    /// O∞ is the unit box, determined at index 1 (the zero rows of step 2
    /// hold everywhere).
    #[test]
    fn admissible_nilpotent_shift() {
        let a = mat(&[&[0.0, 1.0], &[0.0, 0.0]]);
        let h = mat(&[&[1.0, 0.0], &[-1.0, 0.0]]);
        let b = vector(&[1.0, 1.0]);
        let (set, index) = gilbert_tan(&a, &h, &b, MAX_STEPS, None).unwrap();
        assert_eq!(index, 1);
        assert_eq!(set.h.nrows(), 4);
        for row in [[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]] {
            assert!(has_row(&set, &row, 1.0, 1e-12), "{row:?} missing: {set:?}");
        }
    }

    /// Unobservable: A = 0.5 I with |x₁| ≤ 1 never constrains x₂, so O∞ is
    /// the slab |x₁| ≤ 1. The same in other coordinates: x = T z with
    /// z⁺ = diag(0.5, 0.9) z and |z₁| ≤ 1, i.e. A = T D T⁻¹ and the rows
    /// ±e₁ᵀ T⁻¹: O∞ is the slab |e₁ᵀ T⁻¹ x| ≤ 1 (z₂ is never seen). A zero
    /// H constrains nothing: O∞ = R², no rows.
    #[test]
    fn admissible_unobservable_and_unconstrained() {
        let slab = |a: &DMatrix<f64>, c: [f64; 2]| {
            let h = mat(&[&c, &[-c[0], -c[1]]]);
            let set = maximal_admissible(a, &h, &vector(&[1.0, 1.0])).unwrap();
            assert_eq!(set.h.nrows(), 2, "{set:?}");
            let norm = (c[0] * c[0] + c[1] * c[1]).sqrt();
            for sign in [1.0, -1.0] {
                let row = [sign * c[0] / norm, sign * c[1] / norm];
                assert!(has_row(&set, &row, 1.0 / norm, 1e-12), "{set:?}");
            }
        };
        slab(&mat(&[&[0.5, 0.0], &[0.0, 0.5]]), [1.0, 0.0]);
        let t = mat(&[&[2.0, 1.0], &[1.0, 1.0]]);
        let t_inv = mat(&[&[1.0, -1.0], &[-1.0, 2.0]]);
        let a = &t * mat(&[&[0.5, 0.0], &[0.0, 0.9]]) * &t_inv;
        slab(&a, [t_inv[(0, 0)], t_inv[(0, 1)]]);

        let a = mat(&[&[0.5, 0.0], &[0.0, 0.5]]);
        let set = maximal_admissible(&a, &DMatrix::zeros(2, 2), &vector(&[1.0, 1.0])).unwrap();
        assert_eq!((set.h.nrows(), set.h.ncols(), set.b.len()), (0, 2, 0));
    }

    /// The double integrator A = [[1, 1], [0, 1]], B = [0.5, 1]ᵀ under its
    /// LQR gain (Q = I, R = 0.1), with |u| = |K x| ≤ 1 and |x_i| ≤ 5.
    #[test]
    fn admissible_double_integrator_lqr() {
        let a = mat(&[&[1.0, 1.0], &[0.0, 1.0]]);
        let bu = mat(&[&[0.5], &[1.0]]);
        let lqr = dlqr(&a, &bu, &DMatrix::identity(2, 2), &mat(&[&[0.1]])).unwrap();
        let a_cl = &a - &bu * &lqr.k;
        let k = lqr.k.row(0);
        let h = mat(&[
            &[k[0], k[1]],
            &[-k[0], -k[1]],
            &[1.0, 0.0],
            &[-1.0, 0.0],
            &[0.0, 1.0],
            &[0.0, -1.0],
        ]);
        let b = vector(&[1.0, 1.0, 5.0, 5.0, 5.0, 5.0]);
        let (set, index) = gilbert_tan(&a_cl, &h, &b, MAX_STEPS, None).unwrap();
        eprintln!(
            "double integrator: K = {k}, {} facets, index {index}",
            set.h.nrows()
        );
        check_is_o_inf(&a_cl, &h, &b, &set, &mut Rng(2));
    }

    /// A uniform random n × n matrix scaled to spectral radius `rho`
    /// (drawn again while its own radius is below 0.1: a near-nilpotent
    /// matrix would need a huge, very non-normal scaling).
    fn random_stable(rng: &mut Rng, n: usize, rho: f64) -> DMatrix<f64> {
        loop {
            let m = DMatrix::from_fn(n, n, |_, _| rng.uniform(-1.0, 1.0));
            let own = eigenvalues(&m, "test matrix")
                .unwrap()
                .iter()
                .map(|l| l.norm())
                .fold(0.0, f64::max);
            if own > 0.1 {
                return m * (rho / own);
            }
        }
    }

    /// Twenty seeded closed loops, n = 1..4: A_cl a uniform random matrix
    /// scaled to a spectral radius drawn from [0.3, 0.95]; boxes
    /// lo_i ≤ x_i ≤ hi_i with lo in [-2, -0.5], hi in [0.5, 2], and a random
    /// output row c (entries in [-1, 1]) bounded in [-d₁, d₂], d in
    /// [0.2, 1]. Every output is bounded on both sides, so Gilbert & Tan's
    /// finite determination applies: every case must succeed.
    #[test]
    fn admissible_random_closed_loops() {
        let mut rng = Rng(0x5eed_0a15);
        let mut summary = Vec::new();
        for case in 0..20 {
            let n = 1 + case % 4;
            let target = rng.uniform(0.3, 0.95);
            let a_cl = random_stable(&mut rng, n, target);
            let mut h = DMatrix::zeros(2 * n + 2, n);
            let mut b = DVector::zeros(2 * n + 2);
            for i in 0..n {
                h[(2 * i, i)] = 1.0;
                b[2 * i] = rng.uniform(0.5, 2.0);
                h[(2 * i + 1, i)] = -1.0;
                b[2 * i + 1] = rng.uniform(0.5, 2.0);
            }
            for j in 0..n {
                let c = rng.uniform(-1.0, 1.0);
                h[(2 * n, j)] = c;
                h[(2 * n + 1, j)] = -c;
            }
            b[2 * n] = rng.uniform(0.2, 1.0);
            b[2 * n + 1] = rng.uniform(0.2, 1.0);
            let (set, index) = gilbert_tan(&a_cl, &h, &b, MAX_STEPS, None)
                .unwrap_or_else(|e| panic!("case {case} (n = {n}, ρ = {target:.3}): {e}"));
            check_is_o_inf(&a_cl, &h, &b, &set, &mut rng);
            summary.push(format!(
                "n={n} ρ={target:.2} facets={} t={index}",
                set.h.nrows()
            ));
        }
        eprintln!("{}", summary.join("\n"));
    }

    /// Ten seeded loops with one output and no state constraints, as with
    /// |u| ≤ 1 under u = -K x: n = 2..4, spectral radius in [0.8, 0.95],
    /// |c · x| ≤ d with c random (observable with probability one). Here
    /// `O₀` is a slab and only the later steps close the set, so the
    /// indices are longer.
    #[test]
    fn admissible_random_output_only_loops() {
        let mut rng = Rng(0x0b5e_7ab1e);
        let mut summary = Vec::new();
        for case in 0..10 {
            let n = 2 + case % 3;
            let target = rng.uniform(0.8, 0.95);
            let a_cl = random_stable(&mut rng, n, target);
            let c: Vec<f64> = (0..n).map(|_| rng.uniform(-1.0, 1.0)).collect();
            let d = rng.uniform(0.2, 1.0);
            let h = DMatrix::from_fn(2, n, |i, j| if i == 0 { c[j] } else { -c[j] });
            let b = vector(&[d, d]);
            let (set, index) = gilbert_tan(&a_cl, &h, &b, MAX_STEPS, None)
                .unwrap_or_else(|e| panic!("case {case} (n = {n}, ρ = {target:.3}): {e}"));
            check_is_o_inf(&a_cl, &h, &b, &set, &mut rng);
            summary.push(format!(
                "n={n} ρ={target:.2} facets={} t={index}",
                set.h.nrows()
            ));
        }
        eprintln!("{}", summary.join("\n"));
    }

    /// A = diag(0.5, 0.8) with x₁ + x₂ ≤ 1 alone is not finitely
    /// determined: for every K the point with 0.8ᴷ x₂ = 10, 0.5ᴷ x₁ = -9
    /// meets the rows of steps 0..K (0.5ᵏ x₁ + 0.8ᵏ x₂ = 10·1.25ʲ - 9·2ʲ ≤ 1
    /// for j = K - k ≥ 0) and violates step K + 1 (8 - 4.5 = 3.5 > 1). Its
    /// output is bounded from above only: refused before any step. The
    /// hand case above (index 3) with a cap of 2 steps stops at the cap.
    #[test]
    fn admissible_one_sided_and_capped() {
        let a = mat(&[&[0.5, 0.0], &[0.0, 0.8]]);
        assert_eq!(
            maximal_admissible(&a, &mat(&[&[1.0, 1.0]]), &vector(&[1.0])),
            Err(AdmissibleError::OutputUnbounded { row: 0 })
        );
        // |x₁| ≤ 1 and x₂ ≤ 1: x₂ has no lower bound (row 2).
        let h = mat(&[&[1.0, 0.0], &[-1.0, 0.0], &[0.0, 1.0]]);
        assert_eq!(
            maximal_admissible(&a, &h, &vector(&[1.0, 1.0, 1.0])),
            Err(AdmissibleError::OutputUnbounded { row: 2 })
        );
        let h = mat(&[&[1.0, 1.0], &[-1.0, -1.0]]);
        assert_eq!(
            gilbert_tan(&a, &h, &vector(&[1.0, 1.0]), 2, None),
            Err(AdmissibleError::NotFinitelyDetermined { steps: 2 })
        );
    }

    /// Inputs outside the preconditions give their typed error.
    #[test]
    fn admissible_errors() {
        let h = mat(&[&[1.0], &[-1.0]]);
        let b = vector(&[1.0, 1.0]);
        match maximal_admissible(&mat(&[&[1.1]]), &h, &b) {
            Err(AdmissibleError::NotStable { spectral_radius }) => {
                assert!((spectral_radius - 1.1).abs() < 1e-12)
            }
            other => panic!("{other:?}"),
        }
        // A rotation by 90°: eigenvalues ±i, on the unit circle.
        let rot = mat(&[&[0.0, -1.0], &[1.0, 0.0]]);
        let h2 = mat(&[&[1.0, 0.0], &[-1.0, 0.0], &[0.0, 1.0], &[0.0, -1.0]]);
        let b2 = vector(&[1.0; 4]);
        assert!(matches!(
            maximal_admissible(&rot, &h2, &b2),
            Err(AdmissibleError::NotStable { spectral_radius }) if (spectral_radius - 1.0).abs() < 1e-12
        ));
        let half = mat(&[&[0.5]]);
        assert_eq!(
            maximal_admissible(&half, &h, &vector(&[1.0, 0.0])),
            Err(AdmissibleError::OriginNotInterior { row: 1, value: 0.0 })
        );
        assert_eq!(
            maximal_admissible(&half, &h, &vector(&[-1.0, 1.0])),
            Err(AdmissibleError::OriginNotInterior {
                row: 0,
                value: -1.0
            })
        );
        assert_eq!(
            maximal_admissible(&mat(&[&[f64::NAN]]), &h, &b),
            Err(AdmissibleError::NonFinite { what: "A_cl" })
        );
        assert_eq!(
            maximal_admissible(&half, &mat(&[&[1.0], &[f64::INFINITY]]), &b),
            Err(AdmissibleError::NonFinite { what: "H" })
        );
        assert_eq!(
            maximal_admissible(&half, &h, &vector(&[f64::NAN, 1.0])),
            Err(AdmissibleError::NonFinite { what: "b" })
        );
        assert_eq!(
            maximal_admissible(
                &DMatrix::zeros(0, 0),
                &DMatrix::zeros(0, 0),
                &DVector::zeros(0)
            ),
            Err(AdmissibleError::NoState)
        );
        assert!(matches!(
            maximal_admissible(&DMatrix::zeros(1, 2), &h, &b),
            Err(AdmissibleError::Dimension {
                expected: 1,
                found: 2,
                ..
            })
        ));
        assert!(matches!(
            maximal_admissible(&half, &h2, &b2),
            Err(AdmissibleError::Dimension {
                expected: 1,
                found: 2,
                ..
            })
        ));
        assert!(matches!(
            maximal_admissible(&half, &h, &b2),
            Err(AdmissibleError::Dimension {
                expected: 2,
                found: 4,
                ..
            })
        ));
    }
}
