"""quadprog backend: the Goldfarb–Idnani dual method in compiled Fortran (Turlach).

Exact up to rounding; ``pip install quadprog`` or ``pip install "hnbf[fast]"``.
"""

from __future__ import annotations

from types import MappingProxyType
from typing import TYPE_CHECKING, Any

from hnbf.backends._bridge import solve_with_qpsolvers

if TYPE_CHECKING:
    from collections.abc import Mapping

    from qpsolvers import Problem, Solution

NAME = "quadprog"
SOLVER = "quadprog"
"""qpsolvers' name for the solver."""

SETTINGS: Mapping[str, Any] = MappingProxyType({})
"""None: the dual active-set method has no stopping tolerance."""


def solve(problem: Problem) -> Solution:
    """Solve ``problem`` with quadprog through qpsolvers, with :data:`SETTINGS`."""
    return solve_with_qpsolvers(problem, NAME, SOLVER, SETTINGS)


__all__ = ["NAME", "SETTINGS", "SOLVER", "solve"]
