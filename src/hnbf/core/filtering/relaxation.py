"""Stage 2 of an infeasible safety QP: the least-violating command (lexicographic relaxation)."""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from hnbf._typing import FloatArray
from hnbf.core.filtering.qp import SafetyQP
from hnbf.errors import SolverError

if TYPE_CHECKING:
    from qpsolvers import Problem

InfeasiblePolicy = Literal["raise", "relax", "brake"]
"""What an infeasible QP becomes: :class:`~hnbf.InfeasibleError`, or a relaxed command."""

#: Margin added to the relaxed rows of stage 2 of the relaxation [units of h/s], so that
#: rounding in the stage-1 command cannot make stage 2 infeasible.
FEASIBILITY_TOLERANCE = 1e-9
#: Weight of the deviation term while the violation is minimised (stage 1 of the relaxation).
RELAXATION_REGULARIZATION = 1e-6
#: Largest |q| entry of stage 1's regularisation term; a larger q is scaled down to it.
_STAGE_ONE_CENTRE = 1e8
#: Backend of stage 1 of the relaxation, a QP in m + k variables (a core dependency).
RELAXATION_BACKEND = "clarabel"
#: Backend of stage 2 of the relaxation (exact); it is the ``backend`` of a relaxed result.
RELAXATION_STAGE_TWO_BACKEND = "dense"
#: Compiled backends stage 1 tries, in order and where installed, when ``clarabel`` stops
#: short, before the exact pure-Python method: that one is O(k²) per step in m + k
#: variables, 58 s for a fleet's 1,440 rows where PIQP took 0.21 s and DAQP 0.18 s.
RELAXATION_FALLBACKS = ("piqp", "daqp")


@dataclass(frozen=True)
class RelaxedSolution:
    """Outcome of :func:`solve_relaxed`: the command, the row violations and the time [s]."""

    u: FloatArray
    slack: FloatArray
    solve_time: float


def _problem(
    P: FloatArray, q: FloatArray, G: FloatArray, h: FloatArray, lb: Any, ub: Any
) -> Problem:
    return SafetyQP(P, q, G, h, lb, ub).problem()


def _solve(problem: Problem, backend: str) -> tuple[FloatArray | None, float]:
    from hnbf import backends

    start = time.perf_counter()
    solution = backends.solve(problem, backend)
    elapsed = time.perf_counter() - start
    if not solution.found or solution.x is None:
        return None, elapsed
    return np.asarray(solution.x, dtype=np.float64), elapsed


def _fallback(problem: Problem) -> tuple[FloatArray | None, float]:
    """Stage 1 by :data:`RELAXATION_FALLBACKS` (the installed ones, in order), else by the
    exact method; the first answer that passes the acceptance test, and the total time [s]."""
    from hnbf.backends._registry import is_installed, resolve

    total = 0.0
    for backend in RELAXATION_FALLBACKS:
        if not is_installed(resolve(backend)):
            continue
        try:
            z, elapsed = _solve(problem, backend)
        except SolverError:
            continue
        total += elapsed
        if z is not None:
            return z, total
    z, elapsed = _solve(problem, RELAXATION_STAGE_TWO_BACKEND)
    return z, total + elapsed


def _bound_rows(
    lower: FloatArray | None, upper: FloatArray | None, m: int
) -> tuple[FloatArray, FloatArray]:
    """Finite input bounds as rows C u ≤ d (infinite entries dropped)."""
    rows, limits = [np.zeros((0, m))], [np.zeros(0)]
    for bound, sign in ((upper, 1.0), (lower, -1.0)):
        if bound is not None:
            finite = np.isfinite(bound)
            rows.append(sign * np.eye(m)[finite])
            limits.append(sign * bound[finite])
    return np.vstack(rows), np.concatenate(limits)


