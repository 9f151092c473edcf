//! Stacks of tasks as data (feature `config`): a TOML file names the levels, their tasks,
//! thresholds, bands and gains, so that objectives are reordered, added or dropped without
//! recompiling (section 3.5: the core is invariant to addition, deletion and reordering).
//!
//! ```toml
//! [solver]
//! algorithm = "icat"        # or "paper"
//! lambda = 1e-3
//! threshold = 1e-4
//! eta = 1.0
//!
//! [least_priority]          # min ‖diag(w) y‖², eq. (24)
//! arm = 0.0
//! vehicle = 1.0
//!
//! [[level]]
//! name = "joint limits"
//! [[level.task]]
//! type = "joint_limits"
//! band = 0.2
//! gain = 1.0
//! ```
//!
//! Errors name the file, the element (`level 2 ("camera"), task 1 (camera_centering)`) and
//! the field.

extern crate std;

use std::format;
use std::path::Path;
use std::string::{String, ToString};
use std::vec::Vec;

use nalgebra::{Isometry3, SVector, Translation3, UnitQuaternion};
use serde::Deserialize;

use crate::controller::{Controller, MAX_ACTIONS};
use crate::error::Error;
use crate::hierarchy::Params;
use crate::model::urdf::Names;
use crate::model::{ManipulabilityRows, Model};
use crate::scalar::Real;
use crate::tasks::{
    Altitude, AnyTask, ArmPosture, CameraCentering, Closure, FrameOrientation, FramePosition, Goal,
    HeldObject, HorizontalDistance, JointLimits, ManipulabilityTask, Tilt, VehicleHeading,
};

/// A stack file that cannot become a controller: the file, the element and the field.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ConfigError {
    /// The file (or `<string>`).
    pub file: String,
    /// The element, e.g. `level 2 ("camera"), task 1 (camera_centering)`.
    pub element: String,
    /// The field (empty when the element as a whole is at fault).
    pub field: String,
    /// What is wrong.
    pub message: String,
}

impl core::fmt::Display for ConfigError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "{}: {}", self.file, self.element)?;
        if !self.field.is_empty() {
            write!(f, ", field `{}`", self.field)?;
        }
        write!(f, ": {}", self.message)
    }
}

impl std::error::Error for ConfigError {}

/// The whole file.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct StackConfig {
    /// The recursion's form and regularization.
    pub solver: SolverConfig,
    /// The least-priority level's weights.
    #[serde(default)]
    pub least_priority: LeastPriorityConfig,
    /// Velocity bounds on `y`.
    #[serde(default)]
    pub velocity_limits: Option<VelocityLimits>,
    /// What the vehicle can do.
    #[serde(default)]
    pub vehicle: VehicleConfig,
    /// Actions: named sets of levels with smooth transitions between them.
    #[serde(default, rename = "action")]
    pub actions: Vec<ActionConfig>,
    /// The levels, highest priority first.
    #[serde(rename = "level")]
    pub levels: Vec<LevelConfig>,
}

/// `[vehicle]`.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct VehicleConfig {
    /// The velocities its dynamic layer produces, by name: `surge`, `sway`, `heave`,
    /// `roll`, `pitch`, `yaw` (default: all six).
    pub actuated: Vec<String>,
}

impl Default for VehicleConfig {
    fn default() -> Self {
        Self {
            actuated: VEHICLE_VELOCITIES.iter().map(|s| s.to_string()).collect(),
        }
    }
}

/// The vehicle's velocities, in `y`'s order.
pub const VEHICLE_VELOCITIES: [&str; 6] = ["surge", "sway", "heave", "roll", "pitch", "yaw"];

/// `[solver]`.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SolverConfig {
    /// `"icat"` or `"paper"`.
    pub algorithm: AlgorithmConfig,
    /// The bell's height λ.
    pub lambda: f64,
    /// The bell's threshold.
    pub threshold: f64,
    /// iCAT's η (ignored by the paper's form).
    #[serde(default = "one")]
    pub eta: f64,
}

