"""Fail-safe behaviour of LidarSafetyFilter (issue 11): blind, stale, bounded memory, overflow.

Each case of the issue's list ends in a typed error or in a finite command with an explicit
status, never in the nominal command reported as "optimal".
"""

from __future__ import annotations

import math
import tracemalloc
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import hnbf
from hnbf import LaserScan, LidarSafetyFilter
from hnbf.errors import InvalidParameterError, SensorError, SensorWarning
from hnbf.robots.lidar import TURTLEBOT3_INPUT_BOUNDS

OFFSET, SAFE = 0.05, 0.2
FORWARD = (0.2, 0.0)
BEAMS = 360


def lds(ranges: np.ndarray, **kwargs: object) -> LaserScan:
    """A TurtleBot3 LDS-01-like scan: 360 beams at 1°, 0.12–3.5 m, beam 0 forward."""
    return LaserScan(
        ranges,
        angle_min=0.0,
        angle_increment=2.0 * math.pi / BEAMS,
        range_min=0.12,
        range_max=3.5,
        **kwargs,  # type: ignore[arg-type]
    )


def front(width_deg: float) -> np.ndarray:
    """Mask of the beams within ±width_deg of forward."""
    angles = np.degrees(np.arange(BEAMS) * 2.0 * math.pi / BEAMS)
    return (angles <= width_deg) | (angles >= 360.0 - width_deg)


def lidar(**kwargs: object) -> LidarSafetyFilter:
    return LidarSafetyFilter(OFFSET, SAFE, input_bounds=TURTLEBOT3_INPUT_BOUNDS, **kwargs)  # type: ignore[arg-type]


# ------------------------------------------------------------------------------- blindness
def test_all_nan_scan_stops_the_robot_and_is_no_admissible_jump() -> None:
    scan = lds(np.full(BEAMS, np.nan), time=0.0)
    safety = lidar()
    with pytest.warns(SensorWarning, match="blind scan: 0 of 360"):
        jump = safety.update_scan(scan, np.zeros(3))
    assert jump.admissible is None
    assert jump.value is None
    result = safety.filter_at(np.zeros(3), FORWARD)
    assert result.status == "blind"
    assert result.fail_safe
    np.testing.assert_array_equal(result.u, [0.0, 0.0])
    assert math.isnan(result.h)
    assert "0 of 360 beams usable" in result.detail
    direct = safety.filter(scan, FORWARD)
    assert direct.status == "blind"
    assert not direct.u.any()


def test_blind_policies_raise_and_ignore() -> None:
    scan = lds(np.full(BEAMS, np.nan))
    with pytest.raises(SensorError, match="blind scan") as caught:
        lidar(on_blind="raise").filter(scan, FORWARD)
    assert caught.value.status == "blind"
    assert isinstance(caught.value, hnbf.HNBFError)
    with pytest.warns(SensorWarning, match="on_blind='ignore'"):
        ignored = lidar(on_blind="ignore").filter(scan, FORWARD)
    # Nothing is visible, so the QP is unconstrained, but the status still says why.
    assert ignored.status == "blind"
    assert ignored.detail
    np.testing.assert_array_equal(ignored.u, FORWARD)


def test_blindness_is_judged_in_the_direction_of_travel() -> None:
    ranges = np.full(BEAMS, 2.0)
    ranges[front(80.0)] = np.nan  # the front is dark, the back (±100°) sees a wall
    scan = lds(ranges)
    safety = lidar()
    assert safety.filter(scan, FORWARD).status == "blind"
    backwards = safety.filter(scan, (-0.2, 0.0))
    assert backwards.status in ("optimal", "unconstrained")
    np.testing.assert_allclose(backwards.u, (-0.2, 0.0))
    # Dark beyond ±90°, an unseen direction lies behind too: no reverse (test_unseen.py).
    ranges[front(100.0)] = np.nan
    assert safety.filter(lds(ranges), (-0.2, 0.0)).u[0] == 0.0


