"""Moving obstacles in the simulator (issue 14): TOML keys, scans, collisions, velocities."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from hnbf.apps.sim.lidar import LidarModel
from hnbf.apps.sim.scenario import Scenario, SimConfig, load_scenario
from hnbf.apps.sim.simulate import point_velocities, simulate
from hnbf.apps.sim.world import Circle, Motion, Polygon
from hnbf.errors import ScenarioError

ROOT = Path(__file__).resolve().parents[3]
EXAMPLE = ROOT / "examples" / "scenarios" / "moving_crossing.toml"

BASE = """\
[robot]
start = [0.0, 0.0, 0.0]

[controller]
waypoints = [[1.0, 0.0]]
"""


def _load(tmp_path: Path, text: str) -> Scenario:
    file = tmp_path / "moving.toml"
    file.write_text(BASE + text, encoding="utf-8")
    return load_scenario(file)


def test_velocity_and_path_obstacles_parse_and_round_trip(tmp_path: Path) -> None:
    scenario = _load(
        tmp_path,
        """
[filter]
use_velocities = false

[[obstacles]]
kind = "circle"
center = [1.0, -1.0]
radius = 0.1
velocity = [0.0, 0.1]

[[obstacles]]
kind = "polygon"
vertices = [[2.0, 0.0], [2.2, 0.0], [2.2, 0.2], [2.0, 0.2]]
path = [[2.0, 1.0], [3.0, 1.0]]
speed = 0.5

