//! Two I-AUVs carrying one object (the paper's section 6; Simetti & Casalino 2017): a
//! [`Fleet`] of two vehicle-manipulators holding a payload, each agent with its own
//! controller, dynamic control layer, navigation and encoders, the two talking over a
//! [`Link`] (rate, latency, jitter, losses). Each control step, agent `i` solves its stack
//! as it is ([`AnyController::local`]), sends its message when the link's period comes,
//! computes the cooperative velocity from its peer's newest message and its own of the same
//! time ([`Cooperation::velocity`]) and solves again with it as its first constraint
//! ([`AnyController::constrained`]). Uncoordinated (`cooperation.coordinated = false`, the
//! control experiment), each agent runs its stack as it is, the object's desired velocity
//! tracked alone.
//!
//! Each agent knows the object only through its own sensors: its navigation, its encoders
//! and its grasp (the object's pose in its gripper's frame, measured at the start).

mod fleet;
mod link;
mod record;

pub use fleet::{Fleet, Member};
pub use link::{Link, LinkCounts};
pub use record::AGENTS;

use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use nalgebra::{Isometry3, Vector6};

use tpik_core::config::StackConfig;
use tpik_core::coop::{Cooperation, Decision, Local, Message, Policy};
use tpik_core::dynamic::{AnyController, AnyError, AnyRobot, JointLimits};
use tpik_core::model::urdf::Names;

use crate::dcl::{JointController, VehicleController};
use crate::error::SimError;
use crate::log::LogOptions;
use crate::multibody::JointKind;
use crate::noise::Noise;
use crate::plant::{PayloadConfig, drift};
use crate::scenario::{CooperationSpec, Scenario};
use crate::sensors::{Encoders, Navigation};
use crate::simulation::period;
use crate::water::{Current, HydroFile, Water};

/// Noise streams: each random process its own.
mod stream {
    pub const CURRENT: u64 = 1;
    /// Agent k's navigation is `NAVIGATION + k`.
    pub const NAVIGATION: u64 = 10;
    pub const LINK: u64 = 20;
}

/// One agent's state at a control step.
#[derive(Clone, Debug, PartialEq)]
pub struct AgentSample {
    /// The vehicle's true pose.
    pub vehicle_pose: Isometry3<f64>,
    /// Its true velocity (its frame, linear then angular).
    pub vehicle_velocity: Vector6<f64>,
    /// The true joint positions.
    pub q: Vec<f64>,
    /// The velocity reference `y`.
    pub y: Vec<f64>,
    /// The joint torques applied.
    pub torques: Vec<f64>,
    /// Each task's activation.
    pub activations: Vec<f64>,
    /// The hold factor (1: moving; 0: holding; 1 when uncoordinated).
    pub hold: f64,
    /// The age of the peer's newest message (s; infinite before the first and uncoordinated).
    pub peer_age: f64,
    /// The object velocity it holds as its constraint, `x̃ᵢ` (zero uncoordinated).
    pub cooperative: Vector6<f64>,
    /// Its non-cooperative object velocity `ẋᵢ` (zero uncoordinated).
    pub local: Vector6<f64>,
    /// The object velocity its stack asks for, `ẋ̄` (zero uncoordinated).
    pub desired: Vector6<f64>,
    /// How far its estimate of the object's pose is from the truth (m).
    pub estimate_error: f64,
}

/// The state at a control step.
#[derive(Clone, Debug, PartialEq)]
pub struct CoopSample {
    /// Simulated time (s).
    pub time: f64,
    /// The object's true pose.
    pub object_pose: Isometry3<f64>,
    /// Its distance from the goal (m).
    pub position_error: f64,
    /// Its angle from the goal (rad).
    pub angle_error: f64,
    /// The internal force the two grippers exert on it (N: what does not move it).
    pub internal_force: f64,
    /// The internal moment (N m).
    pub internal_moment: f64,
    /// The largest drift of a gripper from its grasp on the object (m).
    pub grip_error: f64,
    /// The current.
    pub current: nalgebra::Vector3<f64>,
    /// The two agents.
    pub agents: [AgentSample; 2],
}

