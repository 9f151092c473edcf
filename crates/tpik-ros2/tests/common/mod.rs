//! What the tests share: the repository's model and stack, the model's joints.

#![allow(dead_code)]

pub const URDF: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../urdf/trident.urdf");
pub const STACK: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../config/trident.toml");
/// The arm's joints of `URDF`, in its order.
pub const JOINTS: [&str; 7] = [
    "shoulder_yaw",
    "shoulder_pitch",
    "upper_arm_roll",
    "elbow",
    "forearm_roll",
    "wrist_pitch",
    "wrist_roll",
];
