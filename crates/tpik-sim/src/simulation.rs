//! The closed loop: the plant at the physics rate; the sensors at theirs; the kinematic
//! control layer (tpik's controller) from the sensors' outputs only; the dynamic control
//! layer tracking its `y` with the thrusters and the joint torques. Rates are rounded to
//! whole numbers of physics steps.

use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use nalgebra::{Isometry3, Vector6};

use tpik_core::config::{StackConfig, TaskConfig};
use tpik_core::dynamic::{AnyController, AnyRobot};
use tpik_core::model::ManipulabilityRows;
use tpik_core::model::urdf::Names;

use crate::dcl::{JointController, VehicleController};
use crate::error::SimError;
use crate::multibody::JointKind;
use crate::noise::Noise;
use crate::plant::{Object, PayloadConfig, Plant};
use crate::run::{Run, Sample};
use crate::scenario::{GoalKind, PAYLOAD_FRAME, Scenario};
use crate::sensors::{Encoders, Navigation, Vision};
use crate::thrusters::Thrusters;
use crate::water::{Current, HydroFile, Water};

/// Noise streams: each random process its own, so adding one changes no other.
mod stream {
    pub const CURRENT: u64 = 1;
    pub const VISION: u64 = 2;
    pub const NAVIGATION: u64 = 3;
}

/// One kinematic-controller step's input, as the sensors gave it.
#[derive(Clone, Debug, PartialEq)]
pub struct KclInput {
    /// Simulated time (s).
    pub time: f64,
    /// The encoders' joint positions.
    pub q: Vec<f64>,
    /// The navigation's vehicle pose.
    pub vehicle: Isometry3<f64>,
    /// The vision's object pose.
    pub object: Isometry3<f64>,
    /// The navigation's vehicle velocity, with the arm-vehicle coordination.
    pub vehicle_velocity: Option<[f64; 6]>,
    /// The action started at this step (the stack's index), at the first vision estimate.
    pub action: Option<usize>,
}

/// A scenario, built and running.
///
/// ```
/// use tpik_sim::{Scenario, Simulation};
///
/// // the built-in mission, its first half second, with its log
/// let overrides = [("duration".to_string(), toml::Value::Float(0.5))];
/// let scenario = Scenario::load("trident", &overrides)?;
/// let log = std::env::temp_dir().join("tpik-doc-trident.mcap");
/// let run = Simulation::new(scenario)?
///     .run(Some(&log), &mut |_t| {})
///     .map_err(|(e, _partial)| e)?;
/// assert_eq!(run.samples.len(), 50); // the controller at 100 Hz
/// assert!(run.samples.iter().all(|s| s.q.iter().all(|q| q.is_finite())));
/// # Ok::<(), tpik_sim::SimError>(())
/// ```
pub struct Simulation {
    scenario: Scenario,
    plant: Plant,
    robot: Arc<dyn AnyRobot>,
    names: Names,
    controller: Box<dyn AnyController>,
    task_names: Vec<String>,
    vehicle_dcl: VehicleController,
    joint_dcl: JointController,
    vision: Vision,
    navigation: Navigation,
    encoders: Encoders,
    periods: Periods,
    camera: Isometry3<f64>,
    /// The frame the goal is for (`None`: the payload).
    goal_frame: Option<usize>,
    manipulability: Option<(usize, ManipulabilityRows, f64)>,
    y: Vec<f64>,
    vehicle_reference: Vector6<f64>,
    saturated: bool,
    steps: u64,
    vision_changed: bool,
    /// The sample of a step whose physics failed.
    unfinished: Option<Sample>,
    /// The action to start with the first vision estimate.
    start_action: Option<usize>,
    /// Every kinematic-controller step's input, when asked for ([`Simulation::record_kcl`]).
    kcl_record: Option<Vec<KclInput>>,
    /// Hardware in the loop: the controller in another process.
    #[cfg(feature = "hil")]
    remote: Option<crate::remote::Remote>,
    /// A controller over a bus ([`Simulation::drive_over`]).
    bridge: Option<Box<dyn crate::bridge::Bridge>>,
    /// How [`Simulation::run`] logs ([`Simulation::log_with`]).
    log_options: crate::log::LogOptions,
    /// Simulated seconds per wall-clock second, when the run is paced.
    pace: Option<f64>,
}