def test_negative_infinity_in_front_is_an_obstacle_at_range_min() -> None:
    # REP 117: -inf is "closer than range_min". The filter used to drop those beams and
    # drive forward at full speed into the object.
    ranges = np.full(BEAMS, np.inf)
    ranges[front(20.0)] = -np.inf
    scan = lds(ranges)
    result = lidar().filter(scan, FORWARD)
    assert result.status == "recovering"  # filtered, never blind; h < 0 says so
    assert result.u[0] <= 1e-9  # never forward into the object
    assert result.h < 0.0  # p is within d of the point at range_min


@pytest.mark.parametrize("rule", ["invalid", "obstacle"])
def test_zeros_below_range_min_never_pass_as_free_space(rule: str) -> None:
    ranges = np.full(BEAMS, np.inf)
    ranges[front(95.0)] = 0.0  # a driver's "no return" code, or an object too close
    scan = lds(ranges, below_min=rule)
    result = lidar().filter(scan, FORWARD)
    if rule == "invalid":  # invalid beams: the front is blind, stop
        assert result.status == "blind"
        np.testing.assert_array_equal(result.u, [0.0, 0.0])
    else:  # obstacle points at range_min in front, within d: no forward motion
        assert result.status == "recovering"
        assert result.h < 0.0
        assert result.u[0] <= 1e-9


def test_a_healthy_scan_is_not_blind_and_unchanged() -> None:
    ranges = np.full(BEAMS, np.inf)
    ranges[front(10.0)] = 0.4
    scan = lds(ranges)
    result = lidar().filter(scan, FORWARD)
    assert result.status == "optimal"
    assert not result.detail
    reference = lidar(min_usable_fraction=0.0).filter(scan.points(), FORWARD)
    np.testing.assert_allclose(result.u, reference.u, atol=1e-12)


# ------------------------------------------------------------------------------- staleness
def test_a_stale_scan_stops_the_robot() -> None:
    ranges = np.full(BEAMS, 3.0)
    safety = lidar(max_scan_age=0.5)
    safety.update_scan(lds(ranges, time=10.0), np.zeros(3))
    fresh = safety.filter_at(np.zeros(3), FORWARD, time=10.3)
    assert fresh.status in ("optimal", "unconstrained")
    stale = safety.filter_at(np.zeros(3), FORWARD, time=10.6)
    assert stale.status == "stale"
    assert "0.6 s old" in stale.detail
    np.testing.assert_array_equal(stale.u, [0.0, 0.0])
    # Without a time the caller has not asked for an age check: never stale.
    assert safety.filter_at(np.zeros(3), FORWARD).status != "stale"
    with pytest.raises(InvalidParameterError, match="at or after"):
        safety.filter_at(np.zeros(3), FORWARD, time=9.0)


def test_stale_policies_and_a_scan_without_time() -> None:
    safety = lidar(on_blind="raise")
    safety.update_scan(lds(np.full(BEAMS, 3.0), time=0.0), np.zeros(3))
    with pytest.raises(SensorError, match="stale") as caught:
        safety.filter_at(np.zeros(3), FORWARD, time=2.0)
    assert caught.value.status == "stale"
    untimed = lidar()
    untimed.update_scan(np.array([[2.0, 0.0]]), np.zeros(3))
    with pytest.raises(InvalidParameterError, match="has none"):
        untimed.filter_at(np.zeros(3), FORWARD, time=1.0)
    ignored = lidar(on_blind="ignore")
    ignored.update_scan(lds(np.full(BEAMS, 0.3), time=0.0), np.zeros(3))
    with pytest.warns(SensorWarning, match="stale"):
        result = ignored.filter_at(np.zeros(3), FORWARD, time=2.0)
    assert result.status == "stale"
    assert result.u[0] < 0.2


