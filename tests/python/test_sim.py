"""tpik.sim.run_scenario: the trident scenario run from Python, its arrays checked against each
other and the scenario's limits, its MCAP log read back with the `mcap` package, overrides,
errors, and the GIL released while it runs."""

from __future__ import annotations

import threading
import time
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
import tpik
import tpik.sim
from mcap.reader import make_reader
from tpik.sim import Run, run_scenario

ROOT = Path(__file__).resolve().parents[2]
SUMMARY_KEYS = {
    "success",
    "grasped_at",
    "min_joint_margin",
    "min_manipulability",
    "max_qdot_step",
    "rms_error",
    "final_error",
    "final_angle_error",
    "max_closure_position",
    "max_closure_angle",
    "max_grip_position",
    "max_grip_angle",
    "max_internal_force",
    "max_internal_moment",
    "max_commanded_relative_speed",
    "max_commanded_relative_rate",
    "peak_torque",
    "peak_torque_joint",
    "real_time_factor",
}


def topics(path):
    """The topics of an MCAP file and how many messages each has."""
    with open(path, "rb") as f:
        return Counter(channel.topic for _, channel, _ in make_reader(f).iter_messages())


@pytest.fixture(scope="module")
def logged(tmp_path_factory):
    """The trident scenario, seed 0, with its log."""
    log = tmp_path_factory.mktemp("sim") / "trident.mcap"
    return run_scenario("trident", seed=0, log=log), log


@pytest.fixture(scope="module")
def run(logged):
    return logged[0]


def test_module():
    assert tpik.sim.scenarios() == [
        "trident",
        "station_keeping",
        "dual_arm_transport",
        "cooperative_transport",
    ]
    assert tpik.sim.run_scenario is run_scenario
    assert tpik.sim.Run is Run
    assert tpik._tpik.sim.run_scenario is run_scenario
    assert run_scenario.__doc__ and Run.__doc__


def test_trident_succeeds(run):
    assert isinstance(run, Run)
    assert run.success is True
    assert run.scenario == "trident" and run.seed == 0
    assert run.grasped_at is not None and 0.0 < run.grasped_at < run.simulated
    assert run.simulated < 60.0  # it stops once the grasp is held
    assert run.wall_time > 0.0
    assert run.ee_position_error[-1] <= 0.02
    assert set(run.summary) == SUMMARY_KEYS
    assert run.summary["success"] is True
    assert run.summary["grasped_at"] == run.grasped_at
    assert run.summary["final_error"] == run.ee_position_error[-1]
    assert run.summary["real_time_factor"] > 0.0
    assert "trident" in repr(run) and "success=True" in repr(run)


def test_shapes_and_dtypes(run):
    k = len(run.time)
    dof = len(run.joint_names)
    assert k > 100 and dof == 7
    expected = {
        "time": (k,),
        "q": (k, dof),
        "qdot": (k, dof),
        "qdot_ref": (k, dof),
        "vehicle_pose": (k, 4, 4),
        "vehicle_velocity": (k, 6),
        "vehicle_reference": (k, 6),
        "manipulability": (k,),
        "ee_position_error": (k,),
        "ee_angle_error": (k,),
        "current": (k, 3),
        "torques": (k, dof),
        "lower_limits": (dof,),
        "upper_limits": (dof,),
        "velocity_limits": (dof,),
    }
    for name, shape in expected.items():
        a = getattr(run, name)
        assert isinstance(a, np.ndarray), name
        assert a.shape == shape, name
        assert a.dtype == np.float64, name
        assert not a.flags.writeable, name
    assert run.thrusts.dtype == np.float64
    assert run.thrusts.ndim == 2 and run.thrusts.shape[0] == k and run.thrusts.shape[1] > 0
    assert run.vision_update.shape == (k,) and run.vision_update.dtype == np.bool_
    assert run.vision_update.any() and not run.vision_update.all()
    assert isinstance(run.joint_names, list) and all(isinstance(n, str) for n in run.joint_names)
    assert list(run.activations) == run.task_names and len(run.task_names) > 0
    for name, a in run.activations.items():
        assert a.shape == (k,) and a.dtype == np.float64, name
        assert np.all((a >= 0.0) & (a <= 1.0)), name
    for name in ("time", "q", "qdot", "qdot_ref", "vehicle_pose", "ee_position_error"):
        assert np.all(np.isfinite(getattr(run, name))), name
    dt = np.diff(run.time)
    assert run.time[0] >= 0.0 and np.all(dt > 0.0)
    np.testing.assert_allclose(dt, 0.01, atol=1e-9)  # the 100 Hz kinematic controller
    assert run.time[-1] <= run.simulated + 1e-9
    assert isinstance(run.manipulability_bound, float)


