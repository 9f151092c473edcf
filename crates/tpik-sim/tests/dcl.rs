//! The dynamic control layer's step responses on the TRIDENT vehicle-manipulator: each
//! velocity loop settles (enters and stays within 5 % of the step) within the time the
//! book documents (docs/src/simulator.md). (Pitch is left out: a sustained pitch rate is
//! resisted by the restoring moment that grows with the angle; the loop only meets short
//! pitch transients.)

use std::path::PathBuf;

use nalgebra::{Isometry3, Vector6};
use tpik_sim::dcl::{JointController, JointGains, VehicleController, VehicleGains};
use tpik_sim::plant::Plant;
use tpik_sim::water::HydroFile;

const Q: [f64; 7] = [0.0, 0.5, 0.0, 1.2, 0.0, -0.6, 0.0];

fn plant() -> Plant {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    Plant::from_urdf(&root.join("urdf/trident.urdf"))
        .unwrap()
        .hydrodynamics(HydroFile::load(&root.join("urdf/trident.hydro.toml")).unwrap())
        .start(Isometry3::translation(0.0, 0.0, 5.0), &Q)
        .build()
        .unwrap()
}

/// Runs both loops (true velocities fed back) for `duration` s with the given references;
/// returns the time series of the vehicle's body velocity and the joint velocities.
fn respond(
    vehicle_ref: Vector6<f64>,
    joint_ref: [f64; 7],
    duration: f64,
) -> Vec<(f64, Vector6<f64>, Vec<f64>)> {
    let mut p = plant();
    let vg = VehicleGains::default();
    let jg = JointGains::default();
    let mut v = VehicleController::new(
        vg,
        p.robot.vehicle_inertia(&p.physics),
        p.robot.bodies[0].hydro,
    )
    .unwrap();
    let mut j = JointController::new(
        jg,
        p.robot.joint_inertias(&p.physics),
        p.robot.joints.iter().map(|j| j.effort).collect(),
    )
    .unwrap();
    let dt = p.dt();
    let (nv, nj) = (
        (1.0 / (vg.rate * dt)).round() as usize,
        (1.0 / (jg.rate * dt)).round() as usize,
    );
    let mut saturated = false;
    let mut out = Vec::new();
    for k in 0..(duration / dt).round() as usize {
        let nu = p.robot.vehicle_velocity(&p.physics).unwrap();
        let qd = p.robot.qdot(&p.physics).unwrap();
        if k % nv == 0 {
            let w = v.update(&vehicle_ref, &nu, dt * nv as f64, saturated);
            saturated = p.thrusters.allocate(&w).scale < 1.0;
        }
        if k % nj == 0 {
            let t = j.update(&joint_ref, &qd, dt * nj as f64).to_vec();
            p.set_joint_torques(&t).unwrap();
        }
        out.push((p.time(), nu, qd));
        p.step().unwrap();
    }
    out
}

/// The time after which `x(t)` stays within 5 % of `target`.
fn settling(series: &[(f64, f64)], target: f64) -> f64 {
    let band = 0.05 * target.abs();
    series
        .iter()
        .rev()
        .find(|(_, x)| (x - target).abs() > band)
        .map_or(0.0, |(t, _)| *t)
}

#[test]
fn vehicle_velocity_steps_settle_within_8_s() {
    for (axis, step) in [(0, 0.2), (1, 0.1), (2, 0.1), (5, 0.1)] {
        let mut r = Vector6::zeros();
        r[axis] = step;
        let out = respond(r, [0.0; 7], 20.0);
        let series: Vec<(f64, f64)> = out.iter().map(|(t, nu, _)| (*t, nu[axis])).collect();
        let ts = settling(&series, step);
        println!("vehicle axis {axis}: step {step}, settles in {ts:.2} s");
        assert!(ts < 8.0, "axis {axis}: settles in {ts} s");
        // the other controlled axes stay small while one moves
        let cross = out
            .iter()
            .map(|(_, nu, _)| {
                (0..6)
                    .filter(|&i| i != axis && i != 3)
                    .map(|i| nu[i].abs())
                    .fold(0.0, f64::max)
            })
            .fold(0.0, f64::max);
        assert!(cross < 0.5 * step, "axis {axis}: cross-coupling {cross}");
    }
}

#[test]
fn joint_velocity_steps_settle_within_1_s() {
    let mut slowest: f64 = 0.0;
    for joint in 0..7 {
        let mut r = [0.0; 7];
        r[joint] = 0.2;
        let out = respond(Vector6::zeros(), r, 2.5);
        let series: Vec<(f64, f64)> = out.iter().map(|(t, _, qd)| (*t, qd[joint])).collect();
        let ts = settling(&series, 0.2);
        println!("joint {joint}: settles in {ts:.3} s");
        slowest = slowest.max(ts);
    }
    assert!(slowest < 1.0, "the slowest joint settles in {slowest} s");
}
