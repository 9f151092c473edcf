"""`tpik --live`: a WebSocket client (the `websockets` package, speaking Foxglove's
`foxglove.sdk.v1` protocol) connects while the simulated mission runs, sees the log's
channels advertised, subscribes, and receives /tf, /scene and the activations as they are
simulated, each decoded from the protobuf schema the server advertised."""

from __future__ import annotations

import asyncio
import base64
import json
import socket
import struct
import subprocess
import time

import pytest
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from rust_examples import binary, example

websockets = pytest.importorskip("websockets")

SUBSCRIBE = ["/tf", "/scene", "/tpik/activations"]


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def message_class(channel):
    """The protobuf class of an advertised channel, from its schema (a FileDescriptorSet)."""
    assert channel["encoding"] == "protobuf" and channel["schemaEncoding"] == "protobuf"
    files = descriptor_pb2.FileDescriptorSet.FromString(base64.b64decode(channel["schema"]))
    pool = descriptor_pool.DescriptorPool()
    for f in files.file:
        pool.Add(f)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(channel["schemaName"]))


async def watch(port, process, wanted, subscribe=SUBSCRIBE, decode=None):
    """Connects (retrying while the run starts), subscribes to `subscribe` and collects
    (topic, log time, message, whether the run was still going) until `wanted` of each."""
    decode = decode or (lambda channel, data: message_class(channel).FromString(data))
    deadline = time.monotonic() + 60
    while True:
        try:
            ws = await websockets.connect(
                f"ws://127.0.0.1:{port}", subprotocols=["foxglove.sdk.v1"], max_size=None
            )
            break
        except OSError:
            assert process.poll() is None, "tpik exited before the server could be reached"
            assert time.monotonic() < deadline, "the live server never listened"
            await asyncio.sleep(0.05)
    async with ws:
        assert ws.subprotocol == "foxglove.sdk.v1"
        channels = {}
        got = []
        subscribed = {}
        while min((sum(1 for g in got if g[0] == t) for t in subscribe), default=0) < wanted:
            frame = await asyncio.wait_for(ws.recv(), timeout=30)
            if isinstance(frame, str):
                op = json.loads(frame)
                if op["op"] == "serverInfo":
                    assert op["name"] in ("tpik", "tpik-rt")
                elif op["op"] == "advertise":
                    for c in op["channels"]:
                        channels[c["topic"]] = c
                    new = [t for t in subscribe if t in channels and t not in subscribed.values()]
                    subs = []
                    for t in new:
                        sid = len(subscribed) + 1
                        subscribed[sid] = t
                        subs.append({"id": sid, "channelId": channels[t]["id"]})
                    if subs:
                        await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
                continue
            assert frame[0] == 0x01, f"opcode {frame[0]}"
            sid, log_time = struct.unpack_from("<IQ", frame, 1)
            topic = subscribed[sid]
            decoded = decode(channels[topic], frame[13:])
            got.append((topic, log_time, decoded, process.poll() is None))
    return channels, got


def test_a_client_watches_the_mission_while_it_runs(tmp_path):
    port = free_port()
    process = subprocess.Popen(
        binary("tpik")
        + ["--live", f"127.0.0.1:{port}", "--speed", "1", "--duration", "120", "--no-log"]
        + ["--no-plots", "--out", str(tmp_path)],
        stdout=subprocess.PIPE,
        text=True,
    )
    # a run far longer than the client needs, stopped once the client has what it waited for
    try:
        channels, got = asyncio.run(watch(port, process, wanted=2))
    finally:
        process.terminate()
        stdout, _ = process.communicate(timeout=60)
    assert f"live at ws://127.0.0.1:{port}" in stdout
    assert {"/tf", "/scene", "/tpik/activations", "/tpik/q", "/tpik/thrusts"} <= set(channels)
    assert all(running for *_, running in got), "messages arrived after the run ended"
    tf = [m for t, _, m, _ in got if t == "/tf"]
    assert {"vehicle", "object"} <= {tr.child_frame_id for tr in tf[0].transforms}
    for topic, log_time, m, _ in got:
        if topic == "/tpik/activations":
            names = [f.name for f in m.DESCRIPTOR.fields][1:]
            assert names and all(0.0 <= getattr(m, n) <= 1.0 for n in names)
            assert m.timestamp.seconds * 10**9 + m.timestamp.nanos == log_time
    # the scene, sent again every simulated second, reaches a client that joined late
    assert any(t == "/scene" and m.entities for t, _, m, _ in got)
    assert not list(tmp_path.iterdir()), "--no-log wrote a file"


