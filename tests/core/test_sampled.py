"""Sampled-data filters (issue 20): h ≥ 0 inside every held interval, not only at samples.

Every loop holds the command for one period and checks the true h at 8 points inside each
held interval. The same loops without ``control_period`` keep the control: they violate.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import hnbf
from hnbf.apps.sim.plant import integrate_unicycle
from hnbf.core.barriers.mapped import MappedBarrier
from hnbf.core.class_k import cubic, linear
from hnbf.core.sampled import LeafTable, sampled_data
from hnbf.core.systems import DoubleIntegrator, SingleIntegrator, Unicycle
from hnbf.robots.unicycle import OffsetPointMap

SUBSAMPLES = np.linspace(0.0, 1.0, 9)[1:]
PROPERTY = settings(
    max_examples=30,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
)


def integrator_loop(
    barrier: hnbf.Barrier,
    alpha: object,
    period: float,
    control_period: float | None,
    start: np.ndarray,
    goal: np.ndarray,
    speed: float | None = None,
    duration: float = 4.0,
    latency: float = 0.0,
) -> tuple[float, float]:
    """(min h over the held intervals, min h at the samples) of ẋ = u driven to ``goal``."""
    bounds = None if speed is None else ([-speed, -speed], [speed, speed])
    safety = hnbf.SafetyFilter(
        SingleIntegrator(2), barrier, alpha=alpha, input_bounds=bounds,  # type: ignore[arg-type]
        control_period=control_period, latency=latency or None, on_infeasible="relax",
    )  # fmt: skip
    x = start.astype(float)
    held = np.zeros(2)  # the command in force during the latency
    worst, at_samples = math.inf, math.inf
    delay = latency
    for _ in range(round(duration / period)):
        nominal = goal - x
        if speed is not None:
            nominal = np.clip(nominal * 4.0, -speed, speed)
        u = safety.filter(x, nominal).u
        assert np.isfinite(u).all()
        # [0, τ): the previous command; [τ, T + τ): the new one, sampled inside both.
        for s in SUBSAMPLES:
            worst = min(worst, barrier(x + s * delay * held))
        x = x + delay * held
        for s in SUBSAMPLES:
            worst = min(worst, barrier(x + s * (period - delay) * u))
        x = x + (period - delay) * u
        held = u
        at_samples = min(at_samples, barrier(x))
    return worst, at_samples


@PROPERTY
@given(
    period=st.floats(0.01, 0.5),
    gamma=st.floats(1.0, 1e4),
    cubic_alpha=st.booleans(),
    offsets=st.lists(st.floats(-0.25, 0.25), min_size=1, max_size=3),
    phase=st.floats(0.0, 1.0),
    speed=st.floats(0.3, 2.0),
)
def test_single_integrator_disks_stay_safe_inside_every_held_interval(
    period: float, gamma: float, cubic_alpha: bool, offsets: list[float], phase: float,
    speed: float,
) -> None:  # fmt: skip
    disks = [hnbf.DiskBarrier([1.0 + 0.6 * i, offset], 0.3) for i, offset in enumerate(offsets)]
    barrier = disks[0] if len(disks) == 1 else hnbf.all_of(disks)
    alpha = cubic(gamma) if cubic_alpha else linear(gamma)
    start = np.array([-0.2 * phase, 0.01])
    worst, _ = integrator_loop(
        barrier, alpha, period, period, start, np.array([3.0, 0.0]), speed, duration=3.0
    )
    assert worst >= -1e-9


@pytest.mark.parametrize(
    ("alpha", "period", "expected"),
    [(linear(1e3), 0.1, -0.009), (linear(1e3), 0.2, -0.049), (cubic(1e4), 0.2, -0.049)],
)
def test_the_continuous_filter_violates_at_the_samples_and_the_sampled_one_does_not(
    alpha: object, period: float, expected: float
) -> None:
    """The issue's measurements: the continuous filter reaches h ≈ −0.05 m² at T = 0.2 s."""
    disk = hnbf.DiskBarrier([1.0, 0.0], 0.3)
    start, goal = np.array([0.0, 0.01]), np.array([3.0, 0.0])
    _, continuous = integrator_loop(disk, alpha, period, None, start, goal)
    assert continuous < expected
    worst, _ = integrator_loop(disk, alpha, period, period, start, goal)
    assert worst >= -1e-12


