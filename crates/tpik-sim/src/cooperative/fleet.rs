//! Two vehicle-manipulators in one water, both holding one payload: each its own multibody,
//! thrusters and joint actuators, the payload a rigid body fixed to one link of each by
//! impulse joints (a closed loop through two floating bases). One [`Fleet::step`] applies
//! every force of the water, the thrusts and torques (as [`Plant::step`] does for one robot)
//! and advances rapier once.
//!
//! [`Plant::step`]: crate::plant::Plant::step

use nalgebra::{Isometry3, Vector6};
use rapier3d_f64::prelude::*;

use crate::error::SimError;
use crate::multibody::Multibody;
use crate::plant::{self, Payload, PayloadConfig};
use crate::thrusters::Thrusters;
use crate::water::{Current, HydroFile, Water};

/// One robot of the fleet.
pub struct Member {
    /// The vehicle and its arm.
    pub robot: Multibody,
    /// Its thrusters.
    pub thrusters: Thrusters,
    torques: Vec<f64>,
}

impl Member {
    /// The joint torques applied (after clamping).
    pub fn joint_torques(&self) -> &[f64] {
        &self.torques
    }
}

/// The two robots, the water and the payload.
pub struct Fleet {
    /// rapier's state.
    pub physics: PhysicsWorld,
    /// The two robots.
    pub members: [Member; 2],
    /// The water.
    pub water: Water,
    /// The current.
    pub current: Current,
    /// The payload both hold.
    pub payload: Payload,
    steps: u64,
}

impl Fleet {
    /// Two copies of the URDF `urdf` (`file` names it), each with the hydrodynamics `hydro`
    /// and the Girona 500's thrusters, at `starts` (vehicle pose, joint positions), holding
    /// `payload` (`held_by[k]` a link of robot `k`; it starts where robot 0's link holds it).
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        urdf: &str,
        file: &str,
        hydro: &HydroFile,
        water: Water,
        current: Current,
        starts: [(Isometry3<f64>, &[f64]); 2],
        payload: &PayloadConfig,
        dt: f64,
        solver_iterations: usize,
    ) -> Result<Self, SimError> {
        let mut physics = plant::world(dt, solver_iterations)?;
        let mut build = |k: usize| -> Result<Member, SimError> {
            let (vehicle, q) = starts[k];
            let robot = Multibody::build(urdf, file, hydro, &water, &mut physics, &vehicle, q)?;
            let torques = vec![0.0; robot.dof()];
            Ok(Member {
                robot,
                thrusters: Thrusters::girona500(),
                torques,
            })
        };
        let members = [build(0)?, build(1)?];
        let holders = [
            plant::holder(&members[0].robot, &payload.held_by[0])?,
            plant::holder(&members[1].robot, &payload.held_by[1])?,
        ];
        let payload = plant::attach(
            payload,
            [
                (&members[0].robot, holders[0]),
                (&members[1].robot, holders[1]),
            ],
            &mut physics,
            &water,
        )?;
        Ok(Self {
            physics,
            members,
            water,
            current,
            payload,
            steps: 0,
        })
    }

    /// Simulated time (s).
    pub fn time(&self) -> f64 {
        self.steps as f64 * self.dt()
    }

    /// The physics step (s).
    pub fn dt(&self) -> f64 {
        self.physics.integration_parameters.dt
    }

    /// Sets robot `k`'s joint torques, each clamped to its effort limit.
    pub fn set_joint_torques(&mut self, k: usize, torques: &[f64]) -> Result<(), SimError> {
        let m = &mut self.members[k];
        plant::clamp_torques(&m.robot, torques, &mut m.torques)
    }

    /// The inertia robot `k`'s thrusters move (its own and half the payload's, carried
    /// rigidly), per axis of its vehicle frame.
    pub fn vehicle_inertia(&self, k: usize) -> Vector6<f64> {
        let robot = &self.members[k].robot;
        robot.vehicle_inertia(&self.physics)
            + self
                .payload
                .inertia_on(&self.physics, &robot.pose(&self.physics, 0), 0.5)
    }

    /// The world pose of each robot's link holding the payload.
    pub fn holding_frames(&self) -> [Isometry3<f64>; 2] {
        let f = |k: usize| {
            self.members[k]
                .robot
                .frame_pose(&self.physics, &self.payload.held_by[k])
                .unwrap_or_else(Isometry3::identity)
        };
        [f(0), f(1)]
    }

    /// How far each payload joint is from holding: the largest drift of a holding frame from
    /// its grasp pose on the payload (m, rad).
    pub fn grip_error(&self) -> (f64, f64) {
        let Some(pose) = self.payload.pose(&self.physics) else {
            return (f64::NAN, f64::NAN);
        };
        let frames = self.holding_frames();
        let mut worst = (0.0f64, 0.0f64);
        for k in 0..2 {
            let (d, a) = plant::drift(&(pose * self.payload.grasps[k]), &frames[k]);
            worst = (worst.0.max(d), worst.1.max(a));
        }
        worst
    }

    /// One physics step: every force on both robots and on the payload, then rapier.
    pub fn step(&mut self) -> Result<(), SimError> {
        let dt = self.dt();
        let time = self.time();
        let water_velocity = self.current.velocity();
        for m in &mut self.members {
            plant::robot_forces(
                &mut self.physics,
                &mut m.robot,
                &mut m.thrusters,
                &m.torques,
                &self.water,
                &water_velocity,
                (dt, time),
            )?;
        }
        self.payload
            .forces(&mut self.physics, &self.water, &water_velocity, time)?;
        self.physics.step();
        self.current.step(dt);
        self.steps += 1;
        let time = self.time();
        for m in &self.members {
            plant::check_robot(&self.physics, &m.robot, time)?;
        }
        self.payload.check(&self.physics, time)
    }
}
