"""The safety filter as a ROS node between the planner and the robot (docs/ros.md).

* :class:`SafetyNodeCore`: the transport-free core (newest scan, odometry for eq. (15), newest
  nominal command, the :class:`~hnbf.LidarSafetyFilter` and the watchdogs), plain Python;
* :mod:`hnbf.robots.ros.messages`: message ↔ value conversions shared by the adapters;
* :mod:`hnbf.robots.ros.scan_wire`: a ``sensor_msgs/LaserScan`` decoded straight from its ROS 1
  or CDR bytes (``hnbf replay``'s scans, no ROS and no ``rosbags``);
* :mod:`hnbf.robots.ros.ros1`: the rospy node, ``hnbf ros`` (tested on a live ROS 1 graph);
* :mod:`hnbf.robots.ros.ros2`: the rclpy node (import-guarded; its conversions are tested offline
  with the ROS 2 message classes of ``rosbags``, the node itself was never run live).

Importing this package imports no ROS module; ``import hnbf`` does not import it at all.
"""

from __future__ import annotations

from hnbf.robots.ros.core import (
    DEFAULT_MAX_COMMAND_AGE,
    DEFAULT_RATE,
    NODE_STATUSES,
    NodeCommand,
    NodeParameters,
    NodeStatus,
    RosUnavailableError,
    SafetyNodeCore,
)

__all__ = [
    "DEFAULT_MAX_COMMAND_AGE",
    "DEFAULT_RATE",
    "NODE_STATUSES",
    "NodeCommand",
    "NodeParameters",
    "NodeStatus",
    "RosUnavailableError",
    "SafetyNodeCore",
]
