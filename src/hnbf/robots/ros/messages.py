"""Conversions between ROS messages and the values of :class:`~hnbf.robots.ros.SafetyNodeCore`.

The field names of ``sensor_msgs/LaserScan``, ``nav_msgs/Odometry``, ``geometry_msgs/Twist``
and ``diagnostic_msgs/DiagnosticArray`` are the same in ROS 1 and ROS 2, so one set of
functions serves both adapters and the replay; what differs (the header's stamp type, the
Python type of ``DiagnosticStatus.level``, where the classes come from) is a
:class:`MessageTypes` built by each adapter. Nothing here imports ROS.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from hnbf._validation import closest_name
from hnbf.errors import InvalidParameterError
from hnbf.robots.laser_scan import LaserScan
from hnbf.robots.ros.core import NodeCommand, NodeParameters, SafetyNodeCore

if TYPE_CHECKING:
    from hnbf.core.barriers.grid import OccupancyGridBarrier

__all__ = [
    "DIAGNOSTIC_LEVELS",
    "PARAMETER_NAMES",
    "PARAMETER_UNITS",
    "STATUS_NAME",
    "MessageTypes",
    "StatusLog",
    "check_parameter_names",
    "describe_parameters",
    "map_from_message",
    "nominal_from_twist",
    "parameters_from",
    "pose_from_map_pose",
    "pose_from_odometry",
    "scan_command",
    "scan_command_of",
    "scan_from_message",
    "split_stamp",
    "status_message",
    "status_values",
    "twist_message",
]

STATUS_NAME = "hnbf_safety_filter"
"""``DiagnosticStatus.name`` of the node's status."""

DIAGNOSTIC_LEVELS: Mapping[str, int] = {
    "optimal": 0,
    "unconstrained": 0,
    "relaxed": 1,
    "recovering": 1,
    "no_nominal": 1,
    "shutdown": 1,
    "blind": 2,
    "stale": 2,
    "invalid": 2,
}
"""``DiagnosticStatus.level`` per node status: OK (0), WARN (1) or ERROR (2). ``"recovering"``
(h < 0: the robot is already within d of a scanned point, and the command pushes it out) is a
WARN, as ``"relaxed"`` is."""

PARAMETER_NAMES: tuple[str, ...] = (
    "nid_offset",
    "safe_distance",
    "gamma",
    "eps",
    "max_linear",
    "max_angular",
    "max_scan_age",
    "max_command_age",
    "rate",
    "on_blind",
    "sensor_pose",
    "control_period",
    "latency",
    "velocities",
    "use_map",
    "map_frame",
    "map_pose_source",
    "max_map_pose_age",
)
"""The node's private parameters (``~name`` in ROS 1), the fields of
:class:`~hnbf.robots.ros.NodeParameters`."""

PARAMETER_UNITS: Mapping[str, str] = {
    "nid_offset": "m",
    "safe_distance": "m",
    "gamma": "1/(s·m⁴)",
    "eps": "m²",
    "max_linear": "m/s",
    "max_angular": "rad/s",
    "max_scan_age": "s",
    "max_command_age": "s",
    "rate": "Hz",
    "sensor_pose": "m, m, rad",
    "control_period": "s",
    "max_map_pose_age": "s",
    "latency": "s",
}
"""The unit of each numeric parameter of :data:`PARAMETER_NAMES`, for the node's log."""


@dataclass(frozen=True)
class MessageTypes:
    """Where one ROS flavour's message classes come from, and how its stamps look.

    Every class is called with keyword arguments for all of its fields, which works for
    rospy, rclpy and the dataclasses of ``rosbags``.

    Attributes:
        twist: ``geometry_msgs/Twist``.
        vector3: ``geometry_msgs/Vector3``.
        diagnostic_array: ``diagnostic_msgs/DiagnosticArray``.
        diagnostic_status: ``diagnostic_msgs/DiagnosticStatus``.
        key_value: ``diagnostic_msgs/KeyValue``.
        header: (stamp [s], frame_id) → ``std_msgs/Header``.
        level: 0–3 → the Python value of ``DiagnosticStatus.level`` (an int in rospy and
            rosbags, a one-byte ``bytes`` in rclpy).
    """

    twist: Callable[..., Any]
    vector3: Callable[..., Any]
    diagnostic_array: Callable[..., Any]
    diagnostic_status: Callable[..., Any]
    key_value: Callable[..., Any]
    header: Callable[[float, str], Any]
    level: Callable[[int], Any]


