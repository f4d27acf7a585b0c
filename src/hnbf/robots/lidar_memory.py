"""Scan memory of the LIDAR filter (``memory``): what older scans saw, moved into the current
frame by odometry (eq. (15) applied to them), keeps an obstacle that left the field of view and
lets the virtual unseen points move out through space seen free."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from hnbf import _jit
from hnbf._typing import FloatArray
from hnbf.robots.lidar_rows import BoolArray

if TYPE_CHECKING:
    from hnbf.robots.laser_scan import LaserScan
    from hnbf.robots.lidar import LidarSafetyFilter
    from hnbf.robots.lidar_coverage import _Coverage

__all__ = [
    "DEFAULT_MEMORY",
    "MEMORY_HORIZON",
    "MEMORY_STEP",
    "PUSH_BLOCK",
    "push_kernel",
    "remember_scan",
]

DEFAULT_MEMORY = 2.0
"""Default ``memory`` [s]: 10 scans at 5 Hz, long enough to turn around in place at 2.84 rad/s
(1.1 s) and short enough that a person walking at 1 m/s has moved at most 2 m."""

MEMORY_STEP = 0.05
"""Step [m] along a virtual point's ray when memory pushes it through space seen free; the
point stops at the last step seen free (never beyond what was seen)."""

MEMORY_HORIZON = 1000.0
"""The farthest [m] memory pushes a virtual point along its ray, beyond its start: past every
real scanner's range (the longest 2D units reach about 300 m), so that a scan that claims a
larger ``range_max`` (a valid 1e200 m) bounds the push's 2·10⁴ steps instead of asking for
range_max / :data:`MEMORY_STEP` of them. Conservative: a point pushed less far bounds v more."""


def remember_scan(
    lidar: LidarSafetyFilter,
    scan: LaserScan,
    points: FloatArray,
    coverage: _Coverage,
    pose: tuple[float, float, float],
    tau: float,
) -> FloatArray:
    """The new scan's points with the remembered ones it does not see, and its virtual
    points pushed through remembered free space (see ``memory``); remembers it."""
    assert lidar.memory is not None
    kept = [seen for seen in lidar._remembered if tau - seen.time <= lidar.memory]
    if lidar.history is not None:
        kept = kept[-(lidar.history - 1) :] if lidar.history > 1 else []
    sensor = lidar._effective_pose(scan)
    seen = _Seen(tau, pose, sensor, points, scan)
    if kept and not coverage.full:
        old = _in_frame(np.concatenate([entry.world for entry in kept]), pose)
        if old.shape[0]:
            points = np.concatenate((points, old[coverage.unseen(old)]))
        radius = lidar.safe_distance - lidar._l
        virtual = coverage.virtual_points(radius, lidar.min_obstacle_width)
        if virtual.shape[0]:
            pushed = _push(virtual, coverage, kept, pose, push_kernel())
            coverage.set_virtual_points(radius, lidar.min_obstacle_width, pushed)
    lidar._remembered = [*kept, seen]
    return points


class _Seen:
    """What one remembered scan saw: its points in its robot frame and odometry pose, and
    how far each beam saw free (its obstacle range, ``range_max`` for a free beam, 0 for an
    unusable one), for ``memory``. Its world points and free ranges are formed when a later
    scan first asks (one that does not see every direction): a filter whose scans all see
    every direction never forms them."""

    __slots__ = (
        "_free_below", "_points", "_row", "_scan", "_world", "first", "increment", "pose",
        "sensor", "time",
    )  # fmt: skip

    def __init__(
        self,
        time: float,
        pose: tuple[float, float, float],
        sensor: tuple[float, float, float],
        points: FloatArray,
        scan: LaserScan,
    ) -> None:
        self.time = time
        self.pose = pose
        self.sensor = sensor
        self.first = scan.angle_min
        self.increment = scan.angle_increment
        self._points: FloatArray | None = points  # read-only: the scan's own points
        self._scan: LaserScan | None = scan
        self._world: FloatArray | None = None
        self._free_below: FloatArray | None = None
        self._row: tuple[float, ...] | None = None

    @property
    def world(self) -> FloatArray:
        """(N, 2) its points in the odometry frame [m]: s + R(θ) z_i."""
        world = self._world
        if world is None:
            points = self._points
            assert points is not None
            x, y, theta = self.pose
            cos, sin = math.cos(theta), math.sin(theta)
            world = self._world = np.column_stack(
                (
                    x + cos * points[:, 0] - sin * points[:, 1],
                    y + sin * points[:, 0] + cos * points[:, 1],
                )
            )
            self._points = None
        return world

    @property
    def free_below(self) -> FloatArray:
        """(N + 1,) per beam k, the range [m] below which a point lay in space seen free:
        extent_k − :data:`MEMORY_STEP`; entry N, −inf, for every direction past the last
        beam (never free)."""
        free_below = self._free_below
        if free_below is None:
            scan = self._scan
            assert scan is not None
            extent = np.where(
                scan.valid_mask,
                scan.obstacle_ranges,
                np.where(scan.free_mask, scan.range_max, 0.0),
            )
            free_below = self._free_below = np.append(extent - MEMORY_STEP, -math.inf)
            self._scan = None
        return free_below

    @property
    def row(self) -> tuple[float, ...]:
        """Its row of the compiled push's table (:data:`hnbf.robots.lidar_memory_jit.ROW`)."""
        row = self._row
        if row is None:
            from hnbf.robots.lidar_memory_jit import scan_row

            beams = self.free_below.shape[0] - 1
            row = self._row = scan_row(self.pose, self.sensor, self.first, self.increment, beams)
        return row

    def sees_free(self, world_x: FloatArray, world_y: FloatArray) -> BoolArray:
        """Whether each world point (x [m], y [m]) lay inside a beam this scan saw free (short
        of its hit by :data:`MEMORY_STEP`): beam k = rint((atan2 − ψ − α_0) mod 2π / Δα)."""
        x, y, theta = self.pose
        sx, sy, yaw = self.sensor
        cos, sin = math.cos(theta), math.sin(theta)
        dx, dy = world_x - x, world_y - y
        bx, by = cos * dx + sin * dy - sx, -sin * dx + cos * dy - sy  # robot frame, from sensor
        angle = np.arctan2(by, bx) - yaw - self.first
        free_below = self.free_below
        # The beam index as a float, clipped to N (past the last beam) before it becomes an
        # integer: a direction far past the field of view of a fine scanner is a large number.
        beam = np.rint(np.remainder(angle, 2.0 * math.pi) / self.increment)
        np.minimum(beam, free_below.shape[0] - 1, out=beam)
        result: BoolArray = np.hypot(bx, by) < free_below[beam.astype(np.intp)]
        return result


