"""Scenario files: parsing, defaults, round trips and every kind of bad input."""

from __future__ import annotations

import copy
import math
from pathlib import Path
from typing import Any

import pytest
from hypothesis import given
from hypothesis import strategies as st

from hnbf.apps.sim.scenario import (
    FilterConfig,
    LidarConfig,
    Scenario,
    SimConfig,
    load_scenario,
    paper_scenario,
)
from hnbf.apps.sim.world import Circle, Polygon, Segment
from hnbf.errors import ScenarioError

ROOT = Path(__file__).resolve().parents[3]
SCENARIOS = sorted((ROOT / "examples" / "scenarios").glob("*.toml"))

MINIMAL = """\
[robot]
start = [0.0, 0.0, 0.0]

[controller]
waypoints = [[1.0, 0.0]]
"""

FULL = """\
[robot]
start = [0.1, -0.2, 1.5]
radius = 0.1
nid_offset = 0.04
max_speed = 0.3
max_turn_rate = 2.0

[lidar]
beams = 180
range_min = 0.1
range_max = 4.0
period = 0.1
noise_std = 0.01
dropout = 0.05
seed = 7

[filter]
safe_distance = 0.25
gamma = 50.0
eps = 0.1
backend = "auto"
on_infeasible = "brake"

[controller]
waypoints = [[1.0, 0.0], [1.0, 1.0]]
gain = 2.0
threshold = 0.05
loop = true

[sim]
dt = 0.02
duration = 10
stall_window = 8.0
stall_progress = 0.02

[[obstacles]]
kind = "circle"
center = [0.5, 0.5]
radius = 0.1

[[obstacles]]
kind = "polygon"
vertices = [[2.0, 2.0], [2.5, 2.0], [2.5, 2.5]]

[[obstacles]]
kind = "segment"
points = [[-1.0, -1.0], [-1.0, 1.0]]
"""


