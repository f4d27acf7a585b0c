"""DAQP backend: a compiled dual active-set solver (D. Arnström et al., 2022).

Exact up to rounding, like ``"dense"``; ``pip install daqp`` or ``pip install "hnbf[fast]"``.
"""

from __future__ import annotations

import math
from types import MappingProxyType
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from hnbf.backends._bridge import solve_with_qpsolvers

if TYPE_CHECKING:
    from collections.abc import Mapping

    from qpsolvers import Problem, Solution

NAME = "daqp"

_FLOAT64 = np.dtype(np.float64)  # native byte order, as daqp reads it
SOLVER = "daqp"
"""qpsolvers' name for the solver."""

SETTINGS: Mapping[str, Any] = MappingProxyType(
    {
        # DAQP accepts a row violated by less than primal_tol (default 1e-6) as satisfied;
        # 1e-11 keeps its answer within the rounding of the rows.
        "primal_tol": 1e-11,
        "dual_tol": 1e-12,
    }
)
"""DAQP's defaults leave rows violated by up to 1e-6; ``primal_tol`` is tightened to 1e-11."""


def solve(problem: Problem) -> Solution:
    """Solve ``problem`` with DAQP through qpsolvers, with :data:`SETTINGS`."""
    return solve_with_qpsolvers(problem, NAME, SOLVER, SETTINGS)


class DirectSolution(NamedTuple):
    """Outcome of :meth:`DaqpQP.solve`: the minimiser, or None when DAQP found none."""

    x: Any
    found: bool
    exitflag: int


_UNSET = object()  # no (lb, ub) held yet


def _senses(size: int) -> Any:
    """``size`` constraint types 0 (inequality), as DAQP reads them (int32): the ``sense``
    that ``daqp.solve`` otherwise allocates on every call. DAQP copies it and never writes
    it (``tests/backends/test_daqp_direct.py`` checks), so one array serves every call."""
    return np.zeros(size, dtype=np.int32)


_SOLVED = tuple.__new__  # a named tuple's own __new__ is a Python function
_PRIMAL_TOL: float = SETTINGS["primal_tol"]
_DUAL_TOL: float = SETTINGS["dual_tol"]


