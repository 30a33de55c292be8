//! `mpcgen plot`: slices of hand-made partitions whose polygons and areas are
//! known by hand, and of the double integrator's law, checked against
//! sampling the law with `ExplicitLaw::evaluate`.

use std::collections::BTreeSet;

use mpcgen::geometry::Bounds;
use mpcgen::ir::{ControllerKind, ExplicitLaw, FloatKind, Provenance};
use mpcgen::partition::{AffineLaw, CriticalRegion, Halfspace, Partition, SolveStats};
use mpcgen::plot::{
    default_names, parse_labels, parse_slice, parse_window, partition_slice_svg, slice_polygons,
    value_grid, value_slice_svg, Slice,
};
use plotting::polygon::area;

/// Areas from clipping are exact up to a few roundings of O(1) numbers.
const EXACT_AREA: f64 = 1e-12;
/// The bound: polygon areas and the sampled feasible area agree
/// within 1 % of the latter.
const SAMPLED_AREA_REL: f64 = 0.01;
/// Sampling grid per axis for the area estimate: the estimate's error is at
/// most (boundary length × cell size), about 0.3 % of the feasible area of
/// the double integrator's slice at this resolution.
const SAMPLES: usize = 600;
/// A sample point lies strictly inside a region when every slack exceeds
/// this: far above round-off, far below any region the solver keeps.
const STRICTLY_INSIDE: f64 = 1e-9;

fn halfspace(a: &[f64], b: f64) -> Halfspace {
    let norm = a.iter().map(|v| v * v).sum::<f64>().sqrt();
    Halfspace {
        a: a.iter().map(|v| v / norm).collect(),
        b: b / norm,
    }
}

fn region(halfspaces: Vec<Halfspace>, f: &[f64], g: &[f64], n: usize) -> CriticalRegion {
    CriticalRegion {
        active_set: vec![],
        halfspaces,
        law: AffineLaw {
            f: f.to_vec(),
            g: g.to_vec(),
        },
        interior_point: vec![0.0; n],
        inscribed_radius: 0.1,
        bounds: None,
    }
}

fn law_of(partition: &Partition, name: &str) -> ExplicitLaw {
    mpcgen::pipeline::law_from_partition(
        Provenance {
            name: name.into(),
            spec_file: format!("specs/{name}.json"),
            spec_hash: "0".repeat(64),
            tool_version: "test".into(),
        },
        ControllerKind::Mpc,
        FloatKind::F64,
        partition,
    )
    .expect("law tables")
}

/// Box [-2,2]×[-1,1] (area 8), feasible where x0 + x1 <= 1.5:
/// R0 = {x0 <= 0} (area 4), R1 = {x0 >= 0, x1 <= 0, x0 + x1 <= 1.5}
/// (area 2 − 0.5²/2 = 1.875), R2 = {x0 >= 0, x1 >= 0, x0 + x1 <= 1.5}
/// (area ∫₀¹ (1.5 − x1) dx1 = 1). R1 and R2 share one law.
fn planar() -> ExplicitLaw {
    let p = Partition {
        n_theta: 2,
        n_out: 1,
        region: Bounds {
            lo: vec![-2.0, -1.0],
            hi: vec![2.0, 1.0],
        },
        regions: vec![
            region(vec![halfspace(&[1.0, 0.0], 0.0)], &[0.5, 0.0], &[0.1], 2),
            region(
                vec![
                    halfspace(&[-1.0, 0.0], 0.0),
                    halfspace(&[0.0, 1.0], 0.0),
                    halfspace(&[1.0, 1.0], 1.5),
                ],
                &[0.0, 0.0],
                &[-1.0],
                2,
            ),
            region(
                vec![
                    halfspace(&[-1.0, 0.0], 0.0),
                    halfspace(&[0.0, -1.0], 0.0),
                    halfspace(&[1.0, 1.0], 1.5),
                ],
                &[0.0, 0.0],
                &[-1.0],
                2,
            ),
        ],
        boundary: vec![halfspace(&[1.0, 1.0], 1.5)],
        stats: SolveStats::default(),
    };
    law_of(&p, "planar")
}

