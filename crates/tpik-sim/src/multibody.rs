//! The floating manipulator as one rapier multibody, built from the same URDF as the
//! controller: the vehicle is the free-floating root, every moving joint a multibody joint.
//!
//! Links joined by fixed joints are merged into one rigid body (their inertias summed, their
//! shapes and frames kept), so the multibody has one body per moving part. Each body's
//! rapier mass is its true mass plus the isotropic part of its added mass (at the centre of
//! buoyancy); the rest of the added mass, per axis, is a force solved every step with the
//! applied forces ([`Multibody::apply_added_mass_remainder`], see
//! [`crate::water::hydrodynamics`] for what it costs). Gravity and buoyancy are applied as
//! forces from the true mass and the displaced volume, so the world's gravity is zero.
//! rapier's default joint damping (0.1 N m s/rad on every revolute coordinate) is removed:
//! every force on the bodies is the water's, the thrusters' or the joints' own.
//!
//! The vehicle's rapier body has its origin at its centre of mass (the vehicle frame is kept
//! in [`Body`] and every pose this module returns): rapier's free root takes its linear
//! coordinates as the velocity of both the root body's origin (when it integrates the pose)
//! and its centre of mass (in the mass matrix), so a root whose centre of mass is off its
//! origin would turn about the wrong point (measured against Pinocchio:
//! `tests/python/test_pinocchio.py`).

use nalgebra::{
    DMatrix, DVector, Isometry3, Matrix3, Matrix3x6, Matrix6, Translation3, UnitQuaternion,
    Vector3, Vector6,
};
use rapier3d_f64::prelude::*;

use tpik_core::model::urdf::UrdfError;

use crate::convert;
use crate::error::SimError;
use crate::water::Water;
use crate::water::hydrodynamics::{HydroFile, Hydrodynamics, Shape};

/// Collision group of the robot's bodies.
pub const ROBOT_GROUP: Group = Group::GROUP_1;
/// Collision group of the environment (seafloor, object).
pub const ENVIRONMENT_GROUP: Group = Group::GROUP_2;
/// Collision group of a payload the hands hold: it touches the environment, never the robot
/// (its joints to the hands would fight the contacts).
pub const PAYLOAD_GROUP: Group = Group::GROUP_3;

/// A rigid body of the multibody: one moving part (a URDF link and the links fixed to it).
#[derive(Clone, Debug)]
pub struct Body {
    /// The URDF link whose frame is the body's frame.
    pub name: String,
    /// Its rapier handle.
    pub handle: RigidBodyHandle,
    /// Its link index in the multibody.
    pub link: usize,
    /// True mass (kg).
    pub mass: f64,
    /// True centre of gravity (body frame).
    pub com: Vector3<f64>,
    /// Its hydrodynamic parameters.
    pub hydro: Hydrodynamics,
    /// The URDF links merged into it and their poses in its frame (its own first).
    pub frames: Vec<(String, Isometry3<f64>)>,
    /// Collision shapes (body frame).
    pub shapes: Vec<(Shape, Isometry3<f64>)>,
    /// Visual shapes (body frame) with their rgba colour, for the log.
    pub visuals: Vec<(Shape, Isometry3<f64>, [f64; 4])>,
    /// The mass rapier moves: true plus added (kg).
    pub moved_mass: f64,
    /// Its centre (body frame).
    pub moved_com: Vector3<f64>,
    /// Its inertia about `moved_com` (body axes).
    pub moved_inertia: Matrix3<f64>,
    /// The translational added mass rapier's scalar mass leaves out, per body axis, at the
    /// centre of buoyancy (kg; the hydrodynamic added mass less its mean, so it sums to 0).
    pub added_mass_remainder: Vector3<f64>,
}

/// The kind of a moving joint.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JointKind {
    /// About its axis.
    Revolute,
    /// Along its axis.
    Prismatic,
}

/// A moving joint, in `q`'s order (the controller's).
#[derive(Clone, Debug)]
pub struct Joint {
    /// URDF name.
    pub name: String,
    /// Revolute or prismatic.
    pub kind: JointKind,
    /// The body it moves (index into `bodies`); its frame is the joint's frame.
    pub child: usize,
    /// The body it is mounted on.
    pub parent: usize,
    /// Its coordinate's index in the multibody's generalized velocity.
    pub dof: usize,
    /// Its axis in the child body's frame (unit).
    pub axis: Vector3<f64>,
    /// The largest torque (N m) or force (N) its actuator gives (URDF `effort`; inf if 0).
    pub effort: f64,
    /// Position limits (URDF; ±inf for continuous joints).
    pub limits: (f64, f64),
}

/// The floating manipulator in a rapier world.
#[derive(Clone, Debug)]
pub struct Multibody {
    /// Its bodies; body 0 is the vehicle.
    pub bodies: Vec<Body>,
    /// Its moving joints, in `q`'s order.
    pub joints: Vec<Joint>,
    multibody: MultibodyIndex,
    /// The vehicle body's rapier origin in its frame (its centre of mass `moved_com`).
    root_offset: Vector3<f64>,
    /// The added-mass solve's memory, kept from step to step (no heap once sized).
    added_mass: Workspace,
}

/// [`Multibody::apply_added_mass_remainder`]'s matrix, right-hand side and the bodies it
/// puts a force on.
#[derive(Clone, Debug, Default)]
struct Workspace {
    mass: DMatrix<f64>,
    force: DVector<f64>,
    points: Vec<Remainder>,
}

