"""The planar method for B two-input QPs at once: :func:`solve_rows`, in lockstep.

Robot b's QP is min ‖G(u − u_nom,b)‖² s.t. its rows a_iᵀu ≥ −α_i and lb ≤ u ≤ ub, the form
of QP (14) (Alg. 2) and of each robot's QP in the fleet filter. The dual active-set method of
:func:`hnbf.backends.planar.solve_planar` (Goldfarb–Idnani in the plane, every working set of
at most two rows) runs on all of them at once, each step a handful of (B, k) array
operations, with the same tolerances; every answer passes the acceptance test
(:data:`hnbf.backends._check.CONSTRAINT_TOLERANCE`, the pipeline's
:data:`~hnbf.core.filtering.qp.ACCEPT_TOLERANCE`). A robot it does not solve (an infeasible
or degenerate QP, more than :data:`MAX_BATCH_ITERATIONS` steps) is reported, for the exact
single solver to decide. Front ends reach it through the pipeline,
:func:`hnbf.core.filtering.solve.solve_planar_batch`.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from hnbf._typing import FloatArray
from hnbf.backends._check import CONSTRAINT_TOLERANCE
from hnbf.backends.planar import FEASIBILITY_EPS, MULTIPLIER_EPS, PARALLEL_EPS

__all__ = ["MAX_BATCH_ITERATIONS", "MIN_VERTEX_SINE", "solve_rows"]

IntArray = np.ndarray[Any, np.dtype[np.intp]]
BoolArray = np.ndarray[Any, np.dtype[np.bool_]]

MAX_BATCH_ITERATIONS = 24
"""Steps of the lockstep dual method before a robot is handed to the exact single solver
(the planar method needs 1–3 steps on LIDAR rows; every step adds one row)."""


MIN_VERTEX_SINE = 1e-3
"""Smallest |sin| of the angle between the two active rows of a batched answer; below it the
vertex's rounding error (about 1/sin ulps) could exceed 1e-12 of the command, and the robot
goes to the single filter, whose answer it then is."""


def solve_rows(
    a1: FloatArray,
    a2: FloatArray,
    alpha: FloatArray,
    nominal: FloatArray,
    inverse_weight: FloatArray,
    lower: FloatArray | None,
    upper: FloatArray | None,
    slack: FloatArray | None = None,
) -> tuple[FloatArray, BoolArray]:
    """Solve B two-input QPs min ‖G(u − u_nom,b)‖² s.t. rows and bounds, exactly, in lockstep.

    Robot b's QP has the rows a1[b, i] u_1 + a2[b, i] u_2 ≥ −alpha[b, i] (alpha = +inf marks
    a padding row) and lb ≤ u ≤ ub. In w = G(u − u_nom) it reads min ‖w‖² s.t. n_iᵀw ≤ c_i
    with n_i = −G⁻ᵀ a_i, c_i = alpha_i + a_iᵀu_nom, and the bound rows ±(G⁻¹w)_j ≤
    ±(limit_j − u_nom,j). The dual active-set method of
    :func:`~hnbf.backends.planar.solve_planar` runs on all robots at once: while a row p is
    violated (by more than the tolerance of the planar kernel), w becomes the minimum-norm
    point among the projection onto p and the vertices of p with each working row that
    satisfies the working set with non-negative multipliers. ‖w‖ grows at every step, so the
    method ends at the unique optimum. The answer then passes the acceptance test of
    :meth:`~hnbf.core.filtering.SafetyQP.accept` on the rows and bounds in their own units.

    Args:
        a1: (B, k) first row gains [1/s-units of the rows].
        a2: (B, k) second row gains.
        alpha: (B, k) right-hand sides α(h_i) (+inf for padding).
        nominal: (B, 2) nominal inputs.
        inverse_weight: (2, 2) G⁻¹.
        lower: (2,) lower input bounds (−inf entries for none), or None.
        upper: (2,) upper input bounds (+inf entries for none), or None.
        slack: (B, k) the rows' slack at u_nom, a1 u_nom,1 + a2 u_nom,2 + alpha (+inf for
            padding), when the caller computed it already; None to compute it here.

    Returns:
        (u (B, 2), ok (B,)): the commands and whether each robot's QP was solved and accepted;
        for a robot with ok False (an infeasible or degenerate QP, or one that needs more than
        :data:`MAX_BATCH_ITERATIONS` steps) ``u`` is meaningless and the exact single solver
        must decide.
    """
    # Robots whose u_nom meets every row and bound are settled at once (u = u_nom exactly,
    # as the single filter's shortcut gives); the method runs on the rest.
    u = nominal.copy()
    ok = np.ones(alpha.shape[0], dtype=bool)
    if slack is None:
        with np.errstate(invalid="ignore"):
            slack = a1 * nominal[:, 0:1]
            slack += a2 * nominal[:, 1:2]
            slack += alpha
    settled = slack.min(axis=1, initial=math.inf) >= 0.0  # NaN is never settled
    if lower is not None:
        settled &= (nominal >= lower).all(axis=1)
    if upper is not None:
        settled &= (nominal <= upper).all(axis=1)
    rest = np.flatnonzero(~settled)
    if rest.size == alpha.shape[0]:  # none settled: no copies
        return _dual_method((a1, a2, alpha, slack), nominal, inverse_weight, (lower, upper))
    if rest.size:
        rows = (a1[rest], a2[rest], alpha[rest], slack[rest])
        u[rest], ok[rest] = _dual_method(rows, nominal[rest], inverse_weight, (lower, upper))
    return u, ok


def _dual_method(
    rows: tuple[FloatArray, FloatArray, FloatArray, FloatArray],
    nominal: FloatArray,
    inverse_weight: FloatArray,
    bounds: tuple[FloatArray | None, FloatArray | None],
) -> tuple[FloatArray, BoolArray]:
    """The lockstep dual active-set method of :func:`solve_rows` on the rows (a1, a2, alpha,
    slack), the slack the rows' a1 v + a2 ω + α at u_nom (+inf at the padding), and the
    bounds (lower, upper); the other arguments are :func:`solve_rows`'."""
    a1, a2, alpha, slack = rows
    lower, upper = bounds
    B, k = alpha.shape
    gi = inverse_weight
    bound_rows: list[tuple[float, float, FloatArray]] = []  # (n1, n2, c) of each finite bound
    for j in range(2):
        for limits, sign in ((upper, 1.0), (lower, -1.0)):
            if limits is not None and math.isfinite(limits[j]):
                bound_rows.append(
                    (sign * gi[j, 0], sign * gi[j, 1], sign * (limits[j] - nominal[:, j]))
                )
    R = k + len(bound_rows)
    # Point rows in w: n = −G⁻ᵀ a, c = α + a·u_nom; then the bound rows.
    N1 = np.empty((B, R))
    N2 = np.empty((B, R))
    C = np.empty((B, R))
    np.multiply(a1, -gi[0, 0], out=N1[:, :k])
    N1[:, :k] -= gi[1, 0] * a2
    np.multiply(a1, -gi[0, 1], out=N2[:, :k])
    N2[:, :k] -= gi[1, 1] * a2
    C[:, :k] = slack
    for column, (b1, b2, bc) in enumerate(bound_rows, start=k):
        N1[:, column] = b1
        N2[:, column] = b2
        C[:, column] = bc
    # Row i counts as violated above FEASIBILITY_EPS·(1 + |c_i| + ‖n_i‖ ‖w‖₁), its own scale:
    # its score (n_iᵀw − c_i − that tolerance) / ‖n_i‖ = m_iᵀw − FEASIBILITY_EPS ‖w‖₁ − e_i,
    # m_i = n_i / ‖n_i‖, e_i = (c_i + FEASIBILITY_EPS (1 + |c_i|)) / ‖n_i‖, is then positive
    # (‖n_i‖ = 0 counts as 1), and the row of the largest score is the farthest violated one.
    inverse_norm = N1 * N1
    inverse_norm += N2 * N2
    np.sqrt(inverse_norm, out=inverse_norm)
    inverse_norm[inverse_norm == 0.0] = 1.0
    np.reciprocal(inverse_norm, out=inverse_norm)
    M1 = N1 * inverse_norm
    M2 = N2 * inverse_norm
    E = np.abs(C)
    E += 1.0
    E *= FEASIBILITY_EPS
    E += C
    E *= inverse_norm

    w1 = np.zeros(B)
    w2 = np.zeros(B)
    # The working set: up to two rows per robot (id −1 when empty), with their data.
    ids = np.full((B, 2), -1, dtype=np.intp)
    wn1 = np.zeros((B, 2))
    wn2 = np.zeros((B, 2))
    wc = np.zeros((B, 2))
    ok = np.zeros(B, dtype=bool)
    moved = np.zeros(B, dtype=bool)
    live = np.arange(B if R else 0)
    ok[:] = R == 0  # no row and no bound: u_nom is the optimum
    for iteration in range(MAX_BATCH_ITERATIONS):
        if live.size == 0:
            break
        score = _scores(M1, M2, E, w1, w2, live, iteration == 0)
        rows_live = np.arange(live.size)
        for slot in range(2):  # the working rows hold with equality: never a step
            held = np.flatnonzero(ids[live, slot] >= 0)
            score[held, ids[live[held], slot]] = -math.inf
        p = score.argmax(axis=1)
        done = ~(score[rows_live, p] > 0.0)
        ok[live[done]] = True
        step = ~done
        live, p = live[step], p[step]
        if live.size == 0:
            break
        moved[live] = True
        np1, np2, cp = N1[live, p], N2[live, p], C[live, p]
        norm_p = np1 * np1 + np2 * np2
        best = np.full(live.size, math.inf)
        new_w1 = np.zeros(live.size)
        new_w2 = np.zeros(live.size)
        pair = np.full(live.size, -1, dtype=np.intp)  # the working slot kept with p (−1: none)
        set_ids, s1, s2, sc = ids[live], wn1[live], wn2[live], wc[live]
        present = set_ids >= 0
        working = (s1, s2, sc, present)
        # Projection onto row p: w = (c_p / ‖n_p‖²) n_p, multiplier −c_p/‖n_p‖² ≥ 0.
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            scale = cp / norm_p
            y1, y2 = scale * np1, scale * np2
        good = (norm_p > 0.0) & (cp < 0.0) & _satisfies(working, y1, y2, -1)
        take, best, new_w1, new_w2 = _better(good, y1, y2, best, new_w1, new_w2)
        # Vertices of p with each working row.
        for slot in range(2):
            if not present[:, slot].any():  # no working row there (the first steps)
                continue
            nj1, nj2, cj = s1[:, slot], s2[:, slot], sc[:, slot]
            det = np1 * nj2 - np2 * nj1
            with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
                y1 = (cp * nj2 - np2 * cj) / det
                y2 = (np1 * cj - nj1 * cp) / det
                lam_p = (nj1 * y2 - nj2 * y1) / det
                lam_j = (np2 * y1 - np1 * y2) / det
            floor = -MULTIPLIER_EPS * (np.abs(lam_p) + np.abs(lam_j))
            good = present[:, slot]
            good &= np.abs(det) > PARALLEL_EPS * np.sqrt(norm_p * (nj1 * nj1 + nj2 * nj2))
            good &= (lam_p >= floor) & (lam_j >= floor)
            good &= _satisfies(working, y1, y2, slot)
            take, best, new_w1, new_w2 = _better(good, y1, y2, best, new_w1, new_w2)
            pair = np.where(take, slot, pair)
        found = best < math.inf
        live, p, pair = live[found], p[found], pair[found]
        w1[live], w2[live] = new_w1[found], new_w2[found]
        # The new working set: p, and the working row of the vertex (if any).
        kept = pair >= 0
        keep_slot = np.where(kept, pair, 0)
        kept_id = np.where(kept, ids[live, keep_slot], -1)
        kept_n1 = wn1[live, keep_slot]
        kept_n2 = wn2[live, keep_slot]
        kept_c = wc[live, keep_slot]
        ids[live, 0] = p
        wn1[live, 0], wn2[live, 0], wc[live, 0] = N1[live, p], N2[live, p], C[live, p]
        ids[live, 1] = kept_id
        wn1[live, 1], wn2[live, 1], wc[live, 1] = kept_n1, kept_n2, kept_c
    # A vertex of two nearly parallel rows is ill-conditioned: rounding moves it by about
    # 1/sin of their angle ulps, so the exact single solver decides those robots.
    pairs = np.flatnonzero(ok & (ids[:, 1] >= 0))
    if pairs.size:
        m1, m2 = wn1[pairs], wn2[pairs]
        det = np.abs(m1[:, 0] * m2[:, 1] - m2[:, 0] * m1[:, 1])
        ok[pairs] &= det >= MIN_VERTEX_SINE * np.hypot(m1[:, 0], m2[:, 0]) * np.hypot(
            m1[:, 1], m2[:, 1]
        )
    u = nominal.copy()
    # Robots done at w = 0 keep u_nom exactly: every row and bound held there (within the
    # tolerance of the method, far below the acceptance test's).
    index = np.flatnonzero(moved & ok)
    if index.size:
        x1, x2 = w1[index], w2[index]
        u[index, 0] += gi[0, 0] * x1 + gi[0, 1] * x2
        u[index, 1] += gi[1, 0] * x1 + gi[1, 1] * x2
        # Acceptance: the residual of every row and bound in its own units (the padding's
        # +inf never counts).
        every = index.size == u.shape[0]
        ua, ub = u[index, 0:1], u[index, 1:2]
        with np.errstate(invalid="ignore"):
            residual = (a1 if every else a1[index]) * ua
            residual += (a2 if every else a2[index]) * ub
            residual += alpha if every else alpha[index]
        worst = -np.minimum.reduce(residual, axis=1, initial=0.0)
        if lower is not None:
            worst = np.maximum(worst, (lower[None, :] - u[index]).max(axis=1))
        if upper is not None:
            worst = np.maximum(worst, (u[index] - upper[None, :]).max(axis=1))
        ok[index] &= (worst <= CONSTRAINT_TOLERANCE) & np.isfinite(u[index]).all(axis=1)
    return u, ok


