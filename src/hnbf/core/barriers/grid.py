"""A leaf of the barrier algebra from an occupancy grid (nav_msgs/OccupancyGrid, issue 24).

The map: a (H, W) array of cells, row i along the grid's y axis and column j along its x
axis (``data[i * width + j]`` of an OccupancyGrid), each a square of side ``resolution`` ρ
[m]. Cell (0, 0)'s outer corner is at the pose ``origin`` = (x₀, y₀, θ₀) (OccupancyGrid's
``info.origin``), so the grid coordinates of a world point p are u = R(−θ₀)(p − o)/ρ [cells]
and cell (i, j) is the square [j, j + 1] × [i, i + 1] in u.

The function. Let O be the union of the occupied (closed) squares and S the signed Euclidean
distance to its boundary: S(p) = dist(p, O) outside O, −dist(p, closure of the complement)
inside. S is 1-Lipschitz. At a cell corner (an integer point of u) the distance to a union of
grid squares is the distance to the nearest corner of those squares, so one
``scipy.ndimage.distance_transform_edt`` on the (H + 1, W + 1) corner lattice (twice: to the
corners of occupied squares, and to those of free squares) gives S exactly at every corner.
The barrier uses the uniform cubic B-spline Ŝ of these corner values,

    Ŝ(u) = Σ_{a,b=0..3} B_a(t_v) B_b(t_u) S[⌊v⌋ − 1 + a, ⌊u⌋ − 1 + b],

with t = u − ⌊u⌋ and B the cubic B-spline weights (non-negative, summing to 1). Ŝ is C² and
its gradient (and Hessian) are those of this piecewise polynomial exactly, so the QP's rows
are the derivatives of the very function it constrains (:func:`hnbf.check_barrier` passes).
Then

* ``metric="squared"`` (default): h(p) = Ŝ(p)|Ŝ(p)| − d² [m²], ∇h = 2|Ŝ|∇Ŝ: the units of
  :class:`~hnbf.DiskBarrier` and :class:`~hnbf.PointSetBarrier` (eq. (9)), so a min with
  LIDAR points compares like with like;
* ``metric="distance"``: h(p) = Ŝ(p) − d [m], ∇h = ∇Ŝ (a unit gradient far from ties).

Both have the safe set {Ŝ ≥ d}.

The error bound. Because the weights are non-negative and sum to 1, and S is 1-Lipschitz and
exact at the corners, |Ŝ(p) − S(p)| ≤ Σ B_a B_b ‖p − q_ab‖ ≤ β ρ with
β = 4[(23/48)² √0.5 + 2 (23/48)(1/48) √2.5 + (1/48)² √4.5] ≈ 0.7794 (the sum is largest at a
cell's centre; :data:`ERROR_BOUND` = 0.78). Hence h ≥ 0 implies the true clearance
dist(p, O) ≥ d − βρ, and a safe distance d + βρ guarantees d. The B-spline reproduces affine
functions, so along a straight wall (S affine) the error is 0.

The curvature bound (sampled-data control, :mod:`hnbf.core.sampled`). Write Δ_u, Δ_v for the
first differences of the corner values along u and v. The derivative weights of the cubic
B-spline are differences of the quadratic B-spline weights N (non-negative, summing to 1), and
its second-derivative weights are (1 − t, t) on the second differences:

    Ŝ_u = Σ_a B_a(t_v) Σ_b N_b(t_u) Δ_u S[a, b],
    Ŝ_uu = Σ_a B_a(t_v) [(1 − t_u) Δ²_u S[a, 0] + t_u Δ²_u S[a, 1]],
    Ŝ_uv = Σ_a N_a(t_v) Σ_b N_b(t_u) Δ_u Δ_v S[a, b],

so |Ŝ_u| ≤ D_u = max |Δ_u S|, |Ŝ_uu| ≤ D_uu = max |Δ²_u S|, |Ŝ_uv| ≤ D_uv = max |Δ_u Δ_v S|
(and the same along v), maxima over the whole corner lattice. Hence, for every p in the clamp
box (below), ‖∇Ŝ‖ ≤ G₁ = √(D_u² + D_v²) [1] (≤ √2: S is 1-Lipschitz) and, as the spectral norm
of a symmetric 2 × 2 matrix grows with the size of its entries,
‖∇²Ŝ‖ ≤ G₂ = (m + √(m² + D_uv²)) / ρ [1/m] with m = (D_uu + D_vv)/2
(:attr:`OccupancyGridBarrier.curvature`, computed once; over the stencils a disk of radius r
can use, :meth:`OccupancyGridBarrier.local_curvature`, far smaller along straight walls).
For h = Ŝ|Ŝ| − d², ∇²h = 2 sign(Ŝ) ∇Ŝ∇Ŝᵀ + 2|Ŝ| ∇²Ŝ, so ‖∇²h‖ ≤ 2G₁² + 2|Ŝ|G₂ and, where Ŝ > 0,
λ_max(−∇²h) ≤ 2|Ŝ|G₂ (:meth:`OccupancyGridBarrier.hessian_bounds`); along a path of length r,
|Ŝ| ≤ |Ŝ(p)| + G₁ r. With ``unknown="occupied"`` the set {Ŝ > −0.2ρ} lies inside the clamp box
(its edge is one cell deep in the occupied padding, where S ≤ −ρ and Ŝ ≤ −0.22ρ), so the bounds
hold on an open set around the safe set {h ≥ 0}, which is what the sampled-data theorem needs.
With ``unknown="free"`` the continuation beyond the band has a kink (no curvature bound), and a
sampled-data filter refuses such a grid.

Unknown cells (−1) are occupied by default ("unseen is not free", ``unknown="occupied"``)
or free (``unknown="free"``); outside the map counts as unknown. The corner lattice is padded
by two cells of that kind, so the bound holds within one cell around the map; beyond it, h is
continued from the nearest point c of that band: Ŝ(c) − ‖p − c‖ when outside is occupied,
√(‖p − c‖² + Ŝ(c)²) when it is free (both never above the true distance by more than βρ).

scipy is imported only when a grid barrier is built, so ``import hnbf`` stays light.
"""

