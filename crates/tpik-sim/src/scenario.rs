//! Scenarios: a name plus data (TOML). `trident` (the paper's first trial: approach the box
//! from about 3 m and above it, then reach the grasp pose), `station_keeping` (the
//! second: hold the hand over the box for 10 minutes in a current) and `dual_arm_transport`
//! (section 5: two arms carry a box they both hold to a drop-off pose) are built in; any other
//! scenario is a file, whose paths are relative to it.
//!
//! Any field can be overridden before the scenario is read, by its dotted path
//! (`current.mean`, `vision.position_noise`, `seed`); unknown fields are errors.

use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use serde::Deserialize;

use crate::dcl::{JointGains, VehicleGains};
use crate::error::SimError;
use crate::sensors::{EncoderConfig, NavigationConfig, VisionConfig};

/// A pose as position and roll-pitch-yaw (fixed axes x, y, z, as URDF).
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoseSpec {
    /// Position (m).
    pub xyz: [f64; 3],
    /// Roll, pitch, yaw (rad).
    #[serde(default)]
    pub rpy: [f64; 3],
}

impl PoseSpec {
    /// As an isometry.
    pub fn isometry(&self) -> Isometry3<f64> {
        Isometry3::from_parts(
            Translation3::new(self.xyz[0], self.xyz[1], self.xyz[2]),
            UnitQuaternion::from_euler_angles(self.rpy[0], self.rpy[1], self.rpy[2]),
        )
    }
}

/// Where the robot starts.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Start {
    /// The vehicle's pose (world).
    pub vehicle: PoseSpec,
    /// The arm's joint positions, in the model's order.
    pub q: Vec<f64>,
}

/// The object on the seafloor.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectSpec {
    /// Its centre's pose.
    #[serde(flatten)]
    pub pose: PoseSpec,
    /// Its edges (m).
    pub size: [f64; 3],
}

/// What success means.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GoalKind {
    /// Reach the goal pose and stay within tolerance for `hold` seconds.
    Reach,
    /// Keep the RMS position error over `[settle, duration]` within tolerance.
    Hold,
    /// Carry the payload (`[payload]`, `frame = "payload"`) to the goal pose and keep it within
    /// `tolerance` and `angle_tolerance` for `hold` seconds, the two hands' relative pose
    /// within `closure_tolerance` of the grasp's over the whole run.
    Transport,
}

/// The frame name a transport goal gives: the payload's.
pub const PAYLOAD_FRAME: &str = "payload";

/// The end-effector's goal: a pose in the object's frame.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GoalSpec {
    /// Reach or hold.
    pub kind: GoalKind,
    /// The frame that must reach it (a URDF link).
    pub frame: String,
    /// The goal in the object's frame.
    #[serde(flatten)]
    pub pose: PoseSpec,
    /// Position tolerance (m).
    pub tolerance: f64,
    /// Reach: how long the frame must stay within tolerance (s).
    #[serde(default = "one")]
    pub hold: f64,
    /// Hold: the initial transient excluded from the RMS (s).
    #[serde(default)]
    pub settle: f64,
    /// Transport: angle tolerance (rad); reach and hold ignore it.
    #[serde(default)]
    pub angle_tolerance: Option<f64>,
    /// Transport: the largest drift of the two grasp frames' relative pose (m) the run may
    /// show (the closure violation).
    #[serde(default = "closure_tolerance")]
    pub closure_tolerance: f64,
}

fn closure_tolerance() -> f64 {
    0.005
}

/// An object both hands hold from the start (`Transport`): a box, a separate rigid body fixed
/// to the two grasp frames, in the water like every other body.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PayloadSpec {
    /// Its edges (m); its frame is its centre, its mass uniform.
    pub size: [f64; 3],
    /// Its mass less that of the water it displaces (kg; > 0 sinks): what the arms carry.
    pub mass_in_water: f64,
    /// The two frames (URDF links) holding it; the first is the one whose pose in the
    /// payload's frame is `grasp`.
    pub held_by: [String; 2],
    /// The pose of `held_by[0]` in the payload's frame (the payload starts where this puts
    /// it; the second frame's offset is what the start's kinematics give).
    pub grasp: PoseSpec,
    /// Its drag coefficient (the drag follows from its shape).
    #[serde(default = "one")]
    pub drag_coefficient: f64,
}

