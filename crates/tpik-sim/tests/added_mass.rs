//! Added mass against closed forms: a step force from rest accelerates a body by
//! `F/(m + m_a,i)` along each of its axes `i`, with the hydro file's added mass (the Girona
//! 500's, and an anisotropic one) and with the added mass of a cylinder's shape (`ρ π r² L`
//! across its axis, none along it), and keeps doing so step after step (nothing lags).
//! The arm's bodies in the multibody are checked against Pinocchio in
//! `tests/python/test_pinocchio.py`.

use nalgebra::{Isometry3, Translation3, Unit, UnitQuaternion, Vector3, Vector6};
use tpik_sim::plant::Plant;
use tpik_sim::thrusters::{Thruster, Thrusters};
use tpik_sim::water::{HydroFile, Water};

/// A root body of mass `mass` with `collision` (its inertia diag(2, 3, 4) kg m², its centre
/// of gravity at its origin) and a 1 g tip whose centre of gravity is on the joint's axis at
/// the origin too: a force at the origin moves the pair without turning it.
fn urdf(mass: f64, collision: &str) -> String {
    format!(
        r#"<?xml version="1.0"?>
<robot name="probe">
  <link name="body">
    <inertial><origin xyz="0 0 0"/><mass value="{mass}"/><inertia ixx="2" ixy="0" ixz="0" iyy="3" iyz="0" izz="4"/></inertial>
    <collision>{collision}</collision>
  </link>
  <link name="tip">
    <inertial><origin xyz="0 0 0"/><mass value="0.001"/><inertia ixx="1e-7" ixy="0" ixz="0" iyy="1e-7" iyz="0" izz="1e-7"/></inertial>
  </link>
  <joint name="j" type="revolute">
    <parent link="body"/><child link="tip"/><origin xyz="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="10" velocity="1"/>
  </joint>
</robot>
"#
    )
}

const TIP: f64 = 0.001;

/// One thruster of no lag through the origin along `direction` (body frame).
fn pusher(direction: Vector3<f64>) -> Thrusters {
    Thrusters::new(vec![Thruster {
        name: "push".into(),
        position: Vector3::zeros(),
        direction: Unit::new_normalize(direction),
        max_thrust: 1000.0,
        time_constant: 0.0,
    }])
    .unwrap()
}

/// The body's accelerations (its frame) over `steps` steps of a force `force` along body
/// axis `axis`, from rest at a tilted pose (body axes not the world's).
fn accelerations(
    xml: &str,
    hydro: &str,
    axis: usize,
    force: f64,
    steps: usize,
) -> Vec<Vector3<f64>> {
    let dt = 1e-3;
    let pose = Isometry3::from_parts(
        Translation3::new(0.0, 0.0, 5.0),
        UnitQuaternion::from_euler_angles(0.3, -0.2, 0.7),
    );
    let mut plant = Plant::builder(xml, "probe.urdf")
        .hydrodynamics(HydroFile::parse(hydro, "<test>").unwrap())
        .thrusters(pusher(Vector3::ith(axis, 1.0)))
        .start(pose, &[0.0])
        .dt(dt)
        .build()
        .unwrap();
    let mut wrench = Vector6::zeros();
    wrench[axis] = force;
    let a = plant.thrusters.allocate(&wrench);
    assert!((a.wrench - wrench).norm() < 1e-12 * force);
    let mut out = Vec::new();
    let mut before = plant.robot.vehicle_velocity(&plant.physics).unwrap();
    for _ in 0..steps {
        plant.step().unwrap();
        let after = plant.robot.vehicle_velocity(&plant.physics).unwrap();
        let d = (after - before) / dt;
        out.push(Vector3::new(d[0], d[1], d[2]));
        before = after;
    }
    out
}

