//! The simulated robot's publications, read back over DDS by a second participant (both
//! rustdds): /clock every physics step, the joint states at the encoders' rate, /tf's
//! vehicle equal to the odometry's pose, its links equal to the kinematics of the joint
//! states (tpik-core's forward kinematics, checked against yourdfpy elsewhere: here it is
//! the reference), the object's ground truth.

use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};
use tpik_ros2::frames::Frames;
use tpik_ros2::msg::geometry_msgs::Pose;
use tpik_ros2::msg::nav_msgs::Odometry;
use tpik_ros2::msg::rosgraph_msgs::Clock;
use tpik_ros2::msg::sensor_msgs::JointState;
use tpik_ros2::msg::tf2_msgs::TfMessage;
use tpik_ros2::node::{Participant, drain};
use tpik_ros2::robot::{RobotConfig, RosRobot};
use tpik_ros2::topics;
use tpik_sim::{Scenario, Simulation};

fn isometry(p: &Pose) -> Isometry3<f64> {
    let o = p.orientation;
    Isometry3::from_parts(
        Translation3::new(p.position.x, p.position.y, p.position.z),
        UnitQuaternion::new_unchecked(Quaternion::new(o.w, o.x, o.y, o.z)),
    )
}

/// Domains 200-229 (a domain's ports stay below 65 536 up to 232): three per process.
fn domain(offset: u16) -> u16 {
    200 + (std::process::id() as u16 % 10) * 3 + offset
}

