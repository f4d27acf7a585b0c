"""``hnbf replay`` on the CCNY ROS 1 bag and on a ROS 2 bag written here from its scans."""

from __future__ import annotations

import csv
import json
import math
from itertools import islice
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from hnbf import InvalidParameterError, LidarSafetyFilter
from hnbf.apps.cli import EXIT_BAD_INPUT, EXIT_OK, main
from hnbf.apps.replay import DEFAULT_NOMINAL, replay_bag
from hnbf.robots.scan_velocity import estimate_point_velocities
from real_scans import BAG_NAME, iter_bag_scans, require_shared_data_dir

from .test_ros2_messages import STORE, T, ros2_scan

highlevel = pytest.importorskip("rosbags.highlevel", reason="rosbags not installed")
pytest.importorskip("matplotlib", reason="the replay plots need matplotlib")

ROS2_SCANS = 60


def _reference() -> LidarSafetyFilter:
    # The node's default filter: the sampled-data rows of T = 1/rate = 0.02 s.
    return LidarSafetyFilter(
        0.05, 0.2, input_bounds=((-0.22, -2.84), (0.22, 2.84)), control_period=0.02
    )


def _messages(bag: Path, topic: str) -> list[tuple[int, Any]]:
    with highlevel.AnyReader([bag], default_typestore=STORE) as reader:
        connections = [c for c in reader.connections if c.topic == topic]
        return [
            (stamp, reader.deserialize(raw, c.msgtype))
            for c, stamp, raw in reader.messages(connections=connections)
        ]


def test_replay_of_the_ccny_bag(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bag = require_shared_data_dir(BAG_NAME)
    out = tmp_path / "ccny"
    copy = tmp_path / "ccny_filtered.bag"
    status = main(
        ["replay", str(bag), "--scan-topic", "/scan", "--out", str(out), "--write-bag", str(copy)]
    )
    assert status == EXIT_OK
    printed = capsys.readouterr().out
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    assert summary["scans"] == 360
    assert sum(summary["statuses"].values()) == 360
    assert summary["statuses"]["optimal"] + summary["statuses"]["unconstrained"] == 360
    assert 0.0 < summary["min_h"] < 0.1
    assert summary["step_time_us"]["median"] <= summary["step_time_us"]["p99"]
    assert summary["nominal"] == list(DEFAULT_NOMINAL)
    assert "360 scans" in printed
    with (out / "replay.csv").open(encoding="utf-8") as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == 360
    reference = _reference()
    for row, scan in zip(rows, iter_bag_scans(), strict=True):
        expected = reference.filter(scan, DEFAULT_NOMINAL)
        assert abs(float(row["v"]) - expected.u[0]) <= 1e-9
        assert abs(float(row["omega"]) - expected.u[1]) <= 1e-9
        assert row["status"] == expected.status
    assert min(float(row["h"]) for row in rows) == summary["min_h"]
    for name in ("h.png", "command.png", "scan_min_h.png"):
        assert (out / name).stat().st_size > 10_000
    written = _messages(copy, "/cmd_vel_filtered")
    assert [(m.linear.x, m.angular.z) for _, m in written] == [
        (float(row["v"]), float(row["omega"])) for row in rows
    ]
    assert len(_messages(copy, "/scan")) == 360


def _write_ros2_bag(path: Path) -> list[tuple[float, float]]:
    """A ROS 2 bag: the first CCNY scans on /scan, odometry and a varying Twist on /cmd_vel."""
    from rosbags.rosbag2 import Writer

    nominals = []
    with Writer(path, version=9) as writer:
        scan_c = writer.add_connection("/scan", "sensor_msgs/msg/LaserScan", typestore=STORE)
        odom_c = writer.add_connection("/odom", "nav_msgs/msg/Odometry", typestore=STORE)
        cmd_c = writer.add_connection("/cmd_vel", "geometry_msgs/msg/Twist", typestore=STORE)
        start = 1_700_000_000 * 10**9
        for k, scan in enumerate(islice(iter_bag_scans(), 150, 150 + ROS2_SCANS)):
            stamp = start + k * 100_000_000
            nominal = (0.2, 0.5 * math.sin(0.3 * k))
            nominals.append(nominal)
            twist = T["geometry_msgs/msg/Twist"](
                linear=T["geometry_msgs/msg/Vector3"](x=nominal[0], y=0.0, z=0.0),
                angular=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=nominal[1]),
            )
            writer.write(cmd_c, stamp, STORE.serialize_cdr(twist, twist.__msgtype__))
            odometry = _odometry(stamp)
            writer.write(odom_c, stamp + 1, STORE.serialize_cdr(odometry, odometry.__msgtype__))
            sec, nanosec = divmod(stamp + 2, 10**9)
            msg = ros2_scan(scan, sec, nanosec)
            writer.write(scan_c, stamp + 2, STORE.serialize_cdr(msg, msg.__msgtype__))
    return nominals