fn one() -> f64 {
    1.0
}

fn infinite() -> f64 {
    f64::INFINITY
}

/// The form of the recursion.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum AlgorithmConfig {
    /// iCAT.
    Icat,
    /// The paper's form.
    Paper,
}

/// `[least_priority]`: weights of `min ‖diag(w) y‖²`.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct LeastPriorityConfig {
    /// Weight of every arm joint rate.
    pub arm: f64,
    /// Weight of every vehicle velocity.
    pub vehicle: f64,
}

impl Default for LeastPriorityConfig {
    fn default() -> Self {
        Self {
            arm: 0.0,
            vehicle: 1.0,
        }
    }
}

/// `[velocity_limits]`: bounds carried from level to level.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct VelocityLimits {
    /// Use each joint's URDF velocity limit.
    #[serde(default = "yes")]
    pub joints_from_urdf: bool,
    /// Bound on each vehicle linear velocity (m/s).
    pub vehicle_linear: f64,
    /// Bound on each vehicle angular velocity (rad/s).
    pub vehicle_angular: f64,
    /// The authors' budget floor (0.1 in their code).
    #[serde(default = "floor")]
    pub floor: f64,
}

fn yes() -> bool {
    true
}

fn floor() -> f64 {
    0.1
}

/// `[[action]]`: a set of levels the mission switches to. The levels no action names (and,
/// with two actions or more, those every action names) belong to every action: the safety
/// levels, never faded, at full strength from the first step.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ActionConfig {
    /// Its name.
    pub name: String,
    /// The names of its own levels (those that fade in when it starts).
    pub levels: Vec<String>,
    /// Transition time in seconds.
    #[serde(default = "half")]
    pub transition: f64,
}

fn half() -> f64 {
    0.5
}

/// `[[level]]`.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct LevelConfig {
    /// A name for logs and actions.
    #[serde(default)]
    pub name: Option<String>,
    /// An equality level (eq. 22): one activation for all its rows.
    #[serde(default)]
    pub equality: bool,
    /// Its tasks.
    #[serde(rename = "task")]
    pub tasks: Vec<TaskConfig>,
}

/// A pose given as translation and roll-pitch-yaw.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PoseConfig {
    /// Translation (m).
    #[serde(default)]
    pub xyz: [f64; 3],
    /// Roll, pitch, yaw (rad), URDF's convention.
    #[serde(default)]
    pub rpy: [f64; 3],
}

/// A goal: `{ object = { xyz = [..], rpy = [..] } }` or `{ world = { .. } }`.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum GoalConfig {
    /// Relative to the object.
    Object(PoseConfig),
    /// In the world.
    World(PoseConfig),
}

/// Which rows the manipulability measure uses.
#[derive(Clone, Copy, Debug, Default, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum RowsConfig {
    /// Linear and angular.
    #[default]
    Full,
    /// Linear only.
    Position,
}

