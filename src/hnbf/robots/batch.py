"""Alg. 2 for many independent robots at once: :func:`filter_batch` and its batched kernel.

B robots, each with its own scan (or robot-frame points) and nominal input, are filtered in
one call. Every stage of :meth:`hnbf.LidarSafetyFilter.filter` is vectorised over the batch:

1. **minima** (:class:`ScanMinima`): the beams of B scans of one geometry are a (B, K) array;
   g_i = r_i (r_i − 2 l cos α_i), h_b = min_i g_i + l² − d² and the almost-active set
   I_ε,b = {i : g_i ≤ min g + ε} take about eight passes over the readings, with the same
   floating-point operations as the single-robot filter. Only the scans with an unusual
   reading (NaN, −inf or one below range_min, a finite one at or above range_max) are classified by
   :class:`~hnbf.LaserScan`'s rules; a healthy scan's ranges are its obstacle ranges;
2. **blindness**: the travel-sector coverage rule of :meth:`~hnbf.LidarSafetyFilter.filter`
   over the batch, from the usable-beam counts (a healthy full-circle scan is never blind);
3. **certificate**: the single filter's test α(h_b) > 2 √(h_b + ε + d²) ‖L⁻¹u_nom‖ settles
   most robots (u = u_nom) before any row is gathered; the rows 2 q_iᵀ L⁻¹ u ≥ −α(h_i) of
   the others are gathered (q_i = (l − r_i cos α_i, −r_i sin α_i), or h_i = ‖q_i‖² − d² for
   explicit points, bit for bit the single filter's) and u_nom is kept where it meets them
   and the bounds;
4. **QP** (14) of the rest, min ‖G(u − u_nom)‖² s.t. the rows and lb ≤ u ≤ ub, by the exact
   dual active-set method of :func:`hnbf.backends.planar.solve_planar` (Goldfarb–Idnani in
   the plane, every working set of at most two rows) run in lockstep over the robots
   (:func:`hnbf.backends.planar_batch.solve_rows`, reached through the pipeline's
   :func:`hnbf.core.filtering.solve.solve_planar_batch`), each step a handful of (B, k) array
   operations, on the rows that can be active (those that hold on the ball
   ‖G(u − u_nom)‖ ≤ ‖G u_nom‖ cannot, :func:`within_ball`);
5. **acceptance**: each command's residual against its rows and bounds, the one test of
   :meth:`hnbf.core.filtering.SafetyQP.accept` (:data:`~hnbf.core.filtering.qp.ACCEPT_TOLERANCE`).

A robot whose case is not the common one (a blind scan, an α that overflows, a degenerate or
infeasible QP, a row violated at u_nom by less than :data:`MARGINAL_SLACK`, a sensor mounted
off the axle, every robot of a filter with ``control_period``, whose rows are the sampled
ones of :mod:`hnbf.core.sampled`) is handed to :meth:`LidarSafetyFilter.filter` itself, one
robot at a time, so statuses, the relaxation and the ``on_blind``/``on_infeasible`` policies
are those of the pipeline, never a second copy; so are the QPs of a batch with at most
:data:`FEW_QPS` of them (cheaper one by one). The result equals the loop
``[lidar.filter(scan_b, u_b) for b in range(B)]`` up to rounding (both are the exact optimum
of the same QP), with the same statuses: ``"recovering"`` wherever h_b < 0, as
:meth:`~hnbf.core.filtering.FilterResult.of` makes it.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import lru_cache, partial
from itertools import accumulate
from typing import TYPE_CHECKING, Any

import numpy as np

from hnbf._typing import ArrayLike, FloatArray
from hnbf._validation import as_matrix
from hnbf.core.class_k import Power
from hnbf.core.filtering.solve import solve_planar_batch
from hnbf.errors import DimensionError, InvalidParameterError
from hnbf.robots.laser_scan import _AT_MAX_RTOL, AboveMaxRule, AtMaxRule, BelowMinRule, LaserScan

if TYPE_CHECKING:
    from hnbf.robots.lidar import LidarSafetyFilter

__all__ = [
    "BatchFilterResult",
    "BatchRows",
    "ScanGeometry",
    "ScanMinima",
    "blind_scans",
    "filter_batch",
    "point_rows",
    "scan_rows",
    "solve_rows",
]

solve_rows = solve_planar_batch
"""The batched planar kernel (:func:`hnbf.core.filtering.solve.solve_planar_batch`): B
two-input QPs in lockstep."""

IntArray = np.ndarray[Any, np.dtype[np.intp]]
BoolArray = np.ndarray[Any, np.dtype[np.bool_]]

MARGINAL_SLACK = 1e-9
"""Largest violation a1 v + a2 ω + α < 0 of a row at u_nom [units of the rows] that the batch
hands to the single filter: below its backend's tolerance (DAQP's primal_tol is 1e-11) the
loop may keep u_nom where the exact optimum moves by ~1e-11, so that filter decides."""

FEW_QPS = 6
"""At most this many robots that need the QP are solved by the single filter instead (the
lockstep method has a fixed cost of about a hundred small array operations per step). A
chosen threshold: ``bench_multi`` times the default only, no sweep backs the value."""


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


@dataclass(frozen=True)
class BatchFilterResult:
    """What :func:`filter_batch` did for each of B robots.

    Attributes:
        u: (B, 2) commands (v [m/s], ω [rad/s]), always finite.
        status: (B,) statuses (:data:`hnbf.core.filtering.result.Status` strings).
        h: (B,) composite barrier values h_b = min_i h_i [m²] (+inf with no point, NaN for a
            blind scan).
        active_count: (B,) number of almost-active rows |I_ε,b|.
        fallback: (B,) True for the robots solved one at a time by
            :meth:`LidarSafetyFilter.filter` (the uncommon cases, see :mod:`hnbf.robots.batch`, and
            the QPs of a batch with at most :data:`FEW_QPS` of them).
        solve_time: time spent in the QP stage of the whole batch [s] (batched kernel and
            fallbacks), without the row building.
        relaxed: (B,) whether u_b is a least-violation command of an infeasible QP
            (:attr:`hnbf.core.filtering.FilterResult.relaxed`: status ``"relaxed"``, or
            ``"recovering"`` with a violated row); only a fallback robot can be.
    """

    u: FloatArray
    status: np.ndarray[Any, np.dtype[np.str_]]
    h: FloatArray
    active_count: IntArray
    fallback: BoolArray
    solve_time: float
    relaxed: BoolArray

    def __len__(self) -> int:
        return int(self.u.shape[0])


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


# ---------------------------------------------------------------------- row building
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
    :meth:`LidarSafetyFilter.filter`, with the same floating-point operations.

    Attributes:
        g: (B, K) g_i [m²] (+inf for a beam without an obstacle).
        mask: (B, K) membership in I_ε,b.
        h_min: (B,) h_b [m²] (+inf without an obstacle beam within the float range).
        count: (B,) |I_ε,b|.
        exact: (E,) the robots classified by LaserScan, ascending.
        obstacle: (E, K) their obstacle ranges [m] (+inf: no obstacle).
        usable: (E, K) their usable-beam masks.
    """

    __slots__ = ("_position", "count", "exact", "g", "h_min", "mask", "obstacle", "usable")

    def __init__(
        self,
        g: FloatArray,
        mask: BoolArray,
        h_min: FloatArray,
        count: IntArray,
        exact: IntArray,
        obstacle: FloatArray,
        usable: BoolArray,
    ) -> None:
        self.g, self.mask, self.h_min, self.count = g, mask, h_min, count
        self.exact, self.obstacle, self.usable = exact, obstacle, usable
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

        With ``scratch``, :attr:`g` and :attr:`mask` are this thread's buffers for the shape,
        which the next such call overwrites: for a caller that is done with the minima by
        then. Fresh (B, K) arrays every call cost more in page faults than in arithmetic.
        """
        K = ranges.shape[1]
        g, mask, spare = _scratch(ranges.shape) if scratch else _buffers(ranges.shape)
        range_min, range_max = geometry.range_min, geometry.range_max
        max_low = range_max - range_max * _AT_MAX_RTOL  # LaserScan's lower edge of "at max"
        # NaN, −inf and readings below range_min make the row minimum fail the test.
        ordinary = np.minimum.reduce(ranges, axis=1) >= range_min
        np.greater_equal(ranges, max_low, out=mask)
        np.equal(ranges, math.inf, out=spare)
        np.not_equal(mask, spare, out=mask)  # finite readings at or above max
        ordinary &= ~mask.any(axis=1)
        exact = np.flatnonzero(~ordinary)
        two_l_cos = 2.0 * lidar.nid_offset * _directions(geometry, K)[0]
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

    @property
    def n_usable(self) -> IntArray:
        """(B,) number of usable beams of each scan."""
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
        r = ranges.reshape(-1).take(flat)
        if self.exact.size:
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
    """Fresh (B, K) float and two bool arrays."""
    return np.empty(shape), np.empty(shape, dtype=bool), np.empty(shape, dtype=bool)


def _scratch(shape: tuple[int, int]) -> tuple[FloatArray, BoolArray, BoolArray]:
    """This thread's :func:`_buffers` for ``shape`` (those of the last shape are kept)."""
    buffers: tuple[FloatArray, BoolArray, BoolArray] | None = getattr(_SCRATCH, "buffers", None)
    if buffers is None or buffers[0].shape != shape:
        buffers = _SCRATCH.buffers = _buffers(shape)
        # glibc's malloc raises its mmap and trim thresholds to the size of a freed mmapped
        # block. One transient block of four float buffers keeps the call's temporaries in
        # the heap; otherwise the heap may be trimmed after each call and ~1,000 fresh pages
        # faulted in per 1,000 × 360 call (~3 ms). Elsewhere this allocation is all it does.
        np.empty(4 * buffers[0].nbytes, dtype=np.uint8)
    return buffers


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


