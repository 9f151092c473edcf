//! What a run recorded, at every kinematic-controller step, and its summary.

use nalgebra::{Isometry3, Vector3, Vector6};

use tpik_core::dynamic::JointLimits;

use crate::scenario::{GoalKind, Scenario};

/// The manipulability bound is judged after this initial transient (s).
pub const TRANSIENT: f64 = 5.0;

/// The state at one kinematic-controller step (true values, unless named otherwise).
#[derive(Clone, Debug, PartialEq)]
pub struct Sample {
    /// Simulated time (s).
    pub time: f64,
    /// Joint positions.
    pub q: Vec<f64>,
    /// Joint velocities.
    pub qdot: Vec<f64>,
    /// The controller's joint velocity reference (`y`'s arm part).
    pub qdot_reference: Vec<f64>,
    /// The vehicle's pose (world).
    pub vehicle_pose: Isometry3<f64>,
    /// The vehicle's velocity (its frame).
    pub vehicle_velocity: Vector6<f64>,
    /// The vehicle velocity the dynamic layer is asked to track.
    pub vehicle_reference: Vector6<f64>,
    /// The manipulability of the stack's manipulability task (NaN without one).
    pub manipulability: f64,
    /// The goal frame's distance to its goal (m).
    pub ee_position_error: f64,
    /// Its angle to the goal orientation (rad).
    pub ee_angle_error: f64,
    /// Every task's largest activation.
    pub activations: Vec<f64>,
    /// Whether a new vision estimate arrived since the last sample.
    pub vision_update: bool,
    /// The current (world).
    pub current: Vector3<f64>,
    /// Every thruster's thrust (N).
    pub thrusts: Vec<f64>,
    /// Every joint's torque (N m).
    pub torques: Vec<f64>,
    /// With a payload: how far the second holding frame's pose in the first's has drifted
    /// from the start's, distance (m; NaN without a payload).
    pub closure_position_error: f64,
    /// ... and angle (rad).
    pub closure_angle_error: f64,
    /// With a payload: the largest drift of a holding frame from its grasp on the payload,
    /// the payload joints' error, distance (m; NaN without a payload).
    pub grip_position_error: f64,
    /// ... and angle (rad).
    pub grip_angle_error: f64,
    /// With a payload: the internal wrench the hands exert on it over the last physics step
    /// (half the difference of its two joints' wrenches: the squeeze and twist that move
    /// nothing), force (N; NaN without a payload).
    pub internal_force: f64,
    /// ... and moment (N m).
    pub internal_moment: f64,
    /// With a payload: the relative twist of the holding frames that `y` commands (zero
    /// when the controller keeps the closure), linear (m/s; NaN without a payload).
    pub commanded_relative_speed: f64,
    /// ... and angular (rad/s).
    pub commanded_relative_rate: f64,
}

/// The figures a run is judged by.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Summary {
    /// The goal met: reached and held (reach), RMS within tolerance (hold), the payload
    /// brought to its pose and held there with the closure violation within its tolerance
    /// throughout (transport).
    pub success: bool,
    /// When the goal was reached to stay (reach and transport goals).
    pub grasped_at: Option<f64>,
    /// The smallest distance of any joint to its limits (rad or m).
    pub min_joint_margin: f64,
    /// The smallest manipulability after the initial transient ([`TRANSIENT`]).
    pub min_manipulability: f64,
    /// The largest step of the joint velocity reference between controller steps (rad/s).
    pub max_qdot_step: f64,
    /// RMS of the goal frame's position error after the scenario's settling time (m).
    pub rms_error: f64,
    /// The goal frame's last position error (m).
    pub final_error: f64,
    /// The goal frame's last angle error (rad).
    pub final_angle_error: f64,
    /// With a payload: the largest closure violation over the run, distance (m; `None`
    /// without a payload).
    pub max_closure_position: Option<f64>,
    /// ... and angle (rad).
    pub max_closure_angle: Option<f64>,
    /// With a payload: the largest error of its joints to the hands, distance (m; `None`
    /// without a payload).
    pub max_grip_position: Option<f64>,
    /// ... and angle (rad).
    pub max_grip_angle: Option<f64>,
    /// With a payload: the largest internal wrench of the hands on it, force (N; `None`
    /// without a payload).
    pub max_internal_force: Option<f64>,
    /// ... and moment (N m).
    pub max_internal_moment: Option<f64>,
    /// With a payload: the largest relative twist of the holding frames `y` commanded,
    /// linear (m/s; `None` without a payload).
    pub max_commanded_relative_speed: Option<f64>,
    /// ... and angular (rad/s).
    pub max_commanded_relative_rate: Option<f64>,
    /// The largest joint torque of the run, its magnitude (N m) and joint (index in `q`).
    pub peak_torque: (f64, usize),
    /// Simulated seconds per wall-clock second.
    pub real_time_factor: f64,
}

/// A run: its samples and what it came to.
#[derive(Clone, Debug)]
pub struct Run {
    /// The scenario's name.
    pub scenario: String,
    /// Its seed.
    pub seed: u64,
    /// Arm joint names, in `q`'s order.
    pub joint_names: Vec<String>,
    /// Task names, in the activations' order.
    pub task_names: Vec<String>,
    /// Every joint's (lower, upper, velocity) limits.
    pub limits: Vec<JointLimits>,
    /// The stack's lowest manipulability, if it has the task.
    pub manipulability_bound: Option<f64>,
    /// The samples.
    pub samples: Vec<Sample>,
    /// When the goal was reached to stay.
    pub grasped_at: Option<f64>,
    /// Simulated time (s).
    pub simulated: f64,
    /// Wall-clock time (s).
    pub wall_time: f64,
    /// Its figures (after the run ends).
    pub summary: Summary,
}

