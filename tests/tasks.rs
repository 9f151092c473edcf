//! Every scalar task's row is the derivative of its variable: `σ̇ = row · y`, checked by
//! central finite differences along each direction of `y` on random states of the TRIDENT
//! model; equality tasks' rows are the Jacobians of their frames.

mod common;

use common::perturbed;
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use tpik::core::LevelRows;
use tpik::core::model::urdf;
use tpik::core::model::{Kinematics, ManipulabilityRows, Model};
use tpik::core::tasks::{
    Altitude, AnyTask, ArmPosture, CameraCentering, Closure, Context, FrameOrientation,
    FramePosition, Goal, HorizontalDistance, JointLimits, ManipulabilityTask, Rows, Task,
    TaskState, Tilt, VehicleHeading,
};
use tpik::core::{Error, Input};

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

/// How far [`random_state`] spreads a state: joint angles `margin` inside their limits, the
/// vehicle within `reach` of the origin horizontally at a depth in `depth`, rolled and
/// pitched up to `tilt` and turned up to `yaw`; the object within 3 m on the floor at -5 m.
struct Spread {
    margin: f64,
    reach: f64,
    depth: (f64, f64),
    tilt: f64,
    yaw: f64,
}

/// A random state of the TRIDENT model: joint angles, the vehicle's pose, the object's.
fn random_state(
    rng: &mut ChaCha8Rng,
    model: &Model<f64, N, F>,
    s: Spread,
) -> (Vec<f64>, Isometry3<f64>, Isometry3<f64>) {
    let q = (0..7)
        .map(|j| {
            let l = model.limits(j).unwrap();
            rng.random_range(l.lower + s.margin..l.upper - s.margin)
        })
        .collect();
    let pose = Isometry3::from_parts(
        Translation3::new(
            rng.random_range(-s.reach..s.reach),
            rng.random_range(-s.reach..s.reach),
            rng.random_range(s.depth.0..s.depth.1),
        ),
        UnitQuaternion::from_euler_angles(
            rng.random_range(-s.tilt..s.tilt),
            rng.random_range(-s.tilt..s.tilt),
            rng.random_range(-s.yaw..s.yaw),
        ),
    );
    let object = Isometry3::translation(
        rng.random_range(-3.0..3.0),
        rng.random_range(-3.0..3.0),
        -5.0,
    );
    (q, pose, object)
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
        let (q, pose, drawn) = random_state(
            &mut rng,
            &model,
            Spread {
                margin: 0.1,
                reach: 2.0,
                depth: (-3.0, -1.0),
                tilt: 0.4,
                yaw: 3.0,
            },
        );
        // every other case the object above the vehicle: the altitude's sign flips
        let mut object = drawn;
        if case % 2 == 1 {
            object.translation.vector.z = 0.0;
        }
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

/// The decreasing raised-cosine bell of REFERENCE §1.2, written out.
fn bell_down(s: f64, x0: f64, x1: f64) -> f64 {
    if s <= x0 {
        1.0
    } else if s >= x1 {
        0.0
    } else {
        0.5 * (std::f64::consts::PI * (s - x0) / (x1 - x0)).cos() + 0.5
    }
}

/// A window `σₘ ≤ σ ≤ σᴹ` with bands inside each bound (`None` for an absent bound): its
/// activation and the reference rate of eq. (10), each written out from the paper.
struct Window {
    min: Option<f64>,
    max: Option<f64>,
    band: f64,
}

impl Window {
    fn activation(&self, s: f64) -> f64 {
        let lo = self.min.map_or(0.0, |m| bell_down(s, m, m + self.band));
        let hi = self
            .max
            .map_or(0.0, |m| 1.0 - bell_down(s, m - self.band, m));
        lo + hi
    }

    fn reference(&self, s: f64, gain: f64) -> f64 {
        match (
            self.min.map(|m| m + self.band),
            self.max.map(|m| m - self.band),
        ) {
            (Some(lo), _) if s < lo => -gain * (s - lo),
            (_, Some(hi)) if s > hi => -gain * (s - hi),
            _ => 0.0,
        }
    }
}

/// One written row: the Jacobian row, its activation and reference.
type Row = (Vec<f64>, f64, f64);

fn write_all(
    task: &dyn Task<f64, N, F>,
    ctx: &Context<'_, f64, N, F>,
) -> (TaskState<f64>, Vec<Row>) {
    let mut rows = LevelRows::<f64, N, 8>::new();
    let state = task.write(ctx, &mut rows).unwrap();
    assert_eq!(rows.len(), task.rows());
    let rows = (0..rows.len())
        .map(|i| {
            let (j, a, x) = rows.row(i).unwrap();
            (j.to_vec(), a, x)
        })
        .collect();
    (state, rows)
}

#[test]
fn every_task_s_variable_activation_and_reference_follow_its_definition() {
    // σ computed here from the frames' poses (the geometry of section 3.1), the activation and
    // reference from the window written out above, on random states of the TRIDENT model whose
    // variables sweep every band; equality tasks' references are -γ times their error
    let (model, names) = urdf::load::<f64, N, F>("urdf/trident.urdf").unwrap();
    let camera = names.frame("camera").unwrap();
    let ee = names.frame("end_effector").unwrap();
    let gain = 0.7;
    let cam = CameraCentering::new(&model, camera, 0.8, 0.5, gain).unwrap();
    let dist = HorizontalDistance::new(&model, camera, 3.0, 2.0, gain).unwrap();
    let alt = Altitude::new(&model, camera, 1.5, 4.5, 1.0, gain).unwrap();
    let tilt = Tilt::new(0.35, 0.25, gain).unwrap();
    let manip =
        ManipulabilityTask::new(&model, ee, ManipulabilityRows::Full, 0.02, 0.06, gain).unwrap();
    let limits = JointLimits::new(&model, 0.3, gain).unwrap();
    let yaw_goal = 2.5;
    let heading = VehicleHeading::new(yaw_goal, gain).unwrap();
    let posture_ref: Vec<f64> = (0..7).map(|j| 0.1 * j as f64 - 0.2).collect();
    let posture = ArmPosture::new(&posture_ref, gain).unwrap();
    let mut in_band = [0usize; 6];
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    for case in 0..200 {
        let (q, pose, object) = random_state(
            &mut rng,
            &model,
            Spread {
                margin: 0.0,
                reach: 3.0,
                depth: (-3.5, -0.5),
                tilt: 0.6,
                yaw: 3.1,
            },
        );
        let mut kin = Kinematics::<f64, N, F>::new();
        kin.update(&model, &q, &pose).unwrap();
        let ctx = Context {
            model: &model,
            kinematics: &kin,
            object: &object,
        };
        let c = kin.pose(camera);
        let to_object = object.translation.vector - c.translation.vector;
        let axis = c.rotation * Vector3::z();
        let up = pose.rotation * Vector3::z();
        let jac = kin.jacobian(&model, ee).unwrap();
        let arm = faer::Mat::from_fn(6, 7, |r, k| jac[(r, k)]);
        let mu = (&arm * arm.transpose()).determinant().sqrt();
        let scalar: [(&str, &dyn Task<f64, N, F>, f64, Window); 5] = [
            (
                "camera",
                &cam,
                (axis.dot(&to_object) / to_object.norm())
                    .clamp(-1.0, 1.0)
                    .acos(),
                Window {
                    min: None,
                    max: Some(0.8),
                    band: 0.5,
                },
            ),
            (
                "distance",
                &dist,
                to_object.xy().norm(),
                Window {
                    min: None,
                    max: Some(3.0),
                    band: 2.0,
                },
            ),
            (
                "altitude",
                &alt,
                to_object.z.abs(),
                Window {
                    min: Some(1.5),
                    max: Some(4.5),
                    band: 1.0,
                },
            ),
            (
                "tilt",
                &tilt,
                up.z.clamp(-1.0, 1.0).acos(),
                Window {
                    min: None,
                    max: Some(0.35),
                    band: 0.25,
                },
            ),
            (
                "manipulability",
                &manip,
                mu,
                Window {
                    min: Some(0.02),
                    max: None,
                    band: 0.06,
                },
            ),
        ];
        for (k, (name, task, sigma, window)) in scalar.iter().enumerate() {
            let ctx_name = format!("case {case} {name}");
            assert!(!task.is_equality(), "{ctx_name}");
            let (state, rows) = write_all(*task, &ctx);
            let (_, a, x) = rows[0];
            assert!(
                (state.value - sigma).abs() < 1e-9,
                "{ctx_name}: σ {} vs {sigma}",
                state.value
            );
            let want_a = window.activation(*sigma);
            assert!((a - want_a).abs() < 1e-9, "{ctx_name}: α {a} vs {want_a}");
            assert_eq!(state.activation, a, "{ctx_name}");
            let mut want_x = window.reference(*sigma, gain);
            if *name == "manipulability" {
                want_x /= sigma; // its row is written for ln μ
            }
            assert!(
                (x - want_x).abs() < 1e-9 * want_x.abs().max(1.0),
                "{ctx_name}: {x} vs {want_x}"
            );
            in_band[k] += usize::from(want_a > 0.0 && want_a < 1.0);
        }
        // joint limits: one row per joint, the most active joint's angle as the variable
        let (state, rows) = write_all(&limits, &ctx);
        let mut most = (0.0, 0.0);
        for (j, (row, a, x)) in rows.iter().enumerate() {
            let l = model.limits(j).unwrap();
            let w = Window {
                min: Some(l.lower),
                max: Some(l.upper),
                band: 0.3,
            };
            assert_eq!(row[j], 1.0, "case {case} joint {j}");
            assert!(
                (a - w.activation(q[j])).abs() < 1e-12,
                "case {case} joint {j}"
            );
            assert!(
                (x - w.reference(q[j], gain)).abs() < 1e-12,
                "case {case} joint {j}"
            );
            if *a > most.0 {
                most = (*a, q[j]);
            }
            in_band[5] += usize::from(*a > 0.0 && *a < 1.0);
        }
        assert_eq!(
            (state.activation, state.value),
            most,
            "case {case} joint limits"
        );
        // heading: the yaw error wrapped to [-π, π), activation 1
        let x_axis = pose.rotation * Vector3::x();
        let mut e = yaw_goal - x_axis.y.atan2(x_axis.x);
        while e >= std::f64::consts::PI {
            e -= 2.0 * std::f64::consts::PI;
        }
        while e < -std::f64::consts::PI {
            e += 2.0 * std::f64::consts::PI;
        }
        let (state, rows) = write_all(&heading, &ctx);
        assert!(Task::<f64, N, F>::is_equality(&heading));
        assert!((rows[0].2 - gain * e).abs() < 1e-12, "case {case} heading");
        assert_eq!(rows[0].1, 1.0);
        assert!((state.value - e.abs()).abs() < 1e-12 && state.activation == 1.0);
        // posture: each joint driven to its reference
        let (state, rows) = write_all(&posture, &ctx);
        assert!(Task::<f64, N, F>::is_equality(&posture));
        let mut sq = 0.0;
        for (j, (row, a, x)) in rows.iter().enumerate() {
            let err = posture_ref[j] - q[j];
            sq += err * err;
            assert_eq!((row[j], *a), (1.0, 1.0), "case {case} posture {j}");
            assert!((x - gain * err).abs() < 1e-12, "case {case} posture {j}");
        }
        assert!((state.value - sq.sqrt()).abs() < 1e-12 && state.activation == 1.0);
    }
    assert!(
        in_band.iter().all(|&n| n >= 10),
        "states in each band: {in_band:?}"
    );
}

/// The parameter an error names, or `None` for a task that was built.
fn named<T>(r: tpik::core::Result<T>) -> Option<&'static str> {
    match r {
        Ok(_) => None,
        Err(Error::InvalidParameter { name, .. }) => Some(name),
        Err(e) => panic!("not an InvalidParameter: {e}"),
    }
}

