"""``python -m benchmarks.node_start``: how long a ROS 1 node takes from its start to its first
``cmd_vel`` (issue 22), on a live graph on loopback.

A rosmaster on a free 127.0.0.1 port; this process, a rospy node, publishes a 360-beam scan
(an obstacle 0.6 m ahead, stamped now), an odometry pose and a nominal ``Twist`` at 20 Hz from
before the safety node starts. Each run starts ``python -m hnbf ros`` as a subprocess and
records three times from that start: the node's first subscriber connection (it subscribes
once its filter is built and warmed, :meth:`hnbf.LidarSafetyFilter.warmup`), its first
``cmd_vel`` and its first filtered one (status other than "stale" or "no_nominal"). The
interpreter's own start (importing hnbf, numpy and rospy) is in every figure: it is what a
robot waits for. Needs ROS 1 (``make ros-env``, docs/ros.md); prints a table.
"""

from __future__ import annotations

import argparse
import math
import os
import shutil
import socket
import subprocess
import sys
import time
import xmlrpc.client
from pathlib import Path
from typing import Any

import numpy as np

RUNS = 3
"""Node starts measured."""


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def _environment(home: Path) -> dict[str, str]:
    env = dict(os.environ)
    env.update(
        ROS_MASTER_URI=f"http://127.0.0.1:{_free_port()}",
        ROS_IP="127.0.0.1",
        ROS_HOME=str(home),
        ROS_LOG_DIR=str(home / "log"),
        PYTHONUNBUFFERED="1",
    )
    env.pop("ROS_HOSTNAME", None)
    return env


def _wait_for_master(uri: str, master: subprocess.Popen[bytes]) -> None:
    proxy = xmlrpc.client.ServerProxy(uri)
    deadline = time.monotonic() + 20.0
    while True:
        try:
            proxy.getPid("/hnbf_bench")
            return
        except OSError:
            if time.monotonic() > deadline or master.poll() is not None:
                raise RuntimeError("rosmaster did not answer within 20 s") from None
            time.sleep(0.05)


def _one_start(rospy: Any, messages: dict[str, Any], log: Path) -> dict[str, float]:
    """Start the node once; the times [s] from its start to what it did first."""
    sensor, geometry, nav = messages["sensor"], messages["geometry"], messages["nav"]
    seen: dict[str, float] = {}
    start = time.monotonic()

    def on_cmd(msg: Any) -> None:
        now = time.monotonic() - start
        seen.setdefault("first cmd_vel", now)

    def on_status(msg: Any) -> None:
        now = time.monotonic() - start
        text = msg.status[0].message if msg.status else ""
        if not text.startswith(("stale", "no_nominal")):
            seen.setdefault("first filtered command", now)

    diagnostic = messages["diagnostic"]
    cmd = rospy.Subscriber("cmd_vel", geometry.Twist, on_cmd, queue_size=10)
    status = rospy.Subscriber("safety_status", diagnostic.DiagnosticArray, on_status)
    scan_pub = rospy.Publisher("scan", sensor.LaserScan, queue_size=1)
    odom_pub = rospy.Publisher("odom", nav.Odometry, queue_size=1)
    nominal_pub = rospy.Publisher("cmd_vel_nominal", geometry.Twist, queue_size=1)
    handle = log.open("wb")
    node = subprocess.Popen(
        [sys.executable, "-m", "hnbf", "ros", "_rate:=20.0"],
        stdout=handle, stderr=subprocess.STDOUT, env=os.environ.copy(),
    )  # fmt: skip
    start = time.monotonic()
    ranges = np.full(360, math.inf)
    ranges[[0, 1, 359]] = 0.6
    try:
        deadline = start + 30.0
        while time.monotonic() < deadline and "first filtered command" not in seen:
            if "subscribed" not in seen and scan_pub.get_num_connections() > 0:
                seen["subscribed"] = time.monotonic() - start
            scan = sensor.LaserScan()
            scan.header.stamp = rospy.Time.now()
            scan.header.frame_id = "base_footprint"
            scan.angle_min, scan.angle_increment = 0.0, 2.0 * math.pi / 360
            scan.angle_max = scan.angle_min + 359 * scan.angle_increment
            scan.range_min, scan.range_max = 0.12, 3.5
            scan.ranges = ranges.tolist()
            scan_pub.publish(scan)
            odom = nav.Odometry()
            odom.header.stamp = scan.header.stamp
            odom.pose.pose.orientation.w = 1.0
            odom_pub.publish(odom)
            nominal = geometry.Twist()
            nominal.linear.x = 0.2
            nominal_pub.publish(nominal)
            time.sleep(0.05)
    finally:
        node.terminate()
        node.wait(30.0)
        handle.close()
        for subscriber in (cmd, status):
            subscriber.unregister()
        for publisher in (scan_pub, odom_pub, nominal_pub):
            publisher.unregister()
    return seen


def main(argv: list[str] | None = None) -> int:
    """Command line: measure ``--runs`` node starts and print the table."""
    parser = argparse.ArgumentParser(prog="python -m benchmarks.node_start", description=__doc__)
    parser.add_argument("--runs", type=int, default=RUNS, help="node starts to measure")
    parser.add_argument("--home", type=Path, default=Path("/tmp/hnbf_node_start"))
    args = parser.parse_args(argv)
    if shutil.which("rosmaster") is None:
        print("rosmaster not on PATH: apt-get install python3-rosmaster (docs/ros.md)")
        return 2
    args.home.mkdir(parents=True, exist_ok=True)
    env = _environment(args.home)
    os.environ.update(env)
    master = subprocess.Popen(
        ["rosmaster", "--core", "-p", env["ROS_MASTER_URI"].rsplit(":", 1)[1]],
        env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    try:
        _wait_for_master(env["ROS_MASTER_URI"], master)
        import importlib

        rospy = importlib.import_module("rospy")
        diagnostic, geometry, nav, sensor = (
            importlib.import_module(f"{package}.msg")
            for package in ("diagnostic_msgs", "geometry_msgs", "nav_msgs", "sensor_msgs")
        )
        rospy.init_node("hnbf_node_start_bench", disable_signals=True)
        messages = {"sensor": sensor, "geometry": geometry, "nav": nav, "diagnostic": diagnostic}
        rows = [_one_start(rospy, messages, args.home / f"node_{k}.log") for k in range(args.runs)]
    finally:
        master.terminate()
        master.wait(10.0)
    keys = ("subscribed", "first cmd_vel", "first filtered command")
    print("| run | " + " | ".join(f"{key} [s]" for key in keys) + " |")
    print("|---|" + "---:|" * len(keys))
    for k, row in enumerate(rows):
        cells = " | ".join(f"{row[key]:.2f}" if key in row else "–" for key in keys)
        print(f"| {k} | {cells} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