def split_stamp(seconds: float) -> tuple[int, int]:
    """(sec, nanosec) of a time [s] ≥ 0, nanosec in [0, 10⁹).

    Raises:
        InvalidParameterError: for a negative or non-finite time.
    """
    if not math.isfinite(seconds) or seconds < 0:
        raise InvalidParameterError(f"stamp: got {seconds!r} s, expected a finite time ≥ 0")
    sec = math.floor(seconds)
    nanosec = round((seconds - sec) * 1e9)
    if nanosec >= 1_000_000_000:
        sec, nanosec = sec + 1, nanosec - 1_000_000_000
    return int(sec), int(nanosec)


def nominal_from_twist(msg: Any) -> tuple[float, float]:
    """(v [m/s], ω [rad/s]) = (linear.x, angular.z) of a ``Twist`` or ``TwistStamped``.

    Raises:
        InvalidParameterError: if the message has no ``linear``/``angular`` (or ``twist``), or
            ``linear.x`` or ``angular.z`` is NaN or ±inf (the message names the field and value).
    """
    twist = msg.twist if not hasattr(msg, "linear") and hasattr(msg, "twist") else msg
    try:
        v, omega = float(twist.linear.x), float(twist.angular.z)
    except AttributeError:
        raise InvalidParameterError(
            f"nominal command: got a {type(msg).__name__}, expected a geometry_msgs/Twist or "
            "TwistStamped"
        ) from None
    for field_name, value, unit in (("linear.x", v, "m/s"), ("angular.z", omega, "rad/s")):
        if not math.isfinite(value):
            raise InvalidParameterError(
                f"nominal command: got {field_name} = {value!r} {unit}, expected a finite "
                "number (fix the planner that publishes cmd_vel_nominal)"
            )
    return v, omega


def pose_from_odometry(msg: Any) -> tuple[float, float, float]:
    """(x [m], y [m], θ [rad]) of a ``nav_msgs/Odometry`` (θ: yaw of the quaternion).

    Raises:
        InvalidParameterError: if the message has no ``pose.pose``.
    """
    return _pose_of(msg, "odometry", "nav_msgs/Odometry")


def pose_from_map_pose(msg: Any) -> tuple[float, float, float]:
    """(x [m], y [m], θ [rad]) of a ``geometry_msgs/PoseWithCovarianceStamped`` (AMCL's
    ``amcl_pose``: the robot in the map frame), for ``map_pose_source = "topic"``.

    Raises:
        InvalidParameterError: if the message has no ``pose.pose``.
    """
    return _pose_of(msg, "map pose", "geometry_msgs/PoseWithCovarianceStamped")


def map_from_message(msg: Any, parameters: NodeParameters) -> OccupancyGridBarrier:
    """The static map of a ``nav_msgs/OccupancyGrid`` for the filter: an
    :class:`~hnbf.OccupancyGridBarrier` at d = ``safe_distance`` (unknown cells occupied)."""
    from hnbf.core.barriers.grid import OccupancyGridBarrier

    return OccupancyGridBarrier.from_message(msg, parameters.safe_distance)


def _pose_of(msg: Any, what: str, kind: str) -> tuple[float, float, float]:
    """(x, y, yaw) of a message with ``pose.pose`` (Odometry, PoseWithCovarianceStamped)."""
    try:
        position = msg.pose.pose.position
        q = msg.pose.pose.orientation
        x, y, z, w = float(q.x), float(q.y), float(q.z), float(q.w)
        px, py = float(position.x), float(position.y)
    except AttributeError:
        raise InvalidParameterError(
            f"{what}: got a {type(msg).__name__}, expected a {kind}"
        ) from None
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return px, py, yaw


def scan_from_message(
    msg: Any, parameters: NodeParameters, sensor_pose: tuple[float, float, float] | None = None
) -> LaserScan:
    """The :class:`~hnbf.LaserScan` of a ``sensor_msgs/LaserScan`` at ``sensor_pose`` (the
    node's ``~sensor_pose`` when None; a :class:`~hnbf.robots.ros.core.MountPose` gives it)."""
    pose = parameters.sensor_pose if sensor_pose is None else sensor_pose
    return LaserScan.from_message(msg, sensor_pose=pose)


def scan_command(
    core: SafetyNodeCore,
    msg: Any,
    parameters: NodeParameters,
    now: float,
    sensor_pose: tuple[float, float, float] | None = None,
) -> tuple[NodeCommand | None, LaserScan | None, str]:
    """Hand a ``sensor_msgs/LaserScan`` to the core at ``now`` [s]: its command, the scan (None
    when refused) and why the message was refused ("" when it was not). A message that is not
    a usable scan (a beam count that contradicts its angles, :class:`~hnbf.ScanIntegrityError`,
    a missing or non-finite field) stops the robot with the status ``"invalid"``
    (:meth:`SafetyNodeCore.on_invalid_scan`), never a crash and never the old scan."""
    return scan_command_of(core, scan_from_message, msg, now, parameters, sensor_pose)