#[derive(Clone, Copy, Debug)]
struct Periods {
    kcl: u64,
    vehicle: u64,
    joints: u64,
    navigation: u64,
    log: u64,
}

/// Steps of the `physics` rate per step of `rate` (at least one).
pub(crate) fn period(physics: f64, rate: f64) -> u64 {
    ((physics / rate).round() as u64).max(1)
}

impl Simulation {
    /// Builds a scenario: the plant from its URDF and hydrodynamics, the controller from its
    /// stack on the same URDF, the sensors and the dynamic control layer.
    pub fn new(scenario: Scenario) -> Result<Self, SimError> {
        if scenario.cooperation.is_some() {
            return Err(SimError::Scenario {
                scenario: scenario.name.clone(),
                field: "cooperation".into(),
                message: "two agents: run it with tpik_sim::cooperative::CooperativeSimulation"
                    .into(),
            });
        }
        let (urdf, urdf_file) = scenario.read(&scenario.model)?;
        let (robot, names) = tpik_core::dynamic::parse(&urdf, &urdf_file)?;
        let (stack_text, stack_file) = scenario.read(&scenario.stack)?;
        let mut stack: StackConfig = tpik_core::config::parse(&stack_text, &stack_file)
            .map_err(tpik_core::dynamic::AnyError::Config)?;
        if scenario.start.q.len() + 6 == robot.n() {
            hold_the_grasp(&scenario, &mut stack, robot.as_ref(), &names)?;
        }
        let controller = robot.controller(&stack, &names, &stack_file)?;
        let start_action = match &scenario.kcl.action {
            Some(name) => Some(
                stack
                    .actions
                    .iter()
                    .position(|a| &a.name == name)
                    .ok_or_else(|| SimError::Scenario {
                        scenario: scenario.name.clone(),
                        field: "kcl.action".into(),
                        message: format!(
                            "the stack has no action \"{name}\" (actions: {})",
                            stack
                                .actions
                                .iter()
                                .map(|a| a.name.as_str())
                                .collect::<Vec<_>>()
                                .join(", ")
                        ),
                    })?,
            ),
            None => (!stack.actions.is_empty()).then_some(0),
        };
        let hydro = match &scenario.hydrodynamics {
            Some(h) => {
                let (text, file) = scenario.read(h)?;
                HydroFile::parse(&text, &file)?
            }
            None => HydroFile::none(),
        };
        if scenario.start.q.len() != robot.n() - 6 {
            return Err(SimError::Scenario {
                scenario: scenario.name.clone(),
                field: "start.q".into(),
                message: format!(
                    "{} joint positions, the model has {} joints",
                    scenario.start.q.len(),
                    robot.n() - 6
                ),
            });
        }
        let water = Water {
            density: scenario.water.density,
            gravity: scenario.water.gravity,
        };
        let c = &scenario.current;
        let current = Current::new(
            c.mean.into(),
            c.sigma,
            c.time_constant,
            Noise::new(scenario.seed, stream::CURRENT),
        );
        // with a payload, the object is the drop-off target: no solid
        let object = scenario.payload.is_none().then(|| Object {
            pose: scenario.object_pose(),
            size: scenario.object_size(),
        });
        let mut builder = Plant::builder(&urdf, &urdf_file)
            .hydrodynamics(hydro)
            .water(water)
            .current(current)
            .thrusters(Thrusters::girona500())
            .start(scenario.start.vehicle.isometry(), &scenario.start.q)
            .dt(1.0 / scenario.rates.physics)
            .solver_iterations(scenario.rapier.solver_iterations)
            .seafloor(object);
        if let Some(p) = &scenario.payload {
            for (k, name) in p.held_by.iter().enumerate() {
                if names.frame(name).is_none() {
                    return Err(SimError::Scenario {
                        scenario: scenario.name.clone(),
                        field: format!("payload.held_by[{k}]"),
                        message: format!(
                            "no link \"{name}\" in the model (links: {})",
                            names.frames.join(", ")
                        ),
                    });
                }
            }
            builder = builder.payload(PayloadConfig {
                size: nalgebra::Vector3::from(p.size),
                mass_in_water: p.mass_in_water,
                held_by: p.held_by.clone(),
                grasp: p.grasp.isometry(),
                drag_coefficient: p.drag_coefficient,
            });
        }
        let plant = builder.build()?;
        let frame = |name: &str, field: &str| {
            names.frame(name).ok_or_else(|| SimError::Scenario {
                scenario: scenario.name.clone(),
                field: field.into(),
                message: format!(
                    "no link \"{name}\" in the model (links: {})",
                    names.frames.join(", ")
                ),
            })
        };
        let camera_frame = frame(&scenario.vision.camera, "vision.camera")?;
        let goal_frame = match scenario.goal.kind {
            GoalKind::Transport if scenario.goal.frame == PAYLOAD_FRAME => None,
            _ => Some(frame(&scenario.goal.frame, "goal.frame")?),
        };
        // the camera is fixed to the vehicle: its pose in the vehicle's frame
        let camera = robot.pose(camera_frame, &scenario.start.q, &Isometry3::identity())?;
        let manipulability = stack
            .levels
            .iter()
            .flat_map(|l| &l.tasks)
            .find_map(|t| match t {
                TaskConfig::Manipulability {
                    frame, min, rows, ..
                } => names.frame(frame).map(|f| {
                    let rows = match rows {
                        tpik_core::config::RowsConfig::Full => ManipulabilityRows::Full,
                        tpik_core::config::RowsConfig::Position => ManipulabilityRows::Position,
                    };
                    (f, rows, *min)
                }),
                _ => None,
            });
        let inertia = plant.vehicle_inertia();
        let vehicle_dcl =
            VehicleController::new(scenario.dcl.vehicle, inertia, plant.robot.bodies[0].hydro)?;
        let joint_dcl = JointController::new(
            scenario.dcl.joints,
            // the free arms' inertias: the payload's share in them would overstate what
            // the distal joints move in the closed chain, and their loops then chatter
            plant.robot.joint_inertias(&plant.physics),
            plant.robot.joints.iter().map(|j| j.effort).collect(),
        )?;
        let revolute: Vec<bool> = plant
            .robot
            .joints
            .iter()
            .map(|j| j.kind == JointKind::Revolute)
            .collect();
        let r = &scenario.rates;
        let periods = Periods {
            kcl: period(r.physics, r.kcl),
            vehicle: period(r.physics, scenario.dcl.vehicle.rate),
            joints: period(r.physics, scenario.dcl.joints.rate),
            navigation: period(r.physics, scenario.navigation.rate),
            log: period(r.physics, r.log),
        };
        let n = robot.n();
        Ok(Self {
            vision: Vision::new(
                scenario.vision.clone(),
                Noise::new(scenario.seed, stream::VISION),
            ),
            navigation: Navigation::new(
                scenario.navigation,
                Noise::new(scenario.seed, stream::NAVIGATION),
            ),
            encoders: Encoders::new(scenario.encoders, &revolute),
            task_names: stack.task_names(),
            scenario,
            plant,
            robot,
            names,
            controller,
            vehicle_dcl,
            joint_dcl,
            periods,
            camera,
            goal_frame,
            manipulability,
            y: vec![0.0; n],
            vehicle_reference: Vector6::zeros(),
            saturated: false,
            steps: 0,
            vision_changed: false,
            unfinished: None,
            start_action,
            kcl_record: None,
            #[cfg(feature = "hil")]
            remote: None,
            bridge: None,
            log_options: crate::log::LogOptions::default(),
            pace: None,
        })
    }