def test_frozen(run):
    with pytest.raises(AttributeError):
        run.success = False
    with pytest.raises(ValueError):
        run.q[0, 0] = 1.0
    with pytest.raises(TypeError):
        Run()
    # a fresh dict every time: mutating one does not change the run
    run.summary["success"] = False
    assert run.summary["success"] is True


def test_vehicle_poses_are_rigid(run):
    m = run.vehicle_pose
    r = m[:, :3, :3]
    eye = np.broadcast_to(np.eye(3), r.shape)
    np.testing.assert_allclose(np.einsum("kji,kjl->kil", r, r), eye, atol=1e-9)
    np.testing.assert_allclose(np.linalg.det(r), 1.0, atol=1e-9)
    np.testing.assert_array_equal(m[:, 3, :], np.broadcast_to([0.0, 0.0, 0.0, 1.0], (len(m), 4)))


def test_limits_kept(run):
    lower, upper = run.lower_limits, run.upper_limits
    assert np.all(lower < upper) and np.all(run.velocity_limits > 0.0)
    assert np.all(run.q >= lower) and np.all(run.q <= upper)
    margin = np.minimum(run.q - lower, upper - run.q).min()
    assert run.summary["min_joint_margin"] == pytest.approx(margin)
    # the plant stops its joints at their limits: what the limit task keeps is the margin
    assert margin >= 0.02, margin
    after = run.time >= 5.0
    assert after.any()
    assert np.all(run.manipulability[after] >= run.manipulability_bound)
    assert run.summary["min_manipulability"] == pytest.approx(run.manipulability[after].min())


def test_log_is_valid_mcap(logged):
    _, log = logged
    counts = topics(log)
    for topic in ("/tf", "/scene", "/tpik/activations"):
        assert counts.get(topic, 0) > 0, f"{topic} missing from {sorted(counts)}"
    with open(log, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None and summary.statistics is not None
    assert summary.statistics.message_count == sum(counts.values())


def test_duration_override():
    run = run_scenario("trident", duration=2.0)
    assert run.time[-1] < 2.0
    assert run.simulated == pytest.approx(2.0)
    assert run.success is False and run.grasped_at is None
    assert run.summary["success"] is False


def test_field_overrides():
    run = run_scenario("trident", duration=1.0, current__mean=[0.0, 0.0, 0.0])
    assert run.success is False
    # no current at all, then a steady one (lists, tuples, ints and floats all convert)
    run = run_scenario("trident", duration=1.0, current__mean=[0, 0, 0], current__sigma=0)
    np.testing.assert_array_equal(run.current, 0.0)
    run = run_scenario("trident", duration=1.0, current__mean=(0.3, 0.0, 0.0), current__sigma=0.0)
    np.testing.assert_allclose(run.current, np.broadcast_to([0.3, 0.0, 0.0], run.current.shape))
    run = run_scenario("trident", seed=7, duration=0.5, vision__position_noise=0.01)
    assert run.seed == 7


def test_same_seed_same_run():
    a = run_scenario("trident", seed=3, duration=1.0)
    b = run_scenario("trident", seed=3, duration=1.0)
    np.testing.assert_array_equal(a.q, b.q)
    np.testing.assert_array_equal(a.current, b.current)


def test_scenario_file(tmp_path):
    run = run_scenario(ROOT / "scenarios" / "trident.toml", duration=0.5)
    assert run.scenario == "trident" and len(run.time) == 50


def test_unknown_scenario():
    with pytest.raises(ValueError, match="no_such_scenario") as e:
        run_scenario("no_such_scenario")
    assert "trident" in str(e.value)  # it lists the built-in ones
    with pytest.raises(ValueError, match="missing.toml"):
        run_scenario(str(ROOT / "missing.toml"))


def test_unknown_field():
    with pytest.raises(ValueError, match="bogus_field"):
        run_scenario("trident", bogus_field=1)
    with pytest.raises(ValueError, match="bogus"):
        run_scenario("trident", current__bogus=1.0)


def test_bad_values():
    with pytest.raises(ValueError, match="seed"):
        run_scenario("trident", seed="x")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="seed"):
        run_scenario("trident", seed=-1)
    with pytest.raises(ValueError, match="current.mean"):
        run_scenario("trident", current__mean=[0.1, 0.2])
    with pytest.raises(ValueError, match="duration"):
        run_scenario("trident", duration=-1.0)


