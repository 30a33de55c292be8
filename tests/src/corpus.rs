//! A seeded corpus of random multiparametric QPs of the kind published mpQP
//! benchmark sets hold, written as raw-mpQP specs (`SPEC-FORMAT.md`, "Raw
//! mpQP form"), unstable MPC plants with large condensed entries, and
//! random MPC problems (random plants, weights and bounds: [`random_mpc`]).
//!
//! Each random problem is
//!
//! ```text
//! minimise ½ zᵀHz + (Fθ + c)ᵀz   subject to   Gz ≤ w + Sθ,   θ in a box,
//! ```
//!
//! with H = QQᵀ + δI random positive definite (condition numbers up to
//! ~1e4), G, S, F random normal, and w chosen so that a random centre
//! (z₀, θ₀) is feasible with a random positive slack. On top of that, drawn
//! per problem:
//!
//! * every z bounded by ±1e7 (rows appended, as such sets do);
//! * degeneracy: rows duplicated exactly, duplicated with a positive scale,
//!   or made tight at the centre (z* on a constraint at θ₀: weakly active);
//! * bad scaling: F or S multiplied by up to ~5e6, the box scaled by up to
//!   1e2 either way;
//! * some problems infeasible for every θ (a pair of contradicting rows);
//! * some problems independent of θ (F = 0, S = 0).
//!
//! The generator is a pure function of the seed, so the corpus is the same
//! on every machine and nobody tunes the solver to it by hand.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::{json, Value};

/// The bound appended on every decision variable, |z_i| ≤ this.
pub const Z_BOUND: f64 = 1e7;

/// What a corpus problem is built to be (the tests check the tool agrees).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// Feasible at the centre θ₀ of the box, so feasible somewhere.
    Feasible,
    /// Two rows contradict for every θ: infeasible everywhere.
    Infeasible,
    /// F = 0 and S = 0: one law (a constant) over the whole box.
    Constant,
}

/// One generated problem: its spec (a JSON value) and what it was built to be.
#[derive(Debug, Clone)]
pub struct CorpusProblem {
    /// Spec name (`rand_mpqp_SEED`).
    pub name: String,
    /// The raw-mpQP spec.
    pub spec: Value,
    /// What the generator made it.
    pub kind: Kind,
    /// Parameters, decision variables and constraint rows.
    pub dims: (usize, usize, usize),
}