impl Run {
    pub(crate) fn new(
        scenario: &Scenario,
        joint_names: Vec<String>,
        task_names: Vec<String>,
        limits: Vec<JointLimits>,
        manipulability_bound: Option<f64>,
    ) -> Self {
        Self {
            scenario: scenario.name.clone(),
            seed: scenario.seed,
            joint_names,
            task_names,
            limits,
            manipulability_bound,
            samples: Vec::new(),
            grasped_at: None,
            simulated: 0.0,
            wall_time: 0.0,
            summary: Summary {
                success: false,
                grasped_at: None,
                min_joint_margin: f64::INFINITY,
                min_manipulability: f64::INFINITY,
                max_qdot_step: 0.0,
                rms_error: f64::NAN,
                final_error: f64::NAN,
                final_angle_error: f64::NAN,
                max_closure_position: None,
                max_closure_angle: None,
                max_grip_position: None,
                max_grip_angle: None,
                max_internal_force: None,
                max_internal_moment: None,
                max_commanded_relative_speed: None,
                max_commanded_relative_rate: None,
                peak_torque: (0.0, 0),
                real_time_factor: 0.0,
            },
        }
    }

    pub(crate) fn push(&mut self, s: Sample) {
        self.samples.push(s);
    }

    /// Every joint's largest torque magnitude over the run (N m), in `q`'s order.
    pub fn peak_torques(&self) -> Vec<f64> {
        let mut peak = vec![0.0f64; self.joint_names.len()];
        for s in &self.samples {
            for (p, t) in peak.iter_mut().zip(&s.torques) {
                *p = p.max(t.abs());
            }
        }
        peak
    }

    /// Computes the summary.
    pub(crate) fn finish(&mut self, scenario: &Scenario) {
        let mut margin = f64::INFINITY;
        let mut mu = f64::INFINITY;
        let mut step: f64 = 0.0;
        for (k, s) in self.samples.iter().enumerate() {
            for (q, (lo, hi, _)) in s.q.iter().zip(&self.limits) {
                margin = margin.min(q - lo).min(hi - q);
            }
            if s.time >= TRANSIENT && s.manipulability.is_finite() {
                mu = mu.min(s.manipulability);
            }
            if k > 0 {
                let prev = &self.samples[k - 1].qdot_reference;
                for (a, b) in s.qdot_reference.iter().zip(prev) {
                    step = step.max((a - b).abs());
                }
            }
        }
        let settled: Vec<f64> = self
            .samples
            .iter()
            .filter(|s| s.time >= scenario.goal.settle)
            .map(|s| s.ee_position_error)
            .collect();
        let rms = if settled.is_empty() {
            f64::NAN
        } else {
            (settled.iter().map(|e| e * e).sum::<f64>() / settled.len() as f64).sqrt()
        };
        let largest = |f: fn(&Sample) -> f64| {
            self.samples
                .iter()
                .map(f)
                .filter(|v| v.is_finite())
                .fold(None, |m: Option<f64>, v| Some(m.map_or(v, |m| m.max(v))))
        };
        let closure = (
            largest(|s| s.closure_position_error),
            largest(|s| s.closure_angle_error),
        );
        let grip = (
            largest(|s| s.grip_position_error),
            largest(|s| s.grip_angle_error),
        );
        let peak = self
            .peak_torques()
            .iter()
            .enumerate()
            .fold(
                (0.0, 0),
                |best, (j, &t)| if t > best.0 { (t, j) } else { best },
            );
        let success = match scenario.goal.kind {
            GoalKind::Reach => self.grasped_at.is_some(),
            GoalKind::Hold => {
                rms <= scenario.goal.tolerance && self.simulated >= scenario.duration - 1e-6
            }
            GoalKind::Transport => {
                self.grasped_at.is_some()
                    && closure
                        .0
                        .is_some_and(|c| c <= scenario.goal.closure_tolerance)
            }
        };
        self.summary = Summary {
            success,
            grasped_at: self.grasped_at,
            min_joint_margin: margin,
            min_manipulability: mu,
            max_qdot_step: step,
            rms_error: rms,
            final_error: self
                .samples
                .last()
                .map_or(f64::NAN, |s| s.ee_position_error),
            final_angle_error: self.samples.last().map_or(f64::NAN, |s| s.ee_angle_error),
            max_closure_position: closure.0,
            max_closure_angle: closure.1,
            max_grip_position: grip.0,
            max_grip_angle: grip.1,
            max_internal_force: largest(|s| s.internal_force),
            max_internal_moment: largest(|s| s.internal_moment),
            max_commanded_relative_speed: largest(|s| s.commanded_relative_speed),
            max_commanded_relative_rate: largest(|s| s.commanded_relative_rate),
            peak_torque: peak,
            real_time_factor: if self.wall_time > 0.0 {
                self.simulated / self.wall_time
            } else {
                f64::INFINITY
            },
        };
    }
}
