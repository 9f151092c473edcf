//! The node's control step, transport aside: messages in ([`Control::joint_state`],
//! [`Control::odometry`], [`Control::object_pose`], [`Control::request_action`]), then at
//! each cycle ([`Control::cycle`]) the watchdog, the controller's step on the inputs as
//! the gate left them, and the three outgoing messages written in place. Nothing allocates
//! once built: the outgoing messages' strings and arrays are reserved at construction, and
//! the controller is tpik-core's.
//!
//! The command is zero, with its [`Reason`], while any input's newest message was refused,
//! an input has not come yet, joint states or odometry are older than the input timeout
//! (the node's clock: when they arrived), or the object's pose is older than the largest
//! age allowed (its stamp against the joint state's: the vision's latency and rate, on the
//! robot's clock). It is computed again at the first cycle with every input good. The
//! controller's clock (action transitions) is the joint states' stamp.

use std::fmt::Write;
use std::sync::Arc;
use std::time::{Duration, Instant};

use tpik_core::config::StackConfig;
use tpik_core::dynamic::{AnyController, AnyRobot, StepInfo};
use tpik_core::model::urdf::Names;

use crate::frames::Frames;
use crate::inputs::{Fault, Gate, Input, Rejection};
use crate::line::Line;
use crate::msg::diagnostic_msgs::{self, DiagnosticArray, DiagnosticStatus, KeyValue};
use crate::msg::geometry_msgs::{PoseStamped, Twist, TwistStamped};
use crate::msg::nav_msgs::Odometry;
use crate::msg::sensor_msgs::JointState;
use crate::msg::std_msgs::Float64MultiArray;
use crate::msg::{Header, Time};

/// How the node treats its inputs.
#[derive(Clone, Debug, PartialEq)]
pub struct Settings {
    /// The bus's frame convention.
    pub frames: Frames,
    /// The world frame's name (odometry's and the object's `header.frame_id`).
    pub world_frame: String,
    /// The vehicle's frame name (odometry's `child_frame_id`, the vehicle command's frame);
    /// `None`: the URDF's root link.
    pub vehicle_frame: Option<String>,
    /// Zero commands when joint states or odometry arrived longer ago.
    pub input_timeout: Duration,
    /// Zero commands when the object's pose is older than this (s), by its stamp against
    /// the joint state's.
    pub max_object_age: f64,
    /// Pass the odometry's twist to the controller (arm-vehicle coordination).
    pub coordination: bool,
    /// The stack's action to switch to at the first step.
    pub action: Option<String>,
    /// The name the diagnostics give as `hardware_id`.
    pub hardware_id: String,
}

impl Default for Settings {
    fn default() -> Self {
        Self {
            frames: Frames::Enu,
            world_frame: "world".into(),
            vehicle_frame: None,
            input_timeout: Duration::from_millis(100),
            max_object_age: 1.0,
            coordination: true,
            action: None,
            hardware_id: "tpik".into(),
        }
    }
}

/// Why the command is what it is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Reason {
    /// The controller's.
    Ok,
    /// No valid message of this input yet.
    Waiting(Input),
    /// The last valid message of this input is older than the input timeout.
    Stale(Input),
    /// The object's pose is older than the largest age allowed.
    ObjectStale,
    /// An input's newest message was refused.
    Refused(Rejection),
    /// The controller returned an error, or a non-finite `y`.
    ControllerError,
}

impl Reason {
    /// Its name in the diagnostics (snake case).
    pub fn name(self) -> &'static str {
        match self {
            Reason::Ok => "ok",
            Reason::Waiting(Input::JointStates) => "waiting_for_joint_states",
            Reason::Waiting(Input::Odometry) => "waiting_for_odometry",
            Reason::Waiting(Input::ObjectPose) => "waiting_for_object_pose",
            Reason::Stale(Input::JointStates) => "stale_joint_states",
            Reason::Stale(Input::Odometry) => "stale_odometry",
            Reason::Stale(Input::ObjectPose) => "stale_object_pose",
            Reason::ObjectStale => "object_stale",
            Reason::Refused(_) => "refused",
            Reason::ControllerError => "controller_error",
        }
    }
}

