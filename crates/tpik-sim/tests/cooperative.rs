//! Two I-AUVs carrying one pipe (`cooperative_transport`): the closed loop with each agent's
//! own controller, sensors and dynamic control, the policy over the simulated acoustic link.
//! The internal wrench is the one the payload's impulse joints transmit (rapier's impulses),
//! the arrival the pipe's true pose against its goal: nothing here reads the controllers'
//! own numbers.

mod common;

use tpik_sim::Scenario;
use tpik_sim::cooperative::{CoopRun, CooperativeSimulation};

fn run(overrides: &[(&str, toml::Value)]) -> CoopRun {
    let o: Vec<(String, toml::Value)> = overrides
        .iter()
        .map(|(k, v)| (k.to_string(), v.clone()))
        .collect();
    let scenario = Scenario::load("cooperative_transport", &o).expect("the scenario loads");
    CooperativeSimulation::new(scenario)
        .expect("the scenario builds")
        .run(None)
        .map_err(|(e, _)| e)
        .expect("the run completes")
}

fn current(x: f64, y: f64) -> toml::Value {
    toml::Value::Array(vec![x.into(), y.into(), 0.0.into()])
}

/// Joints kept this far from their limits (rad), torques this far below their efforts.
const MARGIN: f64 = 0.3;
const TORQUE: f64 = 0.8;

fn assert_safe(run: &CoopRun, what: &str) {
    let margin = run.min_joint_margin();
    assert!(
        margin > MARGIN,
        "{what}: a joint came {margin:.3} rad from its limit"
    );
    let torque = run.max_torque_ratio();
    assert!(
        torque < TORQUE,
        "{what}: a joint torque reached {torque:.2} of its effort"
    );
    let grip = run.samples.iter().map(|s| s.grip_error).fold(0.0, f64::max);
    assert!(
        grip < 1e-3,
        "{what}: the pipe's joints held within {grip:e} m"
    );
}

#[test]
fn the_pipe_arrives_for_four_seeds_in_currents_up_to_0_15() {
    let cases = [
        (0, current(0.1, 0.1)),
        (1, current(0.15, 0.0)),
        (2, current(0.0, -0.15)),
        (3, current(-0.1, 0.1)),
    ];
    for (seed, c) in cases {
        let what = format!("seed {seed}");
        let r = run(&[("seed", (seed as i64).into()), ("current.mean", c)]);
        let at = r
            .arrived_at
            .unwrap_or_else(|| panic!("{what}: the pipe never arrived"));
        let last = r.last().expect("samples");
        assert!(
            last.position_error < 0.03 && last.angle_error < 3f64.to_radians(),
            "{what}: {:.4} m, {:.4} rad at the end",
            last.position_error,
            last.angle_error
        );
        assert_safe(&r, &what);
        // a link at its defaults: 10 Hz, 10 % of the messages lost
        let lost = r.link.lost as f64 / r.link.sent as f64;
        assert!(
            lost > 0.05 && lost < 0.15,
            "{what}: {lost:.3} of the messages lost"
        );
        eprintln!(
            "{what}: arrived at {at:.1} s, {:.1} mm, {:.2}°, margin {:.3} rad, torque {:.2}, internal {:.2} N",
            last.position_error * 1e3,
            last.angle_error.to_degrees(),
            r.min_joint_margin(),
            r.max_torque_ratio(),
            r.internal_rms(0.0).0
        );
    }
}

#[test]
fn without_the_policy_the_agents_squeeze_the_pipe() {
    let with = run(&[]);
    let without = run(&[("cooperation.coordinated", false.into())]);
    let (f_with, f_without) = (with.internal_rms(0.0).0, without.internal_rms(0.0).0);
    eprintln!(
        "internal force RMS {f_with:.2} N with the policy, {f_without:.2} N without; \
         torque {:.2} vs {:.2}, margin {:.3} vs {:.3}",
        with.max_torque_ratio(),
        without.max_torque_ratio(),
        with.min_joint_margin(),
        without.min_joint_margin()
    );
    assert!(
        f_without > 4.0 * f_with,
        "internal force {f_with:.2} N with the policy, {f_without:.2} N without"
    );
    assert_safe(&with, "with the policy");
    // the control: the fast agent drags the slow one until a joint is at its effort
    assert!(without.max_torque_ratio() > 0.99);
}

