"""A simple estimate of obstacle-point velocities from two consecutive LIDAR scans (issue 14).

:meth:`hnbf.LidarSafetyFilter.filter` and :meth:`~hnbf.LidarSafetyFilter.update_scan` take
one velocity per point [m/s], in the robot frame at scan time. Where it comes from is the
caller's business (a tracker; ground truth in simulation). This module gives a baseline that
needs nothing but two scans and the odometry poses at which they were taken:

1. The previous points are moved into the current robot frame with the two poses,
   z' = R(−θ₁)(s₀ + R(θ₀) z₀ − s₁), so that a static point is where it was and only the
   obstacle's own motion is left.
2. ``method="clusters"`` (the default): each scan's points are grouped into clusters, the
   connected components of the graph that joins points closer than ``cluster_gap``; each
   current cluster is matched to the previous cluster with the nearest centroid, if it is
   within ``max_speed · dt + cluster_gap``, and every point of the cluster gets
   v = (c₁ − c₀′) / dt, the centroid's displacement over the scan period. Clusters slower
   than ``min_speed``, and clusters wider than ``max_extent`` (the diagonal of their bounding
   box: walls and other large structure, whose centroid slides as the part in view changes),
   are set to 0. A cluster keeps its velocity only where the motion explains the scan
   better than rest does (the static test): with r(x) the distance of a point x to the
   previous scan's surface (the polyline through neighbouring previous points, closer than
   2·``cluster_gap``), the median of r over the cluster's points at rest, r₀, must exceed
   ``surface_tolerance`` and the median after undoing the motion, r(z − v dt), must be at most
   ``static_ratio``·r₀, and the same the reverse way (the matched previous cluster against the
   current one). A static body whose visible part changes (an arc seen from a new place, a
   circle leaving the field of view, a side coming into view) moves its centroid but not its
   surface, so it stays at rest; clusters of fewer than ``min_points`` points, whose
   centroid is a sample of the surface rather than of the body, are at rest too.
   ``method="nearest"``: every current point gets (z₁ − z₀′) / dt with z₀′ its nearest
   previous point, if within ``max_speed · dt`` (else 0).
3. Unmatched points (a new obstacle, one that left the field of view) get v = 0 and
   ``matched = False``.

What it is worth. The centroid of the visible part of a body moves when the part in view
changes, and a wall seen end-on has a centroid that slides with the robot; nearest neighbours
only see the displacement normal to a surface. The accuracy measured in
``tests/robots/test_lidar_velocities.py`` (a 360-beam scanner at 5 Hz, a 0.25 m disk at
0.1–0.4 m/s, static walls; docs/moving_obstacles.md lists the numbers), and the static test in
a static world (the paper's scenario: no velocity on any scan), are the only claims made: no
guarantee of the filter survives an estimated velocity, which can be wrong by more than the
error it corrects.

Speed. The neighbour searches are scipy's k-d trees; with numba (the ``fast`` extra), what the
estimate does with their answers (the clusters' components, centroids and extents, the
surface distances and their medians) runs in compiled passes
(:mod:`hnbf.robots.scan_velocity_jit`) that give the same estimate bit for bit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from hnbf import _jit
from hnbf._typing import ArrayLike, FloatArray
from hnbf._validation import as_scalar, as_vector
from hnbf.errors import DimensionError, InvalidParameterError
from hnbf.robots.lidar_inputs import MAX_COORDINATE

__all__ = ["Method", "VelocityEstimate", "estimate_point_velocities"]

Method = Literal["clusters", "nearest"]
"""The association of :func:`estimate_point_velocities`."""


@dataclass(frozen=True)
class VelocityEstimate:
    """Velocities of the current scan's points.

    Attributes:
        velocities: (N, 2) velocity of each current point [m/s], robot frame of the current
            scan: pass it as ``velocities=`` to the LIDAR filter.
        matched: (N,) whether the point (or its cluster) was associated with the previous
            scan; unmatched points have velocity 0.
        labels: (N,) cluster of each point (``method="clusters"``), else the point index: the
            ``previous_labels`` of the next estimate, whose previous points these are.
    """

    velocities: FloatArray
    matched: npt.NDArray[np.bool_]
    labels: npt.NDArray[np.intp]


def _points(value: ArrayLike, name: str) -> FloatArray:
    array = np.asarray(value, dtype=np.float64)
    if array.ndim != 2 or array.shape[1] != 2:
        raise DimensionError(
            f"{name}: got an array of shape {array.shape}, expected (N, 2) robot-frame points [m]"
        )
    if not np.isfinite(array).all():
        raise InvalidParameterError(f"{name}: got non-finite points, expected finite ones [m]")
    if array.size and not np.abs(array).max() <= MAX_COORDINATE:
        raise InvalidParameterError(
            f"{name}: got a coordinate of {np.abs(array).max():g} m, expected robot-frame points "
            f"of at most {MAX_COORDINATE:g} m in magnitude (the LIDAR filter's bound: beyond "
            "it squared distances leave the float range)"
        )
    return array


def _into_current(
    points: FloatArray, previous_pose: ArrayLike | None, current_pose: ArrayLike | None
) -> FloatArray:
    """z' = R(−θ₁)(s₀ + R(θ₀) z − s₁): previous robot-frame points in the current frame."""
    if previous_pose is None and current_pose is None:
        return points
    if previous_pose is None or current_pose is None:
        raise InvalidParameterError(
            "previous_pose, current_pose: got only one of them, expected both odometry poses "
            "(x [m], y [m], θ [rad]) or neither (a robot that did not move)"
        )
    x0, y0, theta0 = as_vector(previous_pose, "previous_pose", 3).tolist()
    x1, y1, theta1 = as_vector(current_pose, "current_pose", 3).tolist()
    c0, s0 = math.cos(theta0), math.sin(theta0)
    wx = x0 + c0 * points[:, 0] - s0 * points[:, 1] - x1
    wy = y0 + s0 * points[:, 0] + c0 * points[:, 1] - y1
    c1, s1 = math.cos(theta1), math.sin(theta1)
    return np.column_stack((c1 * wx + s1 * wy, -s1 * wx + c1 * wy))


