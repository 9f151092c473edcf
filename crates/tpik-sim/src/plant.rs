//! The physical system: the multibody in its water, with the seafloor and the object, driven
//! by the thrusters and the joint actuators, and optionally a payload both hands hold (a
//! separate rigid body fixed to the two grasp links by impulse joints: the closed kinematic
//! loop a reduced-coordinate multibody cannot express). One [`Plant::step`] applies every
//! force of the water (drag on the velocity relative to the current, buoyancy, weight), the
//! thrusts and the joint torques, and advances rapier by one physics step.

use std::path::Path;

use nalgebra::{Isometry3, Vector3, Vector6};
use rapier3d_f64::prelude::*;

use crate::convert;
use crate::error::SimError;
use crate::multibody::{ENVIRONMENT_GROUP, JointKind, Multibody, PAYLOAD_GROUP, ROBOT_GROUP};
use crate::thrusters::Thrusters;
use crate::water::hydrodynamics::Shape;
use crate::water::{Buoyancy, Current, HydroFile, Hydrodynamics, Water};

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

/// A payload to hold: a uniform box fixed to two frames of the robot at the start.
#[derive(Clone, Debug, PartialEq)]
pub struct PayloadConfig {
    /// Its edges (m); its frame is its centre.
    pub size: Vector3<f64>,
    /// Its mass less that of the water it displaces (kg).
    pub mass_in_water: f64,
    /// The two URDF links that hold it.
    pub held_by: [String; 2],
    /// The pose of `held_by[0]` in the payload's frame.
    pub grasp: Isometry3<f64>,
    /// Drag coefficient of its faces.
    pub drag_coefficient: f64,
}

/// The payload in the plant.
#[derive(Clone, Debug)]
pub struct Payload {
    /// Its rapier body.
    pub handle: RigidBodyHandle,
    /// Its edges (m).
    pub size: Vector3<f64>,
    /// True mass (kg).
    pub mass: f64,
    /// The mass rapier moves, true plus added (kg).
    pub moved_mass: f64,
    /// Its inertia about its centre with the added inertia (body axes).
    pub moved_inertia: nalgebra::Matrix3<f64>,
    /// Its hydrodynamic parameters (from its shape).
    pub hydro: Hydrodynamics,
    /// The two frames holding it.
    pub held_by: [String; 2],
    /// The robot's bodies those frames belong to.
    pub bodies: [usize; 2],
    /// Each holding frame's pose in the payload's frame (from the start's kinematics).
    pub grasps: [Isometry3<f64>; 2],
    /// The impulse joints.
    pub joints: [ImpulseJointHandle; 2],
    /// The pose of the second holding frame in the first's at the start.
    pub start_relative: Isometry3<f64>,
}

impl Payload {
    /// The water's forces and the weight on the payload (a free rigid body: rapier's own
    /// velocities are current).
    pub(crate) fn forces(
        &self,
        physics: &mut PhysicsWorld,
        water: &Water,
        water_velocity: &Vector3<f64>,
        time: f64,
    ) -> Result<(), SimError> {
        let hydro = &self.hydro;
        let Some(rb) = physics.bodies.get_mut(self.handle) else {
            return Ok(());
        };
        let pose = convert::pose(rb.position());
        let cob = pose * nalgebra::Point3::from(hydro.centre_of_buoyancy);
        let com = convert::vector(rb.center_of_mass());
        let w = convert::vector(rb.angvel());
        let v = convert::vector(rb.linvel()) + w.cross(&(cob.coords - com));
        let r = pose.rotation;
        let vr = r.inverse() * (v - *water_velocity);
        let wr = r.inverse() * w;
        let tau = hydro.drag(&nalgebra::Vector6::new(vr.x, vr.y, vr.z, wr.x, wr.y, wr.z));
        let force = r * Vector3::new(tau[0], tau[1], tau[2]);
        let torque = r * Vector3::new(tau[3], tau[4], tau[5]);
        if !(force.iter().chain(torque.iter()).all(|v| v.is_finite())) {
            return Err(SimError::Diverged {
                time,
                what: format!(
                    "water's force on the payload (its velocity relative to the water is {:.3e} m/s)",
                    vr.norm()
                ),
            });
        }
        let buoyancy = Vector3::new(0.0, 0.0, water.density * hydro.volume * water.gravity);
        let weight = Vector3::new(0.0, 0.0, -self.mass * water.gravity);
        rb.reset_forces(false);
        rb.reset_torques(false);
        rb.add_force_at_point(
            convert::to_vector(&(force + buoyancy)),
            convert::to_vector(&cob.coords),
            false,
        );
        rb.add_force(convert::to_vector(&weight), false);
        rb.add_torque(convert::to_vector(&torque), false);
        Ok(())
    }

