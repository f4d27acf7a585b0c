"""LidarSafetyFilter.filter_batch equals the loop of filter calls (hnbf.robots.batch)."""

from __future__ import annotations

import math
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import hnbf.robots.batch as batch_module
import hnbf.robots.batch_rows as batch_rows
from hnbf import DimensionError, InvalidParameterError, LaserScan, LidarSafetyFilter, SensorWarning
from hnbf.core.class_k import cubic
from hnbf.robots.batch import BatchFilterResult, ScanGeometry, filter_batch, scan_rows, solve_rows
from hnbf.robots.lidar import TURTLEBOT3_INPUT_BOUNDS

TOLERANCE = 1e-12
"""|u_batch − u_loop| ≤ TOLERANCE·max(1, |u|): both are the exact optimum, up to rounding."""

READINGS = st.one_of(
    st.floats(0.05, 4.0),
    st.floats(0.2, 0.6),
    st.sampled_from([math.nan, math.inf, -math.inf, 0.0, 3.5, 10.0]),
)
ORDINARY = st.one_of(st.floats(0.1, 3.49), st.floats(0.2, 0.6), st.just(math.inf))
"""Readings of a healthy scan (range_min ≤ r < range_max or +inf): every beam usable, the
ranges its obstacle ranges (the fast path of hnbf.robots.batch.ScanMinima)."""


@contextmanager
def _few_qps(count: int | None) -> Iterator[None]:
    """Run the lockstep batched method with :data:`hnbf.robots.batch.FEW_QPS` = ``count``
    (0: every QP by that method), the compiled steps of the single filter off; None: as
    filter_batch runs (the compiled steps where numba is installed)."""
    if count is None:
        yield
        return
    saved = batch_module.FEW_QPS
    kernels = batch_module._steps_kernel, batch_module._point_steps_kernel
    compiled = [kernel() for kernel in kernels]
    batch_module.FEW_QPS = count
    for kernel in kernels:
        kernel.kernel = None
    try:
        yield
    finally:
        batch_module.FEW_QPS = saved
        for kernel, entry in zip(kernels, compiled, strict=True):
            kernel.kernel = entry


def _loop(lidar: LidarSafetyFilter, scans: list[object], u: np.ndarray) -> BatchFilterResult:
    results = [lidar.filter(scan, u[b]) for b, scan in enumerate(scans)]  # type: ignore[arg-type]
    return BatchFilterResult(
        u=np.array([r.u for r in results]).reshape(-1, 2),
        status=np.array([r.status for r in results], dtype="<U13"),
        h=np.array([r.h for r in results]),
        active_count=np.array([len(r.active) for r in results], dtype=np.intp),
        fallback=np.zeros(len(results), dtype=bool),
        solve_time=0.0,
        relaxed=np.array([r.relaxed for r in results], dtype=bool),
    )


def _assert_same(batch: BatchFilterResult, loop: BatchFilterResult) -> None:
    assert batch.u.shape == loop.u.shape
    np.testing.assert_allclose(batch.u, loop.u, rtol=TOLERANCE, atol=TOLERANCE)
    assert batch.status.tolist() == loop.status.tolist()
    assert batch.relaxed.tolist() == loop.relaxed.tolist()
    np.testing.assert_array_equal(batch.h, loop.h)  # NaN (blind) compares equal here


def _lidar(draw: st.DrawFn) -> LidarSafetyFilter:
    bounds = draw(st.sampled_from([None, TURTLEBOT3_INPUT_BOUNDS, ((-0.1, -1.0), (0.3, 1.0))]))
    weight = draw(st.sampled_from([None, (1.0, 0.3), ((2.0, 0.5), (0.1, 1.0))]))
    return LidarSafetyFilter(
        draw(st.sampled_from([0.05, 0.1])),
        draw(st.sampled_from([0.15, 0.2])),
        gamma=draw(st.sampled_from([1.0, 100.0])),
        eps=draw(st.sampled_from([0.0, 0.05, 0.2])),
        weight=weight,
        input_bounds=bounds,
        alpha=draw(st.sampled_from([None, 3.0])),
        on_blind=draw(st.sampled_from(["stop", "ignore"])),
    )


