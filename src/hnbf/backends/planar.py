"""Exact closed-form active-set solver of the two-input LIDAR QP (14).

The Goldfarb–Idnani dual method specialised to the plane: in the variable w = G(u − u_nom)
QP (14) reads min ‖w‖² s.t. n_iᵀ w ≤ c_i, every working set has at most two rows, and each
step picks the minimum-norm KKT point of a ≤ 3-row subproblem in closed form. It is the hot
path of :class:`~hnbf.LidarSafetyFilter`, which falls back to the general
:mod:`~hnbf.backends.dense` solver when this one reports a degenerate or infeasible case.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from hnbf._typing import FloatArray

__all__ = ["FEASIBILITY_EPS", "MULTIPLIER_EPS", "PARALLEL_EPS", "PlanarSolution", "solve_planar"]

FEASIBILITY_EPS = 1e-12
"""Relative row violation below which the planar solver counts a row as satisfied."""

PARALLEL_EPS = 1e-12
"""|sin| of the angle between two row normals below which they count as parallel."""

MULTIPLIER_EPS = 1e-9
"""Relative size of a negative multiplier still accepted as zero (rounding noise)."""


class PlanarSolution(NamedTuple):
    """Result of :func:`solve_planar` in the transformed variable w = G(u − u_nom)."""

    w1: float
    w2: float
    working: tuple[int, ...]
    iterations: int
    residual: float | None
    """Largest violation of any row at (w1, w2), from the final pass (None if it did not
    cover every point row). Row i reads n_iᵀw − c_i = −(2 q_iᵀ L⁻¹ u + α(h_i)) and a bound
    row ±(u_j − limit): the violations of QP (14) at u = u_nom + G⁻¹ w, on the same scale."""


def solve_planar(
    qx: FloatArray,
    qy: FloatArray,
    c: FloatArray,
    T: tuple[float, float, float, float],
    extra: list[tuple[float, float, float]],
    c_scale: float,
    n_scale: float,
    first: int = -1,
    norms: FloatArray | None = None,
) -> PlanarSolution | None:
    """Minimise ‖w‖² s.t. n_iᵀ w ≤ c_i exactly, for w ∈ R² (the dual active-set method).

    Rows 0 … k−1 have normals n_i = Tᵀ q_i with q_i = (qx_i, qy_i) and T = (T11, T12, T21,
    T22) row-major; rows k, k+1, … are the ``extra`` rows (a1, a2, b): a1 w1 + a2 w2 ≤ b.
    ``first``, when ≥ 0, is a violated point row at w = 0 to start from. ``norms``, when
    given, are proportional to ‖n_i‖: each step then adds the row farthest from w (largest
    violation over ‖n_i‖) instead of the most violated one, which is often the optimum's
    active row, so fewer steps are needed. Any violated row is a valid choice for the method.

    The iteration keeps w the minimiser over its working set S (at most two rows, with
    non-negative multipliers). While some row p is violated, the minimiser over S ∪ {p}
    has p active and at most one row of S (the plane allows two active normals), so it is
    one of: the projection onto row p, or the vertex of p with a row of S. The candidate
    that satisfies S ∪ {p} with non-negative KKT multipliers is that minimiser. ‖w‖ grows
    strictly at each step and no working set repeats, so the method ends, at the exact
    optimum once no row is violated.

    Returns:
        The optimum, or None when no candidate qualifies: either S ∪ {p} (hence the QP) is
        infeasible, or rounding on near-degenerate rows defeated the tolerances. The caller
        then asks the general dense solver, which tells the two apart.
    """
    k = int(c.shape[0])
    t11, t12, t21, t22 = T
    w1 = w2 = 0.0
    working: list[tuple[int, float, float, float]] = []
    ids: list[int] = []
    max_iterations = 2 * (k + len(extra)) + 8
    for iteration in range(max_iterations):
        tol = FEASIBILITY_EPS * (c_scale + n_scale * (abs(w1) + abs(w2)))
        # The most violated row: one vectorised pass over the point rows.
        p, worst = -1, tol
        residual: float | None = 0.0
        if iteration == 0 and first >= 0:
            residual = None  # only one row was looked at
            value = -float(c[first])
            if value > worst:
                p, worst = first, value
        elif k:
            violation = qx * (t11 * w1 + t12 * w2)
            violation += qy * (t21 * w1 + t22 * w2)
            violation -= c
            for j in ids:
                if j < k:
                    violation[j] = -math.inf
            if norms is None:
                index = int(violation.argmax())
            else:
                index = int((violation / norms).argmax())
                if violation[index] <= tol:  # the farthest row is within tolerance
                    index = int(violation.argmax())
            value = float(violation[index])
            residual = max(value, 0.0)  # the largest, unless a row is violated
            if value > worst:
                p, worst = index, value
        # Bound rows: ranked by distance too when the point rows are.
        score = worst if norms is None or p < 0 else worst / float(norms[p])
        e = k
        for a1, a2, b in extra:
            if e not in ids:
                value = a1 * w1 + a2 * w2 - b
                if residual is not None and value > residual:
                    residual = value
                if value > tol:
                    value_score = value if norms is None else value / math.hypot(a1, a2)
                    if p < 0 or value_score > score:
                        p, worst, score = e, value, value_score
            e += 1
        if p < 0:
            if residual is not None:
                for _, a1, a2, b in working:  # held at equality, up to rounding
                    residual = max(residual, a1 * w1 + a2 * w2 - b)
            return PlanarSolution(w1, w2, tuple(ids), iteration, residual)

        if p < k:
            x, y = float(qx[p]), float(qy[p])
            np1, np2, cp = t11 * x + t21 * y, t12 * x + t22 * y, float(c[p])
        else:
            np1, np2, cp = extra[p - k]
        norm_p = np1 * np1 + np2 * np2
        best_norm = math.inf
        best: tuple[float, float, list[tuple[int, float, float, float]]] | None = None

        # Projection onto row p: w = (c_p/‖n_p‖²) n_p with multiplier −c_p/‖n_p‖² ≥ 0.
        if norm_p > 0.0 and cp < 0.0:
            scale = cp / norm_p
            x1, x2 = scale * np1, scale * np2
            for _, a1, a2, b in working:
                if a1 * x1 + a2 * x2 - b > tol:
                    break
            else:
                best_norm = x1 * x1 + x2 * x2
                best = (x1, x2, [(p, np1, np2, cp)])
        # Vertices of row p with each working row j.
        for row in working:
            j, nj1, nj2, cj = row
            det = np1 * nj2 - np2 * nj1
            if abs(det) <= PARALLEL_EPS * math.sqrt(norm_p * (nj1 * nj1 + nj2 * nj2)):
                continue
            x1 = (cp * nj2 - np2 * cj) / det
            x2 = (np1 * cj - nj1 * cp) / det
            # KKT: −w = λ_p n_p + λ_j n_j with λ ≥ 0.
            lam_p = (nj1 * x2 - nj2 * x1) / det
            lam_j = (np2 * x1 - np1 * x2) / det
            floor = -MULTIPLIER_EPS * (abs(lam_p) + abs(lam_j))
            if lam_p < floor or lam_j < floor:
                continue
            for other, a1, a2, b in working:
                if other != j and a1 * x1 + a2 * x2 - b > tol:
                    break
            else:
                norm = x1 * x1 + x2 * x2
                if norm < best_norm:
                    best_norm = norm
                    best = (x1, x2, [(p, np1, np2, cp), row])
        if best is None:
            return None
        w1, w2, working = best
        ids = [row[0] for row in working]
    return None
