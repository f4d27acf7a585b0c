"""The planar stage: a two-input QP that a front end hands over in the planar method's form.

In the variable w = G(u − u_nom) QP (14) reads min ‖w‖² s.t. n_iᵀw ≤ c_i with n_i = Tᵀq_i
(and the bound rows a1 w1 + a2 w2 ≤ b), and the exact closed-form method of
:mod:`hnbf.backends.planar` solves it. :func:`solve_rows` runs the whole tail of the pipeline
on such rows in one call: the planar solve, the one acceptance test (the method's own
residual, else :meth:`~hnbf.core.filtering.SafetyQP.accept`), and where the method gives up
(degenerate or infeasible rows, or a refused command) the exact dense method with the policy
stage (:func:`~hnbf.core.filtering.policy.conclude`). A front end builds rows and hands over
one QP; it never calls a solver.

A front end's compiled step reaches the compiled planar method through here too
(:func:`compiled_rows_kernel`), and :func:`accepted` is the result of a command such a step
solved.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, Any

import numpy as np

from hnbf.backends.planar import solve_planar
from hnbf.core.filtering.policy import conclude, result, solve_certified
from hnbf.core.filtering.qp import accepts_reported
from hnbf.core.filtering.result import FilterResult
from hnbf.core.filtering.solve import PLANAR
from hnbf.errors import SolverError

if TYPE_CHECKING:
    from collections.abc import Callable

    from hnbf._typing import FloatArray
    from hnbf.core.barriers import ActiveSet
    from hnbf.core.filtering.qp import SafetyQP
    from hnbf.core.filtering.relaxation import InfeasiblePolicy
    from hnbf.core.filtering.solve import DirectSolver

__all__ = ["accepted", "compiled_rows_kernel", "ratio_screen", "solve_rows"]

_clock = time.perf_counter


def compiled_rows_kernel() -> Any:
    """The compiled planar method on raw rows (:func:`hnbf.backends.planar_jit.solve_planar_rows`,
    the same steps as :func:`solve_rows`' bit for bit), for the compiled steps of front ends;
    None without numba. Import it only when :func:`hnbf._jit.enabled`."""
    from hnbf.backends.planar_jit import planar_rows

    return planar_rows()


def ratio_screen() -> Any:
    """The compiled screen of the planar method's scans
    (:func:`hnbf.backends.planar_jit.ratio_may_exceed`), for the same scans in front ends'
    compiled steps. Import it only when :func:`hnbf._jit.enabled`."""
    from hnbf.backends.planar_jit import _ratio_may_exceed

    return _ratio_may_exceed


def accepted(
    command: FloatArray,
    residual: float | None,
    *,
    active: ActiveSet,
    u_nominal: FloatArray,
    solve_time: float,
    constrained: bool = True,
) -> FilterResult | None:
    """The result of a command of the planar method whose residual it measured (``residual``,
    the largest violation of QP (14) in its own units), or None when the acceptance test
    (:func:`~hnbf.core.filtering.qp.accepts_reported`) refuses it.

    Args:
        command: u = (u_1, u_2).
        residual: the method's largest violation, or None when it did not measure one.
        active: the almost-active set (``active.value`` is h).
        u_nominal: the nominal input.
        solve_time: the solve's time [s].
        constrained: whether the QP had rows (status ``"optimal"``, else ``"unconstrained"``).
    """
    if residual is None or not accepts_reported(command, residual):
        return None
    # policy.result with the reported residual, in one step (a control step's bookkeeping).
    return FilterResult.of(
        command, "optimal" if constrained else "unconstrained", active.value, active,
        residual, np.zeros(len(active)), PLANAR, solve_time, u_nominal,
    )  # fmt: skip


def solve_rows(
    qx: FloatArray,
    qy: FloatArray,
    c: FloatArray,
    T: tuple[float, float, float, float],
    inverse_weight: tuple[float, float, float, float],
    extra: list[tuple[float, float, float]],
    scales: tuple[float, float],
    first: int,
    norms: FloatArray | None,
    qp: Callable[[], SafetyQP],
    dense: DirectSolver | None,
    *,
    active: ActiveSet,
    u_nominal: FloatArray,
    policy: InfeasiblePolicy,
    where: str | Callable[[], str],
) -> FilterResult:
    """Solve a two-input QP handed over in the planar form and conclude it.

    The rows are n_iᵀw ≤ c_i with n_i = Tᵀ(qx_i, qy_i) and the ``extra`` rows (a1, a2, b),
    in w = G(u − u_nom) with u = u_nom + G⁻¹w (:func:`hnbf.backends.planar.solve_planar`).
    The command passes the acceptance test on the method's own residual, else
    :meth:`SafetyQP.accept` on ``qp()``; where the method gives up or its command is refused,
    the exact dense method solves ``qp()`` and the policy stage concludes.

    Args:
        qx, qy: q_i of the rows, (k,) each.
        c: the slack c_i of row i at w = 0 (u = u_nom), (k,).
        T: (T11, T12, T21, T22), row-major.
        inverse_weight: G⁻¹ (g11, g12, g21, g22), row-major.
        extra: the bound rows (a1, a2, b) in w.
        scales: (c_scale, n_scale), the scales of the method's tolerances.
        first: a violated row at w = 0 to start from, or −1.
        norms: values proportional to ‖n_i‖ (the farthest row first), or None.
        qp: builds the same QP as a :class:`~hnbf.core.filtering.SafetyQP` (called only when
            the method's answer needs the full check or the dense method).
        dense: the dense method's raw-array solver
            (:func:`~hnbf.core.filtering.solve.direct_solver`).
        active: the almost-active set (``active.value`` is h).
        u_nominal: u_nom = (u_1, u_2).
        policy: ``on_infeasible``.
        where: the state in words for an infeasibility message, or a function that gives it.

    Raises:
        InfeasibleError: if the QP is infeasible and ``policy="raise"``.
        SolverError: if the dense method fails.
    """
    start = _clock()
    solution = solve_planar(qx, qy, c, T, extra, scales[0], scales[1], first, norms)
    solve_time = _clock() - start
    if solution is not None:
        g11, g12, g21, g22 = inverse_weight
        w1, w2 = solution.w1, solution.w2
        v, omega = u_nominal.tolist()
        command = np.array((v + g11 * w1 + g12 * w2, omega + g21 * w1 + g22 * w2))
        found = accepted(
            command, solution.residual, active=active, u_nominal=u_nominal,
            solve_time=solve_time, constrained=qx.shape[0] > 0,
        )  # fmt: skip
        if found is not None:
            return found
        checked = qp()
        try:
            command = checked.accept(command, PLANAR)
        except SolverError:
            # Its one tolerance for rows of very different scales (α(h_i) near the float
            # limit beside the bounds) let the method stop early: the dense method decides.
            pass
        else:
            return result(
                None, command, "optimal" if qx.shape[0] else "unconstrained", active=active,
                u_nominal=u_nominal, backend=PLANAR, solve_time=solve_time,
                residual=checked.residual(command),
            )  # fmt: skip
    # Degenerate, infeasible or refused: the general exact method decides.
    exact = qp()
    u, dense_time = solve_certified(exact, "dense", dense)
    return conclude(
        exact, u, active=active, u_nominal=u_nominal, policy=policy, backend="dense",
        solve_time=solve_time + dense_time, where=where,
    )  # fmt: skip
