//! Criterion benchmark of one full controller step of the TRIDENT stack (config/trident.toml
//! on urdf/trident.urdf): forward kinematics, every task's update from the state, the solve.
//! The state is taken mid-approach from the kinematic mission (every level has work).

use std::hint::black_box;
use std::path::Path;

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::Vector6;
use tpik::core::controller::Input;
use tpik::kinematic::{Mission, controller, run};

fn step(c: &mut Criterion) {
    let (model, stack) = (
        Path::new("urdf/trident.urdf"),
        Path::new("config/trident.toml"),
    );
    let mission = Mission::default();
    let trace = run(model, stack, &mission).unwrap();
    let mut g = c.benchmark_group("controller_step_trident");
    for t in [3.0, 8.0] {
        let s = trace.samples.iter().find(|s| s.time >= t).unwrap();
        let (mut ctl, _) = controller(model, stack).unwrap();
        let input = Input {
            q: &s.q,
            vehicle: s.vehicle,
            object: mission.object,
            vehicle_velocity: None,
            time: s.time,
        };
        g.bench_function(format!("t={t}s"), |b| {
            b.iter(|| *black_box(ctl.step(black_box(&input)).unwrap()))
        });
        let coordinated = Input {
            vehicle_velocity: Some(Vector6::repeat(0.01)),
            ..input
        };
        g.bench_function(format!("t={t}s/coordinated"), |b| {
            b.iter(|| *black_box(ctl.step(black_box(&coordinated)).unwrap()))
        });
    }
    g.finish();
}

criterion_group!(benches, step);
criterion_main!(benches);
