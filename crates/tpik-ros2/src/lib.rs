//! tpik-ros2: the task-priority controller as a ROS 2 node, and (feature `sim`) the
//! simulator as a ROS 2 robot, on ros2-client and rustdds: pure Rust, no ROS installation
//! to build or run either, interoperating with rclpy, rclcpp and the ROS 2 tools over DDS.
//!
//! - [`msg`]: the standard messages it speaks, as serde types (CDR on the wire);
//! - [`frames`]: ENU/FLU (tpik's) or NED/FRD on the bus, converted at the boundary;
//! - [`inputs`]: the gate (every message checked, counted, kept out when bad);
//! - [`control`]: the control step between the gate and the outgoing messages, with the
//!   watchdog (no allocation);
//! - [`topics`]: the topics' names (remappable) and QoS;
//! - [`node`]: the node itself (the participant, the loop);
//! - `robot` (feature `sim`): a tpik-sim scenario publishing its sensors and taking the
//!   commands, as a robot's drivers do.

#![warn(missing_docs)]

pub mod control;
pub mod frames;
pub mod inputs;
mod line;
pub mod msg;
pub mod node;
#[cfg(feature = "sim")]
pub mod robot;
pub mod topics;

pub use control::{Control, Reason, Settings};
pub use frames::Frames;
pub use node::{NodeConfig, RobotSource, Trigger};
