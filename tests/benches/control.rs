//! Emitted controller speed (issue 3): for every generated module,
//! nanoseconds per `control()` call (criterion, cycling over a seeded sample
//! of states; plus the median and worst state of a per-state timing), against
//! an online Clarabel solve of the same QP and against a linear scan of the
//! region table in the same float type; and the table bytes.
//!
//! `cargo bench -p conformance --features bench --bench control`; the per-state summary is
//! printed as `summary NAME ...` lines.

// `criterion_group!` emits an undocumented public function.
#![allow(missing_docs)]

use std::hint::black_box;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use criterion::{criterion_group, criterion_main, Criterion};
use mpcgen::ir::ExplicitLaw;
use mpcgen::verify::OnlineSolver;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// States per module (feasible states only).
const STATES: usize = 1000;
/// States solved online (each solve is ~0.1 ms).
const ONLINE_STATES: usize = 100;
/// Repetitions per state in the per-state timing: long enough (~10 µs at
/// tens of ns per call) to average out the clock's resolution.
const REPEAT: u32 = 400;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn load_law(name: &str) -> ExplicitLaw {
    let text = std::fs::read_to_string(root().join(format!("generated/src/{name}.law.json")))
        .expect("law JSON");
    serde_json::from_str(&text).expect("law JSON parses")
}

/// Seeded feasible states of the law's box.
fn states(law: &ExplicitLaw, count: usize) -> Vec<Vec<f64>> {
    let mut rng = ChaCha8Rng::seed_from_u64(0xbe4c);
    let mut out = Vec::with_capacity(count);
    while out.len() < count {
        let x: Vec<f64> = law
            .x_min
            .iter()
            .zip(&law.x_max)
            .map(|(lo, hi)| rng.random_range(*lo..=*hi))
            .collect();
        if law.evaluate(&x).feasible {
            out.push(x);
        }
    }
    out
}

/// A linear scan of the region table in the emitted float type: every
/// region's rows `[a, b]` flat, first region whose rows all hold wins.
struct RegionScan<R> {
    n: usize,
    rows: Vec<R>,
    /// Per region: end of its rows in `rows` (in units of n + 1), law.
    regions: Vec<(usize, usize)>,
    /// Per law: n_u rows `[g, f]`.
    laws: Vec<R>,
    n_u: usize,
}

impl<R> RegionScan<R>
where
    R: Copy + PartialOrd + std::ops::Add<Output = R> + std::ops::Mul<Output = R> + Default,
{
    fn new(law: &ExplicitLaw, cast: impl Fn(f64) -> R) -> Self {
        let n = law.n_x;
        let mut rows = Vec::new();
        let mut regions = Vec::new();
        for r in &law.regions {
            for (i, b) in r.b.iter().enumerate() {
                rows.extend(r.a[i * n..(i + 1) * n].iter().map(|v| cast(*v)));
                rows.push(cast(*b));
            }
            regions.push((rows.len() / (n + 1), r.law));
        }
        let mut laws = Vec::new();
        for l in &law.laws {
            for i in 0..law.n_u {
                laws.push(cast(l.g[i]));
                laws.extend(l.f[i * n..(i + 1) * n].iter().map(|v| cast(*v)));
            }
        }
        RegionScan {
            n,
            rows,
            regions,
            laws,
            n_u: law.n_u,
        }
    }

    fn control(&self, x: &[R], u: &mut [R]) -> bool {
        let w = self.n + 1;
        let mut start = 0;
        for &(end, law) in &self.regions {
            let inside = self.rows[start * w..end * w].chunks_exact(w).all(|row| {
                let mut acc = R::default();
                for (a, xi) in row[..self.n].iter().zip(x) {
                    acc = acc + *a * *xi;
                }
                acc <= row[self.n]
            });
            if inside {
                let l = &self.laws[law * self.n_u * w..(law + 1) * self.n_u * w];
                for (ui, row) in u.iter_mut().zip(l.chunks_exact(w)) {
                    let mut acc = row[0];
                    for (f, xi) in row[1..].iter().zip(x) {
                        acc = acc + *f * *xi;
                    }
                    *ui = acc;
                }
                return true;
            }
            start = end;
        }
        false
    }
}

/// The state after `i` when cycling through `len` states. A compare, not
/// `(i + 1) % len`: an integer division (~25-40 cycles on this machine) on
/// the loop-carried index would put a floor of ~8 ns under every timed
/// call, more than the cheapest `control()` itself.
#[inline(always)]
fn next(i: usize, len: usize) -> usize {
    if i + 1 < len {
        i + 1
    } else {
        0
    }
}

/// Timings per state; the fastest is kept, so that an interrupt or another
/// process on the (shared, 2-core) machine does not count as the state's cost.
const TRIALS: usize = 5;