/// The node's counts.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Counters {
    /// Cycles run.
    pub cycles: u64,
    /// Controller steps (cycles with new inputs, all good).
    pub steps: u64,
    /// Cycles that sent the last command again (no new input, all good).
    pub held: u64,
    /// Cycles that commanded zero.
    pub zero: u64,
    /// Of those, because an input was refused.
    pub zero_refused: u64,
    /// ... waiting for a first input.
    pub zero_waiting: u64,
    /// ... an input stale.
    pub zero_stale: u64,
    /// ... the object's pose too old.
    pub zero_object_stale: u64,
    /// ... the controller failed.
    pub controller_errors: u64,
    /// Actions switched to.
    pub actions: u64,
    /// Action requests naming no action of the stack.
    pub unknown_actions: u64,
}

impl Counters {
    /// Each count by its name in the diagnostics, in their order.
    pub fn fields(&self) -> [(&'static str, u64); 11] {
        [
            ("cycles", self.cycles),
            ("steps", self.steps),
            ("held", self.held),
            ("zero", self.zero),
            ("zero.refused", self.zero_refused),
            ("zero.waiting", self.zero_waiting),
            ("zero.stale", self.zero_stale),
            ("zero.object_stale", self.zero_object_stale),
            ("controller_errors", self.controller_errors),
            ("actions", self.actions),
            ("unknown_actions", self.unknown_actions),
        ]
    }
}

/// What a cycle sends.
#[derive(Clone, Debug, Default)]
pub struct Commands {
    /// The arm's joint velocities (URDF order): `std_msgs/Float64MultiArray`.
    pub joints: Arc<Float64MultiArray>,
    /// The vehicle's body velocity reference: `geometry_msgs/TwistStamped`, stamped with
    /// the joint state it answers.
    pub vehicle: Arc<TwistStamped>,
    /// The node's state, every task's activation, every level's report.
    pub diagnostics: Arc<DiagnosticArray>,
}

/// Keys of the first diagnostic status, in order.
const INPUT_KEYS: [&str; 3] = ["stamp.joint_states", "stamp.odometry", "stamp.object_pose"];
const LEVEL_KEYS: [&str; 10] = [
    "active_rows",
    "rank",
    "max_activation",
    "requested",
    "achieved",
    "residual",
    "regularized",
    "max_penalty",
    "saturation",
    "eigen_fallback",
];
/// Room for one value: a float in `{:e}` form is at most 24 bytes.
const VALUE: usize = 32;

/// The control step of the node.
pub struct Control {
    controller: Box<dyn AnyController>,
    gate: Gate,
    settings: Settings,
    actions: Vec<String>,
    /// An action to switch to at the next step.
    pending: Option<usize>,
    current_action: Option<usize>,
    tasks: usize,
    levels: usize,
    y: Vec<f64>,
    info: StepInfo,
    reason: Reason,
    counters: Counters,
    commands: Commands,
    /// The last action request refused, in words.
    action_detail: Line,
    compute_ns: u64,
}

impl Control {
    /// The node's control step for `stack` on `robot` (`file` names the stack in errors).
    pub fn new(
        robot: &dyn AnyRobot,
        names: &Names,
        stack: &StackConfig,
        file: &str,
        settings: Settings,
    ) -> Result<Self, String> {
        let controller = robot
            .controller(stack, names, file)
            .map_err(|e| format!("the stack on the model: {e}"))?;
        let actions: Vec<String> = stack.actions.iter().map(|a| a.name.clone()).collect();
        let pending = match &settings.action {
            None => None,
            Some(name) => Some(action_index(&actions, name).ok_or_else(|| {
                format!(
                    "--action {name:?}: the stack has no such action (it has: {})",
                    if actions.is_empty() {
                        "none".into()
                    } else {
                        actions.join(", ")
                    }
                )
            })?),
        };
        if !(settings.max_object_age > 0.0) {
            return Err(format!(
                "the largest object age must be above 0 s, got {}",
                settings.max_object_age
            ));
        }
        if settings.input_timeout.is_zero() {
            return Err("the input timeout must be above 0 s".into());
        }
        let vehicle_frame = settings
            .vehicle_frame
            .clone()
            .unwrap_or_else(|| names.frames.first().cloned().unwrap_or_default());
        let gate = Gate::new(
            &names.joints,
            settings.frames,
            &settings.world_frame,
            &vehicle_frame,
        );
        let n = controller.n();
        let tasks = stack.task_names();
        let mut level_names: Vec<String> = stack
            .levels
            .iter()
            .enumerate()
            .map(|(i, l)| l.name.clone().unwrap_or_else(|| format!("level {}", i + 1)))
            .collect();
        level_names.push("least priority".into());
        let commands = Commands {
            joints: Arc::new(Float64MultiArray {
                data: vec![0.0; n - 6],
                ..Default::default()
            }),
            vehicle: Arc::new(TwistStamped {
                header: Header {
                    stamp: Time::default(),
                    frame_id: vehicle_frame,
                },
                twist: Twist::default(),
            }),
            diagnostics: Arc::new(diagnostics_layout(
                &settings.hardware_id,
                &tasks,
                &level_names,
            )),
        };
        Ok(Self {
            controller,
            gate,
            settings,
            actions,
            pending,
            current_action: None,
            tasks: tasks.len(),
            levels: level_names.len(),
            y: vec![0.0; n],
            info: StepInfo {
                vehicle_reference: [0.0; 6],
                coordinated: false,
            },
            reason: Reason::Waiting(Input::JointStates),
            counters: Counters::default(),
            commands,
            action_detail: Line::with_capacity(256),
            compute_ns: 0,
        })
    }

