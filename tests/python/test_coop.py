"""The cooperation policy of two agents carrying one object (tpik.coop, tpik-core's `coop`)
against a numpy reference written here from the formulas (Simetti & Casalino 2017): numpy's
SVD and eigh where the core uses its own eigensolvers on 6×6 matrices (C^# from the 6×12 C's
SVD here, from the 6×6 CCᵀ in the core)."""

from __future__ import annotations

import numpy as np
import pytest
import tpik.coop

DROP = 1e-8


def bell(s: np.ndarray, lam: float, th: float) -> np.ndarray:
    s = np.abs(s)
    return np.where(s <= th, lam * (0.5 * np.cos(np.pi * s / th) + 0.5), 0.0)


def reg_pinv(m: np.ndarray, lam: float, th: float) -> np.ndarray:
    """iCAT's regularized pseudo-inverse P(MᵀM)Mᵀ of any matrix, from its SVD: σ → σ³/(σ⁴ +
    p(σ²)), the directions with σ² <= 1e-8 dropped."""
    u, sigma, vt = np.linalg.svd(m, full_matrices=False)
    e = sigma**2
    g = np.where(e > DROP, sigma * e / (e**2 + bell(e, lam, th)), 0.0)
    return vt.T @ np.diag(g) @ u.T


def feasible_ref(j_o: np.ndarray, q: np.ndarray, lam: float, th: float) -> np.ndarray:
    x = j_o @ q
    return x @ reg_pinv(x, lam, th)


def project_ref(h_a, h_b, x_hat, lam, th):
    c = np.hstack([h_a, -h_b])
    u = np.concatenate([x_hat, x_hat])
    v = (np.eye(12) - reg_pinv(c, lam, th) @ c) @ u
    return h_a @ v[:6], h_b @ v[6:]


def projector(rng: np.random.Generator, rank: int) -> np.ndarray:
    if rank == 0:
        return np.zeros((6, 6))
    q, _ = np.linalg.qr(rng.uniform(-1, 1, (6, rank)))
    return q @ q.T


def regularized(rng: np.random.Generator, rank: int, n: int = 13) -> np.ndarray:
    """An H as an agent computes it: J_o times a projector with directions in the bell."""
    j = rng.uniform(-1, 1, (6, n))
    basis, _ = np.linalg.qr(rng.uniform(-1, 1, (n, n)))
    w = rng.uniform(0.0, 0.2, rank)
    q = basis[:, :rank] @ np.diag(w) @ basis[:, :rank].T
    return tpik.coop.feasible(j, q)


@pytest.mark.parametrize("rank_a", range(7))
@pytest.mark.parametrize("rank_b", range(7))
def test_projection_matches_numpy_for_every_pair_of_ranks(rank_a, rank_b):
    rng = np.random.default_rng(100 * rank_a + rank_b)
    for lam, th in [(1e-4, 1e-2), (1e-3, 1e-1)]:
        for h_a, h_b in [
            (projector(rng, rank_a), projector(rng, rank_b)),
            (regularized(rng, rank_a), regularized(rng, rank_b)),
        ]:
            x_hat = rng.uniform(-1, 1, 6)
            a, b = tpik.coop.project(h_a, h_b, x_hat, lam, th)
            ea, eb = project_ref(h_a, h_b, x_hat, lam, th)
            np.testing.assert_allclose(a, ea, rtol=0, atol=1e-9)
            np.testing.assert_allclose(b, eb, rtol=0, atol=1e-9)


@pytest.mark.parametrize("rank_a", range(7))
@pytest.mark.parametrize("rank_b", range(7))
def test_projected_velocities_are_feasible_for_both_and_agree(rank_a, rank_b):
    rng = np.random.default_rng(1000 + 10 * rank_a + rank_b)
    cases = 0
    for _ in range(20):
        h_a, h_b = projector(rng, rank_a), projector(rng, rank_b)
        s = np.linalg.svd(np.hstack([h_a, -h_b]), compute_uv=False)
        if np.any((s > 1e-9) & (s < 1e-3)):
            continue  # near the bell, where the result is smoothed, not exact
        x_hat = rng.uniform(-1, 1, 6)
        a, b = tpik.coop.project(h_a, h_b, x_hat, 0.0, 1e-9)
        np.testing.assert_allclose(h_a @ a, a, atol=1e-9)
        np.testing.assert_allclose(h_b @ b, b, atol=1e-9)
        np.testing.assert_allclose(a, b, atol=1e-9)
        cases += 1
    assert cases >= 10


