//! The kinematic model of every shipped URDF against central finite differences: geometric
//! Jacobians of every frame (arm joints and vehicle twist) and the manipulability gradient.

mod common;

use common::perturbed;
use nalgebra::{Isometry3, SVector, Translation3, UnitQuaternion, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use tpik::core::model::urdf::{self, Names};
use tpik::core::model::{Kinematics, ManipulabilityRows, Model};

const H: f64 = 1e-6;

fn random_state<const N: usize, const F: usize>(
    model: &Model<f64, N, F>,
    rng: &mut ChaCha8Rng,
) -> (Vec<f64>, Isometry3<f64>) {
    let q = (0..model.dof())
        .map(|j| {
            let l = model.limits(j).unwrap();
            let (lo, hi) = if l.lower.is_finite() {
                (l.lower, l.upper)
            } else {
                (-3.0, 3.0)
            };
            rng.random_range(lo..hi)
        })
        .collect();
    let pose = Isometry3::from_parts(
        Translation3::new(
            rng.random_range(-5.0..5.0),
            rng.random_range(-5.0..5.0),
            rng.random_range(-5.0..0.0),
        ),
        UnitQuaternion::from_euler_angles(
            rng.random_range(-0.5..0.5),
            rng.random_range(-0.5..0.5),
            rng.random_range(-3.0..3.0),
        ),
    );
    (q, pose)
}

/// Velocity of frame `f` (linear, angular; world) by central differences along one
/// direction of y: arm joint `k`, or the vehicle's body twist component `k - dof`.
fn fd_column<const N: usize, const F: usize>(
    model: &Model<f64, N, F>,
    q: &[f64],
    pose: &Isometry3<f64>,
    f: usize,
    k: usize,
) -> (Vector3<f64>, Vector3<f64>) {
    let eval = |s: f64| {
        let (q, p) = perturbed(q, pose, k, s);
        let mut kin = Kinematics::<f64, N, F>::new();
        kin.update(model, &q, &p).unwrap();
        *kin.pose(f)
    };
    let (a, b) = (eval(H), eval(-H));
    let lin = (a.translation.vector - b.translation.vector) / (2.0 * H);
    let ang = (a.rotation * b.rotation.inverse()).scaled_axis() / (2.0 * H);
    (lin, ang)
}

fn check_model<const N: usize, const F: usize>(file: &str, seeds: u64) -> Names {
    let (model, names) = urdf::load::<f64, N, F>(file).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(42);
    let mut kin = Kinematics::<f64, N, F>::new();
    for _ in 0..seeds {
        let (q, pose) = random_state(&model, &mut rng);
        kin.update(&model, &q, &pose).unwrap();
        for f in 0..model.frame_count() {
            let j = kin.jacobian(&model, f).unwrap();
            for k in 0..N {
                let (lin, ang) = fd_column(&model, &q, &pose, f, k);
                let col = j.column(k);
                let err = (col.fixed_rows::<3>(0) - lin)
                    .norm()
                    .max((col.fixed_rows::<3>(3) - ang).norm());
                assert!(
                    err < 1e-6,
                    "{file}: frame {} column {k}: {err:e}",
                    names.frames[f]
                );
            }
        }
    }
    names
}

#[test]
fn jacobians_match_finite_differences_on_every_shipped_model() {
    let n = check_model::<13, 32>("urdf/trident.urdf", 20);
    assert_eq!(n.joints.len(), 7);
    let n = check_model::<10, 32>("urdf/g500_eca4.urdf", 20);
    assert_eq!(n.joints.len(), 4);
    let n = check_model::<20, 32>("urdf/trident_dual.urdf", 10);
    assert_eq!(n.joints.len(), 14);
}

fn check_manipulability<const N: usize, const F: usize>(
    file: &str,
    frame: &str,
    rows: ManipulabilityRows,
) {
    let (model, names) = urdf::load::<f64, N, F>(file).unwrap();
    let f = names.frame(frame).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut kin = Kinematics::<f64, N, F>::new();
    let mut checked = 0;
    for _ in 0..50 {
        let (q, pose) = random_state(&model, &mut rng);
        kin.update(&model, &q, &pose).unwrap();
        let m = kin.manipulability(&model, f, rows).unwrap();
        if m.value < 1e-3 {
            continue; // too close to a singularity for a clean difference
        }
        let mut fd = SVector::<f64, N>::zeros();
        for k in 0..model.dof() {
            let mut mu = |s: f64| {
                let mut q = q.clone();
                q[k] += s;
                kin.update(&model, &q, &pose).unwrap();
                kin.manipulability(&model, f, rows).unwrap().value
            };
            fd[k] = (mu(H) - mu(-H)) / (2.0 * H);
        }
        let err = (m.gradient - fd).norm();
        assert!(
            err < 1e-6 * fd.norm().max(1.0),
            "{file} {frame}: {err:e}\n{:?}\n{:?}",
            m.gradient,
            fd
        );
        // the vehicle does not change the posture
        assert!(m.gradient.iter().skip(model.dof()).all(|v| *v == 0.0));
        checked += 1;
    }
    assert!(checked > 20, "{checked}");
}

#[test]
fn manipulability_gradient_matches_finite_differences() {
    check_manipulability::<13, 32>(
        "urdf/trident.urdf",
        "end_effector",
        ManipulabilityRows::Full,
    );
    check_manipulability::<13, 32>(
        "urdf/trident.urdf",
        "end_effector",
        ManipulabilityRows::Position,
    );
    check_manipulability::<10, 32>(
        "urdf/g500_eca4.urdf",
        "end_effector",
        ManipulabilityRows::Position,
    );
    check_manipulability::<10, 32>(
        "urdf/g500_eca4.urdf",
        "end_effector",
        ManipulabilityRows::Full,
    );
    check_manipulability::<20, 32>(
        "urdf/trident_dual.urdf",
        "left_end_effector",
        ManipulabilityRows::Full,
    );
    check_manipulability::<20, 32>(
        "urdf/trident_dual.urdf",
        "right_end_effector",
        ManipulabilityRows::Full,
    );
}
