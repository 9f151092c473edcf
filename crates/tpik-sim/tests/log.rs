//! The MCAP log: written, read back with the mcap crate's reader and decoded by reflection from
//! the protobuf schemas it carries, and its refusals.

mod common;

use std::collections::BTreeMap;
use std::path::PathBuf;

use foxglove::Encode;
use foxglove::schemas::{FrameTransforms, SceneUpdate};
use mcap::{MessageStream, Summary};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use serde_json::Value;
use tpik_sim::log::{
    Body, Geometry, Log, LogError, SCENE_TOPIC, Scene, SeriesGroup, TF_TOPIC, Visual, WORLD_FRAME,
};

fn path(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(name)
}

fn iso(x: f64, y: f64, z: f64, roll: f64, pitch: f64, yaw: f64) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(x, y, z),
        UnitQuaternion::from_euler_angles(roll, pitch, yaw),
    )
}

/// Three bodies: a box and a sphere, a cylinder, a sphere; two series groups.
fn scene() -> Scene {
    let visual = |geometry, origin, color| Visual {
        geometry,
        origin,
        color,
    };
    Scene {
        bodies: vec![
            Body {
                frame: "vehicle".into(),
                visuals: vec![
                    visual(
                        Geometry::Box {
                            size: Vector3::new(1.5, 1.0, 0.6),
                        },
                        Isometry3::identity(),
                        [1.0, 0.8, 0.0, 1.0],
                    ),
                    visual(
                        Geometry::Sphere { radius: 0.1 },
                        iso(0.7, 0.0, 0.2, 0.0, 0.0, 0.0),
                        [0.2, 0.2, 0.2, 0.5],
                    ),
                ],
            },
            Body {
                frame: "link1".into(),
                visuals: vec![visual(
                    Geometry::Cylinder {
                        radius: 0.05,
                        length: 0.4,
                    },
                    iso(0.0, 0.0, 0.2, 0.0, 1.2, 0.3),
                    [0.5, 0.5, 0.5, 1.0],
                )],
            },
            Body {
                frame: "object".into(),
                visuals: vec![visual(
                    Geometry::Sphere { radius: 0.15 },
                    Isometry3::identity(),
                    [0.0, 0.0, 1.0, 1.0],
                )],
            },
        ],
        series: vec![
            SeriesGroup {
                topic: "/tpik/activations".into(),
                schema: "tpik.Activations".into(),
                fields: vec![
                    "joint_limits".into(),
                    "manipulability".into(),
                    "grasp".into(),
                ],
                ..Default::default()
            },
            SeriesGroup {
                topic: "/tpik/manipulability".into(),
                schema: "tpik.Manipulability".into(),
                fields: vec!["mu".into()],
                ..Default::default()
            },
        ],
    }
}

fn poses(k: usize) -> Vec<Isometry3<f64>> {
    let t = k as f64 * 0.01;
    (0..3)
        .map(|b| {
            let b = b as f64;
            iso(
                t.sin() + b,
                -0.3 * t + 1e-7 * b,
                1.0 / 3.0 + b * t,
                0.1 * t,
                -0.2 * b,
                t * t,
            )
        })
        .collect()
}

fn activations(k: usize) -> Vec<f64> {
    let t = k as f64 * 0.01;
    vec![t / 3.0, (-t).exp(), 1.0 - t]
}

/// A message read back: topic, log time (ns), sequence and JSON.
struct Read {
    topic: String,
    log_time: u64,
    sequence: u32,
    json: Value,
}

