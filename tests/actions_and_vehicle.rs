//! Actions (sets of levels with smooth transitions) and the vehicle's actuated velocities,
//! through the shipped TRIDENT stack.

mod common;

use common::{Budget, Level, bounded_solve, rel_err};
use nalgebra::{Isometry3, SVector, Vector3};
use tpik::core::Result as TpikResult;
use tpik::core::config;
use tpik::core::controller::Input;
use tpik::core::model::urdf;
use tpik::core::tasks::{AnyTask, Context, Rows, Task};
use tpik::kinematic::{DOF, FRAMES, TridentController};

const STACK: &str = include_str!("../config/trident.toml");
const ACTION: &str = "[[action]]
name = \"grasp\"
levels = [\"end-effector pose\"]
transition = 2.0
";
const ROLL: &str = "actuated = [\"surge\", \"sway\", \"heave\", \"pitch\", \"yaw\"]";

fn build(text: &str) -> TridentController {
    let (model, names) = urdf::load::<f64, DOF, FRAMES>("urdf/trident.urdf").unwrap();
    config::parse(text, "stack.toml")
        .unwrap()
        .build::<f64, DOF, FRAMES, 12, 16>(model, &names, "stack.toml")
        .unwrap()
}

/// A stack text with `from` replaced, asserting it was there.
fn edit(text: &str, from: &str, to: &str) -> String {
    assert!(text.contains(from), "the shipped stack has no {from:?}");
    text.replacen(from, to, 1)
}

const Q: [f64; 7] = [0.1, 0.5, -0.2, 1.2, 0.3, -0.6, 0.2];

fn input(time: f64) -> Input<'static, f64> {
    Input {
        q: &Q,
        vehicle: Isometry3::new(Vector3::new(0.0, 0.0, 0.0), Vector3::new(0.05, -0.04, 0.3)),
        object: Isometry3::translation(2.0, 0.5, 2.4),
        vehicle_velocity: None,
        time,
    }
}

fn distance(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).powi(2))
        .sum::<f64>()
        .sqrt()
}

#[test]
fn the_first_action_is_active_from_the_first_step() {
    let mut without = build(&edit(STACK, ACTION, ""));
    let mut with = build(STACK);
    let a = with.step(&input(0.0)).unwrap().y;
    let b = without.step(&input(0.0)).unwrap().y;
    assert!(b.norm() > 0.1, "the reference solution moves: {b}");
    assert!(distance(a.as_slice(), b.as_slice()) < 1e-12, "{a} vs {b}");
}

/// Joints 0 and 3 at their upper limits, joint 1 past its lower one (their rows fully
/// active), the others more than the band inside theirs (inactive).
const AT_LIMITS: [f64; 7] = [1.6, -0.35, 0.0, 2.3, 0.3, -0.6, 0.2];

#[test]
fn the_safety_levels_are_at_full_strength_from_the_first_step_of_the_action() {
    // the action starts (as the simulator starts it, at the first vision estimate): its own
    // level, the end-effector pose, fades in from 0; the levels above it must not
    let mut with = build(STACK);
    with.set_action(0, 0.0).unwrap();
    let mut without = build(&edit(STACK, ACTION, ""));
    let mut i = input(0.0);
    i.q = &AT_LIMITS;
    // the object by the hand: no velocity bound binds, so the levels are not coupled
    // through the budget's final scaling (tests/properties.rs tests that scaling)
    i.object = Isometry3::translation(1.3, 0.0, -1.0);
    let a = with.step(&i).unwrap().y;
    let reports: Vec<f64> = with.reports().iter().map(|r| r.saturation).collect();
    let b = without.step(&i).unwrap().y;
    let all = reports
        .iter()
        .chain(without.reports().iter().map(|r| &r.saturation));
    assert!(all.into_iter().all(|f| *f == 1.0), "{reports:?}");
    assert_eq!(with.task_state(0).unwrap().activation, 1.0);
    for j in [0, 1, 3] {
        // the joint-limit row of joint j is e_jᵀ: its achieved rate is q̇_j
        assert!(
            (a[j] - b[j]).abs() < 1e-12 && b[j].abs() > 0.05,
            "joint {j}: {} with the action starting, {} without actions",
            a[j],
            b[j]
        );
    }
    // and the end-effector level is off at this instant: the solutions differ elsewhere
    assert!(distance(a.as_slice(), b.as_slice()) > 0.01, "{a} vs {b}");
}

