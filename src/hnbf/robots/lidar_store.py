"""The LIDAR filter's stored scan: a new scan kept as the hybrid barrier's mode switched at τ_k.

``LidarSafetyFilter.update_scan`` stores each scan for the control steps until the next one
(eq. (15)): its robot-frame points z_i [m], their rows z_x, z_y, ‖z‖², its coverage (what it
saw, :mod:`hnbf.robots.lidar_coverage`), the velocities of moving points, the odometry pose
it was taken at, and in the hybrid barrier the mode h^k(x) = min_i ‖p(x) − m_i‖² − d² with
m_i = s + R(θ) z_i, switched at τ_k with the jump value h^k(x(τ_k)) (Def. 1, Def. 4). With
numba a scan not classified yet is classified and stored in one compiled pass
(:func:`fresh_store`); a remembered older scan joins the new one's points
(:mod:`hnbf.robots.lidar_memory`); the node's step without odometry keeps the scan and makes
the store when it is first read (:func:`defer_scan`, :mod:`hnbf.robots.lidar_deferred`).
The filter binds these functions as its methods (``_update_scan``, ``_keep``, …).
"""

from __future__ import annotations

import math
from functools import partial
from typing import TYPE_CHECKING

import numpy as np

from hnbf._typing import ArrayLike, FloatArray
from hnbf._validation import as_scalar
from hnbf._warnings import warn_at_caller
from hnbf.core.hybrid import HybridBarrier, Jump
from hnbf.errors import InvalidParameterError, SensorWarning
from hnbf.robots.laser_scan import LaserScan, _directions
from hnbf.robots.lidar_coverage import _Coverage
from hnbf.robots.lidar_deferred import scan_mode, scan_rows_stored, stored_rows
from hnbf.robots.lidar_inputs import _as_points, _pose, _velocities
from hnbf.robots.lidar_memory import remember_scan
from hnbf.robots.lidar_rows import _NO_POSE, _minimum, _readonly

if TYPE_CHECKING:
    from collections.abc import Callable

    from hnbf.core.barriers import Barrier
    from hnbf.robots.lidar import LidarSafetyFilter
    from hnbf.robots.lidar_deferred import DeferredScan

__all__ = [
    "beam_tables",
    "check_switch",
    "compiled_rows",
    "defer_scan",
    "fresh_store",
    "jump_value",
    "keep_scan",
    "mode_builder",
    "settle",
    "store_scan",
    "switch_time",
    "takes_fresh",
]

_empty = np.empty
_BOOL = np.dtype(np.bool_)


def store_scan(
    lidar: LidarSafetyFilter,
    scan: LaserScan | ArrayLike,
    odometry_pose: ArrayLike,
    time: float | None,
    warn: bool,
    remember: bool,
    velocities: ArrayLike | None,
    record: bool = True,
) -> Jump | None:
    """:meth:`update_scan`; without ``record`` (and ``warn``) the switch may wait in the
    hybrid barrier until it is read (:meth:`_keep`), and the jump is None."""
    points: FloatArray | None = None  # a LaserScan's: made below, if at all
    laser = scan if isinstance(scan, LaserScan) else None
    fresh: tuple[FloatArray, FloatArray, float] | None = None
    if laser is not None:
        mount = laser.sensor_pose if lidar.sensor_pose is None else lidar._effective_pose(laser)
        if takes_fresh(lidar, laser, velocities):
            # A scan not classified yet: its classes, points and stored rows in one call
            # (with memory too: the rows stand unless remembered points join them below).
            fresh = fresh_store(lidar, laser, mount)
        count = laser.n_valid
        scan_time = laser.time
        coverage: _Coverage | None = _Coverage(laser, mount[2], (mount[0], mount[1]))
    else:
        points = _as_points(scan, "scan")
        count = points.shape[0]
        scan_time = None
        coverage = None
    pose = _pose(odometry_pose)
    tau = switch_time(lidar, time, scan_time)
    speeds = None
    if velocities is not None:
        speeds = _velocities(velocities, count)
        if not speeds.any():
            speeds = None  # every point at rest (an estimate in a static world): static rows
        elif time is None and scan_time is None:
            raise InvalidParameterError(
                "velocities: got velocities for a scan without a time, expected "
                "update_scan(..., time=τ) or a LaserScan with a stamp, so that the points "
                "can be moved by v (t − τ)"
            )
    if remember and lidar.memory is not None and laser is not None and speeds is None:
        assert coverage is not None
        check_switch(lidar, tau)  # a scan the switch refuses is not remembered either
        own = lidar._scan_points(laser) if fresh is None else fresh[0]
        points = remember_scan(lidar, laser, own, coverage, pose, tau)
        if points is not own:
            fresh = None  # remembered points joined the scan's: the rows of all, below
    moving = (
        None
        if speeds is None
        else (np.ascontiguousarray(speeds[:, 0]), np.ascontiguousarray(speeds[:, 1]))
    )
    # A blind scan's h is unknown, not +inf: its jump is recorded with unknown
    # admissibility (and a SensorWarning), never as an admissible one.
    blind = coverage.blind_overall(lidar) if coverage is not None else ""
    kernels = lidar._kernels
    if fresh is not None:
        points, stored, smallest = fresh
        zx, zy, norm2 = stored[0, :count], stored[1, :count], stored[2, :count]
        value = None if blind else smallest - lidar._d2
    elif kernels is not None:
        # One compiled pass: z_x, z_y, ‖z‖² and the jump value, the NumPy lines' bits.
        if (
            laser is not None
            and points is None
            and (lidar.sensor_pose is None or laser.sensor_pose != _NO_POSE)
        ):
            # The scan's own points (LaserScan.points()), made from its beams here.
            points, stored, smallest = scan_rows_stored(
                kernels[4], lidar._l, laser,
                laser.sensor_pose if lidar.sensor_pose is not None else mount,
            )  # fmt: skip
        else:
            if points is None:
                assert laser is not None
                points = lidar._scan_points(laser)
            points, stored, smallest = compiled_rows(lidar, points)
        zx, zy, norm2 = stored[0], stored[1], stored[2]
        value = None if blind else smallest - lidar._d2
    else:
        if points is None:
            assert laser is not None
            points = lidar._scan_points(laser)
        points = np.ascontiguousarray(points, dtype=np.float64)
        zx = np.ascontiguousarray(points[:, 0])
        zy = np.ascontiguousarray(points[:, 1])
        zy2 = zy * zy
        value = None if blind else jump_value(lidar, zx, zy2)
        norm2 = zx * zx
        norm2 += zy2
        for array in (zx, zy, norm2):
            array.flags.writeable = False
    timed = time is not None or scan_time is not None
    return keep_scan(lidar,
        (points, zx, zy, norm2, pose), tau, timed, value, blind, coverage, moving, warn,
        record,
    )  # fmt: skip