def _clusters(points: FloatArray, gap: float) -> tuple[int, npt.NDArray[np.intp]]:
    """Connected components of the graph joining points closer than ``gap``."""
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    if points.shape[0] == 0:
        return 0, np.zeros(0, dtype=np.intp)
    n = points.shape[0]
    pairs = cKDTree(points).query_pairs(gap, output_type="ndarray")  # i < j, distance ≤ gap
    kernel = _kernel("components")
    if kernel is not None:  # union-find over the pairs, scipy's labels
        labels = np.empty(n, dtype=np.intp)
        count = kernel(n, np.ascontiguousarray(pairs, dtype=np.intp), labels)
        return int(count), labels
    # The graph in CSR form at once (a COO matrix costs connected_components two conversions):
    # row i holds the j > i it is joined to.
    rows = pairs[:, 0]
    indptr = np.zeros(n + 1, dtype=np.int32)
    np.cumsum(np.bincount(rows, minlength=n), out=indptr[1:])
    columns = pairs[np.argsort(rows, kind="stable"), 1].astype(np.int32)
    graph = csr_matrix((np.ones(columns.shape[0]), columns, indptr), shape=(n, n))
    count, labels = connected_components(graph, directed=False)
    return int(count), labels.astype(np.intp)


def _given_labels(value: ArrayLike, count: int) -> tuple[int, npt.NDArray[np.intp]]:
    """(C, labels) of ``previous_labels``: one integer per point, each of 0, …, C − 1 used."""
    labels = np.asarray(value)
    if labels.shape != (count,) or labels.dtype.kind not in "iu":
        raise InvalidParameterError(
            f"previous_labels: got an array of shape {labels.shape} and dtype {labels.dtype}, "
            f"expected ({count},) integer cluster labels, one per previous point (the labels of "
            "the estimate whose current points they were)"
        )
    if count == 0:
        return 0, labels.astype(np.intp)
    clusters = int(labels.max()) + 1
    if labels.min() < 0 or not np.bincount(labels, minlength=clusters).all():
        raise InvalidParameterError(
            "previous_labels: got labels that are negative or skip a cluster, expected each "
            f"of 0, 1, …, C − 1 used (the labels of an estimate); got {np.unique(labels)[:8]}"
        )
    return clusters, labels.astype(np.intp, copy=False)