def alpha_values(lidar: LidarSafetyFilter, h: FloatArray) -> FloatArray | None:
    """α(h_i) element-wise for a Power α (the filter's default γh³); None for another α,
    whose robots go through the single filter. Padding (h = +inf) gives +inf."""
    if not isinstance(lidar.alpha, Power):
        return None
    with np.errstate(over="ignore", invalid="ignore"):
        return lidar._alpha_values(h)  # the single filter's own operations, bit for bit


# ---------------------------------------------------------------------- the front end
def is_scan_list(value: Any) -> bool:
    """Whether ``value`` is a non-empty list or tuple whose first item is a LaserScan."""
    return isinstance(value, list | tuple) and bool(value) and isinstance(value[0], LaserScan)


def stack_scans(scans: Sequence[Any], name: str) -> tuple[FloatArray, ScanGeometry]:
    """The (B, K) ranges [m] of B :class:`~hnbf.LaserScan` messages of one geometry, and it.

    A beam with ``valid=False`` is invalid whatever it reads (LaserScan's rule): it reads NaN
    in the range array, which carries no mask, and NaN is invalid there too.

    Args:
        scans: B ≥ 1 LaserScans sharing one :class:`ScanGeometry` and beam count K.
        name: the argument's name, for the messages.

    Raises:
        InvalidParameterError: for an item that is not a LaserScan, or the first scan whose
            geometry differs from scan 0's (the message names the fields that differ).
        DimensionError: for no scans, or the first scan whose beam count differs.
    """
    if not scans:
        raise DimensionError(f"{name}: got no LaserScans, expected at least one")
    first = scans[0]
    if not isinstance(first, LaserScan):
        raise InvalidParameterError(
            f"{name}[0]: got {type(first).__name__}, expected a LaserScan like the others"
        )
    shared = ScanGeometry.of(first)
    beams = first.ranges.shape[0]
    rows: list[FloatArray] = []
    for b, scan in enumerate(scans):
        if not isinstance(scan, LaserScan):
            raise InvalidParameterError(
                f"{name}[{b}]: got {type(scan).__name__} in a sequence of LaserScans, expected "
                "LaserScans only (or a (B, K) range array with geometry=, or point arrays only)"
            )
        geometry = ScanGeometry.of(scan) if b else shared
        if geometry != shared:
            fields = ", ".join(
                f"{key} {getattr(geometry, key)!r} (scan 0: {getattr(shared, key)!r})"
                for key in ScanGeometry.__dataclass_fields__
                if getattr(geometry, key) != getattr(shared, key)
            )
            raise InvalidParameterError(
                f"{name}[{b}]: got a LaserScan of another geometry than {name}[0]: {fields}; "
                "expected scans of one geometry (filter the others in their own call)"
            )
        if scan.ranges.shape[0] != beams:
            raise DimensionError(
                f"{name}[{b}]: got {scan.ranges.shape[0]} beams, expected {beams} as "
                f"{name}[0] (scans of one geometry have one beam count)"
            )
        rows.append(
            scan.ranges if scan.valid is None else np.where(scan.valid, scan.ranges, np.nan)
        )
    return np.stack(rows).astype(np.float64, copy=False), shared


