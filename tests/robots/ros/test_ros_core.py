"""hnbf.robots.ros.SafetyNodeCore without any ROS: commands, eq. (15) ticks and every watchdog."""

from __future__ import annotations

import math
from itertools import islice
from typing import Any

import numpy as np
import pytest

from hnbf import LaserScan, LidarSafetyFilter
from hnbf.errors import InvalidParameterError, SensorError, SensorWarning
from hnbf.robots.ros import NodeParameters, RosUnavailableError, SafetyNodeCore
from hnbf.robots.ros.messages import PARAMETER_NAMES, parameters_from, split_stamp
from real_scans import iter_bag_scans

BOUNDS = ((-0.22, -2.84), (0.22, 2.84))


def _reference(**kwargs: object) -> LidarSafetyFilter:
    """The node's default filter: the sampled-data rows of T = 1/rate = 0.02 s."""
    kwargs.setdefault("control_period", 0.02)
    return LidarSafetyFilter(0.05, 0.2, gamma=100.0, eps=0.2, input_bounds=BOUNDS, **kwargs)  # type: ignore[arg-type]


def _wall(distance: float = 0.4, time: float = 0.0) -> LaserScan:
    """A 181-beam scan (±90° at 1°) of a wall ``distance`` [m] ahead."""
    angles = np.radians(np.arange(-90.0, 91.0))
    ranges = np.minimum(distance / np.maximum(np.cos(angles), 1e-9), 5.0)
    return LaserScan(ranges, -math.pi / 2, math.pi / 180, 0.05, 5.0, time=time)


def test_defaults_are_the_papers_values() -> None:
    p = NodeParameters()
    assert (p.nid_offset, p.safe_distance, p.gamma, p.eps) == (0.05, 0.2, 100.0, 0.2)
    assert (p.max_linear, p.max_angular) == (0.22, 2.84)
    assert (p.max_scan_age, p.on_blind, p.sensor_pose) == (0.5, "stop", (0.0, 0.0, 0.0))


def test_each_scan_command_is_the_filters_answer_on_real_scans() -> None:
    core = SafetyNodeCore()
    reference = _reference()
    changed = 0
    for k, scan in enumerate(islice(iter_bag_scans(), 150, 200)):
        nominal = (0.2, 0.3 * math.sin(k))
        core.on_nominal(nominal, now=k * 0.1)
        command = core.on_scan(scan, now=k * 0.1 + 0.01)
        expected = reference.filter(scan, nominal)
        assert command is not None
        assert command.status == expected.status
        assert command.v == pytest.approx(expected.u[0], abs=1e-12)
        assert command.omega == pytest.approx(expected.u[1], abs=1e-12)
        assert (command.v_nominal, command.omega_nominal) == nominal
        assert command.scan_stamp == scan.time
        changed += command.v != nominal[0] or command.omega != nominal[1]
    assert changed > 0


def test_before_any_scan_the_node_stops_stale() -> None:
    core = SafetyNodeCore()
    core.on_nominal((0.2, 0.0), now=0.0)
    command = core.tick(0.01)
    assert command is not None
    assert (command.v, command.omega, command.status) == (0.0, 0.0, "stale")
    assert "no scan yet" in command.detail


def test_without_odometry_ticks_send_nothing_while_fresh() -> None:
    core = SafetyNodeCore()
    core.on_nominal((0.2, 0.0), now=0.0)
    first = core.on_scan(_wall(time=0.0), now=0.0)
    assert first is not None
    assert first.status == "optimal"
    assert [core.tick(t) for t in (0.1, 0.2, 0.3)] == [None, None, None]


def test_scan_silent_stops_after_max_scan_age_through_filter_at() -> None:
    core = SafetyNodeCore()
    core.on_scan(_wall(), now=1.0)
    core.on_nominal((0.2, 0.0), now=1.45)
    assert core.tick(1.5) is None
    command = core.tick(1.51)
    assert command is not None
    assert (command.v, command.omega, command.status) == (0.0, 0.0, "stale")
    assert command.result is not None
    assert command.result.status == "stale"
    assert "max_scan_age = 0.5 s" in command.detail