/// A finished (or stopped) cooperative run.
#[derive(Clone, Debug, PartialEq)]
pub struct CoopRun {
    /// One sample per control step.
    pub samples: Vec<CoopSample>,
    /// When the object came within tolerance of its goal to stay for the goal's hold time.
    pub arrived_at: Option<f64>,
    /// What the link did.
    pub link: LinkCounts,
    /// The joints' names (each agent's, in `q`'s order).
    pub joints: Vec<String>,
    /// The tasks' names.
    pub tasks: Vec<String>,
    /// The joints' limits.
    pub limits: Vec<JointLimits>,
    /// The joints' effort limits.
    pub efforts: Vec<f64>,
    /// Wall-clock time (s).
    pub wall_time: f64,
}

impl CoopRun {
    /// The least distance of any joint of either agent from its nearest limit over the run.
    pub fn min_joint_margin(&self) -> f64 {
        self.samples
            .iter()
            .flat_map(|s| &s.agents)
            .flat_map(|a| a.q.iter().zip(&self.limits))
            .map(|(q, (lo, hi, _))| (q - lo).min(hi - q))
            .fold(f64::INFINITY, f64::min)
    }

    /// The largest `|τ| / effort` of any joint of either agent over the run (1: at its limit).
    pub fn max_torque_ratio(&self) -> f64 {
        self.samples
            .iter()
            .flat_map(|s| &s.agents)
            .flat_map(|a| a.torques.iter().zip(&self.efforts))
            .map(|(t, e)| t.abs() / e)
            .fold(0.0, f64::max)
    }

    /// The root mean square of the internal force and moment over the samples after `from`
    /// seconds (N, N m).
    pub fn internal_rms(&self, from: f64) -> (f64, f64) {
        let s: Vec<&CoopSample> = self.samples.iter().filter(|s| s.time >= from).collect();
        let n = s.len().max(1) as f64;
        let f = s.iter().map(|s| s.internal_force.powi(2)).sum::<f64>() / n;
        let m = s.iter().map(|s| s.internal_moment.powi(2)).sum::<f64>() / n;
        (f.sqrt(), m.sqrt())
    }

    /// The last sample.
    pub fn last(&self) -> Option<&CoopSample> {
        self.samples.last()
    }
}

/// One agent: its controller, its side of the policy, its dynamic control and sensors.
struct Agent {
    controller: Box<dyn AnyController>,
    cooperation: Cooperation<f64>,
    vehicle_dcl: VehicleController,
    joint_dcl: JointController,
    navigation: Navigation,
    encoders: Encoders,
    y: Vec<f64>,
    vehicle_reference: Vector6<f64>,
    saturated: bool,
    local: Option<Local<f64>>,
    decision: Option<Decision<f64>>,
    /// The object's pose in its gripper's frame.
    grasp: Isometry3<f64>,
}

#[derive(Clone, Copy, Debug)]
struct Periods {
    kcl: u64,
    vehicle: u64,
    joints: u64,
    navigation: u64,
    log: u64,
    /// Control steps per link message.
    link: u64,
}

fn core(e: tpik_core::Error) -> SimError {
    SimError::Model(AnyError::Core(e))
}

/// The cooperative transport, built and running.
pub struct CooperativeSimulation {
    scenario: Scenario,
    spec: CooperationSpec,
    fleet: Fleet,
    robot: Arc<dyn AnyRobot>,
    names: Names,
    agents: [Agent; 2],
    link: Link,
    inbox: Vec<(usize, Message<f64>)>,
    object_level: usize,
    holding_frame: usize,
    task_names: Vec<String>,
    periods: Periods,
    steps: u64,
    kcl_steps: u64,
    /// Each agent's stack as TOML: the scenario's, its overrides and its grasp applied.
    stacks: [String; 2],
    log_options: LogOptions,
    /// Simulated seconds per wall-clock second, when the run is paced.
    pace: Option<f64>,
    #[cfg(feature = "hil")]
    remote: Option<Remotes>,
}

