"""QP (14) of the LIDAR filter on its almost-active rows: the pipeline's stages for them.

A front end (:class:`~hnbf.LidarSafetyFilter`) builds the rows, h_i = ‖q_i‖² − d² within ε of
h = min_i h_i; this module hands them over as one QP,

    min ‖u − u_nom‖²_P  s.t.  2 q_iᵀ L⁻¹ u + α(h_i) ≥ 0 (i ∈ I_ε),  u_min ≤ u ≤ u_max,

with ``control_period`` the sampled rows' right-hand side (:mod:`hnbf.robots.lidar_sampled`),
with a static map its row joined when it is almost active (:func:`solve_with_map`). Before a
solver runs, u_nom is kept where it is provably the optimum: the certificate from h alone
(:func:`certified`), then each row's slack at u_nom. The planar backend goes to
:func:`hnbf.core.filtering.planar.solve_rows` (:func:`planar_stage`), every other backend to
:func:`hnbf.core.filtering.policy.solve_and_conclude`. The filter binds these functions as its
methods (``_solve``, ``_planar``, …); the compiled steps (:mod:`hnbf.robots.lidar_compiled`)
decide the same QP in one call and fall back here.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import TYPE_CHECKING, Any

import numpy as np

from hnbf._typing import FloatArray
from hnbf.core.class_k import Power
from hnbf.core.filtering import planar, policy
from hnbf.core.filtering.qp import SafetyQP
from hnbf.core.filtering.result import FilterResult, Status
from hnbf.core.filtering.solve import DIRECT_BACKENDS, PLANAR, direct_solver
from hnbf.errors import InvalidParameterError
from hnbf.robots import lidar_map
from hnbf.robots.lidar_moving import solve_moving
from hnbf.robots.lidar_rows import _EMPTY, _largest, _LocalRows, _maximum, _minimum, active_set
from hnbf.robots.lidar_sampled import (
    _power_alpha,
    _sampled_floor,
    almost_active_margin,
    call_latency,
    call_reach,
    decay,
)

if TYPE_CHECKING:
    from hnbf.robots.lidar import LidarSafetyFilter

__all__ = [
    "alpha_values",
    "certified",
    "direct",
    "direct_for",
    "map_value",
    "nominal_result",
    "planar_stage",
    "safety_qp",
    "solve",
    "solve_with_map",
]

_FAST_BACKENDS = frozenset((PLANAR, "dense", "daqp"))
"""Backends for which :func:`solve` tries the certificate and u_nom first."""
_FLOAT_ROWS = 8
"""Rows up to which α(h_i) = γ h_i³ is formed in Python floats (the same products, in order)."""


def alpha_values(lidar: LidarSafetyFilter, h: FloatArray, h_min: float = -math.inf) -> FloatArray:
    """α(h_i) for every row, vectorised when α allows it; ``h_min`` ≤ min_i h_i when known
    (h ≥ 0 needs no recovery branch)."""
    alpha = lidar.alpha
    if type(alpha) is Power or isinstance(alpha, Power):
        if alpha.p == 3 and h.shape[0] <= _FLOAT_ROWS:  # Python floats beat three ufuncs
            gamma = alpha.gamma
            values = np.array([value * value * value * gamma for value in h.tolist()])
        else:
            values = h * h if alpha.p > 1 else h.copy()
            for _ in range(alpha.p - 2):  # p − 1 products, as the compiled step
                values *= h
            values *= alpha.gamma
        if h_min < 0.0:
            alpha.recover(h, values)
        return values
    if lidar._alpha_vectorised:
        values = np.asarray(alpha(h), dtype=np.float64)  # type: ignore[arg-type]
    else:
        values = np.array([alpha(value) for value in h.tolist()], dtype=np.float64)
    if values.shape != h.shape or not np.isfinite(values).all():
        raise InvalidParameterError(
            f"alpha: got {values!r} for h = {h!r}, expected finite values of the same shape"
        )
    return values


def safety_qp(
    lidar: LidarSafetyFilter, rows: _LocalRows, alphas: FloatArray, v: float, omega: float
) -> SafetyQP:
    """QP (14) in qpsolvers' form: G_i = −2 q_iᵀ L⁻¹ = (−2 qx_i, −2 l qy_i), h_i = α(h_i)."""
    G = rows.gradient_rows(*lidar._row_affine) if rows.count else None
    p11, p12, p21, p22 = lidar._P_entries
    q = np.array((-(p11 * v + p12 * omega), -(p21 * v + p22 * omega)))
    return SafetyQP(lidar._P, q, G, alphas if G is not None else None, lidar.lower, lidar.upper)


