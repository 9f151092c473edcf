//! The task library: one small type per objective (the paper's section 3.1 and the generic
//! ones), each writing the rows (Jacobian row, activation, reference rate) the engine takes.
//!
//! Every task implements [`Task`]; a level of the hierarchy is the rows of one or more
//! tasks. Inequality tasks are scalar, `σ` with `σ̇ = nᵀH y` (eq. 9), activated by their window
//! (section 3.3); equality tasks give error-vector rows with `ṡ̄ = -γ s` (eq. 12).

mod altitude;
mod any;
mod camera;
mod closure;
mod distance;
mod frame_orientation;
mod frame_position;
mod heading;
mod held_object;
mod joint_limits;
mod manipulability;
mod posture;
mod tilt;

use nalgebra::{Isometry3, SVector, Vector3};

pub use altitude::Altitude;
pub use any::AnyTask;
pub use camera::CameraCentering;
pub use closure::Closure;
pub use distance::HorizontalDistance;
pub use frame_orientation::FrameOrientation;
pub use frame_position::FramePosition;
pub use heading::VehicleHeading;
pub use held_object::HeldObject;
pub use joint_limits::JointLimits;
pub use manipulability::ManipulabilityTask;
pub use posture::ArmPosture;
pub use tilt::Tilt;

use crate::error::{Error, Result};
use crate::hierarchy::LevelRows;
use crate::model::{Kinematics, Model};
use crate::scalar::Real;

/// What the tasks read: the model, its kinematics at the current state, and the pose of the
/// object of the intervention as last perceived (world).
pub struct Context<'a, T: Real, const N: usize, const F: usize> {
    /// The model.
    pub model: &'a Model<T, N, F>,
    /// Forward kinematics at the measured state.
    pub kinematics: &'a Kinematics<T, N, F>,
    /// The object's pose in the world.
    pub object: &'a Isometry3<T>,
}

/// Where rows go: a level being assembled.
pub trait Rows<T: Real, const N: usize> {
    /// Adds one row (the Jacobian row transposed, its activation and reference).
    fn push(&mut self, jacobian_row: &SVector<T, N>, activation: T, reference: T) -> Result<()>;
}

impl<T: Real, const N: usize, const R: usize> Rows<T, N> for LevelRows<T, N, R> {
    fn push(&mut self, jacobian_row: &SVector<T, N>, activation: T, reference: T) -> Result<()> {
        LevelRows::push(self, jacobian_row, activation, reference)
    }
}

/// What a task reports after writing its rows, for logs and plots.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TaskState<T> {
    /// The task's variable: `σ` of a scalar objective, `‖s‖` of an error vector (the largest
    /// margin violation for joint limits).
    pub value: T,
    /// The largest activation of its rows.
    pub activation: T,
}

/// One objective.
pub trait Task<T: Real, const N: usize, const F: usize> {
    /// The number of rows the task writes.
    fn rows(&self) -> usize;
    /// `true` for an equality objective (activation 1 on every row).
    fn is_equality(&self) -> bool;
    /// Writes the task's rows for the current state: what a task implements. Callers use
    /// [`write`](Self::write), which checks them.
    fn write_rows(
        &self,
        ctx: &Context<'_, T, N, F>,
        out: &mut dyn Rows<T, N>,
    ) -> Result<TaskState<T>>;
    /// Writes the task's rows for the current state, checked: a row with a NaN or infinite
    /// entry, an activation outside `[0, 1]` or a non-finite variable (a state or parameters
    /// beyond what the task's arithmetic represents, e.g. positions of 1e300 m) is an
    /// [`Error::TaskOutput`], before the row reaches `out`.
    fn write(&self, ctx: &Context<'_, T, N, F>, out: &mut dyn Rows<T, N>) -> Result<TaskState<T>> {
        let mut checked = Checked { out, row: 0 };
        let state = self.write_rows(ctx, &mut checked)?;
        if !(state.value.finite() && state.activation >= T::zero() && state.activation <= T::one())
        {
            return Err(Error::TaskOutput {
                task: None,
                input: crate::error::Input::Value,
                row: 0,
                col: 0,
            });
        }
        Ok(state)
    }
}