def _kernel(name: str) -> Any:
    """The compiled pass ``name`` of :mod:`hnbf.robots.scan_velocity_jit`, or None without
    numba (:func:`hnbf._jit.enabled`) or where an index is not 64 bits (the kernels' type)."""
    if not _INDEX_64 or not _jit.enabled():
        return None
    from hnbf.robots import scan_velocity_jit

    return scan_velocity_jit.compiled(name)


def _cluster_stats(
    points: FloatArray, labels: npt.NDArray[np.intp], count: int, extents: bool
) -> tuple[FloatArray, npt.NDArray[np.intp], FloatArray | None]:
    """Each cluster's centroid [m] and size, and with ``extents`` its bounding box's diagonal
    [m] (:func:`_centroids`, :func:`numpy.bincount`, :func:`_extents`; one compiled pass
    with numba, the same numbers)."""
    kernel = _kernel("cluster_stats")
    if kernel is not None:
        centroids, sizes, diagonals = (
            np.empty((count, 2)),
            np.empty(count, np.intp),
            np.empty(count),
        )
        kernel(
            np.ascontiguousarray(points), np.ascontiguousarray(labels), centroids, sizes, diagonals
        )
        return centroids, sizes, diagonals
    return (
        _centroids(points, labels, count),
        np.bincount(labels, minlength=count),
        _extents(points, labels, count) if extents else None,
    )


def _extents(points: FloatArray, labels: npt.NDArray[np.intp], count: int) -> FloatArray:
    """The diagonal of each cluster's bounding box [m]."""
    low = np.full((count, 2), np.inf)
    high = np.full((count, 2), -np.inf)
    np.minimum.at(low, labels, points)
    np.maximum.at(high, labels, points)
    extents: FloatArray = np.hypot(*(high - low).T)
    return extents


def _centroids(points: FloatArray, labels: npt.NDArray[np.intp], count: int) -> FloatArray:
    sizes = np.bincount(labels, minlength=count).astype(np.float64)
    sums = np.column_stack(
        [np.bincount(labels, weights=points[:, axis], minlength=count) for axis in (0, 1)]
    )
    centroids: FloatArray = sums / sizes[:, None]
    return centroids


