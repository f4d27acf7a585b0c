"""Loaders for the real recorded laser scans in ``../shared/data/real_scans``.

The data are third-party recordings (see that folder's README.md for origin,
licences and exact formats). They live in the ``shared`` folder that is a
sibling of the repository root and are never copied into the repository; set
the environment variable ``HNBF_REAL_SCANS`` to point elsewhere. Tests that use
them should skip when :func:`shared_data_dir` returns None::

    from real_scans import iter_bag_scans, require_shared_data_dir

    def test_something() -> None:
        require_shared_data_dir()          # pytest.skip with a clear reason if absent
        for scan in iter_bag_scans():
            ...

(``tests/`` is on ``sys.path`` under pytest's default import mode, so test modules
import this helper as ``real_scans``.)

Two recordings are available:

* ``ccny_laser_scan_matcher_demo.bag``: a ROS 1 bag with 360 ``sensor_msgs/LaserScan``
  messages on ``/scan`` (681 beams, 0.02–5.6 m, 10 Hz, no odometry), read with the
  ``rosbags`` package by :func:`iter_bag_scans`.
* ``breezyslam_exp1.dat`` / ``breezyslam_exp2.dat``: CoreSLAM/BreezySLAM ASCII logs of a
  Hokuyo URG-04LX (682 beams over 240°, millimetres) with wheel-encoder ticks, read
  by :func:`iter_breezyslam_scans`. Use :func:`breezyslam_odometry` to turn the
  ticks into (forward distance, heading change) increments.
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterator
from pathlib import Path

import pytest

from hnbf.robots.laser_scan import LaserScan

__all__ = [
    "BAG_NAME",
    "BREEZYSLAM_ANGLE_INCREMENT",
    "BREEZYSLAM_ANGLE_MIN",
    "BREEZYSLAM_BEAMS",
    "BREEZYSLAM_HALF_AXLE",
    "BREEZYSLAM_LASER_OFFSET",
    "BREEZYSLAM_RANGE_MAX",
    "BREEZYSLAM_RANGE_MIN",
    "BREEZYSLAM_SENSOR_POSE",
    "BREEZYSLAM_TICKS_PER_REV",
    "BREEZYSLAM_WHEEL_RADIUS",
    "breezyslam_odometry",
    "iter_bag_scans",
    "iter_breezyslam_log",
    "iter_breezyslam_scans",
    "require_shared_data_dir",
    "shared_data_dir",
]

BAG_NAME = "ccny_laser_scan_matcher_demo.bag"
"""File name of the ROS 1 bag."""

BREEZYSLAM_BEAMS = 682
"""Beams per BreezySLAM scan (tokens 25–706 of each line)."""

BREEZYSLAM_ANGLE_MIN = math.radians(-120.0)
"""Angle of beam 0 [rad]: beam k points at −120° + k·240°/681, counter-clockwise."""

BREEZYSLAM_ANGLE_INCREMENT = math.radians(240.0 / 681.0)
"""Angle between BreezySLAM beams [rad] (≈ 0.3524°, CoreSLAM's evenly spaced model)."""

BREEZYSLAM_RANGE_MIN = 0.02
"""Smallest valid BreezySLAM range [m]: CoreSLAM's 20 mm; 0 and the URG error codes 1–19 mm
fall below it."""

BREEZYSLAM_RANGE_MAX = 5.6
"""Largest valid BreezySLAM range [m] (URG-04LX specification; the logs reach 5.58 m)."""

BREEZYSLAM_LASER_OFFSET = 0.145
"""The laser sits this far ahead of the robot's reference point, on its x axis [m]."""

BREEZYSLAM_SENSOR_POSE = (BREEZYSLAM_LASER_OFFSET, 0.0, 0.0)
"""The laser's mount pose (x [m], y [m], yaw [rad]) in the robot frame, for ``sensor_pose=``."""

BREEZYSLAM_TICKS_PER_REV = 2000
"""Wheel-encoder ticks per wheel revolution."""

BREEZYSLAM_WHEEL_RADIUS = 0.077
"""Wheel radius r [m]."""

BREEZYSLAM_HALF_AXLE = 0.165
"""Half the (effective) axle length R [m]."""

_HEADER_TOKENS = 25


def shared_data_dir() -> Path | None:
    """Return the folder with the real scans, or None when it is absent.

    The folder is ``$HNBF_REAL_SCANS`` when that variable is set, otherwise
    ``<repository root>/../shared/data/real_scans``.
    """
    override = os.environ.get("HNBF_REAL_SCANS")
    if override:
        folder = Path(override)
    else:
        repository_root = Path(__file__).resolve().parents[1]
        folder = repository_root / ".." / "shared" / "data" / "real_scans"
    return folder.resolve() if folder.is_dir() else None


def require_shared_data_dir(name: str | None = None) -> Path:
    """Return the real-scan folder (or the file ``name`` in it), or skip the calling test."""
    folder = shared_data_dir()
    if folder is None:
        pytest.skip(
            "real scans not found: expected ../shared/data/real_scans beside the repository "
            "root (or set HNBF_REAL_SCANS)"
        )
    if name is None:
        return folder
    path = folder / name
    if not path.is_file():
        pytest.skip(f"real scan file {name!r} not found in {folder}")
    return path


def iter_bag_scans(path: Path | None = None, topic: str = "/scan") -> Iterator[LaserScan]:
    """Yield the ``sensor_msgs/LaserScan`` messages of a ROS bag as :class:`LaserScan`.

    Args:
        path: the bag; defaults to ``ccny_laser_scan_matcher_demo.bag`` in
            :func:`shared_data_dir` (the calling test is skipped when it is absent).
        topic: the scan topic.

    Yields:
        the scans in recording order; ``time`` is ``header.stamp`` [s]. Ranges below
        ``range_min`` (0.02 m; 5.4 % of the demo bag's readings) are invalid beams
        (LaserScan's default ``below_min="invalid"``).
    """
    rosbags_highlevel = pytest.importorskip("rosbags.highlevel", reason="rosbags not installed")
    if path is None:
        path = require_shared_data_dir(BAG_NAME)
    with rosbags_highlevel.AnyReader([path]) as reader:
        connections = [c for c in reader.connections if c.topic == topic]
        if not connections:
            topics = sorted({c.topic for c in reader.connections})
            raise LookupError(f"{path}: got topics {topics}, expected {topic!r}")
        for connection, _, raw in reader.messages(connections=connections):
            yield LaserScan.from_message(reader.deserialize(raw, connection.msgtype))


def iter_breezyslam_scans(
    name: str = "breezyslam_exp1.dat",
    *,
    sensor_pose: tuple[float, float, float] = (0.0, 0.0, 0.0),
) -> Iterator[tuple[float, LaserScan, tuple[int, int]]]:
    """Yield (time [s], scan, (left ticks, right ticks)) for each line of a BreezySLAM log.

    Each line holds 25 header tokens (token 0: time [µs]; 2 and 3: cumulative
    left and right encoder ticks) and 682 ranges [mm] (tokens 25–706). The ranges
    are converted to metres, with beam k at −120° + k·240°/681 (counter-clockwise,
    0 = forward), in the *laser* frame, which is :data:`BREEZYSLAM_LASER_OFFSET`
    ahead of the robot's reference point.

    A 0 reading means "no return" and 1–19 are URG error codes. They are kept as
    0.000–0.019 m with ``range_min`` = 0.02 m, so they are below-``range_min`` readings,
    invalid under LaserScan's default ``below_min="invalid"``, not +inf: the log cannot
    tell "nothing in range" from "reading failed", and treating it as free space would
    hide real obstacles. About 55 % of the beams are such readings, crowded at the
    masked ends of the fan but common everywhere.

    Args:
        name: ``breezyslam_exp1.dat`` or ``breezyslam_exp2.dat`` in :func:`shared_data_dir`
            (the calling test is skipped when it is absent).
        sensor_pose: passed to :class:`LaserScan`; :data:`BREEZYSLAM_SENSOR_POSE` makes
            ``scan.points()`` robot-frame points (the default keeps the laser frame).
    """
    path = require_shared_data_dir(name)
    with path.open("r", encoding="ascii") as handle:
        for line_number, line in enumerate(handle, start=1):
            tokens = line.split()
            if not tokens:
                continue
            if len(tokens) != _HEADER_TOKENS + BREEZYSLAM_BEAMS:
                raise ValueError(
                    f"{path}:{line_number}: got {len(tokens)} tokens, expected "
                    f"{_HEADER_TOKENS + BREEZYSLAM_BEAMS} (25 header fields + 682 ranges)"
                )
            time = int(tokens[0]) * 1e-6
            ticks = (int(tokens[2]), int(tokens[3]))
            ranges_mm = [int(token) for token in tokens[_HEADER_TOKENS:]]
            scan = LaserScan(
                [value * 1e-3 for value in ranges_mm],
                angle_min=BREEZYSLAM_ANGLE_MIN,
                angle_increment=BREEZYSLAM_ANGLE_INCREMENT,
                range_min=BREEZYSLAM_RANGE_MIN,
                range_max=BREEZYSLAM_RANGE_MAX,
                time=time,
                sensor_pose=sensor_pose,
            )
            yield time, scan, ticks


def breezyslam_odometry(
    ticks_before: tuple[int, int], ticks_after: tuple[int, int]
) -> tuple[float, float]:
    """Return (ds [m], dθ [rad]) travelled between two BreezySLAM encoder samples.

    With ΔL, ΔR the tick changes, d_L = 2π r ΔL / 2000 and d_R = 2π r ΔR / 2000;
    ds = (d_L + d_R)/2 and dθ = (d_R − d_L)/(2R), counter-clockwise positive
    (r = :data:`BREEZYSLAM_WHEEL_RADIUS`, R = :data:`BREEZYSLAM_HALF_AXLE`).
    """
    metres_per_tick = 2.0 * math.pi * BREEZYSLAM_WHEEL_RADIUS / BREEZYSLAM_TICKS_PER_REV
    left = (ticks_after[0] - ticks_before[0]) * metres_per_tick
    right = (ticks_after[1] - ticks_before[1]) * metres_per_tick
    return 0.5 * (left + right), (right - left) / (2.0 * BREEZYSLAM_HALF_AXLE)


def iter_breezyslam_log(
    name: str = "breezyslam_exp1.dat",
    *,
    sensor_pose: tuple[float, float, float] = (0.0, 0.0, 0.0),
) -> Iterator[tuple[float, LaserScan, tuple[float, float, float]]]:
    """Yield (time [s], scan, odometry pose) for each line of a BreezySLAM log: the scans of
    :func:`iter_breezyslam_scans` with the dead-reckoned pose (x [m], y [m], θ [rad]) from the
    first line's, x += ds cos(θ + dθ/2), y += ds sin(θ + dθ/2), θ += dθ per
    :func:`breezyslam_odometry` increment."""
    x = y = theta = 0.0
    previous: tuple[int, int] | None = None
    for time, scan, ticks in iter_breezyslam_scans(name, sensor_pose=sensor_pose):
        if previous is not None:
            distance, turn = breezyslam_odometry(previous, ticks)
            heading = theta + 0.5 * turn
            x += distance * math.cos(heading)
            y += distance * math.sin(heading)
            theta += turn
        previous = ticks
        yield time, scan, (x, y, theta)