/// Box [-1,1]³, feasible set K = {x0 + x2 <= 1.4} (convex, as an mpQP's
/// is): R0 = K ∩ {x0 + x1 + x2 <= 0.5} with u = (x2, x0 − x1 + 0.25),
/// R1 = K ∩ {x0 + x1 + x2 >= 0.5} with u = (0, 0).
fn spatial() -> ExplicitLaw {
    let p = Partition {
        n_theta: 3,
        n_out: 2,
        region: Bounds {
            lo: vec![-1.0; 3],
            hi: vec![1.0; 3],
        },
        regions: vec![
            region(
                vec![
                    halfspace(&[1.0, 1.0, 1.0], 0.5),
                    halfspace(&[1.0, 0.0, 1.0], 1.4),
                ],
                &[0.0, 0.0, 1.0, 1.0, -1.0, 0.0],
                &[0.0, 0.25],
                3,
            ),
            region(
                vec![
                    halfspace(&[-1.0, -1.0, -1.0], -0.5),
                    halfspace(&[1.0, 0.0, 1.0], 1.4),
                ],
                &[0.0; 6],
                &[0.0, 0.0],
                3,
            ),
        ],
        boundary: vec![halfspace(&[1.0, 0.0, 1.0], 1.4)],
        stats: SolveStats::default(),
    };
    law_of(&p, "spatial")
}

fn areas(law: &ExplicitLaw, slice: &Slice) -> Vec<(usize, f64)> {
    slice_polygons(law, slice)
        .iter()
        .map(|p| (p.region, area(&p.vertices)))
        .collect()
}

#[test]
fn planar_polygons_have_the_hand_computed_areas() {
    let law = planar();
    assert_eq!(law.laws.len(), 2, "R1 and R2 share a law");
    let slice = parse_slice(&law, "0,1", &[]).unwrap();
    let got = areas(&law, &slice);
    let want = [(0, 4.0), (1, 1.875), (2, 1.0)];
    assert_eq!(got.len(), want.len());
    for ((r, a), (wr, wa)) in got.iter().zip(want) {
        assert_eq!(*r, wr);
        assert!((a - wa).abs() < EXACT_AREA, "region {r}: {a} vs {wa}");
    }
}

#[test]
fn a_window_keeps_the_regions_inside_it() {
    let law = planar();
    let mut slice = parse_slice(&law, "0,1", &[]).unwrap();
    // Right half: R0 = {x0 <= 0} only touches its edge and is dropped.
    parse_window(&law, &mut slice, "0,2,-1,1").unwrap();
    let got = areas(&law, &slice);
    assert_eq!(got.iter().map(|p| p.0).collect::<Vec<_>>(), [1, 2]);
    assert!((got[0].1 - 1.875).abs() < EXACT_AREA && (got[1].1 - 1.0).abs() < EXACT_AREA);
    check_against_sampling(&law, &slice);
    // A window across the cut: [-1,1]×[0,1] holds R0's 1 and R2's
    // ∫₀¹ min(1, 1.5 − x1) dx1 = 1 − 0.5²/2 = 0.875.
    parse_window(&law, &mut slice, "-1,1,0,1").unwrap();
    let got = areas(&law, &slice);
    assert_eq!(got.iter().map(|p| p.0).collect::<Vec<_>>(), [0, 2]);
    assert!(
        (got[0].1 - 1.0).abs() < EXACT_AREA && (got[1].1 - 0.875).abs() < EXACT_AREA,
        "{got:?}"
    );
    for bad in ["0,3,-1,1", "1,0,-1,1", "0,1,-1", "0,1,a,1"] {
        let e = parse_window(&law, &mut slice, bad).unwrap_err().to_string();
        assert!(e.starts_with(&format!("--window: '{bad}'")), "{e}");
    }
}