def estimate_point_velocities(
    previous: ArrayLike,
    current: ArrayLike,
    dt: float,
    *,
    previous_pose: ArrayLike | None = None,
    current_pose: ArrayLike | None = None,
    method: Method = "clusters",
    max_speed: float = 1.0,
    cluster_gap: float = 0.1,
    min_speed: float = 0.05,
    max_extent: float = 1.0,
    min_points: int = 3,
    surface_tolerance: float = 0.005,
    static_ratio: float = 0.4,
    previous_labels: ArrayLike | None = None,
) -> VelocityEstimate:
    """Estimate a velocity for every point of the current scan (see the module docstring).

    Args:
        previous: (N₀, 2) points of the previous scan [m], its robot frame.
        current: (N₁, 2) points of the current scan [m], its robot frame (for a
            :class:`~hnbf.LaserScan`, ``scan.points()``).
        dt: time between the scans [s] > 0.
        previous_pose: odometry pose (x [m], y [m], θ [rad]) of the previous scan.
        current_pose: odometry pose of the current scan; both or neither (a robot at rest).
        method: ``"clusters"`` (centroid displacement per cluster) or ``"nearest"``.
        max_speed: the fastest obstacle to associate [m/s] > 0: it bounds the association
            distance.
        cluster_gap: points closer than this are one cluster [m] > 0 (``"clusters"``).
        min_speed: cluster speeds below this are set to 0 [m/s] ≥ 0 (``"clusters"``).
        max_extent: clusters wider than this are static structure, velocity 0 [m] > 0
            (``"clusters"``); ``math.inf`` turns the rule off.
        min_points: clusters of fewer points are at rest (``"clusters"``), an integer ≥ 1.
        surface_tolerance: a cluster whose median distance r₀ to the previous surface is at
            most this is at rest [m] ≥ 0 (``"clusters"``): about the range noise.
        static_ratio: the motion is kept only if it brings the median distance to at most
            this fraction of r₀, in [0, 1] (``"clusters"``); 1 turns the static test off.
        previous_labels: (N₀,) the clusters of the previous points (``"clusters"``): the
            ``labels`` of the estimate that had them as ``current``, with the same
            ``cluster_gap``, so that a stream of scans forms each scan's clusters once
            (a rigid motion keeps the distances that define them; the connected components
            are not formed again, nor checked to be). None: formed here.

    Returns:
        The :class:`VelocityEstimate` of the N₁ current points.

    Raises:
        DimensionError: if the points are not (N, 2).
        InvalidParameterError: for non-finite points, a bad parameter, only one pose, or
            ``previous_labels`` that are not a label 0, 1, …, C − 1 for each previous point.

    Example:
        >>> import numpy as np
        >>> from hnbf.robots.scan_velocity import estimate_point_velocities
        >>> arc = np.array([[1.0, y] for y in np.linspace(-0.1, 0.1, 9)])
        >>> estimate = estimate_point_velocities(arc, arc + [0.04, 0.0], dt=0.2)
        >>> np.round(estimate.velocities[0], 6).tolist()
        [0.2, 0.0]
    """
    old = _points(previous, "previous")
    new = _points(current, "current")
    period = as_scalar(dt, "dt", positive=True)
    fastest = as_scalar(max_speed, "max_speed", positive=True)
    gap = as_scalar(cluster_gap, "cluster_gap", positive=True)
    slowest = as_scalar(min_speed, "min_speed", nonnegative=True)
    widest = float(max_extent)
    if not widest > 0.0:
        raise InvalidParameterError(f"max_extent: got {max_extent!r}, expected a length > 0 [m]")
    if (
        isinstance(min_points, bool)
        or not isinstance(min_points, (int, np.integer))
        or min_points < 1
    ):
        raise InvalidParameterError(
            f"min_points: got {min_points!r}, expected an integer ≥ 1 (points per moving cluster)"
        )
    tolerance = as_scalar(surface_tolerance, "surface_tolerance", nonnegative=True)
    ratio = as_scalar(static_ratio, "static_ratio", nonnegative=True)
    if ratio > 1.0:
        raise InvalidParameterError(
            f"static_ratio: got {static_ratio!r}, expected a fraction in [0, 1] (1: no static test)"
        )
    if method not in ("clusters", "nearest"):
        raise InvalidParameterError(f"method: got {method!r}, expected 'clusters' or 'nearest'")
    given = None
    if previous_labels is not None:
        if method != "clusters":
            raise InvalidParameterError(
                f"previous_labels: got labels with method={method!r}, expected them only with "
                "method='clusters' (the clusters of the previous points)"
            )
        given = _given_labels(previous_labels, old.shape[0])
    moved = _into_current(old, previous_pose, current_pose)
    velocities = np.zeros_like(new)
    if new.shape[0] == 0 or moved.shape[0] == 0:
        # Nothing to match: every point at rest, unmatched; its clusters all the same, so that
        # the next estimate can take them as its previous_labels.
        labels = (
            _clusters(new, gap)[1]
            if method == "clusters"
            else np.arange(new.shape[0], dtype=np.intp)
        )
        return VelocityEstimate(velocities, np.zeros(new.shape[0], dtype=np.bool_), labels)
    from scipy.spatial import cKDTree

    if method == "nearest":
        distance, index = cKDTree(moved).query(new, distance_upper_bound=fastest * period)
        matched = np.isfinite(distance)
        velocities[matched] = (new[matched] - moved[index[matched]]) / period
        return VelocityEstimate(velocities, matched, np.arange(new.shape[0], dtype=np.intp))
    old_count, old_labels = _clusters(moved, gap) if given is None else given
    new_count, new_labels = _clusters(new, gap)
    old_centroids = _cluster_stats(moved, old_labels, old_count, False)[0]
    new_centroids, sizes, extents = _cluster_stats(new, new_labels, new_count, True)
    assert extents is not None
    distance, index = cKDTree(old_centroids).query(
        new_centroids, distance_upper_bound=fastest * period + gap
    )
    cluster_matched = np.isfinite(distance)
    cluster_velocity = np.zeros((new_count, 2))
    cluster_velocity[cluster_matched] = (
        new_centroids[cluster_matched] - old_centroids[index[cluster_matched]]
    ) / period
    slow = np.hypot(cluster_velocity[:, 0], cluster_velocity[:, 1]) < slowest
    cluster_velocity[slow | (extents > widest)] = 0.0
    cluster_velocity[sizes < min_points] = 0.0
    if ratio < 1.0:
        _static_test(
            cluster_velocity, new, new_labels, moved, old_labels, index, period, gap, tolerance,
            ratio,
        )  # fmt: skip
    return VelocityEstimate(cluster_velocity[new_labels], cluster_matched[new_labels], new_labels)


