"""QP (11)/(14) of one filter call, its residual and the one acceptance test.

Every front end states its safety QP in qpsolvers' form

    min_u ½uᵀPu + qᵀu   s.t.   G u ≤ h,   lb ≤ u ≤ ub,

with P = 2GᵀG for the weight G of ‖G(u − u_nom)‖², q = −P u_nom and one row
−a_iᵀu ≤ −b_i per almost-active component. :class:`SafetyQP` holds those arrays; the
``qpsolvers.Problem`` is built only when a backend or a caller needs it.
"""

from __future__ import annotations

import functools
import math
from operator import sub
from typing import TYPE_CHECKING, Any

import numpy as np

from hnbf._jit import compile_kernel
from hnbf._typing import FloatArray
from hnbf.backends._check import CONSTRAINT_TOLERANCE, check_point

if TYPE_CHECKING:
    from qpsolvers import Problem

#: The one acceptance tolerance of a returned command: its largest *scaled* constraint
#: violation (see :data:`hnbf.backends._check.CONSTRAINT_TOLERANCE` for the scaling).
ACCEPT_TOLERANCE = CONSTRAINT_TOLERANCE


_FLOAT_ROWS = 8
"""Rows of a two-input QP up to which :meth:`SafetyQP.residual` works in Python floats."""


def within_tolerance(violation: float) -> bool:
    """Whether a violation measured in the constraints' own units passes the acceptance test.

    Every scale of the scaled test is at least 1, so an unscaled violation of at most
    :data:`ACCEPT_TOLERANCE` passes it: a solver that reports its own residual (the planar
    kernel does) is accepted without a second pass over the rows.
    """
    return violation <= ACCEPT_TOLERANCE


def accepts_reported(u: FloatArray, violation: float | None) -> bool:
    """Whether a command whose solver measured its own violation passes the acceptance test.

    It must be finite (a residual measured in another variable, such as the planar kernel's
    w = G(u − u_nom), says nothing of an overflow in forming u) and its violation at most
    :data:`ACCEPT_TOLERANCE` (:func:`within_tolerance`). Otherwise the caller runs
    :meth:`SafetyQP.accept`.
    """
    return (
        violation is not None
        and violation <= ACCEPT_TOLERANCE  # within_tolerance, inlined
        and all(map(math.isfinite, u.tolist()))
    )


def largest_violation(G: Any, h: Any, u: Any, lb: Any, ub: Any) -> float:
    """max(0, max_i (G_i u − h_i), max_j (lb_j − u_j), max_j (u_j − ub_j)), +inf when ``u``
    is not finite or a violation is NaN: :meth:`SafetyQP.residual` in one compiled pass
    (numba, :mod:`hnbf._jit`; empty ``lb``/``ub``/``h`` mean none)."""
    for j in range(u.shape[0]):
        if not math.isfinite(u[j]):
            return math.inf
    worst = 0.0
    for i in range(h.shape[0]):
        excess = 0.0
        for j in range(u.shape[0]):
            excess += G[i, j] * u[j]
        excess -= h[i]
        if not excess <= worst:  # larger, or NaN
            if excess != excess:
                return math.inf
            worst = excess
    for j in range(lb.shape[0]):
        worst = max(worst, lb[j] - u[j])  # u is finite: NaN only from a NaN bound
    for j in range(ub.shape[0]):
        worst = max(worst, u[j] - ub[j])
    return worst if worst == worst else math.inf


@functools.cache
def _violation_kernel() -> Any:
    """:func:`largest_violation` compiled (for the array types of its first call), or None
    without numba."""
    return compile_kernel(largest_violation)


_FLOAT64 = np.dtype(np.float64)
_NO_ROWS = np.zeros((0, 0))
_NO_LIMITS = np.zeros(0)


def residual_of(
    G: FloatArray | None,
    h: FloatArray | None,
    u: FloatArray,
    lb: FloatArray | None,
    ub: FloatArray | None,
) -> float:
    """:meth:`SafetyQP.residual` of the QP with rows G u ≤ h (None: no rows) and bounds lb, ub
    (None: none): the largest violation by ``u`` in each constraint's units, 0 when all hold,
    inf when ``u`` is not finite. A front end that holds the arrays calls it without a
    :class:`SafetyQP`."""
    kernel = _violation_kernel()
    if (
        kernel is not None
        and type(u) is np.ndarray
        and u.dtype == _FLOAT64
        and (G is None or type(G) is np.ndarray)  # not a sparse matrix
    ):
        if G is None or h is None:
            G, h = _NO_ROWS, _NO_LIMITS
        return float(kernel(
            G, h, u, _NO_LIMITS if lb is None else lb, _NO_LIMITS if ub is None else ub
        ))  # fmt: skip
    point = u.tolist()  # m entries
    # A finite sum has only finite terms; an overflowing one is checked entry by entry.
    if not math.isfinite(sum(point)) and not all(map(math.isfinite, point)):
        return math.inf  # never 0 from max(0, nan): an inf command is never accepted
    worst = 0.0
    if G is not None and h is not None:
        if len(point) == 2 and G.shape[0] <= _FLOAT_ROWS:
            # A few rows of two inputs: Python floats beat three numpy calls.
            x0, x1 = point
            # One flat list, read in pairs: no list per row.
            entries = iter(G.ravel().tolist())
            for g0, g1, limit in zip(entries, entries, h.tolist(), strict=True):
                excess = g0 * x0 + g1 * x1 - limit
                if not excess <= worst:  # larger, or NaN
                    worst = excess
                    if worst != worst:
                        return math.inf
        else:
            # ndarray.dot: the same BLAS gemv as ``@`` on C-ordered float64 rows, with less
            # overhead than the matmul ufunc.
            excesses = G.dot(u) if type(G) is np.ndarray and G.flags.c_contiguous else G @ u
            excesses -= h
            largest = excesses.item(excesses.argmax())  # NaN first, as np.maximum
            worst = 0.0 if largest < 0.0 else largest  # NaN stays NaN: inf below
    # m entries: plain floats beat numpy's per-call overhead.
    if len(point) == 2 and lb is not None and ub is not None:
        x0, x1 = point
        (l0, l1), (u0, u1) = lb.tolist(), ub.tolist()
        worst = max(worst, l0 - x0, l1 - x1, x0 - u0, x1 - u1)  # the order below
        return worst if worst == worst else math.inf
    if lb is not None:
        worst = max(worst, *map(sub, lb.tolist(), point))
    if ub is not None:
        worst = max(worst, *map(sub, point, ub.tolist()))
    return worst if worst == worst else math.inf