/// The summary and every message of a finished file, checking each channel's encodings.
fn read(path: &std::path::Path) -> (Summary, Vec<Read>) {
    let bytes = std::fs::read(path).expect("log file");
    let summary = Summary::read(&bytes)
        .expect("summary readable")
        .expect("file has a summary: it was finished");
    let messages = MessageStream::new(&bytes)
        .expect("MCAP stream")
        .map(|m| {
            let m = m.expect("message readable");
            let schema = m.channel.schema.as_ref().expect("channel has a schema");
            assert_eq!(schema.encoding, "protobuf", "{}", m.channel.topic);
            assert_eq!(
                m.channel.message_encoding, "protobuf",
                "{}",
                m.channel.topic
            );
            let json = common::decode(&schema.name, &schema.data, &m.data);
            Read {
                topic: m.channel.topic.clone(),
                log_time: m.log_time,
                sequence: m.sequence,
                json,
            }
        })
        .collect();
    (summary, messages)
}

fn on<'a>(messages: &'a [Read], topic: &str) -> Vec<&'a Read> {
    messages.iter().filter(|m| m.topic == topic).collect()
}

/// The summary's message count of each topic.
fn counts(summary: &Summary) -> BTreeMap<String, u64> {
    let stats = summary.stats.as_ref().expect("statistics");
    stats
        .channel_message_counts
        .iter()
        .map(|(id, n)| (summary.channels[id].topic.clone(), *n))
        .collect()
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("{v} is not a number"))
}

fn assert_time(json: &Value, nanos: u64) {
    assert_eq!(json["sec"].as_u64(), Some(nanos / 1_000_000_000), "{json}");
    assert_eq!(json["nsec"].as_u64(), Some(nanos % 1_000_000_000), "{json}");
}

fn assert_pose(json: &Value, pose: &Isometry3<f64>, position: &str, orientation: &str) {
    let p = &pose.translation.vector;
    let q = &pose.rotation.coords;
    for (i, axis) in ["x", "y", "z"].iter().enumerate() {
        assert!((f(&json[position][axis]) - p[i]).abs() <= 1e-12, "{json}");
    }
    for (i, axis) in ["x", "y", "z", "w"].iter().enumerate() {
        assert!(
            (f(&json[orientation][axis]) - q[i]).abs() <= 1e-12,
            "{json}"
        );
    }
}

fn assert_vec3(json: &Value, v: [f64; 3]) {
    let got = [f(&json["x"]), f(&json["y"]), f(&json["z"])];
    assert_eq!(got, v, "{json}");
}

