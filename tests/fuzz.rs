//! The engine's other entry points under arbitrary input (proptest): `Controller::step`,
//! `Kinematics::update`, every task's `write`, `Actions`, and the TOML and URDF loaders fed
//! arbitrary bytes and arbitrary valid-looking documents (the shipped files with numbers,
//! lines and tags mutated). Never a panic, never a non-finite output: a result or a typed
//! error, and a controller that erred steps again on the next valid state.

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};
use proptest::prelude::*;
use tpik::core::controller::Input;
use tpik::core::model::{Kinematics, ManipulabilityRows, Model, urdf};
use tpik::core::tasks::{
    Altitude, AnyTask, ArmPosture, CameraCentering, Closure, Context, FrameOrientation,
    FramePosition, Goal, HorizontalDistance, JointLimits, ManipulabilityTask, Rows, Task, Tilt,
    VehicleHeading,
};
use tpik::core::transition::Actions;
use tpik::core::{Result as TpikResult, config};
use tpik::kinematic::{DOF, FRAMES, TridentController};

const STACK: &str = include_str!("../config/trident.toml");
const DUAL_STACK: &str = include_str!("../config/trident_dual.toml");
const URDF: &str = include_str!("../urdf/trident.urdf");

/// Finite values over 600 orders of magnitude, zeros, and the non-finite ones.
fn wild() -> impl Strategy<Value = f64> {
    prop_oneof![
        6 => -3.0..3.0f64,
        2 => (-300.0..300.0f64, any::<bool>()).prop_map(|(e, s)| if s { 10f64.powf(e) } else { -(10f64.powf(e)) }),
        1 => Just(0.0),
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(f64::NEG_INFINITY),
    ]
}

/// Mostly reasonable values, sometimes extreme, never non-finite.
fn finite() -> impl Strategy<Value = f64> {
    prop_oneof![
        8 => -3.0..3.0f64,
        1 => (-300.0..300.0f64, any::<bool>()).prop_map(|(e, s)| if s { 10f64.powf(e) } else { -(10f64.powf(e)) }),
        1 => Just(0.0),
    ]
}

/// A pose from arbitrary numbers: the quaternion taken as given (not normalized), so
/// zero, non-unit and non-finite rotations reach the engine too.
fn pose(v: [f64; 7]) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(v[0], v[1], v[2]),
        UnitQuaternion::new_unchecked(Quaternion::new(v[6], v[3], v[4], v[5])),
    )
}

/// A unit-quaternion pose from finite numbers.
fn rigid(v: [f64; 7]) -> Isometry3<f64> {
    let q = Quaternion::new(v[6], v[3], v[4], v[5]);
    let rotation = UnitQuaternion::try_new(q, 1e-12).unwrap_or_else(UnitQuaternion::identity);
    Isometry3::from_parts(Translation3::new(v[0], v[1], v[2]), rotation)
}

fn trident(stack: &str) -> Result<TridentController, String> {
    let (model, names) = urdf::parse::<f64, DOF, FRAMES>(URDF, "trident.urdf").unwrap();
    config::parse(stack, "stack.toml")
        .map_err(|e| e.to_string())?
        .build::<f64, DOF, FRAMES, 12, 16>(model, &names, "stack.toml")
        .map_err(|e| e.to_string())
}

fn model() -> Model<f64, DOF, FRAMES> {
    urdf::parse::<f64, DOF, FRAMES>(URDF, "trident.urdf")
        .unwrap()
        .0
}

/// A state the shipped stack steps on without error.
fn nominal(time: f64) -> Input<'static, f64> {
    const Q: [f64; 7] = [0.1, 0.5, -0.2, 1.2, 0.3, -0.6, 0.2];
    Input {
        q: &Q,
        vehicle: Isometry3::new(Vector3::zeros(), Vector3::new(0.05, -0.04, 0.3)),
        object: Isometry3::translation(2.0, 0.5, -2.4),
        vehicle_velocity: Some(nalgebra::Vector6::repeat(0.01)),
        time,
    }
}