def _static_test(
    cluster_velocity: FloatArray,
    points: FloatArray,
    labels: npt.NDArray[np.intp],
    previous: FloatArray,
    previous_labels: npt.NDArray[np.intp],
    matches: npt.NDArray[np.intp],
    dt: float,
    gap: float,
    tolerance: float,
    ratio: float,
) -> None:
    """Set to 0, in place, the velocity of every cluster that rest explains (see the module
    docstring): median r(z) ≤ ``tolerance``, or median r(z − v dt) > ``ratio``·median r(z),
    each way: the current points against the previous scan, and the matched previous cluster
    (label ``matches[c]`` of ``previous_labels``) against the current one. A surface coming
    into view (a box's side behind its corner) is far from the previous scan, but the previous
    points lie on it: rest explains the reverse way.

    Both tests run on all their clusters at once (one tree, one query, medians per cluster):
    the forward one on every moving cluster against the previous scan (r(z) is a function of
    each point alone), the reverse one on the clusters that pass it, each against its own
    points (:func:`_reverse_explained`): the same as cluster by cluster."""
    moving = np.flatnonzero(np.any(cluster_velocity != 0.0, axis=1))
    if moving.size == 0:
        return
    from scipy.spatial import cKDTree

    # The points of the moving clusters, grouped by cluster (a stable sort keeps scan order).
    members = _grouped(labels, moving, cluster_velocity.shape[0])
    group = labels[members]
    mine = points[members]
    shifted = mine - cluster_velocity[group] * dt
    # r(z) and r(z − v dt) in one query: each point's distance is its own.
    both = _surface_distance(cKDTree(previous), previous, np.concatenate((mine, shifted)), gap)
    count = members.shape[0]
    at_rest = _group_medians(both[:count], group, moving)
    in_motion = _group_medians(both[count:], group, moving)
    explained = (at_rest <= tolerance) | (in_motion > ratio * at_rest)
    cluster_velocity[moving[explained]] = 0.0
    left = moving[~explained]
    if left.size:
        reverse = _reverse_explained(
            cluster_velocity, left, points, labels, previous, previous_labels, matches, dt, gap,
            tolerance, ratio,
        )  # fmt: skip
        cluster_velocity[left[reverse]] = 0.0


