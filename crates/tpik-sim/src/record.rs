//! A running simulation as an MCAP log: the bodies' poses, their shapes, and the run's
//! series (activations, q, q̇ reference, manipulability, errors, thrusts, torques, current).

use std::path::Path;

use crate::error::SimError;
use crate::log::{Body, Geometry, Log, LogOptions, Scene, SeriesGroup, SeriesKind, Visual};
use crate::plant::SEAFLOOR;
use crate::run::Sample;
use crate::simulation::Simulation;

/// The topic of the closure violation, logged when the hands hold a payload: the drift of
/// the two holding frames' relative pose, the payload joints' error, the hands' internal
/// wrench on the payload and the relative twist `y` commands.
pub const CLOSURE: (&str, &str) = ("/tpik/closure", "tpik.Closure");

/// The series topics, in the order [`Logger::sample`] writes them ([`CLOSURE`] after them),
/// and what they are for the formats with standard messages (ROS 2).
pub const SERIES: &[(&str, &str, SeriesKind)] = &[
    ("/tpik/activations", "tpik.Activations", SeriesKind::Fields),
    ("/tpik/q", "tpik.JointPositions", SeriesKind::JointPositions),
    (
        "/tpik/qdot",
        "tpik.JointVelocities",
        SeriesKind::JointVelocities,
    ),
    (
        "/tpik/qdot_reference",
        "tpik.JointVelocities",
        SeriesKind::JointVelocities,
    ),
    (
        "/tpik/vehicle_velocity",
        "tpik.BodyVelocity",
        SeriesKind::Twist,
    ),
    (
        "/tpik/vehicle_reference",
        "tpik.BodyVelocity",
        SeriesKind::Twist,
    ),
    (
        "/tpik/manipulability",
        "tpik.Manipulability",
        SeriesKind::Fields,
    ),
    ("/tpik/goal_error", "tpik.GoalError", SeriesKind::Fields),
    ("/tpik/thrusts", "tpik.Thrusts", SeriesKind::Fields),
    (
        "/tpik/torques",
        "tpik.JointTorques",
        SeriesKind::JointEfforts,
    ),
    ("/tpik/current", "tpik.Current", SeriesKind::Fields),
];

/// A field name protobuf and ROS 2 take: a lowercase letter, then lowercase letters, digits
/// and `_` (another character becomes `_`; a name not starting with a letter gets an `f`).
pub(crate) fn field(name: &str) -> String {
    let out: String = name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() {
                c.to_ascii_lowercase()
            } else {
                '_'
            }
        })
        .collect();
    if out.starts_with(|c: char| c.is_ascii_lowercase()) {
        out
    } else {
        format!("f{out}")
    }
}

/// A robot's body in the log's scene, under the frame id `frame`.
pub(crate) fn body(frame: String, b: &crate::multibody::Body) -> Body {
    Body {
        frame,
        visuals: b
            .visuals
            .iter()
            .map(|(s, origin, color)| Visual {
                geometry: *s,
                origin: *origin,
                color: *color,
            })
            .collect(),
    }
}

/// One field per task, numbered when a type repeats.
pub(crate) fn task_fields(names: &[String]) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for n in names {
        let kind = field(n.rsplit(": ").next().unwrap_or(n));
        let mut f = kind.clone();
        let mut i = 2;
        while out.contains(&f) {
            f = format!("{kind}_{i}");
            i += 1;
        }
        out.push(f);
    }
    out
}

/// Writes a simulation's log.
pub(crate) struct Logger {
    log: Log,
    payload: bool,
}

