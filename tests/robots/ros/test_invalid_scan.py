"""A malformed scan message through the node (issue 21): a stop with status "invalid", a
throttled log line in the live node, never a crash, never the previous scan's command."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np

from hnbf.robots.ros.core import NODE_STATUSES, SafetyNodeCore
from hnbf.robots.ros.messages import DIAGNOSTIC_LEVELS, scan_command


def message(count: int, increment_deg: float, stamp: float, ranges: float = 2.0) -> object:
    """A sensor_msgs/LaserScan-like message of ``count`` beams from −180°, whose angle_max
    says 0.5° beams while its angle_increment says ``increment_deg``."""
    return SimpleNamespace(
        header=SimpleNamespace(stamp=stamp), ranges=[ranges] * count, angle_min=-math.pi,
        angle_max=math.pi - math.radians(0.5), angle_increment=math.radians(increment_deg),
        range_min=0.12, range_max=3.5,
    )  # fmt: skip


def test_the_720_beam_message_with_a_1_degree_increment_stops_the_node() -> None:
    core = SafetyNodeCore()
    parameters = core.parameters
    core.on_odometry((0.0, 0.0, 0.0), now=0.0)
    core.on_nominal((0.2, 0.0), now=0.0)
    good, scan, refused = scan_command(core, message(720, 0.5, 0.0), parameters, 0.05)
    assert good is not None
    assert scan is not None
    assert refused == ""
    assert good.v == 0.2  # a clear room: the nominal
    core.on_nominal((0.2, 0.0), now=0.08)
    bad, scan, refused = scan_command(core, message(720, 1.0, 0.1), parameters, 0.1)
    assert bad is not None
    assert scan is None
    assert "describe 360.5" in refused
    assert (bad.v, bad.omega, bad.status) == (0.0, 0.0, "invalid")
    assert "invalid scan" in bad.detail
    # Every tick stops too, although the previous (valid) scan is still young.
    core.on_nominal((0.2, 0.0), now=0.11)
    tick = core.tick(0.12)
    assert tick is not None
    assert (tick.v, tick.status) == (0.0, "invalid")
    # A valid scan resumes.
    core.on_nominal((0.2, 0.0), now=0.19)
    resumed, _, _ = scan_command(core, message(720, 0.5, 0.2), parameters, 0.2)
    assert resumed is not None
    assert resumed.v == 0.2
    assert resumed.status in ("optimal", "unconstrained")


def test_a_message_without_a_field_or_with_nan_angles_is_invalid_too() -> None:
    core = SafetyNodeCore()
    core.on_nominal((0.2, 0.0), now=0.0)
    broken = SimpleNamespace(header=SimpleNamespace(stamp=0.0), ranges=[1.0] * 10)
    command, _, refused = scan_command(core, broken, core.parameters, 0.01)
    assert command is not None
    assert command.status == "invalid"
    assert "angle_min" in refused
    nan = message(720, 0.5, 0.0)
    nan.angle_min = math.nan  # type: ignore[attr-defined]
    command, _, refused = scan_command(core, nan, core.parameters, 0.02)
    assert command is not None
    assert command.status == "invalid"
    assert np.isfinite([command.v, command.omega]).all()


def test_invalid_is_a_documented_status_with_an_error_level() -> None:
    assert "invalid" in NODE_STATUSES
    assert DIAGNOSTIC_LEVELS["invalid"] == 2
