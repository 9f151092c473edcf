"""tpik.Hierarchy against independent numpy implementations of both forms, and its errors."""

from __future__ import annotations

import numpy as np
import pytest
import reference
import tpik


def random_levels(rng, n, sizes):
    levels = []
    for m in sizes:
        a = rng.uniform(0, 1, m)
        a[rng.uniform(size=m) < 0.25] = 0.0
        a[rng.uniform(size=m) < 0.25] = 1.0
        levels.append((rng.uniform(-1, 1, (m, n)), a, rng.uniform(-1, 1, m)))
    return levels


def rel(a, b):
    return np.linalg.norm(a - b) / max(np.linalg.norm(b), 1e-3)


@pytest.mark.parametrize("params", [(1e-3, 1e-4, 1.0), (1e-4, 1e-2, 10.0), (1e-2, 1e-2, 0.5)])
def test_icat_matches_numpy(params):
    lam, th, eta = params
    rng = np.random.default_rng(1)
    for _ in range(100):
        levels = random_levels(rng, 13, [7, 1, 2, 6])
        levels.append((np.eye(13), np.ones(13), np.zeros(13)))
        h = tpik.Hierarchy(13, algorithm="icat", lam=lam, threshold=th, eta=eta)
        for j, a, x in levels:
            h.add_level(j, a, x)
        assert rel(h.solve(), reference.icat(levels, 13, lam, th, eta)) < 1e-9


def test_paper_matches_numpy():
    rng = np.random.default_rng(2)
    for case in range(100):
        levels = random_levels(rng, 13, [7, 1, 2, 6])
        alpha = 1.0 if case % 3 else rng.uniform(0.05, 0.95)
        j6, _, x6 = levels[3]
        h = tpik.Hierarchy(13, algorithm="paper", lam=1e-3, threshold=1e-4)
        ref = []
        for j, a, x in levels[:3]:
            h.add_level(j, a, x)
            ref.append((j, a, x, False))
        h.add_equality(j6, x6, alpha)
        ref.append((j6, np.full(6, alpha), x6, True))
        h.add_equality(np.eye(13), np.zeros(13))
        ref.append((np.eye(13), np.ones(13), np.zeros(13), True))
        assert rel(h.solve(), reference.paper(ref, 13, 1e-3, 1e-4)) < 1e-9


def test_least_priority_weights_and_reports():
    rng = np.random.default_rng(3)
    j = rng.uniform(-1, 1, (3, 9))
    h = tpik.Hierarchy(9)
    h.add_level(j, np.ones(3), np.array([0.1, -0.2, 0.3]))
    w = np.r_[np.zeros(3), np.ones(6)]
    h.add_least_priority(w)
    y = h.solve()
    ref = reference.icat(
        [(j, np.ones(3), np.array([0.1, -0.2, 0.3])), (np.diag(w), np.ones(9), np.zeros(9))],
        9,
        1e-3,
        1e-4,
        1.0,
    )
    assert rel(y, ref) < 1e-9
    reports = h.reports
    assert [r.kind for r in reports] == ["inequality", "least_priority"]
    assert reports[0].active_rows == 3 and reports[0].residual < 1e-9 and not reports[0].skipped
    assert len(h) == 2 and h.n_dof == 9 and h.algorithm == "icat"
    assert h.parameters == (1e-3, 1e-4, 1.0)
    h.clear()
    assert len(h) == 0
    np.testing.assert_array_equal(h.solve(), np.zeros(9))
    assert "Hierarchy" in repr(h) and "LevelReport" in repr(reports[0])


def test_bounds():
    h = tpik.Hierarchy(3)
    h.add_level(np.eye(3), np.ones(3), np.array([5.0, -5.0, 1.0]))
    h.set_bounds(-np.ones(3), np.ones(3), 0.0)
    y = h.solve()
    assert np.all(np.abs(y) <= 1 + 1e-12) and abs(y[0]) == pytest.approx(1.0)
    h.set_bounds(None, None)
    np.testing.assert_allclose(h.solve(), [5.0, -5.0, 1.0])
    with pytest.raises(ValueError, match="lower"):
        h.set_bounds(np.ones(3), np.ones(3))
    with pytest.raises(ValueError, match="both"):
        h.set_bounds(np.ones(3), None)