/// Hardware in the loop: each agent's controller a `tpik-rt --agent` loop, the link between
/// them the relay.
#[cfg(feature = "hil")]
struct Remotes {
    agents: [crate::remote::Remote; 2],
    relay: crate::remote::Relay,
    outbox: Vec<Message<f64>>,
}

impl CooperativeSimulation {
    /// Builds a scenario with a `[cooperation]`: the fleet, both agents' controllers (each
    /// stack's held-object grasp the one its gripper has at the start, measured by its own
    /// kinematics), sensors and dynamic control, the link.
    pub fn new(scenario: Scenario) -> Result<Self, SimError> {
        let bad = |field: &str, message: String| SimError::Scenario {
            scenario: scenario.name.clone(),
            field: field.into(),
            message,
        };
        let spec = scenario
            .cooperation
            .clone()
            .ok_or_else(|| bad("cooperation", "a cooperative scenario needs one".into()))?;
        let payload = scenario
            .payload
            .clone()
            .ok_or_else(|| bad("payload", "two agents need a payload to carry".into()))?;
        let (urdf, urdf_file) = scenario.read(&scenario.model)?;
        let (robot, names) = tpik_core::dynamic::parse(&urdf, &urdf_file)?;
        let (stack_text, stack_file) = scenario.read(&scenario.stack)?;
        let stack: StackConfig =
            tpik_core::config::parse(&stack_text, &stack_file).map_err(AnyError::Config)?;
        let object_level = stack
            .levels
            .iter()
            .position(|l| l.name.as_deref() == Some(spec.object_level.as_str()))
            .ok_or_else(|| {
                bad(
                    "cooperation.object_level",
                    format!("the stack has no level \"{}\"", spec.object_level),
                )
            })?;
        let holding_frame = names.frame(&payload.held_by[0]).ok_or_else(|| {
            bad(
                "payload.held_by[0]",
                format!("no link \"{}\" in the model", payload.held_by[0]),
            )
        })?;
        if payload.held_by[1] != payload.held_by[0] {
            return Err(bad(
                "payload.held_by",
                "each agent holds the payload with the same link of its own copy of the model"
                    .into(),
            ));
        }
        let n = robot.n();
        let starts = [
            (scenario.start.vehicle.isometry(), scenario.start.q.clone()),
            (spec.start.vehicle.isometry(), spec.start.q.clone()),
        ];
        for (k, (_, q)) in starts.iter().enumerate() {
            if q.len() + 6 != n {
                let field = if k == 0 {
                    "start.q"
                } else {
                    "cooperation.start.q"
                };
                return Err(bad(
                    field,
                    format!("{} joint positions, the model has {}", q.len(), n - 6),
                ));
            }
        }
        let hydro = match &scenario.hydrodynamics {
            Some(h) => {
                let (text, file) = scenario.read(h)?;
                HydroFile::parse(&text, &file)?
            }
            None => HydroFile::none(),
        };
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
        let mut fleet = Fleet::new(
            &urdf,
            &urdf_file,
            &hydro,
            water,
            current,
            [
                (starts[0].0, starts[0].1.as_slice()),
                (starts[1].0, starts[1].1.as_slice()),
            ],
            &PayloadConfig {
                size: nalgebra::Vector3::from(payload.size),
                mass_in_water: payload.mass_in_water,
                held_by: payload.held_by.clone(),
                grasp: payload.grasp.isometry(),
                drag_coefficient: payload.drag_coefficient,
            },
            1.0 / scenario.rates.physics,
            scenario.rapier.solver_iterations,
        )?;
        let p = &spec.policy;
        let policy = tpik_core::Regularization::new(p.lambda, p.threshold)
            .and_then(|r| Policy::new(p.mu0, r, p.stale_after, p.hold_time, p.smoothing))
            .map_err(|e| bad("cooperation.policy", e.to_string()))?;
        let object_start = fleet
            .payload
            .pose(&fleet.physics)
            .unwrap_or_else(Isometry3::identity);
        let revolute: Vec<bool> = fleet.members[0]
            .robot
            .joints
            .iter()
            .map(|j| j.kind == JointKind::Revolute)
            .collect();
        // the transport starts from the hold the agents reached after the grasp: each one's
        // integral action already carries half the pipe's weight in water at its gripper (as
        // a real agent's does once it has held still, or from its wrist's force sensor)
        let share = [
            0.0,
            0.0,
            -0.5 * payload.mass_in_water * scenario.water.gravity,
        ];
        let mut agents = Vec::with_capacity(2);
        let mut stacks = Vec::with_capacity(2);
        let none = toml::Table::new();
        for (k, (vehicle, q)) in starts.iter().enumerate() {
            let j = robot.jacobian(holding_frame, q, vehicle)?;
            // generalized forces of the load (Jᵀ f): what the actuators must oppose
            let load: Vec<f64> = (0..n)
                .map(|c| -(0..3).map(|r| j[r * n + c] * share[r]).sum::<f64>())
                .collect();
            let grasp = robot.pose(holding_frame, q, vehicle)?.inverse() * object_start;
            let overrides = if k == 0 { &none } else { &spec.stack_overrides };
            let text = agent_stack(&stack_text, overrides, object_level, &grasp)
                .map_err(|m| bad("cooperation.stack_overrides", m))?;
            let own: StackConfig =
                tpik_core::config::parse(&text, &stack_file).map_err(AnyError::Config)?;
            let controller = robot.controller(&own, &names, &stack_file)?;
            stacks.push(text);
            let member = &fleet.members[k];
            agents.push(Agent {
                controller,
                cooperation: Cooperation::new(policy, k as u8).map_err(core)?,
                vehicle_dcl: VehicleController::new(
                    scenario.dcl.vehicle,
                    fleet.vehicle_inertia(k),
                    member.robot.bodies[0].hydro,
                )?,
                joint_dcl: JointController::new(
                    scenario.dcl.joints,
                    member.robot.joint_inertias(&fleet.physics),
                    member.robot.joints.iter().map(|j| j.effort).collect(),
                )?,
                navigation: Navigation::new(
                    scenario.navigation,
                    Noise::new(scenario.seed, stream::NAVIGATION + k as u64),
                ),
                encoders: Encoders::new(scenario.encoders, &revolute),
                y: vec![0.0; n],
                vehicle_reference: Vector6::zeros(),
                saturated: false,
                local: None,
                decision: None,
                grasp,
            });
            let a = agents.last_mut().expect("just pushed");
            a.joint_dcl.preload(&load[..n - 6]);
            let wrench = Vector6::from_column_slice(&load[n - 6..]);
            a.vehicle_dcl.preload(&wrench);
            fleet.members[k].thrusters.preload(&wrench);
        }
        let agents: [Agent; 2] = agents
            .try_into()
            .map_err(|_| bad("cooperation", "two agents".into()))?;
        let stacks: [String; 2] = stacks
            .try_into()
            .map_err(|_| bad("cooperation", "two agents".into()))?;
        let r = &scenario.rates;
        let periods = Periods {
            kcl: period(r.physics, r.kcl),
            vehicle: period(r.physics, scenario.dcl.vehicle.rate),
            joints: period(r.physics, scenario.dcl.joints.rate),
            navigation: period(r.physics, scenario.navigation.rate),
            log: period(r.physics, r.log),
            link: period(r.kcl, spec.link.rate),
        };
        Ok(Self {
            link: Link::new(spec.link, Noise::new(scenario.seed, stream::LINK)),
            task_names: stack.task_names(),
            scenario,
            spec,
            fleet,
            robot,
            names,
            agents,
            inbox: Vec::new(),
            object_level,
            holding_frame,
            periods,
            steps: 0,
            kcl_steps: 0,
            stacks,
            log_options: LogOptions::default(),
            pace: None,
            #[cfg(feature = "hil")]
            remote: None,
        })
    }

