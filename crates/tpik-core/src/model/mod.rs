//! The kinematic model of a vehicle-manipulator system: a floating vehicle carrying one or
//! more serial arms, as a tree of frames (Pinocchio's Model; its Data is [`Kinematics`]).
//!
//! Conventions (REP-103, as URDF): the world is ENU (x east, y north, z up), the vehicle body
//! frame FLU (x forward, y left, z up). `y = [q̇; v]`: the `N - 6` arm joint rates in the
//! model's joint order, then the vehicle velocity in its own frame, linear then angular
//! (the paper's eq. 8). Frame 0 is the vehicle; every other frame hangs from an earlier one
//! through a fixed, revolute or prismatic joint whose axis is expressed in the child frame.

mod kinematics;
mod manipulability;
#[cfg(feature = "urdf")]
pub mod urdf;

use nalgebra::{Isometry3, Quaternion, Translation3, Unit, UnitQuaternion, Vector3};

pub use kinematics::Kinematics;
pub use manipulability::{Manipulability, ManipulabilityRows};

use crate::error::{Error, Result};
use crate::scalar::Real;

/// The pose of a position and a quaternion `[x, y, z, w]` (the order of ROS messages, of
/// tpik-rt's protocol and of scipy): the quaternion as given when it is a unit one to
/// rounding (`|‖q‖² − 1| ≤ 4ε`: renormalizing it would only move its last bits, and a
/// controller fed over a wire should see the bits its sender's did), normalized otherwise.
/// The caller rejects quaternions far from unit (tpik-rt and tpik-ros2 refuse them).
pub fn pose_xyzw<T: Real>(position: [T; 3], orientation: [T; 4]) -> Isometry3<T> {
    let [x, y, z, w] = orientation;
    let q = Quaternion::new(w, x, y, z);
    let four = T::one() + T::one() + T::one() + T::one();
    let rotation = if (q.norm_squared() - T::one()).abs() <= four * T::EPSILON {
        UnitQuaternion::new_unchecked(q)
    } else {
        UnitQuaternion::new_normalize(q)
    };
    Isometry3::from_parts(
        Translation3::new(position[0], position[1], position[2]),
        rotation,
    )
}

/// How a frame moves relative to its parent.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Joint<T: Real> {
    /// Rigidly attached.
    Fixed,
    /// Rotation about `axis` (child frame) by the joint position `q[index]`.
    Revolute {
        /// Unit axis in the child frame.
        axis: Unit<Vector3<T>>,
        /// The joint's index in `q`.
        index: usize,
    },
    /// Translation along `axis` (child frame) by `q[index]`.
    Prismatic {
        /// Unit axis in the child frame.
        axis: Unit<Vector3<T>>,
        /// The joint's index in `q`.
        index: usize,
    },
}

/// One frame of the tree.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Frame<T: Real> {
    /// The parent frame (frame 0, the vehicle, is its own parent).
    pub parent: usize,
    /// The pose in the parent frame at `q = 0`.
    pub origin: Isometry3<T>,
    /// The joint to the parent.
    pub joint: Joint<T>,
}

/// Position and velocity limits of an arm joint (`±inf` when unlimited, e.g. continuous).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limits<T> {
    /// Lowest position.
    pub lower: T,
    /// Highest position.
    pub upper: T,
    /// Largest speed (`inf` when not given).
    pub velocity: T,
}

/// A vehicle-manipulator model with `N - 6` arm joints and at most `F` frames.
#[derive(Clone, Debug)]
pub struct Model<T: Real, const N: usize, const F: usize> {
    frames: [Frame<T>; F],
    frame_count: usize,
    joint_frames: [usize; N],
    limits: [Limits<T>; N],
    joint_count: usize,
}

impl<T: Real, const N: usize, const F: usize> Model<T, N, F> {
    /// A model holding only the vehicle frame; add the arms with [`add_frame`](Self::add_frame).
    pub fn new() -> Result<Self> {
        if N < 6 || F == 0 {
            return Err(Error::InvalidParameter {
                name: "N",
                value: N as f64,
                expected: "N >= 6 (y = [q̇; v] holds the 6 vehicle velocities) and F >= 1",
            });
        }
        let root = Frame {
            parent: 0,
            origin: Isometry3::identity(),
            joint: Joint::Fixed,
        };
        let free = Limits {
            lower: -T::one() / T::zero(),
            upper: T::one() / T::zero(),
            velocity: T::one() / T::zero(),
        };
        Ok(Self {
            frames: [root; F],
            frame_count: 1,
            joint_frames: [0; N],
            limits: [free; N],
            joint_count: 0,
        })
    }