    /// Records every kinematic-controller step's input from now on, to replay the controller
    /// offline (the worst-step benchmark, tuning a stack on a run's states).
    pub fn record_kcl(&mut self) {
        self.kcl_record.get_or_insert_with(Vec::new);
    }

    /// The inputs recorded since [`record_kcl`](Self::record_kcl), oldest first.
    pub fn kcl_inputs(&self) -> &[KclInput] {
        self.kcl_record.as_deref().unwrap_or(&[])
    }

    /// The scenario.
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    /// The plant.
    pub fn plant(&self) -> &Plant {
        &self.plant
    }

    /// The model's link and joint names.
    pub fn names(&self) -> &Names {
        &self.names
    }

    /// Every task's name, `level: type`.
    pub fn task_names(&self) -> &[String] {
        &self.task_names
    }

    /// The lowest manipulability the stack allows, if it has the task.
    pub fn manipulability_bound(&self) -> Option<f64> {
        self.manipulability.map(|m| m.2)
    }

    /// Simulated time (s).
    pub fn time(&self) -> f64 {
        self.plant.time()
    }

    /// One physics step, with whatever sensor, controller and log updates fall on it.
    /// Returns a sample of the run at every kinematic-controller step.
    pub fn step(&mut self) -> Result<Option<Sample>, SimError> {
        let k = self.steps;
        let t = self.plant.time();
        let dt = self.plant.dt();
        let physics = &self.plant.physics;
        let robot = &self.plant.robot;
        let q_true = robot.q(physics)?;
        let vehicle_true = robot.pose(physics, 0);
        let velocity_true = robot.vehicle_velocity(physics)?;

        // sensors
        if k.is_multiple_of(self.periods.navigation) {
            self.navigation.update(t, &vehicle_true, &velocity_true);
        }
        if k.is_multiple_of(self.periods.joints) {
            self.encoders
                .update(&q_true, dt * self.periods.joints as f64);
        }
        let camera_true = vehicle_true * self.camera;
        let camera_estimate = self.navigation.pose() * self.camera;
        let object = self.scenario.object_pose();
        let seen_now = self
            .vision
            .update(t, &camera_true, &object, &camera_estimate);
        self.vision_changed |= seen_now;

        // a controller over a bus: the readings out as they update, its newest command in
        if let Some(bridge) = self.bridge.as_mut() {
            let n = self.y.len();
            let joints = k.is_multiple_of(self.periods.joints);
            let torques = joints.then(|| self.plant.joint_torques());
            bridge.publish(&crate::bridge::Readings {
                time: t,
                joints: torques.map(|effort| crate::bridge::Joints {
                    q: self.encoders.q(),
                    qdot: self.encoders.qdot(),
                    effort,
                }),
                navigation: k
                    .is_multiple_of(self.periods.navigation)
                    .then(|| (self.navigation.pose(), self.navigation.velocity())),
                vision: seen_now
                    .then(|| self.vision.estimate().zip(self.vision.estimate_time()))
                    .flatten()
                    .map(|(pose, at)| (at, pose)),
                truth: (vehicle_true, object),
            })?;
            bridge.command(t, &mut self.y[..n - 6], &mut self.vehicle_reference)?;
            for i in 0..6 {
                self.y[n - 6 + i] = self.vehicle_reference[i];
            }
        }

        // the kinematic control layer, from the sensors
        let mut sample = None;
        if k.is_multiple_of(self.periods.kcl) {
            if self.bridge.is_none()
                && let Some(seen) = self.vision.estimate()
            {
                let action = self.start_action.take();
                if let Some(a) = action {
                    self.controller.set_action(a, t)?;
                }
                let v = self.navigation.velocity();
                let measured = self.scenario.kcl.coordination.then(|| {
                    let mut a = [0.0; 6];
                    a.copy_from_slice(v.as_slice());
                    a
                });
                if let Some(record) = self.kcl_record.as_mut() {
                    record.push(KclInput {
                        time: t,
                        q: self.encoders.q().to_vec(),
                        vehicle: self.navigation.pose(),
                        object: seen,
                        vehicle_velocity: measured,
                        action,
                    });
                }
                self.vehicle_reference = self.kcl(t, seen, measured)?;
            }
            sample = Some(self.sample(t, &q_true, &vehicle_true, &velocity_true)?);
            self.vision_changed = false;
        }

        // the dynamic control layer
        let n = self.y.len();
        if k.is_multiple_of(self.periods.vehicle) {
            let dtv = dt * self.periods.vehicle as f64;
            let wrench = self.vehicle_dcl.update(
                &self.vehicle_reference,
                &self.navigation.velocity(),
                dtv,
                self.saturated,
            );
            self.saturated = self.plant.thrusters.allocate(&wrench).scale < 1.0;
        }
        if k.is_multiple_of(self.periods.joints) {
            let dtj = dt * self.periods.joints as f64;
            let torques = self
                .joint_dcl
                .update(&self.y[..n - 6], self.encoders.qdot(), dtj)
                .to_vec();
            self.plant.set_joint_torques(&torques)?;
        }

        if let Err(e) = self.plant.step() {
            self.unfinished = sample;
            return Err(e);
        }
        self.steps += 1;
        Ok(sample)
    }