def _odometry(stamp: int) -> Any:
    sec, nanosec = divmod(stamp, 10**9)
    zero3 = T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)
    return T["nav_msgs/msg/Odometry"](
        header=T["std_msgs/msg/Header"](
            stamp=T["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec), frame_id="odom"
        ),
        child_frame_id="base_footprint",
        pose=T["geometry_msgs/msg/PoseWithCovariance"](
            pose=T["geometry_msgs/msg/Pose"](
                position=T["geometry_msgs/msg/Point"](x=0.0, y=0.0, z=0.0),
                orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
            ),
            covariance=np.zeros(36),
        ),
        twist=T["geometry_msgs/msg/TwistWithCovariance"](
            twist=T["geometry_msgs/msg/Twist"](linear=zero3, angular=zero3),
            covariance=np.zeros(36),
        ),
    )


def test_replay_of_a_ros2_bag(tmp_path: Path) -> None:
    bag = tmp_path / "ros2_bag"
    nominals = _write_ros2_bag(bag)
    out = tmp_path / "ros2"
    copy = tmp_path / "ros2_filtered"
    status = main(
        [
            "replay", str(bag), "--scan-topic", "/scan", "--odom-topic", "/odom",
            "--cmd-topic", "/cmd_vel", "--out", str(out), "--write-bag", str(copy),
        ]
    )  # fmt: skip
    assert status == EXIT_OK
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    assert summary["scans"] == ROS2_SCANS
    assert summary["cmd_topic"] == "/cmd_vel"
    assert summary["statuses"]["no_nominal"] == 0
    assert summary["modified"] > 0
    with (out / "replay.csv").open(encoding="utf-8") as handle:
        rows = list(csv.DictReader(handle))
    # With odometry the node remembers older scans (the filter's memory): the reference
    # steps a filter through the same scans, at the same pose (the origin) and times.
    # It also estimates point velocities from consecutive scans (~velocities = "estimated";
    # this bag's odometry stands still while its scans move, so they look like motion).
    reference = _reference()
    scans = islice(iter_bag_scans(), 150, 150 + ROS2_SCANS)
    start = 1_700_000_000 * 10**9
    previous: tuple[np.ndarray, float] | None = None
    origin = (0.0, 0.0, 0.0)
    for k, (row, scan, nominal) in enumerate(zip(rows, scans, nominals, strict=True)):
        assert (float(row["v_nominal"]), float(row["omega_nominal"])) == nominal
        now = (start + k * 100_000_000 + 2) * 1e-9  # the bag's receive time of scan k
        speeds = None
        if previous is not None:
            speeds = estimate_point_velocities(
                previous[0], scan.points(), now - previous[1], previous_pose=origin,
                current_pose=origin,
            ).velocities  # fmt: skip
            speeds = speeds if np.any(speeds) else None
        previous = (scan.points(), now)
        reference.update_scan(scan, origin, time=now, warn=False, velocities=speeds)
        expected = reference.filter_at(origin, nominal, time=now)
        assert abs(float(row["v"]) - expected.u[0]) <= 1e-9
        assert abs(float(row["omega"]) - expected.u[1]) <= 1e-9
    written = _messages(copy, "/cmd_vel_filtered")
    assert [(m.linear.x, m.angular.z) for _, m in written] == [
        (float(row["v"]), float(row["omega"])) for row in rows
    ]
    assert len(_messages(copy, "/odom")) == ROS2_SCANS


def test_replay_limit_and_constant_nominal() -> None:
    bag = require_shared_data_dir(BAG_NAME)
    result = replay_bag(bag, nominal=(0.1, 0.2), limit=5)
    assert result.summary()["scans"] == 5
    assert all((s.command.v_nominal, s.command.omega_nominal) == (0.1, 0.2) for s in result.steps)
    # Each step's wall time holds the node's step and what the replay did for it besides.
    assert all(s.wall_time >= s.command.step_time > 0.0 for s in result.steps)


def test_replay_names_a_missing_topic(capsys: pytest.CaptureFixture[str]) -> None:
    bag = require_shared_data_dir(BAG_NAME)
    status = main(["replay", str(bag), "--scan-topic", "/base_scan", "--out", "/nonexistent"])
    assert status == EXIT_BAD_INPUT
    assert "got '/base_scan', expected one of the bag's ['/scan']" in capsys.readouterr().err


def test_write_bag_refuses_an_existing_path(tmp_path: Path) -> None:
    from hnbf.apps.replay import BagError, write_bag

    result = replay_bag(require_shared_data_dir(BAG_NAME), limit=2)
    with pytest.raises(BagError, match="expected a path that does not exist yet"):
        write_bag(result, tmp_path)


def test_replay_counts_the_scans_inside_d_as_recovering(tmp_path: Path) -> None:
    """Scans of a wall 0.15 m ahead (p 0.1 m from it, d = 0.2 m): h < 0 at every scan."""
    from rosbags.rosbag2 import Writer

    from hnbf import LaserScan

    angles = np.radians(np.arange(-180.0, 180.0))
    ahead = np.abs(angles) < math.pi / 2
    ranges = np.where(ahead, 0.15 / np.maximum(np.cos(angles), 1e-9), 3.0).clip(0.12, 3.0)
    wall = LaserScan(ranges, -math.pi, math.pi / 180, 0.12, 3.5)
    bag = tmp_path / "wall_bag"
    with Writer(bag, version=9) as writer:
        scan_c = writer.add_connection("/scan", "sensor_msgs/msg/LaserScan", typestore=STORE)
        start = 1_700_000_000 * 10**9
        for k in range(5):
            sec, nanosec = divmod(start + k * 200_000_000, 10**9)
            msg = ros2_scan(wall, sec, nanosec)
            writer.write(scan_c, start + k * 200_000_000, STORE.serialize_cdr(msg, msg.__msgtype__))
    result = replay_bag(bag, scan_topic="/scan", nominal=(0.1, 0.0))
    summary = result.summary()
    assert summary["scans"] == 5
    assert summary["statuses"]["recovering"] == 5
    assert list(summary["statuses"])[:4] == ["optimal", "unconstrained", "relaxed", "recovering"]
    assert summary["min_h"] < 0.0
    assert all(step.command.v <= 0.1 for step in result.steps)


def test_iter_replay_gives_the_steps_of_replay_bag_with_their_scans() -> None:
    """``iter_replay`` yields ``replay_bag``'s steps, one at a time, each with the scan it
    filtered: the same times, stamps and commands over the whole ccny bag, and the scan of
    the step with the smallest h is ``replay_bag``'s ``min_h_scan``."""
    from hnbf.apps.replay import iter_replay
    from hnbf.robots.laser_scan import LaserScan

    bag = require_shared_data_dir(BAG_NAME)
    result = replay_bag(bag)
    streamed = list(iter_replay(bag))
    assert len(streamed) == len(result.steps) == 360
    for (step, scan), kept in zip(streamed, result.steps, strict=True):
        assert (step.time, step.stamp) == (kept.time, kept.stamp)
        a, b = step.command, kept.command
        assert (a.v, a.omega, a.status, a.sequence, a.rows) == (
            b.v,
            b.omega,
            b.status,
            b.sequence,
            b.rows,
        )
        assert a.h == b.h
        assert isinstance(scan, LaserScan)
        assert scan.ranges.shape == (681,)
    worst = min(range(360), key=lambda k: streamed[k][0].command.h)
    assert result.min_h_scan is not None
    np.testing.assert_array_equal(streamed[worst][1].ranges, result.min_h_scan.ranges)


def test_iter_replay_holds_one_step_at_a_time() -> None:
    """A replay whose steps the caller drops does not grow with the bag, where ``replay_bag``
    keeps every step's result (its rows are made from the scan's arrays when read): over the
    ccny bag's last 240 scans, the streamed replay's peak (tracemalloc) grows by less than
    2 kB a scan (rosbags' chunk buffers aside), the whole result by more than 10 kB."""
    import tracemalloc

    from hnbf.apps.replay import iter_replay

    bag = require_shared_data_dir(BAG_NAME)
    replay_bag(bag, limit=2)  # rosbags' deserialisers made before what is measured

    def streamed_peak(limit: int) -> int:
        tracemalloc.start()
        try:
            base, _ = tracemalloc.get_traced_memory()
            for _step, _scan in iter_replay(bag, limit=limit):
                pass
            return tracemalloc.get_traced_memory()[1] - base
        finally:
            tracemalloc.stop()

    assert streamed_peak(360) - streamed_peak(120) < 240 * 2_000
    assert _kept(bag, 360, keep_steps=True) - _kept(bag, 120, keep_steps=True) > 240 * 10_000


def _kept(bag: Path, limit: int, *, keep_steps: bool) -> int:
    """What a replay of the first ``limit`` scans keeps [bytes] (tracemalloc)."""
    import tracemalloc

    tracemalloc.start()
    try:
        base, _ = tracemalloc.get_traced_memory()
        result = replay_bag(bag, limit=limit, keep_steps=keep_steps)
        assert len(result.step_records()) == limit
        return tracemalloc.get_traced_memory()[0] - base
    finally:
        tracemalloc.stop()


def test_iter_replay_checks_its_arguments_at_the_call_and_the_bag_when_iterated() -> None:
    from hnbf.apps.replay import BagError, iter_replay

    bag = require_shared_data_dir(BAG_NAME)
    with pytest.raises(InvalidParameterError, match="limit: got 0"):
        iter_replay(bag, limit=0)
    with pytest.raises(InvalidParameterError, match="expected two finite numbers"):
        iter_replay(bag, nominal=(math.nan, 0.0))
    steps = iter_replay(bag, scan_topic="/base_scan")
    with pytest.raises(BagError, match="got '/base_scan', expected one of the bag's"):
        next(steps)
    first = list(iter_replay(bag, limit=3))
    assert [step.command.sequence for step, _ in first] == [0, 1, 2]


def test_iter_replay_wall_times_hold_what_the_caller_did_between_steps() -> None:
    """A step's ``wall_time`` runs from the previous step's command to its own, so what the
    caller did in between (here a 20 ms sleep, which never returns early) is in it, beside the
    node's own step."""
    import time

    from hnbf.apps.replay import iter_replay

    bag = require_shared_data_dir(BAG_NAME)
    steps = []
    for step, _scan in iter_replay(bag, limit=4):
        steps.append(step)
        time.sleep(0.02)
    assert all(step.wall_time >= 0.02 for step in steps[1:])
    assert all(step.wall_time >= step.command.step_time > 0.0 for step in steps)


_TIMINGS = ("solve_time", "step_time", "wall_time")


def test_a_replay_that_keeps_records_writes_what_one_that_keeps_steps_writes(
    tmp_path: Path,
) -> None:
    """``replay_bag(..., keep_steps=False)`` (what ``hnbf replay`` runs) keeps a record per
    scan and the step of the smallest h, and writes the same summary, CSV, plots' data and
    filtered bag as a replay that keeps every step (the timings aside: two runs)."""
    from hnbf.apps.replay import ReplayRecord, write_bag

    bag = require_shared_data_dir(BAG_NAME)
    full = replay_bag(bag)
    slim = replay_bag(bag, keep_steps=False)
    assert slim.steps == []
    assert slim.records is not None
    assert len(slim.records) == len(full.steps) == 360
    assert all(type(record) is ReplayRecord for record in slim.records)

    def untimed(records: list[ReplayRecord]) -> list[tuple[object, ...]]:
        return [tuple(v for k, v in r._asdict().items() if k not in _TIMINGS) for r in records]

    assert untimed(slim.step_records()) == untimed(full.step_records())
    a, b = slim.summary(), full.summary()
    del a["step_time_us"], b["step_time_us"]
    assert a == b
    worst, expected = slim.min_h_step(), full.min_h_step()
    assert worst is not None
    assert expected is not None
    assert (worst.time, worst.command.h, worst.command.rows) == (
        expected.time, expected.command.h, expected.command.rows,
    )  # fmt: skip
    assert worst.command.result is not None  # the worst step is kept whole
    assert slim.min_h_scan is not None
    assert full.min_h_scan is not None
    np.testing.assert_array_equal(slim.min_h_scan.ranges, full.min_h_scan.ranges)
    rows = []
    for result, name in ((slim, "slim"), (full, "full")):
        result.write(tmp_path / name, plots=False)
        with (tmp_path / name / "replay.csv").open(encoding="utf-8") as handle:
            rows.append(
                [
                    {k: v for k, v in row.items() if k not in ("solve_time_us", "step_time_us")}
                    for row in csv.DictReader(handle)
                ]
            )
        write_bag(result, tmp_path / f"{name}.bag")
    assert rows[0] == rows[1]
    written = [
        [
            (stamp, m.linear.x, m.angular.z)
            for stamp, m in _messages(tmp_path / f"{n}.bag", "/cmd_vel_filtered")
        ]
        for n in ("slim", "full")
    ]
    assert written[0] == written[1]
    assert len(written[0]) == 360


def test_a_replay_that_keeps_records_keeps_under_a_kilobyte_a_scan() -> None:
    """Over the ccny bag's last 240 scans (681 beams), the records' replay keeps less than
    1 kB more a scan (tracemalloc), the steps' replay more than 10 kB."""
    bag = require_shared_data_dir(BAG_NAME)
    replay_bag(bag, limit=2)  # rosbags' deserialisers made before what is measured
    assert _kept(bag, 360, keep_steps=False) - _kept(bag, 120, keep_steps=False) < 240 * 1_000
    assert _kept(bag, 360, keep_steps=True) - _kept(bag, 120, keep_steps=True) > 240 * 10_000


def test_one_bags_messages_are_anyreaders_in_the_same_order(tmp_path: Path) -> None:
    """The replay reads one bag's connections from that bag's own reader: the messages and
    order of ``AnyReader.messages`` (a scan and a second topic interleaved), and, for the
    connections of two bags, AnyReader's merge itself."""
    from rosbags.rosbag1 import Writer
    from rosbags.typesys import Stores, get_typestore

    from hnbf.apps.replay import _messages

    store = get_typestore(Stores.ROS1_NOETIC)
    twist_type = store.types["geometry_msgs/msg/Twist"]
    vector = store.types["geometry_msgs/msg/Vector3"]
    paths = [tmp_path / "one.bag", tmp_path / "two.bag"]
    for index, path in enumerate(paths):
        with Writer(path) as writer:
            connections = [
                writer.add_connection(topic, "geometry_msgs/msg/Twist", typestore=store)
                for topic in ("/a", "/b")
            ]
            for k in range(20):
                twist = twist_type(linear=vector(x=float(k), y=0.0, z=0.0), angular=vector(
                    x=0.0, y=0.0, z=float(index)))  # fmt: skip
                raw = store.serialize_ros1(twist, twist.__msgtype__)
                # /b every third stamp, between /a's; the two bags' stamps interleave too.
                writer.write(connections[0], 10**9 + 1000 * k + 7 * index, raw)
                if k % 3 == 0:
                    writer.write(connections[1], 10**9 + 1000 * k + 500 + 7 * index, raw)

    def seen(messages: Any) -> list[tuple[str, int, bytes]]:
        return [(c.topic, stamp, bytes(raw)) for c, stamp, raw in messages]

    for bags in (paths[:1], paths):
        with highlevel.AnyReader(bags, default_typestore=STORE) as reader:
            for topics, count in ((("/a", "/b"), 27), (("/b",), 7)):
                connections = [c for c in reader.connections if c.topic in topics]
                expected = seen(reader.messages(connections=connections))
                got = seen(_messages(reader, connections))
                assert got == expected
                assert len(got) == count * len(bags)
                assert [stamp for _, stamp, _ in got] == sorted(stamp for _, stamp, _ in got)
