"""tpik.sim.campaign: the same table with one worker, two and a local Ray instance; a
diverging run is a row with its error; bad seeds and sweeps raise errors naming them;
Ctrl-C stops a run."""

from __future__ import annotations

import _thread
import signal
import threading
import time

import pandas as pd
import pytest
import tpik.sim
from mcap.reader import make_reader
from tpik._tpik.sim import _interrupt_probe as probe
from tpik.sim import campaign

SHORT = {"duration": 2.0}
SWEEP = {"current.mean.0": [0.1, 1e300]}


def strip(table: pd.DataFrame) -> pd.DataFrame:
    return table.drop(columns=["wall_time"])


def test_the_table_is_the_same_with_one_worker_or_two():
    one = campaign("trident", range(3), sweep=SWEEP, overrides=SHORT, jobs=1)
    two = campaign("trident", [0, 1, 2], sweep=SWEEP, overrides=SHORT, jobs=2)
    assert isinstance(one, pd.DataFrame)
    pd.testing.assert_frame_equal(strip(one), strip(two))
    assert list(one["index"]) == list(range(6))
    assert list(one["seed"]) == [0, 1, 2, 0, 1, 2]
    assert list(one["current.mean.0"]) == [0.1, 0.1, 0.1, 1e300, 1e300, 1e300]
    assert one["error"][:3].isna().all()
    assert one["error"][3:].str.contains("diverged").all()
    assert not one["success"][3:].any()
    assert (one["simulated"][:3] == 2.0).all()
    # the seeds give different runs
    assert one["final_error"][0] != one["final_error"][1]


def test_sweep_specs_seeds_and_errors():
    table = campaign("trident", "4..=5", sweep=["current.sigma=0,0.01"], overrides=SHORT)
    assert list(table["seed"]) == [4, 5, 4, 5]
    assert list(table["current.sigma"]) == [0, 0, 0.01, 0.01]
    ranged = tpik.sim.campaign_plan("trident", [0], [("current.mean.0", "0:0.3:4")])
    assert [o[0][1] for _, o in ranged] == pytest.approx([0.0, 0.1, 0.2, 0.3], abs=1e-15)
    # `__` stands for `.` in a sweep's key, given its values as a range or as a list
    for values in ("0:0.3:4", [0.0, 0.1, 0.2, 0.3]):
        plan = tpik.sim.campaign_plan("trident", [0], [("current__mean__0", values)])
        assert [o[0][0] for _, o in plan] == ["current.mean.0"] * 4
    with pytest.raises(ValueError, match=r"sweep current\.sigma = -1.*sigma >= 0"):
        campaign("trident", 0, sweep={"current.sigma": [0.01, -1]})
    with pytest.raises(ValueError, match="current.speed.*unknown field"):
        campaign("trident", 0, sweep={"current.speed": "0:0.3:3"})
    with pytest.raises(ValueError, match="COUNT `0`"):
        campaign("trident", 0, sweep={"duration": "1:2:0"})
    with pytest.raises(ValueError, match="`seeds` 'a..b'"):
        campaign("trident", "a..b")
    with pytest.raises(TypeError, match="seeds"):
        campaign("trident", [0, "1"])  # type: ignore[list-item]
    with pytest.raises(ValueError, match="backend"):
        campaign("trident", 0, backend="slurm")


def test_ray_gives_the_same_table():
    ray = pytest.importorskip("ray")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        started = time.perf_counter()
        remote = campaign("trident", range(3), sweep=SWEEP, overrides=SHORT, backend="ray", chunk=2)
        print(f"ray: {len(remote)} runs in {time.perf_counter() - started:.1f} s")
    finally:
        ray.shutdown()
    local = campaign("trident", range(3), sweep=SWEEP, overrides=SHORT, jobs=2)
    pd.testing.assert_frame_equal(strip(remote), strip(local))


@pytest.fixture
def ctrl_c():
    """Python's own SIGINT handler for the test: a process started with SIGINT ignored (in
    the background of a non-interactive shell, under nohup) keeps it ignored, and then
    `_thread.interrupt_main` does nothing at all (the cause of a failure seen once: "DID NOT
    RAISE")."""
    before = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, before)


@pytest.mark.parametrize("at", ["before", "during", "after"])
def test_ctrl_c_is_raised_wherever_it_comes(ctrl_c, at):
    # the interrupt placed on purpose: pending before the call, from the work's thread while
    # it runs, from the work's thread as it returns
    raised, started, saw_stop = probe(at)
    assert raised == "KeyboardInterrupt", at
    # pending before: no work starts; during: the work is told to stop
    assert started == (at != "before"), at
    if at == "during":
        assert saw_stop


def test_ctrl_c_stops_a_run(ctrl_c, tmp_path):
    # station keeping for 600 s (seconds of wall time): Ctrl-C while it runs; its log ends
    # where the run was stopped, long before its end
    log = tmp_path / "stopped.mcap"
    threading.Timer(0.5, _thread.interrupt_main).start()
    with pytest.raises(KeyboardInterrupt):
        tpik.sim.run_scenario("station_keeping", duration=600.0, log=log)
    with open(log, "rb") as f:
        ends = [m.log_time for _, _, m in make_reader(f).iter_messages()]
    assert 0 < max(ends) / 1e9 < 300.0
    threading.Timer(0.5, _thread.interrupt_main).start()
    with pytest.raises(KeyboardInterrupt):
        campaign("station_keeping", range(100), overrides={"duration": 600.0}, jobs=2)
    # two agents
    threading.Timer(0.5, _thread.interrupt_main).start()
    with pytest.raises(KeyboardInterrupt):
        tpik.sim.run_scenario("cooperative_transport")