#[test]
fn swapped_dims_mirror_the_slice() {
    let law = planar();
    let slice = parse_slice(&law, "1,0", &[]).unwrap();
    let polys = slice_polygons(&law, &slice);
    // R0 = {x0 <= 0}: with x0 on the vertical axis every vertex has y <= 0.
    assert!(polys[0].vertices.iter().all(|v| v.1 <= 0.0));
    assert!((area(&polys[0].vertices) - 4.0).abs() < EXACT_AREA);
}

#[test]
fn fixed_coordinates_move_the_slice() {
    let law = spatial();
    let close = |got: &[(usize, f64)], want: &[(usize, f64)]| {
        got.len() == want.len()
            && got
                .iter()
                .zip(want)
                .all(|(g, w)| g.0 == w.0 && (g.1 - w.1).abs() < EXACT_AREA)
    };
    // x2 = 0.5: K = {x0 <= 0.9}; R0 = {x0 + x1 <= 0} loses the corner
    // x0 > 0.9, x1 <= −x0 (∫_{0.9}^{1} (1 − x0) dx0 = 0.005), R1 the strip
    // x0 > 0.9, x1 >= −x0 (∫_{0.9}^{1} (1 + x0) dx0 = 0.195).
    let s = parse_slice(&law, "0,1", &["2=0.5".into()]).unwrap();
    let got = areas(&law, &s);
    assert!(close(&got, &[(0, 1.995), (1, 1.805)]), "{got:?}");
    // x2 = 0.95: K = {x0 <= 0.45}; R0 = {x0 + x1 <= −0.45} has area
    // 1.55²/2 less the corner x0 > 0.45 (0.1²/2); R1 the rest of
    // {x0 <= 0.45}, 1.45 · 2 − R0.
    let s = parse_slice(&law, "0,1", &["2=0.95".into()]).unwrap();
    let r0 = 1.55f64.powi(2) / 2.0 - 0.005;
    let got = areas(&law, &s);
    assert!(close(&got, &[(0, r0), (1, 2.9 - r0)]), "{got:?}");
    // x2 = −1: K is the whole square; R1 is the corner x0 + x1 >= 1.5.
    let s = parse_slice(&law, "0,1", &["2=-1".into()]).unwrap();
    let got = areas(&law, &s);
    assert!(close(&got, &[(0, 4.0 - 0.125), (1, 0.125)]), "{got:?}");
}

#[test]
fn heat_map_values_follow_the_law_on_swapped_axes() {
    let law = spatial();
    // Horizontal axis x2, vertical axis x0, x1 fixed at 0: u1 = x0 + 0.25 in
    // R0 = {x0 + x2 <= 0.5}; 0 in R1 up to x0 + x2 <= 1.4; infeasible beyond.
    // 37 cells per axis put no cell centre on either line.
    let s = parse_slice(&law, "2,0", &["1=0".into()]).unwrap();
    let names = parse_labels("a, b ,c", 3).unwrap();
    assert_eq!(names, ["a", "b", "c"]);
    let n = 37;
    let grid = value_grid(&law, &s, 1, n);
    assert_eq!((grid.nx, grid.ny), (n, n));
    let h = 2.0 / n as f64;
    for r in 0..n {
        for c in 0..n {
            let (x2, x0) = (-1.0 + (c as f64 + 0.5) * h, -1.0 + (r as f64 + 0.5) * h);
            let want = if x0 + x2 <= 0.5 {
                Some(x0 + 0.25)
            } else if x0 + x2 <= 1.4 {
                Some(0.0)
            } else {
                None
            };
            let got = grid.values[r * n + c];
            match (got, want) {
                (Some(g), Some(w)) => assert!((g - w).abs() < 1e-12, "({c},{r}): {g} vs {w}"),
                _ => assert_eq!(got, want, "({c},{r})"),
            }
        }
    }
    let svg = value_slice_svg(&law, &s, &names, 1, n).unwrap();
    assert!(svg.starts_with("<svg") && svg.contains("u1"));
    // Axis descriptions and the fixed coordinate in the title use the names.
    assert!(svg.contains("\nc\n</text>") && svg.contains("\na\n</text>"));
    assert!(svg.contains("b = 0"));
}

