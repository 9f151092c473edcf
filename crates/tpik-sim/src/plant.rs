//! The physical system: the multibody in its water, with the seafloor and the object, driven
//! by the thrusters and the joint actuators. One [`Plant::step`] applies every force of the
//! water (drag on the velocity relative to the current, buoyancy, weight), the thrusts and the
//! joint torques, and advances rapier by one physics step.

use std::path::Path;

use nalgebra::{Isometry3, Vector3};
use rapier3d_f64::prelude::*;

use crate::convert;
use crate::error::SimError;
use crate::multibody::{ENVIRONMENT_GROUP, JointKind, Multibody, ROBOT_GROUP};
use crate::thrusters::Thrusters;
use crate::water::{Current, HydroFile, Water};

/// The seafloor's extent (m): a square centred on the world's origin, its top at z = 0.
pub const SEAFLOOR: f64 = 200.0;

/// The object to grasp: a box resting on the seafloor.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Object {
    /// Its pose (world; its centre).
    pub pose: Isometry3<f64>,
    /// Its edges (m).
    pub size: Vector3<f64>,
}

/// The vehicle-manipulator in the water, with its environment.
pub struct Plant {
    /// rapier's state.
    pub physics: PhysicsWorld,
    /// The vehicle and its arm.
    pub robot: Multibody,
    /// The water.
    pub water: Water,
    /// The current.
    pub current: Current,
    /// The vehicle's thrusters.
    pub thrusters: Thrusters,
    /// The object on the seafloor, if any.
    pub object: Option<Object>,
    torques: Vec<f64>,
    time: f64,
}

/// Builds a [`Plant`]: the URDF, then what differs from the defaults.
pub struct PlantBuilder {
    urdf: String,
    file: String,
    hydro: HydroFile,
    water: Water,
    current: Current,
    thrusters: Thrusters,
    vehicle: Isometry3<f64>,
    q: Option<Vec<f64>>,
    dt: f64,
    seafloor: bool,
    object: Option<Object>,
}

impl PlantBuilder {
    /// The hydrodynamic side file (default: every body from its shapes, neutrally buoyant).
    pub fn hydrodynamics(mut self, hydro: HydroFile) -> Self {
        self.hydro = hydro;
        self
    }

    /// The water (default: sea water).
    pub fn water(mut self, water: Water) -> Self {
        self.water = water;
        self
    }

    /// The current (default: none).
    pub fn current(mut self, current: Current) -> Self {
        self.current = current;
        self
    }

    /// The thrusters (default: the Girona 500's).
    pub fn thrusters(mut self, thrusters: Thrusters) -> Self {
        self.thrusters = thrusters;
        self
    }

    /// The vehicle's initial pose (default: the world's origin) and the arm's joint positions
    /// (default: zeros).
    pub fn start(mut self, vehicle: Isometry3<f64>, q: &[f64]) -> Self {
        self.vehicle = vehicle;
        self.q = Some(q.to_vec());
        self
    }

    /// The physics step (default 1 ms).
    pub fn dt(mut self, dt: f64) -> Self {
        self.dt = dt;
        self
    }

    /// A seafloor (top at z = 0) and, if given, the object on it (default: open water).
    pub fn seafloor(mut self, object: Option<Object>) -> Self {
        self.seafloor = true;
        self.object = object;
        self
    }

