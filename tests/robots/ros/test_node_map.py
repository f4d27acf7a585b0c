"""The node's static map without ROS: ~use_map, the map pose (TF or a topic) and its watchdog."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from hnbf import LaserScan, OccupancyGridBarrier
from hnbf.errors import InvalidParameterError
from hnbf.robots.lidar_map import MAP_LEAF
from hnbf.robots.ros import NodeParameters, SafetyNodeCore
from hnbf.robots.ros.messages import (
    map_from_message,
    parameters_from,
    pose_from_map_pose,
)

RESOLUTION = 0.05


def grid_message() -> SimpleNamespace:
    """A 3 m × 3 m nav_msgs/OccupancyGrid (duck-typed): free, with a wall column at x = 2 m."""
    cells = np.zeros((60, 60), dtype=np.int8)
    cells[:, 40:42] = 100
    origin = SimpleNamespace(
        position=SimpleNamespace(x=0.0, y=0.0, z=0.0),
        orientation=SimpleNamespace(x=0.0, y=0.0, z=0.0, w=1.0),
    )
    info = SimpleNamespace(resolution=RESOLUTION, width=60, height=60, origin=origin)
    return SimpleNamespace(info=info, data=cells.reshape(-1).tolist())


def pose_message(x: float, y: float, yaw: float) -> SimpleNamespace:
    """A geometry_msgs/PoseWithCovarianceStamped (duck-typed)."""
    orientation = SimpleNamespace(x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2))
    pose = SimpleNamespace(position=SimpleNamespace(x=x, y=y, z=0.0), orientation=orientation)
    return SimpleNamespace(pose=SimpleNamespace(pose=pose))


def open_scan(time: float) -> LaserScan:
    """A 360° scan whose nearest return is 3 m away."""
    return LaserScan(np.full(360, 3.0), -math.pi, 2 * math.pi / 360, 0.05, 5.0, time=time)


def mapped_core(**overrides: object) -> SafetyNodeCore:
    parameters = NodeParameters(use_map=True, **overrides)  # type: ignore[arg-type]
    core = SafetyNodeCore(parameters)
    core.on_map(map_from_message(grid_message(), parameters), now=0.0)
    return core


def test_use_map_keeps_the_sampled_default_period() -> None:
    assert NodeParameters(use_map=True).control_period == pytest.approx(0.02)
    assert NodeParameters().control_period == pytest.approx(0.02)
    assert NodeParameters(use_map=True, control_period=0.0).control_period == 0.0
    read = parameters_from(lambda name, default: True if name == "use_map" else default)
    assert read.use_map
    assert read.control_period == pytest.approx(0.02)
    sampled = mapped_core()  # the map row is a sampled row of the node's filter
    assert sampled.lidar.timing is not None
    assert sampled.lidar.static_map is not None
    with pytest.raises(InvalidParameterError, match="~use_map: got 'yes', expected true or false"):
        parameters_from(lambda name, default: "yes" if name == "use_map" else default)
    with pytest.raises(InvalidParameterError, match="map_pose_source: got 'amcl'"):
        NodeParameters(use_map=True, map_pose_source="amcl")  # type: ignore[arg-type]
    with pytest.raises(InvalidParameterError, match="max_map_pose_age"):
        NodeParameters(max_map_pose_age=0.0)
    with pytest.raises(InvalidParameterError, match="without use_map"):
        SafetyNodeCore().on_map(map_from_message(grid_message(), NodeParameters()), now=0.0)


def test_a_map_without_a_pose_or_with_a_stale_one_stops() -> None:
    core = mapped_core()
    assert core.has_map
    core.on_nominal((0.2, 0.0), now=0.0)
    command = core.on_scan(open_scan(0.0), now=0.01)
    assert command is not None
    assert command.status == "stale"
    assert command.is_zero
    assert "no map pose yet" in command.detail
    core.on_map_pose(pose_from_map_pose(pose_message(1.0, 1.5, 0.0)), now=0.02)
    core.on_nominal((0.2, 0.0), now=0.03)
    fresh = core.on_scan(open_scan(0.1), now=0.1)
    assert fresh is not None
    assert fresh.status == "optimal"
    assert (fresh.v, fresh.omega) == (0.2, 0.0)
    core.on_nominal((0.2, 0.0), now=0.6)
    late = core.on_scan(open_scan(0.2), now=0.6)  # the pose is 0.58 s old > 0.5 s
    assert late is not None
    assert late.status == "stale"
    assert late.is_zero
    assert "stale map pose" in late.detail


def test_the_map_row_binds_at_the_wall_and_odometry_carries_the_pose() -> None:
    core = mapped_core()
    core.on_odometry((5.0, 5.0, 0.0), now=0.0)  # odometry's own frame, anywhere
    core.on_map_pose((1.5, 1.5, 0.0), now=0.0)  # p at 1.55 m: 0.45 m from the wall
    core.on_nominal((0.2, 0.0), now=0.0)
    far = core.on_scan(open_scan(0.0), now=0.01)
    assert far is not None
    assert (far.v, far.status) == (0.2, "optimal")
    # Odometry moves 0.3 m ahead: the map pose is (1.8, 1.5), p 0.15 m from the wall.
    core.on_odometry((5.3, 5.0, 0.0), now=0.05)
    core.on_nominal((0.2, 0.0), now=0.05)
    near = core.tick(0.06)
    assert near is not None
    assert near.result is not None
    assert MAP_LEAF in near.result.active.leaves
    assert near.v < 0.0  # inside d of the map's wall: it backs off
    assert near.status == "recovering"
    signed = 2.0 - (1.8 + 0.05)
    assert near.h == pytest.approx(signed * signed - 0.2**2, abs=2e-3)


def test_tf_lookup_feeds_the_map_pose() -> None:
    core = mapped_core()
    asked: list[tuple[str, str]] = []

    def lookup(base: str, frame: str) -> tuple[float, float, float] | None:
        asked.append((base, frame))
        return (1.0, 1.5, 0.0) if len(asked) > 1 else None

    core.on_nominal((0.2, 0.0), now=0.0)
    core.look_up_map_pose(lookup, "base_footprint", now=0.0)  # not known yet
    first = core.on_scan(open_scan(0.0), now=0.01)
    assert first is not None
    assert first.status == "stale"
    core.look_up_map_pose(lookup, "base_footprint", now=0.02)
    second = core.on_scan(open_scan(0.1), now=0.1)
    assert second is not None
    assert second.status == "optimal"
    assert asked == [("map", "base_footprint")] * 2
    plain = SafetyNodeCore(NodeParameters(use_map=True, map_pose_source="topic"))
    plain.look_up_map_pose(lookup, "base_footprint", now=0.0)  # no map: nothing asked
    assert len(asked) == 2


def test_map_messages_convert() -> None:
    parameters = NodeParameters(use_map=True)
    grid = map_from_message(grid_message(), parameters)
    assert isinstance(grid, OccupancyGridBarrier)
    assert grid.distance == parameters.safe_distance
    assert pose_from_map_pose(pose_message(1.0, 2.0, 0.5)) == pytest.approx((1.0, 2.0, 0.5))
    with pytest.raises(InvalidParameterError, match="map pose: got a str"):
        pose_from_map_pose("not a pose")
    with pytest.raises(InvalidParameterError, match="map pose"):
        mapped_core().on_map_pose((math.nan, 0.0, 0.0), now=0.0)


def test_a_use_map_node_before_its_first_map_says_it_filters_with_the_scan_alone() -> None:
    """use_map names a premise (a map of what the scan cannot see): until the map arrives the
    command is the scan's alone, as without use_map, and its detail says so; after the map
    arrives the note is gone."""
    plain = SafetyNodeCore(NodeParameters())
    waiting = SafetyNodeCore(NodeParameters(use_map=True))
    assert not waiting.has_map
    for core in (plain, waiting):
        core.on_nominal((0.2, 0.0), now=0.0)
    expected = plain.on_scan(open_scan(0.0), now=0.01)
    command = waiting.on_scan(open_scan(0.0), now=0.01)
    assert command is not None
    assert expected is not None
    assert (command.v, command.omega, command.status) == (
        expected.v,
        expected.omega,
        expected.status,
    )
    assert "no map received yet" in command.detail
    assert "no map received yet" not in expected.detail
    waiting.on_map(map_from_message(grid_message(), waiting.parameters), now=0.02)
    waiting.on_map_pose(pose_from_map_pose(pose_message(0.3, 0.5, 0.0)), now=0.02)
    waiting.on_nominal((0.2, 0.0), now=0.03)
    after = waiting.on_scan(open_scan(0.05), now=0.05)
    assert after is not None
    assert "no map received yet" not in after.detail
