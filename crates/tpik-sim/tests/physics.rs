//! The physics against closed forms: drag, buoyancy, restoring moments, thrusters.

use std::path::PathBuf;

use nalgebra::{Isometry3, Translation3, Unit, UnitQuaternion, Vector3, Vector6};
use tpik_sim::noise::Noise;
use tpik_sim::plant::Plant;
use tpik_sim::thrusters::{Thruster, Thrusters};
use tpik_sim::water::{Current, HydroFile, Water};

const MASS: f64 = 100.0;

/// A 100 kg box vehicle (diag(8, 8, 8) kg m²) carrying one light link.
const URDF: &str = r#"<?xml version="1.0"?>
<robot name="probe">
  <link name="vehicle">
    <inertial><origin xyz="0 0 0"/><mass value="100"/><inertia ixx="8" ixy="0" ixz="0" iyy="8" iyz="0" izz="8"/></inertial>
    <collision><geometry><box size="1 1 1"/></geometry></collision>
  </link>
  <link name="tip">
    <inertial><origin xyz="0 0 0.05"/><mass value="0.01"/><inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/></inertial>
    <collision><origin xyz="0 0 0.05"/><geometry><sphere radius="0.02"/></geometry></collision>
  </link>
  <joint name="j" type="revolute">
    <parent link="vehicle"/><child link="tip"/><origin xyz="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="10" velocity="1"/>
  </joint>
</robot>
"#;

/// Hydro parameters of the probe: the vehicle's as given, the tip without drag or added mass.
fn hydro(vehicle: &str) -> HydroFile {
    let text = format!(
        "[body.vehicle]\n{vehicle}\n[body.tip]\nadded_mass = [0, 0, 0, 0, 0, 0]\nquadratic_drag = [0, 0, 0, 0, 0, 0]\n"
    );
    HydroFile::parse(&text, "<test>").unwrap()
}

fn one_thruster(direction: Vector3<f64>) -> Thrusters {
    Thrusters::new(vec![Thruster {
        name: "t".into(),
        position: Vector3::zeros(),
        direction: Unit::new_normalize(direction),
        max_thrust: 1000.0,
        time_constant: 0.0,
    }])
    .unwrap()
}

fn probe(hydro: &HydroFile, thrusters: Thrusters, pose: Isometry3<f64>) -> Plant {
    Plant::builder(URDF, "probe.urdf")
        .hydrodynamics(hydro.clone())
        .thrusters(thrusters)
        .start(pose, &[0.0])
        .build()
        .unwrap()
}

/// The vehicle's own neutral volume (the tip is neutral by itself).
fn neutral_volume() -> f64 {
    MASS / Water::default().density
}

#[test]
fn terminal_velocity_under_constant_thrust_is_the_root_of_the_drag_law() {
    // F = D_l v + D_q v² with D_l = 20, D_q = 148 (surge): v = (−D_l + √(D_l² + 4 D_q F)) / 2 D_q
    let (dl, dq, f) = (20.0, 148.0, 100.0);
    let h = hydro(&format!(
        "volume = {}\nadded_mass = [49, 49, 49, 0, 0, 0]\nlinear_drag = [{dl}, 0, 0, 130, 130, 130]\nquadratic_drag = [{dq}, 148, 148, 180, 180, 180]",
        neutral_volume()
    ));
    let mut plant = probe(
        &h,
        one_thruster(Vector3::x()),
        Isometry3::translation(0.0, 0.0, 5.0),
    );
    let a = plant
        .thrusters
        .allocate(&Vector6::new(f, 0.0, 0.0, 0.0, 0.0, 0.0));
    assert!((a.wrench[0] - f).abs() < 1e-9);
    for _ in 0..20_000 {
        plant.step().unwrap();
    }
    let v = plant.robot.vehicle_velocity(&plant.physics).unwrap();
    let expected = (-dl + (dl * dl + 4.0 * dq * f).sqrt()) / (2.0 * dq);
    assert!(
        (v[0] - expected).abs() < 0.02 * expected,
        "surge {} vs {expected}",
        v[0]
    );
    assert!(v.rows(1, 5).norm() < 1e-4 * v[0], "no other motion: {v:?}");
}