    /// The plant.
    pub fn build(self) -> Result<Plant, SimError> {
        let dt = self.dt;
        if !(dt.is_finite() && dt > 0.0 && dt <= 0.01) {
            return Err(SimError::Invalid {
                what: "physics step".into(),
                message: format!("{dt} s: must be in (0, 0.01]"),
            });
        }
        let mut physics = PhysicsWorld::new();
        physics.gravity = rapier3d_f64::math::Vector::ZERO;
        physics.integration_parameters.dt = dt;
        // the multibody's joints are exact (reduced coordinates); the solver's iterations
        // only serve contacts and joint limits: one substep per physics step
        physics.integration_parameters.num_solver_iterations = 1;
        let q = match self.q {
            Some(q) => q,
            None => vec![0.0; tpik_core::model::urdf::actuated_joints_of(&self.urdf, &self.file)?],
        };
        let robot = Multibody::build(
            &self.urdf,
            &self.file,
            &self.hydro,
            &self.water,
            &mut physics,
            &self.vehicle,
            &q,
        )?;
        let environment =
            InteractionGroups::new(ENVIRONMENT_GROUP, ROBOT_GROUP, InteractionTestMode::And);
        if self.seafloor {
            physics.insert(
                RigidBodyBuilder::fixed()
                    .translation(rapier3d_f64::math::Vector::new(0.0, 0.0, -0.5)),
                ColliderBuilder::cuboid(SEAFLOOR / 2.0, SEAFLOOR / 2.0, 0.5)
                    .collision_groups(environment),
            );
        }
        if let Some(o) = &self.object {
            if !(o.size.iter().all(|v| v.is_finite() && *v > 0.0)
                && o.pose.translation.vector.iter().all(|v| v.is_finite()))
            {
                return Err(SimError::Invalid {
                    what: "object".into(),
                    message: "its size must be finite and > 0, its pose finite".into(),
                });
            }
            physics.insert(
                RigidBodyBuilder::fixed().pose(convert::to_pose(&o.pose)),
                ColliderBuilder::cuboid(o.size.x / 2.0, o.size.y / 2.0, o.size.z / 2.0)
                    .collision_groups(environment),
            );
        }
        let torques = vec![0.0; robot.dof()];
        Ok(Plant {
            physics,
            robot,
            water: self.water,
            current: self.current,
            thrusters: self.thrusters,
            object: self.object,
            torques,
            time: 0.0,
        })
    }
}

impl Plant {
    /// A builder for the plant of URDF text (`file` names it in errors).
    pub fn builder(urdf: &str, file: &str) -> PlantBuilder {
        PlantBuilder {
            urdf: urdf.into(),
            file: file.into(),
            hydro: HydroFile::none(),
            water: Water::default(),
            current: Current::still(),
            thrusters: Thrusters::girona500(),
            vehicle: Isometry3::identity(),
            q: None,
            dt: 1e-3,
            seafloor: false,
            object: None,
        }
    }

    /// A builder for the plant of a URDF file.
    pub fn from_urdf(path: &Path) -> Result<PlantBuilder, SimError> {
        let file = path.display().to_string();
        let xml = std::fs::read_to_string(path).map_err(|e| SimError::Io {
            path: file.clone(),
            message: e.to_string(),
        })?;
        Ok(Self::builder(&xml, &file))
    }

    /// Simulated time (s).
    pub fn time(&self) -> f64 {
        self.time
    }

    /// The physics step (s).
    pub fn dt(&self) -> f64 {
        self.physics.integration_parameters.dt
    }

    /// Sets each joint actuator's torque (N m, or force for prismatic joints), clamped to its
    /// effort limit; held until the next call.
    pub fn set_joint_torques(&mut self, torques: &[f64]) -> Result<(), SimError> {
        if torques.len() != self.torques.len() {
            return Err(SimError::Invalid {
                what: "joint torques".into(),
                message: format!(
                    "{} given, the arm has {} joints",
                    torques.len(),
                    self.torques.len()
                ),
            });
        }
        for ((t, j), v) in self.torques.iter_mut().zip(&self.robot.joints).zip(torques) {
            *t = if v.is_finite() {
                v.clamp(-j.effort, j.effort)
            } else {
                0.0
            };
        }
        Ok(())
    }

    /// The joint torques applied (after clamping).
    pub fn joint_torques(&self) -> &[f64] {
        &self.torques
    }