    /// A joint state in.
    pub fn joint_state(&mut self, m: &JointState, now: Instant) -> Result<(), Rejection> {
        self.gate.joint_state(m, now)
    }

    /// An odometry in.
    pub fn odometry(&mut self, m: &Odometry, now: Instant) -> Result<(), Rejection> {
        self.gate.odometry(m, now)
    }

    /// An object pose in.
    pub fn object_pose(&mut self, m: &PoseStamped, now: Instant) -> Result<(), Rejection> {
        self.gate.object_pose(m, now)
    }

    /// Switch to the stack's action `name` at the next step (its transition starts at that
    /// step's time); `Err` with the actions there are when the stack has none of that name.
    pub fn request_action(&mut self, name: &str) -> Result<(), &str> {
        match action_index(&self.actions, name) {
            Some(a) => {
                self.pending = Some(a);
                Ok(())
            }
            None => {
                self.counters.unknown_actions += 1;
                self.action_detail.clear();
                let _ = write!(self.action_detail, "no action {name:?} (the stack has:");
                for a in &self.actions {
                    let _ = write!(self.action_detail, " {a}");
                }
                let _ = write!(self.action_detail, ")");
                Err(self.action_detail.as_str())
            }
        }
    }

    /// The gate (the inputs as the controller sees them, their counts).
    pub fn gate(&self) -> &Gate {
        &self.gate
    }

    /// The counts.
    pub fn counters(&self) -> &Counters {
        &self.counters
    }

    /// Why the last command is what it is.
    pub fn reason(&self) -> Reason {
        self.reason
    }

    /// `y` of the last step (arm joints, then the vehicle; zero while commanding zero).
    pub fn y(&self) -> &[f64] {
        &self.y
    }

    /// The last cycle's commands.
    pub fn commands(&self) -> &Commands {
        &self.commands
    }

    /// The action switched to last (the stack's index).
    pub fn action(&self) -> Option<usize> {
        self.current_action
    }

    /// The stack's actions.
    pub fn actions(&self) -> &[String] {
        &self.actions
    }

    /// Nanoseconds the last controller step took.
    pub fn compute_ns(&self) -> u64 {
        self.compute_ns
    }

    /// Why the command must be zero now, if it must.
    fn watchdog(&self, now: Instant) -> Option<Reason> {
        let book = &self.gate.book;
        if let Some(r) = book.refused() {
            return Some(Reason::Refused(r));
        }
        for input in Input::ALL {
            if book.slot(input).stamp.is_none() {
                return Some(Reason::Waiting(input));
            }
        }
        for input in [Input::JointStates, Input::Odometry] {
            let since = book
                .slot(input)
                .arrived
                .map_or(Duration::MAX, |t| now.saturating_duration_since(t));
            if since > self.settings.input_timeout {
                return Some(Reason::Stale(input));
            }
        }
        let stamp = |i: Input| book.slot(i).stamp.map_or(0.0, Time::seconds);
        if stamp(Input::JointStates) - stamp(Input::ObjectPose) > self.settings.max_object_age {
            return Some(Reason::ObjectStale);
        }
        None
    }