/// Rows checked on their way to `out` (see [`Task::write`]).
struct Checked<'a, T, const N: usize> {
    out: &'a mut dyn Rows<T, N>,
    row: usize,
}

impl<T: Real, const N: usize> Rows<T, N> for Checked<'_, T, N> {
    fn push(&mut self, jacobian_row: &SVector<T, N>, activation: T, reference: T) -> Result<()> {
        use crate::error::Input;
        let row = self.row;
        self.row += 1;
        let bad = |input, col| {
            Err(Error::TaskOutput {
                task: None,
                input,
                row,
                col,
            })
        };
        if let Some(col) = jacobian_row.iter().position(|v| !v.finite()) {
            return bad(Input::Jacobian, col);
        }
        if !(activation >= T::zero() && activation <= T::one()) {
            return bad(Input::Activation, 0);
        }
        if !reference.finite() {
            return bad(Input::Reference, 0);
        }
        self.out.push(jacobian_row, activation, reference)
    }
}

/// A goal pose for a frame: fixed in the world, or relative to the object.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Goal<T: Real> {
    /// A pose in the world.
    World(Isometry3<T>),
    /// A pose in the object's frame (a grasp pose, a stand-off).
    Object(Isometry3<T>),
}

impl<T: Real> Goal<T> {
    /// The goal in the world for the object's current pose.
    pub fn resolve(&self, object: &Isometry3<T>) -> Isometry3<T> {
        match self {
            Goal::World(g) => *g,
            Goal::Object(offset) => object * offset,
        }
    }
}

/// Checks a goal's pose (finite, a unit rotation) and returns the goal.
pub(crate) fn checked<T: Real>(goal: Goal<T>) -> Result<Goal<T>> {
    let (Goal::World(p) | Goal::Object(p)) = &goal;
    crate::error::check_pose("goal", p)?;
    Ok(goal)
}

/// Checks and returns a positive gain.
pub(crate) fn gain<T: Real>(gain: T) -> Result<T> {
    if gain.finite() && gain >= T::zero() {
        Ok(gain)
    } else {
        Err(Error::InvalidParameter {
            name: "gain",
            value: gain.to_f64(),
            expected: "a finite, non-negative gain",
        })
    }
}

/// Checks and returns a positive speed limit (`inf` for none).
pub(crate) fn speed<T: Real>(max: T) -> Result<T> {
    if max > T::zero() {
        Ok(max)
    } else {
        Err(Error::InvalidParameter {
            name: "max_speed",
            value: max.to_f64(),
            expected: "a positive speed (inf for none)",
        })
    }
}

/// `v` scaled down to norm `max` if longer.
pub(crate) fn clamp_norm<T: Real>(v: Vector3<T>, max: T) -> Vector3<T> {
    let n = v.norm();
    if n > max { v * (max / n) } else { v }
}

/// Row `r` of `j` as a column.
pub(crate) fn row<T: Real, const N: usize>(
    j: &nalgebra::SMatrix<T, 6, N>,
    r: usize,
) -> SVector<T, N> {
    j.row(r).transpose()
}

/// `Σᵢ cᵢ · row i` of `j` over rows `rows`, as a column.
pub(crate) fn combine<T: Real, const N: usize>(
    j: &nalgebra::SMatrix<T, 6, N>,
    first: usize,
    c: &Vector3<T>,
) -> SVector<T, N> {
    let mut out = SVector::<T, N>::zeros();
    for k in 0..3 {
        out += row(j, first + k) * c[k];
    }
    out
}

/// Checks a frame index against the model.
pub(crate) fn frame<T: Real, const N: usize, const F: usize>(
    model: &Model<T, N, F>,
    f: usize,
) -> Result<usize> {
    if f < model.frame_count() {
        Ok(f)
    } else {
        Err(Error::InvalidParameter {
            name: "frame",
            value: f as f64,
            expected: "a frame of the model",
        })
    }
}
