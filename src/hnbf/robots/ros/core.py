"""The transport-free core of the ``hnbf ros`` safety node (Alg. 2 between planner and base).

:class:`SafetyNodeCore` holds everything the node knows: the newest scan, the newest odometry
pose (eq. (15) between scans), the newest nominal command, a
:class:`~hnbf.LidarSafetyFilter`, and the watchdogs. It takes plain Python values with the
time they arrived (``now`` [s], one clock for everything, the node's), and returns a
:class:`NodeCommand` to publish, or None when there is nothing new to say. It imports no ROS
module: the ROS 1 and ROS 2 adapters (:mod:`hnbf.robots.ros.ros1`, :mod:`hnbf.robots.ros.ros2`) only
turn messages into these calls and commands back into messages, and :mod:`hnbf.apps.replay` drives
the same core from a recorded bag.

When a command is computed:

* **on every scan** (:meth:`SafetyNodeCore.on_scan`): the scan is stored with
  :meth:`~hnbf.LidarSafetyFilter.update_scan` at the newest odometry pose (the origin while no
  odometry has arrived) and the filter runs at once. Without odometry the command is
  :meth:`~hnbf.LidarSafetyFilter.filter`'s on the scan where its compiled step decides it,
  and the store is made when first read (:func:`~hnbf.robots.lidar_deferred.filter_and_defer`);
* **on every control tick** (:meth:`SafetyNodeCore.tick`, ``rate`` [Hz]) *with odometry*:
  :meth:`~hnbf.LidarSafetyFilter.filter_at` at the newest odometry pose, eq. (15). Without
  odometry a tick publishes only what a watchdog demands (the filter runs once per scan, as
  without a pose the stored scan cannot be moved into the current frame).

The watchdogs (ages are measured from the *arrival* of a message on the node's clock, not
from its header stamp, so a clock offset between machines cannot hide a silent sensor):

* no scan for ``max_scan_age`` [s] (or none yet): a stop, status ``"stale"``, through
  ``filter_at(..., time=now)``, following ``on_blind``;
* odometry used so far, but none for ``max_scan_age`` [s]: a stop, status ``"stale"``;
* a blind scan (too little of the travel sector seen, e.g. all NaN): the ``on_blind`` policy,
  status ``"blind"``; ``on_blind="raise"`` raises :class:`~hnbf.SensorError` from the call,
  and the adapters then publish one zero command and shut the node down;
* no nominal command for ``max_command_age`` [s] (or none yet), or a rejected one (NaN or
  inf, :meth:`SafetyNodeCore.on_invalid_nominal`: the detail names the field and value):
  exactly zero, status ``"no_nominal"`` (the filter still runs on a zero nominal, for ``h``
  and the rows);
* with a static map (``use_map``, :meth:`SafetyNodeCore.on_map`): no map-frame pose yet
  (:meth:`SafetyNodeCore.on_map_pose`), or none for ``max_map_pose_age`` [s]: a stop, status
  ``"stale"``, whose detail names the map pose (never the nominal command). Until the first
  map arrives the node filters with the scan alone, as without ``use_map``, and every
  command's detail says so;
* :meth:`SafetyNodeCore.shutdown`: one zero command, status ``"shutdown"``; every later call
  returns None.

The node never republishes an old command: every command it returns was computed in that call
from the newest scan and the newest nominal, or is a zero/stop.
"""

from __future__ import annotations

import math
import time as _time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal, get_args

import numpy as np
import numpy.typing as npt

from hnbf._typing import ArrayLike, FloatArray
from hnbf.core.filtering.result import FilterResult
from hnbf.errors import HNBFError, InvalidParameterError
from hnbf.robots.laser_scan import LaserScan
from hnbf.robots.lidar import DEFAULT_MAX_SCAN_AGE, BlindPolicy, LidarSafetyFilter
from hnbf.robots.lidar_deferred import filter_and_defer

__all__ = [
    "DEFAULT_MAX_COMMAND_AGE",
    "DEFAULT_RATE",
    "NODE_STATUSES",
    "NodeCommand",
    "NodeParameters",
    "NodeStatus",
    "RosUnavailableError",
    "SafetyNodeCore",
    "TfMountLookup",
]


class RosUnavailableError(HNBFError, ImportError):
    """A ROS client library or message package that an adapter needs is not installed."""


DEFAULT_MAX_COMMAND_AGE = 0.5
"""Default ``max_command_age`` [s]: a planner publishing at ≥ 10 Hz may drop four commands."""

DEFAULT_RATE = 50.0
"""Default control rate [Hz] of the ticks (the paper's Alg. 2 runs in about 10 ms, so up to
100 Hz; 50 Hz is ten control steps per 5 Hz LDS-01 scan at a fraction of a core)."""

