"""Simulations of the vehicle-manipulator in water (tpik-sim), from Python.

:func:`run_scenario` runs a scenario (a built-in one, see :func:`scenarios`, or a scenario
TOML file) with the kinematic and dynamic control layers in the loop, the GIL released, and
returns a :class:`Run`: one row per kinematic-controller step, as read-only numpy arrays.
:func:`campaign` runs many (seeds × swept fields) on every core or on a Ray cluster and
returns one row per run.

>>> import tpik.sim
>>> run = tpik.sim.run_scenario("trident", seed=0, current__mean=[0.2, 0.0, 0.0])
>>> run.success, run.q.shape, run.activations.keys()  # doctest: +SKIP
>>> table = tpik.sim.campaign("trident", range(20), sweep={"current.mean.0": "0:0.3:4"})
>>> table.groupby("current.mean.0").success.mean()  # doctest: +SKIP
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

from ._tpik.sim import CoopRun, Run, campaign_plan, campaign_run, run_scenario, scenarios

__all__ = ["CoopRun", "Run", "campaign", "run_scenario", "scenarios"]


def _seeds(seeds: int | str | Iterable[int]) -> list[int]:
    if isinstance(seeds, bool):
        raise TypeError("`seeds`: expected an int, a range, an iterable of ints or 'A..B'")
    if isinstance(seeds, int):
        return [seeds]
    if isinstance(seeds, str):
        text = seeds.strip()
        try:
            if "..=" in text:
                a, b = text.split("..=")
                return list(range(int(a), int(b) + 1))
            if ".." in text:
                a, b = text.split("..")
                return list(range(int(a), int(b)))
            return [int(text)]
        except ValueError:
            raise ValueError(f"`seeds` {seeds!r}: expected 'A..B', 'A..=B' or one seed") from None
    out = []
    for s in seeds:
        if isinstance(s, bool) or not isinstance(s, int):
            raise TypeError(f"`seeds`: {s!r} is not an int")
        if s < 0:
            raise ValueError(f"`seeds`: {s} is negative")
        out.append(s)
    return out


def _sweeps(sweep: Mapping[str, Any] | Sequence[str] | None) -> list[tuple[str, Any]]:
    if sweep is None:
        return []
    if isinstance(sweep, Mapping):
        return [(str(k), v) for k, v in sweep.items()]
    out = []
    for spec in sweep:
        if not isinstance(spec, str) or "=" not in spec:
            raise ValueError(f"sweep {spec!r}: expected 'KEY=START:STOP:COUNT' or 'KEY=V1,V2'")
        key, values = spec.split("=", 1)
        out.append((key.strip(), values.strip()))
    return out


def _table(rows: list[dict[str, Any]]) -> Any:
    try:
        import pandas as pd
    except ImportError:
        return rows
    return pd.DataFrame(rows)


def _ray_chunk(scenario: str, jobs: list, first: int) -> list[dict[str, Any]]:
    from ._tpik.sim import campaign_run as run

    return run(scenario, jobs, first, 1)


def campaign(
    scenario: str | os.PathLike[str],
    seeds: int | str | Iterable[int],
    sweep: Mapping[str, Any] | Sequence[str] | None = None,
    overrides: Mapping[str, Any] | None = None,
    backend: str = "local",
    jobs: int | None = None,
    chunk: int | None = None,
) -> Any:
    """Runs ``scenario`` for every seed and every combination of the swept values.

    ``seeds``: an int, an iterable of ints (``range(200)``) or ``"A..B"``. ``sweep``: a dict
    ``{key: values}`` (a list of values, or a ``"START:STOP:COUNT"`` string: evenly spaced,
    both ends included) or a list of ``"KEY=..."`` specs; keys are dotted field paths
    (``current.mean.0``: an array's element), ``__`` may stand for ``.``; the first sweep
    varies slowest, the seeds fastest. ``overrides``: fields set in every run. Every value
    is checked before any run starts (``ValueError`` naming it).

    ``backend="local"`` runs on ``jobs`` threads (``None``: every core), the GIL released;
    ``backend="ray"`` sends chunks of ``chunk`` runs (default: about four per worker) as
    Ray tasks to the cluster ``ray.init`` connected to (``pip install tpik[ray]``). Either
    way the rows come back in plan order and are the same but for ``wall_time``. A run that
    fails to simulate is a row with its ``error``. Ctrl-C stops a local campaign
    (``KeyboardInterrupt``).

    Returns a pandas DataFrame with one row per run (``index``, ``scenario``, ``seed``, one
    column per override, ``success``, ``goal_time``, ``min_joint_margin``,
    ``min_manipulability``, ``max_qdot_step``, ``final_error``, ``max_closure``,
    ``simulated``, ``wall_time``, ``error``), or a list of dicts without pandas.
    """
    name = os.fspath(scenario)
    plan = campaign_plan(name, _seeds(seeds), _sweeps(sweep), dict(overrides or {}))
    if backend == "local":
        workers = 0 if jobs is None else int(jobs)
        if workers < 0:
            raise ValueError(f"`jobs` {jobs}: expected None (every core) or a count >= 1")
        return _table(campaign_run(name, plan, 0, workers))
    if backend != "ray":
        raise ValueError(f"`backend` {backend!r}: expected 'local' or 'ray'")
    try:
        import ray
    except ImportError:
        raise ImportError("backend='ray' needs ray: pip install tpik[ray]") from None
    if not ray.is_initialized():
        ray.init()
    workers = max(1, int(ray.available_resources().get("CPU", 1)))
    size = chunk or max(1, -(-len(plan) // (4 * workers)))
    if size < 1:
        raise ValueError(f"`chunk` {chunk}: expected a count >= 1")
    task = ray.remote(num_cpus=1)(_ray_chunk)
    futures = [task.remote(name, plan[i : i + size], i) for i in range(0, len(plan), size)]
    rows: list[dict[str, Any]] = []
    for part in ray.get(futures):
        rows.extend(part)
    return _table(rows)
