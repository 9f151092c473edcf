"""The kinematic TRIDENT grasp from Python, with the paper's Fig. 3-5 analogues as PNGs.

    pip install ./crates/tpik-py matplotlib
    python examples/python/trident_grasp.py [--out out/] [--seed 0]

The controller runs the stack of config/trident.toml on urdf/trident.urdf at 100 Hz; its y is
integrated as commanded (joints, then the vehicle's body twist); the black box is seen by a
2 Hz vision with noise, held between updates. Draws (a) every task's activation over time
(Fig. 3), (b) the arm's q̇ reference with a zoom on the first five seconds showing its
continuity between the vision's steps (Fig. 4), (c) the manipulability against its bound
(Fig. 5b).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import tpik

ROOT = Path(__file__).resolve().parents[2]


def rotation(axis_angle: np.ndarray) -> np.ndarray:
    """Rodrigues: the rotation matrix of an axis × angle vector."""
    angle = float(np.linalg.norm(axis_angle))
    if angle < 1e-12:
        return np.eye(3)
    k = axis_angle / angle
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(angle) * kx + (1 - np.cos(angle)) * kx @ kx


def transform(xyz, rot=None) -> np.ndarray:
    m = np.eye(4)
    m[:3, 3] = xyz
    if rot is not None:
        m[:3, :3] = rot
    return m


def run(seed: int, duration: float = 30.0, dt: float = 0.01):
    robot = tpik.Robot.from_urdf(str(ROOT / "urdf" / "trident.urdf"))
    ctl = tpik.Controller.from_toml(robot, str(ROOT / "config" / "trident.toml"))
    rng = np.random.default_rng(seed)
    box = transform([0.0, 0.0, 0.15], rotation(np.array([0, 0, 0.5])))
    start = np.array([-2.6, 1.5, 3.0])
    vehicle = transform(start, rotation(np.array([0, 0, np.arctan2(-start[1], -start[0])])))
    q = np.array([0.0, 0.5, 0.0, 1.2, 0.0, -0.6, 0.0])
    grasp = transform([0, 0, 0.25], rotation(np.array([np.pi, 0, 0])))
    goal = box @ grasp
    seen = box
    log = {"t": [], "a": [], "qdot": [], "mu": [], "err": [], "vision": []}
    for k in range(int(duration / dt)):
        vision = k % 50 == 0
        if vision:
            noise = transform(rng.normal(0, 0.005, 3), rotation(rng.normal(0, 0.005, 3)))
            seen = box @ noise
        y = ctl.step(q, vehicle, seen, time=k * dt)
        ee = robot.forward_kinematics("end_effector", q, vehicle)
        log["t"].append(k * dt)
        log["a"].append([s.activation for s in ctl.task_states])
        log["qdot"].append(y[:7].copy())
        log["mu"].append(robot.manipulability("end_effector", q)[0])
        log["err"].append(np.linalg.norm(goal[:3, 3] - ee[:3, 3]))
        log["vision"].append(vision)
        q = q + y[:7] * dt
        vehicle = vehicle @ transform(y[7:10] * dt, rotation(y[10:13] * dt))
    names = ctl.task_names
    return names, {key: np.array(v) for key, v in log.items()}


def plot(names, log, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    t = log["t"]
    fig, ax = plt.subplots(figsize=(9, 4))
    for i, name in enumerate(names):
        if not name.endswith(("frame_position", "frame_orientation")):
            ax.plot(t, log["a"][:, i], label=name.split(": ")[1])
    ax.set(
        xlabel="time [s]",
        ylabel="activation α",
        title="Activations of the inequality tasks (cf. Fig. 3)",
    )
    ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "fig3_activations.png", dpi=120)

    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4))
    for j in range(7):
        a1.plot(t, log["qdot"][:, j], label=f"q̇{j + 1}")
    zoom = t <= 5.0
    for j in range(7):
        a2.plot(t[zoom], log["qdot"][zoom, j])
    for tv in t[log["vision"] & zoom]:
        a2.axvline(tv, color="0.8", lw=0.8, zorder=0)
    a1.set(
        xlabel="time [s]",
        ylabel="q̇ reference [rad/s]",
        title="Arm velocity reference (cf. Fig. 4a)",
    )
    a2.set(xlabel="time [s]", title="First 5 s: continuous; grey lines: 2 Hz vision (cf. Fig. 4b)")
    a1.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(out / "fig4_qdot.png", dpi=120)

    fig, ax = plt.subplots(figsize=(9, 4))
    ax.plot(t, log["mu"], label="μ")
    ax.axhline(0.015, color="r", ls="--", label="μₘ")
    ax.axhline(0.025, color="r", ls=":", label="μₘ + band")
    ax.set(
        xlabel="time [s]",
        ylabel="manipulability",
        title="Manipulability kept above its bound (cf. Fig. 5b)",
    )
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "fig5_manipulability.png", dpi=120)
    plt.close("all")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ROOT / "out")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    names, log = run(args.seed)
    reached = np.flatnonzero(log["err"] < 0.01)
    print(
        f"end-effector within 1 cm of the grasp pose at t = {log['t'][reached[0]]:.2f} s"
        if len(reached)
        else "grasp pose not reached"
    )
    print(f"smallest manipulability: {log['mu'].min():.4f}")
    plot(names, log, args.out)
    print(f"wrote {args.out}/fig3_activations.png, fig4_qdot.png, fig5_manipulability.png")


if __name__ == "__main__":
    main()