/// Steps `c` on `input`: the output finite if there is one.
fn check_step(c: &mut TridentController, input: &Input<'_, f64>) -> Result<bool, TestCaseError> {
    match c.step(input) {
        Ok(out) => {
            prop_assert!(out.y.iter().all(|v| v.is_finite()), "y = {}", out.y);
            prop_assert!(out.vehicle_reference.iter().all(|v| v.is_finite()));
            for i in 0..c.task_count() {
                let s = c.task_state(i).unwrap();
                prop_assert!(s.value.is_finite() && (0.0..=1.0).contains(&s.activation));
            }
            Ok(true)
        }
        Err(e) => {
            prop_assert!(!e.to_string().is_empty());
            Ok(false)
        }
    }
}

/// Collects the rows a task writes.
#[derive(Default)]
struct Collected {
    rows: Vec<([f64; DOF], f64, f64)>,
}

impl Rows<f64, DOF> for Collected {
    fn push(
        &mut self,
        row: &nalgebra::SVector<f64, DOF>,
        activation: f64,
        reference: f64,
    ) -> TpikResult<()> {
        let mut r = [0.0; DOF];
        r.copy_from_slice(row.as_slice());
        self.rows.push((r, activation, reference));
        Ok(())
    }
}

/// Every task of the library from the same arbitrary parameters; errors are kept.
fn tasks(
    m: &Model<f64, DOF, FRAMES>,
    p: &[f64; 8],
    f: [usize; 2],
) -> Vec<TpikResult<AnyTask<f64, DOF>>> {
    let goal = |k: usize| {
        let g = rigid([p[0], p[1], p[2], p[3], p[4], p[5], p[6]]);
        if k.is_multiple_of(2) {
            Goal::World(g)
        } else {
            Goal::Object(g)
        }
    };
    let rows = if f[0].is_multiple_of(2) {
        ManipulabilityRows::Full
    } else {
        ManipulabilityRows::Position
    };
    vec![
        JointLimits::new(m, p[0], p[1]).map(AnyTask::JointLimits),
        ManipulabilityTask::new(m, f[0], rows, p[0], p[1], p[2]).map(AnyTask::Manipulability),
        CameraCentering::new(m, f[0], p[0], p[1], p[2]).map(AnyTask::CameraCentering),
        HorizontalDistance::new(m, f[0], p[0], p[1], p[2]).map(AnyTask::HorizontalDistance),
        Altitude::new(m, f[0], p[0], p[1], p[2], p[3]).map(AnyTask::Altitude),
        Tilt::new(p[0], p[1], p[2]).map(AnyTask::Tilt),
        FramePosition::new(m, f[0], goal(f[1]), p[7], p[3]).map(AnyTask::FramePosition),
        FrameOrientation::new(m, f[0], goal(f[1]), p[7], p[3]).map(AnyTask::FrameOrientation),
        VehicleHeading::new(p[0], p[1]).map(AnyTask::VehicleHeading),
        ArmPosture::new(&p[..7], p[7]).map(AnyTask::ArmPosture),
        Closure::new(m, f[0], f[1], goal(0).resolve(&Isometry3::identity()), p[7])
            .map(AnyTask::Closure),
    ]
}

/// Byte offsets of the numbers in `text` (maximal runs of `[-+0-9.eE]` holding a digit).
fn numbers(text: &str) -> Vec<(usize, usize)> {
    let b = text.as_bytes();
    let is_num = |c: u8| c.is_ascii_digit() || matches!(c, b'-' | b'+' | b'.' | b'e' | b'E');
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        if is_num(b[i]) && (i == 0 || !b[i - 1].is_ascii_alphabetic()) {
            let start = i;
            while i < b.len() && is_num(b[i]) {
                i += 1;
            }
            let word_follows = i < b.len() && (b[i].is_ascii_alphabetic() || b[i] == b'_');
            if b[start..i].iter().any(u8::is_ascii_digit) && !word_follows {
                out.push((start, i));
            }
        } else {
            i += 1;
        }
    }
    out
}

