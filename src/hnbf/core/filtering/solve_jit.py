"""The solve stage's compiled step for two inputs: the planar method and the acceptance
residual in one call (numba).

:func:`planar_accepted` runs :func:`hnbf.backends.planar_jit.solve_qp` on a QP's raw arrays
and, where the planar method keeps its answer (found, with its own residual at most
:data:`~hnbf.backends._check.CONSTRAINT_TOLERANCE`), measures the residual that every result
reports, :func:`~hnbf.core.filtering.qp.largest_violation`, on the same command: the two
compiled calls of :meth:`PlanarQP.planar <hnbf.backends.planar_qp.PlanarQP.planar>` and
:meth:`SafetyQP.accept <hnbf.core.filtering.qp.SafetyQP.accept>`, with the same floats, in
one. Import this module only when :func:`hnbf._jit.enabled`; after editing
``planar_jit.py`` or ``qp.py``, clear numba's cache (the kernel is compiled against theirs).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from hnbf._jit import compile_kernel
from hnbf.backends._check import CONSTRAINT_TOLERANCE
from hnbf.backends.planar_jit import planar_qp
from hnbf.core.barriers.plan_jit import STATES, compiled_disk_rows
from hnbf.core.filtering.qp import largest_violation

__all__ = [
    "SIGNATURE", "STEP_SIGNATURE", "compiled_disk_step", "compiled_planar_accepted", "disk_step",
    "planar_accepted",
]  # fmt: skip

SIGNATURE = (
    "float64(float64[:, ::1], float64[::1], float64[::1], float64[::1], float64[::1], "
    "float64[::1], float64[::1])"
)
"""numba's type string of :func:`planar_accepted`."""

_solve_qp: Any = planar_qp()
_largest_violation: Any = compile_kernel(largest_violation)


def planar_accepted(
    G: Any, h: Any, q: Any, lower: Any, upper: Any, constants: Any, u: Any
) -> float:
    """The planar method's command of min ½uᵀPu + qᵀu s.t. G u ≤ h, lower ≤ u ≤ upper
    (``lower``, ``upper`` empty: no bounds; ``constants`` those of
    :class:`~hnbf.backends.planar_qp.PlanarQP`), written to ``u`` (2,), and its residual
    max(0, max_i (G_i u − h_i), the bounds' violations) in the constraints' own units.

    Returns:
        The residual, or NaN (``u`` unread) where the planar method gives up: the caller
        then runs the planar QP's dense fallback.
    """
    found, u1, u2, residual = _solve_qp(G, h, q, lower, upper, constants)
    if not (found and residual <= CONSTRAINT_TOLERANCE):  # NaN (not measured) fails
        return math.nan
    u[0] = u1
    u[1] = u2
    result: float = _largest_violation(G, h, u, lower, upper)
    return result


def compiled_planar_accepted() -> Any:
    """:func:`planar_accepted` compiled (None without numba)."""
    return compile_kernel(planar_accepted, SIGNATURE)


_disk_rows: Any = compiled_disk_rows()
_planar_accepted: Any = compile_kernel(planar_accepted, SIGNATURE)

STEP_SIGNATURE = tuple(
    "Tuple((int64, float64, float64))("
    f"{x}, float64, float64[::1], float64[:, ::1], int64[::1], float64[:, ::1], float64[::1], "
    "float64[::1], float64[::1], float64[::1], float64[::1], float64[::1], float64[::1])"
    for x in STATES
)
"""numba's type strings of :func:`disk_step`, one per kind of x (as the plan's kernels)."""


def disk_step(
    x: Any, eps: float, rows: Any, gradients: Any, kept: Any, table: Any, settings: Any,
    h: Any, q: Any, lower: Any, upper: Any, constants: Any, u: Any,
) -> tuple[int, float, float]:  # fmt: skip
    """One call of :class:`~hnbf.SafetyFilter` on ẋ = u (two inputs) with a flat plan of
    disks and points and a linear α: the rows, the QP and its solve in one compiled call.

    The plan's rows (:func:`~hnbf.core.barriers.plan_jit.disk_rows`: the kept w_i, their
    gradients ∇h_i and indices at the heads of ``rows``, ``gradients`` and ``kept``), the
    right-hand sides h_i = α(·) = γ w_i ("component") or γ h ("composite"), written to the
    head of ``h``, the rows G_i = −∇h_i, and :func:`planar_accepted` on them (the command
    in ``u``), with ``settings`` = (σ, whether h is a min, γ, whether α takes h_i): the
    floats of the filter's NumPy stages and of its solve stage, bit for bit.

    Returns:
        (k, h, residual): the rows kept, the barrier value and the residual; the residual
        is NaN where the caller's stages decide (k < 1: a w that is not finite; an h_i that
        is not finite; the planar method gives up).
    """
    k, value = _disk_rows(x, eps, rows, gradients, kept, table, settings[0], settings[1] != 0.0)
    if k < 1:
        return k, value, math.nan
    gamma = settings[2]
    component = settings[3] != 0.0
    width = gradients.shape[1]
    G = np.empty((k, width))
    for row in range(k):
        for j in range(width):
            G[row, j] = -gradients[row, j]
        decay = gamma * (rows[row] if component else value)
        if not math.isfinite(decay):
            return k, value, math.nan
        h[row] = decay
    return k, value, _planar_accepted(G, h[:k], q, lower, upper, constants, u)


def compiled_disk_step() -> Any:
    """:func:`disk_step` compiled (None without numba)."""
    return compile_kernel(disk_step, STEP_SIGNATURE)
