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

fn domain(offset: u16) -> u16 {
    200 + (std::process::id() as u16 % 16) * 2 + offset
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
        assert!(start.elapsed() < Duration::from_secs(60), "no discovery");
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
