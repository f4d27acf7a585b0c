"""IR-SIM adapter: an IR-SIM robot's LIDAR and pose in, the filtered (v, ω) out.

`IR-SIM <https://github.com/hanruihua/ir-sim>`_ (``pip install "hnbf[irsim]"``, import name
``irsim``, 2.12 or later) is a 2D robot simulator. This module turns what an IR-SIM robot
reports into what :class:`~hnbf.LidarSafetyFilter` takes, and the filtered command back into
IR-SIM's action:

* :func:`scan_of` reads the robot's ``lidar2d`` as a :class:`~hnbf.LaserScan`
  (:func:`laser_scan_from_arrays` does the conversion on plain arrays);
* :func:`pose_of` reads its state as the pose (x [m], y [m], θ [rad]);
* :func:`input_bounds_of` reads its ``vel_min``/``vel_max`` as the filter's ``input_bounds``;
* :class:`IrsimSafetyController` does one control step: a new scan goes through
  :meth:`~hnbf.LidarSafetyFilter.update_scan`, every step through
  :meth:`~hnbf.LidarSafetyFilter.filter_at` at the current pose (eq. (15)), so a LIDAR
  slower than the control loop (``scan_period``) is filtered between its scans;
  :func:`filter_step` is the same step for a loop in which every step brings a new scan.

IR-SIM is imported nowhere here: the functions read the attributes of the objects they are
given (``robot.lidar``, ``robot.state``, ``env.time``), so this module loads, type-checks and
is tested without IR-SIM; ``import hnbf`` never loads it.

What IR-SIM reports, as read from its 2.12 source (``irsim/world/sensors/lidar2d.py``):

* beam k at ``angle_min`` + k·``angle_inc``, counter-clockwise from the sensor's heading (as
  ROS); with 360° and N beams the increment is 2π/(N − 1), so the first and last beam coincide;
* ``ranges`` clipped to [``range_min``, ``range_max``], with a ``valid`` flag per beam: False
  for a miss (it reads ``range_max``) and for a return inside the blind zone (it reads
  ``range_min``). Here, as REP 117 writes them, a miss becomes +inf (free space) and a
  blind-zone return −inf (an obstacle at ``range_min``, the closest it can be);
* the sensor's mount ``offset`` (x, y, yaw) in the robot frame, which becomes the scan's
  ``sensor_pose``; the scan itself is in the sensor frame;
* a fresh scan after every ``env.step`` (its ``scan_time`` is metadata only), at the
  robot's new state; ``env.time`` is that state's time.

IR-SIM clips a robot's action to ``vel_min``/``vel_max`` (and to its acceleration window)
*after* the filter, which would break the filter's guarantee, so the controller refuses a
filter whose input bounds exceed the robot's limits, and a robot with a finite ``acce``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from hnbf._typing import ArrayLike, FloatArray
from hnbf.core.barriers import ActiveSet
from hnbf.core.filtering.policy import fail_safe
from hnbf.core.filtering.result import FilterResult, Status
from hnbf.errors import DimensionError, HNBFError, InvalidParameterError
from hnbf.robots.laser_scan import LaserScan
from hnbf.robots.lidar import LidarSafetyFilter

IRSIM_REQUIREMENT = "ir-sim>=2.12"
"""The IR-SIM this adapter was written against (the ``irsim`` extra)."""

KINEMATICS = "diff"
"""The IR-SIM kinematics of a unicycle: (v [m/s], ω [rad/s]) in, (x, y, θ) out."""

SCAN_PERIOD_TOLERANCE = 1e-9
"""Slack [s] on ``scan_period``: IR-SIM rounds ``env.time`` to 0.01 s."""


def laser_scan_from_arrays(
    ranges: ArrayLike,
    valid: ArrayLike,
    *,
    angle_min: float,
    angle_increment: float,
    range_min: float,
    range_max: float,
    time: float | None = None,
    sensor_pose: ArrayLike = (0.0, 0.0, 0.0),
) -> LaserScan:
    """IR-SIM's scan arrays as a :class:`~hnbf.LaserScan`, without IR-SIM.

    A valid beam keeps its range. An invalid beam that reads ``range_max`` or more is a miss
    and becomes +inf (free space, REP 117); one that reads less is a return inside the blind
    zone and becomes −inf (an obstacle at ``range_min``). Any other reading is left to
    :class:`~hnbf.LaserScan`'s rules (a NaN, say, is an invalid beam).

    Args:
        ranges: the N ranges [m], as IR-SIM's ``get_scan()["ranges"]``.
        valid: N booleans, True for a usable return (``get_scan()["valid"]``).
        angle_min: angle of beam 0 in the sensor frame [rad].
        angle_increment: angle between consecutive beams [rad], > 0 (IR-SIM's ``angle_inc``).
        range_min: IR-SIM's ``range_min`` [m], ≥ 0.
        range_max: IR-SIM's ``range_max`` [m], > ``range_min``.
        time: the scan's time [s] (``env.time``), or None.
        sensor_pose: the LIDAR's mount (x [m], y [m], yaw [rad]) in the robot frame
            (IR-SIM's lidar ``offset``).

    Returns:
        The scan, in the sensor frame, with ``sensor_pose`` set.

    Raises:
        DimensionError: if ``valid`` does not have one flag per range, or ``sensor_pose``
            does not have 3 entries.
        InvalidParameterError: if ``valid`` is not boolean, ``angle_increment`` is not
            positive (IR-SIM gives 0 for a single-beam LIDAR: use ``number`` ≥ 2), or any
            other :class:`~hnbf.LaserScan` check fails.

    Example:
        >>> scan = laser_scan_from_arrays(
        ...     [1.0, 3.5, 0.1], [True, False, False], angle_min=-1.0, angle_increment=1.0,
        ...     range_min=0.1, range_max=3.5, time=0.2)
        >>> scan.ranges.tolist(), scan.n_free
        ([1.0, inf, -inf], 1)
    """
    values = np.array(ranges, dtype=float, copy=True, ndmin=1)
    flags = np.asarray(valid)
    if flags.dtype != np.bool_:
        raise InvalidParameterError(
            f"valid: got dtype {flags.dtype}, expected booleans (IR-SIM's scan['valid'])"
        )
    if flags.shape != values.shape:
        raise DimensionError(
            f"valid: got shape {flags.shape}, expected one flag per range, {values.shape}"
        )
    if not float(angle_increment) > 0.0:
        raise InvalidParameterError(
            f"angle_increment: got {angle_increment!r} rad, expected a positive increment; "
            "IR-SIM gives 0 for a LIDAR of one beam: set its number to 2 or more"
        )
    far = float(range_max)
    invalid = ~flags
    values[invalid & (values >= far)] = math.inf
    values[invalid & (values < far)] = -math.inf
    return LaserScan(
        values,
        angle_min,
        angle_increment,
        range_min,
        range_max,
        time=time,
        sensor_pose=sensor_pose,
    )


def _lidar(robot: Any) -> Any:
    """The robot's ``lidar2d``, or a typed error that says how to give it one."""
    lidar = getattr(robot, "lidar", None)
    if lidar is None:
        raise InvalidParameterError(
            f"robot: got {getattr(robot, 'name', type(robot).__name__)!r} without a LIDAR, "
            "expected an IR-SIM robot with a lidar2d sensor (in the world file: "
            "sensors: [{name: 'lidar2d', ...}])"
        )
    return lidar


def scan_of(robot: Any, time: float | None = None) -> LaserScan:
    """The newest scan of an IR-SIM robot's ``lidar2d`` as a :class:`~hnbf.LaserScan`.

    Args:
        robot: an IR-SIM robot (``env.robot``, ``env.robot_list[i]``) with a ``lidar2d``.
        time: the scan's time [s], normally ``env.time`` (IR-SIM scans after every step, at
            the new state); None leaves the scan without a time.

    Returns:
        The scan (see :func:`laser_scan_from_arrays`), with the LIDAR's mount ``offset`` as
        ``sensor_pose``.

    Raises:
        InvalidParameterError: if the robot has no LIDAR, or its scan fails a check of
            :func:`laser_scan_from_arrays`.
    """
    lidar = _lidar(robot)
    scan = lidar.get_scan()
    offset = np.asarray(lidar.offset, dtype=float).reshape(-1)
    return laser_scan_from_arrays(
        scan["ranges"],
        np.asarray(scan["valid"]),
        angle_min=float(scan["angle_min"]),
        angle_increment=float(scan["angle_increment"]),
        range_min=float(scan["range_min"]),
        range_max=float(scan["range_max"]),
        time=time,
        sensor_pose=offset[:3],
    )


def _check_kinematics(robot: Any) -> None:
    kinematics = getattr(robot, "kinematics", None)
    if kinematics != KINEMATICS:
        raise InvalidParameterError(
            f"robot: got kinematics {kinematics!r}, expected {KINEMATICS!r} (the unicycle of "
            "LidarSafetyFilter); set kinematics: {name: 'diff'} in the world file"
        )


def pose_of(robot: Any) -> tuple[float, float, float]:
    """An IR-SIM ``diff`` robot's pose (x [m], y [m], θ [rad]) in the world frame.

    Raises:
        InvalidParameterError: if the robot is not a ``diff`` robot or its state is not finite.
    """
    _check_kinematics(robot)
    state = np.asarray(robot.state, dtype=float).reshape(-1)
    if state.shape[0] < 3 or not np.all(np.isfinite(state[:3])):
        raise InvalidParameterError(
            f"robot.state: got {state.tolist()}, expected a finite (x, y, θ) of a diff robot"
        )
    return float(state[0]), float(state[1]), float(state[2])


def input_bounds_of(robot: Any) -> tuple[tuple[float, float], tuple[float, float]]:
    """An IR-SIM robot's ``vel_min``/``vel_max`` as ``input_bounds`` [(m/s, rad/s)].

    Pass them to :class:`~hnbf.LidarSafetyFilter` so that the filter, not IR-SIM's clip
    after it, enforces the limits.
    """
    lower = np.asarray(robot.vel_min, dtype=float).reshape(-1)
    upper = np.asarray(robot.vel_max, dtype=float).reshape(-1)
    return (float(lower[0]), float(lower[1])), (float(upper[0]), float(upper[1]))


def action_of(u: ArrayLike) -> FloatArray:
    """(v [m/s], ω [rad/s]) as IR-SIM's action of a ``diff`` robot: a (2, 1) column."""
    column: FloatArray = np.array(u, dtype=np.float64).reshape(2, 1)
    return column


def _check_limits(robot: Any, safety_filter: LidarSafetyFilter) -> None:
    """Raise when IR-SIM would clip the filtered command (see the module docstring)."""
    (v_lo, w_lo), (v_hi, w_hi) = input_bounds_of(robot)
    robot_lower, robot_upper = np.array((v_lo, w_lo)), np.array((v_hi, w_hi))
    lower, upper = safety_filter.lower, safety_filter.upper
    fix = (
        "pass input_bounds=hnbf.integrations.irsim.input_bounds_of(robot) (or tighter) to the "
        "LidarSafetyFilter, so that the filter, not IR-SIM's clip after it, keeps them"
    )
    if lower is None or upper is None:
        raise InvalidParameterError(
            f"input_bounds: got none, expected bounds within the robot's vel_min = "
            f"{robot_lower.tolist()} and vel_max = {robot_upper.tolist()}; {fix}"
        )
    tolerance = 1e-12
    if np.any(lower < robot_lower - tolerance) or np.any(upper > robot_upper + tolerance):
        raise InvalidParameterError(
            f"input_bounds: got ({lower.tolist()}, {upper.tolist()}), expected bounds within "
            f"the robot's vel_min = {robot_lower.tolist()} and vel_max = "
            f"{robot_upper.tolist()}; {fix}"
        )
    info = getattr(robot, "info", None)
    acce = None if info is None else getattr(info, "acce", None)
    if acce is not None and np.any(np.isfinite(np.asarray(acce, dtype=float))):
        raise InvalidParameterError(
            f"robot.acce: got {np.asarray(acce, dtype=float).reshape(-1).tolist()}, expected "
            "no acceleration limit: IR-SIM would clip the filtered command to its "
            "acceleration window after the filter; remove acce from the world file"
        )


@dataclass(frozen=True)
class IrsimStep:
    """One control step of :class:`IrsimSafetyController`.

    Attributes:
        action: the filtered (v [m/s], ω [rad/s]) as IR-SIM's (2, 1) action: pass it to
            ``env.step(step.action, action_id=robot.id)``.
        result: the filter's :class:`~hnbf.FilterResult` (``u``, ``status``, ``h``, …).
        new_scan: whether this step stored a new scan (``update_scan``); False between scans,
            where the stored scan was moved to the current pose (eq. (15)).
        time: the step's time [s].
        pose: the robot's pose (x [m], y [m], θ [rad]) at the step.
    """

    action: FloatArray
    result: FilterResult
    new_scan: bool
    time: float
    pose: tuple[float, float, float]

    @property
    def status(self) -> Status:
        """The filter's status (``"blind"`` also for a scan that could not be read)."""
        return self.result.status


def _robot_and_time(env_or_robot: Any, robot_id: int, time: float | None) -> tuple[Any, float]:
    """The robot and the step's time from an IR-SIM env (``env.time``) or a robot and ``time``."""
    robots = getattr(env_or_robot, "robot_list", None)
    if robots is not None:
        if not 0 <= robot_id < len(robots):
            raise InvalidParameterError(
                f"robot_id: got {robot_id}, expected 0 … {len(robots) - 1} (the env's robots)"
            )
        robot = robots[robot_id]
        now = float(env_or_robot.time) if time is None else float(time)
    else:
        robot = env_or_robot
        if time is None:
            raise InvalidParameterError(
                "time: got None with a robot, expected time=env.time [s] (or pass the env)"
            )
        now = float(time)
    if not math.isfinite(now):
        raise InvalidParameterError(f"time: got {now!r} s, expected a finite time")
    return robot, now


class IrsimSafetyController:
    """One IR-SIM robot's LIDAR safety filter, one control step at a time.

    Each :meth:`step` reads the robot's pose and, when a new scan is due, its scan; a new scan
    is stored with :meth:`~hnbf.LidarSafetyFilter.update_scan` at the pose it was taken from,
    and every step filters with :meth:`~hnbf.LidarSafetyFilter.filter_at` at the current
    pose, eq. (15): between scans the stored scan is moved into the current frame by the
    (exact) IR-SIM pose, the odometry of the paper. A scan older than the filter's
    ``max_scan_age`` gives a ``"stale"`` stop.

    Fails safe: a scan that cannot be read (say NaN-only data of a custom sensor) gives a stop
    with status ``"blind"`` and the reason in ``detail``, and every step stops until a
    readable scan arrives; the nominal command is never the answer to missing data. A
    misconfiguration (no LIDAR, not a ``diff`` robot, bounds IR-SIM would clip) raises.

    Args:
        safety_filter: the filter, with ``input_bounds`` within the robot's limits
            (:func:`input_bounds_of`); its ``control_period`` should be IR-SIM's
            ``step_time`` for the held-interval rows. One controller per filter.
        robot_id: which of ``env.robot_list`` to control (when :meth:`step` gets the env).
        scan_period: the LIDAR's period [s], > 0: a new scan is read when this much time has
            passed since the stored one (IR-SIM scans every step; this models a slower
            LIDAR, e.g. 0.2 s for 5 Hz under a 20 Hz loop). None: every step's scan is new.
        check_limits: refuse bounds that IR-SIM would clip (see the module docstring).

    Raises:
        InvalidParameterError: if ``scan_period`` is not a positive number.

    Example (needs IR-SIM)::

        env = irsim.make("world.yaml", headless=True)
        lidar = hnbf.LidarSafetyFilter(0.05, 0.2, input_bounds=input_bounds_of(env.robot),
                                       control_period=env.step_time)
        controller = IrsimSafetyController(lidar)
        for _ in range(100):
            step = controller.step(env, my_nominal(env.robot.state))
            env.step(step.action)
    """

    def __init__(
        self,
        safety_filter: LidarSafetyFilter,
        *,
        robot_id: int = 0,
        scan_period: float | None = None,
        check_limits: bool = True,
    ) -> None:
        if not isinstance(safety_filter, LidarSafetyFilter):
            raise InvalidParameterError(
                f"safety_filter: got {type(safety_filter).__name__}, expected a "
                "hnbf.LidarSafetyFilter"
            )
        if scan_period is not None and not (math.isfinite(scan_period) and scan_period > 0.0):
            raise InvalidParameterError(
                f"scan_period: got {scan_period!r} s, expected a positive period (0.2 for a "
                "5 Hz LIDAR) or None (a new scan every step)"
            )
        self.safety_filter = safety_filter
        self.robot_id = int(robot_id)
        self.scan_period = scan_period
        self.check_limits = check_limits
        self._scan_time: float | None = None
        self._invalid = ""
        self._checked = False

    @property
    def scan_time(self) -> float | None:
        """Time [s] of the stored scan, None before the first."""
        return self._scan_time

    def _due(self, now: float) -> bool:
        if self._scan_time is None:
            return True
        if now < self._scan_time:
            raise InvalidParameterError(
                f"time: got {now!r} s, before the stored scan's {self._scan_time!r} s; after "
                "env.reset() build a new LidarSafetyFilter and IrsimSafetyController"
            )
        if now == self._scan_time:
            return False  # the same scan again (scan times must increase strictly, Def. 1)
        if self.scan_period is None or self._invalid:
            return True
        return now - self._scan_time >= self.scan_period - SCAN_PERIOD_TOLERANCE

    def step(self, env_or_robot: Any, u_nom: ArrayLike, time: float | None = None) -> IrsimStep:
        """Filter ``u_nom`` for this control step.

        Args:
            env_or_robot: the IR-SIM env (its robot ``robot_id`` and ``env.time``), or the
                robot itself together with ``time``.
            u_nom: the nominal (v [m/s], ω [rad/s]).
            time: the step's time [s]; defaults to ``env.time``, required with a robot.

        Returns:
            The :class:`IrsimStep`: ``action`` for ``env.step``, the filter's result.

        Raises:
            InvalidParameterError: for a robot without a LIDAR, not ``diff``, with bounds
                IR-SIM would clip, a missing or non-finite ``time``, or a time before the
                stored scan's.
            SensorError: if the filter's ``on_blind="raise"`` and the scan is blind or stale.
        """
        robot, now = _robot_and_time(env_or_robot, self.robot_id, time)
        lidar = self.safety_filter
        if not self._checked:
            _lidar(robot)
            _check_kinematics(robot)
            if self.check_limits:
                _check_limits(robot, lidar)
            self._checked = True
        pose = pose_of(robot)
        new_scan = self._due(now)
        if new_scan:
            try:
                scan = scan_of(robot, time=now)
            except HNBFError as error:
                self._invalid = f"invalid scan at t = {now:g} s: {error}"
            else:
                lidar.update_scan(scan, pose, time=now, warn=False)
                self._scan_time = now
                self._invalid = ""
        if self._invalid:
            result = _blind_stop(lidar, u_nom, self._invalid)
        else:
            result = lidar.filter_at(pose, u_nom, time=now)
        return IrsimStep(action_of(result.u), result, new_scan, now, pose)


def _no_rows() -> tuple[FloatArray, FloatArray, FloatArray, tuple[tuple[int, ...], ...]]:
    return np.zeros(0), np.zeros((0, 3)), np.zeros(0), ()


def _blind_stop(safety_filter: LidarSafetyFilter, u_nom: ArrayLike, reason: str) -> FilterResult:
    """The fail-safe stop of a scan that could not be read: status ``"blind"``, never u_nom."""
    nominal = np.asarray(u_nom, dtype=float).reshape(-1)
    if nominal.shape != (2,) or not np.all(np.isfinite(nominal)):
        nominal = np.zeros(2)  # the stop does not depend on it; the result must stay finite
    return fail_safe(
        "blind",
        u_nominal=nominal,
        lower=safety_filter.lower,
        upper=safety_filter.upper,
        active=ActiveSet.lazy(math.nan, 0, _no_rows),
        detail=reason,
    )


def filter_step(
    env_or_robot: Any,
    safety_filter: LidarSafetyFilter,
    u_nom: ArrayLike,
    time: float | None = None,
    *,
    robot_id: int = 0,
) -> IrsimStep:
    """One step against the robot's current scan: ``safety_filter.filter(scan, u_nom)``.

    For a loop in which every step brings a new scan and nothing is kept between steps. A
    LIDAR slower than the loop needs :class:`IrsimSafetyController` (``scan_period``).

    Args:
        env_or_robot: the IR-SIM env (robot ``robot_id``, ``env.time``) or a robot.
        safety_filter: the filter (``input_bounds`` within the robot's limits).
        u_nom: the nominal (v [m/s], ω [rad/s]).
        time: the step's time [s]; defaults to ``env.time`` (with a robot: the scan has no
            time then, and the filter cannot age it).
        robot_id: which of ``env.robot_list`` (when given the env).

    Returns:
        The :class:`IrsimStep` (``new_scan`` is True).

    Raises:
        InvalidParameterError: as :meth:`IrsimSafetyController.step`; an unreadable scan
            gives a ``"blind"`` stop instead.
    """
    robots = getattr(env_or_robot, "robot_list", None)
    if robots is not None or time is not None:
        robot, now = _robot_and_time(env_or_robot, robot_id, time)
        stamp: float | None = now
    else:
        robot, stamp, now = env_or_robot, None, math.nan
    _lidar(robot)
    _check_limits(robot, safety_filter)
    pose = pose_of(robot)
    try:
        scan = scan_of(robot, time=stamp)
    except HNBFError as error:
        result = _blind_stop(safety_filter, u_nom, f"invalid scan: {error}")
    else:
        result = safety_filter.filter(scan, u_nom, time=stamp)
    return IrsimStep(action_of(result.u), result, True, now, pose)


__all__ = [
    "IRSIM_REQUIREMENT",
    "IrsimSafetyController",
    "IrsimStep",
    "action_of",
    "filter_step",
    "input_bounds_of",
    "laser_scan_from_arrays",
    "pose_of",
    "scan_of",
]
