"""PlanarQP: the planar method as a raw-array solver of any two-variable QP.

With numba the compiled planar method answers; without it (or where it gives up) the dense
method does. Either way the answers must be exact and infeasibility the dense verdict.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hnbf import DimensionError, InvalidParameterError
from hnbf.backends.dense_ import DenseQP
from hnbf.backends.planar_qp import PlanarQP
from random_qps import random_planar_qp


def quadprog_solve(
    P: np.ndarray, q: np.ndarray, G: np.ndarray, h: np.ndarray, lb: np.ndarray, ub: np.ndarray
) -> np.ndarray | None:
    """The same QP by quadprog (an independent exact dual method): None when infeasible."""
    quadprog = pytest.importorskip("quadprog")
    eye = np.eye(2)
    C = np.vstack((-G, eye, -eye))
    b = np.concatenate((-h, lb, -ub))
    try:
        return np.asarray(quadprog.solve_qp(P, -q, C.T.copy(), b, 0)[0])
    except ValueError:  # "constraints are inconsistent, no solution"
        return None


@settings(max_examples=300, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    rows=st.integers(0, 30),
    bounded=st.booleans(),
    duplicated=st.booleans(),
)
def test_planar_qp_matches_quadprog_and_the_dense_method(
    seed: int, rows: int, bounded: bool, duplicated: bool
) -> None:
    P, q, G, h, lb, ub = random_planar_qp(seed, rows, duplicated)
    bounds = {"lb": lb, "ub": ub} if bounded else {}
    solver = PlanarQP(P)
    found = solver.solve(q, G if rows else None, h if rows else None, **bounds)
    dense = DenseQP(P).solve(q, G if rows else None, h if rows else None, **bounds)
    assert found.found == dense.found
    if not found.found:
        if bounded:
            assert quadprog_solve(P, q, G, h, lb, ub) is None
        return
    np.testing.assert_allclose(found.x, dense.x, atol=1e-9, rtol=1e-9)
    if bounded:
        reference = quadprog_solve(P, q, G, h, lb, ub)
        assert reference is not None
        np.testing.assert_allclose(found.x, reference, atol=1e-8, rtol=1e-8)
    # Feasible to rounding: rows and bounds.
    if rows:
        assert (G @ found.x - h).max() <= 1e-9 * (1.0 + np.abs(h).max())
    if bounded:
        assert (found.x >= lb - 1e-12).all()
        assert (found.x <= ub + 1e-12).all()


def test_planar_qp_checks_its_hessian() -> None:
    with pytest.raises(DimensionError, match="expected"):
        PlanarQP(np.eye(3))
    with pytest.raises(InvalidParameterError, match="positive definite"):
        PlanarQP(np.array([[1.0, 0.0], [0.0, -1.0]]))


def test_an_infeasible_qp_is_the_dense_methods_verdict() -> None:
    """u₁ ≤ −1 and u₁ ≥ 1: not found, as the dense method certifies."""
    solver = PlanarQP(2.0 * np.eye(2))
    G = np.array([[1.0, 0.0], [-1.0, 0.0]])
    result = solver.solve(np.zeros(2), G, np.array([-1.0, -1.0]))
    assert not result.found
    assert result.x is None
