//! `nav_msgs`: the vehicle's navigation.

use serde::{Deserialize, Serialize};

use super::geometry_msgs::{PoseWithCovariance, TwistWithCovariance};
use super::{Header, Typed};

/// `nav_msgs/Odometry`: the pose in `header.frame_id` (the world), the twist in
/// `child_frame_id` (the body).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Odometry {
    /// Stamp and world frame.
    pub header: Header,
    /// The body frame.
    pub child_frame_id: String,
    /// The body's pose in the world.
    pub pose: PoseWithCovariance,
    /// The body's twist in the body frame.
    pub twist: TwistWithCovariance,
}

impl Typed for Odometry {
    const TYPE: (&'static str, &'static str) = ("nav_msgs", "Odometry");
}
