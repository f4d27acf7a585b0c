"""The planar method of :mod:`hnbf.backends.planar`, compiled (numba, the ``fast`` extra).

:func:`solve_planar_rows` is :func:`~hnbf.backends.planar.solve_planar` written as scalar
loops for numba: the same dual active-set steps in w = G(u − u_nom), the same candidate
order, tolerances and ties, and every float operation in the same order, so that it returns
the same w, bit for bit (``tests/backends/test_planar_jit.py`` checks it on random QPs).
The NumPy version stays the reference and the path without numba. When
:func:`hnbf._jit.enabled`, importing this module compiles :func:`solve_planar_rows`; without
numba the compiled forms (:func:`planar_rows`, :func:`planar_qp`) are None. Kernels that call
it are compiled with it, and numba's cache sees only their own file's changes, so a change
here needs the ``__pycache__`` folders (or ``NUMBA_CACHE_DIR``) cleared for them.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from hnbf._jit import compile_kernel
from hnbf.backends.planar import FEASIBILITY_EPS, MULTIPLIER_EPS, PARALLEL_EPS

__all__ = [
    "NO_NORMS", "PLANAR_SIGNATURE", "QP_SIGNATURE", "planar_qp", "planar_rows", "ratio_may_exceed",
    "solve_planar_rows", "solve_qp",
]  # fmt: skip

PLANAR_SIGNATURE = (
    "Tuple((boolean, float64, float64, float64, int64))(float64[::1], float64[::1], "
    "float64[::1], float64, float64, float64, float64, float64[:, ::1], float64, float64, "
    "int64, float64[::1], boolean)"
)
"""numba's type string of :func:`solve_planar_rows`."""