/// rapier's solver settings.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RapierSpec {
    /// Solver iterations per physics step (the multibody's joints are exact whatever it is;
    /// contacts and impulse joints, e.g. a payload's, converge with it).
    pub solver_iterations: usize,
}

impl Default for RapierSpec {
    /// One iteration: enough for the multibody alone.
    fn default() -> Self {
        Self {
            solver_iterations: 1,
        }
    }
}

fn one() -> f64 {
    1.0
}

fn yes() -> bool {
    true
}

/// The water and gravity.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WaterSpec {
    /// Density (kg/m³).
    pub density: f64,
    /// Gravity (m/s²).
    pub gravity: f64,
}

impl Default for WaterSpec {
    fn default() -> Self {
        Self {
            density: 1025.0,
            gravity: 9.81,
        }
    }
}

/// The ocean current.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CurrentSpec {
    /// Mean velocity (world, m/s).
    pub mean: [f64; 3],
    /// Standard deviation of its slow variation, per axis (m/s).
    pub sigma: f64,
    /// Correlation time of the variation (s).
    pub time_constant: f64,
}

impl Default for CurrentSpec {
    /// None.
    fn default() -> Self {
        Self {
            mean: [0.0; 3],
            sigma: 0.0,
            time_constant: 60.0,
        }
    }
}

/// Update rates (per second): physics, the kinematic control layer, the log.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Rates {
    /// Physics steps.
    pub physics: f64,
    /// Kinematic controller steps (and samples of the run).
    pub kcl: f64,
    /// MCAP log frames.
    pub log: f64,
}

impl Default for Rates {
    /// 500 Hz physics (a 2 ms step: every closed-form test, the DCL's step responses and
    /// the missions' outcomes hold as at 1 kHz, at 1.8× the speed; docs/src/performance.md,
    /// the simulator's speed), 100 Hz controller, 50 Hz log.
    fn default() -> Self {
        Self {
            physics: 500.0,
            kcl: 100.0,
            log: 50.0,
        }
    }
}

/// The kinematic control layer's options.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct KclSpec {
    /// Recompute the arm's part with the measured vehicle velocity (the paper's
    /// arm-vehicle coordination).
    pub coordination: bool,
    /// The stack's action to start when the first vision estimate arrives (its levels fade
    /// in over its transition time); none: the stack's first action, if it has any.
    pub action: Option<String>,
}

impl Default for KclSpec {
    fn default() -> Self {
        Self {
            coordination: true,
            action: None,
        }
    }
}

/// The dynamic control layer's gains.
#[derive(Clone, Copy, Debug, PartialEq, Default, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DclSpec {
    /// The vehicle's velocity loop.
    pub vehicle: VehicleGains,
    /// The joints' velocity loops.
    pub joints: JointGains,
}

/// The acoustic link between two cooperating agents.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LinkSpec {
    /// Messages per second, each way.
    pub rate: f64,
    /// Mean delay from send to arrival (s).
    pub latency: f64,
    /// The delay's standard deviation (s; the delay is never below zero).
    pub jitter: f64,
    /// The probability that a message is lost.
    pub drop: f64,
    /// From this time on (s) nothing gets through: a peer gone silent.
    pub silent_after: Option<f64>,
}

impl Default for LinkSpec {
    /// 10 Hz, 0.2 s, 0.05 s of jitter, 10 % lost.
    fn default() -> Self {
        Self {
            rate: 10.0,
            latency: 0.2,
            jitter: 0.05,
            drop: 0.1,
            silent_after: None,
        }
    }
}

