//! The simulation log: an MCAP file that Foxglove opens as it is.
//!
//! The bodies' poses go on [`TF_TOPIC`] as `foxglove.FrameTransforms` (parent [`WORLD_FRAME`]),
//! their shapes once on [`SCENE_TOPIC`] as a `foxglove.SceneUpdate` whose entities follow their
//! frames, and each [`SeriesGroup`] on its own topic with its own JSON schema, one number per
//! field, for the plot panel. Schemas are "jsonschema", messages "json", chunks zstd.

mod json;

use std::collections::{BTreeMap, HashSet};
use std::fmt;
use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};

use mcap::records::MessageHeader;
use mcap::{McapError, WriteOptions, Writer};
use nalgebra::{Isometry3, Vector3};

use json::Time;

/// The topic of the bodies' poses.
pub const TF_TOPIC: &str = "/tf";
/// The topic of the bodies' shapes.
pub const SCENE_TOPIC: &str = "/scene";
/// The frame the poses are given in: the parent of every body's frame.
pub const WORLD_FRAME: &str = "world";

const FRAME_TRANSFORMS: &str = "foxglove.FrameTransforms";
const SCENE_UPDATE: &str = "foxglove.SceneUpdate";
const FRAME_TRANSFORMS_SCHEMA: &str = include_str!("../../schemas/foxglove/FrameTransforms.json");
const SCENE_UPDATE_SCHEMA: &str = include_str!("../../schemas/foxglove/SceneUpdate.json");

/// A shape of a body's visual, in the body's frame.
#[derive(Debug, Clone, PartialEq)]
pub enum Geometry {
    /// A box of edges `size`, centred on its origin.
    Box {
        /// Its edges, m.
        size: Vector3<f64>,
    },
    /// A cylinder along its z, centred on its origin.
    Cylinder {
        /// Its radius, m.
        radius: f64,
        /// Its length along z, m.
        length: f64,
    },
    /// A sphere centred on its origin.
    Sphere {
        /// Its radius, m.
        radius: f64,
    },
}

/// A shape placed in a body's frame, with its rgba color in [0, 1].
#[derive(Debug, Clone, PartialEq)]
pub struct Visual {
    /// The shape.
    pub geometry: Geometry,
    /// Where it sits in the body's frame.
    pub origin: Isometry3<f64>,
    /// Red, green, blue, alpha, each in [0, 1].
    pub color: [f64; 4],
}

/// A rigid body of the scene: its frame id (a link name, "vehicle", "object", "seafloor") and
/// how it looks.
#[derive(Debug, Clone, PartialEq)]
pub struct Body {
    /// Its frame id.
    pub frame: String,
    /// Its shapes.
    pub visuals: Vec<Visual>,
}

/// What the log shows: the bodies (their poses are logged every frame, in this order) and the
/// time series, one channel per group.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Scene {
    /// The bodies, in the order of the poses given to every frame.
    pub bodies: Vec<Body>,
    /// The time series, one channel each.
    pub series: Vec<SeriesGroup>,
}

/// A channel of named scalar fields, e.g. topic "/tpik/activations", schema "tpik.Activations"
/// and the task names as fields.
#[derive(Debug, Clone, PartialEq)]
pub struct SeriesGroup {
    /// The channel's topic.
    pub topic: String,
    /// The name of its JSON schema.
    pub schema: String,
    /// The names of its fields, one number each per message.
    pub fields: Vec<String>,
}