def _in_frame(world: FloatArray, pose: tuple[float, float, float]) -> FloatArray:
    """World points (N, 2) [m] in the robot frame of ``pose``: R(−θ)(m − s) (the kept scans'
    points, all at once)."""
    x, y, theta = pose
    cos, sin = math.cos(theta), math.sin(theta)
    dx, dy = world[:, 0] - x, world[:, 1] - y
    return np.column_stack((cos * dx + sin * dy, -sin * dx + cos * dy))


PUSH_BLOCK = 16
"""Steps of every ray that :func:`_push` tests at a time (a ray stops at its first step that no
older scan saw free, so the steps beyond it are not tested)."""


def push_kernel() -> Any:
    """The compiled push (:func:`hnbf.robots.lidar_memory_jit.push_steps`), or None without
    numba (:func:`hnbf._jit.enabled`)."""
    if not _jit.enabled():
        return None
    from hnbf.robots.lidar_memory_jit import compiled_push

    return compiled_push()


def _push(
    virtual: FloatArray,
    coverage: _Coverage,
    kept: list[_Seen],
    pose: tuple[float, float, float],
    kernel: Any = None,
) -> FloatArray:
    """Virtual points moved out along their rays (from the sensor) to the last step that an
    older scan saw free; a point whose first step no older scan saw free stays.

    Ray j's steps r_js = min(‖v_j − o‖ + s·:data:`MEMORY_STEP`, ``range_max``), s·MEMORY_STEP
    < min(range_max − min_j ‖v_j − o‖, :data:`MEMORY_HORIZON`), are tested
    in order, each against the kept scans until one saw it free; a ray stops at its first step
    that none did. The steps past it, and the scans after the first that saw a step free, are
    not evaluated: the same points as testing every step of every ray against every scan, at
    the cost of what the rays travel (a 240° scanner with 700 virtual points, 109 steps and
    20 kept scans: 1.5 million tests otherwise). With ``kernel``
    (:func:`push_kernel`), one compiled pass, a ray and a step at a time (NumPy pushes the rays
    whose beam index the pass leaves to it); without it, NumPy, :data:`PUSH_BLOCK` steps
    of every ray at a time and the scans from the newest. A virtual point on the sensor (a
    footprint d − l of 0) has no ray and stays."""
    ox, oy = coverage.origin
    dx, dy = virtual[:, 0] - ox, virtual[:, 1] - oy
    start = np.hypot(dx, dy)
    on_sensor = ~(start > 0.0)  # (a footprint d − l of 0): no ray to push along, it stays
    if on_sensor.any():
        pushed: FloatArray = virtual.copy()
        if not on_sensor.all():
            pushed[~on_sensor] = _push(virtual[~on_sensor], coverage, kept, pose, kernel)
        return pushed
    ux, uy = dx / start, dy / start
    travel = min(coverage.range_max - float(start.min()), MEMORY_HORIZON)
    steps = np.arange(0.0, max(travel, 0.0), MEMORY_STEP)
    if not steps.shape[0]:  # every point already at range_max: nothing seen beyond it
        return virtual
    x, y, theta = pose
    cos, sin = math.cos(theta), math.sin(theta)
    newest_first = kept[::-1]
    first_blocked = np.empty(virtual.shape[0], dtype=np.int64)  # len(steps): all seen free
    frame = (x, y, cos, sin)
    if kernel is None:
        _blocked_steps(start, ux, uy, coverage, steps, newest_first, frame, first_blocked)
    elif kernel(
        start, ux, uy, ox, oy, steps, coverage.range_max, x, y, cos, sin,
        np.array([entry.row for entry in newest_first]),
        np.concatenate([entry.free_below for entry in newest_first]),
        np.cumsum([0] + [entry.free_below.shape[0] for entry in newest_first], dtype=np.int64),
        first_blocked,
    ):  # fmt: skip
        # Rays whose beam index the compiled pass left to NumPy (on a boundary between beams).
        left = np.flatnonzero(first_blocked < 0)
        decided = np.empty(left.shape[0], dtype=np.int64)
        rays = start[left], ux[left], uy[left]
        _blocked_steps(*rays, coverage, steps, newest_first, frame, decided)
        first_blocked[left] = decided
    # The run of free steps from the start: the first step not seen free ends it.
    last_free = np.maximum(first_blocked - 1, 0)
    moved = np.where(
        first_blocked > 0, np.minimum(start + steps[last_free], coverage.range_max), start
    )
    return np.column_stack((ox + moved * ux, oy + moved * uy))