    /// Its pose (world).
    pub fn pose(&self, physics: &PhysicsWorld) -> Option<Isometry3<f64>> {
        physics
            .bodies
            .get(self.handle)
            .map(|rb| convert::pose(rb.position()))
    }

    /// The part `share` of its inertia a vehicle at `vehicle` carries rigidly, on each axis
    /// of the vehicle frame (about its origin).
    pub fn inertia_on(
        &self,
        physics: &PhysicsWorld,
        vehicle: &Isometry3<f64>,
        share: f64,
    ) -> nalgebra::Vector6<f64> {
        let mut m = nalgebra::Vector6::zeros();
        let Some(pose) = self.pose(physics) else {
            return m;
        };
        let rel = vehicle.inverse() * pose;
        let r = rel.rotation.to_rotation_matrix();
        let inertia = r.matrix() * self.moved_inertia * r.matrix().transpose();
        let c = rel.translation.vector;
        for i in 0..3 {
            m[i] = share * self.moved_mass;
            m[3 + i] =
                share * (inertia[(i, i)] + self.moved_mass * (c.norm_squared() - c[i] * c[i]));
        }
        m
    }

    /// The wrench each joint put on the payload over the last step, force then moment about
    /// the payload's centre (both joints hold it there), world frame (N, N m): rapier's
    /// constraint impulses of the step divided by its length.
    pub fn joint_wrenches(&self, physics: &PhysicsWorld) -> Option<[Vector6<f64>; 2]> {
        let rotation = self.pose(physics)?.rotation;
        let dt = physics.integration_parameters.dt;
        let mut out = [Vector6::zeros(); 2];
        for (k, w) in out.iter_mut().enumerate() {
            let joint = physics.impulse_joints.get(self.joints[k])?;
            // the impulses act along the joint's first frame (the link's, which holds the
            // payload's frame), positive on the link and negative on the payload
            let i = joint.impulses;
            let f = rotation * Vector3::new(-i[0], -i[1], -i[2]) / dt;
            let m = rotation * Vector3::new(-i[3], -i[4], -i[5]) / dt;
            *w = Vector6::new(f.x, f.y, f.z, m.x, m.y, m.z);
        }
        Some(out)
    }

    /// The internal wrench the holders exert on the payload over the last step: half the
    /// difference of the two joints' wrenches (what they squeeze or twist it with, which
    /// moves nothing), its force and moment magnitudes (N, N m).
    pub fn internal_wrench(&self, physics: &PhysicsWorld) -> Option<(f64, f64)> {
        let [a, b] = self.joint_wrenches(physics)?;
        let d = (a - b) / 2.0;
        Some((d.fixed_rows::<3>(0).norm(), d.fixed_rows::<3>(3).norm()))
    }

    /// `Err(Diverged)` if its state is not finite.
    pub(crate) fn check(&self, physics: &PhysicsWorld, time: f64) -> Result<(), SimError> {
        if let Some(rb) = physics.bodies.get(self.handle) {
            let p = convert::pose(rb.position());
            let v = convert::vector(rb.linvel());
            let w = convert::vector(rb.angvel());
            if !(p.translation.vector.iter().all(|x| x.is_finite())
                && p.rotation.coords.iter().all(|x| x.is_finite())
                && v.iter().chain(w.iter()).all(|x| x.is_finite()))
            {
                return Err(SimError::Diverged {
                    time,
                    what: "the payload's pose or velocity".into(),
                });
            }
        }
        Ok(())
    }
}