#[test]
fn a_slow_lossy_link_is_slower_and_still_safe() {
    let nominal = run(&[]);
    let degraded = run(&[
        ("cooperation.link.rate", 2.0.into()),
        ("cooperation.link.latency", 1.0.into()),
        ("cooperation.link.drop", 0.3.into()),
        ("duration", 150.0.into()),
    ]);
    let (a, b) = (
        nominal.arrived_at.expect("nominal arrives"),
        degraded.arrived_at.expect("degraded arrives"),
    );
    eprintln!(
        "arrived at {a:.1} s (10 Hz, 0.2 s, 10 %) and {b:.1} s (2 Hz, 1 s, 30 %); internal {:.2} and {:.2} N",
        nominal.internal_rms(0.0).0,
        degraded.internal_rms(0.0).0
    );
    assert!(b > a, "the degraded link is slower");
    let last = degraded.last().expect("samples");
    assert!(last.position_error < 0.03 && last.angle_error < 3f64.to_radians());
    assert_safe(&degraded, "degraded link");
    let lost = degraded.link.lost as f64 / degraded.link.sent as f64;
    assert!(lost > 0.2 && lost < 0.4, "{lost:.3} of the messages lost");
}

#[test]
fn a_peer_gone_silent_makes_both_hold() {
    let r = run(&[
        ("cooperation.link.silent_after", 30.0.into()),
        ("duration", 60.0.into()),
    ]);
    assert!(r.arrived_at.is_none(), "the pipe stops short of its goal");
    let held: Vec<_> = r.samples.iter().filter(|s| s.time > 36.0).collect();
    for s in &held {
        for a in &s.agents {
            assert_eq!(a.hold, 0.0, "held at {:.2} s", s.time);
            assert_eq!(a.cooperative.norm(), 0.0);
        }
    }
    // moving before the silence, and the ramp to the hold without a jump
    let before = r.samples.iter().find(|s| s.time >= 29.0).expect("samples");
    assert!(before.agents[0].cooperative.norm() > 0.01);
    let steps = r
        .samples
        .windows(2)
        .map(|w| (w[1].agents[0].cooperative - w[0].agents[0].cooperative).norm())
        .fold(0.0, f64::max);
    assert!(
        steps < 2e-3,
        "the cooperative velocity changed by {steps:e} in a step"
    );
    // held: the pipe drifts no faster than the current makes it (mm/s)
    let (first, last) = (held.first().expect("held"), held.last().expect("held"));
    let drift = (last.object_pose.translation.vector - first.object_pose.translation.vector).norm()
        / (last.time - first.time);
    eprintln!("held from 36 s: the pipe drifts at {:.1} mm/s", drift * 1e3);
    assert!(drift < 0.01, "drift {drift} m/s");
    assert_safe(&r, "silent peer");
}

#[test]
fn the_second_agent_needs_its_own_start_and_a_payload() {
    let bad = Scenario::load(
        "cooperative_transport",
        &[(
            "cooperation.start.q".into(),
            toml::Value::Array(vec![0.0.into()]),
        )],
    );
    let e = bad.expect_err("one joint position");
    assert!(e.to_string().contains("cooperation.start.q"), "{e}");
    let bad = Scenario::load(
        "cooperative_transport",
        &[("cooperation.link.drop".into(), 1.0.into())],
    );
    assert!(bad.expect_err("drop 1").to_string().contains("link.drop"));
    let bad = Scenario::load(
        "cooperative_transport",
        &[("cooperation.policy.hold_time".into(), 0.0.into())],
    );
    assert!(bad.expect_err("hold 0").to_string().contains("hold_time"));
    let s = Scenario::load(
        "cooperative_transport",
        &[(
            "cooperation.object_level".into(),
            toml::Value::String("nowhere".into()),
        )],
    )
    .expect("loads");
    let e = CooperativeSimulation::new(s).err().expect("no such level");
    assert!(e.to_string().contains("nowhere"), "{e}");
}