def _nominal(draw: st.DrawFn, count: int) -> np.ndarray:
    values = draw(
        st.lists(
            st.tuples(st.floats(-0.4, 0.4), st.floats(-3.5, 3.5)),
            min_size=count,
            max_size=count,
        )
    )
    u = np.array(values, dtype=np.float64).reshape(count, 2)
    if count and draw(st.booleans()):
        u[0] = 0.0  # no motion: the blindness rule looks all around
    return u


@st.composite
def scan_batches(
    draw: st.DrawFn, readings: st.SearchStrategy[float] | None = None, full: bool | None = None
) -> tuple[LidarSafetyFilter, ScanGeometry, np.ndarray, np.ndarray]:
    """A filter, a geometry (beams over a turn when ``full``), B scans of it (each of
    ``readings``, else of READINGS or ORDINARY) and their u_nom."""
    lidar = _lidar(draw)
    B = draw(st.integers(1, 6))
    K = draw(st.integers(1, 40))
    full = draw(st.booleans()) if full is None else full
    kinds = [READINGS, ORDINARY] if readings is None else [readings]
    # At most a turn (LaserScan refuses beams that span more than 2π).
    increment = 2.0 * math.pi / K if full else draw(st.floats(0.01, min(0.2, 2.0 * math.pi / K)))
    geometry = ScanGeometry(
        draw(st.floats(-math.pi, 0.0)),
        increment,
        0.1,
        3.5,
        below_min=draw(st.sampled_from(["invalid", "obstacle"])),
        at_max=draw(st.sampled_from(["obstacle", "free", "invalid"])),
        above_max=draw(st.sampled_from(["invalid", "free"])),
    )
    ranges = np.array(
        [draw(st.lists(draw(st.sampled_from(kinds)), min_size=K, max_size=K)) for _ in range(B)]
    ).reshape(B, K)
    return lidar, geometry, ranges, _nominal(draw, B)


@st.composite
def point_batches(draw: st.DrawFn) -> tuple[LidarSafetyFilter, list[np.ndarray], np.ndarray]:
    lidar = _lidar(draw)
    B = draw(st.integers(0, 6))
    coordinate = st.one_of(st.floats(-1.0, 1.0), st.sampled_from([1e40, -1e60, 0.0]))
    point_sets = [
        np.array(
            draw(st.lists(st.tuples(coordinate, coordinate), max_size=12)), dtype=float
        ).reshape(-1, 2)
        for _ in range(B)
    ]
    return lidar, point_sets, _nominal(draw, B)


@pytest.mark.filterwarnings("ignore:a scan has no return at all")  # an all-+inf draw
@given(case=scan_batches(), data=st.data())
def test_a_list_of_laser_scans_equals_the_range_array_and_the_loop(
    case: tuple[LidarSafetyFilter, ScanGeometry, np.ndarray, np.ndarray], data: st.DataObject
) -> None:
    """B LaserScans of one geometry (their masks kept) give the (B, K) array's result and the
    loop's (a masked beam reads NaN in the array)."""
    lidar, geometry, ranges, u = case
    K = ranges.shape[1]
    masks = [data.draw(st.none() | st.lists(st.booleans(), min_size=K, max_size=K)) for _ in ranges]
    messages = [
        LaserScan(
            row, geometry.angle_min, geometry.angle_increment, geometry.range_min,
            geometry.range_max, valid=mask, below_min=geometry.below_min,
            at_max=geometry.at_max, above_max=geometry.above_max,
        )
        for row, mask in zip(ranges, masks, strict=True)
    ]  # fmt: skip
    masked = ranges.copy()
    for row, mask in zip(masked, masks, strict=True):
        if mask is not None:
            row[~np.array(mask)] = math.nan
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SensorWarning)
        by_list = lidar.filter_batch(messages, u)
        by_tuple = lidar.filter_batch(tuple(messages), u, geometry=messages[0])
        by_array = lidar.filter_batch(masked, u, geometry=geometry)
        loop = _loop(lidar, list(messages), u)
    _assert_same(by_list, by_array)
    _assert_same(by_tuple, by_array)
    _assert_same(by_list, loop)
    np.testing.assert_array_equal(by_list.active_count, by_array.active_count)


