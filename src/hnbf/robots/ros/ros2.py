"""The ROS 2 (rclpy) adapter of the safety node, as thin as the ROS 1 one.

**Not run live.** rclpy cannot be installed on the machine where hnbf is developed, so this
node has never run on a ROS 2 graph. What is tested offline: :func:`message_types` and the
conversions of :mod:`hnbf.robots.ros.messages` on the ROS 2 (Humble) message classes of ``rosbags``
(scans, odometry and twists in, ``Twist`` and ``DiagnosticArray`` out, serialised to CDR and
read back), and the replay of a ROS 2 bag. See docs/ros.md.

Same topics and parameters as :mod:`hnbf.robots.ros.ros1` (ROS 2 parameters are always the node's
own, so they are named without ``~``); remap with ``--ros-args -r scan:=/base_scan``.
"""

from __future__ import annotations

import importlib
import time
from collections.abc import Callable, Sequence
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
    split_stamp,
    status_message,
    twist_message,
)

__all__ = [
    "NODE_NAME",
    "ROS2_PARAMETER_NAMES",
    "given_parameters",
    "main",
    "message_types",
    "mount_of",
    "rclpy_lookup",
    "tf_lookup",
]

NODE_NAME = "hnbf_safety_filter"
"""Default node name."""

ROS2_PARAMETER_NAMES: tuple[str, ...] = (*PARAMETER_NAMES, "base_frame", "use_sim_time")
"""Every parameter the ROS 2 node reads (``use_sim_time`` is rclpy's own); any other one given
to it (``--ros-args -p name:=value`` or a parameter file) is refused at start, as on ROS 1
(:func:`~hnbf.robots.ros.messages.check_parameter_names`)."""

STATUS_LOG_PERIOD = 1.0
"""The least time between two log lines of one status [s], as on ROS 1."""


def given_parameters(node: Any) -> set[str]:
    """The parameters given to ``node`` (created with
    ``automatically_declare_parameters_from_overrides=True``, so that every override is
    declared): the first segment of each name."""
    return {name.split(".", 1)[0] for name in node.get_parameters_by_prefix("")}


Lookup = Callable[[str], Any]
"""``"geometry_msgs/msg/Twist"`` → the message class."""


def rclpy_lookup(name: str) -> Any:
    """The rclpy message class of ``"package/msg/Type"``.

    Raises:
        RosUnavailableError: if the package is not installed.
    """
    package, _, type_name = name.split("/")
    try:
        return getattr(importlib.import_module(f"{package}.msg"), type_name)
    except ImportError as error:
        raise RosUnavailableError(
            f"ROS 2: got no module '{package}.msg' ({error}), expected a sourced ROS 2 "
            "installation (source /opt/ros/<distro>/setup.bash)"
        ) from error


def message_types(lookup: Lookup = rclpy_lookup, *, level_as_bytes: bool = True) -> MessageTypes:
    """The :class:`~hnbf.robots.ros.messages.MessageTypes` of ROS 2.

    Args:
        lookup: finds a class by its ROS 2 name; :func:`rclpy_lookup` by default, or
            ``lambda name: typestore.types[name]`` for the message classes of ``rosbags``.
        level_as_bytes: ``DiagnosticStatus.level`` is a ROS ``byte``, which rclpy holds as a
            one-byte ``bytes`` and rosbags as an int.
    """
    time_type = lookup("builtin_interfaces/msg/Time")
    header_type = lookup("std_msgs/msg/Header")

    def header(stamp: float, frame_id: str) -> Any:
        sec, nanosec = split_stamp(stamp)
        return header_type(stamp=time_type(sec=sec, nanosec=nanosec), frame_id=frame_id)

    def level(value: int) -> Any:
        return bytes((value,)) if level_as_bytes else value

    return MessageTypes(
        twist=lookup("geometry_msgs/msg/Twist"),
        vector3=lookup("geometry_msgs/msg/Vector3"),
        diagnostic_array=lookup("diagnostic_msgs/msg/DiagnosticArray"),
        diagnostic_status=lookup("diagnostic_msgs/msg/DiagnosticStatus"),
        key_value=lookup("diagnostic_msgs/msg/KeyValue"),
        header=header,
        level=level,
    )


def tf_lookup(node: Any, rclpy: Any) -> MountLookup | None:  # pragma: no cover - rclpy
    """The mount pose from TF on ROS 2 (``tf2_ros``'s ``Buffer`` and ``TransformListener``
    on ``node``), or None where tf2_ros is not installed."""
    try:
        tf2_ros = importlib.import_module("tf2_ros")
    except ImportError:
        return None
    buffer = tf2_ros.Buffer()
    return TfMountLookup(buffer, rclpy.time.Time(), tf2_ros.TransformListener(buffer, node))


def mount_of(
    base_frame: str,
    sensor_pose: tuple[float, float, float],
    lookup: MountLookup | None,
    warn: Callable[[str], None],
) -> MountPose:
    """The ROS 2 node's :class:`~hnbf.robots.ros.core.MountPose`: a declared parameter always
    has a value, so ``sensor_pose`` counts as given when it differs from the default
    (0, 0, 0); else the base frame itself, then TF (``lookup``), then the base frame with one
    warning, as the ROS 1 node."""
    given = None if tuple(sensor_pose) == (0.0, 0.0, 0.0) else tuple(sensor_pose)
    return MountPose(base_frame, given, lookup, warn)  # type: ignore[arg-type]