#[test]
fn the_log_holds_both_robots_the_pipe_the_link_and_each_agents_cooperation() {
    let scenario =
        Scenario::load("cooperative_transport", &[("duration".into(), 4.0.into())]).expect("loads");
    let path = std::env::temp_dir().join(format!("tpik-coop-{}.mcap", std::process::id()));
    let run = CooperativeSimulation::new(scenario)
        .expect("builds")
        .run(Some(&path))
        .map_err(|(e, _)| e)
        .expect("runs");
    let bytes = std::fs::read(&path).expect("the log");
    std::fs::remove_file(&path).ok();
    let mut topics = std::collections::BTreeMap::<String, Vec<(u64, serde_json::Value)>>::new();
    for m in mcap::MessageStream::new(&bytes).expect("an MCAP stream") {
        let m = m.expect("a message");
        let schema = m.channel.schema.as_ref().expect("a schema");
        let json = common::decode(&schema.name, &schema.data, &m.data);
        topics
            .entry(m.channel.topic.clone())
            .or_default()
            .push((m.log_time, json));
    }
    for t in [
        "/tf",
        "/scene",
        "/tpik/a/activations",
        "/tpik/b/activations",
        "/tpik/a/q",
        "/tpik/b/torques",
        "/tpik/a/cooperation",
        "/tpik/b/cooperation",
        "/tpik/object",
        "/tpik/link",
    ] {
        assert!(topics.contains_key(t), "no {t} in {:?}", topics.keys());
    }
    // both robots' frames and the pipe on /tf
    let tf = &topics["/tf"][0].1;
    let frames: Vec<&str> = tf["transforms"]
        .as_array()
        .expect("transforms")
        .iter()
        .map(|t| t["child_frame_id"].as_str().expect("a frame id"))
        .collect();
    assert!(
        frames.contains(&"a/vehicle") && frames.contains(&"b/vehicle"),
        "{frames:?}"
    );
    assert!(frames.contains(&"payload"), "{frames:?}");
    // each agent's hold and cooperative velocity, as the run has them, bit for bit
    for (k, a) in ["a", "b"].iter().enumerate() {
        let logged = &topics[&format!("/tpik/{a}/cooperation")];
        assert_eq!(logged.len(), run.samples.len());
        for ((_, json), s) in logged.iter().zip(&run.samples) {
            let agent = &s.agents[k];
            assert_eq!(json["hold"].as_f64(), Some(agent.hold));
            assert_eq!(json["cooperative_vy"].as_f64(), Some(agent.cooperative[1]));
        }
    }
    // the link's messages: sent by one agent, delivered to the other, aged by the latency
    let link = &topics["/tpik/link"];
    assert!(link.len() > 40, "{} messages delivered in 4 s", link.len());
    for (_, m) in link {
        let age = m["age"].as_f64().expect("an age");
        assert!(
            (0.0..0.5).contains(&age),
            "a message {age} s old on arrival"
        );
        assert!(m["to"].as_f64() == Some(0.0) || m["to"].as_f64() == Some(1.0));
    }
    // docs/foxglove/tpik_coop.json plots fields the log has, and follows a frame it moves
    let layout: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(
            std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("../../docs/foxglove/tpik_coop.json"),
        )
        .expect("the layout"),
    )
    .expect("JSON");
    let panels = layout["configById"].as_object().expect("panels");
    let mut plotted = 0;
    for panel in panels.values() {
        for p in panel["paths"].as_array().into_iter().flatten() {
            let path = p["value"].as_str().expect("a path");
            let (topic, field) = path.rsplit_once('.').expect("topic.field");
            let first = &topics
                .get(topic)
                .unwrap_or_else(|| panic!("{path}: no {topic}"))[0]
                .1;
            assert!(first.get(field).is_some(), "{path}: no {field} in {first}");
            plotted += 1;
        }
    }
    assert!(plotted >= 20, "{plotted} series plotted");
    let followed = layout["configById"]["3D!scene"]["followTf"].as_str();
    assert!(frames.contains(&followed.expect("a frame")), "{followed:?}");
}