/// How far a pose drifted from another: (distance m, angle rad).
pub fn drift(a: &Isometry3<f64>, b: &Isometry3<f64>) -> (f64, f64) {
    let d = a.inverse() * b;
    (d.translation.vector.norm(), d.rotation.angle())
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
    /// The payload the hands hold, if any.
    pub payload: Option<Payload>,
    torques: Vec<f64>,
    /// Steps taken: the time is `steps · dt`, exact at every step (no summed rounding).
    steps: u64,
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
    payload: Option<PayloadConfig>,
    solver_iterations: usize,
}

impl PlantBuilder {
    /// A payload held by two frames from the start (default: none).
    pub fn payload(mut self, payload: PayloadConfig) -> Self {
        self.payload = Some(payload);
        self
    }

    /// rapier's solver iterations per step (default 1: the multibody's joints are exact; a
    /// payload's impulse joints and the contacts converge with it).
    pub fn solver_iterations(mut self, iterations: usize) -> Self {
        self.solver_iterations = iterations;
        self
    }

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
        let mut physics = world(self.dt, self.solver_iterations)?;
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
        let environment = InteractionGroups::new(
            ENVIRONMENT_GROUP,
            ROBOT_GROUP | PAYLOAD_GROUP,
            InteractionTestMode::And,
        );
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
        let payload = match &self.payload {
            Some(p) => {
                let holders = [
                    holder(&robot, &p.held_by[0])?,
                    holder(&robot, &p.held_by[1])?,
                ];
                Some(attach(
                    p,
                    [(&robot, holders[0]), (&robot, holders[1])],
                    &mut physics,
                    &self.water,
                )?)
            }
            None => None,
        };
        let torques = vec![0.0; robot.dof()];
        Ok(Plant {
            physics,
            robot,
            water: self.water,
            current: self.current,
            thrusters: self.thrusters,
            object: self.object,
            payload,
            torques,
            steps: 0,
        })
    }
}

/// An empty rapier world without gravity (the water's forces include the weight), stepping
/// by `dt` with `solver_iterations`.
pub(crate) fn world(dt: f64, solver_iterations: usize) -> Result<PhysicsWorld, SimError> {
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
    // only serve contacts, joint limits and impulse joints (a payload's): one by default
    if !(1..=64).contains(&solver_iterations) {
        return Err(SimError::Invalid {
            what: "solver iterations".into(),
            message: format!("{}: must be in 1..=64", solver_iterations),
        });
    }
    physics.integration_parameters.num_solver_iterations = solver_iterations;
    Ok(physics)
}

/// The body of `robot` holding a payload at its link `name`, and the link's pose on it.
pub(crate) fn holder(robot: &Multibody, name: &str) -> Result<(usize, Isometry3<f64>), SimError> {
    let bad = |message: String| SimError::Invalid {
        what: "payload".into(),
        message,
    };
    let found = robot
        .bodies
        .iter()
        .enumerate()
        .find_map(|(b, body)| {
            body.frames
                .iter()
                .find(|(n, _)| n == name)
                .map(|(_, off)| (b, *off))
        })
        .ok_or_else(|| bad(format!("held by \"{name}\": no such link in the model")))?;
    if found.0 == 0 {
        return Err(bad(format!(
            "held by \"{name}\": a link of the vehicle's own body (a hand must hold it)"
        )));
    }
    Ok(found)
}

