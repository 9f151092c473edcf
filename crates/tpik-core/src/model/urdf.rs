//! Loading a [`Model`] from URDF (feature `urdf`, which brings `std`: loading allocates,
//! evaluating the model never does).
//!
//! The root link is the vehicle (the only floating body). Every other link becomes a frame,
//! in depth-first order from the root, children in the order their joints appear in the file;
//! actuated joints (revolute, continuous, prismatic) take the indices of `q` in that order.

extern crate std;

use std::collections::HashMap;
use std::format;
use std::path::Path;
use std::string::{String, ToString};
use std::vec::Vec;

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

use super::{JointKind, Limits, Model};
use crate::scalar::Real;

/// A URDF that cannot become a model: the file, the element and the field at fault.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct UrdfError {
    /// The file (or `<string>`).
    pub file: String,
    /// The element, e.g. `joint "elbow"` or `robot`.
    pub element: String,
    /// The field, e.g. `origin.xyz` (empty when the element as a whole is at fault).
    pub field: String,
    /// What is wrong.
    pub message: String,
}

impl core::fmt::Display for UrdfError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "{}: {}", self.file, self.element)?;
        if !self.field.is_empty() {
            write!(f, ", {}", self.field)?;
        }
        write!(f, ": {}", self.message)
    }
}

impl std::error::Error for UrdfError {}

/// The names of a loaded model's frames (its links) and joints, by index.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Names {
    /// The robot's name.
    pub robot: String,
    /// Link name of each frame (frame 0 is the vehicle).
    pub frames: Vec<String>,
    /// Name of each actuated joint, in `q` order.
    pub joints: Vec<String>,
}

impl Names {
    /// The frame of link `name`.
    pub fn frame(&self, name: &str) -> Option<usize> {
        self.frames.iter().position(|n| n == name)
    }

    /// The index in `q` of joint `name`.
    pub fn joint(&self, name: &str) -> Option<usize> {
        self.joints.iter().position(|n| n == name)
    }
}

/// The number of actuated (revolute, continuous, prismatic) joints of a URDF file: the
/// model's `N - 6`, for callers that choose `N` at run time.
pub fn actuated_joints(path: impl AsRef<Path>) -> Result<usize, UrdfError> {
    let path = path.as_ref();
    let file = path.display().to_string();
    let fail = |element: &str, message: String| UrdfError {
        file: file.clone(),
        element: element.into(),
        field: String::new(),
        message,
    };
    let xml = std::fs::read_to_string(path).map_err(|e| fail("file", e.to_string()))?;
    actuated_joints_of(&xml, &file)
}

/// The number of actuated joints of URDF text; `file` names it in errors.
pub fn actuated_joints_of(xml: &str, file: &str) -> Result<usize, UrdfError> {
    Ok(actuated(&read(xml, file)?))
}

/// Reads and checks a URDF file.
pub fn load<T: Real, const N: usize, const F: usize>(
    path: impl AsRef<Path>,
) -> Result<(Model<T, N, F>, Names), UrdfError> {
    let path = path.as_ref();
    let file = path.display().to_string();
    let xml = std::fs::read_to_string(path).map_err(|e| UrdfError {
        file: file.clone(),
        element: "file".into(),
        field: String::new(),
        message: e.to_string(),
    })?;
    parse(&xml, &file)
}