def main(argv: Sequence[str]) -> int:  # pragma: no cover - needs rclpy, never run here
    """Run the ROS 2 node (``rclpy``) until shutdown; same behaviour as :mod:`hnbf.robots.ros.ros1`.

    Raises:
        RosUnavailableError: if rclpy or a message package is missing.
    """
    try:
        rclpy = importlib.import_module("rclpy")
    except ImportError as error:
        raise RosUnavailableError(
            f"ROS 2: got no module 'rclpy' ({error}), expected a sourced ROS 2 installation"
        ) from error
    types = message_types()
    rclpy.init(args=list(argv))
    # Every override declared, so that a misspelt one can be named (the ROS 1 node's check).
    node = rclpy.create_node(NODE_NAME, automatically_declare_parameters_from_overrides=True)
    check_parameter_names(
        given_parameters(node), ROS2_PARAMETER_NAMES, node.get_fully_qualified_name()
    )

    def get(name: str, default: Any) -> Any:
        if node.has_parameter(name):
            return node.get_parameter(name).value
        return node.declare_parameter(name, default).value

    parameters = parameters_from(get)
    core = SafetyNodeCore(parameters)
    tf = tf_lookup(node, rclpy)
    mount = mount_of(
        str(get("base_frame", "base_footprint")),
        parameters.sensor_pose,
        tf,
        lambda text: node.get_logger().warning(text),
    )
    cmd = node.create_publisher(rclpy_lookup("geometry_msgs/msg/Twist"), "cmd_vel", 10)
    status = node.create_publisher(
        rclpy_lookup("diagnostic_msgs/msg/DiagnosticArray"), "safety_status", 10
    )
    failed = False
    status_log = StatusLog(STATUS_LOG_PERIOD)
    logger = node.get_logger()
    loggers = {0: logger.info, 1: logger.warning, 2: logger.error}
    logger.info(
        f"hnbf: {node.get_fully_qualified_name()} started: {describe_parameters(parameters)}, "
        f"base_frame = {mount.base_frame!r}"
    )

    def publish(command: NodeCommand | None) -> None:
        if command is None:
            return
        line = status_log.line(command, time.monotonic())
        if line is not None:
            loggers[line[0]](line[1])
        cmd.publish(twist_message(types, command))
        stamp = node.get_clock().now().nanoseconds * 1e-9
        status.publish(status_message(types, command, stamp))

    def on_scan(msg: Any) -> NodeCommand | None:
        core.look_up_map_pose(tf, mount.base_frame, time.monotonic())
        frame = str(getattr(getattr(msg, "header", None), "frame_id", ""))
        command, _, refused = scan_command(
            core, msg, parameters, time.monotonic(), mount.pose(frame)
        )
        if refused:
            node.get_logger().error(
                f"hnbf: invalid scan, stopping: {refused}", throttle_duration_sec=1.0
            )
        return command

    def guarded(step: Callable[[], NodeCommand | None]) -> None:
        nonlocal failed
        try:
            publish(step())
        except SensorError as error:
            node.get_logger().fatal(f"hnbf: {error}")
            failed = True
            raise SystemExit(1) from error

    node.create_subscription(
        rclpy_lookup("sensor_msgs/msg/LaserScan"),
        "scan",
        lambda msg: guarded(lambda: on_scan(msg)),
        1,
    )
    node.create_subscription(
        rclpy_lookup("nav_msgs/msg/Odometry"),
        "odom",
        lambda msg: core.on_odometry(pose_from_odometry(msg), time.monotonic()),
        1,
    )

    def on_nominal(msg: Any) -> None:
        now = time.monotonic()
        try:
            core.on_nominal(nominal_from_twist(msg), now)
        except InvalidParameterError as error:  # NaN or inf: a stop that says why
            core.on_invalid_nominal(str(error), now)
            node.get_logger().error(
                f"hnbf: rejected a nominal command: {error}", throttle_duration_sec=1.0
            )

    node.create_subscription(
        rclpy_lookup("geometry_msgs/msg/Twist"), "cmd_vel_nominal", on_nominal, 1
    )
    if parameters.use_map:
        qos = importlib.import_module("rclpy.qos")
        # map_server and nav2's map publishers: reliable, transient local (latched), depth 1.
        latched = qos.QoSProfile(
            depth=1,
            durability=qos.DurabilityPolicy.TRANSIENT_LOCAL,
            reliability=qos.ReliabilityPolicy.RELIABLE,
        )

        def on_map(msg: Any) -> None:
            core.on_map(map_from_message(msg, parameters), time.monotonic())
            node.get_logger().info("hnbf: static map received")

        node.create_subscription(rclpy_lookup("nav_msgs/msg/OccupancyGrid"), "map", on_map, latched)
        if parameters.map_pose_source == "topic":
            node.create_subscription(
                rclpy_lookup("geometry_msgs/msg/PoseWithCovarianceStamped"),
                "map_pose",
                lambda msg: core.on_map_pose(pose_from_map_pose(msg), time.monotonic()),
                1,
            )

    def tick() -> NodeCommand | None:
        core.look_up_map_pose(tf, mount.base_frame, time.monotonic())
        return core.tick(time.monotonic())

    node.create_timer(parameters.period, lambda: guarded(tick))
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, SystemExit):
        pass
    finally:
        publish(core.shutdown(time.monotonic()))
        node.destroy_node()
        rclpy.try_shutdown()
    return 1 if failed else 0


if __name__ == "__main__":  # pragma: no cover - needs rclpy
    import sys

    try:
        sys.exit(main(sys.argv))
    except InvalidParameterError as error:  # a misspelt parameter: exit 2, as `hnbf ros`
        print(f"hnbf ros2: error: {error}", file=sys.stderr)
        sys.exit(2)