    /// How [`run`](Self::run) writes its log: the format (a Foxglove MCAP, or a ROS 2 bag),
    /// and the live server that shows the run in Foxglove while it goes (then the run logs
    /// even without a file, and is paced at real time unless [`pace`](Self::pace) says
    /// otherwise).
    pub fn log_with(&mut self, options: LogOptions) {
        if options.live.is_some() && self.pace.is_none() {
            self.pace = Some(1.0);
        }
        self.log_options = options;
    }

    /// Runs at `speed` simulated seconds per wall-clock second (`None`: as fast as it can).
    pub fn pace(&mut self, speed: Option<f64>) {
        self.pace = speed.filter(|s| s.is_finite() && *s > 0.0);
    }

    /// Agent `k`'s stack (0 or 1) as a TOML file: the scenario's stack, the second agent's
    /// overrides applied, the held-object task holding the object where its gripper does at
    /// the start. The stack its in-process controller is built from, and the one to start
    /// its `tpik-rt --agent` loop with (`tpik --scenario … --agent-stacks DIR`).
    pub fn agent_stack(&self, k: usize) -> Option<&str> {
        self.stacks.get(k).map(String::as_str)
    }

    /// Hardware in the loop: from now on agent `k`'s controller is the `tpik-rt --agent`
    /// loop behind `agents[k]` (started with [`agent_stack`](Self::agent_stack)`(k)` and
    /// `--coop-peer` the relay's address), and the link between them is `relay`: the
    /// agents' coordination messages go through it, delayed and lost as the scenario's
    /// link says. Each control step sends both states before waiting for both answers.
    #[cfg(feature = "hil")]
    pub fn drive_remotely(
        &mut self,
        agents: [crate::remote::Remote; 2],
        relay: crate::remote::Relay,
    ) {
        self.remote = Some(Remotes {
            agents,
            relay,
            outbox: Vec::new(),
        });
    }

