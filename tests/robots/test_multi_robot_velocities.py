"""Point velocities in :class:`hnbf.MultiRobotFilter` (issue 21): given, or estimated from
each robot's consecutive stamped scans by default (``scan_velocities="estimated"``)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import hnbf
from hnbf.apps.sim.lidar import LidarModel
from hnbf.apps.sim.world import Circle, World
from hnbf.errors import DimensionError, InvalidParameterError

L, D = 0.05, 0.2


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_given_velocities_give_the_lidar_filters_moving_rows(seed: int) -> None:
    # One robot alone: its QP is the LIDAR filter's with moving points (∂h/∂t = −2 qᵀv), a
    # different solver (the batched kernel against the exact dense method).
    rng = np.random.default_rng(seed)
    radius = rng.uniform(0.22, 0.8, 12)
    angle = rng.uniform(-math.pi, math.pi, 12)
    points = np.column_stack((radius * np.cos(angle), radius * np.sin(angle)))
    velocities = rng.uniform(-0.3, 0.3, (12, 2))
    u_nom = np.array([rng.uniform(-0.3, 0.3), rng.uniform(-2.0, 2.0)])
    fleet = hnbf.MultiRobotFilter(1, nid_offset=L, safe_distance=D)
    single = hnbf.LidarSafetyFilter(L, D, weight=np.diag([1.0, L]), backend="dense")
    found = fleet.filter(np.zeros((1, 3)), u_nom[None], points=[points], velocities=[velocities])
    expected = single.filter(points, u_nom, velocities=velocities)
    np.testing.assert_allclose(found.u[0], expected.u, atol=1e-8)
    static = fleet.filter(np.zeros((1, 3)), u_nom[None], points=[points])
    moving = bool(np.abs(expected.u - single.filter(points, u_nom).u).max() > 1e-6)
    assert moving == bool(np.abs(found.u[0] - static.u[0]).max() > 1e-6)


def _scans(
    centers: list[tuple[float, float]], t: float, states: np.ndarray
) -> list[hnbf.LaserScan]:
    lidar = LidarModel(beams=360)
    return [
        lidar.scan(World((Circle(np.array(c), 0.15),)), state, time=t)
        for c, state in zip(centers, states, strict=True)
    ]


def test_a_disk_walking_at_a_waiting_robot_makes_it_back_away_by_default() -> None:
    # Robot 0 waits; a disk walks at it at 0.2 m/s (0.04 m between the 5 Hz scans). Robot 1,
    # 3 m away, sees a static disk.
    states = np.array([[0.0, 0.0, 0.0], [0.0, 3.0, 0.0]])
    wait = np.zeros((2, 2))
    bounds = hnbf.robots.lidar.TURTLEBOT3_INPUT_BOUNDS
    estimated = hnbf.MultiRobotFilter(2, nid_offset=L, safe_distance=D, input_bounds=bounds)
    static = hnbf.MultiRobotFilter(
        2, nid_offset=L, safe_distance=D, input_bounds=bounds, scan_velocities="none"
    )
    first = _scans([(0.6, 0.0), (0.8, 3.0)], 0.0, states)
    second = _scans([(0.56, 0.0), (0.8, 3.0)], 0.2, states)
    for fleet in (estimated, static):
        fleet.filter(states, wait, scans=first, time=0.0)
    backing = estimated.filter(states, wait, scans=second, time=0.2)
    waiting = static.filter(states, wait, scans=second, time=0.2)
    assert backing.u[0, 0] < -0.05  # it steps back from what comes at it
    np.testing.assert_array_equal(waiting.u, 0.0)  # the static treatment waits
    np.testing.assert_array_equal(backing.u[1], 0.0)  # robot 1's disk is at rest
    again = estimated.filter(states, wait, scans=second, time=0.21)  # the same scan: the same
    np.testing.assert_array_equal(again.u, backing.u)


def test_a_static_world_is_the_static_treatment_bit_for_bit() -> None:
    fleet = hnbf.MultiRobotFilter(2, nid_offset=L, safe_distance=D)
    control = hnbf.MultiRobotFilter(2, nid_offset=L, safe_distance=D, scan_velocities="none")
    u_nom = np.array([[0.2, 0.1], [0.15, -0.2]])
    for k in range(6):
        t = 0.2 * k
        states = np.array([[0.04 * k, 0.0, 0.02 * k], [0.03 * k, 3.0, -0.01 * k]])
        scans = _scans([(0.9, 0.1), (1.0, 2.9)], t, states)
        found = fleet.filter(states, u_nom, scans=scans, time=t)
        expected = control.filter(states, u_nom, scans=scans, time=t)
        np.testing.assert_array_equal(found.u, expected.u)


def test_bad_velocities_are_refused() -> None:
    fleet = hnbf.MultiRobotFilter(2, nid_offset=L, safe_distance=D)
    points = [np.array([[0.5, 0.0]]), np.array([[0.7, 0.1]])]
    states, u_nom = np.zeros((2, 3)), np.zeros((2, 2))
    with pytest.raises(DimensionError, match="one \\(K_i, 2\\) array"):
        fleet.filter(states, u_nom, points=points, velocities=[np.zeros((1, 2))])
    with pytest.raises(hnbf.InvalidParameterError, match="finite velocities"):
        fleet.filter(states, u_nom, points=points, velocities=[np.full((1, 2), math.nan)] * 2)
    with pytest.raises(InvalidParameterError, match="scan_velocities"):
        hnbf.MultiRobotFilter(2, scan_velocities="guessed")  # type: ignore[arg-type]


def test_a_late_scan_does_not_replace_the_newest_one() -> None:
    states = np.array([[0.0, 0.0, 0.0], [0.0, 3.0, 0.0]])
    wait = np.zeros((2, 2))
    bounds = hnbf.robots.lidar.TURTLEBOT3_INPUT_BOUNDS
    fleet = hnbf.MultiRobotFilter(2, nid_offset=L, safe_distance=D, input_bounds=bounds)
    first = _scans([(0.6, 0.0), (0.8, 3.0)], 0.0, states)
    second = _scans([(0.56, 0.0), (0.8, 3.0)], 0.2, states)
    late = _scans([(0.7, 0.0), (0.8, 3.0)], 0.1, states)  # arrives after the newer one
    fleet.filter(states, wait, scans=first, time=0.0)
    backing = fleet.filter(states, wait, scans=second, time=0.2)
    fleet.filter(states, wait, scans=late, time=0.25)
    assert [entry[0] for entry in fleet._last_scans if entry is not None] == [0.2, 0.2]
    again = fleet.filter(states, wait, scans=second, time=0.26)
    np.testing.assert_array_equal(again.u, backing.u)