def test_the_sampled_single_integrator_is_not_frozen() -> None:
    """With T set the robot still comes within 0.15 m of the disk's edge."""
    disk = hnbf.DiskBarrier([1.0, 0.0], 0.3)
    safety = hnbf.SafetyFilter(SingleIntegrator(2), disk, alpha=linear(1e3), control_period=0.2)
    x = np.array([0.0, 0.01])
    closest = math.inf
    for _ in range(40):
        x = x + 0.2 * safety.filter(x, np.array([3.0, 0.0]) - x).u
        closest = min(closest, float(np.linalg.norm(x - [1.0, 0.0])) - 0.3)
    assert 0.0 <= closest <= 0.15


@PROPERTY
@given(period=st.floats(0.02, 0.3), latency=st.floats(0.0, 0.2), gamma=st.floats(1.0, 1e4))
def test_latency_is_covered(period: float, latency: float, gamma: float) -> None:
    """The command computed at t_k acts on [t_k + τ, t_k + τ + T]; the old one before."""
    latency = min(latency, period)  # one command in flight at a time in this loop
    disks = hnbf.DiskBarrier([1.0, 0.0], 0.3) & hnbf.DiskBarrier([1.5, 0.4], 0.3)
    worst, _ = integrator_loop(
        disks, linear(gamma), period, period, np.array([0.0, 0.01]), np.array([3.0, 0.0]),
        speed=1.0, latency=latency,
    )  # fmt: skip
    assert worst >= -1e-9


def test_a_component_that_can_become_active_within_the_period_gets_its_row() -> None:
    """The composition lemma: ε' = max(ε, Θ S̄ − h) keeps the second disk's row."""
    disks = hnbf.DiskBarrier([1.0, 0.0], 0.3) & hnbf.DiskBarrier([1.0, 0.75], 0.3)
    x = np.array([0.55, 0.3])  # h₁ ≈ 0.11, h₂ ≈ 0.31
    continuous = hnbf.SafetyFilter(SingleIntegrator(2), disks, alpha=1.0)
    sampled = hnbf.SafetyFilter(
        SingleIntegrator(2), disks, alpha=1.0, control_period=0.2,
        input_bounds=([-1.0, -1.0], [1.0, 1.0]),
    )  # fmt: skip
    assert len(continuous.filter(x, [1.0, 1.0]).active) == 1
    assert len(sampled.filter(x, [1.0, 1.0]).active) == 2


def unicycle_loop(
    lidar: hnbf.LidarSafetyFilter,
    points: np.ndarray,
    pose: np.ndarray,
    nominal: tuple[float, float],
    period: float,
    duration: float = 4.0,
) -> tuple[float, int, float]:
    """Exact unicycle integration of the held command: (min true h, steps "optimal" or
    "unconstrained" while h < 0, min true h at the samples)."""
    l, d = lidar.nid_offset, lidar.safe_distance
    s = pose.astype(float)
    worst, dishonest, at_samples = math.inf, 0, math.inf
    for k in range(round(duration / period)):
        c, sn = math.cos(s[2]), math.sin(s[2])
        local = (points - s[:2]) @ np.array([[c, -sn], [sn, c]])
        omega_nom = nominal[1] * math.sin(0.7 * k * period)
        result = lidar.filter(local, (nominal[0], omega_nom))
        v, w = result.u
        true_h = float(np.min(np.sum((points - s[:2] - l * np.array([c, sn])) ** 2, 1))) - d * d
        if true_h < 0.0 and result.status in ("optimal", "unconstrained"):
            dishonest += 1
        for fraction in SUBSAMPLES:
            x, y, theta = integrate_unicycle(s, (v, w), fraction * period)
            p = np.array([x + l * math.cos(theta), y + l * math.sin(theta)])
            worst = min(worst, float(np.min(np.sum((points - p) ** 2, 1))) - d * d)
        s = np.array([x, y, theta])
        at_samples = min(at_samples, worst)
    return worst, dishonest, at_samples


def wall(offset: float, tilt: float) -> np.ndarray:
    ys = np.linspace(-1.0, 1.0, 61)
    return np.column_stack((offset + tilt * ys, ys))


