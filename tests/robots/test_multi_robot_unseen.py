"""Unseen is not free for a fleet (issue 21): MultiRobotFilter's scans bound each robot's
translation towards what its scan does not see, as LidarSafetyFilter does."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from hnbf import InvalidParameterError, LaserScan, MultiRobotFilter
from hnbf.apps.sim.lidar import cast_rays
from hnbf.apps.sim.plant import integrate_unicycle
from hnbf.apps.sim.world import Circle, World

BOUNDS = ((-0.22, -2.84), (0.22, 2.84))


def fan(world: World, pose: np.ndarray, fov: float) -> LaserScan:
    """A ``fov``-degree scan centred forward, 1° beams, from ``pose``."""
    count = round(fov) + 1
    first = -math.radians(fov) / 2.0
    angles = first + math.radians(1.0) * np.arange(count)
    ranges = cast_rays(world, pose[:2], angles + pose[2], 3.5)
    return LaserScan(ranges, first, math.radians(1.0), 0.12, 3.5, time=0.0)


@pytest.mark.parametrize("mode", ["centralized", "decentralized"])
def test_a_robot_does_not_reverse_into_what_its_scan_does_not_see(mode: str) -> None:
    states = np.array([[0.0, 0.0, 0.0], [3.0, 0.0, math.pi]])
    nominal = np.array([[-0.2, 0.0], [-0.2, 0.5]])
    empty = World([Circle((10.0, 10.0), 0.1)])
    scans = [fan(empty, state, 240.0) for state in states]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the fans see nothing: "no return at all"
        bound = MultiRobotFilter(2, input_bounds=BOUNDS, mode=mode).filter(
            states, nominal, scans=scans
        )
        ignore = MultiRobotFilter(2, input_bounds=BOUNDS, mode=mode, unseen="ignore").filter(
            states, nominal, scans=scans
        )
    np.testing.assert_allclose(bound.u, [[0.0, 0.0], [0.0, 0.5]], atol=1e-12)  # turning is free
    np.testing.assert_array_equal(ignore.u, nominal)  # the control: straight back


def test_scans_that_see_everything_change_nothing() -> None:
    rng = np.random.default_rng(5)
    states = np.column_stack((rng.uniform(-2, 2, 4), rng.uniform(-2, 2, 4), rng.uniform(-3, 3, 4)))
    nominal = np.column_stack((rng.uniform(-0.22, 0.22, 4), rng.uniform(-2, 2, 4)))
    scans = [
        LaserScan(rng.uniform(0.3, 3.0, 360), 0.0, math.radians(1.0), 0.12, 3.5) for _ in range(4)
    ]
    bound = MultiRobotFilter(4, input_bounds=BOUNDS).filter(states, nominal, scans=scans)
    ignore = MultiRobotFilter(4, input_bounds=BOUNDS, unseen="ignore").filter(
        states, nominal, scans=scans
    )
    assert bound.u.tobytes() == ignore.u.tobytes()


def backing_up(unseen: str) -> bool:
    """Two robots reverse for 3 s (50 Hz, a scan every step) towards posts 0.5 m behind them,
    outside their 240° fans: whether a body (r = 0.105 m) reached a post."""
    posts = World([Circle((-0.6, 0.0), 0.1), Circle((3.6, 0.05), 0.1)])
    states = np.array([[0.0, 0.0, 0.0], [3.0, 0.0, math.pi]])
    fleet = MultiRobotFilter(2, input_bounds=BOUNDS, unseen=unseen)  # type: ignore[arg-type]
    for _ in range(150):
        scans = [fan(posts, state, 240.0) for state in states]
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            u = fleet.filter(states, np.array([[-0.2, 0.1], [-0.2, -0.1]]), scans=scans).u
        states = np.array([integrate_unicycle(s, c, 0.02) for s, c in zip(states, u, strict=True)])
        if any(posts.distance(s[:2]) <= 0.105 for s in states):
            return True
    return False


def test_two_robots_backing_towards_unseen_posts_never_reach_them() -> None:
    assert not backing_up("bound")
    assert backing_up("ignore")  # the control: after 2 s a body touches its post


def test_a_bad_unseen_policy_is_refused() -> None:
    with pytest.raises(InvalidParameterError, match="unseen"):
        MultiRobotFilter(2, unseen="free")  # type: ignore[arg-type]
