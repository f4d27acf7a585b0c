"""DAQP backend: a compiled dual active-set solver (D. Arnström et al., 2022).

Exact up to rounding, like ``"dense"``; ``pip install daqp`` or ``pip install "hnbf[fast]"``.
"""

from __future__ import annotations

from types import MappingProxyType
from typing import TYPE_CHECKING, Any

from hnbf.backends._bridge import solve_with_qpsolvers

if TYPE_CHECKING:
    from collections.abc import Mapping

    from qpsolvers import Problem, Solution

NAME = "daqp"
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


__all__ = ["NAME", "SETTINGS", "SOLVER", "solve"]