def test_laser_scans_of_different_geometries_name_the_first_that_differs() -> None:
    lidar = LidarSafetyFilter(0.05, 0.2)
    scans = [LaserScan(np.ones(8), -1.0, 0.25, 0.1, 4.0) for _ in range(3)]
    scans[2] = LaserScan(np.ones(8), -1.0, 0.25, 0.1, 3.5, at_max="free")
    with pytest.raises(InvalidParameterError, match=r"scans_or_points\[2\]: .*range_max 3\.5"):
        lidar.filter_batch(scans, np.zeros((3, 2)))
    scans[2] = LaserScan(np.ones(9), -1.0, 0.25, 0.1, 4.0)
    with pytest.raises(DimensionError, match=r"scans_or_points\[2\]: got 9 beams"):
        lidar.filter_batch(scans, np.zeros((3, 2)))
    with pytest.raises(InvalidParameterError, match=r"scans_or_points\[1\]: got ndarray"):
        lidar.filter_batch([scans[0], np.ones(8)], np.zeros((2, 2)))
    other = ScanGeometry(-1.0, 0.25, 0.1, 3.0)
    with pytest.raises(InvalidParameterError, match="geometry: got a geometry other"):
        lidar.filter_batch(scans[:2], np.zeros((2, 2)), geometry=other)


@pytest.mark.parametrize("few", [0, batch_module.FEW_QPS, None])
@pytest.mark.filterwarnings("ignore:a scan has no return at all")  # an all-+inf draw
@given(case=scan_batches())
def test_scans_equal_the_loop(
    few: int | None, case: tuple[LidarSafetyFilter, ScanGeometry, np.ndarray, np.ndarray]
) -> None:
    lidar, geometry, ranges, u = case
    with warnings.catch_warnings(), _few_qps(few):
        warnings.simplefilter("ignore", SensorWarning)
        batch = lidar.filter_batch(ranges, u, geometry=geometry)
        loop = _loop(lidar, [geometry.scan(row) for row in ranges], u)
    _assert_same(batch, loop)
    np.testing.assert_array_equal(batch.active_count[batch.status != "blind"],
                                  loop.active_count[loop.status != "blind"])  # fmt: skip


@given(scan_batches())
def test_scan_rows_equal_the_filter_rows(
    case: tuple[LidarSafetyFilter, ScanGeometry, np.ndarray, np.ndarray],
) -> None:
    """The batched rows, h and usable masks are the single filter's, bit for bit."""
    lidar, geometry, ranges, _ = case
    rows, usable = scan_rows(lidar, geometry, ranges)
    a1, a2, h, robot, _ = rows.flat
    for b, reading in enumerate(ranges):
        scan = geometry.scan(reading)
        active, A, _ = lidar.rows(scan)
        mine = robot == b
        assert rows.count[b] == len(active)
        assert usable[b].tolist() == scan.usable_mask.tolist()
        np.testing.assert_array_equal(a1[mine], A[:, 0])
        np.testing.assert_array_equal(a2[mine], A[:, 1])
        np.testing.assert_array_equal(h[mine], active.values)
        assert rows.h_min[b] == active.value


@pytest.mark.parametrize("few", [0, batch_module.FEW_QPS, None])
@given(case=point_batches())
def test_points_equal_the_loop(
    few: int | None, case: tuple[LidarSafetyFilter, list[np.ndarray], np.ndarray]
) -> None:
    lidar, point_sets, u = case
    with _few_qps(few):
        batch = filter_batch(lidar, point_sets, u)
    _assert_same(batch, _loop(lidar, list(point_sets), u))


def test_common_cases_need_no_fallback() -> None:
    rng = np.random.default_rng(3)
    lidar = LidarSafetyFilter(0.05, 0.2, input_bounds=TURTLEBOT3_INPUT_BOUNDS)
    geometry = ScanGeometry(-math.pi, 2.0 * math.pi / 360, 0.12, 3.5)
    ranges = rng.uniform(0.25, 3.0, (200, 360))
    ranges[rng.random(ranges.shape) < 0.05] = math.nan
    u = np.column_stack((rng.uniform(-0.22, 0.22, 200), rng.uniform(-2.84, 2.84, 200)))
    batch = lidar.filter_batch(ranges, u, geometry=geometry)
    assert not batch.fallback.any()
    assert len(batch) == 200
    assert batch.solve_time >= 0.0
    _assert_same(batch, _loop(lidar, [geometry.scan(row) for row in ranges], u))


