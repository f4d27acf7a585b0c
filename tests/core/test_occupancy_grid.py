"""OccupancyGridBarrier (issue 24): the error bound against the exact distance to the occupied
squares, gradients against finite differences, composition, the plan, SafetyFilter closed
loops on a rasterised simulator world, nav_msgs/OccupancyGrid messages, bad input."""

from __future__ import annotations

import math
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import hnbf
from hnbf import (
    DimensionError,
    DiskBarrier,
    HalfSpaceBarrier,
    InvalidParameterError,
    OccupancyGridBarrier,
    SafetyFilter,
)
from hnbf.apps.sim.grid_map import grid_barrier, rasterise
from hnbf.apps.sim.world import Circle, Polygon, World
from hnbf.core.barriers import MappedBarrier, OffsetPointMap
from hnbf.core.barriers.grid import ERROR_BOUND
from hnbf.core.barriers.leaves import difference_hessian
from hnbf.core.barriers.plan import compile_plan
from hnbf.core.systems import SingleIntegrator, Unicycle
from hnbf.robots.unicycle import NearIdentityDiffeomorphism

EXACT_SUP = 4.0 * (
    (23 / 48) ** 2 * math.sqrt(0.5)
    + 2 * (23 / 48) * (1 / 48) * math.sqrt(2.5)
    + (1 / 48) ** 2 * math.sqrt(4.5)
)


