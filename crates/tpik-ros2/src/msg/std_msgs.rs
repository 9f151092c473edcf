//! `std_msgs`: strings (actions, `robot_description`) and the joint velocity command.

use serde::{Deserialize, Serialize};

use super::Typed;

/// `std_msgs/String`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Text {
    /// The text.
    pub data: String,
}

impl Typed for Text {
    const TYPE: (&'static str, &'static str) = ("std_msgs", "String");
}

/// `std_msgs/MultiArrayDimension`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MultiArrayDimension {
    /// The dimension's label.
    pub label: String,
    /// Its size.
    pub size: u32,
    /// Its stride.
    pub stride: u32,
}

/// `std_msgs/MultiArrayLayout`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MultiArrayLayout {
    /// The dimensions (none: a flat array).
    pub dim: Vec<MultiArrayDimension>,
    /// Where the data starts.
    pub data_offset: u32,
}

/// `std_msgs/Float64MultiArray`: what ros2_control's `JointGroupVelocityController` takes
/// (the joints' velocities in its configured order, a flat array).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Float64MultiArray {
    /// Its layout.
    pub layout: MultiArrayLayout,
    /// The values.
    pub data: Vec<f64>,
}

impl Typed for Float64MultiArray {
    const TYPE: (&'static str, &'static str) = ("std_msgs", "Float64MultiArray");
}