@pytest.mark.parametrize("backend", ["daqp", "auto"])
def test_a_row_violated_below_the_backends_tolerance_is_the_single_filters(backend: str) -> None:
    """u_nom = 0 misses the row of the beam at range_min by 2e-12: DAQP keeps u_nom, the exact
    optimum moves by 1.5e-11; the batch hands it over. With the compiled planar backend
    (auto, with numba) the batch runs the loop's own compiled step, which decides it."""
    pytest.importorskip("daqp")
    lidar = LidarSafetyFilter(0.05, 0.15, gamma=1.0, eps=0.0, backend=backend)
    geometry = ScanGeometry(-0.625, math.pi / 8, 0.1, 3.5)
    ranges = np.ones((2, 16))
    ranges[1, 10] = -math.inf
    u = np.zeros((2, 2))
    batch = lidar.filter_batch(ranges, u, geometry=geometry)
    compiled = lidar._kernels is not None
    assert batch.fallback.tolist() == [False, not compiled]
    loop = _loop(lidar, [geometry.scan(row) for row in ranges], u)
    _assert_same(batch, loop)
    if compiled:
        assert batch.u.tobytes() == loop.u.tobytes()


@given(case=point_batches())
def test_compiled_point_steps_give_the_loops_command_bit_for_bit(
    case: tuple[LidarSafetyFilter, list[np.ndarray], np.ndarray],
) -> None:
    """The same for point sets: both run lidar_jit.filter_step on the same points."""
    lidar, point_sets, u = case
    if lidar._kernels is None:
        pytest.skip("the filter has no compiled steps (numba off, or another backend)")
    batch = filter_batch(lidar, point_sets, u)
    loop = _loop(lidar, list(point_sets), u)
    decided = ~batch.fallback
    assert batch.u[decided].tobytes() == loop.u[decided].tobytes()
    assert batch.status.tolist() == loop.status.tolist()


@pytest.mark.filterwarnings("ignore:a scan has no return at all")  # an all-+inf draw
@given(case=scan_batches(readings=ORDINARY, full=True))
def test_compiled_steps_give_the_loops_command_bit_for_bit(
    case: tuple[LidarSafetyFilter, ScanGeometry, np.ndarray, np.ndarray],
) -> None:
    """Where the filter has compiled steps (the planar backend, numba), a batch of scans whose
    every beam is usable gives each robot the loop's command bit for bit: both run
    lidar_jit.scan_step on the same obstacle ranges, where it decides."""
    lidar, geometry, ranges, u = case
    if lidar._kernels is None:
        pytest.skip("the filter has no compiled steps (numba off, or another backend)")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SensorWarning)
        batch = lidar.filter_batch(ranges, u, geometry=geometry)
        loop = _loop(lidar, [geometry.scan(row) for row in ranges], u)
    decided = ~batch.fallback
    assert batch.u[decided].tobytes() == loop.u[decided].tobytes()
    assert batch.status.tolist() == loop.status.tolist()


def test_bounds_alone_are_solved_in_the_batch() -> None:
    """Robots without a point whose u_nom leaves the input bounds: a QP of bounds only."""
    lidar = LidarSafetyFilter(0.05, 0.2, input_bounds=TURTLEBOT3_INPUT_BOUNDS)
    points = [np.zeros((0, 2)), np.zeros((0, 2))]
    u = np.array([[0.25, 0.0], [0.3, -4.0]])
    with _few_qps(0):
        batch = filter_batch(lidar, points, u)
    assert not batch.fallback.any()
    assert batch.status.tolist() == ["unconstrained", "unconstrained"]
    _assert_same(batch, _loop(lidar, points, u))


def test_an_empty_batch() -> None:
    lidar = LidarSafetyFilter(0.05, 0.2)
    geometry = ScanGeometry(0.0, 2.0 * math.pi / 360, 0.12, 3.5)
    for batch in (
        lidar.filter_batch(np.zeros((0, 360)), np.zeros((0, 2)), geometry=geometry),
        lidar.filter_batch([], np.zeros((0, 2))),
    ):
        assert len(batch) == 0
        assert batch.u.shape == (0, 2)


