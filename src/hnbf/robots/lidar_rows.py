"""The rows of QP (14) in the robot frame (Alg. 2, eqs. (13)–(15)).

:class:`_LocalRows` is the almost-active set I_ε = {i : |h_i − h| ≤ ε} of one filter call,
h = min_i h_i, with q_i = l e1 − z_i and h_i = ‖q_i‖² − d², built straight from a scan's polar
ranges (:func:`scan_rows`), from explicit robot-frame points (:func:`point_rows`) or from the
stored scan moved into the current frame by eq. (15) (:func:`moved_rows`); q_i is gathered for
I_ε only, and only when a solve needs it. :func:`active_set` gives the rows as a lazy
:class:`~hnbf.core.barriers.ActiveSet`.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from hnbf._typing import FloatArray
from hnbf.core.barriers import ActiveSet
from hnbf.robots.laser_scan import _beam_angles
from hnbf.robots.lidar_inputs import _HALF_COORDINATE_SQUARED, _bound_coordinates
from hnbf.robots.lidar_sampled import almost_active_margin

if TYPE_CHECKING:
    from hnbf.robots.laser_scan import LaserScan
    from hnbf.robots.lidar import LidarSafetyFilter

__all__ = ["active_set", "moved_rows", "point_rows", "scan_rows", "unit_vectors"]

_GEOMETRY_CACHE_SIZE = 8
"""Scan geometries (beam count, first angle, increment) whose cos/sin tables are kept."""


class _LocalRows:
    """The almost-active set I_ε of one filter call, in the robot frame.

    ``indices`` are point indices, or beam indices when ``valid_mask`` is given (a scan's
    beams, of which the valid ones are the points). The rows q_i = (qx_i, qy_i) and h_i of
    I_ε are gathered from ``source`` on first use, h apart from q: a call whose nominal input
    is certified safe from h alone (:meth:`LidarSafetyFilter._certified`) needs neither.

    ``source`` is ``("scan", ranges, g, −(cos α, sin α), l, l² − d²)`` for a scan (q = (l, 0) −
    r (cos α, sin α), h = g + l² − d²), ``("moved", zx, zy, cos Δ, sin Δ, b_x, b_y, l, ‖c‖² −
    d², g)`` for a stored scan re-expressed by eq. (15), or ``("points", z − l e1, h, z, l)`` for
    explicit points z (z − l e1 = −q of every point, or None when the compiled kernel made h:
    q is gathered from z then; z None for rows gathered already).
    """

    __slots__ = (
        "_gathered", "_h", "_source", "count", "h_min", "indices", "nearest", "valid_mask",
    )  # fmt: skip

    def __init__(
        self,
        indices: np.ndarray[Any, np.dtype[np.intp]] | None,
        h_min: float,
        valid_mask: np.ndarray[Any, np.dtype[np.bool_]] | None,
        source: tuple[Any, ...],
        count: int = -1,
        nearest: int = -1,
    ) -> None:
        # indices None: every point is almost active (count of them). nearest: the first
        # row with h_i = h (the argmin of ``h``), or −1 when not known.
        self.indices = indices
        self.nearest = nearest
        self.count = int(indices.shape[0]) if indices is not None else count
        self.h_min = h_min
        self.valid_mask = valid_mask
        self._source = source
        self._gathered: tuple[FloatArray, FloatArray, FloatArray] | None = None
        self._h: FloatArray | None = None

    @property
    def index(self) -> np.ndarray[Any, np.dtype[np.intp]]:
        """The indices of the almost-active points (or beams)."""
        if self.indices is None:
            self.indices = np.arange(self.count)
        return self.indices

    @property
    def h(self) -> FloatArray:
        """h_i of the almost-active points, gathered once (without q)."""
        if self._h is None:
            if self._gathered is not None:
                self._h = self._gathered[2]
            elif self._source[0] == "points":
                h_all = self._source[2]
                self._h = h_all if self.indices is None else h_all[self.indices]
            else:
                self._h = self.rows()[2]
        return self._h

    def rows(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(qx, qy, h) of the almost-active points, gathered once."""
        if self._gathered is None:
            kind = self._source[0]
            if kind == "scan":
                indices = self.index
                _, ranges, g, negative_directions, offset, h_offset = self._source
                # One gather and one product give (−r cos α, −r sin α) = (qx − l, qy).
                q = negative_directions.take(indices, axis=1)
                q *= ranges[indices]
                qx = q[0]
                qx += offset
                h = g[indices]
                h += h_offset
                self._gathered = (qx, q[1], h)
            elif kind == "moved":
                indices = self.index
                _, zx, zy, cos_d, sin_d, bx, by, offset, h_offset, g = self._source
                # q = l e1 − R(Δ)(z − b), eq. (15), for the selected points only.
                x = zx[indices] - bx
                y = zy[indices] - by
                qx = offset - (cos_d * x - sin_d * y)
                qy = -(sin_d * x + cos_d * y)
                h = g[indices]
                h += h_offset
                self._gathered = (qx, qy, h)
            else:
                _, differences, _, z, offset = self._source
                if differences is None:  # q_i = l e1 − z_i of the kept points only
                    kept = z if self.indices is None else z[self.indices]
                    self._gathered = (offset - kept[:, 0], -kept[:, 1], self.h)
                else:  # q_i = −(z_i − l e1): the same floats (rounding is symmetric)
                    kept = differences if self.indices is None else differences[self.indices]
                    self._gathered = (-kept[:, 0], -kept[:, 1], self.h)
        return self._gathered

    def gradient_rows(self, scale: FloatArray, shift: FloatArray) -> FloatArray:
        """The (k, 2) rows G_i = −2 q_iᵀ L⁻¹ = −q_i ⊙ ``scale`` of QP (14), ``scale`` = (2, 2 l);
        for explicit points z_i = l e1 − q_i straight from them, G_i = (z_i − l e1) ⊙ ``scale``
        (one product with the tiled (2, 2 l) of :func:`_tiles`, the same floats: 2(z_x − l) is
        2z_x − 2l to the last bit), else z_i ⊙ ``scale`` −
        ``shift`` with ``shift`` = (2 l, 0), without gathering q."""
        source = self._source
        if source[0] == "points" and self._gathered is None:
            differences: FloatArray | None = source[1]
            G: FloatArray
            if differences is not None:
                kept = differences if self.indices is None else differences[self.indices]
                # ⊙ scale tiled to the rows' shape: the same products, no broadcast loop.
                G = kept * _tiles(source[4], kept.shape[0])[1]
                return G
            z: FloatArray = source[3]
            G = (z if self.indices is None else z[self.indices]) * scale
            G -= shift
            return G
        qx, qy, _ = self.rows()
        G = np.column_stack((qx, qy))
        G *= -scale
        return G

    def row_data(self) -> tuple[FloatArray, FloatArray, FloatArray, tuple[tuple[int, ...], ...]]:
        """(values h_i, gradients 2 q_iᵀ [I₂, l e2], time derivatives 0, leaves (i,)) of the
        rows, for :func:`active_set`; l is the source's offset."""
        source = self._source
        offset: float = source[7] if source[0] == "moved" else source[4]
        qx, qy, h = self.rows()
        count = self.count
        gradients = np.empty((count, 3))
        np.multiply(qx, 2.0, out=gradients[:, 0])
        np.multiply(qy, 2.0, out=gradients[:, 1])
        np.multiply(qy, 2.0 * offset, out=gradients[:, 2])
        indices = self.index
        if self.valid_mask is not None and count:
            indices = np.cumsum(self.valid_mask)[indices] - 1
        return h.copy(), gradients, np.zeros(count), tuple(zip(indices.tolist()))

    def subset(self, keep: np.ndarray[Any, np.dtype[np.bool_]]) -> _LocalRows:
        """The rows selected by ``keep`` (a mask over the gathered rows), gathered already."""
        qx, qy, h = self.rows()
        kept = _LocalRows(self.index[keep], self.h_min, self.valid_mask, self._source)
        kept._gathered = (qx[keep], qy[keep], h[keep])
        return kept

    @property
    def qx(self) -> FloatArray:
        return self.rows()[0]

    @property
    def qy(self) -> FloatArray:
        return self.rows()[1]


