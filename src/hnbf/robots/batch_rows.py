"""The rows of many robots at once (:func:`hnbf.robots.batch.filter_batch`, the fleet filter).

What B scans of one LIDAR share (:class:`ScanGeometry`); the minima h_b and almost-active sets
I_ε,b of B scans in a few passes over their (B, K) readings (:class:`ScanMinima`) and their rows
2 q_iᵀ L⁻¹ u ≥ −α(h_i) (:func:`scan_rows`), bit for bit those of
:meth:`hnbf.LidarSafetyFilter.filter`; the rows of B point sets (:func:`point_rows`,
:func:`point_values`); rows flat, robot by robot, and padded to (B, width)
(:class:`BatchRows`, :func:`padded_rows`); and the ball outside which a row cannot be active
(:func:`within_ball`).
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import lru_cache
from itertools import accumulate
from typing import TYPE_CHECKING, Any, TypeVar

import numpy as np
import numpy.typing as npt

from hnbf import _jit
from hnbf._typing import ArrayLike, FloatArray
from hnbf.robots.laser_scan import (
    _AT_MAX_RTOL,
    _FLOAT_MAX,
    AboveMaxRule,
    AtMaxRule,
    BelowMinRule,
    LaserScan,
)
from hnbf.robots.lidar_rows import beam_vectors

if TYPE_CHECKING:
    from hnbf.robots.lidar import LidarSafetyFilter

IntArray = np.ndarray[Any, np.dtype[np.intp]]
BoolArray = np.ndarray[Any, np.dtype[np.bool_]]


@dataclass(frozen=True)
class ScanGeometry:
    """What B scans of one LIDAR share: the beam angles, the range limits and the rules.

    The (B, K) ranges of :func:`filter_batch` are read as B :class:`~hnbf.LaserScan` messages
    with these fields (see :class:`~hnbf.LaserScan` for their meaning and units).

    Args:
        angle_min: angle of beam 0 in the sensor frame [rad].
        angle_increment: angle between beams [rad], > 0.
        range_min: smallest measured range [m], ≥ 0.
        range_max: largest measured range [m], > ``range_min``.
        sensor_pose: the mount pose (x [m], y [m], yaw [rad]) in the robot frame.
        below_min: the ``below_min`` reading rule of :class:`~hnbf.LaserScan`.
        at_max: the ``at_max`` reading rule of :class:`~hnbf.LaserScan`.
        above_max: the ``above_max`` reading rule of :class:`~hnbf.LaserScan`.

    Raises:
        InvalidParameterError, DimensionError: as :class:`~hnbf.LaserScan` for bad fields.
    """

    angle_min: float
    angle_increment: float
    range_min: float
    range_max: float
    sensor_pose: tuple[float, float, float] = (0.0, 0.0, 0.0)
    below_min: BelowMinRule = "invalid"
    at_max: AtMaxRule = "obstacle"
    above_max: AboveMaxRule = "invalid"

    def __post_init__(self) -> None:
        template = self.scan(np.ones(1))  # LaserScan validates every field
        object.__setattr__(self, "angle_min", template.angle_min)
        object.__setattr__(self, "angle_increment", template.angle_increment)
        object.__setattr__(self, "range_min", template.range_min)
        object.__setattr__(self, "range_max", template.range_max)
        object.__setattr__(self, "sensor_pose", template.sensor_pose)

    @classmethod
    def of(cls, scan: LaserScan) -> ScanGeometry:
        """The geometry of ``scan`` (its ranges, time and per-beam mask are not part of it)."""
        return cls(
            scan.angle_min, scan.angle_increment, scan.range_min, scan.range_max,
            scan.sensor_pose, scan.below_min, scan.at_max, scan.above_max,
        )  # fmt: skip

    def scan(self, ranges: ArrayLike, time: float | None = None) -> LaserScan:
        """One :class:`~hnbf.LaserScan` of this geometry with ``ranges`` [m]."""
        return LaserScan(
            ranges, self.angle_min, self.angle_increment, self.range_min, self.range_max, time,
            sensor_pose=self.sensor_pose, below_min=self.below_min, at_max=self.at_max,
            above_max=self.above_max,
        )  # fmt: skip


class BatchRows:
    """The almost-active rows of B robots: flat, robot by robot, and padded on demand.

    Row i of robot b reads a1 v + a2 ω ≥ −α(h); ``h_min`` is h_b (+inf without rows) and
    ``count`` |I_ε,b|. The padded (B, max_b |I_ε,b|) arrays :attr:`a1`, :attr:`a2`, :attr:`h`
    hold 0, 0 and +inf at the padding (a row that never binds); they are built on first use,
    and :meth:`padded` builds them for a subset of the robots only.

    Args:
        a1: (B, width) padded first gains.
        a2: (B, width) padded second gains.
        h: (B, width) padded values.
        h_min: (B,) h_b.
        count: (B,) |I_ε,b|.
    """

    __slots__ = ("_flat", "_padded", "count", "h_min")

    def __init__(
        self, a1: FloatArray, a2: FloatArray, h: FloatArray, h_min: FloatArray, count: IntArray
    ) -> None:
        self._padded: tuple[FloatArray, FloatArray, FloatArray] | None = (a1, a2, h)
        self._flat: tuple[FloatArray, FloatArray, FloatArray, IntArray, IntArray] | None = None
        self.h_min = h_min
        self.count = count

    @classmethod
    def from_flat(
        cls,
        a1: FloatArray,
        a2: FloatArray,
        h: FloatArray,
        robot: IntArray,
        slot: IntArray,
        h_min: FloatArray,
        count: IntArray,
    ) -> BatchRows:
        """Rows given flat: entry e is row ``slot[e]`` of robot ``robot[e]`` (robots ascending)."""
        rows = cls.__new__(cls)
        rows._padded = None
        rows._flat = (a1, a2, h, robot, slot)
        rows.h_min = h_min
        rows.count = count
        return rows

    @property
    def size(self) -> int:
        return int(self.h_min.shape[0])

    @property
    def flat(self) -> tuple[FloatArray, FloatArray, FloatArray, IntArray, IntArray]:
        """(a1, a2, h, robot, slot) of every row, robot by robot."""
        if self._flat is None:
            a1, a2, h = self.a1, self.a2, self.h
            robot, slot = np.nonzero(h < math.inf)
            self._flat = (a1[robot, slot], a2[robot, slot], h[robot, slot], robot, slot)
        return self._flat

    def padded(self, robots: IntArray | None = None) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Padded (a1, a2, h) of all robots, or of ``robots`` (ascending) in their order."""
        if robots is None:
            if self._padded is None:
                self._padded = self._pad(np.arange(self.size))
            return self._padded
        if self._flat is None:
            a1, a2, h = self.padded()
            return a1[robots], a2[robots], h[robots]
        return self._pad(robots)

    def _pad(self, robots: IntArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        a1, a2, h, robot, slot = self.flat
        padded = padded_rows(((a1, 0.0), (a2, 0.0), (h, math.inf)), robot, robots, self.size, slot)
        return padded[0], padded[1], padded[2]

    @property
    def a1(self) -> FloatArray:
        return self.padded()[0]

    @property
    def a2(self) -> FloatArray:
        return self.padded()[1]

    @property
    def h(self) -> FloatArray:
        return self.padded()[2]


def row_slots(robot: IntArray, count: IntArray) -> IntArray:
    """Position of each entry within its robot's run (``robot`` sorted)."""
    starts = np.zeros(count.shape[0], dtype=np.intp)
    np.cumsum(count[:-1], out=starts[1:])
    slot: IntArray = np.arange(robot.shape[0], dtype=np.intp)
    slot -= starts[robot]
    return slot


def pad_rows(
    values: FloatArray, place: IntArray, shape: tuple[int, int], fill: float
) -> FloatArray:
    """A (B, width) array with ``values`` at the flat positions ``place``, ``fill`` elsewhere."""
    out = np.full(shape, fill)
    out.reshape(-1)[place] = values
    return out


def padded_rows(
    columns: Sequence[tuple[FloatArray, float]],
    robot: IntArray,
    robots: IntArray,
    size: int,
    slot: IntArray | None = None,
) -> list[FloatArray]:
    """The (len(robots), width) padded arrays of the flat rows of ``robots`` (ascending).

    Args:
        columns: (values, fill) of each flat column: the values of every row, and what the
            padding holds (0 for a gain, +inf for α or a slack: a row that never binds).
        robot: the robot of each flat row (ascending), among ``size`` robots.
        robots: the robots kept, ascending; row b of the padded arrays is ``robots[b]``.
        size: the number of robots.
        slot: each row's position within its robot's run, or None to count it here.
    """
    local = np.full(size, -1, dtype=np.intp)
    local[robots] = np.arange(robots.size)
    mine = local[robot]
    keep = mine >= 0
    row_of = mine[keep]
    count = np.bincount(row_of, minlength=robots.size)
    shape = (robots.size, int(count.max(initial=0)))
    place = row_of * shape[1]
    place += row_slots(row_of, count) if slot is None else slot[keep]
    return [pad_rows(values[keep], place, shape, fill) for values, fill in columns]


FlatRows = tuple[FloatArray, FloatArray, FloatArray, IntArray]
"""(a1, a2, h, robot) of rows given flat, robot by robot (``robot`` ascending)."""


class ScanMinima:
    """h_b and I_ε,b of B scans of one geometry, before any row is gathered.

    Built by :meth:`of` in a few passes over the (B, K) readings. A robot whose readings are
    all *ordinary* (range_min ≤ r < range_max, to LaserScan's tolerance, or +inf) has every
    beam usable and its ranges are its obstacle ranges (+inf has g = +inf), so g_i =
    r_i (r_i − 2 l cos α_i) is formed from the readings as they are. Only the other robots
    (NaN, −inf or a reading below range_min, a finite one at or above range_max) are classified by
    :class:`~hnbf.LaserScan`'s own rules; their rows of g are then recomputed from their
    obstacle ranges. h_b = min_i g_i + l² − d² and I_ε,b = {i : g_i ≤ min g + ε} are those of
    :meth:`LidarSafetyFilter.filter`, with the same floating-point operations. With numba
    (:func:`hnbf._jit.enabled`) one compiled pass classifies every robot's beams by those
    rules and forms the same arrays, bit for bit
    (:func:`~hnbf.robots.batch_rows_jit.scan_minima`).

    Attributes:
        g: (B, K) g_i [m²] (+inf for a beam without an obstacle).
        mask: (B, K) membership in I_ε,b.
        h_min: (B,) h_b [m²] (+inf without an obstacle beam within the float range).
        count: (B,) |I_ε,b|.
        exact: (E,) the robots whose obstacle ranges and usable masks are held, ascending:
            those classified by LaserScan (every robot in the compiled pass).
        obstacle: (E, K) their obstacle ranges [m] (+inf: no obstacle).
        usable: (E, K) their usable-beam masks.
    """

    __slots__ = (
        "_n_usable", "_position", "count", "exact", "g", "h_min", "mask", "obstacle", "usable",
    )  # fmt: skip

    def __init__(
        self,
        g: FloatArray,
        mask: BoolArray,
        h_min: FloatArray,
        count: IntArray,
        exact: IntArray,
        obstacle: FloatArray,
        usable: BoolArray,
        n_usable: IntArray | None = None,
    ) -> None:
        self.g, self.mask, self.h_min, self.count = g, mask, h_min, count
        self.exact, self.obstacle, self.usable = exact, obstacle, usable
        self._n_usable = n_usable
        self._position = np.full(g.shape[0], -1, dtype=np.intp)  # robot → row of exact
        self._position[exact] = np.arange(exact.size)

    @classmethod
    def of(
        cls,
        lidar: LidarSafetyFilter,
        geometry: ScanGeometry,
        ranges: FloatArray,
        *,
        scratch: bool = False,
    ) -> ScanMinima:
        """The minima of the (B, K) ``ranges`` [m] of B scans of ``geometry``.

        With ``scratch``, :attr:`g` and :attr:`mask` (and, in the compiled pass,
        :attr:`obstacle` and :attr:`usable`) are this thread's buffers for the shape, which the
        next such call overwrites: for a caller that is done with the minima by then. Fresh
        (B, K) arrays every call cost more in page faults than in arithmetic.
        """
        K = ranges.shape[1]
        range_min, range_max = geometry.range_min, geometry.range_max
        max_low = range_max - range_max * _AT_MAX_RTOL  # LaserScan's lower edge of "at max"
        # (2 l cos α_k), the single filter's table: its compiled steps read the same one.
        two_l_cos = beam_vectors(lidar, K, geometry.angle_min, geometry.angle_increment)[0]
        kernel = _minima_kernel()
        if kernel is not None and ranges.dtype == np.float64 and ranges.flags.c_contiguous:
            return cls._compiled(kernel, lidar, geometry, ranges, max_low, two_l_cos, scratch)
        g, mask, spare = _scratch(ranges.shape, _buffers) if scratch else _buffers(ranges.shape)
        # NaN, −inf and readings below range_min make the row minimum fail the test.
        ordinary = np.minimum.reduce(ranges, axis=1) >= range_min
        np.greater_equal(ranges, max_low, out=mask)
        np.equal(ranges, math.inf, out=spare)
        np.not_equal(mask, spare, out=mask)  # finite readings at or above max
        ordinary &= ~mask.any(axis=1)
        exact = np.flatnonzero(~ordinary)
        with np.errstate(over="ignore"):  # a huge reading's g: recomputed below if not ordinary
            np.subtract(ranges, two_l_cos, out=g)
            g *= ranges
        if exact.size:  # one LaserScan classifies them all (a class ignores the angle)
            flat = ranges[exact].reshape(-1)
            classes = LaserScan(
                flat, 0.0, 2.0 * math.pi / flat.shape[0], range_min, range_max,  # one turn
                below_min=geometry.below_min, at_max=geometry.at_max,
                above_max=geometry.above_max,
            )  # fmt: skip
            obstacle = classes.obstacle_ranges.reshape(exact.size, K)
            usable = classes.usable_mask.reshape(exact.size, K)
            exact_g = obstacle - two_l_cos
            exact_g *= obstacle
            g[exact] = exact_g
        else:
            obstacle, usable = np.zeros((0, K)), np.zeros((0, K), dtype=bool)
        g_min = np.minimum.reduce(g, axis=1)
        np.less_equal(g, (g_min + lidar.eps)[:, None], out=mask)
        empty = ~(g_min < math.inf)  # no obstacle beam, or none within the float range
        h_min = g_min + lidar._h_offset
        if empty.any():
            mask[empty] = False
            h_min[empty] = math.inf
        return cls(g, mask, h_min, _row_counts(mask), exact, obstacle, usable)

    @classmethod
    def _compiled(
        cls,
        kernel: Any,
        lidar: LidarSafetyFilter,
        geometry: ScanGeometry,
        ranges: FloatArray,
        max_low: float,
        two_l_cos: FloatArray,
        scratch: bool,
    ) -> ScanMinima:
        """:meth:`of` in one compiled pass over every robot's beams."""
        from hnbf.robots.batch_rows_jit import AT_MAX_RULES

        B = ranges.shape[0]
        shape = ranges.shape
        g, obstacle, mask, usable = (
            _scratch(shape, _kernel_buffers) if scratch else _kernel_buffers(shape)
        )
        g_min, count, n_usable = np.empty(B), np.empty(B, np.intp), np.empty(B, np.intp)
        range_max = geometry.range_max
        kernel(
            ranges, geometry.range_min, max_low,
            min(range_max + range_max * _AT_MAX_RTOL, _FLOAT_MAX),  # +inf is never at max
            geometry.below_min == "obstacle", AT_MAX_RULES.index(geometry.at_max),
            geometry.above_max == "free", two_l_cos, lidar.eps, g, obstacle, mask, usable,
            g_min, count, n_usable,
        )  # fmt: skip
        # A zero minimum's sign is NumPy's reduction's (an order it does not promise).
        zero = np.flatnonzero(g_min == 0.0)
        if zero.size:
            g_min[zero] = np.minimum.reduce(g[zero], axis=1)
        h_min = g_min + lidar._h_offset
        h_min[~(g_min < math.inf)] = math.inf
        every = np.arange(B)
        return cls(g, mask, h_min, count, every, obstacle, usable, n_usable)

    @property
    def n_usable(self) -> IntArray:
        """(B,) number of usable beams of each scan."""
        if self._n_usable is not None:
            return self._n_usable
        n_usable = np.full(self.g.shape[0], self.g.shape[1], dtype=np.intp)
        n_usable[self.exact] = np.count_nonzero(self.usable, axis=1)
        return n_usable

    def usable_of(self, robots: IntArray) -> BoolArray:
        """(n, K) usable-beam masks of ``robots``."""
        usable = np.ones((robots.size, self.g.shape[1]), dtype=bool)
        position = self._position[robots]
        classified = position >= 0
        usable[classified] = self.usable[position[classified]]
        return usable

    def rows(
        self, lidar: LidarSafetyFilter, geometry: ScanGeometry, ranges: FloatArray, robots: IntArray
    ) -> FlatRows:
        """The rows of I_ε of ``robots`` (ascending), flat, as the single filter forms them:
        q_i = (l − r_i cos α_i, −r_i sin α_i), h_i = g_i + l² − d²."""
        K = ranges.shape[1]
        every = robots.size == self.mask.shape[0]  # robots = 0, 1, ..., B − 1
        sizes = self.count if every else self.count[robots]
        # The rows come robot by robot, |I_ε,b| each: np.repeat spreads per-robot values.
        flat = np.flatnonzero(self.mask if every else self.mask[robots])
        column = flat - np.repeat(np.arange(0, robots.size * K, K), sizes)
        robot = np.repeat(robots, sizes)
        flat = np.repeat(robots * K, sizes)
        flat += column  # the index into the (B, K) arrays
        if self.exact.size == self.g.shape[0]:  # every robot's obstacle ranges are held
            r = self.obstacle.reshape(-1).take(flat)
        else:
            r = ranges.reshape(-1).take(flat)
        if self.exact.size and self.exact.size < self.g.shape[0]:
            position = np.repeat(self._position[robots], sizes)
            classified = np.flatnonzero(position >= 0)
            r[classified] = self.obstacle[position[classified], column[classified]]
        _, minus_two_cos, minus_sin = _directions(geometry, K)
        l = lidar.nid_offset
        # a1 = 2 qx = 2 (l − r cos α) and a2 = 2 l qy, qy = −r sin α, with the single filter's
        # roundings (scaling by 2 is exact).
        a1 = minus_two_cos.take(column)
        a1 *= r
        a1 += 2.0 * l
        a2 = minus_sin.take(column)
        a2 *= r
        a2 *= 2.0 * l
        h = self.g.reshape(-1).take(flat)
        h += lidar._h_offset
        return a1, a2, h, robot


_SCRATCH = threading.local()


def _buffers(shape: tuple[int, int]) -> tuple[FloatArray, BoolArray, BoolArray]:
    """Fresh (B, K) float and two bool arrays (:meth:`ScanMinima.of`'s g, mask and a spare)."""
    return np.empty(shape), np.empty(shape, dtype=bool), np.empty(shape, dtype=bool)


def _kernel_buffers(shape: tuple[int, int]) -> tuple[FloatArray, FloatArray, BoolArray, BoolArray]:
    """Fresh (B, K) arrays of the compiled pass: g, obstacle, mask and usable."""
    return np.empty(shape), np.empty(shape), np.empty(shape, bool), np.empty(shape, bool)


_Buffers = TypeVar("_Buffers", bound=tuple[np.ndarray[Any, Any], ...])


def _scratch(shape: tuple[int, int], make: Callable[[tuple[int, int]], _Buffers]) -> _Buffers:
    """This thread's buffers from ``make`` for ``shape`` (those of the last shape are kept)."""
    name = make.__name__
    buffers: _Buffers | None = getattr(_SCRATCH, name, None)
    if buffers is None or buffers[0].shape != shape:
        buffers = make(shape)
        setattr(_SCRATCH, name, buffers)
        # glibc's malloc raises its mmap and trim thresholds to the size of a freed mmapped
        # block. One transient block of four float buffers keeps the call's temporaries in
        # the heap; otherwise the heap may be trimmed after each call and ~1,000 fresh pages
        # faulted in per 1,000 × 360 call (~3 ms). Elsewhere this allocation is all it does.
        np.empty(4 * buffers[0].nbytes, dtype=np.uint8)
    return buffers


_minima_kernel = _jit.LazyEntry("hnbf.robots.batch_rows_jit", "compiled_scan_minima")
"""The compiled :func:`~hnbf.robots.batch_rows_jit.scan_minima`, or None without numba."""


def stacked_points(points: Sequence[FloatArray]) -> tuple[FloatArray, npt.NDArray[np.int64]]:
    """B point sets (K_b, 2) [m] as one C-ordered (ΣK_b, 2) array and the B + 1 offsets of
    its sets."""
    offsets = np.zeros(len(points) + 1, np.int64)
    np.cumsum([p.shape[0] for p in points], out=offsets[1:])
    stacked = np.ascontiguousarray(np.concatenate(points)) if points else np.zeros((0, 2))
    return stacked, offsets


def _row_counts(mask: BoolArray) -> IntArray:
    """Trues per row of a C-contiguous (B, K) mask. With 8 | K ≤ 2040 the rows are summed as
    K/8 uint64 words (each byte lane then counts at most 255 ones) and the 8 lanes added."""
    B, K = mask.shape
    if K % 8 or K > 8 * 255 or not mask.flags.c_contiguous:
        counted: IntArray = np.count_nonzero(mask, axis=1)
        return counted
    lanes = np.add.reduce(mask.view(np.uint64), axis=1)
    counts: IntArray = lanes.view(np.uint8).reshape(B, 8).sum(axis=1, dtype=np.intp)
    return counts


@lru_cache(maxsize=16)
def _angles(geometry: ScanGeometry, K: int) -> FloatArray:
    """The K beam angles α_k [rad] of ``geometry``, as :meth:`LaserScan.angles` gives them
    (read-only)."""
    angles = geometry.scan(np.ones(K)).angles()
    angles.flags.writeable = False
    return angles


@lru_cache(maxsize=16)
def _directions(geometry: ScanGeometry, K: int) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(cos α_k, −2 cos α_k, −sin α_k) of the K beam angles of ``geometry``, read-only."""
    angles = _angles(geometry, K)
    tables = (np.cos(angles), -2.0 * np.cos(angles), -np.sin(angles))
    for table in tables:
        table.flags.writeable = False
    return tables


def scan_rows(
    lidar: LidarSafetyFilter, geometry: ScanGeometry, ranges: FloatArray
) -> tuple[BatchRows, BoolArray]:
    """Rows of B scans from their (B, K) ranges, with the same operations as the filter.

    Returns:
        The rows and the (B, K) usable-beam mask.
    """
    minima = ScanMinima.of(lidar, geometry, ranges, scratch=True)
    robots = np.arange(ranges.shape[0])
    a1, a2, h, robot = minima.rows(lidar, geometry, ranges, robots)
    slot = row_slots(robot, minima.count)
    rows = BatchRows.from_flat(a1, a2, h, robot, slot, minima.h_min, minima.count)
    return rows, minima.usable_of(robots)


def point_values(
    stacked: FloatArray, sizes: Sequence[int], offset: float, d2: float | FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """q and h of every point of B stacked point sets, and each set's h_min.

    Point z_i (robot frame) gives q_i = offset·e1 − z_i and h_i = ‖q_i‖² − d² [m²]; h_b =
    min_i h_i of set b (+inf for an empty set).

    Args:
        stacked: (K, 2) the points of every set, set by set.
        sizes: the B set sizes (summing to K).
        offset: offset [m] (l for the NID unicycle, 0 for a single integrator).
        d2: d² [m²], one number or (K,), one per point.

    Returns:
        (qx (K,), qy (K,), h (K,), h_min (B,)).
    """
    qx = offset - stacked[:, 0]
    qy = -stacked[:, 1]
    h = qx * qx
    h += qy * qy
    h -= d2
    B = len(sizes)
    if not h.size:
        return qx, qy, h, np.full(B, math.inf)
    if 0 not in sizes:
        return qx, qy, h, np.minimum.reduceat(h, list(accumulate(sizes[:-1], initial=0)))
    # An empty set has no length: each reduction ends where the next one starts.
    h_min = np.full(B, math.inf)
    nonempty = np.array(sizes) > 0
    starts = np.cumsum([0, *sizes[:-1]])
    h_min[nonempty] = np.minimum.reduceat(h, starts[nonempty])
    return qx, qy, h, h_min


def point_rows(
    points: Sequence[FloatArray], offset: float, gain: float, distance: float, eps: float
) -> BatchRows:
    """Rows of B point sets of different sizes, as :meth:`LidarSafetyFilter.filter` forms them.

    Point z_i (robot frame) gives q_i = offset·e1 − z_i, h_i = ‖q_i‖² − d² and the row
    2 qx_i u_1 + 2·gain·qy_i u_2 ≥ −α(h_i): offset = gain = l for the NID unicycle
    (L⁻¹u = (v, l ω)), offset = 0 and gain = 1 for a single integrator (u = ṗ).
    """
    B = len(points)
    sizes = [p.shape[0] for p in points]
    stacked = np.concatenate(points) if B else np.zeros((0, 2))
    qx_all, qy_all, h_all, h_min = point_values(stacked, sizes, offset, distance * distance)
    robot_of = np.repeat(np.arange(B, dtype=np.intp), sizes)
    keep = h_all <= h_min[robot_of] + eps
    keep &= (h_min < math.inf)[robot_of]
    robot = robot_of[keep]
    count = np.bincount(robot, minlength=B)
    slot = row_slots(robot, count)
    return _rows(qx_all[keep], qy_all[keep], h_all[keep], gain, robot, slot, h_min, count)


def _rows(
    qx: FloatArray,
    qy: FloatArray,
    h: FloatArray,
    gain: float,
    robot: IntArray,
    slot: IntArray,
    h_min: FloatArray,
    count: IntArray,
) -> BatchRows:
    """Rows 2 q_iᵀ L⁻¹ u ≥ −α(h_i) (L⁻¹ u = (v, gain·ω)), flat, robot by robot."""
    return BatchRows.from_flat(2.0 * qx, 2.0 * gain * qy, h, robot, slot, h_min, count)


def within_ball(slack: FloatArray, norm: FloatArray, radius: float | FloatArray) -> BoolArray:
    """Which rows n_iᵀw ≤ c_i can be active at the optimum of min ‖w‖² when it lies in the
    ball ‖w‖ ≤ R: not those with c_i > ‖n_i‖ R, which hold on the whole ball (exactly, with a
    relative margin of 1e-9 on R and 1e-12 absolute).

    Args:
        slack: the rows' c_i, their slack at w = 0 (u = u_nom).
        norm: ‖n_i‖ (overwritten).
        radius: R, one number or one per row (+inf keeps every row).

    Returns:
        The rows to keep: an overflow to +inf keeps the row, and so does 0·inf (NaN) for a
        zero row.
    """
    with np.errstate(over="ignore", invalid="ignore"):
        norm *= radius * (1.0 + 1e-9)
        norm += 1e-12
        relevant: BoolArray = ~(slack > norm)
    return relevant
