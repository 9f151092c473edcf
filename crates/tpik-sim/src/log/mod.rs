//! The simulation log, written by the Foxglove SDK: an MCAP file that Foxglove opens as it
//! is, a ROS 2 bag ([`LogFormat::Ros2`]), and the same channels served live to Foxglove
//! ([`LogOptions::live`]).
//!
//! The bodies' poses go on [`TF_TOPIC`] as `foxglove.FrameTransforms` (parent [`WORLD_FRAME`]),
//! their shapes once on [`SCENE_TOPIC`] as a `foxglove.SceneUpdate` whose entities follow their
//! frames, and each [`SeriesGroup`] on its own topic as a protobuf message of its own, one
//! `double` per field, for the plot panel. Messages are protobuf, chunks zstd.

mod foxglove;
mod live;
mod protobuf;
mod ros2;
mod writer;

use std::collections::HashSet;
use std::fmt;
use std::fs::File;
use std::io::{self, BufWriter};
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use ::foxglove::{Context, FoxgloveError, McapWriterHandle, PartialMetadata, RawChannel};
use nalgebra::Isometry3;

/// The topic of the bodies' poses.
pub const TF_TOPIC: &str = "/tf";
/// The topic of the bodies' shapes.
pub const SCENE_TOPIC: &str = "/scene";
/// The frame the poses are given in: the parent of every body's frame.
pub const WORLD_FRAME: &str = "world";

/// A shape of a body's visual, in the body's frame: the shapes the water acts on (boxes,
/// cylinders along their z, spheres, each centred on its origin).
pub use crate::water::hydrodynamics::Shape as Geometry;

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
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SeriesGroup {
    /// The channel's topic.
    pub topic: String,
    /// The name of its JSON schema.
    pub schema: String,
    /// The names of its fields, one number each per message.
    pub fields: Vec<String>,
    /// What it is, for the formats with a standard message for it.
    pub kind: SeriesKind,
}

/// What a series group holds, for the formats that have a standard message for it: a ROS 2
/// bag carries joint values as sensor_msgs/JointState and a twist as geometry_msgs/TwistStamped
/// (Foxglove's log gives every group a message of its own, named by its fields).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SeriesKind {
    /// Named numbers: a message of its own.
    #[default]
    Fields,
    /// Joint positions, the fields naming the joints.
    JointPositions,
    /// Joint velocities, the fields naming the joints.
    JointVelocities,
    /// Joint torques or forces, the fields naming the joints.
    JointEfforts,
    /// A body's twist: six fields, linear (m/s) then angular (rad/s), in the body's frame.
    Twist,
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
    /// A time that is not finite, negative, or past the 2^31 s that ROS 2's times hold.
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
    /// The live server could not start, e.g. its address is taken.
    Live {
        /// The address asked for.
        address: SocketAddr,
        /// What failed.
        reason: String,
    },
    /// The Foxglove SDK failed for another reason than I/O.
    Foxglove(FoxgloveError),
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
                "time {time} s on {topic} is not a finite time in [0, 2^31) s"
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
            LogError::Live { address, reason } => {
                write!(f, "live server on ws://{address}: {reason}")
            }
            LogError::Foxglove(e) => write!(f, "Foxglove SDK: {e}"),
        }
    }
}

impl std::error::Error for LogError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            LogError::Io { source, .. } => Some(source),
            LogError::Foxglove(e) => Some(e),
            _ => None,
        }
    }
}

/// How the log is written.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum LogFormat {
    /// One MCAP file of protobuf messages with Foxglove's schemas (`<name>.mcap`).
    #[default]
    Foxglove,
    /// A rosbag2 folder (`metadata.yaml` and one MCAP file of CDR messages), standard ROS 2
    /// messages where they exist and tpik's own, defined in the bag, for the rest.
    Ros2,
}

impl std::str::FromStr for LogFormat {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "foxglove" => Ok(LogFormat::Foxglove),
            "ros2" => Ok(LogFormat::Ros2),
            other => Err(format!("log format `{other}` is not one of foxglove, ros2")),
        }
    }
}

/// Where a log goes besides its file.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct LogOptions {
    /// The encoding of the file.
    pub format: LogFormat,
    /// Serve the channels on the Foxglove SDK's WebSocket server at this address (port 0:
    /// any free port, see [`Log::live_address`]) while they are written.
    pub live: Option<SocketAddr>,
}

/// A channel and what was last logged on it.
struct Channel {
    raw: Arc<RawChannel>,
    topic: String,
    schema: String,
    last: Option<u64>,
    count: u64,
}

impl Channel {
    fn write(&mut self, nanos: u64, data: &[u8]) {
        self.raw
            .log_with_meta(data, PartialMetadata::with_log_time(nanos));
        self.last = Some(nanos);
        self.count += 1;
    }
}

/// The MCAP file of a log at `path`: the file itself, or the bag's in its folder.
pub fn mcap_file(path: &Path, format: LogFormat) -> PathBuf {
    match format {
        LogFormat::Foxglove => path.to_owned(),
        LogFormat::Ros2 => writer::bag_file(path),
    }
}