def test_a_client_watches_two_agents_carry_the_pipe(tmp_path):
    port = free_port()
    process = subprocess.Popen(
        binary("tpik")
        + ["--scenario", "cooperative_transport", "--live", f"127.0.0.1:{port}"]
        + ["--speed", "1", "--duration", "120", "--no-log", "--out", str(tmp_path)],
        stdout=subprocess.PIPE,
        text=True,
    )
    watched = ["/tf", "/scene", "/tpik/a/cooperation"]
    try:
        channels, got = asyncio.run(watch(port, process, wanted=2, subscribe=watched))
    finally:
        process.terminate()
        stdout, _ = process.communicate(timeout=60)
    assert f"live at ws://127.0.0.1:{port}" in stdout
    assert {"/tpik/b/cooperation", "/tpik/object", "/tpik/link"} <= set(channels)
    assert all(running for *_, running in got), "messages arrived after the run ended"
    tf = [m for t, _, m, _ in got if t == "/tf"]
    assert {"a/vehicle", "b/vehicle", "payload"} <= {tr.child_frame_id for tr in tf[0].transforms}
    assert all(0.0 <= m.hold <= 1.0 for t, _, m, _ in got if t == "/tpik/a/cooperation")
    assert not list(tmp_path.iterdir()), "--no-log wrote a file"


def test_a_client_watches_tpik_rt_without_the_loop_allocating(tmp_path):
    """The loopback soak (the loop and a kinematic TRIDENT client) with its live server: the
    client sees the loop's timing, counters, activations and y while the loop runs, and the
    loop's thread still allocates nothing (the soak's own check)."""
    port = free_port()
    process = subprocess.Popen(
        example("soak")
        + ["--duration", "5", "--rate", "200", "--client-rate", "200", "--no-timing-bounds"]
        + ["--live", f"127.0.0.1:{port}"],
        stdout=subprocess.PIPE,
        text=True,
    )
    topics = ["/tpik_rt/timing", "/tpik_rt/counters", "/tpik/activations", "/tpik_rt/y"]

    def decode(channel, data):
        assert channel["encoding"] == "json" and channel["schemaEncoding"] == "jsonschema"
        message = json.loads(data)
        schema = json.loads(channel["schema"])
        assert set(message) == set(schema["properties"]), channel["topic"]
        return message

    try:
        _, got = asyncio.run(watch(port, process, wanted=20, subscribe=topics, decode=decode))
    finally:
        stdout, _ = process.communicate(timeout=60)
    assert process.returncode == 0, stdout
    assert "[ok] no allocation in the loop" in stdout
    assert all(running for *_, running in got)
    last = {topic: m for topic, _, m, _ in got}
    assert 0 < last["/tpik_rt/timing"]["cycle_ns"] < 1e9
    assert last["/tpik_rt/counters"]["accepted"] > 0
    assert last["/tpik_rt/counters"]["live_dropped"] == 0
    assert len(last["/tpik/activations"]) > 5
    assert all(0.0 <= v <= 1.0 for k, v in last["/tpik/activations"].items() if k != "timestamp")
    assert {"vx", "wz"} <= set(last["/tpik_rt/y"])
    seconds = [m["timestamp"]["sec"] + m["timestamp"]["nsec"] * 1e-9 for t, _, m, _ in got]
    assert max(seconds) > 0.0
