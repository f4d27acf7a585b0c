"""The LIDAR filter with a velocity per point (issue 14), and the two-scan velocity estimator."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import hnbf
from hnbf.apps.sim.lidar import cast_rays
from hnbf.apps.sim.world import Circle, World, box_walls
from hnbf.core.barriers import MappedBarrier, OffsetPointMap
from hnbf.core.class_k import cubic
from hnbf.core.systems import Unicycle
from hnbf.robots.scan_velocity import Method, estimate_point_velocities

L, D, GAMMA = 0.05, 0.3, 100.0
POINTS = np.array([[0.6, 0.1], [0.55, -0.2], [1.5, 0.4], [0.4, 0.5]])
VELOCITIES = np.array([[-0.3, 0.0], [-0.1, 0.2], [0.0, 0.0], [0.1, -0.4]])


def _lidar(**options: object) -> hnbf.LidarSafetyFilter:
    return hnbf.LidarSafetyFilter(L, D, gamma=GAMMA, eps=1e9, **options)  # type: ignore[arg-type]


def test_rows_are_those_of_the_generic_filter_over_moving_points() -> None:
    # At the origin pose the robot frame is the world frame: the LIDAR rows must be those of
    # SafetyFilter over MappedBarrier(MovingPointSetBarrier, OffsetPointMap) on the unicycle.
    barrier = MappedBarrier(hnbf.MovingPointSetBarrier(POINTS, VELOCITIES, D), OffsetPointMap(L))
    generic = hnbf.SafetyFilter(
        Unicycle(), barrier, alpha=cubic(GAMMA), eps=1e9, alpha_argument="component"
    )
    lidar = _lidar()
    for u_nom in ([0.22, 0.0], [0.1, 1.5], [-0.2, -2.0]):
        ours = lidar.filter(POINTS, u_nom, velocities=VELOCITIES)
        theirs = generic.filter(np.zeros(3), u_nom, 0.0)
        np.testing.assert_allclose(ours.u, theirs.u, atol=1e-7)
        assert ours.h == pytest.approx(theirs.h, abs=1e-12)
        q = np.array([L, 0.0]) - POINTS
        np.testing.assert_allclose(
            ours.active.time_derivatives, -2.0 * np.einsum("ij,ij->i", q, VELOCITIES)
        )
        np.testing.assert_allclose(ours.active.time_derivatives, theirs.active.time_derivatives)


def test_zero_velocities_give_the_papers_filter() -> None:
    lidar = _lidar()
    for u_nom in ([0.22, 0.0], [0.2, 2.0]):
        static = lidar.filter(POINTS, u_nom)
        moving = lidar.filter(POINTS, u_nom, velocities=np.zeros_like(POINTS))
        np.testing.assert_allclose(moving.u, static.u, atol=1e-7)
        assert moving.h == static.h


def test_scan_velocities_follow_the_order_of_the_points() -> None:
    scan = hnbf.LaserScan([0.6, math.inf, 0.8, 0.7], -0.3, 0.2, 0.1, 3.5, time=0.0)
    points = scan.points()
    speeds = np.array([[-0.5, 0.0], [0.0, 0.3], [0.2, -0.1]])
    # unseen="ignore": explicit points have no field of view, this 4-beam scan has (test_unseen.py).
    lidar = _lidar(on_blind="ignore", min_usable_fraction=0.0, unseen="ignore")
    from_scan = lidar.filter(scan, [0.2, 0.0], velocities=speeds)
    from_points = lidar.filter(points, [0.2, 0.0], velocities=speeds)
    np.testing.assert_allclose(from_scan.u, from_points.u)
    with pytest.raises(hnbf.DimensionError, match=r"expected \(3, 2\)"):
        lidar.filter(scan, [0.2, 0.0], velocities=speeds[:2])


def test_stored_scan_moves_its_points_with_time() -> None:
    lidar = _lidar()
    pose, tau = np.array([0.3, -0.2, 0.4]), 2.0
    lidar.update_scan(POINTS, pose, time=tau, velocities=VELOCITIES)
    now_pose, now = np.array([0.35, -0.18, 0.5]), 2.15
    result = lidar.filter_at(now_pose, [0.2, 0.3], time=now)
    # The same points moved by hand: world m_i(t) = s + R(θ)(z_i + v_i (t − τ)), then the
    # current frame; velocities rotated the same way.
    c, s = math.cos(pose[2]), math.sin(pose[2])
    rotation = np.array([[c, -s], [s, c]])
    world = pose[:2] + (POINTS + VELOCITIES * (now - tau)) @ rotation.T
    c1, s1 = math.cos(now_pose[2]), math.sin(now_pose[2])
    back = np.array([[c1, s1], [-s1, c1]])
    local = (world - now_pose[:2]) @ back.T
    speeds = VELOCITIES @ rotation.T @ back.T
    expected = _lidar().filter(local, [0.2, 0.3], velocities=speeds)
    np.testing.assert_allclose(result.u, expected.u, atol=1e-9)
    assert result.h == pytest.approx(expected.h, abs=1e-12)
    # The hybrid mode is the moving point set: the same h at the current pose and time.
    hybrid = lidar.hybrid_barrier
    assert hybrid is not None
    assert hybrid.value(now_pose, now) == pytest.approx(result.h, abs=1e-12)
    assert hnbf.check_barrier(hybrid, [now_pose], [now]).ok


def test_velocities_need_times() -> None:
    lidar = _lidar()
    with pytest.raises(hnbf.InvalidParameterError, match="without a time"):
        lidar.update_scan(POINTS, [0.0, 0.0, 0.0], velocities=VELOCITIES)
    lidar.update_scan(POINTS, [0.0, 0.0, 0.0], time=0.0, velocities=VELOCITIES)
    with pytest.raises(hnbf.InvalidParameterError, match="expected the current time"):
        lidar.filter_at([0.0, 0.0, 0.0], [0.1, 0.0])
    with pytest.raises(hnbf.InvalidParameterError, match="finite velocities"):
        lidar.filter(POINTS, [0.1, 0.0], velocities=np.full_like(POINTS, math.nan))
    lidar.update_scan(POINTS, [0.0, 0.0, 0.0], time=0.2)  # without: the static world again
    assert lidar.filter_at([0.0, 0.0, 0.0], [0.1, 0.0]).status == "optimal"


def _unicycle_loop(with_velocities: bool) -> float:
    """A robot driving along x at 0.22 m/s, two points closing in; the true min h."""
    lidar = hnbf.LidarSafetyFilter(
        L, D, gamma=GAMMA, input_bounds=hnbf.robots.lidar.TURTLEBOT3_INPUT_BOUNDS, eps=0.5
    )
    start = np.array([[1.6, 0.05], [1.0, 1.2]])
    speeds = np.array([[-0.2, 0.0], [0.0, -0.2]])  # slower than the robot: it can get away
    state, dt, lowest = np.zeros(3), 0.01, math.inf
    for step in range(500):
        t = step * dt
        world = start + speeds * t
        c, s = math.cos(state[2]), math.sin(state[2])
        back = np.array([[c, s], [-s, c]])
        local = (world - state[:2]) @ back.T
        velocities = speeds @ back.T if with_velocities else None
        result = lidar.filter(local, [0.22, 0.0], velocities=velocities)
        assert result.status == "optimal" or not with_velocities, result.detail
        u = result.u
        p = state[:2] + L * np.array([c, s])
        lowest = min(lowest, float(((world - p) ** 2).sum(axis=1).min()) - D * D)
        state = state + dt * np.array([u[0] * c, u[0] * s, u[1]])
    return lowest


def test_exact_velocities_keep_the_robot_clear_and_the_static_treatment_does_not() -> None:
    # Measured: +0.060 m² with the velocities, −0.0090 m² without (the default α's recovery
    # branch pushes back below 0; −0.02 or less with the paper's γh³ alone).
    assert _unicycle_loop(with_velocities=True) >= -1e-3
    assert _unicycle_loop(with_velocities=False) < -0.005


# ---------------------------------------------------------------------------- the estimator
def _scan(world: World, pose: np.ndarray, angles: np.ndarray) -> np.ndarray:
    ranges = cast_rays(world, pose[:2], angles + pose[2], 3.5)
    hit = np.isfinite(ranges)
    return np.column_stack((ranges[hit] * np.cos(angles[hit]), ranges[hit] * np.sin(angles[hit])))


def _estimator_errors(method: Method, speed: float) -> tuple[float, float]:
    """(mean ‖v̂ − v‖ on the moving disk's points, mean ‖v̂‖ on the walls') over 20 pairs of
    scans of a 360-beam, 5 Hz scanner on a robot driving at 0.15 m/s and turning."""
    angles = np.linspace(0.0, 2.0 * math.pi, 360, endpoint=False)
    walls = box_walls(-2.0, -2.0, 3.0, 2.0)
    dt, velocity = 0.2, np.array([-speed, -0.3 * speed])
    moving_errors, static_errors = [], []
    for k in range(20):
        t0, t1 = k * dt, (k + 1) * dt
        poses = [np.array([-1.0 + 0.15 * t, 0.02 * t, 0.1 * t]) for t in (t0, t1)]
        centers = [np.array([2.0, 1.0]) + velocity * t for t in (t0, t1)]
        scans = [
            _scan(World([*walls, Circle(c, 0.25)]), pose, angles)
            for c, pose in zip(centers, poses, strict=True)
        ]
        estimate = estimate_point_velocities(
            scans[0], scans[1], dt, previous_pose=poses[0], current_pose=poses[1], method=method
        )
        c, s = math.cos(poses[1][2]), math.sin(poses[1][2])
        world = poses[1][:2] + scans[1] @ np.array([[c, -s], [s, c]]).T
        on_disk = np.abs(np.hypot(*(world - centers[1]).T) - 0.25) < 1e-6
        truth = velocity @ np.array([[c, -s], [s, c]])  # R(−θ) v as a row vector
        moving_errors.extend(np.hypot(*(estimate.velocities[on_disk] - truth).T))
        static_errors.extend(np.hypot(*estimate.velocities[~on_disk].T))
    return float(np.mean(moving_errors)), float(np.mean(static_errors))


@pytest.mark.parametrize("speed", [0.0, 0.1, 0.2, 0.4])
def test_estimator_accuracy_as_measured(speed: float) -> None:
    # Measured (docs/moving_obstacles.md): mean error 0.03-0.075 m/s on the disk's points,
    # below 0.001 m/s on the walls'; the bounds are those measurements rounded up.
    moving, static = _estimator_errors("clusters", speed)
    assert moving <= 0.09
    assert static <= 0.002


def test_estimator_on_a_rigid_shift_and_its_errors() -> None:
    arc = np.array([[1.0 + 0.1 * math.cos(a), 0.1 * math.sin(a)] for a in np.linspace(0, 3, 20)])
    wall = np.array([[x, 1.0] for x in np.linspace(-1.0, 1.0, 40)])
    previous = np.vstack((arc, wall))
    current = np.vstack((arc + np.array([0.06, -0.02]), wall))
    methods: tuple[Method, ...] = ("clusters", "nearest")
    for method in methods:
        estimate = estimate_point_velocities(previous, current, 0.2, method=method)
        assert estimate.matched.all()
        np.testing.assert_allclose(estimate.velocities[20:], 0.0, atol=1e-12)
    clusters = estimate_point_velocities(previous, current, 0.2)
    np.testing.assert_allclose(clusters.velocities[:20], [[0.3, -0.1]] * 20, atol=1e-12)
    empty = estimate_point_velocities(np.zeros((0, 2)), current, 0.2)
    assert not empty.matched.any()
    with pytest.raises(hnbf.InvalidParameterError, match="both odometry poses"):
        estimate_point_velocities(previous, current, 0.2, previous_pose=[0.0, 0.0, 0.0])
    with pytest.raises(hnbf.DimensionError, match=r"expected \(N, 2\)"):
        estimate_point_velocities(previous[:, :1], current, 0.2)


def test_zero_velocities_are_the_static_rows_bit_for_bit_with_memory() -> None:
    # An estimate in a static world is 0 everywhere: update_scan and filter then take the
    # static path (compiled, scan memory kept), not the moving rows with ∂h/∂t = 0.
    scan = hnbf.LaserScan(np.full(360, 0.6), -math.pi, 2 * math.pi / 360, 0.12, 3.5, 1.0)
    zero = np.zeros((360, 2))
    static, estimated = _lidar(), _lidar()
    static.update_scan(scan, [0.0, 0.0, 0.0])
    estimated.update_scan(scan, [0.0, 0.0, 0.0], velocities=zero)
    assert estimated._stored_velocities is None
    for pose in ([0.02, 0.0, 0.1], [0.05, 0.01, -0.3]):
        a = static.filter_at(pose, [0.2, 0.5])
        b = estimated.filter_at(pose, [0.2, 0.5])
        np.testing.assert_array_equal(a.u, b.u)
        assert (a.status, a.h) == (b.status, b.h)
    plain, moving = (
        static.filter(scan, [0.2, 0.0]),
        static.filter(scan, [0.2, 0.0], velocities=zero),
    )
    np.testing.assert_array_equal(plain.u, moving.u)
    with pytest.raises(hnbf.DimensionError):  # still checked before it is found to be 0
        static.filter(scan, [0.2, 0.0], velocities=np.zeros((3, 2)))


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    count=st.integers(0, 400),
    gap=st.sampled_from([0.05, 0.1, 0.5]),
    duplicated=st.booleans(),
)
def test_clusters_are_the_connected_components_of_the_gap_graph(
    seed: int, count: int, gap: float, duplicated: bool
) -> None:
    """The clusters (a CSR graph built at once) against scipy's components of the same pairs
    as a COO matrix: the same count and labels, for scattered points, chains along walls and
    repeated points."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    from hnbf.robots.scan_velocity import _clusters

    rng = np.random.default_rng(seed)
    points = rng.uniform(-3.0, 3.0, (count, 2))
    points[: count // 2, 1] = 0.0  # a wall: one long chain
    if duplicated and count:
        points[rng.integers(count, size=count // 4)] = points[0]
    found, labels = _clusters(points, gap)
    pairs = cKDTree(points).query_pairs(gap, output_type="ndarray")
    graph = coo_matrix(
        (np.ones(pairs.shape[0], dtype=np.int8), (pairs[:, 0], pairs[:, 1])), (count, count)
    )
    expected, reference = connected_components(graph, directed=False) if count else (0, [])
    assert found == expected
    assert np.array_equal(labels, np.asarray(reference, dtype=np.intp))
    assert labels.dtype == np.intp


def _surface_distance_by_brute_force(reference: np.ndarray, query: np.ndarray, gap: float):
    """r(x) of the static test written out: the distance to the nearest reference point and to
    the segments from it to the second and third nearest, those no longer than 2·gap."""
    found = []
    for x in query:
        distance = np.hypot(*(reference - x).T)
        nearest = np.argsort(distance, kind="stable")[:3]
        start = reference[nearest[0]]
        best = distance[nearest[0]]
        for other in nearest[1:]:
            segment = reference[other] - start
            length2 = float(segment @ segment)
            if 0.0 < length2 <= 4.0 * gap * gap:
                along = min(max(float((x - start) @ segment) / length2, 0.0), 1.0)
                best = min(best, float(np.hypot(*(x - start - along * segment))))
        found.append(best)
    return np.array(found)


def _reverse_test_cluster_by_cluster(
    velocity, clusters, points, labels, previous, previous_labels, matches, dt, gap, tolerance,
    ratio,
):  # fmt: skip
    """The reverse static test as the module docstring states it, one cluster at a time."""
    explained = []
    for cluster in clusters:
        own = points[labels == cluster]
        old = previous[previous_labels == matches[cluster]]
        if old.shape[0] == 0:
            explained.append(False)
            continue
        at_rest = float(np.median(_surface_distance_by_brute_force(own, old, gap)))
        shifted = old + velocity[cluster] * dt
        in_motion = float(np.median(_surface_distance_by_brute_force(own, shifted, gap)))
        explained.append(at_rest <= tolerance or in_motion > ratio * at_rest)
    return np.array(explained, dtype=np.bool_)


@settings(max_examples=80, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    sizes=st.lists(st.integers(1, 12), min_size=1, max_size=7),
    interleaved=st.booleans(),
    ratio=st.sampled_from([0.4, 0.8]),
)
def test_the_reverse_static_test_of_all_clusters_at_once_is_the_rule_cluster_by_cluster(
    seed: int, sizes: list[int], interleaved: bool, ratio: float
) -> None:
    """``_reverse_explained`` (every cluster in one lifted k-d tree) decides as the rule
    written out cluster by cluster with brute-force distances: clusters of one and two points
    (their tree's third neighbour is another cluster's), clusters whose points are interleaved
    with another's, two clusters matched to one previous cluster, previous clusters that moved
    with the cluster (rest does not explain) and ones that stayed (it does)."""
    from hnbf.robots.scan_velocity import _reverse_explained

    rng = np.random.default_rng(seed)
    gap, dt, tolerance = 0.1, 0.2, 0.005
    count = len(sizes)
    labels = np.repeat(np.arange(count), sizes)
    centres = rng.uniform(-2.0, 2.0, (count, 2))
    if interleaved:
        centres[:] = centres[0]  # every cluster on the same spot: its neighbours are others'
    points = centres[labels] + rng.normal(0.0, 0.04, (labels.shape[0], 2))
    velocity = rng.uniform(-0.6, 0.6, (count, 2))
    # Each current cluster's previous cluster: where it was (moved) or where it is (static),
    # a few of its points with noise; one previous cluster is matched twice.
    previous_parts, previous_labels_parts = [], []
    for cluster in range(count):
        own = points[labels == cluster]
        picked = own[rng.integers(own.shape[0], size=int(rng.integers(1, 8)))]
        moved = rng.random() < 0.5
        part = picked - (velocity[cluster] * dt if moved else 0.0)
        previous_parts.append(part + rng.normal(0.0, 0.003, part.shape))
        previous_labels_parts.append(np.full(part.shape[0], cluster))
    previous = np.concatenate(previous_parts)
    previous_labels = np.concatenate(previous_labels_parts)
    order = rng.permutation(previous.shape[0])  # scan order is not cluster order
    previous, previous_labels = previous[order], previous_labels[order]
    matches = np.arange(count)
    if count > 1:
        matches[-1] = matches[0]
    clusters = np.flatnonzero(rng.random(count) < 0.8)
    if clusters.size == 0:
        clusters = np.array([0])
    got = _reverse_explained(
        velocity, clusters, points, labels, previous, previous_labels, matches, dt, gap,
        tolerance, ratio,
    )  # fmt: skip
    expected = _reverse_test_cluster_by_cluster(
        velocity, clusters, points, labels, previous, previous_labels, matches, dt, gap,
        tolerance, ratio,
    )  # fmt: skip
    assert got.dtype == np.bool_
    np.testing.assert_array_equal(got, expected)


def test_the_reverse_static_test_keeps_a_cluster_that_moved_and_stops_one_that_stayed() -> None:
    """Both outcomes of the reverse test, on clusters a few centimetres apart: a box side
    whose previous points are where it is now (rest explains it), and one whose previous
    points are where it was 0.2 s ago at 0.5 m/s (rest does not)."""
    from hnbf.robots.scan_velocity import _reverse_explained

    side = np.column_stack((np.full(8, 1.0), np.linspace(0.0, 0.14, 8)))
    beside = side + np.array([0.15, 0.0])
    points = np.concatenate((side, beside))
    labels = np.repeat([0, 1], 8)
    velocity = np.array([[0.5, 0.0], [0.5, 0.0]])
    previous = np.concatenate((side[::2], beside[1::2] - np.array([0.1, 0.0])))
    previous_labels = np.repeat([0, 1], 4)
    explained = _reverse_explained(
        velocity, np.array([0, 1]), points, labels, previous, previous_labels, np.array([0, 1]),
        0.2, 0.1, 0.005, 0.4,
    )  # fmt: skip
    assert explained.tolist() == [True, False]


def test_previous_labels_give_the_estimate_of_the_clusters_formed_again() -> None:
    """A stream of scans whose previous clusters are the labels of the estimate before
    (``previous_labels``, as the node passes them) estimates what forming them again does,
    bit for bit: a disk walking past walls, seen by a robot that drives and turns, and one scan
    without a point (its estimate and the next have nothing to match, and still give the
    clusters that the one after takes)."""
    angles = np.linspace(0.0, 2.0 * math.pi, 360, endpoint=False)
    walls = box_walls(-2.0, -2.0, 3.0, 2.0)
    poses = [np.array([-1.0 + 0.03 * k, 0.004 * k, 0.02 * k]) for k in range(12)]
    centers = [np.array([2.0, 1.0]) + np.array([-0.3, -0.1]) * 0.2 * k for k in range(12)]
    scans = [
        _scan(World([*walls, Circle(c, 0.25)]), pose, angles)
        for c, pose in zip(centers, poses, strict=True)
    ]
    scans[6] = np.zeros((0, 2))  # a scan that returned nothing
    labels = None
    moving = 0
    for k in range(1, len(scans)):
        again = estimate_point_velocities(
            scans[k - 1], scans[k], 0.2, previous_pose=poses[k - 1], current_pose=poses[k]
        )
        given = estimate_point_velocities(
            scans[k - 1], scans[k], 0.2, previous_pose=poses[k - 1], current_pose=poses[k],
            previous_labels=labels,
        )  # fmt: skip
        for got, expected in zip(
            (given.velocities, given.matched, given.labels),
            (again.velocities, again.matched, again.labels),
            strict=True,
        ):
            assert got.dtype == expected.dtype
            np.testing.assert_array_equal(got, expected)
        moving += int(np.any(given.velocities != 0.0))
        labels = given.labels
    assert moving >= 4  # the disk is seen moving: the static test does not stop every cluster


@pytest.mark.parametrize(
    ("labels", "message"),
    [
        (np.zeros(3, dtype=np.intp), r"shape \(3,\)"),
        (np.zeros(4), "dtype float64"),
        (np.array([0, 1, -1, 1]), "negative or skip a cluster"),
        (np.array([0, 2, 2, 0]), "negative or skip a cluster"),
    ],
)
def test_previous_labels_that_are_not_an_estimates_raise(labels: np.ndarray, message: str) -> None:
    previous = np.array([[1.0, 0.0], [1.0, 0.05], [2.0, 0.0], [2.0, 0.05]])
    with pytest.raises(hnbf.InvalidParameterError, match=message):
        estimate_point_velocities(previous, previous + 0.01, 0.2, previous_labels=labels)
    with pytest.raises(hnbf.InvalidParameterError, match=message):  # nothing to match: checked
        estimate_point_velocities(previous, np.zeros((0, 2)), 0.2, previous_labels=labels)


def test_previous_labels_belong_to_the_clusters_method() -> None:
    previous = np.array([[1.0, 0.0], [1.0, 0.05], [2.0, 0.0], [2.0, 0.05]])
    with pytest.raises(hnbf.InvalidParameterError, match="only with method='clusters'"):
        estimate_point_velocities(
            previous, previous + 0.01, 0.2, method="nearest", previous_labels=np.zeros(4, int)
        )


@settings(max_examples=80, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    sizes=st.lists(st.integers(1, 6), min_size=1, max_size=6),
    spread=st.sampled_from([0.02, 0.1, 3.0]),
)
def test_grouped_surface_distances_are_each_groups_own(
    seed: int, sizes: list[int], spread: float
) -> None:
    """``_grouped_surface_distance`` (one lifted k-d tree) equals r(x) of each query against its
    own group alone, written out with brute force: groups of one and two points, groups whose
    points lie among each other's (spread 0.02–0.1 m around one spot, so that another group's
    point is within 2·gap) and groups far apart."""
    from hnbf.robots.scan_velocity import _grouped_surface_distance

    rng = np.random.default_rng(seed)
    gap = 0.1
    group = np.repeat(np.arange(len(sizes)), sizes)
    spot = np.array([1.0, -0.5])
    reference = rng.normal(0.0, spread, (group.shape[0], 2)) + spot
    query_group = rng.integers(0, len(sizes), 30)
    query = rng.normal(0.0, spread, (30, 2)) + spot
    got = _grouped_surface_distance(reference, group, query, query_group, 0.1)
    expected = np.concatenate(
        [
            _surface_distance_by_brute_force(reference[group == g], query[query_group == g], gap)
            for g in range(len(sizes))
        ]
    )
    order = np.argsort(query_group, kind="stable")
    np.testing.assert_allclose(got[order], expected, rtol=1e-12, atol=0.0)


def test_absurd_coordinates_raise_the_filters_bound() -> None:
    """Points beyond the LIDAR filter's bound (1e100 m), whose squared distances would leave
    the float range in the k-d trees, are refused with a typed error, previous and current."""
    near = np.array([[1.0, 0.0], [1.0, 0.05], [1.0, 0.1]])
    far = np.vstack((near, [[1e300, 0.0]]))
    with pytest.raises(hnbf.InvalidParameterError, match=r"at most 1e\+100 m"):
        estimate_point_velocities(far, near, 0.2)
    with pytest.raises(hnbf.InvalidParameterError, match=r"current: got a coordinate of 1e\+300"):
        estimate_point_velocities(near, far, 0.2)
    estimate_point_velocities(near * 1e99, near * 1e99, 0.2)  # at the bound: an estimate