/// `[[level.task]]`, by `type`.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum TaskConfig {
    /// Joint limits (eq. 1).
    JointLimits {
        /// Transition band inside each limit (rad or m).
        band: f64,
        /// Gain of the reference rate.
        gain: f64,
    },
    /// Manipulability (eq. 2).
    Manipulability {
        /// The end of the chain (a link name).
        frame: String,
        /// Lowest μ.
        min: f64,
        /// Band above it.
        band: f64,
        /// Gain.
        gain: f64,
        /// `"full"` or `"position"`.
        #[serde(default)]
        rows: RowsConfig,
    },
    /// Camera centering (eq. 3).
    CameraCentering {
        /// The camera's optical frame (a link name).
        camera: String,
        /// Largest angle off the optical axis (rad).
        max: f64,
        /// Band below it.
        band: f64,
        /// Gain.
        gain: f64,
    },
    /// Horizontal distance to the object's vertical (eq. 3).
    HorizontalDistance {
        /// The frame measured from.
        frame: String,
        /// Largest distance (m).
        max: f64,
        /// Band.
        band: f64,
        /// Gain.
        gain: f64,
    },
    /// Altitude above the object (eq. 3).
    Altitude {
        /// The frame measured from.
        frame: String,
        /// Lowest height (m).
        min: f64,
        /// Highest height (m).
        max: f64,
        /// Band inside each bound.
        band: f64,
        /// Gain.
        gain: f64,
    },
    /// Vehicle tilt (eq. 4).
    Tilt {
        /// Largest tilt (rad).
        max: f64,
        /// Band.
        band: f64,
        /// Gain.
        gain: f64,
    },
    /// A frame's position (eq. 5; the vehicle's with `frame` its root link).
    FramePosition {
        /// The frame.
        frame: String,
        /// Its goal.
        goal: GoalConfig,
        /// Gain.
        gain: f64,
        /// Largest reference speed (m/s).
        #[serde(default = "infinite")]
        max_speed: f64,
    },
    /// A frame's orientation (eq. 5).
    FrameOrientation {
        /// The frame.
        frame: String,
        /// Its goal.
        goal: GoalConfig,
        /// Gain.
        gain: f64,
        /// Largest reference rate (rad/s).
        #[serde(default = "infinite")]
        max_speed: f64,
    },
    /// The vehicle's heading.
    VehicleHeading {
        /// Heading (rad, from east, counter-clockwise).
        yaw: f64,
        /// Gain.
        gain: f64,
    },
    /// The arm's posture.
    ArmPosture {
        /// One position per arm joint.
        reference: Vec<f64>,
        /// Gain.
        gain: f64,
    },
    /// Two hands holding one object (eqs. 26-29): frame `b` held at `relative` in `a`.
    Closure {
        /// The first grasp frame (a link name).
        a: String,
        /// The second grasp frame.
        b: String,
        /// The pose of `b` in `a` to hold.
        relative: PoseConfig,
        /// Gain of the drift correction.
        gain: f64,
    },
    /// An object `frame` holds at `grasp` (its pose in the frame) to `goal`: six rows in the
    /// object's own twist (what two cooperating agents exchange).
    HeldObject {
        /// The holding frame (a link name).
        frame: String,
        /// The object's pose in the frame.
        grasp: PoseConfig,
        /// The object's goal.
        goal: GoalConfig,
        /// Gain.
        gain: f64,
        /// Largest reference speed (m/s).
        #[serde(default = "infinite")]
        max_speed: f64,
        /// Largest reference rate (rad/s).
        #[serde(default = "infinite")]
        max_rate: f64,
    },
}

impl TaskConfig {
    /// The `type` as written in the file.
    pub fn kind(&self) -> &'static str {
        match self {
            TaskConfig::JointLimits { .. } => "joint_limits",
            TaskConfig::Manipulability { .. } => "manipulability",
            TaskConfig::CameraCentering { .. } => "camera_centering",
            TaskConfig::HorizontalDistance { .. } => "horizontal_distance",
            TaskConfig::Altitude { .. } => "altitude",
            TaskConfig::Tilt { .. } => "tilt",
            TaskConfig::FramePosition { .. } => "frame_position",
            TaskConfig::FrameOrientation { .. } => "frame_orientation",
            TaskConfig::VehicleHeading { .. } => "vehicle_heading",
            TaskConfig::ArmPosture { .. } => "arm_posture",
            TaskConfig::Closure { .. } => "closure",
            TaskConfig::HeldObject { .. } => "held_object",
        }
    }
}

/// Parses a stack file.
pub fn load(path: impl AsRef<Path>) -> Result<StackConfig, ConfigError> {
    let path = path.as_ref();
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| ConfigError {
        file: file.clone(),
        element: "file".into(),
        field: String::new(),
        message: e.to_string(),
    })?;
    parse(&text, &file)
}