def solve_relaxed(problem: Problem, policy: InfeasiblePolicy) -> RelaxedSolution:
    """Least-violating command of an infeasible safety QP, lexicographically.

    Stage 1 finds the smallest row violation s* = argmin ‖s‖² over G u − s ≤ h, s ≥ 0 and the
    (hard) input bounds; ‖s‖² is strictly convex in s, so s* is unique. A small
    regularisation (:data:`RELAXATION_REGULARIZATION` times the secondary objective) makes the
    stage-1 QP strictly convex in u too. It has m + k variables, so it is solved by
    :data:`RELAXATION_BACKEND`, an interior-point method that scales to hundreds of rows; its
    answer is accurate to the solver's tolerance (about 1e-8). When it stalls (badly scaled
    rows) or stops early with a row violated beyond the acceptance test, the exact dense
    method solves stage 1 instead. The stage-1 command is moved into
    the bounds before it sets the relaxation level. Stage 2 then minimises the
    secondary objective subject to G u ≤ h + s, where s is the violation of the stage-1
    command, so stage 2 is feasible by construction. Its feasible set is a thin sliver, which
    only an exact method handles reliably, so stage 2 always runs on the exact ``"dense"``
    backend (m variables, k rows: microseconds):

    * ``"relax"``: the deviation ‖G(u − u_nom)‖² (the problem's own objective);
    * ``"brake"``: the input norm ‖u‖² (the smallest command, for example stopping).

    Bounds are never relaxed: they are the platform's physical limits.

    Args:
        problem: the infeasible QP (rows in G, h; bounds in lb, ub).
        policy: ``"relax"`` or ``"brake"`` (``"raise"`` behaves like ``"relax"``).

    Returns:
        The command, its per-row violation max(0, G u − h) and the solver time [s].
    """
    P, q = np.asarray(problem.P, dtype=np.float64), np.asarray(problem.q, dtype=np.float64)
    if policy == "brake":
        P, q = 2.0 * np.eye(P.shape[0]), np.zeros(P.shape[0])
    G = np.asarray(problem.G, dtype=np.float64)
    h = np.asarray(problem.h, dtype=np.float64)
    k, m = G.shape
    C, d = _bound_rows(problem.lb, problem.ub, m)
    weight = RELAXATION_REGULARIZATION / max(1.0, float(np.abs(P).max()))
    # Stage 1's regularisation only picks one of the least-violating commands (s* is unique);
    # stage 2 optimises the real objective again. So its centre may be pulled in along the
    # same direction: an astronomically large u_nom (|q| ~ 1e300) otherwise stalls the
    # interior-point method and sends stage 1 to the exact method in m + k variables
    # (18 s for 303 rows, found by fuzzing).
    q_max = float(np.abs(q).max(initial=0.0))
    q_one = q * (_STAGE_ONE_CENTRE / q_max) if q_max > _STAGE_ONE_CENTRE else q
    stage_one = _problem(
        P=np.block([[weight * P, np.zeros((m, k))], [np.zeros((k, m)), 2.0 * np.eye(k)]]),
        q=np.concatenate([weight * q_one, np.zeros(k)]),
        G=np.block(
            [
                [G, -np.eye(k)],
                [np.zeros((k, m)), -np.eye(k)],
                [C, np.zeros((C.shape[0], k))],
            ]
        ),
        h=np.concatenate([h, np.zeros(k), d]),
        lb=None,
        ub=None,
    )
    try:
        z, first_time = _solve(stage_one, RELAXATION_BACKEND)
    except SolverError:  # it stopped early with a row violated beyond the acceptance test
        z, first_time = None, 0.0
    if z is None:
        # The interior-point method can stall on badly scaled rows (obstacles appearing
        # inside d with a large γ): the compiled fallbacks, then the exact active-set
        # method, which always succeeds, slowly.
        z, fallback_time = _fallback(stage_one)
        first_time += fallback_time
    if z is None:
        raise SolverError(
            "both the interior-point and the exact backend failed on the slack-relaxed QP, "
            "which is always feasible",
            backend=RELAXATION_STAGE_TWO_BACKEND,
            problem=stage_one,
        )
    # Stage 1 is solved to a tolerance: move its command into the bounds before it defines
    # the relaxation level, so that stage 2 is feasible by construction.
    anchor = z[:m]
    if problem.lb is not None:
        anchor = np.maximum(anchor, problem.lb)
    if problem.ub is not None:
        anchor = np.minimum(anchor, problem.ub)
    slack = np.maximum(G @ anchor - h, 0.0)
    stage_two = _problem(P, q, G, h + slack + FEASIBILITY_TOLERANCE, problem.lb, problem.ub)
    u, second_time = _solve(stage_two, RELAXATION_STAGE_TWO_BACKEND)
    if u is None:
        raise SolverError(
            f"backend {RELAXATION_STAGE_TWO_BACKEND!r} found no solution of the relaxed QP, "
            "although the stage-1 point satisfies it",
            backend=RELAXATION_STAGE_TWO_BACKEND,
            problem=stage_two,
        )
    return RelaxedSolution(
        u=u, slack=np.maximum(G @ u - h, 0.0), solve_time=first_time + second_time
    )


__all__ = [
    "FEASIBILITY_TOLERANCE",
    "RELAXATION_BACKEND",
    "RELAXATION_FALLBACKS",
    "RELAXATION_REGULARIZATION",
    "RELAXATION_STAGE_TWO_BACKEND",
    "InfeasiblePolicy",
    "RelaxedSolution",
    "solve_relaxed",
]
