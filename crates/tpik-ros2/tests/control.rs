//! The node's control step without a bus: what reaches the controller, what is kept out,
//! the watchdog, recovery, actions, the diagnostics, and no allocation. The reference
//! commands are tpik-core's controller stepped directly on the same inputs (the same
//! library: what is checked is the gate's mapping, the frames and the watchdog, not the
//! controller).

use std::time::{Duration, Instant};

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion};

use tpik_core::dynamic::{self, AnyController};
use tpik_ros2::control::{Control, Reason, Settings};
use tpik_ros2::frames::Frames;
use tpik_ros2::inputs::{Fault, Input, Rejection};
use tpik_ros2::msg::geometry_msgs::{Pose, PoseStamped, Quaternion, Twist, Vector3};
use tpik_ros2::msg::nav_msgs::Odometry;
use tpik_ros2::msg::sensor_msgs::JointState;
use tpik_ros2::msg::{Header, Time};

#[global_allocator]
static ALLOCATOR: tpik_rt::alloc::Counting = tpik_rt::alloc::Counting;

mod common;
use common::{JOINTS, STACK, URDF};
const Q: [f64; 7] = [0.1, 0.5, -0.05, 1.2, 0.02, -0.6, 0.3];
const TWIST: [f64; 6] = [0.05, -0.02, 0.01, 0.003, -0.004, 0.02];

fn control(settings: Settings) -> Control {
    let (robot, names) = dynamic::load(URDF).unwrap();
    let stack = tpik_core::config::load(STACK).unwrap();
    Control::new(&*robot, &names, &stack, STACK, settings).unwrap()
}

fn reference() -> Box<dyn AnyController> {
    let (robot, names) = dynamic::load(URDF).unwrap();
    let stack = tpik_core::config::load(STACK).unwrap();
    robot.controller(&stack, &names, STACK).unwrap()
}

fn stamp(t: f64) -> Time {
    Time::from_seconds(t)
}

fn vehicle_pose() -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(-2.6, 1.5, 3.0),
        UnitQuaternion::from_euler_angles(0.02, -0.03, -0.5232),
    )
}

fn object_pose() -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(0.1, -0.05, 0.15),
        UnitQuaternion::from_euler_angles(0.0, 0.0, 0.5),
    )
}

fn quaternion(q: &UnitQuaternion<f64>) -> Quaternion {
    Quaternion::from_xyzw([q.i, q.j, q.k, q.w])
}

fn pose(p: &Isometry3<f64>) -> Pose {
    let t = p.translation.vector;
    Pose {
        position: Vector3 {
            x: t.x,
            y: t.y,
            z: t.z,
        },
        orientation: quaternion(&p.rotation),
    }
}

/// The joints in another order than the model's, with a joint the model does not have.
fn joint_state(t: f64, q: &[f64; 7]) -> JointState {
    let order = [3, 0, 6, 1, 5, 2, 4];
    let mut name: Vec<String> = order.iter().map(|&i| JOINTS[i].to_string()).collect();
    let mut position: Vec<f64> = order.iter().map(|&i| q[i]).collect();
    name.insert(2, "gripper_finger".into());
    position.insert(2, 0.01);
    JointState {
        header: Header {
            stamp: stamp(t),
            frame_id: String::new(),
        },
        velocity: vec![0.0; name.len()],
        effort: Vec::new(),
        name,
        position,
    }
}

fn odometry(t: f64, p: &Isometry3<f64>, twist: [f64; 6]) -> Odometry {
    let mut m = Odometry {
        header: Header {
            stamp: stamp(t),
            frame_id: "world".into(),
        },
        child_frame_id: "vehicle".into(),
        ..Default::default()
    };
    m.pose.pose = pose(p);
    m.twist.twist = Twist::from_array(twist);
    m
}

fn object(t: f64, p: &Isometry3<f64>) -> PoseStamped {
    PoseStamped {
        header: Header {
            stamp: stamp(t),
            frame_id: "world".into(),
        },
        pose: pose(p),
    }
}

