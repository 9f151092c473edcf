"""The Python example: the kinematic TRIDENT grasp reaches the grasp pose and draws the
paper's Fig. 3-5 analogues."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]


def load_example():
    spec = importlib.util.spec_from_file_location(
        "trident_grasp", ROOT / "examples" / "python" / "trident_grasp.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_example_grasps_and_plots(tmp_path):
    example = load_example()
    names, log = example.run(seed=0, duration=20.0)
    assert len(names) == log["a"].shape[1] == 8
    assert np.any(log["err"] < 0.01), "grasp pose reached"
    assert log["mu"][log["t"] > 5.0].min() >= 0.015
    example.plot(names, log, tmp_path)
    for png in ["fig3_activations.png", "fig4_qdot.png", "fig5_manipulability.png"]:
        assert (tmp_path / png).stat().st_size > 10_000