    /// One physics step: every force, then rapier.
    pub fn step(&mut self) -> Result<(), SimError> {
        let dt = self.dt();
        let rho = self.water.density;
        let g = self.water.gravity;
        let water_velocity = self.current.velocity();
        for b in 0..self.robot.bodies.len() {
            let pose = self.robot.pose(&self.physics, b);
            let body = &self.robot.bodies[b];
            let cob = pose * nalgebra::Point3::from(body.hydro.centre_of_buoyancy);
            let cog = pose * nalgebra::Point3::from(body.com);
            let (v, w) = self.robot.point_velocity(&self.physics, b, &cob.coords)?;
            let r = pose.rotation;
            let vr = r.inverse() * (v - water_velocity);
            let wr = r.inverse() * w;
            let nu = nalgebra::Vector6::new(vr.x, vr.y, vr.z, wr.x, wr.y, wr.z);
            let tau = body.hydro.drag(&nu);
            let force = r * Vector3::new(tau[0], tau[1], tau[2]);
            let torque = r * Vector3::new(tau[3], tau[4], tau[5]);
            if !(force.iter().chain(torque.iter()).all(|v| v.is_finite())) {
                return Err(SimError::Diverged {
                    time: self.time,
                    what: format!(
                        "water's force on body \"{}\" (its velocity relative to the water is {:.3e} m/s)",
                        body.name,
                        vr.norm()
                    ),
                });
            }
            let buoyancy = Vector3::new(0.0, 0.0, rho * body.hydro.volume * g);
            let weight = Vector3::new(0.0, 0.0, -body.mass * g);
            let Some(rb) = self.physics.bodies.get_mut(body.handle) else {
                continue;
            };
            rb.reset_forces(false);
            rb.reset_torques(false);
            rb.add_force_at_point(
                convert::to_vector(&(force + buoyancy)),
                convert::to_vector(&cob.coords),
                false,
            );
            rb.add_force_at_point(
                convert::to_vector(&weight),
                convert::to_vector(&cog.coords),
                false,
            );
            rb.add_torque(convert::to_vector(&torque), false);
        }
        // thrusters, on the vehicle
        let vehicle = self.robot.pose(&self.physics, 0);
        self.thrusters.step(dt);
        if let Some(rb) = self.physics.bodies.get_mut(self.robot.bodies[0].handle) {
            for (p, f) in self.thrusters.forces() {
                rb.add_force_at_point(
                    convert::to_vector(&(vehicle.rotation * f)),
                    convert::to_vector(&(vehicle * nalgebra::Point3::from(p)).coords),
                    false,
                );
            }
        }
        // joint actuators: equal and opposite on the two bodies
        for (j, &t) in self.robot.joints.iter().zip(&self.torques) {
            if t == 0.0 {
                continue;
            }
            let child = self.robot.pose(&self.physics, j.child);
            let axis = child.rotation * j.axis;
            let at = child.translation.vector;
            let (hc, hp) = (
                self.robot.bodies[j.child].handle,
                self.robot.bodies[j.parent].handle,
            );
            match j.kind {
                JointKind::Revolute => {
                    if let Some(rb) = self.physics.bodies.get_mut(hc) {
                        rb.add_torque(convert::to_vector(&(axis * t)), false);
                    }
                    if let Some(rb) = self.physics.bodies.get_mut(hp) {
                        rb.add_torque(convert::to_vector(&(-axis * t)), false);
                    }
                }
                JointKind::Prismatic => {
                    if let Some(rb) = self.physics.bodies.get_mut(hc) {
                        rb.add_force_at_point(
                            convert::to_vector(&(axis * t)),
                            convert::to_vector(&at),
                            false,
                        );
                    }
                    if let Some(rb) = self.physics.bodies.get_mut(hp) {
                        rb.add_force_at_point(
                            convert::to_vector(&(-axis * t)),
                            convert::to_vector(&at),
                            false,
                        );
                    }
                }
            }
        }
        self.physics.step();
        self.current.step(dt);
        self.time += dt;
        self.check()
    }

    /// `Err(Diverged)` naming the first body whose state is not finite.
    fn check(&self) -> Result<(), SimError> {
        let v = self.robot.generalized_velocity(&self.physics)?;
        if let Some(i) = v.iter().position(|x| !x.is_finite()) {
            let what = if i < 6 {
                "vehicle's velocity".to_string()
            } else {
                self.robot
                    .joints
                    .iter()
                    .find(|j| j.dof == i)
                    .map_or(format!("generalized velocity {i}"), |j| {
                        format!("velocity of joint \"{}\"", j.name)
                    })
            };
            return Err(SimError::Diverged {
                time: self.time,
                what,
            });
        }
        for (b, body) in self.robot.bodies.iter().enumerate() {
            let p = self.robot.pose(&self.physics, b);
            if !(p.translation.vector.iter().all(|x| x.is_finite())
                && p.rotation.coords.iter().all(|x| x.is_finite()))
            {
                return Err(SimError::Diverged {
                    time: self.time,
                    what: format!("pose of body \"{}\"", body.name),
                });
            }
        }
        Ok(())
    }
}