/// Why the log refused a call or could not write.
#[derive(Debug)]
pub enum LogError {
    /// The file could not be created or written.
    Io {
        /// The log's path.
        path: PathBuf,
        /// What the operating system said.
        source: io::Error,
    },
    /// The scene cannot be logged as given (duplicate frames or topics, bad sizes or colors...).
    InvalidScene {
        /// What is wrong.
        reason: String,
    },
    /// A slice of the wrong length, e.g. not one pose per body.
    WrongLength {
        /// What was given.
        what: String,
        /// The length the scene needs.
        expected: usize,
        /// The length given.
        got: usize,
    },
    /// A NaN or infinite number, e.g. in "pose of body `wrist`" or "field `mu` of /tpik/mu".
    NonFinite {
        /// Which number.
        what: String,
        /// The time of the message, s.
        time: f64,
    },
    /// A time that is not finite, negative, or past the 2^32 s that MCAP's times hold.
    InvalidTime {
        /// The channel.
        topic: String,
        /// The time given, s.
        time: f64,
    },
    /// A time before the last one logged on the same topic.
    TimeBackwards {
        /// The channel.
        topic: String,
        /// The time given, s.
        time: f64,
        /// The last time logged on it, s.
        last: f64,
    },
    /// A series group index past the scene's groups.
    UnknownGroup {
        /// The index given.
        group: usize,
        /// How many groups the scene has.
        groups: usize,
    },
    /// The MCAP writer failed for another reason than I/O.
    Mcap(McapError),
    /// A message could not be serialized.
    Json(serde_json::Error),
}

impl fmt::Display for LogError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            LogError::Io { path, source } => write!(f, "log {}: {source}", path.display()),
            LogError::InvalidScene { reason } => write!(f, "scene cannot be logged: {reason}"),
            LogError::WrongLength {
                what,
                expected,
                got,
            } => write!(f, "{what}: expected {expected}, got {got}"),
            LogError::NonFinite { what, time } => {
                write!(f, "{what} is not finite at t = {time} s")
            }
            LogError::InvalidTime { topic, time } => write!(
                f,
                "time {time} s on {topic} is not a finite time in [0, 2^32) s"
            ),
            LogError::TimeBackwards { topic, time, last } => write!(
                f,
                "time {time} s on {topic} is before the last one logged there, {last} s"
            ),
            LogError::UnknownGroup { group, groups } => {
                write!(
                    f,
                    "series group {group} does not exist: the scene has {groups}"
                )
            }
            LogError::Mcap(e) => write!(f, "MCAP writer: {e}"),
            LogError::Json(e) => write!(f, "JSON serialization: {e}"),
        }
    }
}

impl std::error::Error for LogError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            LogError::Io { source, .. } => Some(source),
            LogError::Mcap(e) => Some(e),
            LogError::Json(e) => Some(e),
            _ => None,
        }
    }
}

/// A channel of the file and what was last logged on it.
struct Channel {
    id: u16,
    topic: String,
    schema: String,
    sequence: u32,
    last: Option<u64>,
}

/// An MCAP log being written. Dropping it finishes the file, as [`Log::finish`] does but
/// without reporting errors.
pub struct Log {
    path: PathBuf,
    writer: Option<Writer<BufWriter<File>>>,
    bodies: Vec<Body>,
    series: Vec<SeriesGroup>,
    /// /tf, /scene, then one per series group.
    channels: Vec<Channel>,
}

const TF: usize = 0;
const SCENE: usize = 1;
const SERIES: usize = 2;

impl Log {
    /// Creates the file, registers the schemas and channels, and writes the scene once: a
    /// SceneUpdate at time 0 whose entities never expire, each attached to its body's frame.
    pub fn create(path: &Path, scene: &Scene) -> Result<Log, LogError> {
        validate(scene)?;
        let file = File::create(path).map_err(|source| LogError::Io {
            path: path.to_owned(),
            source,
        })?;
        let options = WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .compression_threads(0);
        let writer =
            Writer::with_options(BufWriter::new(file), options).map_err(|e| mcap_error(path, e))?;
        let mut log = Log {
            path: path.to_owned(),
            writer: Some(writer),
            bodies: scene.bodies.clone(),
            series: scene.series.clone(),
            channels: Vec::new(),
        };
        log.add_channel(
            TF_TOPIC,
            FRAME_TRANSFORMS,
            FRAME_TRANSFORMS_SCHEMA.as_bytes(),
        )?;
        log.add_channel(SCENE_TOPIC, SCENE_UPDATE, SCENE_UPDATE_SCHEMA.as_bytes())?;
        for group in &scene.series {
            let schema = json::series_schema(group).map_err(LogError::Json)?;
            log.add_channel(&group.topic, &group.schema, &schema)?;
        }
        let update = json::scene_update(&log.bodies).map_err(LogError::Json)?;
        log.write(SCENE, 0, &update)?;
        Ok(log)
    }

