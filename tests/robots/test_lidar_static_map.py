"""LidarSafetyFilter with a world-frame static map (issue 24): scan ∧ map rows, the map pose."""

from __future__ import annotations

import math

import numpy as np
import pytest

import hnbf
from hnbf import LidarSafetyFilter, OccupancyGridBarrier, SafetyFilter
from hnbf.core.barriers import MappedBarrier, OffsetPointMap
from hnbf.core.class_k import cubic
from hnbf.core.systems import Unicycle
from hnbf.errors import DimensionError, InvalidParameterError, SensorError
from hnbf.robots.lidar import TURTLEBOT3_INPUT_BOUNDS
from hnbf.robots.lidar_map import MAP_LEAF

OFFSET, SAFE, RESOLUTION = 0.05, 0.2, 0.05


def room() -> OccupancyGridBarrier:
    """A 3 m × 3 m room: walls one cell thick on every side and a post at (2, 1)."""
    grid = np.zeros((60, 60), dtype=bool)
    grid[0, :] = grid[-1, :] = grid[:, 0] = grid[:, -1] = True
    grid[18:22, 38:42] = True
    return OccupancyGridBarrier(grid, RESOLUTION, SAFE, origin=(0.0, 0.0, 0.0))


def rotation(theta: float) -> np.ndarray:
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s], [s, c]])


def generic(points: np.ndarray, grid: OccupancyGridBarrier) -> SafetyFilter:
    """The world-frame SafetyFilter of scan ∧ map whose QP the LIDAR filter reproduces."""
    barrier = MappedBarrier(hnbf.PointSetBarrier(points, SAFE) & grid, OffsetPointMap(OFFSET))
    return SafetyFilter(
        Unicycle(), barrier, alpha=cubic(100.0), eps=0.2, weight=np.diag([1.0, OFFSET]),
        input_bounds=TURTLEBOT3_INPUT_BOUNDS, backend="dense", alpha_argument="component",
        on_infeasible="relax",
    )  # fmt: skip


def test_rows_are_those_of_the_generic_filter_on_scan_and_map() -> None:
    grid = room()
    lidar = LidarSafetyFilter(
        OFFSET, SAFE, static_map=grid, input_bounds=TURTLEBOT3_INPUT_BOUNDS, alpha=cubic(100.0)
    )
    rng = np.random.default_rng(7)
    binding = {"map": 0, "scan": 0}
    for _ in range(60):
        pose = np.array([*rng.uniform(0.35, 2.65, 2), rng.uniform(-math.pi, math.pi)])
        angle = rng.uniform(-math.pi, math.pi, 5)
        distance = rng.uniform(0.25, 0.6, 5)
        points = pose[:2] + np.column_stack((distance * np.cos(angle), distance * np.sin(angle)))
        u_nom = rng.uniform([-0.22, -2.8], [0.22, 2.8])
        local = lidar.filter((points - pose[:2]) @ rotation(float(pose[2])), u_nom, map_pose=pose)
        world = generic(points, grid).filter(pose, u_nom)
        np.testing.assert_allclose(local.u, world.u, rtol=0, atol=1e-8)
        assert local.h == pytest.approx(world.h, rel=1e-12, abs=1e-12)
        assert lidar.last_h == local.h
        # The map is child 1 of the ∧: its row is in the generic set exactly when ours has it.
        generic_map = any(leaf[0] == 1 for leaf in world.active.leaves)
        assert (MAP_LEAF in local.active.leaves) == generic_map
        h_map = grid.value(pose[:2] + OFFSET * np.array([math.cos(pose[2]), math.sin(pose[2])]))
        if MAP_LEAF in local.active.leaves:
            assert "static map row almost active" in local.detail
            binding["map" if h_map <= local.h else "scan"] += 1
        else:
            assert h_map > local.h + 0.2
    assert binding["map"] > 0
    assert binding["scan"] > 0