/// Feeds one good set of inputs at `t` (simulated) and `now` (the node's clock).
fn feed(c: &mut Control, t: f64, now: Instant) {
    c.odometry(&odometry(t, &vehicle_pose(), TWIST), now)
        .unwrap();
    c.object_pose(&object(t - 0.1, &object_pose()), now)
        .unwrap();
    c.joint_state(&joint_state(t, &Q), now).unwrap();
}

fn commands(c: &Control) -> (Vec<f64>, [f64; 6]) {
    let cmd = c.commands();
    (cmd.joints.data.clone(), cmd.vehicle.twist.to_array())
}

#[test]
fn the_command_is_the_controllers_step_on_the_inputs_to_the_bit() {
    let mut c = control(Settings::default());
    let mut r = reference();
    let t0 = Instant::now();
    for k in 0..20 {
        let t = 10.0 + 0.01 * k as f64;
        let now = t0 + Duration::from_millis(10 * k);
        let q: [f64; 7] = std::array::from_fn(|i| Q[i] + 0.01 * k as f64 * (i as f64 - 3.0));
        c.odometry(&odometry(t, &vehicle_pose(), TWIST), now)
            .unwrap();
        c.object_pose(&object(t - 0.1, &object_pose()), now)
            .unwrap();
        c.joint_state(&joint_state(t, &q), now).unwrap();
        c.cycle(now);
        assert_eq!(c.reason(), Reason::Ok);
        let mut y = [0.0; 13];
        let time = stamp(t).seconds();
        let info = r
            .step(&q, vehicle_pose(), object_pose(), Some(TWIST), time, &mut y)
            .unwrap();
        let (joints, twist) = commands(&c);
        assert_eq!(joints, y[..7].to_vec(), "step {k}");
        assert_eq!(twist, info.vehicle_reference, "step {k}");
        assert_eq!(c.commands().vehicle.header.stamp, stamp(t));
        assert_eq!(c.commands().vehicle.header.frame_id, "vehicle");
        assert!(joints.iter().any(|v| *v != 0.0));
    }
    assert_eq!(c.counters().steps, 20);
    assert_eq!(c.gate().book.counters(Input::JointStates).extra_joints, 20);
}

/// `C R D` (vehicle) and `C R` (object) by matrices: an independent statement of NED/FRD.
fn to_ned(p: &Isometry3<f64>, vehicle: bool) -> Isometry3<f64> {
    let c = Matrix3::new(0.0, 1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, -1.0);
    let d = Matrix3::new(1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0);
    let r = p.rotation.to_rotation_matrix().into_inner();
    let r = if vehicle { c * r * d } else { c * r };
    Isometry3::from_parts(
        Translation3::from(c * p.translation.vector),
        UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r)),
    )
}

#[test]
fn ned_inputs_give_the_enu_command_in_frd() {
    let mut enu = control(Settings::default());
    let mut ned = control(Settings {
        frames: Frames::Ned,
        world_frame: "world_ned".into(),
        vehicle_frame: Some("vehicle".into()),
        ..Settings::default()
    });
    let t0 = Instant::now();
    feed(&mut enu, 5.0, t0);
    let frd = [
        TWIST[0], -TWIST[1], -TWIST[2], TWIST[3], -TWIST[4], -TWIST[5],
    ];
    let mut o = odometry(5.0, &to_ned(&vehicle_pose(), true), frd);
    o.header.frame_id = "world_ned".into();
    ned.odometry(&o, t0).unwrap();
    let mut b = object(4.9, &to_ned(&object_pose(), false));
    b.header.frame_id = "world_ned".into();
    ned.object_pose(&b, t0).unwrap();
    ned.joint_state(&joint_state(5.0, &Q), t0).unwrap();
    enu.cycle(t0);
    ned.cycle(t0);
    assert_eq!(ned.reason(), Reason::Ok);
    let (je, te) = commands(&enu);
    let (jn, tn) = commands(&ned);
    for (a, b) in je.iter().zip(&jn) {
        assert!((a - b).abs() < 1e-12, "{je:?} vs {jn:?}");
    }
    let flip = [1.0, -1.0, -1.0, 1.0, -1.0, -1.0];
    for i in 0..6 {
        assert!((te[i] * flip[i] - tn[i]).abs() < 1e-12, "{te:?} vs {tn:?}");
    }
    assert!(tn.iter().any(|v| v.abs() > 1e-3));
}