#[test]
fn every_task_s_parameters_are_checked_and_the_bad_one_named() {
    // each constructor with valid parameters at their edges (gain 0, a speed of inf, the
    // model's last frame) builds; one step past an edge (gain < 0, speed 0, a frame one past
    // the last, a rotation that is not a unit quaternion) is an error naming that parameter
    let (model, names) = urdf::load::<f64, N, F>("urdf/trident.urdf").unwrap();
    let ee = names.frame("end_effector").unwrap();
    let last = model.frame_count() - 1;
    let past = model.frame_count();
    let world = Goal::World(Isometry3::identity());
    let skew = UnitQuaternion::new_unchecked(nalgebra::Quaternion::new(1.01, 0.0, 0.0, 0.0));
    let bad_goal = Goal::Object(Isometry3::from_parts(Translation3::identity(), skew));
    let (inf, full) = (f64::INFINITY, ManipulabilityRows::Full);
    // the tasks on a frame, by frame and gain
    type Build<'a> = &'a dyn Fn(usize, f64) -> Option<&'static str>;
    let on_a_frame: [(&str, Build); 7] = [
        ("altitude", &|f, g| {
            named(Altitude::new(&model, f, 1.0, 2.0, 0.5, g))
        }),
        ("camera", &|f, g| {
            named(CameraCentering::new(&model, f, 0.5, 0.2, g))
        }),
        ("distance", &|f, g| {
            named(HorizontalDistance::new(&model, f, 2.0, 1.0, g))
        }),
        ("manipulability", &|f, g| {
            named(ManipulabilityTask::new(&model, f, full, 0.02, 0.01, g))
        }),
        ("position", &|f, g| {
            named(FramePosition::new(&model, f, world, g, inf))
        }),
        ("orientation", &|f, g| {
            named(FrameOrientation::new(&model, f, world, g, inf))
        }),
        ("closure", &|f, g| {
            named(Closure::new(&model, 0, f, Isometry3::identity(), g))
        }),
    ];
    for (task, build) in on_a_frame {
        assert_eq!(build(last, 0.0), None, "{task}");
        assert_eq!(build(past, 1.0), Some("frame"), "{task}");
        assert_eq!(build(ee, -1e-9), Some("gain"), "{task}");
    }
    let cases: [(Option<&str>, Option<&str>); 9] = [
        (
            named(FramePosition::new(&model, ee, world, 1.0, 0.0)),
            Some("max_speed"),
        ),
        (
            named(FramePosition::new(&model, ee, bad_goal, 1.0, 1.0)),
            Some("goal"),
        ),
        (
            named(FrameOrientation::new(&model, ee, world, 1.0, 0.0)),
            Some("max_speed"),
        ),
        (
            named(FrameOrientation::new(&model, ee, bad_goal, 1.0, 1.0)),
            Some("goal"),
        ),
        (
            named(Closure::new(&model, ee, ee, Isometry3::identity(), 1.0)),
            Some("b"),
        ),
        (named(Tilt::new(0.3, 0.1, -1.0)), Some("gain")),
        (named(VehicleHeading::new(0.3, -1.0)), Some("gain")),
        (
            named(ArmPosture::<f64, N>::new(&[0.0; 7], -1.0)),
            Some("gain"),
        ),
        (named(JointLimits::new(&model, 0.1, -1.0)), Some("gain")),
    ];
    for (i, (got, want)) in cases.iter().enumerate() {
        assert_eq!(got, want, "case {i}");
    }
}