#[test]
fn clock_joint_states_odometry_and_tf_as_a_robot_publishes_them() {
    let overrides = [("duration".to_string(), toml::Value::Float(1.0))];
    let scenario = Scenario::load("trident", &overrides).unwrap();
    let object_truth = scenario.object_pose();
    let mut sim = Simulation::new(scenario).unwrap();
    let robot_model = sim.robot();
    let names = sim.names().clone();
    let config = RobotConfig {
        domain_id: domain(0),
        ..RobotConfig::default()
    };
    let robot = RosRobot::new(&sim, config).unwrap();
    let mut listener = Participant::join(domain(0), "/", "listener").unwrap();
    let clock = listener
        .subscribe::<Clock>("/clock", topics::sensor())
        .unwrap();
    let tf = listener
        .subscribe::<TfMessage>("/tf", topics::command())
        .unwrap();
    let joints = listener
        .subscribe::<JointState>("joint_states", topics::sensor())
        .unwrap();
    let odometry = listener
        .subscribe::<Odometry>("odometry", topics::sensor())
        .unwrap();
    // wait until the robot's writers are matched (its discovery, about a second)
    let start = Instant::now();
    while [
        clock.get_publisher_count(&listener.node),
        tf.get_publisher_count(&listener.node),
        joints.get_publisher_count(&listener.node),
        odometry.get_publisher_count(&listener.node),
    ]
    .contains(&0)
    {
        assert!(start.elapsed() < Duration::from_secs(20), "no discovery");
        std::thread::sleep(Duration::from_millis(10));
    }
    std::thread::sleep(Duration::from_millis(300));
    sim.drive_over(Box::new(robot));
    // at real time: a reader on loopback keeps up with best-effort data at that pace
    sim.pace(Some(1.0));
    let mut ticks = Vec::new();
    let mut transforms = Vec::new();
    let mut states = Vec::new();
    let mut odometries = Vec::new();
    let mut errors = 0;
    let done = AtomicBool::new(false);
    std::thread::scope(|s| {
        let runner = s.spawn(|| {
            let r = sim.run(None, &mut |_| {});
            done.store(true, std::sync::atomic::Ordering::Relaxed);
            r.map_err(|(e, _)| e.to_string())
        });
        loop {
            drain(&clock, &mut errors, |m: Clock| {
                ticks.push(m.clock.seconds())
            });
            drain(&tf, &mut errors, |m: TfMessage| transforms.push(m));
            drain(&joints, &mut errors, |m: JointState| states.push(m));
            drain(&odometry, &mut errors, |m: Odometry| odometries.push(m));
            if done.load(std::sync::atomic::Ordering::Relaxed) {
                std::thread::sleep(Duration::from_millis(200));
                drain(&clock, &mut errors, |m: Clock| {
                    ticks.push(m.clock.seconds())
                });
                drain(&tf, &mut errors, |m: TfMessage| transforms.push(m));
                drain(&joints, &mut errors, |m: JointState| states.push(m));
                drain(&odometry, &mut errors, |m: Odometry| odometries.push(m));
                break;
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        runner.join().unwrap().unwrap();
    });
    assert_eq!(errors, 0);
    // /clock: every physics step (2 ms), increasing; most of them arrived
    assert!(ticks.len() > 400, "{} ticks", ticks.len());
    assert!(ticks.windows(2).all(|w| w[1] > w[0]));
    assert!(
        ticks
            .windows(2)
            .all(|w| ((w[1] - w[0]) / 0.002).round() >= 1.0)
    );
    // joint states: the model's joints, stamps increasing
    assert!(states.len() > 100, "{} joint states", states.len());
    assert_eq!(states[0].name, names.joints);
    assert!(
        states
            .windows(2)
            .all(|w| w[1].header.stamp > w[0].header.stamp)
    );
    // /tf: reliable, every one of the navigation's 100 Hz
    assert!(transforms.len() >= 95, "{} /tf messages", transforms.len());
    let mut checked = 0;
    for m in &transforms {
        let stamp = m.transforms[0].header.stamp;
        let Some(o) = odometries.iter().find(|o| o.header.stamp == stamp) else {
            continue;
        };
        let Some(js) = states.iter().rev().find(|s| s.header.stamp <= stamp) else {
            continue;
        };
        assert_eq!(
            (o.header.frame_id.as_str(), o.child_frame_id.as_str()),
            ("world", "vehicle")
        );
        let world_vehicle = &m.transforms[0];
        assert_eq!(
            (
                world_vehicle.header.frame_id.as_str(),
                world_vehicle.child_frame_id.as_str()
            ),
            ("world", "vehicle")
        );
        let t = world_vehicle.transform;
        assert_eq!(
            Pose {
                position: t.translation,
                orientation: t.rotation
            },
            o.pose.pose
        );
        for tr in &m.transforms[1..m.transforms.len() - 1] {
            assert_eq!(tr.header.frame_id, "vehicle");
            let f = names.frame(&tr.child_frame_id).unwrap();
            let want = robot_model
                .pose(f, &js.position, &Isometry3::identity())
                .unwrap();
            let got = isometry(&Pose {
                position: tr.transform.translation,
                orientation: tr.transform.rotation,
            });
            assert!((got.translation.vector - want.translation.vector).norm() < 1e-12);
            assert!(got.rotation.angle_to(&want.rotation) < 1e-9);
        }
        let truth = m.transforms.last().unwrap();
        assert_eq!(truth.child_frame_id, "object_truth");
        let got = isometry(&Pose {
            position: truth.transform.translation,
            orientation: truth.transform.rotation,
        });
        assert!((got.translation.vector - object_truth.translation.vector).norm() < 1e-12);
        checked += 1;
    }
    assert!(checked > 40, "{checked} /tf messages checked");
    assert_eq!(Frames::default(), Frames::Enu);
}

#[test]
fn commands_are_tracked_malformed_ones_and_silence_zero_both() {
    use tpik_ros2::msg::geometry_msgs::TwistStamped;
    use tpik_ros2::msg::std_msgs::{Float64MultiArray, Text};
    let overrides = [("duration".to_string(), toml::Value::Float(2.5))];
    let mut sim = Simulation::new(Scenario::load("trident", &overrides).unwrap()).unwrap();
    let config = RobotConfig {
        domain_id: domain(1),
        frames: Frames::Ned,
        world_frame: "world_ned".into(),
        // between two physics steps' ages (multiples of 2 ms): a command's age never equals
        // it, so a timeout that fired at equality only would never fire
        command_timeout: 0.5001,
        ..RobotConfig::default()
    };
    let robot = RosRobot::new(&sim, config).unwrap();
    let counts = robot.counts();
    let mut p = Participant::join(domain(1), "/", "commander").unwrap();
    let clock = p.subscribe::<Clock>("/clock", topics::sensor()).unwrap();
    let joints = p
        .publisher::<Float64MultiArray, Float64MultiArray>(
            "joint_velocity_commands",
            topics::command(),
        )
        .unwrap();
    let vehicle = p
        .publisher::<TwistStamped, TwistStamped>("vehicle_velocity_command", topics::command())
        .unwrap();
    let garbage = p
        .publisher::<Float64MultiArray, Text>("joint_velocity_commands", topics::command())
        .unwrap();
    let _states = p
        .subscribe::<JointState>("joint_states", topics::sensor())
        .unwrap();
    robot
        .wait_for_controller(Duration::from_secs(20), &AtomicBool::new(false))
        .unwrap();
    sim.drive_over(Box::new(robot));
    // half real time: the windows below leave a tenth of a simulated second (0.2 s) for a
    // command to cross loopback (about a millisecond)
    sim.pace(Some(0.5));
    let qdot = vec![0.1, -0.05, 0.02, 0.0, 0.03, -0.01, 0.04];
    // FRD on the bus: the simulator's FLU reference flips y and z
    let frd = [0.05, 0.02, -0.01, 0.0, 0.01, 0.03];
    let twist = |frame: &str| TwistStamped {
        header: tpik_ros2::msg::Header {
            stamp: Default::default(),
            frame_id: frame.into(),
        },
        twist: tpik_ros2::msg::geometry_msgs::Twist::from_array(frd),
    };
    let done = AtomicBool::new(false);
    let run = std::thread::scope(|s| {
        let runner = s.spawn(|| {
            let r = sim.run(None, &mut |_| {});
            done.store(true, std::sync::atomic::Ordering::Relaxed);
            r.map_err(|(e, _)| e.to_string())
        });
        let mut now = 0.0;
        let mut errors = 0;
        let mut sent_bad = false;
        let mut sent_garbage = false;
        let mut sent_wrong_frame = false;
        let start = Instant::now();
        while !done.load(std::sync::atomic::Ordering::Relaxed) {
            assert!(
                start.elapsed() < Duration::from_secs(60),
                "the run never ended"
            );
            drain(&clock, &mut errors, |m: Clock| now = m.clock.seconds());
            // good commands to 0.6 s, one malformed at 0.6 s, good ones to 1.0 s, then none
            if now < 0.6 || (now > 0.8 && now < 1.0) {
                joints
                    .publish(Float64MultiArray {
                        data: qdot.clone(),
                        ..Default::default()
                    })
                    .unwrap();
                vehicle.publish(twist("vehicle")).unwrap();
            } else if now >= 0.6 && !sent_bad {
                joints
                    .publish(Float64MultiArray {
                        data: vec![0.1; 3],
                        ..Default::default()
                    })
                    .unwrap();
                sent_bad = true;
            } else if now >= 1.8 && !sent_garbage {
                // bytes that do not decode as a Float64MultiArray
                garbage
                    .publish(Text {
                        data: "\u{1}".into(),
                    })
                    .unwrap();
                sent_garbage = true;
            } else if now >= 2.1 && !sent_wrong_frame {
                // a finite twist in another frame
                vehicle.publish(twist("world_ned")).unwrap();
                sent_wrong_frame = true;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        runner.join().unwrap().unwrap()
    });
    let get = |c: &std::sync::atomic::AtomicU64| c.load(std::sync::atomic::Ordering::Relaxed);
    // the malformed command, the one that does not decode, the twist in another frame
    assert_eq!(get(&counts.refused), 3, "{counts:?}");
    assert_eq!(get(&counts.timeouts), 1, "{counts:?}");
    assert!(
        get(&counts.joint_commands) > 50 && get(&counts.vehicle_commands) > 50,
        "{counts:?}"
    );
    let flu = [frd[0], -frd[1], -frd[2], frd[3], -frd[4], -frd[5]];
    let at = |a: f64, b: f64| run.samples.iter().filter(move |s| s.time > a && s.time < b);
    // tracked: the command as sent, the twist in FLU
    assert!(
        at(0.2, 0.55).all(|s| s.qdot_reference == qdot),
        "not tracked"
    );
    assert!(at(0.2, 0.55).all(|s| s.vehicle_reference.as_slice() == flu));
    // the malformed one zeroed both until the next good one
    assert!(
        at(0.6, 0.85).any(|s| s.qdot_reference.iter().all(|v| *v == 0.0)
            && s.vehicle_reference.iter().all(|v| *v == 0.0))
    );
    assert!(at(0.85, 1.0).any(|s| s.qdot_reference == qdot));
    // silence for more than the timeout: zero, from 1.5 s at the latest
    assert!(
        at(1.6, 2.5).all(|s| s.qdot_reference.iter().all(|v| *v == 0.0)
            && s.vehicle_reference.iter().all(|v| *v == 0.0))
    );
    assert!(
        at(1.0, 1.45).any(|s| s.qdot_reference == qdot),
        "zeroed before its timeout"
    );
}

#[test]
fn waiting_for_a_controller_names_the_topics_nobody_is_on() {
    let sim = Simulation::new(Scenario::load("trident", &[]).unwrap()).unwrap();
    let config = RobotConfig {
        domain_id: domain(2),
        ..RobotConfig::default()
    };
    let robot = RosRobot::new(&sim, config).unwrap();
    let e = robot
        .wait_for_controller(Duration::from_millis(200), &AtomicBool::new(false))
        .unwrap_err()
        .to_string();
    for topic in [
        "joint_velocity_commands",
        "vehicle_velocity_command",
        "joint_states",
    ] {
        assert!(e.contains(topic), "{e}");
    }
    assert!(e.contains("within 0.2 s"), "{e}");
    // told to stop: it returns without waiting out its timeout
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::scope(|s| {
        s.spawn(|| {
            let r = robot.wait_for_controller(Duration::from_secs(3600), &AtomicBool::new(true));
            tx.send(r.is_err()).unwrap();
        });
        assert!(
            rx.recv_timeout(Duration::from_secs(20))
                .expect("it waited although told to stop"),
        );
    });
}
