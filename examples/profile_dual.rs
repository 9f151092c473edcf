//! Runs controller steps of the dual-arm transport stack (config/trident_dual.toml, 20 DOF)
//! in a loop at the benchmark's state, for profilers: `profile_dual [N]`.
use std::hint::black_box;

use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use tpik::core::controller::Input;

fn main() {
    let n: usize = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(100_000);
    let mut c = tpik::kinematic::dual_controller(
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
    let mut acc = 0.0;
    for _ in 0..n {
        acc += black_box(c.step(black_box(&input)).unwrap()).y[0];
    }
    println!("{acc}");
    for r in c.reports() {
        println!("{r:?}");
    }
}
