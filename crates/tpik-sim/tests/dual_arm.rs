//! `dual_arm_transport`, end to end: the two arms carry a box they both hold (a separate rigid
//! body fixed to both grasp links, a closed kinematic loop) to its drop-off pose, with the
//! closure constraint at the top of config/trident_dual.toml. And the other way round: with
//! the closure level taken out of the stack the payload's joints still bind the hands, and
//! the arms fight each other at their effort limits, so the figures the first test checks
//! are not there by construction.

mod common;

use std::path::{Path, PathBuf};

use tpik_sim::{Run, Scenario, SimError, Simulation};

const SCENARIO: &str = include_str!("../../../scenarios/dual_arm_transport.toml");
const STACK: &str = include_str!("../../../config/trident_dual.toml");

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn value(v: f64) -> toml::Value {
    toml::Value::Float(v)
}

fn vector(v: [f64; 3]) -> toml::Value {
    toml::Value::Array(v.iter().map(|x| value(*x)).collect())
}

/// The scenario as shipped, its files read from the repository, with `overrides`.
fn scenario(overrides: &[(String, toml::Value)]) -> Scenario {
    Scenario::parse(
        SCENARIO,
        "dual_arm_transport.toml",
        Some(root().join("scenarios")),
        overrides,
    )
    .unwrap()
}

fn run(s: Scenario) -> Result<Run, SimError> {
    Simulation::new(s)?
        .run(None, &mut |_| {})
        .map_err(|(e, _)| e)
}

/// A current of magnitude up to `max` in a direction set by the seed (as tests/scenarios.rs).
fn current(seed: u64, max: f64) -> [f64; 3] {
    let a = seed as f64 * 2.399_963;
    let m = max * (0.25 + 0.75 * ((seed * 37 % 50) as f64 / 49.0));
    [m * a.cos(), m * a.sin(), 0.0]
}

fn seeded(seed: u64, current: [f64; 3]) -> Vec<(String, toml::Value)> {
    vec![
        ("seed".to_string(), toml::Value::Integer(seed as i64)),
        ("current.mean".to_string(), vector(current)),
    ]
}

