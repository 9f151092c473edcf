"""tpik-sim's MCAP log, read with the `mcap` package and every message validated against the
JSON schema its channel carries, with the `jsonschema` package (independent of the Rust side)."""

from __future__ import annotations

import copy
import json
import subprocess
from collections import Counter
from pathlib import Path

import pytest
from jsonschema import Draft202012Validator
from mcap.reader import make_reader
from rust_examples import example

ROOT = Path(__file__).resolve().parents[2]
FOXGLOVE = ROOT / "crates" / "tpik-sim" / "schemas" / "foxglove"
DRAFT_2020_12 = "https://json-schema.org/draft/2020-12/schema"


def strict_loads(data: bytes):
    """JSON as the spec has it: NaN and Infinity are not numbers."""

    def reject(constant):
        raise ValueError(f"{constant} in a message")

    return json.loads(data, parse_constant=reject)


@pytest.fixture(scope="module")
def log(tmp_path_factory):
    """Every (schema, channel, message, json) of the example's log, and its summary."""
    path = tmp_path_factory.mktemp("sim_log") / "log.mcap"
    subprocess.run(
        example("write_log") + [str(path)],
        cwd=ROOT,
        check=True,
    )
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        messages = [
            (schema, channel, message, strict_loads(message.data))
            for schema, channel, message in reader.iter_messages()
        ]
    return summary, messages


def validators(messages):
    """The validator of each topic, from the schema its channel carries."""
    out = {}
    for schema, channel, _, _ in messages:
        if channel.topic not in out:
            data = json.loads(schema.data)
            Draft202012Validator.check_schema(data)
            out[channel.topic] = Draft202012Validator(data)
    return out


def test_channels_and_counts(log):
    summary, messages = log
    assert summary is not None and summary.statistics is not None
    topics = {c.topic: summary.schemas[c.schema_id] for c in summary.channels.values()}
    assert {t: s.name for t, s in topics.items()} == {
        "/tf": "foxglove.FrameTransforms",
        "/scene": "foxglove.SceneUpdate",
        "/tpik/activations": "tpik.Activations",
        "/tpik/manipulability": "tpik.Manipulability",
    }
    for channel in summary.channels.values():
        assert channel.message_encoding == "json"
        assert summary.schemas[channel.schema_id].encoding == "jsonschema"
    for topic in ["/tf", "/scene"]:
        schema = topics[topic]
        # A well-known schema, as Foxglove ships it: its name is its title.
        assert schema.data == (FOXGLOVE / f"{schema.name.split('.')[1]}.json").read_bytes()
        assert json.loads(schema.data)["title"] == schema.name
    for topic in ["/tpik/activations", "/tpik/manipulability"]:
        data = json.loads(topics[topic].data)
        assert data["$schema"] == DRAFT_2020_12 and data["title"] == topics[topic].name
    counts = Counter(channel.topic for _, channel, _, _ in messages)
    assert counts == {"/tf": 50, "/scene": 1, "/tpik/activations": 50, "/tpik/manipulability": 50}
    assert summary.statistics.message_count == len(messages)


def test_every_message_validates_against_its_schema(log):
    _, messages = log
    check = validators(messages)
    for _, channel, message, body in messages:
        errors = [e.message for e in check[channel.topic].iter_errors(body)]
        assert not errors, (channel.topic, message.log_time, errors)


def test_times_frames_and_entities(log):
    _, messages = log
    children = set()
    for _, channel, message, body in messages:
        stamps = {
            "/tf": [t["timestamp"] for t in body.get("transforms", [])],
            "/scene": [e["timestamp"] for e in body.get("entities", [])],
        }.get(channel.topic, [body.get("timestamp")])
        for stamp in stamps:
            assert stamp["sec"] * 10**9 + stamp["nsec"] == message.log_time
        if channel.topic == "/tf":
            k = round(message.log_time / 1e8)
            assert message.log_time == round(k * 0.1 * 1e9)
            for t in body["transforms"]:
                assert t["parent_frame_id"] == "world"
                children.add(t["child_frame_id"])
                q = t["rotation"]
                assert abs(sum(q[a] ** 2 for a in "xyzw") - 1.0) < 1e-12
    scene = [body for _, channel, _, body in messages if channel.topic == "/scene"][0]
    # Every entity follows a frame that /tf places in the world.
    assert {e["frame_id"] for e in scene["entities"]} == children == {"vehicle", "link1", "object"}
    for e in scene["entities"]:
        assert e["frame_locked"] is True and e["lifetime"] == {"sec": 0, "nsec": 0}
        assert len(e["cubes"]) + len(e["cylinders"]) + len(e["spheres"]) == 1


def test_the_validation_catches_broken_messages(log):
    """The check above can fail: altered copies of real messages are rejected."""
    _, messages = log
    check = validators(messages)
    first = {}
    for _, channel, _, body in messages:
        first.setdefault(channel.topic, body)

    def broken(topic, change):
        body = copy.deepcopy(first[topic])
        change(body)
        return list(check[topic].iter_errors(body))

    assert not broken("/tf", lambda b: None)
    assert broken("/tf", lambda b: b["transforms"][0]["translation"].update(x="1.0"))
    assert broken("/tf", lambda b: b["transforms"][1]["rotation"].pop("w"))
    assert broken("/tf", lambda b: b["transforms"][0]["timestamp"].update(nsec=10**9))
    assert broken("/scene", lambda b: b["entities"][0].pop("cylinders"))
    assert broken("/scene", lambda b: b["entities"][0].update(frame_locked=1))
    assert broken("/tpik/manipulability", lambda b: b.pop("mu"))
    assert broken("/tpik/manipulability", lambda b: b.update(mu=None))
    assert broken("/tpik/activations", lambda b: b["timestamp"].update(sec=-1))