def solve_planar_rows(
    qx: Any,
    qy: Any,
    c: Any,
    t11: float,
    t12: float,
    t21: float,
    t22: float,
    extra: Any,
    c_scale: float,
    n_scale: float,
    first: int,
    norms: Any,
    use_norms: bool,
) -> tuple[bool, float, float, float, int]:
    """Minimise ‖w‖² s.t. n_iᵀ w ≤ c_i, n_i = Tᵀ q_i, and the ``extra`` rows a1 w1 + a2 w2 ≤ b.

    The arguments are those of :func:`~hnbf.backends.planar.solve_planar`: T = (t11, t12,
    t21, t22) row-major, ``extra`` an (E, 3) array of (a1, a2, b), and ``norms`` read only
    when ``use_norms``.

    Returns:
        (found, w1, w2, residual, iterations): ``found`` is False where ``solve_planar``
        returns None (infeasible, or degenerate beyond the tolerances); ``residual`` is NaN
        where it returns None for the residual (the final pass did not cover every row).
    """
    k = c.shape[0]
    n_extra = extra.shape[0]
    w1 = 0.0
    w2 = 0.0
    # The working set: at most two rows (id, a1, a2, b); ids ≥ k are extra rows.
    size = 0
    id0 = -1
    id1 = -1
    a10 = a20 = b0 = a11 = a21 = b1 = 0.0
    max_iterations = 2 * (k + n_extra) + 8
    values = np.empty(k)
    for iteration in range(max_iterations):
        tol = FEASIBILITY_EPS * (c_scale + n_scale * (abs(w1) + abs(w2)))
        p = -1
        worst = tol
        residual = 0.0
        measured = True
        if iteration == 0 and first >= 0:
            measured = False  # only one row was looked at
            value = -c[first]
            if value > worst:
                p = first
                worst = value
        elif k > 0:
            d1 = t11 * w1 + t12 * w2
            d2 = t21 * w1 + t22 * w2
            # argmax of the violation (and of violation / norm): the first largest, as NumPy's.
            # The violations first, in a loop of products alone (vector instructions), then
            # the scan; the working set's point rows are out (−inf), as in NumPy's.
            for i in range(k):
                values[i] = qx[i] * d1 + qy[i] * d2 - c[i]
            if size > 0 and id0 < k:
                values[id0] = -math.inf
            if size > 1 and id1 < k:
                values[id1] = -math.inf
            # Row 0 starts both scans, as NumPy's argmax does (whatever its value).
            index = index_n = 0
            top = at_n = values[0]
            top_n = top / norms[0] if use_norms else -math.inf
            # Past row 0 only a violated row (value > 0) takes part: a row decides only where
            # its value exceeds tol > 0 (and a top ≤ 0 gives the residual 0 whichever it is),
            # and a value ≤ 0 (a ratio ≤ 0, or NaN) never beats a positive one; of the violated
            # rows only the first, then those that :func:`ratio_may_exceed` passes, are divided.
            # The outcome of scanning and dividing every row; in the last pass, where no row is
            # violated, a comparison per row.
            for i in range(1, k):
                value = values[i]
                if value > 0.0:
                    if value > top:
                        top = value
                        index = i
                    if use_norms and (not top_n > 0.0 or _ratio_may_exceed(value, norms[i], top_n)):
                        ratio = value / norms[i]
                        if ratio > top_n:
                            top_n = ratio
                            index_n = i
                            at_n = value
            value = top
            if use_norms and not at_n <= tol:  # the farthest row, unless within tolerance
                index = index_n
                value = at_n
            residual = max(value, 0.0)
            if value > worst:
                p = index
                worst = value
        score = worst if not use_norms or p < 0 else worst / norms[p]
        for r in range(n_extra):
            e = k + r
            if (size > 0 and e == id0) or (size > 1 and e == id1):
                continue
            a1 = extra[r, 0]
            a2 = extra[r, 1]
            value = a1 * w1 + a2 * w2 - extra[r, 2]
            if measured and value > residual:
                residual = value
            if value > tol:
                value_score = value if not use_norms else value / math.hypot(a1, a2)
                if p < 0 or value_score > score:
                    p = e
                    worst = value
                    score = value_score
        if p < 0:
            if not measured:
                return True, w1, w2, math.nan, iteration
            if size > 0:
                residual = max(residual, a10 * w1 + a20 * w2 - b0)
            if size > 1:
                residual = max(residual, a11 * w1 + a21 * w2 - b1)
            return True, w1, w2, residual, iteration

        if p < k:
            x = qx[p]
            y = qy[p]
            np1 = t11 * x + t21 * y
            np2 = t12 * x + t22 * y
            cp = c[p]
        else:
            np1 = extra[p - k, 0]
            np2 = extra[p - k, 1]
            cp = extra[p - k, 2]
        norm_p = np1 * np1 + np2 * np2
        best_norm = math.inf
        best = 0  # 0: none, 1: the projection, 2: the vertex with row 0, 3: with row 1
        x1 = x2 = best1 = best2 = 0.0

        # Projection onto row p: w = (c_p/‖n_p‖²) n_p with multiplier −c_p/‖n_p‖² ≥ 0.
        if norm_p > 0.0 and cp < 0.0:
            scale = cp / norm_p
            x1 = scale * np1
            x2 = scale * np2
            if not (
                (size > 0 and a10 * x1 + a20 * x2 - b0 > tol)
                or (size > 1 and a11 * x1 + a21 * x2 - b1 > tol)
            ):
                best_norm = x1 * x1 + x2 * x2
                best = 1
                best1 = x1
                best2 = x2
        # Vertices of row p with each working row j.
        for slot in range(size):
            if slot == 0:
                nj1, nj2, cj = a10, a20, b0
                o1, o2, ob = a11, a21, b1
            else:
                nj1, nj2, cj = a11, a21, b1
                o1, o2, ob = a10, a20, b0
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
            if size > 1 and o1 * x1 + o2 * x2 - ob > tol:
                continue
            norm = x1 * x1 + x2 * x2
            if norm < best_norm:
                best_norm = norm
                best = 2 + slot
                best1 = x1
                best2 = x2
        if best == 0:
            return False, w1, w2, math.nan, iteration
        w1 = best1
        w2 = best2
        if best == 1:
            size = 1
            id0, a10, a20, b0 = p, np1, np2, cp
        elif best == 2:  # p and working row 0
            id1, a11, a21, b1 = id0, a10, a20, b0
            id0, a10, a20, b0 = p, np1, np2, cp
            size = 2
        else:  # p and working row 1
            id0, a10, a20, b0 = p, np1, np2, cp
            size = 2
    return False, w1, w2, math.nan, max_iterations


_RATIO_SCREEN = 1.0 - 1e-9
"""The factor of :func:`ratio_may_exceed`'s screen."""
_TINY = 1e-290
"""Below it t ‖n‖ or t (and a quotient near t) may be subnormal, rounded in absolute terms:
no screen then."""


def ratio_may_exceed(value: float, norm: float, top: float) -> bool:
    """False only when fl(``value`` / ``norm``) > ``top`` cannot hold (``norm`` > 0, ``top`` > 0):
    a value below (1 − 10⁻⁹) ``top`` ``norm`` gives a rounded quotient below ``top``, since the
    rounding of the product and of the quotient (a few units of 2⁻⁵³, for a normal product) is
    far inside the factor. A division costs several products: the scans of the method divide
    only where the comparison can succeed, with the outcome of dividing everywhere."""
    screened = top * norm
    return value >= screened * _RATIO_SCREEN or screened < _TINY or top < _TINY


