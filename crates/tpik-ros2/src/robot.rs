//! The simulator as a ROS 2 robot (feature `sim`; `tpik --ros2`): a tpik-sim scenario,
//! paced to real time, publishing what a real I-AUV's drivers publish and taking the two
//! command topics, so that any ROS 2 controller (tpik-ros2, or a user's rclpy node) can
//! drive it.
//!
//! Out: `joint_states` (the encoders, at their rate: positions, velocities, torques),
//! `odometry` (the navigation filter's pose and body twist, at its rate), `object_pose` (the
//! vision's estimate when it is delivered, stamped with the time its image was taken),
//! `/tf` (world → vehicle from the navigation, vehicle → every link from the encoders,
//! world → `object_truth`), `/clock` (every physics step, for `use_sim_time`) and
//! `robot_description` (the scenario's URDF, transient local). In:
//! `joint_velocity_commands` and `vehicle_velocity_command`, the newest of each tracked by
//! the dynamic control layer until a newer one; a malformed command, or none for longer
//! than the command timeout (simulated time), zeroes both, counted. Stamps are the
//! simulated time.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use nalgebra::{Isometry3, Vector6};
use ros2_client::{Publisher, Subscription};
use tpik_core::dynamic::AnyRobot;
use tpik_sim::bridge::{Bridge, Readings};
use tpik_sim::{SimError, Simulation};

use crate::frames::Frames;
use crate::msg::geometry_msgs::{
    PoseStamped, Quaternion, Transform, TransformStamped, TwistStamped, Vector3,
};
use crate::msg::nav_msgs::Odometry;
use crate::msg::rosgraph_msgs::Clock;
use crate::msg::sensor_msgs::JointState;
use crate::msg::std_msgs::{Float64MultiArray, Text};
use crate::msg::tf2_msgs::TfMessage;
use crate::msg::{Header, Time};
use crate::node::{NodeError, Participant, drain};
use crate::topics;

/// The simulated robot's topics.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RobotTopics {
    /// Out: the encoders.
    pub joint_states: String,
    /// Out: the navigation.
    pub odometry: String,
    /// Out: the vision's estimate of the object.
    pub object_pose: String,
    /// Out: the URDF (transient local).
    pub robot_description: String,
    /// In: the arm's joint velocities.
    pub joint_commands: String,
    /// In: the vehicle's body velocity reference.
    pub vehicle_command: String,
}

impl Default for RobotTopics {
    fn default() -> Self {
        let t = topics::Topics::default();
        Self {
            joint_states: t.joint_states,
            odometry: t.odometry,
            object_pose: t.object_pose,
            robot_description: t.robot_description,
            joint_commands: t.joint_commands,
            vehicle_command: t.vehicle_command,
        }
    }
}

/// How the simulated robot appears on the bus.
#[derive(Clone, Debug, PartialEq)]
pub struct RobotConfig {
    /// Its frame convention.
    pub frames: Frames,
    /// The world frame's name.
    pub world_frame: String,
    /// The DDS domain.
    pub domain_id: u16,
    /// The node's name.
    pub name: String,
    /// Its topics.
    pub topics: RobotTopics,
    /// Zero commands when none came for this long (simulated s).
    pub command_timeout: f64,
}

impl Default for RobotConfig {
    fn default() -> Self {
        Self {
            frames: Frames::Enu,
            world_frame: "world".into(),
            domain_id: 0,
            name: "tpik_sim".into(),
            topics: RobotTopics::default(),
            command_timeout: 0.5,
        }
    }
}

/// What the robot saw of its commands (shared with whoever started it: the simulation owns
/// the robot while it runs).
#[derive(Debug, Default)]
pub struct CommandCounts {
    /// Joint velocity commands taken.
    pub joint_commands: AtomicU64,
    /// Vehicle velocity commands taken.
    pub vehicle_commands: AtomicU64,
    /// Commands refused (wrong length, frame, or a NaN): each zeroed both.
    pub refused: AtomicU64,
    /// Times the commands timed out (zeroed until the next).
    pub timeouts: AtomicU64,
    /// Messages published.
    pub published: AtomicU64,
    /// Publications that failed.
    pub publish_errors: AtomicU64,
}

fn count(c: &AtomicU64) {
    c.fetch_add(1, Ordering::Relaxed);
}

/// The simulated robot on the bus.
pub struct RosRobot {
    participant: Participant,
    config: RobotConfig,
    robot: Arc<dyn AnyRobot>,
    /// Link names by frame (frame 0 is the vehicle).
    links: Vec<String>,
    /// The vehicle's link (the odometry's child frame, the commands' frame).
    vehicle_frame: String,
    joint_states: Publisher<JointState>,
    odometry: Publisher<Odometry>,
    object_pose: Publisher<PoseStamped>,
    tf: Publisher<TfMessage>,
    clock: Publisher<Clock>,
    _description: Publisher<Text>,
    joint_commands: Subscription<Float64MultiArray>,
    vehicle_command: Subscription<TwistStamped>,
    joint_message: JointState,
    last_command: Option<f64>,
    timed_out: bool,
    counts: Arc<CommandCounts>,
}

