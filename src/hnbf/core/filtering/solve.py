"""The solve stage: a :class:`~hnbf.core.filtering.SafetyQP` on the filter's backend, and
:func:`solve_planar_batch`, B two-input QPs at once by the batched planar method
(:func:`hnbf.backends.planar_batch.solve_rows`: the batch and fleet front ends hand their
padded rows to it here, never to the backend)."""

from __future__ import annotations

import functools
import time
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from hnbf import _jit
from hnbf._typing import FloatArray
from hnbf.backends.planar_batch import solve_rows as solve_planar_batch
from hnbf.core.filtering.qp import ACCEPT_TOLERANCE, SafetyQP

if TYPE_CHECKING:
    from hnbf.backends.planar_qp import PlanarQP

_clock = time.perf_counter
_empty = np.empty
_NO_LIMITS = np.zeros(0)  # the compiled kernels' "no bounds"


class DirectSolver(Protocol):
    """A backend called on the raw arrays of a QP whose Hessian it prepared once
    (:class:`~hnbf.backends.dense_.DenseQP`, :class:`~hnbf.backends.daqp_.DaqpQP`)."""

    def solve(self, q: Any, G: Any = None, h: Any = None, *, lb: Any = None, ub: Any = None) -> Any:
        """Return an object with ``found`` and ``x``."""


PLANAR = "planar"
"""The planar method's name: two-input QPs (:class:`~hnbf.backends.planar_qp.PlanarQP`)."""

DIRECT_BACKENDS = frozenset({"dense", "daqp", PLANAR})
"""Backends that have a raw-array solver (:func:`direct_solver`): no ``qpsolvers.Problem``
is built on their hot path."""

EXACT_BACKENDS = frozenset({"dense", PLANAR})
"""Backends whose "no solution" certifies infeasibility (exact dual active-set methods).
Any other backend's "infeasible" is arbitrated by the exact dense method (policy stage)."""


def direct_solver(backend: str, P: FloatArray) -> DirectSolver | None:
    """The raw-array solver of ``backend`` for the fixed Hessian ``P``, or None when the
    backend runs through qpsolvers (every backend not in :data:`DIRECT_BACKENDS`).

    Raises:
        BackendNotFound: if ``backend`` is ``"daqp"`` and daqp is not installed.
    """
    if backend == "dense":
        from hnbf.backends.dense_ import DenseQP

        return DenseQP(P)
    if backend == "daqp":
        from hnbf.backends.daqp_ import DaqpQP

        return DaqpQP(P)
    if backend == PLANAR:
        from hnbf.backends.planar_qp import PlanarQP

        return PlanarQP(P)
    return None


@functools.cache
def _planar_accepted() -> Any:
    """:func:`hnbf.core.filtering.solve_jit.planar_accepted` compiled, or None."""
    if not _jit.enabled():
        return None
    from hnbf.core.filtering.solve_jit import compiled_planar_accepted

    return compiled_planar_accepted()


def planar_solver(direct: DirectSolver | None) -> PlanarQP | None:
    """``direct`` when it is the compiled planar method (a
    :class:`~hnbf.backends.planar_qp.PlanarQP` with numba), else None: the ``planar`` of
    :func:`solve`."""
    from hnbf.backends.planar_qp import PlanarQP

    if type(direct) is PlanarQP and direct.compiled and _planar_accepted() is not None:
        return direct
    return None


def installed(backend: str) -> bool:
    """True if ``backend`` (a name of :func:`hnbf.backends.available`) can run here; nothing
    is imported. Front ends ask the pipeline, not the backend registry (docs/architecture.md).

    Raises:
        BackendNotFound: if ``backend`` names no backend.
    """
    from hnbf.backends._registry import is_installed, resolve

    return is_installed(resolve(backend))


def solve(
    qp: SafetyQP,
    backend: str,
    direct: DirectSolver | None = None,
    planar: PlanarQP | None = None,
) -> tuple[FloatArray | None, float]:
    """Solve ``qp`` and accept the answer: (u or None when infeasible, solve time [s]).

    With ``direct`` (for example a :class:`~hnbf.backends.dense_.DenseQP` that factorised P
    once), the backend runs on the raw arrays and no ``qpsolvers.Problem`` is built;
    otherwise :func:`hnbf.backends.solve` runs ``backend``. Either way the command passes the
    one acceptance test (:meth:`SafetyQP.accept`). With ``planar`` (:func:`planar_solver`,
    for a QP with rows whose q, G, h and bounds are C-ordered float64, as a filter forms
    them), the planar step and the acceptance residual run as one compiled call on the
    arrays as they are (:mod:`hnbf.core.filtering.solve_jit`), and ``direct`` only where
    the planar method gives up: the same command and residual as ``direct`` alone.

    Raises:
        SolverError: if the backend fails or returns a command that violates the QP.
    """
    if direct is None:
        from hnbf import backends

        start = time.perf_counter()
        solution = backends.solve(qp.problem(), backend)  # accepted there
        elapsed = time.perf_counter() - start
        if not solution.found or solution.x is None:
            return None, elapsed
        return np.asarray(solution.x, dtype=np.float64), elapsed
    start = _clock()
    if planar is not None and qp.G is not None:
        # PlanarQP.planar and SafetyQP.accept in one compiled call (solve_jit).
        u = _empty(2)
        lb, ub = qp.lb, qp.ub
        residual = _planar_accepted()(
            qp.G, qp.h, qp.q, _NO_LIMITS if lb is None else lb, _NO_LIMITS if ub is None else ub,
            planar.constants, u,
        )  # fmt: skip
        if residual <= ACCEPT_TOLERANCE:  # NaN where the planar method gave up
            elapsed = _clock() - start
            return qp.accepted(u, residual), elapsed
    result = direct.solve(qp.q, qp.G, qp.h, lb=qp.lb, ub=qp.ub)
    elapsed = _clock() - start
    if not result.found or result.x is None:
        return None, elapsed
    return qp.accept(result.x, backend), elapsed


__all__ = [
    "DIRECT_BACKENDS",
    "EXACT_BACKENDS",
    "PLANAR",
    "DirectSolver",
    "direct_solver",
    "installed",
    "planar_solver",
    "solve",
    "solve_planar_batch",
]
