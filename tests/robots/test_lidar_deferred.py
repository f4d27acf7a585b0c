"""The node's step on a scan without odometry (hnbf.robots.lidar_deferred).

``filter_and_defer`` claims ``LidarSafetyFilter.filter``'s result on the scan, bit for bit, and
a stored scan that, once read, is the one ``update_scan(scan, (0, 0, 0), time, remember=False)``
stores: the same ``filter_at`` results, points, jumps and modes, bit for bit. Where it does not
apply it returns None with nothing stored, and the caller's full step follows.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from hnbf import InvalidParameterError, LaserScan, LidarSafetyFilter, OccupancyGridBarrier, _jit
from hnbf.robots.lidar import TURTLEBOT3_INPUT_BOUNDS
from hnbf.robots.lidar_deferred import filter_and_defer
from hnbf.robots.ros.core import NodeParameters, SafetyNodeCore

if not _jit.enabled():
    pytest.skip(
        "the deferred store serves the compiled fresh-scan step: numba (the fast extra) and "
        "HNBF_JIT not set to 0",
        allow_module_level=True,
    )

INCREMENT = 2.0 * math.pi / 360


def scan_of(ranges: np.ndarray[Any, Any], **options: Any) -> LaserScan:
    """A 360° LDS-01-like scan of ``ranges`` (a new object each call: nothing classified)."""
    return LaserScan(ranges, -math.pi, INCREMENT, 0.12, 3.5, **options)


def far_ranges(rng: np.random.Generator, near: float) -> np.ndarray[Any, Any]:
    """360 ranges of ``near``–3.4 m, about 5 % +inf (no return)."""
    ranges = rng.uniform(near, 3.4, 360)
    ranges[rng.uniform(size=360) < 0.05] = math.inf
    return ranges


def same_result(got: Any, expected: Any) -> None:
    assert got.u.tobytes() == expected.u.tobytes()
    assert got.status == expected.status
    assert got.h == expected.h
    assert got.detail == expected.detail
    assert np.array_equal(got.active.gradients, expected.active.gradients)
    assert np.array_equal(got.active.values, expected.active.values)


@given(st.integers(0, 2**32 - 1), st.sampled_from([0.25, 0.5, 1.0]))
def test_a_deferred_scan_is_filter_then_update_scan_bit_for_bit(seed: int, near: float) -> None:
    """On scans that it takes, the result is ``filter``'s on the scan; once read, the stored scan
    is ``update_scan``'s at the origin: ``filter_at`` (at the scan's pose and at another one),
    ``local_points``, the jumps and the modes' values, bit for bit."""
    rng = np.random.default_rng(seed)
    lidar = NodeParameters().make_filter()
    plain = NodeParameters().make_filter()
    reference = NodeParameters().make_filter()
    origin = (0.0, 0.0, 0.0)
    taken = 0
    for k in range(6):
        ranges = far_ranges(rng, near)
        nominal = (float(rng.uniform(-0.22, 0.22)), float(rng.uniform(-2.0, 2.0)))
        now = 10.0 + 0.2 * k
        result = filter_and_defer(lidar, scan_of(ranges), nominal, now)
        if result is None:  # (the first scan, or a QP the compiled step leaves): the full step
            assert lidar._deferred is None
            _, result = lidar._update_and_filter(
                scan_of(ranges), origin, nominal, now, warn=False, remember=False,
                velocities=None, map_pose=None, record=False,
            )  # fmt: skip
        else:
            taken += 1
            assert lidar._deferred is not None
            assert lidar._stored is None  # made when read
            same_result(result, plain.filter(scan_of(ranges), nominal))
        reference.update_scan(scan_of(ranges), origin, time=now, warn=False, remember=False)
        for pose in (origin, (0.05, -0.02, 0.3)):
            same_result(
                lidar.filter_at(pose, (0.1, 0.5), time=now),
                reference.filter_at(pose, (0.1, 0.5), time=now),
            )
        assert lidar._deferred is None
        assert lidar.local_points((0.05, -0.02, 0.3)).tobytes() == (
            reference.local_points((0.05, -0.02, 0.3)).tobytes()
        )
    assert near < 1.0 or taken  # far obstacles: the compiled step decides
    assert lidar.jumps == reference.jumps
    hybrid, expected = lidar.hybrid_barrier, reference.hybrid_barrier
    assert hybrid is not None
    assert expected is not None
    assert hybrid.switching_times == expected.switching_times
    for x in (np.array([0.1, 0.0, 0.0]), np.array([-0.3, 0.2, 1.0])):
        for t in (10.1, 10.5, 11.0):
            assert hybrid._value(x, t) == expected._value(x, t)