def scan_command_of(
    core: SafetyNodeCore, decode: Callable[..., LaserScan], data: Any, now: float, *args: Any
) -> tuple[NodeCommand | None, LaserScan | None, str]:
    """:func:`scan_command` for a scan made by ``decode(data, *args)`` (a message, or the
    bytes of one, :mod:`hnbf.robots.ros.scan_wire`): the one rule for a scan that cannot be
    made, :class:`~hnbf.errors.InvalidParameterError` → the ``"invalid"`` stop."""
    try:
        scan = decode(data, *args)
    except InvalidParameterError as error:
        return core.on_invalid_scan(str(error), now), None, str(error)
    return core.on_scan(scan, now), scan, ""


def twist_message(types: MessageTypes, command: NodeCommand) -> Any:
    """The ``geometry_msgs/Twist`` of a command (linear.x = v, angular.z = ω, the rest 0)."""
    return types.twist(
        linear=types.vector3(x=command.v, y=0.0, z=0.0),
        angular=types.vector3(x=0.0, y=0.0, z=command.omega),
    )


def status_values(command: NodeCommand) -> dict[str, str]:
    """The status as text: floats in ``repr`` (exact round trip), ``""`` for none.

    Keys: ``sequence``, ``status``, ``h`` [m²], ``rows``, ``v`` [m/s], ``omega`` [rad/s],
    ``v_nominal``, ``omega_nominal``, ``scan_stamp`` [s], ``solve_time_us``,
    ``step_time_us`` and ``detail``.
    """
    return {
        "sequence": str(command.sequence),
        "status": command.status,
        "h": repr(command.h),
        "rows": str(command.rows),
        "v": repr(command.v),
        "omega": repr(command.omega),
        "v_nominal": repr(command.v_nominal),
        "omega_nominal": repr(command.omega_nominal),
        "scan_stamp": "" if command.scan_stamp is None else repr(command.scan_stamp),
        "solve_time_us": f"{command.solve_time * 1e6:.1f}",
        "step_time_us": f"{command.step_time * 1e6:.1f}",
        "detail": command.detail,
    }


def status_message(
    types: MessageTypes, command: NodeCommand, stamp: float, *, hardware_id: str = ""
) -> Any:
    """The ``diagnostic_msgs/DiagnosticArray`` with one status for ``command``.

    Args:
        types: the flavour's classes.
        command: what was published on ``cmd_vel``.
        stamp: the header stamp [s] (the node's ROS time).
        hardware_id: ``DiagnosticStatus.hardware_id``.
    """
    status = types.diagnostic_status(
        level=types.level(DIAGNOSTIC_LEVELS[command.status]),
        name=STATUS_NAME,
        message=command.status if not command.detail else f"{command.status}: {command.detail}",
        hardware_id=hardware_id,
        values=[types.key_value(key=k, value=v) for k, v in status_values(command).items()],
    )
    return types.diagnostic_array(header=types.header(stamp, ""), status=[status])


def parameters_from(get: Callable[[str, Any], Any]) -> NodeParameters:
    """:class:`~hnbf.robots.ros.NodeParameters` from a lookup ``get(name, default)``.

    Args:
        get: returns the parameter ``name`` (one of :data:`PARAMETER_NAMES`) or ``default``;
            ``rospy.get_param("~" + name, default)`` in ROS 1.

    ``~control_period`` defaults to 1/``~rate`` (0 for the continuous-time filter) and
    ``~latency`` to 0.

    Raises:
        InvalidParameterError: for a value of the wrong type or out of range (named).
    """
    defaults = NodeParameters()
    values: dict[str, Any] = {}
    for name in PARAMETER_NAMES:
        default = getattr(defaults, name)
        if name == "control_period":  # 1/~rate, of the rate just read
            rate = values["rate"]
            default = 1.0 / rate if math.isfinite(rate) and rate > 0 else 0.0  # (refused)
        raw = get(name, list(default) if isinstance(default, tuple) else default)
        try:
            if name in ("on_blind", "velocities", "map_frame", "map_pose_source"):
                if not isinstance(raw, str):
                    raise TypeError
                values[name] = raw
            elif name == "use_map":
                if not isinstance(raw, bool):
                    raise TypeError
                values[name] = raw
            elif name == "sensor_pose":
                if isinstance(raw, (str, bytes)):
                    raise TypeError
                values[name] = tuple(float(v) for v in raw)
            else:
                if isinstance(raw, (bool, str, bytes)):
                    raise TypeError
                values[name] = float(raw)
        except (TypeError, ValueError):
            expected = {
                "on_blind": "'stop', 'raise' or 'ignore'",
                "velocities": "'estimated' or 'none'",
                "sensor_pose": "a list [x m, y m, yaw rad]",
                "use_map": "true or false",
                "map_frame": "a frame name such as 'map'",
                "map_pose_source": "'tf' or 'topic'",
            }.get(name, "a number")
            raise InvalidParameterError(f"~{name}: got {raw!r}, expected {expected}") from None
    return NodeParameters(**values)