#[test]
fn bad_slice_arguments_are_named() {
    let law = spatial();
    let msg = |dims: &str, at: &[&str]| {
        let at: Vec<String> = at.iter().map(|s| s.to_string()).collect();
        parse_slice(&law, dims, &at).unwrap_err().to_string()
    };
    assert!(msg("0", &[]).starts_with("--dims: '0'"));
    assert!(msg("0,3", &[]).contains("3 coordinates"));
    assert!(msg("1,1", &[]).contains("must differ"));
    assert!(msg("0,1", &["2"]).contains("expected K=V"));
    assert!(msg("0,1", &["0=1"]).contains("plotted coordinate"));
    assert!(msg("0,1", &["2=0.1", "2=0.2"]).contains("given twice"));
    assert!(msg("0,1", &["2=5"]).contains("outside the region box"));
    assert!(msg("0,1", &["2=nan"]).contains("finite"));
    assert!(parse_labels("a,b", 3)
        .unwrap_err()
        .to_string()
        .starts_with("--labels"));
    assert!(parse_labels("a,,c", 3).is_err());
    assert!(mpcgen::plot::parse_output("u2", 2).is_err());
    assert!(mpcgen::plot::parse_output("x0", 2).is_err());
    assert_eq!(mpcgen::plot::parse_output("u1", 2).unwrap(), 1);
}

/// Checks the two properties on one slice: the SVG has one filled
/// polygon per region that meets the slice (the set of regions that
/// `evaluate` reports on a sampling grid), and the polygon areas add up to
/// the sampled feasible area within [`SAMPLED_AREA_REL`].
fn check_against_sampling(law: &ExplicitLaw, slice: &Slice) {
    let polys = slice_polygons(law, slice);
    let svg = partition_slice_svg(law, slice, &default_names(law.n_x)).unwrap();
    assert_eq!(svg.matches("<polygon").count(), polys.len());

    let (i, j) = slice.dims;
    let (wx, wy) = slice.window;
    let (dx, dy) = (
        (wx.1 - wx.0) / SAMPLES as f64,
        (wy.1 - wy.0) / SAMPLES as f64,
    );
    let mut x = slice.point.clone();
    let mut hits = 0usize;
    let mut seen = BTreeSet::new();
    for r in 0..SAMPLES {
        x[j] = wy.0 + (r as f64 + 0.5) * dy;
        for c in 0..SAMPLES {
            x[i] = wx.0 + (c as f64 + 0.5) * dx;
            let e = law.evaluate(&x);
            if e.feasible {
                hits += 1;
                seen.insert(e.region.unwrap());
            }
        }
    }
    let sampled = hits as f64 * dx * dy;
    let total: f64 = polys.iter().map(|p| area(&p.vertices)).sum();
    eprintln!(
        "{}: {} polygons, area {total:.6}, sampled {sampled:.6} ({:+.3} %)",
        law.provenance.name,
        polys.len(),
        100.0 * (total - sampled) / sampled
    );
    assert!(
        (total - sampled).abs() <= SAMPLED_AREA_REL * sampled,
        "polygon area {total} vs sampled {sampled}"
    );
    // Every region seen by sampling has a polygon; a polygon the grid
    // missed (a sliver between sample rows) holds no sample point strictly
    // inside its region, by the region's own rows.
    let drawn: BTreeSet<usize> = polys.iter().map(|p| p.region).collect();
    assert!(seen.is_subset(&drawn), "sampled {seen:?}, drawn {drawn:?}");
    let n = law.n_x;
    for p in polys.iter().filter(|p| !seen.contains(&p.region)) {
        let entry = &law.regions[p.region];
        let (lo, hi) = p.vertices.iter().fold(
            (
                (f64::INFINITY, f64::INFINITY),
                (f64::NEG_INFINITY, f64::NEG_INFINITY),
            ),
            |(lo, hi), v| {
                (
                    (lo.0.min(v.0), lo.1.min(v.1)),
                    (hi.0.max(v.0), hi.1.max(v.1)),
                )
            },
        );
        let cells = |a: f64, b: f64, w0: f64, d: f64| {
            let first = ((a - w0) / d - 0.5).floor().max(0.0) as usize;
            let last = (((b - w0) / d - 0.5).ceil().max(0.0) as usize).min(SAMPLES - 1);
            first..=last
        };
        for r in cells(lo.1, hi.1, wy.0, dy) {
            x[j] = wy.0 + (r as f64 + 0.5) * dy;
            for c in cells(lo.0, hi.0, wx.0, dx) {
                x[i] = wx.0 + (c as f64 + 0.5) * dx;
                let inside = entry.a.chunks_exact(n).zip(&entry.b).all(|(a, b)| {
                    b - a.iter().zip(&x).map(|(a, x)| a * x).sum::<f64>() > STRICTLY_INSIDE
                });
                assert!(
                    !inside || !law.in_box(&x),
                    "region {} missed at {x:?}",
                    p.region
                );
            }
        }
    }
}

