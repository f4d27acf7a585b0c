"""Each robot's obstacle rows in the fleet filter: its robot-frame points or LaserScan, as
:class:`~hnbf.LidarSafetyFilter` forms them (rows 2 q_kᵀ L⁻¹ u_i ≥ −α(h_k)), the unseen rule's
bounds on v, and the points' velocities estimated from consecutive scans.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from hnbf._typing import ArrayLike, FloatArray
from hnbf.errors import DimensionError, InvalidParameterError
from hnbf.robots.batch import is_scan_list, stack_scans
from hnbf.robots.batch_coverage import blind_scans
from hnbf.robots.batch_rows import BatchRows, ScanGeometry, point_values, scan_rows
from hnbf.robots.fleet.scene import (
    _FLOAT64,
    BoolArray,
    IntArray,
    _Obstacles,
)
from hnbf.robots.laser_scan import LaserScan
from hnbf.robots.lidar import (
    MAX_COORDINATE,
)

if TYPE_CHECKING:
    from hnbf.robots.multi_robot import MultiRobotFilter


def _no_points(points: Sequence[ArrayLike], N: int) -> bool:
    """Whether ``points`` is N empty (0, 2) float64 arrays (a list or tuple; no row at all)."""
    if (type(points) is not list and type(points) is not tuple) or len(points) != N:
        return False
    for p in points:
        if type(p) is not np.ndarray or p.shape != (0, 2) or p.dtype != _FLOAT64:
            return False
    return True


def _merge(parts: list[tuple[IntArray, BatchRows]], N: int) -> BatchRows:
    """Rows of robot groups, in robot order."""
    if len(parts) == 1 and parts[0][0].size == N:
        return parts[0][1]
    width = max((rows.a1.shape[1] for _, rows in parts), default=0)
    a1 = np.zeros((N, width))
    a2 = np.zeros((N, width))
    h = np.full((N, width), math.inf)
    h_min = np.full(N, math.inf)
    count = np.zeros(N, dtype=np.intp)
    for group, rows in parts:
        w = rows.a1.shape[1]
        a1[group, :w], a2[group, :w], h[group, :w] = rows.a1, rows.a2, rows.h
        h_min[group], count[group] = rows.h_min, rows.count
    return BatchRows(a1, a2, h, h_min, count)


def _typed_scans(scans: ArrayLike | Sequence[LaserScan] | None) -> list[LaserScan] | None:
    """``scans`` as a list of LaserScans, or None for a range array (or no scans)."""
    if scans is None or not isinstance(scans, Sequence):
        return None
    messages = list(scans)
    if messages and all(isinstance(scan, LaserScan) for scan in messages):
        return [scan for scan in messages if isinstance(scan, LaserScan)]
    return None


def _unseen_limits(
    self: MultiRobotFilter,
    scans: ArrayLike | Sequence[LaserScan],
    geometry: ScanGeometry | LaserScan | None,
) -> FloatArray | None:
    """(N, 2) bounds (v_lo, v_hi) [m/s] that the unseen rule of
    :class:`~hnbf.LidarSafetyFilter` puts on each robot's v (±inf: none), or None when no
    scan has an unseen direction (or ``unseen="ignore"``)."""
    if self.unseen != "bound" or self.dynamics != "unicycle":
        return None
    from hnbf.robots.lidar import _coverage_of

    messages = list(scans) if isinstance(scans, Sequence) else []
    if messages and all(isinstance(scan, LaserScan) for scan in messages):
        typed = [scan for scan in messages if isinstance(scan, LaserScan)]
    else:
        if geometry is None:
            return None
        shared = ScanGeometry.of(geometry) if isinstance(geometry, LaserScan) else geometry
        typed = [shared.scan(row) for row in np.atleast_2d(np.asarray(scans, dtype=float))]
    limits = np.full((self.n_robots, 2), (-math.inf, math.inf))
    found = False
    for i, scan in enumerate(typed[: self.n_robots]):
        lidar = self._lidar(float(self.safe_distance[i]))
        bounds = lidar._unseen_limits(_coverage_of(scan, (0.0, 0.0, 0.0)), None)
        if bounds is not None:
            limits[i] = bounds
            found = True
    return limits if found else None


def _lidar(self: MultiRobotFilter, distance: float) -> Any:
    lidar = self._lidars.get(distance)
    if lidar is None:
        from hnbf.robots.lidar import LidarSafetyFilter

        lidar = LidarSafetyFilter(
            self.nid_offset,
            distance,
            gamma=self.gamma,
            eps=self.eps,
            alpha=self.alpha,
            backend="dense",
        )
        self._lidars[distance] = lidar
    return lidar


def _moving_points(
    self: MultiRobotFilter,
    points: Sequence[ArrayLike] | None,
    scans: ArrayLike | Sequence[LaserScan] | None,
    geometry: ScanGeometry | LaserScan | None,
    states: FloatArray,
    velocities: Sequence[ArrayLike] | None,
) -> tuple[list[FloatArray], FloatArray] | None:
    """(each robot's points, the (K, 2) stacked velocities) where some point moves:
    ``velocities`` when given, else the estimate of ``scan_velocities``; None when every
    point is static (the rows of the static world, bit for bit)."""
    N = self.n_robots
    typed = _typed_scans(scans)
    if velocities is None and (
        self.scan_velocities != "estimated" or typed is None or self.dynamics != "unicycle"
    ):
        return None
    if points is not None:
        sets, _ = self._point_sets(points)
    elif typed is not None:
        sets = [self._lidar(float(self.safe_distance[i]))._scan_points(scan)
                for i, scan in enumerate(typed)]  # fmt: skip
    else:
        shared = ScanGeometry.of(geometry) if isinstance(geometry, LaserScan) else geometry
        if shared is None:
            return None
        sets = [shared.scan(row).points() for row in np.atleast_2d(np.asarray(scans, float))]
    if len(sets) != N:
        raise DimensionError(f"points, scans: got {len(sets)} sets, expected {N}")
    if velocities is not None:
        if len(velocities) != N:
            raise DimensionError(
                f"velocities: got {len(velocities)} arrays, expected {N}: one (K_i, 2) "
                "array of point velocities [m/s] per robot"
            )
        from hnbf.robots.lidar import _velocities

        speeds = [_velocities(v, s.shape[0]) for v, s in zip(velocities, sets, strict=True)]
    else:
        assert typed is not None
        speeds = [self._estimate(i, scan, sets[i], states[i]) for i, scan in enumerate(typed)]
    stacked = np.concatenate(speeds) if speeds else np.zeros((0, 2))
    if not stacked.any():
        return None
    return sets, stacked


def _estimate(
    self: MultiRobotFilter, robot: int, scan: LaserScan, points: FloatArray, state: FloatArray
) -> FloatArray:
    """The velocities of ``points`` (robot ``robot``'s scan) from its previous stamped
    scan and the states as odometry; 0 for an unstamped or first scan. The same scan
    again gives the same velocities. A scan older than the stored one (a late message) gets
    0 and leaves the stored one in place, so that the next scan is estimated from the
    newest: its age is :meth:`filter`'s ``max_scan_age`` check, with ``time``."""
    stamp = scan.time
    last = self._last_scans[robot]
    if stamp is None:
        return np.zeros_like(points)
    if last is not None and last[0] == stamp:
        return last[3]
    if last is not None and stamp < last[0]:
        return np.zeros_like(points)
    speeds = np.zeros_like(points)
    if last is not None:
        from hnbf.robots.scan_velocity import estimate_point_velocities

        speeds = estimate_point_velocities(
            last[1], points, stamp - last[0], previous_pose=last[2], current_pose=state
        ).velocities
    self._last_scans[robot] = (stamp, points, state.copy(), speeds)
    return speeds


def _obstacle_rows(
    self: MultiRobotFilter,
    points: Sequence[ArrayLike] | None,
    scans: ArrayLike | Sequence[LaserScan] | None,
    geometry: ScanGeometry | LaserScan | None,
    nominal: FloatArray,
) -> tuple[_Obstacles | None, BoolArray | None]:
    """Each robot's obstacle rows (None without obstacles) and the blind scans (None
    without scans)."""
    if scans is not None:
        rows, blind = self._scan_rows(scans, geometry, nominal)
        a1, a2, h, robot, _ = rows.flat
        return (rows.h_min, robot, a1, a2, h), blind
    if points is None or _no_points(points, self.n_robots):
        return None, None  # no point: the rows of points=None (h_i^obs = +inf)
    return self._point_rows(points), None


def _point_rows(self: MultiRobotFilter, points: Sequence[ArrayLike]) -> _Obstacles:
    """The rows of every point, as :meth:`LidarSafetyFilter.filter` forms them: point z
    of robot i gives q = offset·e1 − z, h = ‖q‖² − d_i² [m²] and the row
    2 qx u_1 + 2·gain·qy u_2 ≥ −α(h) (offset = gain = l for the unicycle, 0 and 1 for a
    single integrator), and h_i^obs = min h (+inf without points). The almost-active
    selection is the composite's (:meth:`_compose`), within ε of min h_i^obs too."""
    sets, stacked = self._point_sets(points)
    sizes = [p.shape[0] for p in sets]
    robot = np.repeat(self._robots, sizes)
    d2 = self._obstacle_d2 if self._obstacle_d2.ndim == 0 else self._obstacle_d2[robot]
    qx, qy, h, h_min = point_values(stacked, sizes, self._offset, d2)
    qx *= 2.0
    qy *= 2.0 * self._gain
    return h_min, robot, qx, qy, h


def _point_sets(
    self: MultiRobotFilter, points: Sequence[ArrayLike]
) -> tuple[list[FloatArray], FloatArray]:
    """The N point sets as finite (K_i, 2) float64 arrays, and all of them stacked (one
    check for float64 arrays)."""
    N = self.n_robots
    if isinstance(points, list | tuple) and len(points) == N:
        for p in points:
            if not (
                type(p) is np.ndarray and p.dtype == np.float64 and p.ndim == 2
                and p.shape[1] == 2
            ):  # fmt: skip
                break
        else:
            sets: list[FloatArray] = list(points)
            stacked = np.concatenate(sets)
            if not stacked.size or (
                stacked.min() >= -MAX_COORDINATE and stacked.max() <= MAX_COORDINATE
            ):  # NaN fails both comparisons
                return sets, stacked
    from hnbf.robots.batch import as_point_batch

    point_sets = as_point_batch(points)
    if len(point_sets) != N:
        raise DimensionError(f"points: got {len(point_sets)} point sets, expected {N}")
    return point_sets, np.concatenate(point_sets)


def _scan_rows(
    self: MultiRobotFilter,
    scans: ArrayLike | Sequence[LaserScan],
    geometry: ScanGeometry | LaserScan | None,
    nominal: FloatArray,
) -> tuple[BatchRows, BoolArray]:
    """The rows of N scans and which of them are blind."""
    N = self.n_robots
    from hnbf.robots.batch import as_range_batch

    if self.dynamics != "unicycle":
        raise InvalidParameterError(
            "scans: got LIDAR scans for single integrators, expected points (world-"
            "aligned m − p_i) or the unicycle dynamics"
        )
    if is_scan_list(scans):
        assert isinstance(scans, list | tuple)
        if len(scans) != N:
            raise DimensionError(
                f"scans: got {len(scans)} LaserScans, expected one per robot ({N})"
            )
        ranges, scan_geometry = stack_scans(scans, "scans")
    else:
        if geometry is None:
            raise InvalidParameterError(
                "geometry: got None for an (N, K) range array, expected its ScanGeometry"
            )
        ranges = as_range_batch(scans)
        scan_geometry = ScanGeometry.of(geometry) if isinstance(geometry, LaserScan) else geometry
    if ranges.shape[0] != N:
        raise DimensionError(f"scans: got {ranges.shape[0]} scans, expected {N}")
    if scan_geometry.sensor_pose != (0.0, 0.0, 0.0):
        raise InvalidParameterError(
            "geometry: got a sensor off the axle, expected the LIDAR at the robot's "
            "reference point for the multi-robot filter (pass robot-frame points)"
        )
    blind = np.zeros(N, dtype=bool)
    parts: list[tuple[IntArray, BatchRows]] = []
    for group in self._groups:
        lidar = self._lidar(float(self.safe_distance[group[0]]))
        rows, usable = scan_rows(lidar, scan_geometry, ranges[group])
        blind[group] = blind_scans(lidar, scan_geometry, usable, nominal[group])
        parts.append((group, rows))
    return _merge(parts, N), blind