    /// The kinematic control layer's step: `y` and the vehicle's reference, in-process or
    /// (hardware in the loop) from the remote loop.
    fn kcl(
        &mut self,
        t: f64,
        seen: Isometry3<f64>,
        measured: Option<[f64; 6]>,
    ) -> Result<Vector6<f64>, SimError> {
        #[cfg(feature = "hil")]
        if let Some(remote) = self.remote.as_mut() {
            let seen_at = self.vision.estimate_time().unwrap_or(t);
            return remote.step(
                t,
                self.encoders.q(),
                &self.navigation.pose(),
                measured,
                &seen,
                seen_at,
                &mut self.y,
            );
        }
        let info = self.controller.step(
            self.encoders.q(),
            self.navigation.pose(),
            seen,
            measured,
            t,
            &mut self.y,
        )?;
        Ok(Vector6::from_column_slice(&info.vehicle_reference))
    }

    /// Hardware in the loop: from now on the kinematic control layer is the `tpik-rt` loop
    /// behind `remote` (started with this scenario's model and stack, and its action if it
    /// has one: `--action`). The run's activations are then not known here (zero).
    #[cfg(feature = "hil")]
    pub fn drive_remotely(&mut self, remote: crate::remote::Remote) {
        self.start_action = None;
        self.remote = Some(remote);
    }