/// What a mutated number becomes.
const REPLACEMENTS: [&str; 14] = [
    "0",
    "-0.0",
    "-1",
    "1e-300",
    "1e300",
    "-1e300",
    "1e999",
    "nan",
    "inf",
    "-inf",
    "NaN",
    "\"x\"",
    "3.0e",
    "99999999999999999999",
];

/// One edit of a document: a number replaced, a line deleted, duplicated or swapped with
/// the next, or the text cut short.
#[derive(Clone, Debug)]
enum Edit {
    Number(usize, usize),
    Delete(usize),
    Duplicate(usize),
    Swap(usize),
    Truncate(usize),
}

fn edit() -> impl Strategy<Value = Edit> {
    prop_oneof![
        6 => (any::<usize>(), 0..REPLACEMENTS.len()).prop_map(|(i, r)| Edit::Number(i, r)),
        2 => any::<usize>().prop_map(Edit::Delete),
        1 => any::<usize>().prop_map(Edit::Duplicate),
        1 => any::<usize>().prop_map(Edit::Swap),
        1 => any::<usize>().prop_map(Edit::Truncate),
    ]
}

fn apply(text: &str, edits: &[Edit]) -> String {
    let mut text = text.to_string();
    for e in edits {
        let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
        let n = lines.len().max(1);
        match *e {
            Edit::Number(i, r) => {
                let nums = numbers(&text);
                if !nums.is_empty() {
                    let (a, b) = nums[i % nums.len()];
                    text.replace_range(a..b, REPLACEMENTS[r]);
                }
                continue;
            }
            Edit::Delete(i) if !lines.is_empty() => {
                lines.remove(i % n);
            }
            Edit::Duplicate(i) if !lines.is_empty() => {
                let l = lines[i % n].clone();
                lines.insert(i % n, l);
            }
            Edit::Swap(i) if lines.len() > 1 => lines.swap(i % (n - 1), i % (n - 1) + 1),
            Edit::Truncate(i) => {
                let mut cut = i % (text.len() + 1);
                while !text.is_char_boundary(cut) {
                    cut -= 1;
                }
                text.truncate(cut);
                continue;
            }
            _ => {}
        }
        text = lines.join("\n");
    }
    text
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(1500))]

    #[test]
    fn controller_steps_give_finite_y_or_an_error_and_recover(
        q in prop::array::uniform7(wild()),
        vehicle in prop::array::uniform7(wild()),
        object in prop::array::uniform7(wild()),
        velocity in prop::option::of(prop::array::uniform6(wild())),
        time in wild(),
        switch in prop::option::of((0usize..3, wild())),
        short_q in any::<bool>(),
    ) {
        let mut c = trident(STACK).unwrap();
        if let Some((action, at)) = switch {
            // action 0 exists, 1 and 2 do not; a switch at a non-finite time is an error
            let r = c.set_action(action, at);
            prop_assert_eq!(r.is_ok(), action == 0 && at.is_finite());
        }
        let q: &[f64] = if short_q { &q[..6] } else { &q };
        let input = Input {
            q,
            vehicle: pose(vehicle),
            object: pose(object),
            vehicle_velocity: velocity.map(nalgebra::Vector6::from),
            time,
        };
        check_step(&mut c, &input)?;
        // whatever happened, the next valid state steps: nothing was left poisoned
        let t = if time.is_finite() && time.abs() < 1e6 { time + 0.01 } else { 0.0 };
        prop_assert!(check_step(&mut c, &nominal(t))?, "the controller did not recover");
    }

    #[test]
    fn extreme_finite_states_give_finite_y_or_an_error(
        q in prop::array::uniform7(finite()),
        vehicle in prop::array::uniform7(finite()),
        object in prop::array::uniform7(finite()),
        velocity in prop::option::of(prop::array::uniform6(finite())),
        time in finite(),
        dual in any::<bool>(),
    ) {
        let mut c = trident(STACK).unwrap();
        let input = Input {
            q: &q,
            vehicle: rigid(vehicle),
            object: rigid(object),
            vehicle_velocity: velocity.map(nalgebra::Vector6::from),
            time,
        };
        check_step(&mut c, &input)?;
        if dual {
            // the dual-arm stack on the dual-arm model, the same state for both arms
            let model = std::path::Path::new("urdf/trident_dual.urdf");
            let stack = std::path::Path::new("config/trident_dual.toml");
            let mut d = tpik::kinematic::dual_controller(model, stack).unwrap();
            let q2: Vec<f64> = q.iter().chain(q.iter()).copied().collect();
            let input = Input { q: &q2, ..input };
            if let Ok(out) = d.step(&input) {
                prop_assert!(out.y.iter().all(|v| v.is_finite()));
            }
        }
    }

    #[test]
    fn kinematics_gives_finite_frames_jacobians_and_manipulability_or_an_error(
        q in prop::array::uniform7(wild()),
        vehicle in prop::array::uniform7(wild()),
        frame in 0usize..40,
    ) {
        let m = model();
        let mut k = Kinematics::<f64, DOF, FRAMES>::new();
        if k.update(&m, &q, &pose(vehicle)).is_ok() {
            for f in 0..m.frame_count() {
                let p = k.pose(f);
                prop_assert!(p.translation.vector.iter().chain(p.rotation.coords.iter()).all(|v| v.is_finite()));
            }
            match k.jacobian(&m, frame) {
                Ok(j) => prop_assert!(frame < m.frame_count() && j.iter().all(|v| v.is_finite())),
                Err(e) => prop_assert!(frame >= m.frame_count(), "frame {frame}: {e}"),
            }
            if let Ok(mu) = k.manipulability(&m, frame, ManipulabilityRows::Full) {
                prop_assert!(mu.value.is_finite() && mu.value >= 0.0);
                prop_assert!(mu.gradient.iter().all(|v| v.is_finite()));
            }
        }
    }

    #[test]
    fn every_task_writes_finite_rows_or_an_error(
        params in prop::array::uniform8(wild()),
        frames in prop::array::uniform2(0usize..40),
        q in prop::array::uniform7(finite()),
        vehicle in prop::array::uniform7(finite()),
        object in prop::array::uniform7(wild()),
    ) {
        let m = model();
        let mut k = Kinematics::<f64, DOF, FRAMES>::new();
        if k.update(&m, &q, &rigid(vehicle)).is_err() {
            return Ok(());
        }
        let object = pose(object);
        let ctx = Context { model: &m, kinematics: &k, object: &object };
        for task in tasks(&m, &params, frames).into_iter().flatten() {
            let mut out = Collected::default();
            if let Ok(state) = Task::<f64, DOF, FRAMES>::write(&task, &ctx, &mut out) {
                prop_assert_eq!(out.rows.len(), Task::<f64, DOF, FRAMES>::rows(&task));
                prop_assert!(state.value.is_finite(), "{task:?}: value {}", state.value);
                for (row, a, x) in &out.rows {
                    prop_assert!(row.iter().all(|v| v.is_finite()), "{task:?}: {row:?}");
                    prop_assert!(a.is_finite() && (0.0..=1.0).contains(a), "{task:?}: activation {a}");
                    prop_assert!(x.is_finite(), "{task:?}: reference {x}");
                }
            }
        }
    }

    #[test]
    fn actions_give_ramps_in_0_1_or_an_error(
        members in prop::collection::vec(any::<u64>(), 0..10),
        duration in wild(),
        ops in prop::collection::vec((0usize..10, wild(), any::<bool>(), 0usize..70), 0..20),
    ) {
        let Ok(mut a) = Actions::<f64, 8>::new(&members, duration) else {
            prop_assert!(members.is_empty() || members.len() > 8 || !(duration > 0.0) || !duration.is_finite());
            return Ok(());
        };
        for (action, now, smooth, level) in ops {
            let set = a.set(action, now, smooth);
            prop_assert_eq!(set.is_ok(), action < members.len() && now.is_finite());
            match a.ramp(level, now) {
                Ok(r) => prop_assert!((0.0..=1.0).contains(&r)),
                Err(_) => prop_assert!(level >= 64 || !now.is_finite()),
            }
        }
    }

    #[test]
    fn the_stack_loader_takes_arbitrary_bytes(bytes in prop::collection::vec(any::<u8>(), 0..600)) {
        let text = String::from_utf8_lossy(&bytes);
        if let Ok(c) = trident(&text) {
            prop_assert!(c.task_count() == 0 || c.task_count() > 0);
        }
    }

    #[test]
    fn the_stack_loader_takes_mutated_stacks(edits in prop::collection::vec(edit(), 1..6), dual in any::<bool>()) {
        let text = apply(if dual { DUAL_STACK } else { STACK }, &edits);
        if dual {
            // the dual stack names links of the dual model: load it there
            let (model, names) = urdf::load::<f64, 20, FRAMES>("urdf/trident_dual.urdf").unwrap();
            if let Ok(cfg) = config::parse(&text, "stack.toml")
                && let Ok(mut c) = cfg.build::<f64, 20, FRAMES, 12, 16>(model, &names, "stack.toml")
            {
                let q = tpik::kinematic::DUAL_GRASP;
                let input = Input { q: &q, ..nominal(0.0) };
                if let Ok(out) = c.step(&input) {
                    prop_assert!(out.y.iter().all(|v| v.is_finite()));
                }
            }
        } else if let Ok(mut c) = trident(&text) {
            check_step(&mut c, &nominal(0.0))?;
        }
    }

    #[test]
    fn the_urdf_loader_takes_arbitrary_bytes(bytes in prop::collection::vec(any::<u8>(), 0..600)) {
        let text = String::from_utf8_lossy(&bytes);
        let _ = urdf::parse::<f64, DOF, FRAMES>(&text, "fuzz.urdf");
        let _ = urdf::actuated_joints_of(&text, "fuzz.urdf");
    }

    #[test]
    fn the_urdf_loader_takes_mutated_models(edits in prop::collection::vec(edit(), 1..6)) {
        let text = apply(URDF, &edits);
        let _ = urdf::actuated_joints_of(&text, "fuzz.urdf");
        if let Ok((m, _)) = urdf::parse::<f64, DOF, FRAMES>(&text, "fuzz.urdf") {
            let mut k = Kinematics::<f64, DOF, FRAMES>::new();
            if k.update(&m, &[0.1; 7], &Isometry3::identity()).is_ok() {
                for f in 0..m.frame_count() {
                    let p = k.pose(f);
                    prop_assert!(p.translation.vector.iter().all(|v| v.is_finite()), "frame {f}");
                    if let Ok(j) = k.jacobian(&m, f) {
                        prop_assert!(j.iter().all(|v| v.is_finite()));
                    }
                }
            }
        }
    }
}

