//! Every scalar task's row is the derivative of its variable: `σ̇ = row · y`, checked by
//! central finite differences along each direction of `y` on random states of the TRIDENT
//! model; equality tasks' rows are the Jacobians of their frames.

mod common;

use common::perturbed;
use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use tpik::core::LevelRows;
use tpik::core::model::urdf;
use tpik::core::model::{Kinematics, ManipulabilityRows, Model};
use tpik::core::tasks::{
    Altitude, CameraCentering, Context, HorizontalDistance, JointLimits, ManipulabilityTask, Task,
    Tilt,
};

const N: usize = 13;
const F: usize = 32;
const H: f64 = 1e-6;

fn eval(
    task: &dyn Task<f64, N, F>,
    model: &Model<f64, N, F>,
    q: &[f64],
    pose: &Isometry3<f64>,
    object: &Isometry3<f64>,
) -> (f64, Vec<f64>) {
    let mut kin = Kinematics::<f64, N, F>::new();
    kin.update(model, q, pose).unwrap();
    let ctx = Context {
        model,
        kinematics: &kin,
        object,
    };
    let mut rows = LevelRows::<f64, N, 8>::new();
    let state = task.write(&ctx, &mut rows).unwrap();
    (state.value, rows.row(0).unwrap().0.to_vec())
}

#[test]
fn scalar_task_rows_are_the_derivatives_of_their_variables() {
    let (model, names) = urdf::load::<f64, N, F>("urdf/trident.urdf").unwrap();
    let camera = names.frame("camera").unwrap();
    let ee = names.frame("end_effector").unwrap();
    let tasks: Vec<(&str, Box<dyn Task<f64, N, F>>)> = vec![
        (
            "manipulability",
            Box::new(
                ManipulabilityTask::new(&model, ee, ManipulabilityRows::Full, 0.01, 0.01, 1.0)
                    .unwrap(),
            ),
        ),
        (
            "camera",
            Box::new(CameraCentering::new(&model, camera, 0.3, 0.1, 1.0).unwrap()),
        ),
        (
            "distance",
            Box::new(HorizontalDistance::new(&model, camera, 0.5, 0.1, 1.0).unwrap()),
        ),
        (
            "altitude",
            Box::new(Altitude::new(&model, camera, 0.5, 2.0, 0.1, 1.0).unwrap()),
        ),
        ("tilt", Box::new(Tilt::new(0.2, 0.05, 1.0).unwrap())),
    ];
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for case in 0..30 {
        let q: Vec<f64> = (0..7)
            .map(|j| {
                let l = model.limits(j).unwrap();
                rng.random_range(l.lower + 0.1..l.upper - 0.1)
            })
            .collect();
        let pose = Isometry3::from_parts(
            Translation3::new(
                rng.random_range(-2.0..2.0),
                rng.random_range(-2.0..2.0),
                rng.random_range(-3.0..-1.0),
            ),
            UnitQuaternion::from_euler_angles(
                rng.random_range(-0.4..0.4),
                rng.random_range(-0.4..0.4),
                rng.random_range(-3.0..3.0),
            ),
        );
        let object = Isometry3::translation(
            rng.random_range(-3.0..3.0),
            rng.random_range(-3.0..3.0),
            -5.0,
        );
        for (name, task) in &tasks {
            let (value, mut row) = eval(task.as_ref(), &model, &q, &pose, &object);
            if *name == "manipulability" {
                // written for ln μ: back to μ̇
                row.iter_mut().for_each(|r| *r *= value);
            }
            for k in 0..N {
                let (qp, pp) = perturbed(&q, &pose, k, H);
                let (qm, pm) = perturbed(&q, &pose, k, -H);
                let fd = (eval(task.as_ref(), &model, &qp, &pp, &object).0
                    - eval(task.as_ref(), &model, &qm, &pm, &object).0)
                    / (2.0 * H);
                assert!(
                    (row[k] - fd).abs() < 1e-6,
                    "case {case} {name} column {k}: {} vs {fd}",
                    row[k]
                );
            }
        }
    }
}

#[test]
fn joint_limit_rows_select_their_joint_and_push_inwards() {
    let (model, _) = urdf::load::<f64, N, F>("urdf/trident.urdf").unwrap();
    let task = JointLimits::new(&model, 0.1, 1.0).unwrap();
    let mut q: Vec<f64> = (0..7)
        .map(|j| {
            let l = model.limits(j).unwrap();
            (l.lower + l.upper) / 2.0
        })
        .collect();
    let l1 = *model.limits(1).unwrap();
    q[1] = l1.upper - 0.01; // inside the band at the top
    let pose = Isometry3::identity();
    let mut kin = Kinematics::<f64, N, F>::new();
    kin.update(&model, &q, &pose).unwrap();
    let object = Isometry3::identity();
    let ctx = Context {
        model: &model,
        kinematics: &kin,
        object: &object,
    };
    let mut rows = LevelRows::<f64, N, 8>::new();
    let state = Task::<f64, N, F>::write(&task, &ctx, &mut rows).unwrap();
    assert_eq!(rows.len(), 7);
    for j in 0..7 {
        let (row, a, x) = rows.row(j).unwrap();
        assert_eq!(row.iter().filter(|v| **v != 0.0).count(), 1);
        assert_eq!(row[j], 1.0);
        if j == 1 {
            assert!(a > 0.8 && x < 0.0, "a {a}, x {x}");
        } else {
            assert_eq!((a, x), (0.0, 0.0));
        }
    }
    assert!(state.activation > 0.8);
}