class DaqpQP:
    """DAQP on the raw arrays of min ½uᵀPu + qᵀu s.t. G u ≤ h, lb ≤ u ≤ ub (P fixed).

    A filter's hot path calls it like :class:`~hnbf.backends.dense_.DenseQP`: no
    ``qpsolvers.Problem`` is built, and DAQP's simple bounds take lb, ub directly
    (``blower ≤ (u, G u) ≤ bupper``), with :data:`SETTINGS`. The caller checks the answer
    (:meth:`hnbf.core.filtering.SafetyQP.accept`).

    Args:
        P: (m, m) positive-definite Hessian.

    Raises:
        BackendNotFound: if daqp is not installed.
    """

    __slots__ = (
        "_P", "_daqp", "_lb", "_lower", "_m", "_no_rows", "_row_lowers", "_sense", "_simple",
        "_ub", "_upper", "_views",
    )  # fmt: skip

    def __init__(self, P: Any) -> None:
        from importlib.util import find_spec

        from hnbf.backends._registry import not_found

        if find_spec("daqp") is None:
            raise not_found(NAME)
        import daqp

        self._daqp = daqp.solve
        self._P = np.ascontiguousarray(P, dtype=np.float64)
        self._m = int(self._P.shape[0])
        self._no_rows = np.zeros((0, self._m))  # A of a QP with simple bounds only
        self._lb: Any = _UNSET  # the (lb, ub) that the buffers hold
        self._ub: Any = _UNSET
        self._simple = 0  # simple bounds at the head of the buffers: m, or 0 without bounds
        self._lower = np.full(64, -math.inf)  # (simple lower bounds, then −inf per row)
        self._upper = np.full(64, math.inf)  # (simple upper bounds, then the rows' h)
        self._sense = _senses(64)
        # k → (upper[:m + k], lower[:m + k], sense[:m + k], upper[m : m + k])
        self._views: dict[int, tuple[Any, Any, Any, Any]] = {}
        self._row_lowers: dict[int, tuple[Any, Any]] = {}  # k → (k times −inf, k senses)

    def _prepare(self, lb: Any, ub: Any, k: int) -> None:
        """Fill the bound buffers' heads with (lb, ub) and make room for ``k`` rows."""
        m = self._m if lb is not None or ub is not None else 0
        size = max(2 * (m + k), 64) if m + k > self._lower.shape[0] else self._lower.shape[0]
        self._lower, self._upper = np.full(size, -math.inf), np.full(size, math.inf)
        if size > self._sense.shape[0]:
            self._sense = _senses(size)
        if lb is not None:
            self._lower[:m] = lb
        if ub is not None:
            self._upper[:m] = ub
        self._lb, self._ub, self._simple = lb, ub, m
        self._views = {}

    def solve(
        self, q: Any, G: Any = None, h: Any = None, *, lb: Any = None, ub: Any = None
    ) -> DirectSolution:
        """Solve with DAQP; ``found`` is False when DAQP reports no optimum (exit flag ≠ 1).

        The bound vectors and the constraint types are slices of buffers kept between calls
        (``daqp.solve`` copies what it reads and keeps nothing): the simple bounds at the
        head, written when ``lb`` or ``ub`` is another array than last time, then the rows'
        h (into a tail view sliced once per k). Without bounds there are no simple bounds,
        and a writable C-ordered float64 h is passed as it is.
        """
        k: int = 0 if G is None or h is None else h.shape[0]
        views = self._views.get(k) if lb is self._lb and ub is self._ub else None
        if views is None:  # the buffers' heads for this row count, sliced once
            if lb is not self._lb or ub is not self._ub or self._simple + k > self._lower.shape[0]:
                self._prepare(lb, ub, k)
            end = self._simple + k
            views = self._views[k] = (
                self._upper[:end], self._lower[:end], self._sense[:end],
                self._upper[self._simple : end],
            )  # fmt: skip
        upper, lower, sense, tail = views
        if (
            self._simple
            or not k
            or type(h) is not np.ndarray
            or h.dtype is not _FLOAT64
            or not h.flags.carray
        ):
            if k:
                tail[...] = h
        else:  # rows only, h as daqp reads it (writable float64 in C order): no copy
            upper = h
        x, _, flag, _ = self._daqp(
            self._P, q, G if k else self._no_rows, upper, lower, sense, primal_tol=_PRIMAL_TOL,
            dual_tol=_DUAL_TOL,
        )  # fmt: skip
        if flag != 1:
            return DirectSolution(None, False, int(flag))
        return _SOLVED(DirectSolution, (x, True, 1))  # DirectSolution(x, True, 1), in C

    def solve_rows(self, q: Any, G: Any, h: Any) -> Any:
        """The minimiser of ½uᵀPu + qᵀu s.t. G u ≤ h (k ≥ 1 rows, no bounds), or None when DAQP
        finds none: :meth:`solve` without bounds, the same call to DAQP (h passed as it is
        when it is a writable C-ordered float64 array), without its bookkeeping."""
        if type(h) is not np.ndarray or h.dtype is not _FLOAT64 or not h.flags.carray:
            return self.solve(q, G, h).x
        k: int = h.shape[0]
        held = self._row_lowers.get(k)
        if held is None:
            if len(self._row_lowers) > 64:
                self._row_lowers.clear()
            held = self._row_lowers[k] = (np.full(k, -math.inf), _senses(k))
        x, _, flag, _ = self._daqp(
            self._P, q, G, h, held[0], held[1], primal_tol=_PRIMAL_TOL, dual_tol=_DUAL_TOL
        )
        return x if flag == 1 else None


__all__ = ["NAME", "SETTINGS", "SOLVER", "DaqpQP", "DirectSolution", "solve"]
