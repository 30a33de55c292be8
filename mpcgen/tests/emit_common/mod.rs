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
