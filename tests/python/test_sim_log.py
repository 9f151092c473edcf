"""tpik-sim's log for Foxglove, read with the `mcap` package and every message decoded by
`mcap-protobuf-support` from the protobuf schema its channel carries (independent of the Rust
side), its values compared with the formulas of the example that wrote it."""

from __future__ import annotations

import math
import subprocess
from collections import Counter
from pathlib import Path

import pytest
from google.protobuf.message import DecodeError
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory
from rust_examples import example

ROOT = Path(__file__).resolve().parents[2]
BODIES = ["vehicle", "link1", "object"]
SERIES = {
    "/tpik/activations": ("tpik.Activations", ["joint_limits", "manipulability"]),
    "/tpik/manipulability": ("tpik.Manipulability", ["mu"]),
    "/tpik/q": ("tpik.JointPositions", ["shoulder", "elbow"]),
    "/tpik/vehicle_velocity": ("tpik.BodyVelocity", ["vx", "vy", "vz", "wx", "wy", "wz"]),
}


def expected_series(topic, t):
    """What examples/write_log.rs logs at time t."""
    return {
        "/tpik/activations": [min(0.5 * t, 1.0), math.exp(-t)],
        "/tpik/manipulability": [0.02 + 0.01 * t],
        "/tpik/q": [0.3 * t, -0.1 * t],
        "/tpik/vehicle_velocity": [0.5 * t - 0.125 * j for j in range(6)],
    }[topic]


def expected_pose(t, b):
    """Body b's translation and quaternion (x, y, z, w) at time t, as write_log places them."""
    x, yaw = [(0.0, 0.0), (0.8, 0.5), (1.5, 0.0)][b]
    half = (yaw + 0.2 * t) / 2
    return (x + math.sin(t), 0.1 * t, -1.0), (0.0, 0.0, math.sin(half), math.cos(half))


@pytest.fixture(scope="module")
def log(tmp_path_factory):
    """The summary and every (schema, channel, message, decoded) of the example's log."""
    path = tmp_path_factory.mktemp("sim_log") / "log.mcap"
    subprocess.run(example("write_log") + [str(path)], cwd=ROOT, check=True)
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        messages = list(reader.iter_decoded_messages())
    return summary, messages


def nanos(stamp):
    return stamp.seconds * 10**9 + stamp.nanos


def test_channels_schemas_and_counts(log):
    summary, messages = log
    assert summary is not None and summary.statistics is not None
    topics = {c.topic: summary.schemas[c.schema_id] for c in summary.channels.values()}
    assert {t: s.name for t, s in topics.items()} == {
        "/tf": "foxglove.FrameTransforms",
        "/scene": "foxglove.SceneUpdate",
        **{t: name for t, (name, _) in SERIES.items()},
    }
    for channel in summary.channels.values():
        assert channel.message_encoding == "protobuf"
        assert summary.schemas[channel.schema_id].encoding == "protobuf"
    counts = Counter(channel.topic for _, channel, _, _ in messages)
    assert counts == {"/scene": 1, "/tf": 50, **{t: 50 for t in SERIES}}
    assert summary.statistics.message_count == len(messages)


def test_every_series_value_and_time(log):
    _, messages = log
    for _, channel, message, decoded in messages:
        if channel.topic not in SERIES:
            continue
        _, fields = SERIES[channel.topic]
        # the message has the timestamp and the fields, in order, and nothing else
        assert [f.name for f in decoded.DESCRIPTOR.fields] == ["timestamp", *fields]
        assert nanos(decoded.timestamp) == message.log_time
        t = message.log_time / 1e9
        got = [getattr(decoded, f) for f in fields]
        assert got == pytest.approx(expected_series(channel.topic, t), abs=1e-12), channel.topic


def test_poses_and_frames(log):
    _, messages = log
    tf = [(m, d) for _, c, m, d in messages if c.topic == "/tf"]
    for k, (message, decoded) in enumerate(tf):
        assert message.log_time == round(k * 0.1 * 1e9)
        t = message.log_time / 1e9
        assert [tr.child_frame_id for tr in decoded.transforms] == BODIES
        for b, tr in enumerate(decoded.transforms):
            assert tr.parent_frame_id == "world"
            assert nanos(tr.timestamp) == message.log_time
            position, quaternion = expected_pose(t, b)
            got = (tr.translation.x, tr.translation.y, tr.translation.z)
            assert got == pytest.approx(position, abs=1e-12)
            q = (tr.rotation.x, tr.rotation.y, tr.rotation.z, tr.rotation.w)
            assert q == pytest.approx(quaternion, abs=1e-12)


def test_scene_entities_follow_their_frames(log):
    _, messages = log
    (scene,) = [(m, d) for _, c, m, d in messages if c.topic == "/scene"]
    message, decoded = scene
    assert message.log_time == 0
    assert [e.frame_id for e in decoded.entities] == BODIES
    # each body's visuals in its entity: the link's cylinder and its sphere 0.2 m up
    shapes = [
        {"cubes": [((1.5, 1.0, 0.6), 0.0)]},
        {"cylinders": [((0.1, 0.1, 0.4), 0.0)], "spheres": [((0.12,) * 3, 0.2)]},
        {"spheres": [((0.3,) * 3, 0.0)]},
    ]
    for e, kinds in zip(decoded.entities, shapes):
        assert e.id == e.frame_id and e.frame_locked
        assert (e.lifetime.seconds, e.lifetime.nanos) == (0, 0)
        for other in ("cubes", "cylinders", "spheres", "arrows", "lines", "triangles", "texts"):
            got = getattr(e, other)
            assert len(got) == len(kinds.get(other, [])), (e.frame_id, other)
            for shape, (size, z) in zip(got, kinds.get(other, [])):
                assert (shape.size.x, shape.size.y, shape.size.z) == pytest.approx(size)
                assert shape.pose.position.z == pytest.approx(z)
    assert decoded.entities[0].cubes[0].color.g == pytest.approx(0.8)


def test_the_decoding_catches_broken_messages(log):
    """The checks above can fail: a message cut short is refused, a changed bit reads another
    value."""
    _, messages = log
    first = {}
    for _, channel, message, decoded in messages:
        first.setdefault(channel.topic, (message, decoded))
    message, decoded = first["/tf"]
    cls = type(decoded)
    with pytest.raises(DecodeError):
        cls.FromString(message.data[:-3])
    message, _ = first["/tpik/q"]
    shifted = bytearray(message.data)
    shifted[-1] ^= 0x40
    changed = type(first["/tpik/q"][1]).FromString(bytes(shifted))
    assert changed.elbow != first["/tpik/q"][1].elbow
