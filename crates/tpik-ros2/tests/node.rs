//! The node's loop over DDS, in process: `node::run` on a thread, a second participant (also
//! rustdds) feeding it and reading what it publishes. rclpy's side is tests/python's.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use tpik_ros2::msg::diagnostic_msgs::DiagnosticArray;
use tpik_ros2::msg::geometry_msgs::{Pose, PoseStamped, Quaternion, Twist, TwistStamped, Vector3};
use tpik_ros2::msg::nav_msgs::Odometry;
use tpik_ros2::msg::sensor_msgs::JointState;
use tpik_ros2::msg::std_msgs::{Float64MultiArray, Text};
use tpik_ros2::msg::{Header, Time};
use tpik_ros2::node::{
    self, NodeConfig, NodeError, Participant, RobotSource, Summary, Trigger, drain,
};
use tpik_ros2::topics;

#[global_allocator]
static ALLOCATOR: tpik_rt::alloc::Counting = tpik_rt::alloc::Counting;

mod common;
use common::{JOINTS, STACK, URDF};
/// A bound that catches a hang (discovery takes about a second).
const HANG: Duration = Duration::from_secs(20);

fn domain(offset: u16) -> u16 {
    40 + (std::process::id() as u16 % 20) * 8 + offset
}

fn config(domain: u16) -> NodeConfig {
    NodeConfig {
        robot: RobotSource::File(URDF.into()),
        stack: STACK.into(),
        domain_id: domain,
        ..NodeConfig::default()
    }
}

struct Client {
    p: Participant,
    joints: ros2_client::Publisher<JointState>,
    odometry: ros2_client::Publisher<Odometry>,
    object: ros2_client::Publisher<PoseStamped>,
    action: ros2_client::Publisher<Text>,
    twists: ros2_client::Subscription<TwistStamped>,
    commands: ros2_client::Subscription<Float64MultiArray>,
    diagnostics: ros2_client::Subscription<DiagnosticArray>,
}

impl Client {
    fn new(domain: u16, joint_topic: &str) -> Self {
        let mut p = Participant::join(domain, "/", "client").unwrap();
        Self {
            joints: p
                .publisher::<JointState, JointState>(joint_topic, topics::sensor())
                .unwrap(),
            odometry: p
                .publisher::<Odometry, Odometry>("odometry", topics::sensor())
                .unwrap(),
            object: p
                .publisher::<PoseStamped, PoseStamped>("object_pose", topics::sensor())
                .unwrap(),
            action: p
                .publisher::<Text, Text>("tpik/action", topics::command())
                .unwrap(),
            twists: p
                .subscribe::<TwistStamped>("vehicle_velocity_command", topics::command())
                .unwrap(),
            commands: p
                .subscribe::<Float64MultiArray>("joint_velocity_commands", topics::command())
                .unwrap(),
            diagnostics: p
                .subscribe::<DiagnosticArray>("tpik/diagnostics", topics::command())
                .unwrap(),
            p,
        }
    }

    fn wait_for_node(&self) {
        let start = Instant::now();
        while self.joints.get_subscription_count(&self.p.node) == 0
            || self.odometry.get_subscription_count(&self.p.node) == 0
            || self.object.get_subscription_count(&self.p.node) == 0
            || self.action.get_subscription_count(&self.p.node) == 0
            || self.diagnostics.get_publisher_count(&self.p.node) == 0
            || self.twists.get_publisher_count(&self.p.node) == 0
        {
            assert!(start.elapsed() < HANG, "the node never came on the bus");
            std::thread::sleep(Duration::from_millis(10));
        }
        std::thread::sleep(Duration::from_millis(300));
    }