def as_range_batch(value: Any) -> FloatArray:
    from hnbf.robots.laser_scan import _real_array

    raw = _real_array(value, "scans_or_points", "a (B, K) array of ranges [m]", "real ranges [m]")
    if raw.ndim != 2 or raw.shape[1] == 0:
        raise DimensionError(
            f"scans_or_points: got an array of shape {raw.shape}, expected (B, K) ranges [m] "
            "of B scans with K ≥ 1 beams each (one geometry)"
        )
    return np.ascontiguousarray(raw, dtype=np.float64)


def as_point_batch(value: Any) -> list[FloatArray]:
    from hnbf.robots.lidar import _as_points

    if isinstance(value, np.ndarray) and value.ndim == 3:
        return [_as_points(value[b], f"scans_or_points[{b}]") for b in range(value.shape[0])]
    if isinstance(value, (str, bytes)) or not isinstance(value, Sequence | np.ndarray):
        raise InvalidParameterError(
            f"scans_or_points: got {type(value).__name__}, expected a list of B LaserScans, a "
            "(B, K) range array with geometry=, or a sequence of B (K_b, 2) robot-frame point "
            "arrays [m]"
        )
    return [_as_points(points, f"scans_or_points[{b}]") for b, points in enumerate(value)]


def filter_batch(
    lidar: LidarSafetyFilter,
    scans_or_points: ArrayLike | Sequence[ArrayLike],
    u_nom: ArrayLike,
    *,
    geometry: ScanGeometry | LaserScan | None = None,
) -> BatchFilterResult:
    """Filter B robots' nominal inputs against their own scans in one call (Alg. 2, batched).

    Robot b gets exactly what ``lidar.filter(scan_b, u_nom[b])`` gives it (same command up to
    rounding, same status and h); the filter's own state (stored scans, :attr:`last_h`) is
    not used. See :mod:`hnbf.robots.batch` for what is vectorised. The batched kernel is exact
    whatever ``lidar.backend`` is: with an exact backend (``auto``, ``planar``, ``dense``,
    ``daqp``, ``quadprog``) the loop gives the same command to rounding; with an iterative
    one (``cvxopt``, ``osqp``, ...) the loop's command is within that backend's tolerance of
    the batch's.

    Args:
        lidar: the filter whose parameters (l, d, α, ε, G, bounds, policies) every robot uses.
        scans_or_points: a list or tuple of B :class:`~hnbf.LaserScan` messages of one
            geometry (their ``valid`` masks kept), a (B, K) array of ranges [m], B scans of
            the one ``geometry``, or a sequence of B robot-frame point arrays (K_b, 2) [m]
            of any sizes (a (B, K, 2) array is taken as B point arrays).
        u_nom: (B, 2) nominal inputs (v [m/s], ω [rad/s]).
        geometry: with ranges, the :class:`ScanGeometry` the scans share (or a
            :class:`~hnbf.LaserScan` whose geometry they share); None for point arrays and
            LaserScans (which bring their own; if given it must be theirs).

    Returns:
        The :class:`BatchFilterResult`.

    Raises:
        DimensionError: for shapes that disagree (B rows of ``u_nom``, (B, K) ranges,
            LaserScans with different beam counts).
        InvalidParameterError: for non-finite inputs or points, as the single filter, or
            LaserScans of different geometries (naming the first that differs).
        InfeasibleError, SensorError: as :meth:`LidarSafetyFilter.filter` under
            ``on_infeasible="raise"`` or ``on_blind="raise"``, for the first such robot.
    """
    nominal = as_matrix(u_nom, "u_nom", (None, 2))
    B = nominal.shape[0]
    scan_geometry: ScanGeometry | None = None
    points: list[FloatArray] = []
    ranges: FloatArray | None = None
    if is_scan_list(scans_or_points):
        assert isinstance(scans_or_points, list | tuple)
        ranges, scan_geometry = stack_scans(scans_or_points, "scans_or_points")
        if geometry is not None and _geometry_of(geometry) != scan_geometry:
            raise InvalidParameterError(
                "geometry: got a geometry other than the LaserScans' own, expected None (a "
                "list of LaserScans brings its geometry) or theirs"
            )
        count_in = ranges.shape[0]
    elif geometry is not None:
        scan_geometry = _geometry_of(geometry)
        ranges = as_range_batch(scans_or_points)
        count_in = ranges.shape[0]
    else:
        points = as_point_batch(scans_or_points)
        count_in = len(points)
    if count_in != B:
        raise DimensionError(
            f"u_nom: got {B} nominal inputs for {count_in} scans, expected one per scan"
        )
    # With control_period the rows are the sampled ones (hnbf.core.sampled), which only the
    # single filter builds: every robot is its case.
    fallback = np.full(B, lidar.timing is not None)
    unseen = np.zeros(B, dtype=bool)  # scans that may have directions they do not see
    gather: Callable[[IntArray], FlatRows]
    if ranges is not None:
        assert scan_geometry is not None
        effective = lidar.sensor_pose or scan_geometry.sensor_pose
        if effective != (0.0, 0.0, 0.0):
            # A sensor off the axle: the rows come from the moved points (no shortcut).
            fallback[:] = True
            h_min, count = np.full(B, math.inf), np.zeros(B, dtype=np.intp)
            gather = _no_rows
        else:
            minima = ScanMinima.of(lidar, scan_geometry, ranges, scratch=True)
            h_min, count = minima.h_min, minima.count
            fallback |= _blindness(
                lidar, scan_geometry, ranges.shape[1], minima.n_usable, minima.usable_of, nominal
            )
            unseen = _maybe_unseen(lidar, scan_geometry, ranges.shape[1], minima.n_usable)
            gather = partial(minima.rows, lidar, scan_geometry, ranges)
    else:
        l = lidar.nid_offset
        rows = point_rows(points, l, l, lidar.safe_distance, lidar.eps)
        h_min, count = rows.h_min, rows.count
        gather = partial(_subset, rows)

    start = time.perf_counter()
    u, ok = _solve_batch(lidar, h_min, count, gather, nominal, fallback)
    fallback |= ~ok
    if ranges is not None and unseen.any():
        # The single filter bounds v where a scan does not see; where the batch's v meets
        # those bounds it is the single filter's answer too (the same convex QP), else it
        # hands the robot over.
        from hnbf.robots.lidar import _coverage_of

        assert scan_geometry is not None
        for b in np.flatnonzero(unseen & ~fallback).tolist():
            coverage = _coverage_of(scan_geometry.scan(ranges[b]), (0.0, 0.0, 0.0))
            limits = lidar._unseen_limits(coverage, None)
            if limits is not None and not limits[0] <= u[b, 0] <= limits[1]:
                fallback[b] = True
    status = np.where(count > 0, "optimal", "unconstrained").astype("<U13")
    # h_b < 0: outside the safe set, "recovering" as FilterResult.of makes it in the loop.
    status[h_min < 0.0] = "recovering"
    h = h_min.copy()
    relaxed = np.zeros(B, dtype=bool)
    for b in np.flatnonzero(fallback).tolist():
        if ranges is not None:
            assert scan_geometry is not None
            single = lidar.filter(scan_geometry.scan(ranges[b]), nominal[b])
        else:
            single = lidar.filter(points[b], nominal[b])
        u[b] = single.u
        status[b] = single.status
        h[b] = single.h
        relaxed[b] = single.relaxed
    solve_time = time.perf_counter() - start
    return BatchFilterResult(u, status, h, count, fallback, solve_time, relaxed)


