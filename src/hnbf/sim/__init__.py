"""Simulator: ground-truth world, LIDAR ray caster, unicycle plant, scenarios, closed loop.

One robot: :func:`simulate` of a :class:`Scenario`; a fleet: :func:`simulate_multi` of a
:class:`MultiScenario` (``[[robots]]`` tables) under :class:`hnbf.MultiRobotFilter`.

Nothing in the physical layer is seen by the safety filter directly: the filter only
receives the :class:`~hnbf.laser_scan.LaserScan` that :class:`LidarModel` produces and the
odometry pose, exactly as on the real robot of Sec. V.
"""

from __future__ import annotations

from hnbf.sim.controllers import NominalController, WaypointController, saturate_unicycle
from hnbf.sim.lidar import LidarModel, cast_rays
from hnbf.sim.multi import MultiSimulationResult, simulate_multi
from hnbf.sim.multi_scenario import MultiScenario, load_any_scenario, load_multi_scenario
from hnbf.sim.plant import compose_pose, integrate_unicycle, relative_pose
from hnbf.sim.scenario import (
    ControllerConfig,
    FilterConfig,
    LidarConfig,
    RobotConfig,
    Scenario,
    SimConfig,
    load_scenario,
    paper_scenario,
)
from hnbf.sim.simulate import SimulationResult, simulate
from hnbf.sim.world import Circle, Obstacle, Polygon, Segment, World, box_walls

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