def keep_scan(
    lidar: LidarSafetyFilter,
    stored: tuple[FloatArray, FloatArray, FloatArray, FloatArray, tuple[float, float, float]],
    tau: float,
    timed: bool,
    value: float | None,
    blind: str,
    coverage: _Coverage | None,
    moving: tuple[FloatArray, FloatArray] | None,
    warn: bool,
    record: bool = True,
) -> Jump | None:
    """Keep a new scan, ``stored`` = (points, z_x, z_y, ‖z‖², pose), as the mode switched
    at τ_k = ``tau`` [s] (a scan time when ``timed``) with the jump value ``value`` [m²]
    (None: unknown, for the reason ``blind``), and return the recorded jump; its warnings
    name the caller's line (:func:`hnbf._warnings.warn_at_caller`). Without ``record``
    (and ``warn``), for a caller that drops the jump, the switch may wait in the hybrid
    barrier until it is read (``HybridBarrier._switch_deferred(..., wait=True)``): None then."""
    hybrid = (
        lidar._hybrid if lidar._hybrid is not None else HybridBarrier(tau, history=lidar.history)
    )
    points, zx, zy, _, pose = stored
    build = mode_builder(lidar, zx, zy, moving, pose, tau)
    jump = hybrid._switch_deferred(tau, build, 3, lidar.alpha, value, warn=warn, wait=not record)
    if blind and warn and jump is not None:  # (with warn, always recorded)
        warn_at_caller(
            f"{blind}: the jump at tau = {jump.time:g} s is not admissible as far as the "
            "filter knows (h unknown)",
            SensorWarning,
        )
    lidar._hybrid = hybrid
    points.setflags(write=False)
    lidar._deferred = None
    lidar._stored = stored
    lidar._stored_coverage = coverage
    lidar._stored_time = tau if timed else None
    lidar._stored_velocities = (
        None if moving is None else (_readonly(moving[0]), _readonly(moving[1]))
    )
    lidar._scan_count += 1
    return jump


def defer_scan(lidar: LidarSafetyFilter, deferred: DeferredScan, tau: float) -> None:
    """Keep the scan of :func:`~hnbf.robots.lidar_deferred.filter_and_defer`, switched at
    τ_k = ``tau`` [s] (its switch waits in the hybrid barrier), as the stored scan; its
    points, rows and coverage are made on the first read (:meth:`_settle`)."""
    lidar._deferred = deferred
    lidar._stored = None
    lidar._stored_coverage = None
    lidar._stored_time = tau
    lidar._stored_velocities = None
    lidar._scan_count += 1


def settle(lidar: LidarSafetyFilter) -> None:
    """Make the stored scan that :meth:`_defer` kept (nothing when there is none)."""
    deferred = lidar._deferred
    if deferred is not None:
        lidar._stored = deferred.stored()
        lidar._stored_coverage = deferred.coverage()
        lidar._deferred = None


def check_switch(lidar: LidarSafetyFilter, tau: float) -> None:
    """Raise the :class:`~hnbf.SwitchingError` that storing a scan at τ_k = ``tau`` [s]
    would raise (a time that does not increase), before anything is stored."""
    if lidar._hybrid is not None:
        lidar._hybrid._checked_time(tau)