def test_scratch_buffers_do_not_leak_into_results() -> None:
    """scan_rows and filter_batch reuse this thread's (B, K) buffers: what they returned
    stays as it was when the next call overwrites them."""
    lidar = LidarSafetyFilter(0.05, 0.2)
    geometry = ScanGeometry(-math.pi, math.pi / 8, 0.1, 3.5)
    near, far = np.full((2, 16), 0.4), np.full((2, 16), 2.0)
    rows, usable = scan_rows(lidar, geometry, near)
    a1, h_min = rows.flat[0].copy(), rows.h_min.copy()
    first = lidar.filter_batch(near, np.array([[0.2, 0.0], [0.1, 1.0]]), geometry=geometry)
    u = first.u.copy()
    lidar.filter_batch(far, np.zeros((2, 2)), geometry=geometry)
    np.testing.assert_array_equal(rows.flat[0], a1)
    np.testing.assert_array_equal(rows.h_min, h_min)
    np.testing.assert_array_equal(first.u, u)
    assert usable.all()


@pytest.mark.parametrize("K", [7, 8, 360, 2040, 2048])
def test_row_counts(K: int) -> None:
    rng = np.random.default_rng(K)
    mask = rng.random((5, K)) < 0.3
    mask[0] = True  # the fullest byte lanes
    mask[1] = False
    np.testing.assert_array_equal(batch_rows._row_counts(mask), np.count_nonzero(mask, axis=1))


def test_uncommon_cases_go_through_the_single_filter() -> None:
    lidar = LidarSafetyFilter(0.05, 0.2, alpha=lambda h: 10.0 * h)  # not a Power: fallback
    points = [np.array([[0.3, 0.0]]), np.zeros((0, 2))]
    u = np.array([[0.2, 0.0], [0.1, 0.0]])
    batch = lidar.filter_batch(points, u)
    assert batch.fallback.all()
    _assert_same(batch, _loop(lidar, list(points), u))


def test_infeasible_rows_are_relaxed_as_in_the_loop() -> None:
    lidar = LidarSafetyFilter(0.05, 0.2, input_bounds=TURTLEBOT3_INPUT_BOUNDS)
    ring = np.array([[0.1 * math.cos(a), 0.1 * math.sin(a)] for a in np.linspace(0, 6, 12)])
    u = np.array([[0.2, 0.0], [0.0, 0.0]])
    with _few_qps(0):  # the batched method finds no optimum and hands them over
        batch = lidar.filter_batch([ring, ring], u)
    # The ring is inside d (h < 0): the relaxation reads "recovering", with its slack.
    assert batch.status.tolist() == ["recovering", "recovering"]
    assert batch.relaxed.all()
    assert (batch.h < 0.0).all()
    assert batch.fallback.all()
    _assert_same(batch, _loop(lidar, [ring, ring], u))


def test_sensor_off_the_axle() -> None:
    lidar = LidarSafetyFilter(0.05, 0.2)
    geometry = ScanGeometry(-math.pi, math.pi / 8, 0.1, 3.5, sensor_pose=(0.05, 0.0, 0.1))
    ranges = np.full((3, 16), 0.5)
    u = np.array([[0.2, 0.0], [0.0, 1.0], [0.1, -1.0]])
    batch = lidar.filter_batch(ranges, u, geometry=geometry)
    _assert_same(batch, _loop(lidar, [geometry.scan(row) for row in ranges], u))


def test_geometry_of_a_scan() -> None:
    scan = LaserScan(np.ones(8), -1.0, 0.25, 0.1, 4.0, at_max="free")
    geometry = ScanGeometry.of(scan)
    assert geometry.scan(np.ones(8)).angles().tolist() == scan.angles().tolist()
    lidar = LidarSafetyFilter(0.05, 0.2)
    ranges = np.full((2, 8), 4.0)
    by_scan = lidar.filter_batch(ranges, np.zeros((2, 2)), geometry=scan)
    assert by_scan.status.tolist() == ["unconstrained"] * 2