    /// From now on the kinematic control layer is on the other side of `bridge` (a ROS 2
    /// controller, say): the sensors' readings go out as they update, its commands come in
    /// whenever they come, and the run's activations are not known here (zero). The
    /// scenario's starting action is the bridge's controller's to choose.
    pub fn drive_over(&mut self, bridge: Box<dyn crate::bridge::Bridge>) {
        self.start_action = None;
        self.bridge = Some(bridge);
    }

    /// The robot's model (its kinematics), as the controller and the bridge know it.
    pub fn robot(&self) -> Arc<dyn AnyRobot> {
        Arc::clone(&self.robot)
    }

    /// How [`run`](Self::run) writes its log: the format, and the live server that shows the
    /// run in Foxglove while it goes (then the run logs even without a file, and is paced at
    /// real time unless [`pace`](Self::pace) says otherwise).
    pub fn log_with(&mut self, options: crate::log::LogOptions) {
        if options.live.is_some() && self.pace.is_none() {
            self.pace = Some(1.0);
        }
        self.log_options = options;
    }

    /// Runs at `speed` simulated seconds per wall-clock second (`None`: as fast as it can).
    pub fn pace(&mut self, speed: Option<f64>) {
        self.pace = speed.filter(|s| s.is_finite() && *s > 0.0);
    }

    /// The link to the remote loop, if the run is hardware in the loop.
    #[cfg(feature = "hil")]
    pub fn remote(&self) -> Option<&crate::remote::Remote> {
        self.remote.as_ref()
    }