from __future__ import annotations

import math
from typing import Any, Literal, NamedTuple

import numpy as np
import numpy.typing as npt

from hnbf._typing import ArrayLike, FloatArray
from hnbf._validation import as_matrix, as_scalar, as_vector
from hnbf.core.barriers.leaves import SmoothLeaf
from hnbf.errors import DimensionError, InvalidParameterError

__all__ = [
    "ERROR_BOUND", "GridCurvature", "LocalCurvature", "OccupancyGridBarrier",
    "signed_distance_corners", "stencil_curvature",
]  # fmt: skip

ERROR_BOUND = 0.78
"""β: |Ŝ − S| ≤ β ρ everywhere within a cell of the map [cells]; the exact sup is ≈ 0.7794."""

DEFAULT_THRESHOLD = 65.0
"""A cell is occupied when its value is ≥ this [%]: map_server's ``occupied_thresh`` 0.65."""

PAD = 2
"""Cells of the outside kind (unknown) added around the map before the distance transform."""

Unknown = Literal["occupied", "free"]
Metric = Literal["squared", "distance"]
BoolArray = npt.NDArray[np.bool_]


def _weights(t: float) -> tuple[float, float, float, float]:
    """Cubic B-spline weights B_0..B_3 at t ∈ [0, 1)."""
    s = 1.0 - t
    t2 = t * t
    t3 = t2 * t
    return (s * s * s / 6.0, (3.0 * t3 - 6.0 * t2 + 4.0) / 6.0,
            (-3.0 * t3 + 3.0 * t2 + 3.0 * t + 1.0) / 6.0, t3 / 6.0)  # fmt: skip


def _slopes(t: float) -> tuple[float, float, float, float]:
    """dB_a/dt at t."""
    s = 1.0 - t
    t2 = t * t
    return (-0.5 * s * s, 1.5 * t2 - 2.0 * t, -1.5 * t2 + t + 0.5, 0.5 * t2)


def _curvatures(t: float) -> tuple[float, float, float, float]:
    """d²B_a/dt² at t."""
    return (1.0 - t, 3.0 * t - 2.0, 1.0 - 3.0 * t, t)


def _weight_rows(t: FloatArray) -> tuple[FloatArray, FloatArray]:
    """B_a(t) and dB_a/dt for an array t (N,), each (N, 4)."""
    s = 1.0 - t
    t2 = t * t
    t3 = t2 * t
    w = np.stack(
        (s * s * s / 6.0, (3.0 * t3 - 6.0 * t2 + 4.0) / 6.0,
         (-3.0 * t3 + 3.0 * t2 + 3.0 * t + 1.0) / 6.0, t3 / 6.0), axis=1,
    )  # fmt: skip
    dw = np.stack((-0.5 * s * s, 1.5 * t2 - 2.0 * t, -1.5 * t2 + t + 0.5, 0.5 * t2), axis=1)
    return w, dw


def signed_distance_corners(occupied: BoolArray) -> FloatArray:
    """The exact signed distance S [cells] at the (H + 1, W + 1) corners of a (H, W) grid.

    S(q) = dist(q, O) − dist(q, F) with O (F) the union of the occupied (free) closed squares:
    at an integer point q the distance to a union of unit grid squares is the distance to
    their nearest corner, one Euclidean distance transform of each corner mask. A corner
    touching both kinds of cell is on the boundary (S = 0). Outside the array nothing is
    assumed: pad the grid first when the outside matters.
    """
    from scipy import ndimage  # only when a grid barrier is built: import hnbf stays light

    rows, cols = occupied.shape
    touches_occupied = np.zeros((rows + 1, cols + 1), dtype=bool)
    touches_free = np.zeros((rows + 1, cols + 1), dtype=bool)
    free = ~occupied
    for di in (0, 1):
        for dj in (0, 1):
            touches_occupied[di : di + rows, dj : dj + cols] |= occupied
            touches_free[di : di + rows, dj : dj + cols] |= free
    if not touches_occupied.any():
        return np.full((rows + 1, cols + 1), math.inf)
    if not touches_free.any():
        return np.full((rows + 1, cols + 1), -math.inf)
    outside = np.asarray(ndimage.distance_transform_edt(~touches_occupied), dtype=np.float64)
    inside = np.asarray(ndimage.distance_transform_edt(~touches_free), dtype=np.float64)
    signed: FloatArray = outside - inside
    return signed


