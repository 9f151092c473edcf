//! Actions (sets of levels with smooth transitions) and the vehicle's actuated velocities,
//! through the shipped TRIDENT stack.

use nalgebra::{Isometry3, Vector3};
use tpik::core::config;
use tpik::core::controller::Input;
use tpik::core::model::urdf;
use tpik::kinematic::{DOF, FRAMES, TridentController};

const STACK: &str = include_str!("../config/trident.toml");
const ACTION: &str = "[[action]]
name = \"grasp\"
levels = [\"joint limits\", \"manipulability\", \"vision and attitude\", \"end-effector pose\"]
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

#[test]
fn a_transition_is_continuous_and_ends_in_the_new_action() {
    // a second action without the end-effector level, switched to at t = 1 s
    let approach = "[[action]]
name = \"approach\"
levels = [\"joint limits\", \"manipulability\", \"vision and attitude\"]
transition = 2.0
";
    let text = edit(STACK, ACTION, &format!("{ACTION}\n{approach}"));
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
