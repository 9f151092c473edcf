//! `tf2_msgs`: `/tf`.

use serde::{Deserialize, Serialize};

use super::Typed;
use super::geometry_msgs::TransformStamped;

/// `tf2_msgs/TFMessage`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TfMessage {
    /// The transforms.
    pub transforms: Vec<TransformStamped>,
}

impl Typed for TfMessage {
    const TYPE: (&'static str, &'static str) = ("tf2_msgs", "TFMessage");
}
