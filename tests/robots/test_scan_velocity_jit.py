"""The velocity estimate's compiled passes (:mod:`hnbf.robots.scan_velocity_jit`) against its
NumPy path: the same estimate, bit for bit, and each pass against the NumPy lines it replaces."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Any, TypeVar

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from tests import real_scans

from hnbf import _jit
from hnbf.robots import scan_velocity
from hnbf.robots.scan_velocity import VelocityEstimate, estimate_point_velocities


@pytest.fixture(autouse=True)
def _compiled() -> None:
    if not _jit.enabled():
        pytest.skip("numba is not installed or HNBF_JIT=0: no compiled pass to compare")


T = TypeVar("T")


def _both(call: Callable[..., T], *args: Any, **options: Any) -> tuple[T, T]:
    """``call(*args, **options)`` compiled, then on the NumPy path (``HNBF_JIT=0``)."""
    compiled = call(*args, **options)
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("HNBF_JIT", "0")
        plain = call(*args, **options)
    return compiled, plain


def _assert_same(compiled: VelocityEstimate, plain: VelocityEstimate) -> None:
    for name in ("velocities", "matched", "labels"):
        got, expected = getattr(compiled, name), getattr(plain, name)
        assert got.dtype == expected.dtype, name
        assert np.array_equal(got, expected), name


def _moving_scene(rng: np.random.Generator, bodies: int, duplicated: bool) -> Iterator[np.ndarray]:
    """Two scans of ``bodies`` arcs (some moved by up to 0.15 m, some at rest, one a wall
    wider than ``max_extent``) with range noise, and repeated points when ``duplicated``."""
    for shift in (np.zeros(2), None):
        parts = []
        for body in range(bodies):
            centre = np.array([1.0 + body, 0.6 * body - 1.0])
            angles = np.linspace(-1.2, 1.2, 4 + 3 * body)
            arc = centre + 0.15 * np.column_stack((np.cos(angles), np.sin(angles)))
            if shift is None and body % 2 == 0:
                arc = arc + rng.uniform(-0.15, 0.15, 2)
            parts.append(arc)
        wall = np.column_stack((np.full(40, 4.0), np.linspace(-2.0, 2.0, 40)))
        points = np.concatenate([*parts, wall]) + rng.normal(0.0, 0.004, (1, 2))
        if duplicated:
            points[rng.integers(points.shape[0], size=5)] = points[0]
        yield points


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    bodies=st.integers(0, 6),
    duplicated=st.booleans(),
    min_points=st.integers(1, 4),
    static_ratio=st.sampled_from([0.0, 0.4, 0.9, 1.0]),
    tolerance=st.sampled_from([0.0, 0.005, 0.05]),
    relabel=st.booleans(),
)
def test_the_compiled_estimate_is_the_numpy_estimate_bit_for_bit(
    seed: int,
    bodies: int,
    duplicated: bool,
    min_points: int,
    static_ratio: float,
    tolerance: float,
    relabel: bool,
) -> None:
    """Moving and resting arcs, a wall, repeated points; with and without the previous scan's
    labels (a stream), every static-test setting: velocities, matches and labels equal to the
    NumPy path's, dtypes included."""
    rng = np.random.default_rng(seed)
    previous, current = _moving_scene(rng, bodies, duplicated)
    labels = None
    if relabel:
        labels = estimate_point_velocities(previous, previous, 0.2).labels
    options = {
        "min_points": min_points,
        "static_ratio": static_ratio,
        "surface_tolerance": tolerance,
        "previous_labels": labels,
    }
    compiled, plain = _both(estimate_point_velocities, previous, current, 0.2, **options)
    _assert_same(compiled, plain)


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    count=st.integers(0, 300),
    previous_count=st.integers(0, 300),
    scale=st.sampled_from([0.05, 1.0, 3.0]),
)
def test_the_compiled_estimate_of_scattered_points(
    seed: int, count: int, previous_count: int, scale: float
) -> None:
    """Scattered points (no cluster, one cluster, clusters of one point) and empty scans."""
    rng = np.random.default_rng(seed)
    previous = rng.uniform(-scale, scale, (previous_count, 2))
    current = rng.uniform(-scale, scale, (count, 2))
    compiled, plain = _both(
        estimate_point_velocities, previous, current, 0.1, previous_pose=(0.1, 0.0, 0.2),
        current_pose=(0.0, 0.05, 0.0), min_points=1,
    )  # fmt: skip
    _assert_same(compiled, plain)