fn normal(rng: &mut ChaCha8Rng) -> f64 {
    // Box-Muller: two uniforms on (0, 1].
    let u1: f64 = 1.0 - rng.random::<f64>();
    let u2: f64 = rng.random::<f64>();
    (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
}

/// Rounds to 12 significant digits, so the JSON text is short and exact.
fn round(v: f64) -> f64 {
    if v == 0.0 || !v.is_finite() {
        return v;
    }
    let digits = 11 - v.abs().log10().floor() as i32;
    let p = 10f64.powi(digits.clamp(-300, 300));
    (v * p).round() / p
}

fn matrix(rows: &[Vec<f64>]) -> Value {
    Value::Array(
        rows.iter()
            .map(|r| Value::Array(r.iter().map(|v| json!(round(*v))).collect()))
            .collect(),
    )
}

/// The random problem of one seed.
pub fn random_mpqp(seed: u64) -> CorpusProblem {
    let mut rng = ChaCha8Rng::seed_from_u64(0xc0_72_05 ^ seed.wrapping_mul(0x9e37_79b9_7f4a_7c15));
    let nt = rng.random_range(1..=8usize);
    let nz = rng.random_range(1..=8usize);
    // Core rows beyond the ±1e7 bounds (8-70 rows in all): fewer when
    // there are many parameters and variables, whose combinations of
    // active rows grow fastest, so that the partitions stay of the size
    // explicit MPC is used for (hundreds to a few thousand regions).
    let most = (6 + 120 / (nt + nz)).min(54 - 2 * nz).max(7);
    let core = rng.random_range(6..=most);
    let kind = match seed % 17 {
        5 => Kind::Infeasible,
        11 if seed % 34 == 11 => Kind::Constant,
        _ => Kind::Feasible,
    };

    // H = Q Qᵀ + δ I, δ from 1e-3 to 1 relative to |Q|².
    let q: Vec<Vec<f64>> = (0..nz)
        .map(|_| (0..nz).map(|_| normal(&mut rng)).collect())
        .collect();
    let delta = 10f64.powf(rng.random_range(-3.0..0.0)) * nz as f64;
    let h_scale = 10f64.powf(rng.random_range(-1.0..2.0));
    let h: Vec<Vec<f64>> = (0..nz)
        .map(|i| {
            (0..nz)
                .map(|j| {
                    let s: f64 = (0..nz).map(|k| q[i][k] * q[j][k]).sum();
                    h_scale * (s + if i == j { delta } else { 0.0 })
                })
                .collect()
        })
        .collect();

    // Bad scaling of F and S (up to ~5e6) on a third of the problems each.
    let big = |rng: &mut ChaCha8Rng| {
        if rng.random_range(0..3) == 0 {
            10f64.powf(rng.random_range(0.0..6.7))
        } else {
            1.0
        }
    };
    let (f_scale, s_scale) = (big(&mut rng), big(&mut rng));
    let box_half = 10f64.powf(rng.random_range(-2.0..2.0));
    let constant = kind == Kind::Constant;
    let f: Vec<Vec<f64>> = (0..nz)
        .map(|_| {
            (0..nt)
                .map(|_| {
                    if constant {
                        0.0
                    } else {
                        f_scale * normal(&mut rng) / box_half
                    }
                })
                .collect()
        })
        .collect();
    let c: Vec<f64> = (0..nz).map(|_| normal(&mut rng)).collect();

    // The centre: θ₀ inside the box (not always its middle), z₀ random.
    let theta0: Vec<f64> = (0..nt)
        .map(|_| box_half * rng.random_range(-0.5..0.5))
        .collect();
    let z0: Vec<f64> = (0..nz).map(|_| normal(&mut rng)).collect();
    let mut g: Vec<Vec<f64>> = Vec::new();
    let mut w: Vec<f64> = Vec::new();
    let mut s: Vec<Vec<f64>> = Vec::new();
    for _ in 0..core {
        let gi: Vec<f64> = (0..nz).map(|_| normal(&mut rng)).collect();
        let si: Vec<f64> = (0..nt)
            .map(|_| {
                if constant {
                    0.0
                } else {
                    s_scale * normal(&mut rng) / box_half
                }
            })
            .collect();
        let gz: f64 = gi.iter().zip(&z0).map(|(a, b)| a * b).sum();
        let st: f64 = si.iter().zip(&theta0).map(|(a, b)| a * b).sum();
        // A tenth of the rows tight at the centre (weakly active there);
        // the others with room in proportion to how far their right-hand
        // side moves over the box, so that a fair part of it is feasible.
        let reach: f64 = si.iter().map(|v| v.abs()).sum::<f64>() * box_half;
        let slack = if rng.random_range(0..10) == 0 {
            0.0
        } else {
            rng.random_range(0.1..1.0) * (1.0 + 0.5 * reach)
        };
        g.push(gi);
        w.push(gz - st + slack);
        s.push(si);
    }
    // Degeneracy: exact and scaled duplicates of some rows.
    let dups = rng.random_range(0..=3usize);
    for _ in 0..dups {
        let k = rng.random_range(0..g.len());
        let scale = if rng.random::<bool>() {
            1.0
        } else {
            rng.random_range(0.1..10.0)
        };
        g.push(g[k].iter().map(|v| v * scale).collect());
        w.push(w[k] * scale);
        s.push(s[k].iter().map(|v| v * scale).collect());
    }
    if kind == Kind::Infeasible {
        // g·z ≤ w and −g·z ≤ −w − 1 (S = 0 on both): no z for any θ.
        let gi: Vec<f64> = (0..nz).map(|_| normal(&mut rng)).collect();
        let wi = rng.random_range(-1.0..1.0);
        g.push(gi.clone());
        w.push(wi);
        s.push(vec![0.0; nt]);
        g.push(gi.iter().map(|v| -v).collect());
        w.push(-wi - 1.0);
        s.push(vec![0.0; nt]);
    }
    for i in 0..nz {
        for sign in [1.0, -1.0] {
            let mut gi = vec![0.0; nz];
            gi[i] = sign;
            g.push(gi);
            w.push(Z_BOUND);
            s.push(vec![0.0; nt]);
        }
    }
    let m = g.len();
    let outputs = rng.random_range(1..=nz);
    let name = format!("rand_mpqp_{seed}");
    let spec = json!({
        "format": 1,
        "name": name,
        "mpqp": {
            "h": matrix(&h),
            "f": matrix(&f),
            "c": c.iter().map(|v| round(*v)).collect::<Vec<_>>(),
            "g": matrix(&g),
            "w": w.iter().map(|v| round(*v)).collect::<Vec<_>>(),
            "s": matrix(&s),
            "outputs": outputs,
        },
        "region": {
            "x_min": vec![-box_half; nt],
            "x_max": vec![box_half; nt],
        },
        "codegen": { "float": "f64" },
    });
    CorpusProblem {
        name,
        spec,
        kind,
        dims: (nt, nz, m),
    }
}

/// The corpus: problems of seeds `0..count`.
pub fn random_corpus(count: u64) -> Vec<CorpusProblem> {
    (0..count).map(random_mpqp).collect()
}

/// State dimensions of the random MPC problems, by `seed % 6`: two to six
/// states, four twice (the size that issue 14's example names).
pub const MPC_STATES: [usize; 6] = [2, 3, 4, 4, 5, 6];

/// A seeded random MPC problem (`rand_mpc_SEED`), of the kind a control
/// engineer brings rather than one tuned here: a continuous-time plant
/// ẋ = A x + B u with A and B standard normal (so most are unstable, with
/// poles up to ~√n rad/s), sampled at 0.05-0.3 s; n from [`MPC_STATES`],
/// one input (two in about three problems of ten), horizon 3-5; diagonal
/// weights spread over two decades (Q from 0.1 to 10, R from 0.01 to 1)
/// and the LQR terminal weight; symmetric input bounds of 0.5-2; a state
/// bound on each state with probability 0.4; the region box ±1 to ±5 per
/// state. x = 0, u = 0 is feasible, so every problem is feasible.
/// `dims` is (states, decision variables m·N, 0).
pub fn random_mpc(seed: u64) -> CorpusProblem {
    let mut rng = ChaCha8Rng::seed_from_u64(0x3b_9c ^ seed.wrapping_mul(0x9e37_79b9_7f4a_7c15));
    let n = MPC_STATES[(seed % 6) as usize];
    let m = if rng.random_range(0..10) < 7 { 1 } else { 2 };
    let horizon = rng.random_range(3..=5usize);
    let normal_matrix = |rng: &mut ChaCha8Rng, rows: usize, cols: usize| -> Vec<Vec<f64>> {
        (0..rows)
            .map(|_| (0..cols).map(|_| normal(rng)).collect())
            .collect()
    };
    let a = normal_matrix(&mut rng, n, n);
    let b = normal_matrix(&mut rng, n, m);
    let ts = round(rng.random_range(0.05..0.3));
    let q: Vec<f64> = (0..n)
        .map(|_| round(10f64.powf(rng.random_range(-1.0..1.0))))
        .collect();
    let r: Vec<f64> = (0..m)
        .map(|_| round(10f64.powf(rng.random_range(-2.0..0.0))))
        .collect();
    let u_max: Vec<f64> = (0..m).map(|_| round(rng.random_range(0.5..2.0))).collect();
    let x_half: Vec<f64> = (0..n).map(|_| round(rng.random_range(1.0..5.0))).collect();
    let x_bound: Vec<Option<f64>> = x_half
        .iter()
        .map(|h| rng.random_bool(0.4).then_some(*h))
        .collect();
    let name = format!("rand_mpc_{seed}");
    let spec = json!({
        "format": 1,
        "name": name,
        "model": {
            "continuous": { "a": matrix(&a), "b": matrix(&b) },
            "ts": ts
        },
        "horizon": horizon,
        "weights": { "q": q, "r": r, "terminal": "lqr" },
        "constraints": {
            "u_min": u_max.iter().map(|v| -v).collect::<Vec<_>>(),
            "u_max": u_max,
            "x_min": x_bound.iter().map(|v| v.map(|h| -h)).collect::<Vec<_>>(),
            "x_max": x_bound,
        },
        "region": {
            "x_min": x_half.iter().map(|v| -v).collect::<Vec<_>>(),
            "x_max": x_half,
        },
        "codegen": { "float": "f64" },
    });
    CorpusProblem {
        name,
        spec,
        kind: Kind::Feasible,
        dims: (n, m * horizon, 0),
    }
}

/// The random MPC problems of seeds `0..count`.
pub fn random_mpc_corpus(count: u64) -> Vec<CorpusProblem> {
    (0..count).map(random_mpc).collect()
}

/// Decades of the state units' spread in [`badly_scaled_mpc`]: each state
/// is rescaled by 10^k, k uniform in ±this (a state in micrometres beside
/// one in kilometres is ±4.5).
pub const SCALE_DECADES: f64 = 4.0;

/// [`random_mpc`] of `seed` in badly chosen units (`scaled_mpc_SEED`): the
/// state x' = T x with T = diag(10^k_i), k_i uniform in ±[`SCALE_DECADES`]
/// (its own seeded stream), so A' = T A T⁻¹, B' = T B, Q' = T⁻¹ Q T⁻¹ and
/// the bounds and the box scaled alike. The same control problem, so the
/// same law up to the change of units: what changes is only what the tool's
/// tolerances see (the region box's sides differ by up to 10^8).
pub fn badly_scaled_mpc(seed: u64) -> CorpusProblem {
    let mut p = random_mpc(seed);
    let mut rng = ChaCha8Rng::seed_from_u64(0x5ca1e ^ seed.wrapping_mul(0x9e37_79b9_7f4a_7c15));
    let n = p.dims.0;
    let t: Vec<f64> = (0..n)
        .map(|_| 10f64.powf(rng.random_range(-SCALE_DECADES..SCALE_DECADES)))
        .collect();
    let get = |v: &Value| v.as_f64().expect("number");
    for i in 0..n {
        let cont = &mut p.spec["model"]["continuous"];
        for j in 0..n {
            let v = get(&cont["a"][i][j]);
            cont["a"][i][j] = json!(v * t[i] / t[j]);
        }
        let m = cont["b"][i].as_array().expect("row").len();
        for j in 0..m {
            let v = get(&cont["b"][i][j]);
            cont["b"][i][j] = json!(v * t[i]);
        }
        let q = get(&p.spec["weights"]["q"][i]);
        p.spec["weights"]["q"][i] = json!(q / (t[i] * t[i]));
        for side in ["x_min", "x_max"] {
            let v = get(&p.spec["region"][side][i]);
            p.spec["region"][side][i] = json!(v * t[i]);
            if let Some(v) = p.spec["constraints"][side][i].as_f64() {
                p.spec["constraints"][side][i] = json!(v * t[i]);
            }
        }
    }
    p.name = format!("scaled_mpc_{seed}");
    p.spec["name"] = json!(p.name);
    p
}

/// Unstable plants whose condensed F and H have large entries: a linearised
/// cart-pendulum (open-loop pole at +4.6 rad/s, |F| to ~2e3) and an unstable
/// two-mass system (a negative spring), as MPC specs.
pub fn unstable_plants() -> Vec<CorpusProblem> {
    // Cart 1 kg, pole 0.1 kg with its mass 0.5 m up: ẍ = u − 0.981 φ,
    // φ̈ = 21.58 φ − 2 u.
    let cart = json!({
        "format": 1,
        "name": "cart_pendulum",
        "model": {
            "continuous": {
                "a": [[0.0, 1.0, 0.0, 0.0], [0.0, 0.0, -0.981, 0.0],
                      [0.0, 0.0, 0.0, 1.0], [0.0, 0.0, 21.582, 0.0]],
                "b": [[0.0], [1.0], [0.0], [-2.0]]
            },
            "ts": 0.05
        },
        "horizon": 10,
        "weights": { "q": [10.0, 1.0, 100.0, 1.0], "r": [0.01], "terminal": "lqr" },
        "constraints": {
            "u_min": [-1.0], "u_max": [1.0],
            "x_min": [-0.7, null, -0.3, null], "x_max": [0.7, null, 0.3, null]
        },
        "region": { "x_min": [-0.7, -0.7, -0.3, -0.3], "x_max": [0.7, 0.7, 0.3, 0.3] },
        "codegen": { "float": "f64" }
    });
    // Two unit masses, the first tied to the wall by a negative spring
    // (−2: unstable), coupled to the second by a spring of 1.
    let masses = json!({
        "format": 1,
        "name": "unstable_masses",
        "model": {
            "continuous": {
                "a": [[0.0, 1.0, 0.0, 0.0], [3.0, 0.0, -1.0, 0.0],
                      [0.0, 0.0, 0.0, 1.0], [1.0, 0.0, -1.0, 0.0]],
                "b": [[0.0, 0.0], [1.0, 0.0], [0.0, 0.0], [0.0, 1.0]]
            },
            "ts": 0.1
        },
        "horizon": 6,
        "weights": { "q": [10.0, 1.0, 10.0, 1.0], "r": [0.1, 0.1], "terminal": "lqr" },
        "constraints": {
            "u_min": [-1.0, -1.0], "u_max": [1.0, 1.0],
            "x_min": [-1.0, null, -1.0, null], "x_max": [1.0, null, 1.0, null]
        },
        "region": { "x_min": [-0.5, -0.5, -0.5, -0.5], "x_max": [0.5, 0.5, 0.5, 0.5] },
        "codegen": { "float": "f64" }
    });
    [cart, masses]
        .into_iter()
        .map(|spec| CorpusProblem {
            name: spec["name"].as_str().unwrap_or_default().to_string(),
            spec,
            kind: Kind::Feasible,
            dims: (4, 0, 0),
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The same seed gives the same spec; the kinds all occur in 100.
    #[test]
    fn corpus_is_deterministic_and_varied() {
        assert_eq!(random_mpqp(7).spec, random_mpqp(7).spec);
        let c = random_corpus(100);
        for kind in [Kind::Feasible, Kind::Infeasible, Kind::Constant] {
            assert!(c.iter().any(|p| p.kind == kind), "{kind:?} missing");
        }
        assert!(c.iter().all(|p| (8..=70).contains(&p.dims.2)), "row counts");
    }

    /// The random MPC problems are seeded too, and span their sizes.
    #[test]
    fn mpc_corpus_is_deterministic_and_varied() {
        assert_eq!(random_mpc(3).spec, random_mpc(3).spec);
        let c = random_mpc_corpus(12);
        for n in 2..=6 {
            assert!(c.iter().any(|p| p.dims.0 == n), "no {n}-state problem");
        }
        assert!(c
            .iter()
            .any(|p| p.spec["constraints"]["u_max"].as_array().map(Vec::len) == Some(2)));
    }
}