def test_nominal_silent_gives_exactly_zero() -> None:
    core = SafetyNodeCore()
    core.on_nominal((0.2, 0.5), now=0.0)
    core.on_scan(_wall(2.0), now=0.4)
    command = core.on_scan(_wall(2.0), now=0.51)
    assert command is not None
    assert (command.v, command.omega, command.status) == (0.0, 0.0, "no_nominal")
    assert math.isfinite(command.h)
    tick = core.tick(0.52)
    assert tick is not None
    assert (tick.v, tick.omega, tick.status) == (0.0, 0.0, "no_nominal")


def test_no_nominal_yet_gives_zero() -> None:
    command = SafetyNodeCore().on_scan(_wall(2.0), now=0.0)
    assert command is not None
    assert (command.v, command.omega, command.status) == (0.0, 0.0, "no_nominal")
    assert "no nominal command yet" in command.detail


def _nan_scan() -> LaserScan:
    return LaserScan([math.nan] * 181, -math.pi / 2, math.pi / 180, 0.05, 5.0, time=0.0)


def test_blind_scan_stops() -> None:
    core = SafetyNodeCore()
    core.on_nominal((0.2, 0.0), now=0.0)
    command = core.on_scan(_nan_scan(), now=0.0)
    assert command is not None
    assert (command.v, command.omega, command.status) == (0.0, 0.0, "blind")


def test_blind_scan_raises_under_on_blind_raise() -> None:
    core = SafetyNodeCore(NodeParameters(on_blind="raise"))
    core.on_nominal((0.2, 0.0), now=0.0)
    with pytest.raises(SensorError, match="on_blind='raise'"):
        core.on_scan(_nan_scan(), now=0.0)


def test_blind_scan_warns_under_on_blind_ignore() -> None:
    core = SafetyNodeCore(NodeParameters(on_blind="ignore"))
    core.on_nominal((0.2, 0.0), now=0.0)
    with pytest.warns(SensorWarning):
        command = core.on_scan(_nan_scan(), now=0.0)
    assert command is not None
    assert command.status == "blind"


def test_odometry_ticks_follow_eq_15() -> None:
    core = SafetyNodeCore()
    reference = _reference()
    scan = _wall(0.5)
    core.on_odometry((1.0, 2.0, 0.3), now=0.0)
    core.on_nominal((0.2, 0.1), now=0.0)
    core.on_scan(scan, now=0.0)
    reference.update_scan(scan, (1.0, 2.0, 0.3), time=0.0, warn=False)
    for k in range(1, 6):
        pose = (1.0 + 0.03 * k * math.cos(0.3), 2.0 + 0.03 * k * math.sin(0.3), 0.3 + 0.02 * k)
        core.on_odometry(pose, now=0.02 * k)
        command = core.tick(0.02 * k)
        expected = reference.filter_at(pose, (0.2, 0.1), time=0.02 * k)
        assert command is not None
        assert (command.v, command.omega) == (expected.u[0], expected.u[1])
        assert command.status == expected.status
    assert core.uses_odometry


def test_odometry_silent_stops() -> None:
    core = SafetyNodeCore()
    core.on_odometry((0.0, 0.0, 0.0), now=0.0)
    core.on_nominal((0.2, 0.0), now=0.55)
    core.on_scan(_wall(), now=0.5)
    command = core.tick(0.56)
    assert command is not None
    assert (command.v, command.omega, command.status) == (0.0, 0.0, "stale")
    assert "stale odometry" in command.detail


def test_shutdown_sends_one_zero_then_nothing() -> None:
    core = SafetyNodeCore()
    core.on_nominal((0.2, 0.0), now=0.0)
    core.on_scan(_wall(2.0), now=0.0)
    last = core.shutdown(0.1)
    assert last is not None
    assert (last.v, last.omega, last.status) == (0.0, 0.0, "shutdown")
    assert core.closed
    assert (core.shutdown(0.2), core.tick(0.2), core.on_scan(_wall(2.0), now=0.2)) == (
        None,
        None,
        None,
    )