def _readonly(array: FloatArray) -> FloatArray:
    array.flags.writeable = False
    return array


def moved_rows(lidar: LidarSafetyFilter, frame: _Frame) -> _LocalRows:
    """Almost-active rows of the stored scan at the current pose, eq. (15).

    With b = R(−θ_τk)(s − s_τk) and Δ = θ_τk − θ, q_i = l e1 − R(Δ)(z_i − b), so
    ‖q_i‖ = ‖z_i − c‖ with c = b + l R(−Δ) e1: h_i = ‖z_i‖² − 2 z_iᵀc + ‖c‖² − d² needs
    one product with the stored (N, 2) points; q_i is formed for I_ε only.
    """
    stacked, zx, zy, norm2, (cos_d, sin_d, bx, by), _ = frame
    if stacked.shape[0] == 0:
        return _EMPTY_ROWS
    l = lidar._l
    cx, cy = bx + l * cos_d, by - l * sin_d
    # z_x (−2 c_x) + z_y (−2 c_y) + ‖z‖², in this order (as the compiled step).
    g = zx * (-2.0 * cx)
    g += zy * (-2.0 * cy)
    g += norm2
    g_min = _smallest(g)
    if not g_min < math.inf:
        return _EMPTY_ROWS
    h_offset = cx * cx + cy * cy - lidar._d2
    indices = (g <= g_min + almost_active_margin(lidar, g_min + h_offset)).nonzero()[0]
    return _LocalRows(
        indices,
        g_min + h_offset,
        None,
        ("moved", zx, zy, cos_d, sin_d, bx, by, l, h_offset, g),
    )