/// Per axis: the acceleration under a step force is F/(m + m_a,i) on that axis and nothing
/// on the others, on the first step (from rest: no drag, no velocity-product term, the
/// semi-implicit step exact) and on every later one (no drag in `hydro`: the acceleration is
/// constant; a force from last step's acceleration would make it oscillate). Rounding only:
/// 1e-12 relative on the first step, 1e-9 over the steps (velocity differences / dt).
fn assert_per_axis(xml: &str, hydro: &str, mass: f64, added: [f64; 3]) {
    let force = 100.0;
    for axis in 0..3 {
        let expected = force / (mass + TIP + added[axis]);
        let a = accelerations(xml, hydro, axis, force, 500);
        let first = a[0];
        assert!(
            (first[axis] - expected).abs() < 1e-12 * expected,
            "axis {axis}: {} vs F/(m + m_a) = {expected} (F/(m + mean) = {})",
            first[axis],
            force / (mass + TIP + (added[0] + added[1] + added[2]) / 3.0)
        );
        for (k, ak) in a.iter().enumerate() {
            assert!(
                (ak[axis] - expected).abs() < 1e-9 * expected,
                "axis {axis}, step {k}: {} vs {expected}",
                ak[axis]
            );
            for other in (0..3).filter(|&o| o != axis) {
                assert!(
                    ak[other].abs() < 1e-9 * expected,
                    "axis {axis}, step {k}: {ak:?} off axis"
                );
            }
        }
    }
}

/// The tip: no drag, no added mass.
const TIP_HYDRO: &str =
    "[body.tip]\nadded_mass = [0, 0, 0, 0, 0, 0]\nquadratic_drag = [0, 0, 0, 0, 0, 0]\n";

#[test]
fn a_step_force_accelerates_the_girona_500_through_its_added_mass() {
    // the hydro file's added mass, diag(49, 49, 49) (UWSim): isotropic, in rapier's mass
    let xml = urdf(98.0, r#"<geometry><box size="1.5 1 1"/></geometry>"#);
    let hydro = format!(
        "[body.body]\nadded_mass = [49, 49, 49, 0, 0, 0]\nquadratic_drag = [0, 0, 0, 0, 0, 0]\n{TIP_HYDRO}"
    );
    assert_per_axis(&xml, &hydro, 98.0, [49.0, 49.0, 49.0]);
}

#[test]
fn a_step_force_accelerates_a_body_through_its_added_mass_on_each_axis() {
    // an anisotropic one from the hydro file: 10, 49 and 120 kg
    let xml = urdf(98.0, r#"<geometry><box size="1.5 1 1"/></geometry>"#);
    let hydro = format!(
        "[body.body]\nadded_mass = [10, 49, 120, 0, 0, 0]\nquadratic_drag = [0, 0, 0, 0, 0, 0]\n{TIP_HYDRO}"
    );
    assert_per_axis(&xml, &hydro, 98.0, [10.0, 49.0, 120.0]);
}

#[test]
fn a_cylinder_moves_along_its_axis_without_added_mass_and_across_it_with_the_water_it_displaces() {
    // r = 0.1 m, L = 0.6 m: ρ π r² L = 19.3 kg across the axis, none along it (the mean,
    // 12.9 kg on every axis, would be 64 % too much along it and 16 % too little across)
    let (r, l, mass) = (0.1, 0.6, 20.0);
    let m_w = Water::default().density * std::f64::consts::PI * r * r * l;
    let hydro = format!("[body.body]\nquadratic_drag = [0, 0, 0, 0, 0, 0]\n{TIP_HYDRO}");
    // along the body's z
    let xml = urdf(
        mass,
        &format!(r#"<geometry><cylinder radius="{r}" length="{l}"/></geometry>"#),
    );
    assert_per_axis(&xml, &hydro, mass, [m_w, m_w, 0.0]);
    // turned onto the body's x
    let xml = urdf(
        mass,
        &format!(
            r#"<origin xyz="0 0 0" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="{r}" length="{l}"/></geometry>"#
        ),
    );
    assert_per_axis(&xml, &hydro, mass, [0.0, m_w, m_w]);
}
