"""Where the LIDAR sits (issue 21): ~sensor_pose, the base frame, TF, or one warning."""

from __future__ import annotations

import math

import pytest

from hnbf.robots.ros.core import MountPose, TfMountLookup


def test_the_given_pose_wins_then_the_base_frame_then_tf() -> None:
    warned: list[str] = []
    lookups: list[tuple[str, str]] = []

    def lookup(base: str, frame: str) -> tuple[float, float, float] | None:
        lookups.append((base, frame))
        return (-0.032, 0.0, 0.0) if frame == "base_scan" else None

    given = MountPose("base_footprint", (0.1, 0.0, 0.0), lookup, warned.append)
    assert given.pose("base_scan") == (0.1, 0.0, 0.0)
    assert not lookups
    mount = MountPose("base_footprint", None, lookup, warned.append)
    assert mount.pose("base_footprint") == (0.0, 0.0, 0.0)
    assert mount.pose("/base_footprint") == (0.0, 0.0, 0.0)
    assert mount.pose("") == (0.0, 0.0, 0.0)
    assert mount.pose("base_scan") == (-0.032, 0.0, 0.0)
    assert mount.pose("base_scan") == (-0.032, 0.0, 0.0)
    assert lookups == [("base_footprint", "base_scan")]  # a mount is static: looked up once
    assert not warned


def test_an_unknown_mount_is_taken_at_the_base_with_one_warning() -> None:
    warned: list[str] = []
    mount = MountPose("base_footprint", None, None, warned.append)
    for _ in range(3):
        assert mount.pose("laser") == (0.0, 0.0, 0.0)
    assert len(warned) == 1
    assert "'laser'" in warned[0]
    assert "'base_footprint'" in warned[0]
    assert "~sensor_pose" in warned[0]


def test_the_tf_lookup_reads_a_real_tf2_buffer() -> None:
    # ROS 1's tf2_ros (python3-tf2-ros) holds the buffer the ROS 1 and ROS 2 nodes share.
    tf2_ros = pytest.importorskip("tf2_ros", reason="tf2_ros (python3-tf2-ros) not installed")
    rospy = pytest.importorskip("rospy", reason="rospy (python3-rospy) not installed")
    geometry = pytest.importorskip("geometry_msgs.msg", reason="geometry_msgs not installed")
    buffer = tf2_ros.Buffer(debug=False)  # debug=True would advertise a service on a master
    stamped = geometry.TransformStamped()
    stamped.header.frame_id, stamped.child_frame_id = "base_footprint", "base_scan"
    stamped.transform.translation.x, stamped.transform.translation.y = -0.032, 0.01
    yaw = 0.3
    stamped.transform.rotation.z, stamped.transform.rotation.w = (
        math.sin(yaw / 2),
        math.cos(yaw / 2),
    )
    buffer.set_transform_static(stamped, "test")
    lookup = TfMountLookup(buffer, rospy.Time(0))
    assert lookup("base_footprint", "base_scan") == pytest.approx((-0.032, 0.01, yaw))
    assert lookup("base_footprint", "laser") is None  # unknown: no wait, no raise
    mount = MountPose("base_footprint", None, lookup, lambda text: None)
    assert mount.pose("/base_scan") == pytest.approx((-0.032, 0.01, yaw))


def test_the_ros2_mount_takes_a_nonzero_sensor_pose_as_given() -> None:
    from hnbf.robots.ros.ros2 import mount_of

    warnings: list[str] = []
    found = (0.1, 0.0, 0.0)
    given = mount_of("base_link", (0.05, 0.0, 0.0), lambda base, frame: found, warnings.append)
    assert given.pose("laser") == (0.05, 0.0, 0.0)
    from_tf = mount_of("base_link", (0.0, 0.0, 0.0), lambda base, frame: found, warnings.append)
    assert from_tf.pose("laser") == found
    blind = mount_of("base_link", (0.0, 0.0, 0.0), None, warnings.append)
    assert blind.pose("laser") == (0.0, 0.0, 0.0)
    assert blind.pose("laser") == (0.0, 0.0, 0.0)
    assert len(warnings) == 1  # once, naming both frames
    assert "base_link" in warnings[0]
    assert "laser" in warnings[0]