/// A task whose row `bad` carries the fault `fault` (0: a NaN in column 2 of its Jacobian,
/// 1: activation 1.5, 2: an infinite reference, 3: a NaN variable, 4: activation -0.1 in
/// its state), the other rows sound.
struct Faulty {
    bad: usize,
    fault: usize,
}

impl Task<f64, N, F> for Faulty {
    fn rows(&self) -> usize {
        3
    }
    fn is_equality(&self) -> bool {
        false
    }
    fn write_rows(
        &self,
        _ctx: &Context<'_, f64, N, F>,
        out: &mut dyn Rows<f64, N>,
    ) -> tpik::core::Result<TaskState<f64>> {
        for r in 0..3 {
            let mut j = nalgebra::SVector::<f64, N>::repeat(1.0);
            let (mut a, mut x) = (0.5, 0.1);
            if r == self.bad {
                match self.fault {
                    0 => j[2] = f64::NAN,
                    1 => a = 1.5,
                    2 => x = f64::INFINITY,
                    _ => {}
                }
            }
            out.push(&j, a, x)?;
        }
        Ok(TaskState {
            value: if self.fault == 3 { f64::NAN } else { 0.2 },
            activation: if self.fault == 4 { -0.1 } else { 0.5 },
        })
    }
}

#[test]
fn a_task_s_bad_output_is_named_by_row_and_column_and_kept_out_of_the_level() {
    let (model, _) = urdf::load::<f64, N, F>("urdf/trident.urdf").unwrap();
    let mut kin = Kinematics::<f64, N, F>::new();
    kin.update(&model, &[0.0; 7], &Isometry3::identity())
        .unwrap();
    let object = Isometry3::identity();
    let ctx = Context {
        model: &model,
        kinematics: &kin,
        object: &object,
    };
    let fault = |bad, fault, input, col| {
        let mut rows = LevelRows::<f64, N, 4>::new();
        let got = Faulty { bad, fault }.write(&ctx, &mut rows);
        let row = if fault >= 3 { 0 } else { bad };
        assert_eq!(
            got,
            Err(Error::TaskOutput {
                task: None,
                input,
                row,
                col
            }),
            "fault {fault} in row {bad}"
        );
        let kept = if fault >= 3 { 3 } else { bad };
        assert_eq!(
            rows.len(),
            kept,
            "rows before the fault reach the level, not it"
        );
    };
    for bad in 0..3 {
        fault(bad, 0, Input::Jacobian, 2);
        fault(bad, 1, Input::Activation, 0);
        fault(bad, 2, Input::Reference, 0);
    }
    fault(0, 3, Input::Value, 0);
    fault(0, 4, Input::Value, 0);
    let mut rows = LevelRows::<f64, N, 4>::new();
    let sound = Faulty { bad: 9, fault: 0 }.write(&ctx, &mut rows).unwrap();
    assert_eq!((sound.value, sound.activation, rows.len()), (0.2, 0.5, 3));
}