#[test]
fn a_log_reads_back_as_written() {
    let scene = scene();
    let file = path("round_trip.mcap");
    let mut log = Log::create(&file, &scene).expect("log created");
    let topics: Vec<(String, String)> = [
        (TF_TOPIC, "foxglove.FrameTransforms"),
        (SCENE_TOPIC, "foxglove.SceneUpdate"),
        ("/tpik/activations", "tpik.Activations"),
        ("/tpik/manipulability", "tpik.Manipulability"),
    ]
    .iter()
    .map(|(t, s)| (t.to_string(), s.to_string()))
    .collect();
    assert_eq!(log.topics(), topics);
    for k in 0..100 {
        let t = k as f64 * 0.01;
        log.frame(t, &poses(k)).expect("frame");
        log.series(0, t, &activations(k)).expect("activations");
        if k % 2 == 0 {
            log.series(1, t, &[0.02 + t]).expect("manipulability");
        }
    }
    log.finish().expect("finished");

    let (summary, messages) = read(&file);
    let expected: BTreeMap<String, u64> = [
        (TF_TOPIC, 100),
        (SCENE_TOPIC, 1),
        ("/tpik/activations", 100),
        ("/tpik/manipulability", 50),
    ]
    .iter()
    .map(|(t, n)| (t.to_string(), *n))
    .collect();
    assert_eq!(counts(&summary), expected);
    assert_eq!(messages.len(), 251);
    assert_eq!(
        summary.stats.as_ref().map(|s| s.message_end_time),
        Some(990_000_000)
    );

    // Every channel's schema: its name, encoding and data, the well-known ones as the SDK has
    // them and the series' naming their fields in order.
    let mut schemas = BTreeMap::new();
    for channel in summary.channels.values() {
        let schema = channel.schema.as_ref().expect("schema");
        assert_eq!(schema.encoding, "protobuf");
        assert_eq!(channel.message_encoding, "protobuf");
        schemas.insert(
            channel.topic.clone(),
            (schema.name.clone(), schema.data.to_vec()),
        );
    }
    let names: Vec<(String, String)> = schemas
        .iter()
        .map(|(t, (n, _))| (t.clone(), n.clone()))
        .collect();
    let mut sorted = topics.clone();
    sorted.sort();
    assert_eq!(names, sorted);
    let known = |s: Option<foxglove::Schema>| s.expect("a schema").data.to_vec();
    assert_eq!(schemas[TF_TOPIC].1, known(FrameTransforms::get_schema()));
    assert_eq!(schemas[SCENE_TOPIC].1, known(SceneUpdate::get_schema()));
    let pool = prost_reflect::DescriptorPool::decode(&*schemas["/tpik/activations"].1)
        .expect("a FileDescriptorSet");
    let message = pool
        .get_message_by_name("tpik.Activations")
        .expect("tpik.Activations");
    let fields: Vec<(String, u32, String)> = message
        .fields()
        .map(|f| (f.name().to_owned(), f.number(), format!("{:?}", f.kind())))
        .collect();
    assert_eq!(fields[0].0, "timestamp");
    assert!(
        fields[0].2.contains("google.protobuf.Timestamp"),
        "{fields:?}"
    );
    let doubles: Vec<(&str, u32)> = fields[1..]
        .iter()
        .map(|(n, k, kind)| {
            assert_eq!(kind, "double");
            (n.as_str(), *k)
        })
        .collect();
    assert_eq!(
        doubles,
        [("joint_limits", 2), ("manipulability", 3), ("grasp", 4)]
    );

    // The poses, at the times given.
    let tf = on(&messages, TF_TOPIC);
    for (k, m) in tf.iter().enumerate() {
        let nanos = k as u64 * 10_000_000;
        // the SDK numbers each channel's messages from 1
        assert_eq!((m.log_time, m.sequence), (nanos, k as u32 + 1));
        let transforms = m.json["transforms"].as_array().expect("transforms");
        assert_eq!(transforms.len(), 3);
        for ((tr, body), pose) in transforms.iter().zip(&scene.bodies).zip(&poses(k)) {
            assert_time(&tr["timestamp"], nanos);
            assert_eq!(tr["parent_frame_id"], WORLD_FRAME);
            assert_eq!(tr["child_frame_id"], body.frame.as_str());
            assert_pose(tr, pose, "translation", "rotation");
        }
    }

    // The series values.
    let act = on(&messages, "/tpik/activations");
    for (k, m) in act.iter().enumerate() {
        assert_eq!(m.log_time, k as u64 * 10_000_000);
        assert_time(&m.json["timestamp"], m.log_time);
        let fields = ["joint_limits", "manipulability", "grasp"];
        let got: Vec<f64> = fields.iter().map(|n| f(&m.json[n])).collect();
        assert_eq!(got, activations(k));
        assert_eq!(m.json.as_object().map(|o| o.len()), Some(4));
    }
    let mu = on(&messages, "/tpik/manipulability");
    for (i, m) in mu.iter().enumerate() {
        let k = 2 * i;
        assert_eq!(m.log_time, k as u64 * 10_000_000);
        assert_eq!(f(&m.json["mu"]), 0.02 + k as f64 * 0.01);
    }

    // The scene: one entity per body, in its frame, forever.
    let update = on(&messages, SCENE_TOPIC);
    assert_eq!(update.len(), 1);
    assert_eq!(update[0].log_time, 0);
    let entities = update[0].json["entities"].as_array().expect("entities");
    assert_eq!(entities.len(), scene.bodies.len());
    assert_eq!(update[0].json["deletions"], serde_json::json!([]));
    let primitives = [[1, 0, 1], [0, 1, 0], [0, 0, 1]];
    for ((e, body), count) in entities.iter().zip(&scene.bodies).zip(primitives) {
        assert_eq!(e["id"], body.frame.as_str());
        assert_eq!(e["frame_id"], body.frame.as_str());
        assert_eq!(e["frame_locked"], true);
        assert_time(&e["timestamp"], 0);
        assert_time(&e["lifetime"], 0);
        let len = |key: &str| e[key].as_array().map(Vec::len);
        let got = [len("cubes"), len("cylinders"), len("spheres")];
        assert_eq!(got, count.map(Some), "{}", body.frame);
        for key in [
            "metadata",
            "arrows",
            "lines",
            "triangles",
            "texts",
            "models",
        ] {
            assert_eq!(len(key), Some(0));
        }
    }
    let cube = &entities[0]["cubes"][0];
    assert_vec3(&cube["size"], [1.5, 1.0, 0.6]);
    assert_pose(
        &cube["pose"],
        &Isometry3::identity(),
        "position",
        "orientation",
    );
    assert_eq!(f(&cube["color"]["g"]), 0.8);
    let sphere = &entities[0]["spheres"][0];
    assert_vec3(&sphere["size"], [0.2, 0.2, 0.2]);
    assert_pose(
        &sphere["pose"],
        &scene.bodies[0].visuals[1].origin,
        "position",
        "orientation",
    );
    assert_eq!(f(&sphere["color"]["a"]), 0.5);
    let cylinder = &entities[1]["cylinders"][0];
    assert_vec3(&cylinder["size"], [0.1, 0.1, 0.4]);
    assert_eq!(f(&cylinder["bottom_scale"]), 1.0);
    assert_eq!(f(&cylinder["top_scale"]), 1.0);
    assert_pose(
        &cylinder["pose"],
        &scene.bodies[1].visuals[0].origin,
        "position",
        "orientation",
    );
    assert_vec3(&entities[2]["spheres"][0]["size"], [0.3, 0.3, 0.3]);
}