def test_sequence_counts_commands_and_clock_never_steps_back() -> None:
    core = SafetyNodeCore()
    core.on_nominal((0.1, 0.0), now=5.0)
    first = core.on_scan(_wall(), now=5.0)
    second = core.on_scan(_wall(), now=4.0)  # a clock that stepped back: just after 5.0 s
    assert first is not None
    assert second is not None
    assert (first.sequence, second.sequence) == (0, 1)
    assert second.time == math.nextafter(5.0, math.inf)
    core.on_odometry((0.0, 0.0, 0.0), now=3.0)
    tick = core.tick(3.0)  # filter_at would refuse a time before the scan's
    assert tick is not None
    assert tick.time == second.time


def test_sensor_pose_moves_the_points() -> None:
    pose = (-0.032, 0.0, 0.0)
    core = SafetyNodeCore(NodeParameters(sensor_pose=pose))
    core.on_nominal((0.2, 0.0), now=0.0)
    command = core.on_scan(_wall(0.3), now=0.0)
    mounted = LaserScan(
        _wall(0.3).ranges, -math.pi / 2, math.pi / 180, 0.05, 5.0, time=0.0, sensor_pose=pose
    )
    expected = _reference().filter(mounted, (0.2, 0.0))
    unmounted = _reference().filter(_wall(0.3), (0.2, 0.0))
    assert command is not None
    # The same QP up to rounding (the node's filter moves the points itself).
    assert command.v == pytest.approx(expected.u[0], rel=1e-6, abs=1e-15)
    assert command.omega == pytest.approx(expected.u[1], abs=1e-12)
    assert command.v != pytest.approx(unmounted.u[0], rel=1e-3)


@pytest.mark.parametrize(
    ("name", "value", "message"),
    [
        ("rate", 0.0, "rate: got 0.0, expected a finite positive number"),
        ("max_command_age", math.inf, "max_command_age: got inf"),
        ("on_blind", "brake", "on_blind: got 'brake'"),
        ("sensor_pose", (0.0, 0.0), "sensor_pose: got (0.0, 0.0), expected three"),
        ("control_period", -0.01, "control_period: got -0.01, expected a finite number ≥ 0"),
        ("latency", math.nan, "latency: got nan, expected a finite number ≥ 0"),
    ],
)
def test_bad_parameters_raise(name: str, value: object, message: str) -> None:
    with pytest.raises(
        InvalidParameterError, match=message.replace("(", r"\(").replace(")", r"\)")
    ):
        NodeParameters(**{name: value})  # type: ignore[arg-type]


def test_parameters_from_a_lookup() -> None:
    given = {"gamma": 50, "sensor_pose": [-0.032, 0, 0], "on_blind": "raise", "rate": "20"}
    with pytest.raises(InvalidParameterError, match="~rate: got '20', expected a number"):
        parameters_from(lambda name, default: given.get(name, default))
    given["rate"] = 20
    p = parameters_from(lambda name, default: given.get(name, default))
    assert (p.gamma, p.sensor_pose, p.on_blind, p.rate) == (50.0, (-0.032, 0.0, 0.0), "raise", 20.0)
    assert set(PARAMETER_NAMES) == set(NodeParameters.__dataclass_fields__)


def test_the_control_period_is_one_over_the_rate_unless_given() -> None:
    assert NodeParameters().control_period == 1.0 / 50.0
    assert NodeParameters(rate=10.0).control_period == 0.1
    p = NodeParameters(rate=10.0, control_period=0.2, latency=0.03)
    lidar = p.make_filter()
    assert (lidar.timing.control_period, lidar.timing.latency) == (0.2, 0.03)  # type: ignore[union-attr]
    assert NodeParameters(control_period=0.0).make_filter().timing is None  # continuous
    with pytest.raises(
        InvalidParameterError, match=r"latency: got 0\.05 s with control_period = 0"
    ):
        NodeParameters(control_period=0.0, latency=0.05)
    # ~control_period defaults to 1/~rate of the rate given
    given: dict[str, object] = {"rate": 20}
    assert parameters_from(lambda name, default: given.get(name, default)).control_period == 0.05
    given.update(control_period=0, latency=0.0)
    continuous = parameters_from(lambda name, default: given.get(name, default))
    assert continuous.control_period == 0.0
    assert continuous.make_filter().timing is None
    given.update(control_period=0.1, latency=0.02)
    timed = parameters_from(lambda name, default: given.get(name, default))
    assert (timed.control_period, timed.latency) == (0.1, 0.02)


