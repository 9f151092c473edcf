//! No heap: a counting global allocator proves that solving allocates nothing.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use nalgebra::SVector;
use tpik::core::{Params, Solver};
use tpik::demo::{DOF, Demo};

struct Counting;

thread_local! {
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.with(|c| c.set(c.get() + 1));
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.with(|c| c.set(c.get() + 1));
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations() -> usize {
    ALLOCATIONS.with(|c| c.get())
}

#[test]
fn ten_thousand_solves_allocate_nothing() {
    let before = allocations();
    let probe = vec![1u8; 16];
    assert!(allocations() > before, "the counter counts");
    drop(probe);

    let demos = [Demo::<f64>::new(), Demo::<f64>::transitional()];
    let mut icat = Solver::<f64, DOF>::new(Params::icat(1e-3, 1e-4, 1.0).unwrap());
    let mut paper = Solver::<f64, DOF>::new(Params::paper(1e-3, 1e-4).unwrap());
    let bound = SVector::<f64, DOF>::repeat(0.3);
    icat.set_bounds(&-bound, &bound, 0.1).unwrap();
    let mut sum = 0.0;
    let start = allocations();
    for k in 0..10_000 {
        let d = &demos[k % 2];
        let s = if k % 4 < 2 { &mut icat } else { &mut paper };
        let y = d.solve(s).unwrap();
        sum += y[0] + s.reports().len() as f64;
    }
    assert_eq!(allocations() - start, 0, "solves allocated");
    assert!(sum.is_finite());
}

#[test]
fn a_long_controller_run_allocates_nothing() {
    use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector6};
    use std::path::Path;
    use tpik::core::controller::Input;
    // loading a model and a stack allocates; stepping must not
    let (mut c, _) = tpik::kinematic::controller(
        Path::new("urdf/trident.urdf"),
        Path::new("config/trident.toml"),
    )
    .unwrap();
    let object = Isometry3::from_parts(
        Translation3::new(0.0, 0.0, 0.15),
        UnitQuaternion::from_euler_angles(0.0, 0.0, 0.5),
    );
    let mut vehicle = Isometry3::translation(-2.6, 1.5, 3.0);
    let mut q = [0.0, 0.5, 0.0, 1.2, 0.0, -0.6, 0.0];
    let start = allocations();
    for k in 0..20_000 {
        let coordinated = k % 2 == 0;
        let out = *c
            .step(&Input {
                q: &q,
                vehicle,
                object,
                vehicle_velocity: coordinated.then(|| Vector6::repeat(0.01)),
                time: k as f64 * 0.01,
            })
            .unwrap();
        for j in 0..7 {
            q[j] += out.y[j] * 0.01;
        }
        vehicle.translation.vector +=
            vehicle.rotation * nalgebra::Vector3::new(out.y[7], out.y[8], out.y[9]) * 0.01;
        vehicle.rotation *= UnitQuaternion::from_scaled_axis(
            nalgebra::Vector3::new(out.y[10], out.y[11], out.y[12]) * 0.01,
        );
    }
    assert_eq!(allocations() - start, 0, "controller steps allocated");
}

#[test]
fn a_dual_arm_transport_allocates_nothing() {
    use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3, Vector6};
    use tpik::core::controller::Input;
    // the 20-DOF dual-arm stack, the hands on the object, carrying it to a goal 2 m away
    let mut c = tpik::kinematic::dual_controller(
        std::path::Path::new("urdf/trident_dual.urdf"),
        std::path::Path::new("config/trident_dual.toml"),
    )
    .unwrap();
    let goal = Isometry3::from_parts(
        Translation3::new(2.0, 0.5, 1.5),
        UnitQuaternion::from_euler_angles(0.0, 0.0, 0.3),
    );
    let mut vehicle = Isometry3::translation(0.0, 0.0, 3.0);
    let mut q = tpik::kinematic::DUAL_GRASP;
    let start = allocations();
    for k in 0..10_000 {
        let out = *c
            .step(&Input {
                q: &q,
                vehicle,
                object: goal,
                vehicle_velocity: (k % 2 == 0).then(|| Vector6::repeat(0.01)),
                time: k as f64 * 0.01,
            })
            .unwrap();
        for j in 0..14 {
            q[j] += out.y[j] * 0.01;
        }
        vehicle.translation.vector +=
            vehicle.rotation * Vector3::new(out.y[14], out.y[15], out.y[16]) * 0.01;
        vehicle.rotation *=
            UnitQuaternion::from_scaled_axis(Vector3::new(out.y[17], out.y[18], out.y[19]) * 0.01);
    }
    assert_eq!(
        allocations() - start,
        0,
        "dual-arm controller steps allocated"
    );
}

