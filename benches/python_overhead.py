"""Time tpik from Python, and a comparable IK step of mink and pink.

1. ``Hierarchy``: the 13-DOF hierarchy of the core benchmark (``benches/solve.rs``, levels of
   7, 1, 2 and 6 rows plus the least-priority level) built from numpy arrays and solved, and
   ``solve()`` alone on levels already added; the difference is the cost of passing the
   levels through the binding.
2. ``Controller.step`` of the TRIDENT stack (``config/trident.toml`` on ``urdf/trident.urdf``).
3. mink and pink, where installed: one differential-IK step of the same 7-DOF arm, fixed base
   (end-effector pose task, low-cost posture task, configuration and velocity limits), as a
   control loop calls it: the configuration updated from ``q``, then the library's
   ``solve_ik`` with each QP solver available to it.

Each figure is the median over batches of the mean time per call (``time.perf_counter_ns``,
garbage collector off while timing). mink, pink and their solvers are for comparison only,
never dependencies of tpik.

Usage (from the repository root): python benches/python_overhead.py
"""

from __future__ import annotations

import gc
import os
import platform
import statistics
import time
import xml.etree.ElementTree as ET
from collections.abc import Callable
from importlib import metadata
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
URDF = ROOT / "urdf" / "trident.urdf"
CONFIG = ROOT / "config" / "trident.toml"
EE = "end_effector"
Q = np.array([0.1, 0.8, 0.1, 1.1, 0.1, -0.7, 0.1])
DT = 0.01
QP_SOLVERS = ("daqp", "quadprog")
BATCHES = 50


def median_us(fn: Callable[[], object], per_batch: int, batches: int = BATCHES) -> float:
    """Median over `batches` of the mean time of one call of `fn`, in µs."""
    for _ in range(max(1, per_batch // 10)):
        fn()
    means = []
    enabled = gc.isenabled()
    gc.disable()
    try:
        for _ in range(batches):
            t0 = time.perf_counter_ns()
            for _ in range(per_batch):
                fn()
            means.append((time.perf_counter_ns() - t0) / per_batch)
    finally:
        if enabled:
            gc.enable()
    return statistics.median(means) / 1e3


def pose(x: float, y: float, z: float) -> np.ndarray:
    t = np.eye(4)
    t[:3, 3] = (x, y, z)
    return t


def target_offset() -> np.ndarray:
    """The end-effector target relative to its pose at `Q`: 1.7 mm away, 0.002 rad
    about x: reached in one step of `DT` with every joint inside its velocity limit."""
    t = pose(0.001, -0.001, 0.001)
    c, s = np.cos(0.002), np.sin(0.002)
    t[1:3, 1:3] = [[c, -s], [s, c]]
    return t


def dense(rows: int, seed: float) -> np.ndarray:
    i = np.arange(rows, dtype=float)[:, None]
    j = np.arange(13, dtype=float)[None, :]
    return np.sin((0.5 + 0.13 * i + 0.29 * seed) * j + 1.3 * i + seed)


def demo_levels() -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """The levels of `tpik::demo::Demo::new()` as (J, activation, reference)."""
    return [
        (
            np.eye(7, 13),
            np.array([0.0, 0.35, 0.0, 0.0, 1.0, 0.0, 0.0]),
            np.array([0.0, -0.2, 0.0, 0.0, 0.15, 0.0, 0.0]),
        ),
        (dense(1, 0.3), np.array([0.6]), np.array([0.05])),
        (dense(2, 1.1), np.array([1.0, 0.25]), np.array([-0.1, 0.04])),
        (dense(6, 2.3), np.ones(6), 0.1 * (np.arange(6) - 2.5)),
    ]


def bench_tpik() -> list[tuple[str, float]]:
    import tpik

    h = tpik.Hierarchy(13, algorithm="icat", lam=1e-3, threshold=1e-4, eta=1.0)
    levels = demo_levels()
    weights = np.ones(13)

    def build_and_solve() -> np.ndarray:
        h.clear()
        for j, a, x in levels:
            h.add_level(j, a, x)
        h.add_least_priority(weights)
        return h.solve()

    y = build_and_solve()
    assert y.shape == (13,) and np.all(np.isfinite(y))
    full = median_us(build_and_solve, 2000)
    solve = median_us(h.solve, 2000)
    rows = [
        ("tpik Hierarchy: clear + 4 add_level + least priority + solve", full),
        ("tpik Hierarchy: solve() alone (levels added)", solve),
        ("tpik Hierarchy: binding overhead (difference)", full - solve),
    ]

    robot = tpik.Robot.from_urdf(str(URDF))
    for t in (3.0, 8.0):
        c = tpik.Controller.from_toml(robot, str(CONFIG))
        q, vehicle, obj, time_s = mission_state(tpik, robot, t)
        y = c.step(q, vehicle, obj, time=time_s)
        assert y.shape == (robot.n_dof,) and np.all(np.isfinite(y))
        rows.append(
            (
                f"tpik Controller.step (TRIDENT stack, 13 DOF, t = {t:g} s)",
                median_us(
                    lambda c=c, q=q, v=vehicle, o=obj, s=time_s: c.step(q, v, o, time=s), 1000
                ),
            )
        )
    return rows


def rot_z(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def mission_state(tpik, robot, until: float, dt: float = 0.01):
    """The state of the kinematic TRIDENT mission (`tpik::kinematic::Mission::default()`,
    the object seen without noise) at time `until`: the states `benches/controller.rs`
    times, where every level has work."""
    c = tpik.Controller.from_toml(robot, str(CONFIG))
    obj = pose(0.0, 0.0, 0.15)
    obj[:3, :3] = rot_z(0.5)
    vehicle = pose(-2.6, 1.5, 3.0)
    vehicle[:3, :3] = rot_z(np.arctan2(-1.5, 2.6))
    q = np.array([0.0, 0.5, 0.0, 1.2, 0.0, -0.6, 0.0])
    k = 0
    while k * dt < until:
        y = c.step(q, vehicle, obj, time=k * dt)
        q = q + y[:7] * dt
        w = y[10:13] * dt
        angle = float(np.linalg.norm(w))
        step = pose(*(y[7:10] * dt))
        if angle > 0.0:
            kx = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]]) / angle
            step[:3, :3] = np.eye(3) + np.sin(angle) * kx + (1 - np.cos(angle)) * kx @ kx
        vehicle = vehicle @ step
        k += 1
    return q, vehicle, obj, k * dt