#[test]
fn a_transition_is_continuous_and_ends_in_the_new_action() {
    // a second action without the end-effector level, switched to at t = 1 s; both name
    // the three safety levels, which makes them safety levels too (in every action)
    let safety = "\"joint limits\", \"manipulability\", \"vision and attitude\"";
    let grasp = ACTION.replace("[\"end-effector", &format!("[{safety}, \"end-effector"));
    let approach = format!(
        "[[action]]
name = \"approach\"
levels = [{safety}]
transition = 2.0
"
    );
    let text = edit(STACK, ACTION, &format!("{grasp}\n{approach}"));
    let mut c = build(&text);
    let start = c.step(&input(0.0)).unwrap().y;
    c.set_action(1, 1.0).unwrap();
    let mut previous = c.step(&input(1.0)).unwrap().y;
    assert!(
        distance(previous.as_slice(), start.as_slice()) < 1e-12,
        "the switch itself changes nothing"
    );
    let dt = 0.01;
    let mut largest = 0.0f64;
    for k in 1..=250 {
        let y = c.step(&input(1.0 + k as f64 * dt)).unwrap().y;
        largest = largest.max(distance(y.as_slice(), previous.as_slice()));
        previous = y;
    }
    // the same stack without the end-effector level: what the new action must end in
    let level = STACK
        .find("# (5) the end-effector")
        .expect("the shipped stack marks its end-effector level");
    let reduced = edit(&STACK[..level], ACTION, "");
    let mut reference = build(&reduced);
    let goal = reference.step(&input(3.5)).unwrap().y;
    let moved = distance(goal.as_slice(), start.as_slice());
    assert!(
        moved > 0.05,
        "the two actions differ ({moved}): the test can fail"
    );
    assert!(
        distance(previous.as_slice(), goal.as_slice()) < 1e-9,
        "after the transition: {previous} vs {goal}"
    );
    // 2 s of smooth ramp in 200 steps: no step near the total change
    assert!(largest < moved / 20.0, "largest step {largest} of {moved}");
}

/// Collects the rows a task writes.
#[derive(Default)]
struct Collected {
    j: Vec<Vec<f64>>,
    a: Vec<f64>,
    x: Vec<f64>,
}

impl Rows<f64, DOF> for Collected {
    fn push(&mut self, row: &SVector<f64, DOF>, activation: f64, reference: f64) -> TpikResult<()> {
        self.j.push(row.iter().copied().collect());
        self.a.push(activation);
        self.x.push(reference);
        Ok(())
    }
}

/// Every level's rows as the controller's tasks wrote them at its last step, full columns.
fn stack_rows(c: &mut TridentController) -> Vec<Collected> {
    let levels = (0..c.task_count())
        .map(|i| c.task_level(i).unwrap())
        .max()
        .unwrap()
        + 1;
    let tasks: Vec<(usize, AnyTask<f64, DOF>)> = (0..c.task_count())
        .map(|i| (c.task_level(i).unwrap(), *c.task_mut(i).unwrap()))
        .collect();
    let object = Isometry3::translation(2.0, 0.5, 2.4);
    let ctx = Context {
        model: c.model(),
        kinematics: c.kinematics(),
        object: &object,
    };
    let mut out: Vec<Collected> = (0..levels).map(|_| Collected::default()).collect();
    for (level, task) in &tasks {
        Task::<f64, DOF, FRAMES>::write(task, &ctx, &mut out[*level]).unwrap();
    }
    out
}