/// The stack without its closure level (the hands then move as the lower levels ask).
fn open_stack() -> PathBuf {
    let start = STACK.find("# (1) the closure constraint").unwrap();
    let end = STACK.find("# (2) joint limits").unwrap();
    let text = format!("{}{}", &STACK[..start], &STACK[end..]);
    assert!(!text.contains("type = \"closure\""));
    let path = Path::new(env!("CARGO_TARGET_TMPDIR")).join("trident_dual_open.toml");
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn the_payload_reaches_its_drop_off_pose_for_four_seeds_in_currents_up_to_0_1_m_s() {
    let cases: Vec<(u64, [f64; 3])> = vec![
        (0, [0.05, 0.05, 0.0]),
        (1, current(1, 0.1)),
        (4, current(4, 0.1)), // 0.099 m/s, towards -x
        (7, [0.0, -0.1, 0.0]),
    ];
    let results: Vec<_> = std::thread::scope(|s| {
        let handles: Vec<_> = cases
            .chunks(2)
            .map(|chunk| {
                s.spawn(move || {
                    chunk
                        .iter()
                        .map(|&(seed, c)| (seed, c, run(scenario(&seeded(seed, c)))))
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().unwrap())
            .collect()
    });
    for (seed, c, r) in results {
        let run = r.unwrap_or_else(|e| panic!("seed {seed}: {e}"));
        let s = &run.summary;
        let at = format!("seed {seed}, current {c:.3?}");
        assert!(
            s.success,
            "{at}: not transported ({:.4} m, {:.2}°, closure {:.2e} m)",
            s.final_error,
            s.final_angle_error.to_degrees(),
            s.max_closure_position.unwrap()
        );
        assert!(
            s.final_error <= 0.02,
            "{at}: payload {} m off",
            s.final_error
        );
        assert!(
            s.final_angle_error <= 2f64.to_radians(),
            "{at}: payload {}° off",
            s.final_angle_error.to_degrees()
        );
        assert!(
            s.max_closure_position.unwrap() <= 0.005,
            "{at}: the hands' relative pose drifted {} m",
            s.max_closure_position.unwrap()
        );
        assert!(
            s.max_grip_position.unwrap() <= 0.005,
            "{at}: the payload's joints gave {} m",
            s.max_grip_position.unwrap()
        );
        // the plant's joints stop at their limits: the limit task is judged by the margin it
        // keeps (0.034 rad measured; tests/scenarios.rs has the run without it)
        assert!(
            s.min_joint_margin >= 0.02,
            "{at}: a joint came within {} rad of its limit",
            s.min_joint_margin
        );
        let bound = run.manipulability_bound.unwrap();
        assert!(
            s.min_manipulability >= bound,
            "{at}: μ {} below {bound}",
            s.min_manipulability
        );
        let peaks = run.peak_torques();
        println!(
            "{at}: transported at {:.1} s, payload {:.1} mm / {:.2}°, closure ≤ {:.3} mm / {:.4}°, \
             payload joints ≤ {:.3} mm, min margin {:.3} rad, RTF {:.1}\n  peak torques [N m] {:.1?}, \
             largest {:.1} ({})",
            s.grasped_at.unwrap(),
            s.final_error * 1e3,
            s.final_angle_error.to_degrees(),
            s.max_closure_position.unwrap() * 1e3,
            s.max_closure_angle.unwrap().to_degrees(),
            s.max_grip_position.unwrap() * 1e3,
            s.min_joint_margin,
            s.real_time_factor,
            peaks,
            s.peak_torque.0,
            run.joint_names[s.peak_torque.1]
        );
        // the closure keeps the arms from fighting: no joint near its effort limit
        for ((p, (name, limit)), j) in peaks.iter().zip(effort()).zip(0..) {
            assert!(
                *p <= 0.5 * limit,
                "{at}: joint {j} ({name}) peaks at {p:.1} N m of {limit}"
            );
        }
    }
}

/// Every joint's name and effort limit, from the URDF.
fn effort() -> Vec<(String, f64)> {
    let plant = Simulation::new(scenario(&[])).unwrap();
    plant
        .plant()
        .robot
        .joints
        .iter()
        .map(|j| (j.name.clone(), j.effort))
        .collect()
}

#[test]
fn without_the_closure_task_the_arms_fight_the_payload_and_it_stalls() {
    let stack = open_stack();
    let short = |extra: Vec<(String, toml::Value)>| {
        let mut o = vec![("duration".to_string(), value(8.0))];
        o.extend(extra);
        run(scenario(&o)).unwrap()
    };
    let closed = short(vec![]);
    let open = short(vec![(
        "stack".to_string(),
        toml::Value::String(stack.display().to_string()),
    )]);
    let (c, o) = (&closed.summary, &open.summary);
    println!(
        "after 8 s, with the closure: payload {:.3} m off, peak torque {:.1} N m, closure {:.3} mm; \
         without: {:.3} m off, peak torque {:.1} N m ({}), closure {:.3} mm, payload joints {:.3} mm",
        c.final_error,
        c.peak_torque.0,
        c.max_closure_position.unwrap() * 1e3,
        o.final_error,
        o.peak_torque.0,
        open.joint_names[o.peak_torque.1],
        o.max_closure_position.unwrap() * 1e3,
        o.max_grip_position.unwrap() * 1e3
    );
    // the payload's joints bind: the hands cannot part, the payload follows both, whatever
    // the controller does; so the closure's evidence is what only the controller decides:
    // the relative twist of the hands y commands, and the wrench the arms then squeeze the
    // payload with
    assert!(o.max_closure_position.unwrap() <= 0.005 && o.max_grip_position.unwrap() <= 0.005);
    let (cv, cw) = (
        c.max_commanded_relative_speed.unwrap(),
        c.max_commanded_relative_rate.unwrap(),
    );
    let (ov, ow) = (
        o.max_commanded_relative_speed.unwrap(),
        o.max_commanded_relative_rate.unwrap(),
    );
    let (cf, cm) = (
        c.max_internal_force.unwrap(),
        c.max_internal_moment.unwrap(),
    );
    let (of, om) = (
        o.max_internal_force.unwrap(),
        o.max_internal_moment.unwrap(),
    );
    println!(
        "commanded relative twist: {cv:.2e} m/s, {cw:.2e} rad/s with the closure, {ov:.3} m/s, \
         {ow:.3} rad/s without; internal wrench: {cf:.1} N, {cm:.1} N m with, {of:.1} N, \
         {om:.1} N m without"
    );
    // with the closure y asks for no relative motion but the drift's correction (its gain
    // times at most 0.2 mm and 0.08°), and the arms carry the payload without squeezing it
    assert!(
        cv <= 1e-3 && cw <= 5e-3,
        "with the closure: {cv} m/s, {cw} rad/s"
    );
    assert!(
        cf <= 40.0 && cm <= 40.0,
        "with the closure: {cf} N, {cm} N m"
    );
    // without it each hand goes its own way and the arms fight through the payload
    assert!(
        ov >= 0.05 && ow >= 0.05,
        "without the closure: {ov} m/s, {ow} rad/s"
    );
    assert!(
        of >= 100.0 && of >= 5.0 * cf,
        "internal force {of} N against {cf} N"
    );
    // ... so the left hand's task pulls against the right arm: torques at the effort limits
    let limits = effort();
    let saturated = open
        .peak_torques()
        .iter()
        .zip(&limits)
        .filter(|(p, (_, l))| **p >= 0.95 * l)
        .count();
    assert!(
        saturated >= 1 && o.peak_torque.0 >= 3.0 * c.peak_torque.0,
        "without the closure: {saturated} joints at their limit, peak {} N m against {} N m",
        o.peak_torque.0,
        c.peak_torque.0
    );
    // and the payload barely moves
    assert!(
        o.final_error >= 2.0 * c.final_error,
        "without the closure the payload is {} m off, with it {} m",
        o.final_error,
        c.final_error
    );
}

#[test]
fn the_payload_joints_wrenches_obey_newtons_law() {
    // the two joints' forces on the payload and its weight in water accelerate the mass
    // rapier moves (true plus added): (m + m_a) a = f_a + f_b − m_w g ẑ (its drag at these
    // speeds is below 0.1 N), at every step of the first 0.4 s (the arms sag under the load,
    // then the controller lifts it), which fixes the sign, frame and units of the wrenches
    let s = scenario(&[]);
    let weight = s.payload.as_ref().unwrap().mass_in_water * 9.81;
    let mut sim = Simulation::new(s).unwrap();
    let velocity = |sim: &Simulation| {
        let p = sim.plant();
        let rb = p
            .physics
            .bodies
            .get(p.payload.as_ref().unwrap().handle)
            .unwrap();
        nalgebra::Vector3::new(rb.linvel().x, rb.linvel().y, rb.linvel().z)
    };
    let mass = sim.plant().payload.as_ref().unwrap().moved_mass;
    let dt = sim.plant().dt();
    let mut worst = 0.0f64;
    let mut v = velocity(&sim);
    for _ in 0..400 {
        sim.step().unwrap();
        let now = velocity(&sim);
        let [a, b] = sim.plant().payload_joint_wrenches().unwrap();
        let force = (a + b).fixed_rows::<3>(0) - nalgebra::Vector3::new(0.0, 0.0, weight);
        let residual = (mass * (now - v) / dt - force).norm();
        worst = worst.max(residual);
        v = now;
    }
    println!(
        "Newton's law on the payload: residual at most {worst:.3} N (weight in water {weight:.1} N)"
    );
    assert!(worst < 0.02 * weight, "residual {worst} N");
}

#[test]
fn the_start_holds_the_grasp_exactly_and_the_log_has_the_payload() {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("dual_arm_log");
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("dual.mcap");
    let sim = Simulation::new(scenario(&[("duration".into(), value(0.5))])).unwrap();
    // both hands on the payload at the start: its joints and the closure without error
    let p = sim.plant();
    assert_eq!(p.closure_violation(), Some((0.0, 0.0)));
    let (d, a) = p.grip_error().unwrap();
    assert!(
        d < 1e-12 && a < 1e-9,
        "grip error at the start {d:e} m, {a:e} rad"
    );
    // where the left hand holds it, as the scenario says
    let pose = p.payload_pose().unwrap();
    let vehicle = p.robot.pose(&p.physics, 0);
    let rel = vehicle.inverse() * pose;
    assert!(
        (rel.translation.vector - nalgebra::Vector3::new(1.15, 0.0, -1.15)).norm() < 1e-3,
        "the payload at {:?} in the vehicle's frame",
        rel.translation.vector
    );
    let run = sim.run(Some(&path), &mut |_| {}).unwrap();
    assert!(
        run.samples
            .iter()
            .all(|s| s.closure_position_error.is_finite())
    );
    let bytes = std::fs::read(&path).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let topics: Vec<&str> = summary
        .channels
        .values()
        .map(|c| c.topic.as_str())
        .collect();
    assert!(topics.contains(&"/tpik/closure"), "{topics:?}");
    let mut payload_in_scene = false;
    let mut closure = 0;
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let schema = m.channel.schema.as_ref().unwrap();
        let json = common::decode(&schema.name, &schema.data, &m.data);
        match m.channel.topic.as_str() {
            "/scene" => {
                payload_in_scene |= json["entities"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .any(|e| e["frame_id"] == "payload");
            }
            "/tf" => assert!(
                json["transforms"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .any(|t| t["child_frame_id"] == "payload")
            ),
            "/tpik/closure" => {
                closure += 1;
                assert!(json["position"].as_f64().unwrap() < 0.005, "{json}");
            }
            _ => {}
        }
    }
    assert!(payload_in_scene);
    assert_eq!(closure, run.samples.len());
}

#[test]
fn bad_payloads_are_named() {
    let err = |overrides: Vec<(String, toml::Value)>| match Scenario::parse(
        SCENARIO,
        "dual_arm_transport.toml",
        Some(root().join("scenarios")),
        &overrides,
    ) {
        Err(e) => e.to_string(),
        Ok(s) => Simulation::new(s).err().expect("an error").to_string(),
    };
    let text = |s: &str| toml::Value::String(s.into());
    let e = err(vec![("payload.mass".into(), value(3.0))]);
    assert!(e.contains("mass"), "{e}");
    let e = err(vec![("payload.size".into(), vector([0.3, 0.0, 0.2]))]);
    assert!(e.contains("payload.size"), "{e}");
    let e = err(vec![(
        "payload.held_by".into(),
        toml::Value::Array(vec![text("left_end_effector"), text("right_hand")]),
    )]);
    assert!(e.contains("right_hand") && e.contains("held_by"), "{e}");
    let e = err(vec![("goal.frame".into(), text("left_end_effector"))]);
    assert!(e.contains("goal.frame") && e.contains("payload"), "{e}");
    let e = err(vec![(
        "rapier.solver_iterations".into(),
        toml::Value::Integer(0),
    )]);
    assert!(e.contains("rapier.solver_iterations"), "{e}");
    // a transport goal needs a payload
    let trident = Scenario::load(
        "trident",
        &[
            ("goal.kind".into(), text("transport")),
            ("goal.angle_tolerance".into(), value(0.03)),
        ],
    )
    .unwrap_err()
    .to_string();
    assert!(trident.contains("payload"), "{trident}");
}
