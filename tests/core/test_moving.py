"""Moving obstacles (issue 14): exact ∂h/∂t leaves, composition, and closed-loop safety.

The closed-loop tolerance. A single integrator x_{k+1} = x_k + Δt u_k among obstacles moving at
constant velocity v_i: every component h_i = ‖x − m_i(t)‖² − r² obeys, exactly,

    h_i(k+1) = h_i(k) + Δt (∇h_iᵀ u_k + ∂h_i/∂t) + Δt² ‖u_k − v_i‖²  ≥  h_i(k) + Δt ḣ_i(k).

With every component a row (ε above any h), the QP gives ḣ_i(k) ≥ −γ h(k) − r_k, where r_k
is the filter's reported residual (the accepted violation of its rows, in their units). So
h(k+1) ≥ (1 − γΔt) h(k) − Δt r_k, and from h(0) ≥ 0 with γΔt ≤ 1, h(k) ≥ −Δt Σ_j r_j. The
tolerance is that sum plus 1e-12 for the rounding of the evaluated h (values of order 10 m²,
a few ulps each). Without ∂h/∂t the first inequality loses Δt ∂h_i/∂t, which is negative when
the obstacle approaches: the same loop runs into the obstacle.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

import hnbf
from hnbf.core.class_k import linear
from hnbf.core.systems import SingleIntegrator

GAMMA = 5.0
DT = 0.01
STEPS = 300
EVERY_ROW = 1e12  # ε above any h: every component is a row (see the module docstring)
ROUNDING = 1e-12

coordinate = st.floats(-2.0, 2.0, allow_nan=False)
speed = st.floats(-1.0, 1.0, allow_nan=False)


def _closed_loop(
    barrier: hnbf.Barrier,
    truth: Callable[[np.ndarray, float], float],
    goal: np.ndarray,
    may_relax: bool = False,
) -> tuple[float, float]:
    """Run the filter from x = 0 towards ``goal``; (min of the true h, the derived tolerance).

    ``may_relax``: obstacles that can close in on the robot from two sides (a moving point
    squeezing it against another) empty the safe set, and the QP is then infeasible: the
    filter relaxes it (status ``"relaxed"``, or ``"recovering"`` below h = 0), and its
    residual, the accepted violation, enters the tolerance as any residual does. Otherwise
    every QP is feasible (one obstacle: an unbounded single integrator always outruns it)."""
    safety = hnbf.SafetyFilter(
        SingleIntegrator(2), barrier, alpha=linear(GAMMA), eps=EVERY_ROW, on_infeasible="relax"
    )
    x = np.zeros(2)
    lowest, tolerance = truth(x, 0.0), ROUNDING
    for step in range(STEPS):
        t = step * DT
        direction = goal - x
        u_nom = direction / max(1.0, float(np.linalg.norm(direction)))
        result = safety.filter(x, u_nom, t)
        # Feasible unless may_relax; "recovering" exactly where the filter's h < 0.
        assert may_relax or not result.relaxed
        solved = ("relaxed",) if result.relaxed else ("optimal", "unconstrained")
        expected = ("recovering",) if result.h < 0.0 else solved
        assert result.status in expected
        tolerance += DT * result.residual
        x = x + DT * result.u
        lowest = min(lowest, truth(x, t + DT))
    return lowest, tolerance


def _static(barrier: hnbf.Barrier) -> hnbf.SmoothBarrier:
    """The same h(x, t) written without its ∂h/∂t: the mistake of issue 14."""
    assert isinstance(barrier, hnbf.core.barriers.SmoothLeaf)
    return hnbf.SmoothBarrier(
        barrier.value, barrier.gradient, dim=barrier.dim, time_varying=True, name="no dh/dt"
    )


# ---------------------------------------------------------------------------- the leaves
def test_constant_velocity_disk_is_exact() -> None:
    disk = hnbf.MovingDiskBarrier(([1.0, 0.0], [-0.2, 0.1]), 0.3, t0=1.0)
    x, t = np.array([0.2, -0.4]), 2.5
    c = np.array([1.0 - 0.2 * 1.5, 0.1 * 1.5])
    assert disk.value(x, t) == pytest.approx(float((x - c) @ (x - c)) - 0.09, abs=1e-15)
    np.testing.assert_allclose(disk.gradient(x, t), 2.0 * (x - c), atol=1e-15)
    assert disk.time_derivative(x, t) == pytest.approx(-2.0 * (x - c) @ [-0.2, 0.1], abs=1e-15)
    np.testing.assert_array_equal(disk.hessian(x, t), 2.0 * np.eye(2))


def test_callable_center_with_and_without_velocity() -> None:
    def center(t: float) -> np.ndarray:
        return np.array([math.cos(t), math.sin(t)])

    def velocity(t: float) -> np.ndarray:
        return np.array([-math.sin(t), math.cos(t)])

    exact = hnbf.MovingDiskBarrier(center, 0.3, velocity=velocity)
    differenced = hnbf.MovingDiskBarrier(center, 0.3)
    x = np.array([0.5, -0.2])
    for t in (0.0, 0.7, 12.0):
        assert differenced.time_derivative(x, t) == pytest.approx(
            exact.time_derivative(x, t), abs=1e-9
        )
        np.testing.assert_allclose(differenced.acceleration(t), -center(t), atol=1e-6)


def test_check_barrier_verifies_moving_leaves_and_catches_a_missing_dhdt() -> None:
    rng = np.random.default_rng(3)
    states, times = rng.normal(size=(25, 2)), rng.uniform(-3.0, 3.0, 25)
    disk = hnbf.MovingDiskBarrier(([1.0, 0.0], [-0.4, 0.3]), 0.3)
    circling = hnbf.MovingDiskBarrier(lambda t: [math.cos(t), math.sin(2 * t)], 0.2)
    points = hnbf.MovingPointSetBarrier([[1.0, 0.0], [0.0, 2.0]], [[0.1, 0.0], [0.0, -0.3]], 0.2)
    for barrier in (disk, circling, points, (disk & ~points) | circling):
        assert hnbf.check_barrier(barrier, states, times).ok, barrier
    check = hnbf.check_barrier(_static(disk), states, times)
    assert not check.ok
    assert check.worst is not None
    assert check.worst.quantity == "time_derivative"


def test_moving_point_set_rows_and_rule_match_the_disks() -> None:
    points = np.array([[1.0, 0.0], [0.0, 1.1], [-3.0, 0.0]])
    velocities = np.array([[0.1, 0.0], [0.0, -0.3], [0.2, 0.2]])
    moving = hnbf.MovingPointSetBarrier(points, velocities, 0.2, t0=0.5)
    disks = hnbf.all_of(
        hnbf.MovingDiskBarrier((m, v), 0.2, t0=0.5) for m, v in zip(points, velocities, strict=True)
    )
    x, t = np.array([0.1, 0.2]), 1.3
    for eps in (0.0, 0.3, 100.0):
        ours, theirs = moving.almost_active(x, t, eps), disks.almost_active(x, t, eps)
        assert [leaf[-1] for leaf in ours.leaves] == [leaf[-1] for leaf in theirs.leaves]
        np.testing.assert_allclose(ours.values, theirs.values, atol=1e-14)
        np.testing.assert_allclose(ours.gradients, theirs.gradients, atol=1e-14)
        np.testing.assert_allclose(ours.time_derivatives, theirs.time_derivatives, atol=1e-14)
    negated = ~moving
    rows = negated.almost_active(x, t, 100.0)
    np.testing.assert_allclose(rows.time_derivatives, -theirs.time_derivatives, atol=1e-14)
    np.testing.assert_allclose(moving.points_at(t), points + velocities * 0.8)
    empty = hnbf.MovingPointSetBarrier(np.zeros((0, 2)), np.zeros((0, 2)), 0.2)
    assert empty.value(x) == math.inf
    assert len(empty.almost_active(x, 0.0, 1.0)) == 0


def test_invalid_arguments_say_what_was_expected() -> None:
    with pytest.raises(hnbf.InvalidParameterError, match="expected a pair"):
        hnbf.MovingDiskBarrier(3.0, 0.2)  # type: ignore[arg-type]
    with pytest.raises(hnbf.DimensionError, match="expected the same"):
        hnbf.MovingDiskBarrier(([0.0, 0.0], [1.0, 0.0, 0.0]), 0.2)
    with pytest.raises(hnbf.InvalidParameterError, match="only with a callable"):
        hnbf.MovingDiskBarrier(([0.0, 0.0], [1.0, 0.0]), 0.2, velocity=lambda t: [0.0, 0.0])
    broken = hnbf.MovingDiskBarrier(lambda t: [0.0, 0.0] if t < 1.0 else [math.nan, 0.0], 0.2)
    with pytest.raises(hnbf.InvalidParameterError, match="expected a finite array"):
        broken.value([1.0, 1.0], 2.0)
    with pytest.raises(hnbf.DimensionError, match="expected the points'"):
        hnbf.MovingPointSetBarrier([[0.0, 0.0]], [[0.0, 0.0, 0.0]], 0.2)


# ---------------------------------------------------------------------------- closed loop
@given(
    center=st.tuples(coordinate, coordinate),
    velocity=st.tuples(speed, speed),
    radius=st.floats(0.1, 0.6),
    goal=st.tuples(coordinate, coordinate),
)
def test_moving_disk_closed_loop_keeps_h_above_the_derived_tolerance(
    center: tuple[float, float],
    velocity: tuple[float, float],
    radius: float,
    goal: tuple[float, float],
) -> None:
    disk = hnbf.MovingDiskBarrier((center, velocity), radius)
    assume(disk.value([0.0, 0.0], 0.0) >= 0.0)
    lowest, tolerance = _closed_loop(disk, disk.value, np.array(goal))
    assert lowest >= -tolerance


@given(
    points=st.lists(st.tuples(coordinate, coordinate), min_size=1, max_size=4),
    velocity=st.lists(st.tuples(speed, speed), min_size=4, max_size=4),
    radius=st.floats(0.1, 0.4),
    goal=st.tuples(coordinate, coordinate),
)
def test_moving_point_set_closed_loop_keeps_h_above_the_derived_tolerance(
    points: list[tuple[float, float]],
    velocity: list[tuple[float, float]],
    radius: float,
    goal: tuple[float, float],
) -> None:
    obstacles = hnbf.MovingPointSetBarrier(points, velocity[: len(points)], radius)
    assume(obstacles.value([0.0, 0.0], 0.0) >= 0.0)
    lowest, tolerance = _closed_loop(
        obstacles, obstacles.value, np.array(goal), may_relax=len(points) > 1
    )
    assert lowest >= -tolerance


def test_a_robot_squeezed_between_two_points_is_relaxed_and_within_the_tolerance() -> None:
    """The case a random sweep found (``HYPOTHESIS_PROFILE=dev``, seed 777): a point driving at
    1 m/s towards a static one 2 m away, the robot between them. Once the gap is under 2r
    no state is safe: the QP is infeasible, relaxed and reported so (never "optimal"), and
    h stays above the tolerance its reported violations give."""
    obstacles = hnbf.MovingPointSetBarrier(
        [(1.0, 0.0), (-1.0, 0.0)], [(-1.0, 0.0), (0.0, 0.0)], 0.25
    )
    lowest, tolerance = _closed_loop(obstacles, obstacles.value, np.zeros(2), may_relax=True)
    assert lowest < 0.0  # the squeeze: no command keeps h ≥ 0
    assert lowest >= -tolerance
    with pytest.raises(AssertionError):
        _closed_loop(obstacles, obstacles.value, np.zeros(2))  # not feasible throughout


def test_the_closed_loop_test_fails_without_dhdt() -> None:
    # An obstacle that drives at the robot, which heads for a goal behind it: with its ∂h/∂t
    # the filter dodges; the same h without ∂h/∂t (the static treatment) is run over.
    disk = hnbf.MovingDiskBarrier(([1.5, 0.0], [-0.8, 0.0]), 0.4)
    goal = np.array([2.0, 0.05])
    lowest, tolerance = _closed_loop(disk, disk.value, goal)
    assert lowest >= -tolerance
    lowest_static, tolerance_static = _closed_loop(_static(disk), disk.value, goal)
    assert lowest_static < -max(tolerance_static, 1e-3)


def test_the_point_set_test_fails_without_dhdt() -> None:
    obstacles = hnbf.MovingPointSetBarrier(
        [[1.5, 0.0], [0.0, 1.5]], [[-0.8, 0.0], [0.0, -0.3]], 0.4
    )
    goal = np.array([2.0, 0.05])
    lowest, tolerance = _closed_loop(obstacles, obstacles.value, goal)
    assert lowest >= -tolerance

    def frozen(x: np.ndarray, t: float) -> float:  # the paper's static set, re-taken each step
        return float(hnbf.PointSetBarrier(obstacles.points_at(t), 0.4).value(x))

    def frozen_gradient(x: np.ndarray, t: float) -> np.ndarray:
        points = obstacles.points_at(t)
        nearest = points[int(np.argmin(((x - points) ** 2).sum(axis=1)))]
        gradient: np.ndarray = 2.0 * (x - nearest)
        return gradient

    static = hnbf.SmoothBarrier(frozen, frozen_gradient, dim=2)
    lowest_static, tolerance_static = _closed_loop(static, obstacles.value, goal)
    assert lowest_static < -max(tolerance_static, 1e-3)


# ---------------------------------------------------------------------------- the simulator
def test_motion_moves_shapes_at_constant_velocity_and_round_a_looping_path() -> None:
    from hnbf.apps.sim.lidar import cast_rays
    from hnbf.apps.sim.world import Circle, Motion, Polygon, world_at

    walker = Motion(Circle((1.0, 0.0), 0.2), velocity=(0.0, 0.5))
    moved = walker.at(2.0)
    assert isinstance(moved, Circle)
    assert moved.center == (1.0, 1.0)
    np.testing.assert_array_equal(walker.velocity(7.0), [0.0, 0.5])
    square = Polygon([[0.0, 0.0], [0.2, 0.0], [0.2, 0.2], [0.0, 0.2]])
    patrol = Motion(square, waypoints=[[2.0, 0.0], [2.0, 1.0], [3.0, 1.0]], speed=0.5)
    for t, where in ((0.0, [2.0, 0.0]), (1.0, [2.0, 0.5])):
        shape = patrol.at(t)
        assert isinstance(shape, Polygon)
        np.testing.assert_allclose(np.mean(shape.vertices, axis=0), np.array(where))
    np.testing.assert_allclose(patrol.velocity(1.0), [0.0, 0.5])
    np.testing.assert_allclose(patrol.velocity(3.0), [0.5, 0.0])
    period = (1.0 + 1.0 + math.sqrt(2.0)) / 0.5
    np.testing.assert_allclose(patrol.offset(period + 1.0), patrol.offset(1.0), atol=1e-12)
    # The exact velocity is the derivative of the offset (inside a leg).
    for t in (0.3, 2.7, 5.0):
        difference = (patrol.offset(t + 1e-6) - patrol.offset(t - 1e-6)) / 2e-6
        np.testing.assert_allclose(difference, patrol.velocity(t), atol=1e-6)
    # The ray caster sees a moving circle where it is at scan time.
    ranges = [cast_rays(world_at((), [walker], t), [0.0, 0.0], [0.0], 5.0)[0] for t in (0, 2)]
    assert ranges[0] == pytest.approx(0.8)
    assert ranges[1] == math.inf  # it walked out of the beam
    with pytest.raises(hnbf.InvalidParameterError, match="exactly one"):
        Motion(Circle((0.0, 0.0), 0.1))
    with pytest.raises(hnbf.InvalidParameterError, match="speed > 0"):
        Motion(square, waypoints=[[0.0, 0.0], [1.0, 0.0]])
