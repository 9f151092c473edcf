//! `Simulation::record_kcl`: the inputs a closed-loop run records replay, through a fresh
//! TRIDENT controller, to the run's own velocity references, step for step. This compares
//! the controller with itself on purpose: what it checks is the record (every input the
//! controller saw, in order, with the action started at the first vision estimate), which
//! the worst-step benchmark replays.

use std::path::Path;

use nalgebra::Vector6;
use tpik::core::controller::Input;
use tpik::kinematic::controller;
use tpik::sim::{Scenario, Simulation};

#[test]
fn a_closed_loop_run_s_recorded_inputs_replay_to_its_velocity_references() {
    let mut sim = Simulation::new(Scenario::load("trident", &[]).unwrap()).unwrap();
    assert!(sim.kcl_inputs().is_empty());
    sim.record_kcl();
    let mut samples = Vec::new();
    while sim.time() < 3.0 {
        if let Some(s) = sim.step().unwrap() {
            samples.push(s);
        }
    }
    let recorded = sim.kcl_inputs();
    // the controller runs from the first vision estimate on, once per sample after it
    let first = samples
        .iter()
        .position(|s| (s.time - recorded[0].time).abs() < 1e-12)
        .unwrap();
    assert!(
        first > 0,
        "the vision's first estimate comes after the start"
    );
    assert_eq!(recorded.len(), samples.len() - first);
    assert!(recorded[0].action.is_some());
    assert!(recorded[1..].iter().all(|r| r.action.is_none()));

    let (mut c, _) = controller(
        Path::new("urdf/trident.urdf"),
        Path::new("config/trident.toml"),
    )
    .unwrap();
    for (r, s) in recorded.iter().zip(&samples[first..]) {
        assert_eq!(r.time, s.time);
        if let Some(a) = r.action {
            c.set_action(a, r.time).unwrap();
        }
        let y = c
            .step(&Input {
                q: &r.q,
                vehicle: r.vehicle,
                object: r.object,
                vehicle_velocity: r.vehicle_velocity.map(|v| Vector6::from_column_slice(&v)),
                time: r.time,
            })
            .unwrap()
            .y;
        for i in 0..7 {
            assert!(
                (y[i] - s.qdot_reference[i]).abs() < 1e-12,
                "t {}: {y}",
                r.time
            );
        }
        for i in 0..6 {
            assert!(
                (y[7 + i] - s.vehicle_reference[i]).abs() < 1e-12,
                "t {}: {y}",
                r.time
            );
        }
    }
}