/// The vehicle's velocity relative to a current `current` (world = body axes) over 20 s,
/// unpowered, from rest, sampled every second: (t, v_r).
fn drift_in(current: Vector3<f64>, vehicle: &str) -> Vec<(f64, Vector6<f64>)> {
    let mut plant = Plant::builder(URDF, "probe.urdf")
        .hydrodynamics(hydro(vehicle))
        .thrusters(one_thruster(Vector3::x()))
        .current(Current::new(current, 0.0, 1.0, Noise::new(0, 0)))
        .start(Isometry3::translation(0.0, 0.0, 5.0), &[0.0])
        .build()
        .unwrap();
    let mut out = Vec::new();
    for s in 1..=20_000 {
        plant.step().unwrap();
        if s % 1000 == 0 {
            let v = plant.robot.vehicle_velocity(&plant.physics).unwrap();
            let mut vr = v;
            for i in 0..3 {
                vr[i] -= current[i];
            }
            out.push((plant.time(), vr));
        }
    }
    out
}

#[test]
fn an_unpowered_body_takes_up_the_current_with_the_drag_laws_time_constant() {
    // (m + m_a,i) v̇_r = −(D_l + D_q |v_r|) v_r along the current, from v_r(0) = −c:
    // quadratic: v_r(t) = v_r0 / (1 + k |v_r0| t), k = D_q / (m + m_a,i);
    // linear: v_r(t) = v_r0 e^{−t/τ}, τ = (m + m_a,i) / D_l.
    // The added mass differs per axis (30, 49, 80 kg): the mean (53 kg) would be 10-20 % off.
    // The step integrates the drag explicitly (Euler, h = 1 ms), which deviates from the
    // closed form by, to first order, h k |v_r| ln(1 + k |v_r0| t) (quadratic) and
    // h t / 2τ² (linear) of v_r: the test allows 1.5 times that.
    let h = 1e-3;
    let m = MASS + 0.01;
    let (dq, dl, c) = (148.0, 20.0, 0.3);
    let volume = neutral_volume();
    let rest = "[0, 0, 0, 0, 0, 0]";
    // quadratic drag in surge, a current along x
    let drift = drift_in(
        Vector3::new(c, 0.0, 0.0),
        &format!(
            "volume = {volume}\nadded_mass = [30, 49, 80, 0, 0, 0]\nlinear_drag = {rest}\nquadratic_drag = [{dq}, 0, 0, 0, 0, 0]"
        ),
    );
    let k = dq / (m + 30.0);
    for (t, vr) in &drift {
        let expected = -c / (1.0 + k * c * t);
        let euler = h * k * expected.abs() * (1.0 + k * c * t).ln();
        let error = (vr[0] - expected) / expected;
        assert!(
            error.abs() < 1.5 * euler + 1e-9,
            "t = {t}: v_r {} vs {expected} (relative {error:.2e}, Euler's {euler:.2e})",
            vr[0]
        );
        // off the current's axis: only what the tip's 10 g, 5 cm off the vehicle's centre,
        // turns the drag into (a pitch of 1e-4 rad in 20 s)
        assert!(vr.rows(1, 5).norm() < 1e-3 * c, "t = {t}: {vr:?}");
    }
    // linear drag in sway, a current along y
    let drift = drift_in(
        Vector3::new(0.0, c, 0.0),
        &format!(
            "volume = {volume}\nadded_mass = [30, 49, 80, 0, 0, 0]\nlinear_drag = [0, {dl}, 0, 0, 0, 0]\nquadratic_drag = {rest}"
        ),
    );
    let tau = (m + 49.0) / dl;
    for (t, vr) in &drift {
        let expected = -c * (-t / tau).exp();
        let euler = h * t / (2.0 * tau * tau);
        let error = (vr[1] - expected) / expected;
        assert!(
            error.abs() < 1.5 * euler + 1e-9,
            "t = {t}: v_r {} vs {expected} (relative {error:.2e}, Euler's {euler:.2e})",
            vr[1]
        );
        assert!(
            vr[0].abs() + vr.rows(2, 4).norm() < 1e-3 * c,
            "t = {t}: {vr:?}"
        );
    }
}

#[test]
fn a_neutrally_buoyant_robot_stays_put() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let urdf = root.join("urdf/trident.urdf");
    let hydro = HydroFile::load(&root.join("urdf/trident.hydro.toml")).unwrap();
    let start = Isometry3::from_parts(
        Translation3::new(1.0, 2.0, 3.0),
        UnitQuaternion::from_euler_angles(0.0, 0.0, 0.4),
    );
    let q = [0.0, 0.5, 0.0, 1.2, 0.0, -0.6, 0.0];
    let mut plant = Plant::from_urdf(&urdf)
        .unwrap()
        .hydrodynamics(hydro)
        .start(start, &q)
        .seafloor(None)
        .build()
        .unwrap();
    let before: Vec<Isometry3<f64>> = (0..plant.robot.bodies.len())
        .map(|b| plant.robot.pose(&plant.physics, b))
        .collect();
    for _ in 0..10_000 {
        plant.step().unwrap();
    }
    for (b, p0) in before.iter().enumerate() {
        let p = plant.robot.pose(&plant.physics, b);
        let d = (p.translation.vector - p0.translation.vector).norm();
        assert!(
            d < 1e-6,
            "body {} moved {d} m in 10 s",
            plant.robot.bodies[b].name
        );
    }
}

