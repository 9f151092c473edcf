"""Generate the shipped URDF models from their documented parameters.

Run `python3 urdf/generate.py` from the repository root; it rewrites urdf/*.urdf. Every
number is below with its source. Frames follow REP-103: vehicle body FLU (x forward, y left,
z up), world ENU. Public simulators give the Girona 500 in NED/FRD (z down); positions from
them are converted by negating y and z.

Sources (see ../shared/REFERENCE.md §2.2):
- Girona 500: UWSim dynamics file (mass 98 kg, inertia diag(8, 8, 8) kg m², neutral
  buoyancy), Stonefish scenario (arm mount at (0.74, -0.011, 0.3856) NED).
- ECA 5E Micro arm: Stonefish joint limits j1 [-0.43, 1.54], j2 [-0.1, 1.45],
  j3 [-1.22, 0.645], j4 continuous; links neutrally buoyant. Link lengths and masses are not
  published: ours are designed to its size class (reach about 0.75 m, about 25 kg).
- TRIDENT's 7-DOF Graal Tech arm: no public model. Ours is a designed 7-DOF anthropomorphic
  arm (shoulder yaw-pitch-roll, elbow, forearm roll, wrist pitch-roll), about 1 m reach and
  about 32 kg, so that vehicle and arm have comparable mass and inertia, as the paper notes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

HERE = Path(__file__).resolve().parent

# Girona 500 (UWSim): 98 kg, diag(8, 8, 8) kg m². Envelope about 1.5 x 1.0 x 1.0 m.
VEHICLE_MASS = 98.0
VEHICLE_INERTIA = (8.0, 8.0, 8.0)
VEHICLE_BOX = (1.5, 1.0, 1.0)
# Stonefish arm mount, NED (0.74, -0.011, 0.3856) -> FLU
MOUNT = (0.74, 0.011, -0.3856)
# Stereo camera (designed): under the bow, looking down and 30 degrees forward; its optical
# frame has z along the view (REP-103 optical convention: x right, y down in the image).
CAMERA_XYZ = (0.6, 0.0, -0.45)
CAMERA_PITCH_FROM_DOWN = math.radians(30.0)


@dataclass
class Link:
    """A cylindrical link: length along its joint's z, radius, mass (kg)."""

    name: str
    length: float
    radius: float
    mass: float


@dataclass
class Revolute:
    """A revolute joint: axis in the child frame, origin offset along the parent's z."""

    name: str
    axis: tuple[float, float, float]
    offset: float
    lower: float | None
    upper: float | None
    velocity: float
    effort: float


def cylinder_inertia(m: float, r: float, length: float) -> tuple[float, float, float]:
    """Solid cylinder about its centre, axis z."""
    side = m * (3 * r * r + length * length) / 12
    return side, side, m * r * r / 2


def fmt(v: float) -> str:
    return f"{v:.12g}"


def vec(v: tuple[float, ...]) -> str:
    return " ".join(fmt(x) for x in v)


def inertial(
    mass: float, com: tuple[float, float, float], inertia: tuple[float, float, float]
) -> str:
    ixx, iyy, izz = inertia
    return (
        f'    <inertial>\n      <origin xyz="{vec(com)}" rpy="0 0 0"/>\n'
        f'      <mass value="{fmt(mass)}"/>\n'
        f'      <inertia ixx="{fmt(ixx)}" ixy="0" ixz="0" '
        f'iyy="{fmt(iyy)}" iyz="0" izz="{fmt(izz)}"/>\n'
        f"    </inertial>\n"
    )


def cylinder_link(link: Link) -> str:
    com = (0.0, 0.0, link.length / 2)
    geom = f'<cylinder radius="{fmt(link.radius)}" length="{fmt(link.length)}"/>'
    shape = f'      <origin xyz="{vec(com)}" rpy="0 0 0"/>\n      <geometry>{geom}</geometry>\n'
    return (
        f'  <link name="{link.name}">\n'
        + inertial(link.mass, com, cylinder_inertia(link.mass, link.radius, link.length))
        + f"    <visual>\n{shape}    </visual>\n"
        + f"    <collision>\n{shape}    </collision>\n"
        + "  </link>\n"
    )


def point_link(name: str) -> str:
    return f'  <link name="{name}"/>\n'


def joint(
    name: str,
    kind: str,
    parent: str,
    child: str,
    xyz: tuple[float, float, float],
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0),
    axis: tuple[float, float, float] | None = None,
    limit: tuple[float | None, float | None, float, float] | None = None,
) -> str:
    out = f'  <joint name="{name}" type="{kind}">\n'
    out += f'    <parent link="{parent}"/>\n    <child link="{child}"/>\n'
    out += f'    <origin xyz="{vec(xyz)}" rpy="{vec(rpy)}"/>\n'
    if axis is not None:
        out += f'    <axis xyz="{vec(axis)}"/>\n'
    if limit is not None:
        lower, upper, velocity, effort = limit
        bounds = "" if lower is None else f'lower="{fmt(lower)}" upper="{fmt(upper)}" '
        out += f'    <limit {bounds}velocity="{fmt(velocity)}" effort="{fmt(effort)}"/>\n'
    out += "  </joint>\n"
    return out


