"""The ROS 2 adapter's conversions, offline, on the ROS 2 (Humble) message classes of rosbags.

rclpy is not installable here, so the ROS 2 node itself never runs; what it converts does:
scans, odometry and twists in, ``Twist`` and ``DiagnosticArray`` out, each message serialised
to CDR and deserialised again as a ROS 2 graph would carry it.
"""

from __future__ import annotations

import importlib.util
import math
from itertools import islice
from typing import Any

import numpy as np
import pytest

from hnbf.robots.ros import NodeParameters, RosUnavailableError, SafetyNodeCore, ros2
from hnbf.robots.ros.messages import (
    STATUS_NAME,
    nominal_from_twist,
    pose_from_odometry,
    scan_from_message,
    status_message,
    twist_message,
)
from real_scans import iter_bag_scans

typesys = pytest.importorskip("rosbags.typesys", reason="rosbags not installed")
STORE = typesys.get_typestore(typesys.Stores.ROS2_HUMBLE)
T = STORE.types


def _roundtrip(msg: Any) -> Any:
    """CDR bytes and back, as rclpy would send and receive ``msg``."""
    return STORE.deserialize_cdr(STORE.serialize_cdr(msg, msg.__msgtype__), msg.__msgtype__)


def _time(sec: int, nanosec: int) -> Any:
    return T["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec)


def _header(sec: int = 0, nanosec: int = 0) -> Any:
    return T["std_msgs/msg/Header"](stamp=_time(sec, nanosec), frame_id="base_scan")


def _vector(x: float, y: float, z: float) -> Any:
    return T["geometry_msgs/msg/Vector3"](x=x, y=y, z=z)


def _twist(v: float, omega: float) -> Any:
    return T["geometry_msgs/msg/Twist"](linear=_vector(v, 0.0, 0.0), angular=_vector(0, 0, omega))


def ros2_scan(scan: Any, sec: int, nanosec: int) -> Any:
    """A ROS 2 ``sensor_msgs/msg/LaserScan`` with the fields of a :class:`hnbf.LaserScan`."""
    n = scan.ranges.shape[0]
    return T["sensor_msgs/msg/LaserScan"](
        header=_header(sec, nanosec),
        angle_min=scan.angle_min,
        angle_max=scan.angle_min + (n - 1) * scan.angle_increment,
        angle_increment=scan.angle_increment,
        time_increment=0.0,
        scan_time=0.1,
        range_min=scan.range_min,
        range_max=scan.range_max,
        ranges=scan.ranges.astype(np.float32),
        intensities=np.zeros(0, dtype=np.float32),
    )


def test_real_scans_convert_through_cdr() -> None:
    parameters = NodeParameters(sensor_pose=(-0.032, 0.0, 0.0))
    for k, scan in enumerate(islice(iter_bag_scans(), 0, 20)):
        msg = _roundtrip(ros2_scan(scan, 100 + k, 250_000_000))
        converted = scan_from_message(msg, parameters)
        np.testing.assert_array_equal(converted.ranges, scan.ranges)
        assert converted.time == 100 + k + 0.25
        assert converted.sensor_pose == (-0.032, 0.0, 0.0)
        assert converted.angle_min == np.float32(scan.angle_min)


def test_odometry_pose_is_x_y_yaw() -> None:
    yaw = 2.5
    pose = T["geometry_msgs/msg/Pose"](
        position=T["geometry_msgs/msg/Point"](x=1.5, y=-2.0, z=0.0),
        orientation=T["geometry_msgs/msg/Quaternion"](
            x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2)
        ),
    )
    odometry = T["nav_msgs/msg/Odometry"](
        header=_header(),
        child_frame_id="base_footprint",
        pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=np.zeros(36)),
        twist=T["geometry_msgs/msg/TwistWithCovariance"](
            twist=_twist(0.0, 0.0), covariance=np.zeros(36)
        ),
    )
    x, y, theta = pose_from_odometry(_roundtrip(odometry))
    assert (x, y) == (1.5, -2.0)
    assert theta == pytest.approx(yaw, abs=1e-12)


def test_twist_and_twist_stamped_give_the_nominal() -> None:
    assert nominal_from_twist(_roundtrip(_twist(0.2, -0.7))) == (0.2, -0.7)
    stamped = T["geometry_msgs/msg/TwistStamped"](header=_header(), twist=_twist(0.1, 0.3))
    assert nominal_from_twist(_roundtrip(stamped)) == (0.1, 0.3)


def test_command_and_status_messages_round_trip() -> None:
    types = ros2.message_types(lambda name: T[name], level_as_bytes=False)
    core = SafetyNodeCore()
    scan = next(islice(iter_bag_scans(), 180, None))  # the recording's closest approach
    core.on_nominal((0.2, 0.0), now=0.0)
    command = core.on_scan(scan_from_message(ros2_scan(scan, 7, 5), core.parameters), now=0.0)
    assert command is not None
    twist = _roundtrip(twist_message(types, command))
    assert (twist.linear.x, twist.angular.z) == (command.v, command.omega)
    assert (twist.linear.y, twist.linear.z, twist.angular.x, twist.angular.y) == (0, 0, 0, 0)
    array = _roundtrip(status_message(types, command, 12.75, hardware_id="tb3"))
    assert (array.header.stamp.sec, array.header.stamp.nanosec) == (12, 750_000_000)
    (status,) = array.status
    assert (status.name, status.hardware_id, status.level) == (STATUS_NAME, "tb3", 0)
    values = {kv.key: kv.value for kv in status.values}
    assert values["status"] == command.status == "optimal"
    assert (float(values["v"]), float(values["omega"])) == (command.v, command.omega)
    assert float(values["h"]) == command.h
    assert int(values["rows"]) == command.rows > 0
    assert float(values["scan_stamp"]) == 7 + 5e-9


def test_rclpy_level_is_one_byte() -> None:
    types = ros2.message_types(lambda name: T[name], level_as_bytes=True)
    assert types.level(2) == b"\x02"


@pytest.mark.skipif(importlib.util.find_spec("rclpy") is not None, reason="rclpy is installed")
def test_without_rclpy_the_node_says_so() -> None:
    with pytest.raises(RosUnavailableError, match="rclpy"):
        ros2.main([])


def test_the_ros2_node_refuses_a_misspelt_parameter_as_the_ros1_node() -> None:
    from hnbf.errors import InvalidParameterError
    from hnbf.robots.ros.messages import PARAMETER_NAMES, check_parameter_names
    from hnbf.robots.ros.ros2 import ROS2_PARAMETER_NAMES, given_parameters

    assert set(PARAMETER_NAMES) <= set(ROS2_PARAMETER_NAMES)

    class Overrides:  # what rclpy's Node.get_parameters_by_prefix("") returns: name → value
        def get_parameters_by_prefix(self, prefix: str) -> dict[str, object]:
            return {"max_linaer": 0.3, "use_sim_time": False, "sensor_pose": [0.1, 0, 0]}

    given = given_parameters(Overrides())
    assert given == {"max_linaer", "use_sim_time", "sensor_pose"}
    with pytest.raises(InvalidParameterError, match=r"~max_linaer \(did you mean ~max_linear\?\)"):
        check_parameter_names(given, ROS2_PARAMETER_NAMES, "/hnbf_safety_filter")