class SafetyQP:
    """The safety QP of one call: ½uᵀPu + qᵀu, G u ≤ h (None without rows), lb ≤ u ≤ ub.

    Args:
        P: (m, m) positive-definite Hessian.
        q: (m,) linear term.
        G: (k, m) rows, or None when no component is almost active.
        h: (k,) right-hand side, or None with ``G``.
        lb: (m,) lower input bounds (−inf entries mean unbounded), or None.
        ub: (m,) upper input bounds (+inf entries mean unbounded), or None.
    """

    __slots__ = ("G", "P", "_checked", "_problem", "h", "lb", "q", "ub")

    def __init__(
        self,
        P: FloatArray,
        q: FloatArray,
        G: FloatArray | None,
        h: FloatArray | None,
        lb: FloatArray | None,
        ub: FloatArray | None,
    ) -> None:
        self.P, self.q, self.G, self.h, self.lb, self.ub = P, q, G, h, lb, ub
        self._problem: Problem | None = None
        self._checked: tuple[FloatArray, float] | None = None  # (u, residual) of accept

    @property
    def rows(self) -> int:
        """Number k of barrier rows."""
        return 0 if self.G is None else int(self.G.shape[0])

    def problem(self) -> Problem:
        """The ``qpsolvers.Problem`` (built on first use, then kept)."""
        if self._problem is None:
            from qpsolvers import Problem

            self._problem = Problem(self.P, self.q, self.G, self.h, lb=self.lb, ub=self.ub)
        return self._problem

    def residual(self, u: FloatArray) -> float:
        """Largest violation of G u ≤ h and lb ≤ u ≤ ub by ``u`` (0 when all hold; inf when
        ``u`` is not finite), in the units of each constraint (:func:`residual_of`)."""
        checked = self._checked
        if checked is not None and checked[0] is u:
            return checked[1]
        return residual_of(self.G, self.h, u, self.lb, self.ub)

    def accepted(self, u: FloatArray, residual: float) -> FloatArray:
        """Keep ``u`` and its :meth:`residual`, measured by a compiled step
        (:mod:`hnbf.core.filtering.solve_jit`) and at most :data:`ACCEPT_TOLERANCE`: the
        end of :meth:`accept`, whose test it passed. Returns ``u``."""
        self._checked = (u, residual)
        return u

    def acceptance(self, u: FloatArray | None, backend: str) -> tuple[FloatArray, float]:
        """:meth:`accept` and the command's :meth:`residual`, in one step: (u, residual).

        Raises:
            SolverError: as :meth:`accept`.
        """
        if type(u) is np.ndarray and u.shape == self.q.shape:
            residual = residual_of(self.G, self.h, u, self.lb, self.ub)
            if residual <= ACCEPT_TOLERANCE:  # within_tolerance, inlined
                self._checked = (u, residual)
                return u, residual
        accepted = self.accept(u, backend)
        return accepted, self.residual(accepted)

    def accept(self, u: FloatArray | None, backend: str) -> FloatArray:
        """Check a backend's command with the one acceptance test and return it.

        The largest scaled violation must be at most :data:`ACCEPT_TOLERANCE`. The residual
        in the constraints' own units is measured first; when it passes
        (:func:`within_tolerance`), the scaled test does too, and the residual is kept for
        :meth:`residual`.

        Raises:
            SolverError: if ``u`` is missing, non-finite, of the wrong shape or violates a
                constraint by more than the tolerance (the error carries the problem).
        """
        if type(u) is np.ndarray and u.shape == self.q.shape:
            residual = self.residual(u)
            if residual <= ACCEPT_TOLERANCE:  # within_tolerance, inlined
                self._checked = (u, residual)
                return u
        check_point(
            u, self.q.shape[0], self.G, self.h, lb=self.lb, ub=self.ub,
            tol=ACCEPT_TOLERANCE, backend=backend, problem=self.problem,
        )  # fmt: skip
        assert u is not None  # check_point refuses None
        return u


__all__ = [
    "ACCEPT_TOLERANCE",
    "SafetyQP",
    "accepts_reported",
    "largest_violation",
    "residual_of",
    "within_tolerance",
]
