"""The policy stage: what an unsolved QP or an unusable sensor becomes.

Written once for every filter:

* a QP with no barrier row is always feasible (the bounds are consistent), so a backend
  that finds no solution of it has failed (:class:`~hnbf.SolverError`);
* only the exact dual active-set method certifies infeasibility: when another backend
  calls a QP infeasible, the exact dense method arbitrates, and its answer is returned,
  labelled ``backend="dense"``;
* a certified infeasible QP is relaxed (:func:`~hnbf.core.filtering.solve_relaxed`) and returned
  as ``"relaxed"``, or raised as :class:`~hnbf.InfeasibleError` under ``"raise"``;
* rows whose input gains L_g h all vanish are named for what they are: a barrier of
  relative degree ≥ 2 for this system;
* a blind or stale sensor gives the fail-safe stop (:func:`fail_safe`).
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from dataclasses import replace

import numpy as np

from hnbf._typing import FloatArray
from hnbf.core.barriers import ActiveSet
from hnbf.core.filtering.qp import ACCEPT_TOLERANCE, SafetyQP
from hnbf.core.filtering.relaxation import (
    RELAXATION_STAGE_TWO_BACKEND,
    InfeasiblePolicy,
    solve_relaxed,
)
from hnbf.core.filtering.result import FilterResult, Status
from hnbf.core.filtering.solve import EXACT_BACKENDS, DirectSolver, solve
from hnbf.errors import InfeasibleError, InvalidParameterError, SolverError

_LOGGER = logging.getLogger("hnbf.core.filtering")
_clock = time.perf_counter

FAIL_SAFE_BACKEND = "fail-safe"
"""The ``backend`` of a blind or stale result: its command comes from no QP."""

RELATIVE_DEGREE_TOLERANCE = 1e-9
"""A row's input gain ‖L_g h_i‖ counts as zero below this times max(1, |b_i|, ‖∇h_i‖)."""


def check_policy(on_infeasible: str) -> InfeasiblePolicy:
    """Validate an ``on_infeasible`` policy.

    Raises:
        InvalidParameterError: if it is not ``"raise"``, ``"relax"`` or ``"brake"``.
    """
    if on_infeasible not in ("raise", "relax", "brake"):
        raise InvalidParameterError(
            f"on_infeasible: got {on_infeasible!r}, expected 'raise', 'relax' or 'brake'"
        )
    return on_infeasible  # type: ignore[return-value]


def relative_degree_note(gains: FloatArray, scales: FloatArray | float = 1.0) -> str:
    """The diagnosis in words when every row's input gain vanishes, else ``""``.

    Args:
        gains: (k, m) rows L_g h_i = ∇h_iᵀ g(x).
        scales: (k,) or scalar size of each row (for example its right-hand side b_i; the
            absolute value is taken here).
    """
    if not gains.size:
        return ""
    # The usual answer costs one entry, else one row: a first row the input moves settles it.
    first_scale = abs(float(scales) if isinstance(scales, float) else float(scales.item(0)))
    first_limit = RELATIVE_DEGREE_TOLERANCE * (first_scale if first_scale > 1.0 else 1.0)
    if abs(gains.item(0)) > first_limit or max(map(abs, gains[0].tolist())) > first_limit:
        return ""
    norms = np.abs(gains).max(axis=1)
    limit = RELATIVE_DEGREE_TOLERANCE * np.maximum(1.0, np.abs(scales))
    if not bool((norms <= limit).all()):
        return ""
    return (
        "the barrier has relative degree ≥ 2 for this system at x: the input cannot change ḣ "
        f"(max ‖L_g h_i‖ = {float(norms.max()):.3g} over {gains.shape[0]} almost-active rows); "
        "use a barrier of relative degree one, for example a higher-order barrier on a point "
        "the input moves directly, or wrap h as hnbf.HigherOrderBarrier(h, system, "
        "alphas=(α₁, α₂)), whose rows act on ψ = ḣ + α₁(h) (docs/theory.md, Higher-order "
        "barriers)"
    )


def result(
    qp: SafetyQP | None,
    u: FloatArray,
    status: Status,
    *,
    active: ActiveSet,
    u_nominal: FloatArray,
    backend: str,
    solve_time: float,
    slack: FloatArray | None = None,
    detail: str = "",
    residual: float | None = None,
) -> FilterResult:
    """The :class:`FilterResult` of a command of ``qp``.

    Its residual is measured here (:meth:`SafetyQP.residual`) unless the solver reported it
    (``residual``, in the constraints' own units); ``qp`` may be None then.
    """
    if residual is None:
        assert qp is not None
        residual = qp.residual(u)
    return FilterResult.of(
        u, status, active.value, active, residual,
        np.zeros(len(active)) if slack is None else slack, backend, solve_time, u_nominal,
        detail,
    )  # fmt: skip


