"""The simulator's ``[filter] map``: a static map of the world beside a short-range LIDAR."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from hnbf.apps.sim.multi_scenario import MultiScenario
from hnbf.apps.sim.scenario import Scenario, load_scenario, read_toml
from hnbf.apps.sim.simulate import SimulationResult, build_filter, build_map, simulate
from hnbf.core.barriers.grid import ERROR_BOUND
from hnbf.errors import ScenarioError, SensorWarning

ROOT = Path(__file__).resolve().parents[3]
SHORT_RANGE = ROOT / "examples" / "scenarios" / "short_range_map.toml"


def point_clearance(result: SimulationResult) -> np.ndarray:
    """dist(p, obstacles) at every step, p = s + l (cos θ, sin θ) [m]."""
    theta = result.states[:, 2]
    offset = result.scenario.robot.nid_offset
    p = result.states[:, :2] + offset * np.column_stack((np.cos(theta), np.sin(theta)))
    return result.scenario.world().distances(p)


def run(scenario: Scenario) -> SimulationResult:
    # Every beam of a 0.2 m LIDAR in open space is +inf: a scan without any return.
    with pytest.warns(SensorWarning, match="no return at all"):
        return simulate(scenario)


def test_the_map_keeps_the_clearance_an_unseen_wall_takes() -> None:
    mapped = load_scenario(SHORT_RANGE)
    config = mapped.filter
    assert config.map
    bound = config.safe_distance - ERROR_BOUND * config.map_resolution
    blind = mapped.replace(filter=dataclasses.replace(config, map=False))
    with_map, without = run(mapped), run(blind)
    assert not with_map.collided
    assert point_clearance(with_map).min() >= bound
    assert min(with_map.h) >= 0.0
    assert not any(status == "recovering" for status in with_map.statuses)
    # What the map adds: the scan alone sees the wall too late.
    assert point_clearance(without).min() < bound
    assert min(without.h) < 0.0


def test_the_continuous_time_map_is_free_outside_and_keeps_the_clearance() -> None:
    data = read_toml(SHORT_RANGE)
    scenario = Scenario.from_dict({**data, "filter": {**data["filter"], "control_period": "none"}})
    assert scenario.control_period is None
    grid = build_map(scenario)
    assert grid is not None
    assert grid.unknown == "free"  # the simulator knows its whole world
    result = run(scenario)
    assert not result.collided
    bound = scenario.filter.safe_distance - ERROR_BOUND * scenario.filter.map_resolution
    assert point_clearance(result).min() >= bound


def test_build_map_covers_the_static_world() -> None:
    scenario = load_scenario(SHORT_RANGE)
    grid = build_map(scenario)
    assert grid is not None
    assert grid.resolution == scenario.filter.map_resolution
    assert scenario.control_period is not None  # the default: sampled data
    assert grid.unknown == "occupied"  # the sampled map row's curvature bound needs it
    assert grid.value([1.55, 0.5]) < 0.0  # inside the wall
    assert grid.value([0.3, 0.5]) > 0.0
    assert (
        build_map(scenario.replace(filter=dataclasses.replace(scenario.filter, map=False))) is None
    )
    assert build_filter(scenario).filter_at is not None


def test_map_keys_are_checked() -> None:
    data = read_toml(SHORT_RANGE)
    with pytest.raises(
        ScenarioError, match=r"filter\.map: got 'yes' \(str\), expected true or false"
    ):
        Scenario.from_dict({**data, "filter": {**data["filter"], "map": "yes"}})
    with pytest.raises(ScenarioError, match=r"filter\.map_resolution"):
        Scenario.from_dict({**data, "filter": {**data["filter"], "map_resolution": 0.0}})
    again = Scenario.from_dict(load_scenario(SHORT_RANGE).to_dict())
    assert again.filter.map
    assert again.filter.map_resolution == 0.05
    multi = {
        "controller": {}, "filter": {"map": True, "control_period": "none"},
        "robots": [{"start": [0.0, 0.0, 0.0], "waypoints": [[1.0, 0.0]]}],
    }  # fmt: skip
    with pytest.raises(ScenarioError, match=r"filter\.map: got true in a multi-robot file"):
        MultiScenario.from_dict(multi)