#[test]
fn bad_input_is_refused_and_the_file_stays_valid() {
    let file = path("bad_input.mcap");
    let mut log = Log::create(&file, &scene()).expect("log created");
    log.frame(0.0, &poses(0)).expect("frame");
    log.series(1, 0.0, &[0.5]).expect("series");

    match log.frame(0.1, &poses(1)[..2]) {
        Err(LogError::WrongLength { expected, got, .. }) => assert_eq!((expected, got), (3, 2)),
        other => panic!("{other:?}"),
    }
    let mut nan = poses(1);
    nan[1].translation.vector.y = f64::NAN;
    match log.frame(0.1, &nan) {
        Err(LogError::NonFinite { what, time }) => {
            assert_eq!((what.as_str(), time), ("pose of body `link1`", 0.1));
        }
        other => panic!("{other:?}"),
    }
    let mut inf = poses(1);
    inf[2].rotation =
        UnitQuaternion::new_unchecked(nalgebra::Quaternion::new(f64::INFINITY, 0.0, 0.0, 0.0));
    assert!(matches!(
        log.frame(0.1, &inf),
        Err(LogError::NonFinite { what, .. }) if what == "pose of body `object`"
    ));
    match log.series(1, 0.1, &[f64::NAN]) {
        Err(e @ LogError::NonFinite { .. }) => {
            let text = e.to_string();
            assert!(
                text.contains("field `mu` of /tpik/manipulability"),
                "{text}"
            );
        }
        other => panic!("{other:?}"),
    }
    assert!(matches!(
        log.series(0, 0.1, &[0.0, f64::NEG_INFINITY, 1.0]),
        Err(LogError::NonFinite { what, .. }) if what == "field `manipulability` of /tpik/activations"
    ));
    assert!(matches!(
        log.series(0, 0.1, &[0.0, 1.0]),
        Err(LogError::WrongLength {
            expected: 3,
            got: 2,
            ..
        })
    ));
    assert!(matches!(
        log.series(2, 0.1, &[0.0]),
        Err(LogError::UnknownGroup {
            group: 2,
            groups: 2
        })
    ));

    log.frame(0.2, &poses(2)).expect("frame");
    match log.frame(0.1, &poses(1)) {
        Err(LogError::TimeBackwards { topic, time, last }) => {
            assert_eq!((topic.as_str(), time, last), (TF_TOPIC, 0.1, 0.2));
        }
        other => panic!("{other:?}"),
    }
    for time in [-0.1, f64::NAN, f64::INFINITY, 5e9] {
        assert!(
            matches!(
                log.frame(time, &poses(1)),
                Err(LogError::InvalidTime { .. })
            ),
            "{time}"
        );
        assert!(
            matches!(
                log.series(1, time, &[1.0]),
                Err(LogError::InvalidTime { .. })
            ),
            "{time}"
        );
    }
    // Times are per topic: the series may still log at 0.1 after a frame at 0.2.
    log.series(1, 0.1, &[0.25]).expect("series");
    // The same time again is not going backwards.
    log.frame(0.2, &poses(2)).expect("frame");
    log.finish().expect("finished");

    let (summary, messages) = read(&file);
    let counts = counts(&summary);
    assert_eq!(counts.get(TF_TOPIC), Some(&3));
    assert_eq!(counts.get("/tpik/manipulability"), Some(&2));
    assert_eq!(counts.get("/tpik/activations"), None);
    assert_eq!(messages.len(), 6);
    let mu: Vec<f64> = on(&messages, "/tpik/manipulability")
        .iter()
        .map(|m| f(&m.json["mu"]))
        .collect();
    assert_eq!(mu, [0.5, 0.25]);
    let times: Vec<u64> = on(&messages, TF_TOPIC).iter().map(|m| m.log_time).collect();
    assert_eq!(times, [0, 200_000_000, 200_000_000]);
}