#[test]
fn the_mutations_reach_the_numbers_of_both_documents() {
    // the number finder sees the stack's and the model's numbers, not names like "trident"
    let n = numbers(STACK);
    assert!(n.len() > 30, "{}", n.len());
    assert!(
        n.iter().all(|&(a, b)| STACK[a..b].parse::<f64>().is_ok()),
        "{n:?}"
    );
    assert!(numbers(URDF).len() > 100);
    let t = apply("a = 1.5\nb = 2\n", &[Edit::Number(1, 7)]);
    assert_eq!(t, "a = 1.5\nb = nan\n");
}

#[test]
fn frames_beyond_the_scalars_range_are_an_error_not_infinities() {
    // two joint origins (the arm's mount, the shoulder pitch's) of 1.7e308 m along x:
    // finite numbers each, their sum is not
    let text = URDF
        .replacen("xyz=\"0.74 0.011 -0.3856\"", "xyz=\"1.7e308 0 0\"", 1)
        .replacen("xyz=\"0 0 0.1\"", "xyz=\"1.7e308 0 0\"", 1);
    let (m, _) = urdf::parse::<f64, DOF, FRAMES>(&text, "huge.urdf").unwrap();
    let mut k = Kinematics::<f64, DOF, FRAMES>::new();
    let e = k.update(&m, &[0.0; 7], &Isometry3::identity()).unwrap_err();
    assert!(e.to_string().contains("range"), "{e}");
    // the frames the kinematics keeps after the error are none
    assert!(k.jacobian(&m, 1).is_err());
}
