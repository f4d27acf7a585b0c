"""A rospy process for ``test_ros_live.py``: a latched map, a map pose topic, scans, a planner.

Run as a subprocess against the test's rosmaster (so that the pytest process never calls
``rospy.init_node``). It publishes, under ``--ns``: a latched ``nav_msgs/OccupancyGrid`` on
``map`` (3 m × 3 m, 5 cm cells, a wall at x ≥ 2 m), a 360° scan that sees nothing nearer
than 3 m at 10 Hz and the nominal (0.2, 0) at 20 Hz, and in phases the robot's pose in the
map on ``map_pose`` (``geometry_msgs/PoseWithCovarianceStamped``, 20 Hz):

1. ``no_pose``: 1.5 s without a pose;
2. ``far``: 1 s at (1, 1.5, 0), the NID point 0.95 m from the wall;
3. ``near``: 1 s at (1.75, 1.5, 0), the NID point 0.2 m = d from it;
4. ``silent``: 1 s without a pose again;

then SIGINT to the node (``--node``) and 0.5 s of listening. Every ``safety_status`` goes, with
its receive time, to the JSON file ``--out``. rospy is imported inside :func:`main`.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import sys
import threading
import time
import warnings
from pathlib import Path
from typing import Any


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--ns", required=True, help="the node's namespace, e.g. /m")
    parser.add_argument("--node", type=int, required=True, help="pid of the node")
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args(argv)

    import rospy
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import PoseWithCovarianceStamped, Twist, Vector3
    from nav_msgs.msg import OccupancyGrid
    from sensor_msgs.msg import LaserScan

    rospy.init_node("hnbf_map_driver", disable_signals=True)
    lock = threading.Lock()
    statuses: list[list[Any]] = []

    def on_status(msg: Any) -> None:
        values = {kv.key: kv.value for kv in msg.status[0].values}
        with lock:
            statuses.append([time.time(), values])

    rospy.Subscriber(f"{args.ns}/safety_status", DiagnosticArray, on_status, tcp_nodelay=True)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        map_pub = rospy.Publisher(f"{args.ns}/map", OccupancyGrid, queue_size=1, latch=True)
        pose_pub = rospy.Publisher(
            f"{args.ns}/map_pose", PoseWithCovarianceStamped, queue_size=None
        )
        scan_pub = rospy.Publisher(f"{args.ns}/scan", LaserScan, queue_size=None)
        nominal_pub = rospy.Publisher(f"{args.ns}/cmd_vel_nominal", Twist, queue_size=None)
    grid = OccupancyGrid()
    grid.header.frame_id = "map"
    grid.info.resolution = 0.05
    grid.info.width = grid.info.height = 60
    grid.info.origin.orientation.w = 1.0
    grid.data = [100 if 40 <= k % 60 < 42 else 0 for k in range(60 * 60)]
    map_pub.publish(grid)
    deadline = time.time() + 30.0
    while time.time() < deadline:
        with lock:
            heard = bool(statuses)
        connected = all(
            pub.get_num_connections() for pub in (map_pub, pose_pub, scan_pub, nominal_pub)
        )
        if heard and connected:
            break
        nominal_pub.publish(Twist(linear=Vector3(0.2, 0.0, 0.0), angular=Vector3(0, 0, 0)))
        time.sleep(0.05)
    else:
        print("map_driver: the node did not connect within 30 s", file=sys.stderr)
        return 3

    phases: list[list[Any]] = []

    def run(name: str, pose: tuple[float, float] | None, seconds: float) -> None:
        phases.append([name, time.time()])
        end = time.time() + seconds
        k = 0
        while time.time() < end:
            if pose is not None:
                message = PoseWithCovarianceStamped()
                message.header.frame_id = "map"
                message.header.stamp = rospy.Time.now()
                message.pose.pose.position.x, message.pose.pose.position.y = pose
                message.pose.pose.orientation.w = 1.0
                pose_pub.publish(message)
            if k % 2 == 0:
                scan = LaserScan(
                    angle_min=-math.pi, angle_max=-math.pi + 359 * math.pi / 180,
                    angle_increment=math.pi / 180, time_increment=0.0, scan_time=0.1,
                    range_min=0.12, range_max=3.5, ranges=[3.0] * 360, intensities=[],
                )  # fmt: skip
                scan.header.frame_id = "base_footprint"
                scan.header.stamp = rospy.Time.now()
                scan_pub.publish(scan)
            nominal_pub.publish(Twist(linear=Vector3(0.2, 0.0, 0.0), angular=Vector3(0, 0, 0)))
            k += 1
            time.sleep(0.05)

    run("no_pose", None, 1.5)
    run("far", (1.0, 1.5), 1.0)
    run("near", (1.75, 1.5), 1.0)
    run("silent", None, 1.0)
    phases.append(["sigint", time.time()])
    os.kill(args.node, signal.SIGINT)
    time.sleep(0.5)
    with lock:
        data = {"phases": phases, "statuses": statuses}
    args.out.write_text(json.dumps(data), encoding="utf-8")
    rospy.signal_shutdown("map driver done")
    return 0


if __name__ == "__main__":
    sys.exit(main())
