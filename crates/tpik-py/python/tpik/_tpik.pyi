"""Type stubs of the native module tpik._tpik."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from . import coop as coop  # the native submodule tpik._tpik.coop, re-exported as tpik.coop
from . import sim as sim  # the native submodule tpik._tpik.sim, re-exported as tpik.sim

Array = npt.NDArray[np.float64]
Frame = str | int
# a 4×4 transform, or (position (3,), quaternion (4,) as x, y, z, w)
Pose = Array | tuple[Array, Array]

MAX_DOF: int
__version__: str

class LevelReport:
    index: int
    kind: str
    rows: int
    active_rows: int
    max_activation: float
    requested: float
    achieved: float
    residual: float
    rank: int
    regularized: int
    max_penalty: float
    eigen_fallback: bool
    saturation: float
    @property
    def skipped(self) -> bool: ...

class Hierarchy:
    def __init__(
        self,
        n_dof: int,
        algorithm: str = "icat",
        lam: float = 1e-3,
        threshold: float = 1e-4,
        eta: float = 1.0,
    ) -> None: ...
    def add_level(self, jacobian: Array, activation: Array, reference: Array) -> None: ...
    def add_equality(self, jacobian: Array, reference: Array, alpha: float = 1.0) -> None: ...
    def add_least_priority(self, weights: Array) -> None: ...
    def set_bounds(self, lower: Array | None, upper: Array | None, floor: float = 0.1) -> None: ...
    def solve(self) -> Array: ...
    def clear(self) -> None: ...
    @property
    def reports(self) -> list[LevelReport]: ...
    @property
    def n_dof(self) -> int: ...
    @property
    def algorithm(self) -> str: ...
    @property
    def parameters(self) -> tuple[float, float, float]: ...
    def __len__(self) -> int: ...

class Robot:
    @staticmethod
    def from_urdf(path: str) -> Robot: ...
    @property
    def name(self) -> str: ...
    @property
    def dof(self) -> int: ...
    @property
    def n_dof(self) -> int: ...
    @property
    def joint_names(self) -> list[str]: ...
    @property
    def frame_names(self) -> list[str]: ...
    @property
    def lower_limits(self) -> Array: ...
    @property
    def upper_limits(self) -> Array: ...
    @property
    def velocity_limits(self) -> Array: ...
    @property
    def path(self) -> str: ...
    def forward_kinematics(
        self, frame: Frame, q: Array, vehicle_pose: Array | None = None
    ) -> Array: ...
    def jacobian(self, frame: Frame, q: Array, vehicle_pose: Array | None = None) -> Array: ...
    def manipulability(self, frame: Frame, q: Array, rows: str = "full") -> tuple[float, Array]: ...

class Task:
    @staticmethod
    def joint_limits(band: float, gain: float = 1.0) -> Task: ...
    @staticmethod
    def manipulability(
        frame: str, min: float, band: float, gain: float = 1.0, rows: str = "full"
    ) -> Task: ...
    @staticmethod
    def camera_centering(camera: str, max: float, band: float, gain: float = 1.0) -> Task: ...
    @staticmethod
    def horizontal_distance(frame: str, max: float, band: float, gain: float = 1.0) -> Task: ...
    @staticmethod
    def altitude(frame: str, min: float, max: float, band: float, gain: float = 1.0) -> Task: ...
    @staticmethod
    def tilt(max: float, band: float, gain: float = 1.0) -> Task: ...
    @staticmethod
    def frame_position(
        frame: str,
        goal: Array,
        gain: float = 1.0,
        max_speed: float = ...,
        relative_to: str = "object",
    ) -> Task: ...
    @staticmethod
    def frame_orientation(
        frame: str,
        goal: Array,
        gain: float = 1.0,
        max_speed: float = ...,
        relative_to: str = "object",
    ) -> Task: ...
    @staticmethod
    def vehicle_heading(yaw: float, gain: float = 1.0) -> Task: ...
    @staticmethod
    def arm_posture(reference: Array, gain: float = 1.0) -> Task: ...
    @staticmethod
    def closure(a: str, b: str, relative: Array, gain: float = 1.0) -> Task: ...
    @property
    def kind(self) -> str: ...
    @property
    def is_equality(self) -> bool: ...
    def rows(
        self,
        robot: Robot,
        q: Array,
        vehicle_pose: Array | None = None,
        object_pose: Array | None = None,
    ) -> tuple[Array, Array, Array, float, float]: ...

class TaskState:
    name: str
    value: float
    activation: float

class Controller:
    def __init__(
        self,
        robot: Robot,
        levels: Sequence[Sequence[Task]],
        algorithm: str = "icat",
        lam: float = 1e-4,
        threshold: float = 1e-2,
        eta: float = 1.0,
        least_priority: tuple[float, float] = (0.0, 1.0),
        velocity_limits: tuple[float, float] | None = None,
    ) -> None: ...
    @staticmethod
    def from_toml(robot: Robot, path: str) -> Controller: ...
    def step(
        self,
        q: Array,
        vehicle_pose: Pose,
        object_pose: Pose,
        vehicle_velocity: Array | None = None,
        time: float = 0.0,
    ) -> Array: ...
    @property
    def vehicle_reference(self) -> Array | None: ...
    @property
    def coordinated(self) -> bool: ...
    @property
    def task_names(self) -> list[str]: ...
    @property
    def task_states(self) -> list[TaskState]: ...
    @property
    def reports(self) -> list[LevelReport]: ...
