"""The closed-form planar QP kernel agrees with the general dense solver."""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from hnbf.backends.dense_ import solve_dense
from hnbf.backends.planar import solve_planar


@given(
    seed=st.integers(0, 2**32 - 1),
    rows=st.integers(1, 40),
    with_bound=st.booleans(),
)
def test_planar_matches_dense(seed: int, rows: int, with_bound: bool) -> None:
    rng = np.random.default_rng(seed)
    qx, qy = rng.normal(size=rows), rng.normal(size=rows)
    c = rng.normal(size=rows) - 0.3
    angle = rng.uniform(0, np.pi)
    T = (np.cos(angle), -np.sin(angle), 0.5 * np.sin(angle), 0.5 * np.cos(angle))
    extra = [(1.0, 0.0, 2.0)] if with_bound else []
    T11, T12, T21, T22 = T
    normals = np.column_stack([T11 * qx + T21 * qy, T12 * qx + T22 * qy])
    G = np.vstack([normals, [[a1, a2] for a1, a2, _ in extra]]) if extra else normals
    h = np.concatenate([c, [b for _, _, b in extra]])
    scale_c, scale_n = float(np.abs(c).max()) + 1.0, float(np.abs(normals).max()) + 1.0
    planar = solve_planar(qx, qy, c, T, extra, scale_c, scale_n)
    exact = solve_dense(2.0 * np.eye(2), np.zeros(2), G, h)
    if planar is None:
        # The kernel gives up only on infeasible or degenerate data; the caller then asks
        # the dense solver. Random rows here are generic, so it must be infeasibility.
        assert not exact.found
        return
    assert exact.found
    np.testing.assert_allclose([planar.w1, planar.w2], exact.x, atol=1e-9)
    assert planar.residual is None or planar.residual <= 1e-9 * scale_c
