//! The README's Rust example: the TRIDENT stack's velocity reference for one state.
//! `cargo run --release --example quickstart` (from the repository root).
use nalgebra::Isometry3;
use tpik::core::{config, dynamic};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let (robot, names) = dynamic::load("urdf/trident.urdf")?; // paths from the repository root
    let stack = config::load("config/trident.toml")?;
    let mut controller = robot.controller(&stack, &names, "config/trident.toml")?;
    let vehicle = Isometry3::translation(-2.6, 1.5, 3.0); // the vehicle's pose in the world
    let object = Isometry3::translation(0.0, 0.0, 0.2); // the object's pose in the world
    let q = [0.0, 0.5, 0.0, 1.2, 0.0, -0.6, 0.0]; // arm joints, rad
    let mut y = vec![0.0; robot.n()]; // y = [q̇ (7, rad/s); vehicle twist (6, vehicle frame)]
    controller.step(&q, vehicle, object, None, 0.0, &mut y)?;
    println!("y = {y:.3?}");
    Ok(())
}