    /// Number of arm joints the model holds: `N - 6`.
    pub const fn dof(&self) -> usize {
        N - 6
    }

    /// Number of frames.
    pub fn frame_count(&self) -> usize {
        self.frame_count
    }

    /// Number of joints added so far (equal to [`dof`](Self::dof) in a complete model).
    pub fn joint_count(&self) -> usize {
        self.joint_count
    }

    /// Frame `i`.
    pub fn frame(&self, i: usize) -> Option<&Frame<T>> {
        self.frames[..self.frame_count].get(i)
    }

    /// The frame moved by joint `j`.
    pub fn joint_frame(&self, j: usize) -> Option<usize> {
        (j < self.joint_count).then(|| self.joint_frames[j])
    }

    /// The limits of joint `j`.
    pub fn limits(&self, j: usize) -> Option<&Limits<T>> {
        self.limits[..self.joint_count].get(j)
    }

    /// Adds a frame under `parent`, at `origin` (pose in the parent at `q = 0`), moved by a
    /// joint of `kind` about or along `axis` (ignored for fixed frames), and returns its index.
    /// Actuated joints take the next index in `q`.
    pub fn add_frame(
        &mut self,
        parent: usize,
        origin: Isometry3<T>,
        kind: JointKind,
        axis: Vector3<T>,
        limits: Limits<T>,
    ) -> Result<usize> {
        if self.frame_count >= F {
            return Err(Error::Capacity {
                what: "frames",
                capacity: F,
            });
        }
        if parent >= self.frame_count {
            return Err(Error::InvalidParameter {
                name: "parent",
                value: parent as f64,
                expected: "an existing frame",
            });
        }
        let finite = origin.translation.vector.iter().all(|v| v.finite())
            && origin.rotation.coords.iter().all(|v| v.finite());
        if !finite {
            return Err(Error::InvalidParameter {
                name: "origin",
                value: f64::NAN,
                expected: "a finite pose",
            });
        }
        let joint = match kind {
            JointKind::Fixed => Joint::Fixed,
            JointKind::Revolute | JointKind::Prismatic => {
                if self.joint_count >= N - 6 {
                    return Err(Error::Capacity {
                        what: "arm joints (N - 6)",
                        capacity: N - 6,
                    });
                }
                let norm = axis.norm();
                if !(norm.finite() && norm > T::EPSILON) {
                    return Err(Error::InvalidParameter {
                        name: "axis",
                        value: norm.to_f64(),
                        expected: "a finite, non-zero joint axis",
                    });
                }
                if !(limits.lower <= limits.upper) {
                    return Err(Error::InvalidParameter {
                        name: "limits",
                        value: limits.lower.to_f64(),
                        expected: "lower <= upper, neither NaN",
                    });
                }
                if !(limits.velocity > T::zero()) {
                    return Err(Error::InvalidParameter {
                        name: "velocity",
                        value: limits.velocity.to_f64(),
                        expected: "a positive velocity limit (inf when none)",
                    });
                }
                let index = self.joint_count;
                self.joint_frames[index] = self.frame_count;
                self.limits[index] = limits;
                self.joint_count += 1;
                let axis = Unit::new_normalize(axis);
                if kind == JointKind::Revolute {
                    Joint::Revolute { axis, index }
                } else {
                    Joint::Prismatic { axis, index }
                }
            }
        };
        self.frames[self.frame_count] = Frame {
            parent,
            origin,
            joint,
        };
        self.frame_count += 1;
        Ok(self.frame_count - 1)
    }

    /// Checks that every one of the `N - 6` joints was added.
    pub fn complete(&self) -> Result<()> {
        if self.joint_count == N - 6 {
            Ok(())
        } else {
            Err(Error::InvalidParameter {
                name: "joints",
                value: self.joint_count as f64,
                expected: "exactly N - 6 actuated joints",
            })
        }
    }

    /// `true` when frame `ancestor` is `frame` or one of its ancestors.
    pub fn is_ancestor(&self, ancestor: usize, frame: usize) -> bool {
        let mut f = frame;
        loop {
            if f == ancestor {
                return true;
            }
            if f == 0 || f >= self.frame_count {
                return false;
            }
            f = self.frames[f].parent;
        }
    }
}

/// The kind of joint of [`Model::add_frame`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JointKind {
    /// Rigid.
    Fixed,
    /// Rotation about the axis.
    Revolute,
    /// Translation along the axis.
    Prismatic,
}
