//! A controller outside the simulator that sees the robot as a real one's drivers show it:
//! each sensor's reading when it updates, at its own rate and with its own latency, and the
//! velocity references taken whenever they come (no lockstep). The ROS 2 robot of
//! `tpik --ros2` (crate tpik-ros2) is one; any transport could be another.
//!
//! At every physics step the simulation hands the bridge what updated in that step
//! ([`Readings`]), then asks it for the newest command ([`Bridge::command`]); the dynamic
//! control layer tracks whatever the bridge last gave (zero until it gives anything).

use nalgebra::{Isometry3, Vector6};

use crate::error::SimError;

/// What the robot's drivers give at one physics step; each part only when it updated.
#[derive(Clone, Copy, Debug)]
pub struct Readings<'a> {
    /// Simulated time (s).
    pub time: f64,
    /// The encoders updated: positions, velocities (their estimate), the joints' torques.
    pub joints: Option<Joints<'a>>,
    /// The navigation updated: the vehicle's pose (world) and body velocity.
    pub navigation: Option<(Isometry3<f64>, Vector6<f64>)>,
    /// The vision's estimate changed: the time its image was taken and the object's pose
    /// (world).
    pub vision: Option<(f64, Isometry3<f64>)>,
    /// The truth, for a simulator's ground-truth frames: the vehicle's pose, the object's.
    pub truth: (Isometry3<f64>, Isometry3<f64>),
}

/// The encoders' reading.
#[derive(Clone, Copy, Debug)]
pub struct Joints<'a> {
    /// Positions, the model's joint order.
    pub q: &'a [f64],
    /// Velocities.
    pub qdot: &'a [f64],
    /// Torques (or forces) the joints apply.
    pub effort: &'a [f64],
}

/// A controller on the other side of a bus.
pub trait Bridge: Send {
    /// The readings of this step, out.
    fn publish(&mut self, readings: &Readings<'_>) -> Result<(), SimError>;

    /// The newest command, in: writes the arm's joint velocities (`qdot`, the model's order)
    /// and the vehicle's body velocity reference, or leaves them as they are when nothing
    /// new came.
    fn command(
        &mut self,
        time: f64,
        qdot: &mut [f64],
        vehicle: &mut Vector6<f64>,
    ) -> Result<(), SimError>;
}
