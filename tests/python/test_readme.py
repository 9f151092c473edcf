"""The README's Python example runs as written, from the repository root, and gives what its
comments say; so does every Python block of the book (docs/src)."""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]


def blocks(page: Path) -> list[str]:
    text = page.read_text(encoding="utf-8")
    return re.findall(r"^```python\n(.*?)^```", text, flags=re.S | re.M)


def run(code: str, name: str) -> dict:
    here = os.getcwd()
    os.chdir(ROOT)
    try:
        scope: dict = {}
        exec(compile(code, name, "exec"), scope)
    finally:
        os.chdir(here)
    return scope


BOOK = sorted((ROOT / "docs" / "src").glob("*.md"))
BOOK_BLOCKS = [(p.name, i, code) for p in BOOK for i, code in enumerate(blocks(p))]


def test_the_readmes_python_example_runs_as_written():
    (code,) = blocks(ROOT / "README.md")
    scope = run(code, "README.md")
    y = scope["y"]
    assert y.shape == (13,) and np.all(np.isfinite(y)) and np.abs(y).max() > 0
    assert scope["run"].success
    table = scope["table"]
    assert len(table) == 32
    assert sorted(set(table["current.mean.0"])) == [0.0, 0.1, 0.2, 0.3]


@pytest.mark.parametrize(
    ("page", "index", "code"), BOOK_BLOCKS, ids=[f"{p}:{i}" for p, i, _ in BOOK_BLOCKS]
)
def test_every_python_block_of_the_book_runs_as_written(page, index, code):
    run(code, f"docs/src/{page}, block {index}")
