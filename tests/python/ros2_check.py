"""Reads the rosbag2 that tpik-sim's log::ros2 test writes and checks it with rosbags.

Usage: python ros2_check.py BAG_DIR, after
    TPIK_ROS2_BAG_OUT=BAG_DIR cargo test -p tpik-sim --lib log::ros2::tests::writes_a_rosbag2

Every message is deserialized with the ROS 2 Jazzy type store of rosbags (the tpik_msgs types
registered from the bag's own definitions), its values compared with those the test wrote
(computed here again), and serialized back by rosbags to the same bytes. The definitions in
the bag must parse to Jazzy's. One TFMessage is also built here from the expected values and
serialized by rosbags, byte for byte the bag's. Exits 1 on the first failure.
"""

import math
import sys
from pathlib import Path

import numpy as np
from mcap.reader import make_reader
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from ruamel.yaml import YAML

T0 = 1_500_000_000
DT = 50_000_000
FRAMES = 20
BODIES = ["vehicle", "link1", "object"]
TOL = 1e-12

# (frame, type, pose (translation, quaternion xyzw), scale, rgba) per visual, as the test's.
S45 = math.sin(math.pi / 4)
VISUALS = [
    ("vehicle", 1, ((0, 0, 0.1), (0, 0, 0, 1)), (1.5, 1.0, 0.5), (1.0, 0.5, 0.25, 1.0)),
    ("vehicle", 3, ((0.5, 0, 0), (S45, 0, 0, S45)), (0.25, 0.25, 0.75), (0.25, 0.25, 0.25, 0.5)),
    ("link1", 3, ((0, 0, 0.25), (0, 0, 0, 1)), (0.125, 0.125, 0.5), (0.75, 0.75, 0.75, 1.0)),
    ("object", 2, ((0, 0, 0), (0, 0, 0, 1)), (0.5, 0.5, 0.5), (0.0, 1.0, 0.0, 1.0)),
]

SERIES = {
    "/tpik/activations": (["joint_limits", "ee_pose", "attitude"], lambda k, j: 0.25 * k + j),
    "/tpik/q": (["q1", "q2", "q3", "q4"], lambda k, j: (k + j) / 8.0),
    "/tpik/vehicle_velocity": (
        ["vx", "vy", "vz", "wx", "wy", "wz"],
        lambda k, j: 0.5 * k - 0.125 * j,
    ),
}

TYPES = {
    "/tf": "tf2_msgs/msg/TFMessage",
    "/scene": "visualization_msgs/msg/MarkerArray",
    "/tpik/activations": "tpik_msgs/msg/Activations",
    "/tpik/q": "sensor_msgs/msg/JointState",
    "/tpik/vehicle_velocity": "geometry_msgs/msg/TwistStamped",
}

checks = 0


def check(ok, what):
    global checks
    if not ok:
        print(f"FAILED: {what}")
        sys.exit(1)
    checks += 1


def close(a, b, what):
    a, b = np.asarray(a, float), np.asarray(b, float)
    check(a.shape == b.shape and np.allclose(a, b, rtol=0, atol=TOL), f"{what}: {a} != {b}")


def pose(k, b):
    """Body b's pose at frame k: translation and quaternion (x, y, z, w)."""
    axis = np.array([1.0, 2.0, 2.0]) / 3.0
    angle = 0.1 * (k + 1.0) * (b + 1.0)
    s = math.sin(angle / 2)
    return (0.1 * k + b, -0.5 * b, 0.25 * k), (*(axis * s), math.cos(angle / 2))


def stamp_nanos(stamp):
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def xyz(v):
    return (v.x, v.y, v.z)


def xyzw(q):
    return (q.x, q.y, q.z, q.w)


def typestore_for(reader):
    """Jazzy's store with the bag's other types; the bag's definitions of Jazzy's types must
    be Jazzy's."""
    store = get_typestore(Stores.ROS2_JAZZY)
    new = {}
    for conn in reader.connections:
        check(conn.msgdef.data != "", f"{conn.topic} has a message definition")
        for name, fielddef in get_types_from_msg(conn.msgdef.data, conn.msgtype).items():
            if name in store.fielddefs:
                check(
                    fielddef == store.fielddefs[name],
                    f"the definition of {name} in {conn.topic}'s schema is Jazzy's:"
                    f"\n  bag:   {fielddef}\n  jazzy: {store.fielddefs[name]}",
                )
            else:
                check(name.startswith("tpik_msgs/"), f"{name} is a tpik type")
                new[name] = fielddef
    store.register(new)
    print(f"definitions: as Jazzy's; registered {sorted(new)}")
    return store


