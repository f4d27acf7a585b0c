"""The ROS 1 (rospy) adapter of the safety node: ``hnbf ros``.

Topics (relative names, so ``__ns:=`` and ``name:=/other`` remap them in the usual way):

* in: ``scan`` (``sensor_msgs/LaserScan``), ``odom`` (``nav_msgs/Odometry``, optional),
  ``cmd_vel_nominal`` (``geometry_msgs/Twist``); with ``~use_map``, ``map``
  (``nav_msgs/OccupancyGrid``, latched as map_server publishes it) and, with
  ``~map_pose_source:=topic``, ``map_pose`` (``geometry_msgs/PoseWithCovarianceStamped``,
  e.g. ``map_pose:=amcl_pose``), else TF ``~map_frame`` → ``~base_frame``;
* out: ``cmd_vel`` (``geometry_msgs/Twist``) and ``safety_status``
  (``diagnostic_msgs/DiagnosticArray``, one status per command, see
  :func:`hnbf.robots.ros.messages.status_values`).

Parameters are the private ``~name`` of :data:`hnbf.robots.ros.messages.PARAMETER_NAMES` and
``~base_frame``; any other private parameter (a misspelling such as ``_max_linaer:=0.3``) is an
:class:`~hnbf.errors.InvalidParameterError` that names the closest known one, and ``hnbf ros``
exits with status 2. The node logs through rospy (terminal and ``/rosout``): its parameters and
topics at start, and each change of status (INFO, WARN or ERROR by the status's diagnostic
level, at most once per second per status, :class:`~hnbf.robots.ros.messages.StatusLog`). All
behaviour lives in :class:`~hnbf.robots.ros.SafetyNodeCore`; this module only converts messages and
calls it under one lock (rospy runs each subscription on its own thread). Ages are measured
on ``time.monotonic()``, the header stamps of the status on ``rospy.Time.now()``.

SIGINT and SIGTERM publish one zero command (status ``"shutdown"``) and then shut rospy down;
``on_blind="raise"`` does the same after a blind or stale scan, with exit status 1.
"""

from __future__ import annotations

import signal
import threading
import time
import warnings
from collections.abc import Callable, Sequence
from types import FrameType
from typing import Any

from hnbf.errors import InvalidParameterError, SensorError
from hnbf.robots.ros.core import (
    MountLookup,
    MountPose,
    NodeCommand,
    RosUnavailableError,
    SafetyNodeCore,
    TfMountLookup,
)
from hnbf.robots.ros.messages import (
    PARAMETER_NAMES,
    MessageTypes,
    StatusLog,
    check_parameter_names,
    describe_parameters,
    map_from_message,
    nominal_from_twist,
    parameters_from,
    pose_from_map_pose,
    pose_from_odometry,
    scan_command,
    status_message,
    twist_message,
)

__all__ = ["NODE_NAME", "ROS1_PARAMETER_NAMES", "Ros1SafetyNode", "main", "message_types"]

NODE_NAME = "hnbf_safety_filter"
"""Default node name (``__name:=`` renames it)."""

ROS1_PARAMETER_NAMES: tuple[str, ...] = (*PARAMETER_NAMES, "base_frame")
"""Every private parameter the ROS 1 node reads; any other ``~name`` is refused at start
(:func:`~hnbf.robots.ros.messages.check_parameter_names`)."""

STATUS_LOG_PERIOD = 1.0
"""The least time between two log lines of one status [s] (:class:`StatusLog`)."""

ROS1_PACKAGES = (
    "python3-rospy python3-rosmaster python3-sensor-msgs python3-geometry-msgs "
    "python3-nav-msgs python3-std-msgs python3-diagnostic-msgs"
)


def _import(module: str) -> Any:
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError as error:
        raise RosUnavailableError(
            f"ROS 1: got no module {module!r} ({error}), expected rospy and the message "
            f"packages: `apt-get install {ROS1_PACKAGES}` (Debian/Ubuntu), then `make ros-env` "
            "so that the virtual environment sees them (docs/ros.md)"
        ) from error


def _tf_lookup(rospy: Any) -> MountLookup | None:
    """A TF lookup of the mount pose (``tf2_ros``, from Debian's python3-tf2-ros), or None
    when tf2_ros is not installed."""
    import importlib

    try:
        tf2_ros = importlib.import_module("tf2_ros")
    except ImportError:
        return None
    buffer = tf2_ros.Buffer()
    return TfMountLookup(buffer, rospy.Time(0), tf2_ros.TransformListener(buffer))


def _private_names(rospy: Any) -> set[str]:
    """The private parameters set for this node (``~name``: the first segment under the
    node's name) on the parameter server."""
    prefix = rospy.get_name().rstrip("/") + "/"
    return {
        name[len(prefix) :].split("/", 1)[0]
        for name in rospy.get_param_names()
        if name.startswith(prefix)
    }