def test_a_scan_inside_d_reads_recovering_and_warns() -> None:
    from hnbf.robots.ros import NODE_STATUSES
    from hnbf.robots.ros.messages import DIAGNOSTIC_LEVELS

    assert set(DIAGNOSTIC_LEVELS) == set(NODE_STATUSES)
    assert DIAGNOSTIC_LEVELS["recovering"] == 1  # WARN, as "relaxed"
    core = SafetyNodeCore()
    core.on_nominal((0.2, 0.0), now=0.0)
    command = core.on_scan(_wall(0.15), now=0.0)  # p 0.1 m from the wall, d = 0.2 m
    assert command is not None
    assert command.h < 0.0
    assert command.status == "recovering"
    assert command.v <= 1e-6  # never further into the wall (behind it the scan is blind)
    assert command.detail.startswith("h = ")
    assert command.result is not None
    assert command.result.relaxed


def test_bad_inputs_raise() -> None:
    core = SafetyNodeCore()
    with pytest.raises(InvalidParameterError, match="nominal command: got"):
        core.on_nominal((math.nan, 0.0), now=0.0)
    with pytest.raises(InvalidParameterError, match="odometry pose: got"):
        core.on_odometry((0.0, 0.0), now=0.0)
    bad: list[object] = [
        (0.1, math.inf), [0.1, -math.inf], np.array([math.nan, 0.0]), (0.1,), (0.1, 0.0, 0.0),
        "ab", None, (0.1, "x"), [[0.1], 0.0], np.zeros(3),
    ]  # fmt: skip
    for value in bad:
        with pytest.raises(InvalidParameterError, match="nominal command: got"):
            core.on_nominal(value, now=0.0)  # type: ignore[arg-type]
    for good in ((0.1, -0.2), [0.1, -0.2], np.array([0.1, -0.2]), (np.float32(0.1), 1), (0, 0)):
        core.on_nominal(good, now=1.0)
        command = core.on_scan(LaserScan([2.0] * 8, -math.pi, math.pi / 4, 0.1, 3.0), 1.0)
        assert command is not None
        assert command.v_nominal == float(np.float64(good[0]))
        assert type(command.v_nominal) is float
        assert type(command.omega_nominal) is float


def test_split_stamp() -> None:
    assert split_stamp(12.5) == (12, 500_000_000)
    assert split_stamp(1.9999999999) == (2, 0)
    with pytest.raises(InvalidParameterError, match="expected a finite time"):
        split_stamp(-1.0)


def test_missing_ros_names_the_packages() -> None:
    from hnbf.robots.ros import ros1

    with pytest.raises(RosUnavailableError, match="apt-get install python3-rospy"):
        ros1._import("hnbf_no_such_ros_module")


def _lds_ranges(rng: np.random.Generator) -> np.ndarray[Any, Any]:
    """360 ranges [m] of 0.2–3 m, about 5 % of them +inf (no return)."""
    ranges = rng.uniform(0.2, 3.0, 360)
    ranges[rng.uniform(size=360) < 0.05] = math.inf
    return ranges


