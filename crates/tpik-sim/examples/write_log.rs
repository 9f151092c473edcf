//! Writes a small log (three bodies, the second with two visuals, four series groups, 50 frames) to the path given, for
//! Foxglove (an MCAP file) or as a ROS 2 bag (a folder): `cargo run --release -p tpik-sim
//! --example write_log -- out.mcap [foxglove|ros2]`. The Python tests decode every message with
//! the schemas it carries and compare the values with the formulas below.

use std::path::PathBuf;
use std::process::ExitCode;

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use tpik_sim::log::{
    Body, Geometry, Log, LogError, LogFormat, LogOptions, Scene, SeriesGroup, SeriesKind, Visual,
};

fn scene() -> Scene {
    let body = |frame: &str, geometry, color| Body {
        frame: frame.into(),
        visuals: vec![Visual {
            geometry,
            origin: Isometry3::identity(),
            color,
        }],
    };
    Scene {
        bodies: vec![
            body(
                "vehicle",
                Geometry::Box {
                    size: Vector3::new(1.5, 1.0, 0.6),
                },
                [1.0, 0.8, 0.0, 1.0],
            ),
            // two visuals on one link: their markers must not replace each other
            Body {
                frame: "link1".into(),
                visuals: vec![
                    Visual {
                        geometry: Geometry::Cylinder {
                            radius: 0.05,
                            length: 0.4,
                        },
                        origin: Isometry3::identity(),
                        color: [0.5, 0.5, 0.5, 1.0],
                    },
                    Visual {
                        geometry: Geometry::Sphere { radius: 0.06 },
                        origin: Isometry3::translation(0.0, 0.0, 0.2),
                        color: [0.5, 0.5, 0.5, 1.0],
                    },
                ],
            },
            body(
                "object",
                Geometry::Sphere { radius: 0.15 },
                [0.0, 0.0, 1.0, 1.0],
            ),
        ],
        series: vec![
            SeriesGroup {
                topic: "/tpik/activations".into(),
                schema: "tpik.Activations".into(),
                fields: vec!["joint_limits".into(), "manipulability".into()],
                ..Default::default()
            },
            SeriesGroup {
                topic: "/tpik/manipulability".into(),
                schema: "tpik.Manipulability".into(),
                fields: vec!["mu".into()],
                ..Default::default()
            },
            SeriesGroup {
                topic: "/tpik/q".into(),
                schema: "tpik.JointPositions".into(),
                fields: vec!["shoulder".into(), "elbow".into()],
                kind: SeriesKind::JointPositions,
            },
            SeriesGroup {
                topic: "/tpik/vehicle_velocity".into(),
                schema: "tpik.BodyVelocity".into(),
                fields: ["vx", "vy", "vz", "wx", "wy", "wz"]
                    .map(String::from)
                    .to_vec(),
                kind: SeriesKind::Twist,
            },
        ],
    }
}

fn write(path: &std::path::Path, format: LogFormat) -> Result<(), LogError> {
    let options = LogOptions { format, live: None };
    let mut log = Log::open(Some(path), &scene(), &options)?;
    for k in 0..50 {
        let t = k as f64 * 0.1;
        let pose = |x: f64, yaw: f64| {
            Isometry3::from_parts(
                Translation3::new(x + t.sin(), 0.1 * t, -1.0),
                UnitQuaternion::from_euler_angles(0.0, 0.0, yaw + 0.2 * t),
            )
        };
        log.frame(t, &[pose(0.0, 0.0), pose(0.8, 0.5), pose(1.5, 0.0)])?;
        log.series(0, t, &[(0.5 * t).min(1.0), (-t).exp()])?;
        log.series(1, t, &[0.02 + 0.01 * t])?;
        log.series(2, t, &[0.3 * t, -0.1 * t])?;
        let twist: Vec<f64> = (0..6).map(|j| 0.5 * t - 0.125 * j as f64).collect();
        log.series(3, t, &twist)?;
    }
    log.finish()
}

fn main() -> ExitCode {
    let mut args = std::env::args().skip(1);
    let Some(path) = args.next().map(PathBuf::from) else {
        eprintln!("usage: write_log OUTPUT [foxglove|ros2]");
        return ExitCode::from(2);
    };
    let format = match args.next().as_deref().unwrap_or("foxglove").parse() {
        Ok(f) => f,
        Err(e) => {
            eprintln!("write_log: {e}");
            return ExitCode::from(2);
        }
    };
    match write(&path, format) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("write_log: {e}");
            ExitCode::FAILURE
        }
    }
}
