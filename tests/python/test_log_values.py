"""A trident run's log, in both formats, against the run itself: every message of every
channel decoded (the Foxglove log by `mcap-protobuf-support` from the schemas in the file, the
ROS 2 bag by `rosbags`), each series value equal to the Run's array, bit for bit, and the
vehicle's logged pose equal to the Run's where their times meet."""

from __future__ import annotations

import json
import struct
import subprocess
import sys
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from tpik.sim import run_scenario

ROOT = Path(__file__).resolve().parents[2]
# each series topic's field names, as the Foxglove log's schemas have them
FIELD_NAMES: dict[str, list[str]] = {}
TWISTS = {
    "/tpik/vehicle_velocity": "vehicle_velocity",
    "/tpik/vehicle_reference": "vehicle_reference",
}
JOINTS = {
    "/tpik/q": ("q", "position"),
    "/tpik/qdot": ("qdot", "velocity"),
    "/tpik/qdot_reference": ("qdot_ref", "velocity"),
    "/tpik/torques": ("torques", "effort"),
}


def expected(run, topic, k):
    """The values the log holds for sample k on `topic`, from the Run's arrays."""
    if topic == "/tpik/activations":
        return [run.activations[name][k] for name in run.task_names]
    if topic in JOINTS:
        return list(getattr(run, JOINTS[topic][0])[k])
    if topic in TWISTS:
        return list(getattr(run, TWISTS[topic])[k])
    if topic == "/tpik/manipulability":
        mu = run.manipulability[k]
        return [0.0 if np.isnan(mu) else mu, run.manipulability_bound or 0.0]
    if topic == "/tpik/goal_error":
        return [run.ee_position_error[k], run.ee_angle_error[k]]
    if topic == "/tpik/thrusts":
        return list(run.thrusts[k])
    if topic == "/tpik/current":
        return list(run.current[k])
    raise AssertionError(f"unexpected topic {topic}")


SERIES = [
    "/tpik/activations",
    *JOINTS,
    *TWISTS,
    "/tpik/manipulability",
    "/tpik/goal_error",
    "/tpik/thrusts",
    "/tpik/current",
]


def foxglove_messages(path):
    """(topic, log time, [values] or the decoded message) of every message."""
    out = []
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, channel, message, decoded in reader.iter_decoded_messages():
            if channel.topic in SERIES:
                names = [f.name for f in decoded.DESCRIPTOR.fields][1:]
                FIELD_NAMES.setdefault(channel.topic, names)
                stamp = decoded.timestamp.seconds * 10**9 + decoded.timestamp.nanos
                assert stamp == message.log_time
                value = [getattr(decoded, n) for n in names]
            else:
                value = decoded
            out.append((channel.topic, message.log_time, value))
    return out


def ros2_messages(path):
    out = []
    with Reader(path) as reader:
        store = get_typestore(Stores.ROS2_JAZZY)
        for conn in reader.connections:
            types = get_types_from_msg(conn.msgdef.data, conn.msgtype)
            store.register({n: t for n, t in types.items() if n.startswith("tpik_msgs/")})
        for conn, time, raw in reader.messages():
            msg = store.deserialize_cdr(bytes(raw), conn.msgtype)
            topic = conn.topic
            if topic in JOINTS:
                value = list(getattr(msg, JOINTS[topic][1]))
            elif topic in TWISTS:
                tw = msg.twist
                value = [
                    tw.linear.x,
                    tw.linear.y,
                    tw.linear.z,
                    tw.angular.x,
                    tw.angular.y,
                    tw.angular.z,
                ]
            elif topic in SERIES:
                names = [n for n, _ in store.fielddefs[conn.msgtype][1]][1:]
                value = [getattr(msg, n) for n in names]
            else:
                value = msg
            if topic in SERIES:
                assert msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec == time
            out.append((topic, time, value))
    return out


@pytest.fixture(scope="module", params=["foxglove", "ros2"])
def logged(request, tmp_path_factory):
    path = tmp_path_factory.mktemp(request.param) / "trident"
    if request.param == "foxglove":
        path = path.with_suffix(".mcap")
    run = run_scenario("trident", seed=1, duration=3.0, log=path, log_format=request.param)
    read = foxglove_messages if request.param == "foxglove" else ros2_messages
    return request.param, run, read(path), path