@pytest.mark.parametrize(
    ("data", "u", "geometry", "error"),
    [
        (np.ones((2, 4)), np.zeros((3, 2)), ScanGeometry(0.0, 0.1, 0.1, 4.0), DimensionError),
        (np.ones(4), np.zeros((1, 2)), ScanGeometry(0.0, 0.1, 0.1, 4.0), DimensionError),
        (np.ones((1, 4)), np.zeros((1, 3)), ScanGeometry(0.0, 0.1, 0.1, 4.0), DimensionError),
        ([np.ones((2, 3))], np.zeros((1, 2)), None, DimensionError),
        ([np.full((2, 2), math.nan)], np.zeros((1, 2)), None, InvalidParameterError),
        (np.array([["a"]]), np.zeros((1, 2)), ScanGeometry(0.0, 0.1, 0.1, 4.0),
         InvalidParameterError),
        (5, np.zeros((1, 2)), None, InvalidParameterError),
        ([np.ones((1, 2))], [[math.inf, 0.0]], None, InvalidParameterError),
    ],
)  # fmt: skip
def test_bad_input_raises(data: object, u: object, geometry: object, error: type) -> None:
    with pytest.raises(error):
        filter_batch(LidarSafetyFilter(0.05, 0.2), data, u, geometry=geometry)  # type: ignore[arg-type]


def test_bad_geometry_raises() -> None:
    with pytest.raises(InvalidParameterError):
        ScanGeometry(0.0, -0.1, 0.1, 4.0)


@given(
    st.lists(
        st.tuples(st.floats(-2.0, 2.0), st.floats(-2.0, 2.0), st.floats(-1.0, 1.0)),
        min_size=1,
        max_size=6,
    ),
    st.tuples(st.floats(-1.0, 1.0), st.floats(-1.0, 1.0)),
)
def test_kernel_matches_an_independent_solver(
    rows: list[tuple[float, float, float]], nominal: tuple[float, float]
) -> None:
    """solve_rows against quadprog through qpsolvers, on random rows with bounds."""
    pytest.importorskip("quadprog", reason="the independent reference solver (the fast extra)")
    from qpsolvers import solve_qp

    a = np.array(rows)
    lower, upper = np.array([-1.5, -1.5]), np.array([1.5, 1.5])
    u_nom = np.array([nominal])
    inverse = np.linalg.inv(np.array([[1.0, 0.2], [0.0, 0.5]]))
    u, ok = solve_rows(a[None, :, 0], a[None, :, 1], a[None, :, 2], u_nom, inverse, lower, upper)
    weight = np.linalg.inv(inverse)
    P = 2.0 * weight.T @ weight
    reference = solve_qp(P, -P @ u_nom[0], -a[:, :2], a[:, 2], lb=lower, ub=upper,
                         solver="quadprog")  # fmt: skip
    if reference is None:  # quadprog gives up on some degenerate rows: nothing to compare
        return
    assert ok[0]
    np.testing.assert_allclose(u[0], reference, atol=1e-6)


def test_recovering_where_h_is_negative_as_in_the_loop() -> None:
    # Robots inside d (h < 0) solved by the batched kernel, not handed over, still read
    # "recovering", as FilterResult.of makes the loop's; the robot outside reads as before.
    # The paper's γh³ (no recovery branch): these small QPs stay feasible below 0.
    lidar = LidarSafetyFilter(0.05, 0.2, input_bounds=TURTLEBOT3_INPUT_BOUNDS, alpha=cubic(100.0))
    points = [np.array([[0.15, 0.0]]), np.array([[0.2, 0.05]]), np.array([[1.0, 0.0]])]
    u = np.array([[-0.1, 0.0], [0.1, 0.5], [0.1, 0.0]])
    with _few_qps(0):
        batch = lidar.filter_batch(points, u)
    loop = _loop(lidar, list(points), u)
    _assert_same(batch, loop)
    assert (batch.h[:2] < 0.0).all()
    assert batch.h[2] > 0.0
    assert batch.status.tolist() == ["recovering", "recovering", "optimal"]
    assert not batch.fallback[:2].any()  # the batched kernel's own status, not the loop's
    assert not batch.relaxed.any()


def test_a_sampled_data_filter_hands_every_robot_to_the_loop() -> None:
    lidar = LidarSafetyFilter(
        0.05, 0.2, input_bounds=TURTLEBOT3_INPUT_BOUNDS, control_period=0.1, latency=0.02
    )
    points = [np.array([[0.4, 0.0]]), np.array([[0.15, 0.0]]), np.zeros((0, 2))]
    u = np.array([[0.2, 0.0], [0.0, 0.0], [0.1, 0.0]])
    with _few_qps(0):
        batch = lidar.filter_batch(points, u)
    assert batch.fallback.all()
    _assert_same(batch, _loop(lidar, list(points), u))
    assert batch.status[1] == "recovering"


