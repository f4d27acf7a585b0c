"""Simulator: ground-truth world, LIDAR ray caster, unicycle plant, scenarios, closed loop.

One robot: :func:`simulate` of a :class:`Scenario`; a fleet: :func:`simulate_multi` of a
:class:`MultiScenario` (``[[robots]]`` tables) under :class:`hnbf.MultiRobotFilter`.

Nothing in the physical layer is seen by the safety filter directly: the filter only
receives the :class:`~hnbf.robots.laser_scan.LaserScan` that :class:`LidarModel` produces and the
odometry pose, exactly as on the real robot of Sec. V.
"""

from __future__ import annotations

from hnbf.apps.sim.controllers import NominalController, WaypointController, saturate_unicycle
from hnbf.apps.sim.lidar import LidarModel, cast_rays
from hnbf.apps.sim.multi import MultiSimulationResult, simulate_multi
from hnbf.apps.sim.multi_scenario import MultiScenario, load_any_scenario, load_multi_scenario
from hnbf.apps.sim.plant import compose_pose, integrate_unicycle, relative_pose
from hnbf.apps.sim.scenario import (
    ControllerConfig,
    FilterConfig,
    LidarConfig,
    RobotConfig,
    Scenario,
    SimConfig,
    load_scenario,
    paper_scenario,
)
from hnbf.apps.sim.simulate import SimulationResult, simulate
from hnbf.apps.sim.world import Circle, Obstacle, Polygon, Segment, World, box_walls

__all__ = [
    "Circle",
    "ControllerConfig",
    "FilterConfig",
    "LidarConfig",
    "LidarModel",
    "MultiScenario",
    "MultiSimulationResult",
    "NominalController",
    "Obstacle",
    "Polygon",
    "RobotConfig",
    "Scenario",
    "Segment",
    "SimConfig",
    "SimulationResult",
    "WaypointController",
    "World",
    "box_walls",
    "cast_rays",
    "compose_pose",
    "integrate_unicycle",
    "load_any_scenario",
    "load_multi_scenario",
    "load_scenario",
    "paper_scenario",
    "relative_pose",
    "saturate_unicycle",
    "simulate",
    "simulate_multi",
]