    /// What the relay saw, in a run driven remotely.
    #[cfg(feature = "hil")]
    pub fn relay_counts(&self) -> Option<crate::remote::RelayCounts> {
        self.remote.as_ref().map(|r| r.relay.counts())
    }

    /// The fleet.
    pub fn fleet(&self) -> &Fleet {
        &self.fleet
    }

    /// The scenario.
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    /// Simulated time (s).
    pub fn time(&self) -> f64 {
        self.fleet.time()
    }

    /// One physics step, with whatever sensor, controller and link updates fall on it.
    /// Returns a sample at every control step.
    pub fn step(&mut self) -> Result<Option<CoopSample>, SimError> {
        let k = self.steps;
        let t = self.fleet.time();
        let dt = self.fleet.dt();
        let mut truth = Vec::with_capacity(2);
        for (agent, member) in self.agents.iter_mut().zip(&self.fleet.members) {
            let physics = &self.fleet.physics;
            let q = member.robot.q(physics)?;
            let vehicle = member.robot.pose(physics, 0);
            let velocity = member.robot.vehicle_velocity(physics)?;
            if k.is_multiple_of(self.periods.navigation) {
                agent.navigation.update(t, &vehicle, &velocity);
            }
            if k.is_multiple_of(self.periods.joints) {
                agent.encoders.update(&q, dt * self.periods.joints as f64);
            }
            truth.push((q, vehicle, velocity));
        }
        let mut sample = None;
        if k.is_multiple_of(self.periods.kcl) {
            self.control(t)?;
            sample = Some(self.sample(t, &truth)?);
            self.kcl_steps += 1;
        }
        for (i, agent) in self.agents.iter_mut().enumerate() {
            let n = agent.y.len();
            if k.is_multiple_of(self.periods.vehicle) {
                let wrench = agent.vehicle_dcl.update(
                    &agent.vehicle_reference,
                    &agent.navigation.velocity(),
                    dt * self.periods.vehicle as f64,
                    agent.saturated,
                );
                agent.saturated = self.fleet.members[i].thrusters.allocate(&wrench).scale < 1.0;
            }
            if k.is_multiple_of(self.periods.joints) {
                let torques = agent
                    .joint_dcl
                    .update(
                        &agent.y[..n - 6],
                        agent.encoders.qdot(),
                        dt * self.periods.joints as f64,
                    )
                    .to_vec();
                self.fleet.set_joint_torques(i, &torques)?;
            }
        }
        self.fleet.step()?;
        self.steps += 1;
        Ok(sample)
    }