def message_types() -> MessageTypes:
    """The :class:`~hnbf.robots.ros.messages.MessageTypes` of rospy.

    Raises:
        RosUnavailableError: if rospy or a message package is missing.
    """
    rospy = _import("rospy")
    geometry = _import("geometry_msgs.msg")
    diagnostic = _import("diagnostic_msgs.msg")
    std = _import("std_msgs.msg")

    def header(stamp: float, frame_id: str) -> Any:
        return std.Header(stamp=rospy.Time.from_sec(stamp), frame_id=frame_id)

    return MessageTypes(
        twist=geometry.Twist,
        vector3=geometry.Vector3,
        diagnostic_array=diagnostic.DiagnosticArray,
        diagnostic_status=diagnostic.DiagnosticStatus,
        key_value=diagnostic.KeyValue,
        header=header,
        level=int,
    )


class Ros1SafetyNode:
    """The safety node on rospy: subscriptions, publishers and the control loop.

    Args:
        argv: command-line arguments for ``rospy.init_node`` (remappings ``a:=b``,
            ``__name:=``, ``__ns:=``, private parameters ``_name:=value``).

    Raises:
        RosUnavailableError: if rospy or a message package is missing.
        InvalidParameterError: for a bad or unknown private parameter.
    """

    def __init__(self, argv: Sequence[str]) -> None:
        self._rospy = rospy = _import("rospy")
        sensor = _import("sensor_msgs.msg")
        nav = _import("nav_msgs.msg")
        geometry = _import("geometry_msgs.msg")
        diagnostic = _import("diagnostic_msgs.msg")
        self.types = message_types()
        rospy.init_node(NODE_NAME, argv=list(argv), disable_signals=True)
        try:
            check_parameter_names(_private_names(rospy), ROS1_PARAMETER_NAMES, rospy.get_name())
            self.parameters = parameters_from(
                lambda name, default: rospy.get_param("~" + name, default)
            )
        except Exception:
            # What this command line set goes again, so that the corrected command starts.
            for name in _private_names(rospy) - set(ROS1_PARAMETER_NAMES):
                if any(arg.startswith(f"_{name}:=") for arg in argv):
                    rospy.delete_param("~" + name)
            rospy.signal_shutdown("hnbf: bad parameter")
            raise
        self.core = SafetyNodeCore(self.parameters)
        self._tf = _tf_lookup(rospy)
        self.mount = MountPose(
            str(rospy.get_param("~base_frame", "base_footprint")),
            self.parameters.sensor_pose if rospy.has_param("~sensor_pose") else None,
            self._tf,
            lambda text: rospy.logwarn(text),
        )
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._failed = False
        self._status_log = StatusLog(STATUS_LOG_PERIOD)
        self._loggers = {0: rospy.loginfo, 1: rospy.logwarn, 2: rospy.logerr}
        with warnings.catch_warnings():
            # queue_size=None: synchronous publishing, so the shutdown zero leaves before exit.
            warnings.simplefilter("ignore")
            self._cmd = rospy.Publisher("cmd_vel", geometry.Twist, queue_size=None)
            self._status = rospy.Publisher(
                "safety_status", diagnostic.DiagnosticArray, queue_size=None
            )
        rospy.Subscriber("scan", sensor.LaserScan, self._on_scan, queue_size=1, tcp_nodelay=True)
        rospy.Subscriber("odom", nav.Odometry, self._on_odometry, queue_size=1, tcp_nodelay=True)
        rospy.Subscriber(
            "cmd_vel_nominal", geometry.Twist, self._on_nominal, queue_size=1, tcp_nodelay=True
        )
        if self.parameters.use_map:  # a latched topic: the map arrives on subscribing
            rospy.Subscriber("map", nav.OccupancyGrid, self._on_map, queue_size=1)
            if self.parameters.map_pose_source == "topic":
                rospy.Subscriber(
                    "map_pose", geometry.PoseWithCovarianceStamped, self._on_map_pose,
                    queue_size=1, tcp_nodelay=True,
                )  # fmt: skip
            elif self._tf is None:
                rospy.logwarn(
                    "hnbf: ~use_map with ~map_pose_source = 'tf', but tf2_ros is not "
                    "installed: no map pose, so the node stops once the map arrives "
                    "(install python3-tf2-ros, or use ~map_pose_source:=topic)"
                )
        rospy.loginfo(
            f"hnbf: {rospy.get_name()} started: {describe_parameters(self.parameters)}, "
            f"~base_frame = {self.mount.base_frame!r}; in: scan ← {rospy.resolve_name('scan')}, "
            f"odom ← {rospy.resolve_name('odom')}, cmd_vel_nominal ← "
            f"{rospy.resolve_name('cmd_vel_nominal')}; out: cmd_vel → "
            f"{rospy.resolve_name('cmd_vel')}, safety_status → "
            f"{rospy.resolve_name('safety_status')}"
        )

    # ------------------------------------------------------------------ callbacks
    def _on_scan(self, msg: Any) -> None:
        now = time.monotonic()
        refused = ""

        def step() -> NodeCommand | None:
            nonlocal refused
            frame = str(getattr(getattr(msg, "header", None), "frame_id", ""))
            self._tf_map_pose()
            command, _, refused = scan_command(
                self.core, msg, self.parameters, now, self.mount.pose(frame)
            )
            return command

        try:
            self._guarded(step)
        except Exception as error:  # a malformed message must not kill the callback thread
            self._rospy.logerr_throttle(1.0, f"hnbf: dropped a scan: {error}")
            return
        if refused:
            self._rospy.logerr_throttle(1.0, f"hnbf: invalid scan, stopping: {refused}")

    def _on_odometry(self, msg: Any) -> None:
        self._store(msg, pose_from_odometry, self.core.on_odometry, "an odometry message")

    def _on_map(self, msg: Any) -> None:
        # The distance transform runs outside the lock (_store converts first).
        self._store(
            msg, lambda grid: map_from_message(grid, self.parameters), self.core.on_map, "a map"
        )
        self._rospy.loginfo(f"hnbf: static map from {self._rospy.resolve_name('map')}")

    def _on_map_pose(self, msg: Any) -> None:
        self._store(msg, pose_from_map_pose, self.core.on_map_pose, "a map pose")

    def _tf_map_pose(self) -> None:
        """The map pose from TF before a step (``~map_pose_source = "tf"``), under the lock."""
        self.core.look_up_map_pose(self._tf, self.mount.base_frame, time.monotonic())

    def _on_nominal(self, msg: Any) -> None:
        now = time.monotonic()
        try:
            nominal = nominal_from_twist(msg)
        except InvalidParameterError as error:  # NaN or inf, or not a Twist: a stop
            with self._lock:
                self.core.on_invalid_nominal(str(error), now)
            self._rospy.logerr_throttle(1.0, f"hnbf: rejected a nominal command: {error}")
            return
        self._store(nominal, lambda value: value, self.core.on_nominal, "a nominal command")

    def _store(
        self,
        msg: Any,
        convert: Callable[[Any], Any],
        store: Callable[[Any, float], None],
        what: str,
    ) -> None:
        """Convert ``msg`` and hand it to the core at its arrival time, or log and drop it."""
        now = time.monotonic()
        try:
            value = convert(msg)
            with self._lock:
                store(value, now)
        except Exception as error:  # a malformed message must not kill the callback thread
            self._rospy.logerr_throttle(1.0, f"hnbf: dropped {what}: {error}")

    def _guarded(self, step: Any) -> None:
        """Run one core step and publish its command under the lock; log after it."""
        line = None
        with self._lock:
            try:
                command = step()
            except SensorError as error:
                self._rospy.logfatal(f"hnbf: {error}")
                self._failed = True
                self._stop.set()
                return
            if command is not None:
                line = self._publish(command)
        self._log(line)

    def _publish(self, command: NodeCommand) -> tuple[int, str] | None:
        """Publish ``command`` and its status (under the lock); return its log line, if any."""
        self._cmd.publish(twist_message(self.types, command))
        stamp = self._rospy.Time.now().to_sec()
        self._status.publish(status_message(self.types, command, stamp))
        return self._status_log.line(command, time.monotonic())

    def _log(self, line: tuple[int, str] | None) -> None:
        """Log a status line at its level (outside the lock: writing it takes time)."""
        if line is not None:
            self._loggers[line[0]](line[1])

    # ------------------------------------------------------------------ loop
    def _tick(self) -> NodeCommand | None:
        self._tf_map_pose()
        return self.core.tick(time.monotonic())

    def spin(self) -> int:
        """Run the control loop at ``~rate`` until SIGINT/SIGTERM; return the exit status."""

        def stop(signum: int, frame: FrameType | None) -> None:
            self._stop.set()

        previous = {sig: signal.signal(sig, stop) for sig in (signal.SIGINT, signal.SIGTERM)}
        period = self.parameters.period
        deadline = time.monotonic()
        try:
            while not self._stop.is_set() and not self._rospy.is_shutdown():
                deadline += period
                delay = deadline - time.monotonic()
                if delay < -period:  # fell behind by more than a period: do not burst
                    deadline = time.monotonic()
                    delay = 0.0
                if self._stop.wait(max(delay, 0.0)):
                    break
                self._guarded(self._tick)
        finally:
            line = None
            with self._lock:
                last = self.core.shutdown(time.monotonic())
                if last is not None:
                    line = self._publish(last)
            self._log(line)
            self._rospy.signal_shutdown("hnbf: shutdown")
            for sig, handler in previous.items():
                signal.signal(sig, handler)
        return 1 if self._failed else 0


def main(argv: Sequence[str]) -> int:
    """Start the ROS 1 node with ``argv`` (remappings and ``_param:=value``); block until shutdown.

    Returns:
        0 after SIGINT/SIGTERM, 1 after a blind or stale scan under ``on_blind="raise"``.

    Raises:
        RosUnavailableError: if rospy or a message package is missing.
        InvalidParameterError: for a bad or unknown private parameter.
    """
    return Ros1SafetyNode(argv).spin()