#[test]
fn masking_roll_is_solving_without_its_column() {
    // the shipped stack (roll unactuated) against tests/common's dense iCAT of the same rows
    // with the roll column deleted, with the stack's velocity budget, on 12 unknowns
    let mut c = build(STACK);
    let roll = DOF - 6 + 3;
    let keep: Vec<usize> = (0..DOF).filter(|&k| k != roll).collect();
    let (model, _) = urdf::load::<f64, DOF, FRAMES>("urdf/trident.urdf").unwrap();
    let mut upper: Vec<f64> = (0..DOF - 6)
        .map(|j| model.limits(j).unwrap().velocity)
        .collect();
    upper.extend([0.5, 0.5, 0.5, 0.3, 0.3, 0.3]);
    let upper: Vec<f64> = keep.iter().map(|&k| upper[k]).collect();
    let lower: Vec<f64> = upper.iter().map(|u| -u).collect();
    let mut worst = 0.0f64;
    let mut bound = 0;
    for k in 0..20 {
        let mut i = input(0.0);
        i.vehicle = Isometry3::new(
            Vector3::new(0.1 * k as f64, 0.0, 0.0),
            Vector3::new(0.1, -0.15, 0.3 * k as f64),
        );
        let y = c.step(&i).unwrap().y;
        assert_eq!(y[roll], 0.0, "state {k}: roll rate {}", y[roll]);
        let rows = stack_rows(&mut c);
        let levels: Vec<Level> = rows
            .iter()
            .map(|r| Level {
                j: faer::Mat::from_fn(r.a.len(), keep.len(), |i, col| r.j[i][keep[col]]),
                a: r.a.clone(),
                x: r.x.clone(),
            })
            .collect();
        let w: Vec<f64> = keep
            .iter()
            .map(|&k| if k < DOF - 6 { 0.0 } else { 1.0 })
            .collect();
        let mut budget = Budget::new(&lower, &upper, 0.1);
        let want = bounded_solve(
            &levels,
            None,
            keep.len(),
            (1e-4, 1e-2, 1.0),
            Some(&w),
            &mut budget,
        );
        bound += budget.factors.iter().any(|f| *f < 1.0) as usize;
        let got: Vec<f64> = keep.iter().map(|&k| y[k]).collect();
        let err = rel_err(&got, &want);
        worst = worst.max(err);
        assert!(err < 1e-8, "state {k}: {err:e}\n{got:?}\n{want:?}");
        // every task row achieves what the reduced solve achieves
        for (r, l) in rows.iter().zip(&levels) {
            for (row, full) in r.j.iter().enumerate() {
                let jy: f64 = full.iter().zip(y.iter()).map(|(a, b)| a * b).sum();
                let reduced: f64 = (0..keep.len()).map(|col| l.j[(row, col)] * want[col]).sum();
                assert!(
                    (jy - reduced).abs() < 1e-8 * (1.0 + reduced.abs()),
                    "state {k}"
                );
            }
        }
    }
    println!(
        "worst relative difference from the reduced solve: {worst:e}; {bound} of 20 states saturated"
    );
    assert!(bound > 0, "the budget binds in some states");
}

#[test]
fn an_unactuated_vehicle_velocity_is_never_asked_for() {
    let all = edit(STACK, ROLL, "");
    let mut free = build(&edit(&all, "[vehicle]\n", ""));
    let mut masked = build(STACK);
    let roll = DOF - 6 + 3;
    let mut asked = 0.0f64;
    for k in 0..20 {
        let mut i = input(0.0);
        let yaw = 0.3 * k as f64;
        i.vehicle = Isometry3::new(Vector3::zeros(), Vector3::new(0.1, -0.15, yaw));
        let y = masked.step(&i).unwrap().y;
        assert_eq!(y[roll], 0.0, "state {k}: roll rate {}", y[roll]);
        assert!(y.iter().all(|v| v.is_finite()));
        asked = asked.max(free.step(&i).unwrap().y[roll].abs());
    }
    assert!(
        asked > 1e-3,
        "without the mask the stack asks for roll ({asked})"
    );
}

#[test]
fn an_unknown_vehicle_velocity_is_named() {
    let (model, names) = urdf::load::<f64, DOF, FRAMES>("urdf/trident.urdf").unwrap();
    let cfg = config::parse(&edit(STACK, "\"pitch\"", "\"pich\""), "stack.toml").unwrap();
    let Err(e) = cfg.build::<f64, DOF, FRAMES, 12, 16>(model, &names, "stack.toml") else {
        panic!("pich is no velocity");
    };
    assert_eq!(e.element, "[vehicle]");
    assert_eq!(e.field, "actuated");
    assert!(e.message.contains("\"pich\""), "{e}");
}

