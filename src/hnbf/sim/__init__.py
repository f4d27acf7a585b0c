"""The simulator's physical layer: ground-truth world, LIDAR ray caster and unicycle plant.

Nothing here is seen by the safety filter directly: the filter only receives the
:class:`~hnbf.laser_scan.LaserScan` that :class:`LidarModel` produces, exactly as on
the real robot of Sec. V.
"""

from __future__ import annotations

from hnbf.sim.lidar import LidarModel, cast_rays
from hnbf.sim.plant import compose_pose, integrate_unicycle, relative_pose
from hnbf.sim.world import Circle, Obstacle, Polygon, Segment, World, box_walls

__all__ = [
    "Circle",
    "LidarModel",
    "Obstacle",
    "Polygon",
    "Segment",
    "World",
    "box_walls",
    "cast_rays",
    "compose_pose",
    "integrate_unicycle",
    "relative_pose",
]
