"""Simulations of the vehicle-manipulator in water (tpik-sim), from Python.

:func:`run_scenario` runs a scenario (a built-in one, see :func:`scenarios`, or a scenario
TOML file) with the kinematic and dynamic control layers in the loop, the GIL released, and
returns a :class:`Run`: one row per kinematic-controller step, as read-only numpy arrays.

>>> import tpik.sim
>>> run = tpik.sim.run_scenario("trident", seed=0, current__mean=[0.2, 0.0, 0.0])
>>> run.success, run.q.shape, run.activations.keys()  # doctest: +SKIP
"""

from ._tpik.sim import Run, run_scenario, scenarios

__all__ = ["Run", "run_scenario", "scenarios"]