@PROPERTY
@given(
    period=st.floats(0.01, 0.5),
    gamma=st.floats(1.0, 1e4),
    reverse=st.booleans(),
    speed=st.floats(0.22, 1.0),
    distance=st.floats(0.4, 1.0),
    tilt=st.floats(-0.5, 0.5),
    heading=st.floats(-0.4, 0.4),
)
def test_lidar_unicycle_stays_safe_inside_every_held_interval(
    period: float, gamma: float, reverse: bool, speed: float, distance: float, tilt: float,
    heading: float,
) -> None:  # fmt: skip
    sign = -1.0 if reverse else 1.0
    lidar = hnbf.LidarSafetyFilter(
        0.05, 0.2, gamma=gamma, input_bounds=((-speed, -2.84), (speed, 2.84)),
        control_period=period,
    )  # fmt: skip
    points = wall(sign * distance, tilt)
    worst, dishonest, _ = unicycle_loop(
        lidar, points, np.array([0.0, 0.0, heading]), (sign * speed, 1.0), period, duration=3.0
    )
    assert worst >= -1e-9
    assert dishonest == 0


def test_the_continuous_lidar_filter_collides_reversing_and_the_sampled_one_does_not() -> None:
    """Reversing into a wall at 1 m/s, T = 0.2 s, α = 10³ h: the issue's collision."""
    bounds = ((-1.0, -2.84), (1.0, 2.84))
    points = wall(-0.6, 0.0)
    start = np.array([0.0, 0.0, 0.1])
    continuous = hnbf.LidarSafetyFilter(0.05, 0.2, alpha=linear(1e3), input_bounds=bounds)
    worst, _, _ = unicycle_loop(continuous, points, start, (-1.0, 0.3), 0.2)
    assert worst < -0.03
    sampled = hnbf.LidarSafetyFilter(
        0.05, 0.2, alpha=linear(1e3), input_bounds=bounds, control_period=0.2
    )
    worst, dishonest, _ = unicycle_loop(sampled, points, start, (-1.0, 0.3), 0.2)
    assert worst >= 0.0
    assert dishonest == 0
    # Not frozen: the NID point ends within 0.15 m of the safe distance.
    assert math.sqrt(worst + 0.04) - 0.2 <= 0.15


def test_lidar_latency_and_scan_age_widen_the_margin() -> None:
    """A later command (latency, or an old scan at filter(..., time=)) brakes earlier."""
    bounds = ((-1.0, -2.84), (1.0, 2.84))
    points = wall(0.5, 0.0)
    plain = hnbf.LidarSafetyFilter(0.05, 0.2, input_bounds=bounds, control_period=0.1)
    late = hnbf.LidarSafetyFilter(0.05, 0.2, input_bounds=bounds, control_period=0.1, latency=0.1)
    assert late.filter(points, (1.0, 0.0)).u[0] < plain.filter(points, (1.0, 0.0)).u[0]
    angles = np.linspace(-math.pi, math.pi, 360, endpoint=False)
    ranges = np.where(np.abs(angles) < 0.6, 0.5 / np.maximum(np.cos(angles), 1e-3), np.inf)
    scan = hnbf.LaserScan(ranges, -math.pi, 2 * math.pi / 360, 0.12, 3.5, time=1.0)
    fresh = plain.filter(scan, (1.0, 0.0), time=1.0).u[0]
    old = plain.filter(scan, (1.0, 0.0), time=1.2).u[0]
    assert old < fresh
    with pytest.raises(hnbf.InvalidParameterError, match="at or after"):
        plain.filter(scan, (1.0, 0.0), time=0.5)


@PROPERTY
@given(
    period=st.floats(0.01, 0.3),
    gamma1=st.floats(1.0, 10.0),
    gamma2=st.floats(1.0, 1e4),
    accel=st.floats(1.0, 5.0),
    lateral=st.floats(-0.2, 0.2),
)
def test_double_integrator_higher_order_barrier_stays_safe_inside_every_held_interval(
    period: float, gamma1: float, gamma2: float, accel: float, lateral: float
) -> None:
    system = DoubleIntegrator(2)
    disk = hnbf.DiskBarrier([1.5, 0.0], 0.3)
    psi = hnbf.HigherOrderBarrier(disk, system, alphas=(gamma1, gamma2))
    bounds = ([-accel, -accel], [accel, accel])
    safety = psi.safety_filter(input_bounds=bounds, control_period=period, on_infeasible="relax")
    x = np.array([0.0, lateral, 0.0, 0.0])
    worst = math.inf
    for _ in range(round(4.0 / period)):
        p, v = x[:2], x[2:]
        nominal = np.clip(4.0 * (np.array([3.0, 0.0]) - p) - 3.0 * v, -accel, accel)
        result = safety.filter(x, nominal)
        # The premise: a feasible QP at every step (bounded braking can make ψ's row
        # infeasible, continuous or sampled; the status then says "relaxed" or "recovering").
        assume(not result.relaxed)
        a = result.u
        for fraction in SUBSAMPLES:
            tau = fraction * period
            worst = min(worst, disk(p + tau * v + 0.5 * tau * tau * a))
        x = np.concatenate([p + period * v + 0.5 * period**2 * a, v + period * a])
    assert worst >= -1e-9


