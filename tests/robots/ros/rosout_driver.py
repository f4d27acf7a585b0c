"""A rospy process for ``test_ros_live.py``: a planner that sends NaN, and a ``/rosout`` reader.

Run as a subprocess against the test's rosmaster (so that the pytest process never calls
``rospy.init_node``). It publishes a synthetic scan (a wall 1 m ahead, 360 beams) at 10 Hz and
nominal Twists at 20 Hz to the node under ``--ns``, and records what the node says:

1. ``valid``: 1 s of nominal (0.1, 0);
2. ``nan``: 1 s of nominal (NaN, 0);
3. ``resumed``: 1 s of nominal (0.1, 0) again;

then SIGINT to the node (``--node``, its pid) and 1 s of listening. Every ``safety_status``
and every ``/rosout`` message of the node (``--name``) goes, with its receive time, to the
JSON file ``--out``. rospy is imported inside :func:`main`.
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
    parser.add_argument("--ns", required=True, help="the node's namespace, e.g. /c")
    parser.add_argument("--name", required=True, help="the node's resolved name, e.g. /c/n")
    parser.add_argument("--node", type=int, required=True, help="pid of the node")
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args(argv)

    import rospy
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import Twist, Vector3
    from rosgraph_msgs.msg import Log
    from sensor_msgs.msg import LaserScan

    rospy.init_node("hnbf_rosout_driver", disable_signals=True)
    lock = threading.Lock()
    statuses: list[list[Any]] = []
    rosout: list[list[Any]] = []

    def on_status(msg: Any) -> None:
        values = {kv.key: kv.value for kv in msg.status[0].values}
        with lock:
            statuses.append([time.time(), values])

    def on_log(msg: Any) -> None:
        if msg.name == args.name:
            with lock:
                rosout.append([time.time(), int(msg.level), msg.msg])

    # The node publishes /rosout itself (no rosout node runs beside a bare rosmaster).
    rospy.Subscriber("/rosout", Log, on_log, tcp_nodelay=True)
    rospy.Subscriber(f"{args.ns}/safety_status", DiagnosticArray, on_status, tcp_nodelay=True)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        scan_pub = rospy.Publisher(f"{args.ns}/scan", LaserScan, queue_size=None)
        nominal_pub = rospy.Publisher(f"{args.ns}/cmd_vel_nominal", Twist, queue_size=None)
    deadline = time.time() + 30.0
    while time.time() < deadline:
        with lock:
            heard = bool(statuses)
        if heard and scan_pub.get_num_connections() and nominal_pub.get_num_connections():
            break
        time.sleep(0.05)
    else:
        print("rosout_driver: the node did not connect within 30 s", file=sys.stderr)
        return 3

    angles = [-math.pi + k * math.pi / 180 for k in range(360)]
    ranges = [min(1.0 / math.cos(a), 3.0) if abs(a) < 1.2 else 3.0 for a in angles]
    phases: list[list[Any]] = []

    def run(name: str, v: float, seconds: float) -> None:
        phases.append([name, time.time()])
        end = time.time() + seconds
        k = 0
        while time.time() < end:
            if k % 2 == 0:
                scan = LaserScan(
                    angle_min=-math.pi, angle_max=-math.pi + 359 * math.pi / 180,
                    angle_increment=math.pi / 180, time_increment=0.0, scan_time=0.1,
                    range_min=0.12, range_max=3.5, ranges=ranges, intensities=[],
                )  # fmt: skip
                scan.header.frame_id = "base_footprint"
                scan.header.stamp = rospy.Time.now()
                scan_pub.publish(scan)
            nominal_pub.publish(Twist(linear=Vector3(v, 0.0, 0.0), angular=Vector3(0, 0, 0)))
            k += 1
            time.sleep(0.05)

    run("valid", 0.1, 1.0)
    run("nan", math.nan, 1.0)
    run("resumed", 0.1, 1.0)
    phases.append(["sigint", time.time()])
    os.kill(args.node, signal.SIGINT)
    time.sleep(1.0)
    with lock:
        data = {"phases": phases, "statuses": statuses, "rosout": rosout}
    args.out.write_text(json.dumps(data), encoding="utf-8")
    rospy.signal_shutdown("rosout driver done")
    return 0


if __name__ == "__main__":
    sys.exit(main())
