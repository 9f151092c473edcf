"""A real ROS 2 participant for the tests: rclpy from its wheels (Fast DDS), one context and
node per test on a domain of its own, spun by hand; and the tpik processes it talks to.

Every wait here is for an event (a subscription matched, a message arrived) with a bound
that only catches a hang.
"""

from __future__ import annotations

import itertools
import os
import subprocess
import time
from collections.abc import Callable
from pathlib import Path

import rclpy
import rclpy.context
import rclpy.executors
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

ROOT = Path(__file__).resolve().parents[2]
# a bound that catches a hang, never a slow machine
HANG = 60.0

SENSOR = QoSProfile(
    depth=10, reliability=ReliabilityPolicy.BEST_EFFORT, history=HistoryPolicy.KEEP_LAST
)
RELIABLE = QoSProfile(
    depth=10, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST
)
LATCHED = QoSProfile(
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
    history=HistoryPolicy.KEEP_LAST,
)

# each test its own DDS domain: no test hears another's (0-232 are valid; this process's
# share starts from its pid, so two sessions on one machine are unlikely to meet)
_domains = itertools.count(1 + os.getpid() % 100)


def new_domain() -> int:
    return 100 + next(_domains) % 130


class Peer:
    """An rclpy node on its own context: publishers, subscriptions that record, waits."""

    def __init__(self, domain: int, name: str = "tpik_test"):
        self.domain = domain
        self.context = rclpy.context.Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = rclpy.executors.SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.received: dict[str, list] = {}

    def publisher(self, kind, topic: str, qos: QoSProfile = SENSOR):
        return self.node.create_publisher(kind, topic, qos)

    def record(self, kind, topic: str, qos: QoSProfile = RELIABLE) -> list:
        got = self.received.setdefault(topic, [])
        self.node.create_subscription(kind, topic, got.append, qos)
        return got

    def spin(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=min(0.01, max(0.0, end - time.monotonic())))

    def wait(
        self,
        what: str,
        done: Callable[[], bool],
        bound: float = HANG,
        detail: Callable[[], str] = lambda: "",
    ) -> None:
        """Spins until `done()`; fails naming `what` after `bound` seconds (a hang)."""
        end = time.monotonic() + bound
        while not done():
            if time.monotonic() > end:
                raise AssertionError(f"waited {bound:.0f} s for {what}{detail()}")
            self.executor.spin_once(timeout_sec=0.01)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


def stamp_text(m) -> str:
    return f"{m.sec}.{m.nanosec:09d}"


def values(status) -> dict[str, str]:
    return {kv.key: kv.value for kv in status.values}


def start(command: list[str], log: Path) -> subprocess.Popen:
    """Starts a tpik process, its output into `log` (read it when a test fails)."""
    return subprocess.Popen(
        command, cwd=ROOT, stdout=log.open("w"), stderr=subprocess.STDOUT, text=True
    )


def stop(process: subprocess.Popen, log: Path) -> str:
    """Stops it (SIGINT, as Ctrl-C) and returns what it printed."""
    if process.poll() is None:
        process.send_signal(2)
        try:
            process.wait(timeout=HANG)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()
    return log.read_text()