def unit_vectors(lidar: LidarSafetyFilter, scan: LaserScan) -> tuple[FloatArray, FloatArray]:
    """(2 l cos α_k) and the (2, N) stack (−cos α_k, −sin α_k) of the scan's beams, cached
    per geometry (beam count, first angle, increment)."""
    return beam_vectors(lidar, scan._ranges.shape[0], scan._angle_min, scan._angle_increment)


def beam_vectors(
    lidar: LidarSafetyFilter, beams: int, angle_min: float, angle_increment: float
) -> tuple[FloatArray, FloatArray]:
    """:func:`unit_vectors` of a geometry: ``beams`` beams from ``angle_min`` [rad], spaced
    ``angle_increment`` [rad]."""
    key = (beams, angle_min, angle_increment)
    tables = lidar._geometry.get(key)
    if tables is None:
        # The scan's own angles, as LaserScan.angles() and scan.points() make them, from its
        # fields: a subclass's angles() cannot give the compiled steps' tables another shape.
        angles = _beam_angles(*key)
        cos = np.cos(angles)
        tables = (
            _readonly(2.0 * lidar._l * cos),
            _readonly(np.stack((-cos, -np.sin(angles)))),
        )
        if len(lidar._geometry) >= _GEOMETRY_CACHE_SIZE:
            lidar._geometry.pop(next(iter(lidar._geometry)))
        lidar._geometry[key] = tables
    return tables