/// The cooperation policy's parameters (tpik-core's `coop::Policy`).
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PolicySpec {
    /// `μ₀` of the weights.
    pub mu0: f64,
    /// The bell's height of `C^#`'s regularization.
    pub lambda: f64,
    /// Its support.
    pub threshold: f64,
    /// A peer message older than this makes the agent hold (s).
    pub stale_after: f64,
    /// The hold's ramp (s).
    pub hold_time: f64,
    /// The cooperative velocity's first-order filter (s).
    pub smoothing: f64,
}

impl Default for PolicySpec {
    /// tpik-core's `coop::defaults`.
    fn default() -> Self {
        use tpik_core::coop::defaults;
        Self {
            mu0: defaults::MU0,
            lambda: defaults::LAMBDA,
            threshold: defaults::THRESHOLD,
            stale_after: defaults::STALE_AFTER,
            hold_time: defaults::HOLD_TIME,
            smoothing: defaults::SMOOTHING,
        }
    }
}

/// A second agent, its own copy of the model with its own stack, thrusters, sensors and
/// dynamic control, holding the payload with it (`[payload].held_by[1]` is its link).
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CooperationSpec {
    /// Where the second agent starts.
    pub start: Start,
    /// Whether the agents coordinate (the policy); `false`: each tracks the object's
    /// desired velocity alone (the control experiment).
    #[serde(default = "yes")]
    pub coordinated: bool,
    /// The stack's level of the object's velocity (its name).
    pub object_level: String,
    /// Changes to the second agent's copy of the stack, by dotted path (a different
    /// vehicle: `"velocity_limits.vehicle_linear" = 0.08`).
    #[serde(default)]
    pub stack_overrides: toml::Table,
    /// The link.
    #[serde(default)]
    pub link: LinkSpec,
    /// The policy.
    #[serde(default)]
    pub policy: PolicySpec,
}

/// A scenario, as read.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Its name.
    pub name: String,
    /// What it shows.
    #[serde(default)]
    pub description: String,
    /// The URDF (relative to the scenario).
    pub model: String,
    /// The hydrodynamic side file (relative to the scenario); none: from the shapes.
    #[serde(default)]
    pub hydrodynamics: Option<String>,
    /// The stack of tasks (relative to the scenario).
    pub stack: String,
    /// Simulated time (s).
    pub duration: f64,
    /// Seed of every random process (current, sensors).
    #[serde(default)]
    pub seed: u64,
    /// Stop once a reach goal is met.
    #[serde(default = "yes")]
    pub stop_when_done: bool,
    /// Initial state.
    pub start: Start,
    /// The object on the seafloor (with a payload: the drop-off target, which is no solid).
    pub object: ObjectSpec,
    /// The payload both hands hold, if any.
    #[serde(default)]
    pub payload: Option<PayloadSpec>,
    /// A second agent carrying the payload with the first (the payload's `held_by` then
    /// names one link of each).
    #[serde(default)]
    pub cooperation: Option<CooperationSpec>,
    /// Success.
    pub goal: GoalSpec,
    /// Water and gravity.
    #[serde(default)]
    pub water: WaterSpec,
    /// The current.
    #[serde(default)]
    pub current: CurrentSpec,
    /// Rates.
    #[serde(default)]
    pub rates: Rates,
    /// rapier's solver.
    #[serde(default)]
    pub rapier: RapierSpec,
    /// The kinematic control layer.
    #[serde(default)]
    pub kcl: KclSpec,
    /// The dynamic control layer.
    #[serde(default)]
    pub dcl: DclSpec,
    /// The vision.
    #[serde(default)]
    pub vision: VisionConfig,
    /// The navigation.
    #[serde(default)]
    pub navigation: NavigationConfig,
    /// The encoders.
    #[serde(default)]
    pub encoders: EncoderConfig,
    /// Where the paths are relative to (`None`: the built-in files).
    #[serde(skip)]
    pub directory: Option<PathBuf>,
}

