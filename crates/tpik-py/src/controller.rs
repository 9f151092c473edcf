//! `tpik.Controller`: the kinematic control layer, from a stack file or Python tasks.

use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::PyAny;

use tpik_core::config::{
    AlgorithmConfig, LeastPriorityConfig, LevelConfig, SolverConfig, StackConfig, VelocityLimits,
};
use tpik_core::dynamic::{self, AnyController, StepInfo};

use crate::arrays::{pose, vector};
use crate::errors::{display, value};
use crate::hierarchy::LevelReport;
use crate::robot::Robot;
use crate::tasks::Task;

/// One task's report after a step.
#[pyclass(module = "tpik._tpik", get_all, frozen)]
#[derive(Clone, Debug)]
pub struct TaskState {
    /// `level: type`.
    pub name: String,
    /// The task's variable (σ, or the norm of its error).
    pub value: f64,
    /// Its largest activation.
    pub activation: f64,
}

#[pymethods]
impl TaskState {
    fn __repr__(&self) -> String {
        format!(
            "TaskState(name={:?}, value={:.4e}, activation={:.3})",
            self.name, self.value, self.activation
        )
    }
}

/// The kinematic control layer (the paper's KCL): a stack of tasks updated from the measured
/// state and solved into y. Build it from a stack file (`Controller.from_toml`) or from
/// Python tasks (`Controller(robot, levels)`).
#[pyclass(module = "tpik._tpik")]
pub struct Controller {
    inner: Box<dyn AnyController>,
    names: Vec<String>,
    n: usize,
    last: Option<StepInfo>,
}

impl Controller {
    fn build(robot: &Robot, stack: &StackConfig, file: &str) -> PyResult<Self> {
        let inner = robot
            .inner
            .controller(stack, &robot.names, file)
            .map_err(crate::errors::any)?;
        Ok(Self {
            inner,
            names: stack.task_names(),
            n: robot.inner.n(),
            last: None,
        })
    }
}

#[pymethods]
impl Controller {
    /// A controller for `robot` from Python: `levels` a list of levels, each a list of
    /// `Task`s (a level whose tasks are all equalities is solved as an equality level);
    /// `least_priority` the (arm, vehicle) weights of eq. (24); `velocity_limits` an optional
    /// (vehicle linear, vehicle angular) bound, the joints taking their URDF limits.
    #[new]
    #[pyo3(signature = (robot, levels, algorithm = "icat", lam = 1e-4, threshold = 1e-2, eta = 1.0, least_priority = (0.0, 1.0), velocity_limits = None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        robot: &Robot,
        levels: Vec<Vec<PyRef<'_, Task>>>,
        algorithm: &str,
        lam: f64,
        threshold: f64,
        eta: f64,
        least_priority: (f64, f64),
        velocity_limits: Option<(f64, f64)>,
    ) -> PyResult<Self> {
        let algorithm = match algorithm {
            "icat" => AlgorithmConfig::Icat,
            "paper" => AlgorithmConfig::Paper,
            other => {
                return Err(value(format!(
                    "`algorithm` must be \"icat\" or \"paper\", got {other:?}"
                )));
            }
        };
        if levels.is_empty() {
            return Err(value("`levels` must hold at least one level"));
        }
        let stack = StackConfig {
            solver: SolverConfig {
                algorithm,
                lambda: lam,
                threshold,
                eta,
            },
            least_priority: LeastPriorityConfig {
                arm: least_priority.0,
                vehicle: least_priority.1,
            },
            velocity_limits: velocity_limits.map(|(lin, ang)| VelocityLimits {
                joints_from_urdf: true,
                vehicle_linear: lin,
                vehicle_angular: ang,
                floor: 0.1,
            }),
            vehicle: Default::default(),
            actions: Vec::new(),
            levels: levels
                .into_iter()
                .enumerate()
                .map(|(i, tasks)| LevelConfig {
                    name: Some(format!("level {}", i + 1)),
                    equality: !tasks.is_empty() && tasks.iter().all(|t| t.is_equality_config()),
                    tasks: tasks.iter().map(|t| t.config.clone()).collect(),
                })
                .collect(),
        };
        Self::build(robot, &stack, "<python>")
    }

    /// A controller for `robot` from a TOML stack file (see config/trident.toml).
    #[staticmethod]
    fn from_toml(robot: &Robot, path: &str) -> PyResult<Self> {
        let stack = tpik_core::config::load(path).map_err(display)?;
        Self::build(robot, &stack, path)
    }

    /// One control step: joint positions `q`, the vehicle's and the object's poses (world:
    /// 4×4, or `(position, quaternion x, y, z, w)` taken as tpik-rt and tpik-ros2 take a
    /// pose off the wire), optionally the measured vehicle velocity (6,) for the arm-vehicle
    /// coordination, and the time (s, for action transitions). Returns y (n_dof,).
    #[pyo3(signature = (q, vehicle_pose, object_pose, vehicle_velocity = None, time = 0.0))]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        q: &Bound<'_, PyAny>,
        vehicle_pose: &Bound<'_, PyAny>,
        object_pose: &Bound<'_, PyAny>,
        vehicle_velocity: Option<&Bound<'_, PyAny>>,
        time: f64,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let q = vector(q, "q", Some(self.n - 6))?;
        if let Some(i) = q.iter().position(|v| !v.is_finite()) {
            return Err(value(format!("`q`[{i}] is NaN or infinite")));
        }
        let vehicle = pose(vehicle_pose, "vehicle_pose")?;
        let object = pose(object_pose, "object_pose")?;
        let v = match vehicle_velocity {
            Some(v) => {
                let v = vector(v, "vehicle_velocity", Some(6))?;
                if v.iter().any(|x| !x.is_finite()) {
                    return Err(value("`vehicle_velocity` holds NaN or infinite entries"));
                }
                let mut a = [0.0; 6];
                a.copy_from_slice(&v);
                Some(a)
            }
            None => None,
        };
        if !time.is_finite() {
            return Err(value("`time` must be finite"));
        }
        let mut y = [0.0; dynamic::MAX_DOF];
        let y = &mut y[..self.n];
        let info = self
            .inner
            .step(&q, vehicle, object, v, time, y)
            .map_err(display)?;
        self.last = Some(info);
        Ok(PyArray1::from_slice(py, y))
    }

    /// The vehicle velocity the dynamic control layer is asked to track, from the last step.
    #[getter]
    fn vehicle_reference<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray1<f64>>> {
        self.last
            .as_ref()
            .map(|o| PyArray1::from_slice(py, &o.vehicle_reference))
    }

    /// Whether the last step recomputed the arm part with the measured vehicle velocity.
    #[getter]
    fn coordinated(&self) -> bool {
        self.last.as_ref().is_some_and(|o| o.coordinated)
    }

    /// Task names, `level: type`, in the order of `task_states`.
    #[getter]
    fn task_names(&self) -> Vec<String> {
        self.names.clone()
    }

    /// Every task's variable and activation at the last step.
    #[getter]
    fn task_states(&self) -> Vec<TaskState> {
        self.names
            .iter()
            .enumerate()
            .map(|(i, name)| {
                let (value, activation) = self.inner.task_state(i).unwrap_or((0.0, 0.0));
                TaskState {
                    name: name.clone(),
                    value,
                    activation,
                }
            })
            .collect()
    }

    /// Each level's diagnostics at the last step.
    #[getter]
    fn reports(&self) -> Vec<LevelReport> {
        self.inner.reports().iter().map(LevelReport::from).collect()
    }

    fn __repr__(&self) -> String {
        format!("Controller(n_dof={}, tasks={})", self.n, self.names.len())
    }
}