def _geometry_of(geometry: ScanGeometry | LaserScan) -> ScanGeometry:
    """``geometry`` as a ScanGeometry (that of a LaserScan)."""
    if isinstance(geometry, LaserScan):
        return ScanGeometry.of(geometry)
    if not isinstance(geometry, ScanGeometry):
        raise InvalidParameterError(
            f"geometry: got {type(geometry).__name__}, expected a ScanGeometry or LaserScan"
        )
    return geometry


def _no_rows(robots: IntArray) -> FlatRows:
    none = np.zeros(0)
    return none, none, none, np.zeros(0, dtype=np.intp)


def _subset(rows: BatchRows, robots: IntArray) -> FlatRows:
    """The flat rows of ``robots`` (ascending) among ``rows``."""
    a1, a2, h, robot, _ = rows.flat
    mine = np.zeros(rows.size, dtype=bool)
    mine[robots] = True
    keep = mine[robot]
    return a1[keep], a2[keep], h[keep], robot[keep]


def _certified(lidar: LidarSafetyFilter, h_min: FloatArray, nominal: FloatArray) -> BoolArray:
    """Whether each u_nom meets every row of its I_ε, from h_b alone (the test of
    :meth:`LidarSafetyFilter._certified`, vectorised): α(h_b) > 2 √(h_b + ε + d²) ‖L⁻¹u_nom‖
    with margin, or α(h_b) = +inf. ``lidar.alpha`` is a Power."""
    with np.errstate(over="ignore", invalid="ignore"):
        alpha = lidar._alpha_values(h_min)
        demand = np.maximum(h_min + lidar.eps, 0.0)
        demand += lidar.safe_distance * lidar.safe_distance
        np.sqrt(demand, out=demand)
        demand *= 2.0 * np.hypot(nominal[:, 0], lidar.nid_offset * nominal[:, 1])
        margin = np.abs(alpha)
        margin += demand
        margin += 1.0
        margin *= 1e-12
        certified: BoolArray = alpha - demand > margin
    certified |= alpha == math.inf
    return certified