/// Checks and converts URDF text; `file` names it in errors.
pub fn parse<T: Real, const N: usize, const F: usize>(
    xml: &str,
    file: &str,
) -> Result<(Model<T, N, F>, Names), UrdfError> {
    let err = |element: String, field: &str, message: String| UrdfError {
        file: file.into(),
        element,
        field: field.into(),
        message,
    };
    let robot = read(xml, file)?;
    let mut links: HashMap<&str, usize> = HashMap::new();
    for (i, link) in robot.links.iter().enumerate() {
        if links.insert(link.name.as_str(), i).is_some() {
            return Err(err(
                format!("link \"{}\"", link.name),
                "name",
                "defined twice".into(),
            ));
        }
    }
    let mut parent_joint: Vec<Option<usize>> = std::vec![None; robot.links.len()];
    let mut children: Vec<Vec<usize>> = std::vec![Vec::new(); robot.links.len()];
    let mut joint_names: HashMap<&str, ()> = HashMap::new();
    for (ji, joint) in robot.joints.iter().enumerate() {
        let element = format!("joint \"{}\"", joint.name);
        if joint_names.insert(joint.name.as_str(), ()).is_some() {
            return Err(err(element, "name", "defined twice".into()));
        }
        let parent = *links.get(joint.parent.link.as_str()).ok_or_else(|| {
            err(
                element.clone(),
                "parent",
                format!("link \"{}\" is not defined", joint.parent.link),
            )
        })?;
        let child = *links.get(joint.child.link.as_str()).ok_or_else(|| {
            err(
                element.clone(),
                "child",
                format!("link \"{}\" is not defined", joint.child.link),
            )
        })?;
        if let Some(other) = parent_joint[child] {
            return Err(err(
                element,
                "child",
                format!(
                    "link \"{}\" already has a parent through joint \"{}\": a link has one parent",
                    joint.child.link, robot.joints[other].name
                ),
            ));
        }
        parent_joint[child] = Some(ji);
        children[parent].push(ji);
    }
    let roots: Vec<usize> = (0..robot.links.len())
        .filter(|&i| parent_joint[i].is_none())
        .collect();
    let root = match roots.as_slice() {
        [r] => *r,
        [] => {
            return Err(err(
                "robot".into(),
                "joint",
                "every link has a parent: the joints form a cycle (no root link for the vehicle)"
                    .into(),
            ));
        }
        many => {
            let names: Vec<&str> = many.iter().map(|&i| robot.links[i].name.as_str()).collect();
            return Err(err(
                "robot".into(),
                "link",
                format!(
                    "links {names:?} have no parent: the model must be one tree rooted at the vehicle"
                ),
            ));
        }
    };

    let mut model = Model::<T, N, F>::new().map_err(|e| err("robot".into(), "", e.to_string()))?;
    let mut names = Names {
        robot: robot.name.clone(),
        frames: std::vec![robot.links[root].name.clone()],
        joints: Vec::new(),
    };
    let actuated = actuated(&robot);
    if actuated != N - 6 {
        return Err(err(
            format!("robot \"{}\"", robot.name),
            "joint",
            format!(
                "{actuated} actuated joints, but the model type holds N - 6 = {} (N = {N} counts the 6 vehicle velocities)",
                N - 6
            ),
        ));
    }
    if robot.links.len() > F {
        return Err(err(
            format!("robot \"{}\"", robot.name),
            "link",
            format!(
                "{} links, more than the model's {F} frames",
                robot.links.len()
            ),
        ));
    }

    // depth first from the root, children in file order: (joint, parent frame)
    let mut stack: Vec<(usize, usize)> = children[root].iter().rev().map(|&j| (j, 0)).collect();
    let mut visited = 1;
    while let Some((ji, frame)) = stack.pop() {
        {
            let joint = &robot.joints[ji];
            let element = format!("joint \"{}\"", joint.name);
            let kind = match &joint.joint_type {
                urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous => {
                    JointKind::Revolute
                }
                urdf_rs::JointType::Prismatic => JointKind::Prismatic,
                urdf_rs::JointType::Fixed => JointKind::Fixed,
                other => {
                    return Err(err(
                        element,
                        "type",
                        format!(
                            "{other:?} joints cannot be inside the model: the vehicle is its only floating body"
                        ),
                    ));
                }
            };
            let xyz = finite3(&joint.origin.xyz.0)
                .ok_or_else(|| err(element.clone(), "origin.xyz", "not a finite vector".into()))?;
            let rpy = finite3(&joint.origin.rpy.0)
                .ok_or_else(|| err(element.clone(), "origin.rpy", "not a finite vector".into()))?;
            let origin = Isometry3::from_parts(
                Translation3::new(T::lit(xyz[0]), T::lit(xyz[1]), T::lit(xyz[2])),
                UnitQuaternion::from_euler_angles(T::lit(rpy[0]), T::lit(rpy[1]), T::lit(rpy[2])),
            );
            let mut axis = Vector3::zeros();
            let mut limits = Limits {
                lower: -T::one() / T::zero(),
                upper: T::one() / T::zero(),
                velocity: T::one() / T::zero(),
            };
            if kind != JointKind::Fixed {
                let a = finite3(&joint.axis.xyz.0).ok_or_else(|| {
                    err(element.clone(), "axis.xyz", "not a finite vector".into())
                })?;
                if a.iter().all(|v| *v == 0.0) {
                    return Err(err(
                        element,
                        "axis.xyz",
                        "the zero vector is not an axis".into(),
                    ));
                }
                axis = Vector3::new(T::lit(a[0]), T::lit(a[1]), T::lit(a[2]));
                let l = &joint.limit;
                if !(l.velocity.is_finite() && l.velocity >= 0.0) {
                    return Err(err(
                        element,
                        "limit.velocity",
                        format!("{} is not a finite, non-negative speed", l.velocity),
                    ));
                }
                if l.velocity > 0.0 {
                    limits.velocity = T::lit(l.velocity);
                }
                if joint.joint_type != urdf_rs::JointType::Continuous {
                    if !(l.lower.is_finite() && l.upper.is_finite()) {
                        return Err(err(
                            element,
                            "limit",
                            "lower and upper must be finite".into(),
                        ));
                    }
                    if l.lower > l.upper {
                        return Err(err(
                            element,
                            "limit",
                            format!("lower {} is above upper {}", l.lower, l.upper),
                        ));
                    }
                    limits.lower = T::lit(l.lower);
                    limits.upper = T::lit(l.upper);
                }
            }
            let child_frame = model
                .add_frame(frame, origin, kind, axis, limits)
                .map_err(|e| err(element.clone(), "", e.to_string()))?;
            names.frames.push(joint.child.link.clone());
            if kind != JointKind::Fixed {
                names.joints.push(joint.name.clone());
            }
            let child = links[joint.child.link.as_str()];
            stack.extend(children[child].iter().rev().map(|&j| (j, child_frame)));
            visited += 1;
        }
    }
    if visited != robot.links.len() {
        let lost: Vec<&str> = (0..robot.links.len())
            .filter(|&i| !names.frames.contains(&robot.links[i].name))
            .map(|i| robot.links[i].name.as_str())
            .collect();
        return Err(err(
            "robot".into(),
            "joint",
            format!(
                "links {lost:?} are not reachable from the root link: their joints form a cycle"
            ),
        ));
    }
    model
        .complete()
        .map_err(|e| err("robot".into(), "joint", e.to_string()))?;
    Ok((model, names))
}