#[test]
fn a_dropped_log_is_a_finished_file() {
    let file = path("dropped.mcap");
    {
        let mut log = Log::create(&file, &scene()).expect("log created");
        for k in 0..10 {
            log.frame(k as f64 * 0.01, &poses(k)).expect("frame");
            log.series(1, k as f64 * 0.01, &[k as f64]).expect("series");
        }
    }
    let (summary, messages) = read(&file);
    assert_eq!(summary.stats.map(|s| s.message_count), Some(21));
    assert_eq!(messages.len(), 21);
    assert_eq!(on(&messages, TF_TOPIC).len(), 10);
    let last = on(&messages, "/tpik/manipulability")[9];
    assert_eq!((last.log_time, f(&last.json["mu"])), (90_000_000, 9.0));
}

#[test]
fn a_log_dropped_by_a_panic_is_a_finished_file() {
    let file = path("panicked.mcap");
    let result = std::panic::catch_unwind(|| {
        let mut log = Log::create(&file, &scene()).expect("log created");
        for k in 0..5 {
            log.frame(k as f64 * 0.01, &poses(k)).expect("frame");
        }
        panic!("the simulation stops");
    });
    assert!(result.is_err());
    let (_, messages) = read(&file);
    assert_eq!(on(&messages, TF_TOPIC).len(), 5);
}

#[test]
fn an_unwritable_path_is_an_io_error_naming_it() {
    let dir = path("no such directory");
    let _ = std::fs::remove_dir_all(&dir);
    for file in [
        dir.join("log.mcap"),
        PathBuf::from(env!("CARGO_TARGET_TMPDIR")),
    ] {
        match Log::create(&file, &scene()) {
            Err(e @ LogError::Io { .. }) => {
                let LogError::Io { path, .. } = &e else {
                    unreachable!()
                };
                assert_eq!(path, &file);
                assert!(e.to_string().contains(&*file.to_string_lossy()), "{e}");
                assert!(std::error::Error::source(&e).is_some());
            }
            Err(e) => panic!("{e}"),
            Ok(_) => panic!("{} was written", file.display()),
        }
    }
}