impl RosRobot {
    /// Joins the bus as `sim`'s robot: its publishers and subscriptions, and its URDF on
    /// `robot_description`.
    pub fn new(sim: &Simulation, config: RobotConfig) -> Result<Self, NodeError> {
        if !(config.command_timeout > 0.0) {
            return Err(NodeError::Config(format!(
                "the command timeout must be above 0 s, got {}",
                config.command_timeout
            )));
        }
        let scenario = sim.scenario();
        let (urdf, _) = scenario
            .read(&scenario.model)
            .map_err(|e| NodeError::Config(e.to_string()))?;
        let mut p = Participant::join(config.domain_id, "/", &config.name)?;
        let t = &config.topics;
        let description = p.publisher::<Text, Text>(&t.robot_description, topics::latched())?;
        description
            .publish(Text { data: urdf })
            .map_err(|e| NodeError::Ros(format!("robot_description: {e:?}")))?;
        let sensor = topics::sensor();
        let names = sim.names();
        let n = names.joints.len();
        Ok(Self {
            joint_states: p.publisher::<JointState, JointState>(&t.joint_states, sensor.clone())?,
            odometry: p.publisher::<Odometry, Odometry>(&t.odometry, sensor.clone())?,
            object_pose: p.publisher::<PoseStamped, PoseStamped>(&t.object_pose, sensor)?,
            tf: p.publisher::<TfMessage, TfMessage>("/tf", topics::command())?,
            clock: p.publisher::<Clock, Clock>("/clock", topics::command())?,
            _description: description,
            joint_commands: p
                .subscribe::<Float64MultiArray>(&t.joint_commands, topics::command())?,
            vehicle_command: p.subscribe::<TwistStamped>(&t.vehicle_command, topics::command())?,
            joint_message: JointState {
                header: Header::default(),
                name: names.joints.clone(),
                position: vec![0.0; n],
                velocity: vec![0.0; n],
                effort: vec![0.0; n],
            },
            links: names.frames.clone(),
            vehicle_frame: names.frames.first().cloned().unwrap_or_default(),
            robot: sim.robot(),
            participant: p,
            config,
            last_command: None,
            timed_out: false,
            counts: Arc::default(),
        })
    }

    /// Its counts (readable while the simulation runs it).
    pub fn counts(&self) -> Arc<CommandCounts> {
        Arc::clone(&self.counts)
    }