#[test]
fn two_cooperating_agents_allocate_nothing() {
    use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
    use tpik::core::controller::{Controller, Input};
    use tpik::core::coop::{Cooperation, Policy};
    use tpik::core::{Regularization, config, model::urdf};
    // two agents of config/trident_coop.toml, each integrating its own cooperative y, the
    // messages exchanged every tenth step: the whole cycle of both, 5 000 times
    let (model, names) = urdf::load::<f64, 13, 32>("urdf/trident.urdf").unwrap();
    let stack = config::load("config/trident_coop.toml").unwrap();
    let level = stack
        .levels
        .iter()
        .position(|l| l.name.as_deref() == Some("object"))
        .unwrap();
    let build = || -> Controller<f64, 13, 32, 12, 16> {
        stack
            .build(model.clone(), &names, "trident_coop.toml")
            .unwrap()
    };
    let policy = Policy::new(
        0.01,
        Regularization::new(1e-4, 1e-2).unwrap(),
        2.0,
        2.0,
        0.3,
    )
    .unwrap();
    let mut agents = [
        (build(), Cooperation::new(policy, 0).unwrap()),
        (build(), Cooperation::new(policy, 1).unwrap()),
    ];
    let goal = Isometry3::from_parts(
        Translation3::new(0.0, 3.0, 2.0),
        UnitQuaternion::from_euler_angles(0.0, 0.0, 0.5),
    );
    let mut vehicles = [
        Isometry3::translation(-2.0866, 0.0, 3.0),
        Isometry3::from_parts(
            Translation3::new(2.0866, 0.0, 3.0),
            UnitQuaternion::from_euler_angles(0.0, 0.0, core::f64::consts::PI),
        ),
    ];
    let mut qs = [[0.0, 0.5, 0.0, 1.2, 0.0, -0.6, 0.0]; 2];
    let start = allocations();
    for k in 0..5_000 {
        let t = k as f64 * 0.01;
        let mut messages = [None; 2];
        let mut locals = [None; 2];
        for (i, (c, coop)) in agents.iter_mut().enumerate() {
            let input = Input {
                q: &qs[i],
                vehicle: vehicles[i],
                object: goal,
                vehicle_velocity: None,
                time: t,
            };
            let local = c.local(&input, level).unwrap();
            if k % 10 == 0 {
                messages[i] = Some(coop.message(&local, t));
            }
            locals[i] = Some(local);
        }
        for i in 0..2 {
            if let Some(m) = messages[1 - i] {
                agents[i].1.receive(&m).unwrap();
            }
        }
        for (i, (c, coop)) in agents.iter_mut().enumerate() {
            let d = coop.velocity(locals[i].as_ref().unwrap(), t).unwrap();
            let y = c.constrained(&d.velocity, None).unwrap().y;
            for j in 0..7 {
                qs[i][j] += y[j] * 0.01;
            }
            let v = &mut vehicles[i];
            v.translation.vector += v.rotation * Vector3::new(y[7], y[8], y[9]) * 0.01;
            v.rotation *=
                UnitQuaternion::from_scaled_axis(Vector3::new(y[10], y[11], y[12]) * 0.01);
        }
    }
    assert_eq!(allocations() - start, 0, "the agents' cycles allocated");
}