def test_every_series_value_is_the_runs(logged):
    _, run, messages, _ = logged
    times = {round(t * 1e9): k for k, t in enumerate(run.time)}
    counts = Counter(topic for topic, _, _ in messages)
    assert {t: counts[t] for t in SERIES} == {t: len(run.time) for t in SERIES}
    for topic, time, value in messages:
        if topic in SERIES:
            k = times[time]
            assert value == expected(run, topic, k), (topic, run.time[k])


def test_the_vehicle_is_where_the_run_has_it(logged):
    """Frames are logged after a physics step (2 ms), samples every 10 ms: the logged pose
    is the Run's, interpolated to the frame's time, within what the vehicle moves in 1 ms."""
    form, run, messages, _ = logged
    position = run.vehicle_pose[:, :3, 3]
    frames = set()
    checked = 0
    for topic, time, msg in messages:
        if topic != "/tf":
            continue
        frames |= {tr.child_frame_id for tr in msg.transforms}
        (vehicle,) = [tr for tr in msg.transforms if tr.child_frame_id == "vehicle"]
        tau = time / 1e9
        if tau > run.time[-1]:
            continue
        t = vehicle.translation if form == "foxglove" else vehicle.transform.translation
        at = [np.interp(tau, run.time, position[:, i]) for i in range(3)]
        assert [t.x, t.y, t.z] == pytest.approx(at, abs=1e-3), tau
        checked += 1
    assert checked >= 100, checked
    # the scene draws what /tf places: every entity (marker) on a frame that /tf moves
    (scene,) = [msg for topic, _, msg in messages if topic == "/scene"]
    if form == "foxglove":
        drawn = {e.frame_id for e in scene.entities}
    else:
        drawn = {m.header.frame_id for m in scene.markers}
    assert drawn == frames
    assert {"vehicle", "object", "seafloor"} <= frames


def test_the_foxglove_layout_plots_what_the_log_has(logged):
    """docs/foxglove/tpik.json: every plotted `/topic.field` of the simulator's topics is a
    field of that topic's messages (the tpik-rt panel's are checked against its telemetry)."""
    form, _, messages, _ = logged
    if form != "foxglove":
        pytest.skip("the layout is for the Foxglove log")
    layout = json.loads((ROOT / "docs" / "foxglove" / "tpik.json").read_text())
    seen = {topic for topic, _, _ in messages}
    fields = {topic: set(names) for topic, names in FIELD_NAMES.items() if topic in seen}
    rt = {"cycle_ns", "wake_ns", "compute_ns", "reason"}
    paths = [p["value"] for panel in layout["configById"].values() for p in panel.get("paths", [])]
    assert len(paths) > 10
    for path in paths:
        topic, field = path.rsplit(".", 1)
        if topic == "/tpik_rt/timing":
            assert field in rt, path
        else:
            assert field in fields[topic], path
    assert layout["configById"]["3D!scene"]["followTf"] == "vehicle"


def test_the_scene_renders_from_the_log(logged, tmp_path):
    """scripts/render_scene.py draws the README's picture from a Foxglove log alone."""
    form, _, _, log = logged
    if form != "foxglove":
        pytest.skip("it reads the Foxglove log")
    out = tmp_path / "scene.png"
    subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "render_scene.py"), str(log), str(out)],
        check=True,
    )
    with out.open("rb") as f:
        head = f.read(24)
    assert head[:8] == b"\x89PNG\r\n\x1a\n"
    width, height = struct.unpack(">II", head[16:24])
    assert width > 600 and height > 400


def test_a_cooperative_run_logs_to_a_ros2_bag(tmp_path):
    """Two agents' log as a ROS 2 bag: both robots on /tf, each agent's cooperation and the
    pipe's internal force equal to the CoopRun's arrays, bit for bit."""
    path = tmp_path / "coop"
    run = run_scenario("cooperative_transport", duration=1.0, log=path, log_format="ros2")
    messages = ros2_messages(path)
    topics = {t for t, _, _ in messages}
    wanted = {"/tf", "/scene", "/tpik/a/cooperation", "/tpik/b/activations", "/tpik/object"}
    assert wanted | {"/tpik/link"} <= topics, topics
    frames = {tr.child_frame_id for t, _, m in messages if t == "/tf" for tr in m.transforms}
    assert {"a/vehicle", "b/vehicle", "payload"} <= frames
    for k, a in enumerate("ab"):
        hold = [m.hold for t, _, m in messages if t == f"/tpik/{a}/cooperation"]
        assert hold == list(run.hold[:, k])
    force = [m.internal_force for t, _, m in messages if t == "/tpik/object"]
    assert force == list(run.internal_force)