/// Parses stack text; `file` names it in errors.
pub fn parse(text: &str, file: &str) -> Result<StackConfig, ConfigError> {
    toml::from_str(text).map_err(|e: toml::de::Error| {
        let element = match e.span() {
            Some(span) => {
                let line = text[..span.start.min(text.len())].lines().count().max(1);
                format!("line {line}")
            }
            None => "stack".into(),
        };
        ConfigError {
            file: file.into(),
            element,
            field: String::new(),
            message: e.message().to_string(),
        }
    })
}

fn pose<T: Real>(p: &PoseConfig) -> Isometry3<T> {
    Isometry3::from_parts(
        Translation3::new(T::lit(p.xyz[0]), T::lit(p.xyz[1]), T::lit(p.xyz[2])),
        UnitQuaternion::from_euler_angles(T::lit(p.rpy[0]), T::lit(p.rpy[1]), T::lit(p.rpy[2])),
    )
}

fn goal<T: Real>(g: &GoalConfig) -> Result<Goal<T>, Error> {
    let (p, object) = match g {
        GoalConfig::Object(p) => (p, true),
        GoalConfig::World(p) => (p, false),
    };
    if !p.xyz.iter().chain(&p.rpy).all(|v| v.is_finite()) {
        return Err(Error::InvalidParameter {
            name: "goal",
            value: f64::NAN,
            expected: "finite xyz and rpy",
        });
    }
    Ok(if object {
        Goal::Object(pose(p))
    } else {
        Goal::World(pose(p))
    })
}

impl StackConfig {
    /// Every task's name, `level: type` (the level's name, or `level i`), in the
    /// controller's task order.
    pub fn task_names(&self) -> Vec<String> {
        self.levels
            .iter()
            .enumerate()
            .flat_map(|(i, l)| {
                let level = l.name.clone().unwrap_or_else(|| format!("level {}", i + 1));
                l.tasks
                    .iter()
                    .map(move |t| format!("{level}: {}", t.kind()))
            })
            .collect()
    }

