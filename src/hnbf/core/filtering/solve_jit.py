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

from hnbf._jit import compile_kernel
from hnbf.backends._check import CONSTRAINT_TOLERANCE
from hnbf.backends.planar_jit import planar_qp
from hnbf.core.filtering.qp import largest_violation

__all__ = ["SIGNATURE", "compiled_planar_accepted", "planar_accepted"]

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
