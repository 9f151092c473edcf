//! `tpik.Task`: one objective of the task library, as data (the stack file's `[[level.task]]`).

use numpy::{PyArray1, PyArray2, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyAny;

use tpik_core::config::{GoalConfig, PoseConfig, RowsConfig, TaskConfig};

use crate::arrays::{pose, vector};
use crate::errors::value;
use crate::robot::Robot;

/// One objective: build it with a constructor (`Task.joint_limits(...)`, ...), put it in a
/// `Controller`'s levels, or evaluate its rows with `rows(robot, q, vehicle_pose, object_pose)`.
#[pyclass(module = "tpik._tpik", frozen)]
#[derive(Clone, Debug)]
pub struct Task {
    pub(crate) config: TaskConfig,
}

fn goal(pose4: &Bound<'_, PyAny>, relative_to: &str) -> PyResult<GoalConfig> {
    let p = pose(pose4, "goal")?;
    let (r, pitch, y) = p.rotation.euler_angles();
    let t = p.translation.vector;
    let cfg = PoseConfig {
        xyz: [t.x, t.y, t.z],
        rpy: [r, pitch, y],
    };
    match relative_to {
        "object" => Ok(GoalConfig::Object(cfg)),
        "world" => Ok(GoalConfig::World(cfg)),
        other => Err(value(format!(
            "`relative_to` must be \"object\" or \"world\", got {other:?}"
        ))),
    }
}

fn rows_config(rows: &str) -> PyResult<RowsConfig> {
    match rows {
        "full" => Ok(RowsConfig::Full),
        "position" => Ok(RowsConfig::Position),
        other => Err(value(format!(
            "`rows` must be \"full\" or \"position\", got {other:?}"
        ))),
    }
}

impl Task {
    pub(crate) fn is_equality_config(&self) -> bool {
        matches!(
            self.config,
            TaskConfig::FramePosition { .. }
                | TaskConfig::FrameOrientation { .. }
                | TaskConfig::VehicleHeading { .. }
                | TaskConfig::ArmPosture { .. }
                | TaskConfig::Closure { .. }
        )
    }
}

#[pymethods]
impl Task {
    /// Joint limits (eq. 1): one inequality row per arm joint, active within `band` of a limit.
    #[staticmethod]
    #[pyo3(signature = (band, gain = 1.0))]
    fn joint_limits(band: f64, gain: f64) -> Self {
        Self {
            config: TaskConfig::JointLimits { band, gain },
        }
    }

    /// Manipulability μ ≥ min (eq. 2) of the chain to `frame`.
    #[staticmethod]
    #[pyo3(signature = (frame, min, band, gain = 1.0, rows = "full"))]
    fn manipulability(frame: String, min: f64, band: f64, gain: f64, rows: &str) -> PyResult<Self> {
        Ok(Self {
            config: TaskConfig::Manipulability {
                frame,
                min,
                band,
                gain,
                rows: rows_config(rows)?,
            },
        })
    }

    /// The object within `max` radians of the optical (z) axis of frame `camera` (eq. 3).
    #[staticmethod]
    #[pyo3(signature = (camera, max, band, gain = 1.0))]
    fn camera_centering(camera: String, max: f64, band: f64, gain: f64) -> Self {
        Self {
            config: TaskConfig::CameraCentering {
                camera,
                max,
                band,
                gain,
            },
        }
    }

    /// The origin of `frame` within `max` metres of the object's vertical (eq. 3).
    #[staticmethod]
    #[pyo3(signature = (frame, max, band, gain = 1.0))]
    fn horizontal_distance(frame: String, max: f64, band: f64, gain: f64) -> Self {
        Self {
            config: TaskConfig::HorizontalDistance {
                frame,
                max,
                band,
                gain,
            },
        }
    }

    /// The origin of `frame` between `min` and `max` metres above the object (eq. 3).
    #[staticmethod]
    #[pyo3(signature = (frame, min, max, band, gain = 1.0))]
    fn altitude(frame: String, min: f64, max: f64, band: f64, gain: f64) -> Self {
        Self {
            config: TaskConfig::Altitude {
                frame,
                min,
                max,
                band,
                gain,
            },
        }
    }

    /// The vehicle's tilt at most `max` radians (eq. 4).
    #[staticmethod]
    #[pyo3(signature = (max, band, gain = 1.0))]
    fn tilt(max: f64, band: f64, gain: f64) -> Self {
        Self {
            config: TaskConfig::Tilt { max, band, gain },
        }
    }

    /// `frame`'s origin to the goal's (eq. 5): `goal` a 4×4 pose relative to the object or the
    /// world.
    #[staticmethod]
    #[pyo3(signature = (frame, goal, gain = 1.0, max_speed = f64::INFINITY, relative_to = "object"))]
    fn frame_position(
        frame: String,
        goal: &Bound<'_, PyAny>,
        gain: f64,
        max_speed: f64,
        relative_to: &str,
    ) -> PyResult<Self> {
        Ok(Self {
            config: TaskConfig::FramePosition {
                frame,
                goal: self::goal(goal, relative_to)?,
                gain,
                max_speed,
            },
        })
    }

    /// `frame`'s orientation to the goal's (eq. 5).
    #[staticmethod]
    #[pyo3(signature = (frame, goal, gain = 1.0, max_speed = f64::INFINITY, relative_to = "object"))]
    fn frame_orientation(
        frame: String,
        goal: &Bound<'_, PyAny>,
        gain: f64,
        max_speed: f64,
        relative_to: &str,
    ) -> PyResult<Self> {
        Ok(Self {
            config: TaskConfig::FrameOrientation {
                frame,
                goal: self::goal(goal, relative_to)?,
                gain,
                max_speed,
            },
        })
    }

    /// The vehicle's heading to `yaw` radians (from east, counter-clockwise).
    #[staticmethod]
    #[pyo3(signature = (yaw, gain = 1.0))]
    fn vehicle_heading(yaw: f64, gain: f64) -> Self {
        Self {
            config: TaskConfig::VehicleHeading { yaw, gain },
        }
    }

    /// Every arm joint to `reference`.
    #[staticmethod]
    #[pyo3(signature = (reference, gain = 1.0))]
    fn arm_posture(reference: &Bound<'_, PyAny>, gain: f64) -> PyResult<Self> {
        Ok(Self {
            config: TaskConfig::ArmPosture {
                reference: vector(reference, "reference", None)?,
                gain,
            },
        })
    }

    /// Two hands holding one object (eqs. 26-29): frame `b` held at `relative` (a 4×4 pose
    /// of `b` in `a`), six equality rows, drift corrected with `gain`.
    #[staticmethod]
    #[pyo3(signature = (a, b, relative, gain = 1.0))]
    fn closure(a: String, b: String, relative: &Bound<'_, PyAny>, gain: f64) -> PyResult<Self> {
        let p = pose(relative, "relative")?;
        let (r, pitch, y) = p.rotation.euler_angles();
        let t = p.translation.vector;
        Ok(Self {
            config: TaskConfig::Closure {
                a,
                b,
                relative: PoseConfig {
                    xyz: [t.x, t.y, t.z],
                    rpy: [r, pitch, y],
                },
                gain,
            },
        })
    }

    /// The task's type, as in a stack file.
    #[getter]
    fn kind(&self) -> &'static str {
        self.config.kind()
    }

    /// Whether it is an equality objective (its level solves with one activation).
    #[getter]
    fn is_equality(&self) -> bool {
        self.is_equality_config()
    }

    /// The rows the task writes for a state: `(J (k, n_dof), activation (k,), reference (k,),
    /// value, activation_max)`, `value` the task's variable (σ, or the norm of its error).
    #[pyo3(signature = (robot, q, vehicle_pose = None, object_pose = None))]
    #[allow(clippy::type_complexity)]
    fn rows<'py>(
        &self,
        py: Python<'py>,
        robot: &Robot,
        q: &Bound<'_, PyAny>,
        vehicle_pose: Option<&Bound<'_, PyAny>>,
        object_pose: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<(
        Bound<'py, PyArray2<f64>>,
        Bound<'py, PyArray1<f64>>,
        Bound<'py, PyArray1<f64>>,
        f64,
        f64,
    )> {
        let n = robot.inner.n();
        let q = vector(q, "q", Some(n - 6))?;
        let vehicle = match vehicle_pose {
            Some(p) => pose(p, "vehicle_pose")?,
            None => nalgebra::Isometry3::identity(),
        };
        let object = match object_pose {
            Some(p) => pose(p, "object_pose")?,
            None => nalgebra::Isometry3::identity(),
        };
        let r = robot
            .inner
            .task_rows(&self.config, &robot.names, &q, &vehicle, &object)
            .map_err(crate::errors::any)?;
        let k = r.a.len();
        Ok((
            PyArray1::from_vec(py, r.j).reshape([k, n])?,
            PyArray1::from_vec(py, r.a),
            PyArray1::from_vec(py, r.x),
            r.value,
            r.activation,
        ))
    }

    /// `Task.camera_centering(camera="camera", max=0.35, band=0.1, gain=1.0)`: the
    /// constructor's name and the task's fields.
    fn __repr__(&self) -> String {
        let debug = format!("{:?}", self.config);
        let fields = match (debug.find('{'), debug.rfind('}')) {
            (Some(a), Some(b)) if a < b => debug[a + 1..b].trim().replace(": ", "="),
            _ => String::new(),
        };
        format!("Task.{}({fields})", self.config.kind())
    }
}
