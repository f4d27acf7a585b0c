"""The static map under sampled-data control (issue 24): the grid's curvature bound, the map
row's held-interval margin, and a 5 Hz loop near the map's walls (h ≥ 0 between samples)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hnbf import LidarSafetyFilter, OccupancyGridBarrier
from hnbf.apps.sim.plant import integrate_unicycle
from hnbf.core.class_k import cubic, linear
from hnbf.robots.lidar import TURTLEBOT3_INPUT_BOUNDS
from hnbf.robots.lidar_map import MAP_LEAF, held_slope

OFFSET, SAFE, RESOLUTION, PERIOD = 0.05, 0.2, 0.05, 0.2
SUBSAMPLES = np.linspace(0.0, 1.0, 17)[1:]
PROPERTY = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def room() -> OccupancyGridBarrier:
    """A 3 m × 3 m room: walls one cell thick on every side and a post at (2, 1)."""
    grid = np.zeros((60, 60), dtype=bool)
    grid[0, :] = grid[-1, :] = grid[:, 0] = grid[:, -1] = True
    grid[18:22, 38:42] = True
    return OccupancyGridBarrier(grid, RESOLUTION, SAFE)


@PROPERTY
@given(
    seed=st.integers(0, 2**32 - 1),
    fill=st.floats(0.05, 0.4),
    resolution=st.floats(0.02, 0.2),
    distance=st.sampled_from([0.0, 0.1, 0.3]),
    metric=st.sampled_from(["squared", "distance"]),
    radius=st.floats(0.01, 0.6),
)
def test_the_curvature_bound_holds_along_random_segments(
    seed: int, fill: float, resolution: float, distance: float, metric: str, radius: float
) -> None:
    rng = np.random.default_rng(seed)
    height, width = (int(n) for n in rng.integers(3, 16, 2))
    grid = OccupancyGridBarrier(
        rng.random((height, width)) < fill, resolution, distance,
        origin=(*rng.normal(size=2), rng.uniform(-math.pi, math.pi)), metric=metric,  # type: ignore[arg-type]
    )  # fmt: skip
    local = grid.local_curvature(radius)
    theta = float(grid.origin[2])
    rotation = np.array([[math.cos(theta), -math.sin(theta)], [math.sin(theta), math.cos(theta)]])

    for _ in range(25):
        start = grid.origin[:2] + rotation @ (rng.uniform((0, 0), (width, height)) * resolution)
        direction = rng.normal(size=2)
        direction /= np.linalg.norm(direction)
        steps = np.linspace(0.0, rng.uniform(0.0, radius), 80)
        values = np.array([grid.evaluate(*(start + s * direction)) for s in steps])
        if (values[:, 3] <= -0.2 * resolution).any():
            continue  # beyond the open set {Ŝ > −0.2ρ} the bound claims nothing

        for bounds in (local.at(*start), grid.curvature):
            sigma = abs(values[0, 3]) + bounds.slope * steps[-1]
            lower, upper = grid.hessian_bounds(sigma, bounds)
            assert np.abs(values[:, 3]).max() <= sigma + 1e-12
            slopes = np.array([grid._signed_pass(*(start + s * direction))[1:] for s in steps])
            assert np.hypot(slopes[:, 0], slopes[:, 1]).max() <= bounds.slope + 1e-9
            if steps[-1] == 0.0:
                continue
            # Differences of ∇h along the segment: ∫ ∇²h ds over each step, ≤ H per length.
            change = np.diff(values[:, 1:3], axis=0) / (steps[1] - steps[0])
            assert np.hypot(change[:, 0], change[:, 1]).max() <= upper * (1 + 1e-9) + 1e-9
            if metric == "distance" or (values[:, 3] > 0.0).all():
                assert (-(change @ direction)).max() <= lower * (1 + 1e-9) + 1e-9


def test_the_local_bound_is_zero_along_a_straight_wall_and_positive_at_a_corner() -> None:
    grid = room()
    local = grid.local_curvature(0.1)
    assert local.at(0.5, 1.5) == (1.0, 0.0)  # S affine near the left wall
    assert local.at(0.975, 1.0).curvature > 10.0  # the ridge between the wall and the post
    assert grid.curvature.curvature >= local.at(0.975, 1.0).curvature


@given(
    start=st.floats(0.0, 1.0),
    speed=st.floats(0.01, 5.0),
    curvature=st.floats(0.0, 500.0),
    period=st.floats(0.01, 0.5),
)
@settings(max_examples=200, deadline=None)
def test_the_held_slope_is_the_least_that_keeps_the_worst_case_nonnegative(
    start: float, speed: float, curvature: float, period: float
) -> None:
    """The worst φ (φ' = max(a − sM, −S)) from a* stays ≥ 0 on [0, T]; from less, it may not."""

    def worst_end(slope: float) -> float:
        s = np.linspace(0.0, period, 4001)
        rate = np.maximum(slope - s * curvature, -speed)
        rate = np.minimum(rate, speed)
        return float(start + np.sum(0.5 * (rate[1:] + rate[:-1]) * np.diff(s)))

    a = held_slope(start, speed, curvature, period)
    if a <= -speed:  # no drop can reach 0: every slope is fine
        assert start - period * speed >= -1e-12
        return
    assert a <= speed + 1e-9 or start < period * speed
    tolerance = 1e-6 * (1.0 + speed * period + curvature * period * period)
    if a <= speed:
        assert worst_end(a) >= -tolerance
        assert worst_end(a - 0.05 * (a + speed)) < tolerance


def loop(
    lidar: LidarSafetyFilter,
    grid: OccupancyGridBarrier,
    start: tuple[float, float, float],
    nominal: tuple[float, float],
    duration: float = 6.0,
) -> tuple[float, dict[str, int]]:
    """(least h_map inside every held interval, status counts) of a 5 Hz loop on the map
    alone (an empty scan), the command held for the period."""
    state = np.array(start, dtype=float)
    worst, statuses = math.inf, {}
    for k in range(round(duration / PERIOD)):
        turn = nominal[1] * math.sin(0.7 * k * PERIOD)
        result = lidar.filter(np.zeros((0, 2)), (nominal[0], turn), map_pose=state)
        statuses[result.status] = statuses.get(result.status, 0) + 1
        for fraction in SUBSAMPLES:
            x, y, theta = integrate_unicycle(state, tuple(result.u), fraction * PERIOD)
            point = np.array((x + OFFSET * math.cos(theta), y + OFFSET * math.sin(theta)))
            worst = min(worst, grid.value(point))
        state = np.array((x, y, theta))
    return worst, statuses


STARTS = [
    ((0.6, 1.5, math.pi + 0.2), (0.22, 0.5)),  # towards the left wall, turning
    ((0.6, 1.5, 0.2), (-0.22, 0.5)),  # reversing into it
    ((2.4, 1.0, 0.0), (0.22, 0.0)),  # straight at the right wall
    ((1.5, 1.0, 0.0), (0.22, 0.3)),  # at the post
]


@pytest.mark.parametrize(("start", "nominal"), STARTS)
def test_a_held_command_at_5_hz_keeps_the_map_barrier_between_samples(
    start: tuple[float, float, float], nominal: tuple[float, float]
) -> None:
    grid = room()
    continuous = LidarSafetyFilter(
        OFFSET, SAFE, alpha=linear(1e3), input_bounds=TURTLEBOT3_INPUT_BOUNDS, static_map=grid
    )
    worst, _ = loop(continuous, grid, start, nominal)
    assert worst < 0.0  # the control: the continuous row, held for 0.2 s, overshoots
    sampled = LidarSafetyFilter(
        OFFSET, SAFE, alpha=linear(1e3), input_bounds=TURTLEBOT3_INPUT_BOUNDS, static_map=grid,
        control_period=PERIOD,
    )  # fmt: skip
    worst, statuses = loop(sampled, grid, start, nominal)
    assert worst >= 0.0
    assert set(statuses) <= {"optimal", "unconstrained"}  # never relaxed
    # Not frozen: the NID point comes within 0.1 m of the safe distance.
    assert math.sqrt(worst + SAFE * SAFE) - SAFE <= 0.1


def test_latency_widens_the_map_rows_margin() -> None:
    grid = room()
    common = dict(alpha=cubic(100.0), input_bounds=TURTLEBOT3_INPUT_BOUNDS, static_map=grid)
    pose = np.array((0.33, 1.5, math.pi))
    on_time = LidarSafetyFilter(OFFSET, SAFE, control_period=PERIOD, **common)  # type: ignore[arg-type]
    late = LidarSafetyFilter(OFFSET, SAFE, control_period=PERIOD, latency=0.1, **common)  # type: ignore[arg-type]
    points = np.array([[0.3, 0.3]])
    first = on_time.filter(points, (0.22, 0.0), map_pose=pose)
    second = late.filter(points, (0.22, 0.0), map_pose=pose)
    assert MAP_LEAF in first.active.leaves
    assert second.u[0] < first.u[0] <= 0.22


@pytest.mark.parametrize("period", [None, PERIOD])
def test_the_planar_stage_solves_the_joined_rows_as_the_dense_method(period: float | None) -> None:
    grid = room()
    common = dict(
        alpha=cubic(100.0), input_bounds=TURTLEBOT3_INPUT_BOUNDS, static_map=grid,
        control_period=period, on_infeasible="relax",
    )  # fmt: skip
    planar = LidarSafetyFilter(OFFSET, SAFE, backend="planar", **common)  # type: ignore[arg-type]
    dense = LidarSafetyFilter(OFFSET, SAFE, backend="dense", **common)  # type: ignore[arg-type]
    rng = np.random.default_rng(3)
    planar_solved = 0
    for _ in range(80):  # near the left wall, the scan's points farther than the map's
        pose = np.array([rng.uniform(0.28, 0.6), rng.uniform(0.5, 2.5), rng.uniform(-3.1, 3.1)])
        angle = rng.uniform(-math.pi, math.pi, 4)
        distance = rng.uniform(0.3, 0.8, 4)
        points = np.column_stack((distance * np.cos(angle), distance * np.sin(angle)))
        u_nom = rng.uniform([-0.22, -2.8], [0.22, 2.8])
        ours = planar.filter(points, u_nom, map_pose=pose)
        theirs = dense.filter(points, u_nom, map_pose=pose)
        assert ours.active.leaves == theirs.active.leaves
        assert ours.h == theirs.h
        assert ours.status == theirs.status
        np.testing.assert_allclose(ours.u, theirs.u, rtol=0, atol=1e-8)
        if MAP_LEAF in ours.active.leaves and ours.backend == "planar" and ours.status == "optimal":
            planar_solved += ours.u[0] != u_nom[0] or ours.u[1] != u_nom[1]
    assert planar_solved > 0  # the planar method decided binding map rows


def test_a_smooth_map_leaf_with_a_hessian_bound_is_sampled_too() -> None:
    """A disk as a SmoothBarrier (∇²h = 2I, hessian_bound 2): the 5 Hz loop stays outside."""
    from hnbf import SmoothBarrier

    centre = np.array((1.0, 0.0))
    disk = SmoothBarrier(
        lambda p: float((p - centre) @ (p - centre)) - 0.09, lambda p: 2.0 * (p - centre), dim=2,
        hessian_bound=2.0,
    )  # fmt: skip
    for period in (None, PERIOD):
        lidar = LidarSafetyFilter(
            OFFSET, SAFE, alpha=linear(1e3), input_bounds=TURTLEBOT3_INPUT_BOUNDS,
            static_map=disk, control_period=period,
        )  # fmt: skip
        state = np.array((0.0, 0.0, 0.0))
        worst = math.inf
        for _ in range(30):
            u = lidar.filter(np.zeros((0, 2)), (0.22, 0.0), map_pose=state).u
            for fraction in SUBSAMPLES:
                x, y, theta = integrate_unicycle(state, tuple(u), fraction * PERIOD)
                point = np.array((x + OFFSET * math.cos(theta), y + OFFSET * math.sin(theta)))
                worst = min(worst, disk.value(point))
            state = np.array((x, y, theta))
        if period is None:
            assert worst < 0.0  # the held continuous row overshoots
        else:
            assert 0.0 <= worst <= 0.05