def _solve_batch(
    lidar: LidarSafetyFilter,
    h_min: FloatArray,
    count: IntArray,
    gather: Callable[[IntArray], FlatRows],
    nominal: FloatArray,
    fallback: BoolArray,
) -> tuple[FloatArray, BoolArray]:
    """QP (14) of every robot not in ``fallback``, given h_b, |I_ε,b| and ``gather`` (the flat
    rows of some robots, |I_ε,b| each): u_nom where it is certified (:func:`_certified`) or
    meets every row and bound, the lockstep dual method on the padded rows of the rest. Only
    the rows of the robots that are not certified are gathered."""
    B = h_min.shape[0]
    u = nominal.copy()
    ok = np.ones(B, dtype=bool)
    if not isinstance(lidar.alpha, Power):  # another α: the single filter decides every robot
        return u, np.zeros(B, dtype=bool)
    in_bounds = np.ones(B, dtype=bool)
    if lidar.lower is not None:
        in_bounds &= (nominal >= lidar.lower).all(axis=1)
    if lidar.upper is not None:
        in_bounds &= (nominal <= lidar.upper).all(axis=1)
    open_ = ~fallback
    open_ &= (count > 0) | ~in_bounds
    candidates = np.flatnonzero(open_)
    candidates = candidates[~(in_bounds[candidates] & _certified(
        lidar, h_min[candidates], nominal[candidates]
    ))]  # fmt: skip
    if candidates.size == 0:
        return u, ok
    # From here on robots are numbered among the candidates, and per-robot values reach
    # their rows by np.repeat (the rows come robot by robot, |I_ε,b| each).
    a1, a2, h, _ = gather(candidates)
    sizes = count[candidates]
    mine_nominal = nominal[candidates]
    alphas = alpha_values(lidar, h)
    assert alphas is not None
    with np.errstate(invalid="ignore"):
        slack = a1 * np.repeat(mine_nominal[:, 0], sizes)
        slack += a2 * np.repeat(mine_nominal[:, 1], sizes)
        slack += alphas
    starts = np.zeros(candidates.size, dtype=np.intp)
    np.cumsum(sizes[:-1], out=starts[1:])
    worst = np.full(candidates.size, math.inf)
    nonempty = np.flatnonzero(sizes)
    if nonempty.size:
        worst[nonempty] = np.minimum.reduceat(slack, starts[nonempty])
        # An α(h_i) that overflowed (a row beyond any demand) is the single filter's case.
        finite = np.minimum.reduceat(np.isfinite(alphas), starts[nonempty])
        ok[candidates[nonempty[~finite]]] = False
    ok[candidates[(worst < 0.0) & (worst >= -MARGINAL_SLACK)]] = False
    unsettled = ~(worst >= 0.0)  # NaN is never settled
    unsettled |= ~in_bounds[candidates]
    unsettled &= ok[candidates]
    solve = np.flatnonzero(unsettled)
    if solve.size <= FEW_QPS:
        ok[candidates[solve]] = False
        return u, ok
    rest = candidates[solve]
    inverse = np.array(lidar._inverse_weight).reshape(2, 2)  # G⁻¹, the single filter's
    take = np.repeat(unsettled, sizes)
    take &= _relevant(lidar, a1, a2, sizes, h_min[candidates], mine_nominal, slack, inverse)
    kept = np.zeros(candidates.size, dtype=np.intp)
    if nonempty.size:
        kept[nonempty] = np.add.reduceat(take, starts[nonempty], dtype=np.intp)
    kept = kept[solve]
    shape = (rest.size, int(kept.max(initial=0)))
    place = np.repeat(np.arange(rest.size) * shape[1], kept)
    place += row_slots(np.repeat(np.arange(rest.size), kept), kept)
    u[rest], ok[rest] = solve_planar_batch(
        pad_rows(a1[take], place, shape, 0.0),
        pad_rows(a2[take], place, shape, 0.0),
        pad_rows(alphas[take], place, shape, math.inf),
        nominal[rest], inverse, lidar.lower, lidar.upper,
        pad_rows(slack[take], place, shape, math.inf),
    )  # fmt: skip
    return u, ok