def check_tf(msg, nanos, k):
    check(len(msg.transforms) == len(BODIES), "one transform per body")
    for b, (t, frame) in enumerate(zip(msg.transforms, BODIES)):
        check(stamp_nanos(t.header.stamp) == nanos, "tf stamp is the log time")
        check(t.header.frame_id == "world", "tf parent")
        check(t.child_frame_id == frame, "tf child")
        translation, rotation = pose(k, b)
        close(xyz(t.transform.translation), translation, f"translation of {frame} at {k}")
        close(xyzw(t.transform.rotation), rotation, f"rotation of {frame} at {k}")


def check_scene(msg, store):
    marker_cls = store.types["visualization_msgs/msg/Marker"]
    check(len(msg.markers) == len(VISUALS), "one marker per visual")
    index = {}
    for m, (frame, kind, (position, orientation), scale, rgba) in zip(msg.markers, VISUALS):
        k = index.get(frame, 0)
        index[frame] = k + 1
        check(m.header.frame_id == frame and m.ns == frame and m.id == k, f"marker {frame}/{k}")
        check(stamp_nanos(m.header.stamp) == 0, "marker stamp 0")
        check(m.type == kind and m.action == marker_cls.ADD, f"marker {frame}/{k} type, action")
        close(xyz(m.pose.position), position, "marker position")
        close(xyzw(m.pose.orientation), orientation, "marker orientation")
        close(xyz(m.scale), scale, "marker scale")
        check((m.color.r, m.color.g, m.color.b, m.color.a) == rgba, "marker color")
        check(m.lifetime.sec == 0 and m.lifetime.nanosec == 0, "marker lifetime 0")
        check(m.frame_locked is True, "frame_locked")
        check(len(m.points) == 0 and len(m.colors) == 0 and len(m.uv_coordinates) == 0, "empty")
        check(m.texture_resource == "" and m.text == "" and m.mesh_resource == "", "empty strings")
        check(m.texture.format == "" and len(m.texture.data) == 0, "empty texture")
        check(m.mesh_file.filename == "" and len(m.mesh_file.data) == 0, "empty mesh_file")
        check(m.mesh_use_embedded_materials is False, "mesh_use_embedded_materials")


def check_series(topic, msg, nanos, k):
    fields, value = SERIES[topic]
    expected = [value(float(k), float(j)) for j in range(len(fields))]
    check(stamp_nanos(msg.header.stamp) == nanos, f"{topic} stamp is the log time")
    if topic == "/tpik/activations":
        check(msg.header.frame_id == "", "activations frame")
        check([getattr(msg, f) for f in fields] == expected, f"activations at {k}")
    elif topic == "/tpik/q":
        check(msg.header.frame_id == "", "joint state frame")
        check(list(msg.name) == fields, "joint names")
        check(list(msg.position) == expected, f"positions at {k}")
        check(len(msg.velocity) == 0 and len(msg.effort) == 0, "no velocity, effort")
    else:
        check(msg.header.frame_id == "vehicle", "twist frame")
        got = [*xyz(msg.twist.linear), *xyz(msg.twist.angular)]
        check(got == expected, f"twist at {k}")