def test_the_switch_of_a_deferred_scan_waits_until_read() -> None:
    """Unread, each deferred scan's switch waits in the hybrid barrier with its jump value still
    to be found (a function): the newest ``history`` of them; read, the jumps are those of a
    filter that stored every scan (the oldest forgotten, those beyond the history never
    recorded), their values found from the scans then."""
    lidar = NodeParameters().make_filter()
    reference = NodeParameters().make_filter()
    rng = np.random.default_rng(5)
    for k in range(80):
        ranges = far_ranges(rng, 1.0)
        now = 10.0 + 0.2 * k
        if filter_and_defer(lidar, scan_of(ranges), (0.1, 0.2), now) is None:
            assert k == 0  # the first scan: no hybrid barrier yet
            lidar.update_scan(scan_of(ranges), (0.0, 0.0, 0.0), time=now, warn=False)
        reference.update_scan(scan_of(ranges), (0.0, 0.0, 0.0), time=now, warn=False)
    hybrid = lidar._hybrid
    assert hybrid is not None
    assert hybrid._pending is not None
    assert len(hybrid._pending) == lidar.history
    assert all(callable(value) for *_, value in hybrid._pending)
    assert lidar.jumps == reference.jumps
    assert hybrid._pending is None
    assert [jump.index for jump in lidar.jumps] == [jump.index for jump in reference.jumps]


def test_filter_and_defer_declines_what_it_does_not_take() -> None:
    """None, with nothing stored, for the first scan, a time that does not follow the last
    switch, a scan already classified, with a ``valid=`` mask, of a subclass, with a NaN or a
    reading below range_min, not tiling a turn, without any return, with a point inside the
    safe distance, and a filter with a static map or its own sensor pose; a scan it classified
    on the way keeps that classification."""
    rng = np.random.default_rng(3)
    lidar = NodeParameters().make_filter()
    ranges = far_ranges(rng, 1.0)
    assert filter_and_defer(lidar, scan_of(ranges), (0.1, 0.0), 1.0) is None  # no switch yet
    lidar.update_scan(scan_of(ranges), (0.0, 0.0, 0.0), time=1.0, warn=False)
    count = lidar._scan_count

    class Subclass(LaserScan):
        __slots__ = ()

    classified = scan_of(ranges)
    classified.points()
    with_nan = ranges.copy()
    with_nan[7] = math.nan
    below = ranges.copy()
    below[9] = 0.01
    short = LaserScan(ranges[:241], -math.radians(120), math.radians(1.0), 0.12, 3.5)
    inside = ranges.copy()
    inside[180] = 0.21  # ahead, 0.16 m from the NID point: h < 0, the recovery rows
    declined = {
        "a time before": scan_of(ranges),
        "classified": classified,
        "valid mask": scan_of(ranges, valid=np.ones(360, bool)),
        "subclass": Subclass(ranges, -math.pi, INCREMENT, 0.12, 3.5),
        "NaN": scan_of(with_nan),
        "below range_min": scan_of(below),
        "240°": short,
        "no return": scan_of(np.full(360, math.inf)),  # the no-returns rule decides (warns)
        "inside the safe distance": scan_of(inside),
    }
    for name, scan in declined.items():
        time = 0.5 if name == "a time before" else 2.0
        assert filter_and_defer(lidar, scan, (0.1, 0.0), time) is None, name
        assert lidar._deferred is None, name
        assert lidar._scan_count == count, name
    assert declined["NaN"]._classes is not None  # classified once, kept
    assert declined["NaN"].invalid_counts.nan == 1
    room = np.zeros((60, 60), dtype=bool)
    room[0, :] = room[-1, :] = room[:, 0] = room[:, -1] = True  # a 3 m room, 5 cm cells
    for others in (
        {"sensor_pose": (0.1, 0.0, 0.0)},
        {"static_map": OccupancyGridBarrier(room, 0.05, 0.2)},
    ):
        other = LidarSafetyFilter(0.05, 0.2, input_bounds=TURTLEBOT3_INPUT_BOUNDS, **others)
        other.update_scan(scan_of(ranges), (0.0, 0.0, 0.0), time=1.0, warn=False)
        count = other._scan_count
        assert filter_and_defer(other, scan_of(ranges), (0.1, 0.0), 2.0) is None, others
        assert other._deferred is None
        assert other._scan_count == count