    fn sample(
        &self,
        t: f64,
        q: &[f64],
        vehicle: &Isometry3<f64>,
        velocity: &Vector6<f64>,
    ) -> Result<Sample, SimError> {
        let n = self.y.len();
        let ee = match self.goal_frame {
            Some(f) => self.robot.pose(f, q, vehicle)?,
            None => self
                .plant
                .payload_pose()
                .unwrap_or_else(Isometry3::identity),
        };
        let goal = self.scenario.goal_pose();
        let closure = self.plant.closure_violation();
        let grip = self.plant.grip_error();
        let internal = self.plant.payload_internal_wrench();
        let relative = self.commanded_relative_twist(q, vehicle)?;
        let mu = match self.manipulability {
            Some((f, rows, _)) => self.robot.manipulability(f, q, rows)?.0,
            None => f64::NAN,
        };
        Ok(Sample {
            time: t,
            q: q.to_vec(),
            qdot: self.plant.robot.qdot(&self.plant.physics)?,
            qdot_reference: self.y[..n - 6].to_vec(),
            vehicle_pose: *vehicle,
            vehicle_velocity: *velocity,
            vehicle_reference: self.vehicle_reference,
            manipulability: mu,
            ee_position_error: (ee.translation.vector - goal.translation.vector).norm(),
            ee_angle_error: ee.rotation.angle_to(&goal.rotation),
            activations: (0..self.controller.task_count())
                .map(|i| self.controller.task_state(i).map_or(0.0, |s| s.1))
                .collect(),
            vision_update: self.vision_changed,
            current: self.plant.current.velocity(),
            thrusts: self.plant.thrusters.thrusts().iter().copied().collect(),
            torques: self.plant.joint_torques().to_vec(),
            closure_position_error: closure.map_or(f64::NAN, |c| c.0),
            closure_angle_error: closure.map_or(f64::NAN, |c| c.1),
            grip_position_error: grip.map_or(f64::NAN, |c| c.0),
            grip_angle_error: grip.map_or(f64::NAN, |c| c.1),
            internal_force: internal.map_or(f64::NAN, |w| w.0),
            internal_moment: internal.map_or(f64::NAN, |w| w.1),
            commanded_relative_speed: relative.map_or(f64::NAN, |r| r.0),
            commanded_relative_rate: relative.map_or(f64::NAN, |r| r.1),
        })
    }

    /// With a payload: the relative twist of the second holding frame with respect to the
    /// first's body that `y` commands at the state (`q`, `vehicle`), its linear and angular
    /// magnitudes (m/s, rad/s): `[v_b − v_a − ω_a × (p_b − p_a); ω_b − ω_a]` from the two
    /// frames' Jacobians. What the closure task asks to be zero, and what only the
    /// controller decides (the payload's joints bind the plant's hands whatever `y` is).
    fn commanded_relative_twist(
        &self,
        q: &[f64],
        vehicle: &Isometry3<f64>,
    ) -> Result<Option<(f64, f64)>, SimError> {
        let Some(p) = &self.plant.payload else {
            return Ok(None);
        };
        let n = self.y.len();
        let mut twist = [Vector6::zeros(); 2];
        let mut position = [nalgebra::Vector3::zeros(); 2];
        for k in 0..2 {
            let f = self.names.frame(&p.held_by[k]).unwrap_or(0);
            let j = self.robot.jacobian(f, q, vehicle)?;
            twist[k] = Vector6::from_fn(|r, _| (0..n).map(|c| j[r * n + c] * self.y[c]).sum());
            position[k] = self.robot.pose(f, q, vehicle)?.translation.vector;
        }
        let (a, b) = (twist[0], twist[1]);
        let wa = a.fixed_rows::<3>(3).into_owned();
        let linear =
            b.fixed_rows::<3>(0) - a.fixed_rows::<3>(0) - wa.cross(&(position[1] - position[0]));
        let angular = b.fixed_rows::<3>(3) - wa;
        Ok(Some((linear.norm(), angular.norm())))
    }

    /// Whether a log frame falls on the next step.
    pub(crate) fn log_due(&self) -> bool {
        self.steps.is_multiple_of(self.periods.log)
    }

    /// Runs the scenario to its end (or, for a reach or transport goal with
    /// `stop_when_done`, until the goal has been held), logging to `log` if given, calling
    /// `progress` with the simulated time now and then. On an error the run so far comes
    /// with it (and the log is a valid file holding what was logged).
    pub fn run(
        self,
        log: Option<&Path>,
        progress: &mut dyn FnMut(f64),
    ) -> Result<Run, (SimError, Box<Run>)> {
        self.run_until(log, progress, &AtomicBool::new(false))
    }

