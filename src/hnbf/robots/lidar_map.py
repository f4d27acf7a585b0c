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

**Sampled data** (``control_period`` T, latency τ, Θ = T + τ; :mod:`hnbf.core.sampled`). The
map pose is the call's, so the map row's τ is the latency alone (the scan's age delays the
point rows only). With V = ‖(v̄, l ω̄)‖ ≥ ‖ṗ‖, ‖p̈‖ = |ω| ‖ṗ‖ ≤ ω̄ V, and over the disk of
radius ΘV around p (where the NID point stays within the horizon) the grid's local bounds
G₁ ≥ ‖∇Ŝ‖, G₂ ≥ ‖∇²Ŝ‖ (:meth:`~hnbf.OccupancyGridBarrier.local_curvature`):

    σ = |Ŝ(p)| + G₁ΘV ≥ |Ŝ|,   G = 2σG₁ ≥ ‖∇h_map‖,
    H = 2G₁² + 2σG₂ ≥ ‖∇²h_map‖,   H⁻ = 2σG₂ ≥ λ_max(−∇²h_map) where Ŝ > 0 (+2G₁² if d = 0),

so ḣ_map = ∇h_mapᵀṗ gives S_map = G V, ḧ_map = ṗᵀ∇²h_map ṗ + ∇h_mapᵀp̈ gives
M⁻_map = H⁻V² + G ω̄ V, and d/ds of ∇h_map(p(s))ᵀ R(θ(s)) L⁻¹u (u held, the state moving under
any admissible input) gives M×_map = H V² + G ω̄ V. The row is

    2 q_mapᵀ L⁻¹ u ≥ −min(α(h_map), −a* − τ M×_map),

a* = :func:`held_slope` (h_map − τS_map, S_map, M⁻_map, T), the least slope after the latency
that keeps h_map ≥ 0 on the held interval given |ḣ_map| ≤ S_map and ḧ_map ≥ −M⁻_map: the
row of :func:`~hnbf.core.sampled.sampled_decay` where M⁻T ≤ 2(S_map − h_map/T), tighter
beyond (at a ridge of Ŝ, between two walls, M⁻ is large but the slope never falls below
−S_map), and α(h_map) alone as T → 0 (the continuous row). These bounds hold on {Ŝ > −0.2ρ},
an open set around
{h_map ≥ 0} inside the grid's clamp box (``unknown="occupied"``), which is all the held-interval
theorem uses (up to the first instant h_map < 0, which it rules out). A
:class:`~hnbf.SmoothBarrier` with ``hessian_bound`` H gives G = ‖∇h_map(p)‖ + HΘV and
H⁻ = H. The map row joins the QP when h_map ≤ Θ S_map (it could reach 0 within the horizon;
otherwise h_map(t) ≥ h_map − (t − t_k) S_map > 0 on the whole horizon and it needs no row),
and the point rows kept beside it are those with h_i ≤ max(h + ε, R),
R = (d + (Θ + age)(V + w̄))² − d² the points' widened margin: every component that can
decide the sign of h within Θ has its row.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from hnbf._typing import ArrayLike, FloatArray
from hnbf._validation import as_vector
from hnbf.core.barriers.grid import OccupancyGridBarrier
from hnbf.core.barriers.leaves import SmoothBarrier, SmoothLeaf
from hnbf.core.sampled import SampledData
from hnbf.errors import DimensionError, InvalidParameterError

if TYPE_CHECKING:
    from hnbf.core.barriers.grid import LocalCurvature
    from hnbf.core.filtering.result import FilterResult

__all__ = [
    "MAP_LEAF", "JoinedRows", "MapRow", "StaticMap", "describe", "held_slope", "holds", "map_pose",
    "slack",
]  # fmt: skip

MAP_LEAF: tuple[int, ...] = (-1,)
"""The leaf path of the static map's row in a LIDAR result's ``active.leaves`` (the point
rows are (i,), i ≥ 0, the index of the point)."""

IntArray = np.ndarray[Any, np.dtype[np.intp]]


