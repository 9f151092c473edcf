"""Forward kinematics of every shipped URDF, tpik against yourdfpy (an independent URDF
implementation), on random joint positions and vehicle poses."""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import pytest
import yourdfpy
from rust_examples import example
from scipy.spatial.transform import Rotation

ROOT = Path(__file__).resolve().parents[2]
MODELS = ["trident.urdf", "g500_eca4.urdf", "trident_dual.urdf"]


def tpik_fk(urdf: Path, lines: list[str]) -> list[dict[str, np.ndarray]]:
    out = subprocess.run(
        example("forward_kinematics") + [str(urdf)],
        input="\n".join(lines) + "\n",
        capture_output=True,
        text=True,
        cwd=ROOT,
        check=True,
    ).stdout
    configs = []
    for block in out.strip().split("\n\n"):
        frames = {}
        for row in block.splitlines():
            name, *values = row.split()
            m = np.eye(4)
            m[:3, :] = np.array([float(v) for v in values]).reshape(3, 4)
            frames[name] = m
        configs.append(frames)
    return configs


@pytest.mark.parametrize("model", MODELS)
def test_forward_kinematics_agrees_with_yourdfpy(model: str) -> None:
    path = ROOT / "urdf" / model
    robot = yourdfpy.URDF.load(str(path), load_meshes=False, build_collision_scene_graph=False)
    joints = robot.actuated_joint_names
    rng = np.random.default_rng(0)
    cases = []
    for _ in range(50):
        q = []
        for name in joints:
            lim = robot.joint_map[name].limit
            lo, hi = (
                (lim.lower, lim.upper) if lim is not None and lim.lower is not None else (-3, 3)
            )
            if robot.joint_map[name].type == "continuous":
                lo, hi = -3.0, 3.0
            q.append(rng.uniform(lo, hi))
        xyz = rng.uniform(-5, 5, 3)
        quat = Rotation.from_euler("xyz", rng.uniform(-1, 1, 3)).as_quat()  # x y z w
        cases.append((np.array(q), xyz, quat))
    lines = [
        " ".join(f"{v:.17e}" for v in [*q, *xyz, quat[3], quat[0], quat[1], quat[2]])
        for q, xyz, quat in cases
    ]
    ours = tpik_fk(path, lines)
    assert len(ours) == len(cases)
    worst = 0.0
    for (q, xyz, quat), frames in zip(cases, ours):
        robot.update_cfg(dict(zip(joints, q)))
        vehicle = np.eye(4)
        vehicle[:3, :3] = Rotation.from_quat(quat).as_matrix()
        vehicle[:3, 3] = xyz
        assert set(frames) == set(robot.link_map)
        for link, ours_m in frames.items():
            theirs = vehicle @ robot.get_transform(frame_to=link, frame_from=robot.base_link)
            worst = max(worst, float(np.abs(ours_m - theirs).max()))
    assert worst < 1e-9, worst
