"""tpik: task-priority control for floating manipulators.

A strict hierarchy of equality and inequality objectives solved into the velocity reference
y = [q̇; v] of a vehicle-manipulator system (Simetti, Casalino et al. 2014, and iCAT), from
Python, at nearly native speed:

- :class:`Hierarchy`: the engine, levels of (J, activation, reference) rows;
- :class:`Robot`: a model loaded from URDF, its kinematics (world ENU, vehicle FLU);
- :class:`Task`: the task library (joint limits, manipulability, camera centering, ...);
- :class:`Controller`: a stack of tasks (from a TOML file or Python) stepped from a state;
- :mod:`tpik.sim`: scenarios simulated in water (:func:`tpik.sim.run_scenario`);
- :mod:`tpik.coop`: two agents carrying one object, the cooperation policy's functions.
"""

from . import coop, sim
from ._tpik import (
    MAX_DOF,
    Controller,
    Hierarchy,
    LevelReport,
    Robot,
    Task,
    TaskState,
    __version__,
)

__all__ = [
    "MAX_DOF",
    "Controller",
    "Hierarchy",
    "LevelReport",
    "Robot",
    "Task",
    "TaskState",
    "__version__",
    "coop",
    "sim",
]
