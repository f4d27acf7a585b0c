"""``hnbf replay``'s scans through ``scan_wire``: the same commands as through ``rosbags``, bit
for bit, and a scan that does not decode an "invalid" stop, on ROS 1 and ROS 2 bags."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from hnbf.apps.replay import DEFAULT_NOMINAL, _scan_reader, replay_bag
from hnbf.robots.ros.core import NodeParameters, SafetyNodeCore
from hnbf.robots.ros.messages import scan_command

highlevel = pytest.importorskip("rosbags.highlevel", reason="rosbags not installed")
typesys = pytest.importorskip("rosbags.typesys", reason="rosbags not installed")
ROS1 = typesys.get_typestore(typesys.Stores.ROS1_NOETIC)
ROS2 = typesys.get_typestore(typesys.Stores.ROS2_HUMBLE)
SCAN = "sensor_msgs/msg/LaserScan"
SCANS = 24
BROKEN = {5, 17}
"""The scans whose bytes are cut short: an "invalid" stop each, and the next scan recovers."""


def _scan(store: Any, k: int, *, ros1: bool) -> Any:
    """Scan k: 360 float32 ranges (a wall that comes closer), a frame id of k % 6 bytes."""
    types = store.types
    sec, nanosec = divmod(10**9 * 100 + k * 200_000_000, 10**9)
    header: dict[str, Any] = {
        "stamp": types["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec),
        "frame_id": "lidar_"[: k % 6],
    }
    if ros1:
        header["seq"] = k
    angles = -math.pi + np.arange(360) * (2 * math.pi / 360)
    wall = (1.2 - 0.04 * k) / np.maximum(np.cos(angles), 1e-3)
    ranges = np.where(np.abs(angles) < 1.2, wall, 3.0).clip(0.12, 3.5).astype(np.float32)
    ranges[::37] = np.inf
    return types[SCAN](
        header=types["std_msgs/msg/Header"](**header),
        angle_min=float(np.float32(-math.pi)),
        angle_max=float(np.float32(-math.pi + 359 * 2 * math.pi / 360)),
        angle_increment=float(np.float32(2 * math.pi / 360)),
        time_increment=0.0,
        scan_time=0.2,
        range_min=0.12,
        range_max=3.5,
        ranges=ranges,
        intensities=np.full(360 if k % 2 else 0, 100.0, dtype=np.float32),
    )


def _ros1_bag(path: Path, *, extra_field: bool = False) -> Path:
    """A ROS 1 bag of the scans on /scan; ``extra_field``: a LaserScan definition with one
    more ``float32`` at its end (not the standard one: rosbags must decode it)."""
    from rosbags.rosbag1 import Writer

    with Writer(path) as writer:
        if extra_field:
            text = ROS1.generate_msgdef(SCAN)[0].replace(
                "float32[] intensities\n", "float32[] intensities\nfloat32 extra\n", 1
            )
            store = typesys.get_typestore(typesys.Stores.EMPTY)
            store.register(typesys.get_types_from_msg(text, SCAN))
            md5sum = store.generate_msgdef(SCAN)[1]
            connection = writer.add_connection("/scan", SCAN, msgdef=text, md5sum=md5sum)
        else:
            connection = writer.add_connection("/scan", SCAN, typestore=ROS1)
        for k in range(SCANS):
            raw = bytes(ROS1.serialize_ros1(_scan(ROS1, k, ros1=True), SCAN))
            raw += b"\x00\x00\x80\x3f" if extra_field else b""
            writer.write(
                connection, 10**9 * 100 + k * 200_000_000, raw[:-3] if k in BROKEN else raw
            )
    return path


def _ros2_bag(path: Path) -> Path:
    """A ROS 2 bag of the scans on /scan, every third one in big-endian CDR."""
    from rosbags.rosbag2 import Writer

    with Writer(path, version=9) as writer:
        connection = writer.add_connection("/scan", SCAN, typestore=ROS2)
        for k in range(SCANS):
            msg = _scan(ROS2, k, ros1=False)
            raw = bytes(ROS2.serialize_cdr(msg, SCAN, little_endian=k % 3 != 0))
            writer.write(
                connection, 10**9 * 100 + k * 200_000_000, raw[:-9] if k in BROKEN else raw
            )
    return path


def _through_rosbags(bag: Path) -> list[tuple[Any, ...]]:
    """What a core fed rosbags' messages commands, scan by scan (a scan that rosbags cannot
    deserialise: the core's "invalid" stop)."""
    core = SafetyNodeCore(NodeParameters())
    expected = []
    with highlevel.AnyReader([bag], default_typestore=ROS2) as reader:
        for connection, stamp, raw in reader.messages():
            now = stamp * 1e-9
            core.on_nominal(DEFAULT_NOMINAL, now)
            try:
                msg = reader.deserialize(raw, connection.msgtype)
            except highlevel.AnyReaderError as error:
                command = core.on_invalid_scan(str(error), now)
            else:
                command, _, _ = scan_command(core, msg, NodeParameters(), now)
            assert command is not None
            expected.append(_key(command))
    return expected


def _key(command: Any) -> tuple[Any, ...]:
    values = (command.v, command.omega, command.h, command.v_nominal, command.omega_nominal)
    return (command.status, command.rows, *(struct_bits(v) for v in values))


