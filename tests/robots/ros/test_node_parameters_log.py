"""The node's parameter names, its log lines and a rejected nominal, without a ROS graph.

The same behaviour on a live ROS 1 graph is in ``test_ros_live.py``.
"""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np
import pytest

from hnbf import LaserScan
from hnbf._validation import closest_name
from hnbf.errors import InvalidParameterError, ScenarioError
from hnbf.robots.ros import NodeParameters, SafetyNodeCore
from hnbf.robots.ros.messages import (
    PARAMETER_NAMES,
    StatusLog,
    check_parameter_names,
    describe_parameters,
    nominal_from_twist,
)

ROOT = Path(__file__).resolve().parents[3]
KNOWN = (*PARAMETER_NAMES, "base_frame")


class _Vector:
    def __init__(self, x: float = 0.0, z: float = 0.0) -> None:
        self.x, self.y, self.z = x, 0.0, z


class _Twist:
    """The fields of a geometry_msgs/Twist (a plain object, as the converters take any)."""

    def __init__(self, v: float, omega: float) -> None:
        self.linear = _Vector(x=v)
        self.angular = _Vector(z=omega)


def _wall(time: float = 0.0) -> LaserScan:
    angles = np.radians(np.arange(-90.0, 91.0))
    ranges = np.minimum(0.4 / np.maximum(np.cos(angles), 1e-9), 5.0)
    return LaserScan(ranges, -math.pi / 2, math.pi / 180, 0.05, 5.0, time=time)


def test_closest_name() -> None:
    assert closest_name("max_linaer", KNOWN) == "max_linear"
    assert closest_name("safe_dist", KNOWN) == "safe_distance"
    assert closest_name("colour", KNOWN) is None


def test_a_misspelled_parameter_names_the_closest_known_one() -> None:
    with pytest.raises(InvalidParameterError) as caught:
        check_parameter_names({"max_linaer", "rate"}, KNOWN, "/hnbf_safety_filter")
    message = str(caught.value)
    assert "~max_linaer (did you mean ~max_linear?)" in message
    assert "rosparam delete /hnbf_safety_filter/max_linaer" in message
    assert "~rate" in message  # the list of known ones


def test_every_unknown_parameter_is_named_and_known_ones_pass() -> None:
    check_parameter_names(set(KNOWN), KNOWN, "/n")
    check_parameter_names(set(), KNOWN, "/n")
    with pytest.raises(InvalidParameterError, match=r"parameters ~colour, ~gama \(did you mean"):
        check_parameter_names({"gama", "colour"}, KNOWN, "/n")


def test_the_scenario_loader_suggests_the_same_way(tmp_path: Path) -> None:
    text = (ROOT / "examples" / "scenarios" / "paper.toml").read_text(encoding="utf-8")
    path = tmp_path / "typo.toml"
    path.write_text(text.replace("radius = 0.105", "raduis = 0.105", 1), encoding="utf-8")
    from hnbf.apps.sim.scenario import load_scenario

    with pytest.raises(ScenarioError, match=r"robot\.raduis: unknown key \(did you mean 'radius'"):
        load_scenario(path)


def test_describe_parameters_gives_every_parameter_with_its_unit() -> None:
    text = describe_parameters(NodeParameters(max_linear=0.3))
    assert "~max_linear = 0.3 [m/s]" in text
    assert "~sensor_pose = [0, 0, 0] [m, m, rad]" in text
    assert "~on_blind = stop" in text
    assert all(f"~{name} = " in text for name in PARAMETER_NAMES)


def test_status_log_once_per_change_at_most_once_per_second_per_status() -> None:
    log = StatusLog(1.0)
    # Flapping at 50 Hz for 3 s: at most one line per second per status, not 150.
    logged = [
        (t, status)
        for k in range(150)
        for t, status in [(k * 0.02, "relaxed" if k % 2 else "optimal")]
        if log.changed(status, t)
    ]
    assert 4 <= len(logged) <= 8
    for status in ("optimal", "relaxed"):
        times = [t for t, s in logged if s == status]
        assert all(b - a >= 1.0 for a, b in itertools.pairwise(times))
    # A status that lasts is logged once, however long it lasts.
    log = StatusLog(1.0)
    assert [log.changed("stale", t * 0.02) for t in range(200)].count(True) == 1


def test_status_log_line_has_the_level_and_the_detail() -> None:
    core = SafetyNodeCore()
    command = core.tick(0.0)
    assert command is not None
    line = StatusLog().line(command, 0.0)
    assert line is not None
    level, text = line
    assert level == 2  # stale is an ERROR
    assert text.startswith("hnbf: status start → stale: stale scan")


@pytest.mark.parametrize(
    ("v", "omega", "field", "shown"),
    [
        (math.nan, 0.0, "linear.x", "nan m/s"),
        (0.1, math.inf, "angular.z", "inf rad/s"),
        (-math.inf, 0.0, "linear.x", "-inf m/s"),
    ],
)
def test_a_nan_or_inf_nominal_is_rejected_by_name(
    v: float, omega: float, field: str, shown: str
) -> None:
    with pytest.raises(InvalidParameterError, match=f"got {field} = {shown}"):
        nominal_from_twist(_Twist(v, omega))


def test_a_rejected_nominal_stops_and_says_why() -> None:
    core = SafetyNodeCore()
    core.on_nominal((0.2, 0.0), now=0.0)
    moving = core.on_scan(_wall(0.0), now=0.01)
    assert moving is not None
    assert moving.v > 0.0
    try:
        nominal_from_twist(_Twist(math.nan, 0.0))
    except InvalidParameterError as error:
        core.on_invalid_nominal(str(error), now=0.05)
    stop = core.tick(0.06)  # at once: the old nominal (0.06 s old) is not used
    assert stop is not None
    assert (stop.v, stop.omega, stop.status) == (0.0, 0.0, "no_nominal")
    assert "rejected the newest nominal command" in stop.detail
    assert "linear.x = nan m/s" in stop.detail
    assert "no nominal command yet" not in stop.detail
    # A valid nominal clears it.
    core.on_nominal((0.2, 0.0), now=0.1)
    again = core.on_scan(_wall(0.1), now=0.11)
    assert again is not None
    assert again.status != "no_nominal"
    assert "rejected" not in again.detail