class GridCurvature(NamedTuple):
    """Global derivative bounds of the spline Ŝ over the clamp box (see the module docstring).

    Attributes:
        slope: G₁ ≥ ‖∇Ŝ(p)‖ [1] (m per m).
        curvature: G₂ ≥ ‖∇²Ŝ(p)‖ [1/m].
    """

    slope: float
    curvature: float


def stencil_curvature(field: FloatArray, resolution: float) -> tuple[FloatArray, FloatArray]:
    """G₁ and G₂ (module docstring) of every 4 × 4 stencil of the corner values ``field``
    [cells]: entry (a, b) bounds ‖∇Ŝ‖ [1] and ‖∇²Ŝ‖ [1/m] wherever Ŝ uses the corners
    field[a : a + 4, b : b + 4], from the differences inside that block; zeros for a constant
    (infinite) field."""
    from numpy.lib.stride_tricks import sliding_window_view as windows

    shape = (field.shape[0] - 3, field.shape[1] - 3)
    if not np.isfinite(field).all():
        return np.zeros(shape), np.zeros(shape)

    def largest(differences: FloatArray, size: tuple[int, int]) -> FloatArray:
        result: FloatArray = windows(np.abs(differences), size).max(axis=(2, 3))
        return result

    first_u = largest(np.diff(field, axis=1), (4, 3))
    first_v = largest(np.diff(field, axis=0), (3, 4))
    mean = largest(np.diff(field, 2, axis=1), (4, 2))
    mean += largest(np.diff(field, 2, axis=0), (2, 4))
    mean *= 0.5
    mixed = largest(np.diff(np.diff(field, axis=0), axis=1), (3, 3))
    slope: FloatArray = np.hypot(first_u, first_v)
    curvature: FloatArray = (mean + np.hypot(mean, mixed)) / resolution
    return slope, curvature


class LocalCurvature:
    """G₁ and G₂ over the disk of radius r around a point, looked up in O(1).

    The stencils a point within r of p can use have first corners within k = ⌈r/ρ⌉ + 1 of
    p's (⌊u⌋ moves by at most ⌈r/ρ⌉, and the clamp is monotone), so a maximum filter of
    width 2k + 1 over :func:`stencil_curvature` bounds them all; computed once per radius.

    Args:
        barrier: the grid.
        radius: r ≥ 0 [m].
    """

    __slots__ = ("_barrier", "_curvature", "_slope")

    def __init__(self, barrier: OccupancyGridBarrier, radius: float) -> None:
        from scipy import ndimage

        reach = math.ceil(radius / barrier.resolution) + 1 if math.isfinite(radius) else None
        slope, curvature = stencil_curvature(barrier._field, barrier.resolution)
        if reach is None or 2 * reach + 1 >= max(slope.shape):
            slope = np.full_like(slope, slope.max(initial=0.0))
            curvature = np.full_like(curvature, curvature.max(initial=0.0))
        else:
            slope = ndimage.maximum_filter(slope, size=2 * reach + 1, mode="nearest")
            curvature = ndimage.maximum_filter(curvature, size=2 * reach + 1, mode="nearest")
        self._barrier = barrier
        self._slope, self._curvature = slope, curvature

    def at(self, x: float, y: float) -> GridCurvature:
        """(G₁, G₂) over the disk around the world point (x, y) [m]."""
        a, b = self._barrier._stencil(x, y)
        return GridCurvature(float(self._slope[a, b]), float(self._curvature[a, b]))


def _occupancy(grid: ArrayLike, threshold: float, unknown: Unknown) -> BoolArray:
    """The (H, W) occupied mask of an occupancy array (checked)."""
    array = np.asarray(grid)
    if array.ndim != 2 or array.shape[0] < 1 or array.shape[1] < 1:
        raise DimensionError(
            f"grid: got an array of shape {array.shape}, expected a 2-D (height, width) "
            "occupancy array with at least one cell (row i along y, column j along x)"
        )
    if array.dtype == np.bool_:
        mask: BoolArray = array.copy()
        return mask
    if array.dtype.kind not in "iuf":
        raise InvalidParameterError(
            f"grid: got an array of dtype {array.dtype}, expected booleans or occupancy "
            "values in [0, 100] with −1 for unknown (nav_msgs/OccupancyGrid)"
        )
    values = array.astype(np.float64)
    if not np.isfinite(values).all():
        raise InvalidParameterError(
            "grid: got non-finite values (NaN or inf), expected occupancy values in [0, 100] "
            "or −1 for unknown; replace NaN by −1 to mark a cell unknown"
        )
    unknown_cells = values == -1.0
    bad = ~unknown_cells & ((values < 0.0) | (values > 100.0))
    if bad.any():
        where = tuple(int(k) for k in np.argwhere(bad)[0])
        raise InvalidParameterError(
            f"grid: got the value {values[where]:g} at cell {where}, expected occupancy "
            "values in [0, 100] or −1 for unknown (nav_msgs/OccupancyGrid)"
        )
    occupied: BoolArray = values >= threshold
    if unknown == "occupied":
        occupied |= unknown_cells
    return occupied