    /// Logs the pose in the world of every body of the scene, in the scene's order, at `time`
    /// (s): one foxglove.FrameTransforms on [`TF_TOPIC`].
    pub fn frame(&mut self, time: f64, poses: &[Isometry3<f64>]) -> Result<(), LogError> {
        if poses.len() != self.bodies.len() {
            return Err(LogError::WrongLength {
                what: format!("poses on {TF_TOPIC} (one per body)"),
                expected: self.bodies.len(),
                got: poses.len(),
            });
        }
        let nanos = self.check_time(TF, time)?;
        for (body, pose) in self.bodies.iter().zip(poses) {
            if !finite_pose(pose) {
                return Err(LogError::NonFinite {
                    what: format!("pose of body `{}`", body.frame),
                    time,
                });
            }
        }
        let data =
            json::frame_transforms(Time::from_nanos(nanos), WORLD_FRAME, &self.bodies, poses)
                .map_err(LogError::Json)?;
        self.write(TF, nanos, &data)
    }

    /// Logs one message of series group `group` (an index into the scene's series) at `time`
    /// (s): its timestamp and `values`, one per field.
    pub fn series(&mut self, group: usize, time: f64, values: &[f64]) -> Result<(), LogError> {
        let Some(series) = self.series.get(group) else {
            return Err(LogError::UnknownGroup {
                group,
                groups: self.series.len(),
            });
        };
        if values.len() != series.fields.len() {
            return Err(LogError::WrongLength {
                what: format!("values of {} (one per field)", series.topic),
                expected: series.fields.len(),
                got: values.len(),
            });
        }
        let nanos = self.check_time(SERIES + group, time)?;
        for (field, value) in series.fields.iter().zip(values) {
            if !value.is_finite() {
                return Err(LogError::NonFinite {
                    what: format!("field `{field}` of {}", series.topic),
                    time,
                });
            }
        }
        let message = json::Series {
            time: Time::from_nanos(nanos),
            fields: &series.fields,
            values,
        };
        let data = serde_json::to_vec(&message).map_err(LogError::Json)?;
        self.write(SERIES + group, nanos, &data)
    }

    /// Ends the file: the last chunk, the summary and the footer.
    pub fn finish(mut self) -> Result<(), LogError> {
        self.close()
    }

    /// The topics written and their schema names, in channel order.
    pub fn topics(&self) -> Vec<(String, String)> {
        self.channels
            .iter()
            .map(|c| (c.topic.clone(), c.schema.clone()))
            .collect()
    }

    /// The path of the file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    fn add_channel(&mut self, topic: &str, schema: &str, data: &[u8]) -> Result<(), LogError> {
        let writer = active(&mut self.writer)?;
        let schema_id = writer
            .add_schema(schema, "jsonschema", data)
            .map_err(|e| mcap_error(&self.path, e))?;
        let id = writer
            .add_channel(schema_id, topic, "json", &BTreeMap::new())
            .map_err(|e| mcap_error(&self.path, e))?;
        self.channels.push(Channel {
            id,
            topic: topic.to_owned(),
            schema: schema.to_owned(),
            sequence: 0,
            last: None,
        });
        Ok(())
    }

    /// The time in nanoseconds, if it is valid and not before the channel's last one.
    fn check_time(&self, channel: usize, time: f64) -> Result<u64, LogError> {
        let channel = &self.channels[channel];
        // 2^32 s: the first time whose seconds do not fit Foxglove's u32.
        const END: f64 = 4_294_967_296e9;
        let nanos = (time * 1e9).round();
        if !(0.0..END).contains(&nanos) {
            return Err(LogError::InvalidTime {
                topic: channel.topic.clone(),
                time,
            });
        }
        let nanos = nanos as u64;
        match channel.last {
            Some(last) if nanos < last => Err(LogError::TimeBackwards {
                topic: channel.topic.clone(),
                time,
                last: last as f64 * 1e-9,
            }),
            _ => Ok(nanos),
        }
    }

    fn write(&mut self, channel: usize, nanos: u64, data: &[u8]) -> Result<(), LogError> {
        let c = &self.channels[channel];
        let header = MessageHeader {
            channel_id: c.id,
            sequence: c.sequence,
            log_time: nanos,
            publish_time: nanos,
        };
        active(&mut self.writer)?
            .write_to_known_channel(&header, data)
            .map_err(|e| mcap_error(&self.path, e))?;
        let c = &mut self.channels[channel];
        c.sequence = c.sequence.wrapping_add(1);
        c.last = Some(nanos);
        Ok(())
    }

    /// Finishes the MCAP writer and flushes the file, once.
    fn close(&mut self) -> Result<(), LogError> {
        let Some(mut writer) = self.writer.take() else {
            return Ok(());
        };
        writer.finish().map_err(|e| mcap_error(&self.path, e))?;
        writer.into_inner().flush().map_err(|source| LogError::Io {
            path: self.path.clone(),
            source,
        })
    }
}

