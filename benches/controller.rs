//! Criterion benchmark of one full controller step of the TRIDENT stack (config/trident.toml
//! on urdf/trident.urdf): forward kinematics, every task's update from the state, the solve.
//! The state is taken mid-approach from the kinematic mission (every level has work). Also
//! the dual-arm transport step and a cooperating agent's full cycle.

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

/// The dual-arm transport stack (config/trident_dual.toml on urdf/trident_dual.urdf, 20 DOF):
/// closure, joint limits of both arms, two-row manipulability, tilt, the object's pose. The
/// state: both hands on the object, mid-way to a goal 2 m away (its levels all at work).
fn dual(c: &mut Criterion) {
    use nalgebra::{Isometry3, Translation3, UnitQuaternion};
    let mut ctl = tpik::kinematic::dual_controller(
        std::path::Path::new("urdf/trident_dual.urdf"),
        std::path::Path::new("config/trident_dual.toml"),
    )
    .unwrap();
    let q = tpik::kinematic::DUAL_GRASP;
    let input = Input {
        q: &q,
        vehicle: Isometry3::translation(0.0, 0.0, 3.0),
        object: Isometry3::from_parts(
            Translation3::new(2.0, 0.5, 1.5),
            UnitQuaternion::from_euler_angles(0.0, 0.0, 0.3),
        ),
        vehicle_velocity: None,
        time: 1.0,
    };
    let mut g = c.benchmark_group("controller_step_dual");
    g.bench_function("transport", |b| {
        b.iter(|| *black_box(ctl.step(black_box(&input)).unwrap()))
    });
    let coordinated = Input {
        vehicle_velocity: Some(Vector6::repeat(0.01)),
        ..input
    };
    g.bench_function("transport/coordinated", |b| {
        b.iter(|| *black_box(ctl.step(black_box(&coordinated)).unwrap()))
    });
    g.finish();
}

/// One agent of two carrying a pipe (config/trident_coop.toml on urdf/trident.urdf): its full
/// cycle, the non-cooperative solve, the policy (the pair's blend and projection, the hold
/// and the filter) and the cooperative solve, against the same stack's single step; the state
/// is the `cooperative_transport` start with the goal 3 m away (every level at work).
fn cooperative(c: &mut Criterion) {
    use nalgebra::{Isometry3, Matrix6, Translation3, UnitQuaternion};
    use tpik::core::coop::{Cooperation, Message, Policy};
    use tpik::core::{Regularization, config, model::urdf};
    let (model, names) = urdf::load::<f64, 13, 32>("urdf/trident.urdf").unwrap();
    let stack = config::load("config/trident_coop.toml").unwrap();
    let object = stack
        .levels
        .iter()
        .position(|l| l.name.as_deref() == Some("object"))
        .unwrap();
    let mut ctl = stack
        .build::<f64, 13, 32, 12, 16>(model, &names, "trident_coop.toml")
        .unwrap();
    let q = [0.0, 0.5, 0.0, 1.2, 0.0, -0.6, 0.0];
    let input = Input {
        q: &q,
        vehicle: Isometry3::translation(-2.0866, 0.0, 3.0),
        object: Isometry3::from_parts(
            Translation3::new(0.0, 3.0, 2.0),
            UnitQuaternion::from_euler_angles(0.0, 0.0, 0.5),
        ),
        vehicle_velocity: None,
        time: 1.0,
    };
    let policy = Policy::new(
        0.01,
        Regularization::new(1e-4, 1e-2).unwrap(),
        2.0,
        2.0,
        0.3,
    )
    .unwrap();
    let mut coop = Cooperation::new(policy, 0).unwrap();
    let local = ctl.local(&input, object).unwrap();
    coop.message(&local, 1.0);
    let mut h = Matrix6::identity();
    h[(5, 5)] = 0.5;
    coop.receive(&Message {
        agent: 1,
        seq: 0,
        time: 1.0,
        velocity: local.velocity * 0.5,
        feasible: h,
        weight: 0.05,
        hold: 1.0,
        hearing: true,
    })
    .unwrap();
    let mut g = c.benchmark_group("cooperative_agent");
    g.bench_function("single_step", |b| {
        b.iter(|| *black_box(ctl.step(black_box(&input)).unwrap()))
    });
    let mut t = 1.0;
    g.bench_function("agent_cycle", |b| {
        b.iter(|| {
            t += 1e-9;
            let local = ctl.local(black_box(&input), object).unwrap();
            let d = coop.velocity(&local, t).unwrap();
            *black_box(ctl.constrained(&d.velocity, None).unwrap())
        })
    });
    g.finish();
}

criterion_group!(benches, step, dual, cooperative);
criterion_main!(benches);