def test_equal_unconstrained_agents_move_the_object_as_asked():
    rng = np.random.default_rng(7)
    for _ in range(20):
        desired = rng.uniform(-0.2, 0.2, 6)
        mu = tpik.coop.weight(0.05, desired, desired)
        assert mu == 0.05
        x_hat = tpik.coop.blend(desired, mu, desired, mu)
        a, b = tpik.coop.project(np.eye(6), np.eye(6), x_hat)
        np.testing.assert_allclose(a, desired, atol=1e-12)
        np.testing.assert_allclose(b, desired, atol=1e-12)


def test_feasible_matches_numpy():
    rng = np.random.default_rng(3)
    for n in (7, 13, 20):
        for rank in range(0, n + 1, 3):
            j = rng.uniform(-1, 1, (6, n))
            basis, _ = np.linalg.qr(rng.uniform(-1, 1, (n, n)))
            w = rng.uniform(0.0, 1.0, rank)
            q = basis[:, :rank] @ np.diag(w) @ basis[:, :rank].T
            h = tpik.coop.feasible(j, q, 1e-4, 1e-2)
            np.testing.assert_allclose(h, feasible_ref(j, q, 1e-4, 1e-2), rtol=0, atol=1e-9)
            np.testing.assert_array_equal(h, h.T)


def test_weights_and_blend_match_their_formulas():
    rng = np.random.default_rng(5)
    for _ in range(20):
        desired, own, other = (rng.uniform(-1, 1, 6) for _ in range(3))
        mu = tpik.coop.weight(0.1, desired, own)
        assert mu == pytest.approx(0.1 + np.linalg.norm(desired - own), abs=1e-15)
        x = tpik.coop.blend(own, mu, other, 2.0)
        np.testing.assert_allclose(x, (mu * own + 2.0 * other) / (mu + 2.0), atol=1e-15)


def test_bad_arguments_name_what_is_wrong():
    eye = np.eye(6)
    with pytest.raises(ValueError, match="h_b"):
        tpik.coop.project(eye, np.eye(5), np.zeros(6))
    with pytest.raises(ValueError, match="x_hat"):
        tpik.coop.project(eye, eye, np.zeros(5))
    with pytest.raises(ValueError, match="NaN"):
        tpik.coop.project(eye, eye, np.array([0, 0, np.nan, 0, 0, 0.0]))
    with pytest.raises(ValueError, match="j_o"):
        tpik.coop.feasible(np.zeros((5, 13)), np.eye(13))
    with pytest.raises(ValueError, match="`q`"):
        tpik.coop.feasible(np.zeros((6, 13)), np.eye(12))
    with pytest.raises(ValueError, match="weights"):
        tpik.coop.blend(np.zeros(6), 0.0, np.zeros(6), 0.0)
    with pytest.raises(ValueError, match="threshold"):
        tpik.coop.project(eye, eye, np.zeros(6), 1e-4, 0.0)
    with pytest.raises(TypeError, match="h_a"):
        tpik.coop.project([[1.0]], eye, np.zeros(6))


def test_two_agents_carry_the_pipe_from_python(tmp_path):
    """The closed loop (tpik.sim.run_scenario on cooperative_transport): the pipe arrives
    within the goal's 3 cm and 3°, no joint near a limit, and the log is written."""
    import tpik.sim

    log = tmp_path / "coop.mcap"
    run = tpik.sim.run_scenario("cooperative_transport", seed=1, log=log)
    assert isinstance(run, tpik.sim.CoopRun)
    assert run.success and run.arrived_at > 10.0
    assert run.position_error[-1] < 0.03 and run.angle_error[-1] < np.radians(3)
    assert run.min_joint_margin > 0.3 and run.max_torque_ratio < 0.8
    assert run.hold.shape == (len(run.time), 2) and np.all(run.hold[-1] == 1.0)
    sent, lost, delivered = run.messages
    # what is neither lost nor delivered is in flight at the end: 0.2 s of both agents' messages
    assert 0 <= sent - lost - delivered <= 8 and 0.05 < lost / sent < 0.15
    assert log.stat().st_size > 100_000
    with pytest.raises(ValueError, match="log_format"):
        tpik.sim.run_scenario("cooperative_transport", duration=1.0, log_format="csv")