    fn send(&self, k: u32) {
        let stamp = Time {
            sec: 10 + k as i32,
            nanosec: 0,
        };
        let header = |frame: &str| Header {
            stamp,
            frame_id: frame.into(),
        };
        let pose = |x: f64, y: f64, z: f64| Pose {
            position: Vector3 { x, y, z },
            orientation: Quaternion::from_xyzw([0.0, 0.0, 0.0, 1.0]),
        };
        let mut o = Odometry {
            header: header("world"),
            child_frame_id: "vehicle".into(),
            ..Default::default()
        };
        o.pose.pose = pose(-2.6, 1.5, 3.0);
        o.twist.twist = Twist::from_array([0.01, 0.0, 0.0, 0.0, 0.0, 0.0]);
        self.odometry.publish(o).unwrap();
        self.object
            .publish(PoseStamped {
                header: header("world"),
                pose: pose(0.0, 0.0, 0.2),
            })
            .unwrap();
        std::thread::sleep(Duration::from_millis(20));
        self.joints
            .publish(JointState {
                header: header(""),
                name: JOINTS.iter().map(|s| s.to_string()).collect(),
                position: vec![0.0, 0.5, 0.0, 1.2 + 0.01 * f64::from(k), 0.0, -0.6, 0.0],
                velocity: Vec::new(),
                effort: Vec::new(),
            })
            .unwrap();
    }

    /// Every diagnostic array so far (drained), until `done` holds of them.
    fn until(&self, seen: &mut Vec<DiagnosticArray>, done: impl Fn(&[DiagnosticArray]) -> bool) {
        let start = Instant::now();
        let mut errors = 0;
        loop {
            drain(&self.diagnostics, &mut errors, |d| seen.push(d));
            if done(seen) {
                return;
            }
            assert!(start.elapsed() < HANG, "waited for the node's diagnostics");
            std::thread::sleep(Duration::from_millis(5));
        }
    }
}

fn value(d: &DiagnosticArray, key: &str) -> String {
    d.status[0]
        .values
        .iter()
        .find(|kv| kv.key == key)
        .unwrap()
        .value
        .clone()
}

/// Stops the node when dropped: after the test's closure, and when it panics too (else the
/// scope would wait for the node forever).
struct Stopper<'a>(&'a AtomicBool);

impl Drop for Stopper<'_> {
    fn drop(&mut self) {
        self.0.store(true, Ordering::Relaxed);
    }
}

fn running(config: NodeConfig, test: impl FnOnce(&AtomicBool)) -> Result<Summary, NodeError> {
    let stop = AtomicBool::new(false);
    std::thread::scope(|s| {
        let node = s.spawn(|| node::run(&config, &stop, &mut |_| {}));
        {
            let _stopper = Stopper(&stop);
            test(&stop);
        }
        node.join().unwrap()
    })
}

#[test]
fn at_each_joint_state_a_step_and_its_three_messages() {
    let d = domain(0);
    let summary = running(
        NodeConfig {
            trigger: Trigger::JointStates,
            ..config(d)
        },
        |_| {
            let c = Client::new(d, "joint_states");
            c.wait_for_node();
            let mut seen = Vec::new();
            for k in 0..10 {
                c.send(k);
                let stamp = format!("{}.000000000", 10 + k);
                c.until(&mut seen, |s| {
                    s.iter().any(|d| {
                        value(d, "stamp.joint_states") == stamp && value(d, "reason") == "ok"
                    })
                });
            }
            // each of the three messages of a cycle, the twist stamped with its joint state
            let mut errors = 0;
            let mut twists = Vec::new();
            let start = Instant::now();
            while !twists
                .iter()
                .any(|t: &TwistStamped| t.header.stamp.sec == 19)
            {
                drain(&c.twists, &mut errors, |t| twists.push(t));
                assert!(start.elapsed() < HANG);
                std::thread::sleep(Duration::from_millis(5));
            }
            assert!(twists.iter().any(|t| t.twist.linear.x != 0.0));
            assert!(twists.iter().all(|t| t.header.frame_id == "vehicle"));
            let mut commands = Vec::new();
            drain(&c.commands, &mut errors, |m| commands.push(m));
            assert!(
                commands
                    .iter()
                    .any(|m| m.data.len() == 7 && m.data.iter().any(|v| *v != 0.0))
            );
            // an action request, and one the stack does not have
            c.action
                .publish(Text {
                    data: "grasp".into(),
                })
                .unwrap();
            c.action
                .publish(Text {
                    data: "dance".into(),
                })
                .unwrap();
            std::thread::sleep(Duration::from_millis(100));
            c.send(10);
            c.until(&mut seen, |s| {
                s.last().is_some_and(|d| {
                    value(d, "actions") == "1" && value(d, "unknown_actions") == "1"
                })
            });
            let last = seen.last().unwrap();
            assert_eq!(value(last, "action"), "grasp");
            assert_eq!(value(last, "steps"), "11");
            // joint states stop: the tick, the watchdog, commands zero
            c.until(&mut seen, |s| {
                s.last()
                    .is_some_and(|d| value(d, "reason") == "stale_joint_states")
            });
        },
    )
    .unwrap();
    assert_eq!(summary.counters.steps, 11);
    assert!(summary.counters.zero_stale > 0);
    assert_eq!(summary.action_requests, 2);
    assert_eq!(summary.inputs[0].accepted, 11);
    assert_eq!(summary.decode_errors, 0);
    assert_eq!(summary.publish_errors, 0);
    assert_eq!(summary.step.count, 11);
    let a = summary.allocations.unwrap();
    assert_eq!(a[1], 0.0, "the step allocated: {a:?}");
    // rustdds allocates in take (about 4 a pass, even with nothing to take; a cycle takes
    // one pass or more) and in publish (a buffer per message at least, three messages a
    // cycle), a few to a few tens of times a cycle (17.7 and 21.3 measured)
    assert!((2.0..100.0).contains(&a[0]), "{a:?}");
    assert!((3.0..100.0).contains(&a[2]), "{a:?}");
}

