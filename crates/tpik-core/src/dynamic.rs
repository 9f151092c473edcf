//! Robots whose size is known only at run time (a URDF chosen by the user): the model, its
//! kinematics and the controller of every size from 7 to [`MAX_DOF`] are instantiated once,
//! here, behind the [`AnyRobot`] and [`AnyController`] traits (feature `config`).
//!
//! The fixed-size types stay the way to embed tpik; this is the way to script it (the Python
//! package and the simulator use it).

extern crate alloc;
extern crate std;

use alloc::boxed::Box;
use alloc::format;
use alloc::string::{String, ToString};
use alloc::sync::Arc;
use alloc::vec::Vec;
use std::path::Path;

use nalgebra::{Isometry3, Vector6};

use crate::LevelRows;
use crate::config::{
    AlgorithmConfig, ConfigError, LevelConfig, SolverConfig, StackConfig, TaskConfig,
};
use crate::controller::{Controller, Input};
use crate::hierarchy::LevelReport;
use crate::model::urdf::{self, Names, UrdfError};
use crate::model::{Kinematics, ManipulabilityRows, Model};
use crate::tasks::{Context, Task as _};

/// The largest `y` dimension handled (arm joints + 6).
pub const MAX_DOF: usize = 20;
/// Frames a model holds.
pub const FRAMES: usize = 64;
/// Levels a controller holds.
pub const LEVELS: usize = 12;
/// Rows a level holds.
pub const ROWS: usize = 16;

/// What went wrong building or running a run-time sized robot.
#[derive(Clone, Debug, PartialEq)]
pub enum AnyError {
    /// The URDF file.
    Urdf(UrdfError),
    /// The stack of tasks.
    Config(ConfigError),
    /// A kinematic or control computation.
    Core(crate::Error),
    /// A robot outside `7..=MAX_DOF` (at least one arm joint).
    Size {
        /// The URDF file.
        file: String,
        /// Its actuated joints.
        joints: usize,
    },
    /// A slice of the wrong length.
    Length {
        /// What it holds.
        what: &'static str,
        /// The length the robot needs.
        expected: usize,
        /// The length given.
        got: usize,
    },
}

impl core::fmt::Display for AnyError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::Urdf(e) => write!(f, "{e}"),
            Self::Config(e) => write!(f, "{e}"),
            Self::Core(e) => write!(f, "{e}"),
            Self::Size { file, joints } => write!(
                f,
                "{file}: {joints} actuated joints; tpik handles 1 to {}",
                MAX_DOF - 6
            ),
            Self::Length {
                what,
                expected,
                got,
            } => write!(f, "`{what}` has length {got}, the robot needs {expected}"),
        }
    }
}

impl std::error::Error for AnyError {}

impl From<crate::Error> for AnyError {
    fn from(e: crate::Error) -> Self {
        Self::Core(e)
    }
}

impl From<ConfigError> for AnyError {
    fn from(e: ConfigError) -> Self {
        Self::Config(e)
    }
}

/// A joint's (lower, upper, velocity) limits; ±inf where the URDF gives none.
pub type JointLimits = (f64, f64, f64);

/// The rows one task wrote: Jacobian (row-major, `rows × n`), activations, references, and
/// its reported variable and activation.
#[derive(Clone, Debug, Default)]
pub struct TaskRows {
    /// Row-major `rows × n`.
    pub j: Vec<f64>,
    /// One activation per row.
    pub a: Vec<f64>,
    /// One reference rate per row.
    pub x: Vec<f64>,
    /// The task's variable (σ, or the norm of its error).
    pub value: f64,
    /// Its largest activation.
    pub activation: f64,
}

/// What a controller step produced besides `y`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepInfo {
    /// The vehicle velocity the dynamic control layer is asked to track.
    pub vehicle_reference: [f64; 6],
    /// Whether the arm part was recomputed with the measured vehicle velocity.
    pub coordinated: bool,
}

