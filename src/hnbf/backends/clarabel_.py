"""Clarabel backend: an interior-point solver (Goodwin, Goulart et al.), a core dependency.

An interior-point method is exact only to its stopping tolerances. At Clarabel's defaults
(1e-8) its answers differ from the exact dense solver by up to 1.5e-6 on the LIDAR QPs,
where weakly active rows (multipliers ~1e-4) are common; the settings below bring that
to 1.2e-7 (relative to max(1, ‖x‖∞), over the 1440 test QPs of docs/backends.md: the
generators of tests/backends/test_backends.py with seeds 0–23). On one of those feasible QPs (a
4-row LIDAR QP) Clarabel still stops with InsufficientProgress, which this backend reports
as no solution found; :class:`hnbf.SafetyFilter` re-checks such verdicts with ``"dense"``.
"""

from __future__ import annotations

from types import MappingProxyType
from typing import TYPE_CHECKING, Any

from hnbf.backends._bridge import solve_with_qpsolvers

if TYPE_CHECKING:
    from collections.abc import Mapping

    from qpsolvers import Problem, Solution

NAME = "clarabel"
SOLVER = "clarabel"
"""qpsolvers' name for the solver."""

SETTINGS: Mapping[str, Any] = MappingProxyType(
    {
        "tol_gap_abs": 1e-11,
        "tol_gap_rel": 1e-11,
        "tol_feas": 1e-11,
        "tol_ktratio": 1e-9,
    }
)
"""Tolerances tightened from 1e-8 (gap, feasibility) and 1e-6 (KKT ratio).

1e-12 made Clarabel stop with InsufficientProgress on some LIDAR QPs.
"""


def solve(problem: Problem) -> Solution:
    """Solve ``problem`` with Clarabel through qpsolvers, with :data:`SETTINGS`.

    The problem is preconditioned first (``hnbf.backends._bridge.precondition``):
    without it the solver stalled on 1 in ~1000 feasible LIDAR QPs (an unconstrained
    optimum next to far rows, ``h ≈ 270`` beside ``P = diag(2, 0.005)``).
    """
    return solve_with_qpsolvers(problem, NAME, SOLVER, SETTINGS, scale=True, sparse=True)


__all__ = ["NAME", "SETTINGS", "SOLVER", "solve"]
