"""The compiled planar method gives :func:`solve_planar`'s answer, bit for bit."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hnbf import _jit
from hnbf.backends.planar import solve_planar

if not _jit.enabled():
    pytest.skip(
        "the compiled kernels need numba (the fast extra) and HNBF_JIT not set to 0",
        allow_module_level=True,
    )

from hnbf.backends.planar_jit import NO_NORMS, planar_rows, ratio_may_exceed, solve_planar_rows


@settings(max_examples=300, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    rows=st.integers(0, 60),
    bounds=st.integers(0, 4),
    start=st.sampled_from(["none", "most violated", "farthest"]),
    duplicated=st.booleans(),
)
def test_the_compiled_method_takes_the_same_steps(
    seed: int, rows: int, bounds: int, start: str, duplicated: bool
) -> None:
    """Same w, residual and iteration count as the NumPy method on random QPs, feasible,
    infeasible and with repeated rows (ties), with and without a starting row and norms;
    the uncompiled source (``py_func``) too."""
    rng = np.random.default_rng(seed)
    qx, qy = rng.normal(size=rows), rng.normal(size=rows)
    if duplicated and rows > 1:  # a repeated row: ties in every argmax
        qx[1], qy[1] = qx[0], qy[0]
    c = rng.normal(size=rows) + rng.uniform(-1.0, 1.5)
    T = tuple(float(value) for value in rng.normal(size=4))
    extra_array = np.ascontiguousarray(rng.normal(size=(bounds, 3)))
    extra = [(a1, a2, b) for a1, a2, b in extra_array.tolist()]
    c_scale, n_scale = 1.0 + float(np.abs(c).max(initial=0.0)), 2.0
    first = int(c.argmin()) if rows and start != "none" and c.min() < 0.0 else -1
    norms = np.hypot(qx, qy) + 0.1 if start == "farthest" and rows else None
    expected = solve_planar(qx, qy, c, T, extra, c_scale, n_scale, first, norms)
    arguments = (
        qx, qy, c, *T, extra_array, c_scale, n_scale, first,
        NO_NORMS if norms is None else norms, norms is not None,
    )  # fmt: skip
    kernel = planar_rows()
    for found, w1, w2, residual, iterations in (kernel(*arguments), solve_planar_rows(*arguments)):
        if expected is None:
            assert not found
            continue
        assert found
        assert (w1, w2, iterations) == (expected.w1, expected.w2, expected.iterations)
        if expected.residual is None:
            assert math.isnan(residual)
        else:
            assert residual == expected.residual


positive = st.floats(min_value=5e-324, max_value=1e308, allow_nan=False, allow_infinity=False)


@settings(max_examples=2000, deadline=None)
@given(positive, positive, positive, st.floats(-1e-8, 1e-8))
def test_the_ratio_screen_skips_only_quotients_that_cannot_win(
    value: float, norm: float, top: float, shift: float
) -> None:
    """Where the screen says no, the rounded quotient does not beat ``top``; values near the
    edge of the screen (top ‖n‖ (1 + shift)) are drawn as well as free ones."""
    for v in (value, top * norm * (1.0 + shift)):
        if 0.0 < v < math.inf and not ratio_may_exceed(v, norm, top):
            assert not v / norm > top
    assert ratio_may_exceed(top * norm * 2.0, norm, top) or top * norm * 2.0 == math.inf
