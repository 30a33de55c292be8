//! Convex polygons in the plane: clipping by halfplanes (one Sutherland–Hodgman
//! stage per halfplane) and area (shoelace formula).
//!
//! A polygon is its vertex list in order (either orientation); the closing
//! edge from the last vertex back to the first is implicit.

/// A point of the plane, `(x, y)`.
pub type Point = (f64, f64);

/// The axis-aligned rectangle `[x.0, x.1] × [y.0, y.1]`, counter-clockwise.
pub fn rectangle(x: (f64, f64), y: (f64, f64)) -> Vec<Point> {
    vec![(x.0, y.0), (x.1, y.0), (x.1, y.1), (x.0, y.1)]
}

/// The part of convex `polygon` where `a.0 x + a.1 y <= b`.
///
/// One Sutherland–Hodgman stage: walk the edges, keep inside vertices, and
/// add the crossing point `p + t (q − p)`, `t = s_p / (s_p − s_q)` with slack
/// `s = b − a·p`, wherever an edge changes side. A zero normal keeps the
/// whole polygon when `0 <= b` and nothing otherwise. The result may have
/// fewer than three vertices (the halfplane only touches the polygon).
pub fn clip_halfplane(polygon: &[Point], a: (f64, f64), b: f64) -> Vec<Point> {
    let slack = |p: &Point| b - (a.0 * p.0 + a.1 * p.1);
    let mut out = Vec::with_capacity(polygon.len() + 1);
    for (k, p) in polygon.iter().enumerate() {
        let q = &polygon[(k + 1) % polygon.len()];
        let (sp, sq) = (slack(p), slack(q));
        if sp >= 0.0 {
            out.push(*p);
        }
        // Strictly opposite signs: the edge crosses the line between p and q.
        if (sp > 0.0 && sq < 0.0) || (sp < 0.0 && sq > 0.0) {
            let t = sp / (sp - sq);
            out.push((p.0 + t * (q.0 - p.0), p.1 + t * (q.1 - p.1)));
        }
    }
    out
}

/// Area of a simple polygon (shoelace formula, absolute value).
pub fn area(polygon: &[Point]) -> f64 {
    let n = polygon.len();
    if n < 3 {
        return 0.0;
    }
    let twice: f64 = (0..n)
        .map(|k| {
            let (p, q) = (polygon[k], polygon[(k + 1) % n]);
            p.0 * q.1 - q.0 * p.1
        })
        .sum();
    0.5 * twice.abs()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Round-off of a few flops on O(1) coordinates.
    const EXACT: f64 = 1e-12;

    #[test]
    fn unit_square_cut_by_diagonal_is_a_triangle() {
        let sq = rectangle((0.0, 1.0), (0.0, 1.0));
        assert!((area(&sq) - 1.0).abs() < EXACT);
        // x + y <= 1 (any positive scaling of the normal gives the same set).
        let tri = clip_halfplane(&sq, (1.0, 1.0), 1.0);
        assert_eq!(tri.len(), 3);
        assert!((area(&tri) - 0.5).abs() < EXACT);
    }

    #[test]
    fn clipping_keeps_everything_or_nothing() {
        let sq = rectangle((-1.0, 1.0), (-2.0, 2.0));
        assert_eq!(clip_halfplane(&sq, (1.0, 0.0), 5.0), sq);
        assert!(clip_halfplane(&sq, (1.0, 0.0), -5.0).is_empty());
        assert_eq!(clip_halfplane(&sq, (0.0, 0.0), 0.0), sq);
        assert!(clip_halfplane(&sq, (0.0, 0.0), -1.0).is_empty());
    }

    #[test]
    fn strip_area_matches_hand_computation() {
        // [-1,1]^2 ∩ {y - x <= 0.5} ∩ {x - y <= 0.5}: the square minus two
        // corner triangles with legs 1.5, i.e. 4 - 2 · 1.5²/2 = 1.75.
        let sq = rectangle((-1.0, 1.0), (-1.0, 1.0));
        let s = 0.5f64.sqrt();
        let p = clip_halfplane(&sq, (-s, s), 0.5 * s);
        let p = clip_halfplane(&p, (s, -s), 0.5 * s);
        assert!((area(&p) - 1.75).abs() < EXACT, "{}", area(&p));
    }

    #[test]
    fn touching_halfplane_leaves_a_degenerate_polygon() {
        let sq = rectangle((0.0, 1.0), (0.0, 1.0));
        let edge = clip_halfplane(&sq, (1.0, 0.0), 0.0);
        assert_eq!(area(&edge), 0.0);
    }
}
