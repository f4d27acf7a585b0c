"""The node estimates point velocities from consecutive scans by default (issue 21)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hnbf import InvalidParameterError, LaserScan
from hnbf.apps.sim.lidar import cast_rays
from hnbf.apps.sim.world import Circle, World
from hnbf.robots.ros.core import NodeParameters, SafetyNodeCore
from hnbf.robots.ros.messages import parameters_from

ANGLES = np.arange(360) * math.radians(1.0)


def disk_scan(x: float, time: float) -> LaserScan:
    """A 360° scan of a 0.15 m disk centred at (x, 0), from the origin."""
    ranges = cast_rays(World([Circle((x, 0.0), 0.15)]), (0.0, 0.0), ANGLES, 3.5)
    return LaserScan(ranges, 0.0, math.radians(1.0), 0.12, 3.5, time=time)


@pytest.mark.filterwarnings("ignore:a scan has no return at all")
def test_a_disk_walking_at_a_waiting_robot_makes_the_default_node_back_away() -> None:
    commands = {}
    for velocities in ("estimated", "none"):
        core = SafetyNodeCore(NodeParameters(velocities=velocities))  # type: ignore[arg-type]
        core.on_odometry((0.0, 0.0, 0.0), now=0.0)
        for k in range(4):  # the disk walks at 0.2 m/s towards the robot, 5 Hz scans
            now = 0.2 * k
            core.on_odometry((0.0, 0.0, 0.0), now=now)
            core.on_nominal((0.0, 0.0), now=now)
            command = core.on_scan(disk_scan(0.6 - 0.2 * now, now), now=now + 0.01)
        assert command is not None
        commands[velocities] = command
    assert commands["none"].v == 0.0  # the static world: nothing to do at rest
    assert commands["estimated"].v < -0.01  # it sees the disk coming and backs away


def test_the_velocities_parameter_is_checked() -> None:
    with pytest.raises(InvalidParameterError, match="velocities"):
        NodeParameters(velocities="guess")  # type: ignore[arg-type]
    parameters = parameters_from(lambda name, default: "none" if name == "velocities" else default)
    assert parameters.velocities == "none"
    assert NodeParameters().velocities == "estimated"
