//! The log's content as ROS 2 messages, for a rosbag2 (storage `mcap`) that ROS 2 tools open.
//!
//! Definitions are ROS 2 Jazzy's, in the `ros2msg` text rosbag2 stores as MCAP schemas: the
//! type's .msg text, then each type it uses, depth first, each once, the types a message uses
//! taken in sorted order (rosbag2 keeps them in a `std::set`), each after "\n", a line of 80
//! `=` and "MSG: pkg/Type". rosbag2's documentation shows "MSG: pkg/msg/Type", but its
//! `LocalMessageDefinitionSource` writes the name as the .msg field spells it, without "msg/",
//! and so does this module; parsers take both. Comments of the .msg files are left out.
//!
//! Messages are CDR as ROS 2 publishes them: the encapsulation header 00 01 00 00 (plain CDR,
//! little endian), then the fields, each aligned to its size (8 at most) from the end of the
//! header, through the `cdr` crate.

use std::collections::{BTreeMap, HashSet};

use nalgebra::{Isometry3, UnitQuaternion, Vector3 as NVector3};
use serde::Serialize;
use serde::ser::SerializeTuple;

use super::{
    Body, Geometry, SCENE_TOPIC, SeriesGroup, SeriesKind as Standard, TF_TOPIC, WORLD_FRAME,
};

/// A ROS 2 message type and its full definition, dependencies appended the way rosbag2 does
/// (each after "\n", 80 `=`, "\nMSG: pkg/Type\n").
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct Ros2Type {
    /// E.g. "tf2_msgs/msg/TFMessage".
    pub(crate) name: String,
    /// The `ros2msg` schema text.
    pub(crate) definition: String,
}

/// The frame of the [`SeriesKind::Twist`](super::SeriesKind::Twist) messages.
const VEHICLE_FRAME: &str = "vehicle";

/// The rosbag2 metadata version written: Jazzy's, the newest rosbags reads and writes.
const METADATA_VERSION: u32 = 9;

/// The distribution whose definitions this module uses, as metadata.yaml names it.
const ROS_DISTRO: &str = "jazzy";

/// The line before each dependency's "MSG: " line.
const SEPARATOR: &str =
    "================================================================================\n";

/// A message type as its .msg file defines it (comments left out).
struct Msg {
    /// Its name as fields spell it: "pkg/Type".
    name: &'static str,
    /// Its constants and fields, one a line, each line ending in "\n".
    text: &'static str,
    /// The message types its fields use, sorted by name.
    deps: &'static [&'static Msg],
}

static TIME: Msg = Msg {
    name: "builtin_interfaces/Time",
    text: "int32 sec\nuint32 nanosec\n",
    deps: &[],
};

static DURATION: Msg = Msg {
    name: "builtin_interfaces/Duration",
    text: "int32 sec\nuint32 nanosec\n",
    deps: &[],
};

static HEADER: Msg = Msg {
    name: "std_msgs/Header",
    text: "builtin_interfaces/Time stamp\nstring frame_id\n",
    deps: &[&TIME],
};

static COLOR_RGBA: Msg = Msg {
    name: "std_msgs/ColorRGBA",
    text: "float32 r\nfloat32 g\nfloat32 b\nfloat32 a\n",
    deps: &[],
};

static POINT: Msg = Msg {
    name: "geometry_msgs/Point",
    text: "float64 x\nfloat64 y\nfloat64 z\n",
    deps: &[],
};

static VECTOR3: Msg = Msg {
    name: "geometry_msgs/Vector3",
    text: "float64 x\nfloat64 y\nfloat64 z\n",
    deps: &[],
};

/// With the default values of ROS 2's Quaternion.msg.
static QUATERNION: Msg = Msg {
    name: "geometry_msgs/Quaternion",
    text: "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n",
    deps: &[],
};

static POSE: Msg = Msg {
    name: "geometry_msgs/Pose",
    text: "geometry_msgs/Point position\ngeometry_msgs/Quaternion orientation\n",
    deps: &[&POINT, &QUATERNION],
};

static TRANSFORM: Msg = Msg {
    name: "geometry_msgs/Transform",
    text: "geometry_msgs/Vector3 translation\ngeometry_msgs/Quaternion rotation\n",
    deps: &[&QUATERNION, &VECTOR3],
};

static TRANSFORM_STAMPED: Msg = Msg {
    name: "geometry_msgs/TransformStamped",
    text: "std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/Transform transform\n",
    deps: &[&TRANSFORM, &HEADER],
};

static TF_MESSAGE: Msg = Msg {
    name: "tf2_msgs/TFMessage",
    text: "geometry_msgs/TransformStamped[] transforms\n",
    deps: &[&TRANSFORM_STAMPED],
};

static TWIST: Msg = Msg {
    name: "geometry_msgs/Twist",
    text: "geometry_msgs/Vector3 linear\ngeometry_msgs/Vector3 angular\n",
    deps: &[&VECTOR3],
};

static TWIST_STAMPED: Msg = Msg {
    name: "geometry_msgs/TwistStamped",
    text: "std_msgs/Header header\ngeometry_msgs/Twist twist\n",
    deps: &[&TWIST, &HEADER],
};

static JOINT_STATE: Msg = Msg {
    name: "sensor_msgs/JointState",
    text: "std_msgs/Header header\n\
           string[] name\n\
           float64[] position\n\
           float64[] velocity\n\
           float64[] effort\n",
    deps: &[&HEADER],
};

static COMPRESSED_IMAGE: Msg = Msg {
    name: "sensor_msgs/CompressedImage",
    text: "std_msgs/Header header\nstring format\nuint8[] data\n",
    deps: &[&HEADER],
};

