"""Moving obstacles in multi-robot scenarios: the file, the CLI run, the record, the errors."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from hnbf.apps.cli import EXIT_BAD_INPUT, main
from hnbf.apps.plotting import Trace
from hnbf.apps.sim.multi import MOVING_TREATMENT, MULTI_MOVING_KEYS, simulate_multi
from hnbf.apps.sim.multi_scenario import MultiScenario, load_multi_scenario, to_toml
from hnbf.apps.sim.world import Circle, Motion
from hnbf.errors import ScenarioError

pytest.importorskip("hnbf.robots.multi_robot")

ROOT = Path(__file__).resolve().parents[3]
EXAMPLE = ROOT / "examples" / "scenarios" / "multi" / "moving_crossing.toml"

FLEET = """\
[fleet]
max_speed = 0.22
max_turn_rate = 2.84

[[robots]]
start = [0.0, 0.0, 0.0]
waypoints = [[3.0, 0.0]]

[[robots]]
start = [0.0, 2.0, 0.0]
waypoints = [[3.0, 2.0]]

[[obstacles]]
{obstacle}
"""

RAMMING = 'kind = "circle"\ncenter = [1.0, 0.0]\nradius = 0.2\nvelocity = [-1.0, 0.0]'


def write(tmp_path: Path, text: str, name: str = "fleet.toml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def test_the_example_parses_with_its_moving_disk(tmp_path: Path) -> None:
    scenario = load_multi_scenario(EXAMPLE)
    assert scenario.n_robots == 2
    assert scenario.obstacles == ()
    (disk,) = scenario.moving
    assert disk == Motion(Circle((0.0, -1.5), 0.2), waypoints=[[0.0, -1.5], [0.0, 1.5]], speed=0.1)
    assert all(robot.moving == scenario.moving for robot in scenario.robots)
    # the world at t holds the disk where it is then: 0.1 m/s up from (0, -1.5)
    (shape,) = scenario.world_at(5.0).obstacles
    assert isinstance(shape, Circle)
    assert shape.center == pytest.approx((0.0, -1.0))
    again = load_multi_scenario(write(tmp_path, to_toml(scenario.to_dict()), "again.toml"))
    assert again.robots == scenario.robots


def test_the_example_runs_from_the_cli_without_a_collision(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "mv"
    assert main(["simulate", str(EXAMPLE), "--out", str(out)]) == 0
    assert "collisions: 0 with obstacles, 0 between robots" in capsys.readouterr().out
    summary = json.loads((out / "summary.json").read_text())
    total = summary["total"]
    assert total["collisions_obstacle"] == total["collisions_robot"] == 0
    assert total["waypoints_reached"] == total["waypoints_total"] == 2
    assert total["moving_obstacles"] == "estimated velocities" != MOVING_TREATMENT
    assert not any(robot["collided_obstacle"] for robot in summary["per_robot"])
    (disk,) = summary["moving"]
    assert tuple(disk) == MULTI_MOVING_KEYS
    assert (disk["kind"], disk["robots_hit"]) == ("circle", [])
    assert disk["start"] == pytest.approx([0.0, -1.5])
    # the last recorded position is the disk's at the final time, up from y = -1.5 at 0.1 m/s
    (motion,) = load_multi_scenario(EXAMPLE).moving
    end = motion.reference + motion.offset(total["final_time"])
    assert disk["end"] == pytest.approx(end.tolist())
    assert disk["min_clearance"] > 0.0
    assert disk["min_clearance"] == pytest.approx(total["min_clearance"])
    assert (out / "trajectory.png").stat().st_size > 5000


def test_the_record_follows_the_disk_and_the_scans_see_it_where_it_is() -> None:
    scenario = load_multi_scenario(EXAMPLE).with_duration(9.0)
    result = simulate_multi(scenario, record_scans=True)
    (motion,) = scenario.moving
    expected = np.array([motion.reference + motion.offset(float(t)) for t in result.times])
    assert result.obstacle_positions.shape == (result.steps, 1, 2)
    assert result.obstacle_positions[:, 0] == pytest.approx(expected)
    assert result.moving_clearance.shape == (result.steps, 2, 1)
    assert result.clearance == pytest.approx(result.moving_clearance[:, :, 0])
    # robot 0's scan at 8 s hits the disk where it is at 8 s, not where it started
    assert result.scan_points is not None
    k = int(np.argmin(np.abs(result.switch_times[0] - 8.0)))
    disk = motion.at(float(result.switch_times[0][k]))
    assert isinstance(disk, Circle)
    points = result.scan_points[0][k]
    gaps = np.abs(np.hypot(*(points - disk.center).T) - disk.radius)
    assert points.shape[0] > 0
    assert gaps.max() < 1e-5  # float32-rounded points
    # the figures draw the disk at the end, with its track
    trace = Trace.from_multi(result)[0]
    (track,) = trace.obstacle_paths
    assert track == pytest.approx(expected)
    assert trace.obstacles == (motion.at(result.final_time),)


def test_the_decentralized_fleet_crosses_safely_too() -> None:
    scenario = replace(load_multi_scenario(EXAMPLE), mode="decentralized")
    result = simulate_multi(scenario)
    assert not result.any_collision
    assert result.moving_clearance.min() > 0.0
    assert result.summary()["total"]["waypoints_reached"] == 2


def test_a_collision_with_a_moving_obstacle_counts_as_an_obstacle_collision(
    tmp_path: Path,
) -> None:
    # A disk at 1 m/s runs robot 0 down: it can back off at 0.22 m/s only.
    scenario = load_multi_scenario(write(tmp_path, FLEET.format(obstacle=RAMMING)))
    result = simulate_multi(scenario.with_duration(3.0))
    assert result.collision_obstacle[0] >= 0
    assert result.collision_obstacle[1] == -1
    step = int(result.collision_obstacle[0])
    assert result.moving_clearance[step, 0, 0] < 0.0 <= result.moving_clearance[step - 1, 0, 0]
    summary = result.summary()
    assert summary["total"]["collisions_obstacle"] == 1
    assert summary["per_robot"][0]["collided_obstacle"]
    assert summary["moving"][0]["robots_hit"] == [0]


@pytest.mark.parametrize(
    ("obstacle", "key", "message"),
    [
        (RAMMING + "\nvelocty = [0.0, 0.1]", "obstacles[0].velocty", "unknown key"),
        (
            'kind = "circle"\ncenter = [1.0, 0.0]\nradius = 0.2\nspeed = 0.1',
            "obstacles[0].speed",
            "got speed without path",
        ),
        (
            'kind = "segment"\npoints = [[1.0, 0.0], [1.0, 1.0]]\nvelocity = [0.1, 0.0]',
            "obstacles[0].velocity",
            "got a moving segment",
        ),
        (
            'kind = "circle"\ncenter = [1.0, 0.0]\nradius = 0.2\npath = [[1.0, 0.0]]\nspeed = 1',
            "obstacles[0].path",
            "got 1 points, expected at least 2",
        ),
        (RAMMING.replace("[-1.0, 0.0]", '"fast"'), "obstacles[0].velocity", "got 'fast' (str)"),
        (RAMMING.replace("[1.0, 0.0]", "[0.1, 0.0]"), "robots[0].start", "overlaps an obstacle"),
    ],
)
def test_a_bad_moving_obstacle_names_the_file_the_table_and_the_key(
    tmp_path: Path, obstacle: str, key: str, message: str
) -> None:
    with pytest.raises(ScenarioError) as caught:
        load_multi_scenario(write(tmp_path, FLEET.format(obstacle=obstacle)))
    text = str(caught.value)
    assert text.startswith(f"{tmp_path / 'fleet.toml'}: {key}: "), text
    assert message in text


@pytest.mark.parametrize("mode", ["true", '"estimated"', "false"])
def test_the_fleet_takes_the_true_the_estimated_or_no_velocities(mode: str) -> None:
    # examples/scenarios/multi/moving_crossing.toml (issue 21): with point velocities, true
    # or estimated from consecutive scans, the crossing disk never gets inside d; the
    # quasi-static treatment lets it (h < 0 at some steps, measured −0.0032 m²).
    from dataclasses import replace

    scenario = load_multi_scenario(EXAMPLE)
    value = {"true": True, "false": False}.get(mode, "estimated")
    chosen = replace(scenario.robots[0].filter, use_velocities=value)  # type: ignore[arg-type]
    runs = replace(scenario, robots=tuple(r.replace(filter=chosen) for r in scenario.robots))
    lowest = float(simulate_multi(runs).h.min())
    assert (lowest >= 0.0) == (mode != "false"), lowest


def test_a_bad_moving_obstacle_from_the_cli_is_bad_input(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bad = write(tmp_path, FLEET.format(obstacle=RAMMING + "\nspeed = 0.1"))
    assert main(["simulate", str(bad), "--out", str(tmp_path / "out")]) == EXIT_BAD_INPUT
    assert "obstacles[0].speed: got speed with velocity" in capsys.readouterr().err


def test_a_fleet_without_moving_obstacles_says_so() -> None:
    scenario = MultiScenario.from_dict(
        {"robots": [{"start": [0.0, 0.0, 0.0], "waypoints": [[0.2, 0.0]]}]}, source="one"
    )
    summary = simulate_multi(scenario.with_duration(0.05)).summary()
    assert summary["total"]["moving_obstacles"] is None
    assert summary["moving"] == []
