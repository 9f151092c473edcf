"""tpik.Robot, tpik.Task and tpik.Controller: kinematics against yourdfpy and finite
differences, the tasks' rows, the controller, and the errors."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import tpik
import yourdfpy
from scipy.spatial.transform import Rotation

ROOT = Path(__file__).resolve().parents[2]
TRIDENT = str(ROOT / "urdf" / "trident.urdf")


def pose(xyz, rpy):
    m = np.eye(4)
    m[:3, :3] = Rotation.from_euler("xyz", rpy).as_matrix()
    m[:3, 3] = xyz
    return m


def random_q(robot, rng):
    lo = np.where(np.isfinite(robot.lower_limits), robot.lower_limits, -3.0)
    hi = np.where(np.isfinite(robot.upper_limits), robot.upper_limits, 3.0)
    return rng.uniform(lo, hi)


@pytest.mark.parametrize("model", ["trident.urdf", "g500_eca4.urdf", "trident_dual.urdf"])
def test_forward_kinematics_and_jacobians(model):
    path = str(ROOT / "urdf" / model)
    robot = tpik.Robot.from_urdf(path)
    other = yourdfpy.URDF.load(path, load_meshes=False, build_collision_scene_graph=False)
    assert robot.joint_names == list(other.actuated_joint_names)
    assert robot.n_dof == robot.dof + 6 and robot.path == path
    rng = np.random.default_rng(0)
    for _ in range(10):
        q = random_q(robot, rng)
        vehicle = pose(rng.uniform(-3, 3, 3), rng.uniform(-0.5, 0.5, 3))
        other.update_cfg(dict(zip(robot.joint_names, q)))
        for link in robot.frame_names:
            ours = robot.forward_kinematics(link, q, vehicle)
            theirs = vehicle @ other.get_transform(frame_to=link, frame_from=other.base_link)
            np.testing.assert_allclose(ours, theirs, atol=1e-9)
        # the Jacobian of the end-effector against differences of forward kinematics
        ee = [f for f in robot.frame_names if f.endswith("end_effector")][0]
        jac = robot.jacobian(ee, q, vehicle)
        h = 1e-6
        for k in range(robot.dof):
            dq = np.zeros(robot.dof)
            dq[k] = h
            a = robot.forward_kinematics(ee, q + dq, vehicle)
            b = robot.forward_kinematics(ee, q - dq, vehicle)
            np.testing.assert_allclose(jac[:3, k], (a[:3, 3] - b[:3, 3]) / (2 * h), atol=1e-6)
            w = Rotation.from_matrix(a[:3, :3] @ b[:3, :3].T).as_rotvec() / (2 * h)
            np.testing.assert_allclose(jac[3:, k], w, atol=1e-6)


def test_manipulability_gradient():
    robot = tpik.Robot.from_urdf(TRIDENT)
    rng = np.random.default_rng(1)
    for _ in range(20):
        q = random_q(robot, rng)
        mu, grad = robot.manipulability("end_effector", q)
        if mu < 1e-3:
            continue
        h = 1e-6
        fd = [
            (
                robot.manipulability("end_effector", q + h * e)[0]
                - robot.manipulability("end_effector", q - h * e)[0]
            )
            / (2 * h)
            for e in np.eye(7)
        ]
        np.testing.assert_allclose(grad[:7], fd, atol=1e-6)
        assert np.all(grad[7:] == 0)
    mu_p, _ = robot.manipulability(2, np.full(7, 0.5), rows="position")
    assert mu_p >= 0


def test_task_rows():
    robot = tpik.Robot.from_urdf(TRIDENT)
    q = np.array([0.1, 0.6, 0.1, 1.2, 0.1, -0.5, 0.0])
    vehicle = pose([-1.0, 0.5, 2.0], [0.05, -0.05, 0.3])
    obj = pose([0.0, 0.0, 0.15], [0, 0, 0.5])
    j, a, x, value, act = tpik.Task.joint_limits(0.15).rows(robot, q, vehicle, obj)
    assert j.shape == (7, 13) and np.allclose(j[:, :7], np.eye(7)) and np.all(j[:, 7:] == 0)
    cam = tpik.Task.camera_centering("camera", 0.35, 0.1)
    j, a, x, value, act = cam.rows(robot, q, vehicle, obj)
    # the row is the derivative of the camera angle along y
    h = 1e-6
    for k in range(7):
        e = np.zeros(7)
        e[k] = h
        vp = cam.rows(robot, q + e, vehicle, obj)[3]
        vm = cam.rows(robot, q - e, vehicle, obj)[3]
        assert j[0, k] == pytest.approx((vp - vm) / (2 * h), abs=1e-6)
    goal = pose([0, 0, 0.25], [np.pi, 0, 0])
    tasks = [
        tpik.Task.manipulability("end_effector", 0.015, 0.01),
        tpik.Task.horizontal_distance("vehicle", 1.2, 0.3),
        tpik.Task.altitude("camera", 0.6, 2.5, 0.2),
        tpik.Task.tilt(0.2, 0.1),
        tpik.Task.frame_position("end_effector", goal, 0.5, 0.3),
        tpik.Task.frame_orientation("end_effector", goal, 0.5),
        tpik.Task.vehicle_heading(0.3),
        tpik.Task.arm_posture(np.zeros(7)),
    ]
    rows = [t.rows(robot, q, vehicle, obj)[0].shape[0] for t in tasks]
    assert rows == [1, 1, 1, 1, 3, 3, 1, 7]
    assert [t.is_equality for t in tasks] == [False] * 4 + [True] * 4
    assert tasks[0].kind == "manipulability"
    assert repr(tasks[0]).startswith('Task.manipulability(frame="end_effector", min=0.015')


def test_controller_from_toml_and_from_python():
    robot = tpik.Robot.from_urdf(TRIDENT)
    c = tpik.Controller.from_toml(robot, str(ROOT / "config" / "trident.toml"))
    q = np.array([0.0, 0.5, 0.0, 1.2, 0.0, -0.6, 0.0])
    vehicle = pose([-2.6, 1.5, 3.0], [0, 0, -0.5])
    obj = pose([0, 0, 0.15], [0, 0, 0.5])
    y = c.step(q, vehicle, obj)
    assert y.shape == (13,) and np.all(np.isfinite(y)) and not c.coordinated
    np.testing.assert_array_equal(c.vehicle_reference, y[7:])
    assert len(c.task_states) == len(c.task_names) == 8
    assert c.task_states[3].name == "vision and attitude: horizontal_distance"
    assert c.task_states[3].activation == 1.0  # 3 m away: the distance task is active
    assert [r.kind for r in c.reports][-1] == "least_priority"
    y2 = c.step(q, vehicle, obj, vehicle_velocity=np.zeros(6), time=0.01)
    assert c.coordinated and np.all(np.isfinite(y2))
    goal = pose([0, 0, 0.25], [np.pi, 0, 0])
    py = tpik.Controller(
        robot,
        [
            [tpik.Task.joint_limits(0.15)],
            [
                tpik.Task.frame_position("end_effector", goal, 0.5),
                tpik.Task.frame_orientation("end_effector", goal, 0.5),
            ],
        ],
        velocity_limits=(0.5, 0.3),
    )
    y3 = py.step(q, vehicle, obj)
    assert y3.shape == (13,) and np.all(np.abs(y3[7:10]) <= 0.5 + 1e-12)
    assert [r.kind for r in py.reports] == ["inequality", "equality", "least_priority"]


def test_errors_name_what_is_wrong(tmp_path):
    robot = tpik.Robot.from_urdf(TRIDENT)
    q = np.zeros(7)
    with pytest.raises(ValueError, match='no link "hand"'):
        robot.forward_kinematics("hand", q)
    with pytest.raises(ValueError, match="frame` index 99"):
        robot.jacobian(99, q)
    with pytest.raises(TypeError, match="frame"):
        robot.jacobian(1.5, q)
    with pytest.raises(ValueError, match=r"`q` must have shape \(7,\)"):
        robot.forward_kinematics("camera", np.zeros(3))
    with pytest.raises(ValueError, match=r"`q`\[2\] is NaN"):
        robot.forward_kinematics("camera", np.array([0, 0, np.nan, 0, 0, 0, 0.0]))
    with pytest.raises(ValueError, match="rotation"):
        robot.forward_kinematics("camera", q, np.ones((4, 4)))
    with pytest.raises(ValueError, match="rows"):
        robot.manipulability("end_effector", q, rows="all")
    with pytest.raises(ValueError, match="no/such.urdf"):
        tpik.Robot.from_urdf("no/such.urdf")
    bad = tmp_path / "bad.urdf"
    bad.write_text(
        (ROOT / "urdf" / "trident.urdf").read_text().replace('type="revolute"', 'type="helical"', 1)
    )
    with pytest.raises(
        ValueError, match=r"bad.urdf: joint \"shoulder_yaw\", type: unknown joint type"
    ):
        tpik.Robot.from_urdf(str(bad))
    stack = tmp_path / "stack.toml"
    stack.write_text(
        (ROOT / "config" / "trident.toml")
        .read_text()
        .replace('camera = "camera"', 'camera = "webcam"')
    )
    with pytest.raises(
        ValueError, match=r"stack.toml: level 3 .*task 1 \(camera_centering\), field `camera`"
    ):
        tpik.Controller.from_toml(robot, str(stack))
    stack.write_text("[solver]\nalgorithm = 'icat'\n")
    with pytest.raises(ValueError, match="missing field"):
        tpik.Controller.from_toml(robot, str(stack))
    with pytest.raises(ValueError, match="band"):
        tpik.Controller(robot, [[tpik.Task.joint_limits(0.0)]])
    with pytest.raises(ValueError, match="no link"):
        tpik.Controller(
            robot, [[tpik.Task.tilt(0.2, 0.1), tpik.Task.altitude("nowhere", 1, 2, 0.1)]]
        )
    with pytest.raises(ValueError, match="levels"):
        tpik.Controller(robot, [])
    with pytest.raises(ValueError, match="relative_to"):
        tpik.Task.frame_position("end_effector", np.eye(4), relative_to="vehicle")
    c = tpik.Controller.from_toml(robot, str(ROOT / "config" / "trident.toml"))
    with pytest.raises(ValueError, match="object_pose"):
        c.step(q, np.eye(4), np.full((4, 4), np.nan))
    with pytest.raises(ValueError, match="vehicle_velocity"):
        c.step(q, np.eye(4), np.eye(4), vehicle_velocity=np.zeros(5))