NodeStatus = Literal[
    "optimal",
    "unconstrained",
    "relaxed",
    "recovering",
    "blind",
    "stale",
    "invalid",
    "no_nominal",
    "shutdown",
]
"""What a :class:`NodeCommand` is: a :data:`~hnbf.core.filtering.result.Status` of the filter, or
``"invalid"`` (the newest scan message was malformed, e.g. its beam count contradicts its
angles: a stop until a valid scan arrives), ``"no_nominal"`` (no fresh nominal command: zero)
or ``"shutdown"`` (the last, zero, command)."""

NODE_STATUSES: tuple[str, ...] = get_args(NodeStatus)
"""Every :data:`NodeStatus`, in the order of the replay summary."""


@dataclass(frozen=True)
class NodeParameters:
    """The node's parameters (ROS private parameters ``~name``), with the paper's defaults.

    Args:
        nid_offset: NID offset l [m] (Sec. V and ``examples/scenarios/paper.toml``: 0.05).
        safe_distance: d [m] (Sec. V: 0.2).
        gamma: γ of α(h) = γh³ [1/(s·m⁴)] (Sec. V: 100).
        eps: almost-active margin ε [m²] (Sec. V: 0.2).
        max_linear: |v| limit [m/s] (TurtleBot3 Burger: 0.22).
        max_angular: |ω| limit [rad/s] (TurtleBot3 Burger: 2.84).
        max_scan_age: oldest usable scan [s] (2.5 periods of the 5 Hz LDS-01: 0.5).
        max_command_age: oldest usable nominal command [s] (0.5).
        rate: control rate of the ticks [Hz] (50).
        on_blind: ``"stop"``, ``"raise"`` or ``"ignore"``, see :class:`~hnbf.LidarSafetyFilter`.
        sensor_pose: the LIDAR's mount pose (x [m], y [m], yaw [rad]) in the frame of the
            wheel axis centre (the robot frame of eq. (14)); TurtleBot3 Burger:
            (−0.032, 0, 0).
        control_period: T [s] for which a command is held, for the sampled-data rows of
            :mod:`hnbf.core.sampled` (h ≥ 0 between commands too); None (the default)
            becomes 1/``rate``, 0 gives the continuous-time filter of the paper. Without
            odometry the node computes a command only per scan: set it to the scan period.
        latency: τ ≥ 0 [s] from the scan (or odometry) to the command on the wheels
            (``filter_at`` moves the stored scan to the newest pose, eq. (15), so the scan's
            age is not part of it).
        velocities: ``"estimated"`` (default): with odometry, each scan's point velocities
            are estimated from the previous scan
            (:func:`~hnbf.robots.scan_velocity.estimate_point_velocities`, clusters, a 1 m/s
            limit) and the rows carry them (people who walk); a scan whose estimate is zero
            everywhere is stored as static, so scan memory keeps working. ``"none"``: the
            paper's static world. Without odometry nothing is estimated (the robot's own
            motion between scans is unknown).
        use_map: subscribe to a static map (``nav_msgs/OccupancyGrid`` on ``map``, latched /
            transient local) and filter against scan ∧ map (``static_map`` of
            :class:`~hnbf.LidarSafetyFilter`, docs/ros.md). With a ``control_period`` (the
            default 1/``rate``) the map row is a sampled row too
            (:mod:`hnbf.robots.lidar_map`): the map needs ``unknown="occupied"``.
        map_frame: the map's frame (``map``): the pose is the transform ``map_frame`` →
            base frame (TF) when ``map_pose_source`` is ``"tf"``.
        map_pose_source: ``"tf"`` (default: looked up at every tick and scan) or ``"topic"``
            (``geometry_msgs/PoseWithCovarianceStamped`` on ``map_pose``, e.g. AMCL's
            ``amcl_pose``). Between two poses odometry carries it forward.
        max_map_pose_age: oldest usable map pose [s] (0.5); older: the stop, ``"stale"``.

    Raises:
        InvalidParameterError: for a non-finite or non-positive limit, age or rate, an
            unknown ``on_blind``, a ``sensor_pose`` that is not three finite numbers, or a
            negative or non-finite ``control_period`` or ``latency`` (or a latency with
            ``control_period = 0``).
    """

    nid_offset: float = 0.05
    safe_distance: float = 0.2
    gamma: float = 100.0
    eps: float = 0.2
    max_linear: float = 0.22
    max_angular: float = 2.84
    max_scan_age: float = DEFAULT_MAX_SCAN_AGE
    max_command_age: float = DEFAULT_MAX_COMMAND_AGE
    rate: float = DEFAULT_RATE
    on_blind: BlindPolicy = "stop"
    sensor_pose: tuple[float, float, float] = (0.0, 0.0, 0.0)
    control_period: float | None = None
    latency: float = 0.0
    velocities: Literal["estimated", "none"] = "estimated"
    use_map: bool = False
    map_frame: str = "map"
    map_pose_source: Literal["tf", "topic"] = "tf"
    max_map_pose_age: float = DEFAULT_MAX_SCAN_AGE

    def __post_init__(self) -> None:
        for name in (
            "max_linear", "max_angular", "max_scan_age", "max_command_age", "rate",
            "max_map_pose_age",
        ):  # fmt: skip
            value = getattr(self, name)
            if (
                isinstance(value, bool)
                or not isinstance(value, (int, float))
                or not math.isfinite(value)
                or value <= 0
            ):
                raise InvalidParameterError(
                    f"{name}: got {value!r}, expected a finite positive number"
                )
        if self.velocities not in ("estimated", "none"):
            raise InvalidParameterError(
                f"velocities: got {self.velocities!r}, expected 'estimated' (point velocities "
                "from consecutive scans) or 'none' (a static world)"
            )
        if self.on_blind not in ("stop", "raise", "ignore"):
            raise InvalidParameterError(
                f"on_blind: got {self.on_blind!r}, expected 'stop', 'raise' or 'ignore'"
            )
        if not isinstance(self.use_map, bool):
            raise InvalidParameterError(f"use_map: got {self.use_map!r}, expected true or false")
        if self.map_pose_source not in ("tf", "topic"):
            raise InvalidParameterError(
                f"map_pose_source: got {self.map_pose_source!r}, expected 'tf' (map_frame → "
                "base frame) or 'topic' (geometry_msgs/PoseWithCovarianceStamped on map_pose)"
            )
        if not isinstance(self.map_frame, str) or not self.map_frame.strip("/"):
            raise InvalidParameterError(
                f"map_frame: got {self.map_frame!r}, expected a frame name such as 'map'"
            )
        pose = self.sensor_pose
        if (
            isinstance(pose, (str, bytes))
            or len(pose) != 3
            or not all(
                isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
                for v in pose
            )
        ):
            raise InvalidParameterError(
                f"sensor_pose: got {pose!r}, expected three finite numbers [x m, y m, yaw rad]"
            )
        object.__setattr__(self, "sensor_pose", tuple(float(v) for v in pose))
        for name in ("control_period", "latency"):
            value = getattr(self, name)
            if value is None:
                continue
            if (
                isinstance(value, bool)
                or not isinstance(value, (int, float))
                or not math.isfinite(value)
                or value < 0
            ):
                raise InvalidParameterError(
                    f"{name}: got {value!r}, expected a finite number ≥ 0 [s]"
                )
            object.__setattr__(self, name, float(value))
        if self.control_period is None:
            object.__setattr__(self, "control_period", 1.0 / self.rate)
        if self.latency > 0.0 and self.control_period == 0.0:
            raise InvalidParameterError(
                f"latency: got {self.latency!r} s with control_period = 0, expected a "
                "control period too (the margin covers the held command after the latency)"
            )

    @property
    def period(self) -> float:
        """The control period 1/rate [s]."""
        return 1.0 / self.rate

    def make_filter(self) -> LidarSafetyFilter:
        """The :class:`~hnbf.LidarSafetyFilter` these parameters describe (G = L⁻¹)."""
        return LidarSafetyFilter(
            self.nid_offset,
            self.safe_distance,
            gamma=self.gamma,
            eps=self.eps,
            input_bounds=(
                (-self.max_linear, -self.max_angular),
                (self.max_linear, self.max_angular),
            ),
            on_blind=self.on_blind,
            max_scan_age=self.max_scan_age,
            # A scan message carries its mount pose (scan_from_message: ~sensor_pose, or TF);
            # the filter keeps ~sensor_pose for scans handed to the core without one.
            sensor_pose=None if self.sensor_pose == (0.0, 0.0, 0.0) else self.sensor_pose,
            control_period=self.control_period or None,  # 0: the continuous-time filter
            latency=self.latency if self.control_period else None,
        )


