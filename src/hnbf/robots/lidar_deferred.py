"""The stored scan of eq. (15) made when first read: the node's step on a scan without odometry.

A node without odometry filters each new scan at the pose it was taken (the robot is where
the scan was, Δ = 0) and stores it for the control steps until the next one, which read it
only when a watchdog fires. :func:`filter_and_defer` gives that step the cost of
``LidarSafetyFilter.filter`` alone: the scan is classified and filtered in one compiled call
(:func:`~hnbf.robots.lidar_compiled.compiled_fresh_scan`), and what
``LidarSafetyFilter.update_scan(scan, (0, 0, 0), time, remember=False)`` would store (the
points z_i, the rows z_x, z_y, ‖z‖², the coverage, the hybrid barrier's mode and its jump
value h^k = min_i (l − z_xi)² + z_yi² − d²) is made from the scan when first read
(:class:`DeferredScan`), bit for bit the same.

The stored rows and the mode of any stored scan (:func:`stored_rows`, :func:`scan_rows_stored`,
:func:`scan_mode`) are made here for both: at once by ``update_scan``, on the first read here.

The command is :meth:`~hnbf.LidarSafetyFilter.filter`'s on the scan, bit for bit: the same
QP (14) as the stored scan's at Δ = 0 (``update_and_filter``), whose rows the stored points
form in another order of operations, so that h and u may differ in the last bits (a test
bounds them: 10⁻¹² m/s or rad/s in u, 10⁻¹⁰ of h, the same status).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from hnbf._typing import ArrayLike, FloatArray
from hnbf.core.barriers import Barrier, MovingPointSetBarrier, PointSetBarrier
from hnbf.core.barriers.mapped import MappedBarrier
from hnbf.robots.laser_scan import LaserScan, _directions
from hnbf.robots.lidar_compiled import compiled_fresh_scan
from hnbf.robots.lidar_coverage import _Coverage
from hnbf.robots.lidar_inputs import _nominal
from hnbf.robots.unicycle import OffsetPointMap

if TYPE_CHECKING:
    from hnbf.core.filtering.result import FilterResult
    from hnbf.robots.lidar import LidarSafetyFilter

__all__ = ["DeferredScan", "filter_and_defer", "scan_mode", "scan_rows_stored", "stored_rows"]

_STORED_POSE = (0.0, 0.0, 0.0)
"""The odometry pose of a scan stored without odometry (the robot's frame at τ_k)."""


def stored_rows(store: Any, offset: float, points: Any) -> tuple[FloatArray, FloatArray, float]:
    """(N, 2) points [m] as stored, their read-only (3, N) rows z_x, z_y, ‖z‖² and
    min_i (l − z_xi)² + z_yi² [m²] with l = ``offset`` [m], in one compiled pass (``store``:
    :func:`~hnbf.robots.lidar_jit.store_step`)."""
    contiguous = np.ascontiguousarray(points, dtype=np.float64)
    rows = np.empty((3, contiguous.shape[0]))
    smallest: float = store(contiguous, offset, rows)
    rows.flags.writeable = False  # its rows inherit it
    return contiguous, rows, smallest


def scan_rows_stored(
    store: Any, offset: float, scan: LaserScan, pose: tuple[float, float, float]
) -> tuple[FloatArray, FloatArray, float]:
    """:func:`stored_rows` of a classified scan's points z_k = (x_s, y_s) + R(ψ) r_k (cos α_k,
    sin α_k) (``LaserScan.points()``'s, bit for bit) for the sensor at ``pose`` = (x_s [m],
    y_s [m], ψ [rad]), made from its beams in the same pass (``store``:
    :func:`~hnbf.robots.lidar_jit.scan_store_step`)."""
    x, y, yaw = pose
    count = scan.n_valid
    points, rows = np.empty((count, 2)), np.empty((3, count))
    cos, sin = _directions(scan.n_beams, scan._angle_min, scan._angle_increment, yaw)
    smallest: float = store(
        scan.obstacle_ranges, scan.valid_mask, cos, sin, x, y, offset, points, rows
    )
    rows.flags.writeable = False  # its rows inherit it
    return points, rows, smallest


def scan_mode(
    zx: FloatArray,
    zy: FloatArray,
    moving: tuple[FloatArray, FloatArray] | None,
    pose: tuple[float, float, float],
    tau: float,
    safe_distance: float,
    offset: float,
) -> Barrier:
    """The mode of a stored scan: ``MappedBarrier(PointSetBarrier(m, d), OffsetPointMap(l))``
    with m_i = s + R(θ) z_i [m] in the odometry frame (``pose`` = (s, θ) at τ_k), or
    ``MovingPointSetBarrier(m, R(θ) v, d, τ_k)`` inside for points moving at v [m/s]."""
    x, y, theta = pose
    cos, sin = math.cos(theta), math.sin(theta)
    world = np.empty((zx.shape[0], 2))
    world[:, 0] = x + cos * zx - sin * zy
    world[:, 1] = y + sin * zx + cos * zy
    if moving is None:
        leaf: Barrier = PointSetBarrier(world, safe_distance)
    else:
        vx, vy = moving
        velocities = np.column_stack((cos * vx - sin * vy, sin * vx + cos * vy))
        leaf = MovingPointSetBarrier(world, velocities, safe_distance, tau)
    return MappedBarrier(leaf, OffsetPointMap(offset))


class DeferredScan:
    """A scan stored at the origin pose, switched at τ_k, whose rows are made on the first read.

    Args:
        scan: the :class:`~hnbf.LaserScan`, classified, its sensor on the axle.
        tau: τ_k [s].
        lidar: the filter that stores it (its l, d and compiled store of a scan's beams,
            :func:`~hnbf.robots.lidar_jit.scan_store_step`, are kept; not the filter).
    """

    __slots__ = ("_d", "_d2", "_offset", "_rows", "_store", "scan", "tau")

    def __init__(self, scan: LaserScan, tau: float, lidar: LidarSafetyFilter) -> None:
        assert lidar._kernels is not None
        self.scan = scan
        self.tau = tau
        self._store = lidar._kernels[4]
        self._offset = lidar._l
        self._d, self._d2 = lidar.safe_distance, lidar._d2
        self._rows: tuple[FloatArray, FloatArray, float] | None = None

    def rows(self) -> tuple[FloatArray, FloatArray, float]:
        """:func:`scan_rows_stored` of the scan, made once."""
        rows = self._rows
        if rows is None:
            scan = self.scan
            rows = self._rows = scan_rows_stored(self._store, self._offset, scan, scan._sensor_pose)
        return rows

    def stored(
        self,
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, tuple[float, float, float]]:
        """(z, z_x, z_y, ‖z‖², odometry pose): the filter's stored scan."""
        points, rows, _ = self.rows()
        return points, rows[0], rows[1], rows[2], _STORED_POSE

    def coverage(self) -> _Coverage:
        """The scan's coverage, as the filter stores it."""
        mount = self.scan._sensor_pose
        return _Coverage(self.scan, mount[2], (mount[0], mount[1]))

    def value(self) -> float:
        """The jump value h^k(x(τ_k)) = min_i (l − z_xi)² + z_yi² − d² [m²]."""
        return self.rows()[2] - self._d2

    def mode(self) -> Barrier:
        """The hybrid barrier's mode of the scan."""
        _, rows, _ = self.rows()
        return scan_mode(rows[0], rows[1], None, _STORED_POSE, self.tau, self._d, self._offset)


def filter_and_defer(
    lidar: LidarSafetyFilter, scan: LaserScan, u_nom: ArrayLike, time: float
) -> FilterResult | None:
    """``lidar.filter(scan, u_nom)`` with the scan stored at τ_k = ``time`` [s] at the
    origin pose without memory, as ``lidar.update_scan(scan, (0, 0, 0), time, warn=False,
    remember=False)`` stores it, made when first read (:class:`DeferredScan`); the switch of
    the hybrid barrier waits until the barrier is read (``HybridBarrier._wait``).

    None, with nothing stored or changed but the scan's classification, where this does not
    apply: where :func:`~hnbf.robots.lidar_compiled.compiled_fresh_scan` does not decide the
    scan (numba off, a scan of another class, with a ``valid=`` mask, already classified,
    off the axle or not tiling a turn, with readings other than in range and +inf, no return,
    or a QP its compiled step leaves: an obstacle inside the safe distance), a filter with a
    static map or its own ``sensor_pose``, the first scan, and a time that does not follow the
    last switch. The caller then stores and filters it in full (``update_and_filter``).

    Raises:
        InvalidParameterError: for a ``u_nom`` that is not two finite numbers, or a ``time``
            that is not finite (before anything is stored).
    """
    v, omega = _nominal(u_nom)
    hybrid = lidar._hybrid
    if lidar._static_map is not None or lidar.sensor_pose is not None or hybrid is None:
        return None
    tau = lidar._switch_time(time, None)  # (the given time, checked)
    if hybrid._dim != 3 or not hybrid._follows(tau):
        return None
    lidar._age = lidar._fastest = 0.0  # the robot is where the scan was taken
    result = compiled_fresh_scan(lidar, scan, scan._sensor_pose, v, omega)
    if result is None:
        return None
    deferred = DeferredScan(scan, tau, lidar)
    waits = hybrid._wait(3, (tau, deferred.mode, lidar.alpha, deferred.value))
    assert waits  # (its dimension and τ were checked above)
    lidar._defer(deferred, tau)
    return result