    /// Builds the controller for `model` (whose link and joint names are `names`).
    pub fn build<T: Real, const N: usize, const F: usize, const L: usize, const R: usize>(
        &self,
        model: Model<T, N, F>,
        names: &Names,
        file: &str,
    ) -> Result<Controller<T, N, F, L, R>, ConfigError> {
        let fail = |element: String, e: Error| {
            let field = match e {
                Error::InvalidParameter { name, .. } => name.to_string(),
                _ => String::new(),
            };
            ConfigError {
                file: file.into(),
                element,
                field,
                message: e.to_string(),
            }
        };
        let s = &self.solver;
        let params = match s.algorithm {
            AlgorithmConfig::Icat => {
                Params::icat(T::lit(s.lambda), T::lit(s.threshold), T::lit(s.eta))
            }
            AlgorithmConfig::Paper => Params::paper(T::lit(s.lambda), T::lit(s.threshold)),
        }
        .map_err(|e| fail("[solver]".into(), e))?;
        let mut c = Controller::<T, N, F, L, R>::new(model.clone(), params)
            .map_err(|e| fail("stack".into(), e))?;
        let lp = &self.least_priority;
        let mut w = SVector::<T, N>::zeros();
        for i in 0..N {
            w[i] = T::lit(if i < N - 6 { lp.arm } else { lp.vehicle });
        }
        if !w.iter().all(|v| v.finite()) {
            return Err(fail(
                "[least_priority]".into(),
                Error::InvalidParameter {
                    name: "weights",
                    value: f64::NAN,
                    expected: "finite weights",
                },
            ));
        }
        c.set_least_priority(w);
        let mut actuated = [false; 6];
        for name in &self.vehicle.actuated {
            let i = VEHICLE_VELOCITIES
                .iter()
                .position(|v| v == name)
                .ok_or_else(|| ConfigError {
                    file: file.into(),
                    element: "[vehicle]".into(),
                    field: "actuated".into(),
                    message: format!("\"{name}\" is none of {VEHICLE_VELOCITIES:?}"),
                })?;
            actuated[i] = true;
        }
        c.set_actuated_vehicle_velocities(actuated);
        if let Some(v) = &self.velocity_limits {
            let mut upper = SVector::<T, N>::repeat(T::one() / T::zero());
            for j in 0..N - 6 {
                if v.joints_from_urdf {
                    upper[j] = model.limits(j).map_or(upper[j], |l| l.velocity);
                }
            }
            for i in 0..3 {
                upper[N - 6 + i] = T::lit(v.vehicle_linear);
                upper[N - 3 + i] = T::lit(v.vehicle_angular);
            }
            c.set_bounds(&-upper, &upper, T::lit(v.floor))
                .map_err(|e| fail("[velocity_limits]".into(), e))?;
        }
        let frame = |element: &str, field: &str, name: &str| -> Result<usize, ConfigError> {
            names.frame(name).ok_or_else(|| ConfigError {
                file: file.into(),
                element: element.into(),
                field: field.into(),
                message: format!(
                    "no link \"{name}\" in robot \"{}\" (links: {})",
                    names.robot,
                    names.frames.join(", ")
                ),
            })
        };
        for (li, level) in self.levels.iter().enumerate() {
            let lname = level.name.clone().unwrap_or_default();
            let lelement = format!("level {} (\"{lname}\")", li + 1);
            if level.tasks.is_empty() {
                return Err(ConfigError {
                    file: file.into(),
                    element: lelement,
                    field: "task".into(),
                    message: "a level needs at least one task".into(),
                });
            }
            let l = c
                .add_level(level.equality)
                .map_err(|e| fail(lelement.clone(), e))?;
            for (ti, task) in level.tasks.iter().enumerate() {
                let element = format!("{lelement}, task {} ({})", ti + 1, task.kind());
                let built: Result<AnyTask<T, N>, ConfigError> = (|| {
                    let t = |x: f64| T::lit(x);
                    let e = |err: Error| fail(element.clone(), err);
                    Ok(match task {
                        TaskConfig::JointLimits { band, gain } => AnyTask::JointLimits(
                            JointLimits::new(&model, t(*band), t(*gain)).map_err(e)?,
                        ),
                        TaskConfig::Manipulability {
                            frame: f,
                            min,
                            band,
                            gain,
                            rows,
                        } => {
                            let rows = match rows {
                                RowsConfig::Full => ManipulabilityRows::Full,
                                RowsConfig::Position => ManipulabilityRows::Position,
                            };
                            AnyTask::Manipulability(
                                ManipulabilityTask::new(
                                    &model,
                                    frame(&element, "frame", f)?,
                                    rows,
                                    t(*min),
                                    t(*band),
                                    t(*gain),
                                )
                                .map_err(e)?,
                            )
                        }
                        TaskConfig::CameraCentering {
                            camera,
                            max,
                            band,
                            gain,
                        } => AnyTask::CameraCentering(
                            CameraCentering::new(
                                &model,
                                frame(&element, "camera", camera)?,
                                t(*max),
                                t(*band),
                                t(*gain),
                            )
                            .map_err(e)?,
                        ),
                        TaskConfig::HorizontalDistance {
                            frame: f,
                            max,
                            band,
                            gain,
                        } => AnyTask::HorizontalDistance(
                            HorizontalDistance::new(
                                &model,
                                frame(&element, "frame", f)?,
                                t(*max),
                                t(*band),
                                t(*gain),
                            )
                            .map_err(e)?,
                        ),
                        TaskConfig::Altitude {
                            frame: f,
                            min,
                            max,
                            band,
                            gain,
                        } => AnyTask::Altitude(
                            Altitude::new(
                                &model,
                                frame(&element, "frame", f)?,
                                t(*min),
                                t(*max),
                                t(*band),
                                t(*gain),
                            )
                            .map_err(e)?,
                        ),
                        TaskConfig::Tilt { max, band, gain } => {
                            AnyTask::Tilt(Tilt::new(t(*max), t(*band), t(*gain)).map_err(e)?)
                        }
                        TaskConfig::FramePosition {
                            frame: f,
                            goal: g,
                            gain,
                            max_speed,
                        } => AnyTask::FramePosition(
                            FramePosition::new(
                                &model,
                                frame(&element, "frame", f)?,
                                goal(g).map_err(e)?,
                                t(*gain),
                                t(*max_speed),
                            )
                            .map_err(e)?,
                        ),
                        TaskConfig::FrameOrientation {
                            frame: f,
                            goal: g,
                            gain,
                            max_speed,
                        } => AnyTask::FrameOrientation(
                            FrameOrientation::new(
                                &model,
                                frame(&element, "frame", f)?,
                                goal(g).map_err(e)?,
                                t(*gain),
                                t(*max_speed),
                            )
                            .map_err(e)?,
                        ),
                        TaskConfig::VehicleHeading { yaw, gain } => AnyTask::VehicleHeading(
                            VehicleHeading::new(t(*yaw), t(*gain)).map_err(e)?,
                        ),
                        TaskConfig::ArmPosture { reference, gain } => {
                            let r: Vec<T> = reference.iter().map(|v| t(*v)).collect();
                            AnyTask::ArmPosture(ArmPosture::new(&r, t(*gain)).map_err(e)?)
                        }
                        TaskConfig::Closure {
                            a,
                            b,
                            relative,
                            gain,
                        } => {
                            if !relative
                                .xyz
                                .iter()
                                .chain(&relative.rpy)
                                .all(|v| v.is_finite())
                            {
                                return Err(ConfigError {
                                    file: file.into(),
                                    element: element.clone(),
                                    field: "relative".into(),
                                    message: "the relative pose is not finite".into(),
                                });
                            }
                            AnyTask::Closure(
                                Closure::new(
                                    &model,
                                    frame(&element, "a", a)?,
                                    frame(&element, "b", b)?,
                                    pose(relative),
                                    t(*gain),
                                )
                                .map_err(e)?,
                            )
                        }
                        TaskConfig::HeldObject {
                            frame: f,
                            grasp,
                            goal: g,
                            gain,
                            max_speed,
                            max_rate,
                        } => {
                            if !grasp.xyz.iter().chain(&grasp.rpy).all(|v| v.is_finite()) {
                                return Err(ConfigError {
                                    file: file.into(),
                                    element: element.clone(),
                                    field: "grasp".into(),
                                    message: "the grasp pose is not finite".into(),
                                });
                            }
                            AnyTask::HeldObject(
                                HeldObject::new(
                                    &model,
                                    frame(&element, "frame", f)?,
                                    pose(grasp),
                                    goal(g).map_err(e)?,
                                    t(*gain),
                                    t(*max_speed),
                                    t(*max_rate),
                                )
                                .map_err(e)?,
                            )
                        }
                    })
                })();
                c.add_task(l, built?)
                    .map_err(|e| fail(element.clone(), e))?;
            }
        }
        if !self.actions.is_empty() {
            if self.actions.len() > MAX_ACTIONS {
                return Err(ConfigError {
                    file: file.into(),
                    element: "action".into(),
                    field: String::new(),
                    message: format!("{} actions, at most {MAX_ACTIONS}", self.actions.len()),
                });
            }
            let mut masks = [0u64; MAX_ACTIONS];
            let count = self.actions.len();
            let mut duration = 0.5;
            for (ai, action) in self.actions.iter().enumerate() {
                for name in &action.levels {
                    let l = self
                        .levels
                        .iter()
                        .position(|lv| lv.name.as_deref() == Some(name.as_str()))
                        .ok_or_else(|| ConfigError {
                            file: file.into(),
                            element: format!("action \"{}\"", action.name),
                            field: "levels".into(),
                            message: format!("no level named \"{name}\""),
                        })?;
                    masks[ai] |= 1 << l;
                }
                duration = action.transition;
            }
            c.set_actions(&masks[..count], T::lit(duration))
                .map_err(|e| fail("action".into(), e))?;
        }
        Ok(c)
    }
}