#[test]
fn a_positively_buoyant_vehicle_rises_at_its_terminal_speed() {
    // net lift (ρV − m) g against D_q,heave w²
    let volume = 1.1 * neutral_volume();
    let dq = 148.0;
    let h = hydro(&format!(
        "volume = {volume}\nadded_mass = [49, 49, 49, 0, 0, 0]\nlinear_drag = [0, 0, 0, 130, 130, 130]\nquadratic_drag = [148, 148, {dq}, 180, 180, 180]"
    ));
    let mut plant = probe(
        &h,
        one_thruster(Vector3::x()),
        Isometry3::translation(0.0, 0.0, 5.0),
    );
    for _ in 0..20_000 {
        plant.step().unwrap();
    }
    let water = Water::default();
    let lift = (water.density * volume - MASS) * water.gravity;
    let expected = (lift / dq).sqrt();
    let v = plant.robot.vehicle_velocity(&plant.physics).unwrap();
    assert!(
        (v[2] - expected).abs() < 0.02 * expected,
        "heave {} vs {expected}",
        v[2]
    );
}

/// Roll angle of the vehicle.
fn roll(plant: &Plant) -> f64 {
    plant
        .robot
        .pose(&plant.physics, 0)
        .rotation
        .euler_angles()
        .0
}

#[test]
fn a_free_roll_oscillation_decays_as_the_linear_oscillator() {
    // the centre of buoyancy 5 cm above the centre of gravity: k = m g z_B, I φ̈ + D_l φ̇ + k φ = 0
    let (zb, dl, inertia) = (0.05, 5.0, 8.0);
    let h = hydro(&format!(
        "volume = {}\ncentre_of_buoyancy = [0, 0, {zb}]\nadded_mass = [0, 0, 0, 0, 0, 0]\nlinear_drag = [0, 0, 0, {dl}, 0, 0]\nquadratic_drag = [0, 0, 0, 0, 0, 0]",
        neutral_volume()
    ));
    let start = Isometry3::from_parts(
        Translation3::new(0.0, 0.0, 5.0),
        UnitQuaternion::from_euler_angles(0.05, 0.0, 0.0),
    );
    let mut plant = probe(&h, one_thruster(Vector3::x()), start);
    let water = Water::default();
    let k = water.density * neutral_volume() * water.gravity * zb;
    let wn = (k / inertia).sqrt();
    let zeta = dl / (2.0 * (k * inertia).sqrt());
    let period = 2.0 * std::f64::consts::PI / (wn * (1.0 - zeta * zeta).sqrt());
    let decrement = 2.0 * std::f64::consts::PI * zeta / (1.0 - zeta * zeta).sqrt();
    // peaks of |φ| (one every half period) and their times
    let mut peaks: Vec<(f64, f64)> = Vec::new();
    let (mut prev, mut prev2) = (roll(&plant), roll(&plant));
    for _ in 0..12_000 {
        plant.step().unwrap();
        let r = roll(&plant);
        if prev.abs() > r.abs() && prev.abs() > prev2.abs() && prev.abs() > 1e-4 {
            peaks.push((plant.time(), prev));
        }
        (prev2, prev) = (prev, r);
    }
    assert!(peaks.len() >= 6, "oscillates: {peaks:?}");
    let half_periods: Vec<f64> = peaks.windows(2).map(|w| w[1].0 - w[0].0).collect();
    let measured_period = 2.0 * half_periods.iter().sum::<f64>() / half_periods.len() as f64;
    assert!(
        (measured_period - period).abs() < 0.02 * period,
        "period {measured_period} vs {period}"
    );
    // successive peaks alternate in sign; every two, the amplitude falls by e^{−δ}
    for w in peaks.windows(3) {
        assert!(w[0].1 * w[1].1 < 0.0);
        let d = (w[0].1 / w[2].1).ln();
        assert!(
            (d - decrement).abs() < 0.02 * decrement,
            "decrement {d} vs {decrement}"
        );
    }
}