/// Parses URDF text, naming the joint whose type URDF does not define.
fn read(xml: &str, file: &str) -> Result<urdf_rs::Robot, UrdfError> {
    let err = |element: String, field: &str, message: String| UrdfError {
        file: file.into(),
        element,
        field: field.into(),
        message,
    };
    check_joint_types(xml).map_err(|(name, kind)| {
        err(
            format!("joint \"{name}\""),
            "type",
            format!(
                "unknown joint type \"{kind}\" (URDF has revolute, continuous, prismatic, fixed, floating, planar)"
            ),
        )
    })?;
    urdf_rs::read_from_string(xml).map_err(|e| err("robot".into(), "", e.to_string()))
}

/// Finds a `<joint>` whose `type` attribute URDF does not define, before the XML parser
/// reports it without saying which joint: `(name, type)`.
fn check_joint_types(xml: &str) -> Result<(), (String, String)> {
    const KNOWN: [&str; 7] = [
        "revolute",
        "continuous",
        "prismatic",
        "fixed",
        "floating",
        "planar",
        "spherical",
    ];
    let attr = |tag: &str, key: &str| -> Option<String> {
        let start = tag.find(&format!("{key}=\""))? + key.len() + 2;
        let end = tag[start..].find('"')?;
        Some(tag[start..start + end].to_string())
    };
    let mut rest = xml;
    while let Some(i) = rest.find("<joint") {
        let after = &rest[i + 6..];
        rest = after;
        if !after.starts_with(char::is_whitespace) {
            continue;
        }
        let tag = &after[..after.find('>').unwrap_or(after.len())];
        if let Some(kind) = attr(tag, " type").or_else(|| attr(tag, "\ttype"))
            && !KNOWN.contains(&kind.as_str())
        {
            return Err((attr(tag, "name").unwrap_or_default(), kind));
        }
    }
    Ok(())
}

/// The number of revolute, continuous and prismatic joints.
fn actuated(robot: &urdf_rs::Robot) -> usize {
    robot
        .joints
        .iter()
        .filter(|j| {
            matches!(
                j.joint_type,
                urdf_rs::JointType::Revolute
                    | urdf_rs::JointType::Continuous
                    | urdf_rs::JointType::Prismatic
            )
        })
        .count()
}

fn finite3(v: &[f64; 3]) -> Option<[f64; 3]> {
    v.iter().all(|x| x.is_finite()).then_some(*v)
}