    /// One cycle at `now`: zero and why, or the controller's step on new inputs, or the last
    /// command again (no new input); the outgoing messages written.
    pub fn cycle(&mut self, now: Instant) -> &Commands {
        self.counters.cycles += 1;
        let news = self.gate.book.take_news();
        let reason = match self.watchdog(now) {
            Some(r) => r,
            None if news || self.reason != Reason::Ok => self.step(),
            None => {
                self.counters.held += 1;
                Reason::Ok
            }
        };
        if reason != Reason::Ok {
            self.counters.zero += 1;
            let c = &mut self.counters;
            match reason {
                Reason::Refused(_) => c.zero_refused += 1,
                Reason::Waiting(_) => c.zero_waiting += 1,
                Reason::Stale(_) => c.zero_stale += 1,
                Reason::ObjectStale => c.zero_object_stale += 1,
                Reason::ControllerError | Reason::Ok => {}
            }
            self.y.fill(0.0);
            self.info.vehicle_reference = [0.0; 6];
            self.info.coordinated = false;
        }
        self.reason = reason;
        self.write_commands();
        &self.commands
    }

    /// The controller's step on the gate's inputs.
    fn step(&mut self) -> Reason {
        let g = &self.gate;
        let time = g
            .book
            .slot(Input::JointStates)
            .stamp
            .map_or(0.0, Time::seconds);
        let start = Instant::now();
        let mut ok = true;
        if let Some(a) = self.pending.take() {
            ok = self.controller.set_action(a, time).is_ok();
            if ok {
                self.current_action = Some(a);
                self.counters.actions += 1;
            }
        }
        let velocity = self.settings.coordination.then_some(g.vehicle_velocity);
        let r = ok
            .then(|| {
                self.controller
                    .step(&g.q, g.vehicle, g.object, velocity, time, &mut self.y)
            })
            .and_then(Result::ok)
            .filter(|_| self.y.iter().all(|v| v.is_finite()));
        self.compute_ns = u64::try_from(start.elapsed().as_nanos()).unwrap_or(u64::MAX);
        match r {
            Some(info) => {
                self.counters.steps += 1;
                self.info = info;
                Reason::Ok
            }
            None => {
                self.counters.controller_errors += 1;
                Reason::ControllerError
            }
        }
    }

    fn write_commands(&mut self) {
        let n = self.y.len();
        let frames = self.gate.frames();
        let stamp = self
            .gate
            .book
            .slot(Input::JointStates)
            .stamp
            .unwrap_or_default();
        let joints = Arc::make_mut(&mut self.commands.joints);
        joints.data.copy_from_slice(&self.y[..n - 6]);
        let vehicle = Arc::make_mut(&mut self.commands.vehicle);
        vehicle.header.stamp = stamp;
        vehicle.twist = Twist::from_array(frames.twist(self.info.vehicle_reference));
        self.write_diagnostics(stamp);
    }