/// A vehicle-manipulator model and its kinematics, for a size chosen at run time.
pub trait AnyRobot: Send + Sync {
    /// `y`'s dimension: arm joints + 6.
    fn n(&self) -> usize;
    /// Every arm joint's limits, in `q`'s order.
    fn limits(&self) -> Vec<JointLimits>;
    /// The world pose of `frame`.
    fn pose(
        &self,
        frame: usize,
        q: &[f64],
        vehicle: &Isometry3<f64>,
    ) -> Result<Isometry3<f64>, AnyError>;
    /// The 6 × n geometric Jacobian of `frame`, row-major.
    fn jacobian(
        &self,
        frame: usize,
        q: &[f64],
        vehicle: &Isometry3<f64>,
    ) -> Result<Vec<f64>, AnyError>;
    /// Manipulability of the chain to `frame` and its gradient with respect to `y`.
    fn manipulability(
        &self,
        frame: usize,
        q: &[f64],
        rows: ManipulabilityRows,
    ) -> Result<(f64, Vec<f64>), AnyError>;
    /// The controller of a stack on this model; `file` names the stack in errors.
    fn controller(
        &self,
        stack: &StackConfig,
        names: &Names,
        file: &str,
    ) -> Result<Box<dyn AnyController>, AnyError>;
    /// The rows the library's `task` writes for a state.
    fn task_rows(
        &self,
        task: &TaskConfig,
        names: &Names,
        q: &[f64],
        vehicle: &Isometry3<f64>,
        object: &Isometry3<f64>,
    ) -> Result<TaskRows, AnyError>;
}

/// The kinematic control layer for a size chosen at run time.
pub trait AnyController: Send + Sync {
    /// `y`'s dimension.
    fn n(&self) -> usize;
    /// One step (see [`Controller::step`]); writes `y` (length `n`).
    fn step(
        &mut self,
        q: &[f64],
        vehicle: Isometry3<f64>,
        object: Isometry3<f64>,
        vehicle_velocity: Option<[f64; 6]>,
        time: f64,
        y: &mut [f64],
    ) -> Result<StepInfo, AnyError>;
    /// Switches to action `action` (the stack's order) at time `now`: its levels fade in,
    /// the others out, the safety levels (those of every action) stay at 1.
    fn set_action(&mut self, action: usize, now: f64) -> Result<(), AnyError>;
    /// The number of tasks.
    fn task_count(&self) -> usize;
    /// Task `i`'s (variable, activation) at the last step.
    fn task_state(&self, i: usize) -> Option<(f64, f64)>;
    /// Each level's diagnostics at the last step.
    fn reports(&self) -> Vec<LevelReport<f64>>;
    /// The `i`-th of [`reports`](Self::reports), without allocating (`None` past the last).
    fn report(&self, i: usize) -> Option<LevelReport<f64>>;
    /// A cooperating agent's non-cooperative solve (see [`Controller::local`]); writes its
    /// `y` (length `n`).
    #[allow(clippy::too_many_arguments)]
    fn local(
        &mut self,
        q: &[f64],
        vehicle: Isometry3<f64>,
        object: Isometry3<f64>,
        time: f64,
        object_level: usize,
        y: &mut [f64],
    ) -> Result<crate::coop::Local<f64>, AnyError>;
    /// Its cooperative solve, `velocity` the highest-priority constraint (see
    /// [`Controller::constrained`]); writes `y` (length `n`).
    fn constrained(
        &mut self,
        velocity: &Vector6<f64>,
        vehicle_velocity: Option<[f64; 6]>,
        y: &mut [f64],
    ) -> Result<StepInfo, AnyError>;
}

struct TypedController<const N: usize> {
    controller: Controller<f64, N, FRAMES, LEVELS, ROWS>,
}

impl<const N: usize> AnyController for TypedController<N> {
    fn n(&self) -> usize {
        N
    }

    fn step(
        &mut self,
        q: &[f64],
        vehicle: Isometry3<f64>,
        object: Isometry3<f64>,
        vehicle_velocity: Option<[f64; 6]>,
        time: f64,
        y: &mut [f64],
    ) -> Result<StepInfo, AnyError> {
        check_y::<N>(y)?;
        let out = self.controller.step(&Input {
            q,
            vehicle,
            object,
            vehicle_velocity: vehicle_velocity.map(|v| Vector6::from_column_slice(&v)),
            time,
        })?;
        Ok(answer(out, y))
    }