def _blocked_steps(
    start: FloatArray,
    ux: FloatArray,
    uy: FloatArray,
    coverage: _Coverage,
    steps: FloatArray,
    newest_first: list[_Seen],
    pose: tuple[float, float, float, float],
    first_blocked: npt.NDArray[np.int64],
) -> None:
    """:func:`_push`'s first step of each ray that no scan saw free, in NumPy: ``steps``
    [m] of the rays from ``start`` [m] along (``ux``, ``uy``), at the pose (x [m], y [m],
    cos θ, sin θ)."""
    ox, oy = coverage.origin
    x, y, cos, sin = pose
    count = steps.shape[0]
    first_blocked[:] = count
    rays = np.arange(start.shape[0])  # the rays not stopped yet
    for begin in range(0, count, PUSH_BLOCK):
        reach = np.minimum(
            start[rays, None] + steps[None, begin : begin + PUSH_BLOCK], coverage.range_max
        )  # (rays, block) ranges along each ray
        local_x = ox + reach * ux[rays, None]
        local_y = oy + reach * uy[rays, None]
        world_x = (x + cos * local_x - sin * local_y).reshape(-1)
        world_y = (y + sin * local_x + cos * local_y).reshape(-1)
        free = np.zeros(world_x.shape[0], dtype=bool)
        todo = np.arange(world_x.shape[0])
        for entry in newest_first:
            seen = entry.sees_free(world_x[todo], world_y[todo])
            free[todo[seen]] = True
            todo = todo[~seen]
            if not todo.shape[0]:
                break
        blocked = ~free.reshape(reach.shape)
        stopped = blocked.any(axis=1)
        first_blocked[rays[stopped]] = begin + blocked[stopped].argmax(axis=1)
        rays = rays[~stopped]
        if not rays.shape[0]:
            break