def solve(
    lidar: LidarSafetyFilter, rows: _LocalRows, v: float, omega: float, joined: bool = False
) -> FilterResult:
    """QP (14) on the almost-active rows: QP → solve → policy → result (the pipeline of
    :mod:`hnbf.core.filtering`, with the planar kernel and the certificate as shortcuts).
    ``joined``: the static map's row is accounted for already (:func:`solve_with_map`)."""
    if lidar._static_map is not None and not joined:
        return solve_with_map(lidar, rows, None, v, omega)
    h_min = rows.h_min
    lidar._last_h = h_min
    count = rows.count
    bounds = lidar._bounds
    in_bounds = bounds is None or (bounds[0] <= v <= bounds[2] and bounds[1] <= omega <= bounds[3])
    backend = lidar.backend
    fast = backend in _FAST_BACKENDS
    if in_bounds and (count == 0 or (fast and certified(lidar, h_min, v, omega))):
        status: Status = "optimal" if count else "unconstrained"
        return nominal_result(lidar, rows, v, omega, status)
    timing = lidar.timing
    alphas = alpha_values(lidar, rows.h, h_min) if timing is None else decay(lidar, rows)
    # α is increasing and h ≤ h_i ≤ h + ε: one scalar α tells whether any α(h_i) overflowed
    # (for γ h^p by the products of _alpha_values, which round monotonically: no pow call).
    alpha = lidar.alpha
    reach = h_min + lidar.eps
    if (
        count
        and not math.isfinite(_power_alpha(alpha, reach) if type(alpha) is Power else alpha(reach))
        and not (np.isfinite(alphas).all())
    ):
        # α(h_i) overflowed: those rows are far (h_i huge) and hold for every input.
        rows = rows.subset(np.isfinite(alphas))
        alphas = alphas[np.isfinite(alphas)]
        return solve(lidar, rows, v, omega, joined)
    nominal = np.array((v, omega))
    if backend == PLANAR:
        qx, qy = rows.qx, rows.qy
        # c_i = α(h_i) + 2 q_iᵀ L⁻¹ u_nom: the slack of row i at u = u_nom.
        c = qx * (2.0 * v)
        c += qy * (2.0 * lidar._l * omega)
        c += alphas
        first = int(c.argmin()) if count else -1
        if in_bounds and (count == 0 or c[first] >= 0.0):  # u_nom is the optimum, exactly
            return nominal_result(lidar, rows, v, omega, "optimal")
    elif fast:
        qp = safety_qp(lidar, rows, alphas, v, omega)
        if in_bounds and qp.G is not None and not _violated(qp.G, alphas, rows, v, omega):
            # G_i u_nom − α(h_i) ≤ 0 for every row: u_nom is the optimum, exactly.
            excess = qp.G @ nominal
            excess -= alphas
            if _largest(excess) <= 0.0:
                return nominal_result(lidar, rows, v, omega, "optimal")
    if backend == PLANAR:
        return planar_stage(lidar, rows, alphas, c, first, v, omega, nominal)
    if not fast:
        qp = safety_qp(lidar, rows, alphas, v, omega)
    solver = lidar._direct_solvers.get(backend)
    if solver is None:  # made on first use (None for a backend through qpsolvers)
        solver = direct(lidar)
    return policy.solve_and_conclude(
        qp, backend, solver, active=active_set(lidar, rows), u_nominal=nominal,
        policy=lidar.on_infeasible, where=lambda: _whereabouts(rows),
    )  # fmt: skip