def scan_rows(lidar: LidarSafetyFilter, scan: LaserScan) -> _LocalRows:
    """Almost-active rows straight from the polar ranges.

    Beam k with range r and angle α has z = r (cos α, sin α), so q = (l − r cos α,
    −r sin α) and h = g + l² − d² with g = r (r − 2 l cos α). Beams without an obstacle
    have r = +∞ in :attr:`LaserScan.obstacle_ranges`, hence g = +∞, which keeps them out
    of the minimum and of I_ε without a gather. A sensor mounted off the axle (a
    ``sensor_pose`` on the scan or the filter) goes through the robot-frame points.
    """
    if lidar._effective_pose(scan) != _NO_POSE:
        return point_rows(lidar, lidar._scan_points(scan))
    if scan.n_valid == 0:
        return _EMPTY_ROWS
    two_l_cos, negative_directions = unit_vectors(lidar, scan)
    ranges = scan.obstacle_ranges
    g = ranges - two_l_cos
    g *= ranges
    g_min = _smallest(g)
    if not g_min < math.inf:  # every point beyond the reach of float64: none binds
        return _EMPTY_ROWS
    indices = (g <= g_min + almost_active_margin(lidar, g_min + lidar._h_offset)).nonzero()[0]
    return _LocalRows(
        indices,
        g_min + lidar._h_offset,
        scan.valid_mask,
        ("scan", ranges, g, negative_directions, lidar._l, lidar._h_offset),
    )


def point_rows(
    lidar: LidarSafetyFilter, points: FloatArray, unchecked: str | None = None
) -> _LocalRows:
    """Almost-active rows from q_i = l e1 − z_i of every point: h_i = ‖q_i‖² − d².

    ``unchecked`` names points whose coordinates :func:`_as_points` has not bounded yet:
    h bounds them instead (h_i + d² ≤ (M/2)² gives |z_i| ≤ M = :data:`MAX_COORDINATE`;
    NaN fails), and only points beyond that are checked one by one, raising for the name.
    An absurd coordinate (beyond 1e154) overflows its square first: numpy warns (once),
    and under ``-W error`` that warning is caught and the typed error raised instead. A
    bound checked before the squares (two reductions, or ``np.errstate``) costs 1–1.5 µs
    on every call, a tenth of a certified LIDAR step.
    """
    if points.shape[0] == 0:
        return _EMPTY_ROWS
    # z_i − l e1 = −q_i in one pass, kept for the gradient rows and the gather of I_ε:
    # (−a)² = a² and x − 0 = x exactly, so h_i is qx_i² + qy_i² − d² to the last bit.
    # Against l e1 tiled to (N, 2): the same differences as the broadcast, in a contiguous
    # loop (a broadcast (2,) operand costs numpy twice as much on a control step's arrays).
    differences = points - _tiles(lidar._l, points.shape[0])[0]
    try:
        squares = differences * differences
    except RuntimeWarning:  # warnings are errors and an absurd coordinate overflowed
        if unchecked is None:
            raise
        _bound_coordinates(points, unchecked)  # raises the typed error
        raise
    h = squares[:, 0] + squares[:, 1]
    h -= lidar._d2
    nearest = int(h.argmin())  # _smallest, its index kept for the nearest-row test
    h_min: float = h.item(nearest)
    h_max: float = h_min if h.shape[0] == 1 else h.item(h.argmax())  # _largest
    if unchecked is not None and not h_max <= _HALF_COORDINATE_SQUARED - lidar._d2:
        _bound_coordinates(points, unchecked)
    if not h_min < math.inf:  # every point beyond the reach of float64: none binds
        return _EMPTY_ROWS
    source = ("points", differences, h, points, lidar._l)
    margin = lidar.eps if lidar.timing is None else almost_active_margin(lidar, h_min)
    if h_max <= h_min + margin:  # every point is almost active: no gather
        every = _LocalRows(None, h_min, None, source, int(h.shape[0]), nearest)
        every._h = h  # h of I_ε, read by the solve (no lookup through the source)
        return every
    return _LocalRows((h <= h_min + margin).nonzero()[0], h_min, None, source)