/// A level holds up to `R` rows summed over its tasks, counted per level: exactly `R` is
/// accepted, one more is the typed capacity error, and rows of other levels do not count.
#[test]
fn a_level_takes_exactly_its_row_capacity() {
    use tpik::core::controller::Controller;
    use tpik::core::tasks::{FrameOrientation, FramePosition, Goal, JointLimits, Tilt};
    use tpik::core::{Error, Params};

    let (model, names) = urdf::load::<f64, DOF, FRAMES>("urdf/trident.urdf").unwrap();
    let ee = names.frame("end_effector").unwrap();
    let goal = Goal::World(Isometry3::translation(1.0, 0.0, 0.0));
    let params = Params::icat(1e-3, 1e-4, 1.0).unwrap();
    let mut c = Controller::<f64, DOF, FRAMES, 4, 7>::new(model.clone(), params).unwrap();
    let first = c.add_level(false).unwrap();
    let second = c.add_level(false).unwrap();
    assert_eq!(
        (first, second),
        (0, 1),
        "add_level returns the new level's index"
    );
    // 7 joint-limit rows fill the second level; the first's count starts at zero
    let limits = JointLimits::new(&model, 0.1, 1.0).unwrap();
    let position = FramePosition::new(&model, ee, goal, 1.0, 0.5).unwrap();
    let orientation = FrameOrientation::new(&model, ee, goal, 1.0, 0.5).unwrap();
    let tilt = Tilt::new(0.2, 0.05, 1.0).unwrap();
    let indices = [
        c.add_task(second, AnyTask::JointLimits(limits)).unwrap(),
        c.add_task(first, AnyTask::FramePosition(position)).unwrap(),
        c.add_task(first, AnyTask::FrameOrientation(orientation))
            .expect("3 + 3 rows in a level of 7"),
        c.add_task(first, AnyTask::Tilt(tilt))
            .expect("3 + 3 + 1 rows: exactly the capacity"),
    ];
    assert_eq!(
        indices,
        [0, 1, 2, 3],
        "add_task returns the new task's index"
    );
    let levels: Vec<_> = (0..4).map(|i| c.task_level(i)).collect();
    assert_eq!(levels, [Some(1), Some(0), Some(0), Some(0)]);
    let full = c.add_task(first, AnyTask::Tilt(tilt));
    assert!(
        matches!(
            full,
            Err(Error::Capacity {
                what: "rows in one level",
                capacity: 7
            })
        ),
        "{full:?}"
    );
    assert_eq!(c.task_count(), 4, "the refused task is not kept");
    assert!(c.task_state(3).is_some() && c.task_state(4).is_none());
    let missing = c.add_task(2, AnyTask::Tilt(Tilt::new(0.2, 0.05, 1.0).unwrap()));
    assert!(matches!(
        missing,
        Err(Error::InvalidParameter { name: "level", .. })
    ));
}

/// One equality level, the end-effector's pose, that the arm alone can achieve (7 joints, 6
/// rows), and the least-priority level; a bell far below the arm's singular values.
const POSE_ONLY: &str = r#"
[solver]
algorithm = "icat"
lambda = 1e-10
threshold = 1e-5
eta = 1.0

[least_priority]
arm = 0.0
vehicle = 1.0

[[level]]
name = "end-effector pose"
equality = true
[[level.task]]
type = "frame_position"
frame = "end_effector"
goal = { world = { xyz = [2.3, 0.4, 1.9], rpy = [3.0, 0.1, 0.2] } }
gain = 0.5
max_speed = 10.0
[[level.task]]
type = "frame_orientation"
frame = "end_effector"
goal = { world = { xyz = [2.3, 0.4, 1.9], rpy = [3.0, 0.1, 0.2] } }
gain = 0.5
max_speed = 10.0
"#;

/// The end-effector's Jacobian at the controller's last step (its twist is `J y`).
fn ee_jacobian(c: &TridentController) -> nalgebra::SMatrix<f64, 6, DOF> {
    let (_, names) = urdf::load::<f64, DOF, FRAMES>("urdf/trident.urdf").unwrap();
    let ee = names.frame("end_effector").unwrap();
    c.kinematics().jacobian(c.model(), ee).unwrap()
}

