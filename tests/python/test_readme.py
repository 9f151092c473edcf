"""The README's Python example runs as written, from the repository root, and gives what its
comments say."""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]


def blocks(language: str) -> list[str]:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    return re.findall(rf"^```{language}\n(.*?)^```", text, flags=re.S | re.M)


def test_the_readmes_python_example_runs_as_written():
    (code,) = blocks("python")
    here = os.getcwd()
    os.chdir(ROOT)
    try:
        scope: dict = {}
        exec(compile(code, "README.md", "exec"), scope)
    finally:
        os.chdir(here)
    y = scope["y"]
    assert y.shape == (13,) and np.all(np.isfinite(y)) and np.abs(y).max() > 0
    assert scope["run"].success
    table = scope["table"]
    assert len(table) == 32
    assert sorted(set(table["current.mean.0"])) == [0.0, 0.1, 0.2, 0.3]