@given(
    st.integers(1, 6),
    st.lists(
        st.tuples(st.floats(-3.0, 3.0), st.floats(-3.0, 3.0), st.floats(-1.0, 1.0)),
        min_size=1,
        max_size=6,
    ),
)
def test_a_given_slack_changes_no_bit_of_the_kernel(
    robots: int, rows: list[tuple[float, float, float]]
) -> None:
    """solve_rows with the rows' slack at u_nom handed over (the fleet filter's path) gives
    the answers of solve_rows computing it, bit for bit."""
    rng = np.random.default_rng(robots)
    base = np.array(rows)
    a1 = np.tile(base[:, 0], (robots, 1)) * rng.uniform(0.5, 1.5, (robots, len(rows)))
    a2 = np.tile(base[:, 1], (robots, 1))
    alpha = np.tile(base[:, 2], (robots, 1))
    alpha[:, -1] = math.inf  # a padding row
    a1[:, -1] = a2[:, -1] = 0.0
    nominal = rng.uniform(-1.0, 1.0, (robots, 2))
    inverse = np.diag([1.0, 20.0])
    lower, upper = np.array([-0.8, -2.0]), np.array([0.8, 2.0])
    slack = a1 * nominal[:, 0:1]
    slack += a2 * nominal[:, 1:2]
    slack += alpha
    u, ok = solve_rows(a1, a2, alpha, nominal, inverse, lower, upper)
    u_given, ok_given = solve_rows(a1, a2, alpha, nominal, inverse, lower, upper, slack)
    np.testing.assert_array_equal(ok, ok_given)
    np.testing.assert_array_equal(u[ok], u_given[ok])


def _unseen_room_row_by_row(
    lidar: LidarSafetyFilter, geometry: ScanGeometry, usable: np.ndarray[Any, Any]
) -> np.ndarray[Any, Any]:
    """unseen_room's bound one row at a time, in Python floats (the reference), for beams
    that tile a turn and d > l."""
    K, increment = usable.shape[1], geometry.angle_increment
    radius = lidar.safe_distance - lidar.nid_offset
    wrap = max(0.0, 2.0 * math.pi - K * increment) + 1e-9
    room = np.zeros(usable.shape[0])
    for row in range(usable.shape[0]):
        beams = np.flatnonzero(usable[row])
        if not beams.size:
            continue
        steps = np.diff(beams, append=beams[0] + K)  # to the next usable beam, wrapping
        span = float(steps.max()) * increment * (1.0 + 1e-9) + wrap
        reach = min(max(radius, lidar.min_obstacle_width / span), geometry.range_max)
        room[row] = max(0.0, reach - radius - 1e-9 * (reach + radius)) * lidar.unseen_gain
    room *= 1.0 - 1e-9
    return room