def exact_signed_distance(occupied: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Signed distance [cells] at grid points (u, v) to the union of the occupied unit squares
    [j, j + 1] × [i, i + 1] (negative inside), by brute force over every cell."""

    def to_squares(rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
        if rows.size == 0:
            return np.full(u.shape, np.inf)
        dx = np.maximum(np.maximum(cols[None] - u[:, None], u[:, None] - cols[None] - 1.0), 0.0)
        dy = np.maximum(np.maximum(rows[None] - v[:, None], v[:, None] - rows[None] - 1.0), 0.0)
        return np.sqrt(dx * dx + dy * dy).min(axis=1)

    occupied_rows, occupied_cols = np.nonzero(occupied)
    free_rows, free_cols = np.nonzero(~occupied)
    return to_squares(occupied_rows, occupied_cols) - to_squares(free_rows, free_cols)


def world_points(barrier: OccupancyGridBarrier, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """World points of grid coordinates (u, v) [cells] of ``barrier``."""
    x0, y0, theta = barrier.origin
    c, s = math.cos(theta), math.sin(theta)
    rho = barrier.resolution
    return np.column_stack((x0 + rho * (c * u - s * v), y0 + rho * (s * u + c * v)))


def test_stated_bound_is_the_supremum_rounded_up() -> None:
    assert pytest.approx(0.77936, abs=1e-5) == EXACT_SUP
    assert EXACT_SUP < ERROR_BOUND < EXACT_SUP + 1e-3


@settings(max_examples=60, deadline=None)
@given(
    occupied=hnp.arrays(np.bool_, hnp.array_shapes(min_dims=2, max_dims=2, max_side=12)),
    unknown=st.sampled_from(["occupied", "free"]),
    resolution=st.floats(0.02, 0.5),
    origin=st.tuples(st.floats(-5, 5), st.floats(-5, 5), st.floats(-math.pi, math.pi)),
    seed=st.integers(0, 2**32 - 1),
)
def test_signed_distance_within_the_bound_of_the_exact_distance(
    occupied: np.ndarray,
    unknown: Any,
    resolution: float,
    origin: tuple[float, float, float],
    seed: int,
) -> None:
    barrier = OccupancyGridBarrier(
        occupied, resolution, 0.1, origin=origin, unknown=unknown, metric="distance"
    )
    rows, cols = occupied.shape
    rng = np.random.default_rng(seed)
    u = rng.uniform(-1.0, cols + 1.0, 400)  # the map and one cell around it
    v = rng.uniform(-1.0, rows + 1.0, 400)
    pad = 3  # the outside (unknown) modelled by a band wide enough for these points
    padded = np.pad(occupied, pad, constant_values=unknown == "occupied")
    exact = exact_signed_distance(padded, u + pad, v + pad)
    finite = np.isfinite(exact)  # a map all of one kind: ±∞ both ways
    smoothed = barrier.signed_distances(world_points(barrier, u, v)) / resolution
    assert np.all(np.isinf(smoothed[~finite]))
    assert np.abs(smoothed[finite] - exact[finite]).max(initial=0.0) <= ERROR_BOUND
    assert barrier.error_bound == pytest.approx(ERROR_BOUND * resolution)


def test_observed_error_against_the_stated_bound() -> None:
    # The measurement reported in docs/occupancy_grid.md: random maps, the worst error.
    rng = np.random.default_rng(7)
    worst_over = worst_under = 0.0
    for _ in range(60):
        rows, cols = rng.integers(3, 16, 2)
        occupied = rng.random((rows, cols)) < rng.uniform(0.05, 0.5)
        barrier = OccupancyGridBarrier(occupied, 1.0, 0.0, unknown="free", metric="distance")
        u, v = rng.uniform(-1.0, cols + 1.0, 1500), rng.uniform(-1.0, rows + 1.0, 1500)
        exact = exact_signed_distance(np.pad(occupied, 3), u + 3, v + 3)
        error = barrier.signed_distances(np.column_stack((u, v))) - exact
        error = error[np.isfinite(error)]
        if error.size:
            worst_over, worst_under = max(worst_over, error.max()), max(worst_under, -error.min())
    print(f"observed: over {worst_over:.3f} cells, under {worst_under:.3f} cells, stated 0.78")
    assert max(worst_over, worst_under) <= ERROR_BOUND
    assert worst_over > 0.3  # the bound is not vacuous: a corner is rounded by ~½ cell


def test_straight_wall_is_exact() -> None:
    # The B-spline reproduces affine functions: a wall far from its ends has no error.
    occupied = np.zeros((20, 20), dtype=bool)
    occupied[:, :5] = True
    barrier = OccupancyGridBarrier(occupied, 0.1, 0.0, unknown="free", metric="distance")
    points = np.column_stack((np.linspace(0.55, 1.2, 30), np.full(30, 1.0)))
    np.testing.assert_allclose(barrier.signed_distances(points), points[:, 0] - 0.5, atol=1e-12)


def random_barrier(seed: int, **options: Any) -> OccupancyGridBarrier:
    rng = np.random.default_rng(seed)
    grid = rng.choice([0, 100, -1, 30, 80], size=(14, 11), p=[0.6, 0.2, 0.1, 0.05, 0.05])
    return OccupancyGridBarrier(grid, 0.05, 0.1, origin=(-0.3, 0.2, 0.4), **options)


@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    unknown=st.sampled_from(["occupied", "free"]),
    metric=st.sampled_from(["squared", "distance"]),
)
def test_gradient_and_hessian_match_finite_differences(
    seed: int, unknown: Any, metric: Any
) -> None:
    barrier = random_barrier(seed, unknown=unknown, metric=metric)
    rng = np.random.default_rng(seed + 1)
    states = rng.uniform(-1.5, 1.5, (40, 2))  # the map, the band and beyond it
    assert hnbf.check_barrier(barrier, states).ok
    for x in states[:10]:
        np.testing.assert_allclose(
            barrier.hessian(x), difference_hessian(barrier._gradient, x, 0.0), atol=2e-3
        )
    # The vectorised h and ∇h are the same function.
    np.testing.assert_allclose(
        barrier.values(states), [barrier.value(x) for x in states], rtol=1e-12, atol=1e-14
    )
    np.testing.assert_allclose(
        barrier.gradients(states), [barrier.gradient(x) for x in states], rtol=1e-12, atol=1e-13
    )


def test_metrics_and_safe_set() -> None:
    squared = random_barrier(3)
    distance = random_barrier(3, metric="distance")
    points = np.random.default_rng(0).uniform(-1.0, 1.0, (200, 2))
    signed = squared.signed_distances(points)
    np.testing.assert_allclose(squared.values(points), signed * np.abs(signed) - 0.01)
    np.testing.assert_allclose(distance.values(points), signed - 0.1)
    assert np.array_equal(squared.values(points) >= 0.0, distance.values(points) >= 0.0)


def test_unknown_cells_and_threshold() -> None:
    grid = np.zeros((10, 10), dtype=np.int8)
    grid[4:6, 4:6] = -1
    grid[0, 0] = 64
    occupied = OccupancyGridBarrier(grid, 0.1, 0.05)
    free = OccupancyGridBarrier(grid, 0.1, 0.05, unknown="free")
    assert occupied.occupied[4, 4]
    assert not free.occupied[4, 4]
    assert not occupied.occupied[0, 0]
    assert OccupancyGridBarrier(grid, 0.1, 0.05, threshold=60).occupied[0, 0]
    assert (
        OccupancyGridBarrier(np.zeros((3, 3)), 0.1, 0.05, unknown="free").value([0, 0]) == math.inf
    )
    assert np.array_equal(
        OccupancyGridBarrier(np.zeros((3, 3)), 0.1, 0.05, unknown="free").gradient([0, 0]), [0, 0]
    )
    centre = [0.5, 0.5]
    assert occupied.signed_distance(centre) < 0.0 < free.signed_distance(centre)
    # Outside the map: unknown, so occupied by default (the map's edge is a wall).
    outside = [-0.5, 0.5]
    assert occupied.value(outside) < 0.0 < free.value(outside)
    assert occupied.signed_distance([-3.0, 0.5]) < occupied.signed_distance(outside)


def test_composes_checks_and_compiles() -> None:
    grid = random_barrier(11)
    tree = (grid & DiskBarrier([0.2, 0.3], 0.1)) | ~HalfSpaceBarrier([1.0, 0.0], 2.0)
    states = np.random.default_rng(2).uniform(-1.0, 1.0, (30, 2))
    assert hnbf.check_barrier(tree, states).ok
    plan = compile_plan(tree)
    assert plan is not None
    for x in states:
        expected = tree.almost_active(x, eps=0.05)
        h, values, gradients, _, _ = plan.evaluate(x, 0.0, 0.05)
        assert h == expected.value
        np.testing.assert_array_equal(values, expected.values)
        np.testing.assert_array_equal(gradients, expected.gradients)
    mapped = MappedBarrier(grid & DiskBarrier([0.2, 0.3], 0.1), OffsetPointMap(0.05))
    poses = np.column_stack((states, np.linspace(-3.0, 3.0, states.shape[0])))
    assert hnbf.check_barrier(mapped, poses).ok


WORLD = World(
    (
        Circle((2.0, 0.1), 0.4),
        Circle((3.6, -0.5), 0.3),
        Polygon([(4.6, -1.0), (5.0, -1.0), (5.0, 1.0), (4.6, 1.0)]),
    )
)
BOUNDS = (-1.0, -2.0, 6.0, 2.0)
RESOLUTION = 0.05
SAFE = 0.25


def test_rasterised_world_contains_the_obstacles() -> None:
    grid, origin = rasterise(WORLD, BOUNDS, RESOLUTION)
    assert grid.shape == (80, 140)
    assert origin == (-1.0, -2.0, 0.0)
    barrier = grid_barrier(WORLD, BOUNDS, RESOLUTION, SAFE, metric="distance")
    points = np.random.default_rng(4).uniform((-0.9, -1.9), (5.9, 1.9), (3000, 2))
    true = WORLD.distances(points)
    smoothed = barrier.signed_distances(points)
    # The map's obstacles contain the world's: never farther than the world plus the bound.
    assert np.all(smoothed <= np.maximum(true, 0.0) + barrier.error_bound + 1e-12)


def test_closed_loop_single_integrator_keeps_the_clearance() -> None:
    barrier = grid_barrier(WORLD, BOUNDS, RESOLUTION, SAFE)
    safety = SafetyFilter(SingleIntegrator(2), barrier, alpha=5.0, eps=0.01)
    dt, goal = 0.01, np.array([5.8, 0.0])
    path = []
    for start in ([0.0, 0.12], [0.0, -0.45], [0.5, 1.2]):
        x = np.array(start)
        for _ in range(900):
            error = goal - x
            u_nom = error * min(1.0, 1.0 / float(np.linalg.norm(error)))  # 1 m/s at most
            x = x + dt * safety.filter(x, u_nom).u
            path.append(x)
    points = np.array(path)
    worst = float(WORLD.distances(points).min())
    # The bound itself, without the rasteriser's margin: the exact distance to the map's squares.
    u, v = (points[:, 0] + 1.0) / RESOLUTION, (points[:, 1] + 2.0) / RESOLUTION
    to_map = float(exact_signed_distance(barrier.occupied, u, v).min()) * RESOLUTION
    print(
        f"single integrator: min clearance {worst:.4f} m to the world, {to_map:.4f} m to the "
        f"map's cells, d = {SAFE}, bound {barrier.error_bound:.4f}"
    )
    assert worst >= SAFE - barrier.error_bound
    assert to_map >= SAFE - barrier.error_bound
    assert worst < SAFE + 0.05  # it did drive up to the obstacles


def test_closed_loop_unicycle_through_the_near_identity_map() -> None:
    offset = 0.05
    nid = NearIdentityDiffeomorphism(offset)
    barrier = MappedBarrier(grid_barrier(WORLD, BOUNDS, RESOLUTION, SAFE), OffsetPointMap(offset))
    safety = SafetyFilter(Unicycle(), barrier, alpha=5.0, eps=0.01, weight=nid.L_inv)
    dt, goal = 0.01, np.array([5.8, 0.0])
    state = np.array([0.0, 0.1, 0.0])
    worst = math.inf
    for _ in range(1200):
        p = nid.point(state)
        error = goal - p
        p_dot = error * min(1.0, 1.0 / float(np.linalg.norm(error)))
        u_nom = np.array(nid.to_unicycle(p_dot, float(state[2])))
        v, w = safety.filter(state, u_nom).u
        state = state + dt * np.array([v * math.cos(state[2]), v * math.sin(state[2]), w])
        worst = min(worst, WORLD.distance(nid.point(state)))
    print(f"unicycle: min clearance of p {worst:.4f} m")
    assert worst >= SAFE - ERROR_BOUND * RESOLUTION
    assert worst < SAFE + 0.05


def occupancy_message(
    store: Any, grid: np.ndarray, resolution: float, pose: tuple[float, float, float]
) -> Any:
    types = store.types
    x, y, theta = pose
    return types["nav_msgs/msg/OccupancyGrid"](
        header=types["std_msgs/msg/Header"](
            stamp=types["builtin_interfaces/msg/Time"](sec=1, nanosec=0), frame_id="map"
        ),
        info=types["nav_msgs/msg/MapMetaData"](
            map_load_time=types["builtin_interfaces/msg/Time"](sec=1, nanosec=0),
            resolution=resolution,
            width=grid.shape[1],
            height=grid.shape[0],
            origin=types["geometry_msgs/msg/Pose"](
                position=types["geometry_msgs/msg/Point"](x=x, y=y, z=0.0),
                orientation=types["geometry_msgs/msg/Quaternion"](
                    x=0.0, y=0.0, z=math.sin(theta / 2), w=math.cos(theta / 2)
                ),
            ),
        ),
        data=grid.astype(np.int8).ravel(),
    )


def test_from_rosbags_occupancy_grid_message_equals_the_array() -> None:
    typesys = pytest.importorskip("rosbags.typesys", reason="rosbags not installed")
    store = typesys.get_typestore(typesys.Stores.ROS2_HUMBLE)
    rng = np.random.default_rng(5)
    grid = rng.choice([0, 100, -1], size=(9, 13), p=[0.7, 0.2, 0.1]).astype(np.int8)
    pose = (1.5, -2.0, 0.7)
    raw = store.serialize_cdr(
        occupancy_message(store, grid, 0.05, pose), "nav_msgs/msg/OccupancyGrid"
    )
    message = store.deserialize_cdr(raw, "nav_msgs/msg/OccupancyGrid")
    from_message = OccupancyGridBarrier.from_message(message, 0.1)
    from_array = OccupancyGridBarrier(grid, np.float32(0.05), 0.1, origin=pose)
    assert np.array_equal(from_message.occupied, from_array.occupied)
    np.testing.assert_allclose(from_message.origin, pose, atol=1e-12)
    points = world_points(from_array, rng.uniform(-1, 14, 300), rng.uniform(-1, 10, 300))
    np.testing.assert_allclose(from_message.values(points), from_array.values(points), atol=1e-12)
    # A genpy-like message (ROS 1): data a tuple of ints, or raw bytes.
    info = message.info
    for data in (tuple(int(k) for k in grid.ravel()), grid.ravel().tobytes()):
        plain = SimpleNamespace(info=info, data=data)
        assert np.array_equal(
            OccupancyGridBarrier.from_message(plain, 0.1).occupied, from_array.occupied
        )


def test_bad_input_raises_typed_errors() -> None:
    good = np.zeros((4, 5))
    with pytest.raises(DimensionError, match="2-D"):
        OccupancyGridBarrier(np.zeros(5), 0.1, 0.2)
    with pytest.raises(DimensionError, match="2-D"):
        OccupancyGridBarrier(np.zeros((0, 3)), 0.1, 0.2)
    with pytest.raises(InvalidParameterError, match="resolution"):
        OccupancyGridBarrier(good, 0.0, 0.2)
    with pytest.raises(InvalidParameterError, match="resolution"):
        OccupancyGridBarrier(good, -0.1, 0.2)
    with pytest.raises(InvalidParameterError, match="NaN"):
        OccupancyGridBarrier(np.full((2, 2), np.nan), 0.1, 0.2)
    with pytest.raises(InvalidParameterError, match=r"\[0, 100\]"):
        OccupancyGridBarrier(np.full((2, 2), 101), 0.1, 0.2)
    with pytest.raises(InvalidParameterError, match=r"\[0, 100\]"):
        OccupancyGridBarrier(np.full((2, 2), -2), 0.1, 0.2)
    with pytest.raises(InvalidParameterError, match="dtype"):
        OccupancyGridBarrier(np.full((2, 2), "a"), 0.1, 0.2)
    with pytest.raises(InvalidParameterError, match="distance"):
        OccupancyGridBarrier(good, 0.1, -0.2)
    with pytest.raises(InvalidParameterError, match="distance"):
        OccupancyGridBarrier(good, 0.1, math.nan)
    with pytest.raises(DimensionError, match="origin"):
        OccupancyGridBarrier(good, 0.1, 0.2, origin=(1.0, 2.0, 3.0, 4.0))
    with pytest.raises(InvalidParameterError, match="origin"):
        OccupancyGridBarrier(good, 0.1, 0.2, origin=(1.0, math.nan))
    with pytest.raises(InvalidParameterError, match="unknown"):
        OccupancyGridBarrier(good, 0.1, 0.2, unknown="maybe")  # type: ignore[arg-type]
    with pytest.raises(InvalidParameterError, match="metric"):
        OccupancyGridBarrier(good, 0.1, 0.2, metric="cubed")  # type: ignore[arg-type]
    with pytest.raises(InvalidParameterError, match="threshold"):
        OccupancyGridBarrier(good, 0.1, 0.2, threshold=0.0)
    barrier = OccupancyGridBarrier(good, 0.1, 0.2)
    with pytest.raises(DimensionError):
        barrier.value([1.0, 2.0, 3.0])
    with pytest.raises(InvalidParameterError):
        barrier.value([math.nan, 0.0])
    with pytest.raises(DimensionError):
        barrier.values(np.zeros((3, 3)))
    info = SimpleNamespace(
        resolution=0.1, width=3, height=2,
        origin=SimpleNamespace(
            position=SimpleNamespace(x=0.0, y=0.0, z=0.0),
            orientation=SimpleNamespace(x=0.0, y=0.0, z=0.0, w=1.0),
        ),
    )  # fmt: skip
    with pytest.raises(DimensionError, match="width × height"):
        OccupancyGridBarrier.from_message(SimpleNamespace(info=info, data=[0] * 5), 0.2)
    with pytest.raises(InvalidParameterError, match="OccupancyGrid"):
        OccupancyGridBarrier.from_message(SimpleNamespace(data=[0] * 6), 0.2)


def test_evaluation_cost(capsys: pytest.CaptureFixture[str]) -> None:
    # Measured, not asserted tightly (2 shared cores): the cost of h and ∇h per call.
    import time

    barrier = grid_barrier(WORLD, BOUNDS, RESOLUTION, SAFE)
    x = np.array([1.3, 0.2])
    costs = {}
    for name, function in (("h", barrier.value), ("grad", barrier.gradient)):
        start = time.perf_counter()
        for _ in range(5000):
            function(x)
        costs[name] = (time.perf_counter() - start) / 5000 * 1e6
    points = np.random.default_rng(0).uniform(0.0, 5.0, (1000, 2))
    start = time.perf_counter()
    barrier.values(points)
    costs["h per point (1000 vectorised)"] = (time.perf_counter() - start) / 1000 * 1e6
    print("cost [µs]: " + ", ".join(f"{k} {v:.2f}" for k, v in costs.items()))
    assert costs["h"] < 1000.0
