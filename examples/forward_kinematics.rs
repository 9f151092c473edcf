//! Forward kinematics of a URDF model, for cross-checks with other URDF libraries:
//! `cargo run --release --example forward_kinematics -- MODEL.urdf < configurations`
//!
//! Each input line holds the joint positions (in the model's joint order) then the vehicle
//! pose `x y z qw qx qy qz`. For each line the output gives, per frame, `name` and the 12
//! entries of the top three rows of its 4×4 world transform (row-major), then a blank line.
use std::io::{BufRead, Write};

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};
use tpik::core::model::Kinematics;
use tpik::core::model::urdf;

fn run<const N: usize>(path: &str) -> Result<(), String> {
    let (model, names) = urdf::load::<f64, N, 64>(path).map_err(|e| e.to_string())?;
    let mut kin = Kinematics::<f64, N, 64>::new();
    let stdin = std::io::stdin();
    let mut out = std::io::BufWriter::new(std::io::stdout());
    for line in stdin.lock().lines() {
        let line = line.map_err(|e| e.to_string())?;
        let v: Vec<f64> = line
            .split_whitespace()
            .map(|t| t.parse().map_err(|e| format!("{t}: {e}")))
            .collect::<Result<_, _>>()?;
        if v.len() != N - 6 + 7 {
            return Err(format!(
                "expected {} numbers per line, got {}",
                N + 1,
                v.len()
            ));
        }
        let (q, p) = v.split_at(N - 6);
        let pose = Isometry3::from_parts(
            Translation3::new(p[0], p[1], p[2]),
            UnitQuaternion::from_quaternion(Quaternion::new(p[3], p[4], p[5], p[6])),
        );
        kin.update(&model, q, &pose).map_err(|e| e.to_string())?;
        for (f, name) in names.frames.iter().enumerate() {
            let m = kin.pose(f).to_homogeneous();
            write!(out, "{name}").map_err(|e| e.to_string())?;
            for r in 0..3 {
                for c in 0..4 {
                    write!(out, " {:.17e}", m[(r, c)]).map_err(|e| e.to_string())?;
                }
            }
            writeln!(out).map_err(|e| e.to_string())?;
        }
        writeln!(out).map_err(|e| e.to_string())?;
    }
    Ok(())
}

fn main() -> std::process::ExitCode {
    let Some(path) = std::env::args().nth(1) else {
        eprintln!("usage: forward_kinematics MODEL.urdf < configurations");
        return std::process::ExitCode::FAILURE;
    };
    let result = urdf::actuated_joints(&path)
        .map_err(|e| e.to_string())
        .and_then(|dof| {
            macro_rules! dispatch {
            ($($n:literal),*) => {
                match dof + 6 {
                    $($n => run::<$n>(&path),)*
                    _ => Err(format!("{path}: {dof} joints; this tool handles 1 to 24")),
                }
            };
        }
            dispatch!(
                7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 23, 24, 25, 26, 27,
                28, 29, 30
            )
        });
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("forward_kinematics: {e}");
            std::process::ExitCode::FAILURE
        }
    }
}
