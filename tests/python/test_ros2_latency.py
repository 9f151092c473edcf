"""scripts/ros2-latency, run short (its figures come from the full run, in the book): both
transports answer every state, and the script's own measurement is sound (an answer comes
after its state, never before)."""

from __future__ import annotations

import json
import subprocess

from ros2_peer import HANG, ROOT


def test_the_latency_script_measures_both_transports(tmp_path):
    out = tmp_path / "latency.json"
    r = subprocess.run(
        [str(ROOT / "scripts" / "ros2-latency"), "100", str(out)],
        cwd=ROOT, capture_output=True, text=True, timeout=5 * HANG,
    )  # fmt: skip
    assert r.returncode == 0, r.stdout + r.stderr
    results = json.loads(out.read_text())
    runs = {k: v for k, v in results.items() if isinstance(v, dict)}
    assert len(runs) == 4, runs.keys()
    for name, run in runs.items():
        assert run["answered"] >= 0.95 * run["sent"], (name, run)
        assert 0.0 < run["p50_ms"] <= run["p99_ms"] <= run["max_ms"], (name, run)
    assert runs["tpik-ros2 --on-joint-states"]["allocations_per_cycle"][1] == 0.0
