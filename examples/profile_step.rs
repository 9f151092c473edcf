//! Runs controller steps of the TRIDENT stack in a loop at a mid-approach state, for profilers.
use std::hint::black_box;
use std::path::Path;
use tpik::core::controller::Input;
use tpik::kinematic::{Mission, controller};

fn main() {
    let n: usize = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(100_000);
    let mission = Mission::default();
    let (mut c, _) = controller(Path::new("urdf/trident.urdf"), Path::new("config/trident.toml")).unwrap();
    let q = [0.1, 0.8, 0.1, 1.1, 0.1, -0.7, 0.1];
    let input = Input { q: &q, vehicle: mission.vehicle, object: mission.object, vehicle_velocity: None, time: 3.0 };
    let mut acc = 0.0;
    for _ in 0..n {
        acc += black_box(c.step(black_box(&input)).unwrap()).y[0];
    }
    println!("{acc}");
}
