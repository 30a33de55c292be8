//! No generated module returns an input outside `[U_MIN, U_MAX]`: at every
//! vertex and interior point of every critical region (the saturated
//! regions' vertices are where a law at a bound meets round-off), and at
//! [`RANDOM_STATES`] seeded random states of each module's box.
//!
//! The compiled modules are checked, and at the region points also the
//! host interpreter of the law files (`evaluate_emitted`, bit for bit the
//! same answer), whose unclamped variant shows that the clamp acts: the
//! law of `coupled_masses` passes its bound by a rounding step.

use mpcgen::geometry::vertices_of;
use mpcgen::ir::ExplicitLaw;

/// Seeded random states per module (issue 14: at least 10^6).
const RANDOM_STATES: usize = 1_000_000;

/// Where a region's vertices are pulled toward its interior point, as a
/// fraction of the distance: a point of the region's own closure that is
/// not on a neighbour's facet (the vertex itself belongs to several
/// regions and is tested too).
const PULL_IN: f64 = 1e-9;

/// The committed law file of module `name`.
fn law(name: &str) -> ExplicitLaw {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../generated/src")
        .join(format!("{name}.law.json"));
    mpcgen::inspect::read_law(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// The vertices of region `r` of `law` within its box, its interior point,
/// and each vertex pulled toward the interior by [`PULL_IN`].
fn region_points(law: &ExplicitLaw, r: usize) -> Vec<Vec<f64>> {
    let n = law.n_x;
    let region = &law.regions[r];
    let mut points = vec![region.interior.clone()];
    let halfspaces = region.a.chunks_exact(n).zip(region.b.iter().copied());
    let Ok(v) = vertices_of(&law.region(), halfspaces) else {
        return points;
    };
    for i in 0..v.len() {
        let p = v.vertex(i).to_vec();
        let pulled: Vec<f64> = p
            .iter()
            .zip(&region.interior)
            .map(|(p, c)| p + PULL_IN * (c - p))
            .collect();
        points.push(p);
        points.push(pulled);
    }
    points
}

/// SplitMix64: a seeded, portable stream for the random states.
struct SplitMix64(u64);

impl SplitMix64 {
    fn unit(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
}

/// What one module's check found.
#[derive(Debug, Default)]
struct Found {
    /// Points where the module answered.
    answered: usize,
    /// Answers with an input exactly at one of its finite bounds.
    at_bound: usize,
    /// Answers outside the bounds (must stay 0), with the first one.
    outside: usize,
    first_outside: Option<String>,
}

macro_rules! check_module {
    ($name:ident) => {{
        use generated::$name as m;
        let name = stringify!($name);
        let law = law(name);
        let mut found = Found::default();
        let record = |found: &mut Found, x: &[m::Real; m::N_X], u: Option<[m::Real; m::N_U]>| {
            let Some(u) = u else { return };
            found.answered += 1;
            for i in 0..m::N_U {
                let (lo, hi) = (m::U_MIN[i], m::U_MAX[i]);
                if (u[i] == lo && lo.is_finite()) || (u[i] == hi && hi.is_finite()) {
                    found.at_bound += 1;
                }
                if !(lo <= u[i] && u[i] <= hi) {
                    found.outside += 1;
                    found
                        .first_outside
                        .get_or_insert_with(|| format!("{name}: u = {u:?} at x = {x:?}"));
                }
            }
        };
        // Region vertices and interior points: the compiled module, and
        // the law file's interpreter agreeing with it bit for bit.
        for r in 0..law.regions.len() {
            for p in region_points(&law, r) {
                let mut x = [0.0 as m::Real; m::N_X];
                for (xi, v) in x.iter_mut().zip(&p) {
                    *xi = *v as m::Real;
                }
                let u = m::control(&x);
                let xf: Vec<f64> = x.iter().map(|v| f64::from(*v)).collect();
                let host = law.evaluate_emitted(&xf);
                let host_u = host
                    .u
                    .map(|u| u.iter().map(|v| *v as m::Real).collect::<Vec<_>>());
                assert_eq!(
                    u.map(|u| u.to_vec()),
                    host_u,
                    "{name}: control vs evaluate_emitted at {x:?}"
                );
                record(&mut found, &x, u);
            }
        }
        let vertex_answers = found.answered;
        // Seeded random states of the box.
        let mut rng = SplitMix64(0x5EED_0000 + m::N_X as u64);
        for _ in 0..RANDOM_STATES {
            let mut x = [0.0 as m::Real; m::N_X];
            for (j, xi) in x.iter_mut().enumerate() {
                let (lo, hi) = (f64::from(m::X_MIN[j]), f64::from(m::X_MAX[j]));
                *xi = (lo + rng.unit() * (hi - lo)) as m::Real;
            }
            record(&mut found, &x, m::control(&x));
        }
        assert_eq!(
            found.outside, 0,
            "{name}: {} inputs outside [U_MIN, U_MAX]; first: {:?}",
            found.outside, found.first_outside
        );
        assert!(vertex_answers > 0, "{name}: no region point was answered");
        let bounded = m::U_MIN
            .iter()
            .chain(m::U_MAX.iter())
            .any(|b| b.is_finite());
        // A bounded MPC law saturates somewhere in its box, so the check
        // has met answers at a bound (the cases the clamp is for).
        assert!(
            !bounded || found.at_bound > 0,
            "{name}: no answer at an input bound among {} answers",
            found.answered
        );
        eprintln!(
            "{name}: {} answers ({vertex_answers} at region points), {} at a bound, none outside",
            found.answered, found.at_bound
        );
    }};
}

#[test]
fn every_module_keeps_its_inputs_within_bounds() {
    generated::for_each_module!(check_module);
}

/// Without the clamp the `coupled_masses` law passes its bound -1 by a
/// rounding step in a saturated region (its offset is
/// -1.0000000000000002, issue 14); at every region point where the
/// unclamped law is outside the bounds the module returns the bound itself.
#[test]
fn coupled_masses_is_clamped_where_its_law_passes_the_bound() {
    use generated::coupled_masses as m;
    let clamped = law("coupled_masses");
    assert!(
        clamped.spec_facts.is_some(),
        "the law file records the bounds"
    );
    let mut unclamped = clamped.clone();
    unclamped.spec_facts = None;
    let mut passed = 0;
    for r in 0..clamped.regions.len() {
        for p in region_points(&clamped, r) {
            let x: [f64; m::N_X] = p.clone().try_into().expect("dimension");
            let Some(raw) = unclamped.evaluate_emitted(&p).u else {
                continue;
            };
            if raw[0] < m::U_MIN[0] || raw[0] > m::U_MAX[0] {
                passed += 1;
                let bound = if raw[0] < m::U_MIN[0] {
                    m::U_MIN[0]
                } else {
                    m::U_MAX[0]
                };
                assert_eq!(m::control(&x), Some([bound]), "at {x:?}");
                assert_eq!(clamped.evaluate_emitted(&p).u, Some(vec![bound]));
            }
        }
    }
    assert!(
        passed > 0,
        "no region point where the unclamped law passes a bound: the clamp is not exercised"
    );
    eprintln!("coupled_masses: the unclamped law passes a bound at {passed} region points");
}