def map_value(lidar: LidarSafetyFilter) -> tuple[lidar_map.StaticMap, lidar_map.MapRow]:
    """The static map and h_map at the call's map pose (evaluated once per call)."""
    assert lidar._static_map is not None
    assert lidar._map_at is not None
    if lidar._map_row is None:
        lidar._map_row = lidar._static_map.row(lidar._map_at)
    return lidar._static_map, lidar._map_row


def solve_with_map(
    lidar: LidarSafetyFilter,
    rows: _LocalRows,
    time_derivatives: FloatArray | None,
    v: float,
    omega: float,
) -> FilterResult:
    """QP (14) on scan ∧ map (:mod:`hnbf.robots.lidar_map`) at the call's map pose: the
    scan's rows within ε (with ``control_period``, their widened margin) of the joint h
    and the map row, by the planar stage (moving points: the exact method); a map row
    that is not almost active leaves the scan's QP as it is (its own solve)."""
    static_map, row = map_value(lidar)
    timing = lidar.timing
    map_right, reach = math.nan, -math.inf
    map_reach: float | None = None
    if timing is not None:
        row = static_map.with_gradient(row)
        map_alpha = float(alpha_values(lidar, np.array((row.h,)))[0])
        map_right, map_reach = static_map.sampled(row, map_alpha)
        reach = call_reach(lidar)
    if not static_map.joins(row, rows.h_min, lidar.eps, map_reach):
        if time_derivatives is None:
            return solve(lidar, rows, v, omega, joined=True)
        return solve_moving(lidar, rows, time_derivatives, v, omega, joined=True)
    index = rows.index
    if rows.valid_mask is not None and rows.count:
        index = np.cumsum(rows.valid_mask)[index] - 1  # beam → point index
    points_right = None
    if timing is not None:  # the points' sampled rows, of the rows they were built from
        speeds = None if time_derivatives is None else lidar._row_speeds
        points_right = decay(lidar, rows, speeds) if rows.count else _EMPTY
    joined = static_map.join(
        static_map.with_gradient(row),
        rows.rows() if rows.count else (_EMPTY, _EMPTY, _EMPTY),
        index.astype(np.intp), time_derivatives, rows.h_min, lidar.eps,
        right=points_right, map_right=map_right, reach=reach, map_reach=map_reach,
    )  # fmt: skip
    # α(h_i) of every joined row at once, elementwise: those of the scan's rows and α(h_map).
    right = alpha_values(lidar, joined.h) if joined.right is None else joined.right
    finite = np.isfinite(right)
    if not finite.all():  # α(h_i) = +inf: the row holds for every input
        joined = replace(
            joined, qx=joined.qx[finite], qy=joined.qy[finite], h=joined.h[finite],
            index=joined.index[finite], time_derivatives=joined.time_derivatives[finite],
            right=right[finite], map_kept=joined.map_kept and bool(finite[-1]),
        )  # fmt: skip
        right = right[finite]
    merged = _LocalRows(
        joined.index, joined.h_min, None, ("points", None, joined.h, None, lidar._l)
    )
    merged._gathered = (joined.qx, joined.qy, joined.h)
    bounds = lidar._bounds
    in_bounds = bounds is None or (bounds[0] <= v <= bounds[2] and bounds[1] <= omega <= bounds[3])
    lidar._last_h = joined.h_min
    c = lidar_map.slack(joined, right, v, omega, lidar._l)
    if merged.count and in_bounds and float(c.min()) >= 0.0:
        # u_nom satisfies every row and the bounds: it is the optimum, exactly
        return lidar_map.describe(nominal_result(lidar, merged, v, omega, "optimal"), joined)
    if time_derivatives is None and lidar.backend == PLANAR and merged.count:
        # ‖q_i‖²: h_i + d² for a point, the map row's own q_mapᵀq_map.
        squared = joined.h + lidar._d2
        if joined.map_kept:
            squared[-1] = joined.qx[-1] * joined.qx[-1] + joined.qy[-1] * joined.qy[-1]
        result = planar_stage(
            lidar, merged, right, c, int(c.argmin()), v, omega, np.array((v, omega)), squared
        )
        return lidar_map.describe(result, joined)
    result = solve_moving(
        lidar, merged, joined.time_derivatives, v, omega, joined=True, right=right
    )
    return lidar_map.describe(result, joined)


