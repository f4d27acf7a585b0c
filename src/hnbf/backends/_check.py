"""Feasibility check of a QP solution: every backend's answer goes through it.

A backend that reports success but returns a point outside the constraints would
silently void the safety guarantee of QP (11)/(14), so :func:`hnbf.backends.solve`
measures the violation of every constraint at the returned point and refuses
(:class:`~hnbf.errors.SolverError`) anything above :data:`CONSTRAINT_TOLERANCE`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np

from hnbf.errors import SolverError

if TYPE_CHECKING:
    from qpsolvers import Problem

    from hnbf._typing import ArrayLike, FloatArray

CONSTRAINT_TOLERANCE = 1e-7
"""Largest accepted scaled violation of a constraint at a returned solution.

Each constraint's violation is divided by the scale of the numbers it compares, so the
test means the same at any units:

* row ``i`` of ``Gx ≤ h``: ``(G_i x − h_i) / max(1, |h_i|, Σ_j |G_ij x_j|)``;
* row ``i`` of ``Ax = b``: ``|A_i x − b_i| / max(1, |b_i|, Σ_j |A_ij x_j|)``;
* bounds: ``(lb_j − x_j) / max(1, |lb_j|)`` and ``(x_j − ub_j) / max(1, |ub_j|)``.

Why 1e-7: the exact backends (dense, daqp, quadprog) land within ~1e-15 of this scale
and the iterative ones, with the tightened settings in their modules, within ~1e-10
(measured on the test QPs), so a correct answer never trips the check with a margin
of 1000; a solver that stopped early (OSQP at its defaults violates rows by ~1e-3) is
caught. On the safety constraint (14) it bounds the shortfall of ``ḣ ≥ −γh³`` by
1e-7 of the constraint's own magnitude, far below the integration error of any
control period.
"""


def _row_violation(
    rows: Any, rhs: Any, x: FloatArray, abs_x: FloatArray, *, equality: bool
) -> tuple[int, float]:
    """Index and value of the worst scaled violation of ``rows x ≤ rhs`` (or ``=``)."""
    rhs_vec = np.asarray(rhs, dtype=np.float64).reshape(-1)
    # Few numpy calls: on the filter's hot path this runs once per step on a handful of rows.
    excess = np.asarray(rows @ x, dtype=np.float64).reshape(-1) - rhs_vec
    if equality:
        np.abs(excess, out=excess)
    scale = np.asarray(abs(rows) @ abs_x, dtype=np.float64).reshape(-1)
    np.maximum(scale, np.abs(rhs_vec), out=scale)
    np.maximum(scale, 1.0, out=scale)
    if np.isfinite(rhs_vec).all():
        excess /= scale
        value = excess
    else:
        # +inf on the right is a row that never binds; -inf one that never holds.
        finite = np.isfinite(rhs_vec)
        value = np.where(finite, excess / np.where(finite, scale, 1.0), 0.0)
        value[np.isposinf(rhs_vec)] = -np.inf
        value[np.isneginf(rhs_vec)] = np.inf
    index = int(value.argmax())
    return index, float(value[index])


def _scaled_violations(problem: Problem, x: FloatArray) -> list[tuple[str, int, float]]:
    """The worst scaled violation of each constraint group, as (group, index, value)."""
    _, _, G, h, A, b, lb, ub = problem.unpack()
    return scaled_violations(x, G, h, A, b, lb, ub)


def scaled_violations(
    x: FloatArray, G: Any, h: Any, A: Any = None, b: Any = None, lb: Any = None, ub: Any = None
) -> list[tuple[str, int, float]]:
    """The worst scaled violation of each group of ``Gx ≤ h``, ``Ax = b``, ``lb ≤ x ≤ ub``.

    The arrays are those of a ``qpsolvers.Problem`` (dense or sparse; None for a missing
    group), so a hot path can check a point without building one. Each entry is
    (group, index, value), with the scaling of :data:`CONSTRAINT_TOLERANCE`.
    """
    worst: list[tuple[str, int, float]] = []
    abs_x = np.abs(x)
    if G is not None and h is not None and np.size(h):
        worst.append(("G x <= h row", *_row_violation(G, h, x, abs_x, equality=False)))
    if A is not None and b is not None and np.size(b):
        worst.append(("A x = b row", *_row_violation(A, b, x, abs_x, equality=True)))
    # Bounds have only n entries: plain floats beat numpy's per-call overhead here.
    point: list[float] = x.tolist()
    for group, bound, sign in (("lower bound", lb, 1.0), ("upper bound", ub, -1.0)):
        if bound is None:
            continue
        index, value = -1, -math.inf
        for j, (limit, x_j) in enumerate(zip(np.asarray(bound).tolist(), point, strict=True)):
            if math.isfinite(limit):
                violation = sign * (limit - x_j) / max(1.0, abs(limit))
            elif limit == sign * math.inf:
                violation = math.inf  # lb = +inf or ub = -inf: can never hold
            else:
                continue
            if violation > value:
                index, value = j, violation
        if index >= 0:
            worst.append((group, index, value))
    return [(group, i, math.inf if value != value else value) for group, i, value in worst]


def _as_point(
    x: ArrayLike | None, n: int, backend: str, problem: Callable[[], Problem | None]
) -> FloatArray:
    if x is None:
        raise SolverError(
            f"{backend}: got no solution vector, expected a point of length {n}",
            backend=backend,
            problem=problem(),
        )
    point = np.asarray(x, dtype=np.float64).reshape(-1)
    if point.shape != (n,):
        raise SolverError(
            f"{backend}: got a solution of shape {np.shape(x)}, expected ({n},)",
            backend=backend,
            problem=problem(),
        )
    if not np.isfinite(point).all():
        raise SolverError(
            f"{backend}: got a non-finite solution {point}, expected finite values",
            backend=backend,
            problem=problem(),
        )
    return point


def residual(problem: Problem, x: ArrayLike) -> float:
    """Return the largest scaled constraint violation of ``x`` (0 when ``x`` is feasible).

    The scaling is the one of :data:`CONSTRAINT_TOLERANCE`; a non-finite ``x`` gives
    ``inf``.

    Args:
        problem: the QP (``qpsolvers.Problem``; dense or sparse matrices).
        x: candidate point, shape ``(n,)``.
    """
    point = np.asarray(x, dtype=np.float64).reshape(-1)
    if not np.isfinite(point).all():
        return float("inf")
    values = [value for _, _, value in _scaled_violations(problem, point)]
    return max([0.0, *values])


def check_solution(
    problem: Problem,
    x: ArrayLike | None,
    tol: float = CONSTRAINT_TOLERANCE,
    *,
    backend: str = "check_solution",
) -> float:
    """Verify that ``x`` satisfies every constraint of ``problem`` up to ``tol``.

    Args:
        problem: the QP (``qpsolvers.Problem``).
        x: the point a backend returned, shape ``(n,)``.
        tol: largest accepted scaled violation (see :data:`CONSTRAINT_TOLERANCE`).
        backend: name reported in the error.

    Returns:
        The largest scaled violation (≤ ``tol``; 0 when strictly feasible).

    Raises:
        SolverError: if ``x`` is missing, non-finite, of the wrong length, or violates a
            constraint by more than ``tol``; the error carries ``backend`` and
            ``problem``.
    """
    _, q, G, h, A, b, lb, ub = problem.unpack()
    n = int(np.asarray(q).reshape(-1).shape[0])
    return check_point(x, n, G, h, A, b, lb, ub, tol=tol, backend=backend, problem=lambda: problem)


def check_point(
    x: ArrayLike | None,
    n: int,
    G: Any,
    h: Any,
    A: Any = None,
    b: Any = None,
    lb: Any = None,
    ub: Any = None,
    *,
    tol: float = CONSTRAINT_TOLERANCE,
    backend: str,
    problem: Callable[[], Problem | None],
) -> float:
    """:func:`check_solution` on the arrays of a QP, for a hot path that builds no Problem.

    Args:
        x: the point a backend returned.
        n: the number of variables.
        G, h, A, b, lb, ub: the QP's constraints as in ``qpsolvers.Problem`` (None: none).
        tol: largest accepted scaled violation (see :data:`CONSTRAINT_TOLERANCE`).
        backend: name reported in the error.
        problem: gives the QP the error carries; called only when the check fails.

    Returns:
        The largest scaled violation (≤ ``tol``; 0 when strictly feasible).

    Raises:
        SolverError: as :func:`check_solution`.
    """
    point = _as_point(x, n, backend, problem)
    worst: tuple[str, int, float] = ("", -1, 0.0)
    for entry in scaled_violations(point, G, h, A, b, lb, ub):
        if entry[2] > worst[2]:
            worst = entry
    group, index, value = worst
    if value > tol:
        raise SolverError(
            f"{backend}: the returned point violates {group} {index} by {value:.3e} "
            f"(scaled), expected at most {tol:.1e}; the solver stopped before converging "
            "(tighten its settings in hnbf/backends/) or the problem is badly scaled",
            backend=backend,
            problem=problem(),
        )
    return value


__all__ = [
    "CONSTRAINT_TOLERANCE",
    "check_point",
    "check_solution",
    "residual",
    "scaled_violations",
]
