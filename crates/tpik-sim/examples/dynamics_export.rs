//! The simulator's accelerations from random states, for an independent library to check
//! (`tests/python/test_pinocchio.py` compares them with Pinocchio's forward dynamics):
//!
//! ```text
//! cargo run --release -p tpik-sim --example dynamics_export -- URDF MODE STATES SEED OUT.json [DT]
//! ```
//!
//! For each state the plant (open water, no seafloor) is put at a random vehicle pose and
//! arm configuration (joints within the middle 80 % of their range), given random joint
//! torques and a random wrench on the vehicle (six thrusters of no lag that produce any
//! wrench exactly), and stepped once with dt = DT (default 1e-4 s); the acceleration is the change of
//! the multibody's generalized velocity over the step divided by dt, written in Pinocchio's
//! convention (the vehicle's: the time derivative of its body-frame `[v; ω]` at its origin).
//! MODE is
//! - `rigid`: no water (density 0: no drag, buoyancy nor added mass), gravity 9.81 m/s²
//!   (the weights), random velocities; every fourth state has no torque and no wrench;
//! - `added`: the URDF's side file (`<name>.hydro.toml` beside it) or else every body's
//!   parameters from its shapes, sea water, no gravity, at rest (no drag): the accelerations
//!   of the rigid bodies with their added mass.
//!
//! The file also lists every body's centre of buoyancy and added mass, for the reference to
//! build its own added-mass matrix, and rapier's layout of the generalized velocity (the
//! `generalized_velocity_*` fields): the root's linear velocity at its centre of mass
//! (`root_offset` from the vehicle's origin, in its frame) and angular velocity, both in
//! the world, then each joint's rate at its index in `dofs`.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use nalgebra::{Isometry3, Quaternion, Translation3, Unit, UnitQuaternion, Vector3, Vector6};
use serde_json::{Value, json};
use tpik_sim::error::SimError;
use tpik_sim::plant::Plant;
use tpik_sim::thrusters::{Thruster, Thrusters};
use tpik_sim::water::{HydroFile, Water};

/// splitmix64: uniform numbers in [−1, 1] from a seed, the same on every machine.
struct Random(u64);

impl Random {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^= z >> 31;
        2.0 * ((z >> 11) as f64 / (1u64 << 53) as f64) - 1.0
    }

    fn vector6(&mut self, linear: f64, angular: f64) -> Vector6<f64> {
        Vector6::from_fn(|i, _| self.next() * if i < 3 { linear } else { angular })
    }
}

/// Three forces through the origin and three couples' worth of offset ones: B is invertible.
fn wrench_thrusters() -> Result<Thrusters, SimError> {
    let t = |name: &str, p: [f64; 3], d: Vector3<f64>| Thruster {
        name: name.into(),
        position: Vector3::from(p),
        direction: Unit::new_normalize(d),
        max_thrust: 1e5,
        time_constant: 0.0,
    };
    Thrusters::new(vec![
        t("fx", [0.0, 0.0, 0.0], Vector3::x()),
        t("fy", [0.0, 0.0, 0.0], Vector3::y()),
        t("fz", [0.0, 0.0, 0.0], Vector3::z()),
        t("mx", [0.0, 1.0, 0.0], Vector3::z()),
        t("my", [0.0, 0.0, 1.0], Vector3::x()),
        t("mz", [1.0, 0.0, 0.0], Vector3::y()),
    ])
}

