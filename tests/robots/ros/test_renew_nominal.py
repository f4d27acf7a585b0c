"""``SafetyNodeCore.renew_nominal``: a stored nominal arrives again, as ``on_nominal`` of it."""

from __future__ import annotations

import math

import pytest

from hnbf import LaserScan
from hnbf.errors import InvalidParameterError
from hnbf.robots.ros.core import NodeParameters, SafetyNodeCore


def _scan() -> LaserScan:
    ranges = [0.3 if abs(k - 180) < 8 else 2.0 for k in range(360)]
    return LaserScan(ranges, -math.pi, 2 * math.pi / 360, 0.12, 3.5)


def _key(command: object) -> tuple[object, ...]:
    names = ("v", "omega", "status", "v_nominal", "omega_nominal", "detail", "h")
    return tuple(getattr(command, name) for name in names)


def test_renew_nominal_is_on_nominal_of_the_stored_command() -> None:
    """Scans at 0.1 s steps: renewing the nominal keeps it fresh exactly as giving it again
    does; without either it goes stale past max_command_age (0.5 s by default)."""
    parameters = NodeParameters()
    given, renewed, stale = (SafetyNodeCore(parameters) for _ in range(3))
    for core in (given, renewed, stale):
        core.on_nominal((0.15, 0.1), 0.0)
    for k in range(1, 12):
        now = 0.1 * k
        given.on_nominal((0.15, 0.1), now)
        renewed.renew_nominal(now)
        a, b, c = (core.on_scan(_scan(), now) for core in (given, renewed, stale))
        assert _key(a) == _key(b)
    assert a is not None
    assert c is not None
    assert a.status != "no_nominal"
    assert c.status == "no_nominal"


def test_renew_nominal_needs_a_stored_nominal() -> None:
    core = SafetyNodeCore(NodeParameters())
    with pytest.raises(InvalidParameterError, match="no stored nominal"):
        core.renew_nominal(1.0)
    core.on_nominal((0.1, 0.0), 1.0)
    core.on_invalid_nominal("nominal command: got linear.x = nan m/s", 2.0)
    with pytest.raises(InvalidParameterError, match="no stored nominal"):
        core.renew_nominal(3.0)