static UV_COORDINATE: Msg = Msg {
    name: "visualization_msgs/UVCoordinate",
    text: "float32 u\nfloat32 v\n",
    deps: &[],
};

static MESH_FILE: Msg = Msg {
    name: "visualization_msgs/MeshFile",
    text: "string filename\nuint8[] data\n",
    deps: &[],
};

static MARKER: Msg = Msg {
    name: "visualization_msgs/Marker",
    text: "int32 ARROW=0\n\
           int32 CUBE=1\n\
           int32 SPHERE=2\n\
           int32 CYLINDER=3\n\
           int32 LINE_STRIP=4\n\
           int32 LINE_LIST=5\n\
           int32 CUBE_LIST=6\n\
           int32 SPHERE_LIST=7\n\
           int32 POINTS=8\n\
           int32 TEXT_VIEW_FACING=9\n\
           int32 MESH_RESOURCE=10\n\
           int32 TRIANGLE_LIST=11\n\
           int32 ARROW_STRIP=12\n\
           int32 ADD=0\n\
           int32 MODIFY=0\n\
           int32 DELETE=2\n\
           int32 DELETEALL=3\n\
           std_msgs/Header header\n\
           string ns\n\
           int32 id\n\
           int32 type\n\
           int32 action\n\
           geometry_msgs/Pose pose\n\
           geometry_msgs/Vector3 scale\n\
           std_msgs/ColorRGBA color\n\
           builtin_interfaces/Duration lifetime\n\
           bool frame_locked\n\
           geometry_msgs/Point[] points\n\
           std_msgs/ColorRGBA[] colors\n\
           string texture_resource\n\
           sensor_msgs/CompressedImage texture\n\
           visualization_msgs/UVCoordinate[] uv_coordinates\n\
           string text\n\
           string mesh_resource\n\
           visualization_msgs/MeshFile mesh_file\n\
           bool mesh_use_embedded_materials\n",
    deps: &[
        &DURATION,
        &POINT,
        &POSE,
        &VECTOR3,
        &COMPRESSED_IMAGE,
        &COLOR_RGBA,
        &HEADER,
        &MESH_FILE,
        &UV_COORDINATE,
    ],
};

static MARKER_ARRAY: Msg = Msg {
    name: "visualization_msgs/MarkerArray",
    text: "visualization_msgs/Marker[] markers\n",
    deps: &[&MARKER],
};

/// "pkg/Type" as a full type name, "pkg/msg/Type".
fn full_name(name: &str) -> String {
    match name.split_once('/') {
        Some((package, kind)) => format!("{package}/msg/{kind}"),
        None => name.to_owned(),
    }
}

/// The text of a type followed by its dependencies, each once, as rosbag2 appends them.
fn full_definition(text: &str, deps: &[&'static Msg]) -> String {
    fn append(out: &mut String, deps: &[&'static Msg], seen: &mut HashSet<&'static str>) {
        for dep in deps {
            if seen.insert(dep.name) {
                out.push('\n');
                out.push_str(SEPARATOR);
                out.push_str("MSG: ");
                out.push_str(dep.name);
                out.push('\n');
                out.push_str(dep.text);
                append(out, dep.deps, seen);
            }
        }
    }
    let mut out = text.to_owned();
    append(&mut out, deps, &mut HashSet::new());
    out
}

fn standard_type(msg: &'static Msg) -> Ros2Type {
    Ros2Type {
        name: full_name(msg.name),
        definition: full_definition(msg.text, msg.deps),
    }
}

/// tf2_msgs/msg/TFMessage.
pub(crate) fn tf_type() -> Ros2Type {
    standard_type(&TF_MESSAGE)
}

/// visualization_msgs/msg/MarkerArray.
pub(crate) fn scene_type() -> Ros2Type {
    standard_type(&MARKER_ARRAY)
}

/// The type of `group`'s messages: `tpik_msgs/msg/<Name>` for "tpik.<Name>", or a standard one.
pub(crate) fn series_type(group: &SeriesGroup, standard: Standard) -> Ros2Type {
    match standard {
        Standard::Fields => {
            let name = group.schema.strip_prefix("tpik.").unwrap_or(&group.schema);
            let mut text = String::from("std_msgs/Header header\n");
            for field in &group.fields {
                text.push_str("float64 ");
                text.push_str(field);
                text.push('\n');
            }
            Ros2Type {
                name: format!("tpik_msgs/msg/{name}"),
                definition: full_definition(&text, &[&HEADER]),
            }
        }
        Standard::JointPositions | Standard::JointVelocities | Standard::JointEfforts => {
            standard_type(&JOINT_STATE)
        }
        Standard::Twist => standard_type(&TWIST_STAMPED),
    }
}

// The CDR layouts. `cdr` writes struct fields in declaration order and ignores their names;
// slices and Vecs as sequences (a u32 count first), while Rust arrays and tuples would go
// without a count (ROS fixed-size arrays), so the empty sequences are empty slices.

/// builtin_interfaces/Time, and Duration.
#[derive(Serialize, Clone, Copy)]
struct Time {
    sec: i32,
    nanosec: u32,
}

impl Time {
    /// `nanos` since 0; the seconds past i32's range (year 2038) saturate.
    fn from_nanos(nanos: u64) -> Time {
        Time {
            sec: i32::try_from(nanos / 1_000_000_000).unwrap_or(i32::MAX),
            nanosec: (nanos % 1_000_000_000) as u32,
        }
    }

    const ZERO: Time = Time { sec: 0, nanosec: 0 };
}

#[derive(Serialize)]
struct Header<'a> {
    stamp: Time,
    frame_id: &'a str,
}

/// geometry_msgs/Vector3, and Point.
#[derive(Serialize)]
struct Vector3 {
    x: f64,
    y: f64,
    z: f64,
}

impl From<&NVector3<f64>> for Vector3 {
    fn from(v: &NVector3<f64>) -> Vector3 {
        Vector3 {
            x: v.x,
            y: v.y,
            z: v.z,
        }
    }
}

#[derive(Serialize)]
struct Quaternion {
    x: f64,
    y: f64,
    z: f64,
    w: f64,
}

impl From<&UnitQuaternion<f64>> for Quaternion {
    /// nalgebra's coords are [i, j, k, w].
    fn from(q: &UnitQuaternion<f64>) -> Quaternion {
        let c = &q.coords;
        Quaternion {
            x: c.x,
            y: c.y,
            z: c.z,
            w: c.w,
        }
    }
}

#[derive(Serialize)]
struct Transform {
    translation: Vector3,
    rotation: Quaternion,
}

impl From<&Isometry3<f64>> for Transform {
    fn from(pose: &Isometry3<f64>) -> Transform {
        Transform {
            translation: (&pose.translation.vector).into(),
            rotation: (&pose.rotation).into(),
        }
    }
}

#[derive(Serialize)]
struct TransformStamped<'a> {
    header: Header<'a>,
    child_frame_id: &'a str,
    transform: Transform,
}