#[test]
fn every_task_as_any_task_keeps_its_kind_rows_and_output() {
    let (model, names) = urdf::load::<f64, N, F>("urdf/trident.urdf").unwrap();
    let camera = names.frame("camera").unwrap();
    let ee = names.frame("end_effector").unwrap();
    let goal = Goal::Object(Isometry3::translation(0.0, 0.0, 0.3));
    let full = ManipulabilityRows::Full;
    let equality = |t: &AnyTask<f64, N>| Task::<f64, N, F>::is_equality(t);
    let rows = |t: &AnyTask<f64, N>| Task::<f64, N, F>::rows(t);
    let tasks: [(AnyTask<f64, N>, bool, usize); 11] = [
        (
            AnyTask::JointLimits(JointLimits::new(&model, 0.2, 1.0).unwrap()),
            false,
            7,
        ),
        (
            AnyTask::Manipulability(
                ManipulabilityTask::new(&model, ee, full, 0.02, 0.01, 1.0).unwrap(),
            ),
            false,
            1,
        ),
        (
            AnyTask::CameraCentering(CameraCentering::new(&model, camera, 0.3, 0.1, 1.0).unwrap()),
            false,
            1,
        ),
        (
            AnyTask::HorizontalDistance(
                HorizontalDistance::new(&model, camera, 1.0, 0.5, 1.0).unwrap(),
            ),
            false,
            1,
        ),
        (
            AnyTask::Altitude(Altitude::new(&model, camera, 1.0, 3.0, 0.5, 1.0).unwrap()),
            false,
            1,
        ),
        (AnyTask::Tilt(Tilt::new(0.2, 0.1, 1.0).unwrap()), false, 1),
        (
            AnyTask::FramePosition(FramePosition::new(&model, ee, goal, 1.0, 0.5).unwrap()),
            true,
            3,
        ),
        (
            AnyTask::FrameOrientation(FrameOrientation::new(&model, ee, goal, 1.0, 0.5).unwrap()),
            true,
            3,
        ),
        (
            AnyTask::VehicleHeading(VehicleHeading::new(0.4, 1.0).unwrap()),
            true,
            1,
        ),
        (
            AnyTask::ArmPosture(ArmPosture::new(&[0.1; 7], 1.0).unwrap()),
            true,
            7,
        ),
        (
            AnyTask::Closure(Closure::new(&model, ee, camera, Isometry3::identity(), 1.0).unwrap()),
            true,
            6,
        ),
    ];
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let (q, pose, object) = random_state(
        &mut rng,
        &model,
        Spread {
            margin: 0.1,
            reach: 1.0,
            depth: (-3.0, -1.0),
            tilt: 0.3,
            yaw: 1.0,
        },
    );
    let mut kin = Kinematics::<f64, N, F>::new();
    kin.update(&model, &q, &pose).unwrap();
    let ctx = Context {
        model: &model,
        kinematics: &kin,
        object: &object,
    };
    for (i, (task, is_equality, n)) in tasks.iter().enumerate() {
        assert_eq!((equality(task), rows(task)), (*is_equality, *n), "task {i}");
        let mut written = LevelRows::<f64, N, 8>::new();
        task.write(&ctx, &mut written).unwrap();
        assert_eq!(written.len(), *n, "task {i}");
        if *is_equality {
            assert!(
                (0..*n).all(|r| written.row(r).unwrap().1 == 1.0),
                "task {i}"
            );
        }
    }
}