    /// Waits until a controller is on the bus: each command topic with a publisher and the
    /// joint states with a subscriber, for at most `timeout`; `Err` names what is missing.
    pub fn wait_for_controller(
        &self,
        timeout: Duration,
        stop: &AtomicBool,
    ) -> Result<(), NodeError> {
        let node = &self.participant.node;
        let deadline = Instant::now() + timeout;
        loop {
            let missing: Vec<&str> = [
                (
                    self.joint_commands.get_publisher_count(node),
                    &self.config.topics.joint_commands,
                ),
                (
                    self.vehicle_command.get_publisher_count(node),
                    &self.config.topics.vehicle_command,
                ),
                (
                    self.joint_states.get_subscription_count(node),
                    &self.config.topics.joint_states,
                ),
            ]
            .into_iter()
            .filter(|(n, _)| *n == 0)
            .map(|(_, t)| t.as_str())
            .collect();
            if missing.is_empty() {
                return Ok(());
            }
            if Instant::now() >= deadline || stop.load(Ordering::Relaxed) {
                return Err(NodeError::Config(format!(
                    "no controller on the bus within {:.1} s: nobody on {} (start one, e.g. tpik-ros2, or --ros2-wait 0 to start without; commands are reliable: a best-effort publisher matches no one)",
                    timeout.as_secs_f64(),
                    missing.join(", ")
                )));
            }
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    fn send<M: serde::Serialize>(&self, p: &Publisher<M>, m: M) {
        count(&self.counts.published);
        if p.publish(m).is_err() {
            count(&self.counts.publish_errors);
        }
    }

    fn pose_message(
        &self,
        pose: &Isometry3<f64>,
        vehicle: bool,
    ) -> crate::msg::geometry_msgs::Pose {
        let f = self.config.frames;
        let t = pose.translation.vector;
        let r = pose.rotation;
        let q = [r.i, r.j, r.k, r.w];
        crate::msg::geometry_msgs::Pose {
            position: Vector3::from_array(f.position([t.x, t.y, t.z])),
            orientation: Quaternion::from_xyzw(if vehicle {
                f.vehicle_quaternion(q)
            } else {
                f.world_quaternion(q)
            }),
        }
    }

    fn transform(
        &self,
        parent: &str,
        child: &str,
        stamp: Time,
        p: crate::msg::geometry_msgs::Pose,
    ) -> TransformStamped {
        TransformStamped {
            header: Header {
                stamp,
                frame_id: parent.to_owned(),
            },
            child_frame_id: child.to_owned(),
            transform: Transform {
                translation: p.position,
                rotation: p.orientation,
            },
        }
    }
}

impl Bridge for RosRobot {
    fn publish(&mut self, r: &Readings<'_>) -> Result<(), SimError> {
        let stamp = Time::from_seconds(r.time);
        let (world, vehicle_frame) = (&self.config.world_frame, &self.vehicle_frame);
        self.send(&self.clock, Clock { clock: stamp });
        if let Some(j) = r.joints {
            let m = &mut self.joint_message;
            m.header.stamp = stamp;
            m.position.copy_from_slice(j.q);
            m.velocity.copy_from_slice(j.qdot);
            m.effort.copy_from_slice(j.effort);
            let m = m.clone();
            self.send(&self.joint_states, m);
        }
        if let Some((pose, velocity)) = r.navigation {
            let mut twist = [0.0; 6];
            twist.copy_from_slice(velocity.as_slice());
            let mut m = Odometry {
                header: Header {
                    stamp,
                    frame_id: world.clone(),
                },
                child_frame_id: vehicle_frame.clone(),
                ..Default::default()
            };
            m.pose.pose = self.pose_message(&pose, true);
            m.twist.twist =
                crate::msg::geometry_msgs::Twist::from_array(self.config.frames.twist(twist));
            self.send(&self.odometry, m);
            // the tree: the navigation's vehicle, the links from the encoders, the object
            let mut transforms =
                vec![self.transform(world, vehicle_frame, stamp, self.pose_message(&pose, true))];
            let q = &self.joint_message.position;
            let f = self.config.frames;
            for (k, link) in self.links.iter().enumerate().skip(1) {
                let Ok(local) = self.robot.pose(k, q, &Isometry3::identity()) else {
                    continue;
                };
                let t = local.translation.vector;
                let r = local.rotation;
                let p = crate::msg::geometry_msgs::Pose {
                    position: Vector3::from_array(f.body([t.x, t.y, t.z])),
                    orientation: Quaternion::from_xyzw(f.body_quaternion([r.i, r.j, r.k, r.w])),
                };
                transforms.push(self.transform(vehicle_frame, link, stamp, p));
            }
            transforms.push(self.transform(
                world,
                "object_truth",
                stamp,
                self.pose_message(&r.truth.1, false),
            ));
            self.send(&self.tf, TfMessage { transforms });
        }
        if let Some((taken, pose)) = r.vision {
            let m = PoseStamped {
                header: Header {
                    stamp: Time::from_seconds(taken),
                    frame_id: world.clone(),
                },
                pose: self.pose_message(&pose, false),
            };
            self.send(&self.object_pose, m);
        }
        Ok(())
    }

    fn command(
        &mut self,
        time: f64,
        qdot: &mut [f64],
        vehicle: &mut Vector6<f64>,
    ) -> Result<(), SimError> {
        let mut errors = 0;
        let mut joints: Option<Option<Vec<f64>>> = None;
        drain(&self.joint_commands, &mut errors, |m: Float64MultiArray| {
            let ok = m.data.len() == qdot.len() && m.data.iter().all(|v| v.is_finite());
            joints = Some(ok.then_some(m.data));
        });
        let vehicle_frame = &self.vehicle_frame;
        let mut twist: Option<Option<[f64; 6]>> = None;
        drain(&self.vehicle_command, &mut errors, |m: TwistStamped| {
            let v = m.twist.to_array();
            let ok = v.iter().all(|x| x.is_finite())
                && (m.header.frame_id == *vehicle_frame || m.header.frame_id.is_empty());
            twist = Some(ok.then_some(v));
        });
        let mut refused = errors > 0;
        match joints {
            Some(Some(v)) => {
                qdot.copy_from_slice(&v);
                count(&self.counts.joint_commands);
                self.last_command = Some(time);
            }
            Some(None) => refused = true,
            None => {}
        }
        match twist {
            Some(Some(v)) => {
                let v = self.config.frames.twist(v);
                *vehicle = Vector6::from_column_slice(&v);
                count(&self.counts.vehicle_commands);
                self.last_command = Some(time);
            }
            Some(None) => refused = true,
            None => {}
        }
        if refused {
            count(&self.counts.refused);
            qdot.fill(0.0);
            *vehicle = Vector6::zeros();
            self.last_command = None;
        }
        let late = self
            .last_command
            .is_some_and(|t| time - t > self.config.command_timeout);
        if late && !self.timed_out {
            count(&self.counts.timeouts);
        }
        self.timed_out = late;
        if late {
            qdot.fill(0.0);
            *vehicle = Vector6::zeros();
        }
        Ok(())
    }
}