    /// Both agents' control step at `t`.
    fn control(&mut self, t: f64) -> Result<(), SimError> {
        let goal = self.scenario.object_pose();
        // the arm-vehicle coordination: the arm's part again with the measured vehicle velocity
        let measured = |a: &Agent| {
            let v = a.navigation.velocity();
            self.scenario
                .kcl
                .coordination
                .then(|| [v[0], v[1], v[2], v[3], v[4], v[5]])
        };
        #[cfg(feature = "hil")]
        if let Some(r) = self.remote.as_mut() {
            // the link's arrivals go out first: an agent reads them before its next state
            self.link.deliver(t, &mut self.inbox);
            for (to, m) in &self.inbox {
                r.relay.forward(*to, m)?;
            }
            for (a, remote) in self.agents.iter().zip(&mut r.agents) {
                let pose = a.navigation.pose();
                remote.send(t, a.encoders.q(), &pose, measured(a), &goal, t)?;
            }
            for (a, remote) in self.agents.iter_mut().zip(&mut r.agents) {
                a.vehicle_reference = remote.answer(t, &mut a.y)?;
            }
            // each agent's message of this step goes on the link (sent before its answer)
            r.relay.collect(&mut r.outbox)?;
            for m in &r.outbox {
                let i = usize::from(m.agent);
                self.link.send(t, 1 - i, *m);
                let a = &mut self.agents[i];
                a.local = Some(Local {
                    desired: Vector6::zeros(),
                    velocity: m.velocity,
                    feasible: m.feasible,
                });
                a.decision = Some(Decision {
                    velocity: Vector6::zeros(),
                    hold: m.hold,
                    peer_age: f64::INFINITY,
                    paired: false,
                });
            }
            return Ok(());
        }
        if !self.spec.coordinated {
            for a in &mut self.agents {
                let v = measured(a);
                let info =
                    a.controller
                        .step(a.encoders.q(), a.navigation.pose(), goal, v, t, &mut a.y)?;
                a.vehicle_reference = Vector6::from_column_slice(&info.vehicle_reference);
            }
            return Ok(());
        }
        self.link.deliver(t, &mut self.inbox);
        for (to, m) in &self.inbox {
            self.agents[*to].cooperation.receive(m).map_err(core)?;
        }
        let send = self.kcl_steps.is_multiple_of(self.periods.link);
        for (i, a) in self.agents.iter_mut().enumerate() {
            let local = a.controller.local(
                a.encoders.q(),
                a.navigation.pose(),
                goal,
                t,
                self.object_level,
                &mut a.y,
            )?;
            if send {
                let m = a.cooperation.message(&local, t);
                self.link.send(t, 1 - i, m);
            }
            a.local = Some(local);
        }
        for a in &mut self.agents {
            let Some(local) = a.local else { continue };
            let decision = a.cooperation.velocity(&local, t).map_err(core)?;
            let v = measured(a);
            let info = a.controller.constrained(&decision.velocity, v, &mut a.y)?;
            a.vehicle_reference = Vector6::from_column_slice(&info.vehicle_reference);
            a.decision = Some(decision);
        }
        Ok(())
    }