/// A log being written. Dropping it finishes the file, as [`Log::finish`] does but without
/// reporting errors.
///
/// ```
/// use nalgebra::{Isometry3, Vector3};
/// use tpik_sim::log::{Body, Geometry, Log, Scene, SeriesGroup, Visual};
///
/// let scene = Scene {
///     bodies: vec![Body {
///         frame: "vehicle".into(),
///         visuals: vec![Visual {
///             geometry: Geometry::Box { size: Vector3::new(1.5, 1.0, 0.6) },
///             origin: Isometry3::identity(),
///             color: [1.0, 0.8, 0.0, 1.0],
///         }],
///     }],
///     series: vec![SeriesGroup {
///         topic: "/depth".into(),
///         schema: "demo.Depth".into(),
///         fields: vec!["z".into()],
///         ..Default::default()
///     }],
/// };
/// let path = std::env::temp_dir().join("tpik-doc-log.mcap");
/// let mut log = Log::create(&path, &scene)?;
/// for k in 0..10 {
///     let t = 0.1 * k as f64;
///     log.frame(t, &[Isometry3::translation(0.0, 0.0, -t)])?;
///     log.series(0, t, &[-t])?;
/// }
/// log.finish()?; // /tf, /scene and /depth, for Foxglove
/// # Ok::<(), tpik_sim::log::LogError>(())
/// ```
pub struct Log {
    path: Option<PathBuf>,
    format: LogFormat,
    context: Arc<Context>,
    mcap: Option<McapWriterHandle<BufWriter<File>>>,
    live: Option<live::Server>,
    bodies: Vec<Body>,
    series: Vec<SeriesGroup>,
    /// /tf, /scene, then one per series group.
    channels: Vec<Channel>,
    /// The scene's message, sent again every second to viewers that joined late.
    scene: Vec<u8>,
    next_scene: u64,
    buffer: Vec<u8>,
}

const TF: usize = 0;
const SCENE: usize = 1;
const SERIES: usize = 2;

impl Log {
    /// Creates the file, registers the schemas and channels, and writes the scene once: a
    /// SceneUpdate at time 0 whose entities never expire, each attached to its body's frame.
    pub fn create(path: &Path, scene: &Scene) -> Result<Log, LogError> {
        Log::open(Some(path), scene, &LogOptions::default())
    }

    /// [`create`](Self::create) in the format of `options`, to a file or (with `path` `None`)
    /// to the live server alone. With [`LogFormat::Ros2`] `path` is the bag's folder.
    pub fn open(path: Option<&Path>, scene: &Scene, options: &LogOptions) -> Result<Log, LogError> {
        validate(scene)?;
        let context = Context::new();
        let live = match options.live {
            Some(address) => Some(live::Server::start(&context, address)?),
            None => None,
        };
        let mcap = match path {
            Some(path) => Some(writer::create(path, options.format, &context)?),
            None => None,
        };
        let mut log = Log {
            path: path.map(Path::to_owned),
            format: options.format,
            context,
            mcap,
            live,
            bodies: scene.bodies.clone(),
            series: scene.series.clone(),
            channels: Vec::new(),
            scene: writer::scene(options.format, &scene.bodies),
            next_scene: 1_000_000_000,
            buffer: Vec::new(),
        };
        let schemas = writer::schemas(options.format, scene);
        for (topic, schema) in [TF_TOPIC, SCENE_TOPIC]
            .into_iter()
            .chain(scene.series.iter().map(|g| g.topic.as_str()))
            .zip(schemas)
        {
            log.add_channel(topic, schema)?;
        }
        log.channels[SCENE].write(0, &log.scene);
        Ok(log)
    }