def _grouped(
    labels: npt.NDArray[np.intp], clusters: npt.NDArray[np.intp], count: int
) -> npt.NDArray[np.intp]:
    """The indices of the points whose label is in ``clusters`` (ascending), grouped by
    label; scan order within a group (a stable sort)."""
    chosen = np.zeros(count, dtype=np.bool_)
    chosen[clusters] = True
    members = np.flatnonzero(chosen[labels])
    ordered: npt.NDArray[np.intp] = members[np.argsort(labels[members], kind="stable")]
    return ordered


def _reverse_explained(
    cluster_velocity: FloatArray, clusters: npt.NDArray[np.intp], points: FloatArray,
    labels: npt.NDArray[np.intp], previous: FloatArray, previous_labels: npt.NDArray[np.intp],
    matches: npt.NDArray[np.intp], dt: float, gap: float, tolerance: float, ratio: float,
) -> npt.NDArray[np.bool_]:  # fmt: skip
    """The reverse static test of each of ``clusters`` (ascending): whether rest explains its
    matched previous cluster (label ``matches[c]`` of ``previous_labels``) against the
    cluster's own points: median r(z₀) ≤ ``tolerance``, or median r(z₀ + v dt) > ``ratio``·
    median r(z₀), with r the distance to the cluster's surface
    (:func:`_grouped_surface_distance`), for all at once. Every matched previous cluster holds
    a point (a label of the previous clusters, each of which is used)."""
    rank = np.full(cluster_velocity.shape[0], -1, dtype=np.intp)
    rank[clusters] = np.arange(clusters.shape[0])
    own_index = _grouped(labels, clusters, cluster_velocity.shape[0])
    own_rank = rank[labels[own_index]]
    own = points[own_index]
    # Each cluster's previous points, cluster after cluster (a previous cluster matched twice
    # is queried twice): the runs of the previous labels in a stable order.
    order = np.argsort(previous_labels, kind="stable")
    sizes = np.bincount(previous_labels, minlength=int(matches[clusters].max()) + 1)
    starts = np.concatenate(([0], np.cumsum(sizes)[:-1]))
    counts = sizes[matches[clusters]]
    query_rank = np.repeat(np.arange(clusters.shape[0]), counts)
    first = np.repeat(starts[matches[clusters]] - np.cumsum(counts) + counts, counts)
    old = previous[order[first + np.arange(query_rank.shape[0])]]
    shift = cluster_velocity[clusters[query_rank]] * dt
    moved = old - (-shift)
    both = _grouped_surface_distance(
        own, own_rank, np.concatenate((old, moved)), np.concatenate((query_rank, query_rank)), gap
    )
    count = old.shape[0]
    every = np.arange(clusters.shape[0])
    at_rest = _group_medians(both[:count], query_rank, every)
    in_motion = _group_medians(both[count:], query_rank, every)
    explained: npt.NDArray[np.bool_] = (at_rest <= tolerance) | (in_motion > ratio * at_rest)
    return explained


