//! The built-in scenarios, end to end: the grasp over many seeds and currents, ten minutes of
//! station keeping, and what bad input and a diverging simulation give.

use tpik_sim::{Run, Scenario, SimError, Simulation};

fn value(v: f64) -> toml::Value {
    toml::Value::Float(v)
}

fn run(name: &str, overrides: &[(String, toml::Value)]) -> Result<Run, SimError> {
    let sim = Simulation::new(Scenario::load(name, overrides)?)?;
    sim.run(None, &mut |_| {}).map_err(|(e, _)| e)
}

/// The joint-limit margin the stacks keep in closed loop (their bands are 0.15 rad; the
/// missions' worst measured margin is 0.032 rad): what a broken limit task could not keep,
/// since without it the joints reach their stops
/// (`without_the_joint_limit_task_a_joint_reaches_its_stop`).
const MARGIN: f64 = 0.02;

/// A current of magnitude up to `max` in a direction set by the seed.
fn current(seed: u64, max: f64) -> [f64; 3] {
    let a = seed as f64 * 2.399_963; // golden angle: directions spread round the circle
    let m = max * (0.25 + 0.75 * ((seed * 37 % 50) as f64 / 49.0));
    [m * a.cos(), m * a.sin(), 0.0]
}

#[test]
fn the_grasp_succeeds_for_fifty_seeds_in_currents_up_to_0_2_m_s() {
    let seeds: Vec<u64> = (0..50).collect();
    let results: Vec<(u64, [f64; 3], Result<Run, String>)> = std::thread::scope(|s| {
        let handles: Vec<_> = seeds
            .chunks(25)
            .map(|chunk| {
                s.spawn(move || {
                    chunk
                        .iter()
                        .map(|&seed| {
                            let c = current(seed, 0.2);
                            let overrides = vec![
                                ("seed".to_string(), toml::Value::Integer(seed as i64)),
                                (
                                    "current.mean".to_string(),
                                    toml::Value::Array(c.iter().map(|v| value(*v)).collect()),
                                ),
                            ];
                            (
                                seed,
                                c,
                                run("trident", &overrides).map_err(|e| e.to_string()),
                            )
                        })
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().unwrap())
            .collect()
    });
    let mut worst_margin = f64::INFINITY;
    let mut worst_mu = f64::INFINITY;
    let mut slowest: f64 = 0.0;
    for (seed, c, r) in &results {
        let run = r.as_ref().unwrap_or_else(|e| panic!("seed {seed}: {e}"));
        let s = &run.summary;
        assert!(
            s.success,
            "seed {seed}, current {c:?}: not grasped (final error {:.3} m)",
            s.final_error
        );
        assert!(
            s.final_error <= 0.02,
            "seed {seed}: final error {}",
            s.final_error
        );
        // the plant's joints stop at their limits: a margin >= 0 holds with any controller,
        // so the joint-limit task is judged by the margin it keeps (0.0336 rad measured)
        assert!(
            s.min_joint_margin >= MARGIN,
            "seed {seed}: a joint came within {} rad of its limit",
            s.min_joint_margin
        );
        let bound = run.manipulability_bound.unwrap();
        assert!(
            s.min_manipulability >= bound,
            "seed {seed}: μ {} below {bound}",
            s.min_manipulability
        );
        // the vision noise is there: estimates arrive at 2 Hz
        let updates = run.samples.iter().filter(|s| s.vision_update).count();
        assert!(
            updates as f64 >= 1.5 * run.simulated,
            "seed {seed}: {updates} vision updates"
        );
        worst_margin = worst_margin.min(s.min_joint_margin);
        worst_mu = worst_mu.min(s.min_manipulability);
        slowest = slowest.max(s.grasped_at.unwrap());
    }
    println!(
        "50 seeds: worst joint margin {worst_margin:.4}, lowest μ {worst_mu:.4}, slowest grasp {slowest:.1} s"
    );
}

#[test]
fn station_keeping_holds_the_hand_within_2_cm_rms_for_ten_minutes() {
    let cases = [
        (0, [0.1, 0.0, 0.0]),
        (1, [0.0, 0.2, 0.0]),
        (2, [-0.21, 0.21, 0.0]),
    ];
    let results: Vec<_> = std::thread::scope(|s| {
        let handles: Vec<_> = cases
            .iter()
            .map(|(seed, c)| {
                s.spawn(move || {
                    let overrides = vec![
                        ("seed".to_string(), toml::Value::Integer(*seed)),
                        (
                            "current.mean".to_string(),
                            toml::Value::Array(c.iter().map(|v| value(*v)).collect()),
                        ),
                    ];
                    (
                        *c,
                        run("station_keeping", &overrides).map_err(|e| e.to_string()),
                    )
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    for (c, r) in results {
        let run = r.unwrap();
        let s = &run.summary;
        assert!(
            (run.simulated - 630.0).abs() < 1e-6,
            "ran {} s",
            run.simulated
        );
        assert!(s.rms_error <= 0.02, "current {c:?}: RMS {} m", s.rms_error);
        assert!(s.success);
        assert!(
            s.min_joint_margin >= MARGIN,
            "margin {}",
            s.min_joint_margin
        );
        println!(
            "current {c:?}: RMS hand error {:.4} m, RTF {:.0}",
            s.rms_error, s.real_time_factor
        );
    }
}

#[test]
fn without_the_joint_limit_task_a_joint_reaches_its_stop() {
    // the control of the margin asserted above: the same missions with the joint-limit
    // level taken out of the stack drive a joint onto its hard stop
    let stack = include_str!("../../../config/trident.toml");
    let start = stack.find("# (1) joint limits").unwrap();
    let end = stack.find("# (2) manipulability").unwrap();
    let text = format!("{}{}", &stack[..start], &stack[end..]);
    assert!(!text.contains("type = \"joint_limits\""));
    let path = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("trident_no_limits.toml");
    std::fs::write(&path, text).unwrap();
    let stack = (
        "stack".to_string(),
        toml::Value::String(path.display().to_string()),
    );
    let mut worst = f64::INFINITY;
    for seed in 0..2 {
        let overrides = vec![
            ("seed".to_string(), toml::Value::Integer(seed)),
            ("duration".to_string(), value(20.0)),
            stack.clone(),
        ];
        // the shipped scenario file, its paths relative to the repository's scenarios/
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios");
        let text = include_str!("../../../scenarios/trident.toml");
        let scenario = Scenario::parse(text, "trident.toml", Some(dir), &overrides).unwrap();
        let run = Simulation::new(scenario)
            .unwrap()
            .run(None, &mut |_| {})
            .map_err(|(e, _)| e)
            .unwrap();
        let s = &run.summary;
        println!(
            "without the joint-limit task, seed {seed}: margin {:.4} rad, joint {}",
            s.min_joint_margin,
            run.joint_names[stopped(&run)]
        );
        worst = worst.min(s.min_joint_margin);
    }
    assert!(
        worst < 0.005,
        "the joints kept {worst} rad from their limits"
    );
}

/// The joint nearest its limit over a run.
fn stopped(run: &Run) -> usize {
    let margin = |j: usize| {
        run.samples
            .iter()
            .map(|s| (s.q[j] - run.limits[j].0).min(run.limits[j].1 - s.q[j]))
            .fold(f64::INFINITY, f64::min)
    };
    (0..run.joint_names.len())
        .min_by(|&a, &b| margin(a).total_cmp(&margin(b)))
        .unwrap()
}

#[test]
fn unknown_fields_and_bad_values_are_named() {
    let e = Scenario::load("trident", &[("curent.mean".into(), value(0.1))])
        .unwrap_err()
        .to_string();
    assert!(e.contains("curent"), "{e}");
    let e = Scenario::load("trident", &[("vision.noise".into(), value(0.1))])
        .unwrap_err()
        .to_string();
    assert!(e.contains("noise"), "{e}");
    let e = Scenario::load("trident", &[("duration".into(), value(-1.0))])
        .unwrap_err()
        .to_string();
    assert!(e.contains("duration"), "{e}");
    let e = Scenario::load("trident", &[("rates.kcl".into(), value(5000.0))])
        .unwrap_err()
        .to_string();
    assert!(e.contains("rates.kcl"), "{e}");
    let e = Scenario::load("tridnet", &[]).unwrap_err().to_string();
    assert!(e.contains("tridnet") && e.contains("trident"), "{e}");
    let q = toml::Value::Array(vec![value(0.0); 3]);
    let e = Simulation::new(Scenario::load("trident", &[("start.q".into(), q)]).unwrap())
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("start.q") && e.contains("7"), "{e}");
    let e = Simulation::new(
        Scenario::load(
            "trident",
            &[("vision.camera".into(), toml::Value::String("eye".into()))],
        )
        .unwrap(),
    )
    .err()
    .unwrap()
    .to_string();
    assert!(e.contains("eye") && e.contains("vision.camera"), "{e}");
}

#[test]
fn a_diverging_simulation_is_an_error_naming_it_and_its_partial_log_is_valid() {
    let dir = std::env::temp_dir().join(format!("tpik-diverge-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("diverged.mcap");
    // a current of 1e300 m/s: the drag on the vehicle is not a number
    let overrides = vec![(
        "current.mean".to_string(),
        toml::Value::Array(vec![value(1e300), value(0.0), value(0.0)]),
    )];
    let sim = Simulation::new(Scenario::load("trident", &overrides).unwrap()).unwrap();
    let Err((e, partial)) = sim.run(Some(&path), &mut |_| {}) else {
        panic!("a current of 1e300 m/s must make the simulation diverge");
    };
    assert!(matches!(e, SimError::Diverged { .. }), "{e}");
    let message = e.to_string();
    assert!(
        message.contains("diverged") && message.contains("body \"vehicle\""),
        "{message}"
    );
    assert_eq!(
        partial.samples.len(),
        1,
        "the sample before the failing step is kept"
    );
    assert!(
        partial
            .samples
            .iter()
            .all(|s| s.q.iter().all(|q| q.is_finite()))
    );
    let bytes = std::fs::read(&path).unwrap();
    let magic = b"\x89MCAP0\r\n";
    assert!(
        bytes.starts_with(magic) && bytes.ends_with(magic),
        "a complete MCAP file"
    );
    let summary = mcap::Summary::read(&bytes).unwrap().expect("a summary");
    // the scene and the sample before the failing step; no frame yet (the first step failed)
    // and the SDK writes a channel with its first message
    let topics: Vec<&str> = summary
        .channels
        .values()
        .map(|c| c.topic.as_str())
        .collect();
    for topic in ["/scene", "/tpik/activations", "/tpik/q", "/tpik/thrusts"] {
        assert!(topics.contains(&topic), "{topic} not in {topics:?}");
    }
    assert_eq!(summary.stats.as_ref().map(|s| s.message_count), Some(12));
}