def test_an_explicit_scan_is_never_stale() -> None:
    safety = lidar(max_scan_age=0.1)
    assert safety.filter(lds(np.full(BEAMS, 3.0), time=-100.0), FORWARD).status != "stale"


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"on_blind": "brake"}, "on_blind"),
        ({"max_scan_age": 0.0}, "max_scan_age"),
        ({"max_scan_age": math.nan}, "max_scan_age"),
        ({"history": 0}, "history"),
        ({"history": True}, "history"),
        ({"min_usable_fraction": 1.5}, "min_usable_fraction"),
        ({"blind_sector": 4.0}, "blind_sector"),
        ({"sensor_pose": (0.1, 0.0)}, "sensor_pose"),
    ],
)
def test_bad_fail_safe_parameters_raise(kwargs: dict[str, object], match: str) -> None:
    with pytest.raises(hnbf.HNBFError, match=match):
        lidar(**kwargs)


# -------------------------------------------------------------------------- sensor pose
@settings(max_examples=40, deadline=None)
@given(
    x=st.floats(-0.2, 0.2),
    y=st.floats(-0.2, 0.2),
    yaw=st.floats(-math.pi, math.pi),
    seed=st.integers(0, 2**32 - 1),
)
def test_sensor_pose_equals_points_moved_into_the_robot_frame(
    x: float, y: float, yaw: float, seed: int
) -> None:
    rng = np.random.default_rng(seed)
    ranges = rng.uniform(0.2, 1.0, BEAMS)
    points = lds(ranges).points()
    cos, sin = math.cos(yaw), math.sin(yaw)
    moved = np.column_stack(
        (x + cos * points[:, 0] - sin * points[:, 1], y + sin * points[:, 0] + cos * points[:, 1])
    )
    u_nom = (float(rng.uniform(-0.22, 0.22)), float(rng.uniform(-2.0, 2.0)))
    expected = lidar().filter(moved, u_nom)
    on_filter = lidar(sensor_pose=(x, y, yaw)).filter(lds(ranges), u_nom)
    on_scan = lidar().filter(lds(ranges, sensor_pose=(x, y, yaw)), u_nom)
    for result in (on_filter, on_scan):
        assert result.status == expected.status
        np.testing.assert_allclose(result.u, expected.u, atol=1e-9)


def test_two_different_mount_poses_are_refused() -> None:
    scan = lds(np.full(BEAMS, 2.0), sensor_pose=(0.08, 0.0, 0.0))
    with pytest.raises(InvalidParameterError, match="one mount pose"):
        lidar(sensor_pose=(0.0, 0.05, 0.0)).filter(scan, FORWARD)


# -------------------------------------------------------------------------- memory, overflow
@pytest.mark.slow
def test_memory_is_flat_over_100000_scans() -> None:
    safety = lidar(history=8)
    scan = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.5]])
    pose = np.zeros(3)

    def run(count: int, start: int) -> None:
        for k in range(start, start + count):
            safety.update_scan(scan, pose, time=float(k), warn=False)

    run(2_000, 0)  # warm-up: caches, the first modes
    tracemalloc.start()
    run(10_000, 2_000)
    after_10k = tracemalloc.get_traced_memory()[0]
    run(88_000, 12_000)
    after_100k = tracemalloc.get_traced_memory()[0]
    tracemalloc.stop()
    assert len(safety.jumps) == 8
    assert safety.jumps[-1].index == 99_999
    assert safety.hybrid_barrier is not None
    assert len(safety.hybrid_barrier) == 8
    # The old filter kept every mode: about 6 kB per scan, 540 MB more here.
    assert after_100k - after_10k < 64_000, (after_10k, after_100k)


def test_history_none_keeps_every_mode() -> None:
    safety = lidar(history=None)
    for k in range(100):
        safety.update_scan(np.array([[1.0, 0.0]]), np.zeros(3), time=float(k))
    assert len(safety.jumps) == 100