/// A body with an added-mass remainder: its handle, its centre of buoyancy (world), `Q` and
/// `P` of [`Multibody::apply_added_mass_remainder`], its rapier link, and the force solved
/// for it.
#[derive(Clone, Debug)]
struct Remainder {
    handle: RigidBodyHandle,
    at: Vector3<f64>,
    q: Matrix3<f64>,
    p: Matrix3x6<f64>,
    link: usize,
    force: Vector3<f64>,
}

impl Workspace {
    /// Zeroes the matrix and the right-hand side at `n` degrees of freedom.
    fn resize(&mut self, n: usize) {
        if self.mass.nrows() != n {
            self.mass = DMatrix::zeros(n, n);
            self.force = DVector::zeros(n);
        } else {
            self.mass.fill(0.0);
            self.force.fill(0.0);
        }
        self.points.clear();
    }
}

struct Inertial {
    mass: f64,
    com: Vector3<f64>,
    /// About the com, body axes.
    inertia: Matrix3<f64>,
}

impl Inertial {
    fn zero() -> Self {
        Self {
            mass: 0.0,
            com: Vector3::zeros(),
            inertia: Matrix3::zeros(),
        }
    }

    /// Adds a point-mass-with-inertia at `com` (parallel axis theorem).
    fn add(&mut self, mass: f64, com: Vector3<f64>, inertia: Matrix3<f64>) {
        let total = self.mass + mass;
        if total <= 0.0 {
            return;
        }
        let c = (self.com * self.mass + com * mass) / total;
        let shift =
            |m: f64, d: Vector3<f64>| (Matrix3::identity() * d.dot(&d) - d * d.transpose()) * m;
        self.inertia =
            self.inertia + shift(self.mass, self.com - c) + inertia + shift(mass, com - c);
        self.com = c;
        self.mass = total;
    }
}

fn iso(pose: &urdf_rs::Pose) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(pose.xyz[0], pose.xyz[1], pose.xyz[2]),
        UnitQuaternion::from_euler_angles(pose.rpy[0], pose.rpy[1], pose.rpy[2]),
    )
}

fn shape(
    g: &urdf_rs::Geometry,
    file: &str,
    link: &str,
    field: &str,
) -> Result<Option<Shape>, UrdfError> {
    let err = |message: String| UrdfError {
        file: file.into(),
        element: format!("link \"{link}\""),
        field: field.into(),
        message,
    };
    let positive = |v: f64| v.is_finite() && v > 0.0;
    let s = match g {
        urdf_rs::Geometry::Box { size } => Shape::Box {
            size: Vector3::new(size[0], size[1], size[2]),
        },
        urdf_rs::Geometry::Cylinder { radius, length } => Shape::Cylinder {
            radius: *radius,
            length: *length,
        },
        urdf_rs::Geometry::Capsule { radius, length } => Shape::Cylinder {
            radius: *radius,
            length: *length + 2.0 * radius,
        },
        urdf_rs::Geometry::Sphere { radius } => Shape::Sphere { radius: *radius },
        urdf_rs::Geometry::Mesh { .. } => return Ok(None),
    };
    let ok = match s {
        Shape::Box { size } => size.iter().all(|v| positive(*v)),
        Shape::Cylinder { radius, length } => positive(radius) && positive(length),
        Shape::Sphere { radius } => positive(radius),
    };
    if !ok {
        return Err(err("every dimension must be finite and > 0".into()));
    }
    Ok(Some(s))
}

fn collider(s: &Shape, pose: &Isometry3<f64>) -> ColliderBuilder {
    let b = match *s {
        Shape::Box { size } => ColliderBuilder::cuboid(size.x / 2.0, size.y / 2.0, size.z / 2.0),
        // rapier's cylinders run along y: turn them onto z
        Shape::Cylinder { radius, length } => ColliderBuilder::cylinder(length / 2.0, radius),
        Shape::Sphere { radius } => ColliderBuilder::ball(radius),
    };
    let local = match s {
        Shape::Cylinder { .. } => {
            pose * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), core::f64::consts::FRAC_PI_2)
        }
        _ => *pose,
    };
    b.position(convert::to_pose(&local))
        .density(0.0)
        .collision_groups(InteractionGroups::new(
            ROBOT_GROUP,
            ENVIRONMENT_GROUP,
            InteractionTestMode::And,
        ))
}

/// The rapier frame of a joint whose axis (in the child frame) is `axis`: x along the axis.
fn axis_frame(axis: &Vector3<f64>) -> UnitQuaternion<f64> {
    UnitQuaternion::rotation_between(&Vector3::x(), axis).unwrap_or_else(|| {
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), core::f64::consts::PI)
    })
}