def test_map_row_gradient_is_that_of_the_map_in_the_robot_frame() -> None:
    grid = room()
    lidar = LidarSafetyFilter(OFFSET, SAFE, static_map=grid)
    pose = np.array([1.6, 1.1, 0.4])
    result = lidar.filter(np.zeros((0, 2)), (0.2, 0.0), map_pose=pose)
    assert result.active.leaves == (MAP_LEAF,)
    theta = float(pose[2])
    p = pose[:2] + OFFSET * np.array([math.cos(theta), math.sin(theta)])
    assert result.h == pytest.approx(grid.value(p), abs=1e-15)
    gradient = grid.gradient(p)
    # ∂h/∂(x, y) in the robot frame is R(−θ)∇h_map; ∂h/∂θ = l ∇h_mapᵀ R(θ) e2.
    expected = np.array(
        [*(rotation(theta).T @ gradient), OFFSET * gradient @ rotation(theta)[:, 1]]
    )
    np.testing.assert_allclose(result.active.gradients[0], expected, rtol=1e-12, atol=1e-15)


def test_an_unseen_wall_bounds_the_command_through_the_map() -> None:
    # The scan sees nothing near (returns 3 m away), the map has a wall 0.25 m ahead of p.
    grid = room()
    lidar = LidarSafetyFilter(OFFSET, SAFE, static_map=grid, input_bounds=TURTLEBOT3_INPUT_BOUNDS)
    scan = hnbf.LaserScan(np.full(360, 3.0), -math.pi, 2 * math.pi / 360, 0.12, 3.5)
    near = lidar.filter(scan, (0.22, 0.0), map_pose=(2.65, 2.0, 0.0))
    assert near.status == "optimal"
    assert near.u[0] < 0.01
    assert near.active.leaves == (MAP_LEAF,)
    assert "the least h is the map's" in near.detail
    without = LidarSafetyFilter(OFFSET, SAFE, input_bounds=TURTLEBOT3_INPUT_BOUNDS)
    assert without.filter(scan, (0.22, 0.0)).u[0] == 0.22


def test_filter_at_uses_the_map_pose() -> None:
    lidar = LidarSafetyFilter(OFFSET, SAFE, static_map=room(), input_bounds=TURTLEBOT3_INPUT_BOUNDS)
    lidar.update_scan(np.array([[5.0, 5.0]]), (0.0, 0.0, 0.0), time=0.0)
    far = lidar.filter_at((0.0, 0.0, 0.0), (0.2, 0.0), time=0.1, map_pose=(1.0, 1.5, 0.0))
    near = lidar.filter_at((0.0, 0.0, 0.0), (0.2, 0.0), time=0.1, map_pose=(2.65, 2.0, 0.0))
    assert far.u[0] == 0.2
    assert near.u[0] < 0.01
    assert MAP_LEAF in near.active.leaves


@pytest.mark.parametrize("pose", [None, (math.nan, 1.0, 0.0), (1.0, 1.0, math.inf)])
def test_missing_or_non_finite_map_pose_stops(pose: tuple[float, float, float] | None) -> None:
    lidar = LidarSafetyFilter(OFFSET, SAFE, static_map=room(), input_bounds=TURTLEBOT3_INPUT_BOUNDS)
    result = lidar.filter(np.array([[5.0, 5.0]]), (0.2, 0.0), map_pose=pose)
    assert result.status == "blind"
    assert "no map pose" in result.detail
    np.testing.assert_array_equal(result.u, (0.0, 0.0))
    lidar.update_scan(np.array([[5.0, 5.0]]), (0.0, 0.0, 0.0))
    at = lidar.filter_at((0.0, 0.0, 0.0), (0.2, 0.0), map_pose=pose)
    assert at.status == "blind"
    assert at.u[0] == 0.0
    raising = LidarSafetyFilter(OFFSET, SAFE, static_map=room(), on_blind="raise")
    with pytest.raises(SensorError, match="no map pose"):
        raising.filter(np.array([[5.0, 5.0]]), (0.2, 0.0), map_pose=pose)


