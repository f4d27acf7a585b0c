"""Multi-robot scenario files: the [[robots]] table, its errors and the example files."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import pytest

from hnbf.apps.sim.multi_scenario import (
    MultiScenario,
    corridor_swap_scenario,
    load_any_scenario,
    load_multi_scenario,
    moving_crossing_scenario,
    random_fleet_scenario,
    swap_scenario,
    to_toml,
)
from hnbf.apps.sim.scenario import Scenario, load_scenario
from hnbf.errors import ScenarioError

ROOT = Path(__file__).resolve().parents[3]
MULTI = ROOT / "examples" / "scenarios" / "multi"

TWO = """\
[fleet]
max_speed = 0.22

[[robots]]
start = [-1.0, 0.0, 0.0]
waypoints = [[1.0, 0.0]]

[[robots]]
start = [1.0, 0.0, 3.14159]
waypoints = [[-1.0, 0.0], [-1.0, 1.0]]
radius = 0.12

[[obstacles]]
kind = "circle"
center = [0.0, 1.0]
radius = 0.2
"""


def write(tmp_path: Path, text: str, name: str = "fleet.toml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def test_a_minimal_file_loads_with_defaults(tmp_path: Path) -> None:
    scenario = load_multi_scenario(write(tmp_path, TWO))
    assert scenario.n_robots == 2
    assert scenario.name == "fleet"
    assert scenario.mode == "centralized"
    first, second = scenario.robots
    assert first.robot.start == (-1.0, 0.0, 0.0)
    assert second.controller.waypoints == ((-1.0, 0.0), (-1.0, 1.0))
    assert (first.robot.radius, second.robot.radius) == (0.105, 0.12)
    assert first.robot.max_speed == second.robot.max_speed == 0.22
    assert first.robot.max_turn_rate is None
    # d_ij defaults to the least value that keeps the two widest bodies apart: r_i + r_j + 2 l
    assert scenario.pair_distance == pytest.approx(0.105 + 0.12 + 2 * 0.05)
    # every robot shares the obstacles; robot k's LIDAR has seed lidar.seed + k
    assert first.obstacles == second.obstacles == scenario.obstacles
    assert (first.lidar.seed, second.lidar.seed) == (0, 1)


def test_load_any_scenario_picks_the_kind_and_single_files_are_unchanged(tmp_path: Path) -> None:
    assert isinstance(load_any_scenario(write(tmp_path, TWO)), MultiScenario)
    paper = ROOT / "examples" / "scenarios" / "paper.toml"
    assert isinstance(load_any_scenario(paper), Scenario)
    assert load_any_scenario(paper) == load_scenario(paper)


def test_a_single_robot_load_of_a_multi_robot_file_says_what_to_use(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError, match=r"fleet\.toml: robots: got \[\[robots\]\] tables"):
        load_scenario(write(tmp_path, TWO))


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (
            ("start = [-1.0, 0.0, 0.0]", 'start = "here"'),
            r"fleet\.toml: robots\[0\]\.start: got 'here' \(str\), expected an array of 3",
        ),
        (
            ("radius = 0.12", "radius = 0.12\ncolour = 1"),
            r"fleet\.toml: robots\[1\]\.colour: unknown key",
        ),
        (
            ("waypoints = [[1.0, 0.0]]\n", ""),
            r"fleet\.toml: robots\[0\]\.waypoints: missing required key",
        ),
        (
            ("radius = 0.12", "radius = 0.2"),
            r"robots\[1\]\.radius: got 0\.2, which needs filter\.safe_distance ≥ radius",
        ),
        (
            ("start = [1.0, 0.0, 3.14159]", "start = [0.0, 0.9, 3.14159]"),
            r"robots\[1\]\.start: got \(0, 0\.9\), which overlaps an obstacle",
        ),
        (
            ("start = [1.0, 0.0, 3.14159]", "start = [-0.8, 0.0, 3.14159]"),
            r"robots\[1\]\.start: got \(-0\.8, 0\), whose point p is 0\.1 m from robots\[0\]'s",
        ),
        (
            ("max_speed = 0.22", "max_speed = 0.22\npair_distance = 0.2"),
            r"fleet\.pair_distance: got 0\.2, expected ≥ r_i \+ r_j \+ 2 l = 0\.325",
        ),
        (
            ("max_speed = 0.22", 'mode = "anarchy"'),
            r"fleet\.mode: got 'anarchy', expected one of 'centralized', 'decentralized'",
        ),
        (
            ("[fleet]", "[controller]\nwaypoints = [[0.0, 0.0]]\n\n[fleet]"),
            r"controller\.waypoints: got waypoints in the shared \[controller\]",
        ),
        (
            ("[fleet]", "[robot]\nstart = [0.0, 0.0, 0.0]\n\n[fleet]"),
            r"fleet\.toml: robot: got a \[robot\] table next to \[\[robots\]\]",
        ),
        (
            ("max_speed = 0.22", "max_speed = nan"),
            r"fleet\.max_speed: got nan, expected a finite number",
        ),
    ],
)
def test_errors_name_the_file_and_the_key(
    tmp_path: Path, change: tuple[str, str], message: str
) -> None:
    old, new = change
    assert old in TWO
    with pytest.raises(ScenarioError, match=message):
        load_multi_scenario(write(tmp_path, TWO.replace(old, new, 1)))


def test_robots_must_be_tables(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError, match=r"robots: got 3 \(int\), expected an array of tables"):
        MultiScenario.from_dict({"robots": 3}, source="x.toml")
    with pytest.raises(ScenarioError, match=r"x\.toml: robots: got no \[\[robots\]\] tables"):
        MultiScenario.from_dict({"robots": []}, source="x.toml")


def test_to_dict_and_to_toml_round_trip(tmp_path: Path) -> None:
    scenario = load_multi_scenario(write(tmp_path, TWO))
    again = MultiScenario.from_dict(scenario.to_dict(), source=scenario.source)
    assert again == scenario
    text = to_toml(scenario.to_dict(), comment="round trip")
    assert text.startswith("# round trip\n")
    assert load_multi_scenario(write(tmp_path, text, "again.toml")).robots == scenario.robots


def test_with_duration_shortens_every_robot() -> None:
    scenario = MultiScenario.from_dict(swap_scenario(4), source="swap").with_duration(2.0)
    assert {robot.sim.duration for robot in scenario.robots} == {2.0}


@pytest.mark.parametrize("n", [2, 4, 8, 16])
def test_the_swap_puts_every_goal_at_the_antipode(n: int) -> None:
    scenario = MultiScenario.from_dict(swap_scenario(n), source="swap")
    assert scenario.n_robots == n
    for robot in scenario.robots:
        x, y, theta = robot.robot.start
        ((gx, gy),) = robot.controller.waypoints
        assert (gx, gy) == pytest.approx((-x, -y), abs=1e-6)
        assert math.hypot(x, y) == pytest.approx(1.5)  # R = 1.5 m fits 16 robots
        # facing the centre
        assert math.cos(theta) * -x + math.sin(theta) * -y == pytest.approx(math.hypot(x, y))


def test_the_random_fleet_is_reproducible_and_valid() -> None:
    tables = random_fleet_scenario(50, seed=3)
    assert tables == random_fleet_scenario(50, seed=3)
    assert tables != random_fleet_scenario(50, seed=4)
    scenario = MultiScenario.from_dict(tables, source="fleet")
    assert scenario.n_robots == 50
    assert scenario.mode == "decentralized"


EXAMPLES: dict[str, dict[str, Any]] = {
    **{f"swap_{n}": swap_scenario(n) for n in (2, 4, 8, 16)},
    "corridor_swap": corridor_swap_scenario(),
    "fleet_50": random_fleet_scenario(50),
    "moving_crossing": moving_crossing_scenario(),
}


@pytest.mark.parametrize("name", sorted(EXAMPLES))
def test_the_example_files_are_the_generators_tables(name: str) -> None:
    from_file = load_multi_scenario(MULTI / f"{name}.toml")
    assert from_file == MultiScenario.from_dict(EXAMPLES[name], source=str(MULTI / f"{name}.toml"))


def test_every_multi_robot_example_is_listed() -> None:
    assert sorted(p.stem for p in MULTI.glob("*.toml")) == sorted(EXAMPLES)


ONE_ROBOT = """
[robot]
start = [{x}, 0.0, 0.0]