impl Multibody {
    /// Builds the multibody of URDF text (`file` names it in errors) in `world`, the vehicle
    /// at `vehicle` and the arm at `q` (the controller's order). `hydro` gives the bodies'
    /// hydrodynamic parameters.
    pub fn build(
        xml: &str,
        file: &str,
        hydro: &HydroFile,
        water: &Water,
        world: &mut PhysicsWorld,
        vehicle: &Isometry3<f64>,
        q: &[f64],
    ) -> Result<Self, SimError> {
        let file = file.to_string();
        let robot = urdf_rs::read_from_string(xml).map_err(|e| UrdfError {
            file: file.clone(),
            element: "robot".into(),
            field: String::new(),
            message: e.to_string(),
        })?;
        let err = |element: String, field: &str, message: String| {
            SimError::Urdf(UrdfError {
                file: file.clone(),
                element,
                field: field.into(),
                message,
            })
        };
        let link_index = |name: &str| robot.links.iter().position(|l| l.name == name);
        let mut parent_of = vec![None; robot.links.len()];
        for (ji, j) in robot.joints.iter().enumerate() {
            let child = link_index(&j.child.link).ok_or_else(|| {
                err(
                    format!("joint \"{}\"", j.name),
                    "child",
                    "unknown link".into(),
                )
            })?;
            parent_of[child] = Some(ji);
        }
        let root = (0..robot.links.len())
            .find(|&i| parent_of[i].is_none())
            .ok_or_else(|| err("robot".into(), "joint", "no root link".into()))?;

        // walk the tree depth first, children in file order (the controller's order)
        struct Part {
            body: usize,
            offset: Isometry3<f64>,
        }
        let mut inertials: Vec<Inertial> = Vec::new();
        let mut bodies: Vec<Body> = Vec::new();
        let mut pending: Vec<(String, usize, Isometry3<f64>, &urdf_rs::Joint)> = Vec::new();
        let mut part_of: Vec<Option<Part>> = (0..robot.links.len()).map(|_| None).collect();
        let new_body = |name: &str| Body {
            name: name.into(),
            handle: RigidBodyHandle::invalid(),
            link: 0,
            mass: 0.0,
            com: Vector3::zeros(),
            hydro: Hydrodynamics::from_shapes(
                &[],
                0.0,
                &Vector3::zeros(),
                1.0,
                crate::water::Buoyancy::Geometry,
                0.0,
            ),
            frames: Vec::new(),
            shapes: Vec::new(),
            visuals: Vec::new(),
            moved_mass: 0.0,
            moved_com: Vector3::zeros(),
            moved_inertia: Matrix3::zeros(),
            added_mass_remainder: Vector3::zeros(),
        };
        bodies.push(new_body(&robot.links[root].name));
        inertials.push(Inertial::zero());
        part_of[root] = Some(Part {
            body: 0,
            offset: Isometry3::identity(),
        });
        let mut stack = vec![root];
        let mut order = Vec::new();
        while let Some(l) = stack.pop() {
            order.push(l);
            let children: Vec<usize> = robot
                .joints
                .iter()
                .filter(|j| j.parent.link == robot.links[l].name)
                .filter_map(|j| link_index(&j.child.link))
                .collect();
            for &c in children.iter().rev() {
                stack.push(c);
            }
            let Some(ji) = parent_of[l] else { continue };
            let j = &robot.joints[ji];
            let p = link_index(&j.parent.link).ok_or_else(|| {
                err(
                    format!("joint \"{}\"", j.name),
                    "parent",
                    "unknown link".into(),
                )
            })?;
            let Some(parent) = part_of[p].as_ref() else {
                return Err(err(
                    format!("joint \"{}\"", j.name),
                    "parent",
                    "not reachable from the root".into(),
                ));
            };
            let (pb, poff) = (parent.body, parent.offset);
            let origin = iso(&j.origin);
            match j.joint_type {
                urdf_rs::JointType::Fixed => {
                    part_of[l] = Some(Part {
                        body: pb,
                        offset: poff * origin,
                    });
                }
                urdf_rs::JointType::Revolute
                | urdf_rs::JointType::Continuous
                | urdf_rs::JointType::Prismatic => {
                    bodies.push(new_body(&robot.links[l].name));
                    inertials.push(Inertial::zero());
                    let b = bodies.len() - 1;
                    part_of[l] = Some(Part {
                        body: b,
                        offset: Isometry3::identity(),
                    });
                    pending.push((robot.links[l].name.clone(), pb, poff * origin, j));
                }
                ref other => {
                    return Err(err(
                        format!("joint \"{}\"", j.name),
                        "type",
                        format!("{other:?} joints cannot be simulated inside the multibody"),
                    ));
                }
            }
        }
        // gather each link's inertia, shapes and frames into its body
        for &l in &order {
            let link = &robot.links[l];
            let Some(part) = part_of[l].as_ref() else {
                continue;
            };
            let (b, off) = (part.body, part.offset);
            bodies[b].frames.push((link.name.clone(), off));
            let m = link.inertial.mass.value;
            let element = format!("link \"{}\"", link.name);
            if !(m.is_finite() && m >= 0.0) {
                return Err(err(
                    element,
                    "inertial.mass",
                    "must be finite and >= 0".into(),
                ));
            }
            if m > 0.0 {
                let i = &link.inertial.inertia;
                let tensor = Matrix3::new(
                    i.ixx, i.ixy, i.ixz, i.ixy, i.iyy, i.iyz, i.ixz, i.iyz, i.izz,
                );
                if !tensor.iter().all(|v| v.is_finite()) {
                    return Err(err(element, "inertial.inertia", "must be finite".into()));
                }
                let frame = off * iso(&link.inertial.origin);
                let r = frame.rotation.to_rotation_matrix();
                inertials[b].add(
                    m,
                    frame.translation.vector,
                    r.matrix() * tensor * r.matrix().transpose(),
                );
            }
            for (k, c) in link.collision.iter().enumerate() {
                if let Some(s) = shape(
                    &c.geometry,
                    &file,
                    &link.name,
                    &format!("collision[{k}].geometry"),
                )? {
                    bodies[b].shapes.push((s, off * iso(&c.origin)));
                }
            }
            for (k, v) in link.visual.iter().enumerate() {
                if let Some(s) = shape(
                    &v.geometry,
                    &file,
                    &link.name,
                    &format!("visual[{k}].geometry"),
                )? {
                    let rgba = v
                        .material
                        .as_ref()
                        .and_then(|m| m.color.as_ref())
                        .map_or([0.9, 0.6, 0.1, 1.0], |c| {
                            [c.rgba[0], c.rgba[1], c.rgba[2], c.rgba[3]]
                        });
                    bodies[b].visuals.push((s, off * iso(&v.origin), rgba));
                }
            }
        }
        for name in hydro.bodies() {
            if !bodies.iter().any(|b| b.name == name) {
                let known: Vec<&str> = bodies.iter().map(|b| b.name.as_str()).collect();
                return Err(SimError::Hydrodynamics {
                    file: hydro.file().into(),
                    body: name.into(),
                    field: "name".into(),
                    message: format!("no such body; the bodies are {known:?}"),
                });
            }
        }

        // the rapier bodies, with true mass + added mass
        for (b, body) in bodies.iter_mut().enumerate() {
            let inertial = &inertials[b];
            let moved_by = pending
                .iter()
                .find(|p| p.0 == body.name)
                .map_or(String::from("the vehicle (root link)"), |p| {
                    format!("moved by joint \"{}\"", p.3.name)
                });
            let element = format!("link \"{}\"", body.name);
            if inertial.mass <= 0.0 {
                return Err(err(
                    element,
                    "inertial",
                    format!(
                        "{moved_by} has no mass: the simulator needs the mass and inertia of every moving body (give <inertial> to it or to a link fixed to it)"
                    ),
                ));
            }
            let eig = inertial.inertia.symmetric_eigenvalues();
            if eig.iter().any(|v| !(*v > 0.0)) {
                return Err(err(
                    element,
                    "inertial.inertia",
                    format!(
                        "{moved_by} has an inertia that is not positive definite (eigenvalues {:?})",
                        eig.as_slice()
                    ),
                ));
            }
            body.mass = inertial.mass;
            body.com = inertial.com;
            body.hydro = hydro.parameters(
                &body.name,
                &body.shapes,
                body.mass,
                &body.com,
                water.density,
            )?;
            let mut total = Inertial {
                mass: inertial.mass,
                com: inertial.com,
                inertia: inertial.inertia,
            };
            let h = &body.hydro;
            total.add(
                h.isotropic_added_mass(),
                h.centre_of_buoyancy,
                Matrix3::from_diagonal(&Vector3::new(
                    h.added_mass[3],
                    h.added_mass[4],
                    h.added_mass[5],
                )),
            );
            body.moved_mass = total.mass;
            body.moved_com = total.com;
            body.moved_inertia = total.inertia;
            body.added_mass_remainder = h.added_mass_remainder();
            // the vehicle's rapier frame sits at its centre of mass (module doc)
            let offset = if b == 0 {
                Isometry3::translation(total.com.x, total.com.y, total.com.z)
            } else {
                Isometry3::identity()
            };
            let t = total.inertia;
            let props = MassProperties::with_inertia_matrix(
                convert::to_vector(&(total.com - offset.translation.vector)),
                total.mass,
                rapier3d_f64::math::Matrix::from_cols_array(&[
                    t[(0, 0)],
                    t[(1, 0)],
                    t[(2, 0)],
                    t[(0, 1)],
                    t[(1, 1)],
                    t[(2, 1)],
                    t[(0, 2)],
                    t[(1, 2)],
                    t[(2, 2)],
                ]),
            );
            let rb = RigidBodyBuilder::dynamic()
                .pose(convert::to_pose(&(vehicle * offset)))
                .additional_mass_properties(props)
                .can_sleep(false)
                .build();
            body.handle = world.bodies.insert(rb);
            for (s, pose) in &body.shapes {
                world.colliders.insert_with_parent(
                    collider(s, &(offset.inverse() * pose)),
                    body.handle,
                    &mut world.bodies,
                );
            }
            // now, not at the first step: before it the first step's forces would act about
            // a stale centre of mass (rapier's is the body origin and its mass 0 until then)
            if let Some(rb) = world.bodies.get_mut(body.handle) {
                rb.recompute_mass_properties_from_colliders(&world.colliders);
            }
        }

        let root_offset = bodies[0].moved_com;
        // the moving joints
        let mut joints = Vec::new();
        let mut handle = None;
        for (child_name, parent, frame1, j) in &pending {
            let child = bodies
                .iter()
                .position(|b| &b.name == child_name)
                .unwrap_or(0);
            let element = format!("joint \"{}\"", j.name);
            let a = Vector3::new(j.axis.xyz[0], j.axis.xyz[1], j.axis.xyz[2]);
            if !(a.iter().all(|v| v.is_finite()) && a.norm() > 0.0) {
                return Err(err(
                    element,
                    "axis.xyz",
                    "not a non-zero finite vector".into(),
                ));
            }
            let axis = a.normalize();
            let f = axis_frame(&axis);
            let kind = match j.joint_type {
                urdf_rs::JointType::Prismatic => JointKind::Prismatic,
                _ => JointKind::Revolute,
            };
            let (mask, coord) = match kind {
                JointKind::Revolute => (JointAxesMask::LOCKED_REVOLUTE_AXES, JointAxis::AngX),
                JointKind::Prismatic => (JointAxesMask::LOCKED_PRISMATIC_AXES, JointAxis::LinX),
            };
            let limited = !matches!(j.joint_type, urdf_rs::JointType::Continuous);
            let limits = if limited {
                (j.limit.lower, j.limit.upper)
            } else {
                (f64::NEG_INFINITY, f64::INFINITY)
            };
            // in the parent's rapier frame (the vehicle's is at its centre of mass)
            let frame1 = if *parent == 0 {
                Translation3::from(-root_offset) * frame1
            } else {
                *frame1
            };
            let mut builder = GenericJointBuilder::new(mask)
                .local_frame1(convert::to_pose(&(frame1 * f)))
                .local_frame2(convert::to_pose(&Isometry3::from_parts(
                    Translation3::identity(),
                    f,
                )))
                .contacts_enabled(false);
            if limited && limits.0 < limits.1 {
                builder = builder.limits(coord, [limits.0, limits.1]);
            }
            let h = world
                .multibody_joints
                .insert(
                    bodies[*parent].handle,
                    bodies[child].handle,
                    builder.build(),
                    true,
                )
                .ok_or_else(|| err(element.clone(), "", "rapier refused the joint".into()))?;
            handle = Some(h);
            let effort = if j.limit.effort > 0.0 {
                j.limit.effort
            } else {
                f64::INFINITY
            };
            joints.push(Joint {
                name: j.name.clone(),
                kind,
                child,
                parent: *parent,
                dof: 0,
                axis,
                effort,
                limits,
            });
        }
        let Some(handle) = handle else {
            return Err(err(
                "robot".into(),
                "joint",
                "no moving joint: the simulator needs an arm".into(),
            ));
        };
        let index = world
            .multibody_joints
            .get(handle)
            .map(|(mb, _)| mb)
            .and_then(|_| world.multibody_joints.rigid_body_link(bodies[0].handle))
            .map(|l| l.multibody)
            .ok_or_else(|| err("robot".into(), "", "the multibody was not created".into()))?;
        let mut this = Self {
            bodies,
            joints,
            multibody: index,
            root_offset,
            added_mass: Workspace::default(),
        };
        for b in 0..this.bodies.len() {
            let link = world
                .multibody_joints
                .rigid_body_link(this.bodies[b].handle)
                .map(|l| l.id)
                .ok_or_else(|| {
                    err(
                        format!("link \"{}\"", this.bodies[b].name),
                        "",
                        "not in the multibody".into(),
                    )
                })?;
            this.bodies[b].link = link;
        }
        let mb = this.rapier_mut(world)?;
        mb.damping_mut().fill(0.0);
        let dofs: Vec<usize> = (0..this.joints.len())
            .map(|i| {
                this.rapier(world).and_then(|mb| {
                    mb.link(this.bodies[this.joints[i].child].link)
                        .map(|l| l.assembly_id())
                        .ok_or_else(|| SimError::Invalid {
                            what: "multibody".into(),
                            message: "a link is missing".into(),
                        })
                })
            })
            .collect::<Result<_, _>>()?;
        for (j, d) in this.joints.iter_mut().zip(dofs) {
            j.dof = d;
        }
        this.set_configuration(world, vehicle, q)?;
        Ok(this)
    }

