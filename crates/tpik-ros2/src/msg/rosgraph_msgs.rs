//! `rosgraph_msgs`: the simulated clock (`/clock`, for `use_sim_time`).

use serde::{Deserialize, Serialize};

use super::{Time, Typed};

/// `rosgraph_msgs/Clock`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Clock {
    /// The time now.
    pub clock: Time,
}

impl Typed for Clock {
    const TYPE: (&'static str, &'static str) = ("rosgraph_msgs", "Clock");
}
