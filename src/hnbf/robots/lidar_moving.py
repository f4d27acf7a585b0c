"""Moving points in the LIDAR filter: a velocity v_i per point gives row i the time derivative
∂h_i/∂t = −2 q_iᵀ v_i, and QP (14) with those rows is solved by the exact dense method (the
certificate and the planar kernel assume ∂h_i/∂t = 0)."""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np

from hnbf._typing import ArrayLike, FloatArray
from hnbf.core.barriers import ActiveSet
from hnbf.core.filtering import policy
from hnbf.core.filtering.solve import PLANAR
from hnbf.robots.laser_scan import LaserScan
from hnbf.robots.lidar_coverage import _coverage_of, seen_only, unseen_limits
from hnbf.robots.lidar_inputs import _as_points, _velocities
from hnbf.robots.lidar_rows import active_set, point_rows
from hnbf.robots.lidar_sampled import decay

if TYPE_CHECKING:
    from hnbf.core.filtering.result import FilterResult
    from hnbf.robots.lidar import LidarSafetyFilter
    from hnbf.robots.lidar_coverage import _Coverage
    from hnbf.robots.lidar_rows import _LocalRows

__all__ = ["fastest_point", "filter_moving", "moving_derivatives", "solve_moving"]


def filter_moving(
    lidar: LidarSafetyFilter,
    scan_or_points: LaserScan | ArrayLike,
    velocities: ArrayLike,
    v: float,
    omega: float,
) -> FilterResult | None:
    """:meth:`filter` with a velocity per point: the rows of the points, with ∂h_i/∂t; None
    when every velocity is 0 (checked first): static points, the static rows (compiled)."""
    if isinstance(scan_or_points, LaserScan):
        scan = scan_or_points
        points = lidar._scan_points(scan)
        coverage: _Coverage | None = _coverage_of(scan, lidar._effective_pose(scan))
    else:
        points = _as_points(scan_or_points, "scan_or_points")
        coverage = None
    speeds = _velocities(velocities, points.shape[0])
    if not speeds.any():
        return None
    lidar._fastest = fastest_point(lidar, speeds)
    rows = point_rows(lidar, points)
    derivatives = moving_derivatives(lidar, rows, speeds)
    if coverage is not None:
        reason = coverage.blind(lidar, v, omega, 0.0)
        if reason:
            return lidar._degraded("blind", reason, rows, v, omega, derivatives)
        limits = unseen_limits(lidar, coverage, None)
        if limits is not None:
            return seen_only(
                lidar, limits, v, lambda: solve_moving(lidar, rows, derivatives, v, omega)
            )
    return solve_moving(lidar, rows, derivatives, v, omega)


def fastest_point(lidar: LidarSafetyFilter, speeds: FloatArray) -> float:
    """The largest ‖v_i‖ [m/s] of moving points, for the sampled margin (0 without T)."""
    if lidar.timing is None or not speeds.shape[0]:
        return 0.0
    return float(np.hypot(speeds[:, 0], speeds[:, 1]).max())


def moving_derivatives(
    lidar: LidarSafetyFilter, rows: _LocalRows, speeds: FloatArray
) -> FloatArray:
    """∂h_i/∂t = −2 q_iᵀ v_i of the almost-active rows: q_i = l e1 − z_i, ż_i = v_i."""
    if not rows.count:
        return np.zeros(0)
    kept = speeds[rows.index]
    lidar._row_speeds = np.hypot(kept[:, 0], kept[:, 1])
    derivatives: FloatArray = rows.qx * kept[:, 0]
    derivatives += rows.qy * kept[:, 1]
    derivatives *= -2.0
    return derivatives


def solve_moving(
    lidar: LidarSafetyFilter,
    rows: _LocalRows,
    time_derivatives: FloatArray,
    v: float,
    omega: float,
    joined: bool = False,
    right: FloatArray | None = None,
) -> FilterResult:
    """QP (14) with moving points: 2 q_iᵀ L⁻¹ u ≥ −α(h_i) − ∂h_i/∂t, solved exactly.

    The certificate from h alone and the planar kernel assume ∂h_i/∂t = 0, so these rows
    go to the exact dense method (or the configured qpsolvers backend) through the same
    acceptance test and policy stage as :meth:`LidarSafetyFilter._solve`. ``joined``: the rows
    hold the static map's already (:meth:`LidarSafetyFilter._with_map`), and ``right`` their
    right-hand sides α(h_i) (or the sampled ones) when given, else computed here.
    """
    if lidar._static_map is not None and not joined:
        return lidar._with_map(rows, time_derivatives, v, omega)
    lidar._last_h = rows.h_min
    nominal = np.array((v, omega))
    bounds = lidar._bounds
    in_bounds = bounds is None or (bounds[0] <= v <= bounds[2] and bounds[1] <= omega <= bounds[3])
    if right is None:
        right = decay(lidar, rows, lidar._row_speeds) if rows.count else np.zeros(0)
    right = right + time_derivatives
    if rows.count and not np.isfinite(right).all():
        # α(h_i) = +inf: the point is beyond any demand and its row holds for every input.
        keep = np.isfinite(right)
        rows, right = rows.subset(keep), right[keep]
        time_derivatives = time_derivatives[keep]
    active = moving_active_set(lidar, rows, time_derivatives)
    if in_bounds and not rows.count:
        return replace(lidar._nominal_result(rows, v, omega, "unconstrained"), active=active)
    backend = "dense" if lidar.backend == PLANAR else lidar.backend
    qp = lidar._qp(rows, right, v, omega)
    return policy.solve_and_conclude(
        qp, backend, lidar._direct_for(backend), active=active, u_nominal=nominal,
        policy=lidar.on_infeasible,
        where=lambda: (
            f"the robot (h = {rows.h_min:.6g}, {rows.count} moving almost-active points)"
        ),
    )  # fmt: skip


def moving_active_set(
    lidar: LidarSafetyFilter, rows: _LocalRows, time_derivatives: FloatArray
) -> ActiveSet:
    """:func:`~hnbf.robots.lidar_rows.active_set` with the rows' ∂h_i/∂t in ``time_derivatives``."""
    static = active_set(lidar, rows)

    def load() -> tuple[FloatArray, FloatArray, FloatArray, tuple[tuple[int, ...], ...]]:
        return static.values, static.gradients, time_derivatives.copy(), static.leaves

    return ActiveSet.lazy(rows.h_min, rows.count, load)
