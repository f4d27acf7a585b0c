"""Scan integrity (issue 21): a beam count that contradicts the angles is a typed error."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

import hnbf
from hnbf.robots.laser_scan import check_beam_geometry


def message(ranges: np.ndarray, angle_min: float, angle_max: float, increment: float) -> object:
    """A sensor_msgs/LaserScan-like message (the fields rospy and rosbags give)."""
    return SimpleNamespace(
        header=SimpleNamespace(stamp=12.5), ranges=ranges.tolist(), angle_min=angle_min,
        angle_max=angle_max, angle_increment=increment, range_min=0.12, range_max=3.5,
    )  # fmt: skip


def test_a_half_degree_scan_labelled_one_degree_is_refused_by_from_message() -> None:
    """The issue's message: 720 beams 0.5° apart from −180° whose angle_increment says 1°.
    Read at 1°, an obstacle 0.3 m ahead (beams 358–362, 0° at 0.5°) lands at 178–182°,
    behind the robot."""
    ranges = np.full(720, np.inf)
    ranges[358:363] = 0.3  # straight ahead at 0.5° spacing from −180°
    msg = message(ranges, -math.pi, math.pi - math.radians(0.5), math.radians(1.0))
    with pytest.raises(hnbf.ScanIntegrityError, match=r"got 720 beams.*describe 360\.5"):
        hnbf.LaserScan.from_message(msg)
    # The same beams with the right increment are a scan, and the obstacle is ahead.
    good = message(ranges, -math.pi, math.pi - math.radians(0.5), math.radians(0.5))
    points = hnbf.LaserScan.from_message(good).points()
    assert np.all(points[:, 0] > 0.29)


def test_a_hundred_beams_under_a_full_turn_of_angles_are_refused() -> None:
    msg = message(np.ones(100), 0.0, 2.0 * math.pi - math.radians(1.0), math.radians(1.0))
    with pytest.raises(hnbf.ScanIntegrityError, match="got 100 beams"):
        hnbf.LaserScan.from_message(msg)


@pytest.mark.parametrize(
    ("count", "angle_min", "angle_max", "increment"),
    [
        (360, 0.0, 2.0 * math.pi - math.radians(1.0), math.radians(1.0)),  # TurtleBot3 LDS-01
        (1081, -math.radians(135.0), math.radians(135.0), math.radians(0.25)),  # Hokuyo UTM
        (726, -2.0862, 2.0923, 0.00576),  # Hokuyo URG-04LX (ROS driver)
        (360, -math.pi, math.pi, math.radians(1.0)),  # angle_max one past the last beam
        (361, -math.pi, math.pi, math.radians(1.0)),  # both ends of the turn
    ],
)
def test_real_driver_conventions_pass(
    count: int, angle_min: float, angle_max: float, increment: float
) -> None:
    check_beam_geometry(count, angle_min, increment, angle_max)
    scan = hnbf.LaserScan.from_message(message(np.ones(count), angle_min, angle_max, increment))
    assert scan.n_beams == count


def test_more_than_a_turn_is_refused_even_without_angle_max() -> None:
    with pytest.raises(hnbf.ScanIntegrityError, match="more than a turn"):
        hnbf.LaserScan(np.ones(400), 0.0, math.radians(1.0), 0.1, 5.0)
    assert issubclass(hnbf.ScanIntegrityError, hnbf.InvalidParameterError)


def test_zero_and_non_finite_increments_and_ranges_are_refused() -> None:
    for increment in (0.0, -0.01, math.nan, math.inf):
        with pytest.raises(hnbf.InvalidParameterError, match="angle_increment"):
            hnbf.LaserScan(np.ones(10), 0.0, increment, 0.1, 5.0)
    with pytest.raises(hnbf.InvalidParameterError, match="range_max"):
        hnbf.LaserScan(np.ones(10), 0.0, 0.01, 5.0, 5.0)
    with pytest.raises(hnbf.InvalidParameterError, match="angle_max"):
        hnbf.LaserScan(np.ones(10), 0.0, 0.01, 0.1, 5.0, angle_max=math.nan)