def rosbags_tf_bytes(store, k):
    """The TFMessage of frame k built from the expected values, serialized by rosbags."""
    t = store.types
    nanos = T0 + k * DT
    stamp = t["builtin_interfaces/msg/Time"](sec=nanos // 10**9, nanosec=nanos % 10**9)
    transforms = []
    for b, frame in enumerate(BODIES):
        (x, y, z), (qx, qy, qz, qw) = pose(k, b)
        transforms.append(
            t["geometry_msgs/msg/TransformStamped"](
                header=t["std_msgs/msg/Header"](stamp=stamp, frame_id="world"),
                child_frame_id=frame,
                transform=t["geometry_msgs/msg/Transform"](
                    translation=t["geometry_msgs/msg/Vector3"](x=x, y=y, z=z),
                    rotation=t["geometry_msgs/msg/Quaternion"](x=qx, y=qy, z=qz, w=qw),
                ),
            )
        )
    message = t["tf2_msgs/msg/TFMessage"](transforms=transforms)
    return bytes(store.serialize_cdr(message, "tf2_msgs/msg/TFMessage"))


def main():
    bag = Path(sys.argv[1])
    with Reader(bag) as reader:
        check(reader.ros_distro == "jazzy", "ros_distro")
        check(reader.message_count == 1 + 4 * FRAMES, "message count")
        check(reader.start_time == T0, "start time")
        check(reader.end_time == T0 + (FRAMES - 1) * DT + 1, "end time (rosbags adds 1 ns)")
        conns = {c.topic: c for c in reader.connections}
        check({t: c.msgtype for t, c in conns.items()} == TYPES, "topics and types")
        for topic, conn in conns.items():
            check(conn.msgcount == (1 if topic == "/scene" else FRAMES), f"{topic} count")
            (qos,) = conn.ext.offered_qos_profiles
            depth, durability = {"/tf": (100, "VOLATILE"), "/scene": (1, "TRANSIENT_LOCAL")}.get(
                topic, (10, "VOLATILE")
            )
            check(qos.depth == depth and qos.durability.name == durability, f"{topic} QoS {qos}")
            check(qos.reliability.name == "RELIABLE", f"{topic} reliable")
        store = typestore_for(reader)

        seen = {topic: 0 for topic in TYPES}
        first_tf = None
        for conn, timestamp, raw in reader.messages():
            raw = bytes(raw)
            msg = store.deserialize_cdr(raw, conn.msgtype)
            again = bytes(store.serialize_cdr(msg, conn.msgtype))
            check(
                again == raw,
                f"rosbags serializes {conn.topic} #{seen[conn.topic]} to the same bytes",
            )
            if conn.topic == "/scene":
                check(timestamp == T0, "scene log time")
                check_scene(msg, store)
            else:
                k = seen[conn.topic]
                check(timestamp == T0 + k * DT, f"{conn.topic} log time")
                if conn.topic == "/tf":
                    check_tf(msg, timestamp, k)
                    first_tf = raw if k == 0 else first_tf
                else:
                    check_series(conn.topic, msg, timestamp, k)
            seen[conn.topic] += 1
        check(seen == {t: (1 if t == "/scene" else FRAMES) for t in TYPES}, f"all read: {seen}")

        theirs = rosbags_tf_bytes(store, 0)
        same = theirs == first_tf
        print(
            f"TFMessage of frame 0: tpik {len(first_tf)} bytes, rosbags {len(theirs)} bytes,"
            f" {'identical' if same else 'DIFFERENT'}"
        )
        if not same:
            diff = next(i for i, (a, b) in enumerate(zip(first_tf, theirs)) if a != b)
            print(f"  first difference at byte {diff}")
            print(f"  tpik:    {first_tf.hex()}")
            print(f"  rosbags: {theirs.hex()}")
        check(same, "the TFMessage bytes are rosbags' bytes")

    # The MCAP file alone: rosbags takes the QoS from the channels' metadata this way.
    (mcap_file,) = bag.glob("*.mcap")
    with Reader(mcap_file) as reader:
        for conn in reader.connections:
            (qos,) = conn.ext.offered_qos_profiles
            check(qos.depth == conns[conn.topic].ext.offered_qos_profiles[0].depth, "channel QoS")
        check(sum(1 for _ in reader.messages()) == 1 + 4 * FRAMES, "messages of the MCAP file")

    # The records rosbag2's MCAP storage writes, read with the mcap package.
    with mcap_file.open("rb") as f:
        mcap = make_reader(f)
        check(mcap.get_header().profile == "ros2", "MCAP profile ros2")
        summary = mcap.get_summary()
        check(all(s.encoding == "ros2msg" for s in summary.schemas.values()), "ros2msg schemas")
        for channel in summary.channels.values():
            check(channel.message_encoding == "cdr", "cdr channels")
            check(channel.metadata["topic_type_hash"] == "", "no type hash")
            qos = YAML(typ="safe").load(channel.metadata["offered_qos_profiles"])
            check(len(qos) == 1 and qos[0]["history"] == "keep_last", "channel QoS as YAML")
        (record,) = [m for m in mcap.iter_metadata() if m.name == "rosbag2"]
        inner = YAML(typ="safe").load(record.metadata["serialized_metadata"])
        outer = YAML(typ="safe").load((bag / "metadata.yaml").read_text())
        check(inner == outer["rosbag2_bagfile_information"], "the file's copy of the metadata")

    print(f"ros2_check: {bag}: {sum(seen.values())} messages; {checks} passed, 0 failed")


if __name__ == "__main__":
    main()