def _group_medians(
    values: FloatArray, group: npt.NDArray[np.intp], clusters: npt.NDArray[np.intp]
) -> FloatArray:
    """The median of ``values`` within each run of equal ``group`` labels (sorted, one run per
    entry of ``clusters``), as :func:`numpy.median` gives it: the middle value, or the mean of
    the two middle values."""
    kernel = _kernel("group_medians")
    if kernel is not None:
        found = np.empty(clusters.shape[0])
        if kernel(np.ascontiguousarray(values), np.ascontiguousarray(group), found) == found.size:
            return found
    order = np.lexsort((values, group))
    ordered = values[order]
    sizes = np.bincount(group)[clusters]
    starts = np.concatenate(([0], np.cumsum(sizes)[:-1]))
    low = ordered[starts + (sizes - 1) // 2]
    high = ordered[starts + sizes // 2]
    medians: FloatArray = (low + high) / 2.0
    return medians


def _grouped_surface_distance(
    reference: FloatArray,
    reference_group: npt.NDArray[np.intp],
    query: FloatArray,
    query_group: npt.NDArray[np.intp],
    gap: float,
) -> FloatArray:
    """:func:`_surface_distance` of each query point to the surface of the reference points of
    its own group [m], for all groups at once.

    One k-d tree holds the reference points lifted to a third coordinate, their group times a
    power of two L beyond every distance in the plane; a query point is looked up at its
    group's height, so its nearest neighbours are its group's own (at distance
    √(Δx² + Δy² + 0), the plane's), and a neighbour of another group (which a group of fewer
    than three points leaves in the query) is never a segment of its surface. Every query
    group must hold a reference point."""
    from scipy.spatial import cKDTree

    reach = max(float(np.abs(reference).max()), float(np.abs(query).max()))
    lift = 2.0 ** math.ceil(math.log2(4.0 * reach + 1.0))
    tree = cKDTree(np.column_stack((reference, reference_group * lift)))
    return _surface_distance(
        tree, reference, query, gap, reference_group, query_group * lift, query_group
    )


def _surface_distance(
    tree: Any,
    reference: FloatArray,
    query: FloatArray,
    gap: float,
    reference_group: npt.NDArray[np.intp] | None = None,
    query_height: npt.NDArray[np.floating[Any]] | None = None,
    query_group: npt.NDArray[np.intp] | None = None,
) -> FloatArray:
    """Distance of each query point to the surface sampled by ``reference`` [m]: the least
    distance to its nearest reference point and to the segments from that point to its
    second and third nearest, where those are closer than 2·``gap`` (one surface).

    With groups (:func:`_grouped_surface_distance`), ``tree`` holds the reference points
    lifted to a third coordinate, a query point is looked up at ``query_height``, and a
    segment joins only points of the query's own group (``reference_group`` =
    ``query_group``)."""
    k = min(3, reference.shape[0])
    lifted = query if query_height is None else np.column_stack((query, query_height))
    distance, index = tree.query(lifted, k=k)
    distance = np.asarray(distance, dtype=np.float64).reshape(query.shape[0], k)
    index = np.asarray(index, dtype=np.intp).reshape(query.shape[0], k)
    kernel = _kernel("surface_distance")
    if kernel is not None:
        grouped = reference_group is not None and query_group is not None
        found: FloatArray = np.empty(query.shape[0])
        kernel(
            np.ascontiguousarray(reference), np.ascontiguousarray(query),
            np.ascontiguousarray(index), np.ascontiguousarray(distance), gap,
            np.ascontiguousarray(reference_group) if grouped else _NO_GROUPS,
            np.ascontiguousarray(query_group) if grouped else _NO_GROUPS, grouped, found,
        )  # fmt: skip
        return found
    best: FloatArray = distance[:, 0].copy()
    start = reference[index[:, 0]]
    offset = query - start
    for j in range(1, k):
        segment = reference[index[:, j]] - start
        length2 = np.einsum("ij,ij->i", segment, segment)
        usable = (length2 > 0.0) & (length2 <= 4.0 * gap * gap)
        if reference_group is not None and query_group is not None:
            usable &= reference_group[index[:, j]] == query_group
        if not usable.any():
            continue
        along = np.einsum("ij,ij->i", offset, segment) / np.where(usable, length2, 1.0)
        np.clip(along, 0.0, 1.0, out=along)
        foot = offset - along[:, None] * segment
        np.minimum(best, np.where(usable, np.hypot(foot[:, 0], foot[:, 1]), best), out=best)
    return best


_INDEX_64 = np.dtype(np.intp) == np.dtype(np.int64)
"""Whether an index is the kernels' int64 (every 64-bit platform)."""

_NO_GROUPS = np.zeros(0, dtype=np.intp)
"""The compiled surface distance's groups when there are none."""
