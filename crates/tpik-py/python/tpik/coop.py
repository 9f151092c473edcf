"""Two I-AUVs carrying one object (tpik-core's ``coop``; Simetti & Casalino 2017): the
cooperation policy's functions on numpy arrays.

- :func:`feasible`: Hᵢ = (J_o Q)(J_o Q)^#, the object velocities an agent can produce with
  its higher-priority levels respected;
- :func:`weight`: μᵢ = μ₀ + ‖ẋ̄ − ẋᵢ‖;
- :func:`blend`: x̂ = (μ_a ẋ_a + μ_b ẋ_b)/(μ_a + μ_b);
- :func:`project`: x̃ = blkdiag(H_a, H_b)(I − C^#C)[x̂; x̂], C = [H_a −H_b].

>>> import numpy as np, tpik.coop
>>> x_a, x_b = tpik.coop.project(np.eye(6), np.eye(6), np.full(6, 0.1))
>>> bool(np.allclose(x_a, 0.1) and np.allclose(x_b, 0.1))
True
"""

from __future__ import annotations

from ._tpik.coop import blend, feasible, project, weight

__all__ = ["blend", "feasible", "project", "weight"]