def infeasible(
    qp: SafetyQP,
    *,
    active: ActiveSet,
    u_nominal: FloatArray,
    policy: InfeasiblePolicy,
    backend: str,
    solve_time: float,
    where: str | Callable[[], str],
) -> FilterResult:
    """The result of a QP that ``backend`` did not solve.

    Args:
        qp: the QP.
        active: its almost-active set (``active.value`` is h).
        u_nominal: the nominal input.
        policy: ``on_infeasible``.
        backend: the backend that found no solution.
        solve_time: time spent so far [s].
        where: the state, in words, for the error message (e.g. ``"x = [..], t = 0"``), or a
            function that gives it (called only when the error is raised).

    Raises:
        SolverError: if the QP has no barrier rows (it is always feasible then).
        InfeasibleError: if the QP is infeasible and ``policy`` is ``"raise"``.
    """
    if qp.G is None:
        raise SolverError(
            f"backend {backend!r} found no solution of a bound-constrained QP, "
            "which is always feasible",
            backend=backend,
            problem=qp.problem(),
        )
    if backend not in EXACT_BACKENDS:
        exact, exact_time = solve_certified(qp, "dense")
        solve_time += exact_time
        if exact is not None:
            _LOGGER.warning(
                "backend %r reported the safety QP infeasible but 'dense' solved it; "
                "returning the dense solution",
                backend,
            )
            return result(
                qp, exact, "optimal", active=active, u_nominal=u_nominal, backend="dense",
                solve_time=solve_time,
            )  # fmt: skip
    note = relative_degree_note(-qp.G, qp.h if qp.h is not None else 1.0)
    relaxed = solve_relaxed(qp.problem(), policy)
    relaxed_result = result(
        qp, relaxed.u, "relaxed", active=active, u_nominal=u_nominal,
        backend=RELAXATION_STAGE_TWO_BACKEND, solve_time=solve_time + relaxed.solve_time,
        slack=relaxed.slack, detail=note or "the safety QP is infeasible; least violation",
    )  # fmt: skip
    if policy == "raise":
        state = where() if callable(where) else where
        raise InfeasibleError(
            f"the safety QP is infeasible at {state} (h = {active.value:.6g}, {qp.rows} rows): "
            f"the least violation is {relaxed_result.residual:.6g}. "
            + (f"Cause: {note}. " if note else "")
            + "Use on_infeasible='relax' or 'brake' to get a relaxed command instead",
            problem=qp.problem(),
            h=active.value,
            result=replace(relaxed_result, status="infeasible"),
        )
    return relaxed_result


def conclude(
    qp: SafetyQP,
    u: FloatArray | None,
    *,
    active: ActiveSet,
    u_nominal: FloatArray,
    policy: InfeasiblePolicy,
    backend: str,
    solve_time: float,
    where: str | Callable[[], str],
    detail: Callable[[], str] | None = None,
) -> FilterResult:
    """The result of a solve stage's answer: :func:`infeasible` when ``u`` is None, else
    ``"optimal"`` (``"unconstrained"`` without rows) through :func:`result`.

    Args:
        qp: the QP.
        u: the accepted command, or None when the backend found none.
        active: the almost-active set (``active.value`` is h).
        u_nominal: the nominal input.
        policy: ``on_infeasible``.
        backend: the backend that produced ``u`` (or found nothing).
        solve_time: solver time [s].
        where: the state, in words, for an infeasibility message, or a function that gives
            it (formatting the state costs more than a solve, so the hot paths pass one).
        detail: gives the result's ``detail`` for a solved QP with rows (called only then).
    """
    if u is None:
        return infeasible(
            qp, active=active, u_nominal=u_nominal, policy=policy, backend=backend,
            solve_time=solve_time, where=where,
        )  # fmt: skip
    constrained = qp.G is not None
    return result(
        qp, u, "optimal" if constrained else "unconstrained", active=active,
        u_nominal=u_nominal, backend=backend, solve_time=solve_time,
        detail=detail() if detail is not None and constrained else "",
    )  # fmt: skip


