//! Bad stack files and bad states: errors that name the file, element and field, never a panic.

use std::path::Path;

use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use tpik::core::config;
use tpik::core::controller::Input;
use tpik::core::model::urdf;
use tpik::kinematic::{DOF, FRAMES, controller};

const STACK: &str = include_str!("../config/trident.toml");

fn build(text: &str) -> Result<(), config::ConfigError> {
    let (model, names) = urdf::load::<f64, DOF, FRAMES>("urdf/trident.urdf").unwrap();
    let cfg = config::parse(text, "stack.toml")?;
    cfg.build::<f64, DOF, FRAMES, 12, 16>(model, &names, "stack.toml")
        .map(|_| ())
}

#[test]
fn the_shipped_stack_builds() {
    build(STACK).unwrap();
}

#[test]
fn an_unknown_task_is_named() {
    let e = build(&STACK.replace("type = \"tilt\"", "type = \"tilted\"")).unwrap_err();
    assert_eq!(e.file, "stack.toml");
    assert!(e.element.starts_with("line "), "{e}");
    assert!(e.message.contains("tilted"), "{e}");
}

#[test]
fn a_missing_field_is_named() {
    let text = STACK.replacen("band = 0.15\n", "", 1);
    let e = build(&text).unwrap_err();
    assert!(e.message.contains("missing field `band`"), "{e}");
    assert!(e.element.starts_with("line "), "{e}");
}

#[test]
fn an_unknown_field_is_named() {
    let e = build(&STACK.replacen("gain = 1.0", "gian = 1.0", 1)).unwrap_err();
    assert!(e.message.contains("unknown field `gian`"), "{e}");
}

#[test]
fn a_band_of_zero_width_is_named() {
    let e = build(&STACK.replacen("band = 0.01", "band = 0.0", 1)).unwrap_err();
    assert_eq!(
        e.element,
        "level 2 (\"manipulability\"), task 1 (manipulability)"
    );
    assert_eq!(e.field, "band");
    assert!(e.to_string().contains("positive band width"), "{e}");
}

#[test]
fn an_unknown_frame_is_named() {
    let e = build(&STACK.replacen("camera = \"camera\"", "camera = \"webcam\"", 1)).unwrap_err();
    assert_eq!(
        e.element,
        "level 3 (\"vision and attitude\"), task 1 (camera_centering)"
    );
    assert_eq!(e.field, "camera");
    assert!(e.message.contains("no link \"webcam\""), "{e}");
}

#[test]
fn overlapping_bands_are_named() {
    let e = build(&STACK.replacen("min = 0.6", "min = 2.3", 1)).unwrap_err();
    assert_eq!(
        e.element,
        "level 3 (\"vision and attitude\"), task 3 (altitude)"
    );
    assert_eq!(e.field, "max");
}

#[test]
fn bad_states_give_typed_errors_or_push_back() {
    let (mut c, _) = controller(
        Path::new("urdf/trident.urdf"),
        Path::new("config/trident.toml"),
    )
    .unwrap();
    let q = [0.0, 0.5, 0.0, 1.2, 0.0, -0.6, 0.0];
    let object = Isometry3::translation(1.0, 0.0, -2.0);
    let vehicle = Isometry3::identity();
    let input = |q: &'static [f64], vehicle: Isometry3<f64>, object: Isometry3<f64>| Input {
        q,
        vehicle,
        object,
        vehicle_velocity: None,
        time: 0.0,
    };
    // a NaN pose: an error naming the argument
    let nan = Isometry3::from_parts(
        Translation3::new(f64::NAN, 0.0, 0.0),
        UnitQuaternion::identity(),
    );
    let e = c
        .step(&input(&[0.0, 0.5, 0.0, 1.2, 0.0, -0.6, 0.0], nan, object))
        .unwrap_err();
    assert!(e.to_string().contains("vehicle"), "{e}");
    assert!(
        c.step(&input(&[0.0, 0.5, 0.0, 1.2, 0.0, -0.6, 0.0], vehicle, nan))
            .is_err()
    );
    assert!(
        c.step(&input(&[0.0, 0.5], vehicle, object))
            .unwrap_err()
            .to_string()
            .contains("`q` has 2 entries")
    );
    // q beyond a limit: the documented safe output drives it back inside
    let beyond = [0.0, 0.5, 0.0, 2.5, 0.0, -0.6, 0.0]; // the elbow's upper limit is 2.3
    let out = c
        .step(&input(Box::leak(Box::new(beyond)), vehicle, object))
        .unwrap();
    assert!(out.y[3] < 0.0, "elbow rate {}", out.y[3]);
    let ok = c
        .step(&input(Box::leak(Box::new(q)), vehicle, object))
        .unwrap();
    assert!(ok.y.iter().all(|v| v.is_finite()));
}
