//! Small hand-made partitions for the emitter tests, with their laws written
//! out by hand (independent of the tree and the emitter).

#![allow(dead_code)]

use mpcgen::geometry::Bounds;
use mpcgen::ir::{ControllerKind, ExplicitLaw, FloatKind, Provenance};
use mpcgen::partition::{AffineLaw, CriticalRegion, Halfspace, Partition, SolveStats};

/// Unit-norm halfspace `a·x <= b` from an unnormalised `a`.
pub fn half(a: &[f64], b: f64) -> Halfspace {
    let norm = a.iter().map(|v| v * v).sum::<f64>().sqrt();
    Halfspace {
        a: a.iter().map(|v| v / norm).collect(),
        b: b / norm,
    }
}

fn region(halfspaces: Vec<Halfspace>, f: Vec<f64>, g: Vec<f64>) -> CriticalRegion {
    CriticalRegion {
        active_set: vec![],
        halfspaces,
        law: AffineLaw { f, g },
        interior_point: vec![],
        inscribed_radius: 0.1,
        bounds: None,
    }
}

fn provenance(name: &str) -> Provenance {
    Provenance {
        name: name.to_string(),
        spec_file: format!("specs/{name}.json"),
        spec_hash: "0".repeat(64),
        tool_version: "0.0.0-test".to_string(),
    }
}

/// One region covering the box `[-1, 2] × [-1, 1]`: `u = -0.5 x1 - x2 + 0.25`.
pub fn one_region() -> ExplicitLaw {
    let p = Partition {
        n_theta: 2,
        n_out: 1,
        region: Bounds {
            lo: vec![-1.0, -1.0],
            hi: vec![2.0, 1.0],
        },
        regions: vec![region(vec![], vec![-0.5, -1.0], vec![0.25])],
        boundary: vec![],
        stats: SolveStats::default(),
    };
    mpcgen::pipeline::law_from_partition(
        provenance("one_region"),
        ControllerKind::Dlqr,
        FloatKind::F64,
        &p,
    )
    .expect("law tables")
}

/// Box `[-1, 1]²`, feasible set `x1 <= 0.9`, `u = clamp(-(x1 + x2), -0.5, 0.5)`
/// in four regions (the upper saturated part split in two along `x2 = 0`,
/// so two regions share one law).
pub fn saturated(float: FloatKind, name: &str) -> ExplicitLaw {
    let k = half(&[1.0, 0.0], 0.9);
    let boundary = vec![k.clone()];
    let regions = vec![
        region(
            vec![half(&[1.0, 1.0], 0.5), half(&[-1.0, -1.0], 0.5), k.clone()],
            vec![-1.0, -1.0],
            vec![0.0],
        ),
        region(
            vec![
                half(&[-1.0, -1.0], -0.5),
                half(&[0.0, -1.0], 0.0),
                k.clone(),
            ],
            vec![0.0, 0.0],
            vec![-0.5],
        ),
        region(
            vec![half(&[-1.0, -1.0], -0.5), half(&[0.0, 1.0], 0.0), k.clone()],
            vec![0.0, 0.0],
            vec![-0.5],
        ),
        region(vec![half(&[1.0, 1.0], -0.5), k], vec![0.0, 0.0], vec![0.5]),
    ];
    let p = Partition {
        n_theta: 2,
        n_out: 1,
        region: Bounds {
            lo: vec![-1.0, -1.0],
            hi: vec![1.0, 1.0],
        },
        regions,
        boundary,
        stats: SolveStats::default(),
    };
    mpcgen::pipeline::law_from_partition(provenance(name), ControllerKind::Mpc, float, &p)
        .expect("law tables")
}

/// The saturated law by hand: `None` outside the box or `x1 > 0.9`.
pub fn saturated_by_hand(x: [f64; 2]) -> Option<(f64, usize)> {
    let inside = x.iter().all(|v| (-1.0..=1.0).contains(v)) && x[0] <= 0.9;
    if !inside {
        return None;
    }
    let s = x[0] + x[1];
    Some(if s > 0.5 {
        (-0.5, if x[1] >= 0.0 { 1 } else { 2 })
    } else if s < -0.5 {
        (0.5, 3)
    } else {
        (-s, 0)
    })
}

/// The nine pieces of [`lattice`]: `ℓ_i = x_i` for `i < 5`, and
/// `ℓ_{5+k} = -(x_k + x_{k+1}) / 2 - 1/4` for `k < 4`.
fn lattice_piece(i: usize) -> (Vec<f64>, f64) {
    let mut f = vec![0.0; 5];
    if i < 5 {
        f[i] = 1.0;
        (f, 0.0)
    } else {
        f[i - 5] = -0.5;
        f[i - 4] = -0.5;
        (f, -0.25)
    }
}

/// [`lattice`]'s cap on its first output.
const LATTICE_CAP: f64 = 0.6;

