"""tpik-sim's log as a ROS 2 bag, read without ROS by `rosbags` (its own Jazzy type store):
every message deserialized, its values those examples/write_log.rs computes, serialized back
by rosbags to the same bytes; the standard types defined as Jazzy defines them; a TFMessage
built by rosbags from the expected values byte for byte the bag's; the bag's metadata, QoS and
MCAP records as rosbag2 writes them."""

from __future__ import annotations

import math
import subprocess
from pathlib import Path

import pytest
from mcap.reader import make_reader
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from ruamel.yaml import YAML
from rust_examples import example
from test_sim_log import BODIES, expected_pose, expected_series

ROOT = Path(__file__).resolve().parents[2]
FRAMES = 50
TYPES = {
    "/tf": "tf2_msgs/msg/TFMessage",
    "/scene": "visualization_msgs/msg/MarkerArray",
    "/tpik/activations": "tpik_msgs/msg/Activations",
    "/tpik/manipulability": "tpik_msgs/msg/Manipulability",
    "/tpik/q": "sensor_msgs/msg/JointState",
    "/tpik/vehicle_velocity": "geometry_msgs/msg/TwistStamped",
}
FIELDS = {
    "/tpik/activations": ["joint_limits", "manipulability"],
    "/tpik/manipulability": ["mu"],
}
# (frame, id, marker type, scale, rgba, z) of write_log's visuals: a box, a cylinder and a
# sphere 0.2 m up on one link (ids 0 and 1 of its namespace: RViz replaces a marker of the
# same namespace and id), a sphere
MARKERS = [
    ("vehicle", 0, 1, (1.5, 1.0, 0.6), (1.0, 0.8, 0.0, 1.0), 0.0),
    ("link1", 0, 3, (0.1, 0.1, 0.4), (0.5, 0.5, 0.5, 1.0), 0.0),
    ("link1", 1, 2, (0.12, 0.12, 0.12), (0.5, 0.5, 0.5, 1.0), 0.2),
    ("object", 0, 2, (0.3, 0.3, 0.3), (0.0, 0.0, 1.0, 1.0), 0.0),
]


def stamp_nanos(stamp):
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def xyz(v):
    return (v.x, v.y, v.z)


def xyzw(q):
    return (q.x, q.y, q.z, q.w)


def typestore_for(reader):
    """Jazzy's store with the bag's tpik types registered; asserts the bag's definitions of
    Jazzy's types are Jazzy's."""
    store = get_typestore(Stores.ROS2_JAZZY)
    new = {}
    for conn in reader.connections:
        assert conn.msgdef.data, f"{conn.topic} has no message definition"
        for name, fielddef in get_types_from_msg(conn.msgdef.data, conn.msgtype).items():
            if name in store.fielddefs:
                assert fielddef == store.fielddefs[name], f"{name} in {conn.topic} is not Jazzy's"
            else:
                assert name.startswith("tpik_msgs/"), name
                new[name] = fielddef
    store.register(new)
    return store


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    path = tmp_path_factory.mktemp("ros2") / "write_log"
    subprocess.run(example("write_log") + [str(path), "ros2"], cwd=ROOT, check=True)
    return path


@pytest.fixture(scope="module")
def read(bag):
    """The reader's connections, the type store and every (connection, time, raw, message)."""
    with Reader(bag) as reader:
        store = typestore_for(reader)
        messages = [
            (c, t, bytes(raw), store.deserialize_cdr(bytes(raw), c.msgtype))
            for c, t, raw in reader.messages()
        ]
        info = (reader.ros_distro, reader.message_count, reader.start_time, reader.end_time)
        connections = {c.topic: c for c in reader.connections}
    return connections, store, messages, info


def test_topics_types_counts_and_qos(read):
    connections, _, messages, (distro, count, start, end) = read
    assert distro == "jazzy"
    assert count == len(messages) == 1 + 5 * FRAMES
    assert (start, end) == (0, round((FRAMES - 1) * 0.1e9) + 1)  # rosbags adds 1 ns
    assert {t: c.msgtype for t, c in connections.items()} == TYPES
    for topic, conn in connections.items():
        assert conn.msgcount == (1 if topic == "/scene" else FRAMES), topic
        (qos,) = conn.ext.offered_qos_profiles
        depth, durability = {"/tf": (100, "VOLATILE"), "/scene": (1, "TRANSIENT_LOCAL")}.get(
            topic, (10, "VOLATILE")
        )
        assert (qos.depth, qos.durability.name, qos.reliability.name) == (
            depth,
            durability,
            "RELIABLE",
        ), topic


def test_every_message_round_trips_through_rosbags(read):
    _, store, messages, _ = read
    for conn, _, raw, msg in messages:
        assert bytes(store.serialize_cdr(msg, conn.msgtype)) == raw, conn.topic