def test_errors_name_the_argument():
    h = tpik.Hierarchy(4)
    with pytest.raises(ValueError, match=r"`jacobian` must have shape \(m, 4\), got \(2, 3\)"):
        h.add_level(np.zeros((2, 3)), np.ones(2), np.zeros(2))
    with pytest.raises(ValueError, match=r"`activation` must have shape \(2,\)"):
        h.add_level(np.zeros((2, 4)), np.ones(3), np.zeros(2))
    with pytest.raises(TypeError, match="`jacobian` must have dtype float64"):
        h.add_level(np.zeros((2, 4), dtype=np.int64), np.ones(2), np.zeros(2))
    with pytest.raises(TypeError, match="`reference` must be a numpy array"):
        h.add_level(np.zeros((2, 4)), np.ones(2), [0.0, 0.0])
    with pytest.raises(ValueError, match=r"`jacobian` holds NaN or infinite entries, at \[1, 2\]"):
        j = np.zeros((2, 4))
        j[1, 2] = np.nan
        h.add_level(j, np.ones(2), np.zeros(2))
    with pytest.raises(ValueError, match=r"`activation`\[1\] = 1.5 is outside \[0, 1\]"):
        h.add_level(np.zeros((2, 4)), np.array([1.0, 1.5]), np.zeros(2))
    with pytest.raises(ValueError, match="dimension"):
        h.add_level(np.zeros(4), np.ones(1), np.zeros(1))
    with pytest.raises(ValueError, match="n_dof"):
        tpik.Hierarchy(0)
    with pytest.raises(ValueError, match="algorithm"):
        tpik.Hierarchy(3, algorithm="qp")
    with pytest.raises(ValueError, match="threshold"):
        tpik.Hierarchy(3, threshold=0.0)
    with pytest.raises(ValueError, match="`lam` = 0"):
        tpik.Hierarchy(3, algorithm="paper", lam=0.0)
    with pytest.raises(ValueError, match="alpha"):
        h.add_equality(np.zeros((1, 4)), np.zeros(1), 2.0)
    h.add_least_priority(np.ones(4))
    with pytest.raises(ValueError, match="last"):
        h.add_level(np.zeros((1, 4)), np.ones(1), np.zeros(1))
    big = tpik.Hierarchy(4)
    with pytest.raises(ValueError, match="overflow"):
        big.add_level(np.eye(4) * 1e200, np.ones(4), np.ones(4))
        big.solve()


def test_any_memory_layout_reads_the_same():
    rng = np.random.default_rng(5)
    levels = random_levels(rng, 6, [3, 2])
    expected = reference.icat(levels, 6, 1e-3, 1e-4, 1.0)
    wide = [(np.repeat(j, 2, axis=1), np.repeat(a, 2), np.repeat(x, 2)) for j, a, x in levels]
    for layout in (
        lambda j, a, x: (np.asfortranarray(j), a, x),
        lambda j, a, x: (np.ascontiguousarray(j.T).T, a[::-1][::-1], x),
    ):
        h = tpik.Hierarchy(6)
        for j, a, x in levels:
            h.add_level(*layout(j, a, x))
        assert rel(h.solve(), expected) < 1e-9
    h = tpik.Hierarchy(6)
    for j, a, x in wide:  # every other column and entry: strided views
        h.add_level(j[:, ::2], a[::2], x[::2])
    assert rel(h.solve(), expected) < 1e-9


def test_a_rejected_level_leaves_the_hierarchy_as_it_was():
    rng = np.random.default_rng(6)
    (j0, a0, x0), (j1, a1, x1) = random_levels(rng, 5, [3, 2])
    h = tpik.Hierarchy(5)
    h.add_level(j0, a0, x0)
    before = h.solve()
    bad_x = x1.copy()
    bad_x[1] = np.inf
    for args in ((j1, a1, bad_x), (j1, a1, x1[:1]), (j1, np.array([0.5, 2.0]), x1)):
        with pytest.raises(ValueError):
            h.add_level(*args)
        assert len(h) == 1
        np.testing.assert_array_equal(h.solve(), before)
    with pytest.raises(ValueError):
        h.add_equality(j1, bad_x)
    with pytest.raises(ValueError):
        h.add_least_priority(np.array([1.0, np.nan, 1.0, 1.0, 1.0]))
    assert len(h) == 1
    np.testing.assert_array_equal(h.solve(), before)
    h.add_level(j1, a1, x1)
    assert rel(h.solve(), reference.icat([(j0, a0, x0), (j1, a1, x1)], 5, 1e-3, 1e-4, 1.0)) < 1e-9
