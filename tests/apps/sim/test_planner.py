"""The grid planner and the planning nominal controller ([controller] type = "planner")."""

from __future__ import annotations

import itertools
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from hnbf.apps.sim.controllers import PlannerController, WaypointController
from hnbf.apps.sim.planner import GridMap, plan_path, segment_clearance
from hnbf.apps.sim.scenario import Scenario, load_scenario
from hnbf.apps.sim.simulate import build_controller, simulate
from hnbf.apps.sim.world import Circle, Polygon, World, box_walls
from hnbf.errors import InvalidParameterError, ScenarioError

ROOT = Path(__file__).resolve().parents[3]
# A wall between start and goal: the straight line is blocked.
WALL = World((Polygon([(0.9, -1.0), (1.1, -1.0), (1.1, 1.0), (0.9, 1.0)]),))


def test_a_clear_line_is_the_path() -> None:
    world = World((Circle((5.0, 5.0), 0.1),))
    path = plan_path(world, (0.0, 0.0), (2.0, 0.0), clearance=0.2)
    assert path is not None
    np.testing.assert_array_equal(path, [[0.0, 0.0], [2.0, 0.0]])


def test_the_path_goes_around_a_wall_with_its_clearance() -> None:
    path = plan_path(WALL, (0.0, 0.0), (2.0, 0.0), clearance=0.25, cell=0.05)
    assert path is not None
    np.testing.assert_array_equal(path[0], [0.0, 0.0])
    np.testing.assert_array_equal(path[-1], [2.0, 0.0])
    # around an end of the wall, in a few straight legs, every leg clear by the clearance
    assert 3 <= path.shape[0] <= 6
    assert np.max(np.abs(path[:, 1])) > 1.0
    for a, b in itertools.pairwise(path):
        assert segment_clearance(WALL, a, b, 0.01) >= 0.25 - 1e-9


def test_no_path_when_the_goal_is_walled_in() -> None:
    world = World(box_walls(2.5, -0.5, 3.5, 0.5))
    assert plan_path(world, (0.0, 0.0), (3.0, 0.0), clearance=0.1) is None


def test_grid_lower_bound_never_exceeds_the_clearance() -> None:
    grid = GridMap(WALL, [(0.0, 0.0), (2.0, 0.0)], cell=0.05)
    points = np.random.default_rng(1).uniform(-1.0, 2.0, size=(500, 2))
    assert np.all(grid.lower_bound(points) <= WALL.distances(points) + 1e-12)


def test_planner_controller_tracks_vertices_and_counts_goals() -> None:
    controller = PlannerController(
        [(2.0, 0.0)], WALL, (0.0, 0.0, 0.0), safe_distance=0.2, robot_radius=0.1
    )
    assert isinstance(controller, WaypointController)
    assert controller.waypoints.shape[0] > 1  # the path's vertices
    np.testing.assert_array_equal(controller.goals, [[2.0, 0.0]])
    assert controller.clearances == [pytest.approx(0.25)]
    assert controller.goals_reached == 0
    with pytest.raises(InvalidParameterError, match="goals: got no points"):
        PlannerController(
            np.zeros((0, 2)), WALL, (0.0, 0.0, 0.0), safe_distance=0.2, robot_radius=0.1
        )


def test_u_trap_the_planner_reaches_the_goal_the_straight_line_stalls() -> None:
    scenario = load_scenario(ROOT / "examples" / "scenarios" / "u_trap.toml")
    short = scenario.replace(sim=replace(scenario.sim, duration=25.0))
    straight = simulate(short)
    planned = simulate(short.replace(controller=replace(short.controller, type="planner")))
    assert straight.stalled
    assert straight.waypoints_reached == 0
    assert not planned.stalled
    assert not planned.collided
    assert planned.waypoints_reached == planned.waypoints_total == 1
    assert planned.waypoint_times  # the goal's time, not the path vertices'
    assert len(planned.waypoint_times) == 1


def test_toml_type_key() -> None:
    data = load_scenario(ROOT / "examples" / "scenarios" / "u_trap.toml").to_dict()
    assert "type" not in data["controller"]  # the default is not written
    data["controller"]["type"] = "planner"
    scenario = Scenario.from_dict(data, source="trap.toml")
    assert scenario.controller.type == "planner"
    assert isinstance(build_controller(scenario), PlannerController)
    assert Scenario.from_dict(scenario.to_dict()).controller.type == "planner"
    data["controller"]["type"] = "astar"
    with pytest.raises(ScenarioError, match=r"trap.toml: controller.type: got 'astar'"):
        Scenario.from_dict(data, source="trap.toml")
    data["controller"].update(type="planner", loop=True)
    with pytest.raises(ScenarioError, match=r"controller.loop: got true with type"):
        Scenario.from_dict(data, source="trap.toml")
