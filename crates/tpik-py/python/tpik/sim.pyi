"""Type stubs of tpik.sim (the native submodule tpik._tpik.sim)."""

from __future__ import annotations

import os
from collections.abc import Iterable, Mapping, Sequence
from typing import Any, Literal, TypedDict

import numpy as np
import numpy.typing as npt

Array = npt.NDArray[np.float64]
OverrideValue = bool | int | float | str | list[OverrideValue] | tuple[OverrideValue, ...]

class _Summary(TypedDict):
    """`Run.summary` (a plain dict at run time)."""

    success: bool
    grasped_at: float | None
    min_joint_margin: float
    min_manipulability: float
    max_qdot_step: float
    rms_error: float
    final_error: float
    final_angle_error: float
    max_closure_position: float | None
    max_closure_angle: float | None
    max_grip_position: float | None
    max_grip_angle: float | None
    max_internal_force: float | None
    max_internal_moment: float | None
    max_commanded_relative_speed: float | None
    max_commanded_relative_rate: float | None
    peak_torque: float
    peak_torque_joint: int
    real_time_factor: float

class Run:
    """A run of a scenario: one row per kinematic-controller step (k rows), read-only."""

    @property
    def time(self) -> Array:
        """Simulated time of every sample (s), (k,)."""
    @property
    def q(self) -> Array:
        """Joint positions, (k, dof), columns in `joint_names` order."""
    @property
    def qdot(self) -> Array:
        """Joint velocities, (k, dof)."""
    @property
    def qdot_ref(self) -> Array:
        """The kinematic controller's joint velocity reference, (k, dof)."""
    @property
    def vehicle_pose(self) -> Array:
        """The vehicle's pose (world ENU, homogeneous), (k, 4, 4)."""
    @property
    def vehicle_velocity(self) -> Array:
        """The vehicle's velocity (its frame FLU: linear, angular), (k, 6)."""
    @property
    def vehicle_reference(self) -> Array:
        """The vehicle velocity the dynamic layer was asked to track, (k, 6)."""
    @property
    def manipulability(self) -> Array:
        """The stack's manipulability (NaN without the task), (k,)."""
    @property
    def ee_position_error(self) -> Array:
        """The goal frame's distance to its goal (m), (k,)."""
    @property
    def ee_angle_error(self) -> Array:
        """The goal frame's angle to its goal orientation (rad), (k,)."""
    @property
    def vision_update(self) -> npt.NDArray[np.bool_]:
        """Whether a new vision estimate arrived since the previous sample, (k,)."""
    @property
    def current(self) -> Array:
        """The water current (world, m/s), (k, 3)."""
    @property
    def thrusts(self) -> Array:
        """Every thruster's thrust (N), (k, n_thrusters)."""
    @property
    def torques(self) -> Array:
        """Every joint's torque (N m), (k, dof)."""
    @property
    def activations(self) -> dict[str, Array]:
        """Every task's largest activation: task name -> (k,) array."""
    @property
    def joint_names(self) -> list[str]:
        """Arm joint names, in the columns' order."""
    @property
    def task_names(self) -> list[str]:
        """Task names, the keys of `activations`."""
    @property
    def lower_limits(self) -> Array:
        """Lower joint limits, (dof,)."""
    @property
    def upper_limits(self) -> Array:
        """Upper joint limits, (dof,)."""
    @property
    def velocity_limits(self) -> Array:
        """Joint velocity limits, (dof,)."""
    @property
    def manipulability_bound(self) -> float | None:
        """The stack's lowest allowed manipulability, or None without the task."""
    @property
    def success(self) -> bool:
        """Whether the goal was met (reached and held, or held within tolerance)."""
    @property
    def grasped_at(self) -> float | None:
        """When the goal was reached to stay (s), or None."""
    @property
    def summary(self) -> _Summary:
        """success, grasped_at, min_joint_margin, min_manipulability, max_qdot_step,
        rms_error, final_error, real_time_factor."""
    @property
    def simulated(self) -> float:
        """Simulated time (s)."""
    @property
    def wall_time(self) -> float:
        """Wall-clock time of the run (s)."""
    @property
    def scenario(self) -> str:
        """The scenario's name."""
    @property
    def seed(self) -> int:
        """Its seed."""

class CoopRun:
    """A run of two agents carrying one object: one row per control step (k rows), read-only,
    agent a's column first."""

    @property
    def time(self) -> Array:
        """Simulated time of every sample (s), (k,)."""
    @property
    def position_error(self) -> Array:
        """The object's distance to its goal (m), (k,)."""
    @property
    def angle_error(self) -> Array:
        """The object's angle to its goal orientation (rad), (k,)."""
    @property
    def internal_force(self) -> Array:
        """The internal force the two grippers exert on it (N), (k,)."""
    @property
    def internal_moment(self) -> Array:
        """The internal moment (N m), (k,)."""
    @property
    def hold(self) -> Array:
        """Each agent's hold factor (1 moving, 0 holding), (k, 2)."""
    @property
    def peer_age(self) -> Array:
        """The age of each agent's newest message from its peer (s), (k, 2)."""
    @property
    def arrived_at(self) -> float | None:
        """When the object came within tolerance of its goal to stay (s), or None."""
    @property
    def success(self) -> bool:
        """Whether the object arrived."""
    @property
    def min_joint_margin(self) -> float:
        """The least distance of any joint of either agent from its limit."""
    @property
    def max_torque_ratio(self) -> float:
        """The largest |torque| / effort of any joint of either agent."""
    @property
    def messages(self) -> tuple[int, int, int]:
        """Messages the link carried: (sent, lost, delivered)."""
    @property
    def wall_time(self) -> float:
        """Wall-clock time of the run (s)."""

def run_scenario(
    name: str | os.PathLike[str],
    seed: int = 0,
    duration: float | None = None,
    log: str | os.PathLike[str] | None = None,
    log_format: Literal["foxglove", "ros2"] = "foxglove",
    **overrides: OverrideValue,
) -> Run | CoopRun:
    """Runs a scenario (built-in name or TOML path); keywords override its fields, `__`
    standing for `.`; a scenario with two agents (`cooperative_transport`) gives a CoopRun.
    `log` is an MCAP file (log_format "foxglove") or a rosbag2 folder
    ("ros2"). Raises ValueError (bad scenario, field or value, or a failed run, the
    partial Run in the exception's `run` attribute) or TypeError (unsupported value)."""

def scenarios() -> list[str]:
    """The built-in scenarios' names."""

Job = tuple[int, list[tuple[str, OverrideValue]]]

def campaign_plan(
    scenario: str | os.PathLike[str],
    seeds: list[int],
    sweeps: list[tuple[str, str | list[OverrideValue]]],
    overrides: dict[str, OverrideValue] | None = None,
) -> list[Job]:
    """Every (seed, overrides) of a campaign, each value checked against the scenario."""

def campaign_run(
    scenario: str | os.PathLike[str], jobs: list[Job], first: int = 0, workers: int = 0
) -> list[dict[str, object]]:
    """Runs the jobs on `workers` threads (0: every core); one dict per run, in order."""

def campaign(
    scenario: str | os.PathLike[str],
    seeds: int | str | Iterable[int],
    sweep: Mapping[str, str | list[OverrideValue]] | Sequence[str] | None = None,
    overrides: Mapping[str, OverrideValue] | None = None,
    backend: str = "local",
    jobs: int | None = None,
    chunk: int | None = None,
) -> Any:
    """Runs every seed × swept combination; a pandas DataFrame (else a list of dicts), one
    row per run in plan order."""