def solve_certified(
    qp: SafetyQP, backend: str, direct: DirectSolver | None = None
) -> tuple[FloatArray | None, float]:
    """:func:`~hnbf.core.filtering.solve.solve`, where a command that fails the acceptance
    test is a QP without a solution when the relaxation proves it infeasible: its least
    violation (stage 1 of :func:`~hnbf.core.filtering.relaxation.solve_relaxed`) exceeds
    :data:`~hnbf.core.filtering.qp.ACCEPT_TOLERANCE` in some row. A method can miss an
    infeasibility that way: a row of negligible norm (a point at the NID point itself, where
    ∇h = 0 and h < 0) asks for a step of 10⁹⁰ m/s, after which rounding hides the rows it
    contradicts. The policy then concludes (:func:`infeasible`); a feasible QP's refused
    command is the method's failure and raises.

    Raises:
        SolverError: if the backend fails, or returns a refused command for a QP that the
            relaxation finds feasible.
    """
    start = _clock()
    try:
        return solve(qp, backend, direct)
    except SolverError:
        if not proven_infeasible(qp):
            raise
        return None, _clock() - start


def proven_infeasible(qp: SafetyQP) -> bool:
    """Whether the least violation of ``qp``'s rows (with its bounds hard) exceeds the
    acceptance tolerance in some row: no command satisfies them (False without rows)."""
    if qp.G is None:
        return False
    slack = solve_relaxed(qp.problem(), "relax").slack
    return bool(slack.shape[0]) and not float(np.max(slack)) <= ACCEPT_TOLERANCE


def solve_and_conclude(
    qp: SafetyQP,
    backend: str,
    direct: DirectSolver | None,
    *,
    active: ActiveSet,
    u_nominal: FloatArray,
    policy: InfeasiblePolicy,
    where: str | Callable[[], str],
) -> FilterResult:
    """One QP through the rest of the pipeline: the solve stage on ``backend``
    (:func:`~hnbf.core.filtering.solve.solve`, on the raw arrays with ``direct``), then
    :func:`conclude` (the arguments are its own).

    Raises:
        InfeasibleError: if the QP is infeasible and ``policy="raise"``.
        SolverError: if the backend fails or returns a command that violates the QP.
    """
    G = qp.G
    residual = math.nan
    if direct is not None and G is not None:  # solve's raw-array path, inlined
        start = _clock()
        solution = direct.solve(qp.q, G, qp.h, lb=qp.lb, ub=qp.ub)
        solve_time = _clock() - start
        u: FloatArray | None = None
        if solution.found and solution.x is not None:
            try:
                u, residual = qp.acceptance(solution.x, backend)
            except SolverError:  # refused: the relaxation decides (solve_certified)
                if not proven_infeasible(qp):
                    raise
    else:
        u, solve_time = solve_certified(qp, backend, direct)
        if u is not None and G is not None:
            residual = qp.residual(u)
    if u is not None and G is not None:  # conclude's "optimal" result, in one step
        return FilterResult.of(
            u, "optimal", active.value, active, residual, np.zeros(len(active)), backend,
            solve_time, u_nominal,
        )  # fmt: skip
    return conclude(
        qp, u, active=active, u_nominal=u_nominal, policy=policy, backend=backend,
        solve_time=solve_time, where=where,
    )  # fmt: skip


def stop_command(lower: FloatArray | None, upper: FloatArray | None, m: int) -> FloatArray:
    """The fail-safe command: u = 0 (a stop of a velocity-controlled robot), moved into the
    input bounds when they exclude it (the admissible input closest to a stop)."""
    u = np.zeros(m)
    if lower is not None:
        np.maximum(u, np.where(np.isfinite(lower), lower, 0.0), out=u)
    if upper is not None:
        np.minimum(u, np.where(np.isfinite(upper), upper, 0.0), out=u)
    return u


def fail_safe(
    status: Status,
    *,
    u_nominal: FloatArray,
    lower: FloatArray | None,
    upper: FloatArray | None,
    active: ActiveSet,
    detail: str,
) -> FilterResult:
    """The stop of a blind or stale sensor: ``u`` = :func:`stop_command`, never u_nom.

    Args:
        status: ``"blind"`` or ``"stale"``.
        u_nominal: the nominal input that was refused.
        lower: the lower input bounds, or None.
        upper: the upper input bounds, or None.
        active: what the filter knows of the rows (possibly empty; ``active.value`` is h).
        detail: why, in words.
    """
    return FilterResult(
        u=stop_command(lower, upper, u_nominal.shape[0]),
        status=status,
        h=active.value,
        active=active,
        residual=0.0,
        slack=np.zeros(len(active)),
        backend=FAIL_SAFE_BACKEND,
        solve_time=0.0,
        u_nominal=u_nominal,
        detail=detail,
    )


__all__ = [
    "FAIL_SAFE_BACKEND",
    "RELATIVE_DEGREE_TOLERANCE",
    "InfeasiblePolicy",
    "check_policy",
    "conclude",
    "fail_safe",
    "infeasible",
    "relative_degree_note",
    "result",
    "stop_command",
]
