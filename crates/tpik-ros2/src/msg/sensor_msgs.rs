//! `sensor_msgs`: the joints' state.

use serde::{Deserialize, Serialize};

use super::{Header, Typed};

/// `sensor_msgs/JointState`: joints by name, in any order; `velocity` and `effort` may be
/// empty.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct JointState {
    /// Stamp and frame.
    pub header: Header,
    /// The joints' names.
    pub name: Vec<String>,
    /// Positions (rad or m), one per name.
    pub position: Vec<f64>,
    /// Velocities, one per name or none.
    pub velocity: Vec<f64>,
    /// Efforts, one per name or none.
    pub effort: Vec<f64>,
}

impl Typed for JointState {
    const TYPE: (&'static str, &'static str) = ("sensor_msgs", "JointState");
}