@pytest.mark.parametrize("points", [[[1e30, 0.0]], [[1e60, -1e60], [0.5, 0.1]]])
def test_far_points_give_a_finite_command(points: list[list[float]]) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no numpy overflow warning either
        result = lidar().filter(np.array(points), FORWARD)
    assert np.isfinite(result.u).all()
    assert result.status in ("optimal", "unconstrained")
    if len(points) == 1:
        np.testing.assert_array_equal(result.u, FORWARD)


@pytest.mark.parametrize("points", [[[1e150, 0.0]], [[1e300, -1e300]], [[np.inf, 0.0]]])
def test_absurd_points_raise_a_typed_error(points: list[list[float]]) -> None:
    # It used to raise a bare OverflowError from α(h) = γh³.
    with pytest.raises(InvalidParameterError, match="at most 1e"):
        lidar().filter(np.array(points), FORWARD)


# -------------------------------------------------------------------------- diagnostics
def test_relative_degree_two_is_named_in_words() -> None:
    # A double integrator x = (p, v) in R² with a barrier on the position only: ∇h g = 0.
    system = hnbf.core.systems.ControlAffine(
        lambda x: np.array([x[2], x[3], 0.0, 0.0]),
        lambda x: np.vstack([np.zeros((2, 2)), np.eye(2)]),
        state_dim=4,
        input_dim=2,
    )
    wall = hnbf.HalfSpaceBarrier([-1.0, 0.0, 0.0, 0.0], -1.0)  # h = 1 − x ≥ 0
    filter_ = hnbf.SafetyFilter(system, wall, alpha=1.0)
    ok = filter_.filter([0.0, 0.0, 0.0, 0.0], [1.0, 0.0])
    assert "relative degree ≥ 2" in ok.detail  # the filter cannot act: it says so
    with pytest.raises(hnbf.InfeasibleError, match="relative degree ≥ 2"):
        filter_.filter([0.9, 0.0, 5.0, 0.0], [1.0, 0.0])  # ḣ = −5 < −α(h): no input helps


def test_validate_catches_a_wrong_sign_gradient() -> None:
    disk = hnbf.SmoothBarrier(
        lambda x: float(x @ x - 1.0),
        gradient=lambda x: -2.0 * x,  # wrong sign
        dim=2,
    )
    system = hnbf.core.systems.SingleIntegrator(2)
    quiet = hnbf.SafetyFilter(system, disk, alpha=1.0)
    assert quiet.filter([1.5, 0.0], [-1.0, 0.0]).status == "optimal"  # silently wrong
    checked = hnbf.SafetyFilter(system, disk, alpha=1.0, validate=True)
    with pytest.raises(hnbf.BarrierDerivativeError):
        checked.filter([1.5, 0.0], [-1.0, 0.0])
    with pytest.raises(InvalidParameterError, match="validate"):
        hnbf.SafetyFilter(system, disk, alpha=1.0, validate=1)  # type: ignore[arg-type]


@pytest.mark.parametrize("bad", [[10**400, 0.0], np.array([0.1 + 1j, 0.0])])
def test_huge_ints_and_complex_commands_raise_a_typed_error(bad: object) -> None:
    # They used to escape as a bare OverflowError, or pass with a ComplexWarning.
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(InvalidParameterError, match="u_nom"):
            lidar().filter(np.array([[1.0, 0.0]]), bad)  # type: ignore[arg-type]


def test_a_solver_reported_residual_never_accepts_a_non_finite_command() -> None:
    from hnbf.core.filtering.qp import accepts_reported

    # The planar kernel measures its residual in w = G(u − u_nom); forming u can overflow.
    assert accepts_reported(np.array([0.1, 0.0]), 0.0)
    assert not accepts_reported(np.array([math.inf, 0.0]), 0.0)
    assert not accepts_reported(np.array([0.1, math.nan]), 0.0)
    assert not accepts_reported(np.array([0.1, 0.0]), None)
    assert not accepts_reported(np.array([0.1, 0.0]), 1e-3)
