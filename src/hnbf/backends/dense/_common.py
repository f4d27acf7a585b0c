"""What every kernel of the dense solver shares: tolerances, the result, the row scan.

The kernels (``_m1``, ``_m2``, ``_m3``, ``_general``) import these names into their module
globals, so a call in the loop costs one global lookup, as it did when they all lived in
one module.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from hnbf._typing import FloatArray
from hnbf.errors import InvalidParameterError, SolverError

if TYPE_CHECKING:
    from collections.abc import Sequence

NAME = "dense"
"""hnbf's name for the backend (in error messages and ``SolverError.backend``)."""

FEASIBILITY_EPS = 1e-13
"""Relative violation below which a row counts as satisfied inside the iteration.

The most violated row ``i`` stops the iteration when
``G_i u − h_i ≤ FEASIBILITY_EPS · (1 + |h_i| + Σ_j |G_ij u_j|)``: a few hundred times the
rounding error of evaluating the row, so rounding noise never triggers a step, and the
optimum is exact to ~1e-13 relative to the row's scale.
"""

DEPENDENCE_EPS = 1e-20
"""A new normal counts as linearly dependent on the working set when the squared norm of
its component outside the working set, in the ``L⁻¹`` metric, is below this fraction of
its squared norm (an angle below 1e-10 rad)."""

INF = math.inf
"""``math.inf`` as a module global: the kernels compare against it on every step."""


class DenseResult(NamedTuple):
    """Outcome of the dense Goldfarb–Idnani solve.

    Attributes:
        x: the minimiser ``u*``, or None if the QP is infeasible.
        found: True if ``x`` is the optimum, False if the QP is infeasible.
        iterations: primal and dual steps taken.
        active: indices of the rows of ``G`` in the final working set (held at equality),
            sorted. Active bounds show in ``bound_multipliers``.
        multipliers: Lagrange multipliers ``λ ≥ 0`` of the rows of ``G`` (length ``k``,
            zero outside the working set), with
            ``P x + q + Gᵀλ + Aᵀν + z_box = 0``.
        bound_multipliers: ``z_box`` (length ``m``): positive where ``x_j = ub_j`` is
            active, negative where ``x_j = lb_j`` is active, zero otherwise (the sign
            convention of ``qpsolvers.Solution.z_box``).
        equality_multipliers: ``ν`` for the rows of ``A`` (any sign).
    """

    x: FloatArray | None
    found: bool
    iterations: int
    active: tuple[int, ...]
    multipliers: FloatArray
    bound_multipliers: FloatArray
    equality_multipliers: FloatArray


def bad_h(value: float) -> InvalidParameterError:
    """The error for an entry of ``h`` that is NaN or ``−inf`` (a row that can never hold)."""
    return InvalidParameterError(
        f"h: got an entry {value} (a row that can never hold), expected finite values or +inf"
    )


def iteration_limit(iterations: int) -> SolverError:
    """The error for a run past the iteration limit (only degenerate data reach it)."""
    return SolverError(
        f"dense: got {iterations} active-set iterations, expected far fewer; the QP data "
        "are numerically degenerate (near-duplicate rows or a nearly singular P); scale "
        "or deduplicate the rows",
        backend=NAME,
    )


def infeasible_result(iterations: int, k: int, m: int, n_eq: int) -> DenseResult:
    """The :class:`DenseResult` of an infeasible QP: no ``x``, zero multipliers."""
    return DenseResult(None, False, iterations, (), np.zeros(k), np.zeros(m), np.zeros(n_eq))


def found_result(
    x: list[float],
    iterations: int,
    working: list[int],
    u: list[float],
    k: int,
    m: int,
    n_eq: int,
) -> DenseResult:
    """Pack the final working set and multipliers into a found :class:`DenseResult`.

    Constraint ids are those of :func:`~hnbf.backends.dense._general.goldfarb_idnani`:
    ``0 ≤ c < k`` a row of ``G``, ``k + j`` the bound ``x_j ≤ ub_j``, ``k + m + j`` the
    bound ``x_j ≥ lb_j`` (its multiplier reported negated in ``z_box``), ``−1 − i``
    equality ``i``. Multipliers of inequalities are clipped at zero.
    """
    multipliers = np.zeros(k)
    bound_multipliers = np.zeros(m)
    equality_multipliers = np.zeros(n_eq)
    active: list[int] = []
    for c, value in zip(working, u, strict=True):
        if c < 0:
            equality_multipliers[-1 - c] = value
        elif c < k:
            multipliers[c] = value if value > 0.0 else 0.0
            active.append(c)
        elif c < k + m:
            bound_multipliers[c - k] = value if value > 0.0 else 0.0
        else:
            bound_multipliers[c - k - m] = -value if value > 0.0 else 0.0
    active.sort()
    return DenseResult(
        np.array(x),
        True,
        iterations,
        tuple(active),
        multipliers,
        bound_multipliers,
        equality_multipliers,
    )


def most_violated_row(
    G: FloatArray, h: FloatArray, point: Sequence[float], working: list[int], eps: float
) -> tuple[int, float, list[float], float]:
    """The row of ``G u ≤ h`` outside the working set that ``u`` violates most.

    Returns ``(i, G_i u − h_i, G_i, h_i)``, or ``i = −1`` when the worst row holds within
    ``eps (1 + |h_i| + Σ_j |G_ij u_j|)``. One vectorised pass over the rows; the rows held
    at equality are masked only when rounding makes one of them the largest.

    Raises:
        InvalidParameterError: if ``h`` holds NaN or −inf (a row that can never hold).
    """
    violations = G.dot(point)
    violations -= h
    i = int(violations.argmax())
    value = float(violations[i])
    if not value < INF:  # NaN or +inf: argmax always surfaces them
        raise bad_h(float(h[i]))
    while value > 0.0:
        row: list[float] = G[i].tolist()
        h_i = float(h[i])
        scale = 1.0 + abs(h_i) + sum([abs(g * x) for g, x in zip(row, point, strict=True)])
        if value <= eps * scale:
            break
        if i not in working:
            return i, value, row, h_i
        # Rounding noise on a row held at equality: look past the working set.
        violations[[c for c in working if 0 <= c < G.shape[0]]] = -INF
        i = int(violations.argmax())
        value = float(violations[i])
    return -1, 0.0, [], 0.0


__all__ = [
    "DEPENDENCE_EPS",
    "FEASIBILITY_EPS",
    "INF",
    "NAME",
    "DenseResult",
    "bad_h",
    "found_result",
    "infeasible_result",
    "iteration_limit",
    "most_violated_row",
]