def switch_time(lidar: LidarSafetyFilter, time: float | None, scan_time: float | None) -> float:
    """τ_k of a new scan [s]: ``time``, else the scan's own time, else the number of scans
    stored before."""
    if time is not None:
        return time if type(time) is float and time - time == 0.0 else as_scalar(time, "time")
    return scan_time if scan_time is not None else float(lidar._scan_count)


def takes_fresh(lidar: LidarSafetyFilter, laser: LaserScan, velocities: ArrayLike | None) -> bool:
    """Whether a scan is stored by one compiled pass over its beams (:meth:`_fresh_store`,
    :meth:`_fresh_step`): numba, a scan not classified yet, a static world and one mount
    pose (with memory too: its rows stand unless remembered points join its own)."""
    return (
        laser._classes is None
        and velocities is None
        and lidar._kernels is not None
        and (lidar.sensor_pose is None or laser.sensor_pose != _NO_POSE)
    )


def beam_tables(
    lidar: LidarSafetyFilter, laser: LaserScan, yaw: float
) -> tuple[FloatArray, FloatArray]:
    """cos and sin of a scan's beams turned by the mount's ``yaw`` [rad]
    (:func:`~hnbf.robots.laser_scan._directions`), kept for the last geometry the filter
    saw (a driver sends one): four comparisons in place of the shared table's lookup."""
    geometry = lidar._fresh_geometry
    n, first, step = laser._ranges.shape[0], laser._angle_min, laser._angle_increment
    if (
        geometry is None
        or geometry[0] != n
        or geometry[1] != first
        or geometry[2] != step
        or geometry[3] != yaw
    ):
        geometry = lidar._fresh_geometry = (
            n,
            first,
            step,
            yaw,
            _directions(n, first, step, yaw),
        )
    return geometry[4]


def compiled_rows(
    lidar: LidarSafetyFilter, points: ArrayLike
) -> tuple[FloatArray, FloatArray, float]:
    """(N, 2) points as stored, their read-only (3, N) rows z_x, z_y, ‖z‖² and min_i (l −
    z_xi)² + z_yi² [m²], in one compiled pass (:func:`~hnbf.robots.lidar_deferred.
    stored_rows`)."""
    assert lidar._kernels is not None
    return stored_rows(lidar._kernels[3], lidar._l, points)


def fresh_store(
    lidar: LidarSafetyFilter, laser: LaserScan, mount: tuple[float, float, float]
) -> tuple[FloatArray, FloatArray, float] | None:
    """A scan not classified yet, classified and stored in one compiled call
    (:func:`~hnbf.robots.lidar_jit.fresh_store_step`): its points (n, 2) [m], the
    read-only (3, N) rows whose first n columns are z_x, z_y and ‖z‖², and min_i (l −
    z_xi)² + z_yi² [m²]; None unless its beams are all in range or +inf without a
    ``valid=`` mask (the scan then keeps the classification of that pass, whole or not)."""
    assert lidar._kernels is not None
    n = laser.n_beams
    masks, z, stored = _empty((2, n), _BOOL), _empty((n, 2)), _empty((3, n))
    cos, sin = beam_tables(lidar, laser, mount[2])
    n_in, n_positive_inf, smallest = lidar._kernels[6](
        laser._ranges, laser.range_min, laser._in_range_limit(), masks, cos, sin, mount[0],
        mount[1], lidar._l, z, stored,
    )  # fmt: skip
    if not laser._adopt_masks(masks, n_in, n_positive_inf):
        return None
    stored.setflags(write=False)  # its rows inherit it (half the cost of flags.writeable)
    return z[:n_in], stored, smallest


def jump_value(lidar: LidarSafetyFilter, zx: FloatArray, zy2: FloatArray) -> float:
    """h^k(x(τ_k)) = min_i ‖l e1 − z_i‖² − d² [m²] of the new scan's robot-frame points z_i
    (``zy2`` = z_y²) at the pose they were seen from (+inf without points): the mode's
    value at the odometry pose, ‖p − m_i‖ = ‖R(θ)(l e1 − z_i)‖, in the rows' frame."""
    if not zx.shape[0]:
        return math.inf
    squared = lidar._l - zx
    squared *= squared
    squared += zy2
    return float(_minimum(squared)) - lidar._d2


def mode_builder(
    lidar: LidarSafetyFilter,
    zx: FloatArray,
    zy: FloatArray,
    moving: tuple[FloatArray, FloatArray] | None,
    pose: tuple[float, float, float],
    tau: float,
) -> Callable[[], Barrier]:
    """The mode of a stored scan, made when :attr:`hybrid_barrier` reads it
    (:func:`~hnbf.robots.lidar_deferred.scan_mode`; a partial: one C call per scan, the rotation
    made on the read)."""
    return partial(scan_mode, zx, zy, moving, pose, tau, lidar.safe_distance, lidar._l)