/// Built-in files, by their path in the repository.
const BUILTIN: &[(&str, &str)] = &[
    (
        "scenarios/trident.toml",
        include_str!("../../../scenarios/trident.toml"),
    ),
    (
        "scenarios/station_keeping.toml",
        include_str!("../../../scenarios/station_keeping.toml"),
    ),
    (
        "scenarios/dual_arm_transport.toml",
        include_str!("../../../scenarios/dual_arm_transport.toml"),
    ),
    (
        "urdf/trident.urdf",
        include_str!("../../../urdf/trident.urdf"),
    ),
    (
        "urdf/trident.hydro.toml",
        include_str!("../../../urdf/trident.hydro.toml"),
    ),
    (
        "config/trident.toml",
        include_str!("../../../config/trident.toml"),
    ),
    (
        "urdf/trident_dual.urdf",
        include_str!("../../../urdf/trident_dual.urdf"),
    ),
    (
        "urdf/trident_dual.hydro.toml",
        include_str!("../../../urdf/trident_dual.hydro.toml"),
    ),
    (
        "config/trident_dual.toml",
        include_str!("../../../config/trident_dual.toml"),
    ),
    (
        "scenarios/cooperative_transport.toml",
        include_str!("../../../scenarios/cooperative_transport.toml"),
    ),
    (
        "config/trident_coop.toml",
        include_str!("../../../config/trident_coop.toml"),
    ),
];

/// The built-in scenarios' names.
pub const BUILTIN_SCENARIOS: &[&str] = &[
    "trident",
    "station_keeping",
    "dual_arm_transport",
    "cooperative_transport",
];

/// A path relative to the repository's root, `..` and `.` resolved.
fn normalize(path: &Path) -> String {
    let mut parts: Vec<String> = Vec::new();
    for c in path.components() {
        match c {
            std::path::Component::ParentDir => {
                parts.pop();
            }
            std::path::Component::Normal(s) => parts.push(s.to_string_lossy().into_owned()),
            _ => {}
        }
    }
    parts.join("/")
}