/// The closure's error between frames `a` and `b` from their poses: `b`'s position and
/// rotation against `a`'s pose composed with `relative`.
fn closure_error(
    model: &Model<f64, N, F>,
    q: &[f64],
    pose: &Isometry3<f64>,
    (a, b): (usize, usize),
    relative: &Isometry3<f64>,
) -> (Vector3<f64>, Vector3<f64>) {
    let mut kin = Kinematics::<f64, N, F>::new();
    kin.update(model, q, pose).unwrap();
    let target = kin.pose(a) * relative;
    let pb = kin.pose(b);
    let r = target.translation.vector - pb.translation.vector;
    let theta = (target.rotation * pb.rotation.inverse()).scaled_axis();
    (r, theta)
}

#[test]
fn the_closure_rows_drive_its_error_to_zero_and_its_reference_is_the_error_times_the_gain() {
    // a = the end-effector, b = the camera: the rows are -d(error)/dt, so J y = γ e closes
    // it; the translation rows everywhere (finite differences), the rotation rows where the
    // rotation error is zero (the scaled axis's rate is the relative angular velocity there)
    let (model, names) = urdf::load::<f64, N, F>("urdf/trident.urdf").unwrap();
    let frames = (
        names.frame("end_effector").unwrap(),
        names.frame("camera").unwrap(),
    );
    let gain = 0.7;
    let mut rng = ChaCha8Rng::seed_from_u64(17);
    for case in 0..20 {
        let (q, pose, object) = random_state(
            &mut rng,
            &model,
            Spread {
                margin: 0.1,
                reach: 2.0,
                depth: (-3.0, -1.0),
                tilt: 0.4,
                yaw: 3.0,
            },
        );
        let mut kin = Kinematics::<f64, N, F>::new();
        kin.update(&model, &q, &pose).unwrap();
        let held = kin.pose(frames.0).inverse() * kin.pose(frames.1);
        let offset = Isometry3::from_parts(
            Translation3::new(0.1, -0.2, 0.05 * case as f64),
            UnitQuaternion::from_euler_angles(0.3, -0.2, 0.1 * case as f64),
        );
        for relative in [held, held * offset] {
            // built with another relative pose, then given this one
            let mut task = Closure::new(&model, frames.0, frames.1, offset, gain).unwrap();
            assert!(task.set_relative(relative).is_ok());
            assert_eq!(task.relative(), &relative);
            let ctx = Context {
                model: &model,
                kinematics: &kin,
                object: &object,
            };
            let mut rows = LevelRows::<f64, N, 8>::new();
            let state = task.write(&ctx, &mut rows).unwrap();
            let (r, theta) = closure_error(&model, &q, &pose, frames, &relative);
            let e = [r.x, r.y, r.z, theta.x, theta.y, theta.z];
            let norm = (r.norm_squared() + theta.norm_squared()).sqrt();
            assert!((state.value - norm).abs() < 1e-12, "case {case}");
            assert_eq!(rows.len(), 6);
            let exact_rotation = relative == held;
            for (i, e_i) in e.iter().enumerate() {
                let (row, a, x) = rows.row(i).unwrap();
                assert_eq!(a, 1.0);
                assert!((x - gain * e_i).abs() < 1e-12, "case {case} row {i}");
                if i >= 3 && !exact_rotation {
                    continue;
                }
                for k in 0..N {
                    let (qp, pp) = perturbed(&q, &pose, k, H);
                    let (qm, pm) = perturbed(&q, &pose, k, -H);
                    let ep = closure_error(&model, &qp, &pp, frames, &relative);
                    let em = closure_error(&model, &qm, &pm, frames, &relative);
                    let pick = |(r, t): (Vector3<f64>, Vector3<f64>)| {
                        if i < 3 { r[i] } else { t[i - 3] }
                    };
                    let fd = (pick(ep) - pick(em)) / (2.0 * H);
                    assert!(
                        (row[k] + fd).abs() < 1e-6,
                        "case {case} row {i} column {k}: {} vs {}",
                        row[k],
                        -fd
                    );
                }
            }
        }
    }
    let mut task = Closure::new(&model, frames.0, frames.1, Isometry3::identity(), gain).unwrap();
    let skew = UnitQuaternion::new_unchecked(nalgebra::Quaternion::new(0.9, 0.0, 0.0, 0.0));
    let bad = Isometry3::from_parts(Translation3::identity(), skew);
    assert!(matches!(
        task.set_relative(bad),
        Err(Error::InvalidParameter {
            name: "relative",
            ..
        })
    ));
    assert_eq!(task.relative(), &Isometry3::identity());
}