def nominal_result(
    lidar: LidarSafetyFilter, rows: _LocalRows, v: float, omega: float, status: Status
) -> FilterResult:
    """u = u_nom, when it satisfies every row (certified or checked) and the bounds."""
    return FilterResult.of(
        np.array((v, omega)), status, rows.h_min, active_set(lidar, rows), 0.0,
        np.zeros(rows.count), lidar.backend, 0.0, np.array((v, omega)),
    )  # fmt: skip


def direct(lidar: LidarSafetyFilter) -> Any:
    """The raw-array solver of the filter's backend (dense or DAQP), or None."""
    return direct_for(lidar, lidar.backend)


def direct_for(lidar: LidarSafetyFilter, backend: str) -> Any:
    """The raw-array solver of ``backend`` (:func:`~hnbf.core.filtering.solve.direct_solver`,
    made once per backend), or None for a backend that runs through qpsolvers."""
    if backend not in DIRECT_BACKENDS:
        return None
    solver = lidar._direct_solvers.get(backend)
    if solver is None:
        solver = lidar._direct_solvers[backend] = direct_solver(backend, lidar._P)
    return solver


def certified(lidar: LidarSafetyFilter, h_min: float, v: float, omega: float) -> bool:
    """Whether u_nom satisfies every row of I_ε, decided from h alone (no gather).

    Row i holds at u_nom when 2 q_iᵀ L⁻¹ u_nom + α(h_i) ≥ 0. Since α is increasing and
    h ≤ h_i ≤ h + ε, α(h_i) ≥ α(h); by Cauchy–Schwarz 2 q_iᵀ L⁻¹ u_nom ≥ −2 ‖q_i‖ ‖L⁻¹ u_nom‖
    with ‖q_i‖² = h_i + d² ≤ h + ε + d². So α(h) > 2 √(h + ε + d²) ‖L⁻¹ u_nom‖ implies every
    row, and u_nom is the optimum of QP (14). With obstacles beyond about 0.45 m (d = 0.2,
    γ = 100, |v| ≤ 0.22) this settles most control steps at the cost of a few float
    operations. The margin absorbs rounding in the computed h_i.

    With ``control_period`` the rows are the sampled ones over I_ε' (ε' of
    :func:`~hnbf.robots.lidar_sampled.almost_active_margin`) and the bound is their
    right-hand side's lower bound over h_i ∈ [h, h + ε']
    (:func:`~hnbf.robots.lidar_sampled._sampled_floor`, proved in
    :func:`hnbf.robots.lidar_jit.kept_nominal`). The operations are the compiled
    step's, so both decide alike bit for bit.
    """
    alpha = lidar.alpha
    alpha_min = _power_alpha(alpha, h_min) if type(alpha) is Power else float(alpha(h_min))
    timing = lidar.timing
    margin = lidar.eps if timing is None else almost_active_margin(lidar, h_min)
    q_bar = math.sqrt(max(h_min + margin, 0.0) + lidar._d2)
    demand = 2.0 * q_bar
    demand *= math.hypot(v, lidar._l * omega)
    if timing is None:
        if alpha_min == math.inf:  # α overflowed: h is beyond any demand
            return True
        return alpha_min - demand > 1e-12 * (abs(alpha_min) + demand + 1.0)
    floor, scale = _sampled_floor(
        alpha_min, h_min, q_bar, call_latency(lidar), timing.control_period, *lidar._motion
    )
    return floor - demand > 1e-12 * (scale + demand + 1.0)