    /// Logs the pose in the world of every body of the scene, in the scene's order, at `time`
    /// (s): one foxglove.FrameTransforms (tf2_msgs/TFMessage in a ROS 2 bag) on [`TF_TOPIC`].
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
        if self.live.is_some() && nanos >= self.next_scene {
            self.channels[SCENE].write(nanos, &self.scene);
            self.next_scene = nanos + 1_000_000_000;
        }
        writer::frame(self.format, nanos, &self.bodies, poses, &mut self.buffer);
        self.channels[TF].write(nanos, &self.buffer);
        Ok(())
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
        writer::series(self.format, nanos, series, values, &mut self.buffer);
        self.channels[SERIES + group].write(nanos, &self.buffer);
        Ok(())
    }

    /// Ends the file (the last chunk, the summary and the footer; the bag's metadata.yaml)
    /// and stops the live server.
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

    /// The path of the file (the bag's folder), if it writes one.
    pub fn path(&self) -> Option<&Path> {
        self.path.as_deref()
    }

    /// The address the live server listens on, if it runs.
    pub fn live_address(&self) -> Option<SocketAddr> {
        self.live.as_ref().map(live::Server::address)
    }

    fn add_channel(&mut self, topic: &str, schema: ::foxglove::Schema) -> Result<(), LogError> {
        let name = schema.name.clone();
        let raw = self
            .context
            .channel_builder(topic)
            .message_encoding(writer::encoding(self.format))
            .metadata(writer::channel_metadata(self.format, topic))
            .schema(schema)
            .build_raw()
            .map_err(LogError::Foxglove)?;
        self.channels.push(Channel {
            raw,
            topic: topic.to_owned(),
            schema: name,
            last: None,
            count: 0,
        });
        Ok(())
    }

    /// The time in nanoseconds, if it is valid and not before the channel's last one.
    fn check_time(&self, channel: usize, time: f64) -> Result<u64, LogError> {
        let channel = &self.channels[channel];
        // 2^31 s: the first time whose seconds ROS 2's i32 does not hold.
        const END: f64 = 2_147_483_648e9;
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

    /// Finishes the file and stops the server, once.
    fn close(&mut self) -> Result<(), LogError> {
        if let Some(server) = self.live.take() {
            server.stop();
        }
        let Some(mcap) = self.mcap.take() else {
            return Ok(());
        };
        let path = self.path.clone().unwrap_or_default();
        let bag = (self.format == LogFormat::Ros2).then(|| {
            let topics: Vec<(String, String, u64)> = self
                .channels
                .iter()
                .map(|c| (c.topic.clone(), c.schema.clone(), c.count))
                .collect();
            // the scene, logged at 0 when the log opened, is the first message
            let end = self
                .channels
                .iter()
                .filter_map(|c| c.last)
                .max()
                .unwrap_or(0);
            writer::ros2_metadata(&path, 0, end, &topics)
        });
        if let Some((_, yaml)) = &bag {
            // rosbag2 keeps a copy of metadata.yaml in the file, as a metadata record
            let record = [(
                "serialized_metadata".to_owned(),
                ros2::serialized_metadata(yaml),
            )]
            .into();
            mcap.write_metadata("rosbag2", record)
                .map_err(|e| sdk_error(&path, e))?;
        }
        let file = mcap.close().map_err(|e| sdk_error(&path, e))?;
        file.into_inner()
            .map_err(|e| LogError::Io {
                path: path.clone(),
                source: e.into_error(),
            })?
            .sync_data()
            .map_err(|source| LogError::Io {
                path: path.clone(),
                source,
            })?;
        if let Some((file, yaml)) = bag {
            std::fs::write(&file, yaml).map_err(|source| LogError::Io { path: file, source })?;
        }
        Ok(())
    }
}

impl Drop for Log {
    fn drop(&mut self) {
        let _ = self.close();
    }
}

fn sdk_error(path: &Path, e: FoxgloveError) -> LogError {
    match e {
        FoxgloveError::IoError(source) => LogError::Io {
            path: path.to_owned(),
            source,
        },
        FoxgloveError::McapError(::mcap::McapError::Io(source)) => LogError::Io {
            path: path.to_owned(),
            source,
        },
        // the SDK's writer keeps a failed write's cause to itself (it logs it with `tracing`)
        FoxgloveError::McapError(::mcap::McapError::AttemptedWriteAfterFailure) => LogError::Io {
            path: path.to_owned(),
            source: io::Error::other("a write failed during the run: the file is incomplete"),
        },
        e => LogError::Foxglove(e),
    }
}

fn finite_pose(pose: &Isometry3<f64>) -> bool {
    pose.translation.vector.iter().all(|x| x.is_finite())
        && pose.rotation.coords.iter().all(|x| x.is_finite())
}

/// Checks what Foxglove and ROS 2 need of the scene: unique frames and topics, names each format
/// takes, finite sizes and poses, colors in [0, 1].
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
        if !message_name(&group.schema) || group.schema.starts_with("foxglove.") {
            return invalid(format!(
                "schema `{}` of {}: a name of its own is needed, `package.Message` (not \
                 foxglove.*: lowercase package, message starting with a capital)",
                group.schema, group.topic
            ));
        }
        let mut fields = HashSet::new();
        for field in &group.fields {
            if !field_name(field)
                || field == "timestamp"
                || field == "header"
                || !fields.insert(field.as_str())
            {
                return invalid(format!(
                    "field `{field}` of {} is not a name (a lowercase letter, then lowercase \
                     letters, digits, `_`), reserved (timestamp, header) or repeated",
                    group.topic
                ));
            }
        }
        if group.kind == SeriesKind::Twist && group.fields.len() != 6 {
            return invalid(format!(
                "{}: a twist has 6 fields (linear then angular), not {}",
                group.topic,
                group.fields.len()
            ));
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

/// A protobuf and ROS 2 field name: a lowercase letter, then lowercase letters, digits, `_`.
fn field_name(name: &str) -> bool {
    let mut chars = name.chars();
    chars.next().is_some_and(|c| c.is_ascii_lowercase())
        && chars.all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_')
}

/// `package.Message`: a field name, a dot, a capital letter then letters and digits.
fn message_name(name: &str) -> bool {
    name.split_once('.').is_some_and(|(package, message)| {
        let mut chars = message.chars();
        field_name(package)
            && chars.next().is_some_and(|c| c.is_ascii_uppercase())
            && chars.all(|c| c.is_ascii_alphanumeric())
    })
}