#[test]
fn the_allocation_reproduces_every_wrench_within_saturation() {
    let mut t = Thrusters::girona500();
    assert_eq!(
        t.rank(),
        5,
        "the Girona 500 actuates 5 directions (not roll)"
    );
    let b = t.matrix().clone();
    for case in 0..200 {
        let c = case as f64;
        // a wrench the thrusters can produce within their limits
        let u = nalgebra::DVector::from_fn(5, |i, _| 150.0 * ((i as f64) * 2.3 + c * 0.7).sin());
        let tau = &b * &u;
        let tau = Vector6::from_column_slice(tau.as_slice());
        let a = t.allocate(&tau);
        assert!(a.scale == 1.0);
        assert!(
            (a.wrench - tau).norm() < 1e-9 * tau.norm().max(1.0),
            "{:?} vs {:?}",
            a.wrench,
            tau
        );
        assert!(t.commands().iter().all(|x| x.abs() <= 154.0));
        // ten times larger: saturated, same direction, one thruster at its limit
        let a = t.allocate(&(tau * 10.0));
        let largest = t.commands().amax();
        if a.scale < 1.0 {
            assert!((largest - t.thrusters()[0].max_thrust).abs() < 1e-9);
            assert!((a.wrench.normalize() - tau.normalize()).norm() < 1e-9);
        }
    }
    // roll is not actuated: the allocation gives the least-squares wrench, no roll
    let a = t.allocate(&Vector6::new(0.0, 0.0, 0.0, 10.0, 0.0, 0.0));
    assert!(a.wrench[3].abs() < 1.0);
}

#[test]
fn a_thrust_follows_its_command_with_its_time_constant() {
    let mut t = Thrusters::girona500();
    t.allocate(&Vector6::new(100.0, 0.0, 0.0, 0.0, 0.0, 0.0));
    let command = t.commands()[0];
    let dt = 1e-3;
    for _ in 0..200 {
        t.step(dt);
    }
    // after τ = 0.2 s: 1 − e⁻¹
    let expected = command * (1.0 - (-1.0f64).exp());
    assert!((t.thrusts()[0] - expected).abs() < 1e-9 * command.abs());
    assert!((t.wrench()[0] - 100.0 * (1.0 - (-1.0f64).exp())).abs() < 1e-6);
}

#[test]
fn bad_thrusters_and_hydrodynamics_are_named() {
    let e = Thrusters::new(vec![Thruster {
        name: "aft".into(),
        position: Vector3::new(f64::NAN, 0.0, 0.0),
        direction: Vector3::x_axis(),
        max_thrust: 10.0,
        time_constant: 0.1,
    }])
    .unwrap_err()
    .to_string();
    assert!(e.contains("thruster \"aft\" position"), "{e}");
    let e = HydroFile::parse("[body.vehicle]\nvolum = 1.0\n", "side.toml")
        .unwrap_err()
        .to_string();
    assert!(e.contains("side.toml") && e.contains("volum"), "{e}");
    let h = HydroFile::parse(
        "[body.vehicle]\nlinear_drag = [0, 0, -1, 0, 0, 0]\n",
        "side.toml",
    )
    .unwrap();
    let e = Plant::builder(URDF, "probe2.urdf")
        .hydrodynamics(h.clone())
        .thrusters(one_thruster(Vector3::x()))
        .build()
        .err()
        .unwrap()
        .to_string();
    assert!(
        e.contains("body \"vehicle\"") && e.contains("linear_drag"),
        "{e}"
    );
    let h = HydroFile::parse("[body.wrist]\nvolume = 1.0\n", "side.toml").unwrap();
    let e = Plant::builder(URDF, "probe3.urdf")
        .hydrodynamics(h.clone())
        .thrusters(one_thruster(Vector3::x()))
        .build()
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("wrist") && e.contains("no such body"), "{e}");
}

#[test]
fn a_urdf_without_inertias_is_refused_by_name() {
    let no_inertia = URDF.replace(
        r#"<inertial><origin xyz="0 0 0.05"/><mass value="0.01"/><inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/></inertial>"#,
        "",
    );
    assert_ne!(no_inertia, URDF);
    let e = Plant::builder(&no_inertia, "no_inertia.urdf")
        .build()
        .err()
        .unwrap()
        .to_string();
    assert!(
        e.contains("link \"tip\"") && e.contains("joint \"j\"") && e.contains("no mass"),
        "{e}"
    );
}