def _relevant(
    lidar: LidarSafetyFilter,
    a1: FloatArray,
    a2: FloatArray,
    sizes: IntArray,
    h_min: FloatArray,
    nominal: FloatArray,
    slack: FloatArray,
    inverse: FloatArray,
) -> BoolArray:
    """Which flat rows (a1, a2; ``sizes[b]`` rows of robot b in turn, with their ``slack`` at
    u_nom) can be active at the optimum of their robot's QP.

    When the stop u = 0 is feasible (every h_i ≥ 0, so α(h_i) ≥ 0, and 0 within the bounds),
    the optimum w* = G(u* − u_nom) has ‖w*‖ ≤ R = ‖G u_nom‖, and so has the optimum of the QP
    without the rows that hold on the whole ball ‖w‖ ≤ R (c_i ≥ ‖n_i‖ R, n_i = −G⁻ᵀa_i): it is
    feasible for every row, hence the same optimum. Those rows are left out (exactly).
    """
    zero = np.zeros(2)
    if (lidar.lower is not None and not (lidar.lower <= zero).all()) or (
        lidar.upper is not None and not (zero <= lidar.upper).all()
    ):
        return np.ones(a1.shape[0], dtype=bool)
    weighted = nominal @ lidar.weight.T
    radius = np.hypot(weighted[:, 0], weighted[:, 1])
    radius[~(h_min >= 0.0)] = math.inf  # the stop may be infeasible: keep every row
    n1 = inverse[0, 0] * a1
    n1 += inverse[1, 0] * a2
    n2 = inverse[0, 1] * a1
    n2 += inverse[1, 1] * a2
    with np.errstate(over="ignore"):
        norm = n1
        norm *= n1
        n2 *= n2
        norm += n2
    np.sqrt(norm, out=norm)
    return within_ball(slack, norm, np.repeat(radius, sizes))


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