impl Logger {
    pub(crate) fn create(
        path: Option<&Path>,
        sim: &Simulation,
        options: &LogOptions,
    ) -> Result<Self, SimError> {
        let plant = sim.plant();
        let mut bodies: Vec<Body> = plant
            .robot
            .bodies
            .iter()
            .map(|b| body(b.name.clone(), b))
            .collect();
        let payload = plant.payload.as_ref();
        if let Some(p) = payload {
            bodies.push(Body {
                frame: "payload".into(),
                visuals: vec![Visual {
                    geometry: Geometry::Box { size: p.size },
                    origin: nalgebra::Isometry3::identity(),
                    color: [0.1, 0.1, 0.1, 1.0],
                }],
            });
        }
        bodies.push(Body {
            frame: "object".into(),
            visuals: vec![Visual {
                geometry: Geometry::Box {
                    size: sim.scenario().object_size(),
                },
                origin: nalgebra::Isometry3::identity(),
                // with a payload the object is its drop-off target: a ghost
                color: if payload.is_some() {
                    [0.2, 0.8, 0.3, 0.35]
                } else {
                    [0.1, 0.1, 0.1, 1.0]
                },
            }],
        });
        bodies.push(Body {
            frame: "seafloor".into(),
            visuals: vec![Visual {
                geometry: Geometry::Box {
                    size: nalgebra::Vector3::new(SEAFLOOR.min(20.0), SEAFLOOR.min(20.0), 0.02),
                },
                origin: nalgebra::Isometry3::translation(0.0, 0.0, -0.01),
                color: [0.76, 0.7, 0.5, 1.0],
            }],
        });
        let joints: Vec<String> = sim.names().joints.iter().map(|j| field(j)).collect();
        let thrusters: Vec<String> = plant
            .thrusters
            .thrusters()
            .iter()
            .map(|t| field(&t.name))
            .collect();
        let twist: Vec<String> = ["vx", "vy", "vz", "wx", "wy", "wz"]
            .iter()
            .map(|s| s.to_string())
            .collect();
        let fields: Vec<Vec<String>> = vec![
            task_fields(sim.task_names()),
            joints.clone(),
            joints.clone(),
            joints.clone(),
            twist.clone(),
            twist,
            vec!["mu".into(), "bound".into()],
            vec!["position".into(), "angle".into()],
            thrusters,
            joints,
            vec!["x".into(), "y".into(), "z".into()],
        ];
        let mut series: Vec<SeriesGroup> = SERIES
            .iter()
            .zip(fields)
            .map(|((topic, schema, kind), fields)| SeriesGroup {
                topic: topic.to_string(),
                schema: schema.to_string(),
                fields,
                kind: *kind,
            })
            .collect();
        if payload.is_some() {
            series.push(SeriesGroup {
                topic: CLOSURE.0.into(),
                schema: CLOSURE.1.into(),
                fields: [
                    "position",
                    "angle",
                    "grip_position",
                    "grip_angle",
                    "internal_force",
                    "internal_moment",
                    "commanded_relative_speed",
                    "commanded_relative_rate",
                ]
                .iter()
                .map(|s| s.to_string())
                .collect(),
                kind: SeriesKind::Fields,
            });
        }
        let log = Log::open(path, &Scene { bodies, series }, options)?;
        Ok(Self {
            log,
            payload: payload.is_some(),
        })
    }

    /// The bodies' poses now.
    pub(crate) fn frame(&mut self, sim: &Simulation) -> Result<(), SimError> {
        let plant = sim.plant();
        let mut poses: Vec<_> = (0..plant.robot.bodies.len())
            .map(|b| plant.robot.pose(&plant.physics, b))
            .collect();
        if self.payload {
            poses.push(
                plant
                    .payload_pose()
                    .unwrap_or_else(nalgebra::Isometry3::identity),
            );
        }
        poses.push(sim.scenario().object_pose());
        poses.push(nalgebra::Isometry3::identity());
        self.log.frame(sim.time(), &poses)?;
        Ok(())
    }

    /// A sample's series.
    pub(crate) fn sample(&mut self, s: &Sample, bound: Option<f64>) -> Result<(), SimError> {
        let t = s.time;
        let mu = if s.manipulability.is_finite() {
            s.manipulability
        } else {
            0.0
        };
        let groups: [Vec<f64>; 11] = [
            s.activations.clone(),
            s.q.clone(),
            s.qdot.clone(),
            s.qdot_reference.clone(),
            s.vehicle_velocity.iter().copied().collect(),
            s.vehicle_reference.iter().copied().collect(),
            vec![mu, bound.unwrap_or(0.0)],
            vec![s.ee_position_error, s.ee_angle_error],
            s.thrusts.clone(),
            s.torques.clone(),
            s.current.iter().copied().collect(),
        ];
        for (g, values) in groups.iter().enumerate() {
            self.log.series(g, t, values)?;
        }
        if self.payload {
            let finite = |v: f64| if v.is_finite() { v } else { 0.0 };
            self.log.series(
                groups.len(),
                t,
                &[
                    finite(s.closure_position_error),
                    finite(s.closure_angle_error),
                    finite(s.grip_position_error),
                    finite(s.grip_angle_error),
                    finite(s.internal_force),
                    finite(s.internal_moment),
                    finite(s.commanded_relative_speed),
                    finite(s.commanded_relative_rate),
                ],
            )?;
        }
        Ok(())
    }

    pub(crate) fn finish(self) -> Result<(), SimError> {
        self.log.finish()?;
        Ok(())
    }
}
