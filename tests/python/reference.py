"""Independent numpy implementations of both forms of the recursion, straight from the
formulas (REFERENCE §1.2 for iCAT, the paper's eqs. 13-22 for its form), with dense SVDs
where tpik uses structured Cholesky solves."""

from __future__ import annotations

import numpy as np


def bell(s: float, th: float, lam: float) -> float:
    s = abs(s)
    return lam * (0.5 * np.cos(np.pi * s / th) + 0.5) if s <= th else 0.0


def reg_pinv(m: np.ndarray, lam: float, th: float) -> np.ndarray:
    """The authors' RegPseudoInverse: σ ≤ 1e-8 dropped, σ/(σ² + p(σ)) otherwise."""
    u, s, vt = np.linalg.svd(m)
    out = np.zeros((m.shape[1], m.shape[0]))
    for i, sigma in enumerate(s):
        if sigma <= 1e-8:
            continue
        out += np.outer(vt[i], u[:, i]) * sigma / (sigma * sigma + bell(sigma, th, lam))
    return out


def icat(levels, n: int, lam: float, th: float, eta: float) -> np.ndarray:
    """levels: (J, activations, reference) triples, the last one may be J = I."""
    q = np.eye(n)
    rho = np.zeros(n)
    for j, a, xd in levels:
        if not np.any(a):
            continue
        m = len(a)
        am = np.diag(a)
        x = j @ q
        xta2 = x.T @ am @ am
        h = x.T @ (np.eye(m) - am) @ am @ x
        r = eta * (np.eye(n) - q).T @ (np.eye(n) - q)
        xq = reg_pinv(xta2 @ x + h + r, lam, th) @ xta2
        xi = reg_pinv(xta2 @ x + h, lam, th) @ xta2
        w = x @ xq
        rho = rho + q @ xi @ w @ (xd - j @ rho)
        q = q @ (np.eye(n) - xi @ x)
    return rho


def paper_pinv(x: np.ndarray, alpha: float, lam: float, th: float) -> np.ndarray:
    """(αX)^# per singular value: ασ / (α²σ² + (1 - α) + p̄(α²σ²)), eq. (17)."""
    u, s, vt = np.linalg.svd(x, full_matrices=False)
    out = np.zeros((x.shape[1], x.shape[0]))
    for i, sg in enumerate(s):
        x2 = alpha * alpha * sg * sg
        g = alpha * sg / (x2 + (1 - alpha) + bell(x2, th, lam))
        out += np.outer(vt[i], u[:, i]) * g
    return out


def paper(levels, n: int, lam: float, th: float) -> np.ndarray:
    """levels: (J, activations, reference, equality) — inequality levels row by row, equality
    levels (one activation) by eq. (22)."""
    q = np.eye(n)
    rho = np.zeros(n)
    for j, a, xd, equality in levels:
        parts = (
            [(list(range(len(a))), a[0])]
            if equality
            else [([i], a[i]) for i in range(len(a)) if a[i] > 0]
        )
        for idx, alpha in parts:
            if alpha <= 0:
                continue
            g = j[idx]
            ghat = g @ q
            pinv = paper_pinv(ghat, alpha, lam, th)
            rho = rho + q @ pinv @ (xd[idx] - g @ rho) * alpha
            q = q @ (np.eye(n) - pinv @ ghat * alpha)
    return rho