/// With the vehicle's velocity measured, the arm is solved for it: the arm's joint rates
/// plus the measured vehicle velocity give the twist the pose level asks for (what the
/// uncoordinated solve achieves), not the twist the measured velocity would add to it.
#[test]
fn the_coordination_solves_the_arm_for_the_measured_vehicle_velocity() {
    let mut c = build(POSE_ONLY);
    let asked = c.step(&input(0.0)).unwrap().y;
    let j = ee_jacobian(&c);
    let wanted = j * asked;
    assert!(
        wanted.norm() > 0.1,
        "the pose task asks for little: {wanted}"
    );
    let measured = nalgebra::Vector6::new(0.05, -0.03, 0.02, 0.01, 0.015, -0.02);
    let out = c
        .step(&Input {
            vehicle_velocity: Some(measured),
            ..input(0.0)
        })
        .unwrap();
    assert!(out.coordinated);
    let mut actual = out.y;
    actual.fixed_rows_mut::<6>(7).copy_from(&measured);
    let got = j * actual;
    let vehicle_part = {
        let mut v = SVector::<f64, DOF>::zeros();
        v.fixed_rows_mut::<6>(7).copy_from(&measured);
        j * v
    };
    assert!(
        vehicle_part.norm() > 0.02,
        "the measured velocity moves the hand little"
    );
    assert!(
        (got - wanted).norm() < 1e-6 * wanted.norm(),
        "arm + measured vehicle give {got}, the level asks {wanted}"
    );
}

/// `set_least_priority` changes what the last level minimizes: with the vehicle's weights
/// (eq. 24) the arm does the whole pose task and the vehicle stays still; with the arm's,
/// the vehicle does it and the joints stay still (the 6 vehicle velocities can produce any
/// twist of the hand).
#[test]
fn the_least_priority_weights_choose_what_stays_still() {
    let mut c = build(POSE_ONLY);
    let y = c.step(&input(0.0)).unwrap().y;
    let (arm, vehicle) = (y.fixed_rows::<7>(0).norm(), y.fixed_rows::<6>(7).norm());
    assert!(
        vehicle < 1e-6 * arm,
        "vehicle weights: arm {arm}, vehicle {vehicle}"
    );
    let mut weights = SVector::<f64, DOF>::zeros();
    weights.fixed_rows_mut::<7>(0).fill(1.0);
    c.set_least_priority(weights);
    let z = c.step(&input(0.0)).unwrap().y;
    let j = ee_jacobian(&c);
    let (arm, vehicle) = (z.fixed_rows::<7>(0).norm(), z.fixed_rows::<6>(7).norm());
    assert!(
        arm < 1e-6 * vehicle,
        "arm weights: arm {arm}, vehicle {vehicle}"
    );
    assert!(
        (j * z - j * y).norm() < 1e-6 * (j * y).norm(),
        "both achieve the pose level"
    );
}

/// An inequality level of an action fades in like its equality levels: at the action's
/// first step every level it names is at ramp 0 and changes nothing, so `y` is that of the
/// stack without them (the vision level is active here: the box is 2 m off, beyond its
/// 1.2 m distance bound).
#[test]
fn an_actions_inequality_levels_fade_in_too() {
    let action = "[[action]]
name = \"grasp\"
levels = [\"vision and attitude\", \"end-effector pose\"]
transition = 2.0
";
    let mut with = build(&edit(STACK, ACTION, action));
    with.set_action(0, 0.0).unwrap();
    let vision = STACK
        .find("# (3) the object in view")
        .expect("the shipped stack marks its vision level");
    let end_effector = STACK
        .find("# (5) the end-effector")
        .expect("the shipped stack marks its end-effector level");
    let mut without = build(&edit(&STACK[..vision], ACTION, ""));
    let mut vision_only = build(&edit(&STACK[..end_effector], ACTION, ""));
    let a = with.step(&input(0.0)).unwrap().y;
    let b = without.step(&input(0.0)).unwrap().y;
    let c = vision_only.step(&input(0.0)).unwrap().y;
    assert!(
        distance(c.as_slice(), b.as_slice()) > 0.01,
        "the vision level is active at this state: {c} vs {b}"
    );
    assert!(distance(a.as_slice(), b.as_slice()) < 1e-12, "{a} vs {b}");
    // half-way through the ramp the vision level acts
    let mid = with.step(&input(1.0)).unwrap().y;
    assert!(
        distance(mid.as_slice(), b.as_slice()) > 1e-3,
        "{mid} vs {b}"
    );
}