impl Drop for Log {
    fn drop(&mut self) {
        let _ = self.close();
    }
}

/// The writer of a log that is not closed yet.
fn active(
    writer: &mut Option<Writer<BufWriter<File>>>,
) -> Result<&mut Writer<BufWriter<File>>, LogError> {
    writer
        .as_mut()
        .ok_or(LogError::Mcap(McapError::AttemptedWriteAfterFailure))
}

fn mcap_error(path: &Path, e: McapError) -> LogError {
    match e {
        McapError::Io(source) => LogError::Io {
            path: path.to_owned(),
            source,
        },
        e => LogError::Mcap(e),
    }
}

fn finite_pose(pose: &Isometry3<f64>) -> bool {
    pose.translation.vector.iter().all(|x| x.is_finite())
        && pose.rotation.coords.iter().all(|x| x.is_finite())
}

/// Checks what Foxglove needs of the scene and that it holds no number JSON cannot carry.
fn validate(scene: &Scene) -> Result<(), LogError> {
    let invalid = |reason: String| Err(LogError::InvalidScene { reason });
    let mut frames = HashSet::new();
    for body in &scene.bodies {
        if body.frame.is_empty() || body.frame == WORLD_FRAME {
            return invalid(format!("body frame `{}` is reserved", body.frame));
        }
        if !frames.insert(body.frame.as_str()) {
            return invalid(format!("two bodies have frame `{}`", body.frame));
        }
        for (k, visual) in body.visuals.iter().enumerate() {
            let what = format!("visual {k} of body `{}`", body.frame);
            let sizes: Vec<f64> = match &visual.geometry {
                Geometry::Box { size } => size.iter().copied().collect(),
                Geometry::Cylinder { radius, length } => vec![*radius, *length],
                Geometry::Sphere { radius } => vec![*radius],
            };
            if !sizes.iter().all(|s| s.is_finite() && *s >= 0.0) {
                return invalid(format!("{what}: sizes must be finite and non-negative"));
            }
            if !finite_pose(&visual.origin) {
                return invalid(format!("{what}: origin is not finite"));
            }
            if !visual.color.iter().all(|c| (0.0..=1.0).contains(c)) {
                return invalid(format!("{what}: color components must be in [0, 1]"));
            }
        }
    }
    let mut topics: HashSet<&str> = [TF_TOPIC, SCENE_TOPIC].into();
    for group in &scene.series {
        if group.topic.is_empty() || !topics.insert(group.topic.as_str()) {
            return invalid(format!("series topic `{}` is empty or taken", group.topic));
        }
        if group.schema.is_empty() || group.schema.starts_with("foxglove.") {
            return invalid(format!(
                "schema `{}` of {}: a name of its own is needed (not foxglove.*)",
                group.schema, group.topic
            ));
        }
        let mut fields = HashSet::new();
        for field in &group.fields {
            if field.is_empty() || field == "timestamp" || !fields.insert(field.as_str()) {
                return invalid(format!(
                    "field `{field}` of {} is empty, reserved or repeated",
                    group.topic
                ));
            }
        }
        let clash = scene
            .series
            .iter()
            .any(|other| other.schema == group.schema && other.fields != group.fields);
        if clash {
            return invalid(format!(
                "schema `{}` names groups of different fields",
                group.schema
            ));
        }
    }
    Ok(())
}
