"""Alg. 2 on real recorded laser scans (third-party data in ../shared/data/real_scans).

Every scan of the CCNY ROS 1 bag and of one BreezySLAM log goes through the LIDAR filter
with u_nom = (0.2, 0), the TurtleBot3 limits and the paper's d = 0.2 m, l = 0.05 m. The
tests skip with a reason when the shared folder (or ``rosbags``) is absent; the data are
read in place, never copied.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from test_lidar import independent_qp14

from hnbf import JumpWarning, LaserScan, LidarSafetyFilter
from hnbf.robots.lidar import TURTLEBOT3_INPUT_BOUNDS
from real_scans import (
    BREEZYSLAM_LASER_OFFSET,
    iter_bag_scans,
    iter_breezyslam_log,
    iter_breezyslam_scans,
)

OFFSET, SAFE = 0.05, 0.2
U_NOM = (0.2, 0.0)


def check(result_u: np.ndarray, status: str, residual: float, points: np.ndarray) -> str:
    """Assert one filter output against an independent solve of QP (14); return the status."""
    assert np.all(np.isfinite(result_u))
    if points.shape[0] == 0:
        assert status == "unconstrained"
        np.testing.assert_array_equal(result_u, U_NOM)
        return status
    expected = independent_qp14(points, np.array(U_NOM), bounds=TURTLEBOT3_INPUT_BOUNDS)
    if expected is None:
        assert status == "relaxed"
        return status
    assert status == "optimal"
    assert residual <= 1e-9
    np.testing.assert_allclose(result_u, expected, atol=1e-6)
    lower, upper = TURTLEBOT3_INPUT_BOUNDS
    assert lower[0] <= result_u[0] <= upper[0]
    assert lower[1] <= result_u[1] <= upper[1]
    return status


def test_every_scan_of_the_ros_bag() -> None:
    # unseen="ignore": QP (14) itself, against the independent solve (the rule is tested below).
    lidar = LidarSafetyFilter(OFFSET, SAFE, input_bounds=TURTLEBOT3_INPUT_BOUNDS, unseen="ignore")
    statuses: list[str] = []
    for scan in iter_bag_scans():
        assert isinstance(scan, LaserScan)
        result = lidar.filter(scan, U_NOM)
        statuses.append(check(result.u, result.status, result.residual, scan.points()))
        assert result.h == lidar.last_h
        if scan.n_valid:
            # The laser frame is the robot frame here: h is the closest return's h_i.
            ranges = scan.valid_ranges()
            angles = scan.valid_angles()
            h = ranges**2 - 2 * OFFSET * ranges * np.cos(angles) + OFFSET**2 - SAFE**2
            assert result.h == pytest.approx(float(h.min()), abs=1e-12)
    assert len(statuses) == 360
    # The sensor passes close to walls: the filter acts on some scans, not on all.
    assert "optimal" in statuses


def test_the_bags_240_degree_scans_never_let_the_robot_reverse_into_the_unseen() -> None:
    """The CCNY Hokuyo sees 239°: the rear 121° is unseen, so no scan allows a reverse. Going
    forward, the command is the paper's except where a run of unusable beams reaches into
    the front half at the robot's footprint (the bag has one on the right, −120° to about
    −70°, in some scans), where the robot may not translate towards it."""
    bound = LidarSafetyFilter(OFFSET, SAFE, input_bounds=TURTLEBOT3_INPUT_BOUNDS)
    plain = LidarSafetyFilter(OFFSET, SAFE, input_bounds=TURTLEBOT3_INPUT_BOUNDS, unseen="ignore")
    changed = reversed_ = 0
    for scan in iter_bag_scans():
        ahead = bound.filter(scan, U_NOM)
        paper = plain.filter(scan, U_NOM)
        if ahead.u.tobytes() != paper.u.tobytes():
            changed += 1
            assert "unseen is not free" in ahead.detail
            assert ahead.u[0] <= paper.u[0]
        reversed_ += bound.filter(scan, (-0.2, 0.0)).u[0] < 0.0
    assert reversed_ == 0
    assert 0 < changed < 360 // 3


def breezyslam_points(scan: LaserScan) -> np.ndarray:
    """Returns in the robot frame: the laser sits 0.145 m ahead of the reference point."""
    return scan.points() + np.array([BREEZYSLAM_LASER_OFFSET, 0.0])


def test_every_scan_of_a_breezyslam_log() -> None:
    lidar = LidarSafetyFilter(OFFSET, SAFE, input_bounds=TURTLEBOT3_INPUT_BOUNDS)
    count = 0
    modified = 0
    for _, scan, _ in iter_breezyslam_scans("breezyslam_exp1.dat"):
        points = breezyslam_points(scan)
        result = lidar.filter(points, U_NOM)
        check(result.u, result.status, result.residual, points)
        modified += int(result.modified)
        count += 1
    assert count == 756
    assert modified > 0


def test_breezyslam_log_with_odometry_through_eq15() -> None:
    # Dead reckoning from the wheel encoders; each scan is stored with its odometry pose and
    # the filter then runs at the pose of the next scan, from the stored scan (eq. (15)).
    # history=None keeps every scan's jump, for the check of all of them below.
    lidar = LidarSafetyFilter(OFFSET, SAFE, input_bounds=TURTLEBOT3_INPUT_BOUNDS, history=None)
    stored: np.ndarray | None = None
    times: list[float] = []
    with warnings.catch_warnings():
        # An inadmissible jump is recorded in lidar.jumps; checked below.
        warnings.simplefilter("ignore", JumpWarning)
        for time, scan, pose in iter_breezyslam_log("breezyslam_exp1.dat"):
            if stored is not None:
                moved = lidar.filter_at(pose, U_NOM)
                local = lidar.local_points(pose)
                check(moved.u, moved.status, moved.residual, local)
            stored = breezyslam_points(scan)
            lidar.update_scan(stored, pose, time=time)
            times.append(time)
            again = lidar.filter_at(pose, U_NOM)  # at the scan's own pose: the scan itself
            np.testing.assert_allclose(lidar.local_points(pose), stored, atol=1e-12)
            np.testing.assert_allclose(again.u, lidar.filter(stored, U_NOM).u, atol=1e-12)
    jumps = lidar.jumps
    assert [jump.time for jump in jumps] == times
    for jump in jumps:
        assert jump.value is not None
        assert jump.admissible == (jump.value >= 0.0)