/// Per-call nanoseconds of `f` at each state: (median, worst) over states.
/// Repeating one state trains the branch predictor on its path, so these are
/// the costs of a state's own path; the criterion numbers, which cycle over
/// all states, include mispredictions.
fn per_state<T>(xs: &[T], mut f: impl FnMut(&T)) -> (f64, f64) {
    let mut ns: Vec<f64> = xs
        .iter()
        .map(|x| {
            (0..TRIALS)
                .map(|_| {
                    let t = Instant::now();
                    for _ in 0..REPEAT {
                        f(black_box(x));
                    }
                    t.elapsed().as_nanos() as f64 / f64::from(REPEAT)
                })
                .fold(f64::INFINITY, f64::min)
        })
        .collect();
    ns.sort_by(f64::total_cmp);
    (ns[ns.len() / 2], ns[ns.len() - 1])
}

/// Per-call nanoseconds of `f` cycling through all states (as the criterion
/// bench does, mispredictions included), the fastest of [`TRIALS`] passes of
/// [`CYCLES`] rounds: robust to other processes on the shared machine.
fn cycling<T>(xs: &[T], mut f: impl FnMut(&T)) -> f64 {
    (0..TRIALS)
        .map(|_| {
            let t = Instant::now();
            for _ in 0..CYCLES {
                for x in xs {
                    f(black_box(x));
                }
            }
            t.elapsed().as_nanos() as f64 / (CYCLES * xs.len()) as f64
        })
        .fold(f64::INFINITY, f64::min)
}

/// Rounds over all states per pass of [`cycling`] (~0.1-1 ms per pass).
const CYCLES: usize = 20;

macro_rules! bench_module {
    ($name:ident) => {
        fn $name(c: &mut Criterion) {
            use generated::$name as m;
            let name = stringify!($name);
            let law = load_law(name);
            let cast = |v: f64| v as m::Real;
            let xs: Vec<[m::Real; m::N_X]> = states(&law, STATES)
                .iter()
                .map(|x| core::array::from_fn(|j| cast(x[j])))
                .collect();
            let scan = RegionScan::new(&law, cast);
            let mut group = c.benchmark_group(name);
            group.bench_function("control", |b| {
                let mut i = 0;
                b.iter(|| {
                    i = next(i, xs.len());
                    m::control(black_box(&xs[i]))
                })
            });
            group.bench_function("harness", |b| {
                let mut i = 0;
                b.iter(|| {
                    i = next(i, xs.len());
                    black_box(&xs[i]);
                })
            });
            group.bench_function("region_scan", |b| {
                let mut i = 0;
                let mut u = [0.0 as m::Real; m::N_U];
                b.iter(|| {
                    i = next(i, xs.len());
                    scan.control(black_box(&xs[i]), &mut u)
                })
            });
            let problem =
                mpcgen::pipeline::load_problem(&root().join(format!("specs/{name}.json")))
                    .expect("spec");
            let online_xs: Vec<Vec<f64>> = xs[..ONLINE_STATES]
                .iter()
                .map(|x| x.iter().map(|v| f64::from(*v)).collect())
                .collect();
            // A DLQR module has no QP to solve online.
            let mut online = problem.mpqp().map(OnlineSolver::new);
            if let Some(online) = online.as_mut() {
                group.sample_size(20);
                group.bench_function("online_clarabel", |b| {
                    let mut i = 0;
                    b.iter(|| {
                        i = next(i, online_xs.len());
                        online
                            .solve(black_box(&online_xs[i]))
                            .expect("online solve")
                    })
                });
            }
            group.finish();

            let (c_med, c_max) = per_state(&xs, |x| {
                black_box(m::control(x));
            });
            let c_cycle = cycling(&xs, |x| {
                black_box(m::control(x));
            });
            let mut u = [0.0 as m::Real; m::N_U];
            let (s_med, s_max) = per_state(&xs, |x| {
                black_box(scan.control(x, &mut u));
            });
            let online_summary = match online.as_mut() {
                Some(online) => {
                    let t = Instant::now();
                    let mut solved = 0u32;
                    while t.elapsed() < Duration::from_millis(500) {
                        for x in &online_xs {
                            black_box(online.solve(x).expect("online solve"));
                            solved += 1;
                        }
                    }
                    let online_ns = t.elapsed().as_nanos() as f64 / f64::from(solved);
                    format!(
                        "online Clarabel mean {:.1} us ({:.0}x control median)",
                        online_ns / 1000.0,
                        online_ns / c_med
                    )
                }
                None => "no online QP (DLQR)".to_string(),
            };
            let stats = law.table_stats();
            println!(
                "summary {name}: control cycling {c_cycle:.1} ns (fastest pass), \
                 per state median {c_med:.1} ns, worst {c_max:.1} ns; \
                 region scan median {s_med:.1} ns, worst {s_max:.1} ns; \
                 {online_summary}; \
                 regions {}, laws {}, depth {}, table bytes {} (region table {})",
                stats.regions, stats.laws, stats.depth, stats.table_bytes, stats.region_table_bytes
            );
        }
    };
}

generated::for_each_module!(bench_module);

/// Runs the bench of every generated module.
fn all_modules(c: &mut Criterion) {
    macro_rules! run {
        ($name:ident) => {
            $name(c);
        };
    }
    generated::for_each_module!(run);
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2));
    targets = all_modules
}
criterion_main!(benches);