def test_unsupported_override_type():
    with pytest.raises(TypeError, match="current__mean"):
        run_scenario("trident", current__mean={"x": 1.0})  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="vision__camera"):
        run_scenario("trident", vision__camera=None)  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="current__mean"):
        run_scenario("trident", current__mean=[0.0, object(), 0.0])  # type: ignore[list-item]


def test_diverging_run(tmp_path):
    log = tmp_path / "diverged.mcap"
    with pytest.raises(ValueError, match="diverged") as e:
        run_scenario("trident", log=log, current__mean=[1e200, 0.0, 0.0])
    message = str(e.value)
    assert "got to t =" in message
    assert f"the partial log at {log} is a valid MCAP file" in message
    assert isinstance(e.value.run, Run)  # type: ignore[attr-defined]
    assert len(e.value.run.time) < 10  # type: ignore[attr-defined]
    assert "/scene" in topics(log)


def test_log_not_writable(tmp_path):
    log = tmp_path / "no_such_directory" / "run.mcap"
    with pytest.raises(ValueError, match="no_such_directory") as e:
        run_scenario("trident", log=str(log))
    assert f"no valid log was written at {log}" in str(e.value)


def count_during(target):
    """Counts in a Python loop while a thread runs `target`: the times of the counts."""
    thread = threading.Thread(target=target)
    times = []
    thread.start()
    while thread.is_alive():
        times.append(time.perf_counter())
    thread.join()
    return np.array(times)


def test_gil_released():
    """A thread runs the scenario while this one counts: this loop keeps running throughout
    the run, in every quarter of it. Holding the GIL through the run would stop the loop
    for the whole run. (Not a rate: how fast it counts depends on the machine's load.)"""
    result = []
    times = count_during(lambda: result.append(run_scenario("trident")))
    assert result and result[0].success
    start, end = times[0], times[-1]
    assert end - start >= 0.9 * result[0].wall_time
    edges = np.linspace(start, end, 5)
    per_quarter = np.histogram(times, edges)[0]
    assert np.all(per_quarter > 0), per_quarter


def test_trident_has_no_payload_figures(run):
    for key in (
        "max_closure_position",
        "max_closure_angle",
        "max_grip_position",
        "max_internal_force",
        "max_commanded_relative_speed",
    ):
        assert run.summary[key] is None


def test_dual_arm_transport_from_python():
    run = tpik.sim.run_scenario("dual_arm_transport", seed=1)
    s = run.summary
    assert run.success and s["success"]
    assert run.q.shape[1] == 14 and run.qdot_ref.shape[1] == 14
    assert s["final_error"] <= 0.02 and np.degrees(s["final_angle_error"]) <= 2.0
    assert 0.0 <= s["max_closure_position"] <= 0.005
    assert 0.0 < s["peak_torque"] < 120.0
    assert np.all(run.q >= run.lower_limits) and np.all(run.q <= run.upper_limits)
    assert any(name.startswith("closure") for name in run.activations)
