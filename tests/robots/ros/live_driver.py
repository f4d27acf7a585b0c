"""The other side of the live ROS 1 test: a rospy process that plays planner, LIDAR and robot.

Run by ``tests/robots/ros/test_ros_live.py`` as a subprocess (so that the pytest process never calls
``rospy.init_node``), with ``ROS_MASTER_URI`` pointing at the test's rosmaster. It publishes
the CCNY bag's real scans at their recorded rate and nominal Twists at 20 Hz to node A,
records every ``cmd_vel`` and ``safety_status`` it receives with the receive time, runs the
fault phases, and writes everything to a JSON file for the test to check:

1. ``normal``: ``--count`` scans from ``--first``, nominal on;
2. ``scan_silent``: no scan for 1 s, nominal on;
3. ``resume``: 10 scans;
4. ``nominal_silent``: 10 scans with no nominal;
5. ``nan``: nominal on again, 3 all-NaN scans, then 5 real scans;
   ``malformed``: 2 scans whose angle_increment is twice the true one (the beam count then
   contradicts angle_max), then 5 real scans;
6. ``kill``: 10 scans to node B (namespace ``/b``), SIGKILL node B, listen 0.5 s;
7. ``shutdown``: SIGINT node A, listen 1 s.

rospy is imported inside :func:`main`, so pytest's doctest collection can import this file
where ROS is absent.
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
from pathlib import Path
from typing import Any


def _bag_messages(bag: Path, first: int, count: int) -> list[tuple[int, Any]]:
    from rosbags.highlevel import AnyReader

    out: list[tuple[int, Any]] = []
    with AnyReader([bag]) as reader:
        connections = [c for c in reader.connections if c.topic == "/scan"]
        for index, (connection, stamp, raw) in enumerate(reader.messages(connections=connections)):
            if index < first:
                continue
            if len(out) >= count:
                break
            out.append((stamp, reader.deserialize(raw, connection.msgtype)))
    return out


MOUNT_B = (-0.032, 0.0)
"""The static transform base_b → laser the driver publishes for node B (a TurtleBot3 Burger's
LIDAR, 3.2 cm behind the axle), when tf2_ros is installed."""


def _mount_transform(rospy: Any) -> bool:
    """Publish the static TF base_b → laser (for node B, ``_base_frame:=base_b``)."""
    try:
        import tf2_ros
        from geometry_msgs.msg import TransformStamped
    except ImportError:
        return False
    broadcaster = tf2_ros.StaticTransformBroadcaster()
    mount = TransformStamped()
    mount.header.stamp = rospy.Time.now()
    mount.header.frame_id = "base_b"
    mount.child_frame_id = "laser"
    mount.transform.translation.x, mount.transform.translation.y = MOUNT_B
    mount.transform.rotation.w = 1.0
    broadcaster.sendTransform(mount)
    _mount_transform.broadcaster = broadcaster  # type: ignore[attr-defined]  # keep it alive
    return True


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--bag", type=Path, required=True)
    parser.add_argument("--first", type=int, required=True)
    parser.add_argument("--count", type=int, required=True)
    parser.add_argument("--node-a", type=int, required=True, help="pid of node A")
    parser.add_argument("--node-b", type=int, required=True, help="pid of node B")
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args(argv)

    import rospy
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import Twist, Vector3
    from sensor_msgs.msg import LaserScan

    extra = 10 + 10 + 5 + 10
    messages = _bag_messages(args.bag, args.first, args.count + extra)
    rospy.init_node("hnbf_live_driver", disable_signals=True)
    tf_published = _mount_transform(rospy)
    lock = threading.Lock()
    received: dict[str, list[Any]] = {"a_cmd": [], "a_status": [], "b_cmd": [], "b_status": []}

    def on_cmd(key: str) -> Any:
        def callback(msg: Any) -> None:
            now = time.time()
            with lock:
                received[key].append([now, msg.linear.x, msg.angular.z])

        return callback

    def on_status(key: str) -> Any:
        def callback(msg: Any) -> None:
            now = time.time()
            values = {kv.key: kv.value for kv in msg.status[0].values}
            with lock:
                received[key].append([now, values])

        return callback

    for prefix, ns in (("a", ""), ("b", "/b")):
        rospy.Subscriber(f"{ns}/cmd_vel", Twist, on_cmd(f"{prefix}_cmd"), tcp_nodelay=True)
        rospy.Subscriber(
            f"{ns}/safety_status", DiagnosticArray, on_status(f"{prefix}_status"), tcp_nodelay=True
        )
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # queue_size=None: synchronous, exact publish times
        scan_pub = {p: rospy.Publisher(f"{ns}/scan", LaserScan, queue_size=None)
                    for p, ns in (("a", ""), ("b", "/b"))}  # fmt: skip
        nominal_pub = {p: rospy.Publisher(f"{ns}/cmd_vel_nominal", Twist, queue_size=None)
                       for p, ns in (("a", ""), ("b", "/b"))}  # fmt: skip

    # Wait until both nodes are subscribed and A's stale stops reach us.
    deadline = time.time() + 30.0
    while time.time() < deadline:
        connected = all(pub.get_num_connections() >= 1 for pub in scan_pub.values()) and all(
            pub.get_num_connections() >= 1 for pub in nominal_pub.values()
        )
        with lock:
            heard = bool(received["a_status"]) and bool(received["b_status"])
        if connected and heard:
            break
        time.sleep(0.05)
    else:
        print("live_driver: the nodes did not connect within 30 s", file=sys.stderr)
        return 3
    time.sleep(0.3)

    phases: list[list[Any]] = []
    nominals: list[list[float]] = []
    scans: list[dict[str, Any]] = []
    nominal_on = {"a": True, "b": True}
    stop_nominal = threading.Event()
    started = time.time()

    def nominal_loop() -> None:
        while not stop_nominal.is_set():
            t = time.time() - started
            v = 0.15 + 0.05 * math.sin(0.9 * t)
            omega = 0.4 * math.sin(0.6 * t)
            for prefix in ("a", "b"):
                if nominal_on[prefix]:
                    nominal_pub[prefix].publish(
                        Twist(linear=Vector3(v, 0.0, 0.0), angular=Vector3(0.0, 0.0, omega))
                    )
                    nominals.append([time.time(), prefix, v, omega])
            stop_nominal.wait(0.05)

    thread = threading.Thread(target=nominal_loop, daemon=True)
    thread.start()
    time.sleep(0.2)

    cursor = {"index": 0, "clock": None}

    def play(number: int, prefix: str = "a", *, nan: bool = False, malformed: bool = False) -> None:
        """Publish ``number`` bag scans at their recorded spacing (NaN ranges if ``nan``, a
        doubled angle_increment if ``malformed``)."""
        for _ in range(number):
            stamp, msg = messages[cursor["index"] % len(messages)]
            if cursor["clock"] is not None:
                wall0, bag0 = cursor["clock"]
                delay = wall0 + (stamp - bag0) * 1e-9 - time.time()
                delay = min(max(delay, 0.0), 0.2)
                time.sleep(delay)
            ranges = [math.nan] * len(msg.ranges) if nan else [float(r) for r in msg.ranges]
            out = LaserScan(
                angle_min=float(msg.angle_min),
                angle_max=float(msg.angle_max),
                angle_increment=float(msg.angle_increment) * (2.0 if malformed else 1.0),
                time_increment=float(msg.time_increment),
                scan_time=float(msg.scan_time),
                range_min=float(msg.range_min),
                range_max=float(msg.range_max),
                ranges=ranges,
                intensities=[],
            )
            out.header.frame_id = "laser"
            now = time.time()
            out.header.stamp = rospy.Time.from_sec(now)
            secs, nsecs = out.header.stamp.secs, out.header.stamp.nsecs
            scan_pub[prefix].publish(out)
            scans.append(
                {
                    "node": prefix,
                    "bag_index": args.first + cursor["index"] % len(messages),
                    "nan": nan,
                    "malformed": malformed,
                    "secs": secs,
                    "nsecs": nsecs,
                    "published": now,
                }
            )
            cursor["clock"] = (time.time(), stamp)
            cursor["index"] += 1

    def mark(name: str) -> None:
        phases.append([name, time.time()])

    with lock:  # from here on both subscriptions of each node are connected
        for log in received.values():
            log.clear()
    mark("normal")
    play(args.count)
    mark("scan_silent")
    time.sleep(1.0)
    cursor["clock"] = None
    mark("resume")
    play(10)
    nominal_on["a"] = False
    mark("nominal_silent")
    play(10)
    nominal_on["a"] = True
    mark("nominal_resumed")
    time.sleep(0.3)
    cursor["clock"] = None
    mark("nan")
    play(3, nan=True)
    cursor["index"] -= 3
    play(5)
    cursor["clock"] = None
    mark("malformed")
    play(2, malformed=True)
    cursor["index"] -= 2
    play(5)
    cursor["clock"] = None
    mark("kill_b_scans")
    play(10, "b")
    os.kill(args.node_b, signal.SIGKILL)
    mark("killed_b")
    time.sleep(0.5)
    stop_nominal.set()
    thread.join()
    mark("sigint_a")
    os.kill(args.node_a, signal.SIGINT)
    time.sleep(1.0)
    mark("end")
    with lock:
        data = {
            "phases": phases, "nominals": nominals, "scans": scans, "tf": tf_published,
            **received,
        }  # fmt: skip
    args.out.write_text(json.dumps(data), encoding="utf-8")
    rospy.signal_shutdown("live driver done")
    return 0


if __name__ == "__main__":
    sys.exit(main())
