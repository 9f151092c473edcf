//! Two arms holding one object (the paper's section 5): with the closure constraint at the
//! top of config/trident_dual.toml, the two grasp frames move as one rigid body whatever the
//! lower tasks ask. The relative twist is computed here from the model's Jacobians (checked
//! against finite differences in tests/kinematics.rs), and, independently, by differentiating
//! the relative pose of the two frames along `y` numerically.

use nalgebra::{Isometry3, SVector, Translation3, UnitQuaternion, Vector3, Vector6};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use tpik::core::config;
use tpik::core::controller::{Controller, Input};
use tpik::core::model::{Kinematics, Model, urdf};

const N: usize = 20;
const F: usize = 32;
const STACK: &str = include_str!("../config/trident_dual.toml");
const RELATIVE: &str =
    "relative = { xyz = [0.0, 0.27631829820086553, 0.11682550269259515], rpy = [0.8, 0.0, 0.0] }";
/// Both hands on the object, 1.15 m ahead of and 1.15 m below the vehicle's origin.
const GRASP: [f64; 14] = tpik::kinematic::DUAL_GRASP;

fn model() -> (Model<f64, N, F>, usize, usize, urdf::Names) {
    let (m, names) = urdf::load::<f64, N, F>("urdf/trident_dual.urdf").unwrap();
    let a = names.frame("left_end_effector").unwrap();
    let b = names.frame("right_end_effector").unwrap();
    (m, a, b, names)
}

/// The stack holding the relative pose the two hands have at `q`, `vehicle`.
fn controller(q: &[f64], vehicle: &Isometry3<f64>) -> Controller<f64, N, F, 12, 16> {
    let (m, a, b, names) = model();
    let mut k = Kinematics::<f64, N, F>::new();
    k.update(&m, q, vehicle).unwrap();
    let rel = k.pose(a).inverse() * k.pose(b);
    let (r, p, y) = rel.rotation.euler_angles();
    let t = rel.translation.vector;
    let line = format!(
        "relative = {{ xyz = [{:?}, {:?}, {:?}], rpy = [{r:?}, {p:?}, {y:?}] }}",
        t.x, t.y, t.z
    );
    assert!(
        STACK.contains(RELATIVE),
        "the shipped stack holds the grasp"
    );
    let text = STACK.replacen(RELATIVE, &line, 1);
    config::parse(&text, "trident_dual.toml")
        .unwrap()
        .build::<f64, N, F, 12, 16>(m, &names, "trident_dual.toml")
        .unwrap()
}

/// `[v_b − v_a − ω_a × (p_b − p_a); ω_b − ω_a]` for `y` (the vehicle part in its frame).
fn relative_twist(q: &[f64], vehicle: &Isometry3<f64>, y: &SVector<f64, N>) -> Vector6<f64> {
    let (m, a, b, _) = model();
    let mut k = Kinematics::<f64, N, F>::new();
    k.update(&m, q, vehicle).unwrap();
    let ta = k.jacobian(&m, a).unwrap() * y;
    let tb = k.jacobian(&m, b).unwrap() * y;
    let d = k.pose(b).translation.vector - k.pose(a).translation.vector;
    let (va, wa) = (ta.fixed_rows::<3>(0), ta.fixed_rows::<3>(3));
    let (vb, wb) = (tb.fixed_rows::<3>(0), tb.fixed_rows::<3>(3));
    let v = vb - va - wa.cross(&d);
    let w = wb - wa;
    Vector6::new(v.x, v.y, v.z, w.x, w.y, w.z)
}

/// The pose of `b` in `a` after moving along `y` for `dt` (the vehicle's twist in its frame).
fn relative_pose_along(
    q: &[f64],
    vehicle: &Isometry3<f64>,
    y: &SVector<f64, N>,
    dt: f64,
) -> Isometry3<f64> {
    let (m, a, b, _) = model();
    let q2: Vec<f64> = q.iter().zip(y.iter()).map(|(q, v)| q + v * dt).collect();
    let v = Vector3::new(y[14], y[15], y[16]) * dt;
    let w = Vector3::new(y[17], y[18], y[19]) * dt;
    let vehicle2 = vehicle * Isometry3::new(v, w);
    let mut k = Kinematics::<f64, N, F>::new();
    k.update(&m, &q2, &vehicle2).unwrap();
    k.pose(a).inverse() * k.pose(b)
}

struct State {
    q: Vec<f64>,
    vehicle: Isometry3<f64>,
    goal: Isometry3<f64>,
    measured: Vector6<f64>,
}

fn state(rng: &mut ChaCha8Rng) -> State {
    let q: Vec<f64> = GRASP
        .iter()
        .map(|q| q + rng.random_range(-0.15..0.15))
        .collect();
    let vehicle = Isometry3::from_parts(
        Translation3::new(
            rng.random_range(-3.0..3.0),
            rng.random_range(-3.0..3.0),
            rng.random_range(1.0..4.0),
        ),
        UnitQuaternion::from_euler_angles(
            rng.random_range(-0.15..0.15),
            rng.random_range(-0.15..0.15),
            rng.random_range(-3.1..3.1),
        ),
    );
    // the object's goal anywhere within a few metres, any heading: the lower levels ask for
    // large motions of the left hand (saturated)
    let goal = Isometry3::from_parts(
        Translation3::new(
            rng.random_range(-4.0..4.0),
            rng.random_range(-4.0..4.0),
            rng.random_range(0.0..3.0),
        ),
        UnitQuaternion::from_euler_angles(0.0, 0.0, rng.random_range(-3.1..3.1)),
    );
    let measured = Vector6::from_fn(|_, _| rng.random_range(-0.2..0.2));
    State {
        q,
        vehicle,
        goal,
        measured,
    }
}

