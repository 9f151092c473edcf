//! The JSON bodies of the logged messages, in the shapes of Foxglove's schemas, and the JSON
//! schema of a series group. Every number given here has been checked finite by the caller.

use nalgebra::{Isometry3, Vector3};
use serde::Serialize;
use serde::ser::{SerializeMap, Serializer};
use serde_json::json;

use super::{Body, Geometry, SeriesGroup, Visual};

/// Foxglove's Time (and Duration): seconds and nanoseconds.
#[derive(Serialize, Clone, Copy)]
pub(super) struct Time {
    sec: u32,
    nsec: u32,
}

impl Time {
    pub(super) const ZERO: Time = Time { sec: 0, nsec: 0 };

    /// The time of `nanos` nanoseconds; `nanos` is below 2^32 s.
    pub(super) fn from_nanos(nanos: u64) -> Time {
        Time {
            sec: u32::try_from(nanos / 1_000_000_000).unwrap_or(u32::MAX),
            nsec: (nanos % 1_000_000_000) as u32,
        }
    }
}

#[derive(Serialize)]
struct Vec3 {
    x: f64,
    y: f64,
    z: f64,
}

impl From<&Vector3<f64>> for Vec3 {
    fn from(v: &Vector3<f64>) -> Vec3 {
        Vec3 {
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

impl From<&Isometry3<f64>> for Quaternion {
    fn from(pose: &Isometry3<f64>) -> Quaternion {
        let q = &pose.rotation.coords;
        Quaternion {
            x: q[0],
            y: q[1],
            z: q[2],
            w: q[3],
        }
    }
}

#[derive(Serialize)]
struct Pose {
    position: Vec3,
    orientation: Quaternion,
}

impl From<&Isometry3<f64>> for Pose {
    fn from(pose: &Isometry3<f64>) -> Pose {
        Pose {
            position: (&pose.translation.vector).into(),
            orientation: pose.into(),
        }
    }
}

#[derive(Serialize)]
struct FrameTransform<'a> {
    timestamp: Time,
    parent_frame_id: &'a str,
    child_frame_id: &'a str,
    translation: Vec3,
    rotation: Quaternion,
}

/// A foxglove.FrameTransforms: the pose of every body in `parent`.
pub(super) fn frame_transforms(
    time: Time,
    parent: &str,
    bodies: &[Body],
    poses: &[Isometry3<f64>],
) -> serde_json::Result<Vec<u8>> {
    #[derive(Serialize)]
    struct FrameTransforms<'a> {
        transforms: Vec<FrameTransform<'a>>,
    }
    let transforms = bodies
        .iter()
        .zip(poses)
        .map(|(body, pose)| FrameTransform {
            timestamp: time,
            parent_frame_id: parent,
            child_frame_id: &body.frame,
            translation: (&pose.translation.vector).into(),
            rotation: pose.into(),
        })
        .collect();
    serde_json::to_vec(&FrameTransforms { transforms })
}

#[derive(Serialize)]
struct Color {
    r: f64,
    g: f64,
    b: f64,
    a: f64,
}

impl From<&[f64; 4]> for Color {
    fn from(c: &[f64; 4]) -> Color {
        Color {
            r: c[0],
            g: c[1],
            b: c[2],
            a: c[3],
        }
    }
}

/// A CubePrimitive or a SpherePrimitive: both are a pose, a size and a color.
#[derive(Serialize)]
struct Solid {
    pose: Pose,
    size: Vec3,
    color: Color,
}

#[derive(Serialize)]
struct Cylinder {
    pose: Pose,
    size: Vec3,
    bottom_scale: f64,
    top_scale: f64,
    color: Color,
}

/// An array that the schema requires and this log leaves empty.
type Empty = [(); 0];

#[derive(Serialize)]
struct SceneEntity<'a> {
    timestamp: Time,
    frame_id: &'a str,
    id: &'a str,
    lifetime: Time,
    frame_locked: bool,
    metadata: Empty,
    arrows: Empty,
    cubes: Vec<Solid>,
    spheres: Vec<Solid>,
    cylinders: Vec<Cylinder>,
    lines: Empty,
    triangles: Empty,
    texts: Empty,
    models: Empty,
}

fn entity(body: &Body) -> SceneEntity<'_> {
    let mut entity = SceneEntity {
        timestamp: Time::ZERO,
        frame_id: &body.frame,
        id: &body.frame,
        lifetime: Time::ZERO,
        frame_locked: true,
        metadata: [],
        arrows: [],
        cubes: Vec::new(),
        spheres: Vec::new(),
        cylinders: Vec::new(),
        lines: [],
        triangles: [],
        texts: [],
        models: [],
    };
    for Visual {
        geometry,
        origin,
        color,
    } in &body.visuals
    {
        let pose = origin.into();
        let color = color.into();
        match *geometry {
            Geometry::Box { ref size } => entity.cubes.push(Solid {
                pose,
                size: size.into(),
                color,
            }),
            Geometry::Sphere { radius } => entity.spheres.push(Solid {
                pose,
                size: (&Vector3::repeat(2.0 * radius)).into(),
                color,
            }),
            Geometry::Cylinder { radius, length } => entity.cylinders.push(Cylinder {
                pose,
                size: (&Vector3::new(2.0 * radius, 2.0 * radius, length)).into(),
                bottom_scale: 1.0,
                top_scale: 1.0,
                color,
            }),
        }
    }
    entity
}

/// A foxglove.SceneUpdate at time 0 with one never-expiring entity per body, in its frame.
pub(super) fn scene_update(bodies: &[Body]) -> serde_json::Result<Vec<u8>> {
    #[derive(Serialize)]
    struct SceneUpdate<'a> {
        deletions: Empty,
        entities: Vec<SceneEntity<'a>>,
    }
    serde_json::to_vec(&SceneUpdate {
        deletions: [],
        entities: bodies.iter().map(entity).collect(),
    })
}

/// A message of a series group: its timestamp and one number per field, in the group's order.
pub(super) struct Series<'a> {
    pub(super) time: Time,
    pub(super) fields: &'a [String],
    pub(super) values: &'a [f64],
}

impl Serialize for Series<'_> {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let mut map = serializer.serialize_map(Some(1 + self.fields.len()))?;
        map.serialize_entry("timestamp", &self.time)?;
        for (field, value) in self.fields.iter().zip(self.values) {
            map.serialize_entry(field, value)?;
        }
        map.end()
    }
}

/// The JSON schema (draft 2020-12) of the messages of a series group.
pub(super) fn series_schema(group: &SeriesGroup) -> serde_json::Result<Vec<u8>> {
    let mut properties = serde_json::Map::new();
    properties.insert(
        "timestamp".into(),
        json!({
            "type": "object",
            "title": "time",
            "properties": {
                "sec": { "type": "integer", "minimum": 0 },
                "nsec": { "type": "integer", "minimum": 0, "maximum": 999_999_999 }
            },
            "description": "Timestamp of the values"
        }),
    );
    for field in &group.fields {
        properties.insert(field.clone(), json!({ "type": "number" }));
    }
    let required: Vec<&str> = std::iter::once("timestamp")
        .chain(group.fields.iter().map(String::as_str))
        .collect();
    serde_json::to_vec_pretty(&json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": group.schema,
        "description": "Named scalar fields logged by tpik-sim, with their time",
        "type": "object",
        "properties": properties,
        "required": required,
    }))
}
