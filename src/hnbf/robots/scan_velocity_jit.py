"""The velocity estimate's passes over points compiled (numba, the ``fast`` extra).

:func:`hnbf.robots.scan_velocity.estimate_point_velocities` keeps scipy's k-d trees for every
neighbour search (their pairs within the cluster gap and their k nearest neighbours); what it
does with their answers is some forty NumPy calls on a few hundred points, most of an
estimate's time. These kernels do those steps in one pass each, with every float operation
NumPy's, in the same order, so that both give the same estimate bit for bit
(``tests/robots/test_scan_velocity_jit.py``):

- :func:`components`: the connected components of the graph of the k-d tree's pairs, labelled
  as :func:`scipy.sparse.csgraph.connected_components` labels them (in the order of each
  component's first point), by union-find;
- :func:`cluster_stats`: each cluster's centroid (the sums in point order, as
  :func:`numpy.bincount` adds them), size and bounding-box diagonal;
- :func:`surface_distance`: the distance to the nearest reference point and to the segments to
  the second and third nearest (``_surface_distance`` after the tree's query);
- :func:`group_medians`: the median of each run of a sorted group label (the middle value, or
  the mean of the two middle values, as :func:`numpy.median`).

``hypot`` is libm's in both. The kernels are called through their machine code, which
checks no layout: callers pass C-contiguous arrays of the signatures' types. Import this
module only when :func:`hnbf._jit.enabled`.
"""

from __future__ import annotations

import functools
import math
from typing import Any

import numpy as np

from hnbf._jit import compile_kernel, entry_point

__all__ = [
    "CLUSTER_STATS_SIGNATURE",
    "COMPONENTS_SIGNATURE",
    "MEDIANS_SIGNATURE",
    "SURFACE_SIGNATURE",
    "cluster_stats",
    "compiled",
    "components",
    "group_medians",
    "surface_distance",
]

COMPONENTS_SIGNATURE = "int64(int64, int64[:, ::1], int64[::1])"


def components(count: int, pairs: Any, labels: Any) -> int:
    """The connected components of ``count`` points joined by ``pairs`` (M, 2), into
    ``labels`` (count,): component c holds label c, numbered in the order of their first
    points (scipy's numbering); returns the number of components."""
    parent = np.arange(count)
    for e in range(pairs.shape[0]):
        a = pairs[e, 0]
        while parent[a] != a:  # the root, halving the path on the way
            parent[a] = parent[parent[a]]
            a = parent[a]
        b = pairs[e, 1]
        while parent[b] != b:
            parent[b] = parent[parent[b]]
            b = parent[b]
        if a < b:  # the smaller root: a component's root is its first point
            parent[b] = a
        elif b < a:
            parent[a] = b
    total = 0
    for i in range(count):
        root = i
        while parent[root] != root:
            parent[root] = parent[parent[root]]
            root = parent[root]
        if root == i:
            labels[i] = total
            total += 1
        else:
            labels[i] = labels[root]  # the root came first: labelled already
    return total


CLUSTER_STATS_SIGNATURE = (
    "void(float64[:, ::1], int64[::1], float64[:, ::1], int64[::1], float64[::1])"
)


def cluster_stats(points: Any, labels: Any, centroids: Any, sizes: Any, extents: Any) -> None:
    """Each cluster's centroid (C, 2) [m], size (C,) and bounding-box diagonal (C,) [m] of the
    points (N, 2) [m] labelled 0 … C − 1: the sums in point order over the size, and
    hypot(max − min) per axis."""
    clusters = sizes.shape[0]
    low = np.full((clusters, 2), np.inf)
    high = np.full((clusters, 2), -np.inf)
    sums = np.zeros((clusters, 2))
    sizes[:] = 0
    for i in range(points.shape[0]):
        c = labels[i]
        x = points[i, 0]
        y = points[i, 1]
        sums[c, 0] += x
        sums[c, 1] += y
        sizes[c] += 1
        low[c, 0] = min(low[c, 0], x)
        low[c, 1] = min(low[c, 1], y)
        high[c, 0] = max(high[c, 0], x)
        high[c, 1] = max(high[c, 1], y)
    for c in range(clusters):
        size = float(sizes[c])
        centroids[c, 0] = sums[c, 0] / size
        centroids[c, 1] = sums[c, 1] / size
        extents[c] = math.hypot(high[c, 0] - low[c, 0], high[c, 1] - low[c, 1])


SURFACE_SIGNATURE = (
    "void(float64[:, ::1], float64[:, ::1], int64[:, ::1], float64[:, ::1], float64, "
    "int64[::1], int64[::1], boolean, float64[::1])"
)


def surface_distance(
    reference: Any,
    query: Any,
    index: Any,
    distance: Any,
    gap: float,
    reference_group: Any,
    query_group: Any,
    grouped: bool,
    best: Any,
) -> None:
    """Each query point's distance to the surface sampled by ``reference`` [m], into ``best``:
    the least of its nearest reference point's distance (``distance[:, 0]``, the tree's) and
    of its distances to the segments from that point to the next nearest (``index[:, 1:]``)
    no longer than 2·``gap``, of its own group when ``grouped``."""
    limit = 4.0 * gap * gap
    for i in range(index.shape[0]):
        shortest = distance[i, 0]
        nearest = index[i, 0]
        start_x = reference[nearest, 0]
        start_y = reference[nearest, 1]
        offset_x = query[i, 0] - start_x
        offset_y = query[i, 1] - start_y
        for j in range(1, index.shape[1]):
            other = index[i, j]
            segment_x = reference[other, 0] - start_x
            segment_y = reference[other, 1] - start_y
            length2 = segment_x * segment_x + segment_y * segment_y
            if not (length2 > 0.0 and length2 <= limit):
                continue
            if grouped and reference_group[other] != query_group[i]:
                continue
            along = (offset_x * segment_x + offset_y * segment_y) / length2
            along = min(max(along, 0.0), 1.0)
            foot = math.hypot(offset_x - along * segment_x, offset_y - along * segment_y)
            if foot < shortest:
                shortest = foot
        best[i] = shortest


MEDIANS_SIGNATURE = "int64(float64[::1], int64[::1], float64[::1])"


def group_medians(values: Any, group: Any, medians: Any) -> int:
    """The median of ``values`` over each run of equal ``group`` labels, into ``medians``
    (one per run); returns the number of runs, or −1 when the labels are not sorted or the
    runs outnumber ``medians`` (nothing beyond them is written)."""
    count = values.shape[0]
    for i in range(1, count):
        if group[i] < group[i - 1]:
            return -1
    start = 0
    run = 0
    while start < count:
        if run == medians.shape[0]:
            return -1
        end = start + 1
        while end < count and group[end] == group[start]:
            end += 1
        part = np.sort(values[start:end])
        size = end - start
        medians[run] = (part[(size - 1) // 2] + part[size // 2]) / 2.0
        run += 1
        start = end
    return run


_SIGNATURES = {
    "components": COMPONENTS_SIGNATURE,
    "cluster_stats": CLUSTER_STATS_SIGNATURE,
    "surface_distance": SURFACE_SIGNATURE,
    "group_medians": MEDIANS_SIGNATURE,
}


@functools.cache
def compiled(name: str) -> Any:
    """The kernel ``name`` of this module (``"components"``, ``"cluster_stats"``,
    ``"surface_distance"``, ``"group_medians"``) compiled for its signature, its machine code
    called without numba's dispatch, or None without numba."""
    kernel = compile_kernel(globals()[name], _SIGNATURES[name])
    return None if kernel is None else entry_point(kernel)