_ratio_may_exceed: Any = compile_kernel(ratio_may_exceed) or ratio_may_exceed

NO_NORMS = np.zeros(0)
"""The ``norms`` argument when ``use_norms`` is False."""


def planar_rows() -> Any:
    """:func:`solve_planar_rows` compiled (None without numba)."""
    return compile_kernel(solve_planar_rows, PLANAR_SIGNATURE)


QP_SIGNATURE = (
    "Tuple((boolean, float64, float64, float64))(float64[:, ::1], float64[::1], float64[::1], "
    "float64[::1], float64[::1], float64[::1])"
)
"""numba's type string of :func:`solve_qp`."""


def solve_qp(
    G: Any, h: Any, q: Any, lower: Any, upper: Any, constants: Any
) -> tuple[bool, float, float, float]:
    """min ½uᵀPu + qᵀu s.t. G u ≤ h, lower ≤ u ≤ upper for u ∈ R², by the planar method.

    With P = 2 WᵀW (``constants`` = (P⁻¹ row-major, T = W⁻¹ row-major)), u_nom = −P⁻¹q and
    w = W(u − u_nom), the QP is min ‖w‖² s.t. n_iᵀw ≤ c_i with n_i = Tᵀ G_iᵀ, c_i = h_i −
    G_i u_nom, and the bound rows ±(T w)_j ≤ ±(limit_j − u_nom_j) for every finite limit
    (``lower`` and ``upper`` empty: no bounds). Tolerances scale with 1 + max_i(|h_i| +
    |G_i| |u_nom|) and the largest |n_i| entry.

    Returns:
        (found, u_1, u_2, residual): the largest violation of the rows and bounds by u in
        their own units (n_iᵀw − c_i = G_i u − h_i), NaN when the method did not measure it;
        ``found`` False where the planar method gives up (infeasible or degenerate).
    """
    k = G.shape[0]
    u1 = -(constants[0] * q[0] + constants[1] * q[1])
    u2 = -(constants[2] * q[0] + constants[3] * q[1])
    t11, t12, t21, t22 = constants[4], constants[5], constants[6], constants[7]
    qx = np.empty(k)
    qy = np.empty(k)
    c = np.empty(k)
    c_scale = 1.0
    n_scale = 0.0
    for i in range(k):
        g1 = G[i, 0]
        g2 = G[i, 1]
        qx[i] = g1
        qy[i] = g2
        c[i] = h[i] - (g1 * u1 + g2 * u2)
        c_scale = max(c_scale, 1.0 + abs(h[i]) + abs(g1 * u1) + abs(g2 * u2))
        n_scale = max(n_scale, abs(t11 * g1 + t21 * g2), abs(t12 * g1 + t22 * g2))
    extra = np.empty((4, 3))
    rows = 0
    for j in range(2):
        nominal = u1 if j == 0 else u2
        a1 = t11 if j == 0 else t21
        a2 = t12 if j == 0 else t22
        if upper.shape[0] and upper[j] < math.inf:
            extra[rows, 0], extra[rows, 1], extra[rows, 2] = a1, a2, upper[j] - nominal
            rows += 1
        if lower.shape[0] and lower[j] > -math.inf:
            extra[rows, 0], extra[rows, 1], extra[rows, 2] = -a1, -a2, nominal - lower[j]
            rows += 1
    for r in range(rows):
        c_scale = max(c_scale, abs(extra[r, 2]))
        n_scale = max(n_scale, abs(extra[r, 0]), abs(extra[r, 1]))
    bound_rows = np.empty((rows, 3))
    bound_rows[:] = extra[:rows]
    found, w1, w2, residual, _ = solve_planar_rows_kernel(
        qx, qy, c, t11, t12, t21, t22, bound_rows, c_scale, max(n_scale, 1.0), -1, np.empty(0),
        False,
    )  # fmt: skip
    if not found:
        return False, u1, u2, math.nan
    return True, u1 + (t11 * w1 + t12 * w2), u2 + (t21 * w1 + t22 * w2), residual


solve_planar_rows_kernel: Any = planar_rows()


def planar_qp() -> Any:
    """:func:`solve_qp` compiled (None without numba)."""
    return compile_kernel(solve_qp, QP_SIGNATURE)