def test_the_continuous_higher_order_filter_violates() -> None:
    system = DoubleIntegrator(2)
    disk = hnbf.DiskBarrier([1.5, 0.0], 0.3)
    psi = hnbf.HigherOrderBarrier(disk, system, alphas=(10.0, 1e3))
    safety = psi.safety_filter(input_bounds=([-5.0, -5.0], [5.0, 5.0]), on_infeasible="relax")
    x = np.array([0.0, 0.02, 0.0, 0.0])
    worst = math.inf
    for _ in range(50):
        p, v = x[:2], x[2:]
        a = safety.filter(x, np.clip(4.0 * (np.array([3.0, 0.0]) - p) - 3.0 * v, -5, 5)).u
        x = np.concatenate([p + 0.1 * v + 0.005 * a, v + 0.1 * a])
        worst = min(worst, disk(x[:2]))
    assert worst < -0.04


def test_outside_the_safe_set_the_status_is_recovering() -> None:
    disk = hnbf.DiskBarrier([1.0, 0.0], 0.3)
    safety = hnbf.SafetyFilter(SingleIntegrator(2), disk, alpha=1.0, control_period=0.1)
    result = safety.filter([0.8, 0.0], [0.0, 0.0])
    assert result.h < 0.0
    assert result.status == "recovering"
    assert "outside its safe set" in result.detail
    assert not result.relaxed
    assert result.u[0] < 0.0  # pushed back out
    continuous = hnbf.SafetyFilter(SingleIntegrator(2), disk, alpha=1.0)
    assert continuous.filter([0.8, 0.0], [0.0, 0.0]).status == "recovering"


def test_a_relaxed_call_outside_the_safe_set_is_recovering_and_says_relaxed() -> None:
    disk = hnbf.DiskBarrier([1.0, 0.0], 0.3)
    safety = hnbf.SafetyFilter(
        SingleIntegrator(2), disk, alpha=10.0, input_bounds=([-0.01, -0.01], [0.01, 0.01]),
        on_infeasible="relax",
    )  # fmt: skip
    result = safety.filter([0.8, 0.0], [0.0, 0.0])
    assert result.status == "recovering"
    assert result.relaxed
    assert "relaxed" in result.detail


def test_bad_timing_is_a_typed_error() -> None:
    disk = hnbf.DiskBarrier([1.0, 0.0], 0.3)
    system = SingleIntegrator(2)
    for period in (0.0, -0.1, math.nan, math.inf):
        with pytest.raises(hnbf.InvalidParameterError, match="control_period"):
            hnbf.SafetyFilter(system, disk, alpha=1.0, control_period=period)
    with pytest.raises(hnbf.InvalidParameterError, match="latency"):
        hnbf.SafetyFilter(system, disk, alpha=1.0, latency=0.1)
    with pytest.raises(hnbf.InvalidParameterError, match="latency"):
        hnbf.SafetyFilter(system, disk, alpha=1.0, control_period=0.1, latency=-0.1)
    assert sampled_data(None, None) is None


def test_a_user_barrier_without_a_hessian_bound_is_refused_by_name() -> None:
    def value(x: np.ndarray) -> float:
        return float(x[0] ** 2 + x[1] ** 2 - 0.25)

    def gradient(x: np.ndarray) -> np.ndarray:
        return 2.0 * x

    user = hnbf.SmoothBarrier(value, gradient, 2)
    with pytest.raises(hnbf.InvalidParameterError, match="hessian_bound"):
        hnbf.SafetyFilter(SingleIntegrator(2), user, alpha=1.0, control_period=0.1)
    bounded = hnbf.SmoothBarrier(value, gradient, 2, hessian_bound=2.0)
    safety = hnbf.SafetyFilter(
        SingleIntegrator(2), ~bounded, alpha=1.0, control_period=0.1,
        input_bounds=([-1.0, -1.0], [1.0, 1.0]),
    )  # fmt: skip
    x = np.array([0.3, 0.0])  # inside the keep-in disk of radius 0.5
    worst = math.inf
    for _ in range(40):
        u = safety.filter(x, [1.0, 0.0]).u
        for fraction in SUBSAMPLES:
            worst = min(worst, 0.25 - float(np.sum((x + 0.1 * fraction * u) ** 2)))
        x = x + 0.1 * u
    assert worst >= -1e-9
    with pytest.raises(hnbf.InvalidParameterError, match="hessian_bound"):
        hnbf.SmoothBarrier(value, gradient, 2, hessian_bound=-1.0)


