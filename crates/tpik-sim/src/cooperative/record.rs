//! The cooperative run's log: both robots (their frames prefixed `a/` and `b/`), the pipe and
//! its goal on /tf and /scene; each agent's activations, joints, hold, peer age and
//! cooperative velocity; the pipe's errors and internal wrench; every message the link
//! delivers, with its age on arrival (an uncoordinated run has no link: its peer ages are
//! the time since the start, its cooperative velocities zero).

use std::path::Path;

use nalgebra::Isometry3;
use tpik_core::coop::Message;

use super::{CoopSample, CooperativeSimulation};
use crate::error::SimError;
use crate::log::{Body, Geometry, Log, LogOptions, Scene, SeriesGroup, SeriesKind, Visual};
use crate::record::{body, field, task_fields};

/// The agents' names in the log.
pub const AGENTS: [&str; 2] = ["a", "b"];

const TWIST: [&str; 6] = ["vx", "vy", "vz", "wx", "wy", "wz"];

fn names(v: &[&str]) -> Vec<String> {
    v.iter().map(|s| s.to_string()).collect()
}

fn group(topic: String, schema: &str, fields: Vec<String>, kind: SeriesKind) -> SeriesGroup {
    SeriesGroup {
        topic,
        schema: schema.into(),
        fields,
        kind,
    }
}

/// Where each group is in the scene's series.
const PER_AGENT: usize = 4;
const OBJECT: usize = 2 * PER_AGENT;
const RECEIVED: usize = OBJECT + 1;

pub(super) struct CoopLogger {
    log: Log,
}

impl CoopLogger {
    pub(super) fn create(
        path: Option<&Path>,
        sim: &CooperativeSimulation,
        options: &LogOptions,
    ) -> Result<Self, SimError> {
        let fleet = sim.fleet();
        let mut bodies = Vec::new();
        for (k, m) in fleet.members.iter().enumerate() {
            bodies.extend(
                m.robot
                    .bodies
                    .iter()
                    .map(|b| body(format!("{}/{}", AGENTS[k], b.name), b)),
            );
        }
        bodies.push(Body {
            frame: "payload".into(),
            visuals: vec![Visual {
                geometry: Geometry::Box {
                    size: fleet.payload.size,
                },
                origin: Isometry3::identity(),
                color: [0.9, 0.5, 0.1, 1.0],
            }],
        });
        bodies.push(Body {
            frame: "object".into(),
            visuals: vec![Visual {
                geometry: Geometry::Box {
                    size: fleet.payload.size,
                },
                origin: Isometry3::identity(),
                color: [0.2, 0.8, 0.3, 0.35],
            }],
        });
        let joints: Vec<String> = sim.names.joints.iter().map(|j| field(j)).collect();
        let tasks = task_fields(&sim.task_names);
        let mut series = Vec::new();
        for a in AGENTS {
            let mut cooperation = names(&["hold", "peer_age"]);
            cooperation.extend(TWIST.iter().map(|t| format!("cooperative_{t}")));
            cooperation.extend(TWIST.iter().map(|t| format!("local_{t}")));
            series.extend([
                group(
                    format!("/tpik/{a}/activations"),
                    "tpik.Activations",
                    tasks.clone(),
                    SeriesKind::Fields,
                ),
                group(
                    format!("/tpik/{a}/q"),
                    "tpik.JointPositions",
                    joints.clone(),
                    SeriesKind::JointPositions,
                ),
                group(
                    format!("/tpik/{a}/torques"),
                    "tpik.JointTorques",
                    joints.clone(),
                    SeriesKind::JointEfforts,
                ),
                group(
                    format!("/tpik/{a}/cooperation"),
                    "tpik.Cooperation",
                    cooperation,
                    SeriesKind::Fields,
                ),
            ]);
        }
        series.push(group(
            "/tpik/object".into(),
            "tpik.CarriedObject",
            names(&[
                "position_error",
                "angle_error",
                "internal_force",
                "internal_moment",
                "grip_error",
            ]),
            SeriesKind::Fields,
        ));
        let mut message = names(&["to", "sent_at", "age", "weight", "hold"]);
        message.extend(TWIST.iter().map(|t| format!("velocity_{t}")));
        series.push(group(
            "/tpik/link".into(),
            "tpik.LinkMessage",
            message,
            SeriesKind::Fields,
        ));
        let log = Log::open(path, &Scene { bodies, series }, options)?;
        Ok(Self { log })
    }

    /// Every body's pose now.
    pub(super) fn frame(&mut self, sim: &CooperativeSimulation) -> Result<(), SimError> {
        let fleet = sim.fleet();
        let mut poses: Vec<Isometry3<f64>> = fleet
            .members
            .iter()
            .flat_map(|m| (0..m.robot.bodies.len()).map(|b| m.robot.pose(&fleet.physics, b)))
            .collect();
        poses.push(
            fleet
                .payload
                .pose(&fleet.physics)
                .unwrap_or_else(Isometry3::identity),
        );
        poses.push(sim.scenario().object_pose());
        self.log.frame(sim.time(), &poses)?;
        Ok(())
    }

    /// A sample's series.
    pub(super) fn sample(&mut self, s: &CoopSample) -> Result<(), SimError> {
        for (k, a) in s.agents.iter().enumerate() {
            let g = k * PER_AGENT;
            self.log.series(g, s.time, &a.activations)?;
            self.log.series(g + 1, s.time, &a.q)?;
            self.log.series(g + 2, s.time, &a.torques)?;
            // before the first message the age is the time since the start
            let age = if a.peer_age.is_finite() {
                a.peer_age
            } else {
                s.time
            };
            let mut c = vec![a.hold, age];
            c.extend(a.cooperative.iter());
            c.extend(a.local.iter());
            self.log.series(g + 3, s.time, &c)?;
        }
        self.log.series(
            OBJECT,
            s.time,
            &[
                s.position_error,
                s.angle_error,
                s.internal_force,
                s.internal_moment,
                s.grip_error,
            ],
        )?;
        Ok(())
    }

    /// A message the link delivered at `time` to agent `to`.
    pub(super) fn received(
        &mut self,
        time: f64,
        to: usize,
        m: &Message<f64>,
    ) -> Result<(), SimError> {
        let mut v = vec![to as f64, m.time, time - m.time, m.weight, m.hold];
        v.extend(m.velocity.iter());
        self.log.series(RECEIVED, time, &v)?;
        Ok(())
    }

    pub(super) fn finish(self) -> Result<(), SimError> {
        self.log.finish()?;
        Ok(())
    }
}