/// The payload's body, placed where the first holder holds it, fixed to both holding links
/// (each a robot's body and the link's pose on it: one robot's two hands, or two robots').
pub(crate) fn attach(
    p: &PayloadConfig,
    holders: [(&Multibody, (usize, Isometry3<f64>)); 2],
    physics: &mut PhysicsWorld,
    water: &Water,
) -> Result<Payload, SimError> {
    let bad = |message: String| SimError::Invalid {
        what: "payload".into(),
        message,
    };
    let volume = p.size.x * p.size.y * p.size.z;
    let mass = water.density * volume + p.mass_in_water;
    if !(p.size.iter().all(|v| v.is_finite() && *v > 0.0) && mass.is_finite() && mass > 0.0) {
        return Err(bad(format!(
            "size {:?} and mass in water {} kg: the edges must be > 0, its mass > 0",
            p.size.as_slice(),
            p.mass_in_water
        )));
    }
    let shape = Shape::Box { size: p.size };
    let hydro = Hydrodynamics::from_shapes(
        &[(shape, Isometry3::identity())],
        mass,
        &Vector3::zeros(),
        water.density,
        Buoyancy::Geometry,
        p.drag_coefficient,
    );
    let s = p.size;
    let inertia = nalgebra::Matrix3::from_diagonal(&Vector3::new(
        mass * (s.y * s.y + s.z * s.z) / 12.0,
        mass * (s.x * s.x + s.z * s.z) / 12.0,
        mass * (s.x * s.x + s.y * s.y) / 12.0,
    ));
    let moved_mass = mass + hydro.isotropic_added_mass();
    let moved_inertia = inertia
        + nalgebra::Matrix3::from_diagonal(&Vector3::new(
            hydro.added_mass[3],
            hydro.added_mass[4],
            hydro.added_mass[5],
        ));
    // where the first hand holds it, and where the second one is on it at the start
    let frame = |k: usize| {
        let (robot, (body, offset)) = holders[k];
        robot.pose(physics, body) * offset
    };
    let (a, b) = (frame(0), frame(1));
    let pose = a * p.grasp.inverse();
    let grasps = [p.grasp, pose.inverse() * b];
    let d = moved_inertia.diagonal();
    let rb = RigidBodyBuilder::dynamic()
        .pose(convert::to_pose(&pose))
        .additional_mass_properties(MassProperties::new(
            rapier3d_f64::math::Vector::ZERO,
            moved_mass,
            convert::to_vector(&d),
        ))
        .linear_damping(0.0)
        .angular_damping(0.0)
        .can_sleep(false)
        .build();
    let handle = physics.bodies.insert(rb);
    physics.colliders.insert_with_parent(
        ColliderBuilder::cuboid(s.x / 2.0, s.y / 2.0, s.z / 2.0)
            .density(0.0)
            .collision_groups(InteractionGroups::new(
                PAYLOAD_GROUP,
                ENVIRONMENT_GROUP,
                InteractionTestMode::And,
            )),
        handle,
        &mut physics.bodies,
    );
    let mut joints = [ImpulseJointHandle::invalid(); 2];
    for k in 0..2 {
        let (robot, (body, _)) = holders[k];
        let link = robot.pose(physics, body);
        // the joint's frame is the payload's: in the link's frame where the payload is now
        let joint = GenericJointBuilder::new(JointAxesMask::LOCKED_FIXED_AXES)
            .local_frame1(convert::to_pose(&(link.inverse() * pose)))
            .local_frame2(convert::to_pose(&Isometry3::identity()))
            .contacts_enabled(false)
            .build();
        joints[k] = physics
            .impulse_joints
            .insert(robot.bodies[body].handle, handle, joint, true);
    }
    Ok(Payload {
        handle,
        size: p.size,
        mass,
        moved_mass,
        moved_inertia,
        hydro,
        held_by: p.held_by.clone(),
        bodies: [holders[0].1.0, holders[1].1.0],
        grasps,
        joints,
        start_relative: a.inverse() * b,
    })
}