def test_a_scan_command_is_update_scan_then_filter_at_bit_for_bit() -> None:
    """Without odometry the core stores and filters a scan in one call
    (``LidarSafetyFilter.update_and_filter``): its commands, statuses and jumps are those of a
    filter that stores each scan with ``update_scan`` at the origin and then filters with
    ``filter_at``, bit for bit, for scans the one-call step takes (ordinary returns and +inf)
    and for those it leaves to the two calls (NaN, −inf, readings beyond the limits). Returns as
    near as 0.2 m put an obstacle inside the safe distance (h < 0), which the filter's compiled
    step on a new scan leaves to this full step: none of these scans is deferred (the deferred
    ones, ``filter``'s step bit for bit, are tests/robots/test_lidar_deferred.py's)."""
    core = SafetyNodeCore()
    reference = NodeParameters().make_filter()
    rng = np.random.default_rng(11)
    for k in range(40):
        ranges = _lds_ranges(rng)
        if k % 4 == 3:  # a reading the compiled classification leaves to the NumPy one
            ranges[rng.integers(360)] = float(rng.choice([math.nan, -math.inf, 9.0]))
        scan = LaserScan(ranges, -math.pi, 2 * math.pi / 360, 0.12, 3.5)
        nominal = (float(rng.uniform(0.0, 0.22)), float(rng.uniform(-1.0, 1.0)))
        now = 10.0 + 0.2 * k
        core.on_nominal(nominal, now - 0.01)
        command = core.on_scan(scan, now)
        assert core.lidar._deferred is None
        again = LaserScan(ranges, -math.pi, 2 * math.pi / 360, 0.12, 3.5)
        reference.update_scan(again, (0.0, 0.0, 0.0), time=now, warn=False, remember=False)
        expected = reference.filter_at((0.0, 0.0, 0.0), nominal, time=now)
        assert command is not None
        assert command.result is not None
        assert (command.v, command.omega) == tuple(expected.u.tolist())
        assert command.status == expected.status
        assert command.result.h == expected.h
        assert np.array_equal(command.result.active.gradients, expected.active.gradients)
    assert core.lidar.jumps == reference.jumps


def test_the_cores_jumps_are_recorded_when_read() -> None:
    """The core, which never reads a jump, leaves each scan's switch waiting in the hybrid
    barrier (at most its history of 64, the newest); read, the barrier is that of a filter that
    recorded every scan with ``update_and_filter``: the same jumps (indices 16–79 of 80
    scans: the oldest were forgotten, or never recorded), times and modes (for the full step;
    the deferred one's are tests/robots/test_lidar_deferred.py's)."""
    core = SafetyNodeCore()
    reference = NodeParameters().make_filter()
    rng = np.random.default_rng(13)
    for k in range(80):
        ranges = _lds_ranges(rng)
        now = 10.0 + 0.2 * k
        core.on_nominal((0.2, 0.3), now - 0.01)
        core.on_scan(LaserScan(ranges, -math.pi, 2 * math.pi / 360, 0.12, 3.5), now)
        again = LaserScan(ranges, -math.pi, 2 * math.pi / 360, 0.12, 3.5)
        reference.update_and_filter(again, (0.0, 0.0, 0.0), (0.2, 0.3), now, warn=False)
    hybrid = core.lidar._hybrid
    assert hybrid is not None
    waiting = hybrid._pending
    assert waiting is not None
    assert len(waiting) == 64  # every switch since the first waits, the newest 64
    assert hybrid._skipped == 15
    assert core.lidar.jumps == reference.jumps
    assert [jump.index for jump in core.lidar.jumps] == list(range(16, 80))
    assert hybrid._pending is None
    expected = reference.hybrid_barrier
    assert expected is not None
    assert hybrid.switching_times == expected.switching_times
    x = np.array([0.1, 0.0, 0.0])
    assert [hybrid._value(x, t) for t in (13.3, 20.0, 30.0)] == [
        expected._value(x, t) for t in (13.3, 20.0, 30.0)
    ]