def test_unbounded_inputs_are_refused_where_the_margin_needs_them() -> None:
    disks = hnbf.DiskBarrier([1.0, 0.0], 0.3) & hnbf.DiskBarrier([1.0, 1.0], 0.3)
    safety = hnbf.SafetyFilter(SingleIntegrator(2), disks, alpha=1.0, control_period=0.1)
    with pytest.raises(hnbf.InvalidParameterError, match="input_bounds"):
        safety.filter([0.0, 0.0], [1.0, 0.0])
    # One exclusion disk under ẋ = u needs no bound: its row has no curvature against it.
    single = hnbf.SafetyFilter(
        SingleIntegrator(2), hnbf.DiskBarrier([1.0, 0.0], 0.3), alpha=1.0, control_period=0.1
    )
    assert single.filter([0.0, 0.0], [1.0, 0.0]).status == "optimal"
    with pytest.raises(hnbf.InvalidParameterError, match="input_bounds"):
        hnbf.LidarSafetyFilter(0.05, 0.2, control_period=0.1)


def test_leaves_without_known_bounds_are_refused() -> None:
    mapped = MappedBarrier(hnbf.DiskBarrier([1.0, 0.0], 0.3), OffsetPointMap(0.05))
    with pytest.raises(hnbf.InvalidParameterError, match="curvature"):
        hnbf.SafetyFilter(Unicycle(), mapped, alpha=1.0, control_period=0.1)
    walking = hnbf.MovingDiskBarrier(lambda t: np.array([t, 0.0]), 0.3)
    with pytest.raises(hnbf.InvalidParameterError, match="callable centre"):
        LeafTable(walking)


def test_the_curvature_table_follows_negations() -> None:
    table = LeafTable(
        hnbf.DiskBarrier([0.0, 0.0], 1.0) & ~hnbf.DiskBarrier([0.0, 0.0], 3.0)
        | hnbf.HalfSpaceBarrier([1.0, 0.0], 0.0)
    )
    assert table.components == 3
    lower, upper, _ = table.arrays(((0, 0), (0, 1), (1,)))
    assert lower.tolist() == [0.0, 2.0, 0.0]  # an exclusion disk has no curvature against it
    assert upper.tolist() == [2.0, 2.0, 0.0]


def test_control_period_none_is_the_continuous_filter() -> None:
    disks = hnbf.DiskBarrier([1.0, 0.0], 0.3) & hnbf.PointSetBarrier([[1.0, 0.5]], 0.2)
    plain = hnbf.SafetyFilter(SingleIntegrator(2), disks, alpha=cubic(100.0), eps=0.1)
    none = hnbf.SafetyFilter(
        SingleIntegrator(2), disks, alpha=cubic(100.0), eps=0.1, control_period=None
    )
    rng = np.random.default_rng(3)
    for _ in range(50):
        x, u = rng.uniform(-1, 2, 2), rng.uniform(-1, 1, 2)
        a, b = plain.filter(x, u), none.filter(x, u)
        assert a.u.tobytes() == b.u.tobytes()
        assert a.status == b.status
    assert none.control_period is None
    assert none.latency == 0.0


def test_a_walking_disk_is_avoided_inside_every_held_interval() -> None:
    """A constant-velocity moving disk: S_i and M_i take its speed w_i into account."""
    walker = hnbf.MovingDiskBarrier(([2.0, 0.0], [-0.5, 0.0]), 0.3)
    barrier = walker & hnbf.DiskBarrier([0.0, 2.0], 0.3)
    period = 0.2
    safety = hnbf.SafetyFilter(
        SingleIntegrator(2), barrier, alpha=1e3, control_period=period,
        input_bounds=([-1.0, -1.0], [1.0, 1.0]),
    )  # fmt: skip
    x, worst = np.zeros(2), math.inf
    for k in range(40):
        t = k * period
        u = safety.filter(x, [0.0, 0.0], t=t).u
        for fraction in SUBSAMPLES:
            worst = min(worst, barrier(x + fraction * period * u, t + fraction * period))
        x = x + period * u
    assert worst >= -1e-9