fn run(urdf: &Path, mode: &str, states: usize, seed: u64, dt: f64) -> Result<Value, SimError> {
    let xml = std::fs::read_to_string(urdf).map_err(|e| SimError::Io {
        path: urdf.display().to_string(),
        message: e.to_string(),
    })?;
    let file = urdf.display().to_string();
    let (water, hydro, moving) = match mode {
        "rigid" => (
            Water {
                density: 0.0,
                gravity: 9.81,
            },
            HydroFile::parse(
                "[defaults]\nbuoyancy = \"geometry\"\ndrag_coefficient = 0.0\n",
                "<no water>",
            )?,
            true,
        ),
        "added" => {
            let side = urdf.with_extension("hydro.toml");
            let hydro = if side.exists() {
                HydroFile::load(&side)?
            } else {
                HydroFile::none()
            };
            (
                Water {
                    density: 1025.0,
                    gravity: 0.0,
                },
                hydro,
                false,
            )
        }
        other => {
            return Err(SimError::Invalid {
                what: "mode".into(),
                message: format!("\"{other}\": rigid or added"),
            });
        }
    };
    let mut plant = Plant::builder(&xml, &file)
        .hydrodynamics(hydro)
        .water(water)
        .thrusters(wrench_thrusters()?)
        .dt(dt)
        .build()?;
    let mut random = Random(seed);
    let mut out = Vec::new();
    for k in 0..states {
        let position = Vector3::new(2.0 * random.next(), 2.0 * random.next(), 3.0);
        let quaternion = UnitQuaternion::from_quaternion(Quaternion::new(
            random.next(),
            random.next(),
            random.next(),
            random.next(),
        ));
        let vehicle = Isometry3::from_parts(Translation3::from(position), quaternion);
        let q: Vec<f64> = plant
            .robot
            .joints
            .iter()
            .map(|j| {
                let (lo, hi) = (j.limits.0.max(-3.0), j.limits.1.min(3.0));
                0.5 * (lo + hi) + 0.4 * (hi - lo) * random.next()
            })
            .collect();
        plant
            .robot
            .set_configuration(&mut plant.physics, &vehicle, &q)?;
        let free = moving && k % 4 == 3;
        let (nu, qdot) = if moving {
            let nu = random.vector6(0.2, 0.2);
            let qdot: Vec<f64> = plant
                .robot
                .joints
                .iter()
                .map(|_| 0.3 * random.next())
                .collect();
            (nu, qdot)
        } else {
            (Vector6::zeros(), vec![0.0; q.len()])
        };
        plant.robot.set_velocity(&mut plant.physics, &nu, &qdot)?;
        let torques: Vec<f64> = if free {
            vec![0.0; q.len()]
        } else {
            plant
                .robot
                .joints
                .iter()
                .map(|j| 0.3 * j.effort.min(100.0) * random.next())
                .collect()
        };
        plant.set_joint_torques(&torques)?;
        let wrench = if free {
            Vector6::zeros()
        } else {
            random.vector6(100.0, 30.0)
        };
        let allocation = plant.thrusters.allocate(&wrench);
        // state before the step, as rapier holds it
        let q_read = plant.robot.q(&plant.physics)?;
        let nu_read = plant.robot.vehicle_velocity(&plant.physics)?;
        let before = plant.robot.generalized_velocity(&plant.physics)?;
        let pose = plant.robot.pose(&plant.physics, 0);
        plant.step()?;
        let after = plant.robot.generalized_velocity(&plant.physics)?;
        let acceleration: Vec<f64> = after
            .iter()
            .zip(&before)
            .map(|(a, b)| (a - b) / dt)
            .collect();
        let (vehicle_acceleration, qddot) =
            plant.robot.accelerations(&pose, &before, &acceleration)?;
        let t = pose.translation.vector;
        let r = pose.rotation;
        out.push(json!({
            "position": [t.x, t.y, t.z],
            "quaternion_xyzw": [r.i, r.j, r.k, r.w],
            "q": q_read,
            "vehicle_velocity": nu_read.as_slice(),
            "qdot": qdot,
            "torques": plant.joint_torques(),
            "wrench": allocation.wrench.as_slice(),
            "wrench_scale": allocation.scale,
            "vehicle_acceleration": vehicle_acceleration.as_slice(),
            "qddot": qddot,
            "generalized_velocity_before": before,
            "generalized_velocity_after": after,
        }));
    }
    let bodies: Vec<Value> = plant
        .robot
        .bodies
        .iter()
        .map(|b| {
            json!({
                "name": b.name,
                "mass": b.mass,
                "centre_of_buoyancy": b.hydro.centre_of_buoyancy.as_slice(),
                "added_mass": b.hydro.added_mass.as_slice(),
            })
        })
        .collect();
    Ok(json!({
        "urdf": file,
        "mode": mode,
        "dt": dt,
        "gravity": water.gravity,
        "joints": plant.robot.joints.iter().map(|j| j.name.clone()).collect::<Vec<_>>(),
        "dofs": plant.robot.joints.iter().map(|j| j.dof).collect::<Vec<_>>(),
        "root_offset": plant.robot.bodies[0].moved_com.as_slice(),
        "bodies": bodies,
        "states": out,
    }))
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (urdf, mode, states, seed, out, dt) = match args.as_slice() {
        [urdf, mode, states, seed, out] => (urdf, mode, states, seed, out, "1e-4"),
        [urdf, mode, states, seed, out, dt] => (urdf, mode, states, seed, out, dt.as_str()),
        _ => {
            eprintln!("usage: dynamics_export URDF rigid|added STATES SEED OUT.json [DT]");
            return ExitCode::from(2);
        }
    };
    let (Ok(states), Ok(seed), Ok(dt)) = (
        states.parse::<usize>(),
        seed.parse::<u64>(),
        dt.parse::<f64>(),
    ) else {
        eprintln!("STATES and SEED must be non-negative integers, DT a number");
        return ExitCode::from(2);
    };
    let result = run(&PathBuf::from(urdf), mode, states, seed, dt).and_then(|v| {
        std::fs::write(out, v.to_string()).map_err(|e| SimError::Io {
            path: out.clone(),
            message: e.to_string(),
        })
    });
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("dynamics_export: {e}");
            ExitCode::FAILURE
        }
    }
}
