//! A deterministic kinematic TRIDENT for clients that need a robot behind the protocol
//! (the soak, the tests): `y` integrated exactly as commanded, the black box drifting
//! slowly on a circle so the controller never settles, seen by a 2 Hz "vision" whose
//! estimate is held (with its time stamp) between updates. The start is the paper's first
//! trial, as in the root crate's kinematic mission (`src/kinematic.rs`).

use std::f64::consts::{PI, TAU};

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

use crate::protocol::{Command, MAX_JOINTS, Object, Pose, State};

/// The kinematic robot and its world.
#[derive(Clone, Debug)]
pub struct Kinematic {
    /// Seconds since the start.
    pub time: f64,
    q: [f64; MAX_JOINTS],
    joints: usize,
    /// The vehicle's pose.
    pub vehicle: Isometry3<f64>,
    velocity: [f64; 6],
    seen: Option<Object>,
    next_vision: f64,
    /// Seconds between vision updates.
    pub vision_period: f64,
    /// Radius (m) of the object's circle.
    pub drift_radius: f64,
    /// Period (s) of the object's circle.
    pub drift_period: f64,
}

impl Kinematic {
    /// The TRIDENT I-AUV about 3 m from the box and above it (7 joints).
    pub fn trident() -> Self {
        let start = Vector3::<f64>::new(-2.6, 1.5, 3.0);
        let yaw = (-start.y).atan2(-start.x);
        let mut q = [0.0; MAX_JOINTS];
        q[..7].copy_from_slice(&[0.0, 0.5, 0.0, 1.2, 0.0, -0.6, 0.0]);
        Self {
            time: 0.0,
            q,
            joints: 7,
            vehicle: Isometry3::from_parts(
                Translation3::from(start),
                UnitQuaternion::from_euler_angles(0.0, 0.0, yaw),
            ),
            velocity: [0.0; 6],
            seen: None,
            next_vision: 0.0,
            vision_period: 0.5,
            drift_radius: 0.2,
            drift_period: 60.0,
        }
    }

    /// The joint positions.
    pub fn q(&self) -> &[f64] {
        &self.q[..self.joints]
    }

    /// The object's true pose now.
    pub fn object(&self) -> Isometry3<f64> {
        let w = TAU / self.drift_period;
        let r = self.drift_radius;
        Isometry3::from_parts(
            Translation3::new(
                r * ((w * self.time).cos() - 1.0),
                r * (w * self.time).sin(),
                0.15,
            ),
            UnitQuaternion::from_euler_angles(0.0, 0.0, 0.5),
        )
    }

    /// The grasp pose of the stack's end-effector task (0.25 m above the box, pointing
    /// down), in the world.
    pub fn grasp(&self) -> Isometry3<f64> {
        self.object()
            * Isometry3::from_parts(
                Translation3::new(0.0, 0.0, 0.25),
                UnitQuaternion::from_euler_angles(PI, 0.0, 0.0),
            )
    }

    /// The state to send now, with `sequence`: the vehicle's velocity as measured (the last
    /// commanded one, tracked exactly) and the vision's estimate, if it has seen the box.
    pub fn state(&mut self, sequence: u64) -> State {
        if self.time >= self.next_vision {
            self.seen = Some(Object {
                pose: Pose::from_isometry(&self.object()),
                timestamp: self.time,
            });
            self.next_vision += self.vision_period;
        }
        let mut s = State::new(
            sequence,
            self.time,
            self.q(),
            Pose::from_isometry(&self.vehicle),
        )
        .unwrap_or_else(|_| unreachable!("7 joints"));
        s.velocity = Some(self.velocity);
        s.object = self.seen;
        s
    }

    /// Moves for `dt` seconds at the command's velocities (standing still without one, or
    /// with an unsafe one).
    pub fn advance(&mut self, command: Option<&Command>, dt: f64) {
        self.velocity = [0.0; 6];
        if let Some(c) = command.filter(|c| c.is_ok() && c.dof() == self.joints + 6) {
            let y = c.y();
            for (q, v) in self.q.iter_mut().zip(&y[..self.joints]) {
                *q += v * dt;
            }
            self.velocity.copy_from_slice(&y[self.joints..]);
        }
        let v = Vector3::new(self.velocity[0], self.velocity[1], self.velocity[2]);
        let w = Vector3::new(self.velocity[3], self.velocity[4], self.velocity[5]);
        self.vehicle.translation.vector += self.vehicle.rotation * v * dt;
        self.vehicle.rotation *= UnitQuaternion::from_scaled_axis(w * dt);
        // hundreds of thousands of products: keep the norm within the protocol's tolerance
        self.vehicle.rotation.renormalize();
        self.time += dt;
    }
}
