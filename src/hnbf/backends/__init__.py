"""QP backends: one signature in front of every solver of the safety QP (11)/(14).

The safety filter builds a ``qpsolvers.Problem``

.. math::

    \\min_u \\tfrac12 u^\\top P u + q^\\top u \\quad\\text{s.t.}\\quad
    G u \\le h,\\; A u = b,\\; lb \\le u \\le ub

(``P = 2 WᵀW`` for the cost ``‖W(u − u_nom)‖²``; one row of ``G`` per almost-active
barrier piece) and hands it to :func:`solve` with a backend name:

========== ============================== =====================================
name        method                         install
========== ============================== =====================================
dense       Goldfarb–Idnani, numpy (exact) always (no extra dependency)
daqp        dual active set, C (exact)     ``pip install "hnbf[fast]"``
quadprog    Goldfarb–Idnani, Fortran       ``pip install "hnbf[fast]"``
clarabel    interior point, Rust           core dependency
piqp        proximal interior point, C++   core dependency
proxsuite   proximal augmented Lagrangian  core dependency
osqp        ADMM, C                        ``pip install "hnbf[osqp]"``
cvxopt      interior point (the paper's)   ``pip install "hnbf[cvxopt]"``
========== ============================== =====================================

``"auto"`` means :func:`auto_backend`: DAQP when installed, else ``"dense"`` (both
exact; the fastest measured through this function, see ``docs/backends.md``).

Every answer is checked (:func:`check_solution`) before it is returned, so a backend
that stops early can never hand back an unsafe input as found.

Importing this package imports no solver and not qpsolvers: :func:`available` locates
packages without executing them, and a backend module is imported on its first solve.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from hnbf.backends._check import CONSTRAINT_TOLERANCE, check_solution, residual
from hnbf.backends._registry import (
    AUTO_PREFERENCE,
    BACKENDS,
    BackendSpec,
    auto_backend,
    available,
    load,
)
from hnbf.backends.dense import DenseQP, DenseResult, solve_dense
from hnbf.errors import HNBFError, SolverError

if TYPE_CHECKING:
    from qpsolvers import Problem, Solution


def solve(problem: Problem, backend: str = "auto") -> Solution:
    """Solve a QP with the named backend and verify the answer.

    Args:
        problem: the QP, a ``qpsolvers.Problem`` (dense matrices preferred).
        backend: one of :func:`available`, or ``"auto"`` (:func:`auto_backend`).

    Returns:
        The ``qpsolvers.Solution``. When ``found`` is True, ``x`` is finite and satisfies
        every constraint to :data:`CONSTRAINT_TOLERANCE`. When the backend reports no
        solution (infeasible, or it gave up), ``found`` is False and ``x`` is None:
        the caller decides what infeasibility means for it.

    Raises:
        BackendNotFound: if ``backend`` is unknown or not installed; the message lists
            the installed backends and the ``pip install`` command for the missing one.
        SolverError: if the backend raised (chained ``from`` the original) or returned
            a point that violates the constraints.
    """
    module = load(backend)
    name = module.NAME
    try:
        solution = module.solve(problem)
    except HNBFError:
        raise
    except Exception as error:
        raise SolverError(
            f"{name}: the solver raised {type(error).__name__}: {error}",
            backend=name,
            problem=problem,
        ) from error
    if not solution.found:
        solution.found = False
        solution.x = None
        return solution
    check_solution(problem, solution.x, backend=name)
    return solution


__all__ = [
    "AUTO_PREFERENCE",
    "BACKENDS",
    "CONSTRAINT_TOLERANCE",
    "BackendSpec",
    "DenseQP",
    "DenseResult",
    "auto_backend",
    "available",
    "check_solution",
    "residual",
    "solve",
    "solve_dense",
]