def _scores(
    M1: FloatArray,
    M2: FloatArray,
    E: FloatArray,
    w1: FloatArray,
    w2: FloatArray,
    live: IntArray,
    at_zero: bool,
) -> FloatArray:
    """(L, R) scores m_iᵀw − FEASIBILITY_EPS ‖w‖₁ − e_i of the rows of the robots ``live``
    (see :func:`_dual_method`); ``at_zero``: every w is 0 and ``live`` is every robot."""
    if at_zero:
        return np.negative(E)
    x1, x2 = w1[live], w2[live]
    if 2 * live.size < w1.size:  # few robots left: compute on their rows only
        M1, M2, E = M1[live], M2[live], E[live]
    else:
        x1, x2 = w1, w2
    score = M1 * x1[:, None]
    score += M2 * x2[:, None]
    score -= E
    score -= (FEASIBILITY_EPS * (np.abs(x1) + np.abs(x2)))[:, None]
    return score if score.shape[0] == live.size else score[live]


def _better(
    good: BoolArray,
    y1: FloatArray,
    y2: FloatArray,
    best: FloatArray,
    w1: FloatArray,
    w2: FloatArray,
) -> tuple[BoolArray, FloatArray, FloatArray, FloatArray]:
    """Keep the qualifying candidates (y1, y2) of smaller norm than the best so far:
    (taken, best ‖w‖², w1, w2)."""
    with np.errstate(over="ignore", invalid="ignore"):
        norm = y1 * y1 + y2 * y2
    take = good & (norm < best)
    return take, np.where(take, norm, best), np.where(take, y1, w1), np.where(take, y2, w2)


def _satisfies(
    working: tuple[FloatArray, FloatArray, FloatArray, BoolArray],
    y1: FloatArray,
    y2: FloatArray,
    skip: int,
) -> BoolArray:
    """Whether each candidate (y1, y2) satisfies the working rows other than slot ``skip``,
    each within FEASIBILITY_EPS of its own scale (as in :func:`solve_rows`)."""
    s1, s2, sc, present = working
    good = np.ones(y1.shape[0], dtype=bool)
    for slot in range(2):
        if slot != skip and present[:, slot].any():
            a, b, c = s1[:, slot], s2[:, slot], sc[:, slot]
            with np.errstate(invalid="ignore", over="ignore"):
                excess = a * y1 + b * y2 - c
                tol = np.hypot(a, b) * (np.abs(y1) + np.abs(y2)) + np.abs(c) + 1.0
            good &= ~present[:, slot] | (excess <= FEASIBILITY_EPS * tol)
    return good