#[test]
fn a_full_disk_is_an_io_error_when_finishing_not_a_silent_loss() {
    // /dev/full opens, and every write to it fails with ENOSPC: the SDK's writer keeps the
    // failure and the finish reports it
    let file = PathBuf::from("/dev/full");
    if !file.exists() {
        return;
    }
    let mut log = Log::create(&file, &scene()).expect("/dev/full opens");
    for k in 0..200 {
        log.frame(k as f64 * 0.01, &poses(k)).expect("frame");
    }
    match log.finish() {
        Err(e @ LogError::Io { .. }) => {
            assert!(e.to_string().contains("/dev/full"), "{e}");
        }
        other => panic!("a log on a full disk finished with {other:?}"),
    }
}

#[test]
fn a_scene_foxglove_cannot_show_is_refused_before_any_file() {
    let file = path("invalid_scene.mcap");
    type Change = fn(&mut Scene);
    let cases: [(&str, Change); 16] = [
        ("two bodies", |s| s.bodies[1].frame = "vehicle".into()),
        ("reserved", |s| s.bodies[0].frame = "world".into()),
        ("color", |s| s.bodies[2].visuals[0].color[3] = f64::NAN),
        ("sizes", |s| {
            s.bodies[2].visuals[0].geometry = Geometry::Sphere { radius: -1.0 }
        }),
        ("origin", |s| {
            s.bodies[1].visuals[0].origin.translation.x = f64::INFINITY
        }),
        ("taken", |s| s.series[1].topic = "/tf".into()),
        ("taken", |s| s.series[1].topic = "/tpik/activations".into()),
        ("not foxglove", |s| {
            s.series[0].schema = "foxglove.SceneUpdate".into()
        }),
        ("reserved (timestamp, header)", |s| {
            s.series[0].fields[2] = "timestamp".into()
        }),
        ("reserved (timestamp, header)", |s| {
            s.series[0].fields[2] = "header".into()
        }),
        ("or repeated", |s| {
            s.series[0].fields[2] = "joint_limits".into()
        }),
        ("is not a name", |s| {
            s.series[0].fields[2] = "Grasp 2".into()
        }),
        ("is not a name", |s| s.series[0].fields[2] = "2nd".into()),
        ("`package.Message`", |s| {
            s.series[0].schema = "Activations".into()
        }),
        ("a twist has 6 fields", |s| {
            s.series[0].kind = tpik_sim::log::SeriesKind::Twist
        }),
        ("different fields", |s| {
            s.series[1].schema = "tpik.Activations".into()
        }),
    ];
    for (reason, change) in cases {
        let _ = std::fs::remove_file(&file);
        let mut scene = scene();
        change(&mut scene);
        match Log::create(&file, &scene) {
            Err(e @ LogError::InvalidScene { .. }) => {
                assert!(e.to_string().contains(reason), "{e} lacks {reason}");
            }
            Err(e) => panic!("{e}"),
            Ok(_) => panic!("accepted a scene with {reason}"),
        }
        assert!(!file.exists());
    }
    // Two groups may share a schema when they have the same fields.
    let mut scene = scene();
    scene.series[1] = SeriesGroup {
        topic: "/tpik/activations2".into(),
        ..scene.series[0].clone()
    };
    let mut log = Log::create(&file, &scene).expect("shared schema");
    log.frame(0.0, &poses(0)).expect("frame");
    log.series(0, 0.0, &activations(0)).expect("series");
    log.series(1, 0.0, &activations(0)).expect("series");
    log.finish().expect("finished");
    let (summary, _) = read(&file);
    assert_eq!(summary.channels.len(), 4);
    assert_eq!(summary.schemas.len(), 3);
}