#[test]
fn synthetic_slices_match_sampling() {
    let planar = planar();
    check_against_sampling(&planar, &parse_slice(&planar, "0,1", &[]).unwrap());
    let spatial = spatial();
    for at in ["2=0.5", "2=0.95", "2=-1"] {
        check_against_sampling(
            &spatial,
            &parse_slice(&spatial, "0,1", &[at.into()]).unwrap(),
        );
    }
    check_against_sampling(
        &spatial,
        &parse_slice(&spatial, "2,0", &["1=0.3".into()]).unwrap(),
    );
}

/// The double integrator's law, solved from its spec.
fn double_integrator() -> ExplicitLaw {
    let spec =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../specs/double_integrator.json");
    mpcgen::pipeline::build_law(&spec, &mpcgen::pipeline::SolveOptions::default())
        .expect("the double integrator spec solves")
}

#[test]
fn double_integrator_slice_matches_sampling() {
    let law = double_integrator();
    assert!(law.regions.len() > 1, "a partition with several regions");
    let slice = parse_slice(&law, "0,1", &[]).unwrap();
    // The 2-state law's slice is the whole state space: every region meets it.
    assert_eq!(slice_polygons(&law, &slice).len(), law.regions.len());
    check_against_sampling(&law, &slice);
    // Swapped axes draw the same regions with the same areas.
    let swapped = parse_slice(&law, "1,0", &[]).unwrap();
    let a: Vec<f64> = areas(&law, &slice).iter().map(|p| p.1).collect();
    let b: Vec<f64> = areas(&law, &swapped).iter().map(|p| p.1).collect();
    assert_eq!(a.len(), b.len());
    for (p, q) in a.iter().zip(&b) {
        assert!((p - q).abs() < 1e-9 * p.max(1.0), "{p} vs {q}");
    }
}

#[test]
fn unicycle_paper_slices_match_sampling() {
    // The committed 3-state law (mpcgen regen), on slices θ_e = const
    // through the band around the origin where its regions are.
    let file = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../generated/src/unicycle_paper.law.json");
    let law = mpcgen::inspect::read_law(&file).unwrap();
    for theta in ["2=0", "2=0.3", "2=-1.2"] {
        let mut slice = parse_slice(&law, "0,1", &[theta.into()]).unwrap();
        parse_window(&law, &mut slice, "-0.3,0.3,-0.1,0.1").unwrap();
        check_against_sampling(&law, &slice);
    }
}