#[derive(Serialize)]
struct TfMessage<'a> {
    transforms: Vec<TransformStamped<'a>>,
}

#[derive(Serialize)]
struct ColorRgba {
    r: f32,
    g: f32,
    b: f32,
    a: f32,
}

#[derive(Serialize)]
struct UvCoordinate {
    u: f32,
    v: f32,
}

#[derive(Serialize)]
struct CompressedImage<'a> {
    header: Header<'a>,
    format: &'a str,
    data: &'a [u8],
}

#[derive(Serialize)]
struct MeshFile<'a> {
    filename: &'a str,
    data: &'a [u8],
}

/// visualization_msgs/Marker as Jazzy defines it.
#[derive(Serialize)]
struct Marker<'a> {
    header: Header<'a>,
    ns: &'a str,
    id: i32,
    kind: i32,
    action: i32,
    pose: Transform,
    scale: Vector3,
    color: ColorRgba,
    lifetime: Time,
    frame_locked: bool,
    points: &'a [Vector3],
    colors: &'a [ColorRgba],
    texture_resource: &'a str,
    texture: CompressedImage<'a>,
    uv_coordinates: &'a [UvCoordinate],
    text: &'a str,
    mesh_resource: &'a str,
    mesh_file: MeshFile<'a>,
    mesh_use_embedded_materials: bool,
}

#[derive(Serialize)]
struct MarkerArray<'a> {
    markers: Vec<Marker<'a>>,
}

#[derive(Serialize)]
struct JointState<'a> {
    header: Header<'a>,
    name: &'a [String],
    position: &'a [f64],
    velocity: &'a [f64],
    effort: &'a [f64],
}

#[derive(Serialize)]
struct Twist {
    linear: Vector3,
    angular: Vector3,
}

#[derive(Serialize)]
struct TwistStamped<'a> {
    header: Header<'a>,
    twist: Twist,
}

/// A `tpik_msgs` message: the header, then the values as consecutive float64 fields.
struct Fields<'a> {
    header: Header<'a>,
    values: &'a [f64],
}

impl Serialize for Fields<'_> {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let mut tuple = serializer.serialize_tuple(1 + self.values.len())?;
        tuple.serialize_element(&self.header)?;
        for value in self.values {
            tuple.serialize_element(value)?;
        }
        tuple.end()
    }
}

const MARKER_CUBE: i32 = 1;
const MARKER_SPHERE: i32 = 2;
const MARKER_CYLINDER: i32 = 3;
const MARKER_ADD: i32 = 0;

/// The CDR bytes of `message`, encapsulation header first.
fn encode<T: Serialize>(message: &T) -> Vec<u8> {
    // `cdr` fails only on maps, options, non-ASCII chars, unsized sequences and lengths past
    // u32: the types above have none, and no string or sequence here comes near 4 GiB.
    cdr::serialize::<_, _, cdr::CdrLe>(message, cdr::Infinite)
        .expect("the ROS 2 message types of this module are all CDR-serializable")
}

/// One TFMessage: each body's pose in [`WORLD_FRAME`] at `nanos`.
pub(crate) fn tf(nanos: u64, bodies: &[Body], poses: &[Isometry3<f64>]) -> Vec<u8> {
    let stamp = Time::from_nanos(nanos);
    let transforms = bodies
        .iter()
        .zip(poses)
        .map(|(body, pose)| TransformStamped {
            header: Header {
                stamp,
                frame_id: WORLD_FRAME,
            },
            child_frame_id: &body.frame,
            transform: pose.into(),
        })
        .collect();
    encode(&TfMessage { transforms })
}

/// One MarkerArray: a marker per visual, in its body's frame, forever and frame-locked.
pub(crate) fn scene(bodies: &[Body]) -> Vec<u8> {
    let mut markers = Vec::new();
    for body in bodies {
        for (k, visual) in body.visuals.iter().enumerate() {
            let (kind, scale) = match &visual.geometry {
                Geometry::Box { size } => (MARKER_CUBE, size.into()),
                Geometry::Sphere { radius } => {
                    let d = 2.0 * radius;
                    (MARKER_SPHERE, Vector3 { x: d, y: d, z: d })
                }
                Geometry::Cylinder { radius, length } => {
                    let d = 2.0 * radius;
                    (
                        MARKER_CYLINDER,
                        Vector3 {
                            x: d,
                            y: d,
                            z: *length,
                        },
                    )
                }
            };
            let [r, g, b, a] = visual.color.map(|c| c as f32);
            markers.push(Marker {
                header: Header {
                    stamp: Time::ZERO,
                    frame_id: &body.frame,
                },
                ns: &body.frame,
                id: i32::try_from(k).unwrap_or(i32::MAX),
                kind,
                action: MARKER_ADD,
                pose: (&visual.origin).into(),
                scale,
                color: ColorRgba { r, g, b, a },
                lifetime: Time::ZERO,
                frame_locked: true,
                points: &[],
                colors: &[],
                texture_resource: "",
                texture: CompressedImage {
                    header: Header {
                        stamp: Time::ZERO,
                        frame_id: "",
                    },
                    format: "",
                    data: &[],
                },
                uv_coordinates: &[],
                text: "",
                mesh_resource: "",
                mesh_file: MeshFile {
                    filename: "",
                    data: &[],
                },
                mesh_use_embedded_materials: false,
            });
        }
    }
    encode(&MarkerArray { markers })
}

