//! Writes a small MCAP log (three bodies, two series groups, 50 frames) to the path given:
//! `cargo run --release -p tpik-sim --example write_log -- out.mcap`. The Python tests validate
//! it against the schemas it carries; Foxglove opens it as it is.

use std::path::PathBuf;
use std::process::ExitCode;

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use tpik_sim::log::{Body, Geometry, Log, LogError, Scene, SeriesGroup, Visual};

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
            body(
                "link1",
                Geometry::Cylinder {
                    radius: 0.05,
                    length: 0.4,
                },
                [0.5, 0.5, 0.5, 1.0],
            ),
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
        ],
    }
}

fn write(path: &std::path::Path) -> Result<(), LogError> {
    let mut log = Log::create(path, &scene())?;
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
    }
    log.finish()
}

fn main() -> ExitCode {
    let Some(path) = std::env::args_os().nth(1).map(PathBuf::from) else {
        eprintln!("usage: write_log OUTPUT.mcap");
        return ExitCode::from(2);
    };
    match write(&path) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("write_log: {e}");
            ExitCode::FAILURE
        }
    }
}