def vehicle() -> str:
    geom = f'<box size="{vec(VEHICLE_BOX)}"/>'
    shape = f'      <origin xyz="0 0 0" rpy="0 0 0"/>\n      <geometry>{geom}</geometry>\n'
    out = '  <link name="vehicle">\n'
    out += inertial(VEHICLE_MASS, (0.0, 0.0, 0.0), VEHICLE_INERTIA)
    out += f"    <visual>\n{shape}    </visual>\n    <collision>\n{shape}    </collision>\n"
    out += "  </link>\n"
    # optical frame: z along the view, straight down pitched forward (Ry(π - 30°) e_z)
    pitch = math.pi - CAMERA_PITCH_FROM_DOWN
    out += point_link("camera")
    out += joint("camera_mount", "fixed", "vehicle", "camera", CAMERA_XYZ, (0.0, pitch, 0.0))
    return out


# The 7-DOF arm: at q = 0 it hangs straight down from the mount (base z points down).
ARM7_LINKS = [
    Link("shoulder", 0.10, 0.08, 7.0),
    Link("upper_arm_a", 0.15, 0.07, 5.0),
    Link("upper_arm_b", 0.20, 0.07, 5.0),
    Link("forearm_a", 0.15, 0.06, 4.5),
    Link("forearm_b", 0.20, 0.06, 4.5),
    Link("wrist_a", 0.08, 0.05, 2.5),
    Link("wrist_b", 0.06, 0.05, 2.0),
]
ARM7_JOINTS = [
    Revolute("shoulder_yaw", (0, 0, 1), 0.0, -1.6, 1.6, 1.0, 120.0),
    Revolute("shoulder_pitch", (0, 1, 0), 0.10, -0.3, 1.9, 1.0, 120.0),
    Revolute("upper_arm_roll", (0, 0, 1), 0.15, -2.0, 2.0, 1.0, 80.0),
    Revolute("elbow", (0, 1, 0), 0.20, 0.0, 2.3, 1.0, 80.0),
    Revolute("forearm_roll", (0, 0, 1), 0.15, -2.5, 2.5, 1.5, 40.0),
    Revolute("wrist_pitch", (0, 1, 0), 0.20, -1.6, 1.6, 1.5, 40.0),
    Revolute("wrist_roll", (0, 0, 1), 0.08, -3.0, 3.0, 2.0, 20.0),
]
ARM7_TOOL = 0.12  # tool centre point beyond the last joint (gripper, 2 kg)

# The 4-DOF ECA 5E-like arm (Stonefish limits).
ARM4_LINKS = [
    Link("slew", 0.12, 0.07, 8.0),
    Link("upper_arm", 0.30, 0.06, 7.0),
    Link("forearm", 0.28, 0.05, 6.0),
    Link("wrist", 0.08, 0.04, 2.0),
]
ARM4_JOINTS = [
    Revolute("slew", (0, 0, 1), 0.0, -0.43, 1.54, 1.0, 80.0),
    Revolute("shoulder", (0, 1, 0), 0.12, -0.1, 1.45, 1.0, 80.0),
    Revolute("elbow", (0, 1, 0), 0.30, -1.22, 0.645, 1.0, 60.0),
    Revolute("wrist_roll", (0, 0, 1), 0.28, None, None, 2.0, 20.0),
]
ARM4_TOOL = 0.15


def arm(
    prefix: str,
    links: list[Link],
    joints: list[Revolute],
    tool: float,
    mount: tuple[float, float, float],
) -> str:
    out = point_link(f"{prefix}base")
    out += joint(f"{prefix}mount", "fixed", "vehicle", f"{prefix}base", mount, (math.pi, 0.0, 0.0))
    parent = f"{prefix}base"
    for i, (lk, jt) in enumerate(zip(links, joints)):
        name = f"{prefix}{lk.name}"
        out += cylinder_link(Link(name, lk.length, lk.radius, lk.mass))
        offset = 0.0 if i == 0 else links[i - 1].length
        assert abs(offset - jt.offset) < 1e-12 or i == 0, (lk.name, offset, jt.offset)
        out += joint(
            f"{prefix}{jt.name}",
            "revolute" if jt.lower is not None else "continuous",
            parent,
            name,
            (0.0, 0.0, offset),
            axis=jt.axis,
            limit=(jt.lower, jt.upper, jt.velocity, jt.effort),
        )
        parent = name
    gripper = Link(f"{prefix}gripper", tool, 0.04, 2.0)
    out += cylinder_link(gripper)
    out += joint(
        f"{prefix}gripper_mount", "fixed", parent, gripper.name, (0.0, 0.0, links[-1].length)
    )
    out += point_link(f"{prefix}end_effector")
    out += joint(
        f"{prefix}tool_point", "fixed", gripper.name, f"{prefix}end_effector", (0.0, 0.0, tool)
    )
    return out


def robot(name: str, body: str) -> str:
    header = (
        "<?xml version='1.0'?>\n<!-- generated by urdf/generate.py: edit the parameters there -->\n"
    )
    return header + f'<robot name="{name}">\n' + body + "</robot>\n"


def main() -> None:
    models = {
        "trident.urdf": robot(
            "trident", vehicle() + arm("", ARM7_LINKS, ARM7_JOINTS, ARM7_TOOL, MOUNT)
        ),
        "g500_eca4.urdf": robot(
            "g500_eca4", vehicle() + arm("", ARM4_LINKS, ARM4_JOINTS, ARM4_TOOL, MOUNT)
        ),
        "trident_dual.urdf": robot(
            "trident_dual",
            vehicle()
            + arm("left_", ARM7_LINKS, ARM7_JOINTS, ARM7_TOOL, (MOUNT[0], 0.28, MOUNT[2]))
            + arm("right_", ARM7_LINKS, ARM7_JOINTS, ARM7_TOOL, (MOUNT[0], -0.28, MOUNT[2])),
        ),
    }
    for file, text in models.items():
        (HERE / file).write_text(text)
        print(f"wrote urdf/{file}")


if __name__ == "__main__":
    main()