/// One message of `group` at `nanos`, of [`series_type`]'s type, `values` one per field.
/// [`SeriesKind::Twist`](super::SeriesKind::Twist) reads vx vy vz wx wy wz from the first six values (0 where missing).
pub(crate) fn series(
    nanos: u64,
    group: &SeriesGroup,
    standard: Standard,
    values: &[f64],
) -> Vec<u8> {
    let stamp = Time::from_nanos(nanos);
    let header = |frame_id| Header { stamp, frame_id };
    let joints = |position, velocity, effort| JointState {
        header: header(""),
        name: &group.fields,
        position,
        velocity,
        effort,
    };
    match standard {
        Standard::Fields => encode(&Fields {
            header: header(""),
            values,
        }),
        Standard::JointPositions => encode(&joints(values, &[], &[])),
        Standard::JointVelocities => encode(&joints(&[], values, &[])),
        Standard::JointEfforts => encode(&joints(&[], &[], values)),
        Standard::Twist => {
            let v = |i: usize| values.get(i).copied().unwrap_or(0.0);
            encode(&TwistStamped {
                header: header(VEHICLE_FRAME),
                twist: Twist {
                    linear: Vector3 {
                        x: v(0),
                        y: v(1),
                        z: v(2),
                    },
                    angular: Vector3 {
                        x: v(3),
                        y: v(4),
                        z: v(5),
                    },
                },
            })
        }
    }
}

/// The QoS a topic is offered with: /tf as tf2_ros's broadcaster (keep last 100), /scene
/// latched (transient local, keep last 1) so a late subscriber of a replay gets it, the series
/// as rclcpp's default (keep last 10); all reliable, no deadline, lifespan or lease.
fn qos(topic: &str) -> (u32, &'static str) {
    match topic {
        TF_TOPIC => (100, "volatile"),
        SCENE_TOPIC => (1, "transient_local"),
        _ => (10, "volatile"),
    }
}

/// A topic's offered QoS profiles as rosbag2 9 writes them, a YAML list, each line after
/// `indent`. Infinite durations are rmw's RMW_DURATION_INFINITE, as recorded bags hold them.
fn qos_yaml(topic: &str, indent: &str) -> String {
    const INFINITE: &str = "\n    sec: 9223372036\n    nsec: 854775807";
    let (depth, durability) = qos(topic);
    let profile = format!(
        "- history: keep_last\n  depth: {depth}\n  reliability: reliable\n  \
         durability: {durability}\n  deadline:{INFINITE}\n  lifespan:{INFINITE}\n  \
         liveliness: automatic\n  liveliness_lease_duration:{INFINITE}\n  \
         avoid_ros_namespace_conventions: false\n"
    );
    profile.lines().map(|l| format!("{indent}{l}\n")).collect()
}

/// The user data of a topic's MCAP channel, as rosbag2's MCAP storage writes it: the offered
/// QoS profiles (a YAML string) and the type hash ("" as rosbag2 writes when it has none).
pub(crate) fn channel_metadata(topic: &str) -> BTreeMap<String, String> {
    BTreeMap::from([
        (
            "offered_qos_profiles".to_owned(),
            qos_yaml(topic, "").trim_end().to_owned(),
        ),
        ("topic_type_hash".to_owned(), String::new()),
    ])
}