def blind_scans(
    lidar: LidarSafetyFilter, geometry: ScanGeometry, usable: BoolArray, nominal: FloatArray
) -> BoolArray:
    """Which robots' scans are blind for their nominal motion, from their (B, K) usable-beam
    masks (the rule of :meth:`LidarSafetyFilter.filter`, with the same operations)."""
    n_usable = np.count_nonzero(usable, axis=1)
    return _blindness(lidar, geometry, usable.shape[1], n_usable, usable.__getitem__, nominal)


def _maybe_unseen(
    lidar: LidarSafetyFilter, geometry: ScanGeometry, K: int, n_usable: IntArray
) -> BoolArray:
    """The (B,) scans that may have an unseen direction (``unseen="bound"``): a field of view
    short of a turn, or an unusable beam (a gap of two increments between usable beams).
    :func:`filter_batch` checks their commands against the single filter's unseen bounds and
    hands those that break them to the single filter."""
    if lidar.unseen != "bound":
        return np.zeros(n_usable.shape[0], dtype=bool)
    if K * geometry.angle_increment < 2.0 * math.pi - 1e-9:
        return np.ones(n_usable.shape[0], dtype=bool)
    result: BoolArray = n_usable < K
    return result


def _blindness(
    lidar: LidarSafetyFilter,
    geometry: ScanGeometry,
    K: int,
    n_usable: IntArray,
    usable_of: Callable[[IntArray], BoolArray],
    nominal: FloatArray,
) -> BoolArray:
    """:func:`blind_scans` from the (B,) usable-beam counts of K-beam scans; ``usable_of(robots)``
    gives the (n, K) masks of the robots that the counts do not settle."""
    B = n_usable.shape[0]
    increment = geometry.angle_increment
    full = (n_usable == K) & (K * increment >= 2.0 * math.pi - 1e-9)
    blind = np.zeros(B, dtype=bool)
    half_width = lidar.blind_sector
    if K * increment >= 2.0 * math.pi - 1e-9:
        # Beams tile the circle with gaps of at most one increment (+1e-9), so any sector of
        # width 2·half_width holds at least ⌊2·half_width / (increment + 1e-9)⌋ − 2 of them,
        # of which at most K − n_usable are unusable: a lower bound of the covered share
        # that settles healthy scans without the per-beam test (and "around" shares below).
        least = math.floor(2.0 * half_width / (increment + 1e-9)) - 2 - (K - n_usable)
        lower_share = np.minimum(1.0, np.maximum(least, 0) * increment / (2.0 * half_width))
        settled = lower_share > lidar.min_usable_fraction * (1.0 + 1e-9) + 1e-12
        settled &= n_usable * increment / (2.0 * math.pi) > lidar.min_usable_fraction + 1e-12
        full |= settled
    partial = np.flatnonzero(~full)
    if partial.size == 0:
        return blind
    l = lidar.nid_offset
    headings = np.empty(partial.size)
    around = np.zeros(partial.size, dtype=bool)
    for index, b in enumerate(partial.tolist()):
        v, omega = float(nominal[b, 0]), float(nominal[b, 1])
        vy = l * omega
        if v == 0.0 and vy == 0.0:
            around[index] = True
            headings[index] = 0.0
        else:
            headings[index] = math.atan2(vy, v) - 0.0
    angles = _angles(geometry, K)
    offset = angles[None, :] - (headings[:, None] - math.pi)
    np.remainder(offset, 2.0 * math.pi, out=offset)
    offset -= math.pi
    np.abs(offset, out=offset)
    covered = np.count_nonzero((offset <= half_width) & usable_of(partial), axis=1)
    share = np.minimum(1.0, covered * increment / (2.0 * half_width))
    share_around = np.minimum(1.0, n_usable[partial] * increment / (2.0 * math.pi))
    share = np.where(around, share_around, share)
    blind[partial] = share < lidar.min_usable_fraction
    return blind
