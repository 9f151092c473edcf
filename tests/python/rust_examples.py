"""The repository's Rust examples as the Python tests run them.

They are built once per session for the whole workspace (`cargo build --release
--workspace --bins --examples`): the features every crate gets are then the workspace's, the same
as `cargo test --workspace --release` built them with, so after the test command's Rust
step nothing recompiles. (`cargo run -p tpik-sim --example ...` resolves features for one
package: its dependencies are rebuilt with other features, minutes of compilation each.)
"""

from __future__ import annotations

import functools
import os
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


@functools.cache
def _directory() -> Path:
    subprocess.run(
        ["cargo", "build", "--release", "--quiet", "--workspace", "--bins", "--examples"],
        cwd=ROOT,
        check=True,
    )
    target = Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
    return (ROOT / target) / "release" / "examples"


def example(name: str) -> list[str]:
    """The command that runs example `name` (built if needed)."""
    path = _directory() / name
    if not path.is_file():
        raise FileNotFoundError(f"no example {name!r} in {path.parent}")
    return [str(path)]


def binary(name: str) -> list[str]:
    """The command that runs the workspace's binary `name` (built if needed)."""
    path = _directory().parent / name
    if not path.is_file():
        raise FileNotFoundError(f"no binary {name!r} in {path.parent}")
    return [str(path)]
