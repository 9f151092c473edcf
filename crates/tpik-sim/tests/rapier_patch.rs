//! The vendored rapier's patched mass-matrix assembly (vendor/README.md) against the
//! textbook product of rapier's own body Jacobians, `M = Σ Jᵀ diag(m 1, R I Rᵀ) J`, summed
//! here with plain nalgebra products over every column: the matrix rapier's constraints
//! (joint limits, contacts, the payload's joints) solve with, on the trident in a pose with
//! every joint off zero and the vehicle turned.

use nalgebra::{DMatrix, Isometry3, Matrix6, Translation3, UnitQuaternion};
use tpik_sim::plant::Plant;
use tpik_sim::water::HydroFile;

#[test]
fn rapiers_mass_matrix_is_the_sum_of_its_links_quadratic_forms() {
    let hydro = HydroFile::parse(
        include_str!("../../../urdf/trident.hydro.toml"),
        "trident.hydro.toml",
    )
    .unwrap();
    let vehicle = Isometry3::from_parts(
        Translation3::new(0.3, -0.2, 2.0),
        UnitQuaternion::from_euler_angles(0.2, -0.15, 0.7),
    );
    let q = [0.4, -0.6, 0.3, 1.1, -0.5, 0.7, 0.2];
    let mut plant = Plant::builder(include_str!("../../../urdf/trident.urdf"), "trident.urdf")
        .hydrodynamics(hydro)
        .start(vehicle, &q)
        .build()
        .unwrap();
    // one step so that rapier has computed every body's mass properties
    plant.step().unwrap();

    let world = &mut plant.physics;
    let index = world
        .multibody_joints
        .rigid_body_link(plant.robot.bodies[0].handle)
        .unwrap()
        .multibody;
    // forward kinematics and the mass matrix again, at this configuration (`dt = 0`)
    let world_mut = &mut *world;
    let mb = world_mut.multibody_joints.get_multibody_mut(index).unwrap();
    mb.dof_inverse_inertia(&world_mut.bodies);
    let world = &plant.physics;
    let mb = world.multibody_joints.get_multibody(index).unwrap();
    let n = mb.ndofs();
    assert_eq!(n, 6 + q.len());
    let mut inverse = DMatrix::<f64>::identity(n, n);
    assert!(mb.inv_augmented_mass().solve_mut(&mut inverse));
    let rapier = inverse.try_inverse().unwrap();

    let mut reference = DMatrix::<f64>::zeros(n, n);
    for (b, body) in plant.robot.bodies.iter().enumerate() {
        let r = plant.robot.pose(world, b).rotation.to_rotation_matrix();
        let mut m = Matrix6::<f64>::zeros();
        m.fixed_view_mut::<3, 3>(0, 0)
            .fill_diagonal(body.moved_mass);
        m.fixed_view_mut::<3, 3>(3, 3)
            .copy_from(&(r.matrix() * body.moved_inertia * r.matrix().transpose()));
        let j = mb.body_jacobian(body.link);
        reference += j.transpose() * m * j;
    }
    let scale = reference.amax();
    let error = (&rapier - &reference).amax();
    assert!(
        error < 1e-9 * scale,
        "rapier's mass matrix is {error:e} from the reference (scale {scale:e})"
    );
    // every column is in the sum: the arm's inertia reaches the vehicle's coordinates
    for c in 6..n {
        assert!(reference.column(c).rows(0, 6).amax() > 1e-6 * scale);
    }
}