MountLookup = Callable[[str, str], tuple[float, float, float] | None]
"""``lookup(base_frame, frame_id)``: the pose (x [m], y [m], yaw [rad]) of ``frame_id`` in
``base_frame`` (a TF lookup), or None when it is not known (yet)."""


class TfMountLookup:
    """A :data:`MountLookup` on a tf2 buffer: the newest transform from the base frame to the
    scan's frame, as (x [m], y [m], yaw [rad]); None while it is not known (never a wait).

    ROS 1 and ROS 2 share it: ``tf2_ros.Buffer()`` with ``tf2_ros.TransformListener(buffer)``
    (ROS 1) or ``TransformListener(buffer, node)`` (ROS 2) filling it, and ``latest`` the
    time that asks for the newest transform (``rospy.Time(0)``, ``rclpy.time.Time()``).

    Args:
        buffer: a ``tf2_ros.Buffer`` (anything with ``lookup_transform(target, source, time)``).
        latest: the time argument of the newest transform.
        listener: the ``TransformListener`` that fills ``buffer``, kept alive with it.
    """

    def __init__(self, buffer: Any, latest: Any, listener: Any = None) -> None:
        self._buffer = buffer
        self._latest = latest
        self._listener = listener

    def __call__(self, base: str, frame: str) -> tuple[float, float, float] | None:
        try:
            stamped = self._buffer.lookup_transform(base, frame, self._latest)
        except Exception:  # not (yet) known: tf2's lookup, connectivity and extrapolation errors
            return None
        t, q = stamped.transform.translation, stamped.transform.rotation
        yaw = math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))
        return (float(t.x), float(t.y), yaw)


