"""The general kernel: the Goldfarb–Idnani dual active-set method for any ``m``.

It serves inputs of other dimensions, every problem with equalities ``Ax = b``, and
one-input problems with more rows than the closed form handles. With ``P = LLᵀ`` and the
QR factorisation ``L⁻¹N = QR`` of the working normals ``N``, it keeps ``J = L⁻ᵀQ`` and
``R`` as lists of floats and, from the unconstrained minimum ``x = −P⁻¹q = −JJᵀq``, adds
the most violated constraint ``nᵀx + c₀ ≥ 0`` at a time:

.. math::

    d = J^\\top n,\\quad z = J_2 d_2 \\;(\\text{primal step}),\\quad
    r = R^{-1} d_1 \\;(\\text{dual step}),\\quad
    t = \\min\\Bigl(\\frac{-(n^\\top x + c_0)}{\\lVert d_2 \\rVert^2},\\;
        \\min_{r_j > 0} \\frac{u_j}{r_j}\\Bigr),

where ``J = [J₁ J₂]`` and ``d = [d₁; d₂]`` split at the size of the working set. A full
step adds the row (a Givens rotation of ``J``'s columns appends ``d₁`` and ``‖d₂‖`` to
``R``); a partial step drops the blocking row (Givens rotations restore ``R``'s triangle).
``t = ∞`` certifies infeasibility. The unrolled kernels (``_m2``, ``_m3``) take the same
steps on the same ids.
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


def goldfarb_idnani(
    J0: list[list[float]],
    q: list[float],
    G: FloatArray,
    h: FloatArray,
    A: FloatArray,
    b: FloatArray,
    lb: list[float],
    ub: list[float],
) -> DenseResult:
    """The Goldfarb–Idnani iteration on checked data, any ``m`` (see :mod:`hnbf.backends.dense`).

    Constraint ids: ``0 ≤ c < k`` is row ``c`` of ``G``; ``k + j`` is ``x_j ≤ ub_j``;
    ``k + m + j`` is ``−x_j ≤ −lb_j``; ``−1 − i`` is equality ``i``. Each constraint
    ``aᵀx ≤ β`` is handled as ``nᵀx + c₀ ≥ 0`` with ``n = −a``, ``c₀ = β``, which makes
    the multipliers those of ``Px + q + Σ λ a = 0``.
    """
    m = len(q)
    k = G.shape[0]
    n_eq = A.shape[0]
    rng = range(m)
    J = [row[:] for row in J0]
    # Unconstrained minimum x = −P⁻¹q = −J Jᵀ q.
    w = [sum([J[i][j] * q[i] for i in rng]) for j in rng]
    x = [-sum([J[i][j] * w[j] for j in rng]) for i in rng]

    R = [[0.0] * m for _ in rng]
    working: list[int] = []
    u: list[float] = []
    iq = 0
    iterations = 0
    max_iterations = 50 + 10 * (k + 2 * m + n_eq)
    eps = FEASIBILITY_EPS

    def normal(c: int) -> tuple[list[float], float]:
        if c < 0:
            return [-value for value in A[-1 - c].tolist()], float(b[-1 - c])
        if c < k:
            return [-value for value in G[c].tolist()], float(h[c])
        if c < k + m:
            return [-1.0 if i == c - k else 0.0 for i in rng], ub[c - k]
        return [1.0 if i == c - k - m else 0.0 for i in rng], -lb[c - k - m]

    def row_tolerance(n: list[float], c0: float) -> float:
        return eps * (1.0 + abs(c0) + sum([abs(n[j] * x[j]) for j in rng]))

    def most_violated() -> tuple[int, float]:
        """Return ``(id, violation)`` of the worst row outside the working set, or -1."""
        held = set(working)
        p, worst = -1, 0.0
        if k:
            i, value, _, _ = most_violated_row(G, h, x, working, eps)
            if i >= 0:
                p, worst = i, value
        for j in rng:
            value = x[j] - ub[j]
            if value > worst and k + j not in held and value > eps * (1.0 + abs(ub[j])):
                p, worst = k + j, value
            value = lb[j] - x[j]
            if value > worst and k + m + j not in held and value > eps * (1.0 + abs(lb[j])):
                p, worst = k + m + j, value
        return p, worst

    def step_directions(
        n: list[float],
    ) -> tuple[list[float], list[float], list[float], float, float]:
        # d = Jᵀn; z = J[:, iq:] d[iq:] (primal direction in the working set's null space);
        # r = R⁻¹ d[:iq] (rate at which the working multipliers decrease).
        d = [sum([J[i][j] * n[i] for i in rng]) for j in rng]
        z = [sum([J[i][j] * d[j] for j in range(iq, m)]) for i in rng]
        r = [0.0] * iq
        for i in range(iq - 1, -1, -1):
            acc = d[i]
            row = R[i]
            for j in range(i + 1, iq):
                acc -= row[j] * r[j]
            r[i] = acc / row[i]
        outside = sum([d[j] * d[j] for j in range(iq, m)])
        total = sum([value * value for value in d])
        return d, z, r, outside, total

    def add(d: list[float]) -> None:
        nonlocal iq
        # Rotate d[iq:] onto its first entry (columns iq.. of J); d[:iq+1] is R's new column.
        for j in range(m - 1, iq, -1):
            a, c = d[j - 1], d[j]
            if c == 0.0:
                continue
            hyp = math.hypot(a, c)
            cos, sin = a / hyp, c / hyp
            d[j - 1], d[j] = hyp, 0.0
            for row in J:
                left, right = row[j - 1], row[j]
                row[j - 1] = cos * left + sin * right
                row[j] = cos * right - sin * left
        for i in range(iq + 1):
            R[i][iq] = d[i]
        iq += 1

    def drop(position: int) -> None:
        nonlocal iq
        working.pop(position)
        u.pop(position)
        for row in R[:iq]:
            del row[position]
            row.append(0.0)
        iq -= 1
        # R is upper Hessenberg from `position` on; Givens rotations on its rows (and the
        # same rotations on J's columns) make it triangular again.
        for j in range(position, iq):
            a, c = R[j][j], R[j + 1][j]
            if c == 0.0:
                continue
            hyp = math.hypot(a, c)
            cos, sin = a / hyp, c / hyp
            top, bottom = R[j], R[j + 1]
            for col in range(j, iq):
                left, right = top[col], bottom[col]
                top[col] = cos * left + sin * right
                bottom[col] = cos * right - sin * left
            bottom[j] = 0.0
            for row in J:
                left, right = row[j], row[j + 1]
                row[j] = cos * left + sin * right
                row[j + 1] = cos * right - sin * left

    def project_onto_working_set() -> None:
        # δ = −J₁R⁻ᵀs removes the rounding drift of the accumulated steps from the rows
        # held at equality; the multipliers move by −R⁻¹R⁻ᵀs to keep stationarity.
        y = [0.0] * iq
        for i in range(iq):
            n, c0 = normal(working[i])
            acc = sum([n[j] * x[j] for j in rng]) + c0
            for j in range(i):
                acc -= R[j][i] * y[j]
            y[i] = acc / R[i][i]
        for i in rng:
            x[i] -= sum([J[i][j] * y[j] for j in range(iq)])
        for i in range(iq - 1, -1, -1):
            acc = y[i]
            for j in range(i + 1, iq):
                acc -= R[i][j] * y[j]
            y[i] = acc / R[i][i]
            u[i] -= y[i]

    # Equalities first: full steps of either sign, never dropped afterwards.
    n_working_eq = 0
    for i in range(n_eq):
        iterations += 1
        n, c0 = normal(-1 - i)
        d, z, r, outside, total = step_directions(n)
        slack = sum([n[j] * x[j] for j in rng]) + c0
        if outside <= DEPENDENCE_EPS * total:
            if abs(slack) <= row_tolerance(n, c0):
                continue  # redundant: implied by the equalities already held
            return infeasible_result(iterations, k, m, n_eq)
        t = -slack / outside
        for j in rng:
            x[j] += t * z[j]
        for j in range(iq):
            u[j] -= t * r[j]
        add(d)
        working.append(-1 - i)
        u.append(t)
        n_working_eq += 1

    while True:
        p, worst = most_violated()
        if p < 0:
            project_onto_working_set()
            return found_result(x, iterations, working, u, k, m, n_eq)
        n, c0 = normal(p)
        slack = -worst
        u_plus = 0.0
        while True:
            # Step 2: move primal and dual until p holds or a working multiplier hits zero.
            iterations += 1
            if iterations > max_iterations:
                raise iteration_limit(iterations)
            d, z, r, outside, total = step_directions(n)
            partial, leaving = INF, -1
            for j in range(n_working_eq, iq):
                if r[j] > 0.0 and u[j] / r[j] < partial:
                    partial, leaving = u[j] / r[j], j
            dependent = outside <= DEPENDENCE_EPS * total
            full = INF if dependent else -slack / outside
            t = min(partial, full)
            if t == INF:
                return infeasible_result(iterations, k, m, n_eq)
            for j in range(iq):
                u[j] -= t * r[j]
            u_plus += t
            if not dependent:
                for j in rng:
                    x[j] += t * z[j]
                if full <= partial:
                    add(d)
                    working.append(p)
                    u.append(u_plus)
                    break
            drop(leaving)
            slack = sum([n[j] * x[j] for j in rng]) + c0


__all__ = ["goldfarb_idnani"]