def test_bad_maps_and_poses_raise_typed_errors() -> None:
    grid = room()
    free = OccupancyGridBarrier(np.zeros((4, 4)), 0.05, 0.2, unknown="free")
    unbounded = hnbf.SmoothBarrier(lambda x: float(x @ x) - 1.0, lambda x: 2.0 * x, dim=2)
    for leaf, reason in ((free, "unknown='occupied'"), (unbounded, "hessian_bound")):
        with pytest.raises(InvalidParameterError, match=reason):
            LidarSafetyFilter(
                OFFSET, SAFE, static_map=leaf, control_period=0.1,
                input_bounds=TURTLEBOT3_INPUT_BOUNDS,
            )  # fmt: skip
        LidarSafetyFilter(OFFSET, SAFE, static_map=leaf)  # continuous time: accepted
    with pytest.raises(InvalidParameterError, match="metric='squared'"):
        LidarSafetyFilter(
            OFFSET,
            SAFE,
            static_map=OccupancyGridBarrier(np.zeros((4, 4)), 0.05, 0.2, metric="distance"),
        )
    with pytest.raises(InvalidParameterError, match="smooth 2-D leaf"):
        LidarSafetyFilter(OFFSET, SAFE, static_map=hnbf.PointSetBarrier([[0.0, 0.0]], 0.2))
    with pytest.raises(DimensionError, match="dimension 3"):
        LidarSafetyFilter(OFFSET, SAFE, static_map=hnbf.DiskBarrier([0.0, 0.0, 0.0], 0.2))
    plain = LidarSafetyFilter(OFFSET, SAFE)
    with pytest.raises(InvalidParameterError, match="without a static_map"):
        plain.filter(np.array([[1.0, 0.0]]), (0.1, 0.0), map_pose=(0.0, 0.0, 0.0))
    mapped = LidarSafetyFilter(OFFSET, SAFE, static_map=grid)
    with pytest.raises(DimensionError, match="map_pose"):
        mapped.filter(np.array([[1.0, 0.0]]), (0.1, 0.0), map_pose=(0.0, 0.0))
    with pytest.raises(InvalidParameterError, match="filter_batch"):
        mapped.filter_batch([np.array([[1.0, 0.0]])], np.array([[0.1, 0.0]]))


def test_moving_points_join_the_map_row() -> None:
    lidar = LidarSafetyFilter(OFFSET, SAFE, static_map=room(), input_bounds=TURTLEBOT3_INPUT_BOUNDS)
    points = np.array([[0.4, 0.0], [0.0, 2.0]])
    speeds = np.array([[-0.2, 0.0], [0.0, 0.0]])
    result = lidar.filter(points, (0.2, 0.0), speeds, map_pose=(2.5, 2.0, 0.0))
    assert result.active.leaves == ((0,), MAP_LEAF)
    np.testing.assert_allclose(result.active.time_derivatives, [-2 * 0.35 * 0.2, 0.0])
    assert result.u[0] < 0.05


def test_a_map_row_out_of_the_almost_active_set_leaves_the_scans_command_bit_for_bit() -> None:
    # The room's centre is 0.9 m from every wall: h_map ≈ 0.77 m² > h + ε for these scans.
    mapped = LidarSafetyFilter(
        OFFSET, SAFE, static_map=room(), input_bounds=TURTLEBOT3_INPUT_BOUNDS
    )
    plain = LidarSafetyFilter(OFFSET, SAFE, input_bounds=TURTLEBOT3_INPUT_BOUNDS)
    rng = np.random.default_rng(3)
    for _ in range(40):
        ranges = rng.uniform(0.25, 0.6, 360)
        scan = hnbf.LaserScan(ranges, -math.pi, 2 * math.pi / 360, 0.12, 3.5)
        u_nom = (float(rng.uniform(-0.22, 0.22)), float(rng.uniform(-2.8, 2.8)))
        ours = mapped.filter(scan, u_nom, map_pose=(1.0, 1.5, float(rng.uniform(-3, 3))))
        theirs = plain.filter(scan, u_nom)
        np.testing.assert_array_equal(ours.u, theirs.u)
        assert ours.h == theirs.h
        assert ours.status == theirs.status
        assert MAP_LEAF not in ours.active.leaves