#[test]
fn the_frame_tasks_ask_for_the_gain_times_their_error_up_to_their_speed_and_follow_a_new_goal() {
    let (model, names) = urdf::load::<f64, N, F>("urdf/trident.urdf").unwrap();
    let ee = names.frame("end_effector").unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(23);
    let (q, pose, object) = random_state(
        &mut rng,
        &model,
        Spread {
            margin: 0.1,
            reach: 1.0,
            depth: (-3.0, -1.0),
            tilt: 0.3,
            yaw: 2.0,
        },
    );
    let mut kin = Kinematics::<f64, N, F>::new();
    kin.update(&model, &q, &pose).unwrap();
    let ctx = Context {
        model: &model,
        kinematics: &kin,
        object: &object,
    };
    let jac = kin.jacobian(&model, ee).unwrap();
    let current = kin.pose(ee);
    let gain = 0.7;
    // built towards the identity, then given the goal
    let build = |position: bool, goal: Goal<f64>, speed: f64| -> Box<dyn Task<f64, N, F>> {
        let start = Goal::World(Isometry3::identity());
        if position {
            let mut t = FramePosition::new(&model, ee, start, gain, speed).unwrap();
            t.set_goal(goal).unwrap();
            Box::new(t)
        } else {
            let mut t = FrameOrientation::new(&model, ee, start, gain, speed).unwrap();
            t.set_goal(goal).unwrap();
            Box::new(t)
        }
    };
    let offset = Isometry3::from_parts(
        Translation3::new(0.2, -0.1, 0.4),
        UnitQuaternion::from_euler_angles(0.2, 0.3, -0.4),
    );
    for (goal, world) in [
        (Goal::World(offset), offset),
        (Goal::Object(offset), object * offset),
    ] {
        let r = world.translation.vector - current.translation.vector;
        let theta = (world.rotation * current.rotation.inverse()).scaled_axis();
        for (position, error, first) in [(true, r, 0), (false, theta, 3)] {
            // unlimited, then limited to half the rate the gain asks for
            for (speed, scale) in [(f64::INFINITY, 1.0), (0.5 * gain * error.norm(), 0.5)] {
                let task = build(position, goal, speed);
                let mut rows = LevelRows::<f64, N, 8>::new();
                let state = task.write(&ctx, &mut rows).unwrap();
                assert!((state.value - error.norm()).abs() < 1e-12);
                for k in 0..3 {
                    let (row, a, x) = rows.row(k).unwrap();
                    assert_eq!(a, 1.0);
                    let want = scale * gain * error[k];
                    assert!(
                        (x - want).abs() < 1e-12,
                        "{position} row {k}: {x} vs {want}"
                    );
                    assert!((0..N).all(|c| row[c] == jac[(first + k, c)]));
                }
            }
        }
    }
    let skew = UnitQuaternion::new_unchecked(nalgebra::Quaternion::new(0.9, 0.0, 0.0, 0.0));
    let bad = Goal::World(Isometry3::from_parts(Translation3::identity(), skew));
    let mut position = FramePosition::new(&model, ee, Goal::World(offset), gain, 1.0).unwrap();
    let mut orientation =
        FrameOrientation::new(&model, ee, Goal::World(offset), gain, 1.0).unwrap();
    assert!(position.set_goal(bad).is_err() && orientation.set_goal(bad).is_err());
}