#[test]
fn on_its_timer_it_holds_and_then_goes_stale() {
    let d = domain(1);
    let summary = running(
        NodeConfig {
            rate: 200.0,
            ..config(d)
        },
        |_| {
            let c = Client::new(d, "joint_states");
            c.wait_for_node();
            let mut seen = Vec::new();
            c.until(&mut seen, |s| {
                s.iter()
                    .any(|d| value(d, "reason") == "waiting_for_joint_states")
            });
            c.send(0);
            c.until(&mut seen, |s| s.iter().any(|d| value(d, "reason") == "ok"));
            // nothing new: held, then stale after the input timeout
            c.until(&mut seen, |s| {
                s.iter().any(|d| value(d, "reason") == "stale_joint_states")
            });
            let held: u64 = seen
                .iter()
                .filter(|d| value(d, "reason") == "ok")
                .map(|d| value(d, "held").parse::<u64>().unwrap())
                .max()
                .unwrap();
            assert!(held > 0, "no cycle held the command");
            c.send(1);
            c.until(&mut seen, |s| {
                s.last()
                    .is_some_and(|d| value(d, "reason") == "ok" && value(d, "steps") == "2")
            });
        },
    )
    .unwrap();
    assert!(summary.counters.cycles > summary.counters.steps);
    assert!(summary.counters.zero_stale > 0 && summary.counters.zero_waiting > 0);
    assert!(summary.cycle.count >= summary.counters.cycles);
}

#[test]
fn a_remapped_topic_is_the_one_read() {
    let d = domain(2);
    let mut topics = tpik_ros2::topics::Topics::default();
    topics.remap("joint_states:=/arm/joint_states").unwrap();
    running(
        NodeConfig {
            trigger: Trigger::JointStates,
            topics,
            ..config(d)
        },
        |_| {
            let c = Client::new(d, "/arm/joint_states");
            c.wait_for_node();
            c.send(0);
            let mut seen = Vec::new();
            c.until(&mut seen, |s| s.iter().any(|d| value(d, "reason") == "ok"));
        },
    )
    .unwrap();
}