/// The water's forces (drag on the velocity relative to the current, buoyancy, weight) on
/// every body of `robot`, its thrusts and joint torques, and last the added mass rapier's
/// scalar masses leave out: what one physics step applies to a robot. `at` is (dt, time).
pub(crate) fn robot_forces(
    physics: &mut PhysicsWorld,
    robot: &mut Multibody,
    thrusters: &mut Thrusters,
    torques: &[f64],
    water: &Water,
    water_velocity: &Vector3<f64>,
    at: (f64, f64),
) -> Result<(), SimError> {
    let (dt, time) = at;
    let rho = water.density;
    let g = water.gravity;
    for b in 0..robot.bodies.len() {
        let pose = robot.pose(physics, b);
        let body = &robot.bodies[b];
        let cob = pose * nalgebra::Point3::from(body.hydro.centre_of_buoyancy);
        let cog = pose * nalgebra::Point3::from(body.com);
        let (v, w) = robot.point_velocity(physics, b, &cob.coords)?;
        let r = pose.rotation;
        let vr = r.inverse() * (v - *water_velocity);
        let wr = r.inverse() * w;
        let nu = nalgebra::Vector6::new(vr.x, vr.y, vr.z, wr.x, wr.y, wr.z);
        let tau = body.hydro.drag(&nu);
        let force = r * Vector3::new(tau[0], tau[1], tau[2]);
        let torque = r * Vector3::new(tau[3], tau[4], tau[5]);
        if !(force.iter().chain(torque.iter()).all(|v| v.is_finite())) {
            return Err(SimError::Diverged {
                time,
                what: format!(
                    "water's force on body \"{}\" (its velocity relative to the water is {:.3e} m/s)",
                    body.name,
                    vr.norm()
                ),
            });
        }
        let buoyancy = Vector3::new(0.0, 0.0, rho * body.hydro.volume * g);
        let weight = Vector3::new(0.0, 0.0, -body.mass * g);
        let Some(rb) = physics.bodies.get_mut(body.handle) else {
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
    let vehicle = robot.pose(physics, 0);
    thrusters.step(dt);
    if let Some(rb) = physics.bodies.get_mut(robot.bodies[0].handle) {
        for (p, f) in thrusters.forces() {
            rb.add_force_at_point(
                convert::to_vector(&(vehicle.rotation * f)),
                convert::to_vector(&(vehicle * nalgebra::Point3::from(p)).coords),
                false,
            );
        }
    }
    // joint actuators: equal and opposite on the two bodies
    for (j, &t) in robot.joints.iter().zip(torques) {
        if t == 0.0 {
            continue;
        }
        let child = robot.pose(physics, j.child);
        let axis = child.rotation * j.axis;
        let at = child.translation.vector;
        let (hc, hp) = (robot.bodies[j.child].handle, robot.bodies[j.parent].handle);
        match j.kind {
            JointKind::Revolute => {
                if let Some(rb) = physics.bodies.get_mut(hc) {
                    rb.add_torque(convert::to_vector(&(axis * t)), false);
                }
                if let Some(rb) = physics.bodies.get_mut(hp) {
                    rb.add_torque(convert::to_vector(&(-axis * t)), false);
                }
            }
            JointKind::Prismatic => {
                if let Some(rb) = physics.bodies.get_mut(hc) {
                    rb.add_force_at_point(
                        convert::to_vector(&(axis * t)),
                        convert::to_vector(&at),
                        false,
                    );
                }
                if let Some(rb) = physics.bodies.get_mut(hp) {
                    rb.add_force_at_point(
                        convert::to_vector(&(-axis * t)),
                        convert::to_vector(&at),
                        false,
                    );
                }
            }
        }
    }
    // last: the added mass rapier's scalar masses leave out, from every force above
    robot.apply_added_mass_remainder(physics)?;
    Ok(())
}

/// `Err(Diverged)` naming the first body of `robot` whose state is not finite.
pub(crate) fn check_robot(
    physics: &PhysicsWorld,
    robot: &Multibody,
    time: f64,
) -> Result<(), SimError> {
    let v = robot.generalized_velocity(physics)?;
    if let Some(i) = v.iter().position(|x| !x.is_finite()) {
        let what = if i < 6 {
            "vehicle's velocity".to_string()
        } else {
            robot
                .joints
                .iter()
                .find(|j| j.dof == i)
                .map_or(format!("generalized velocity {i}"), |j| {
                    format!("velocity of joint \"{}\"", j.name)
                })
        };
        return Err(SimError::Diverged { time, what });
    }
    for (b, body) in robot.bodies.iter().enumerate() {
        let p = robot.pose(physics, b);
        if !(p.translation.vector.iter().all(|x| x.is_finite())
            && p.rotation.coords.iter().all(|x| x.is_finite()))
        {
            return Err(SimError::Diverged {
                time,
                what: format!("pose of body \"{}\"", body.name),
            });
        }
    }
    Ok(())
}

/// `out` ← each of `torques` clamped to its joint's effort limit (a NaN or infinite one: 0).
pub(crate) fn clamp_torques(
    robot: &Multibody,
    torques: &[f64],
    out: &mut [f64],
) -> Result<(), SimError> {
    if torques.len() != out.len() {
        return Err(SimError::Invalid {
            what: "joint torques".into(),
            message: format!("{} given, the arm has {} joints", torques.len(), out.len()),
        });
    }
    for ((t, j), v) in out.iter_mut().zip(&robot.joints).zip(torques) {
        *t = if v.is_finite() {
            v.clamp(-j.effort, j.effort)
        } else {
            0.0
        };
    }
    Ok(())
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
            payload: None,
            solver_iterations: 1,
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
        self.steps as f64 * self.dt()
    }

    /// The physics step (s).
    pub fn dt(&self) -> f64 {
        self.physics.integration_parameters.dt
    }

    /// Sets each joint actuator's torque (N m, or force for prismatic joints), clamped to its
    /// effort limit; held until the next call.
    pub fn set_joint_torques(&mut self, torques: &[f64]) -> Result<(), SimError> {
        clamp_torques(&self.robot, torques, &mut self.torques)
    }

    /// The joint torques applied (after clamping).
    pub fn joint_torques(&self) -> &[f64] {
        &self.torques
    }

    /// One physics step: every force, then rapier.
    pub fn step(&mut self) -> Result<(), SimError> {
        let dt = self.dt();
        let time = self.time();
        let water_velocity = self.current.velocity();
        robot_forces(
            &mut self.physics,
            &mut self.robot,
            &mut self.thrusters,
            &self.torques,
            &self.water,
            &water_velocity,
            (dt, time),
        )?;
        if let Some(p) = &self.payload {
            p.forces(&mut self.physics, &self.water, &water_velocity, time)?;
        }
        self.physics.step();
        self.current.step(dt);
        self.steps += 1;
        self.check()
    }

    /// The inertia the thrusters move on each axis of the vehicle frame (about its origin):
    /// the robot's ([`Multibody::vehicle_inertia`]) and the payload's, carried rigidly.
    pub fn vehicle_inertia(&self) -> nalgebra::Vector6<f64> {
        let mut m = self.robot.vehicle_inertia(&self.physics);
        if let Some(p) = &self.payload {
            m += p.inertia_on(&self.physics, &self.robot.pose(&self.physics, 0), 1.0);
        }
        m
    }

    /// The payload's pose (world), if there is one.
    pub fn payload_pose(&self) -> Option<Isometry3<f64>> {
        self.payload.as_ref()?.pose(&self.physics)
    }

    /// The world pose of each frame holding the payload.
    pub fn holding_frames(&self) -> Option<[Isometry3<f64>; 2]> {
        let p = self.payload.as_ref()?;
        let f = |k: usize| {
            self.robot
                .frame_pose(&self.physics, &p.held_by[k])
                .unwrap_or_else(Isometry3::identity)
        };
        Some([f(0), f(1)])
    }

    /// The closure violation: how far the second holding frame's pose in the first's has
    /// drifted from the start's (m, rad); `None` without a payload.
    pub fn closure_violation(&self) -> Option<(f64, f64)> {
        let p = self.payload.as_ref()?;
        let [a, b] = self.holding_frames()?;
        Some(drift(&p.start_relative, &(a.inverse() * b)))
    }

    /// How far each payload joint is from holding: the largest drift of a holding frame from
    /// its grasp pose on the payload (m, rad); `None` without a payload.
    pub fn grip_error(&self) -> Option<(f64, f64)> {
        let p = self.payload.as_ref()?;
        let pose = self.payload_pose()?;
        let frames = self.holding_frames()?;
        let mut worst = (0.0f64, 0.0f64);
        for k in 0..2 {
            let (d, a) = drift(&(pose * p.grasps[k]), &frames[k]);
            worst = (worst.0.max(d), worst.1.max(a));
        }
        Some(worst)
    }

    /// The wrench each payload joint put on the payload over the last step
    /// ([`Payload::joint_wrenches`]); `None` without a payload.
    pub fn payload_joint_wrenches(&self) -> Option<[Vector6<f64>; 2]> {
        self.payload.as_ref()?.joint_wrenches(&self.physics)
    }

    /// The internal wrench the hands exert on the payload over the last step
    /// ([`Payload::internal_wrench`]); `None` without a payload.
    pub fn payload_internal_wrench(&self) -> Option<(f64, f64)> {
        self.payload.as_ref()?.internal_wrench(&self.physics)
    }

    /// `Err(Diverged)` naming the first body whose state is not finite.
    fn check(&self) -> Result<(), SimError> {
        check_robot(&self.physics, &self.robot, self.time())?;
        if let Some(p) = &self.payload {
            p.check(&self.physics, self.time())?;
        }
        Ok(())
    }
}