def check_parameter_names(names: Iterable[str], known: Iterable[str], node: str) -> None:
    """Refuse a private parameter that the node does not read (a misspelling).

    Args:
        names: the private parameters set for the node (``~name``, first path segment).
        known: the names it reads (:data:`PARAMETER_NAMES`, plus the adapter's own).
        node: the node's resolved name, for the message (``/hnbf_safety_filter``).

    Raises:
        InvalidParameterError: naming each unknown parameter and the closest known one.
    """
    known = tuple(known)
    unknown = sorted(set(names) - set(known))
    if not unknown:
        return
    parts = []
    for name in unknown:
        close = closest_name(name, known)
        parts.append(f"~{name}" + (f" (did you mean ~{close}?)" if close is not None else ""))
    listed = ", ".join(f"~{name}" for name in sorted(known))
    paths = " ".join(f"{node.rstrip('/')}/{name}" for name in unknown)
    raise InvalidParameterError(
        f"got unknown private parameter{'s' if len(unknown) > 1 else ''} {', '.join(parts)} "
        f"of {node}, expected one of: {listed}; fix the spelling (_name:=value on the command "
        f"line, <param> in a launch file), or drop a stale one with `rosparam delete {paths}`"
    )


def describe_parameters(parameters: NodeParameters) -> str:
    """The parameters in one line, each with its unit, for the node's start-up log."""
    parts = []
    for name in PARAMETER_NAMES:
        value = getattr(parameters, name)
        text = (
            "[" + ", ".join(f"{v:g}" for v in value) + "]"
            if isinstance(value, tuple)
            else f"{value:g}"
            if isinstance(value, float)
            else str(value)
        )
        unit = PARAMETER_UNITS.get(name)
        parts.append(f"~{name} = {text}" + (f" [{unit}]" if unit else ""))
    return ", ".join(parts)


class StatusLog:
    """Which commands to log: each change of status, at most once per ``period`` per status.

    A change into a status that was logged less than ``period`` [s] ago is held back, and
    logged by the first later command of that status once the period has passed, so a status
    that flaps at the control rate gives at most one line per second per status and the log
    always ends on the status that lasted.

    Args:
        period: the least time between two lines of one status [s].

    Example:
        >>> log = StatusLog(1.0)
        >>> [log.changed(status, t) for status, t in
        ...  (("optimal", 0.0), ("optimal", 0.1), ("relaxed", 0.2), ("optimal", 0.3),
        ...   ("optimal", 1.2))]
        [True, False, True, False, True]
    """

    def __init__(self, period: float = 1.0) -> None:
        self.period = float(period)
        self._logged: str | None = None  # the status of the last line
        self._when: dict[str, float] = {}

    def changed(self, status: str, now: float) -> bool:
        """Whether a command of ``status`` at ``now`` [s] is to be logged (and note it)."""
        if status == self._logged:
            return False
        last = self._when.get(status)
        if last is not None and now - last < self.period:
            return False
        self._when[status] = now
        self._logged = status
        return True

    def line(self, command: NodeCommand, now: float) -> tuple[int, str] | None:
        """(level 0/1/2 of :data:`DIAGNOSTIC_LEVELS`, text) when ``command`` is to be logged,
        else None."""
        previous = self._logged
        if not self.changed(command.status, now):
            return None
        h = "" if math.isnan(command.h) else f", h = {command.h:.3g} m²"
        detail = f": {command.detail}" if command.detail else ""
        return DIAGNOSTIC_LEVELS[command.status], (
            f"hnbf: status {previous or 'start'} → {command.status}{detail} (v = {command.v:.3g} "
            f"m/s, ω = {command.omega:.3g} rad/s, nominal ({command.v_nominal:.3g}, "
            f"{command.omega_nominal:.3g}){h})"
        )