def _yaw(orientation: Any) -> float:
    """The yaw [rad] of a quaternion message (x, y, z, w)."""
    x, y = float(orientation.x), float(orientation.y)
    z, w = float(orientation.z), float(orientation.w)
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


class OccupancyGridBarrier(SmoothLeaf):
    """Keep a planar point a distance d from the occupied cells of an occupancy grid.

    h(p) = Ŝ(p)|Ŝ(p)| − d² [m²] (``metric="squared"``) or Ŝ(p) − d [m] (``"distance"``),
    with Ŝ the cubic B-spline of the exact signed distance to the occupied squares sampled at
    the cell corners; |Ŝ − S| ≤ :attr:`error_bound` = 0.78 ρ (see the module docstring).
    The state is the position p = (x, y) [m] (dim 2): wrap it in a
    :class:`~hnbf.core.barriers.MappedBarrier` for a robot state (the unicycle's
    :class:`~hnbf.core.barriers.OffsetPointMap`).

    Args:
        grid: (H, W) occupancy array, row i along the map's y axis: booleans (True =
            occupied) or values in [0, 100] with −1 for unknown, as nav_msgs/OccupancyGrid's
            ``data`` reshaped to (height, width).
        resolution: cell side ρ > 0 [m/cell].
        distance: safe distance d ≥ 0 [m].
        origin: pose (x₀, y₀) or (x₀, y₀, θ₀) [m, m, rad] of cell (0, 0)'s outer corner
            (OccupancyGrid's ``info.origin``); default (0, 0, 0).
        threshold: a cell is occupied when its value is ≥ threshold, in (0, 100] (default 65,
            map_server's ``occupied_thresh``); ignored for booleans.
        unknown: ``"occupied"`` (default: unseen is not free) or ``"free"``, for the −1 cells
            and everything outside the map.
        metric: ``"squared"`` (default) or ``"distance"``, see above.

    Raises:
        DimensionError: if ``grid`` is not a non-empty 2-D array or ``origin`` has a length
            other than 2 or 3.
        InvalidParameterError: if a value is NaN, outside [0, 100] and not −1, ρ ≤ 0, d < 0,
            the threshold is outside (0, 100], or ``unknown`` or ``metric`` is not one of
            the names above.
    """

    __slots__ = (
        "_constant", "_cos", "_curvature", "_distance", "_field", "_high", "_limit", "_local",
        "_low", "_metric", "_occupied", "_offset", "_origin", "_resolution", "_sin", "_unknown",
    )  # fmt: skip

    def __init__(
        self,
        grid: ArrayLike,
        resolution: float,
        distance: float,
        *,
        origin: ArrayLike = (0.0, 0.0, 0.0),
        threshold: float = DEFAULT_THRESHOLD,
        unknown: Unknown = "occupied",
        metric: Metric = "squared",
    ) -> None:
        if unknown not in ("occupied", "free"):
            raise InvalidParameterError(
                f"unknown: got {unknown!r}, expected 'occupied' (unseen is not free) or 'free'"
            )
        if metric not in ("squared", "distance"):
            raise InvalidParameterError(
                f"metric: got {metric!r}, expected 'squared' (h = Ŝ|Ŝ| − d² [m²]) or "
                "'distance' (h = Ŝ − d [m])"
            )
        self._resolution = as_scalar(resolution, "resolution", nonnegative=True)
        if self._resolution <= 0.0:
            raise InvalidParameterError(
                f"resolution: got {self._resolution:g}, expected a cell size > 0 [m/cell]"
            )
        self._distance = as_scalar(distance, "distance", nonnegative=True)
        threshold = as_scalar(threshold, "threshold")
        if not 0.0 < threshold <= 100.0:
            raise InvalidParameterError(
                f"threshold: got {threshold:g}, expected an occupancy in (0, 100] "
                "(cells with value ≥ threshold are occupied)"
            )
        pose = as_vector(origin, "origin")
        if pose.shape[0] not in (2, 3):
            raise DimensionError(
                f"origin: got length {pose.shape[0]}, expected (x₀, y₀) or (x₀, y₀, θ₀)"
            )
        theta = float(pose[2]) if pose.shape[0] == 3 else 0.0
        self._origin = np.array([float(pose[0]), float(pose[1]), theta])
        self._origin.setflags(write=False)
        self._cos, self._sin = math.cos(theta), math.sin(theta)
        self._unknown: Unknown = unknown
        self._metric: Metric = metric
        occupied = _occupancy(grid, threshold, unknown)
        occupied.setflags(write=False)
        self._occupied = occupied
        padded = np.pad(occupied, PAD, constant_values=unknown == "occupied")
        field = signed_distance_corners(padded)
        field.setflags(write=False)
        # A map without an occupied (or without a free) cell: Ŝ = +∞ (−∞) and ∇Ŝ = 0.
        self._constant: float | None = float(field[0, 0]) if np.isinf(field[0, 0]) else None
        self._field = field  # corner (a, b) at u = (b − PAD, a − PAD) [cells]
        rows, cols = occupied.shape
        # The stencil of u needs corners ⌊u⌋ − 1 … ⌊u⌋ + 2: u in [1 − PAD, size + PAD − 1].
        self._low = 1.0 - PAD
        self._high = (float(cols + PAD - 1), float(rows + PAD - 1))
        self._limit = (cols + 2 * PAD - 3, rows + 2 * PAD - 3)  # the largest ⌊u⌋ + PAD − 1
        self._offset = self._distance * self._distance
        slope, curvature = stencil_curvature(field, self._resolution)
        self._curvature = GridCurvature(
            float(slope.max(initial=0.0)), float(curvature.max(initial=0.0))
        )
        self._local: dict[float, LocalCurvature] = {}

    @classmethod
    def from_message(
        cls,
        message: Any,
        distance: float,
        *,
        threshold: float = DEFAULT_THRESHOLD,
        unknown: Unknown = "occupied",
        metric: Metric = "squared",
    ) -> OccupancyGridBarrier:
        """The barrier of a nav_msgs/OccupancyGrid message (ROS 1, ROS 2 or rosbags).

        Read by duck typing: ``info.resolution``, ``info.width``, ``info.height``,
        ``info.origin.position`` (x, y) and ``info.origin.orientation`` (its yaw), and
        ``data`` (row-major int8, ``data[i * width + j]``; a sequence, array or bytes).

        Raises:
            InvalidParameterError: if a field is missing (not an OccupancyGrid).
            DimensionError: if ``data`` does not hold width × height cells.
        """
        try:
            info = message.info
            resolution = float(info.resolution)
            width, height = int(info.width), int(info.height)
            position = info.origin.position
            x0, y0 = float(position.x), float(position.y)
            theta = _yaw(info.origin.orientation)
            data = message.data
        except AttributeError as error:
            raise InvalidParameterError(
                f"message: got a {type(message).__name__} without {error.name or 'a field'!r}, "
                "expected a nav_msgs/OccupancyGrid (info.resolution, info.width, info.height, "
                "info.origin, data)"
            ) from error
        if isinstance(data, (bytes, bytearray, memoryview)):
            cells = np.frombuffer(bytes(data), dtype=np.int8)
        else:
            cells = np.asarray(data)
        if cells.ndim != 1 or cells.shape[0] != width * height:
            raise DimensionError(
                f"message.data: got {cells.size} cells in shape {cells.shape}, expected "
                f"width × height = {width} × {height} = {width * height} cells"
            )
        grid = cells.astype(np.int16).reshape(height, width)
        return cls(
            grid,
            resolution,
            distance,
            origin=(x0, y0, theta),
            threshold=threshold,
            unknown=unknown,
            metric=metric,
        )

    @property
    def dim(self) -> int:
        return 2

    @property
    def occupied(self) -> BoolArray:
        """The (H, W) occupied mask the barrier uses (read-only, unknown resolved)."""
        return self._occupied

    @property
    def resolution(self) -> float:
        """Cell side ρ [m/cell]."""
        return self._resolution

    @property
    def distance(self) -> float:
        """Safe distance d [m]."""
        return self._distance

    @property
    def origin(self) -> FloatArray:
        """Pose (x₀, y₀, θ₀) [m, m, rad] of cell (0, 0)'s outer corner."""
        return self._origin

    @property
    def unknown(self) -> Unknown:
        """How unknown cells and the outside count: ``"occupied"`` or ``"free"``."""
        return self._unknown

    @property
    def metric(self) -> Metric:
        """``"squared"`` (h = Ŝ|Ŝ| − d²) or ``"distance"`` (h = Ŝ − d)."""
        return self._metric

    @property
    def error_bound(self) -> float:
        """β ρ [m]: |Ŝ(p) − S(p)| ≤ β ρ within one cell of the map, β = :data:`ERROR_BOUND`."""
        return ERROR_BOUND * self._resolution

    @property
    def curvature(self) -> GridCurvature:
        """G₁ ≥ ‖∇Ŝ‖ [1] and G₂ ≥ ‖∇²Ŝ‖ [1/m] over the clamp box (the map and a band of one
        cell around it), from the corner values' differences (module docstring)."""
        return self._curvature

    def local_curvature(self, radius: float) -> LocalCurvature:
        """G₁ and G₂ over disks of radius r [m] (:class:`LocalCurvature`, made once per r):
        far tighter than :attr:`curvature` away from the obstacles' corners and ridges (along
        a straight wall S is affine and both differences vanish)."""
        local = self._local.get(radius)
        if local is None:
            local = self._local[radius] = LocalCurvature(self, radius)
        return local

    def _stencil(self, x: float, y: float) -> tuple[int, int]:
        """The first corner (row, column) of the stencil Ŝ uses at the world point (x, y)."""
        located = self._locate(x, y)
        return located[5], located[4]

    def _locate(self, x: float, y: float) -> tuple[float, float, float, float, int, int]:
        """(u, v) [cells] of the world point (x, y), its clamp (c_u, c_v) into the band and
        the first stencil corner column and row."""
        origin = self._origin
        dx, dy = x - float(origin[0]), y - float(origin[1])
        scale = 1.0 / self._resolution
        c, s = self._cos, self._sin
        u, v = (c * dx + s * dy) * scale, (c * dy - s * dx) * scale
        low, (high_u, high_v) = self._low, self._high
        cu = low if u < low else (high_u if u > high_u else u)
        cv = low if v < low else (high_v if v > high_v else v)
        first_u = min(max(math.floor(cu) + PAD - 1, 0), self._limit[0])
        first_v = min(max(math.floor(cv) + PAD - 1, 0), self._limit[1])
        return u, v, cu, cv, first_u, first_v

    def hessian_bounds(
        self, signed_bound: float, curvature: GridCurvature | None = None
    ) -> tuple[float, float]:
        """(H⁻, H) with λ_max(−∇²h) ≤ H⁻ and ‖∇²h‖ ≤ H wherever |Ŝ| ≤ σ = ``signed_bound``
        [m] in the clamp box (and, for H⁻ with ``metric="squared"`` and d > 0, where Ŝ > 0:
        an open set around the safe set), from ``curvature`` (default :attr:`curvature`; a
        :meth:`local_curvature` bounds a disk):

        * ``metric="squared"``: ∇²h = 2 sign(Ŝ)∇Ŝ∇Ŝᵀ + 2|Ŝ|∇²Ŝ, so H = 2G₁² + 2σG₂ and
          H⁻ = 2σG₂, plus 2G₁² when d = 0 (the safe set then touches Ŝ < 0) [1];
        * ``metric="distance"``: ∇²h = ∇²Ŝ, H = H⁻ = G₂ [1/m].
        """
        slope, bound = self._curvature if curvature is None else curvature
        if self._metric == "distance":
            return bound, bound
        outer = 2.0 * slope * slope
        spread = 2.0 * signed_bound * bound
        return (spread + outer if self._distance == 0.0 else spread), spread + outer

    def value_and_gradient(self, x: ArrayLike) -> tuple[float, FloatArray]:
        """h(p) and ∇h(p) (2,) at one world point in one pass (the leaf's ``value`` and
        ``gradient``, which use the same pass)."""
        point = as_vector(x, "x", 2)
        h, gx, gy, _ = self.evaluate(float(point[0]), float(point[1]))
        return h, np.array((gx, gy))

    def evaluate(self, x: float, y: float) -> tuple[float, float, float, float]:
        """(h, ∂h/∂x, ∂h/∂y, Ŝ) [m² or m, …, m] at the world point (x, y) [m], in one pass of
        Python floats over the 4 × 4 stencil (no small arrays: about 3 µs)."""
        signed, gx, gy = self._signed_pass(x, y)
        if self._metric == "squared":
            size = abs(signed)
            if self._constant is not None:
                return signed * size - self._offset, 0.0, 0.0, signed
            slope = 2.0 * size
            return signed * size - self._offset, slope * gx, slope * gy, signed
        return signed - self._distance, gx, gy, signed

    def _signed_pass(self, x: float, y: float) -> tuple[float, float, float]:
        """Ŝ [m] and ∇_p Ŝ at (x, y): :meth:`_signed` to order 1, in Python floats."""
        if self._constant is not None:
            return self._constant, 0.0, 0.0
        u, v, cu, cv, first_u, first_v = self._locate(x, y)
        c, s = self._cos, self._sin
        tu, tv = cu - (first_u - PAD + 1), cv - (first_v - PAD + 1)
        w0, w1, w2, w3 = _weights(tu)
        d0, d1, d2, d3 = _slopes(tu)
        wv, dv = _weights(tv), _slopes(tv)
        block = self._field[first_v : first_v + 4, first_u : first_u + 4].tolist()
        value = gu = gv = 0.0
        for a in range(4):
            r0, r1, r2, r3 = block[a]
            along = w0 * r0 + w1 * r1 + w2 * r2 + w3 * r3
            value += wv[a] * along
            gu += wv[a] * (d0 * r0 + d1 * r1 + d2 * r2 + d3 * r3)
            gv += dv[a] * along
        ru, rv = u - cu, v - cv  # the part beyond the band [cells]
        if ru != 0.0 or rv != 0.0:
            value, gu, gv = self._continued(value, gu, gv, ru, rv)
        return value * self._resolution, c * gu - s * gv, s * gu + c * gv

    def _continued(
        self, value: float, gu: float, gv: float, ru: float, rv: float
    ) -> tuple[float, float, float]:
        """Ŝ and ∇_u Ŝ [cells] beyond the band, from those at the nearest band point c and
        the offset (ru, rv) = u − c ≠ 0: Ŝ(c) − ‖u − c‖ (outside occupied) or
        √(‖u − c‖² + Ŝ(c)²) (outside free), with the clamp's Jacobian."""
        gu, gv = (gu if ru == 0.0 else 0.0), (gv if rv == 0.0 else 0.0)  # J of the clamp
        r = math.hypot(ru, rv)
        if self._unknown == "occupied":  # Ŝ(c) − ‖p − c‖
            return value - r, gu - ru / r, gv - rv / r
        inner = value
        value = math.sqrt(r * r + inner * inner)
        return value, (ru + inner * gu) / value, (rv + inner * gv) / value

    # -- the signed distance Ŝ and its derivatives ---------------------------------------

    def _grid_point(self, x: FloatArray) -> tuple[float, float]:
        """u = R(−θ₀)(p − o)/ρ [cells]."""
        dx = float(x[0]) - float(self._origin[0])
        dy = float(x[1]) - float(self._origin[1])
        scale = 1.0 / self._resolution
        return (self._cos * dx + self._sin * dy) * scale, (self._cos * dy - self._sin * dx) * scale

    def _spline(
        self, u: float, v: float, order: int
    ) -> tuple[float, tuple[float, float], tuple[float, float, float]]:
        """Ŝ [cells] at (u, v) in the clamp box, ∇_u Ŝ and (Ŝ_uu, Ŝ_uv, Ŝ_vv) up to ``order``."""
        fu, fv = math.floor(u), math.floor(v)
        cu = min(max(int(fu) + PAD - 1, 0), self._limit[0])  # first stencil corner column
        cv = min(max(int(fv) + PAD - 1, 0), self._limit[1])
        tu, tv = u - (cu - PAD + 1), v - (cv - PAD + 1)
        block = self._field[cv : cv + 4, cu : cu + 4]
        wu, wv = np.array(_weights(tu)), np.array(_weights(tv))
        along_u = block @ wu  # (4,): Σ_b B_b(t_u) S[a, b]
        value = float(wv @ along_u)
        if order == 0:
            return value, (0.0, 0.0), (0.0, 0.0, 0.0)
        du, dv = np.array(_slopes(tu)), np.array(_slopes(tv))
        slope_u = block @ du
        gradient = (float(wv @ slope_u), float(dv @ along_u))
        if order == 1:
            return value, gradient, (0.0, 0.0, 0.0)
        ddu, ddv = np.array(_curvatures(tu)), np.array(_curvatures(tv))
        hessian = (float(wv @ (block @ ddu)), float(dv @ slope_u), float(ddv @ along_u))
        return value, gradient, hessian

    def _signed(self, x: FloatArray, order: int) -> tuple[float, FloatArray, FloatArray]:
        """Ŝ [m], ∇_p Ŝ (2,) and ∇²_p Ŝ (2, 2) [1/m] at the world point x, up to ``order``."""
        if self._constant is not None:  # nothing occupied (+∞) or nothing free (−∞)
            return self._constant, np.zeros(2), np.zeros((2, 2))
        u, v = self._grid_point(x)
        low, (high_u, high_v) = self._low, self._high
        cu, cv = min(max(u, low), high_u), min(max(v, low), high_v)
        value, (gu, gv), (huu, huv, hvv) = self._spline(cu, cv, order)
        ru, rv = u - cu, v - cv  # the part beyond the band [cells]
        if ru != 0.0 or rv != 0.0:
            value, gu, gv = self._continued(value, gu, gv, ru, rv)
            order = min(order, 1)  # beyond the band: the Hessian by differences (_hessian)
        scale = self._resolution
        c, s = self._cos, self._sin
        gradient = np.array([c * gu - s * gv, s * gu + c * gv])  # R(θ₀) ∇_u Ŝ
        hessian = np.zeros((2, 2))
        if order >= 2:
            local = np.array([[huu, huv], [huv, hvv]]) / scale
            rotation = np.array([[c, -s], [s, c]])
            hessian = rotation @ local @ rotation.T
        return value * scale, gradient, hessian

    def signed_distance(self, x: ArrayLike) -> float:
        """Ŝ(p) [m]: the smoothed signed distance to the occupied cells (negative inside)."""
        point = as_vector(x, "x", 2)
        return self._signed_pass(float(point[0]), float(point[1]))[0]

    def signed_distances(self, points: ArrayLike) -> FloatArray:
        """Ŝ at many points (N, 2) at once [m], shape (N,) (the same floats up to rounding)."""
        return self._many(as_matrix(points, "points", (None, 2)))[0]

    def values(self, points: ArrayLike) -> FloatArray:
        """h at many points (N, 2), shape (N,), vectorised."""
        signed = self._many(as_matrix(points, "points", (None, 2)))[0]
        return self._h(signed)

    def gradients(self, points: ArrayLike) -> FloatArray:
        """∇h at many points (N, 2), shape (N, 2), vectorised."""
        signed, gradient = self._many(as_matrix(points, "points", (None, 2)))
        if self._constant is not None:
            return gradient
        return self._dh(signed)[:, None] * gradient

    def _h(self, signed: FloatArray) -> FloatArray:
        if self._metric == "squared":
            result: FloatArray = signed * np.abs(signed) - self._offset
            return result
        return signed - self._distance

    def _dh(self, signed: FloatArray) -> FloatArray:
        if self._metric == "squared":
            slope: FloatArray = 2.0 * np.abs(signed)
            return slope
        return np.ones_like(signed)

    def _many(self, points: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Ŝ (N,) [m] and ∇Ŝ (N, 2) at world points, vectorised (band continuation too)."""
        if self._constant is not None:
            return np.full(points.shape[0], self._constant), np.zeros((points.shape[0], 2))
        delta = points - self._origin[:2]
        c, s = self._cos, self._sin
        scale = 1.0 / self._resolution
        u = (c * delta[:, 0] + s * delta[:, 1]) * scale
        v = (c * delta[:, 1] - s * delta[:, 0]) * scale
        cu = np.clip(u, self._low, self._high[0])
        cv = np.clip(v, self._low, self._high[1])
        first_u = np.clip(np.floor(cu).astype(np.intp) + PAD - 1, 0, self._limit[0])
        first_v = np.clip(np.floor(cv).astype(np.intp) + PAD - 1, 0, self._limit[1])
        wu, du = _weight_rows(cu - (first_u - PAD + 1))
        wv, dv = _weight_rows(cv - (first_v - PAD + 1))
        steps = np.arange(4)
        blocks = self._field[
            (first_v[:, None] + steps)[:, :, None], (first_u[:, None] + steps)[:, None, :]
        ]  # (N, 4, 4)
        along_u = np.einsum("nab,nb->na", blocks, wu)
        value = np.einsum("na,na->n", wv, along_u)
        gu = np.einsum("na,nab,nb->n", wv, blocks, du)
        gv = np.einsum("na,na->n", dv, along_u)
        ru, rv = u - cu, v - cv
        beyond = (ru != 0.0) | (rv != 0.0)
        if beyond.any():
            gu = np.where(ru == 0.0, gu, 0.0)
            gv = np.where(rv == 0.0, gv, 0.0)
            r = np.hypot(ru, rv)
            safe_r = np.where(beyond, r, 1.0)
            if self._unknown == "occupied":
                value = np.where(beyond, value - r, value)
                gu = np.where(beyond, gu - ru / safe_r, gu)
                gv = np.where(beyond, gv - rv / safe_r, gv)
            else:
                continued = np.sqrt(r * r + value * value)
                safe = np.where(beyond, continued, 1.0)
                gu = np.where(beyond, (ru + value * gu) / safe, gu)
                gv = np.where(beyond, (rv + value * gv) / safe, gv)
                value = np.where(beyond, continued, value)
        gradient = np.column_stack((c * gu - s * gv, s * gu + c * gv))
        signed: FloatArray = value * self._resolution
        return signed, gradient

    # -- the leaf ------------------------------------------------------------------------

    def _value(self, x: FloatArray, t: float) -> float:
        return self.evaluate(float(x[0]), float(x[1]))[0]

    def _gradient(self, x: FloatArray, t: float) -> FloatArray:
        _, gx, gy, _ = self.evaluate(float(x[0]), float(x[1]))
        return np.array((gx, gy))

    def _hessian(self, x: FloatArray, t: float) -> FloatArray:
        u, v = self._grid_point(x)
        if self._constant is not None:
            return np.zeros((2, 2))
        if not (self._low <= u <= self._high[0] and self._low <= v <= self._high[1]):
            return super()._hessian(x, t)  # the band's continuation: central differences
        signed, gradient, hessian = self._signed(x, 2)
        if self._metric == "squared":
            # ∇²(Ŝ|Ŝ|) = 2|Ŝ| ∇²Ŝ + 2 sign(Ŝ) ∇Ŝ ∇Ŝᵀ
            sign = 1.0 if signed >= 0.0 else -1.0
            result: FloatArray = 2.0 * abs(signed) * hessian + 2.0 * sign * np.outer(
                gradient, gradient
            )
            return result
        return hessian

    def __repr__(self) -> str:
        rows, cols = self._occupied.shape
        return (
            f"OccupancyGridBarrier({rows}x{cols} cells of {self._resolution:g} m, "
            f"distance={self._distance:g}, unknown={self._unknown!r}, metric={self._metric!r})"
        )
