"""DaqpQP, DAQP on the raw arrays of a filter's QP (its hot path), against qpsolvers' DAQP."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import hnbf
from hnbf.backends.daqp_ import SETTINGS

pytestmark = pytest.mark.skipif("daqp" not in hnbf.backends.available(), reason="needs daqp")


def reference(
    P: np.ndarray, q: np.ndarray, G: np.ndarray, h: np.ndarray, bounds: bool
) -> np.ndarray | None:
    """daqp.solve on freshly built bound vectors (simple bounds −1 ≤ u ≤ 1 with ``bounds``)."""
    import daqp

    m = P.shape[0] if bounds else 0
    upper = np.concatenate((np.ones(m), h))
    lower = np.concatenate((-np.ones(m), np.full(h.shape[0], -np.inf)))
    x, _, flag, _ = daqp.solve(P, q, np.ascontiguousarray(G), upper, lower, **SETTINGS)
    return x if flag == 1 else None


@settings(max_examples=100, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    rows=st.integers(0, 12),
    inputs=st.integers(1, 5),
    layout=st.sampled_from(["plain", "read-only", "strided", "float32"]),
    bounded=st.booleans(),
)
def test_direct_daqp_equals_daqp_and_leaves_its_inputs_alone(
    seed: int, rows: int, inputs: int, layout: str, bounded: bool
) -> None:
    """Any h (writable, read-only, strided, float32), with or without bounds, over calls
    that change k: the answer of daqp on fresh arrays, and G, h unchanged."""
    from hnbf.backends.daqp_ import DaqpQP

    rng = np.random.default_rng(seed)
    L = rng.normal(size=(inputs, inputs))
    P = L @ L.T + np.eye(inputs)
    solver = DaqpQP(P)
    for k in (rows, max(rows - 1, 0), rows):
        q, G = rng.normal(size=inputs), rng.normal(size=(k, inputs))
        h = rng.normal(size=k) + 1.0
        given_h: np.ndarray = h.copy()
        if layout == "read-only":
            given_h.setflags(write=False)
        elif layout == "strided":
            given_h = np.repeat(h, 2)[::2]
        elif layout == "float32":
            h = h.astype(np.float32).astype(np.float64)
            given_h = h.astype(np.float32)
        lb = -np.ones(inputs) if bounded else None
        ub = np.ones(inputs) if bounded else None
        kept_G, kept_h = G.copy(), given_h.copy()
        found = solver.solve(q, G if k else None, given_h if k else None, lb=lb, ub=ub)
        expected = reference(P, q, G, h, bounded)
        assert found.found is (expected is not None)
        if expected is not None:
            np.testing.assert_array_equal(found.x, expected)
        if k and not bounded:  # rows alone: the same call, without the bound buffers
            alone = solver.solve_rows(q, G, given_h)
            assert (alone is None) is (expected is None)
            if expected is not None:
                assert alone.tobytes() == expected.tobytes()
        np.testing.assert_array_equal(G, kept_G)
        np.testing.assert_array_equal(given_h, kept_h)
        # The constraint types passed on every call stay 0: DAQP copies them, never writes.
        assert not solver._sense.any()
        assert not any(sense.any() for _, sense in solver._row_lowers.values())