#[test]
fn the_robot_from_robot_description_or_an_error_naming_it() {
    let d = domain(3);
    let stop = AtomicBool::new(false);
    let cfg = NodeConfig {
        robot: RobotSource::Topic,
        description_timeout: Duration::from_millis(300),
        ..config(d)
    };
    let e = node::run(&cfg, &stop, &mut |_| {})
        .err()
        .unwrap()
        .to_string();
    assert!(
        e.contains("--robot-description") && e.contains("\"robot_description\""),
        "{e}"
    );
    // published (latched) before the node starts
    let mut p = Participant::join(d, "/", "describer").unwrap();
    let description = p
        .publisher::<Text, Text>("robot_description", topics::latched())
        .unwrap();
    description
        .publish(Text {
            data: std::fs::read_to_string(URDF).unwrap(),
        })
        .unwrap();
    let mut ready = String::new();
    let cfg = NodeConfig {
        robot: RobotSource::Topic,
        description_timeout: HANG,
        duration: Some(Duration::from_millis(10)),
        ..config(d)
    };
    node::run(&cfg, &stop, &mut |line| ready = line.to_owned()).unwrap();
    assert!(
        ready.contains("topic robot_description (7 joints)"),
        "{ready}"
    );
}

#[test]
fn settings_out_of_range_are_named() {
    let stop = AtomicBool::new(false);
    for (cfg, words) in [
        (
            NodeConfig {
                rate: 0.0,
                ..config(domain(4))
            },
            "--rate 0",
        ),
        (
            NodeConfig {
                rate: 1e6,
                ..config(domain(4))
            },
            "--rate 1000000",
        ),
        (
            NodeConfig {
                stack: "nope.toml".into(),
                ..config(domain(4))
            },
            "--stack",
        ),
        (
            NodeConfig {
                robot: RobotSource::File("nope.urdf".into()),
                ..config(domain(4))
            },
            "--urdf",
        ),
    ] {
        let e = node::run(&cfg, &stop, &mut |_| {})
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains(words), "{e}");
    }
}

#[test]
fn a_message_that_does_not_decode_is_counted_and_changes_nothing() {
    let d = domain(5);
    let summary = running(
        NodeConfig {
            trigger: Trigger::JointStates,
            ..config(d)
        },
        |_| {
            let c = Client::new(d, "joint_states");
            c.wait_for_node();
            // a String's bytes under JointState's type name: RustDDS cannot decode it
            let mut p = Participant::join(d, "/", "garbler").unwrap();
            let bad = p
                .publisher::<JointState, Text>("joint_states", topics::sensor())
                .unwrap();
            let start = Instant::now();
            while bad.get_subscription_count(&p.node) == 0 {
                assert!(start.elapsed() < HANG);
                std::thread::sleep(Duration::from_millis(10));
            }
            std::thread::sleep(Duration::from_millis(300));
            for _ in 0..5 {
                bad.publish(Text {
                    data: "\u{1}".into(),
                })
                .unwrap();
            }
            c.send(0);
            let mut seen = Vec::new();
            c.until(&mut seen, |s| s.iter().any(|d| value(d, "reason") == "ok"));
        },
    )
    .unwrap();
    // five sent best effort: some, and no more than five, reach the node
    assert!((1..=5).contains(&summary.decode_errors), "{summary:?}");
    assert_eq!(summary.inputs[0].received, 1);
}

#[test]
fn it_runs_for_its_duration() {
    let stop = AtomicBool::new(false);
    let cfg = NodeConfig {
        duration: Some(Duration::from_millis(300)),
        ..config(domain(7))
    };
    // the first tick is at the start: at least that cycle, whatever the machine
    let summary = node::run(&cfg, &stop, &mut |_| {}).unwrap();
    assert!(summary.counters.cycles >= 1, "{summary:?}");
    assert_eq!(summary.counters.zero_waiting, summary.counters.cycles);
}

#[test]
fn a_slow_node_stops_when_told() {
    let d = domain(6);
    let stop = AtomicBool::new(false);
    let cfg = NodeConfig {
        rate: 0.01,
        ..config(d)
    };
    std::thread::scope(|s| {
        let node = s.spawn(|| node::run(&cfg, &stop, &mut |_| {}));
        std::thread::sleep(Duration::from_millis(200));
        stop.store(true, Ordering::Relaxed);
        // a tick every 100 s: stopping must not wait for the next one
        let start = Instant::now();
        let summary = node.join().unwrap().unwrap();
        assert!(start.elapsed() < HANG, "the node did not stop");
        assert!(summary.counters.cycles <= 1);
    });
}
