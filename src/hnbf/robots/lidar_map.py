"""The static map's row of the LIDAR filter (issue 24): a world-frame leaf beside the scan.

:class:`~hnbf.LidarSafetyFilter` works in the robot frame and needs no pose. A static map (an
:class:`~hnbf.OccupancyGridBarrier` in practice, any smooth 2-D leaf h_map(p) over map-frame
positions) needs the robot's pose (s, θ) in the map frame. At the NID point
p = s + l R(θ) e1 (Sec. IV-A), ṗ = R(θ) L⁻¹ u with L⁻¹ = diag(1, l), so

    ḣ_map = ∇h_map(p)ᵀ R(θ) L⁻¹ u = 2 q_mapᵀ L⁻¹ u,  q_map = ½ R(−θ) ∇h_map(p),

the very form of a point row 2 q_iᵀ L⁻¹ u ≥ −α(h_i) of QP (14) (a point m_i has
q_i = R(−θ)(p − m_i) and ∇h_i = 2 (p − m_i)). The map is composed with the scan by ∧:
h = min(min_i h_i, h_map), and the map row joins I_ε when h_map ≤ h + ε, as every point row
does (the almost-active rule of Sec. III). For this to compare like with like, h_map is in
m², as ``OccupancyGridBarrier(metric="squared")``: h_map = Ŝ|Ŝ| − d² (a grid with
``metric="distance"`` is refused).

The map row's leaf in the result's active set is :data:`MAP_LEAF`, after the point rows.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from hnbf._typing import ArrayLike, FloatArray
from hnbf._validation import as_vector
from hnbf.core.barriers.grid import OccupancyGridBarrier
from hnbf.core.barriers.leaves import SmoothLeaf
from hnbf.errors import DimensionError, InvalidParameterError

if TYPE_CHECKING:
    from hnbf.core.filtering.result import FilterResult

__all__ = ["MAP_LEAF", "JoinedRows", "MapRow", "StaticMap", "describe", "holds", "map_pose"]

MAP_LEAF: tuple[int, ...] = (-1,)
"""The leaf path of the static map's row in a LIDAR result's ``active.leaves`` (the point
rows are (i,), i ≥ 0, the index of the point)."""

IntArray = np.ndarray[Any, np.dtype[np.intp]]


@dataclass(frozen=True)
class MapRow:
    """The map's row at one pose: h_map(p) [m²], q_map = ½ R(−θ)∇h_map(p) [m] (robot frame;
    NaN until :meth:`StaticMap.with_gradient`), the NID point p [m] in the map frame and θ."""

    h: float
    qx: float
    qy: float
    point: tuple[float, float]
    theta: float


@dataclass(frozen=True)
class JoinedRows:
    """The almost-active rows of scan ∧ map: the point rows kept and the map row last.

    Attributes:
        qx, qy, h: the rows (point rows first) [m, m, m²].
        index: the point index of each row, −1 for the map row.
        time_derivatives: ∂h_i/∂t of each row (0 for the map and for static points).
        h_min: h = min(min_i h_i, h_map) [m²].
        map_row: the map's row at this pose.
        map_kept: whether the map row is almost active (the last row).
    """

    qx: FloatArray
    qy: FloatArray
    h: FloatArray
    index: IntArray
    time_derivatives: FloatArray
    h_min: float
    map_row: MapRow
    map_kept: bool


class StaticMap:
    """A static map leaf and the NID offset: the map's row of QP (14) at a map-frame pose.

    Args:
        barrier: a smooth 2-D leaf h_map(p) over map-frame positions [m], in m² (an
            :class:`~hnbf.OccupancyGridBarrier` with ``metric="squared"``); time-invariant
            (evaluated at t = 0).
        nid_offset: l > 0 [m].

    Raises:
        InvalidParameterError: if ``barrier`` is not a :class:`~hnbf.core.barriers.SmoothLeaf`,
            or is a grid with ``metric="distance"`` (h in m, not m²).
        DimensionError: if the leaf's state is not 2-D (a position).
    """

    __slots__ = ("barrier", "nid_offset")

    def __init__(self, barrier: object, nid_offset: float) -> None:
        if not isinstance(barrier, SmoothLeaf):
            raise InvalidParameterError(
                f"static_map: got {type(barrier).__name__}, expected a smooth 2-D leaf over "
                "map-frame positions, e.g. hnbf.OccupancyGridBarrier (from_message for a "
                "nav_msgs/OccupancyGrid)"
            )
        if barrier.dim != 2:
            raise DimensionError(
                f"static_map: got a leaf of dimension {barrier.dim}, expected 2 (a barrier of "
                "the map-frame position p = (x, y) of the NID point)"
            )
        if isinstance(barrier, OccupancyGridBarrier) and barrier.metric != "squared":
            raise InvalidParameterError(
                f"static_map: got an OccupancyGridBarrier with metric={barrier.metric!r}, "
                "expected metric='squared' (h = Ŝ|Ŝ| − d² [m²], the units of the scan's rows, "
                "so that their min and the almost-active margin ε compare like with like)"
            )
        self.barrier: SmoothLeaf = barrier
        self.nid_offset = nid_offset

    def row(self, pose: tuple[float, float, float]) -> MapRow:
        """h_map at the NID point of the map-frame pose (x [m], y [m], θ [rad]) of the robot,
        without its gradient (a row that is not almost active needs none)."""
        x, y, theta = pose
        l = self.nid_offset
        point = (x + l * math.cos(theta), y + l * math.sin(theta))
        h = float(self.barrier.value(np.array(point)))
        return MapRow(h, math.nan, math.nan, point, theta)

    def with_gradient(self, row: MapRow) -> MapRow:
        """``row`` with q_map = ½ R(−θ)∇h_map(p)."""
        cos, sin = math.cos(row.theta), math.sin(row.theta)
        gx, gy = (float(g) for g in self.barrier.gradient(np.array(row.point)))
        return replace(row, qx=0.5 * (cos * gx + sin * gy), qy=0.5 * (cos * gy - sin * gx))

    @staticmethod
    def joins(row: MapRow, h_points: float, eps: float) -> bool:
        """Whether the map row is almost active beside points whose least h is ``h_points``:
        h_map ≤ min(h_points, h_map) + ε, i.e. h_map ≤ h_points + ε (a finite h_map)."""
        return row.h <= h_points + eps and row.h < math.inf

    def join(
        self,
        row: MapRow,
        points: tuple[FloatArray, FloatArray, FloatArray],
        index: IntArray,
        time_derivatives: FloatArray | None,
        h_points: float,
        eps: float,
    ) -> JoinedRows:
        """scan ∧ map: h = min(h_points, h_map); the point rows with h_i ≤ h + ε (a subset of
        those kept against h_points ≥ h) and the map row when h_map ≤ h + ε.

        Args:
            row: the map's row (:meth:`row`, with :meth:`with_gradient` when it
                :meth:`joins`).
            points: (qx, qy, h) of the scan's almost-active rows.
            index: their point indices.
            time_derivatives: their ∂h_i/∂t, or None (static points).
            h_points: the least h_i of the scan (+inf without points) [m²].
            eps: the almost-active margin ε [m²].
        """
        qx, qy, h = points
        h_min = min(h_points, row.h)
        keep = h <= h_min + eps
        map_kept = self.joins(row, h_points, eps)
        derivatives = np.zeros(h.shape[0]) if time_derivatives is None else time_derivatives
        if not keep.all():
            qx, qy, h = qx[keep], qy[keep], h[keep]
            index, derivatives = index[keep], derivatives[keep]
        if map_kept:
            qx = np.append(qx, row.qx)
            qy = np.append(qy, row.qy)
            h = np.append(h, row.h)
            index = np.append(index, MAP_LEAF[0])
            derivatives = np.append(derivatives, 0.0)
        return JoinedRows(qx, qy, h, index, derivatives, h_min, row, map_kept)


def holds(joined: JoinedRows, alphas: FloatArray, v: float, omega: float, offset: float) -> bool:
    """Whether u_nom = (v, ω) satisfies every joined row, 2 q_iᵀ L⁻¹ u_nom + ∂h_i/∂t + α(h_i)
    = 2 qx_i v + 2 l qy_i ω + ∂h_i/∂t + α(h_i) ≥ 0 (``alphas`` the α(h_i), ``offset`` l [m])."""
    slack = joined.qx * (2.0 * v)
    slack += joined.qy * (2.0 * offset * omega)
    slack += alphas
    slack += joined.time_derivatives
    return bool((slack >= 0.0).all())


def describe(result: FilterResult, joined: JoinedRows) -> FilterResult:
    """``result`` with ``detail`` saying whether the map row is almost active and what binds
    (h_map against the scan's least h); unchanged when the map row is not almost active."""
    if not joined.map_kept:
        return result
    row = joined.map_row
    binds = "the map" if row.h <= joined.h_min else "the scan"
    note = (
        f"static map row almost active: h_map = {row.h:.6g} m² at p = ({row.point[0]:.4g}, "
        f"{row.point[1]:.4g}) m in the map frame; the least h is {binds}'s"
    )
    detail = note if not result.detail else f"{result.detail}; {note}"
    return replace(result, detail=detail)


def map_pose(value: ArrayLike | None) -> tuple[float, float, float] | None:
    """A map-frame pose (x [m], y [m], θ [rad]) as three floats, or None when it is missing
    or not finite (the filter then stops, see :class:`~hnbf.LidarSafetyFilter`).

    Raises:
        DimensionError: if it is not a 3-vector.
        InvalidParameterError: if it is not real numbers.
    """
    if value is None:
        return None
    try:
        pose = as_vector(value, "map_pose", 3)
    except InvalidParameterError:
        if _three_numbers(value):  # NaN or inf: a lost localisation, the stop
            return None
        raise
    return float(pose[0]), float(pose[1]), float(pose[2])


def _three_numbers(value: object) -> bool:
    """Whether ``value`` is three real numbers (finite or not)."""
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        return False
    return array.shape == (3,) and np.asarray(value).dtype.kind in "fiu"