def planar_stage(
    lidar: LidarSafetyFilter, rows: _LocalRows, alphas: FloatArray, c: FloatArray, first: int,
    v: float, omega: float, nominal: FloatArray, squared_norms: FloatArray | None = None,
) -> FilterResult:  # fmt: skip
    """QP (14) handed to the planar stage (:func:`hnbf.core.filtering.planar.solve_rows`):
    in w = G(u − u_nom), n_i = Tᵀq_i with T = −2 L⁻¹ G⁻¹, the slack ``c`` of each row at
    u_nom, the bound rows, and the scales of the method's tolerances. ``squared_norms``:
    the rows' ‖q_i‖² where they are not h_i + d² (the static map's row)."""
    u_nom = (v, omega)
    # Bound j in w: ±(G⁻¹ w)_j ≤ ±(limit − u_nom_j).
    extra = [(a1, a2, sign * (limit - u_nom[j])) for a1, a2, limit, sign, j in lidar._bound_rows]
    # α is increasing and every h_i lies in [h, h + ε]: this bounds |α(h_i)|, unless α(h + ε)
    # overflows (the rows past it were dropped): then the largest |α(h_i)| of the rows.
    alpha_scale = (
        max(abs(lidar.alpha(rows.h_min)), abs(lidar.alpha(rows.h_min + lidar.eps)))
        if rows.count
        else 0.0
    )
    if alpha_scale == math.inf:
        alpha_scale = float(_maximum(np.abs(alphas)))
    # Cheap scales for the tolerances: |q_i|² = h_i + d² ≤ h + ε + d².
    q_max = math.sqrt(max(rows.h_min + lidar.eps, 0.0) + lidar._d2) if rows.count else 0.0
    if squared_norms is not None:
        q_max = max(q_max, math.sqrt(float(_maximum(squared_norms))))
    c_scale = 1.0 + alpha_scale + 2.0 * q_max * (abs(v) + lidar._l * abs(omega))
    for _, _, b in extra:
        c_scale = max(c_scale, abs(b))
    n_scale = max(q_max * lidar._n_scale * 2.0, 1.0 if extra else 0.0)
    norms = None
    if squared_norms is not None:
        if lidar._orthogonal_scale is not None and float(_minimum(squared_norms)) > 0.0:
            norms = np.sqrt(squared_norms)
            norms *= lidar._orthogonal_scale
            first = int((c / norms).argmin())
    # h_i + d² ≥ h + d² > 0 keeps every norm positive (no point exactly at p).
    elif lidar._orthogonal_scale is not None and rows.count and rows.h_min + lidar._d2 > 0.0:
        # ‖n_i‖ = ‖Tᵀq_i‖ = s ‖q_i‖ = s √(h_i + d²) when T Tᵀ = s² I (G = L⁻¹).
        norms = rows.h + lidar._d2
        np.sqrt(norms, out=norms)
        norms *= lidar._orthogonal_scale
        first = int((c / norms).argmin())
    return planar.solve_rows(
        rows.qx, rows.qy, c, lidar._T, lidar._inverse_weight, extra, (c_scale, n_scale), first,
        norms, lambda: safety_qp(lidar, rows, alphas, v, omega), direct_for(lidar, "dense"),
        active=active_set(lidar, rows), u_nominal=nominal, policy=lidar.on_infeasible,
        where=lambda: _whereabouts(rows),
    )  # fmt: skip


def _violated(G: FloatArray, alphas: FloatArray, rows: _LocalRows, v: float, omega: float) -> bool:
    """Whether the row of the nearest point (h_i = h) is violated at u_nom beyond rounding,
    G_i u_nom − α(h_i) > 10⁻¹² (|G_i1 v| + |G_i2 ω| + |α(h_i)|): in Python floats, a bound on
    any summation order (≤ 3 roundings of 2⁻⁵³ each), so the vectorised test of every row
    would find a positive excess too and may be skipped; the usual binding step has one."""
    i = rows.nearest
    if i < 0:  # not known from the rows' own minimum
        i = 0 if rows.count == 1 else int(rows.h.argmin())
    alpha: float = alphas.item(i)
    push: float = G.item(i, 0) * v
    turn: float = G.item(i, 1) * omega
    violated: bool = push + turn - alpha > 1e-12 * (abs(push) + abs(turn) + abs(alpha))
    return violated


def _whereabouts(rows: _LocalRows) -> str:
    """The state of a call, in words, for an infeasibility message."""
    return f"the robot (h = {rows.h_min:.6g}, {rows.count} almost-active points)"
