"""Two arms holding one object (the paper's section 5) from Python: the closure task's rows
against finite differences of the relative pose, and the closure holding at the top of a
stack whatever the lower tasks ask, checked with numpy from the robot's Jacobians."""

from pathlib import Path

import numpy as np
import pytest
import tpik

ROOT = Path(__file__).resolve().parents[2]
GRASP = np.array(
    [-0.007, 0.204, 0.1, 1.13, -0.433, -1.319, 0.015]
    + [0.007, 0.204, -0.1, 1.13, 0.433, -1.319, -0.015]
)
A, B = "left_end_effector", "right_end_effector"


@pytest.fixture(scope="module")
def robot():
    return tpik.Robot.from_urdf(str(ROOT / "urdf" / "trident_dual.urdf"))


def relative_twist(robot, q, vehicle, y):
    """[v_b - v_a - w_a x (p_b - p_a); w_b - w_a], from the Jacobians."""
    ta = robot.jacobian(A, q, vehicle) @ y
    tb = robot.jacobian(B, q, vehicle) @ y
    d = (
        robot.forward_kinematics(B, q, vehicle)[:3, 3]
        - robot.forward_kinematics(A, q, vehicle)[:3, 3]
    )
    return np.r_[tb[:3] - ta[:3] - np.cross(ta[3:], d), tb[3:] - ta[3:]]


def held(robot, q, vehicle):
    ta = robot.forward_kinematics(A, q, vehicle)
    tb = robot.forward_kinematics(B, q, vehicle)
    return np.linalg.solve(ta, tb)


def test_the_dual_arm_model_has_twenty_velocities(robot):
    assert robot.n_dof == 20
    assert len(robot.joint_names) == 14
    assert A in robot.frame_names and B in robot.frame_names


def test_closure_rows_are_the_relative_twist(robot):
    rng = np.random.default_rng(5)
    q = GRASP + rng.uniform(-0.1, 0.1, 14)
    vehicle = np.eye(4)
    vehicle[:3, 3] = [0.5, -1.0, 3.0]
    task = tpik.Task.closure(A, B, held(robot, q, vehicle), gain=1.0)
    assert task.kind == "closure" and task.is_equality
    jac, activation, reference, value, _ = task.rows(robot, q, vehicle)
    assert jac.shape == (6, 20)
    np.testing.assert_array_equal(activation, np.ones(6))
    assert value < 1e-9 and np.abs(reference).max() < 1e-9
    for _ in range(5):
        y = rng.normal(size=20)
        np.testing.assert_allclose(jac @ y, relative_twist(robot, q, vehicle, y), atol=1e-12)


def test_the_closure_holds_whatever_the_lower_tasks_ask(robot):
    rng = np.random.default_rng(6)
    worst = 0.0
    for _ in range(20):
        q = GRASP + rng.uniform(-0.1, 0.1, 14)
        vehicle = np.eye(4)
        vehicle[:3, 3] = rng.uniform(-2, 2, 3)
        goal = np.eye(4)
        goal[:3, 3] = rng.uniform(-3, 3, 3)
        ctl = tpik.Controller(
            robot,
            [
                [tpik.Task.closure(A, B, held(robot, q, vehicle))],
                [tpik.Task.joint_limits(0.15)],
                [
                    tpik.Task.manipulability(A, 0.015, 0.01),
                    tpik.Task.manipulability(B, 0.015, 0.01),
                ],
                [tpik.Task.frame_position(A, goal, 1.0, relative_to="world")],
                [
                    tpik.Task.frame_position(
                        B, goal @ np.diag([1, -1, -1, 1.0]), 1.0, relative_to="world"
                    )
                ],
            ],
        )
        y = ctl.step(q, vehicle, np.eye(4))
        assert np.linalg.norm(y) > 0.05
        worst = max(worst, np.linalg.norm(relative_twist(robot, q, vehicle, y)) / np.linalg.norm(y))
    assert worst < 1e-9


def test_the_shipped_dual_stack_loads(robot):
    ctl = tpik.Controller.from_toml(robot, str(ROOT / "config" / "trident_dual.toml"))
    vehicle = np.eye(4)
    vehicle[:3, 3] = [0, 0, 3]
    goal = np.eye(4)
    goal[:3, 3] = [2.0, 0.5, 1.5]
    y = ctl.step(GRASP, vehicle, goal)
    assert y.shape == (20,) and np.all(np.isfinite(y))
    # the drift correction only: the IK start is 3e-5 off the held pose
    assert np.linalg.norm(relative_twist(robot, GRASP, vehicle, y)) < 1e-3


def test_a_bad_closure_is_refused(robot):
    with pytest.raises(ValueError, match="no link"):
        tpik.Controller(robot, [[tpik.Task.closure(A, "right_hand", np.eye(4))]])
    with pytest.raises(ValueError, match="relative"):
        tpik.Task.closure(A, B, np.full((4, 4), np.nan))