def test_values(read):
    _, _, messages, _ = read
    seen = {topic: 0 for topic in TYPES}
    for conn, time, _, msg in messages:
        k = seen[conn.topic]
        seen[conn.topic] += 1
        if conn.topic == "/scene":
            assert time == 0
            continue
        assert time == round(k * 0.1 * 1e9), conn.topic
        t = time / 1e9
        stamp = stamp_nanos(
            msg.transforms[0].header.stamp if conn.topic == "/tf" else msg.header.stamp
        )
        assert stamp == time, conn.topic
        if conn.topic == "/tf":
            assert [tr.child_frame_id for tr in msg.transforms] == BODIES
            for b, tr in enumerate(msg.transforms):
                assert tr.header.frame_id == "world"
                position, quaternion = expected_pose(t, b)
                assert xyz(tr.transform.translation) == pytest.approx(position, abs=1e-12)
                assert xyzw(tr.transform.rotation) == pytest.approx(quaternion, abs=1e-12)
            continue
        expected = pytest.approx(expected_series(conn.topic, t), abs=1e-12)
        if conn.topic == "/tpik/q":
            assert list(msg.name) == ["shoulder", "elbow"]
            assert list(msg.position) == expected
            assert len(msg.velocity) == len(msg.effort) == 0
        elif conn.topic == "/tpik/vehicle_velocity":
            assert msg.header.frame_id == "vehicle"
            assert [*xyz(msg.twist.linear), *xyz(msg.twist.angular)] == expected
        else:
            assert [getattr(msg, f) for f in FIELDS[conn.topic]] == expected
    assert seen == {t: (1 if t == "/scene" else FRAMES) for t in TYPES}


def test_scene_markers(read):
    _, store, messages, _ = read
    (scene,) = [msg for conn, _, _, msg in messages if conn.topic == "/scene"]
    marker = store.types["visualization_msgs/msg/Marker"]
    assert len(scene.markers) == len(MARKERS)
    assert len({(m.ns, m.id) for m in scene.markers}) == len(MARKERS), "a marker replaced"
    for m, (frame, id, kind, scale, rgba, z) in zip(scene.markers, MARKERS):
        assert (m.header.frame_id, m.ns, m.id) == (frame, frame, id)
        assert (m.type, m.action) == (kind, marker.ADD)
        assert xyz(m.scale) == pytest.approx(scale)
        assert (m.color.r, m.color.g, m.color.b, m.color.a) == pytest.approx(rgba)
        assert (m.lifetime.sec, m.lifetime.nanosec) == (0, 0) and m.frame_locked is True
        assert xyz(m.pose.position) == (0.0, 0.0, z) and xyzw(m.pose.orientation) == (0, 0, 0, 1)
        assert len(m.points) == len(m.colors) == len(m.uv_coordinates) == 0
        assert m.texture_resource == m.text == m.mesh_resource == ""


def test_a_tf_message_built_by_rosbags_is_the_bags_bytes(read):
    """The layout (header, strings, alignment) against rosbags' own serializer: the TFMessage
    of t = 0.7 s built by rosbags from its values (checked against write_log's above)."""
    _, store, messages, _ = read
    (raw,) = [raw for conn, time, raw, _ in messages if conn.topic == "/tf" and time == 7 * 10**8]
    ours = store.deserialize_cdr(raw, "tf2_msgs/msg/TFMessage")
    ty = store.types
    stamp = ty["builtin_interfaces/msg/Time"](sec=0, nanosec=700_000_000)
    transforms = [
        ty["geometry_msgs/msg/TransformStamped"](
            header=ty["std_msgs/msg/Header"](stamp=stamp, frame_id="world"),
            child_frame_id=frame,
            transform=ty["geometry_msgs/msg/Transform"](
                translation=ty["geometry_msgs/msg/Vector3"](*xyz(tr.transform.translation)),
                rotation=ty["geometry_msgs/msg/Quaternion"](*xyzw(tr.transform.rotation)),
            ),
        )
        for frame, tr in zip(BODIES, ours.transforms)
    ]
    theirs = ty["tf2_msgs/msg/TFMessage"](transforms=transforms)
    assert bytes(store.serialize_cdr(theirs, "tf2_msgs/msg/TFMessage")) == raw
    assert math.isclose(ours.transforms[2].transform.translation.x, 1.5 + math.sin(0.7))


def test_the_mcap_file_as_rosbag2_writes_it(bag):
    (mcap_file,) = bag.glob("*.mcap")
    assert mcap_file.name == "write_log_0.mcap"
    with mcap_file.open("rb") as f:
        reader = make_reader(f)
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        assert all(s.encoding == "ros2msg" for s in summary.schemas.values())
        for channel in summary.channels.values():
            assert channel.message_encoding == "cdr"
            assert channel.metadata["topic_type_hash"] == ""
            qos = YAML(typ="safe").load(channel.metadata["offered_qos_profiles"])
            assert len(qos) == 1 and qos[0]["history"] == "keep_last"
        (record,) = [m for m in reader.iter_metadata() if m.name == "rosbag2"]
    inner = YAML(typ="safe").load(record.metadata["serialized_metadata"])
    outer = YAML(typ="safe").load((bag / "metadata.yaml").read_text())
    assert inner == outer["rosbag2_bagfile_information"]