[controller]
waypoints = [[0.0, 1.0]]
"""
TWO_ROBOTS = """
[[robots]]
start = [{x}, 0.0, 0.0]
waypoints = [[0.0, 1.0]]

[[robots]]
start = [-1.0, 0.0, 0.0]
waypoints = [[-1.0, 1.0]]
"""
CIRCLE = """
[[obstacles]]
kind = "circle"
center = [1.0, 0.0]
radius = 0.2
"""


@pytest.mark.parametrize(("template", "key"), [(ONE_ROBOT, "robot"), (TWO_ROBOTS, "robots[0]")])
@pytest.mark.parametrize(
    ("x", "message"),
    [
        # p = (0.65, 0) is 0.15 m from the circle, inside d = 0.2 m; the body is 0.095 m clear.
        (
            0.6,
            r"got (0.6, 0, θ = 0), whose point p (l = 0.05 m ahead) is 0.15 m from the circle "
            r"of radius 0.2 m at (1, 0), inside the safe distance d = 0.2 m (h = -0.0175 m² < 0)",
        ),
        (0.75, "got (0.75, 0), which overlaps an obstacle, the circle of radius 0.2 m at (1, 0)"),
    ],
)
def test_a_start_inside_d_is_refused_alike_for_one_robot_and_a_fleet(
    tmp_path: Path, template: str, key: str, x: float, message: str
) -> None:
    """h(start) < 0 (clear of the body but inside d) is one ScenarioError in both loaders."""
    path = tmp_path / "start.toml"
    path.write_text(template.format(x=x) + CIRCLE)
    with pytest.raises(ScenarioError) as caught:
        load_any_scenario(path)
    assert str(caught.value).startswith(f"{path}: {key}.start: {message}"), str(caught.value)
    path.write_text(template.format(x=0.5) + CIRCLE)  # p is 0.25 m away: h > 0
    assert load_any_scenario(path).obstacles