def test_without_numba_the_filter_declines(monkeypatch: pytest.MonkeyPatch) -> None:
    """HNBF_JIT=0: no compiled step, so nothing is deferred."""
    monkeypatch.setenv("HNBF_JIT", "0")
    lidar = NodeParameters().make_filter()
    ranges = far_ranges(np.random.default_rng(4), 1.0)
    lidar.update_scan(scan_of(ranges), (0.0, 0.0, 0.0), time=1.0, warn=False)
    assert filter_and_defer(lidar, scan_of(ranges), (0.1, 0.0), 2.0) is None


def test_the_core_without_odometry_commands_the_filters_step() -> None:
    """The core's command at a scan without odometry is ``filter``'s on the scan, bit for bit,
    its store deferred; a tick after the nominal went stale reads the store: the
    ``"no_nominal"`` zero over ``filter_at``'s result on the scan ``update_scan`` stores."""
    parameters = NodeParameters()
    core = SafetyNodeCore(parameters)
    plain = parameters.make_filter()
    reference = parameters.make_filter()
    rng = np.random.default_rng(8)
    deferred = 0
    now = 10.0
    for k in range(30):
        ranges = far_ranges(rng, 0.5)
        nominal = (float(rng.uniform(-0.22, 0.22)), float(rng.uniform(-2.0, 2.0)))
        now = 10.0 + 0.2 * k
        core.on_nominal(nominal, now - (0.45 if k == 29 else 0.01))
        command = core.on_scan(scan_of(ranges), now)
        assert command is not None
        assert command.result is not None
        if core.lidar._deferred is not None:
            deferred += 1
            expected = plain.filter(scan_of(ranges), nominal)
            same_result(command.result, expected)
            assert (command.v, command.omega) == tuple(expected.u.tolist())
        reference.update_scan(scan_of(ranges), (0.0, 0.0, 0.0), time=now, warn=False)
    assert deferred >= 25  # every scan but the first, or nearly
    late = now + 0.06  # the nominal is 0.51 s old: stale; the scan is not
    assert late - now <= parameters.max_scan_age < late - (now - 0.45)
    command = core.tick(late)
    assert command is not None
    assert command.result is not None
    assert command.status == "no_nominal"
    assert (command.v, command.omega) == (0.0, 0.0)
    same_result(command.result, reference.filter_at((0.0, 0.0, 0.0), (0.0, 0.0), time=late))
    assert core.lidar.jumps == reference.jumps


@given(st.integers(0, 2**32 - 1))
def test_the_deferred_command_is_the_stored_scans_to_the_last_bits(seed: int) -> None:
    """The deferred command is ``filter``'s; ``update_and_filter`` solves the same QP (14) with
    rows formed from the stored points: the same status, u within 10⁻¹² and h within 10⁻¹⁰ of
    itself (the module docstring's bound), free and binding."""
    rng = np.random.default_rng(seed)
    lidar = NodeParameters().make_filter()
    reference = NodeParameters().make_filter()
    origin = (0.0, 0.0, 0.0)
    taken = 0
    for k in range(8):
        ranges = far_ranges(rng, 0.3)
        nominal = (float(rng.uniform(-0.22, 0.22)), float(rng.uniform(-2.0, 2.0)))
        now = 1.0 + 0.2 * k
        _, expected = reference.update_and_filter(scan_of(ranges), origin, nominal, now, warn=False)
        result = filter_and_defer(lidar, scan_of(ranges), nominal, now)
        if result is None:
            lidar.update_and_filter(scan_of(ranges), origin, nominal, now, warn=False)
            continue
        taken += 1
        assert result.status == expected.status
        assert np.max(np.abs(result.u - expected.u)) <= 1e-12
        assert abs(result.h - expected.h) <= 1e-10 * abs(expected.h)
    assert taken  # (every scan but the first, or nearly)


def test_filter_and_defer_refuses_a_bad_nominal_or_time_before_storing() -> None:
    """A NaN or infinite nominal and a NaN time raise the filter's typed error; nothing is
    stored, and the next valid call is deferred as usual."""
    lidar = NodeParameters().make_filter()
    ranges = far_ranges(np.random.default_rng(6), 1.0)
    lidar.update_scan(scan_of(ranges), (0.0, 0.0, 0.0), time=1.0, warn=False)
    count = lidar._scan_count
    for nominal, time in (((math.nan, 0.0), 2.0), ((0.1, math.inf), 2.0), ((0.1, 0.0), math.nan)):
        with pytest.raises(InvalidParameterError):
            filter_and_defer(lidar, scan_of(ranges), nominal, time)
        assert lidar._deferred is None
        assert lidar._scan_count == count
    result = filter_and_defer(lidar, scan_of(ranges), (0.1, 0.0), 2.0)
    assert result is not None
    assert np.all(np.isfinite(result.u))
    assert lidar._deferred is not None