    fn sample(
        &self,
        t: f64,
        truth: &[(Vec<f64>, Isometry3<f64>, Vector6<f64>)],
    ) -> Result<CoopSample, SimError> {
        let physics = &self.fleet.physics;
        let object = self
            .fleet
            .payload
            .pose(physics)
            .unwrap_or_else(Isometry3::identity);
        let goal = self.scenario.object_pose();
        let (position_error, angle_error) = drift(&goal, &object);
        let internal = self
            .fleet
            .payload
            .internal_wrench(physics)
            .unwrap_or((f64::NAN, f64::NAN));
        let mut agents = Vec::with_capacity(2);
        for (i, a) in self.agents.iter().enumerate() {
            let (q, vehicle, velocity) = &truth[i];
            let estimate =
                self.robot
                    .pose(self.holding_frame, a.encoders.q(), &a.navigation.pose())?
                    * a.grasp;
            let coordinated = self.spec.coordinated;
            agents.push(AgentSample {
                vehicle_pose: *vehicle,
                vehicle_velocity: *velocity,
                q: q.clone(),
                y: a.y.clone(),
                torques: self.fleet.members[i].joint_torques().to_vec(),
                activations: (0..a.controller.task_count())
                    .map(|j| a.controller.task_state(j).map_or(0.0, |s| s.1))
                    .collect(),
                hold: a
                    .decision
                    .map_or(if coordinated { 0.0 } else { 1.0 }, |d| d.hold),
                peer_age: a.decision.map_or(f64::INFINITY, |d| d.peer_age),
                cooperative: a.decision.map_or(Vector6::zeros(), |d| d.velocity),
                local: a.local.map_or(Vector6::zeros(), |l| l.velocity),
                desired: a.local.map_or(Vector6::zeros(), |l| l.desired),
                estimate_error: (estimate.translation.vector - object.translation.vector).norm(),
            });
        }
        let agents: [AgentSample; 2] = agents.try_into().map_err(|_| SimError::Invalid {
            what: "agents".into(),
            message: "two".into(),
        })?;
        Ok(CoopSample {
            time: t,
            object_pose: object,
            position_error,
            angle_error,
            internal_force: internal.0,
            internal_moment: internal.1,
            grip_error: self.fleet.grip_error().0,
            current: self.fleet.current.velocity(),
            agents,
        })
    }

    /// Runs the scenario to its end (or until the object has been held on its goal, with
    /// `stop_when_done`), logging to `log` if given (a Foxglove MCAP: both robots, the object
    /// and its goal, each agent's series, every link message). On an error the run so far
    /// comes with it, and the log is a valid file.
    pub fn run(self, log: Option<&Path>) -> Result<CoopRun, (SimError, Box<CoopRun>)> {
        self.run_until(log, &mut |_| {}, &AtomicBool::new(false))
    }

