//! Runs controller steps of the TRIDENT stack in a loop at the state of the kinematic mission
//! at time T (default 3 s), for profilers: `profile_step [N] [T] [coordinated]` (the last
//! with the arm-vehicle coordination: a measured vehicle velocity, two solves).
use std::hint::black_box;
use std::path::Path;
use tpik::core::controller::Input;
use tpik::kinematic::{Mission, controller, run};

fn main() {
    let n: usize = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(100_000);
    let t: f64 = std::env::args()
        .nth(2)
        .and_then(|s| s.parse().ok())
        .unwrap_or(3.0);
    let (model, stack) = (
        Path::new("urdf/trident.urdf"),
        Path::new("config/trident.toml"),
    );
    let mission = Mission {
        duration: t,
        ..Mission::default()
    };
    let trace = run(model, stack, &mission).unwrap();
    let last = trace.samples.last().unwrap();
    let (mut c, _) = controller(model, stack).unwrap();
    let input = Input {
        q: &last.q,
        vehicle: last.vehicle,
        object: mission.object,
        vehicle_velocity: (std::env::args().nth(3).as_deref() == Some("coordinated"))
            .then(|| nalgebra::Vector6::repeat(0.01)),
        time: t,
    };
    let mut acc = 0.0;
    for _ in 0..n {
        acc += black_box(c.step(black_box(&input)).unwrap()).y[0];
    }
    println!("{acc}");
    for r in c.reports() {
        println!("{r:?}");
    }
}
