//! What differs between the formats: the file, the schemas, the encodings of the messages.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use foxglove::schemas::{FrameTransforms, SceneUpdate};
use foxglove::{Context, Encode, McapWriteOptions, McapWriterHandle, Schema};
use nalgebra::Isometry3;

use super::{Body, LogError, LogFormat, Scene, SeriesGroup, foxglove as fox, protobuf, ros2};

/// The MCAP file of a bag: `<folder>/<folder name>_0.mcap`, as rosbag2 names it.
pub(super) fn bag_file(folder: &Path) -> PathBuf {
    let name = folder
        .file_name()
        .map_or_else(|| "log".into(), |n| n.to_string_lossy().into_owned());
    folder.join(format!("{name}_0.mcap"))
}

/// Creates the file (the bag's folder and file) and adds its writer to `context`.
pub(super) fn create(
    path: &Path,
    format: LogFormat,
    context: &Arc<Context>,
) -> Result<McapWriterHandle<BufWriter<File>>, LogError> {
    let io = |path: &Path| {
        let path = path.to_owned();
        move |source| LogError::Io { path, source }
    };
    let mut options = McapWriteOptions::new()
        .compression(Some(foxglove::McapCompression::Zstd))
        .compression_threads(0);
    let file = match format {
        LogFormat::Foxglove => File::create(path).map_err(io(path))?,
        LogFormat::Ros2 => {
            options = options.profile("ros2");
            std::fs::create_dir_all(path).map_err(io(path))?;
            let file = bag_file(path);
            File::create(&file).map_err(io(&file))?
        }
    };
    context
        .mcap_writer_with_options(options)
        .create(BufWriter::new(file))
        .map_err(|e| super::sdk_error(path, e))
}

/// The message encoding of the format's channels.
pub(super) fn encoding(format: LogFormat) -> &'static str {
    match format {
        LogFormat::Foxglove => "protobuf",
        LogFormat::Ros2 => "cdr",
    }
}

/// The schemas of /tf, /scene and each series group, in that order.
pub(super) fn schemas(format: LogFormat, scene: &Scene) -> Vec<Schema> {
    match format {
        LogFormat::Foxglove => {
            let known = [FrameTransforms::get_schema(), SceneUpdate::get_schema()];
            known
                .into_iter()
                .flatten()
                .chain(
                    scene
                        .series
                        .iter()
                        .map(|g| Schema::new(g.schema.clone(), "protobuf", protobuf::schema(g))),
                )
                .collect()
        }
        LogFormat::Ros2 => [ros2::tf_type(), ros2::scene_type()]
            .into_iter()
            .chain(scene.series.iter().map(|g| ros2::series_type(g, g.kind)))
            .map(|t| Schema::new(t.name, "ros2msg", t.definition.into_bytes()))
            .collect(),
    }
}

/// The scene's message.
pub(super) fn scene(format: LogFormat, bodies: &[Body]) -> Vec<u8> {
    match format {
        LogFormat::Foxglove => {
            let mut out = Vec::new();
            fox::scene_update(bodies).encode(&mut out).ok();
            out
        }
        LogFormat::Ros2 => ros2::scene(bodies),
    }
}

/// The message of the bodies' poses at `nanos`, into `out` (cleared).
pub(super) fn frame(
    format: LogFormat,
    nanos: u64,
    bodies: &[Body],
    poses: &[Isometry3<f64>],
    out: &mut Vec<u8>,
) {
    out.clear();
    match format {
        LogFormat::Foxglove => {
            // a Vec grows as needed: prost's encoding into it cannot fail
            fox::frame_transforms(nanos, bodies, poses).encode(out).ok();
        }
        LogFormat::Ros2 => *out = ros2::tf(nanos, bodies, poses),
    }
}

/// The message of a series group at `nanos`, into `out` (cleared).
pub(super) fn series(
    format: LogFormat,
    nanos: u64,
    group: &SeriesGroup,
    values: &[f64],
    out: &mut Vec<u8>,
) {
    match format {
        LogFormat::Foxglove => protobuf::encode(nanos, values, out),
        LogFormat::Ros2 => *out = ros2::series(nanos, group, group.kind, values),
    }
}

/// The user data of a topic's channel: rosbag2's QoS profiles and type hash in a bag.
pub(super) fn channel_metadata(format: LogFormat, topic: &str) -> BTreeMap<String, String> {
    match format {
        LogFormat::Foxglove => BTreeMap::new(),
        LogFormat::Ros2 => ros2::channel_metadata(topic),
    }
}

/// The path of the bag's metadata.yaml and its text.
pub(super) fn ros2_metadata(
    folder: &Path,
    start: u64,
    end: u64,
    topics: &[(String, String, u64)],
) -> (PathBuf, String) {
    let file = bag_file(folder);
    let name = file
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let yaml = ros2::metadata_yaml(&name, start, end, topics);
    (folder.join("metadata.yaml"), yaml)
}
