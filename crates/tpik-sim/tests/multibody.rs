//! The simulated multibody against the controller's model of the same URDF.

use std::path::PathBuf;

use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use rapier3d_f64::prelude::PhysicsWorld;
use tpik_sim::multibody::Multibody;
use tpik_sim::water::{HydroFile, Water};

fn urdf(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../urdf")
        .join(name)
}

#[test]
fn every_frame_where_the_controller_puts_it() {
    for model in ["trident.urdf", "g500_eca4.urdf", "trident_dual.urdf"] {
        let path = urdf(model);
        let (robot, names) = tpik_core::dynamic::load(&path).unwrap();
        let dof = robot.n() - 6;
        for case in 0..5 {
            let c = case as f64;
            let vehicle = Isometry3::from_parts(
                Translation3::new(0.3 * c, -1.0 + 0.2 * c, 2.0),
                UnitQuaternion::from_euler_angles(0.1 * c, -0.05 * c, 0.7 * c),
            );
            let q: Vec<f64> = (0..dof)
                .map(|i| {
                    let (lo, hi, _) = robot.limits()[i];
                    let (lo, hi) = (lo.max(-2.0), hi.min(2.0));
                    lo + (hi - lo) * (0.5 + 0.4 * ((i as f64) * 1.7 + c).sin())
                })
                .collect();
            let mut world = PhysicsWorld::new();
            let xml = std::fs::read_to_string(&path).unwrap();
            let mb = Multibody::build(
                &xml,
                model,
                &HydroFile::none(),
                &Water::default(),
                &mut world,
                &vehicle,
                &q,
            )
            .unwrap();
            let names_sim: Vec<&str> = mb.joints.iter().map(|j| j.name.as_str()).collect();
            assert_eq!(names_sim, names.joints, "{model}: joint order");
            let read = mb.q(&world).unwrap();
            for (a, b) in read.iter().zip(&q) {
                assert!((a - b).abs() < 1e-12, "{model}: q read back {a} vs {b}");
            }
            for (f, name) in names.frames.iter().enumerate() {
                let expected = robot.pose(f, &q, &vehicle).unwrap();
                let got = mb.frame_pose(&world, name).unwrap();
                let dp = (got.translation.vector - expected.translation.vector).norm();
                let dr = got.rotation.angle_to(&expected.rotation);
                assert!(
                    dp < 1e-9 && dr < 1e-9,
                    "{model} case {case}: frame {name}: {dp} m, {dr} rad"
                );
            }
        }
    }
}
