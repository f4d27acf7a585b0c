"""CVXOPT backend: the interior-point solver the paper used (Sec. V).

Install it with ``pip install "hnbf[cvxopt]"``.

At its defaults (1e-7) CVXOPT differed from the exact dense solver by up to 1.8e-5 on the
LIDAR QPs; the settings below bring that to about 1e-7 (1.2e-7 relative to max(1, ‖x‖∞)
over the 1440 test QPs of docs/backends.md, which lists 3.3e-7). Options go to ``cvxopt.solvers.qp``
per call, so the global ``cvxopt.solvers.options`` is never modified.

On an infeasible QP CVXOPT usually raises ``ValueError("domain error")`` (its iterates
leave the cone) instead of reporting infeasibility; this backend returns that as "no
solution found" (``found=False``, ``extras["status"] == "domain error"``), like the other
backends' infeasible statuses. Any other exception is a :class:`~hnbf.errors.SolverError`.
"""

from __future__ import annotations

from types import MappingProxyType
from typing import TYPE_CHECKING, Any

from hnbf.backends._bridge import solve_with_qpsolvers
from hnbf.errors import SolverError

if TYPE_CHECKING:
    from collections.abc import Mapping

    from qpsolvers import Problem, Solution

NAME = "cvxopt"
SOLVER = "cvxopt"
"""qpsolvers' name for the solver."""

SETTINGS: Mapping[str, Any] = MappingProxyType(
    {
        "abstol": 1e-11,
        "reltol": 1e-11,
        "feastol": 1e-11,
        # Extra iterative refinement of the KKT solves: at 1e-11 CVXOPT otherwise
        # stops with status "unknown" on some 360-row QPs.
        "refinement": 3,
    }
)
"""Tolerances tightened from 1e-7 with three refinement steps."""


def solve(problem: Problem) -> Solution:
    """Solve ``problem`` with CVXOPT through qpsolvers, with :data:`SETTINGS`.

    The problem is preconditioned first (``hnbf.backends._bridge.precondition``):
    without it the solver stalled on 1 in ~1000 feasible LIDAR QPs (an unconstrained
    optimum next to far rows, ``h ≈ 270`` beside ``P = diag(2, 0.005)``).
    """
    from qpsolvers import Solution

    try:
        return solve_with_qpsolvers(problem, NAME, SOLVER, SETTINGS, scale=True)
    except SolverError as error:
        if "domain error" not in str(error):
            raise
        solution = Solution(problem)
        solution.found = False
        solution.extras = {"status": "domain error"}
        return solution


__all__ = ["NAME", "SETTINGS", "SOLVER", "solve"]
