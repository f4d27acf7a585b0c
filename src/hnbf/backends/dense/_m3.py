"""The m = 3 kernel: Goldfarb–Idnani unrolled for three inputs.

Three inputs are a quadrotor's or an omnidirectional base's velocity command. As in the
m = 2 kernel (``_m2``), ``J`` (``3 × 3``) and the triangular ``R`` live in local Python
floats, each iteration makes one vectorised pass over the rows
(:func:`~hnbf.backends.dense._common.most_violated_row`), and the steps, ids and
tolerances are those of :func:`~hnbf.backends.dense._general.goldfarb_idnani`, whose
per-step list arithmetic costs several times more at this size.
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


def goldfarb_idnani_3d(
    J0: list[list[float]],
    q: list[float],
    G: FloatArray,
    h: FloatArray,
    lb: list[float],
    ub: list[float],
) -> DenseResult:
    """The general method unrolled for ``m = 3`` without equalities.

    Three inputs are a quadrotor's or an omnidirectional base's velocity command. ``J``
    (3 × 3) and the upper-triangular ``R`` live in local floats and the working set holds
    at most three rows; the steps, constraint ids and tolerances are those of the general
    kernel, whose per-step list arithmetic costs several times more at this size.
    """
    (j00, j01, j02), (j10, j11, j12), (j20, j21, j22) = J0
    q0, q1, q2 = q
    w0 = j00 * q0 + j10 * q1 + j20 * q2
    w1 = j01 * q0 + j11 * q1 + j21 * q2
    w2 = j02 * q0 + j12 * q1 + j22 * q2
    x0 = -(j00 * w0 + j01 * w1 + j02 * w2)
    x1 = -(j10 * w0 + j11 * w1 + j12 * w2)
    x2 = -(j20 * w0 + j21 * w1 + j22 * w2)
    k = G.shape[0]
    # Bound rows (id, j, c₀, n): u_j ≤ ub_j is n = −e_j, c₀ = ub_j; −u_j ≤ −lb_j is n = e_j,
    # c₀ = −lb_j (the ids of the general kernel).
    unit = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
    bounds = [(k + j, j, ub[j], (-unit[j][0], -unit[j][1], -unit[j][2]))
              for j in range(3) if ub[j] < INF]  # fmt: skip
    bounds += [(k + 3 + j, j, -lb[j], unit[j]) for j in range(3) if lb[j] > -INF]
    r00 = r01 = r02 = r11 = r12 = r22 = 0.0
    working: list[int] = []
    working_rows: list[tuple[float, float, float, float]] = []
    u: list[float] = []
    iq = 0
    iterations = 0
    max_iterations = 50 + 10 * (k + 6)
    eps = FEASIBILITY_EPS

    while True:
        # Step 1: the most violated constraint, one vectorised pass over the rows of G.
        p = -1
        worst = 0.0
        n0 = n1 = n2 = c0 = 0.0
        if k:
            i, value, row, h_i = most_violated_row(G, h, (x0, x1, x2), working, eps)
            if i >= 0:
                p, worst, n0, n1, n2, c0 = i, value, -row[0], -row[1], -row[2], h_i
        if bounds:
            point = (x0, x1, x2)
            for index, j, c, normal in bounds:
                value = -normal[j] * point[j] - c  # aᵀu − b with a = −n, b = c₀
                if value > worst and value > eps * (1.0 + abs(c)) and index not in working:
                    p, worst, c0 = index, value, c
                    n0, n1, n2 = normal
        if p < 0:
            if iq:
                # Project onto the working set, δ = −J₁R⁻ᵀs, to remove the rounding drift
                # of the accumulated steps (the multipliers move by −R⁻¹R⁻ᵀs to match).
                m0, m1, m2, c = working_rows[0]
                y0 = (m0 * x0 + m1 * x1 + m2 * x2 + c) / r00
                y1 = y2 = 0.0
                if iq >= 2:
                    m0, m1, m2, c = working_rows[1]
                    y1 = (m0 * x0 + m1 * x1 + m2 * x2 + c - r01 * y0) / r11
                if iq == 3:
                    m0, m1, m2, c = working_rows[2]
                    y2 = (m0 * x0 + m1 * x1 + m2 * x2 + c - r02 * y0 - r12 * y1) / r22
                x0 -= j00 * y0 + j01 * y1 + j02 * y2
                x1 -= j10 * y0 + j11 * y1 + j12 * y2
                x2 -= j20 * y0 + j21 * y1 + j22 * y2
                # v = R⁻¹y on the first iq entries.
                if iq == 1:
                    u[0] -= y0 / r00
                elif iq == 2:
                    v1 = y1 / r11
                    u[1] -= v1
                    u[0] -= (y0 - r01 * v1) / r00
                else:
                    v2 = y2 / r22
                    v1 = (y1 - r12 * v2) / r11
                    u[2] -= v2
                    u[1] -= v1
                    u[0] -= (y0 - r01 * v1 - r02 * v2) / r00
            return found_result([x0, x1, x2], iterations, working, u, k, 3, 0)

        slack = -worst
        u_plus = 0.0
        while True:
            # Step 2: move primal and dual until p holds or a working multiplier hits zero.
            iterations += 1
            if iterations > max_iterations:
                raise iteration_limit(iterations)
            d0 = j00 * n0 + j10 * n1 + j20 * n2
            d1 = j01 * n0 + j11 * n1 + j21 * n2
            d2 = j02 * n0 + j12 * n1 + j22 * n2
            # z = J[:, iq:] d[iq:] and the rates r = R⁻¹ d[:iq] of the working multipliers.
            rho0 = rho1 = rho2 = 0.0
            if iq == 0:
                z0 = j00 * d0 + j01 * d1 + j02 * d2
                z1 = j10 * d0 + j11 * d1 + j12 * d2
                z2 = j20 * d0 + j21 * d1 + j22 * d2
                outside = d0 * d0 + d1 * d1 + d2 * d2
            elif iq == 1:
                z0 = j01 * d1 + j02 * d2
                z1 = j11 * d1 + j12 * d2
                z2 = j21 * d1 + j22 * d2
                outside = d1 * d1 + d2 * d2
                rho0 = d0 / r00
            elif iq == 2:
                z0 = j02 * d2
                z1 = j12 * d2
                z2 = j22 * d2
                outside = d2 * d2
                rho1 = d1 / r11
                rho0 = (d0 - r01 * rho1) / r00
            else:
                z0 = z1 = z2 = outside = 0.0
                rho2 = d2 / r22
                rho1 = (d1 - r12 * rho2) / r11
                rho0 = (d0 - r01 * rho1 - r02 * rho2) / r00
            partial = INF
            leaving = -1
            if iq >= 1 and rho0 > 0.0:
                partial, leaving = u[0] / rho0, 0
            if iq >= 2 and rho1 > 0.0 and u[1] / rho1 < partial:
                partial, leaving = u[1] / rho1, 1
            if iq == 3 and rho2 > 0.0 and u[2] / rho2 < partial:
                partial, leaving = u[2] / rho2, 2
            dependent = outside <= DEPENDENCE_EPS * (d0 * d0 + d1 * d1 + d2 * d2)
            full = INF if dependent else -slack / outside
            t = full if full < partial else partial
            if t == INF:
                return infeasible_result(iterations, k, 3, 0)
            if iq >= 1:
                u[0] -= t * rho0
                if iq >= 2:
                    u[1] -= t * rho1
                    if iq == 3:
                        u[2] -= t * rho2
            u_plus += t
            if not dependent:
                x0 += t * z0
                x1 += t * z1
                x2 += t * z2
                if full <= partial:
                    # Add p: rotate d[iq:] onto d[iq] by Givens rotations of J's columns
                    # (last pair first); d[:iq+1] is then R's new column.
                    if iq <= 1 and d2 != 0.0:
                        hyp = math.hypot(d1, d2)
                        cos, sin = d1 / hyp, d2 / hyp
                        j01, j02 = cos * j01 + sin * j02, cos * j02 - sin * j01
                        j11, j12 = cos * j11 + sin * j12, cos * j12 - sin * j11
                        j21, j22 = cos * j21 + sin * j22, cos * j22 - sin * j21
                        d1 = hyp
                    if iq == 0:
                        if d1 != 0.0:
                            hyp = math.hypot(d0, d1)
                            cos, sin = d0 / hyp, d1 / hyp
                            j00, j01 = cos * j00 + sin * j01, cos * j01 - sin * j00
                            j10, j11 = cos * j10 + sin * j11, cos * j11 - sin * j10
                            j20, j21 = cos * j20 + sin * j21, cos * j21 - sin * j20
                            d0 = hyp
                        r00 = d0
                    elif iq == 1:
                        r01, r11 = d0, d1
                    else:
                        r02, r12, r22 = d0, d1, d2
                    iq += 1
                    working.append(p)
                    working_rows.append((n0, n1, n2, c0))
                    u.append(u_plus)
                    break
            # Drop the blocking row `leaving`: delete its column of R; Givens rotations of
            # R's rows (the same on J's columns) make the upper Hessenberg rest triangular.
            working.pop(leaving)
            working_rows.pop(leaving)
            u.pop(leaving)
            if leaving == 0 and iq == 2:
                # R's column is now (r01, r11): rotate rows 0, 1.
                if r11 != 0.0:
                    hyp = math.hypot(r01, r11)
                    cos, sin = r01 / hyp, r11 / hyp
                    j00, j01 = cos * j00 + sin * j01, cos * j01 - sin * j00
                    j10, j11 = cos * j10 + sin * j11, cos * j11 - sin * j10
                    j20, j21 = cos * j20 + sin * j21, cos * j21 - sin * j20
                    r00 = hyp
                else:
                    r00 = r01
            elif leaving == 0 and iq == 3:
                # Columns (r01, r11, 0) and (r02, r12, r22): rotate rows 0, 1, then rows 1, 2.
                if r11 != 0.0:
                    hyp = math.hypot(r01, r11)
                    cos, sin = r01 / hyp, r11 / hyp
                    j00, j01 = cos * j00 + sin * j01, cos * j01 - sin * j00
                    j10, j11 = cos * j10 + sin * j11, cos * j11 - sin * j10
                    j20, j21 = cos * j20 + sin * j21, cos * j21 - sin * j20
                    r00, r01, r11 = hyp, cos * r02 + sin * r12, cos * r12 - sin * r02
                else:
                    r00, r01, r11 = r01, r02, r12
                if r22 != 0.0:
                    hyp = math.hypot(r11, r22)
                    cos, sin = r11 / hyp, r22 / hyp
                    j01, j02 = cos * j01 + sin * j02, cos * j02 - sin * j01
                    j11, j12 = cos * j11 + sin * j12, cos * j12 - sin * j11
                    j21, j22 = cos * j21 + sin * j22, cos * j22 - sin * j21
                    r11 = hyp
            elif leaving == 1 and iq == 3:
                # Columns (r00, 0, 0) and (r02, r12, r22): rotate rows 1, 2.
                r01 = r02
                if r22 != 0.0:
                    hyp = math.hypot(r12, r22)
                    cos, sin = r12 / hyp, r22 / hyp
                    j01, j02 = cos * j01 + sin * j02, cos * j02 - sin * j01
                    j11, j12 = cos * j11 + sin * j12, cos * j12 - sin * j11
                    j21, j22 = cos * j21 + sin * j22, cos * j22 - sin * j21
                    r11 = hyp
                else:
                    r11 = r12
            # Dropping the last column leaves the leading block of R as it is.
            iq -= 1
            if not dependent:
                slack = n0 * x0 + n1 * x1 + n2 * x2 + c0


__all__ = ["goldfarb_idnani_3d"]