@pytest.mark.filterwarnings("ignore:a scan has no return at all")
@pytest.mark.parametrize(("fov_degrees", "unusable"), [(360.0, math.inf), (240.0, 0.0)])
def test_a_scan_command_with_odometry_is_update_scan_then_filter_at_bit_for_bit(
    fov_degrees: float, unusable: float
) -> None:
    """With fresh odometry the core stores and filters a scan in one call too: its commands,
    statuses, rows and jumps are those of ``update_scan`` at the odometry pose (scan memory
    on) then ``filter_at`` there, bit for bit, for a 360° scan that sees every direction
    (+inf: free) and for a 240° one with invalid readings (remembered points join its own);
    with stale odometry (every fifth scan) both stop with ``"stale"``."""
    parameters = NodeParameters(velocities="none")
    core = SafetyNodeCore(parameters)
    reference = parameters.make_filter()
    rng = np.random.default_rng(12)
    fov = math.radians(fov_degrees)
    beams = 360 if fov_degrees == 360.0 else 241
    for k in range(40):
        ranges = rng.uniform(0.3, 3.0, beams)
        ranges[rng.uniform(size=beams) < 0.1] = unusable
        scan = LaserScan(ranges, -fov / 2, fov / (beams - (beams != 360)), 0.12, 3.5)
        nominal = (float(rng.uniform(0.0, 0.22)), float(rng.uniform(-1.0, 1.0)))
        now = 10.0 + 0.2 * k
        pose = (0.04 * k, 0.01 * k, 0.05 * k)
        stale = k % 5 == 4
        core.on_nominal(nominal, now - 0.01)
        core.on_odometry(pose, now - (1.0 if stale else 0.005))
        command = core.on_scan(scan, now)
        again = LaserScan(ranges, -fov / 2, fov / (beams - (beams != 360)), 0.12, 3.5)
        reference.update_scan(again, pose, time=now, warn=False)
        assert command is not None
        if stale:
            assert command.status == "stale"
            assert (command.v, command.omega) == (0.0, 0.0)
            continue
        expected = reference.filter_at(pose, nominal, time=now)
        assert command.result is not None
        assert (command.v, command.omega) == tuple(expected.u.tolist())
        assert command.status == expected.status
        assert command.detail == expected.detail
        assert command.result.h == expected.h
        assert np.array_equal(command.result.active.gradients, expected.active.gradients)
    assert core.lidar.jumps == reference.jumps


def test_a_scan_command_with_estimated_velocities_is_update_scan_then_filter_at() -> None:
    """``velocities="estimated"`` with odometry: a person-like cluster that walks 0.3 m/s
    towards the robot in front of a wall gives non-zero point velocities, and the core's
    commands, rows and jumps are those of ``update_scan`` with the same estimate
    (:func:`~hnbf.robots.scan_velocity.estimate_point_velocities` from the previous scan,
    its clusters formed again, where the core passes those of its estimate before) then
    ``filter_at``, bit for bit."""
    from hnbf.robots.scan_velocity import estimate_point_velocities

    parameters = NodeParameters(velocities="estimated")
    core = SafetyNodeCore(parameters)
    reference = parameters.make_filter()
    previous: tuple[np.ndarray, tuple[float, float, float], float] | None = None
    moving = 0
    for k in range(25):
        ranges = np.full(360, 2.5)
        ranges[175:186] = 1.6 - 0.06 * k  # the person, ahead: 0.06 m closer per 0.2 s
        now = 10.0 + 0.2 * k
        pose = (0.01 * k, 0.0, 0.0)
        core.on_nominal((0.1, 0.0), now - 0.01)
        core.on_odometry(pose, now - 0.005)
        command = core.on_scan(LaserScan(ranges, -math.pi, 2 * math.pi / 360, 0.12, 3.5), now)
        again = LaserScan(ranges, -math.pi, 2 * math.pi / 360, 0.12, 3.5)
        points = reference._scan_points(again)
        speeds = None
        if previous is not None:
            speeds = estimate_point_velocities(
                previous[0], points, now - previous[2], previous_pose=previous[1],
                current_pose=pose,
            ).velocities  # fmt: skip
            moving += bool(np.any(speeds != 0.0))
        previous = (points, pose, now)
        reference.update_scan(again, pose, time=now, warn=False, velocities=speeds)
        expected = reference.filter_at(pose, (0.1, 0.0), time=now)
        assert command is not None
        assert command.result is not None
        assert (command.v, command.omega) == tuple(expected.u.tolist())
        assert (command.status, command.detail) == (expected.status, expected.detail)
        assert np.array_equal(command.result.active.gradients, expected.active.gradients)
        assert np.array_equal(
            command.result.active.time_derivatives, expected.active.time_derivatives
        )
    assert moving > 10  # the estimate saw the person walk
    assert core.lidar.jumps == reference.jumps