    fn set_action(&mut self, action: usize, now: f64) -> Result<(), AnyError> {
        Ok(self.controller.set_action(action, now)?)
    }

    fn task_count(&self) -> usize {
        self.controller.task_count()
    }

    fn task_state(&self, i: usize) -> Option<(f64, f64)> {
        self.controller
            .task_state(i)
            .map(|s| (s.value, s.activation))
    }

    fn reports(&self) -> Vec<LevelReport<f64>> {
        self.controller.reports().to_vec()
    }

    fn report(&self, i: usize) -> Option<LevelReport<f64>> {
        self.controller.reports().get(i).copied()
    }

    fn local(
        &mut self,
        q: &[f64],
        vehicle: Isometry3<f64>,
        object: Isometry3<f64>,
        time: f64,
        object_level: usize,
        y: &mut [f64],
    ) -> Result<crate::coop::Local<f64>, AnyError> {
        check_y::<N>(y)?;
        let local = self.controller.local(
            &Input {
                q,
                vehicle,
                object,
                vehicle_velocity: None,
                time,
            },
            object_level,
        )?;
        y.copy_from_slice(self.controller.output().y.as_slice());
        Ok(local)
    }

    fn constrained(
        &mut self,
        velocity: &Vector6<f64>,
        vehicle_velocity: Option<[f64; 6]>,
        y: &mut [f64],
    ) -> Result<StepInfo, AnyError> {
        check_y::<N>(y)?;
        let out = self.controller.constrained(
            velocity,
            vehicle_velocity.map(|v| Vector6::from_column_slice(&v)),
        )?;
        Ok(answer(out, y))
    }
}

/// `y` and the step's info from a controller's output.
fn answer<const N: usize>(out: &crate::controller::Output<f64, N>, y: &mut [f64]) -> StepInfo {
    y.copy_from_slice(out.y.as_slice());
    let mut vehicle_reference = [0.0; 6];
    vehicle_reference.copy_from_slice(out.vehicle_reference.as_slice());
    StepInfo {
        vehicle_reference,
        coordinated: out.coordinated,
    }
}

/// `y`'s length against the robot's.
fn check_y<const N: usize>(y: &[f64]) -> Result<(), AnyError> {
    if y.len() != N {
        return Err(AnyError::Length {
            what: "y",
            expected: N,
            got: y.len(),
        });
    }
    Ok(())
}

struct TypedRobot<const N: usize> {
    model: Model<f64, N, FRAMES>,
}

impl<const N: usize> TypedRobot<N> {
    fn kinematics(
        &self,
        q: &[f64],
        vehicle: &Isometry3<f64>,
    ) -> Result<Kinematics<f64, N, FRAMES>, AnyError> {
        if q.len() != N - 6 {
            return Err(AnyError::Length {
                what: "q",
                expected: N - 6,
                got: q.len(),
            });
        }
        let mut k = Kinematics::new();
        k.update(&self.model, q, vehicle)?;
        Ok(k)
    }
}

impl<const N: usize> AnyRobot for TypedRobot<N> {
    fn n(&self) -> usize {
        N
    }

    fn limits(&self) -> Vec<JointLimits> {
        (0..N - 6)
            .map(|j| {
                self.model
                    .limits(j)
                    .map_or((f64::NEG_INFINITY, f64::INFINITY, f64::INFINITY), |l| {
                        (l.lower, l.upper, l.velocity)
                    })
            })
            .collect()
    }

    fn pose(
        &self,
        frame: usize,
        q: &[f64],
        vehicle: &Isometry3<f64>,
    ) -> Result<Isometry3<f64>, AnyError> {
        Ok(*self.kinematics(q, vehicle)?.pose(frame))
    }

    fn jacobian(
        &self,
        frame: usize,
        q: &[f64],
        vehicle: &Isometry3<f64>,
    ) -> Result<Vec<f64>, AnyError> {
        let j = self.kinematics(q, vehicle)?.jacobian(&self.model, frame)?;
        Ok((0..6)
            .flat_map(|r| (0..N).map(move |c| j[(r, c)]))
            .collect())
    }