[[obstacles]]
kind = "segment"
points = [[-1.0, 1.0], [1.0, 1.0]]
""",
    )
    assert len(scenario.obstacles) == 1
    assert len(scenario.moving) == 2
    disk, box = scenario.moving
    assert disk.constant_velocity == (0.0, 0.1)
    assert box.waypoints == ((2.0, 1.0), (3.0, 1.0))
    assert box.speed == 0.5
    assert scenario.filter.use_velocities is False
    assert not scenario.uses_velocities
    moved = disk.at(2.0)
    assert isinstance(moved, Circle)
    assert moved.center == pytest.approx((1.0, -0.8))
    # The box's vertex mean starts at path[0] and is at path[1] after 1 m / 0.5 m/s = 2 s.
    assert np.mean(np.asarray(box.at(2.0).vertices), axis=0) == pytest.approx((3.0, 1.0))
    again = Scenario.from_dict(scenario.to_dict())
    assert again == scenario


def test_use_velocities_defaults_to_the_estimate_a_robot_has(tmp_path: Path) -> None:
    static = _load(tmp_path, '[[obstacles]]\nkind = "circle"\ncenter = [1.0, 1.0]\nradius = 0.1\n')
    assert static.filter.use_velocities is None
    assert static.uses_velocities == "estimated"  # issue 21: as the node's ~velocities
    assert "use_velocities" not in static.to_dict()["filter"]
    moving = _load(
        tmp_path,
        '[[obstacles]]\nkind = "circle"\ncenter = [1.0, 1.0]\nradius = 0.1\nvelocity = [0.1, 0]\n',
    )
    assert moving.uses_velocities == "estimated"


@pytest.mark.parametrize(
    ("table", "key", "message"),
    [
        ('kind = "segment"\npoints = [[0, 1], [1, 1]]\nvelocity = [0, 1]', "velocity", "segment"),
        (
            'kind = "circle"\ncenter = [1, 1]\nradius = 0.1\nvelocity = [0, 1]\n'
            "path = [[0, 1], [1, 1]]\nspeed = 1",
            "path",
            "both",
        ),
        ('kind = "circle"\ncenter = [1, 1]\nradius = 0.1\nspeed = 1', "speed", "without path"),
        (
            'kind = "circle"\ncenter = [1, 1]\nradius = 0.1\nvelocity = [0, 1]\nspeed = 1',
            "speed",
            "only with path",
        ),
        (
            'kind = "circle"\ncenter = [1, 1]\nradius = 0.1\npath = [[0, 1], [1, 1]]',
            "speed",
            "missing required key",
        ),
        (
            'kind = "circle"\ncenter = [1, 1]\nradius = 0.1\npath = [[0, 1], [1, 1]]\nspeed = 0',
            "speed",
            "positive",
        ),
        (
            'kind = "circle"\ncenter = [1, 1]\nradius = 0.1\npath = [[0, 1], [0, 1]]\nspeed = 1',
            "path",
            "twice in a row",
        ),
        ('kind = "circle"\ncenter = [1, 1]\nradius = 0.1\npath = [[0, 1]]\nspeed = 1', "path", "2"),
        ('kind = "circle"\ncenter = [1, 1]\nradius = 0.1\nvelocity = "fast"', "velocity", "str"),
        ('kind = "circle"\ncenter = [1, 1]\nradius = 0.1\nvelocity = [0, nan]', "velocity", "nan"),
    ],
)
def test_motion_errors_name_the_file_and_key(
    tmp_path: Path, table: str, key: str, message: str
) -> None:
    with pytest.raises(ScenarioError) as caught:
        _load(tmp_path, f"[[obstacles]]\n{table}\n")
    text = str(caught.value)
    assert "moving.toml" in text
    assert f"obstacles[0].{key}" in text
    assert message in text


def test_use_velocities_must_be_a_boolean_or_estimated(tmp_path: Path) -> None:
    with pytest.raises(
        ScenarioError, match=r'moving\.toml: filter\.use_velocities: .*true .*false .*"estimated"'
    ):
        _load(tmp_path, '[filter]\nuse_velocities = "yes"\n')


def test_the_lidar_sees_the_obstacle_where_it_is_at_scan_time() -> None:
    scenario = Scenario.from_dict(
        {
            "robot": {"start": [0.0, 0.0, 0.0]},
            "controller": {"waypoints": [[1.0, 0.0]]},
            "obstacles": [
                {"kind": "circle", "center": [1.0, 0.0], "radius": 0.1, "velocity": [0.5, 0.0]}
            ],
        }
    )
    lidar = LidarModel(beams=4, range_max=5.0)
    ahead = lidar.scan(scenario.world_at(0.0), (0.0, 0.0, 0.0)).ranges[0]
    later = lidar.scan(scenario.world_at(2.0), (0.0, 0.0, 0.0)).ranges[0]
    assert ahead == pytest.approx(0.9)
    assert later == pytest.approx(1.9)


def test_point_velocities_are_those_of_the_hit_shape_in_the_robot_frame() -> None:
    motion = Motion(Circle((0.0, 1.0), 0.2), velocity=(0.3, 0.0))
    wall = Polygon([[-1.0, -1.2], [1.0, -1.2], [1.0, -1.0], [-1.0, -1.0]])
    # Robot at the origin facing +y: the disk ahead is at robot-frame (0.8, 0), the wall
    # behind at (−1, 0). The world velocity (0.3, 0) is (0, −0.3) in the robot frame.
    points = np.array([[0.8, 0.0], [-1.0, 0.0]])
    speeds = point_velocities(points, (0.0, 0.0, math.pi / 2), (wall,), (motion,), 0.0)
    assert speeds == pytest.approx(np.array([[0.0, -0.3], [0.0, 0.0]]))


def test_collision_is_checked_against_the_moving_shape() -> None:
    # The robot stands still; a disk 0.5 m away comes at it at 0.5 m/s. Its clearance is
    # 0.5 − 0.1 − 0.105 − 0.5 t, so it collides just after t = 0.59 s.
    scenario = Scenario.from_dict(
        {
            "robot": {"start": [0.0, 0.0, 0.0]},
            "controller": {"waypoints": [[1.0, 0.0]]},
            "sim": {"duration": 2.0},
            "obstacles": [
                {"kind": "circle", "center": [0.5, 0.0], "radius": 0.1, "velocity": [-0.5, 0.0]}
            ],
        }
    )
    result = simulate(scenario, nominal_only=True, controller=lambda state, t: (0.0, 0.0))
    assert result.collided
    assert result.collision_time == pytest.approx(0.6, abs=0.011)
    expected = 0.5 - 0.1 - 0.105 - 0.5 * result.times
    assert result.clearance == pytest.approx(expected, abs=1e-9)


def test_example_true_velocities_keep_h_while_the_static_treatment_does_not() -> None:
    scenario = load_scenario(EXAMPLE)
    assert scenario.moving
    assert scenario.uses_velocities
    sampled = scenario.replace(sim=SimConfig(duration=12.0))
    assert sampled.control_period == sampled.sim.dt  # the default: T = dt
    # The two treatments compared with the paper's continuous-time filter (control_period =
    # "none"); the sampled-data rows of the default add a margin to both.
    short = sampled.replace(filter=replace(sampled.filter, control_period=0.0))
    assert short.control_period is None
    with_velocities = simulate(short)
    static = simulate(short, use_velocities=False)
    assert not with_velocities.collided
    assert with_velocities.min_h >= 0.0
    assert with_velocities.jump_violations == 0
    # Measured: the static treatment sees the disk where it was at the last scan, lets the
    # robot closer (min h < 0) and has inadmissible jumps.
    assert static.collided or static.min_h < with_velocities.min_h
    assert static.min_h < 0.0
    assert static.jump_violations > 0
    assert static.min_clearance < with_velocities.min_clearance
    held = simulate(sampled)  # true velocities and T = dt: h ≥ 0 still
    assert not held.collided
    assert held.min_h >= 0.0


def test_the_trace_draws_a_moving_obstacle_at_the_end_with_its_path(tmp_path: Path) -> None:
    from hnbf.apps.plotting import as_trace, plot_trajectory

    scenario = load_scenario(EXAMPLE).replace(sim=SimConfig(duration=1.0))
    result = simulate(scenario, nominal_only=True)
    trace = as_trace(result)
    (track,) = trace.obstacle_paths
    assert track.shape == (result.steps, 2)
    assert track[0] == pytest.approx((1.5, -0.7))
    assert track[-1] == pytest.approx((1.5, -0.7 + 0.1 * result.final_time))
    end = trace.obstacles[-1]
    assert isinstance(end, Circle)
    assert end.center == pytest.approx(tuple(track[-1]))
    assert plot_trajectory(result, tmp_path / "trajectory.png") is not None
    assert (tmp_path / "trajectory.png").stat().st_size > 0
