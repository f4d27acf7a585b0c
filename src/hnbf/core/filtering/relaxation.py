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


def _stage_one(
    P: FloatArray, q: FloatArray, G: FloatArray, h: FloatArray, C: FloatArray, d: FloatArray,
    weight: float,
) -> tuple[FloatArray, float]:  # fmt: skip
    """Stage 1 on the rows (G, h): min w(½uᵀPu + qᵀu) + ‖s‖² over G u − s ≤ h, s ≥ 0,
    C u ≤ d, in m + k variables; (u, s) and the solver time [s].

    Raises:
        SolverError: if no backend solves it (it is always feasible).
    """
    k, m = G.shape
    problem = _problem(
        P=np.block([[weight * P, np.zeros((m, k))], [np.zeros((k, m)), 2.0 * np.eye(k)]]),
        q=np.concatenate([weight * q, np.zeros(k)]),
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
    first = RELAXATION_BACKEND
    if m + k <= SMALL_STAGE_ONE:
        from hnbf.backends._registry import is_installed, resolve

        if is_installed(resolve("daqp")):
            first = "daqp"  # exact and compiled: microseconds where the QP is small
    try:
        z, elapsed = _solve(problem, first)
    except SolverError:  # it stopped early with a row violated beyond the acceptance test
        z, elapsed = None, 0.0
    if z is None:
        # The interior-point method can stall on badly scaled rows (obstacles appearing
        # inside d with a large γ): the compiled fallbacks, then the exact active-set
        # method, which always succeeds, slowly.
        z, fallback_time = _fallback(problem)
        elapsed += fallback_time
    if z is None:
        raise SolverError(
            "both the interior-point and the exact backend failed on the slack-relaxed QP, "
            "which is always feasible",
            backend=RELAXATION_STAGE_TWO_BACKEND,
            problem=problem,
        )
    return z, elapsed


#: Iterations of :func:`_stage_one_by_newton` before stage 1 goes to a QP backend.
NEWTON_ITERATIONS = 100


def _stage_one_by_newton(
    P: FloatArray, q: FloatArray, G: FloatArray, h: FloatArray, lb: Any, ub: Any,
    weight: float,
) -> FloatArray | None:  # fmt: skip
    """Stage 1 without the slack variables: min over lb ≤ u ≤ ub of
    f(u) = w(½uᵀPu + qᵀu) + ‖(G u − h)₊‖², by a projected Newton method.

    s = (G u − h)₊ at the optimum of the m + k variable QP, so the two problems have the same
    u. f is strongly convex (w P ≻ 0), piecewise quadratic and C¹: on the pattern of violated
    rows A and free variables F the Newton step solves (wP + 2G_AᵀG_A)_FF d_F = −∇f_F exactly,
    a projected Armijo search keeps f decreasing, and the method stops where the projected
    gradient vanishes (to 1e-11 of its scale), the exact optimum of that pattern. Where the
    projected Newton path finds no decrease, a projected gradient step is taken instead.
    Returns (u, s), or None where it has not converged in :data:`NEWTON_ITERATIONS` steps or
    neither step decreases f (the QP backends then solve stage 1).
    """
    m = G.shape[1]
    lower = np.full(m, -np.inf) if lb is None else np.asarray(lb, dtype=np.float64)
    upper = np.full(m, np.inf) if ub is None else np.asarray(ub, dtype=np.float64)
    if not (np.isfinite(P).all() and np.isfinite(q).all() and np.isfinite(G).all()):
        return None
    if not np.isfinite(h).all():
        return None
    Pw, qw = weight * P, weight * q
    try:
        u = np.clip(np.linalg.solve(Pw, -qw), lower, upper)
    except np.linalg.LinAlgError:
        return None

    def value(x: FloatArray) -> float:
        excess = np.maximum(G @ x - h, 0.0)
        return float(0.5 * x @ Pw @ x + qw @ x + excess @ excess)

    current = value(u)
    scale = (
        1.0
        + float(np.abs(qw).max(initial=0.0))
        + float(np.abs(G).sum(axis=0).max()) * (1.0 + float(np.abs(h).max(initial=0.0)))
    )
    for _ in range(NEWTON_ITERATIONS):
        r = G @ u - h
        active = r > 0.0
        GA = G[active]
        gradient = Pw @ u + qw + 2.0 * (GA.T @ r[active])
        at_lower = (u <= lower) & (gradient > 0.0)
        at_upper = (u >= upper) & (gradient < 0.0)
        free = ~(at_lower | at_upper)
        if not np.abs(gradient[free]).max(initial=0.0) > 1e-11 * scale:
            return np.concatenate([u, np.maximum(r, 0.0)])
        H = Pw + 2.0 * (GA.T @ GA)
        step = np.zeros(m)
        try:
            step[free] = np.linalg.solve(H[np.ix_(free, free)], -gradient[free])
        except np.linalg.LinAlgError:
            return None
        # The Newton direction, else (its projected path can leave the Armijo test
        # unsatisfiable where wP leaves H ill-conditioned and a bound is near) the projected
        # gradient, a descent direction on any path: the same iterates wherever Newton's holds.
        for direction in (step, -gradient):
            t = 1.0
            while True:
                trial = np.clip(u + t * direction, lower, upper)
                candidate = value(trial)
                if candidate <= current + 1e-4 * float(gradient @ (trial - u)) or t < 1e-12:
                    break
                t *= 0.5
            if t >= 1e-12 and candidate <= current:
                break
        else:
            return None
        u, current = trial, candidate
    return None


#: Rows above which stage 1 is solved by constraint generation (:func:`_stage_one_by_generation`).
GENERATION_ROWS = 32
#: Rounds of constraint generation before stage 1 takes every row at once.
GENERATION_ROUNDS = 12
#: Variables (m + k) up to which stage 1 goes to DAQP first, where it is installed.
SMALL_STAGE_ONE = 96


def _stage_one_by_generation(
    P: FloatArray, q: FloatArray, G: FloatArray, h: FloatArray, C: FloatArray, d: FloatArray,
    weight: float,
) -> tuple[FloatArray | None, float]:  # fmt: skip
    """Stage 1 on a working set W of rows, grown until no other row is violated.

    Stage 1 on W drops the penalty of the rows outside W, so its optimum is at most the full
    one; where every row outside W holds at its command (G_i u ≤ h_i + tolerance), the two
    objectives agree there, and it is the full optimum (to the tolerance). W starts with the
    2m + 8 rows most violated at the centre of the regularisation (u_nom within the bounds)
    and doubles each round with the most violated rows outside it (a relaxed command can
    leave many of hundreds of nearly parallel scan rows violated). Each round is a QP in
    m + |W| variables instead of m + k (DAQP while small). Returns (u, s)
    of all k rows, or None (few rows, or no convergence in the rounds: the full problem).
    """
    k, m = G.shape
    if k <= GENERATION_ROWS:
        return None, 0.0
    centre = np.linalg.lstsq(P, -q, rcond=None)[0] if q.any() else np.zeros(m)
    if C.shape[0]:
        lower = np.full(m, -np.inf)
        upper = np.full(m, np.inf)
        for row, limit in zip(C, d, strict=True):
            axis = int(np.flatnonzero(row)[0])
            if row[axis] > 0.0:
                upper[axis] = min(upper[axis], limit / row[axis])
            else:
                lower[axis] = max(lower[axis], limit / row[axis])
        centre = np.clip(centre, lower, upper)
    violation = G @ centre - h
    working = np.zeros(k, dtype=bool)
    working[np.argsort(-violation)[: 2 * m + 8]] = True
    total = 0.0
    tolerance = 0.1 * FEASIBILITY_TOLERANCE
    for _ in range(GENERATION_ROUNDS):
        rows = np.flatnonzero(working)
        z, elapsed = _stage_one(P, q, G[rows], h[rows], C, d, weight)
        total += elapsed
        u = z[:m]
        violation = G @ u - h
        outside = np.flatnonzero(~working & (violation > tolerance))
        if not outside.size:
            return np.concatenate([u, np.maximum(violation, 0.0)]), total
        # Double W each round: a relaxed command can leave hundreds of rows violated.
        worst = outside[np.argsort(-violation[outside])[: max(2 * m + 8, rows.size)]]
        working[worst] = True
    return None, total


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
    m = G.shape[1]
    C, d = _bound_rows(problem.lb, problem.ub, m)
    weight = RELAXATION_REGULARIZATION / max(1.0, float(np.abs(P).max()))
    # Stage 1's regularisation only picks one of the least-violating commands (s* is unique);
    # stage 2 optimises the real objective again. So its centre may be pulled in along the
    # same direction: an astronomically large u_nom (|q| ~ 1e300) otherwise stalls the
    # interior-point method and sends stage 1 to the exact method in m + k variables
    # (18 s for 303 rows, found by fuzzing).
    q_max = float(np.abs(q).max(initial=0.0))
    q_one = q * (_STAGE_ONE_CENTRE / q_max) if q_max > _STAGE_ONE_CENTRE else q
    started = time.perf_counter()
    z = _stage_one_by_newton(P, q_one, G, h, problem.lb, problem.ub, weight)
    first_time = time.perf_counter() - started
    if z is None:
        z, elapsed = _stage_one_by_generation(P, q_one, G, h, C, d, weight)
        first_time += elapsed
    if z is None:
        z, elapsed = _stage_one(P, q_one, G, h, C, d, weight)
        first_time += elapsed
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
    "GENERATION_ROUNDS",
    "GENERATION_ROWS",
    "NEWTON_ITERATIONS",
    "RELAXATION_BACKEND",
    "RELAXATION_FALLBACKS",
    "RELAXATION_REGULARIZATION",
    "RELAXATION_STAGE_TWO_BACKEND",
    "SMALL_STAGE_ONE",
    "InfeasiblePolicy",
    "RelaxedSolution",
    "solve_relaxed",
]
