"""MuJoCo beside tpik-sim in one run (issue 13): steps per second of the same vehicle + arm.

MuJoCo (`pip install mujoco`, a bench-only dependency, never one of tpik's) builds the model
from urdf/trident.urdf with a free joint at the root, water's density and viscosity for its
fluid model (the inertia-box one: drag, no added mass), every body gravity-compensated
(neutral buoyancy, as the vehicle is trimmed in tpik-sim), the seafloor and the black box as
contact geometry, and a position servo on every arm joint holding the start posture. It
steps at 1 kHz with implicitfast and with Euler, and at 2 ms (tpik-sim's step) with
implicitfast. tpik-sim's figure is the closed-loop trident mission (physics at the
scenario's rate, water, thrusters, DCL, sensors, the kinematic controller) over its first
simulated seconds, from the `tpik` binary's real-time factor.

    python benches/mujoco_side_by_side.py [--seconds 10] [--repeats 3]

Prints real-time factors (simulated seconds per wall-clock second, each engine at its step)
and tpik-sim's ratio to each; the issue's target is tpik-sim >= 2.7x MuJoCo implicitfast at
1 kHz.
"""

from __future__ import annotations

import argparse
import math
import platform
import re
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
START_XYZ = [-2.6, 1.5, 3.0]
START_YAW = -0.5232
START_Q = [0.0, 0.5, 0.0, 1.2, 0.0, -0.6, 0.0]


def mujoco_model(integrator: str, timestep: float):
    import mujoco

    spec = mujoco.MjSpec.from_file(str(ROOT / "urdf/trident.urdf"))
    root = spec.worldbody.first_body()
    root.add_freejoint()
    spec.option.timestep = timestep
    spec.option.density = 1000.0
    spec.option.viscosity = 1.0e-3
    spec.option.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{integrator}")
    for body in spec.bodies:
        body.gravcomp = 1.0
    floor = spec.worldbody.add_geom()
    floor.type = mujoco.mjtGeom.mjGEOM_PLANE
    floor.size = [20.0, 20.0, 0.1]
    box = spec.worldbody.add_geom()
    box.type = mujoco.mjtGeom.mjGEOM_BOX
    box.size = [0.2, 0.15, 0.15]
    box.pos = [0.0, 0.0, 0.15]
    box.quat = [math.cos(0.25), 0.0, 0.0, math.sin(0.25)]
    for joint in spec.joints:
        if joint.name:
            a = spec.add_actuator()
            a.name = f"servo_{joint.name}"
            a.target = joint.name
            a.trntype = mujoco.mjtTrn.mjTRN_JOINT
            a.set_to_position(kp=200.0, kv=20.0)
    m = spec.compile()
    d = mujoco.MjData(m)
    d.qpos[:3] = START_XYZ
    d.qpos[3:7] = [math.cos(START_YAW / 2), 0.0, 0.0, math.sin(START_YAW / 2)]
    d.qpos[7:14] = START_Q
    d.ctrl[:] = START_Q
    d.qvel[:3] = [0.2, -0.1, -0.05]
    mujoco.mj_forward(m, d)
    return mujoco, m, d


def mujoco_rate(integrator: str, timestep: float, seconds: float) -> float:
    """MuJoCo's real-time factor over `seconds` simulated."""
    mujoco, m, d = mujoco_model(integrator, timestep)
    for _ in range(200):
        mujoco.mj_step(m, d)
    steps = round(seconds / timestep)
    started = time.perf_counter()
    for _ in range(steps):
        mujoco.mj_step(m, d)
    return seconds / (time.perf_counter() - started)


def tpik_rate(seconds: float) -> float:
    """tpik-sim's real-time factor over the first `seconds` of the trident mission."""
    exe = ROOT / "target/release/tpik"
    out = subprocess.run(
        [str(exe), "--no-log", "--no-plots", "--duration", str(seconds)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=False,
    )
    match = re.search(r"real-time factor:\s+([0-9.]+)x", out.stdout)
    if not match:
        sys.exit(f"tpik gave no real-time factor:\n{out.stdout}{out.stderr}")
    return float(match.group(1))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seconds", type=float, default=10.0, help="simulated seconds per run")
    p.add_argument("--repeats", type=int, default=3)
    args = p.parse_args()
    subprocess.run(["cargo", "build", "--release", "-q"], cwd=ROOT, check=True)
    import mujoco

    engines = {
        "IMPLICITFAST 1 ms": ("IMPLICITFAST", 1e-3),
        "EULER 1 ms": ("EULER", 1e-3),
        "IMPLICITFAST 2 ms": ("IMPLICITFAST", 2e-3),
    }
    rates: dict[str, list[float]] = {"tpik-sim": [], **{k: [] for k in engines}}
    for _ in range(args.repeats):
        rates["tpik-sim"].append(tpik_rate(args.seconds))
        for k, (integrator, step) in engines.items():
            rates[k].append(mujoco_rate(integrator, step, args.seconds))
    median = {k: statistics.median(v) for k, v in rates.items()}
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    print(f"{cpu}, MuJoCo {mujoco.__version__}, {args.seconds} s per run, median of {args.repeats}")
    print(f"{'':52} {'x real time':>11} {'tpik-sim / it':>13}")
    names = {
        "tpik-sim": "tpik-sim closed loop (physics, water, KCL, DCL)",
        "IMPLICITFAST 1 ms": "MuJoCo implicitfast, 1 ms (physics, servos)",
        "EULER 1 ms": "MuJoCo Euler, 1 ms (physics, servos)",
        "IMPLICITFAST 2 ms": "MuJoCo implicitfast, 2 ms (physics, servos)",
    }
    for k, v in median.items():
        ratio = median["tpik-sim"] / v
        print(f"{names[k]:52} {v:11.1f} {ratio:12.2f}x")


if __name__ == "__main__":
    main()
