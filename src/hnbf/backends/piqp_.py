"""PIQP backend: a proximal interior-point solver (Schwan et al.), a core dependency.

At its defaults PIQP does not test the duality gap and differed from the exact dense
solver by up to 6.5e-6 on the LIDAR QPs; with the settings below it agrees to 6e-8.
"""

from __future__ import annotations

from types import MappingProxyType
from typing import TYPE_CHECKING, Any

from hnbf.backends._bridge import solve_with_qpsolvers

if TYPE_CHECKING:
    from collections.abc import Mapping

    from qpsolvers import Problem, Solution

NAME = "piqp"
SOLVER = "piqp"
"""qpsolvers' name for the solver."""

SETTINGS: Mapping[str, Any] = MappingProxyType(
    {
        "eps_abs": 1e-11,
        "eps_rel": 1e-11,
        "check_duality_gap": True,
        "eps_duality_gap_abs": 1e-11,
        "eps_duality_gap_rel": 1e-11,
    }
)
"""Tolerances tightened from 1e-8 and the duality-gap test switched on."""


def solve(problem: Problem) -> Solution:
    """Solve ``problem`` with PIQP through qpsolvers, with :data:`SETTINGS`."""
    return solve_with_qpsolvers(problem, NAME, SOLVER, SETTINGS)


__all__ = ["NAME", "SETTINGS", "SOLVER", "solve"]