def urdf_velocity_limits() -> dict[str, float]:
    joints = ET.parse(URDF).getroot().iter("joint")
    return {
        j.get("name"): float(j.find("limit").get("velocity"))
        for j in joints
        if j.get("type") in ("revolute", "prismatic")
    }


def bench_mink() -> list[tuple[str, float]]:
    import mink
    import mujoco

    # MuJoCo fuses the fixed, massless links (vehicle, base, gripper, end_effector) into
    # their parents when it compiles the URDF: a site keeps the end-effector frame.
    spec = mujoco.MjSpec.from_file(str(URDF))
    spec.body(EE).add_site(name=EE)
    model = spec.compile()
    configuration = mink.Configuration(model)
    configuration.update(Q)

    frame = mink.FrameTask(EE, "site", position_cost=1.0, orientation_cost=1.0)
    here = configuration.get_transform_frame_to_world(EE, "site")
    frame.set_target(here @ mink.SE3.from_matrix(target_offset()))
    posture = mink.PostureTask(model, cost=1e-3)
    posture.set_target(Q)
    tasks = [frame, posture]
    limits = [
        mink.ConfigurationLimit(model),
        mink.VelocityLimit(model, urdf_velocity_limits()),
    ]

    rows = []
    for solver in QP_SOLVERS:

        def step(solver: str = solver) -> np.ndarray:
            configuration.update(Q)
            return mink.solve_ik(configuration, tasks, DT, solver, limits=limits)

        try:
            v = step()
        except Exception as e:  # a QP solver missing or failing: skip it, keep the others
            print(f"mink with {solver}: {type(e).__name__}: {e}")
            continue
        assert v.shape == (7,) and np.all(np.isfinite(v))
        rows.append((f"mink solve_ik step ({solver}, 7 DOF)", median_us(step, 200)))
    return rows


def bench_pink() -> list[tuple[str, float]]:
    import pink
    import pinocchio as pin

    model = pin.buildModelFromUrdf(str(URDF))
    data = model.createData()
    configuration = pink.Configuration(model, data, Q)

    frame = pink.FrameTask(EE, position_cost=1.0, orientation_cost=1.0)
    here = configuration.get_transform_frame_to_world(EE)
    frame.set_target(here * pin.SE3(target_offset()))
    posture = pink.PostureTask(cost=1e-3)
    posture.set_target(Q)
    tasks = [frame, posture]
    limits = [model.configuration_limit, model.velocity_limit]  # pink's default limits

    rows = []
    for solver in QP_SOLVERS:

        def step(solver: str = solver) -> np.ndarray:
            configuration.update(Q)
            return pink.solve_ik(configuration, tasks, DT, solver, limits=limits)

        try:
            v = step()
        except Exception as e:  # a QP solver missing or failing: skip it, keep the others
            print(f"pink with {solver}: {type(e).__name__}: {e}")
            continue
        assert v.shape == (7,) and np.all(np.isfinite(v))
        rows.append((f"pink solve_ik step ({solver}, 7 DOF)", median_us(step, 200)))
    return rows


def version(dist: str) -> str:
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return "-"


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return ""


def main() -> None:
    rows: list[tuple[str, float]] = []
    for name, bench in (("tpik", bench_tpik), ("mink", bench_mink), ("pink", bench_pink)):
        try:
            rows += bench()
        except ImportError as e:
            print(f"{name}: not installed ({e})")

    width = max(len(n) for n, _ in rows) if rows else 10
    print()
    print(f"{'benchmark':<{width}}  {'median µs':>10}")
    print(f"{'-' * width}  {'-' * 10}")
    for name, us in rows:
        print(f"{name:<{width}}  {us:>10.2f}")
    print()
    processor = platform.processor() or "-"
    print(f"machine: {platform.machine()}, processor: {processor}, cpu: {cpu_model() or '-'}")
    print(f"os.cpu_count(): {os.cpu_count()}, python {platform.python_version()}")
    dists = ("tpik", "numpy", "mink", "mujoco", "pin-pink", "pin", "qpsolvers", "daqp", "quadprog")
    print("versions: " + ", ".join(f"{d} {version(d)}" for d in dists))


if __name__ == "__main__":
    main()
