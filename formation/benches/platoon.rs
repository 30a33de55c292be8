#![allow(missing_docs)] // criterion_group!/criterion_main! generate undocumented items
//! Simulated robot-steps per second of a 50-robot platoon with the explicit
//! MPC (`generated::unicycle_paper` through the runtime): the whole closed
//! loop of `formation::simulate` (pose measurement, path records,
//! neighbour-referenced errors, the explicit law, wheel limits, exact
//! integration, logging).

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use formation::{simulate_with, LocalControllerKind, Scenario, SimConfig};

/// Robots in the benchmarked platoon (the figure).
const ROBOTS: usize = 50;
/// Steps per simulated run (20 s at 0.1 s).
const STEPS: usize = 200;

fn bench_platoon(c: &mut Criterion) {
    let mut group = c.benchmark_group("formation_simulation");
    group.throughput(Throughput::Elements((ROBOTS * STEPS) as u64));
    for kind in [LocalControllerKind::Mpc, LocalControllerKind::Dlqr] {
        for scenario in [Scenario::Sinusoid, Scenario::StopAndGo] {
            let config = SimConfig {
                steps: Some(STEPS),
                ..SimConfig::tuned(kind, ROBOTS, scenario)
            };
            group.bench_with_input(
                BenchmarkId::new(kind.name(), scenario.name()),
                &config,
                |b, config| b.iter(|| simulate_with(config, kind).expect("valid config")),
            );
        }
    }
    group.finish();
}

criterion_group!(benches, bench_platoon);
criterion_main!(benches);