    fn write_diagnostics(&mut self, stamp: Time) {
        let d = Arc::make_mut(&mut self.commands.diagnostics);
        d.header.stamp = stamp;
        let book = &self.gate.book;
        let (status, rest) = d.status.split_at_mut(1);
        let s = &mut status[0];
        s.level = match self.reason {
            Reason::Ok => diagnostic_msgs::OK,
            Reason::Waiting(_) => diagnostic_msgs::WARN,
            Reason::Stale(_) | Reason::ObjectStale => diagnostic_msgs::STALE,
            Reason::Refused(_) | Reason::ControllerError => diagnostic_msgs::ERROR,
        };
        s.message.clear();
        match self.reason {
            Reason::Ok => Line::write_into(&mut s.message, format_args!("commanding")),
            Reason::Refused(_) => Line::write_into(
                &mut s.message,
                format_args!("zero: {}", book.detail.as_str()),
            ),
            r => Line::write_into(&mut s.message, format_args!("zero: {}", r.name())),
        }
        let mut v = s.values.iter_mut();
        let mut put = |args: std::fmt::Arguments<'_>| {
            if let Some(kv) = v.next() {
                kv.value.clear();
                Line::write_into(&mut kv.value, args);
            }
        };
        put(format_args!("{}", self.reason.name()));
        match self.reason {
            Reason::Refused(r) => put(format_args!("{}.{}", r.input.name(), r.fault.name())),
            _ => put(format_args!("")),
        }
        match self.current_action {
            Some(a) => put(format_args!("{}", self.actions[a])),
            None => put(format_args!("")),
        }
        for input in Input::ALL {
            match book.slot(input).stamp {
                Some(t) => put(format_args!("{}.{:09}", t.sec, t.nanosec)),
                None => put(format_args!("")),
            }
        }
        put(format_args!("{}", self.compute_ns / 1000));
        for (_, x) in self.counters.fields() {
            put(format_args!("{x}"));
        }
        for input in Input::ALL {
            let k = book.counters(input);
            put(format_args!("{}", k.received));
            put(format_args!("{}", k.accepted));
            put(format_args!("{}", k.extra_joints));
            for f in Fault::ALL {
                put(format_args!("{}", k.rejected[f as usize]));
            }
        }
        for (i, s) in rest[..self.tasks].iter_mut().enumerate() {
            let (value, activation) = self.controller.task_state(i).unwrap_or((0.0, 0.0));
            s.level = diagnostic_msgs::OK;
            write_value(&mut s.values[0], activation);
            write_value(&mut s.values[1], value);
        }
        for (i, s) in rest[self.tasks..self.tasks + self.levels]
            .iter_mut()
            .enumerate()
        {
            let Some(r) = self.controller.report(i) else {
                s.level = diagnostic_msgs::STALE;
                for kv in &mut s.values {
                    kv.value.clear();
                }
                continue;
            };
            s.level = diagnostic_msgs::OK;
            let f = [
                r.active_rows as f64,
                r.rank as f64,
                r.max_activation,
                r.requested,
                r.achieved,
                r.residual,
                r.regularized as f64,
                r.max_penalty,
                r.saturation,
                f64::from(u8::from(r.eigen_fallback)),
            ];
            for (kv, x) in s.values.iter_mut().zip(f) {
                write_value(kv, x);
            }
        }
    }
}

fn action_index(actions: &[String], name: &str) -> Option<usize> {
    actions.iter().position(|a| a == name)
}

/// A float as the shortest text that reads back to the same bits (`{:e}`).
fn write_value(kv: &mut KeyValue, x: f64) {
    kv.value.clear();
    Line::write_into(&mut kv.value, format_args!("{x:e}"));
}

fn key(k: impl Into<String>) -> KeyValue {
    KeyValue {
        key: k.into(),
        value: String::with_capacity(VALUE),
    }
}

/// The diagnostics' statuses and keys, fixed at start-up (only values change).
fn diagnostics_layout(hardware: &str, tasks: &[String], levels: &[String]) -> DiagnosticArray {
    let mut node = vec![key("reason"), key("refused"), key("action")];
    node.extend(INPUT_KEYS.iter().map(|k| key(*k)));
    node.push(key("compute_us"));
    node.extend(Counters::default().fields().iter().map(|(k, _)| key(*k)));
    for input in Input::ALL {
        for what in ["received", "accepted", "extra_joints"] {
            node.push(key(format!("{}.{what}", input.name())));
        }
        for f in Fault::ALL {
            node.push(key(format!("{}.rejected.{}", input.name(), f.name())));
        }
    }
    let status = |name: String, values: Vec<KeyValue>, message: String| DiagnosticStatus {
        level: diagnostic_msgs::OK,
        name,
        message,
        hardware_id: hardware.to_owned(),
        values,
    };
    let mut all = vec![status(
        "tpik: command".into(),
        node,
        String::with_capacity(320),
    )];
    for t in tasks {
        all.push(status(
            format!("tpik: task {t}"),
            vec![key("activation"), key("value")],
            String::new(),
        ));
    }
    for l in levels {
        all.push(status(
            format!("tpik: level {l}"),
            LEVEL_KEYS.iter().map(|k| key(*k)).collect(),
            String::new(),
        ));
    }
    DiagnosticArray {
        header: Header::default(),
        status: all,
    }
}