def struct_bits(value: float) -> bytes:
    return np.float64(value).tobytes()


@pytest.mark.parametrize("flavour", ["ros1", "ros1_extra_field", "ros2"])
def test_the_replay_commands_as_a_core_fed_rosbags_messages(tmp_path: Path, flavour: str) -> None:
    if flavour == "ros2":
        bag, path = _ros2_bag(tmp_path / "scans"), "cdr_scan"
    else:
        extra = flavour == "ros1_extra_field"
        bag = _ros1_bag(tmp_path / "scans.bag", extra_field=extra)
        path = "rosbags_scan" if extra else "ros1_scan"
    with highlevel.AnyReader([bag], default_typestore=ROS2) as reader:
        to_scan = _scan_reader(reader, reader.connections[0], NodeParameters().sensor_pose)
    assert to_scan.__name__ == path
    result = replay_bag(bag)
    got = [_key(step.command) for step in result.steps]
    expected = _through_rosbags(bag)
    statuses = [key[0] for key in got]
    assert len(got) == SCANS
    assert {k for k, status in enumerate(statuses) if status == "invalid"} == BROKEN
    assert {"optimal", "unconstrained"} >= set(statuses) - {"invalid", "recovering", "relaxed"}
    # The valid scans: the same commands, bit for bit; the broken ones stop the robot.
    for k, (mine, reference) in enumerate(zip(got, expected, strict=True)):
        if k in BROKEN:
            assert reference[0] == "invalid"
            assert mine[:3] == reference[:3]
        else:
            assert mine == reference
    for k in BROKEN:
        detail = result.steps[k].command.detail
        assert detail.startswith("invalid scan: LaserScan message: got "), detail
        assert result.steps[k].command.v == 0.0
    assert result.min_h_scan is not None


def _mixed_bag(path: Path, compression: str | None) -> Path:
    """A ROS 1 bag of scans, Twists and odometry, interleaved (ties in time included), in
    chunks of about 8 kB (several chunks), optionally compressed."""
    from rosbags.rosbag1 import Writer

    types = ROS1.types
    writer = Writer(path)
    if compression is not None:
        writer.set_compression(getattr(Writer.CompressionFormat, compression))
    writer.chunk_threshold = 8 * 1024
    with writer:
        scans = writer.add_connection("/scan", SCAN, typestore=ROS1)
        twists = writer.add_connection("/cmd_vel", "geometry_msgs/msg/Twist", typestore=ROS1)
        poses = writer.add_connection("/odom", "nav_msgs/msg/Odometry", typestore=ROS1)
        vector = types["geometry_msgs/msg/Vector3"]
        for k in range(SCANS):
            stamp = 10**9 * 100 + k * 200_000_000
            twist = types["geometry_msgs/msg/Twist"](
                linear=vector(x=0.1 * k, y=0.0, z=0.0), angular=vector(x=0.0, y=0.0, z=0.0)
            )
            writer.write(twists, stamp, bytes(ROS1.serialize_ros1(twist, twist.__msgtype__)))
            if k % 3 == 0:
                odometry = _odometry(k)
                writer.write(poses, stamp, ROS1.serialize_ros1(odometry, odometry.__msgtype__))
            writer.write(scans, stamp + k % 2, ROS1.serialize_ros1(_scan(ROS1, k, ros1=True), SCAN))
    return path


def _odometry(k: int) -> Any:
    types = ROS1.types
    point = types["geometry_msgs/msg/Point"](x=0.01 * k, y=0.0, z=0.0)
    quaternion = types["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0)
    vector = types["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)
    return types["nav_msgs/msg/Odometry"](
        header=types["std_msgs/msg/Header"](
            seq=k, stamp=types["builtin_interfaces/msg/Time"](sec=100, nanosec=k), frame_id="odom"
        ),
        child_frame_id="base_footprint",
        pose=types["geometry_msgs/msg/PoseWithCovariance"](
            pose=types["geometry_msgs/msg/Pose"](position=point, orientation=quaternion),
            covariance=np.zeros(36),
        ),
        twist=types["geometry_msgs/msg/TwistWithCovariance"](
            twist=types["geometry_msgs/msg/Twist"](linear=vector, angular=vector),
            covariance=np.zeros(36),
        ),
    )


@pytest.mark.parametrize("compression", [None, "BZ2", "LZ4"])
def test_a_mixed_ros1_bag_replays_in_rosbags_order(tmp_path: Path, compression: str | None) -> None:
    """Scans through scan_wire, odometry and commands through rosbags, in the order of rosbags'
    ``messages()`` over several chunks: each scan's nominal is the last Twist before it."""
    bag = _mixed_bag(tmp_path / "mixed.bag", compression)
    with highlevel.AnyReader([bag], default_typestore=ROS2) as reader:
        assert len(reader.readers[0].chunks) > 3
        nominals, last = [], 0.0
        for c, _, raw in reader.messages():
            if c.topic == "/cmd_vel":
                last = reader.deserialize(raw, c.msgtype).linear.x
            elif c.topic == "/scan":
                nominals.append(last)
    result = replay_bag(bag, odom_topic="/odom", cmd_topic="/cmd_vel")
    assert len(result.steps) == SCANS
    assert [s.command.v_nominal for s in result.steps] == nominals
    assert len(set(nominals)) > SCANS // 2