    fn manipulability(
        &self,
        frame: usize,
        q: &[f64],
        rows: ManipulabilityRows,
    ) -> Result<(f64, Vec<f64>), AnyError> {
        let m =
            self.kinematics(q, &Isometry3::identity())?
                .manipulability(&self.model, frame, rows)?;
        Ok((m.value, m.gradient.iter().copied().collect()))
    }

    fn controller(
        &self,
        stack: &StackConfig,
        names: &Names,
        file: &str,
    ) -> Result<Box<dyn AnyController>, AnyError> {
        Ok(Box::new(TypedController::<N> {
            controller: stack.build(self.model.clone(), names, file)?,
        }))
    }

    fn task_rows(
        &self,
        task: &TaskConfig,
        names: &Names,
        q: &[f64],
        vehicle: &Isometry3<f64>,
        object: &Isometry3<f64>,
    ) -> Result<TaskRows, AnyError> {
        // the library's task, built as a one-task stack builds it
        let stack = StackConfig {
            solver: SolverConfig {
                algorithm: AlgorithmConfig::Icat,
                lambda: 1e-3,
                threshold: 1e-4,
                eta: 1.0,
            },
            least_priority: Default::default(),
            velocity_limits: None,
            vehicle: Default::default(),
            actions: Vec::new(),
            levels: alloc::vec![LevelConfig {
                name: None,
                equality: false,
                tasks: alloc::vec![task.clone()],
            }],
        };
        let mut c =
            stack.build::<f64, N, FRAMES, 1, MAX_DOF>(self.model.clone(), names, "<task>")?;
        let kin = self.kinematics(q, vehicle)?;
        let t = c.task_mut(0).ok_or(AnyError::Core(crate::Error::Capacity {
            what: "tasks",
            capacity: 0,
        }))?;
        let ctx = Context {
            model: &self.model,
            kinematics: &kin,
            object,
        };
        let mut rows = LevelRows::<f64, N, MAX_DOF>::new();
        let state = t.write(&ctx, &mut rows)?;
        let mut out = TaskRows {
            value: state.value,
            activation: state.activation,
            ..TaskRows::default()
        };
        for r in 0..rows.len() {
            if let Some((j, a, x)) = rows.row(r) {
                out.j.extend_from_slice(j);
                out.a.push(a);
                out.x.push(x);
            }
        }
        Ok(out)
    }
}

/// Instantiates `$e` with the const `$N = $n` for `$n` in `7..=20`, or gives `None`.
macro_rules! dispatch_robot {
    ($n:expr, $N:ident => $e:expr) => {{
        macro_rules! arm {
            ($k:literal) => {{
                const $N: usize = $k;
                Some($e)
            }};
        }
        match $n {
            7 => arm!(7),
            8 => arm!(8),
            9 => arm!(9),
            10 => arm!(10),
            11 => arm!(11),
            12 => arm!(12),
            13 => arm!(13),
            14 => arm!(14),
            15 => arm!(15),
            16 => arm!(16),
            17 => arm!(17),
            18 => arm!(18),
            19 => arm!(19),
            20 => arm!(20),
            _ => None,
        }
    }};
}

/// Loads a URDF file as a run-time sized robot, with its link and joint names.
pub fn load(path: impl AsRef<Path>) -> Result<(Arc<dyn AnyRobot>, Names), AnyError> {
    let path = path.as_ref();
    let file = format!("{}", path.display());
    let xml = std::fs::read_to_string(path).map_err(|e| {
        AnyError::Urdf(UrdfError {
            file: file.clone(),
            element: "file".into(),
            field: String::new(),
            message: e.to_string(),
        })
    })?;
    parse(&xml, &file)
}

/// Reads URDF text as a run-time sized robot; `file` names it in errors.
pub fn parse(xml: &str, file: &str) -> Result<(Arc<dyn AnyRobot>, Names), AnyError> {
    let joints = urdf::actuated_joints_of(xml, file).map_err(AnyError::Urdf)?;
    dispatch_robot!(joints + 6, N => {
        let (model, names) = urdf::parse::<f64, N, FRAMES>(xml, file).map_err(AnyError::Urdf)?;
        Ok((Arc::new(TypedRobot::<N> { model }) as Arc<dyn AnyRobot>, names))
    })
    .unwrap_or_else(|| {
        Err(AnyError::Size {
            file: file.into(),
            joints,
        })
    })
}