_TILES: dict[float, tuple[int, tuple[FloatArray, FloatArray]]] = {}
"""l → (N, :func:`_tiles`' pair) of the last point count N seen with the offset l [m]."""
_TILE_BUFFERS: dict[float, tuple[FloatArray, FloatArray]] = {}
"""l → the read-only (M, 2) rows (l, 0) and (2, 2 l), M ≥ every N seen, that the pairs view."""
_TILE_OFFSETS = 16
"""Offsets l whose tiles are kept (both caches are emptied beyond)."""


def _tiles(offset: float, count: int) -> tuple[FloatArray, FloatArray]:
    """(N, 2) read-only rows (l, 0) and (2, 2 l) for ``offset`` = l [m] and ``count`` = N:
    the NID point l e1 and the gradient scale of :meth:`_LocalRows.gradient_rows`, tiled so
    that ``points − l e1`` and ``differences ⊙ (2, 2 l)`` are same-shape elementwise ops
    (bit for bit the broadcast ones, in half the time). They are the first N rows of buffers
    kept per l (grown to twice the largest N when a larger one comes), and the views of the
    last N are kept too: a scan whose point count changes costs a slice, not a fill."""
    last = _TILES.get(offset)
    if last is not None and last[0] == count:
        return last[1]
    buffers = _TILE_BUFFERS.get(offset)
    if buffers is None or buffers[0].shape[0] < count:
        if len(_TILE_BUFFERS) >= _TILE_OFFSETS:
            _TILE_BUFFERS.clear()
            _TILES.clear()
        size = max(2 * count, 64)
        rows = np.empty((size, 2))
        rows[:, 0], rows[:, 1] = offset, 0.0
        scale = np.empty((size, 2))
        scale[:, 0], scale[:, 1] = 2.0, 2.0 * offset
        buffers = _TILE_BUFFERS[offset] = (_readonly(rows), _readonly(scale))
    views = (buffers[0][:count], buffers[1][:count])
    _TILES[offset] = (count, views)
    return views


def active_set(lidar: LidarSafetyFilter, rows: _LocalRows) -> ActiveSet:
    """The rows as a lazy :class:`~hnbf.core.barriers.ActiveSet`: ``values`` (h_i),
    ``gradients`` (2 q_iᵀ [I₂, l e2], the gradient of h_i with respect to the robot-frame
    state at the origin), ``time_derivatives`` (0) and ``leaves`` ((i,), i the point
    index) are computed the first time one is read (:meth:`_LocalRows.row_data`, a bound
    method: no closure per call)."""
    return _lazy(rows.h_min, rows.count, rows.row_data)


_lazy = ActiveSet.lazy
_minimum = np.minimum.reduce
_maximum = np.maximum.reduce


def _smallest(values: FloatArray) -> float:
    """min_i values_i (NaN when one is NaN, as ``np.minimum.reduce``) by ``argmin``: a C
    method, a fifth of the ufunc reduction's cost on a control step's arrays."""
    smallest: float = values.item(values.argmin())
    return smallest


def _largest(values: FloatArray) -> float:
    """max_i values_i (NaN when one is NaN, as ``np.maximum.reduce``) by ``argmax``."""
    largest: float = values.item(values.argmax())
    return largest


_EMPTY = _readonly(np.zeros(0))
_EMPTY_ROWS = _LocalRows(
    np.zeros(0, dtype=np.intp),
    math.inf,
    None,
    ("points", None, _EMPTY, _readonly(np.zeros((0, 2))), 0.0),
)


_NO_POSE = (0.0, 0.0, 0.0)
BoolArray = np.ndarray[Any, np.dtype[np.bool_]]

_Frame = tuple[
    FloatArray, FloatArray, FloatArray, FloatArray, tuple[float, float, float, float], float
]
"""The stored scan in the current frame (:meth:`LidarSafetyFilter._frame`): (z, z_x, z_y,
‖z‖²), (cos Δ, sin Δ, b_x, b_y) and Δ [rad]."""


def _no_rows() -> tuple[FloatArray, FloatArray, FloatArray, tuple[tuple[int, ...], ...]]:
    return np.zeros(0), np.zeros((0, 3)), np.zeros(0), ()