/// The law of [`lattice`] by hand: `u_0 = min(max_i ℓ_i(x), 0.6)` and
/// `u_1 = 2 u_0 - x_1 / 2`.
pub fn lattice_by_hand(x: &[f64]) -> [f64; 2] {
    let top = (0..9)
        .map(|i| {
            let (f, g) = lattice_piece(i);
            f.iter().zip(x).map(|(a, b)| a * b).sum::<f64>() + g
        })
        .fold(f64::NEG_INFINITY, f64::max);
    let u0 = top.min(LATTICE_CAP);
    [u0, 2.0 * u0 - 0.5 * x[1]]
}

/// Box `[-1, 1]^n`, `u_0 = min(max_i ℓ_i(x), cap)` for `pieces` `ℓ_i =
/// f_i·x + g_i` (and, with `two_outputs`, `u_1 = 2 u_0 - x_1 / 2`): a
/// continuous piecewise-affine law like a saturated MPC input (above four
/// dimensions the tree's nodes of at most eight laws are lattice leaves).
/// Its regions are where `ℓ_i` is the largest, below or above the cap (the
/// capped ones, of one law, are not connected); a region is kept when one
/// of `samples` lies in it with a margin of 1e-3.
pub fn capped_max(
    pieces: &[(Vec<f64>, f64)],
    cap: f64,
    samples: &[Vec<f64>],
    two_outputs: bool,
) -> Partition {
    let n = pieces[0].0.len();
    let value = |i: usize, x: &[f64]| {
        let (f, g) = &pieces[i];
        f.iter().zip(x).map(|(a, b)| a * b).sum::<f64>() + g
    };
    let mut regions = Vec::new();
    for (i, (fi, gi)) in pieces.iter().enumerate() {
        for capped in [false, true] {
            let inside = |x: &[f64]| {
                (0..pieces.len()).all(|j| j == i || value(j, x) <= value(i, x) - 1e-3)
                    && (value(i, x) - cap).abs() > 1e-3
                    && (value(i, x) > cap) == capped
            };
            if !samples.iter().any(|x| inside(x)) {
                continue;
            }
            // ℓ_j − ℓ_i ≤ 0 for every other piece.
            let mut halfspaces: Vec<Halfspace> = pieces
                .iter()
                .enumerate()
                .filter(|&(j, _)| j != i)
                .map(|(_, (fj, gj))| {
                    let a: Vec<f64> = fj.iter().zip(fi).map(|(a, b)| a - b).collect();
                    half(&a, gi - gj)
                })
                .collect();
            // ℓ_i ≤ cap, or ℓ_i ≥ cap.
            let sign = if capped { -1.0 } else { 1.0 };
            let a: Vec<f64> = fi.iter().map(|v| sign * v).collect();
            halfspaces.push(half(&a, sign * (cap - gi)));
            let (f0, g0) = if capped {
                (vec![0.0; n], cap)
            } else {
                (fi.clone(), *gi)
            };
            let (f, g) = if two_outputs {
                // u_1 = 2 u_0 − x_1 / 2.
                let mut f = f0.clone();
                f.extend(
                    f0.iter()
                        .enumerate()
                        .map(|(k, v)| 2.0 * v - if k == 1 { 0.5 } else { 0.0 }),
                );
                (f, vec![g0, 2.0 * g0])
            } else {
                (f0, vec![g0])
            };
            regions.push(region(halfspaces, f, g));
        }
    }
    Partition {
        n_theta: n,
        n_out: if two_outputs { 2 } else { 1 },
        region: Bounds {
            lo: vec![-1.0; n],
            hi: vec![1.0; n],
        },
        regions,
        boundary: vec![],
        stats: SolveStats::default(),
    }
}

/// [`capped_max`] of the nine [`lattice_piece`]s, cap 0.6, two outputs
/// (`u = lattice_by_hand(x)`), over 20,000 seeded points (every region
/// holds one, so the partition has no holes at that resolution).
pub fn lattice() -> Partition {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let samples: Vec<Vec<f64>> = (0..20_000)
        .map(|_| (0..5).map(|_| rng.random_range(-1.0..1.0)).collect())
        .collect();
    let pieces: Vec<(Vec<f64>, f64)> = (0..9).map(lattice_piece).collect();
    capped_max(&pieces, LATTICE_CAP, &samples, true)
}

/// The explicit law of [`lattice`] in `float`.
pub fn lattice_law(float: FloatKind, name: &str) -> ExplicitLaw {
    // Unrefined: the refinement of the worst path would split its few
    // lattice leaves (a test is cheaper than a law in five dimensions),
    // and this law is there to exercise the lattice leaves' code.
    let budget = mpcgen::tree::TreeBudget {
        refine: false,
        ..Default::default()
    };
    mpcgen::pipeline::law_from_partition_within(
        provenance(name),
        ControllerKind::Mpc,
        float,
        &lattice(),
        &budget,
    )
    .expect("law tables")
}

/// Whether x lies in some region of `p` (every halfspace within 1e-9).
pub fn in_some_region(p: &Partition, x: &[f64]) -> bool {
    p.regions.iter().any(|r| {
        r.halfspaces
            .iter()
            .all(|h| h.a.iter().zip(x).map(|(a, b)| a * b).sum::<f64>() <= h.b + 1e-9)
    })
}