#[test]
fn it_waits_for_every_input_in_turn() {
    let mut c = control(Settings::default());
    let t0 = Instant::now();
    c.cycle(t0);
    assert_eq!(c.reason(), Reason::Waiting(Input::JointStates));
    c.joint_state(&joint_state(1.0, &Q), t0).unwrap();
    c.cycle(t0);
    assert_eq!(c.reason(), Reason::Waiting(Input::Odometry));
    c.odometry(&odometry(1.0, &vehicle_pose(), TWIST), t0)
        .unwrap();
    c.cycle(t0);
    assert_eq!(c.reason(), Reason::Waiting(Input::ObjectPose));
    assert!(c.commands().joints.data.iter().all(|v| *v == 0.0));
    c.object_pose(&object(1.0, &object_pose()), t0).unwrap();
    c.cycle(t0);
    assert_eq!(c.reason(), Reason::Ok);
    assert_eq!(c.counters().zero_waiting, 3);
}

/// A message made bad one way, and the rejection it must give.
type Spoil = (&'static str, Input, Fault, Box<dyn Fn(f64) -> Message>);

enum Message {
    Joints(JointState),
    Odometry(Box<Odometry>),
    Object(PoseStamped),
}

fn spoiled() -> Vec<Spoil> {
    let js = |f: fn(&mut JointState)| -> Box<dyn Fn(f64) -> Message> {
        Box::new(move |t| {
            let mut m = joint_state(t, &Q);
            f(&mut m);
            Message::Joints(m)
        })
    };
    let od = |f: fn(&mut Odometry)| -> Box<dyn Fn(f64) -> Message> {
        Box::new(move |t| {
            let mut m = odometry(t, &vehicle_pose(), TWIST);
            f(&mut m);
            Message::Odometry(Box::new(m))
        })
    };
    let ob = |f: fn(&mut PoseStamped)| -> Box<dyn Fn(f64) -> Message> {
        Box::new(move |t| {
            let mut m = object(t, &object_pose());
            f(&mut m);
            Message::Object(m)
        })
    };
    use Fault::*;
    let (j, o, b) = (Input::JointStates, Input::Odometry, Input::ObjectPose);
    vec![
        (
            "NaN position",
            j,
            NonFinite,
            js(|m| m.position[4] = f64::NAN),
        ),
        (
            "infinite position",
            j,
            NonFinite,
            js(|m| m.position[0] = f64::INFINITY),
        ),
        (
            "short positions",
            j,
            Length,
            js(|m| {
                m.position.pop();
            }),
        ),
        ("long velocities", j, Length, js(|m| m.velocity.push(0.0))),
        ("short efforts", j, Length, js(|m| m.effort = vec![0.0; 3])),
        (
            "missing joint",
            j,
            MissingJoint,
            js(|m| {
                m.name.remove(0);
                m.position.remove(0);
                m.velocity.remove(0);
            }),
        ),
        (
            "unknown joints",
            j,
            UnknownJoints,
            js(|m| {
                m.name = vec!["finger".into()];
                m.position = vec![0.0];
                m.velocity.clear();
            }),
        ),
        (
            "a joint twice",
            j,
            DuplicateJoint,
            js(|m| m.name[1] = m.name[0].clone()),
        ),
        (
            "stamp backwards",
            j,
            StampBackwards,
            js(|m| m.header.stamp.sec -= 1),
        ),
        (
            "nanoseconds of 10^9",
            j,
            BadStamp,
            js(|m| m.header.stamp.nanosec = 1_000_000_000),
        ),
        (
            "world frame",
            o,
            WrongFrame,
            od(|m| m.header.frame_id = "map".into()),
        ),
        (
            "child frame",
            o,
            WrongFrame,
            od(|m| m.child_frame_id = "base_link".into()),
        ),
        (
            "NaN twist",
            o,
            NonFinite,
            od(|m| m.twist.twist.angular.z = f64::NAN),
        ),
        (
            "NaN position",
            o,
            NonFinite,
            od(|m| m.pose.pose.position.y = f64::NAN),
        ),
        (
            "NaN orientation",
            o,
            NonFinite,
            od(|m| m.pose.pose.orientation.w = f64::NAN),
        ),
        (
            "non-unit quaternion",
            o,
            NotUnit,
            od(|m| m.pose.pose.orientation.w *= 1.01),
        ),
        (
            "zero quaternion",
            o,
            NotUnit,
            od(|m| m.pose.pose.orientation = Quaternion::from_xyzw([0.0; 4])),
        ),
        (
            "stamp backwards",
            o,
            StampBackwards,
            od(|m| m.header.stamp.nanosec = 0),
        ),
        (
            "world frame",
            b,
            WrongFrame,
            ob(|m| m.header.frame_id = "camera".into()),
        ),
        (
            "NaN position",
            b,
            NonFinite,
            ob(|m| m.pose.position.x = f64::NAN),
        ),
        (
            "non-unit quaternion",
            b,
            NotUnit,
            ob(|m| m.pose.orientation.x += 0.1),
        ),
        (
            "stamp backwards",
            b,
            StampBackwards,
            ob(|m| m.header.stamp.sec -= 5),
        ),
    ]
}

#[test]
fn every_bad_message_is_kept_out_counted_named_and_the_node_recovers() {
    for (what, input, fault, make) in spoiled() {
        let mut c = control(Settings::default());
        let t0 = Instant::now();
        feed(&mut c, 20.5, t0);
        c.cycle(t0);
        assert_eq!(c.reason(), Reason::Ok, "{what}");
        let before = commands(&c);
        let q_before = c.gate().q.clone();
        let vehicle_before = c.gate().vehicle;
        let now = t0 + Duration::from_millis(10);
        let r = match make(20.51) {
            Message::Joints(m) => c.joint_state(&m, now),
            Message::Odometry(m) => c.odometry(&m, now),
            Message::Object(m) => c.object_pose(&m, now),
        };
        assert_eq!(r, Err(Rejection { input, fault }), "{what}");
        assert_eq!(
            c.gate().q,
            q_before,
            "{what}: the gate kept something of it"
        );
        assert_eq!(c.gate().vehicle, vehicle_before, "{what}");
        c.cycle(now);
        assert_eq!(
            c.reason(),
            Reason::Refused(Rejection { input, fault }),
            "{what}"
        );
        let (j, t) = commands(&c);
        assert!(
            j.iter().all(|v| *v == 0.0) && t.iter().all(|v| *v == 0.0),
            "{what}: not zero"
        );
        let k = c.gate().book.counters(input);
        assert_eq!(k.rejected[fault as usize], 1, "{what}");
        assert_eq!(k.rejected_total(), 1, "{what}");
        let d = &c.commands().diagnostics.status[0];
        assert_eq!(d.level, 2, "{what}");
        assert!(
            d.message.starts_with(&format!("zero: {}: ", input.name())),
            "{what}: {}",
            d.message
        );
        let value = |key: &str| {
            d.values
                .iter()
                .find(|kv| kv.key == key)
                .map(|kv| kv.value.clone())
                .unwrap()
        };
        assert_eq!(
            value("refused"),
            format!("{}.{}", input.name(), fault.name()),
            "{what}"
        );
        assert_eq!(
            value(&format!("{}.rejected.{}", input.name(), fault.name())),
            "1",
            "{what}"
        );
        // a second cycle with nothing new: still zero (the newest word was bad)
        c.cycle(now + Duration::from_millis(10));
        assert_eq!(
            c.reason(),
            Reason::Refused(Rejection { input, fault }),
            "{what}"
        );
        // good inputs again: the same command as before the bad one
        let later = t0 + Duration::from_millis(30);
        feed(&mut c, 20.5, later);
        c.cycle(later);
        assert_eq!(c.reason(), Reason::Ok, "{what}: no recovery");
        assert_eq!(commands(&c), before, "{what}");
        assert_eq!(c.counters().zero_refused, 2, "{what}");
    }
}

#[test]
fn the_message_names_what_was_wrong() {
    let mut c = control(Settings::default());
    let t0 = Instant::now();
    let mut m = joint_state(1.0, &Q);
    let i = m.name.iter().position(|n| n == "elbow").unwrap();
    m.name.remove(i);
    m.position.remove(i);
    m.velocity.remove(i);
    assert!(c.joint_state(&m, t0).is_err());
    assert_eq!(
        c.gate().book.detail.as_str(),
        "joint_states: the model's joint \"elbow\" is missing"
    );
    assert!(c.joint_state(&m, t0).is_err());
    c.joint_state(&joint_state(1.0, &Q), t0).unwrap();
    let k = c.gate().book.counters(Input::JointStates);
    assert_eq!((k.received, k.accepted, k.rejected_total()), (3, 1, 2));
    let mut o = odometry(1.0, &vehicle_pose(), TWIST);
    o.child_frame_id = "base_link".into();
    assert!(c.odometry(&o, t0).is_err());
    assert_eq!(
        c.gate().book.detail.as_str(),
        "odometry: child_frame_id is \"base_link\", expected \"vehicle\""
    );
}

#[test]
fn stale_inputs_zero_the_command_until_fresh_ones_come() {
    let timeout = Duration::from_millis(100);
    let settings = Settings {
        input_timeout: timeout,
        max_object_age: 1.0,
        ..Settings::default()
    };
    let t0 = Instant::now();
    // joint states stop: stale after the timeout, not before
    let mut c = control(settings.clone());
    feed(&mut c, 3.0, t0);
    c.cycle(t0 + timeout);
    assert_eq!(c.reason(), Reason::Ok);
    c.cycle(t0 + timeout + Duration::from_millis(1));
    assert_eq!(c.reason(), Reason::Stale(Input::JointStates));
    assert!(c.commands().joints.data.iter().all(|v| *v == 0.0));
    let t1 = t0 + Duration::from_secs(1);
    feed(&mut c, 3.5, t1);
    c.cycle(t1);
    assert_eq!(c.reason(), Reason::Ok);
    // odometry stops
    let t2 = t1 + Duration::from_millis(50);
    c.joint_state(&joint_state(3.6, &Q), t2).unwrap();
    c.object_pose(&object(3.6, &object_pose()), t2).unwrap();
    c.cycle(t1 + timeout + Duration::from_millis(1));
    assert_eq!(c.reason(), Reason::Stale(Input::Odometry));
    // the object's pose too old on the robot's clock, however fresh its arrival
    let mut c = control(settings);
    c.odometry(&odometry(9.0, &vehicle_pose(), TWIST), t0)
        .unwrap();
    c.object_pose(&object(8.0, &object_pose()), t0).unwrap();
    c.joint_state(&joint_state(9.0, &Q), t0).unwrap();
    c.cycle(t0);
    assert_eq!(
        c.reason(),
        Reason::Ok,
        "an age of exactly the bound is allowed"
    );
    c.joint_state(&joint_state(9.01, &Q), t0).unwrap();
    c.cycle(t0);
    assert_eq!(c.reason(), Reason::ObjectStale);
    c.object_pose(&object(8.5, &object_pose()), t0).unwrap();
    c.cycle(t0);
    assert_eq!(c.reason(), Reason::Ok);
    assert_eq!(c.counters().zero_object_stale, 1);
}

#[test]
fn nothing_new_holds_the_last_command() {
    let mut c = control(Settings::default());
    let t0 = Instant::now();
    feed(&mut c, 2.0, t0);
    c.cycle(t0);
    let first = commands(&c);
    c.cycle(t0 + Duration::from_millis(10));
    assert_eq!(commands(&c), first);
    assert_eq!((c.counters().steps, c.counters().held), (1, 1));
}

#[test]
fn actions_switch_at_the_next_steps_stamp_with_the_librarys_transition() {
    let mut c = control(Settings {
        action: Some("grasp".into()),
        ..Settings::default()
    });
    let mut r = reference();
    let t0 = Instant::now();
    let mut y = [0.0; 13];
    for k in 0..5 {
        let t = 30.0 + 0.5 * k as f64;
        let now = t0 + Duration::from_millis(10 * k);
        feed(&mut c, t, now);
        c.cycle(now);
        if k == 0 {
            r.set_action(0, stamp(t).seconds()).unwrap();
        }
        let info = r
            .step(
                &Q,
                vehicle_pose(),
                object_pose(),
                Some(TWIST),
                stamp(t).seconds(),
                &mut y,
            )
            .unwrap();
        assert_eq!(c.commands().joints.data, y[..7].to_vec(), "step {k}");
        assert_eq!(
            c.commands().vehicle.twist.to_array(),
            info.vehicle_reference
        );
    }
    assert_eq!(c.action(), Some(0));
    // the end-effector level is fading in: its activation grows over the 2 s transition
    let e = c.request_action("inspect").unwrap_err().to_string();
    assert_eq!(e, "no action \"inspect\" (the stack has: grasp)");
    assert_eq!(c.counters().unknown_actions, 1);
    assert!(c.request_action("grasp").is_ok());
    let t = 40.0;
    feed(&mut c, t, t0 + Duration::from_millis(100));
    c.cycle(t0 + Duration::from_millis(100));
    assert_eq!(c.counters().actions, 2);
    let unknown = Control::new(
        &*dynamic::load(URDF).unwrap().0,
        &dynamic::load(URDF).unwrap().1,
        &tpik_core::config::load(STACK).unwrap(),
        STACK,
        Settings {
            action: Some("dance".into()),
            ..Settings::default()
        },
    );
    let e = unknown.err().unwrap();
    assert!(e.contains("\"dance\"") && e.contains("grasp"), "{e}");
}

#[test]
fn diagnostics_carry_every_tasks_activation_and_every_levels_report() {
    let mut c = control(Settings::default());
    let mut r = reference();
    let t0 = Instant::now();
    feed(&mut c, 7.0, t0);
    c.cycle(t0);
    let mut y = [0.0; 13];
    r.step(
        &Q,
        vehicle_pose(),
        object_pose(),
        Some(TWIST),
        stamp(7.0).seconds(),
        &mut y,
    )
    .unwrap();
    let d = &c.commands().diagnostics;
    assert_eq!(d.header.stamp, stamp(7.0));
    let stack = tpik_core::config::load(STACK).unwrap();
    let tasks = stack.task_names();
    assert_eq!(d.status.len(), 1 + tasks.len() + stack.levels.len() + 1);
    assert_eq!(d.status[0].level, 0);
    assert_eq!(d.status[0].message, "commanding");
    for (i, name) in tasks.iter().enumerate() {
        let s = &d.status[1 + i];
        assert_eq!(s.name, format!("tpik: task {name}"));
        let (value, activation) = r.task_state(i).unwrap();
        assert_eq!(
            s.values[0].value.parse::<f64>().unwrap(),
            activation,
            "{name}"
        );
        assert_eq!(s.values[1].value.parse::<f64>().unwrap(), value, "{name}");
    }
    let reports = r.reports();
    for (i, rep) in reports.iter().enumerate() {
        let s = &d.status[1 + tasks.len() + i];
        let get = |k: &str| {
            s.values
                .iter()
                .find(|kv| kv.key == k)
                .unwrap()
                .value
                .parse::<f64>()
                .unwrap()
        };
        assert_eq!(get("rank"), rep.rank as f64, "{}", s.name);
        assert_eq!(get("achieved"), rep.achieved, "{}", s.name);
        assert_eq!(get("residual"), rep.residual, "{}", s.name);
        assert_eq!(get("saturation"), rep.saturation, "{}", s.name);
    }
    let get = |k: &str| {
        d.status[0]
            .values
            .iter()
            .find(|kv| kv.key == k)
            .unwrap()
            .value
            .clone()
    };
    assert_eq!(get("reason"), "ok");
    assert_eq!(get("stamp.joint_states"), "7.000000000");
    assert_eq!(get("stamp.object_pose"), "6.900000000");
    assert_eq!(get("steps"), "1");
    assert_eq!(get("joint_states.extra_joints"), "1");
}

#[test]
fn the_control_step_allocates_nothing() {
    let mut c = control(Settings::default());
    let t0 = Instant::now();
    // every message built beforehand: the bus hands them over decoded
    let mut messages = Vec::new();
    let spoil = spoiled();
    for k in 0..400u64 {
        let t = 50.0 + 0.01 * k as f64;
        let q: [f64; 7] = std::array::from_fn(|i| Q[i] + 0.001 * k as f64 * i as f64);
        let bad = (k % 7 == 3).then(|| (spoil[k as usize % spoil.len()].3)(t));
        messages.push((
            t,
            odometry(t, &vehicle_pose(), TWIST),
            object(t - 0.2, &object_pose()),
            joint_state(t, &q),
            bad,
        ));
    }
    feed(&mut c, 49.9, t0);
    c.cycle(t0);
    let _ = c.request_action("grasp");
    let _ = c.request_action("nope");
    let before = tpik_rt::alloc::thread();
    for (k, (_, o, b, j, bad)) in messages.iter().enumerate() {
        let now = t0 + Duration::from_millis(10 * (k as u64 + 1));
        let _ = c.odometry(o, now);
        let _ = c.object_pose(b, now);
        let _ = c.joint_state(j, now);
        match bad {
            Some(Message::Joints(m)) => drop(c.joint_state(m, now)),
            Some(Message::Odometry(m)) => drop(c.odometry(m, now)),
            Some(Message::Object(m)) => drop(c.object_pose(m, now)),
            None => {}
        }
        if k == 100 {
            let _ = c.request_action("grasp");
            let _ = c.request_action("nope");
        }
        c.cycle(now);
        // a stale cycle now and then
        if k % 50 == 0 {
            c.cycle(now + Duration::from_secs(1));
        }
    }
    let allocations = tpik_rt::alloc::thread() - before;
    assert!(c.counters().steps > 300, "{:?}", c.counters());
    assert!(
        c.counters().zero_refused > 20 && c.counters().zero_stale > 0,
        "{:?}",
        c.counters()
    );
    assert_eq!(allocations, 0, "the control step allocated");
}

#[test]
fn the_reference_steps_are_not_trivial() {
    // the poses and joints used above put tasks in their transitions: a mapping mistake
    // (a joint swapped, a frame flipped) changes the command
    let mut r = reference();
    let mut y = [0.0; 13];
    r.step(&Q, vehicle_pose(), object_pose(), Some(TWIST), 1.0, &mut y)
        .unwrap();
    let mut swapped = Q;
    swapped.swap(0, 2);
    let mut y2 = [0.0; 13];
    reference()
        .step(
            &swapped,
            vehicle_pose(),
            object_pose(),
            Some(TWIST),
            1.0,
            &mut y2,
        )
        .unwrap();
    assert_ne!(y, y2);
}

mod any_joint_state {
    use super::*;
    use proptest::prelude::*;

    thread_local! {
        // the accepted cases of the proptest run on this thread
        static ACCEPTED: std::cell::Cell<u64> = const { std::cell::Cell::new(0) };
    }

    #[test]
    fn both_outcomes_are_drawn() {
        the_gate_takes_a_joint_state_exactly_when_it_is_good();
        let accepted = ACCEPTED.get();
        assert!(
            accepted > 200 && accepted < 1800,
            "{accepted} of 2000 accepted"
        );
    }

    /// The model's joints shuffled, with names it does not have among them, then now and
    /// then one dropped, one twice, or a near miss of a name.
    fn names() -> impl Strategy<Value = Vec<String>> {
        let all: Vec<String> = JOINTS.iter().map(|s| s.to_string()).collect();
        (
            Just(all).prop_shuffle(),
            prop::collection::vec(prop::sample::select(vec!["gripper", "finger", ""]), 0..3),
            0usize..12,
            0usize..7,
        )
            .prop_map(|(mut names, extras, edit, at)| {
                for e in extras {
                    names.insert(at.min(names.len()), e.to_string());
                }
                match edit {
                    0 => drop(names.remove(at)),
                    1 => names.push(names[at].clone()),
                    2 => names[at].push(' '),
                    3 => names.clear(),
                    _ => {}
                }
                names
            })
    }

    fn value() -> impl Strategy<Value = f64> {
        prop_oneof![40 => -3.0..3.0f64, 1 => Just(f64::NAN), 1 => Just(f64::INFINITY)]
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(2000))]

        /// Whatever the message, the gate takes it exactly when an independent reading of
        /// the rules says so, with the positions by name, and never panics.
        #[test]
        fn the_gate_takes_a_joint_state_exactly_when_it_is_good(
            name in names(),
            extra in prop_oneof![8 => Just(0i32), 1 => Just(-1i32), 1 => Just(1i32)],
            velocity_len in prop::sample::select(vec![0usize, 1, 7, 12]),
            values in prop::collection::vec(value(), 13),
            sec in 0i32..3,
        ) {
            let n = name.len();
            let len = (n as i32 + extra).max(0) as usize;
            let position: Vec<f64> = values.iter().copied().cycle().take(len).collect();
            let velocity = vec![0.0; if velocity_len == 7 { n } else { velocity_len }];
            let m = JointState {
                header: Header { stamp: Time { sec, nanosec: 0 }, frame_id: String::new() },
                name: name.clone(),
                position: position.clone(),
                velocity: velocity.clone(),
                effort: Vec::new(),
            };
            let mut gate = tpik_ros2::inputs::Gate::new(
                &JOINTS.map(String::from), Frames::Enu, "world", "vehicle",
            );
            let r = gate.joint_state(&m, Instant::now());
            let duplicate = (0..n).any(|i| name[..i].contains(&name[i]));
            let lengths = position.len() == n && (velocity.is_empty() || velocity.len() == n);
            let present = JOINTS.iter().all(|j| name.iter().any(|x| x == j));
            let finite = name.iter().zip(&position)
                .filter(|(x, _)| JOINTS.contains(&x.as_str()))
                .all(|(_, p)| p.is_finite());
            let good = !duplicate && lengths && present && finite;
            prop_assert_eq!(r.is_ok(), good, "{:?} {:?}", m, r);
            ACCEPTED.set(ACCEPTED.get() + u64::from(good));
            if good {
                for (i, j) in JOINTS.iter().enumerate() {
                    let k = name.iter().position(|x| x == j).unwrap();
                    prop_assert_eq!(gate.q[i].to_bits(), position[k].to_bits());
                }
            } else {
                prop_assert_eq!(&gate.q, &vec![0.0; 7]);
                prop_assert_eq!(gate.book.counters(Input::JointStates).rejected_total(), 1);
            }
        }
    }
}

