//! Criterion benchmark of the simulator: the closed-loop `trident` scenario (physics at the
//! scenario's rate, sensors, the DCL and the KCL at their rates, no log) over its first 10
//! simulated seconds, the approach with every level at work; its first simulated second; and
//! the plant's one physics step. The real-time factor is 10 s over the median of `trident_closed_loop_10s`
//! (`python3 benches/report.py` prints it).

use std::hint::black_box;

use criterion::{BatchSize, Criterion, criterion_group, criterion_main};
use tpik::sim::Simulation;
use tpik::sim::plant::Plant;
use tpik::sim::scenario::Scenario;
use tpik::sim::water::hydrodynamics::HydroFile;

fn trident() -> Simulation {
    Simulation::new(Scenario::load("trident", &[]).unwrap()).unwrap()
}

/// Physics steps in `seconds` of the trident scenario.
fn steps(seconds: f64) -> usize {
    (seconds * Scenario::load("trident", &[]).unwrap().rates.physics).round() as usize
}

fn closed_loop(c: &mut Criterion) {
    let mut g = c.benchmark_group("simulation");
    g.sample_size(10);
    let n = steps(10.0);
    g.bench_function("trident_closed_loop_10s", |b| {
        b.iter_batched(
            trident,
            |mut sim| {
                for _ in 0..n {
                    black_box(sim.step().unwrap());
                }
                sim
            },
            BatchSize::PerIteration,
        )
    });
    g.finish();
}

fn parts(c: &mut Criterion) {
    let mut g = c.benchmark_group("simulation_step");
    // the whole loop over its first simulated second
    let n = steps(1.0);
    g.bench_function("closed_loop_1s", |b| {
        b.iter_batched(
            trident,
            |mut sim| {
                for _ in 0..n {
                    black_box(sim.step().unwrap());
                }
                sim
            },
            BatchSize::PerIteration,
        )
    });
    // the plant alone: hydrodynamics on every body, thrusters, rapier's multibody step
    let hydro = HydroFile::parse(
        include_str!("../urdf/trident.hydro.toml"),
        "trident.hydro.toml",
    )
    .unwrap();
    let mut plant: Plant = Plant::builder(include_str!("../urdf/trident.urdf"), "trident.urdf")
        .hydrodynamics(hydro)
        .build()
        .unwrap();
    g.bench_function("plant_step", |b| b.iter(|| plant.step().unwrap()));
    g.finish();
}

criterion_group!(benches, closed_loop, parts);
criterion_main!(benches);
