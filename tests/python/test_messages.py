"""Errors from Python name things as Python does: the argument `lam`, a task by its place in
`levels` and its constructor, shapes as numpy prints them, lists as plain lists, a scenario
field's TOML kind."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import tpik
import tpik.sim

URDF = str(Path(__file__).resolve().parents[2] / "urdf" / "trident.urdf")


def message(call) -> str:
    with pytest.raises(ValueError) as error:
        call()
    return str(error.value)


def test_the_bell_height_is_named_by_its_argument():
    text = message(lambda: tpik.Hierarchy(13, lam=-1))
    assert "`lam` = -1" in text and "lambda" not in text


def test_a_task_is_named_by_its_place_and_constructor():
    robot = tpik.Robot.from_urdf(URDF)
    task = tpik.Task.camera_centering("nocam", 0.35, 0.1)
    text = message(lambda: tpik.Controller(robot, [[tpik.Task.joint_limits(0.1)], [task]]))
    assert text.startswith('levels[1][0] (Task.camera_centering), `camera`: no link "nocam"')
    assert "(links: vehicle, camera," in text and "<python>" not in text
    text = message(lambda: task.rows(robot, np.zeros(7)))
    assert text.startswith("Task.camera_centering, `camera`: no link"), text
    assert repr(task) == 'Task.camera_centering(camera="nocam", max=0.35, band=0.1, gain=1.0)'


def test_shapes_are_printed_as_numpy_prints_them():
    h = tpik.Hierarchy(13)
    text = message(lambda: h.add_level(np.zeros(13), np.zeros(1), np.zeros(1)))
    assert "got shape (13,)" in text
    robot = tpik.Robot.from_urdf(URDF)
    text = message(lambda: robot.forward_kinematics("end_effector", np.zeros(7), np.eye(3)))
    assert "got shape (3, 3)" in text


def test_scenario_errors_name_lists_and_toml_kinds():
    text = message(lambda: tpik.sim.run_scenario("nope"))
    assert "(trident, station_keeping, dual_arm_transport, cooperative_transport)" in text
    text = message(lambda: tpik.sim.run_scenario("trident", current=1))
    assert "expected a table of fields" in text and "Spec" not in text