class MountPose:
    """Where the LIDAR sits on the robot, for each scan's ``header.frame_id`` (issue 21).

    In this order: ``~sensor_pose`` when it was given; the origin when the scan's frame is the
    base frame (or empty); the transform ``lookup`` finds from the base frame to the scan's
    frame (TF; a mount is static, so the first one found is kept); else the origin, with one
    warning that names both frames, since a LIDAR 10 cm ahead of the axle that is taken to sit
    on it lets the robot reverse to within a centimetre of an obstacle.

    Args:
        base_frame: the robot frame of eq. (14) (``~base_frame``; TurtleBot3:
            ``base_footprint``).
        given: ``~sensor_pose`` when it was given, else None.
        lookup: a :data:`MountLookup` (TF), or None without TF.
        warn: called once with the warning.
    """

    def __init__(
        self,
        base_frame: str,
        given: tuple[float, float, float] | None,
        lookup: MountLookup | None,
        warn: Callable[[str], None],
    ) -> None:
        self.base_frame = base_frame
        self._given = given
        self._lookup = lookup
        self._warn = warn
        self._found: dict[str, tuple[float, float, float]] = {}
        self._warned = False

    def pose(self, frame_id: str) -> tuple[float, float, float]:
        """The mount pose of a scan in ``frame_id``."""
        if self._given is not None:
            return self._given
        frame = frame_id.lstrip("/")
        if not frame or frame == self.base_frame.lstrip("/"):
            return (0.0, 0.0, 0.0)
        found = self._found.get(frame)
        if found is None and self._lookup is not None:
            found = self._lookup(self.base_frame, frame)
            if found is not None:
                self._found[frame] = found
        if found is not None:
            return found
        if not self._warned:
            self._warned = True
            self._warn(
                f"hnbf: the scan's frame {frame!r} is not the base frame {self.base_frame!r}, and "
                "neither TF nor ~sensor_pose gives the LIDAR's mount pose: taking it at the base "
                "(set ~sensor_pose:=[x, y, yaw], ~base_frame, or publish the transform)"
            )
        return (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class NodeCommand:
    """One command for ``cmd_vel`` and what the status topic says about it.

    Attributes:
        v: linear velocity [m/s].
        omega: angular velocity [rad/s].
        status: see :data:`NodeStatus`.
        time: when it was computed [s], on the node's clock.
        sequence: 0, 1, 2, … over the commands of one core (the k-th ``cmd_vel`` message
            is the k-th status message).
        result: the filter's :class:`~hnbf.FilterResult` (None for a stop without a scan
            and for ``"shutdown"``).
        v_nominal: the nominal v that was filtered [m/s] (0 when there was none).
        omega_nominal: the nominal ω that was filtered [rad/s] (0 when there was none).
        scan_stamp: the header stamp of the scan it was computed from [s] (None: none).
        detail: why, in words, for every status but ``"optimal"`` and ``"unconstrained"``.
        step_time: wall time of the call that made it [s].
    """

    v: float
    omega: float
    status: NodeStatus
    time: float
    sequence: int
    result: FilterResult | None
    v_nominal: float
    omega_nominal: float
    scan_stamp: float | None
    detail: str
    step_time: float

    @property
    def h(self) -> float:
        """h = min_i h_i of the scan [m²] (NaN when unknown: no scan, blind, shutdown)."""
        return math.nan if self.result is None else self.result.h

    @property
    def rows(self) -> int:
        """Number of almost-active rows of QP (14) (0 without a result)."""
        return 0 if self.result is None else len(self.result.active)

    @property
    def solve_time(self) -> float:
        """Time in the QP solver [s] (0 without a result)."""
        return 0.0 if self.result is None else self.result.solve_time

    @property
    def is_zero(self) -> bool:
        """Whether the command is exactly (0, 0)."""
        return self.v == 0.0 and self.omega == 0.0


_NO_MAP_YET = "use_map: no map received yet, filtering with the scan alone"
"""The detail of a ``use_map`` node's commands until its first map arrives."""


_Labels = npt.NDArray[np.intp]
_PreviousScan = tuple[FloatArray, tuple[float, float, float], float, _Labels | None]
"""What the velocity estimate keeps of the previous scan: its points, odometry pose, arrival
time [s] and clusters (None until an estimate formed them)."""


class SafetyNodeCore:
    """The safety node without a transport: messages in as values, commands out.

    Not thread-safe: an adapter whose callbacks run on several threads (rospy) holds a lock
    around every call.

    Args:
        parameters: the :class:`NodeParameters` (defaults: the paper's values).

    Example:
        >>> core = SafetyNodeCore()
        >>> core.on_nominal((0.2, 0.0), now=10.0)
        >>> ranges = [0.4] * 91 + [math.inf] * 269  # a wall ahead, free space elsewhere
        >>> wall = LaserScan(ranges, -math.pi / 4, math.pi / 180, 0.05, 5.0, time=1.0)
        >>> command = core.on_scan(wall, now=10.05)
        >>> command.status, 0.0 < command.v < 0.2
        ('optimal', True)
        >>> core.tick(10.5) is None  # nothing is stale yet and there is no odometry
        True
        >>> core.tick(10.6).status  # no scan for 0.55 s > max_scan_age
        'stale'
        >>> core.shutdown(10.7).status, core.tick(10.8)
        ('shutdown', None)
    """

    def __init__(self, parameters: NodeParameters | None = None) -> None:
        self.parameters = NodeParameters() if parameters is None else parameters
        self.lidar = self.parameters.make_filter().warmup()  # kernels ready before subscribing
        self._scan_arrival: float | None = None
        self._scan_stamp: float | None = None
        self._scan_with_odometry = False
        self._nominal: tuple[float, float] | None = None
        self._nominal_arrival: float | None = None
        self._pose: tuple[float, float, float] | None = None
        self._pose_arrival: float | None = None
        self._sequence = 0
        self._closed = False
        self._invalid = ""  # why the newest scan message was refused ("" when it was not)
        self._nominal_rejected = ""  # why the newest nominal was refused ("" when it was not)
        self._rejected_arrival = 0.0
        # (points, pose, arrival) of the previous scan, for velocities="estimated".
        # The previous scan's points, pose, arrival and clusters (None until an estimate).
        self._previous: _PreviousScan | None = None
        # The newest map-frame pose, its arrival and the odometry pose then (or None).
        self._map_pose: tuple[float, float, float] | None = None
        self._map_pose_arrival = 0.0
        self._map_pose_odometry: tuple[float, float, float] | None = None

    # ------------------------------------------------------------------ inputs
    @property
    def closed(self) -> bool:
        """Whether :meth:`shutdown` was called."""
        return self._closed

    @property
    def uses_odometry(self) -> bool:
        """Whether an odometry pose has arrived (then ticks filter through eq. (15))."""
        return self._pose is not None

    def on_nominal(self, u_nom: ArrayLike, now: float) -> None:
        """Store the newest nominal command (v [m/s], ω [rad/s]) that arrived at ``now`` [s].

        Raises:
            InvalidParameterError: if it is not two finite numbers.
        """
        v, omega = _finite(u_nom, 2, "nominal command", "(v [m/s], ω [rad/s])")
        self._nominal = (v, omega)
        self._nominal_arrival = float(now)
        self._nominal_rejected = ""

    def renew_nominal(self, now: float) -> None:
        """The stored nominal command arrived again at ``now`` [s]: what
        ``on_nominal(the same command, now)`` does, without validating it again (for a
        constant nominal, such as the replay's without a command topic).

        Raises:
            InvalidParameterError: if no nominal is stored (none arrived, or the last was
                refused: :meth:`on_invalid_nominal`).
        """
        if self._nominal is None:
            raise InvalidParameterError(
                "renew_nominal: got no stored nominal command, expected one from on_nominal"
            )
        self._nominal_arrival = float(now)  # _nominal_rejected is "" while a nominal is stored

    def on_invalid_nominal(self, reason: str, now: float) -> None:
        """A nominal command that could not be used arrived at ``now`` [s] (``reason`` says
        why, e.g. ``linear.x = nan``): the stored nominal is dropped, so the robot stops
        (status ``"no_nominal"``, whose detail says the nominal was rejected and why) until a
        valid one arrives. The next tick publishes the stop."""
        self._nominal = None
        self._nominal_arrival = None
        self._nominal_rejected = reason.removeprefix("nominal command: ")
        self._rejected_arrival = float(now)

    def on_odometry(self, pose: ArrayLike, now: float) -> None:
        """Store the newest odometry pose (x [m], y [m], θ [rad]) that arrived at ``now`` [s].

        Raises:
            InvalidParameterError: if it is not three finite numbers.
        """
        x, y, theta = _finite(pose, 3, "odometry pose", "(x, y [m], θ [rad])")
        self._pose = (x, y, theta)
        self._pose_arrival = float(now)

    @property
    def has_map(self) -> bool:
        """Whether a static map is installed (:meth:`on_map`)."""
        return self.lidar.static_map is not None

    def on_map(self, static_map: object, now: float) -> None:
        """Install the static map that arrived at ``now`` [s] (an
        :class:`~hnbf.OccupancyGridBarrier` in ``map_frame``, e.g.
        ``OccupancyGridBarrier.from_message(msg, safe_distance)``); a newer one replaces it.

        Raises:
            InvalidParameterError: without ``use_map``, or for a map the filter refuses.
        """
        if not self.parameters.use_map:
            raise InvalidParameterError(
                "static map: got a map for a node without use_map, expected use_map = true"
            )
        self.lidar.set_static_map(static_map)

    def on_map_pose(self, pose: ArrayLike, now: float) -> None:
        """Store the robot's newest pose (x [m], y [m], θ [rad]) in the map frame, arrived at
        ``now`` [s] (TF or a pose topic); odometry carries it forward until the next one.

        Raises:
            InvalidParameterError: if it is not three finite numbers.
        """
        x, y, theta = _finite(pose, 3, "map pose", "(x, y [m], θ [rad])")
        self._map_pose = (x, y, theta)
        self._map_pose_arrival = float(now)
        self._map_pose_odometry = self._pose

    def look_up_map_pose(self, lookup: MountLookup | None, base_frame: str, now: float) -> None:
        """With a map and ``map_pose_source = "tf"``: the pose of ``base_frame`` in
        ``map_frame`` from ``lookup`` (a :class:`TfMountLookup`), stored with
        :meth:`on_map_pose` when it is known (the adapters call it before every step). A
        lookup that keeps failing leaves the pose to age into the stop."""
        if lookup is None or not self.has_map or self.parameters.map_pose_source != "tf":
            return
        pose = lookup(self.parameters.map_frame, base_frame)
        if pose is not None:
            self.on_map_pose(pose, now)

    def _map_pose_now(self, now: float) -> tuple[tuple[float, float, float] | None, str]:
        """The map-frame pose now (the newest one moved by the odometry since it arrived),
        or None and why (none yet, or older than ``max_map_pose_age``)."""
        limit = self.parameters.max_map_pose_age
        if self._map_pose is None:
            return None, (
                f"no map pose yet: the static map needs the robot's pose in "
                f"{self.parameters.map_frame!r} ({self.parameters.map_pose_source}), "
                f"expected one within max_map_pose_age = {limit:g} s: a stop"
            )
        age = now - self._map_pose_arrival
        if age > limit:
            return None, (
                f"stale map pose: the newest pose in {self.parameters.map_frame!r} is "
                f"{age:.3g} s old, expected at most max_map_pose_age = {limit:g} s: a stop"
            )
        x, y, theta = self._map_pose
        then, current = self._map_pose_odometry, self._pose
        if then is None or current is None:
            return self._map_pose, ""
        # The odometry motion since the pose, in the robot frame then, applied in the map.
        cos, sin = math.cos(then[2]), math.sin(then[2])
        dx, dy = current[0] - then[0], current[1] - then[1]
        ax, ay = cos * dx + sin * dy, -sin * dx + cos * dy
        cos, sin = math.cos(theta), math.sin(theta)
        return (x + cos * ax - sin * ay, y + sin * ax + cos * ay, theta + current[2] - then[2]), ""

    def on_scan(self, scan: LaserScan, now: float) -> NodeCommand | None:
        """Store a scan that arrived at ``now`` [s] and filter the newest nominal against it
        (without odometry, :func:`~hnbf.robots.lidar_deferred.filter_and_defer` where it applies:
        ``filter``'s command on the scan, bit for bit, the store made when first read).

        The scan's sensor pose is taken from :attr:`NodeParameters.sensor_pose` (a message
        does not carry it). Its age is measured from ``now``, not from its stamp.

        Returns:
            The command, or None after :meth:`shutdown`.

        Raises:
            SensorError: if the scan is blind and ``on_blind="raise"``.
        """
        if self._closed:
            return None
        started = _clock()
        now = float(now)
        arrival = self._scan_arrival
        if arrival is not None and now <= arrival:
            # Scan times must increase strictly (Def. 1): a tie or a clock that stepped back
            # gives the next float after the previous scan.
            now = math.nextafter(arrival, math.inf)
        self._invalid = ""
        odometry = self._pose
        # Memory and velocity estimates need odometry: without it older scans cannot be moved
        # into this frame.
        if odometry is None:
            self._previous = None
            pose, speeds, remember = _ORIGIN, None, False
            # _command's step without odometry and map is the filter's at the scan itself.
            at_scan = self.lidar._static_map is None
        else:
            speeds = self._estimated_velocities(scan, odometry, now)
            pose, remember = odometry, True
            # With fresh odometry and no map too: the pose the scan is stored at.
            arrival = self._pose_arrival
            at_scan = (
                self.lidar._static_map is None
                and arrival is not None
                and now - arrival <= self.parameters.max_scan_age
            )
        if at_scan:  # _command's step with the store: one call
            fresh, nominal = self._nominal_at(now)
            # Without odometry: the filter's step on the scan, its store made when read.
            result = (
                None if odometry is not None else filter_and_defer(self.lidar, scan, nominal, now)
            )
            if result is None:
                # The jump is not read here: its record may wait until the hybrid barrier is.
                _, result = self.lidar._update_and_filter(
                    scan, pose, nominal, now, warn=False, remember=remember, velocities=speeds,
                    map_pose=None, record=False,
                )  # fmt: skip
            self._scan_arrival = now
            self._scan_stamp = scan._time  # scan.time, without the property's call
            self._scan_with_odometry = odometry is not None
            return self._conclude(result, now, fresh, nominal, False, started)
        self.lidar.update_scan(
            scan, pose, time=now, warn=False, remember=remember, velocities=speeds
        )
        self._scan_arrival = now
        self._scan_stamp = scan._time
        self._scan_with_odometry = odometry is not None
        return self._command(now, started)

    def on_invalid_scan(self, reason: str, now: float) -> NodeCommand | None:
        """A scan message that could not be used arrived at ``now`` [s] (``reason`` says why,
        e.g. a :class:`~hnbf.ScanIntegrityError`): the robot stops, status ``"invalid"``,
        and every tick stops too until a valid scan arrives (the older scan the filter still holds
        is not the newest view of the world, so it gives no command). None after
        :meth:`shutdown`."""
        if self._closed:
            return None
        started = _clock()
        self._invalid = f"invalid scan: {reason}"
        fresh = self._nominal_fresh(now)
        nominal = self._nominal if fresh and self._nominal is not None else (0.0, 0.0)
        return self._emit(0.0, 0.0, "invalid", float(now), None, nominal, self._invalid, started)

    def tick(self, now: float) -> NodeCommand | None:
        """One control period at ``now`` [s].

        Returns:
            With odometry, a fresh command through eq. (15). Without it, a stop or zero when a
            watchdog fires (no scan for ``max_scan_age``, no nominal for ``max_command_age``),
            otherwise None (the command of the newest scan stands; nothing old is re-sent).
            None after :meth:`shutdown`.

        Raises:
            SensorError: if the scan is stale or blind and ``on_blind="raise"``.
        """
        if self._closed:
            return None
        started = _clock()
        now = self._monotonic(now)
        if self._pose is None and not self._invalid and not self._watchdog_fired(now):
            return None
        return self._command(now, started)

    def shutdown(self, now: float) -> NodeCommand | None:
        """The last command: exactly zero, status ``"shutdown"``; None if already shut down."""
        if self._closed:
            return None
        self._closed = True
        return self._emit(
            0.0, 0.0, "shutdown", now, None, (0.0, 0.0), "the node is shutting down", 0.0
        )

    # ------------------------------------------------------------------ internals
    def _estimated_velocities(
        self, scan: LaserScan, pose: tuple[float, float, float], now: float
    ) -> FloatArray | None:
        """The scan's point velocities estimated from the previous scan (``velocities=
        "estimated"`` with odometry), or None without an estimate. Zero everywhere (a static
        world) is the static treatment in :meth:`~hnbf.LidarSafetyFilter.update_scan`."""
        if self.parameters.velocities != "estimated" or self._pose is None:
            self._previous = None
            return None
        points = self.lidar._scan_points(scan)
        previous, self._previous = self._previous, (points, pose, now, None)
        if previous is None or now <= previous[2]:
            return None
        from hnbf.robots.scan_velocity import estimate_point_velocities

        # The previous scan's clusters, formed by the estimate that had it as current.
        estimate = estimate_point_velocities(
            previous[0], points, now - previous[2], previous_pose=previous[1],
            current_pose=pose, previous_labels=previous[3],
        )  # fmt: skip
        self._previous = (points, pose, now, estimate.labels)
        return estimate.velocities  # all zero in a static world: static rows and memory

    def _monotonic(self, now: float) -> float:
        """``now``, never before the stored scan (a clock that steps back stays put)."""
        now = float(now)
        if self._scan_arrival is not None and now < self._scan_arrival:
            return self._scan_arrival
        return now

    def _nominal_fresh(self, now: float) -> bool:
        return (
            self._nominal_arrival is not None
            and now - self._nominal_arrival <= self.parameters.max_command_age
        )

    def _watchdog_fired(self, now: float) -> bool:
        scan_old = (
            self._scan_arrival is None or now - self._scan_arrival > self.parameters.max_scan_age
        )
        return scan_old or not self._nominal_fresh(now)

    def _nominal_at(self, now: float) -> tuple[bool, tuple[float, float]]:
        """Whether the nominal is fresh at ``now`` [s], and the nominal to filter (zero when
        it is not)."""
        arrival = self._nominal_arrival
        fresh = arrival is not None and now - arrival <= self.parameters.max_command_age
        return fresh, self._nominal if fresh and self._nominal is not None else (0.0, 0.0)

    def _command(self, now: float, started: float) -> NodeCommand:
        fresh, nominal = self._nominal_at(now)
        if self._invalid:
            return self._emit(0.0, 0.0, "invalid", now, None, nominal, self._invalid, started)
        if self._scan_arrival is None:
            age = "never" if self._nominal is None else "no scan yet"
            return self._emit(
                0.0, 0.0, "stale", now, None, nominal,
                f"stale scan: {age}, expected one within max_scan_age = "
                f"{self.parameters.max_scan_age:g} s",
                started,
            )  # fmt: skip
        pose = _ORIGIN
        if self._scan_with_odometry and self._pose is not None and self._pose_arrival is not None:
            pose = self._pose
            odometry_age = now - self._pose_arrival
            if odometry_age > self.parameters.max_scan_age:
                return self._emit(
                    0.0, 0.0, "stale", now, None, nominal,
                    f"stale odometry: the newest pose is {odometry_age:.3g} s old, expected at "
                    f"most max_scan_age = {self.parameters.max_scan_age:g} s",
                    started,
                )  # fmt: skip
        map_pose = None
        has_map = self.lidar._static_map is not None  # has_map, without two properties
        if has_map:
            map_pose, why = self._map_pose_now(now)
            if map_pose is None:
                return self._emit(0.0, 0.0, "stale", now, None, nominal, why, started)
        result = self.lidar.filter_at(pose, nominal, time=now, map_pose=map_pose)
        return self._conclude(result, now, fresh, nominal, has_map, started)

    def _conclude(
        self,
        result: FilterResult,
        now: float,
        fresh: bool,
        nominal: tuple[float, float],
        has_map: bool,
        started: float,
    ) -> NodeCommand:
        """The command of the filter's ``result`` at ``now`` [s]: zero without a fresh
        nominal (status ``"no_nominal"``) unless the result already stops, else its u."""
        if not fresh and not result.fail_safe:
            if self._nominal_rejected:
                detail = (
                    f"rejected the newest nominal command ({now - self._rejected_arrival:.3g} s "
                    f"ago): {self._nominal_rejected}: zero until a valid one arrives"
                )
            else:
                detail = (
                    "no nominal command yet"
                    if self._nominal_arrival is None
                    else f"no nominal command for {now - self._nominal_arrival:.3g} s"
                ) + (
                    f", expected one within max_command_age = "
                    f"{self.parameters.max_command_age:g} s: zero"
                )
            return self._emit(0.0, 0.0, "no_nominal", now, result, nominal, detail, started)
        # on_infeasible is "relax": "infeasible" (only ever raised) is not a result status here.
        status: NodeStatus = result.status  # type: ignore[assignment]
        v, omega = result.u.tolist()
        detail = result.detail
        if not has_map and self.parameters.use_map:
            # The premise use_map names (a map of what the scan cannot see) is not met yet: the
            # command is the scan's alone, and the status's detail says so.
            detail = "; ".join(filter(None, (_NO_MAP_YET, detail)))
        return self._emit(v, omega, status, now, result, nominal, detail, started)

    def _emit(
        self,
        v: float,
        omega: float,
        status: NodeStatus,
        now: float,
        result: FilterResult | None,
        nominal: tuple[float, float],
        detail: str,
        started: float,
    ) -> NodeCommand:
        # The frozen dataclass's __init__ sets its eleven fields one object.__setattr__ at a
        # time; its __dict__ filled by item stores is the same command at a third of the cost.
        command = _new(NodeCommand)
        fields = command.__dict__
        fields["v"] = v
        fields["omega"] = omega
        fields["status"] = status
        fields["time"] = float(now)
        fields["sequence"] = self._sequence
        fields["result"] = result
        fields["v_nominal"] = nominal[0]
        fields["omega_nominal"] = nominal[1]
        fields["scan_stamp"] = self._scan_stamp
        fields["detail"] = detail
        fields["step_time"] = _clock() - started if started else 0.0
        self._sequence += 1
        return command


_clock = _time.perf_counter
_new = object.__new__
_ORIGIN = (0.0, 0.0, 0.0)
"""The pose of a scan stored without odometry (and of every filter without it)."""


def _finite(value: ArrayLike, size: int, name: str, layout: str) -> list[float]:
    """``value`` as ``size`` finite floats, or InvalidParameterError naming ``name``."""
    if type(value) is np.ndarray and value.dtype == np.float64 and value.shape == (size,):
        floats: list[float] = value.tolist()  # the fast paths: a float64 vector, float tuples
    elif isinstance(value, (tuple, list)) and len(value) == size:
        floats = list(value)
    else:
        floats = []
    if floats and all(type(v) is float and v - v == 0.0 for v in floats):  # v − v: NaN for ±inf
        return floats
    try:
        values = np.asarray(value, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):  # a string, None, a ragged sequence
        values = np.empty(0)
    if values.shape != (size,) or not np.all(np.isfinite(values)):
        raise InvalidParameterError(
            f"{name}: got {value!r}, expected {size} finite numbers {layout}"
        )
    return [float(v) for v in values]
