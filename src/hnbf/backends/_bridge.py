"""The qpsolvers bridge: how a backend module calls a solver through qpsolvers.

Every backend but the native ``"dense"`` one hands its ``qpsolvers.Problem`` to
:func:`solve_with_qpsolvers`, optionally on a :func:`precondition` ed copy (mapped back by
:func:`restore`) and with CSC matrices for sparse-only solvers. The registry
(:mod:`hnbf.backends._registry`) only finds and imports backend modules; it asks this
module (:func:`require_solver`) whether qpsolvers can import a solver. qpsolvers and
scipy are imported inside the functions, so importing this module imports neither.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from hnbf.errors import SolverError

if TYPE_CHECKING:
    from collections.abc import Mapping

    from qpsolvers import Problem, Solution

    from hnbf._typing import FloatArray


def require_solver(solver: str) -> None:
    """Raise ImportError unless qpsolvers lists ``solver`` in ``available_solvers``.

    qpsolvers imports each solver when it is imported itself and lists the ones that
    imported; a solver whose package is found but fails to import is missing there.
    """
    import qpsolvers

    if solver not in qpsolvers.available_solvers:
        raise ImportError(f"qpsolvers cannot import {solver!r}")


def _row_scales(rows: FloatArray, rhs: FloatArray) -> FloatArray:
    """``1 / max(‖row‖∞, |rhs|)`` per row (1 for an all-zero row; infinite rhs ignored)."""
    finite_rhs = np.where(np.isfinite(rhs), np.abs(rhs), 0.0)
    size = np.maximum(np.abs(rows).max(axis=1, initial=0.0), finite_rhs)
    scales: FloatArray = 1.0 / np.where(size > 0.0, size, 1.0)
    return scales


def precondition(problem: Problem) -> tuple[Problem, FloatArray, FloatArray, FloatArray]:
    """Return an equivalent, better scaled QP and the scalings that map back.

    With ``x = D x̃``, ``D = diag(P_jj)^(-1/2)`` (unit curvature along every input) and
    each row of ``G D`` and ``A D`` divided by ``max(‖row‖∞, |rhs|)`` (rows and slacks of
    order one)::

        P̃ = DPD, q̃ = Dq, G̃ = S G D, h̃ = S h, Ã = T A D, b̃ = T b, lb̃ = D⁻¹lb, ub̃ = D⁻¹ub.

    The feasible set and the minimiser are the same (``x* = D x̃*``); the multipliers map
    back as ``z = S z̃``, ``y = T ỹ``, ``z_box = D⁻¹ z̃_box``.

    The scaled problem is dense: ``problem.unpack_as_dense()`` reads ``P``, ``G`` and
    ``A`` as numpy arrays or ``scipy.sparse.csc_matrix`` (the types ``qpsolvers.Problem``
    takes).

    Returns:
        ``(scaled problem, d, s, t)``: the diagonals of ``D``, ``S`` and ``T``.
    """
    from qpsolvers import Problem

    problem.check_constraints()  # type: ignore[no-untyped-call]  # G with h, A with b
    P, q, G, h, A, b, lb, ub = problem.unpack_as_dense()
    diagonal = np.diag(P).copy()
    d = np.where(diagonal > 0.0, 1.0 / np.sqrt(np.where(diagonal > 0.0, diagonal, 1.0)), 1.0)
    s = np.ones(0)
    t = np.ones(0)
    if G is not None and h is not None:
        G = G * d
        s = _row_scales(G, h)
        G = G * s[:, None]
        h = h * s
    if A is not None and b is not None:
        A = A * d
        t = _row_scales(A, b)
        A = A * t[:, None]
        b = b * t
    scaled = Problem(
        P * d[:, None] * d[None, :],
        q.reshape(-1) * d,
        G,
        h,
        A,
        b,
        None if lb is None else lb / d,
        None if ub is None else ub / d,
    )
    return scaled, d, s, t


def _as_sparse(problem: Problem) -> Problem:
    """The same QP with ``P``, ``G``, ``A`` as CSC matrices (for sparse-only solvers)."""
    from qpsolvers import Problem
    from scipy import sparse

    P, q, G, h, A, b, lb, ub = problem.unpack()
    return Problem(
        sparse.csc_matrix(P),
        q,
        None if G is None else sparse.csc_matrix(G),
        h,
        None if A is None else sparse.csc_matrix(A),
        b,
        lb,
        ub,
    )


def solve_with_qpsolvers(
    problem: Problem,
    backend: str,
    solver: str,
    settings: Mapping[str, Any],
    *,
    scale: bool = False,
    sparse: bool = False,
) -> Solution:
    """Call ``qpsolvers.solve_problem(problem, solver, **settings)``.

    Args:
        problem: the QP.
        backend: hnbf's name of the backend, for error messages.
        solver: qpsolvers' name of the solver.
        settings: keyword arguments for the solver.
        scale: solve the :func:`precondition` ed problem and map the solution back.
        sparse: hand the solver CSC matrices (solvers that only take sparse input
            otherwise make qpsolvers convert them with a warning on every call).

    Returns:
        The solution; ``Solution.problem`` is always ``problem``.

    Raises:
        SolverError: if qpsolvers or the solver raises (``from`` the original), so
            callers catch one type.
    """
    from qpsolvers import solve_problem

    try:
        to_solve = problem
        if scale:
            to_solve, d, s, t = precondition(problem)
        if sparse:
            to_solve = _as_sparse(to_solve)
        solution = solve_problem(to_solve, solver=solver, **settings)
    except Exception as error:
        raise SolverError(
            f"{backend}: the solver raised {type(error).__name__}: {error}",
            backend=backend,
            problem=problem,
        ) from error
    solution.problem = problem
    if scale:
        restore(solution, d, s, t)
    return solution


def restore(solution: Solution, d: FloatArray, s: FloatArray, t: FloatArray) -> None:
    """Map a solution of the :func:`precondition` ed problem back, in place."""
    if solution.x is not None:
        solution.x = np.asarray(solution.x, dtype=np.float64) * d
    if solution.z is not None and np.size(solution.z) == np.size(s):
        solution.z = np.asarray(solution.z) * s
    if solution.y is not None and np.size(solution.y) == np.size(t):
        solution.y = np.asarray(solution.y) * t
    if solution.z_box is not None and np.size(solution.z_box) == np.size(d):
        solution.z_box = np.asarray(solution.z_box) / d


__all__ = [
    "precondition",
    "require_solver",
    "restore",
    "solve_with_qpsolvers",
]