@dataclass(frozen=True)
class MapRow:
    """The map's row at one pose: h_map(p) [m²], q_map = ½ R(−θ)∇h_map(p) [m] (robot frame;
    for a leaf other than a grid NaN until :meth:`StaticMap.with_gradient`), the NID point p
    [m] in the map frame, θ, and a grid's Ŝ(p) [m] (NaN for another leaf)."""

    h: float
    qx: float
    qy: float
    point: tuple[float, float]
    theta: float
    signed: float = math.nan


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
        right: each row's right-hand side (α(h_i), or the sampled one) when
            :meth:`StaticMap.join` was given them, else None [m²/s].
    """

    qx: FloatArray
    qy: FloatArray
    h: FloatArray
    index: IntArray
    time_derivatives: FloatArray
    h_min: float
    map_row: MapRow
    map_kept: bool
    right: FloatArray | None = None


class StaticMap:
    """A static map leaf and the NID offset: the map's row of QP (14) at a map-frame pose.

    Args:
        barrier: a smooth 2-D leaf h_map(p) over map-frame positions [m], in m² (an
            :class:`~hnbf.OccupancyGridBarrier` with ``metric="squared"``); time-invariant
            (evaluated at t = 0).
        nid_offset: l > 0 [m].
        timing: the sampled-data timing (``control_period``), or None.
        motion: (V, ω̄) of the NID point under the input bounds [m/s, rad/s] (with
            ``timing``).

    Raises:
        InvalidParameterError: if ``barrier`` is not a :class:`~hnbf.core.barriers.SmoothLeaf`,
            or is a grid with ``metric="distance"`` (h in m, not m²); with ``timing``, a grid
            with ``unknown="free"`` (no curvature bound beyond its band) or another leaf that
            is not a time-invariant :class:`~hnbf.SmoothBarrier` with ``hessian_bound``.
        DimensionError: if the leaf's state is not 2-D (a position).
    """

    __slots__ = ("_grid", "_hessian_bound", "_local", "_motion", "barrier", "nid_offset", "timing")

    def __init__(
        self,
        barrier: object,
        nid_offset: float,
        timing: SampledData | None = None,
        motion: tuple[float, float] = (0.0, 0.0),
    ) -> None:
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
        grid = barrier if isinstance(barrier, OccupancyGridBarrier) else None
        if grid is not None and grid.metric != "squared":
            raise InvalidParameterError(
                f"static_map: got an OccupancyGridBarrier with metric={grid.metric!r}, "
                "expected metric='squared' (h = Ŝ|Ŝ| − d² [m²], the units of the scan's rows, "
                "so that their min and the almost-active margin ε compare like with like)"
            )
        self.barrier: SmoothLeaf = barrier
        self.nid_offset = nid_offset
        self.timing = timing
        self._motion = motion
        self._grid = grid
        self._local: LocalCurvature | None = None
        self._hessian_bound = math.nan
        if timing is None:
            return
        if grid is not None:
            if grid.unknown != "occupied":
                raise InvalidParameterError(
                    "static_map: got an OccupancyGridBarrier with unknown='free' and a "
                    "control_period, expected unknown='occupied': beyond the map's band the "
                    "'free' continuation has a kink, so the sampled margin has no curvature "
                    "bound there; use unknown='occupied' (unseen is not free) or "
                    "control_period=None"
                )
            self._local = grid.local_curvature(timing.horizon * motion[0])
        elif (
            isinstance(barrier, SmoothBarrier)
            and not barrier.time_varying
            and barrier.hessian_bound is not None
        ):
            self._hessian_bound = float(barrier.hessian_bound)
        else:
            raise InvalidParameterError(
                f"static_map: got {barrier!r} with a control_period, expected an "
                "OccupancyGridBarrier or a time-invariant SmoothBarrier(..., hessian_bound=H) "
                "(H ≥ ‖∇²h‖), so that the sampled margin of the map row is bounded"
            )

    def row(self, pose: tuple[float, float, float]) -> MapRow:
        """The map's row at the NID point of the map-frame pose (x [m], y [m], θ [rad]) of
        the robot: h_map, and for a grid q_map and Ŝ too, in one pass
        (:meth:`~hnbf.OccupancyGridBarrier.evaluate`); another leaf's q_map waits for
        :meth:`with_gradient` (a row that is not almost active needs none)."""
        x, y, theta = pose
        l = self.nid_offset
        cos, sin = math.cos(theta), math.sin(theta)
        px, py = x + l * cos, y + l * sin
        if self._grid is not None:
            h, gx, gy, signed = self._grid.evaluate(px, py)
            qx, qy = 0.5 * (cos * gx + sin * gy), 0.5 * (cos * gy - sin * gx)
            return MapRow(h, qx, qy, (px, py), theta, signed)
        h = float(self.barrier.value(np.array((px, py))))
        return MapRow(h, math.nan, math.nan, (px, py), theta)

    def with_gradient(self, row: MapRow) -> MapRow:
        """``row`` with q_map = ½ R(−θ)∇h_map(p) (``row`` itself when it has it)."""
        if not math.isnan(row.qx):
            return row
        cos, sin = math.cos(row.theta), math.sin(row.theta)
        gx, gy = (float(g) for g in self.barrier.gradient(np.array(row.point)))
        return replace(row, qx=0.5 * (cos * gx + sin * gy), qy=0.5 * (cos * gy - sin * gx))

    def sampled(self, row: MapRow, alpha: float) -> tuple[float, float]:
        """The map row's sampled right-hand side min(α(h_map), −a* − τM×) (:func:`held_slope`)
        and its reach Θ S_map [m²] (the module docstring), for a row with its gradient and
        ``alpha`` = α(h_map)."""
        timing = self.timing
        assert timing is not None
        speed, turn = self._motion
        horizon = timing.horizon
        if self._local is not None:
            assert self._grid is not None
            bounds = self._local.at(*row.point)
            sigma = abs(row.signed) + bounds.slope * horizon * speed
            gradient = 2.0 * sigma * bounds.slope
            lower, upper = self._grid.hessian_bounds(sigma, bounds)
        else:
            norm = 2.0 * math.hypot(row.qx, row.qy)  # ‖∇h_map‖ = 2‖q_map‖
            gradient = norm + self._hessian_bound * horizon * speed
            lower = upper = self._hessian_bound
        rate = gradient * speed  # S_map
        bend = gradient * turn * speed
        curvature = lower * speed * speed + bend  # M⁻_map
        drift = upper * speed * speed + bend  # M×_map
        tau = timing.latency
        slope = held_slope(row.h - tau * rate, rate, curvature, timing.control_period)
        return min(alpha, -slope - tau * drift), horizon * rate

    @staticmethod
    def joins(row: MapRow, h_points: float, eps: float, reach: float | None = None) -> bool:
        """Whether the map row is almost active beside points whose least h is ``h_points``:
        h_map ≤ min(h_points, h_map) + ε, i.e. h_map ≤ h_points + ε (a finite h_map); with
        sampled data (``reach`` = Θ S_map) instead h_map ≤ Θ S_map: a map that cannot reach
        0 within the horizon needs no row, since h_map(t) ≥ h_map − (t − t_k) S_map > 0."""
        if reach is not None:
            return row.h <= reach
        return row.h <= h_points + eps and row.h < math.inf

    def join(
        self,
        row: MapRow,
        points: tuple[FloatArray, FloatArray, FloatArray],
        index: IntArray,
        time_derivatives: FloatArray | None,
        h_points: float,
        eps: float,
        *,
        right: FloatArray | None = None,
        map_right: float = math.nan,
        reach: float = -math.inf,
        map_reach: float | None = None,
    ) -> JoinedRows:
        """scan ∧ map: h = min(h_points, h_map); the point rows with h_i ≤ max(h + ε, reach)
        (a subset of those kept against h_points ≥ h) and the map row when it :meth:`joins`.

        Args:
            row: the map's row (:meth:`row`, with :meth:`with_gradient` when it
                :meth:`joins`).
            points: (qx, qy, h) of the scan's almost-active rows.
            index: their point indices.
            time_derivatives: their ∂h_i/∂t, or None (static points).
            h_points: the least h_i of the scan (+inf without points) [m²].
            eps: the almost-active margin ε [m²].
            right: the point rows' right-hand sides, kept alongside (then ``map_right`` is
                the map row's), or None.
            map_right: the map row's right-hand side (with ``right``).
            reach: the points' widened margin R (sampled data) [m²]; −inf without.
            map_reach: the map row's Θ S_map (sampled data, :meth:`sampled`) [m²].
        """
        qx, qy, h = points
        h_min = min(h_points, row.h)
        keep = h <= max(h_min + eps, reach)
        map_kept = self.joins(row, h_points, eps, map_reach)
        derivatives = np.zeros(h.shape[0]) if time_derivatives is None else time_derivatives
        if not keep.all():
            qx, qy, h = qx[keep], qy[keep], h[keep]
            index, derivatives = index[keep], derivatives[keep]
            right = None if right is None else right[keep]
        if map_kept:
            qx, qy, h = _append(qx, row.qx), _append(qy, row.qy), _append(h, row.h)
            index = _append(index, MAP_LEAF[0])
            derivatives = _append(derivatives, 0.0)
            right = None if right is None else _append(right, map_right)
        return JoinedRows(qx, qy, h, index, derivatives, h_min, row, map_kept, right)


def _append(values: Any, last: float) -> Any:
    """``values`` (k,) with ``last`` after it, in one allocation (np.append ravels and copies)."""
    out = np.empty(values.shape[0] + 1, dtype=values.dtype)
    out[:-1] = values
    out[-1] = last
    return out


def held_slope(start: float, speed: float, curvature: float, period: float) -> float:
    """a*: the least initial slope φ'(0) that keeps φ ≥ 0 on [0, T] for every φ with
    φ(0) = ``start`` ≥ 0, |φ'| ≤ S = ``speed`` and φ'' ≥ −M = −``curvature``.

    Such a φ has φ'(s) ≥ max(φ'(0) − sM, −S), so φ ≥ ψ, ψ(0) = φ(0), ψ' = max(a − sM, −S): a
    concave ψ whose least value on [0, T] is at an end, and ψ(T) grows with a. While
    a − TM ≥ −S, ψ(T) = h₀ + Ta − ½T²M, zero at a = −h₀/T + ½TM (the row of
    :func:`hnbf.core.sampled.sampled_decay`); otherwise the slope reaches −S at s₀ = (a + S)/M
    and ψ(T) = h₀ − TS + (a + S)²/(2M), zero at a = −S + √(2M(TS − h₀)). The first applies
    when 2(TS − h₀) ≥ T²M. With h₀ ≥ TS (no drop can reach 0) a* = −S: the row always holds.
    This is the standard row, made tighter where M is large (a ridge of the map's distance,
    where the slope can turn but never beyond −S).
    """
    excess = period * speed - start
    if 2.0 * excess >= period * period * curvature:
        return -start / period + 0.5 * period * curvature
    return -speed + math.sqrt(2.0 * curvature * max(excess, 0.0))


def slack(
    joined: JoinedRows, alphas: FloatArray, v: float, omega: float, offset: float
) -> FloatArray:
    """The slack of every joined row at u_nom = (v, ω): 2 q_iᵀ L⁻¹ u_nom + ∂h_i/∂t + α(h_i)
    = 2 qx_i v + 2 l qy_i ω + ∂h_i/∂t + α(h_i) (``alphas`` the right-hand sides α(h_i) or the
    sampled ones, ``offset`` l [m]); c_i of the planar method for static rows."""
    out: FloatArray = joined.qx * (2.0 * v)
    out += joined.qy * (2.0 * offset * omega)
    out += alphas
    out += joined.time_derivatives
    return out


def holds(joined: JoinedRows, alphas: FloatArray, v: float, omega: float, offset: float) -> bool:
    """Whether u_nom = (v, ω) satisfies every joined row (:func:`slack` ≥ 0)."""
    return bool((slack(joined, alphas, v, omega, offset) >= 0.0).all())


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