#[test]
fn a_state_the_controller_cannot_solve_zeroes_the_command_and_is_counted() {
    let mut c = control(Settings::default());
    let t0 = Instant::now();
    feed(&mut c, 1.0, t0);
    c.cycle(t0);
    assert_eq!(c.reason(), Reason::Ok);
    // finite, so the gate takes it, but beyond what the kinematics can square
    let far = Isometry3::translation(1e300, 0.0, 3.0);
    c.odometry(&odometry(1.1, &far, TWIST), t0).unwrap();
    c.cycle(t0);
    assert_eq!(c.reason(), Reason::ControllerError);
    assert_eq!(c.counters().controller_errors, 1);
    assert_eq!(c.counters().zero, 1);
    assert!(c.commands().joints.data.iter().all(|v| *v == 0.0));
    assert!(c.y().iter().all(|v| *v == 0.0));
    let d = &c.commands().diagnostics.status[0];
    assert_eq!((d.level, d.message.as_str()), (2, "zero: controller_error"));
    feed(&mut c, 1.2, t0);
    c.cycle(t0);
    assert_eq!(c.reason(), Reason::Ok);
    assert_eq!(c.counters().steps, 2);
}

#[test]
fn the_accessors_say_what_the_step_did() {
    let mut c = control(Settings::default());
    assert_eq!(c.actions(), ["grasp".to_string()]);
    assert_eq!(c.action(), None);
    assert_eq!(c.compute_ns(), 0);
    let mut r = reference();
    let t0 = Instant::now();
    feed(&mut c, 4.0, t0);
    c.cycle(t0);
    let mut y = [0.0; 13];
    r.step(
        &Q,
        vehicle_pose(),
        object_pose(),
        Some(TWIST),
        stamp(4.0).seconds(),
        &mut y,
    )
    .unwrap();
    assert_eq!(c.y(), &y[..]);
    // a step takes time: more than a nanosecond, whatever the machine
    assert!(c.compute_ns() > 1);
    assert_eq!(c.action(), None);
    // zero commands: y too
    c.cycle(t0 + Duration::from_secs(5));
    assert!(c.y().iter().all(|v| *v == 0.0));
    assert_eq!(c.counters().zero, 1);
    assert_eq!(c.counters().zero_stale, 1);
}