def write(tmp_path: Path, text: str, name: str = "case.toml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def base() -> dict[str, Any]:
    return {
        "robot": {"start": [0.0, 0.0, 0.0]},
        "controller": {"waypoints": [[1.0, 0.0]]},
        "obstacles": [{"kind": "circle", "center": [0.5, 0.5], "radius": 0.1}],
    }


def test_minimal_file_gets_the_documented_defaults(tmp_path: Path) -> None:
    scenario = load_scenario(write(tmp_path, MINIMAL))
    assert scenario.robot.start == (0.0, 0.0, 0.0)
    assert scenario.robot.radius == 0.105
    assert scenario.robot.nid_offset == 0.05
    assert scenario.robot.max_speed is None
    assert scenario.robot.input_bounds is None
    assert scenario.lidar == LidarConfig()
    assert scenario.filter == FilterConfig(
        safe_distance=0.2, gamma=100.0, eps=0.2, backend="auto", on_infeasible="relax"
    )
    assert scenario.sim == SimConfig(dt=0.01, duration=60.0)
    assert (scenario.sim.stall_window, scenario.sim.stall_progress) == (5.0, 0.05)
    assert scenario.controller.gain == 1.0
    assert scenario.controller.threshold == 0.1
    assert scenario.controller.loop is False
    assert scenario.obstacles == ()
    assert scenario.name == "case"


def test_full_file_reads_every_key(tmp_path: Path) -> None:
    scenario = load_scenario(write(tmp_path, FULL))
    assert scenario.robot.start == (0.1, -0.2, 1.5)
    assert scenario.robot.input_bounds == ((-0.3, -2.0), (0.3, 2.0))
    assert scenario.lidar == LidarConfig(180, 0.1, 4.0, 0.1, 0.01, 0.05, 7)
    assert scenario.filter.on_infeasible == "brake"
    assert scenario.filter.safe_distance == 0.25
    assert scenario.controller.waypoints == ((1.0, 0.0), (1.0, 1.0))
    assert scenario.controller.loop is True
    assert scenario.sim.duration == 10.0
    assert scenario.sim == SimConfig(0.02, 10.0, stall_window=8.0, stall_progress=0.02)
    kinds = [type(o) for o in scenario.obstacles]
    assert kinds == [Circle, Polygon, Segment]
    assert scenario.world().distance((0.5, 0.8)) == pytest.approx(0.2)


def test_only_one_input_bound_leaves_the_other_unbounded() -> None:
    data = base()
    data["robot"]["max_turn_rate"] = 1.5
    bounds = Scenario.from_dict(data).robot.input_bounds
    assert bounds == ((-math.inf, -1.5), (math.inf, 1.5))


def test_to_dict_round_trips(tmp_path: Path) -> None:
    scenario = load_scenario(write(tmp_path, FULL))
    again = Scenario.from_dict(scenario.to_dict(), source="again")
    assert again == scenario


@given(
    x=st.floats(-10, 10),
    y=st.floats(-10, 10),
    theta=st.floats(-4, 4),
    gain=st.floats(0.01, 10),
    beams=st.integers(2, 720),
    loop=st.booleans(),
)
def test_round_trip_property(
    x: float, y: float, theta: float, gain: float, beams: int, loop: bool
) -> None:
    data = {
        "robot": {"start": [x, y, theta]},
        "controller": {"waypoints": [[x + 1.0, y]], "gain": gain, "loop": loop},
        "lidar": {"beams": beams},
    }
    scenario = Scenario.from_dict(data)
    assert Scenario.from_dict(scenario.to_dict()) == scenario


def test_integer_values_are_accepted_for_float_keys() -> None:
    data = base()
    data["sim"] = {"dt": 1, "duration": 60}
    data["filter"] = {"gamma": 100}
    scenario = Scenario.from_dict(data)
    assert isinstance(scenario.sim.dt, float)
    assert scenario.filter.gamma == 100.0


@pytest.mark.parametrize("path", SCENARIOS, ids=[p.stem for p in SCENARIOS])
def test_example_scenarios_load(path: Path) -> None:
    scenario = load_scenario(path)
    assert scenario.obstacles
    assert scenario.filter.safe_distance >= scenario.robot.radius + scenario.robot.nid_offset


def test_paper_toml_is_the_builtin_paper_scenario() -> None:
    from_file = load_scenario(ROOT / "examples" / "scenarios" / "paper.toml")
    assert from_file == paper_scenario()


def test_paper_scenario_has_the_parameters_of_sec_v() -> None:
    scenario = paper_scenario()
    assert scenario.filter.eps == 0.2
    assert scenario.filter.gamma == 100.0
    assert scenario.filter.safe_distance == 0.2
    assert scenario.robot.radius == 0.105
    assert scenario.robot.nid_offset == 0.05
    assert len(scenario.controller.waypoints) == 4
    assert scenario.lidar.period == 0.2


# --- bad input: every message names the file and the dotted key -------------------------


def mutate(change: Any) -> dict[str, Any]:
    data = copy.deepcopy(base())
    change(data)
    return data


BAD_CASES: list[tuple[str, Any, str]] = [
    ("unknown top-level key", lambda d: d.update(robots={}), "robots"),
    ("unknown robot key", lambda d: d["robot"].update(raduis=0.1), "robot.raduis"),
    ("unknown lidar key", lambda d: d.update(lidar={"beam": 10}), "lidar.beam"),
    ("unknown filter key", lambda d: d.update(filter={"gama": 10}), "filter.gama"),
    ("unknown sim key", lambda d: d.update(sim={"steps": 10}), "sim.steps"),
    ("unknown controller key", lambda d: d["controller"].update(k=1.0), "controller.k"),
    ("missing robot", lambda d: d.pop("robot"), "robot"),
    ("missing start", lambda d: d["robot"].pop("start"), "robot.start"),
    ("missing controller", lambda d: d.pop("controller"), "controller"),
    ("missing waypoints", lambda d: d["controller"].pop("waypoints"), "controller.waypoints"),
    ("start wrong type", lambda d: d["robot"].update(start="abc"), "robot.start"),
    ("start wrong length", lambda d: d["robot"].update(start=[0, 0]), "robot.start"),
    ("radius string", lambda d: d["robot"].update(radius="big"), "robot.radius"),
    ("radius bool", lambda d: d["robot"].update(radius=True), "robot.radius"),
    ("beams float", lambda d: d.update(lidar={"beams": 36.5}), "lidar.beams"),
    ("loop string", lambda d: d["controller"].update(loop="yes"), "controller.loop"),
    ("backend number", lambda d: d.update(filter={"backend": 3}), "filter.backend"),
    ("bad policy", lambda d: d.update(filter={"on_infeasible": "pray"}), "filter.on_infeasible"),
    ("robot not a table", lambda d: d.update(robot=[1, 2]), "robot"),
    (
        "waypoint wrong shape",
        lambda d: d["controller"].update(waypoints=[[1, 2, 3]]),
        "controller.waypoints[0]",
    ),
    ("no waypoints", lambda d: d["controller"].update(waypoints=[]), "controller.waypoints"),
    ("nan gamma", lambda d: d.update(filter={"gamma": math.nan}), "filter.gamma"),
    ("inf duration", lambda d: d.update(sim={"duration": math.inf}), "sim.duration"),
    ("nan start", lambda d: d["robot"].update(start=[0.0, math.nan, 0.0]), "robot.start"),
    (
        "inf waypoint",
        lambda d: d["controller"].update(waypoints=[[math.inf, 0.0]]),
        "controller.waypoints[0]",
    ),
    ("negative dt", lambda d: d.update(sim={"dt": -0.01}), "sim.dt"),
    ("zero stall window", lambda d: d.update(sim={"stall_window": 0}), "sim.stall_window"),
    (
        "stall progress string",
        lambda d: d.update(sim={"stall_progress": "5 cm"}),
        "sim.stall_progress",
    ),
    ("zero period", lambda d: d.update(lidar={"period": 0.0}), "lidar.period"),
    ("range_max below range_min", lambda d: d.update(lidar={"range_max": 0.1}), "lidar.range_max"),
    ("d below r + l", lambda d: d.update(filter={"safe_distance": 0.1}), "filter.safe_distance"),
    ("start inside an obstacle", lambda d: d["robot"].update(start=[0.5, 0.5, 0.0]), "robot.start"),
    ("bad obstacle kind", lambda d: d["obstacles"][0].update(kind="square"), "obstacles[0].kind"),
    ("missing obstacle kind", lambda d: d["obstacles"][0].pop("kind"), "obstacles[0].kind"),
    ("missing circle radius", lambda d: d["obstacles"][0].pop("radius"), "obstacles[0].radius"),
    (
        "unknown obstacle key",
        lambda d: d["obstacles"][0].update(vertices=[]),
        "obstacles[0].vertices",
    ),
    ("negative radius", lambda d: d["obstacles"][0].update(radius=-1.0), "obstacles[0].radius"),
    (
        "nan center",
        lambda d: d["obstacles"][0].update(center=[math.nan, 0.0]),
        "obstacles[0].center",
    ),
    (
        "segment with three points",
        lambda d: d["obstacles"].append({"kind": "segment", "points": [[0, 2], [1, 2], [2, 2]]}),
        "obstacles[1].points",
    ),
    (
        "self-intersecting polygon",
        lambda d: d["obstacles"].append(
            {"kind": "polygon", "vertices": [[2, 2], [3, 3], [3, 2], [2, 3]]}
        ),
        "obstacles[1]",
    ),
    ("obstacles not an array", lambda d: d.update(obstacles={"kind": "circle"}), "obstacles"),
]


@pytest.mark.parametrize(("label", "change", "key"), BAD_CASES, ids=[c[0] for c in BAD_CASES])
def test_bad_scenario_names_the_key_and_the_source(label: str, change: Any, key: str) -> None:
    with pytest.raises(ScenarioError) as info:
        Scenario.from_dict(mutate(change), source="bad.toml")
    message = str(info.value)
    assert message.startswith("bad.toml: "), message
    assert f" {key}" in message or f"{key}:" in message, message


@pytest.mark.parametrize(
    ("text", "key"),
    [
        (MINIMAL + "\n[sim]\ndt = nan\n", "sim.dt"),
        (MINIMAL + "\n[sim]\nduration = inf\n", "sim.duration"),
        (MINIMAL.replace("[robot]\n", "[robot]\ncolour = 'red'\n"), "robot.colour"),
        (MINIMAL.replace("start = [0.0, 0.0, 0.0]", "start = [0.0, 0.0, 'x']"), "robot.start"),
        (MINIMAL + '\n[[obstacles]]\nkind = "blob"\n', "obstacles[0].kind"),
    ],
)
def test_bad_file_message_names_the_file_and_key(tmp_path: Path, text: str, key: str) -> None:
    path = write(tmp_path, text, "broken_case.toml")
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    message = str(info.value)
    assert str(path) in message
    assert key in message


def test_invalid_toml_and_missing_file_raise_scenario_error(tmp_path: Path) -> None:
    path = write(tmp_path, "[robot\nstart = 1", "syntax.toml")
    with pytest.raises(ScenarioError, match=r"syntax\.toml: not valid TOML"):
        load_scenario(path)
    with pytest.raises(ScenarioError, match=r"nowhere\.toml"):
        load_scenario(tmp_path / "nowhere.toml")


def test_scenario_is_frozen() -> None:
    scenario = Scenario.from_dict(base())
    with pytest.raises(AttributeError):
        scenario.robot.radius = 1.0  # type: ignore[misc]
    moved = scenario.replace(sim=SimConfig(dt=0.02, duration=5.0))
    assert moved.sim.dt == 0.02
    assert scenario.sim.dt == 0.01


def _timed(filter_: dict[str, Any], robot: dict[str, Any] | None = None) -> Scenario:
    tables: dict[str, Any] = {
        "robot": {"start": [0.0, 0.0, 0.0], "max_speed": 0.22, "max_turn_rate": 2.84},
        "controller": {"waypoints": [[1.0, 0.0]]},
        "filter": filter_,
        "sim": {"dt": 0.02},
    }
    if robot is not None:
        tables["robot"] = robot
    return Scenario.from_dict(tables, source="timed.toml")


def test_the_control_period_defaults_to_dt_and_none_is_the_continuous_filter() -> None:
    from hnbf.apps.sim.simulate import build_filter

    default = _timed({})
    assert default.filter.control_period is None
    assert default.control_period == 0.02  # sim.dt
    assert build_filter(default).timing is not None
    assert build_filter(default).timing.control_period == 0.02  # type: ignore[union-attr]
    assert _timed({"control_period": "dt"}) == default
    for off in ("none", 0, 0.0):
        continuous = _timed({"control_period": off})
        assert continuous.filter.control_period == 0.0
        assert continuous.control_period is None
        assert build_filter(continuous).timing is None
    timed = _timed({"control_period": 0.05, "latency": 0.01})
    assert timed.control_period == 0.05
    assert timed.filter.latency == 0.01
    lidar = build_filter(timed)
    assert (lidar.timing.control_period, lidar.timing.latency) == (0.05, 0.01)  # type: ignore[union-attr]
    # to_dict keeps the choice: an explicit "none" stays off, the default stays the default
    assert Scenario.from_dict(_timed({"control_period": "none"}).to_dict()).control_period is None
    assert "control_period" not in default.to_dict()["filter"]


def test_without_both_input_bounds_the_default_is_continuous_and_a_period_is_refused() -> None:
    free = {"start": [0.0, 0.0, 0.0], "max_speed": 0.22}  # no |ω| bound
    assert _timed({}, robot=free).control_period is None  # the default: continuous
    with pytest.raises(ScenarioError, match=r"timed.toml: filter.control_period: got 0.05 s"):
        _timed({"control_period": 0.05}, robot=free)
    with pytest.raises(ScenarioError, match=r"timed.toml: filter.latency: got 0.01 s without"):
        _timed({"latency": 0.01}, robot=free)
    with pytest.raises(ScenarioError, match=r"timed.toml: filter.latency: got 0.01 s without"):
        _timed({"control_period": "none", "latency": 0.01})


@pytest.mark.parametrize(
    ("filter_", "message"),
    [
        ({"control_period": "fast"}, r"filter.control_period: got 'fast', expected a number"),
        ({"control_period": -0.1}, r"filter.control_period: got -0.1, expected a non-negative"),
        ({"latency": -1.0}, r"filter.latency: got -1.0, expected a non-negative"),
        ({"control_period": True}, r"filter.control_period: got True \(bool\)"),
    ],
)
def test_bad_control_periods_name_the_key(filter_: dict[str, Any], message: str) -> None:
    with pytest.raises(ScenarioError, match=message):
        _timed(filter_)
