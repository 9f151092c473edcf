//! Bad URDFs give errors that name the file, the element and the field.

use tpik::core::model::urdf::{self, UrdfError};

fn robot(body: &str) -> String {
    format!(
        r#"<?xml version="1.0"?>
<robot name="bad">
  <link name="vehicle"/>
  <link name="a"/>
  <link name="b"/>
  {body}
</robot>"#
    )
}

const GOOD_A: &str = r#"<joint name="ja" type="revolute"><parent link="vehicle"/><child link="a"/>
    <origin xyz="0 0 0.1" rpy="0 0 0"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" velocity="1" effort="1"/></joint>"#;

fn load(body: &str) -> UrdfError {
    urdf::parse::<f64, 8, 8>(&robot(body), "bad.urdf").unwrap_err()
}

fn revolute(name: &str, parent: &str, child: &str, extra: &str) -> String {
    format!(
        r#"<joint name="{name}" type="revolute"><parent link="{parent}"/><child link="{child}"/>
    <origin xyz="0 0 0.1" rpy="0 0 0"/><axis xyz="0 1 0"/><limit lower="-1" upper="1" velocity="1" effort="1"/>{extra}</joint>"#
    )
}

#[test]
fn a_good_model_loads() {
    let body = format!("{GOOD_A}{}", revolute("jb", "a", "b", ""));
    let (model, names) = urdf::parse::<f64, 8, 8>(&robot(&body), "good.urdf").unwrap();
    assert_eq!(model.frame_count(), 3);
    assert_eq!(names.joints, ["ja", "jb"]);
    assert_eq!(names.frame("b"), Some(2));
}

#[test]
fn missing_parent() {
    let e = load(&format!("{GOOD_A}{}", revolute("jb", "nowhere", "b", "")));
    assert_eq!(
        (e.file.as_str(), e.element.as_str(), e.field.as_str()),
        ("bad.urdf", "joint \"jb\"", "parent")
    );
    assert!(
        e.to_string().contains("link \"nowhere\" is not defined"),
        "{e}"
    );
}

#[test]
fn cycles() {
    // a and b are each other's parent: unreachable from the vehicle
    let e = load(&format!(
        "{}{}",
        revolute("j1", "a", "b", ""),
        revolute("j2", "b", "a", "")
    ));
    assert_eq!(e.element, "robot");
    assert!(e.to_string().contains("cycle"), "{e}");
    // a link with two parents
    let e = load(&format!(
        "{GOOD_A}{}{}",
        revolute("jb", "a", "b", ""),
        revolute("jc", "vehicle", "b", "")
    ));
    assert_eq!(
        (e.element.as_str(), e.field.as_str()),
        ("joint \"jc\"", "child")
    );
    assert!(
        e.to_string()
            .contains("already has a parent through joint \"jb\""),
        "{e}"
    );
}

#[test]
fn unknown_joint_type() {
    let body = GOOD_A.replace("type=\"revolute\"", "type=\"helical\"");
    let e = load(&format!("{body}{}", revolute("jb", "a", "b", "")));
    assert_eq!(
        (e.file.as_str(), e.element.as_str(), e.field.as_str()),
        ("bad.urdf", "joint \"ja\"", "type")
    );
    assert!(
        e.to_string().contains("unknown joint type \"helical\""),
        "{e}"
    );
}

#[test]
fn non_finite_numbers() {
    let body = format!(
        "{GOOD_A}{}",
        revolute("jb", "a", "b", "").replace("xyz=\"0 0 0.1\"", "xyz=\"0 NaN 0.1\"")
    );
    let e = load(&body);
    assert_eq!(
        (e.element.as_str(), e.field.as_str()),
        ("joint \"jb\"", "origin.xyz")
    );
    let body = format!(
        "{GOOD_A}{}",
        revolute("jb", "a", "b", "").replace("upper=\"1\"", "upper=\"inf\"")
    );
    let e = load(&body);
    assert_eq!(
        (e.element.as_str(), e.field.as_str()),
        ("joint \"jb\"", "limit")
    );
}

#[test]
fn floating_joint_inside_an_arm() {
    let float = r#"<joint name="jf" type="floating"><parent link="a"/><child link="b"/></joint>"#;
    let e = urdf::parse::<f64, 7, 8>(&robot(&format!("{GOOD_A}{float}")), "bad.urdf").unwrap_err();
    assert_eq!(
        (e.element.as_str(), e.field.as_str()),
        ("joint \"jf\"", "type")
    );
    assert!(e.to_string().contains("only floating body"), "{e}");
}

#[test]
fn more_joints_than_the_model_holds() {
    let body = format!("{GOOD_A}{}", revolute("jb", "a", "b", ""));
    let e = urdf::parse::<f64, 7, 8>(&robot(&body), "bad.urdf").unwrap_err();
    assert_eq!(
        (e.element.as_str(), e.field.as_str()),
        ("robot \"bad\"", "joint")
    );
    assert!(
        e.to_string()
            .contains("2 actuated joints, but the model type holds N - 6 = 1"),
        "{e}"
    );
    // and more links than frames
    let e = urdf::parse::<f64, 8, 2>(&robot(&body), "bad.urdf").unwrap_err();
    assert!(
        e.to_string()
            .contains("3 links, more than the model's 2 frames"),
        "{e}"
    );
}

#[test]
fn a_missing_file_is_named() {
    let e = urdf::load::<f64, 8, 8>("no/such.urdf").unwrap_err();
    assert_eq!(e.file, "no/such.urdf");
}