def test_the_compiled_estimate_on_the_real_log() -> None:
    """The first 200 scans of BreezySLAM's real log (a 240° scanner with wheel odometry, where
    the static test runs at almost every scan), as the node streams them: the same estimates."""
    real_scans.require_shared_data_dir()
    from hnbf.robots.ros.core import NodeParameters

    lidar = NodeParameters().make_filter()
    log = []
    for entry in real_scans.iter_breezyslam_log(sensor_pose=real_scans.BREEZYSLAM_SENSOR_POSE):
        log.append(entry)
        if len(log) == 200:
            break
    points = [lidar._scan_points(scan) for _, scan, _ in log]
    labels = None
    moving = 0
    for k in range(1, len(log)):
        compiled, plain = _both(
            estimate_point_velocities, points[k - 1], points[k], log[k][0] - log[k - 1][0],
            previous_pose=log[k - 1][2], current_pose=log[k][2], previous_labels=labels,
        )  # fmt: skip
        _assert_same(compiled, plain)
        labels = compiled.labels
        moving += bool(compiled.velocities.any())
    assert moving > 100  # the static test's passes ran


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    count=st.integers(1, 200),
    clusters=st.integers(1, 20),
)
def test_cluster_stats_are_the_numpy_centroids_sizes_and_extents(
    seed: int, count: int, clusters: int
) -> None:
    """Centroids (the sums in point order), sizes and bounding-box diagonals, bit for bit."""
    rng = np.random.default_rng(seed)
    clusters = min(clusters, count)
    labels = np.concatenate((np.arange(clusters), rng.integers(0, clusters, count - clusters)))
    rng.shuffle(labels)
    points = rng.normal(0.0, 10.0 ** rng.uniform(-3, 2), (count, 2))
    compiled, plain = _both(scan_velocity._cluster_stats, points, labels, clusters, True)
    for got, expected in zip(compiled, plain, strict=True):
        assert got.dtype == expected.dtype
        assert np.array_equal(got, expected)


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    reference_count=st.integers(1, 60),
    query_count=st.integers(0, 60),
    spread=st.sampled_from([0.02, 0.1, 1.0]),
    grouped=st.booleans(),
)
def test_the_compiled_surface_distance_is_numpys(
    seed: int, reference_count: int, query_count: int, spread: float, grouped: bool
) -> None:
    """r(x) after the tree's query, plain and grouped (one and two reference points, points
    within 2·gap of each other and far apart, repeated points): the same distances."""
    rng = np.random.default_rng(seed)
    if grouped:  # (the reverse test queries each cluster's previous points: at least one)
        query_count = max(query_count, 1)
    reference = rng.normal(0.0, spread, (reference_count, 2))
    reference[rng.integers(reference_count, size=reference_count // 5)] = reference[0]
    query = rng.normal(0.0, spread, (query_count, 2))
    if grouped:
        groups = int(rng.integers(1, 4))
        reference_group = np.concatenate(
            (np.arange(groups) % reference_count, rng.integers(0, groups, reference_count))
        )[:reference_count]
        used = np.unique(reference_group)
        query_group = rng.choice(used, query_count)
        call: Callable[..., np.ndarray] = scan_velocity._grouped_surface_distance
        args: tuple[object, ...] = (reference, reference_group, query, query_group, 0.1)
    else:
        from scipy.spatial import cKDTree

        call = scan_velocity._surface_distance
        args = (cKDTree(reference), reference, query, 0.1)
    compiled, plain = _both(call, *args)
    assert np.array_equal(compiled, plain)


@pytest.mark.parametrize("own", [1, 2])
def test_a_small_groups_surface_never_takes_another_groups_point(own: int) -> None:
    """A group of one or two points, whose k-d tree neighbours include another group's points
    (lifted far away, but within 2·gap in the plane): its surface is its own points alone,
    compiled and in NumPy."""
    own_points = [[0.0, 0.0], [0.0, -0.3]][:own]
    reference = np.array([*own_points, [0.05, 0.0], [0.1, 0.0], [0.15, 0.0]])
    reference_group = np.array([0] * own + [1, 1, 1])
    query = np.array([[0.05, 0.01]])
    compiled, plain = _both(
        scan_velocity._grouped_surface_distance, reference, reference_group, query,
        np.array([0]), 0.1,
    )  # fmt: skip
    assert compiled.tolist() == plain.tolist() == [float(np.hypot(0.05, 0.01))]


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    sizes=st.lists(st.integers(1, 9), min_size=1, max_size=12),
    ties=st.booleans(),
)
def test_group_medians_are_numpys(seed: int, sizes: list[int], ties: bool) -> None:
    """Medians of runs of one to nine values (odd and even sizes, repeated values)."""
    rng = np.random.default_rng(seed)
    group = np.repeat(np.arange(len(sizes)) * 2, sizes)  # labels need not be consecutive
    values = rng.uniform(0.0, 1.0, group.shape[0])
    if ties:
        values = np.round(values, 1)
    clusters = np.arange(len(sizes)) * 2
    compiled, plain = _both(scan_velocity._group_medians, values, group, clusters)
    assert np.array_equal(compiled, plain)
    expected = [np.median(values[group == g]) for g in clusters]
    assert np.array_equal(compiled, expected)


def test_the_estimate_takes_every_compiled_pass() -> None:
    """With numba each pass is the compiled one (else every comparison here would compare
    NumPy with itself)."""
    for name in ("components", "cluster_stats", "surface_distance", "group_medians"):
        assert scan_velocity._kernel(name) is not None, name


def test_group_medians_refuse_more_runs_than_outputs() -> None:
    """The kernel writes no median beyond its output: more runs than room give −1, and so
    do labels that are not sorted (the NumPy path takes them)."""
    from hnbf.robots.scan_velocity_jit import compiled

    kernel = compiled("group_medians")
    medians = np.full(2, np.nan)
    group = np.array([0, 1, 1, 2], dtype=np.int64)
    assert kernel(np.array([1.0, 2.0, 3.0, 4.0]), group, medians) == -1
    assert kernel(np.array([1.0, 2.0, 3.0, 4.0]), group, np.empty(3)) == 3
    unsorted = np.array([1, 0], dtype=np.int64)
    assert kernel(np.array([1.0, 2.0]), unsorted, np.empty(2)) == -1
    medians = scan_velocity._group_medians(np.array([1.0, 2.0]), unsorted, np.array([0, 1]))
    assert medians.tolist() == [2.0, 1.0]  # NumPy's: each group's own value


def test_components_label_in_the_order_of_first_points() -> None:
    """Union-find over pairs given in any order (a chain backwards, a star): scipy's labels,
    0 for the component of point 0, then in the order of each component's first point."""
    from hnbf.robots.scan_velocity_jit import compiled

    kernel = compiled("components")
    labels = np.empty(8, dtype=np.int64)
    pairs = np.array([[6, 7], [5, 6], [2, 4], [1, 3], [3, 5]], dtype=np.int64)
    assert kernel(8, pairs, labels) == 3
    assert labels.tolist() == [0, 1, 2, 1, 2, 1, 1, 1]
    assert kernel(0, np.zeros((0, 2), dtype=np.int64), np.empty(0, dtype=np.int64)) == 0
