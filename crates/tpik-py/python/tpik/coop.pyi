"""Type stubs of tpik.coop (the native submodule tpik._tpik.coop)."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

Array = npt.NDArray[np.float64]

def feasible(j_o: Array, q: Array, lam: float = 1e-4, threshold: float = 1e-2) -> Array:
    """H = (J_o Q)(J_o Q)^#: `j_o` (6, n), `q` (n, n); (6, 6)."""

def weight(mu0: float, desired: Array, own: Array) -> float:
    """μ = μ₀ + ‖ẋ̄ − ẋ‖."""

def blend(x_a: Array, mu_a: float, x_b: Array, mu_b: float) -> Array:
    """x̂ = (μ_a ẋ_a + μ_b ẋ_b)/(μ_a + μ_b), (6,)."""

def project(
    h_a: Array, h_b: Array, x_hat: Array, lam: float = 1e-4, threshold: float = 1e-2
) -> tuple[Array, Array]:
    """(x̃_a, x̃_b) = blkdiag(H_a, H_b)(I − C^#C)[x̂; x̂], C = [H_a −H_b]."""
