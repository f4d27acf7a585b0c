"""The m = 1 kernel: the one-input QP in closed form (no iteration).

.. math::

    u^* = \\operatorname{clip}\\bigl(-q/p,\\; \\ell,\\; \\upsilon\\bigr),\\qquad
    \\ell = \\max\\bigl(lb, \\max_{g_i < 0} h_i/g_i\\bigr),\\quad
    \\upsilon = \\min\\bigl(ub, \\min_{g_i > 0} h_i/g_i\\bigr).

:class:`~hnbf.backends.dense.DenseQP` uses it for up to
:data:`~hnbf.backends.dense.api.INTERVAL_ROWS` rows without equalities; more rows go to the
general kernel, whose vectorised passes win there.
"""

from __future__ import annotations

from hnbf._typing import FloatArray
from hnbf.backends.dense._common import (
    FEASIBILITY_EPS,
    INF,
    DenseResult,
    bad_h,
    found_result,
    infeasible_result,
)


def interval_1d(
    J0: list[list[float]],
    q: list[float],
    G: FloatArray,
    h: FloatArray,
    lb: list[float],
    ub: list[float],
) -> DenseResult:
    """The m = 1 QP in closed form: u* = clip(−q/p, lower, upper), for up to 64 rows.

    One input (a cruise controller's acceleration) leaves the rows g_i u ≤ h_i an interval:
    lower = max(lb, max_{g_i<0} h_i/g_i) and upper = min(ub, min_{g_i>0} h_i/g_i). The
    minimiser of ½pu² + qu over it is the clipped free minimiser; the bound that clips it
    holds the multiplier −(pu + q)/g_i (or ∓(pu + q) for ub, lb). The answer is checked with
    the iteration's row tolerance, which also decides rows with g_i = 0 and an empty interval
    (infeasible). Ids and multipliers are those of
    :func:`~hnbf.backends.dense._general.goldfarb_idnani`.
    """
    k = G.shape[0]
    p = 1.0 / J0[0][0] ** 2
    free = -q[0] / p
    lower, upper = lb[0], ub[0]
    lower_id, upper_id = k + 1, k
    if k:
        # Python floats: a one-input filter has a handful of rows.
        for i, (g_i, h_i) in enumerate(zip(G[:, 0].tolist(), h.tolist(), strict=True)):
            if not h_i > -INF:  # NaN or −inf: a row that can never hold
                raise bad_h(h_i)
            if g_i > 0.0 and h_i / g_i < upper:
                upper, upper_id = h_i / g_i, i
            elif g_i < 0.0 and h_i / g_i > lower:
                lower, lower_id = h_i / g_i, i
    u = min(max(free, lower), upper)
    eps = FEASIBILITY_EPS
    for g_i, h_i in zip(G[:, 0].tolist(), h.tolist(), strict=True):
        if g_i * u - h_i > eps * (1.0 + abs(h_i) + abs(g_i * u)):
            return infeasible_result(1, k, 1, 0)
    if u - ub[0] > eps * (1.0 + abs(ub[0])) or lb[0] - u > eps * (1.0 + abs(lb[0])):
        return infeasible_result(1, k, 1, 0)
    gradient = p * u + q[0]
    if u == upper and free > upper:
        multiplier = -gradient / float(G[upper_id, 0]) if upper_id < k else -gradient
        return found_result([u], 1, [upper_id], [multiplier], k, 1, 0)
    if u == lower and free < lower:
        multiplier = -gradient / float(G[lower_id, 0]) if lower_id < k else gradient
        return found_result([u], 1, [lower_id], [multiplier], k, 1, 0)
    return found_result([u], 0, [], [], k, 1, 0)


__all__ = ["interval_1d"]