@given(
    st.integers(0, 2**31),
    st.integers(1, 400),
    st.floats(0.0, 1.0),
    st.sampled_from([1.0, 1.0 + 1e-12, 1.5]),
    st.floats(0.01, 0.3),
)
def test_the_unseen_room_of_all_rows_at_once_is_each_rows_bit_for_bit(
    seed: int, K: int, share: float, turns: float, width: float
) -> None:
    """unseen_room's widest gaps of every row at once (widest_gaps) give the bound that the
    rows one by one give, bit for bit: rows with no, one, some and every beam usable, runs
    that wrap past the last beam, beams that tile a turn or more."""
    from hnbf.robots.batch_coverage import unseen_room, widest_gaps

    rng = np.random.default_rng(seed)
    lidar = LidarSafetyFilter(0.05, 0.2, min_obstacle_width=width)
    geometry = ScanGeometry(-math.pi, turns * 2.0 * math.pi / K, 0.12, 3.5)
    usable = rng.uniform(size=(12, K)) < share
    usable[0] = False
    usable[1] = True
    usable[2] = False
    usable[2, int(rng.integers(0, K))] = True
    if K > 2:  # a run across the wrap
        usable[3] = True
        usable[3, : K // 3] = False
        usable[3, -(K // 3) :] = False
    expected = _unseen_room_row_by_row(lidar, geometry, usable)
    found = unseen_room(lidar, geometry, usable)
    assert found.tobytes() == expected.tobytes()
    seen = usable.any(axis=1)
    gaps = widest_gaps(usable[seen])
    for row, gap in zip(np.flatnonzero(seen), gaps, strict=True):
        beams = np.flatnonzero(usable[row])
        assert gap == np.diff(beams, append=beams[0] + K).max()


@given(
    st.integers(0, 2**31),
    st.floats(0.12, 0.4),
    st.floats(0.01, 0.1),
    st.floats(0.01, 0.3),
    st.floats(0.2, 3.0),
)
def test_the_unseen_room_is_a_lower_bound_of_the_rule(
    seed: int, distance: float, offset: float, width: float, gain: float
) -> None:
    """unseen_room (which lets filter_batch skip the unseen rule for a slow enough v) is at
    most −v_lo and v_hi of LidarSafetyFilter's own rule, on full-turn scans with random runs
    of unusable beams; and it is positive for a scan with one dropped beam."""
    from hnbf.robots.batch_coverage import unseen_room
    from hnbf.robots.lidar import _coverage_of

    rng = np.random.default_rng(seed)
    lidar = LidarSafetyFilter(offset, distance, min_obstacle_width=width, unseen_gain=gain)
    geometry = ScanGeometry(-math.pi, 2.0 * math.pi / 360, 0.12, 3.5)
    ranges = rng.uniform(0.3, 3.4, (8, 360))
    for row in range(8):
        for _ in range(int(rng.integers(1, 4))):
            start, length = int(rng.integers(0, 360)), int(rng.integers(1, 40))
            ranges[row, np.arange(start, start + length) % 360] = math.nan
    ranges[0] = 1.0
    ranges[0, 17] = math.nan  # one dropped beam
    usable = np.isfinite(ranges)
    room = unseen_room(lidar, geometry, usable)
    if width / (2.0 * geometry.angle_increment) > 1.01 * (distance - offset) > 0.0:
        assert room[0] > 0.0
    for row in range(8):
        limits = lidar._unseen_limits(
            _coverage_of(geometry.scan(ranges[row]), (0.0, 0.0, 0.0)), None
        )
        if limits is not None:
            assert room[row] <= -limits[0]
            assert room[row] <= limits[1]


@pytest.mark.parametrize("compiled", [True, False])
@pytest.mark.parametrize(
    ("bad", "message"),
    [
        (math.nan, r"scans_or_points\[1\]: got a point coordinate .*nan"),
        (math.inf, r"scans_or_points\[1\]: got a point coordinate .*inf"),
        (1e200, r"scans_or_points\[1\]: got a point coordinate .*1e\+200"),
    ],
)
def test_a_bad_point_is_named_on_either_path(bad: float, message: str, compiled: bool) -> None:
    """The compiled point minima check the coordinates; the error is the single filter's."""
    points = [np.ones((3, 2)), np.ones((4, 2)), np.full((2, 2), bad)]
    points[1][2, 1] = bad
    with _few_qps(None if compiled else 0), pytest.raises(InvalidParameterError, match=message):
        filter_batch(LidarSafetyFilter(0.05, 0.2), points, np.zeros((3, 2)))
    single = message.replace(r"scans_or_points\[1\]", "scan_or_points")
    with pytest.raises(InvalidParameterError, match=single):
        LidarSafetyFilter(0.05, 0.2).filter(points[1], np.zeros(2))


@given(case=point_batches())
def test_compiled_point_steps_give_point_rows_minima(
    case: tuple[LidarSafetyFilter, list[np.ndarray], np.ndarray],
) -> None:
    """h_b and |I_ε,b| of the compiled points route are point_rows' (the lockstep route's),
    bit for bit, and the loop's active-set sizes."""
    lidar, point_sets, u = case
    if batch_module._compiled_route(lidar, batch_module._point_steps_kernel) is None:
        pytest.skip("the filter has no compiled steps (numba off, or another backend)")
    batch = filter_batch(lidar, point_sets, u)
    l = lidar.nid_offset
    rows = batch_rows.point_rows(point_sets, l, l, lidar.safe_distance, lidar.eps)
    assert batch.h.tobytes() == rows.h_min.tobytes()
    assert batch.active_count.tolist() == rows.count.tolist()
    loop = _loop(lidar, list(point_sets), u)
    assert batch.active_count.tolist() == loop.active_count.tolist()