    fn rapier<'w>(
        &self,
        world: &'w PhysicsWorld,
    ) -> Result<&'w rapier3d_f64::dynamics::Multibody, SimError> {
        world
            .multibody_joints
            .get_multibody(self.multibody)
            .ok_or_else(|| SimError::Invalid {
                what: "multibody".into(),
                message: "removed from the world".into(),
            })
    }

    fn rapier_mut<'w>(
        &self,
        world: &'w mut PhysicsWorld,
    ) -> Result<&'w mut rapier3d_f64::dynamics::Multibody, SimError> {
        world
            .multibody_joints
            .get_multibody_mut(self.multibody)
            .ok_or_else(|| SimError::Invalid {
                what: "multibody".into(),
                message: "removed from the world".into(),
            })
    }

    /// The number of arm joints.
    pub fn dof(&self) -> usize {
        self.joints.len()
    }

    /// Puts the vehicle at `vehicle` and the arm at `q`, at rest.
    pub fn set_configuration(
        &self,
        world: &mut PhysicsWorld,
        vehicle: &Isometry3<f64>,
        q: &[f64],
    ) -> Result<(), SimError> {
        if q.len() != self.joints.len() {
            return Err(SimError::Invalid {
                what: "q".into(),
                message: format!(
                    "has {} entries, the arm {} joints",
                    q.len(),
                    self.joints.len()
                ),
            });
        }
        if let Some(rb) = world.bodies.get_mut(self.bodies[0].handle) {
            rb.set_position(
                convert::to_pose(&(vehicle * Translation3::from(self.root_offset))),
                true,
            );
        }
        let now = self.q(world)?;
        let mb = self.rapier_mut(world)?;
        let mut disp = vec![0.0; mb.ndofs()];
        for (i, j) in self.joints.iter().enumerate() {
            disp[j.dof] = q[i] - now[i];
        }
        mb.apply_displacements(&disp);
        mb.generalized_velocity_mut().fill(0.0);
        let PhysicsWorld {
            bodies,
            multibody_joints,
            ..
        } = world;
        if let Some(mb) = multibody_joints.get_multibody_mut(self.multibody) {
            mb.forward_kinematics(bodies, true);
            mb.update_rigid_bodies(bodies, true);
        }
        Ok(())
    }

    /// The arm's joint positions, in `q`'s order.
    pub fn q(&self, world: &PhysicsWorld) -> Result<Vec<f64>, SimError> {
        let mb = self.rapier(world)?;
        Ok(self
            .joints
            .iter()
            .map(|j| {
                mb.link(self.bodies[j.child].link).map_or(0.0, |l| {
                    let c = l.joint().coords();
                    match j.kind {
                        JointKind::Revolute => c[3],
                        JointKind::Prismatic => c[0],
                    }
                })
            })
            .collect())
    }

    /// The arm's joint velocities, in `q`'s order.
    pub fn qdot(&self, world: &PhysicsWorld) -> Result<Vec<f64>, SimError> {
        let mb = self.rapier(world)?;
        let v = mb.generalized_velocity();
        Ok(self.joints.iter().map(|j| v[j.dof]).collect())
    }

    /// Body `b`'s pose in the world.
    pub fn pose(&self, world: &PhysicsWorld, b: usize) -> Isometry3<f64> {
        let rapier = world
            .bodies
            .get(self.bodies[b].handle)
            .map_or(Isometry3::identity(), |rb| convert::pose(rb.position()));
        if b == 0 {
            rapier * Translation3::from(-self.root_offset)
        } else {
            rapier
        }
    }

    /// Body `b`'s velocity (world): that of the point `point` (world) and its angular velocity.
    /// From the multibody's generalized velocity, which is current (the rigid bodies' own
    /// velocities lag a step).
    pub fn point_velocity(
        &self,
        world: &PhysicsWorld,
        b: usize,
        point: &Vector3<f64>,
    ) -> Result<(Vector3<f64>, Vector3<f64>), SimError> {
        let mb = self.rapier(world)?;
        let j = mb.body_jacobian(self.bodies[b].link);
        let v = mb.generalized_velocity();
        let mut twist = [0.0; 6];
        for (r, t) in twist.iter_mut().enumerate() {
            *t = (0..v.len()).map(|c| j[(r, c)] * v[c]).sum();
        }
        let com = world
            .bodies
            .get(self.bodies[b].handle)
            .map_or(Vector3::zeros(), |rb| convert::vector(rb.center_of_mass()));
        let w = Vector3::new(twist[3], twist[4], twist[5]);
        let lin = Vector3::new(twist[0], twist[1], twist[2]) + w.cross(&(point - com));
        Ok((lin, w))
    }

    /// The vehicle's velocity in its own frame, `[v; ω]` of its origin (the controller's `v`).
    pub fn vehicle_velocity(&self, world: &PhysicsWorld) -> Result<Vector6<f64>, SimError> {
        let pose = self.pose(world, 0);
        let (v, w) = self.point_velocity(world, 0, &pose.translation.vector)?;
        let r = pose.rotation.inverse();
        let (v, w) = (r * v, r * w);
        Ok(Vector6::new(v.x, v.y, v.z, w.x, w.y, w.z))
    }

    /// The pose in the world of URDF link `name` (a body or a link fixed to one).
    pub fn frame_pose(&self, world: &PhysicsWorld, name: &str) -> Option<Isometry3<f64>> {
        self.bodies.iter().enumerate().find_map(|(b, body)| {
            body.frames
                .iter()
                .find(|(n, _)| n == name)
                .map(|(_, off)| self.pose(world, b) * off)
        })
    }

    /// Whether body `b` is joint `j`'s child or below it.
    pub fn moved_by(&self, j: usize, b: usize) -> bool {
        let mut at = b;
        loop {
            if at == self.joints[j].child {
                return true;
            }
            match self.joints.iter().find(|k| k.child == at) {
                Some(k) => at = k.parent,
                None => return false,
            }
        }
    }

    /// The inertia each joint moves about its axis (or the mass along it), added mass
    /// included (per axis), in the current configuration.
    pub fn joint_inertias(&self, world: &PhysicsWorld) -> Vec<f64> {
        (0..self.joints.len())
            .map(|j| {
                let joint = &self.joints[j];
                let frame = self.pose(world, joint.child);
                let axis = frame.rotation * joint.axis;
                let origin = nalgebra::Point3::from(frame.translation.vector);
                (0..self.bodies.len())
                    .filter(|&b| self.moved_by(j, b))
                    .map(|b| {
                        let body = &self.bodies[b];
                        let pose = self.pose(world, b);
                        let r = pose.rotation.to_rotation_matrix();
                        let remainder = r.matrix()
                            * Matrix3::from_diagonal(&body.added_mass_remainder)
                            * r.matrix().transpose();
                        if joint.kind == JointKind::Prismatic {
                            return body.moved_mass + axis.dot(&(remainder * axis));
                        }
                        let inertia = r.matrix() * body.moved_inertia * r.matrix().transpose();
                        let d = pose * nalgebra::Point3::from(body.moved_com) - origin;
                        let perp = d - axis * axis.dot(&d);
                        // the remainder moves with the centre of buoyancy
                        let u = axis.cross(
                            &(pose * nalgebra::Point3::from(body.hydro.centre_of_buoyancy)
                                - origin),
                        );
                        axis.dot(&(inertia * axis))
                            + body.moved_mass * perp.norm_squared()
                            + u.dot(&(remainder * u))
                    })
                    .sum()
            })
            .collect()
    }

    /// The inertia the thrusters move on each axis of the vehicle frame (about its origin):
    /// every body's mass and added mass (per axis), the arm as carried rigidly.
    pub fn vehicle_inertia(&self, world: &PhysicsWorld) -> Vector6<f64> {
        let vehicle = self.pose(world, 0);
        let mut m = Vector6::zeros();
        for (b, body) in self.bodies.iter().enumerate() {
            let rel = vehicle.inverse() * self.pose(world, b);
            let r = rel.rotation.to_rotation_matrix();
            let inertia = r.matrix() * body.moved_inertia * r.matrix().transpose();
            let remainder = r.matrix()
                * Matrix3::from_diagonal(&body.added_mass_remainder)
                * r.matrix().transpose();
            let c = rel * nalgebra::Point3::from(body.moved_com);
            let cob = rel * nalgebra::Point3::from(body.hydro.centre_of_buoyancy);
            for i in 0..3 {
                m[i] += body.moved_mass + remainder[(i, i)];
                let perp2 = c.coords.norm_squared() - c.coords[i] * c.coords[i];
                let u = Vector3::ith(i, 1.0).cross(&cob.coords);
                m[3 + i] += inertia[(i, i)] + body.moved_mass * perp2 + u.dot(&(remainder * u));
            }
        }
        m
    }

    /// Sets every body's velocity to zero.
    pub fn stop(&self, world: &mut PhysicsWorld) -> Result<(), SimError> {
        self.rapier_mut(world)?.generalized_velocity_mut().fill(0.0);
        Ok(())
    }

    /// The multibody's generalized velocity: the vehicle's centre-of-mass velocity and its
    /// angular velocity (world), then the joints' at their `dof`.
    pub fn generalized_velocity(&self, world: &PhysicsWorld) -> Result<Vec<f64>, SimError> {
        Ok(self
            .rapier(world)?
            .generalized_velocity()
            .iter()
            .copied()
            .collect())
    }

    /// Sets the vehicle's velocity (its frame, `[v; ω]` of its origin, as
    /// [`Multibody::vehicle_velocity`] gives it) and the joints' (`q`'s order).
    pub fn set_velocity(
        &self,
        world: &mut PhysicsWorld,
        vehicle: &Vector6<f64>,
        qdot: &[f64],
    ) -> Result<(), SimError> {
        if qdot.len() != self.joints.len() || !vehicle.iter().chain(qdot).all(|v| v.is_finite()) {
            return Err(SimError::Invalid {
                what: "velocity".into(),
                message: format!(
                    "{} joint velocities given for {} joints, every one finite",
                    qdot.len(),
                    self.joints.len()
                ),
            });
        }
        let pose = self.pose(world, 0);
        let w = pose.rotation * Vector3::new(vehicle[3], vehicle[4], vehicle[5]);
        let v = pose.rotation * Vector3::new(vehicle[0], vehicle[1], vehicle[2])
            + w.cross(&(pose.rotation * self.root_offset));
        let dofs: Vec<usize> = self.joints.iter().map(|j| j.dof).collect();
        let mb = self.rapier_mut(world)?;
        let mut u = mb.generalized_velocity_mut();
        for i in 0..3 {
            u[i] = v[i];
            u[3 + i] = w[i];
        }
        for (d, qd) in dofs.iter().zip(qdot) {
            u[*d] = *qd;
        }
        Ok(())
    }

    /// The time derivative of [`Multibody::vehicle_velocity`] (the body-frame components of
    /// its origin's velocity and its angular velocity) and the joints' accelerations (`q`'s
    /// order), for the generalized acceleration `acceleration` at the state where the
    /// vehicle is at `vehicle` and the generalized velocity is `velocity` (both in the layout
    /// of [`Multibody::generalized_velocity`]).
    pub fn accelerations(
        &self,
        vehicle: &Isometry3<f64>,
        velocity: &[f64],
        acceleration: &[f64],
    ) -> Result<(Vector6<f64>, Vec<f64>), SimError> {
        let n = 6 + self.joints.len();
        if acceleration.len() != n || velocity.len() != n {
            return Err(SimError::Invalid {
                what: "generalized velocity and acceleration".into(),
                message: format!(
                    "{} and {} entries, the multibody has {n}",
                    velocity.len(),
                    acceleration.len()
                ),
            });
        }
        let u = velocity;
        let pose = vehicle;
        let r = pose.rotation.inverse();
        let c = pose.rotation * self.root_offset;
        let (vc, w) = (
            Vector3::new(u[0], u[1], u[2]),
            Vector3::new(u[3], u[4], u[5]),
        );
        let (ac, dw) = (
            Vector3::new(acceleration[0], acceleration[1], acceleration[2]),
            Vector3::new(acceleration[3], acceleration[4], acceleration[5]),
        );
        // the origin is at −c from the centre of mass
        let vo = vc - w.cross(&c);
        let ao = ac - dw.cross(&c) - w.cross(&w.cross(&c));
        // d/dt (Rᵀ x) = Rᵀ ẋ − ω_b × Rᵀ x
        let wb = r * w;
        let lin = r * ao - wb.cross(&(r * vo));
        let ang = r * dw;
        let joints = self.joints.iter().map(|j| acceleration[j.dof]).collect();
        Ok((
            Vector6::new(lin.x, lin.y, lin.z, ang.x, ang.y, ang.z),
            joints,
        ))
    }

    /// Adds to every body the force of the part of its added mass rapier's scalar mass leaves
    /// out (`added_mass_remainder`): `−R Δ Rᵀ a_B` at its centre of buoyancy, with `a_B` that
    /// point's acceleration under the forces already on the bodies, solved with the whole
    /// added mass: `(A + Σ J_Bᵀ R Δ Rᵀ J_B) u̇ = Σ Jᵀ w`, `A` the mass matrix rapier builds,
    /// `J` each body's Jacobian, `w` the wrench on it, `J_B` its centre of buoyancy's. Call it
    /// once all the step's other forces are on the bodies, right before rapier's step.
    /// Velocity-product forces and constraint impulses (joint limits, contacts, a payload's
    /// joints) are not in `w`: they act through the isotropic part only. The matrix is summed
    /// body by body as `Jᵀ M̃ J` over the body's nonzero Jacobian columns, `M̃` its spatial
    /// mass with the remainder's share `J_B = P J`, into a workspace kept from call to call
    /// (no heap once sized).
    pub fn apply_added_mass_remainder(&mut self, world: &mut PhysicsWorld) -> Result<(), SimError> {
        if self
            .bodies
            .iter()
            .all(|b| b.added_mass_remainder == Vector3::zeros())
        {
            return Ok(());
        }
        let mut ws = std::mem::take(&mut self.added_mass);
        let solved = self.added_mass_forces(world, &mut ws);
        if solved.is_ok() {
            for r in &ws.points {
                if let Some(rb) = world.bodies.get_mut(r.handle) {
                    let (f, at) = (convert::to_vector(&r.force), convert::to_vector(&r.at));
                    rb.add_force_at_point(f, at, false);
                }
            }
        }
        ws.points.clear();
        self.added_mass = ws;
        solved
    }

    /// [`Multibody::apply_added_mass_remainder`]'s solve: the force on every body with a
    /// remainder, into `ws.points`.
    fn added_mass_forces(&self, world: &PhysicsWorld, ws: &mut Workspace) -> Result<(), SimError> {
        let mb = self.rapier(world)?;
        let n = mb.ndofs();
        ws.resize(n);
        let Workspace {
            mass,
            force,
            points,
        } = ws;
        for (b, body) in self.bodies.iter().enumerate() {
            let Some(rb) = world.bodies.get(body.handle) else {
                continue;
            };
            let jacobian = mb.body_jacobian(body.link);
            // a link's Jacobian is zero past its last ancestor's degrees of freedom: the
            // sums below run over its first `k` columns only
            let k = (0..n)
                .rev()
                .find(|&c| jacobian.column(c).iter().any(|v| *v != 0.0))
                .map_or(0, |c| c + 1);
            let jacobian = jacobian.columns(0, k);
            let pose = self.pose(world, b);
            let r = pose.rotation.to_rotation_matrix();
            // the body's spatial mass at its centre of mass: m and I, plus the remainder
            // Q = R Δ Rᵀ acting at the centre of buoyancy B, whose velocity is P u with
            // P = [1, −(B − c)×]: Pᵀ Q P
            let mut spatial = Matrix6::zeros();
            spatial
                .fixed_view_mut::<3, 3>(0, 0)
                .fill_diagonal(body.moved_mass);
            spatial
                .fixed_view_mut::<3, 3>(3, 3)
                .copy_from(&(r.matrix() * body.moved_inertia * r.matrix().transpose()));
            if body.added_mass_remainder != Vector3::zeros() {
                let cob = pose * nalgebra::Point3::from(body.hydro.centre_of_buoyancy);
                let arm = cob.coords - convert::vector(rb.center_of_mass());
                let mut p = Matrix3x6::identity();
                p.fixed_view_mut::<3, 3>(0, 3)
                    .copy_from(&-arm.cross_matrix());
                let q = r.matrix()
                    * Matrix3::from_diagonal(&body.added_mass_remainder)
                    * r.matrix().transpose();
                spatial += p.transpose() * q * p;
                points.push(Remainder {
                    handle: body.handle,
                    at: cob.coords,
                    q,
                    p,
                    link: body.link,
                    force: Vector3::zeros(),
                });
            }
            // (A + Σ J_Bᵀ Q J_B) += Jᵀ M J over the lower triangle; the generalized force Jᵀ w
            let wrench = Vector6::new(
                rb.user_force().x,
                rb.user_force().y,
                rb.user_force().z,
                rb.user_torque().x,
                rb.user_torque().y,
                rb.user_torque().z,
            );
            for c in 0..k {
                let weighted = spatial * jacobian.column(c);
                for row in c..k {
                    mass[(row, c)] += jacobian.column(row).dot(&weighted);
                }
                force[c] += jacobian.column(c).dot(&wrench);
            }
        }
        // nalgebra's Cholesky in place on the workspace's matrix (it reads the lower triangle)
        let matrix = std::mem::replace(mass, DMatrix::zeros(0, 0));
        let Some(chol) = nalgebra::Cholesky::new(matrix) else {
            return Err(SimError::Invalid {
                what: "multibody".into(),
                message: "its mass matrix with the added mass is not positive definite".into(),
            });
        };
        chol.solve_mut(force);
        *mass = chol.unpack();
        // −Q a_B, a_B = P J u̇ the centre of buoyancy's acceleration
        for r in points.iter_mut() {
            r.force = -(r.q * (r.p * (mb.body_jacobian(r.link) * &*force)));
        }
        Ok(())
    }
}
