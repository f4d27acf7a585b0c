"""The m = 2 kernel: Goldfarb–Idnani unrolled for two inputs (a unicycle's ``u = [v, ω]``).

The hot path of the LIDAR filter and of every two-input :class:`~hnbf.SafetyFilter`. The
``2 × 2`` factor ``J = L⁻ᵀQ`` and the triangular ``R`` of the working normals live in local
Python floats (numpy's per-call overhead, about 1 µs, dwarfs a ``2 × 2`` product); each
iteration makes one vectorised pass over the rows
(:func:`~hnbf.backends.dense._common.most_violated_row`) and checks the four bounds on
floats. The steps, constraint ids and tolerances are those of the general kernel,
:func:`~hnbf.backends.dense._general.goldfarb_idnani`.

The m = 3 kernel (``_m3``) has the same structure on ``3 × 3`` data; the two are kept as
separate unrolled copies on purpose, since a shared loop over ``m`` is what they exist to
avoid.
"""

from __future__ import annotations

import math

from hnbf._typing import FloatArray
from hnbf.backends.dense._common import (
    DEPENDENCE_EPS,
    FEASIBILITY_EPS,
    INF,
    DenseResult,
    found_result,
    infeasible_result,
    iteration_limit,
    most_violated_row,
)


def goldfarb_idnani_2d(
    J0: list[list[float]],
    q: list[float],
    G: FloatArray,
    h: FloatArray,
    lb: list[float],
    ub: list[float],
) -> DenseResult:
    """The general method unrolled for ``m = 2`` without equalities (the hot path).

    ``J = [[j00, j01], [j10, j11]]`` and the upper-triangular ``R = [[r00, r01], [0, r11]]``
    live in local floats; the working set holds at most two rows.
    """
    (j00, j01), (j10, j11) = J0
    q0, q1 = q
    w0 = j00 * q0 + j10 * q1
    w1 = j01 * q0 + j11 * q1
    x0 = -(j00 * w0 + j01 * w1)
    x1 = -(j10 * w0 + j11 * w1)
    lb0, lb1 = lb
    ub0, ub1 = ub
    k = G.shape[0]
    r00 = r01 = r11 = 0.0
    working: list[int] = []
    working_rows: list[tuple[float, float, float]] = []
    u: list[float] = []
    iq = 0
    iterations = 0
    max_iterations = 50 + 10 * (k + 4)
    eps = FEASIBILITY_EPS

    while True:
        # Step 1: the most violated constraint, one vectorised pass over the rows of G.
        p = -1
        worst = 0.0
        n0 = n1 = c0 = 0.0
        if k:
            i, value, row, h_i = most_violated_row(G, h, (x0, x1), working, eps)
            if i >= 0:
                p, worst, n0, n1, c0 = i, value, -row[0], -row[1], h_i
        if ub0 < INF:
            value = x0 - ub0
            if value > worst and value > eps * (1.0 + abs(ub0)) and k not in working:
                p, worst, n0, n1, c0 = k, value, -1.0, 0.0, ub0
        if ub1 < INF:
            value = x1 - ub1
            if value > worst and value > eps * (1.0 + abs(ub1)) and k + 1 not in working:
                p, worst, n0, n1, c0 = k + 1, value, 0.0, -1.0, ub1
        if lb0 > -INF:
            value = lb0 - x0
            if value > worst and value > eps * (1.0 + abs(lb0)) and k + 2 not in working:
                p, worst, n0, n1, c0 = k + 2, value, 1.0, 0.0, -lb0
        if lb1 > -INF:
            value = lb1 - x1
            if value > worst and value > eps * (1.0 + abs(lb1)) and k + 3 not in working:
                p, worst, n0, n1, c0 = k + 3, value, 0.0, 1.0, -lb1
        if p < 0:
            if iq:
                # Project onto the working set, δ = −J₁R⁻ᵀs, to remove the rounding drift
                # of the accumulated steps (the multipliers move by −R⁻¹R⁻ᵀs to match).
                m0, m1, c = working_rows[0]
                y0 = (m0 * x0 + m1 * x1 + c) / r00
                if iq == 1:
                    x0 -= j00 * y0
                    x1 -= j10 * y0
                    u[0] -= y0 / r00
                else:
                    m0, m1, c = working_rows[1]
                    y1 = (m0 * x0 + m1 * x1 + c - r01 * y0) / r11
                    x0 -= j00 * y0 + j01 * y1
                    x1 -= j10 * y0 + j11 * y1
                    w1 = y1 / r11
                    u[1] -= w1
                    u[0] -= (y0 - r01 * w1) / r00
            return found_result([x0, x1], iterations, working, u, k, 2, 0)

        slack = -worst
        u_plus = 0.0
        while True:
            # Step 2: move primal and dual until p holds or a working multiplier hits zero.
            iterations += 1
            if iterations > max_iterations:
                raise iteration_limit(iterations)
            d0 = j00 * n0 + j10 * n1
            d1 = j01 * n0 + j11 * n1
            partial = INF
            leaving = -1
            if iq == 0:
                z0 = j00 * d0 + j01 * d1
                z1 = j10 * d0 + j11 * d1
                outside = d0 * d0 + d1 * d1
            elif iq == 1:
                z0 = j01 * d1
                z1 = j11 * d1
                outside = d1 * d1
                rho0 = d0 / r00
                if rho0 > 0.0:
                    partial, leaving = u[0] / rho0, 0
            else:
                z0 = z1 = outside = 0.0
                rho1 = d1 / r11
                rho0 = (d0 - r01 * rho1) / r00
                if rho0 > 0.0:
                    partial, leaving = u[0] / rho0, 0
                if rho1 > 0.0 and u[1] / rho1 < partial:
                    partial, leaving = u[1] / rho1, 1
            dependent = outside <= DEPENDENCE_EPS * (d0 * d0 + d1 * d1)
            full = INF if dependent else -slack / outside
            t = full if full < partial else partial
            if t == INF:
                return infeasible_result(iterations, k, 2, 0)
            if iq:
                u[0] -= t * rho0
                if iq == 2:
                    u[1] -= t * rho1
            u_plus += t
            if not dependent:
                x0 += t * z0
                x1 += t * z1
                if full <= partial:
                    # Add p: rotate d onto J's first free column; d[:iq+1] is R's new column.
                    if iq == 0:
                        if d1 != 0.0:
                            hyp = math.hypot(d0, d1)
                            cos, sin = d0 / hyp, d1 / hyp
                            j00, j01 = cos * j00 + sin * j01, cos * j01 - sin * j00
                            j10, j11 = cos * j10 + sin * j11, cos * j11 - sin * j10
                            r00 = hyp
                        else:
                            r00 = d0
                        iq = 1
                    else:
                        r01, r11 = d0, d1
                        iq = 2
                    working.append(p)
                    working_rows.append((n0, n1, c0))
                    u.append(u_plus)
                    break
            # Drop the blocking row `leaving`, keeping R upper triangular.
            working.pop(leaving)
            working_rows.pop(leaving)
            u.pop(leaving)
            if iq == 2 and leaving == 0:
                if r11 != 0.0:
                    hyp = math.hypot(r01, r11)
                    cos, sin = r01 / hyp, r11 / hyp
                    j00, j01 = cos * j00 + sin * j01, cos * j01 - sin * j00
                    j10, j11 = cos * j10 + sin * j11, cos * j11 - sin * j10
                    r00 = hyp
                else:
                    r00 = r01
            iq -= 1
            if not dependent:
                slack = n0 * x0 + n1 * x1 + c0


__all__ = ["goldfarb_idnani_2d"]