/// `s` as a YAML double-quoted scalar.
fn quoted(s: &str) -> String {
    let mut out = String::with_capacity(s.len() + 2);
    out.push('"');
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            c if c.is_control() => out.push_str(&format!("\\u{:04x}", u32::from(c))),
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

/// rosbag2's metadata.yaml (version 9, storage_identifier mcap) for one MCAP file whose
/// messages span [start_nanos, end_nanos]. Type hashes are "", as rosbag2 writes when it
/// cannot determine one; QoS as [`channel_metadata`] gives them.
pub(crate) fn metadata_yaml(
    file_name: &str,
    start_nanos: u64,
    end_nanos: u64,
    topics: &[(String, String, u64)],
) -> String {
    let duration = end_nanos.saturating_sub(start_nanos);
    let count = topics
        .iter()
        .fold(0u64, |sum, (_, _, n)| sum.saturating_add(*n));
    let file = quoted(file_name);
    let mut y = String::new();
    y.push_str("rosbag2_bagfile_information:\n");
    y.push_str(&format!("  version: {METADATA_VERSION}\n"));
    y.push_str("  storage_identifier: mcap\n");
    y.push_str(&format!("  duration:\n    nanoseconds: {duration}\n"));
    y.push_str(&format!(
        "  starting_time:\n    nanoseconds_since_epoch: {start_nanos}\n"
    ));
    y.push_str(&format!("  message_count: {count}\n"));
    if topics.is_empty() {
        y.push_str("  topics_with_message_count: []\n");
    } else {
        y.push_str("  topics_with_message_count:\n");
    }
    for (topic, kind, n) in topics {
        y.push_str("    - topic_metadata:\n");
        y.push_str(&format!("        name: {}\n", quoted(topic)));
        y.push_str(&format!("        type: {}\n", quoted(kind)));
        y.push_str("        serialization_format: cdr\n");
        y.push_str("        offered_qos_profiles:\n");
        y.push_str(&qos_yaml(topic, "          "));
        y.push_str("        type_description_hash: \"\"\n");
        y.push_str(&format!("      message_count: {n}\n"));
    }
    y.push_str("  compression_format: \"\"\n");
    y.push_str("  compression_mode: \"\"\n");
    y.push_str(&format!("  relative_file_paths:\n    - {file}\n"));
    y.push_str(&format!("  files:\n    - path: {file}\n"));
    y.push_str(&format!(
        "      starting_time:\n        nanoseconds_since_epoch: {start_nanos}\n"
    ));
    y.push_str(&format!(
        "      duration:\n        nanoseconds: {duration}\n"
    ));
    y.push_str(&format!("      message_count: {count}\n"));
    y.push_str("  custom_data: {}\n");
    y.push_str(&format!("  ros_distro: {ROS_DISTRO}\n"));
    y
}

/// The copy of metadata.yaml that rosbag2 keeps in the MCAP file (a metadata record
/// "rosbag2", key "serialized_metadata"): the text without its outer key.
pub(crate) fn serialized_metadata(yaml: &str) -> String {
    yaml.lines()
        .skip(1)
        .map(|l| format!("{}\n", l.strip_prefix("  ").unwrap_or(l)))
        .collect()
}

#[cfg(test)]
mod tests {
    use std::f64::consts::FRAC_PI_2;
    use std::io::Cursor;

    use mcap::records::{MessageHeader, Metadata};
    use nalgebra::{Translation3, Unit};

    use super::*;
    use crate::log::Visual;

    /// CDR bytes laid out by hand: each call appends exactly what it says, padding included.
    #[derive(Default)]
    struct Bytes(Vec<u8>);

    impl Bytes {
        fn new() -> Bytes {
            Bytes(vec![0, 1, 0, 0])
        }
        fn u32(mut self, v: u32) -> Bytes {
            self.0.extend(v.to_le_bytes());
            self
        }
        fn i32(mut self, v: i32) -> Bytes {
            self.0.extend(v.to_le_bytes());
            self
        }
        fn f32(mut self, v: f32) -> Bytes {
            self.0.extend(v.to_le_bytes());
            self
        }
        fn f64(mut self, v: f64) -> Bytes {
            self.0.extend(v.to_le_bytes());
            self
        }
        fn raw(mut self, v: &[u8]) -> Bytes {
            self.0.extend(v);
            self
        }
        fn pad(mut self, n: usize) -> Bytes {
            self.0.extend(std::iter::repeat_n(0, n));
            self
        }
        /// Asserts the offset from the end of the encapsulation header.
        fn at(self, offset: usize) -> Bytes {
            assert_eq!(self.0.len() - 4, offset, "hand layout is off");
            self
        }
    }

    fn group(topic: &str, schema: &str, fields: &[&str]) -> SeriesGroup {
        SeriesGroup {
            topic: topic.into(),
            schema: schema.into(),
            fields: fields.iter().map(|f| f.to_string()).collect(),
            ..Default::default()
        }
    }

    #[test]
    fn a_fields_message_aligns_its_float64_to_8_after_the_header() {
        let g = group("/tpik/x", "tpik.X", &["a"]);
        let bytes = series(1_000_000_002, &g, Standard::Fields, &[0.5]);
        // sec 1, nanosec 2, frame_id "" (length 1 and its NUL), 3 bytes to offset 16, 0.5.
        let expected = Bytes::new()
            .raw(&[1, 0, 0, 0, 2, 0, 0, 0, 1, 0, 0, 0, 0])
            .pad(3)
            .at(16)
            .raw(&[0, 0, 0, 0, 0, 0, 0xe0, 0x3f]);
        assert_eq!(bytes, expected.0);
    }

    #[test]
    fn a_joint_state_by_hand() {
        let g = group("/tpik/q", "tpik.JointPositions", &["a"]);
        let bytes = series(3_000_000_000, &g, Standard::JointPositions, &[0.5]);
        let expected = Bytes::new()
            .i32(3)
            .u32(0)
            .u32(1)
            .raw(&[0])
            .pad(3)
            .at(16)
            .u32(1) // name: one string
            .u32(2)
            .raw(b"a\0")
            .pad(2)
            .at(28)
            .u32(1) // position: one float64, already at 32
            .at(32)
            .f64(0.5)
            .u32(0) // velocity
            .u32(0) // effort
            .at(48);
        assert_eq!(bytes, expected.0);
    }

    #[test]
    fn velocities_and_efforts_go_in_their_own_sequence() {
        let g = group("/tpik/torques", "tpik.JointTorques", &["a"]);
        // `pad`: the bytes before 0.5 that bring it to a multiple of 8 (its count ends at 32, 36
        // or 40).
        let only = |standard, at: usize, pad: usize| {
            let bytes = series(0, &g, standard, &[0.5]);
            // The three counts after the name (offset 28 on), then 0.5 after the one that is 1.
            let mut expected = Bytes::new()
                .u32(0)
                .u32(0)
                .u32(1)
                .raw(&[0])
                .pad(3)
                .u32(1)
                .u32(2)
                .raw(b"a\0")
                .pad(2)
                .at(28);
            for i in 0..3 {
                expected = expected.u32(u32::from(i == at));
                if i == at {
                    expected = expected.pad(pad).f64(0.5);
                }
            }
            assert_eq!(bytes, expected.0, "{standard:?}");
        };
        only(Standard::JointPositions, 0, 0);
        only(Standard::JointVelocities, 1, 4);
        only(Standard::JointEfforts, 2, 0);
    }

    #[test]
    fn a_tf_message_by_hand() {
        let body = Body {
            frame: "b".into(),
            visuals: vec![],
        };
        let pose = Isometry3::from_parts(
            Translation3::new(1.0, 2.0, 3.0),
            UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(0.5, 0.5, -0.5, 0.5)),
        );
        let bytes = tf(7_000_000_123, &[body], &[pose]);
        let expected = Bytes::new()
            .u32(1)
            .i32(7)
            .u32(123)
            .u32(6)
            .raw(b"world\0")
            .pad(2)
            .at(24)
            .u32(2)
            .raw(b"b\0")
            .pad(2)
            .at(32)
            .f64(1.0)
            .f64(2.0)
            .f64(3.0)
            // nalgebra's Quaternion::new takes w first: x y z w = 0.5 -0.5 0.5 0.5.
            .f64(0.5)
            .f64(-0.5)
            .f64(0.5)
            .f64(0.5)
            .at(88);
        assert_eq!(bytes, expected.0);
    }

    #[test]
    fn a_marker_by_hand_has_every_jazzy_field() {
        let body = Body {
            frame: "s".into(),
            visuals: vec![Visual {
                geometry: Geometry::Cylinder {
                    radius: 0.25,
                    length: 2.0,
                },
                origin: Isometry3::translation(1.0, 0.0, 0.0),
                color: [0.25, 0.5, 0.75, 1.0],
            }],
        };
        let bytes = scene(&[body]);
        let expected = Bytes::new()
            .u32(1) // one marker
            .u32(0)
            .u32(0)
            .u32(2)
            .raw(b"s\0")
            .pad(2)
            .at(20)
            .u32(2) // ns
            .raw(b"s\0")
            .pad(2)
            .at(28)
            .i32(0) // id
            .i32(3) // CYLINDER
            .i32(0) // ADD
            .at(40)
            .f64(1.0)
            .f64(0.0)
            .f64(0.0)
            .f64(0.0)
            .f64(0.0)
            .f64(0.0)
            .f64(1.0)
            .f64(0.5) // scale: 2r 2r length
            .f64(0.5)
            .f64(2.0)
            .at(120)
            .f32(0.25)
            .f32(0.5)
            .f32(0.75)
            .f32(1.0)
            .i32(0) // lifetime
            .u32(0)
            .raw(&[1]) // frame_locked
            .pad(3)
            .at(148)
            .u32(0) // points
            .u32(0) // colors
            .u32(1) // texture_resource ""
            .raw(&[0])
            .pad(3)
            .at(164)
            .u32(0) // texture.header
            .u32(0)
            .u32(1)
            .raw(&[0])
            .pad(3)
            .u32(1) // texture.format
            .raw(&[0])
            .pad(3)
            .u32(0) // texture.data
            .u32(0) // uv_coordinates
            .at(196)
            .u32(1) // text
            .raw(&[0])
            .pad(3)
            .u32(1) // mesh_resource
            .raw(&[0])
            .pad(3)
            .u32(1) // mesh_file.filename
            .raw(&[0])
            .pad(3)
            .u32(0) // mesh_file.data
            .raw(&[0]) // mesh_use_embedded_materials
            .at(225);
        assert_eq!(bytes, expected.0);
    }

    #[test]
    fn times_split_into_sec_and_nanosec() {
        let t = Time::from_nanos(4_294_967_295_999_999_999);
        assert_eq!((t.sec, t.nanosec), (i32::MAX, 999_999_999));
        let t = Time::from_nanos(2_147_483_647_000_000_001);
        assert_eq!((t.sec, t.nanosec), (i32::MAX, 1));
    }

    #[test]
    fn the_tf_definition_reads_as_rosbag2_writes_it() {
        let sep = format!("\n{}\n", "=".repeat(80));
        let expected = format!(
            "geometry_msgs/TransformStamped[] transforms\n\
             {sep}MSG: geometry_msgs/TransformStamped\n\
             std_msgs/Header header\n\
             string child_frame_id\n\
             geometry_msgs/Transform transform\n\
             {sep}MSG: geometry_msgs/Transform\n\
             geometry_msgs/Vector3 translation\n\
             geometry_msgs/Quaternion rotation\n\
             {sep}MSG: geometry_msgs/Quaternion\n\
             float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n\
             {sep}MSG: geometry_msgs/Vector3\n\
             float64 x\nfloat64 y\nfloat64 z\n\
             {sep}MSG: std_msgs/Header\n\
             builtin_interfaces/Time stamp\n\
             string frame_id\n\
             {sep}MSG: builtin_interfaces/Time\n\
             int32 sec\nuint32 nanosec\n"
        );
        let t = tf_type();
        assert_eq!(t.name, "tf2_msgs/msg/TFMessage");
        assert_eq!(t.definition, expected);
    }

    #[test]
    fn series_types() {
        let g = group("/tpik/activations", "tpik.Activations", &["a", "b_2"]);
        let t = series_type(&g, Standard::Fields);
        assert_eq!(t.name, "tpik_msgs/msg/Activations");
        assert!(
            t.definition
                .starts_with("std_msgs/Header header\nfloat64 a\nfloat64 b_2\n\n====",)
        );
        assert!(
            t.definition
                .ends_with("MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n")
        );
        let names = |s| series_type(&g, s).name;
        assert_eq!(
            names(Standard::JointVelocities),
            "sensor_msgs/msg/JointState"
        );
        assert_eq!(names(Standard::Twist), "geometry_msgs/msg/TwistStamped");
        assert_eq!(scene_type().name, "visualization_msgs/msg/MarkerArray");
    }

    const ALL: &[&Msg] = &[
        &TIME,
        &DURATION,
        &HEADER,
        &COLOR_RGBA,
        &POINT,
        &VECTOR3,
        &QUATERNION,
        &POSE,
        &TRANSFORM,
        &TRANSFORM_STAMPED,
        &TF_MESSAGE,
        &TWIST,
        &TWIST_STAMPED,
        &JOINT_STATE,
        &COMPRESSED_IMAGE,
        &UV_COORDINATE,
        &MESH_FILE,
        &MARKER,
        &MARKER_ARRAY,
    ];

    /// The deps of each type are the message types its fields name, sorted, as rosbag2 lists
    /// them.
    #[test]
    fn each_types_deps_are_its_fields_types_sorted() {
        for msg in ALL {
            let mut used: Vec<&str> = msg
                .text
                .lines()
                .filter_map(|l| l.split_whitespace().next())
                .map(|t| t.split('[').next().unwrap_or(t))
                .filter(|t| t.contains('/'))
                .collect();
            used.sort_unstable();
            used.dedup();
            let deps: Vec<&str> = msg.deps.iter().map(|d| d.name).collect();
            assert_eq!(deps, used, "deps of {}", msg.name);
            assert!(msg.text.ends_with('\n') && !msg.text.contains("\n\n"));
        }
        assert_eq!(SEPARATOR.len(), 81);
    }

    #[test]
    fn metadata_of_one_topic() {
        let yaml = metadata_yaml(
            "run_0.mcap",
            5,
            25,
            &[("/tf".into(), "tf2_msgs/msg/TFMessage".into(), 3)],
        );
        let inf = "\n              sec: 9223372036\n              nsec: 854775807";
        let expected = format!(
            "rosbag2_bagfile_information:
  version: 9
  storage_identifier: mcap
  duration:
    nanoseconds: 20
  starting_time:
    nanoseconds_since_epoch: 5
  message_count: 3
  topics_with_message_count:
    - topic_metadata:
        name: \"/tf\"
        type: \"tf2_msgs/msg/TFMessage\"
        serialization_format: cdr
        offered_qos_profiles:
          - history: keep_last
            depth: 100
            reliability: reliable
            durability: volatile
            deadline:{inf}
            lifespan:{inf}
            liveliness: automatic
            liveliness_lease_duration:{inf}
            avoid_ros_namespace_conventions: false
        type_description_hash: \"\"
      message_count: 3
  compression_format: \"\"
  compression_mode: \"\"
  relative_file_paths:
    - \"run_0.mcap\"
  files:
    - path: \"run_0.mcap\"
      starting_time:
        nanoseconds_since_epoch: 5
      duration:
        nanoseconds: 20
      message_count: 3
  custom_data: {{}}
  ros_distro: jazzy
"
        );
        assert_eq!(yaml, expected);
        assert_eq!(quoted("a\"b\\c\n"), "\"a\\\"b\\\\c\\u000a\"");
        let scene = channel_metadata("/scene");
        assert!(scene["offered_qos_profiles"].starts_with("- history: keep_last\n  depth: 1\n"));
        assert!(scene["offered_qos_profiles"].contains("\n  durability: transient_local\n"));
        assert_eq!(scene["topic_type_hash"], "");
    }

    // The bag that tests/python/ros2_check.py reads: its values are the script's too.

    const T0: u64 = 1_500_000_000;
    const DT: u64 = 50_000_000;
    const FRAMES: u64 = 20;

    fn bodies() -> Vec<Body> {
        let visual = |geometry, origin, color| Visual {
            geometry,
            origin,
            color,
        };
        vec![
            Body {
                frame: "vehicle".into(),
                visuals: vec![
                    visual(
                        Geometry::Box {
                            size: NVector3::new(1.5, 1.0, 0.5),
                        },
                        Isometry3::translation(0.0, 0.0, 0.1),
                        [1.0, 0.5, 0.25, 1.0],
                    ),
                    visual(
                        Geometry::Cylinder {
                            radius: 0.125,
                            length: 0.75,
                        },
                        Isometry3::from_parts(
                            Translation3::new(0.5, 0.0, 0.0),
                            UnitQuaternion::from_axis_angle(&NVector3::x_axis(), FRAC_PI_2),
                        ),
                        [0.25, 0.25, 0.25, 0.5],
                    ),
                ],
            },
            Body {
                frame: "link1".into(),
                visuals: vec![visual(
                    Geometry::Cylinder {
                        radius: 0.0625,
                        length: 0.5,
                    },
                    Isometry3::translation(0.0, 0.0, 0.25),
                    [0.75, 0.75, 0.75, 1.0],
                )],
            },
            Body {
                frame: "object".into(),
                visuals: vec![visual(
                    Geometry::Sphere { radius: 0.25 },
                    Isometry3::identity(),
                    [0.0, 1.0, 0.0, 1.0],
                )],
            },
        ]
    }

    /// Body `b`'s pose at frame `k`.
    fn pose(k: u64, b: usize) -> Isometry3<f64> {
        let (k, b) = (k as f64, b as f64);
        let axis = Unit::new_normalize(NVector3::new(1.0, 2.0, 2.0));
        Isometry3::from_parts(
            Translation3::new(0.1 * k + b, -0.5 * b, 0.25 * k),
            UnitQuaternion::from_axis_angle(&axis, 0.1 * (k + 1.0) * (b + 1.0)),
        )
    }

    /// The value of field `j` (the second argument) at frame `k` (the first).
    type FieldValue = fn(f64, f64) -> f64;

    /// The series of the bag, each with its field values.
    fn series_groups() -> Vec<(SeriesGroup, Standard, FieldValue)> {
        vec![
            (
                group(
                    "/tpik/activations",
                    "tpik.Activations",
                    &["joint_limits", "ee_pose", "attitude"],
                ),
                Standard::Fields,
                |k, j| 0.25 * k + j,
            ),
            (
                group("/tpik/q", "tpik.JointPositions", &["q1", "q2", "q3", "q4"]),
                Standard::JointPositions,
                |k, j| (k + j) / 8.0,
            ),
            (
                group(
                    "/tpik/vehicle_velocity",
                    "tpik.BodyVelocity",
                    &["vx", "vy", "vz", "wx", "wy", "wz"],
                ),
                Standard::Twist,
                |k, j| 0.5 * k - 0.125 * j,
            ),
        ]
    }

    /// The MCAP file and metadata.yaml of a bag of a scene, 20 frames of poses and three
    /// series, written as rosbag2's MCAP storage does.
    fn bag(file_name: &str) -> (Vec<u8>, String) {
        let bodies = bodies();
        let groups = series_groups();
        let mut writer = mcap::WriteOptions::new()
            .profile("ros2")
            .create(Cursor::new(Vec::new()))
            .expect("an MCAP writer in memory");
        let mut types = vec![(TF_TOPIC, tf_type()), (SCENE_TOPIC, scene_type())];
        for (g, standard, _) in &groups {
            types.push((g.topic.as_str(), series_type(g, *standard)));
        }
        let mut schemas: BTreeMap<String, u16> = BTreeMap::new();
        let mut channels = Vec::new();
        for (topic, t) in &types {
            let schema = match schemas.get(&t.name) {
                Some(id) => *id,
                None => {
                    let id = writer
                        .add_schema(&t.name, "ros2msg", t.definition.as_bytes())
                        .expect("schema");
                    schemas.insert(t.name.clone(), id);
                    id
                }
            };
            let channel = writer
                .add_channel(schema, topic, "cdr", &channel_metadata(topic))
                .expect("channel");
            channels.push(channel);
        }
        let mut write = |channel: u16, nanos: u64, data: &[u8]| {
            let header = MessageHeader {
                channel_id: channel,
                sequence: 0,
                log_time: nanos,
                publish_time: nanos,
            };
            writer
                .write_to_known_channel(&header, data)
                .expect("message");
        };
        write(channels[1], T0, &scene(&bodies));
        for k in 0..FRAMES {
            let nanos = T0 + k * DT;
            let poses: Vec<_> = (0..bodies.len()).map(|b| pose(k, b)).collect();
            write(channels[0], nanos, &tf(nanos, &bodies, &poses));
            for (i, (g, standard, value)) in groups.iter().enumerate() {
                let values: Vec<f64> = (0..g.fields.len())
                    .map(|j| value(k as f64, j as f64))
                    .collect();
                write(
                    channels[2 + i],
                    nanos,
                    &series(nanos, g, *standard, &values),
                );
            }
        }
        let counts: Vec<(String, String, u64)> = types
            .iter()
            .map(|(topic, t)| {
                let n = if *topic == SCENE_TOPIC { 1 } else { FRAMES };
                (topic.to_string(), t.name.clone(), n)
            })
            .collect();
        let yaml = metadata_yaml(file_name, T0, T0 + (FRAMES - 1) * DT, &counts);
        let inner = serialized_metadata(&yaml);
        writer
            .write_metadata(&Metadata {
                name: "rosbag2".into(),
                metadata: BTreeMap::from([("serialized_metadata".into(), inner)]),
            })
            .expect("metadata");
        writer.finish().expect("finish");
        (writer.into_inner().into_inner(), yaml)
    }

    /// Writes the bag to $TPIK_ROS2_BAG_OUT when set, for tests/python/ros2_check.py; reads it
    /// back with the mcap crate in any case.
    #[test]
    fn writes_a_rosbag2() {
        let file_name = "tpik_0.mcap";
        let (mcap_bytes, yaml) = bag(file_name);
        let mut counts: BTreeMap<String, (u64, String)> = BTreeMap::new();
        for message in mcap::MessageStream::new(&mcap_bytes).expect("MCAP") {
            let message = message.expect("message");
            let schema = message.channel.schema.as_ref().expect("a schema");
            assert_eq!(schema.encoding, "ros2msg");
            assert_eq!(message.channel.message_encoding, "cdr");
            assert_eq!(&message.data[..4], &[0, 1, 0, 0]);
            let entry = counts
                .entry(message.channel.topic.clone())
                .or_insert((0, schema.name.clone()));
            entry.0 += 1;
        }
        let expected = [
            ("/scene", 1, "visualization_msgs/msg/MarkerArray"),
            ("/tf", FRAMES, "tf2_msgs/msg/TFMessage"),
            ("/tpik/activations", FRAMES, "tpik_msgs/msg/Activations"),
            ("/tpik/q", FRAMES, "sensor_msgs/msg/JointState"),
            (
                "/tpik/vehicle_velocity",
                FRAMES,
                "geometry_msgs/msg/TwistStamped",
            ),
        ];
        let got: Vec<(&str, u64, &str)> = counts
            .iter()
            .map(|(t, (n, s))| (t.as_str(), *n, s.as_str()))
            .collect();
        assert_eq!(got, expected);
        if let Some(dir) = std::env::var_os("TPIK_ROS2_BAG_OUT") {
            let dir = std::path::PathBuf::from(dir);
            std::fs::create_dir_all(&dir).expect("bag directory");
            std::fs::write(dir.join(file_name), &mcap_bytes).expect("MCAP file");
            std::fs::write(dir.join("metadata.yaml"), yaml).expect("metadata.yaml");
        }
    }
}
