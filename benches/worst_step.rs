//! The controller's worst step, not its median (issue 12): every kinematic-controller step of
//! a closed-loop `trident` run (the simulator's sensors' inputs, recorded, then replayed
//! through the TRIDENT controller) and 10 000 adversarial states (joints in their limit
//! bands, a nearly stretched elbow, the object at the edges of the camera's window, the
//! vehicle tilted into its band, the grasp's level fading in), each step plain and with the
//! arm-vehicle coordination. `cargo bench --bench worst_step [-- REPEATS]`.
//!
//! Each state is stepped `REPEATS` times (default 5) in a row and its fastest time kept: on a
//! shared machine that is the state's own cost, free of the preemptions a single timing
//! catches; the slowest single timing over the whole run is printed beside it.

use std::hint::black_box;
use std::path::Path;
use std::time::Instant;

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3, Vector6};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use tpik::core::controller::Input;
use tpik::kinematic::{TridentController, controller};
use tpik::sim::{KclInput, Scenario, Simulation};

const ADVERSARIAL: usize = 10_000;
/// Simulated seconds of the closed-loop run: the approach and the grasp held.
const CLOSED_LOOP: f64 = 20.0;

fn main() {
    let repeats: usize = std::env::args()
        .skip(1)
        .find_map(|a| a.parse().ok())
        .unwrap_or(5);
    let (model, stack) = (
        Path::new("urdf/trident.urdf"),
        Path::new("config/trident.toml"),
    );
    let recorded = closed_loop();
    let adversarial = adversarial(&recorded);
    // the grasp starts at the first vision estimate, for the replays too
    let start = recorded
        .iter()
        .find_map(|s| s.action.map(|a| (a, s.time)))
        .unwrap();
    println!(
        "controller steps, TRIDENT stack, fastest of {repeats} per state; {}",
        cpu()
    );
    println!(
        "{:<44} {:>6} {:>9} {:>9} {:>9} {:>8} {:>12}",
        "states", "steps", "p50 µs", "p99 µs", "max µs", "max/p50", "slowest once"
    );
    for (name, states, coordinated) in [
        ("closed-loop trident", &recorded, false),
        ("closed-loop trident, coordinated", &recorded, true),
        ("adversarial", &adversarial, false),
        ("adversarial, coordinated", &adversarial, true),
    ] {
        let (mut c, _) = controller(model, stack).unwrap();
        let (fastest, slowest) = time(&mut c, states, start, coordinated, repeats);
        let mut sorted = fastest.clone();
        sorted.sort_by(f64::total_cmp);
        let q = |p: f64| sorted[((sorted.len() - 1) as f64 * p).round() as usize];
        println!(
            "{name:<44} {:>6} {:>9.2} {:>9.2} {:>9.2} {:>8.2} {:>12.1}",
            sorted.len(),
            q(0.5),
            q(0.99),
            q(1.0),
            q(1.0) / q(0.5),
            slowest
        );
    }
}

/// The closed-loop run's controller inputs, in order.
fn closed_loop() -> Vec<KclInput> {
    let mut sim = Simulation::new(Scenario::load("trident", &[]).unwrap()).unwrap();
    sim.record_kcl();
    while sim.time() < CLOSED_LOOP {
        sim.step().unwrap();
    }
    sim.kcl_inputs().to_vec()
}

/// States around the run's, pushed into the places where the solver works hardest.
fn adversarial(recorded: &[KclInput]) -> Vec<KclInput> {
    let (c, _) = controller(
        Path::new("urdf/trident.urdf"),
        Path::new("config/trident.toml"),
    )
    .unwrap();
    let model = c.model();
    let start = recorded.iter().find(|s| s.action.is_some()).unwrap().time;
    let mut rng = ChaCha8Rng::seed_from_u64(12);
    (0..ADVERSARIAL)
        .map(|i| {
            let base = &recorded[rng.random_range(0..recorded.len())];
            let mut q = base.q.clone();
            for (j, qj) in q.iter_mut().enumerate() {
                let l = model.limits(j).unwrap();
                *qj = match rng.random_range(0..4) {
                    // inside the 0.15 rad limit band, either side
                    0 => l.lower + rng.random_range(0.0..0.15),
                    1 => l.upper - rng.random_range(0.0..0.15),
                    _ => (*qj + rng.random_range(-0.3..0.3)).clamp(l.lower, l.upper),
                };
            }
            if i % 4 == 0 {
                // the elbow nearly stretched: manipulability in its band
                q[3] = rng.random_range(-0.05..0.05);
            }
            let tilt = UnitQuaternion::from_euler_angles(
                rng.random_range(-0.25..0.25),
                rng.random_range(-0.25..0.25),
                0.0,
            );
            let vehicle =
                Isometry3::from_parts(base.vehicle.translation, base.vehicle.rotation * tilt);
            let shift = Vector3::new(
                rng.random_range(-0.8..0.8),
                rng.random_range(-0.8..0.8),
                rng.random_range(-0.3..0.3),
            );
            let object = Isometry3::from_parts(
                Translation3::from(base.object.translation.vector + shift),
                base.object.rotation,
            );
            let mut v = [0.0; 6];
            for x in &mut v {
                *x = rng.random_range(-0.1..0.1);
            }
            KclInput {
                // half of them while the grasp's level fades in (its 2 s transition)
                time: if i % 2 == 0 {
                    start + rng.random_range(0.0..2.0)
                } else {
                    base.time.max(start + 2.0)
                },
                q,
                vehicle,
                object,
                vehicle_velocity: Some(v),
                action: None,
            }
        })
        .collect()
}

/// Each state's fastest step over `repeats` and the slowest single step of all (µs).
fn time(
    c: &mut TridentController,
    states: &[KclInput],
    (action, at): (usize, f64),
    coordinated: bool,
    repeats: usize,
) -> (Vec<f64>, f64) {
    c.set_action(action, at).unwrap();
    let mut slowest = 0.0_f64;
    let fastest = states
        .iter()
        .map(|s| {
            let input = Input {
                q: &s.q,
                vehicle: s.vehicle,
                object: s.object,
                vehicle_velocity: if coordinated {
                    Some(Vector6::from_column_slice(
                        &s.vehicle_velocity.unwrap_or([0.01; 6]),
                    ))
                } else {
                    None
                },
                time: s.time,
            };
            let mut best = f64::INFINITY;
            for _ in 0..repeats {
                let t0 = Instant::now();
                black_box(c.step(black_box(&input)).unwrap());
                let us = t0.elapsed().as_secs_f64() * 1e6;
                best = best.min(us);
                slowest = slowest.max(us);
            }
            best
        })
        .collect();
    (fastest, slowest)
}

/// The CPU's model name (Linux), for the figures.
fn cpu() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|m| m.trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into())
}