    /// [`run`](Self::run), stopped at the next physics step once `stop` is set (from another
    /// thread: a Ctrl-C handler, a campaign stopping): then `Err(SimError::Stopped)` with the
    /// run so far.
    pub fn run_until(
        mut self,
        log: Option<&Path>,
        progress: &mut dyn FnMut(f64),
        stop: &AtomicBool,
    ) -> Result<Run, (SimError, Box<Run>)> {
        let mut run = Run::new(
            &self.scenario,
            self.names.joints.clone(),
            self.task_names.clone(),
            self.robot.limits(),
            self.manipulability_bound(),
        );
        let mut logger = if log.is_some() || self.log_options.live.is_some() {
            match crate::record::Logger::create(log, &self, &self.log_options) {
                Ok(l) => Some(l),
                Err(e) => return Err((e, Box::new(run))),
            }
        } else {
            None
        };
        let started = std::time::Instant::now();
        let steps = (self.scenario.duration * self.scenario.rates.physics).round() as u64;
        let every = (self.scenario.rates.physics as u64).max(1);
        let mut within_since: Option<f64> = None;
        let result = (|| {
            for k in 0..steps {
                if stop.load(Ordering::Relaxed) {
                    return Err(SimError::Stopped { time: self.time() });
                }
                let log_now = self.log_due();
                let sample = match self.step() {
                    Ok(s) => s,
                    Err(e) => {
                        if let Some(s) = self.unfinished.take() {
                            if let Some(l) = logger.as_mut() {
                                l.sample(&s, self.manipulability_bound())?;
                            }
                            run.push(s);
                        }
                        return Err(e);
                    }
                };
                if log_now && let Some(l) = logger.as_mut() {
                    l.frame(&self)?;
                }
                if let Some(s) = sample {
                    if let Some(l) = logger.as_mut() {
                        l.sample(&s, self.manipulability_bound())?;
                    }
                    if matches!(
                        self.scenario.goal.kind,
                        GoalKind::Reach | GoalKind::Transport
                    ) {
                        if self
                            .scenario
                            .within_goal(s.ee_position_error, s.ee_angle_error)
                        {
                            let since = *within_since.get_or_insert(s.time);
                            if run.grasped_at.is_none() && s.time - since >= self.scenario.goal.hold
                            {
                                run.grasped_at = Some(since);
                            }
                        } else {
                            within_since = None;
                        }
                    }
                    run.push(s);
                    if self.scenario.stop_when_done && run.grasped_at.is_some() {
                        break;
                    }
                }
                if k % every == 0 {
                    progress(self.time());
                }
                if let Some(speed) = self.pace {
                    let due = std::time::Duration::from_secs_f64(self.time() / speed);
                    if let Some(wait) = due.checked_sub(started.elapsed()) {
                        std::thread::sleep(wait);
                    }
                }
            }
            Ok(())
        })();
        run.wall_time = started.elapsed().as_secs_f64();
        run.simulated = self.time();
        run.finish(&self.scenario);
        let closed = logger.map_or(Ok(()), |l| l.finish());
        match (result, closed) {
            (Ok(()), Ok(())) => Ok(run),
            (Err(e), _) | (Ok(()), Err(e)) => Err((e, Box::new(run))),
        }
    }
}

/// With a payload, every closure task of the stack between the two holding frames holds the
/// relative pose the hands have at the start (the grasp as it is, measured by the
/// controller's own kinematics, as a real system takes it when it closes both hands), not the
/// one the stack file was written for: the two differ by the inverse kinematics' residual,
/// which the controller would otherwise drive against the payload's joints.
fn hold_the_grasp(
    scenario: &Scenario,
    stack: &mut StackConfig,
    robot: &dyn AnyRobot,
    names: &Names,
) -> Result<(), SimError> {
    let Some(p) = &scenario.payload else {
        return Ok(());
    };
    let vehicle = scenario.start.vehicle.isometry();
    let q = &scenario.start.q;
    for level in &mut stack.levels {
        for task in &mut level.tasks {
            let TaskConfig::Closure { a, b, relative, .. } = task else {
                continue;
            };
            if !(p.held_by.contains(a) && p.held_by.contains(b)) {
                continue;
            }
            let (Some(fa), Some(fb)) = (names.frame(a), names.frame(b)) else {
                continue;
            };
            let rel = robot.pose(fa, q, &vehicle)?.inverse() * robot.pose(fb, q, &vehicle)?;
            let (r, pitch, y) = rel.rotation.euler_angles();
            let t = rel.translation.vector;
            relative.xyz = [t.x, t.y, t.z];
            relative.rpy = [r, pitch, y];
        }
    }
    Ok(())
}