#[test]
fn the_closure_holds_whatever_the_lower_tasks_ask() {
    let mut rng = ChaCha8Rng::seed_from_u64(26);
    let (mut worst, mut worst_coordinated) = (0.0f64, 0.0f64);
    let mut moving = 0;
    for _ in 0..200 {
        let s = state(&mut rng);
        let mut c = controller(&s.q, &s.vehicle);
        let input = Input {
            q: &s.q,
            vehicle: s.vehicle,
            object: s.goal,
            vehicle_velocity: None,
            time: 0.0,
        };
        let y = c.step(&input).unwrap().y;
        assert!(y.iter().all(|v| v.is_finite()));
        let hands = relative_twist(&s.q, &s.vehicle, &y).norm();
        if y.norm() > 0.05 {
            moving += 1;
        }
        worst = worst.max(hands / y.norm().max(1e-300));
        // with the arm-vehicle coordination: the arms re-solved for the vehicle velocity
        // measured, which is what moves the hands
        let out = c
            .step(&Input {
                vehicle_velocity: Some(s.measured),
                ..input
            })
            .unwrap();
        assert!(out.coordinated);
        let mut actual = out.y;
        for i in 0..6 {
            actual[14 + i] = s.measured[i];
        }
        let hands = relative_twist(&s.q, &s.vehicle, &actual).norm();
        worst_coordinated = worst_coordinated.max(hands / actual.norm());
    }
    println!("relative twist / |y|: worst {worst:.2e}, coordinated {worst_coordinated:.2e}");
    assert!(
        moving >= 190,
        "only {moving} of 200 states move: the test proves little"
    );
    assert!(worst < 1e-9, "the hands move apart: {worst:e} of y");
    assert!(
        worst_coordinated < 1e-9,
        "coordinated: {worst_coordinated:e} of y"
    );
}

#[test]
fn without_the_closure_the_hands_move_apart() {
    // the same states with the closure level's activation removed (its level made an
    // inequality task list with nothing in it is not allowed, so drop the level): the test
    // above can fail
    let start = STACK.find("[[level]]\nname = \"closure\"").unwrap();
    let end = STACK.find("[[level]]\nname = \"joint limits\"").unwrap();
    let text = format!("{}{}", &STACK[..start], &STACK[end..]);
    let (m, _, _, names) = model();
    let mut c = config::parse(&text, "open.toml")
        .unwrap()
        .build::<f64, N, F, 12, 16>(m, &names, "open.toml")
        .unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(26);
    let s = state(&mut rng);
    let y = c
        .step(&Input {
            q: &s.q,
            vehicle: s.vehicle,
            object: s.goal,
            vehicle_velocity: None,
            time: 0.0,
        })
        .unwrap()
        .y;
    let ratio = relative_twist(&s.q, &s.vehicle, &y).norm() / y.norm();
    assert!(ratio > 0.05, "relative twist {ratio} of y");
}

#[test]
fn the_relative_pose_is_still_to_second_order_along_y() {
    let mut rng = ChaCha8Rng::seed_from_u64(27);
    for _ in 0..20 {
        let s = state(&mut rng);
        let mut c = controller(&s.q, &s.vehicle);
        let y = c
            .step(&Input {
                q: &s.q,
                vehicle: s.vehicle,
                object: s.goal,
                vehicle_velocity: None,
                time: 0.0,
            })
            .unwrap()
            .y;
        let dt = 1e-4;
        let plus = relative_pose_along(&s.q, &s.vehicle, &y, dt);
        let minus = relative_pose_along(&s.q, &s.vehicle, &y, -dt);
        let dp = (plus.translation.vector - minus.translation.vector).norm() / (2.0 * dt);
        let dr = (plus.rotation.inverse() * minus.rotation).angle() / (2.0 * dt);
        // a moving arm against the same motion without the closure: ~0.1-1 m/s
        assert!(
            dp < 1e-6 && dr < 1e-6,
            "d/dt of the relative pose: {dp:e} m/s, {dr:e} rad/s"
        );
    }
}

#[test]
fn a_bad_closure_is_named() {
    let (m, _, _, names) = model();
    let text = STACK.replacen("b = \"right_end_effector\"", "b = \"right_hand\"", 1);
    let Err(e) = config::parse(&text, "dual.toml")
        .unwrap()
        .build::<f64, N, F, 12, 16>(m, &names, "dual.toml")
    else {
        panic!("right_hand is no link");
    };
    assert_eq!(e.field, "b");
    assert!(e.message.contains("right_hand"), "{e}");
    let (m, _, _, names) = model();
    let text = STACK.replacen("a = \"left_end_effector\"", "a = \"right_end_effector\"", 1);
    let Err(e) = config::parse(&text, "dual.toml")
        .unwrap()
        .build::<f64, N, F, 12, 16>(m, &names, "dual.toml")
    else {
        panic!("a frame held against itself");
    };
    assert!(e.to_string().contains("other than a"), "{e}");
}