def test_hybrid_modes_get_their_own_curvature_tables() -> None:
    hybrid = hnbf.HybridBarrier(0.0, dim=2)
    hybrid.switch(0.0, hnbf.PointSetBarrier([[1.0, 0.0], [1.0, 0.5]], 0.3), 1e3, [0.0, 0.0])
    safety = hnbf.SafetyFilter(
        SingleIntegrator(2), hybrid, alpha=1e3, control_period=0.2,
        input_bounds=([-1.0, -1.0], [1.0, 1.0]),
    )  # fmt: skip
    first = safety.filter([0.5, 0.0], [1.0, 0.0], t=0.1)
    assert first.active.leaves == ((0,), (1,))  # the second point could be reached within T
    hybrid.switch(1.0, ~hnbf.DiskBarrier([0.5, 0.0], 1.0), 1e3, [0.5, 0.0])  # keep-in
    second = safety.filter([1.4, 0.0], [1.0, 0.0], t=1.1)
    # Keep-in curvature: ½T·2‖u‖² = 0.2·2 with ‖ū‖ = √2, subtracted from min(α, h/T).
    h = 1.0 - 0.81
    assert second.u[0] == pytest.approx((min(1e3 * h, h / 0.2) - 0.2 * 2.0) / 1.8)


def test_lidar_moving_points_under_sampling() -> None:
    """A point walking at the robot with its velocity given: h ≥ 0 inside every interval."""
    lidar = hnbf.LidarSafetyFilter(
        0.05, 0.2, gamma=1e4, input_bounds=((-0.22, -2.84), (0.22, 2.84)), control_period=0.2
    )
    point = np.array([1.0, 0.0])
    velocity = np.array([-0.15, 0.0])
    s, worst = np.zeros(3), math.inf
    for _ in range(30):
        c, sn = math.cos(s[2]), math.sin(s[2])
        local = ((point - s[:2]) @ np.array([[c, -sn], [sn, c]]))[None, :]
        speed = (velocity @ np.array([[c, -sn], [sn, c]]))[None, :]
        v, w = lidar.filter(local, (0.0, 0.0), velocities=speed).u
        for fraction in SUBSAMPLES:
            tau = fraction * 0.2
            x, y, theta = integrate_unicycle(s, (v, w), tau)
            p = np.array([x + 0.05 * math.cos(theta), y + 0.05 * math.sin(theta)])
            worst = min(worst, float(np.sum((point + tau * velocity - p) ** 2)) - 0.04)
        s = np.array([x, y, theta])
        point = point + 0.2 * velocity
    assert worst >= -1e-9


def test_a_nan_barrier_is_named_as_nan_under_sampling_too() -> None:
    """An absurd disk (radius 1e200: ∞ − ∞ = NaN at x) is the typed NaN error of the
    continuous filter, not "an unbounded margin" (which it read as before)."""
    absurd = hnbf.DiskBarrier([1e200, 0.0], 1e200)
    safety = hnbf.SafetyFilter(
        SingleIntegrator(2), absurd, alpha=1.0, control_period=0.1,
        input_bounds=([-1.0, -1.0], [1.0, 1.0]),
    )  # fmt: skip
    with pytest.raises(hnbf.InvalidParameterError, match="barrier value is NaN"):
        safety.filter([0.0, 0.0], [1.0, 0.0])


def test_lidar_rows_and_build_are_the_sampled_rows_the_filter_solves() -> None:
    """rows() and build() describe the QP that filter() solves, with control_period too."""
    from hnbf.backends import solve as solve_problem

    bounds = ((-1.0, -2.84), (1.0, 2.84))
    points = wall(0.45, 0.2)
    sampled = hnbf.LidarSafetyFilter(0.05, 0.2, input_bounds=bounds, control_period=0.2)
    continuous = hnbf.LidarSafetyFilter(0.05, 0.2, input_bounds=bounds)
    _, _, b = sampled.rows(points)
    _, _, b_continuous = continuous.rows(points)
    assert (b > b_continuous).any()  # the margin asks for more
    problem = sampled.build(points, (1.0, 0.3))
    independent = solve_problem(problem, "quadprog")
    np.testing.assert_allclose(sampled.filter(points, (1.0, 0.3)).u, independent.x, atol=1e-7)
