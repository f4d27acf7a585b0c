"""ProxSuite backend: ProxQP, a proximal augmented-Lagrangian solver (Bambade et al.).

A core dependency. This backend calls ProxQP's dense object API directly instead of
``qpsolvers.solve_problem(problem, solver="proxqp")``, for one measured reason: the
functional API that qpsolvers uses cannot set the infeasibility tolerances, and at their
default (``eps_primal_inf = 1e-4``) ProxQP declared 4 of 30 feasible 360-row LIDAR QPs
*primal infeasible* — which a safety filter would treat as "no safe input". With
``eps_primal_inf = 1e-12`` it solves them all. The problem is still a
``qpsolvers.Problem`` and the answer a ``qpsolvers.Solution`` with qpsolvers' sign
conventions (``z ≥ 0`` for ``Gx ≤ h``; ``z_box`` > 0 at an upper bound, < 0 at a lower
one), so nothing downstream can tell the difference.

At its defaults (eps_abs = 1e-3) ProxQP returned ω off by up to 0.44 rad/s; the
tightened :data:`SETTINGS` bring the difference to the exact dense solver under 1e-9.

Known limitation: on collision QPs whose feasible set is tiny (every row with
``h ≈ 1e-4``: the robot on the safety boundary, points all around it) ProxQP still calls
about 1 in 40 feasible QPs primal infeasible, at any tolerance tried. Use an active-set
backend (``"dense"``, ``"daqp"``) where that matters; :class:`hnbf.SafetyFilter`
re-checks such verdicts with ``"dense"``.
"""

from __future__ import annotations

import time
from types import MappingProxyType
from typing import TYPE_CHECKING, Any

import numpy as np

from hnbf.backends._bridge import precondition, restore
from hnbf.errors import SolverError

if TYPE_CHECKING:
    from collections.abc import Mapping

    from qpsolvers import Problem, Solution

NAME = "proxsuite"
SOLVER = "proxqp"
"""qpsolvers' name for the solver (unused for solving, see the module docstring)."""

SETTINGS: Mapping[str, Any] = MappingProxyType(
    {
        "eps_abs": 1e-12,
        "eps_rel": 0.0,
        "check_duality_gap": True,
        "eps_duality_gap_abs": 1e-12,
        "eps_duality_gap_rel": 0.0,
        "eps_primal_inf": 1e-12,
        "eps_dual_inf": 1e-12,
        # An absolute 1e-12 is out of reach on a badly scaled QP (|q| ~ 1e10): ProxQP then
        # iterated for 15–35 s at 10 000 before giving up (found by fuzzing). 1 000 ends that
        # in about 1.5 s; the exact dense method arbitrates the verdict.
        "max_iter": 1_000,
        # The inner loop too (default 1 500): a nominal of 1e150 still took 15–33 s.
        "max_iter_in": 100,
        # A stiffer start for the inequality penalty: fewer false "infeasible" verdicts on
        # QPs with a tiny feasible set (10 → 4 of 160 collision QPs with h ≈ 1e-4).
        "default_mu_in": 1e-2,
    }
)
"""Attributes set on ``proxsuite.proxqp.dense.QP.settings`` (defaults: eps 1e-3, no
duality-gap test, infeasibility tolerance 1e-4, ``default_mu_in`` 1e-1)."""


def solve(problem: Problem) -> Solution:
    """Solve ``problem`` with ProxQP (dense backend) and :data:`SETTINGS`.

    The problem is preconditioned first (``hnbf.backends._bridge.precondition``):
    without it ProxQP called a feasible collision QP with ``h ≈ 7e-5`` on every row
    primal infeasible, whatever its tolerances.

    Raises:
        SolverError: if ProxQP raises.
    """
    import proxsuite
    from qpsolvers import Solution

    start = time.perf_counter()
    scaled, d, s, t = precondition(problem)
    P, q, G, h, A, b, lb, ub = scaled.unpack_as_dense()
    n = int(q.shape[0])
    rows: list[Any] = []
    upper: list[Any] = []
    lower: list[Any] = []
    k = 0
    if G is not None:
        k = int(G.shape[0])
        rows.append(G)
        upper.append(h)
        lower.append(np.full(k, -np.inf))
    bounded = lb is not None or ub is not None
    if bounded:
        rows.append(np.eye(n))
        upper.append(ub if ub is not None else np.full(n, np.inf))
        lower.append(lb if lb is not None else np.full(n, -np.inf))
    n_in = k + (n if bounded else 0)
    n_eq = 0 if A is None else int(A.shape[0])
    try:
        qp = proxsuite.proxqp.dense.QP(n, n_eq, n_in)
        for key, value in SETTINGS.items():
            setattr(qp.settings, key, value)
        qp.init(
            P,
            q,
            A,
            b,
            np.vstack(rows) if rows else None,
            np.concatenate(lower) if lower else None,
            np.concatenate(upper) if upper else None,
        )
        solve_start = time.perf_counter()
        qp.solve()
        end = time.perf_counter()
    except Exception as error:
        raise SolverError(
            f"{NAME}: ProxQP raised {type(error).__name__}: {error}",
            backend=NAME,
            problem=problem,
        ) from error
    result = qp.results
    solution = Solution(problem)
    solution.extras = {"info": result.info}
    solution.found = result.info.status == proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED
    solution.x = np.array(result.x)
    solution.y = np.array(result.y) if n_eq else np.empty(0)
    z = np.array(result.z)
    solution.z = z[:k] if G is not None else np.empty(0)
    solution.z_box = z[k:] if bounded else np.empty(0)
    solution.obj = float(0.5 * solution.x @ P @ solution.x + q @ solution.x)
    restore(solution, d, s, t)
    solution.build_time = solve_start - start
    solution.solve_time = end - solve_start
    return solution


__all__ = ["NAME", "SETTINGS", "SOLVER", "solve"]