    /// [`run`](Self::run), telling `progress` the simulated time once per simulated second,
    /// and stopped at the next physics step once `stop` is set (from another thread: a
    /// Ctrl-C handler): then `Err(SimError::Stopped)` with the run so far.
    pub fn run_until(
        mut self,
        log: Option<&Path>,
        progress: &mut dyn FnMut(f64),
        stop: &AtomicBool,
    ) -> Result<CoopRun, (SimError, Box<CoopRun>)> {
        let robot = &self.fleet.members[0].robot;
        let mut run = CoopRun {
            samples: Vec::new(),
            arrived_at: None,
            link: LinkCounts::default(),
            joints: self.names.joints.clone(),
            tasks: self.task_names.clone(),
            limits: self.robot.limits(),
            efforts: robot.joints.iter().map(|j| j.effort).collect(),
            wall_time: 0.0,
        };
        let mut logger = if log.is_some() || self.log_options.live.is_some() {
            match record::CoopLogger::create(log, &self, &self.log_options) {
                Ok(l) => Some(l),
                Err(e) => return Err((e, Box::new(run))),
            }
        } else {
            None
        };
        let started = std::time::Instant::now();
        let steps = (self.scenario.duration * self.scenario.rates.physics).round() as u64;
        let mut within_since: Option<f64> = None;
        let every = (self.scenario.rates.physics as u64).max(1);
        let result = (|| {
            for k in 0..steps {
                if stop.load(Ordering::Relaxed) {
                    return Err(SimError::Stopped { time: self.time() });
                }
                if k.is_multiple_of(every) {
                    progress(self.time());
                }
                if let Some(speed) = self.pace {
                    let due = std::time::Duration::from_secs_f64(self.time() / speed);
                    if let Some(wait) = due.checked_sub(started.elapsed()) {
                        std::thread::sleep(wait);
                    }
                }
                let frame = self.steps.is_multiple_of(self.periods.log);
                let sample = self.step()?;
                if let Some(l) = logger.as_mut() {
                    if frame {
                        l.frame(&self)?;
                    }
                    if let Some(s) = &sample {
                        // the messages delivered at this control step
                        for (to, m) in &self.inbox {
                            l.received(s.time, *to, m)?;
                        }
                        l.sample(s)?;
                    }
                }
                self.inbox.clear();
                let Some(s) = sample else { continue };
                if self.scenario.within_goal(s.position_error, s.angle_error) {
                    let since = *within_since.get_or_insert(s.time);
                    if run.arrived_at.is_none() && s.time - since >= self.scenario.goal.hold {
                        run.arrived_at = Some(since);
                    }
                } else {
                    within_since = None;
                }
                run.samples.push(s);
                if self.scenario.stop_when_done && run.arrived_at.is_some() {
                    break;
                }
            }
            Ok(())
        })();
        run.wall_time = started.elapsed().as_secs_f64();
        run.link = self.link.counts();
        let closed = logger.map_or(Ok(()), |l| l.finish());
        match (result, closed) {
            (Ok(()), Ok(())) => Ok(run),
            (Err(e), _) | (Ok(()), Err(e)) => Err((e, Box::new(run))),
        }
    }
}

/// An agent's stack as TOML: the scenario's `text` with `overrides` (dotted paths) applied,
/// its held-object task at `level` holding the object at `grasp` (its pose in the gripper's
/// frame, as the agent grasped it).
fn agent_stack(
    text: &str,
    overrides: &toml::Table,
    level: usize,
    grasp: &Isometry3<f64>,
) -> Result<String, String> {
    let mut table: toml::Table = toml::from_str(text).map_err(|e| e.to_string())?;
    for (path, value) in overrides {
        crate::scenario::set(&mut table, path, value.clone())?;
    }
    let (r, p, y) = grasp.rotation.euler_angles();
    let t = grasp.translation.vector;
    let mut pose = toml::Table::new();
    pose.insert(
        "xyz".into(),
        toml::Value::try_from([t.x, t.y, t.z]).map_err(|e| e.to_string())?,
    );
    pose.insert(
        "rpy".into(),
        toml::Value::try_from([r, p, y]).map_err(|e| e.to_string())?,
    );
    let tasks = table
        .get_mut("level")
        .and_then(toml::Value::as_array_mut)
        .and_then(|levels| levels.get_mut(level))
        .and_then(|l| l.get_mut("task"))
        .and_then(toml::Value::as_array_mut);
    for task in tasks.into_iter().flatten() {
        if let Some(task) = task.as_table_mut()
            && task.get("type").and_then(toml::Value::as_str) == Some("held_object")
        {
            task.insert("grasp".into(), toml::Value::Table(pose.clone()));
        }
    }
    toml::to_string(&table).map_err(|e| e.to_string())
}