/// Sets `value` at the dotted `path` of a TOML table.
pub(crate) fn set(table: &mut toml::Table, path: &str, value: toml::Value) -> Result<(), String> {
    let keys: Vec<&str> = path.split('.').collect();
    if keys.iter().any(|k| k.is_empty()) {
        return Err(format!("`{path}` is not a dotted field path"));
    }
    let mut at = table;
    for (i, k) in keys.iter().enumerate() {
        if i + 1 == keys.len() {
            at.insert(k.to_string(), value);
            return Ok(());
        }
        let next = at
            .entry(k.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        if let toml::Value::Array(items) = next {
            // `current.mean.0`: an array's element by its index, the path's last key
            let index = keys[i + 1];
            if i + 2 != keys.len() {
                return Err(format!(
                    "`{path}`: an element of the array `{k}` is a value, not a table"
                ));
            }
            let n = items.len();
            let slot = index
                .parse::<usize>()
                .ok()
                .and_then(|j| items.get_mut(j))
                .ok_or_else(|| {
                    format!("`{index}` in `{path}`: `{k}` has {n} elements, indexed 0..{n}")
                })?;
            *slot = value;
            return Ok(());
        }
        at = next
            .as_table_mut()
            .ok_or_else(|| format!("`{k}` in `{path}` is a value, not a table"))?;
    }
    Ok(())
}

impl Scenario {
    /// A built-in scenario by name, or a scenario file by path, with `overrides` (dotted
    /// field paths and their TOML values) applied before it is read.
    pub fn load(name_or_path: &str, overrides: &[(String, toml::Value)]) -> Result<Self, SimError> {
        let builtin = format!("scenarios/{name_or_path}.toml");
        let (text, file, directory) = match BUILTIN.iter().find(|(k, _)| *k == builtin) {
            Some((_, text)) => (text.to_string(), name_or_path.to_string(), None),
            None => {
                let path = Path::new(name_or_path);
                if path.extension().is_none() && !path.exists() {
                    return Err(SimError::Scenario {
                        scenario: name_or_path.into(),
                        field: "name".into(),
                        message: format!(
                            "no built-in scenario of that name ({}) and no such file",
                            BUILTIN_SCENARIOS.join(", ")
                        ),
                    });
                }
                let text = std::fs::read_to_string(path).map_err(|e| SimError::Io {
                    path: name_or_path.into(),
                    message: e.to_string(),
                })?;
                let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
                (text, name_or_path.to_string(), Some(dir))
            }
        };
        Self::parse(&text, &file, directory, overrides)
    }

    /// Scenario text; `file` names it in errors, `directory` is what its paths are relative
    /// to (`None`: the built-in files).
    pub fn parse(
        text: &str,
        file: &str,
        directory: Option<PathBuf>,
        overrides: &[(String, toml::Value)],
    ) -> Result<Self, SimError> {
        let mut table: toml::Table = toml::from_str(text).map_err(|e| SimError::Parse {
            file: file.into(),
            message: e.to_string(),
        })?;
        for (path, value) in overrides {
            set(&mut table, path, value.clone()).map_err(|message| SimError::Scenario {
                scenario: file.into(),
                field: path.clone(),
                message,
            })?;
        }
        let mut s =
            Scenario::deserialize(toml::Value::Table(table)).map_err(|e| SimError::Parse {
                file: file.into(),
                message: in_toml_terms(&e.to_string()),
            })?;
        s.directory = directory;
        s.check(file)?;
        Ok(s)
    }

    fn check(&self, file: &str) -> Result<(), SimError> {
        let bad = |field: &str, message: &str| SimError::Scenario {
            scenario: file.into(),
            field: field.into(),
            message: message.into(),
        };
        let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
        let positive = |v: f64| v.is_finite() && v > 0.0;
        let nonneg = |v: f64| v.is_finite() && v >= 0.0;
        if !positive(self.duration) {
            return Err(bad("duration", "must be finite and > 0"));
        }
        if !(finite(&self.start.vehicle.xyz) && finite(&self.start.vehicle.rpy)) {
            return Err(bad("start.vehicle", "must be finite"));
        }
        if !finite(&self.start.q) {
            return Err(bad("start.q", "must be finite"));
        }
        if !(finite(&self.object.pose.xyz) && finite(&self.object.pose.rpy)) {
            return Err(bad("object", "its pose must be finite"));
        }
        if !self.object.size.iter().all(|v| positive(*v)) {
            return Err(bad("object.size", "every edge must be finite and > 0"));
        }
        if !(finite(&self.goal.pose.xyz) && finite(&self.goal.pose.rpy)) {
            return Err(bad("goal", "its pose must be finite"));
        }
        if !positive(self.goal.tolerance) {
            return Err(bad("goal.tolerance", "must be finite and > 0"));
        }
        if !nonneg(self.goal.hold) || !nonneg(self.goal.settle) || self.goal.settle >= self.duration
        {
            return Err(bad(
                "goal.hold/settle",
                "must be finite, >= 0, and settle < duration",
            ));
        }
        let r = &self.rapier;
        if !(1..=64).contains(&r.solver_iterations) {
            return Err(bad("rapier.solver_iterations", "must be in 1..=64"));
        }
        self.check_payload(file)?;
        self.check_cooperation(file)?;
        if !(positive(self.water.density) && nonneg(self.water.gravity)) {
            return Err(bad("water", "density must be > 0, gravity >= 0"));
        }
        if !finite(&self.current.mean)
            || !nonneg(self.current.sigma)
            || !positive(self.current.time_constant)
        {
            return Err(bad("current", "mean finite, sigma >= 0, time_constant > 0"));
        }
        let r = &self.rates;
        if !(positive(r.physics) && r.physics >= 100.0) {
            return Err(bad("rates.physics", "must be at least 100 per second"));
        }
        for (v, name) in [
            (r.kcl, "rates.kcl"),
            (r.log, "rates.log"),
            (self.dcl.vehicle.rate, "dcl.vehicle.rate"),
            (self.dcl.joints.rate, "dcl.joints.rate"),
            (self.vision.rate, "vision.rate"),
            (self.navigation.rate, "navigation.rate"),
        ] {
            if !(positive(v) && v <= r.physics) {
                return Err(bad(name, "must be > 0 and at most rates.physics"));
            }
        }
        let v = &self.vision;
        if !(nonneg(v.latency) && nonneg(v.position_noise) && nonneg(v.angle_noise)) {
            return Err(bad("vision", "latency and noises must be finite and >= 0"));
        }
        let n = &self.navigation;
        if !n
            .position_error
            .iter()
            .chain(&n.attitude_error)
            .chain(&[n.velocity_error, n.rate_noise])
            .all(|x| nonneg(*x))
        {
            return Err(bad(
                "navigation",
                "errors and noises must be finite and >= 0",
            ));
        }
        if !n
            .position_time_constant
            .iter()
            .chain(&n.attitude_time_constant)
            .chain(&[n.velocity_time_constant])
            .all(|x| positive(*x))
        {
            return Err(bad("navigation", "time constants must be finite and > 0"));
        }
        if !(positive(self.encoders.counts_per_turn) && nonneg(self.encoders.velocity_filter)) {
            return Err(bad("encoders", "counts_per_turn > 0, velocity_filter >= 0"));
        }
        Ok(())
    }

    fn check_cooperation(&self, file: &str) -> Result<(), SimError> {
        let Some(c) = &self.cooperation else {
            return Ok(());
        };
        let bad = |field: &str, message: &str| SimError::Scenario {
            scenario: file.into(),
            field: format!("cooperation.{field}"),
            message: message.into(),
        };
        if self.payload.is_none() {
            return Err(bad("", "two agents need a [payload] to carry"));
        }
        if c.start.q.len() != self.start.q.len() {
            return Err(bad(
                "start.q",
                "the second agent has the first's model: as many joint positions",
            ));
        }
        let l = &c.link;
        if !(l.rate.is_finite() && l.rate > 0.0) {
            return Err(bad(
                "link.rate",
                "must be finite and > 0 (messages per second)",
            ));
        }
        if !(l.latency.is_finite() && l.latency >= 0.0 && l.jitter.is_finite() && l.jitter >= 0.0) {
            return Err(bad(
                "link.latency",
                "latency and jitter must be finite and >= 0 (s)",
            ));
        }
        if !(l.drop >= 0.0 && l.drop < 1.0) {
            return Err(bad("link.drop", "a probability in [0, 1)"));
        }
        if l.silent_after.is_some_and(|t| !t.is_finite()) {
            return Err(bad("link.silent_after", "must be finite (s)"));
        }
        let p = &c.policy;
        tpik_core::Regularization::new(p.lambda, p.threshold)
            .and_then(|r| {
                tpik_core::coop::Policy::new(p.mu0, r, p.stale_after, p.hold_time, p.smoothing)
            })
            .map_err(|e| bad("policy", &e.to_string()))?;
        Ok(())
    }

    fn check_payload(&self, file: &str) -> Result<(), SimError> {
        let bad = |field: &str, message: &str| SimError::Scenario {
            scenario: file.into(),
            field: field.into(),
            message: message.into(),
        };
        let g = &self.goal;
        let transport = g.kind == GoalKind::Transport;
        match &self.payload {
            None if transport => {
                return Err(bad(
                    "payload",
                    "a transport goal needs a [payload] to carry",
                ));
            }
            None => return Ok(()),
            Some(p) => {
                if !p.size.iter().all(|v| v.is_finite() && *v > 0.0) {
                    return Err(bad("payload.size", "every edge must be finite and > 0"));
                }
                let displaced = self.water.density * p.size.iter().product::<f64>();
                if !(p.mass_in_water.is_finite() && displaced + p.mass_in_water > 0.0) {
                    return Err(bad(
                        "payload.mass_in_water",
                        "must be finite, and its mass (the displaced water's plus this) > 0",
                    ));
                }
                if p.held_by[0] == p.held_by[1] && self.cooperation.is_none() {
                    return Err(bad("payload.held_by", "two different frames hold it"));
                }
                if !(p
                    .grasp
                    .xyz
                    .iter()
                    .chain(&p.grasp.rpy)
                    .all(|v| v.is_finite()))
                {
                    return Err(bad("payload.grasp", "must be finite"));
                }
                if !(p.drag_coefficient.is_finite() && p.drag_coefficient >= 0.0) {
                    return Err(bad("payload.drag_coefficient", "must be finite and >= 0"));
                }
            }
        }
        if transport {
            if g.frame != PAYLOAD_FRAME {
                return Err(bad(
                    "goal.frame",
                    &format!("a transport goal is the payload's: frame = \"{PAYLOAD_FRAME}\""),
                ));
            }
            if !g.angle_tolerance.is_some_and(|a| a.is_finite() && a > 0.0) {
                return Err(bad(
                    "goal.angle_tolerance",
                    "a transport goal needs one, finite and > 0 (rad)",
                ));
            }
            if !(g.closure_tolerance.is_finite() && g.closure_tolerance > 0.0) {
                return Err(bad("goal.closure_tolerance", "must be finite and > 0"));
            }
        }
        Ok(())
    }

    /// Whether the goal is met by a sample's errors (position m, angle rad): reach and
    /// transport goals (a hold goal is judged on the RMS).
    pub fn within_goal(&self, position: f64, angle: f64) -> bool {
        let g = &self.goal;
        match g.kind {
            GoalKind::Reach => position <= g.tolerance,
            GoalKind::Transport => {
                position <= g.tolerance && angle <= g.angle_tolerance.unwrap_or(f64::INFINITY)
            }
            GoalKind::Hold => false,
        }
    }

    /// The text of a file the scenario names, and the name to give it in errors.
    pub fn read(&self, relative: &str) -> Result<(String, String), SimError> {
        match &self.directory {
            Some(dir) => {
                let path = dir.join(relative);
                let name = path.display().to_string();
                let text = std::fs::read_to_string(&path).map_err(|e| SimError::Io {
                    path: name.clone(),
                    message: e.to_string(),
                })?;
                Ok((text, name))
            }
            None => {
                let key = normalize(&Path::new("scenarios").join(relative));
                BUILTIN
                    .iter()
                    .find(|(k, _)| *k == key)
                    .map(|(k, text)| (text.to_string(), k.to_string()))
                    .ok_or_else(|| SimError::Scenario {
                        scenario: self.name.clone(),
                        field: "file".into(),
                        message: format!("{key} is not a built-in file"),
                    })
            }
        }
    }

    /// The object's pose (world).
    pub fn object_pose(&self) -> Isometry3<f64> {
        self.object.pose.isometry()
    }

    /// The goal's pose (world).
    pub fn goal_pose(&self) -> Isometry3<f64> {
        self.object_pose() * self.goal.pose.isometry()
    }

    /// The object's edges.
    pub fn object_size(&self) -> Vector3<f64> {
        Vector3::from(self.object.size)
    }
}

/// serde's words for what a field expected, in a scenario file's terms: "expected struct
/// CurrentSpec" (a Rust type) becomes "expected a table of fields", "a sequence" an array.
fn in_toml_terms(message: &str) -> String {
    let mut out = String::with_capacity(message.len());
    let mut rest = message;
    while let Some(at) = rest.find("expected struct ") {
        out.push_str(&rest[..at]);
        out.push_str("expected a table of fields");
        rest = &rest[at + "expected struct ".len()..];
        rest = rest.trim_start_matches(|c: char| c.is_alphanumeric() || c == '_');
    }
    out.push_str(rest);
    out.replace("expected a sequence", "expected an array")
        .replace("expected a map", "expected a table")
}
