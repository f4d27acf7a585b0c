"""Random two-variable QPs for the planar method's tests (backends and the solve stage)."""

from __future__ import annotations

import numpy as np


def random_planar_qp(
    seed: int, rows: int, duplicated: bool
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(P, q, G, h, lb, ub): min ½uᵀPu + qᵀu s.t. G u ≤ h, lb ≤ u ≤ ub in R², P positive
    definite, ``rows`` random rows (the second a copy of the first when ``duplicated``: a
    degenerate vertex) and bounds around 0."""
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(2, 2))
    P = A @ A.T + 0.05 * np.eye(2)
    q = rng.normal(size=2) * 3.0
    G = rng.normal(size=(rows, 2))
    h = rng.normal(size=rows) + 0.5
    if duplicated and rows > 1:
        G[1], h[1] = G[0], h[0]
    lb, ub = (-np.abs(rng.normal(size=2)) - 0.1, np.abs(rng.normal(size=2)) + 0.1)
    return P, q, G, h, lb, ub
